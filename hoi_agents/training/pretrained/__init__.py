"""Skill priors trained with the ``cpu`` presets on a 2-core CPU machine, shipped in the repo.

Each folder (``hand_cpu/``, ``body_cpu/``) holds the final checkpoint (policy,
discriminator/encoder, optimisers, normalisers, resolved config), the run's ``config.yaml``,
its learning curves and the measured :mod:`hoi_agents.cli.report` figures
(``report.json``). They were produced by ``make train-hand`` / ``make train-body`` (see
``README.md`` in this folder for the exact commands and what they show).

Usage::

    from hoi_agents import load_prior
    hand = load_prior("hand")     # callable (obs, z) -> action; see hoi_agents.training.prior
"""

from __future__ import annotations

from pathlib import Path

from hoi_agents.training.config import KINDS

PRETRAINED_DIR = Path(__file__).resolve().parent


def prior_path(kind: str) -> Path:
    """Checkpoint file of the shipped ``cpu`` prior of ``kind`` (``"hand"`` or ``"body"``).

    Raises:
        ValueError: Unknown kind.
        FileNotFoundError: The checkpoint is missing from this installation.
    """
    if kind not in KINDS:
        raise ValueError(f"kind must be one of {KINDS}, got {kind!r}")
    path = PRETRAINED_DIR / f"{kind}_cpu" / "checkpoint.zip"
    if not path.exists():
        raise FileNotFoundError(f"no shipped {kind} prior at {path}")
    return path
