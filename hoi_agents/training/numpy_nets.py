"""NumPy copies of a frozen prior's networks, for fast small-batch inference.

A hand-object step decodes both priors and scores both discriminators one env at a time
(batch 1), twice per decision. At batch 1 torch's per-module dispatch dominates: the body
policy's three linear layers took ~550 us per call through
``ActorCriticPolicy.get_distribution`` against ~40 us as NumPy matrix products (measured
on the 2-core machine). The frozen weights are copied once, at load, into float32 arrays;
the forward passes below repeat the torch modules' arithmetic (same order of operations,
float32 throughout) and agree with them to float32 rounding (tests pin 1e-5).

Only the module types the priors use are supported (``Linear``, ``Tanh``, ``ReLU`` in
``Sequential`` stacks, :class:`~hoi_agents.adversarial.discriminator.RunningNorm`,
:class:`~hoi_agents.adversarial.policy_inputs.LatentPolicyInput`); anything else raises
:class:`UnsupportedModuleError` and the caller keeps the torch path.
"""

from __future__ import annotations

from collections.abc import Callable

import numpy as np
import torch as th
from torch import nn

from hoi_agents.adversarial.discriminator import DiscriminatorEncoder, RunningNorm
from hoi_agents.adversarial.policy_inputs import LatentPolicyInput

Array = np.ndarray
Layer = Callable[[Array], Array]


class UnsupportedModuleError(TypeError):
    """A module the NumPy copy cannot reproduce (the torch path stays in use)."""


def _f32(t: th.Tensor) -> Array:
    return t.detach().cpu().numpy().astype(np.float32, copy=True)


def _linear(m: nn.Linear) -> Layer:
    w, b = np.ascontiguousarray(_f32(m.weight).T), None if m.bias is None else _f32(m.bias)
    if b is None:
        return lambda x: x @ w
    return lambda x: x @ w + b


def sequential(module: nn.Module) -> Layer:
    """The forward pass of a ``Linear``/``Tanh``/``ReLU`` stack (or one ``Linear``)."""
    mods = list(module) if isinstance(module, nn.Sequential) else [module]
    layers: list[Layer] = []
    for m in mods:
        if isinstance(m, nn.Linear):
            layers.append(_linear(m))
        elif isinstance(m, nn.Tanh):
            layers.append(np.tanh)
        elif isinstance(m, nn.ReLU):
            layers.append(lambda x: np.maximum(x, np.float32(0.0)))
        else:
            raise UnsupportedModuleError(f"no NumPy copy of {type(m).__name__}")

    def forward(x: Array) -> Array:
        for layer in layers:
            x = layer(x)
        return x

    return forward


def running_norm(norm: RunningNorm) -> Layer:
    """``clip((x - mean) / sqrt(var + eps))`` with the normaliser's frozen statistics."""
    mean = _f32(norm.mean)
    std = np.sqrt(norm.var.detach().cpu().numpy() + norm.eps).astype(np.float32)
    clip = np.float32(norm.clip)
    return lambda x: np.clip((x - mean) / std, -clip, clip)


def actor_mean(policy: nn.Module) -> Layer:
    """Mean action of an SB3 Gaussian ``ActorCriticPolicy`` over ``[obs, z]`` rows.

    Features from the policy's actor features extractor (a
    :class:`~hoi_agents.adversarial.policy_inputs.LatentPolicyInput`), then the actor MLP and
    the action head: SB3's ``get_distribution(x).mode()``.
    """
    ext = getattr(policy, "pi_features_extractor", None) or policy.features_extractor
    if not isinstance(ext, LatentPolicyInput):
        raise UnsupportedModuleError(f"no NumPy copy of {type(ext).__name__}")
    n_obs = ext.obs_dim
    norm = running_norm(ext.obs_norm) if ext.normalize_obs else (lambda x: x)
    embed = sequential(ext.embed) if ext.embed is not None else None
    scale = np.float32(ext.latent_scale)
    net = sequential(policy.mlp_extractor.policy_net)
    head = sequential(policy.action_net)

    def forward(x: Array) -> Array:
        obs, z = x[:, :n_obs], x[:, n_obs:]
        z = embed(z) if embed is not None else z * scale
        return head(net(np.concatenate([norm(obs), z], axis=1)))

    return forward


def disc_logits(disc: DiscriminatorEncoder) -> Layer:
    """Discriminator logits ``(n,)`` of raw transitions (mask, normalise, trunk, head)."""
    mask = disc.input_mask.detach().cpu().numpy()
    select = (lambda x: x) if bool(mask.all()) else (lambda x: x[:, mask])
    norm = running_norm(disc.input_norm)
    trunk, head = sequential(disc.trunk), sequential(disc.disc_head)
    return lambda x: head(trunk(norm(select(x))))[:, 0]
