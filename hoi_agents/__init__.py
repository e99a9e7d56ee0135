"""SB3 extensions: AMP discriminator, ASE encoder, adversarial PPO, training and evaluation CLIs.

Public entry point for higher layers: :func:`load_prior` (``hoi_agents.load_prior("body")``),
imported lazily so ``import hoi_agents`` stays light.
"""

from __future__ import annotations

from typing import Any

__all__ = ["FrozenPrior", "load_prior"]


def __getattr__(name: str) -> Any:
    if name in __all__:
        from hoi_agents.training import prior

        return getattr(prior, name)
    raise AttributeError(f"module 'hoi_agents' has no attribute {name!r}")
