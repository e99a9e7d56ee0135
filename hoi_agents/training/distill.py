"""Distil ``BodyPrior-v0``'s external drive into a body prior.

In a driven episode the drive (e.g. ``mode="wrist_target"``: the spine and right arm reach for
the wrist target in closed loop) commands hinges whose actions the prior's policy does not
own. Distillation gives the prior that skill: roll out episodes that are all driven, with the
prior acting on the other hinges; label every step with the prior's own deterministic
action whose driven rows are replaced by the actions that command the drive's targets
(:meth:`~hoi_envs.envs.body_prior.BodyPriorEnv.driven_action`); fit the policy mean to the
labels (:func:`~hoi_agents.hierarchical.imitate.fit_clone`, the critic kept as it is). The
latents are drawn and held as in training, so ``z`` enters the policy as it did.

The result is a new run folder (``<name>_distilled-NNN``): the fitted checkpoint (same step
count as its source) and the source's config with the drive off, which
:func:`~hoi_agents.training.prior.load_prior`, ``report`` and ``--resume`` (adversarial
fine-tuning) take as any run.
"""

from __future__ import annotations

import dataclasses
from collections.abc import Mapping
from pathlib import Path
from typing import Any

import gymnasium as gym
import numpy as np

from hoi_agents.adversarial.latents import sample_latents
from hoi_agents.hierarchical.imitate import fit_clone
from hoi_agents.training.checkpoint import (
    atomic_save,
    checkpoint_path,
    load_checkpoint,
    new_run_dir,
)
from hoi_agents.training.config import config_from_dict, config_to_dict, dump_config
from hoi_agents.training.prior import FrozenPrior, resolve_checkpoint

DEFAULT_DRIVE: Mapping[str, Any] = {"share": 1.0, "mode": "wrist_target"}
"""The drive distilled when the source's config has none in ``wrist_target`` mode."""
DEFAULT_EPISODES: int = 150
"""Driven episodes collected (ours: ~30k transitions of the 10 s episodes, 20 s on one core)."""
DEFAULT_EPOCHS: int = 20
"""Passes of the fit over the transitions (ours)."""
DEFAULT_NOISE: float = 0.055
"""Gaussian noise (std, action units) on the executed actions, the cpu presets' exploration
sigma ``e^-2.9``: the fit sees the states around the drive's rollouts it will meet."""


@dataclasses.dataclass
class DrivenDemos:
    """Transitions of driven episodes: policy inputs ``[obs, z]`` and the labels."""

    inputs: np.ndarray
    """``(n, obs_dim + latent_dim)`` float32."""
    labels: np.ndarray
    """``(n, act_dim)`` float32: the prior's action, the driven rows the drive's."""
    episodes: int
    upright: int
    """Episodes that ran to their time limit without falling."""


def _drive_kwargs(env_kwargs: Mapping[str, Any],
                  drive: Mapping[str, Any] | None = None) -> dict[str, Any]:  # fmt: skip
    """The env kwargs with every episode driven.

    ``drive``: :class:`~hoi_envs.envs.external_drive.ExternalDrive` fields over
    :data:`DEFAULT_DRIVE`; None: the kwargs' own drive when it is a ``wrist_target`` one, else
    :data:`DEFAULT_DRIVE`.
    """
    out = dict(env_kwargs)
    own = dict(out.get("external_drive") or {})
    if drive is not None:
        own = {**DEFAULT_DRIVE, **drive}
    elif own.get("mode") != "wrist_target":
        own = dict(DEFAULT_DRIVE)
    out["external_drive"] = {**own, "share": 1.0}
    return out


def collect_driven(prior: FrozenPrior, episodes: int, seed: int, noise: float = DEFAULT_NOISE,
                   env_kwargs: Mapping[str, Any] | None = None,
                   max_episode_steps: int | None = None,
                   latent_steps: tuple[int, int] = (1, 30),
                   drive: Mapping[str, Any] | None = None) -> DrivenDemos:  # fmt: skip
    """Roll out ``episodes`` driven episodes of ``prior`` and label them (module docstring).

    Args:
        prior: The body prior acting on the undriven hinges.
        episodes: Episodes to collect (seeds ``seed``, ``seed + 1``, ...).
        seed: First episode seed; also seeds the latents and the noise.
        noise: Std of the Gaussian noise on the executed actions.
        env_kwargs: ``gym.make`` kwargs (default: the prior's); every episode is driven.
        max_episode_steps: Episode length (default: the registration's).
        latent_steps: Range of steps a latent is held (the run's ``latent`` config).
        drive: The drive's fields (see :func:`_drive_kwargs`).
    """
    kwargs = _drive_kwargs(prior.env_kwargs if env_kwargs is None else env_kwargs, drive)
    extra = {} if max_episode_steps is None else {"max_episode_steps": max_episode_steps}
    env = gym.make(prior.env_id, **extra, **kwargs)
    base = env.unwrapped
    rng = np.random.default_rng(seed)
    lo, hi = latent_steps
    inputs, labels = [], []
    upright = 0
    try:
        for k in range(episodes):
            obs, _ = env.reset(seed=seed + k)
            hold = 0
            while True:
                if hold == 0:
                    z = sample_latents(1, prior.latent_dim, rng)[0]
                    hold = int(rng.integers(lo, hi + 1))
                hold -= 1
                own = prior(obs[None], z[None])[0]
                label = base.driven_action(own)
                inputs.append(np.concatenate([obs, z]))
                labels.append(label)
                act = np.clip(own + noise * rng.standard_normal(own.shape), -1.0, 1.0)
                obs, _, terminated, truncated, _ = env.step(act)
                if terminated or truncated:
                    upright += int(truncated and not terminated)
                    break
    finally:
        env.close()
    return DrivenDemos(np.asarray(inputs, np.float32), np.asarray(labels, np.float32),
                       episodes, upright)  # fmt: skip


def distill_drive(source: str | Path, out: str | Path = "runs",
                  episodes: int = DEFAULT_EPISODES, epochs: int = DEFAULT_EPOCHS,
                  noise: float = DEFAULT_NOISE, seed: int = 0,
                  max_episode_steps: int | None = None, drive: Mapping[str, Any] | None = None,
                  ) -> tuple[Path, dict[str, Any]]:  # fmt: skip
    """Distil the drive into the body prior ``source``; returns the new run folder and figures.

    Args:
        source: A body prior: run folder, shipped folder, checkpoint or ``"body"``.
        out: Root of the new run folder (``<name>_distilled-NNN``, never an existing one).
        episodes: Driven episodes to collect.
        epochs: Passes of the fit.
        noise: Std of the noise on the executed actions while collecting.
        seed: Seed of the episodes, latents, noise and fit.
        max_episode_steps: Episode length (default: the registration's).
        drive: ``ExternalDrive`` fields of the drive distilled, over :data:`DEFAULT_DRIVE`
            (None: the source's own ``wrist_target`` drive, else the default one).

    Raises:
        ValueError: When ``source`` is not a body prior.
    """
    ckpt = resolve_checkpoint(source)
    model = load_checkpoint(ckpt)
    prior = FrozenPrior(model, source=ckpt)
    if prior.kind != "body":
        raise ValueError(f"{source}: distilling the external drive needs a body prior "
                         f"(BodyPrior-v0), got kind {prior.kind!r}")  # fmt: skip
    cfg = config_from_dict(dict(model.run_config), str(ckpt))
    demos = collect_driven(prior, episodes, seed, noise, prior.env_kwargs, max_episode_steps,
                           (cfg.latent.steps_min, cfg.latent.steps_max), drive)  # fmt: skip
    for p in prior.policy.parameters():  # FrozenPrior froze them
        p.requires_grad_(True)
    fit = fit_clone(model, demos.inputs, demos.labels, None, epochs, seed)  # critic kept
    kwargs = {**prior.env_kwargs, "external_drive": None}
    new = cfg.replace(name=f"{cfg.name}_distilled", env={"kwargs": kwargs})
    run_dir = new_run_dir(out, new.name)
    dump_config(new, run_dir / "config.yaml")
    model.run_config = config_to_dict(new)
    atomic_save(model, checkpoint_path(run_dir, model.num_timesteps))
    distilled = _drive_kwargs(prior.env_kwargs, drive)["external_drive"]
    figures = {"source": str(ckpt), "drive": distilled, "noise": noise,
               "episodes": demos.episodes, "transitions": len(demos.inputs),
               "teacher_upright": demos.upright, **fit}  # fmt: skip
    return run_dir, figures
