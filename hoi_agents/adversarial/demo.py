"""Demo (reference-motion) transitions for the discriminator: the protocol and an array source.

The adversarial trainer only needs ``sample(n, rng)`` returning ``(n, (history_len + 1) *
feat_dim)`` demo transitions ``(phi^D(s), phi^D(s'))``; the motion library provides the real
sampler (``hoi_envs.motion.demo_source``).
"""

from __future__ import annotations

from typing import Protocol, runtime_checkable

import numpy as np


@runtime_checkable
class DemoSource(Protocol):
    """Anything that samples demo transitions for the discriminator."""

    def sample(self, n: int, rng: np.random.Generator) -> np.ndarray:
        """``n`` demo transitions, shape ``(n, (history_len + 1) * feat_dim)``."""
        ...


class ArrayDemoSource:
    """Demo transitions held in memory, sampled uniformly or with per-row weights.

    Args:
        transitions: ``(N, D)`` array of demo transitions.
        weights: Optional non-negative ``(N,)`` sampling weights (normalised here).

    Raises:
        ValueError: On an empty or non-finite array, or weights of the wrong shape/sign.
    """

    def __init__(self, transitions: np.ndarray, weights: np.ndarray | None = None) -> None:
        x = np.asarray(transitions, dtype=np.float32)
        if x.ndim != 2 or x.shape[0] == 0:
            raise ValueError(f"transitions must be a non-empty (N, D) array, got {x.shape}")
        if not np.all(np.isfinite(x)):
            raise ValueError("transitions contain non-finite values")
        p = None
        if weights is not None:
            w = np.asarray(weights, dtype=float)
            if w.shape != (x.shape[0],) or np.any(w < 0) or w.sum() <= 0:
                raise ValueError(
                    f"weights must be non-negative with shape ({x.shape[0]},) and a positive "
                    f"sum, got shape {w.shape}"
                )
            p = w / w.sum()
        self.transitions = x
        self.p = p

    @property
    def dim(self) -> int:
        """Width ``D`` of one transition."""
        return int(self.transitions.shape[1])

    def sample(self, n: int, rng: np.random.Generator) -> np.ndarray:
        """``n`` rows drawn with replacement."""
        idx = rng.choice(self.transitions.shape[0], size=int(n), p=self.p)
        return self.transitions[idx]
