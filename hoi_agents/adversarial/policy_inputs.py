"""Policy input layer of the skill priors: observation normalisation and the latent's entry.

The latent-wrapped env hands the policy ``[obs, z]``. :class:`LatentPolicyInput` is an SB3
features extractor that normalises ``obs`` with running statistics (stored as buffers, so
they travel with the policy's ``state_dict`` into checkpoints and frozen priors) and lets
``z`` enter either scaled or through a learned embedding. ``z`` itself is never normalised:
it is unit norm by construction.
"""

from __future__ import annotations

from collections.abc import Sequence

import torch as th
from gymnasium import spaces
from stable_baselines3.common.torch_layers import BaseFeaturesExtractor
from torch import nn

from hoi_agents.adversarial.discriminator import RunningNorm


class LatentPolicyInput(BaseFeaturesExtractor):
    """``[obs, z] -> [normalise(obs), scale·z or embed(z)]``.

    Args:
        observation_space: Flat Box of ``obs_dim + latent_dim`` values, ``z`` last.
        latent_dim: Size of ``z``.
        normalize_obs: Apply the running normaliser to ``obs`` (else identity).
        obs_clip: Clip of the normalised observation.
        latent_scale: Factor on ``z`` when there is no embedding.
        latent_embed: Hidden widths of the embedding: ReLU layers, the last width a tanh
            layer (empty: no embedding).
    """

    def __init__(
        self,
        observation_space: spaces.Box,
        latent_dim: int,
        normalize_obs: bool = True,
        obs_clip: float = 5.0,
        latent_scale: float = 1.0,
        latent_embed: Sequence[int] = (),
    ) -> None:
        total = int(observation_space.shape[0])
        if not 0 < latent_dim < total:
            raise ValueError(f"latent_dim {latent_dim} must lie in (0, {total})")
        obs_dim = total - int(latent_dim)
        widths = [int(w) for w in latent_embed]
        z_out = widths[-1] if widths else int(latent_dim)
        super().__init__(observation_space, features_dim=obs_dim + z_out)
        self.obs_dim = obs_dim
        self.latent_dim = int(latent_dim)
        self.normalize_obs = bool(normalize_obs)
        self.latent_scale = float(latent_scale)
        self.obs_norm = RunningNorm(obs_dim, clip=obs_clip)
        self.embed: nn.Module | None = None
        if widths:
            layers: list[nn.Module] = []
            width = self.latent_dim
            for i, w in enumerate(widths):
                layers += [nn.Linear(width, w), nn.Tanh() if i == len(widths) - 1 else nn.ReLU()]
                width = w
            self.embed = nn.Sequential(*layers)

    def update_obs_stats(self, obs: th.Tensor) -> None:
        """Merge a batch of ``[obs, z]`` rows (``z`` ignored) into the running statistics."""
        if self.normalize_obs:
            self.obs_norm.update(obs.reshape(-1, self.obs_dim + self.latent_dim)[:, : self.obs_dim])

    def forward(self, observations: th.Tensor) -> th.Tensor:
        """Features ``(n, features_dim)`` of ``[obs, z]`` rows."""
        obs, z = observations[..., : self.obs_dim], observations[..., self.obs_dim :]
        if self.normalize_obs:
            obs = self.obs_norm(obs)
        z = self.embed(z) if self.embed is not None else z * self.latent_scale
        return th.cat([obs, z], dim=-1)
