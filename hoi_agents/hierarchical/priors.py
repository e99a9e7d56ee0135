"""The frozen body and hand priors as the HOI layer sees them: one adapter, one place.

The latent-action env needs, per prior: its latent size, the size of the observation it was
trained on (without the latent), the env it was trained in (``env_id``/``env_kwargs``, for the
PD semantics of its actions), its discriminator's feature size and transition length, the
deterministic action ``prior(obs, z)`` for batches, and the AMP style reward of its frozen
discriminator on transitions ``(φ^D(s), φ^D(s'))``. :func:`load_prior` returns exactly that
(:func:`hoi_agents.load_prior`); this module is the only place the HOI layer gets priors from.
"""

from __future__ import annotations

from pathlib import Path
from typing import Any, Protocol

import numpy as np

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


def shipped_prior(kind: str) -> Path:
    """Checkpoint of the shipped ``cpu`` prior of ``kind``."""
    from hoi_agents.training.pretrained import prior_path

    return prior_path(kind)


def load_prior(spec: str | Path) -> Prior:
    """A frozen prior from ``"body"``/``"hand"`` (the shipped ones) or a checkpoint path."""
    from hoi_agents import load_prior as load

    return load(spec)
