"""The frozen body and hand priors as the HOI layer sees them.

The latent-action env needs, per prior: its latent size, the size of the observation it was
trained on (without the latent), the env it was trained in (``env_id``/``env_kwargs``, for the
PD semantics of its actions), its discriminator's feature size and transition length, the
deterministic action ``prior(obs, z)`` for batches, and the AMP style reward of its frozen
discriminator on transitions ``(φ^D(s), φ^D(s'))``. :func:`hoi_agents.load_prior` returns
exactly that; :class:`Prior` names the part the HOI layer relies on.
"""

from __future__ import annotations

from typing import Any, Protocol

import numpy as np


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
