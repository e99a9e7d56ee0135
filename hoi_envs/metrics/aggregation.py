"""Per-phase metric keys and their means over motions (the rows of the metrics table)."""

from __future__ import annotations

import warnings
from collections.abc import Mapping, Sequence
from typing import Any, Final

import numpy as np

APPROACH_METRICS: Final[tuple[str, ...]] = ("gd", "fs", "iv", "id", "cr", "success")
"""Metric keys of the approach phase (:data:`hoi_envs.metrics.table.COLUMNS`)."""

MANIPULATION_METRICS: Final[tuple[str, ...]] = ("gd", "fs", "iv", "id", "cr", "ttr")
"""Metric keys of the manipulation phase."""

PHASE_METRICS: Final[dict[str, tuple[str, ...]]] = {
    "approach": APPROACH_METRICS,
    "manipulation": MANIPULATION_METRICS,
}
"""The metric keys of each phase, in table order."""


def nan_metrics(keys: Sequence[str]) -> dict[str, float]:
    """``{key: NaN}``: every metric undefined."""
    return {k: float("nan") for k in keys}


def aggregate(results: Sequence[Mapping[str, Any]]) -> dict[str, Any]:
    """Mean of each metric over motions, ignoring NaN (undefined) values.

    Returns:
        ``{"approach": {...}, "manipulation": {...}, "n_motions": n}``; a metric that is
        undefined for every motion stays NaN.
    """
    out: dict[str, Any] = {"n_motions": len(results)}
    for phase, keys in PHASE_METRICS.items():
        means = {}
        for k in keys:
            vals = np.array([r[phase][k] for r in results], dtype=float)
            with warnings.catch_warnings():
                warnings.simplefilter("ignore", RuntimeWarning)
                means[k] = float(np.nanmean(vals)) if vals.size else float("nan")
        out[phase] = means
    return out


def table_row(summary: Mapping[str, Any]) -> dict[str, dict[str, float]]:
    """The ``{phase: {metric: value}}`` row of an aggregate for the metrics table writer."""
    return {phase: {k: summary[phase][k] for k in keys} for phase, keys in PHASE_METRICS.items()}
