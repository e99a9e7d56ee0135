"""The frozen body and hand priors as the HOI layer sees them: one adapter, one place.

The latent-action env needs, per prior: its latent size, the size of the observation it was
trained on (without the latent), the env it was trained in (``env_id``/``env_kwargs``, for the
PD semantics of its actions), its discriminator's feature size and transition length, the
deterministic action ``prior(obs, z)`` for batches, and the AMP style reward of its frozen
discriminator on transitions ``(φ^D(s), φ^D(s'))``.

:func:`load_prior` returns exactly that. It uses ``hoi_agents.load_prior`` when the
installed package provides it, and otherwise wraps a checkpoint itself
(:class:`CheckpointPrior`): this is the only place that knows where priors come from.
"""

from __future__ import annotations

from pathlib import Path
from typing import Any, Protocol

import numpy as np
import torch as th

from hoi_agents.adversarial.style_rewards import style_reward

PRIOR_KINDS = ("body", "hand")


class Prior(Protocol):
    """What the HOI layer uses of a frozen skill prior."""

    latent_dim: int
    obs_dim: int
    env_id: str
    env_kwargs: dict[str, Any]
    disc_obs_dim: int
    history_len: int

    def __call__(self, obs: np.ndarray, z: np.ndarray) -> np.ndarray:
        """Deterministic actions ``(B, act_dim)`` for ``obs (B, obs_dim)``, ``z (B, dim)``."""
        ...

    def style_reward(self, transitions: np.ndarray) -> np.ndarray:
        """Style reward ``(B,)`` of transitions ``(B, (history_len + 1) * disc_obs_dim)``."""
        ...


class CheckpointPrior:
    """A prior checkpoint (:class:`~hoi_agents.adversarial.amp_ppo.AdversarialPPO`) frozen.

    Args:
        path: Checkpoint zip, run directory (newest checkpoint) or shipped prior folder.
        device: Torch device.
    """

    def __init__(self, path: str | Path, device: str = "cpu") -> None:
        from hoi_agents.training.checkpoint import (
            FrozenPrior,
            latest_checkpoint,
            load_checkpoint,
        )

        path = Path(path)
        if path.is_dir():
            shipped = path / "checkpoint.zip"
            path = shipped if shipped.is_file() else latest_checkpoint(path)
        model = load_checkpoint(path, device=device)
        self.path = path
        self._act = FrozenPrior(model)
        self.latent_dim = self._act.latent_dim
        self.obs_dim = self._act.obs_dim
        run = model.run_config or {}
        env = run.get("env", {})
        self.env_id = str(env.get("id", ""))
        self.env_kwargs = dict(env.get("kwargs", {}))
        self.disc_obs_dim = int(model.disc_obs_dim)
        self.history_len = int(model.adversarial.disc.history_len)
        self._disc = model.discriminator.eval()
        self._style_scale = float(model.adversarial.rewards.style_scale)
        self._device = model.device

    def __call__(self, obs: np.ndarray, z: np.ndarray) -> np.ndarray:
        """Deterministic actions for ``obs (B, obs_dim)`` and unnormalised ``z (B, dim)``."""
        return self._act(obs, z)

    @th.no_grad()
    def style_reward(self, transitions: np.ndarray) -> np.ndarray:
        """AMP style reward of ``transitions`` ``(B, (history_len + 1) * disc_obs_dim)``."""
        x = th.as_tensor(np.atleast_2d(np.asarray(transitions, np.float32)), device=self._device)
        logits = self._disc.disc_logits(x).cpu().numpy().reshape(-1)
        return style_reward(logits, self._style_scale)


def shipped_prior(kind: str) -> Path:
    """Folder or checkpoint of the shipped ``cpu`` prior of ``kind``."""
    from hoi_agents.training.pretrained import prior_path

    return prior_path(kind)


def load_prior(spec: str | Path, device: str = "cpu") -> Prior:
    """A frozen prior from ``"body"``/``"hand"`` (the shipped ones) or a checkpoint path.

    Raises:
        FileNotFoundError: No checkpoint at ``spec``.
        ValueError: ``spec`` is neither a prior kind nor an existing path.
    """
    import hoi_agents

    loader = getattr(hoi_agents, "load_prior", None)
    if loader is not None:
        return loader(spec)
    if str(spec) in PRIOR_KINDS:
        spec = shipped_prior(str(spec))
    path = Path(spec)
    if not path.exists():
        raise ValueError(
            f"prior {str(spec)!r} is neither one of {PRIOR_KINDS} nor an existing checkpoint "
            "file or run folder"
        )
    return CheckpointPrior(path, device=device)
