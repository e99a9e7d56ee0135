"""Reward transforms of the skill priors (pure numpy functions).

Paper Eq. 2 (after ASE): ``r_t = -log(1 - D(φ(s), φ(s'))) + β·max(0, z·q(φ(s), φ(s')))``,
mixed with an optional task reward.
"""

from __future__ import annotations

import numpy as np

#: Lower clamp of ``1 - D`` inside the log (AMP/ASE use 1e-4): caps the style reward.
STYLE_EPS = 1e-4


def style_reward(logits: np.ndarray, scale: float = 2.0, eps: float = STYLE_EPS) -> np.ndarray:
    """AMP style reward ``r = -log(max(1 - D, eps)) * scale`` with ``D = sigmoid(logit)``.

    Derivation (numerically stable form): ``1 - sigmoid(l) = sigmoid(-l)`` and
    ``-log(sigmoid(-l)) = log(1 + e^l) = softplus(l)``, so
    ``-log(max(1 - D, eps)) = min(softplus(l), -log(eps))``. ``D = 0.5`` (``l = 0``) gives
    ``log 2``; ``D → 1`` saturates at ``-log(eps) ≈ 9.21``; ``D → 0`` gives ``→ 0``.
    The default scale 2 is ASE's ``disc_reward_scale``.

    Args:
        logits: Discriminator logits, any shape.
        scale: Multiplier of the reward.
        eps: Lower clamp of ``1 - D``.

    Returns:
        Rewards, same shape as ``logits``, float32, in ``[0, -log(eps)·scale]``.
    """
    logits = np.asarray(logits, dtype=np.float64)
    softplus = np.logaddexp(0.0, logits)
    return (np.minimum(softplus, -np.log(eps)) * scale).astype(np.float32)


def encoder_reward(z: np.ndarray, q: np.ndarray, scale: float = 1.0) -> np.ndarray:
    """ASE skill-discovery reward ``max(0, z·q) * scale`` (paper Eq. 2).

    ``log q(z|s,s')`` of a von Mises-Fisher encoder with mean ``q`` is ``κ z·q`` plus a
    constant; ASE keeps the non-negative part. The default scale 1 is ASE's
    ``enc_reward_scale``.

    Args:
        z: Latents, ``(..., dim)``, unit norm.
        q: Encoder outputs, ``(..., dim)``, unit norm.
        scale: Multiplier of the reward.

    Returns:
        Rewards, shape ``(...)``, float32, in ``[0, scale]``.
    """
    z = np.asarray(z, dtype=np.float64)
    q = np.asarray(q, dtype=np.float64)
    if z.shape != q.shape:
        raise ValueError(f"z and q shapes differ: {z.shape} vs {q.shape}")
    return (np.maximum(0.0, np.sum(z * q, axis=-1)) * scale).astype(np.float32)


def mix_rewards(
    task: np.ndarray,
    style: np.ndarray,
    enc: np.ndarray,
    w_task: float,
    w_style: float,
    w_enc: float,
) -> np.ndarray:
    """Total reward ``w_task·task + w_style·style + w_enc·enc`` (same shapes, float32).

    ASE's defaults are ``w_task=0, w_style=0.5, w_enc=0.5`` (``task_reward_w``,
    ``disc_reward_w``, ``enc_reward_w``).
    """
    task = np.asarray(task, dtype=np.float64)
    style = np.asarray(style, dtype=np.float64)
    enc = np.asarray(enc, dtype=np.float64)
    return (w_task * task + w_style * style + w_enc * enc).astype(np.float32)
