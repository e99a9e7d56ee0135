"""Extra policy-loss terms of ASE: the diversity objective and the action-bounds loss."""

from __future__ import annotations

import numpy as np
import torch as th
from stable_baselines3.common.policies import ActorCriticPolicy

from hoi_agents.adversarial.latents import sample_latents

#: Soft bound on the action mean of the bounds loss (ASE ``soft_bound``: 1).
ACTION_SOFT_BOUND = 1.0


def bounds_loss(mu: th.Tensor, bound: float = ACTION_SOFT_BOUND) -> th.Tensor:
    """ASE action-bounds loss ``E[Σ_a relu(μ_a − b)² + relu(−b − μ_a)²]`` of means ``(n, A)``."""
    high = th.clamp_min(mu - bound, 0.0).square()
    low = th.clamp_max(mu + bound, 0.0).square()
    return (high + low).sum(-1).mean()


def diversity_bonus(
    policy: ActorCriticPolicy,
    obs: th.Tensor,
    mu: th.Tensor,
    latent_dim: int,
    rng: np.random.Generator | None = None,
    alt_latents: np.ndarray | None = None,
) -> th.Tensor:
    """ASE diversity bonus per sample ``(n,)`` for observations ``obs`` (``z`` in the last dims).

    With an alternate latent ``z'`` drawn on the sphere (``sample_latents(n, latent_dim, rng)``,
    or ``alt_latents`` drawn so beforehand),
    ``bonus = mean_a((clip(μ(s,z)) − clip(μ(s,z')))²) / ((1 − z·z')/2 + 1e-5)``
    (ASE ``_diversity_loss``); ``mu`` is ``μ(s, z)`` from the PPO forward pass.

    NOTE: the gradient of the squared action difference is proportional to the difference
    itself, so a policy that ignores ``z`` sits at a stationary point of this objective:
    the bonus only grows once ``z`` moves the actions (see ``latent_scale``/``latent_embed``).
    """
    if (rng is None) == (alt_latents is None):
        raise ValueError("diversity_bonus needs exactly one of rng and alt_latents")
    if alt_latents is None:
        alt_latents = sample_latents(obs.shape[0], latent_dim, rng)
    elif alt_latents.shape != (obs.shape[0], latent_dim):
        raise ValueError(
            f"alt_latents has shape {alt_latents.shape}, expected {(obs.shape[0], latent_dim)}"
        )
    z = obs[:, -latent_dim:]
    z_new = th.as_tensor(alt_latents, dtype=obs.dtype)
    z_new = z_new.to(obs.device)
    mu_new = policy.get_distribution(th.cat([obs[:, :-latent_dim], z_new], -1)).distribution.mean
    a_diff = (th.clamp(mu, -1.0, 1.0) - th.clamp(mu_new, -1.0, 1.0)).square().mean(-1)
    z_diff = 0.5 - 0.5 * (z * z_new).sum(-1)
    return a_diff / (z_diff + 1e-5)
