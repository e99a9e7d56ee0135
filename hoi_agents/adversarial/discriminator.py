"""AMP discriminator and ASE skill encoder sharing one MLP trunk, plus their losses.

Paper (§3 Implementation Details): "The discriminators and encoders share the first 3
linear layers with separate final layers." The discriminator head outputs one logit
``D_logit(x)``; the encoder head outputs ``q(x) ∈ S^(d-1)`` (unit norm, the mean direction
of a von Mises-Fisher distribution, as in ASE).

Input ``x`` is one discriminator transition: ``history_len + 1`` consecutive feature frames
``(φ^D(s_{t-H+1}), …, φ^D(s_t), φ^D(s_{t+1}))`` concatenated, oldest first (history 1 gives
the paper's ``(φ(s), φ(s'))``). An optional conditioning vector (the body encoder's targets
``t_b, t_h``: paper "q_b(z_b | φ_b(s), φ_b(s'), t_b, t_w)") enters the *encoder head only*,
so the discriminator never needs targets for demo motions.
"""

from __future__ import annotations

from collections.abc import Callable, Sequence

import numpy as np
import torch as th
import torch.nn.functional as nnf
from torch import nn


class RunningNorm(nn.Module):
    """Running mean/variance normaliser (Chan/Welford merge in float64), clipped output.

    The statistics are registered buffers, so they live in ``state_dict`` and are saved and
    restored with the module. ``forward`` never updates; call :meth:`update` explicitly.

    Args:
        dim: Feature dimension.
        clip: Normalised values are clipped to ``[-clip, clip]`` (ASE clamps at 5).
        eps: Added to the variance before the square root.
    """

    def __init__(self, dim: int, clip: float = 5.0, eps: float = 1e-5) -> None:
        super().__init__()
        self.clip = float(clip)
        self.eps = float(eps)
        self.register_buffer("mean", th.zeros(dim, dtype=th.float64))
        self.register_buffer("var", th.ones(dim, dtype=th.float64))
        self.register_buffer("count", th.zeros((), dtype=th.float64))

    @th.no_grad()
    def update(self, x: th.Tensor) -> None:
        """Merge the batch ``x`` (``(n, dim)``) into the running statistics."""
        x = x.detach().to(th.float64).reshape(-1, self.mean.numel())
        n = x.shape[0]
        if n == 0:
            return
        b_mean = x.mean(0)
        b_var = x.var(0, unbiased=False)
        total = self.count + n
        delta = b_mean - self.mean
        m2 = self.var * self.count + b_var * n + delta.square() * self.count * n / total
        self.mean.copy_(self.mean + delta * n / total)
        self.var.copy_(m2 / total)
        self.count.copy_(total)

    def forward(self, x: th.Tensor) -> th.Tensor:
        """Normalise ``x`` with the current statistics and clip."""
        mean = self.mean.to(x.dtype)
        std = th.sqrt(self.var + self.eps).to(x.dtype)
        return th.clamp((x - mean) / std, -self.clip, self.clip)


class DiscriminatorEncoder(nn.Module):
    """Shared-trunk AMP discriminator + ASE encoder.

    Args:
        transition_dim: Size of one transition, ``(history_len + 1) * feat_dim``.
        latent_dim: Size of the latent skill ``z`` the encoder predicts.
        hidden: Trunk widths (paper: 3 shared linear layers; ASE: 1024, 1024, 512).
        cond_dim: Size of the encoder's conditioning vector (0: none).
        norm_clip: Clip of the input normalisers.
        input_mask: ``(transition_dim,)`` booleans: the transition features the networks
            see (None: all). Raw transitions keep their full width; the mask is applied
            first. NOTE: not in the ``state_dict`` (checkpoints from before the mask must
            load); :class:`~hoi_agents.adversarial.amp_ppo.AdversarialPPO` saves it.
    """

    def __init__(
        self,
        transition_dim: int,
        latent_dim: int,
        hidden: Sequence[int] = (1024, 1024, 512),
        cond_dim: int = 0,
        norm_clip: float = 5.0,
        input_mask: th.Tensor | None = None,
    ) -> None:
        super().__init__()
        if not hidden:
            raise ValueError("hidden must name at least one trunk layer width")
        self.transition_dim = int(transition_dim)
        self.latent_dim = int(latent_dim)
        self.cond_dim = int(cond_dim)
        mask = th.ones(self.transition_dim, dtype=th.bool)
        if input_mask is not None:
            mask = th.as_tensor(input_mask, dtype=th.bool).reshape(-1)
            if mask.numel() != self.transition_dim or not bool(mask.any()):
                raise ValueError(
                    f"input_mask needs {self.transition_dim} booleans with at least one true, "
                    f"got {mask.numel()} with {int(mask.sum())} true"
                )
        self.register_buffer("input_mask", mask, persistent=False)
        self._all_inputs = bool(mask.all())
        self.input_dim = int(mask.sum())
        self.input_norm = RunningNorm(self.input_dim, clip=norm_clip)
        self.cond_norm = RunningNorm(self.cond_dim, clip=norm_clip) if self.cond_dim else None
        layers: list[nn.Module] = []
        width = self.input_dim
        for h in hidden:
            layers += [nn.Linear(width, int(h)), nn.ReLU()]
            width = int(h)
        self.trunk = nn.Sequential(*layers)
        self.disc_head = nn.Linear(width, 1)
        self.enc_head = nn.Linear(width + self.cond_dim, self.latent_dim)

    def trunk_weights(self) -> list[th.Tensor]:
        """Weight matrices of the shared trunk (for weight decay)."""
        return [m.weight for m in self.trunk if isinstance(m, nn.Linear)]

    def select(self, x: th.Tensor) -> th.Tensor:
        """The masked-in features of raw transitions ``(n, transition_dim)``."""
        return x if self._all_inputs else x[..., self.input_mask]

    def update_input_stats(self, x: th.Tensor) -> None:
        """Merge raw transitions into the running input statistics."""
        self.input_norm.update(self.select(x))

    def normalize(self, x: th.Tensor) -> th.Tensor:
        """Select and normalise raw transitions with the running input statistics."""
        return self.input_norm(self.select(x))

    def disc_logits_normalized(self, x_norm: th.Tensor) -> th.Tensor:
        """Discriminator logits ``(n,)`` of already-normalised transitions."""
        return self.disc_head(self.trunk(x_norm)).squeeze(-1)

    def disc_logits(self, x: th.Tensor) -> th.Tensor:
        """Discriminator logits ``(n,)`` of raw transitions ``(n, transition_dim)``."""
        return self.disc_logits_normalized(self.normalize(x))

    def encode(self, x: th.Tensor, cond: th.Tensor | None = None) -> th.Tensor:
        """Unit-norm encoder output ``q`` (``(n, latent_dim)``) of raw transitions."""
        h = self.trunk(self.normalize(x))
        if self.cond_dim:
            if cond is None:
                raise ValueError(f"encoder expects a conditioning vector of size {self.cond_dim}")
            h = th.cat([h, self.cond_norm(cond)], dim=-1)
        return nnf.normalize(self.enc_head(h), dim=-1)

    def forward(self, x: th.Tensor, cond: th.Tensor | None = None) -> tuple[th.Tensor, th.Tensor]:
        """Return ``(logits (n,), q (n, latent_dim))`` for raw transitions."""
        return self.disc_logits(x), self.encode(x, cond)


def gradient_penalty(logit_fn: Callable[[th.Tensor], th.Tensor], x: th.Tensor) -> th.Tensor:
    """Mean squared gradient norm ``E[||∇_x D_logit(x)||²]`` (differentiable).

    For a linear discriminator ``D_logit(x) = w·x + b`` the gradient is ``w`` everywhere,
    so the penalty is ``||w||²``.

    Args:
        logit_fn: Maps ``(n, d)`` inputs to ``(n,)`` logits.
        x: Points at which to evaluate the gradient (ASE: normalised demo samples).

    Returns:
        Scalar tensor.
    """
    x = x.detach().requires_grad_(True)
    logits = logit_fn(x)
    (grad,) = th.autograd.grad(logits.sum(), x, create_graph=True)
    return grad.square().sum(-1).mean()


def discriminator_loss(
    model: DiscriminatorEncoder,
    agent_x: th.Tensor,
    demo_x: th.Tensor,
    grad_penalty_weight: float,
    logit_reg_weight: float,
    weight_decay: float,
) -> tuple[th.Tensor, dict[str, float]]:
    """AMP/ASE discriminator loss on raw (unnormalised) transitions.

    ``L = ½[BCE(D(agent), 0) + BCE(D(demo), 1)] + w_gp·E_demo||∇D||²
    + w_logit·||W_head||² + w_wd·Σ||W||²`` (ASE ``_disc_loss``; weight decay explicit over
    the trunk and head weights, as ASE does).

    Returns:
        ``(loss, stats)`` with stats ``loss, bce, grad_penalty, logit_reg, weight_decay,
        agent_acc, demo_acc, agent_logit, demo_logit``.
    """
    agent_logits = model.disc_logits(agent_x)
    demo_norm = model.normalize(demo_x)
    demo_in = demo_norm.detach().requires_grad_(True)
    demo_logits = model.disc_logits_normalized(demo_in)
    bce = 0.5 * (
        nnf.binary_cross_entropy_with_logits(agent_logits, th.zeros_like(agent_logits))
        + nnf.binary_cross_entropy_with_logits(demo_logits, th.ones_like(demo_logits))
    )
    (grad,) = th.autograd.grad(demo_logits.sum(), demo_in, create_graph=True)
    gp = grad.square().sum(-1).mean()
    logit_reg = model.disc_head.weight.square().sum()
    wd = sum(w.square().sum() for w in model.trunk_weights()) + logit_reg
    loss = bce + grad_penalty_weight * gp + logit_reg_weight * logit_reg + weight_decay * wd
    stats = {
        "loss": float(loss.detach()),
        "bce": float(bce.detach()),
        "grad_penalty": float(gp.detach()),
        "logit_reg": float(logit_reg.detach()),
        "weight_decay": float(wd.detach()),
        "agent_acc": float((agent_logits < 0).float().mean()),
        "demo_acc": float((demo_logits > 0).float().mean()),
        "agent_logit": float(agent_logits.detach().mean()),
        "demo_logit": float(demo_logits.detach().mean()),
    }
    return loss, stats


def encoder_loss(q: th.Tensor, z: th.Tensor) -> th.Tensor:
    """Encoder loss ``-E[z·q]`` of a von Mises-Fisher encoder (ASE ``_enc_loss``), unit inputs."""
    return -(q * z).sum(-1).mean()


def demo_constant_mask(demo: np.ndarray, tol: float = 1e-6) -> np.ndarray:
    """``(D,)`` booleans: True for the features that vary in demo transitions ``(n, D)``.

    A feature whose range over the demos is ``<= tol·(1 + max|x|)`` is constant there.
    """
    demo = np.asarray(demo, np.float64)
    span = demo.max(0) - demo.min(0)
    return span > tol * (1.0 + np.abs(demo).max(0))
