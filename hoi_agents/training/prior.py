"""Frozen skill priors for higher layers: ``load_prior("hand" | "body" | PATH)``.

A frozen prior is the trained low-level policy as a function ``(obs, z) -> action`` plus
its frozen discriminator (style reward) and encoder, with everything needed to rebuild the
env it was trained in. It applies its own observation normalisation (stored in the policy
of checkpoints that have one) and projects ``z`` onto the unit sphere, so a high-level
policy can output unnormalised latents (paper §4.2).

Usage::

    from hoi_agents import load_prior
    prior = load_prior("body")                    # shipped cpu prior
    env = prior.make_env()                        # gym.make(prior.env_id, **prior.env_kwargs)
    obs, info = env.reset(seed=0)
    action = prior(obs[None], z[None])            # (1, act_dim)
    r = prior.style_reward(transitions)           # (n,) AMP style reward of (φ(s), φ(s'))
"""

from __future__ import annotations

from pathlib import Path
from typing import Any

import gymnasium as gym
import numpy as np
import torch as th

from hoi_agents.adversarial.amp_ppo import AdversarialPPO
from hoi_agents.adversarial.latents import normalize_latents
from hoi_agents.adversarial.style_rewards import style_reward
from hoi_agents.training import numpy_nets
from hoi_agents.training.checkpoint import (
    BEST_CHECKPOINT,
    CHECKPOINT_SUBDIR,
    latest_checkpoint,
    load_checkpoint,
)
from hoi_agents.training.pretrained import KINDS, PRETRAINED_DIR

#: Env of a checkpoint whose stored config names none (checkpoints of unit-test runs).
_FALLBACK_ENV_IDS = {"hand": "hoi_envs:HandPrior-v0", "body": "hoi_envs:BodyPrior-v0"}
#: Where a prior trained on a student's view of tracking episodes is used: the body prior's own
#: env, with the PD reference and starting states the student's view has.
_STUDENT_VIEWS = {
    "hoi_envs:BodyTracking-v0": (
        "hoi_envs:BodyPrior-v0", {"init_qpos": "library", "pd_reference": "standing"}
    ),
}
#: File name of the checkpoint inside a shipped prior folder.
SHIPPED_CHECKPOINT = "checkpoint.zip"


class FrozenPrior:
    """A trained skill prior: ``(obs, z) -> deterministic mean action`` plus its discriminator.

    Args:
        model: Loaded model.
        normalize_latent: Project ``z`` onto the unit sphere first (the HOI policy outputs
            unnormalised latents, paper §4.2).
        source: Path the model was loaded from (for messages).
        numpy_copies: Run the actor and discriminator through NumPy copies of their frozen
            weights (:mod:`hoi_agents.training.numpy_nets`; batch-1 calls ~10x faster than
            torch's modules); False, or a module they cannot copy, keeps the torch path.

    Attributes:
        latent_dim: Size of ``z``.
        obs_dim: Size of the env observation (without the latent).
        act_dim: Size of the action.
        env_id: Gymnasium id of the env the prior acts in: the one it was trained in, or
            for a body prior taught by a tracker (``BodyTracking-v0`` with ``action_mode:
            prior``) ``BodyPrior-v0`` with standing PD reference and library starts.
        env_kwargs: ``gym.make`` keyword arguments of that env.
        train_env_id: Gymnasium id of the env the prior was trained in.
        train_env_kwargs: Its ``gym.make`` keyword arguments.
        kind: ``"hand"`` or ``"body"`` (None when the config names neither).
        disc_obs_dim: Size of one discriminator feature frame ``φ^D(s)``.
        history_len: Frames before ``s'`` in a discriminator transition.
        transition_dim: ``(history_len + 1) * disc_obs_dim``.
        style_scale: Scale of the style reward the prior was trained with.
    """

    def __init__(
        self,
        model: AdversarialPPO,
        normalize_latent: bool = True,
        source: str | Path = "?",
        numpy_copies: bool = True,
    ) -> None:
        self.model = model
        self.policy = model.policy
        self.policy.set_training_mode(False)
        self.discriminator = model.discriminator.eval()
        for p in [*self.policy.parameters(), *self.discriminator.parameters()]:
            p.requires_grad_(False)
        cfg = model.adversarial
        self.latent_dim = int(cfg.latent.dim)
        self.obs_dim = int(model.observation_space.shape[0]) - self.latent_dim
        self.act_dim = int(model.action_space.shape[0])
        self.action_low = np.asarray(model.action_space.low, np.float32)
        self.action_high = np.asarray(model.action_space.high, np.float32)
        self.normalize_latent = normalize_latent
        self.device = model.device
        self.source = str(source)
        run = dict(getattr(model, "run_config", None) or {})
        env_cfg = dict(run.get("env") or {})
        self.kind: str | None = run.get("kind") if run.get("kind") in KINDS else None
        self.env_id = str(env_cfg.get("id") or _FALLBACK_ENV_IDS.get(self.kind or "", ""))
        self.env_kwargs: dict[str, Any] = dict(env_cfg.get("kwargs") or {})
        self.train_env_id, self.train_env_kwargs = self.env_id, dict(self.env_kwargs)
        if self.env_id in _STUDENT_VIEWS and self.env_kwargs.get("action_mode") == "prior":
            self.env_id, kwargs = _STUDENT_VIEWS[self.env_id]
            self.env_kwargs = dict(kwargs)
        self.disc_obs_dim = int(model.disc_obs_dim)
        self.history_len = int(cfg.disc.history_len)
        self.transition_dim = int(self.discriminator.transition_dim)
        self.cond_dim = int(cfg.disc.cond_dim)
        self.style_scale = float(cfg.rewards.style_scale)
        # NumPy copies of the frozen actor and discriminator; None keeps the torch path.
        self._np_actor: numpy_nets.Layer | None = None
        self._np_disc: numpy_nets.Layer | None = None
        if numpy_copies:
            try:
                actor = numpy_nets.actor_mean(self.policy)
                self._np_actor, self._np_disc = actor, numpy_nets.disc_logits(self.discriminator)
            except numpy_nets.UnsupportedModuleError:
                pass

    @property
    def uses_numpy_copies(self) -> bool:
        """Whether calls run through the NumPy copies (else through torch)."""
        return self._np_actor is not None

    def __repr__(self) -> str:
        return (
            f"FrozenPrior({self.source!r}, env_id={self.env_id!r}, obs_dim={self.obs_dim}, "
            f"latent_dim={self.latent_dim}, act_dim={self.act_dim})"
        )

    def make_env(self, **overrides: Any) -> gym.Env:
        """``gym.make(env_id, **env_kwargs, **overrides)``: the env the prior was trained in."""
        if not self.env_id:
            raise ValueError(f"{self.source}: the checkpoint's config names no env id")
        return gym.make(self.env_id, **{**self.env_kwargs, **overrides})

    def __call__(self, obs: np.ndarray, z: np.ndarray) -> np.ndarray:
        """Mean actions for ``obs`` ``(B, obs_dim)`` and ``z`` ``(B, latent_dim)`` (or unbatched).

        ``obs`` is the env observation without the latent; ``z`` need not be unit norm.
        Actions are clipped to the action space.
        """
        obs = np.asarray(obs, np.float32)
        z = np.asarray(z, np.float32)
        single = obs.ndim == 1
        obs, z = np.atleast_2d(obs), np.atleast_2d(z)
        if obs.shape[1:] != (self.obs_dim,) or z.shape[1:] != (self.latent_dim,):
            raise ValueError(
                f"expected obs (B, {self.obs_dim}) and z (B, {self.latent_dim}), got "
                f"{obs.shape} and {z.shape}"
            )
        if obs.shape[0] != z.shape[0]:
            raise ValueError(f"obs and z batch sizes differ: {obs.shape[0]} vs {z.shape[0]}")
        if self.normalize_latent:
            z = normalize_latents(z)
        x = np.concatenate([obs, z], axis=1)
        if self._np_actor is not None:
            actions = self._np_actor(x)
        else:
            with th.no_grad():
                actions = self.policy.get_distribution(th.as_tensor(x, device=self.device))
                actions = actions.mode().cpu().numpy()
        actions = np.clip(actions, self.action_low, self.action_high)
        return actions[0] if single else actions

    def _transitions(self, transitions: np.ndarray) -> np.ndarray:
        x = np.asarray(transitions, np.float32)
        if x.ndim == 3:  # (n, history_len + 1, disc_obs_dim)
            x = x.reshape(x.shape[0], -1)
        if x.ndim != 2 or x.shape[1] != self.transition_dim:
            raise ValueError(
                f"discriminator transitions must be (n, {self.transition_dim}) = (n, "
                f"(history_len {self.history_len} + 1) * disc_obs_dim {self.disc_obs_dim}) or "
                f"(n, {self.history_len + 1}, {self.disc_obs_dim}), got {np.shape(transitions)}"
            )
        return x

    def disc_logits(self, transitions: np.ndarray) -> np.ndarray:
        """Frozen discriminator logits ``(n,)`` of raw transitions ``(φ(s), φ(s'))``."""
        x = self._transitions(transitions)
        if self._np_disc is not None:
            return self._np_disc(x)
        with th.no_grad():
            return self.discriminator.disc_logits(th.as_tensor(x, device=self.device)).cpu().numpy()

    def style_reward(self, transitions: np.ndarray, scale: float | None = None) -> np.ndarray:
        """AMP style reward ``-log(1 - D)·scale`` ``(n,)`` of the frozen discriminator.

        Args:
            transitions: ``(n, (history_len + 1) * disc_obs_dim)`` raw feature frames,
                oldest first (the envs' ``info["disc_obs"]`` of consecutive states).
            scale: Reward scale (default: the one the prior was trained with).
        """
        scale = self.style_scale if scale is None else float(scale)
        return style_reward(self.disc_logits(transitions), scale)

    def encode(self, transitions: np.ndarray, cond: np.ndarray | None = None) -> np.ndarray:
        """Frozen encoder output ``q`` (unit rows, ``(n, latent_dim)``) of raw transitions."""
        x = th.as_tensor(self._transitions(transitions), device=self.device)
        c = None
        if self.cond_dim:
            if cond is None:
                raise ValueError(f"this encoder needs cond of shape (n, {self.cond_dim})")
            c = th.as_tensor(np.asarray(cond, np.float32), device=self.device)
        with th.no_grad():
            return self.discriminator.encode(x, c).cpu().numpy()


def resolve_checkpoint(spec: str | Path) -> Path:
    """Checkpoint file of a prior spec: ``"hand"``/``"body"`` (shipped), a zip, or a folder.

    A folder is a shipped prior folder (``checkpoint.zip`` inside) or a run directory (its
    kept-best checkpoint if it has one, else its newest). A relative path that names nothing
    from the working directory is looked up in the shipped priors' folder
    (:data:`PRETRAINED_DIR`), e.g. ``hoi_cpu/priors/body.zip``, the body prior the shipped
    hand-object policy was trained with.

    Raises:
        FileNotFoundError: Nothing loadable at ``spec``.
    """
    if str(spec) in KINDS:
        path = PRETRAINED_DIR / f"{spec}_cpu" / SHIPPED_CHECKPOINT
        if not path.is_file():
            raise FileNotFoundError(f"no shipped {spec} prior at {path}")
        return path
    path = Path(spec)
    if not path.exists() and not path.is_absolute() and (PRETRAINED_DIR / path).exists():
        path = PRETRAINED_DIR / path
    if path.is_file():
        return path
    if path.is_dir():
        if (path / SHIPPED_CHECKPOINT).is_file():
            return path / SHIPPED_CHECKPOINT
        if (path / CHECKPOINT_SUBDIR / BEST_CHECKPOINT).is_file():
            return path / CHECKPOINT_SUBDIR / BEST_CHECKPOINT
        return latest_checkpoint(path)
    raise FileNotFoundError(
        f"prior {str(spec)!r} is neither 'hand'/'body', a checkpoint file, a shipped prior "
        f"folder (with {SHIPPED_CHECKPOINT}) nor a run directory (looked in the working "
        f"directory and in {PRETRAINED_DIR})"
    )


def load_prior(spec: str | Path, device: str = "cpu", numpy_copies: bool = True) -> FrozenPrior:
    """Load a frozen skill prior.

    Args:
        spec: ``"hand"`` or ``"body"`` (the shipped cpu priors), a checkpoint zip, a shipped
            prior folder, or a run directory (kept-best checkpoint, else the newest).
        device: Torch device.
        numpy_copies: See :class:`FrozenPrior` (False: torch throughout).
    """
    path = resolve_checkpoint(spec)
    model = load_checkpoint(path, device=device)
    return FrozenPrior(model, source=path, numpy_copies=numpy_copies)
