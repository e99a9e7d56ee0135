"""Distil ``BodyPrior-v0``'s external drive into a body prior.

In a driven episode the drive (e.g. ``mode="wrist_target"``: the spine and right arm reach for
the wrist target in closed loop) commands hinges whose actions the prior's policy does not
own. Distillation gives the prior that skill: roll out episodes that are all driven, with the
prior acting on the other hinges; label every step with the prior's own deterministic
action whose driven rows are replaced by the actions that command the drive's targets
(:meth:`~hoi_envs.envs.body_prior.BodyPriorEnv.driven_action`); fit the policy mean to the
labels (:func:`~hoi_agents.hierarchical.imitate.fit_clone`, the critic kept as it is). The
latents are drawn and held as in training, so ``z`` enters the policy as it did.

A plain fit falls where its small errors take it off the drive's states (DAgger's argument).
So ``rounds`` more rounds let the fitted policy act in undriven episodes, label the states it
reaches in the same way (the ``wrist_target`` reach's targets depend on the state alone), and
refit the source on all transitions so far.

Measured from the cpu body prior and a fine-tune of it under the drive (the report's 20
ten-second episodes from library starts; the sources: upright 85-90 %, wrist-target distance
reduced 8 %): the plain fit stayed upright in 20-35 % and reduced the distance by -27 % to
+1 %; with DAgger rounds 5-65 % upright and -12 % to +29 % reduced, varying with the source
and growing with the rounds (one source: 30 % / 11 % after 3 rounds, 65 % / 26 % after 6;
another, 10 rounds: 55 % / 29 %).
The fit's action error (MSE ~0.001, about 0.03 of a half range) is as large as the reach's
steps near its target and enough to tip the legs: a tool for research on this route, not yet
a way to a better prior.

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
from hoi_agents.training.config import config_to_dict
from hoi_agents.training.config_files import config_from_dict, dump_config
from hoi_agents.training.prior import FrozenPrior, resolve_checkpoint

DEFAULT_DRIVE: Mapping[str, Any] = {"share": 1.0, "mode": "wrist_target"}
"""The drive distilled when the source's config has none in ``wrist_target`` mode."""
DEFAULT_EPISODES: int = 150
"""Driven episodes collected (ours: ~30k transitions of the 10 s episodes, 20 s on one core)."""
DEFAULT_EPOCHS: int = 20
"""Passes of the fit over the transitions (ours)."""
DEFAULT_NOISE: float = 0.02
"""Gaussian noise (std, action units) on the executed actions (ours): the fit sees states
around the rollouts. The shipped cpu body prior under the default drive stayed up in 58 of
150 ten-second episodes at 0.02, in 12 at the cpu presets' exploration sigma (0.055)."""
DEFAULT_ROUNDS: int = 3
"""DAgger rounds after the first fit (module docstring)."""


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
                   drive: Mapping[str, Any] | None = None,
                   actor: FrozenPrior | None = None) -> DrivenDemos:  # fmt: skip
    """Roll out ``episodes`` driven episodes of ``prior`` and label them (module docstring).

    With ``actor``, ``actor`` acts instead in undriven episodes (every hinge its own) and the
    labels are still ``prior``'s actions with the drive's rows for the states it reaches
    (a DAgger round; needs a ``wrist_target`` drive).

    Args:
        prior: The body prior acting on the undriven hinges.
        episodes: Episodes to collect (seeds ``seed``, ``seed + 1``, ...).
        seed: First episode seed; also seeds the latents and the noise.
        noise: Std of the Gaussian noise on the executed actions.
        env_kwargs: ``gym.make`` kwargs (default: the prior's); every episode is driven.
        max_episode_steps: Episode length (default: the registration's).
        latent_steps: Range of steps a latent is held (the run's ``latent`` config).
        drive: The drive's fields (see :func:`_drive_kwargs`).
        actor: The policy that acts (None: ``prior`` with the drive acting).

    Raises:
        ValueError: An ``actor`` with a drive that is not in ``wrist_target`` mode.
    """
    kwargs = _drive_kwargs(prior.env_kwargs if env_kwargs is None else env_kwargs, drive)
    if actor is not None:
        if kwargs["external_drive"].get("mode") != "wrist_target":
            raise ValueError(f"labelling an actor's own states needs a wrist_target drive, got "
                             f"{kwargs['external_drive']}")  # fmt: skip
        kwargs["external_drive"] = {**kwargs["external_drive"], "share": 0.0}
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
                if actor is not None:
                    own = actor(obs[None], z[None])[0]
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
                  rounds: int = DEFAULT_ROUNDS) -> tuple[Path, dict[str, Any]]:  # fmt: skip
    """Distil the drive into the body prior ``source``; returns the new run folder and figures.

    Args:
        source: A body prior: run folder, shipped folder, checkpoint or ``"body"``.
        out: Root of the new run folder (``<name>_distilled-NNN``, never an existing one).
        episodes: Episodes to collect per round.
        epochs: Passes of each fit.
        noise: Std of the noise on the executed actions while collecting.
        seed: Seed of the episodes, latents, noise and fit.
        max_episode_steps: Episode length (default: the registration's).
        drive: ``ExternalDrive`` fields of the drive distilled, over :data:`DEFAULT_DRIVE`
            (None: the source's own ``wrist_target`` drive, else the default one).
        rounds: DAgger rounds after the first fit (0: the plain fit).

    Raises:
        ValueError: When ``source`` is not a body prior, or ``rounds`` > 0 with a drive not
            in ``wrist_target`` mode.
    """
    ckpt = resolve_checkpoint(source)
    model = load_checkpoint(ckpt)
    prior = FrozenPrior(model, source=ckpt)
    if prior.kind != "body":
        raise ValueError(f"{source}: distilling the external drive needs a body prior "
                         f"(BodyPrior-v0), got kind {prior.kind!r}")  # fmt: skip
    cfg = config_from_dict(dict(model.run_config), str(ckpt))
    distilled = _drive_kwargs(prior.env_kwargs, drive)["external_drive"]
    if rounds < 0 or (rounds > 0 and distilled.get("mode") != "wrist_target"):
        raise ValueError(f"rounds must be >= 0, and 0 unless the drive is a wrist_target one; "
                         f"got {rounds} with {distilled}")  # fmt: skip
    hold = (cfg.latent.steps_min, cfg.latent.steps_max)
    demos = [collect_driven(prior, episodes, seed, noise, prior.env_kwargs, max_episode_steps,
                            hold, drive)]  # fmt: skip
    fit = _fit(ckpt, demos, epochs, seed)
    model = fit.pop("model")
    history = [{"acting": "drive", "upright": demos[0].upright, **fit}]
    for k in range(1, rounds + 1):
        own = collect_driven(prior, episodes, seed + k * episodes, noise, prior.env_kwargs,
                             max_episode_steps, hold, drive,
                             FrozenPrior(model, source=ckpt))  # fmt: skip
        demos.append(own)
        fit = _fit(ckpt, demos, epochs, seed + k)
        model = fit.pop("model")
        history.append({"acting": f"round {k}", "upright": own.upright, **fit})
    kwargs = {**prior.env_kwargs, "external_drive": None}
    new = cfg.replace(name=f"{cfg.name}_distilled", env={"kwargs": kwargs})
    run_dir = new_run_dir(out, new.name)
    dump_config(new, run_dir / "config.yaml")
    model.run_config = config_to_dict(new)
    atomic_save(model, checkpoint_path(run_dir, model.num_timesteps))
    figures = {"source": str(ckpt), "drive": distilled, "noise": noise, "rounds": rounds,
               "episodes_per_round": episodes,
               "transitions": int(sum(len(d.inputs) for d in demos)),
               "teacher_upright": demos[0].upright, "history": history}  # fmt: skip
    return run_dir, figures


def _fit(ckpt: Path, demos: list[DrivenDemos], epochs: int, seed: int) -> dict[str, Any]:
    """The source checkpoint fitted to all ``demos`` (under ``"model"``) and the fit's losses."""
    model = load_checkpoint(ckpt)
    inputs = np.concatenate([d.inputs for d in demos])
    labels = np.concatenate([d.labels for d in demos])
    return {"model": model, **fit_clone(model, inputs, labels, None, epochs, seed)}
