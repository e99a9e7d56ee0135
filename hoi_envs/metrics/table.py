"""The evaluation table in the layout of the paper's Table 2 (markdown and JSON).

Rows are methods (e.g. ``"GT"``, ``"GOAL"``, ``"IMoS"``, ``"Ours"``, in the given order);
columns are the approach-phase metrics GD, FS, IV, ID, CR, grasp success and the
manipulation-phase metrics GD, FS, IV, ID, CR, TTR.

Inputs are in SI units as the metric functions return them (m, m^3, fractions); the table
converts to the display units of :data:`COLUMNS`: GD in cm, FS in %, IV in cm^3, ID in mm,
CR, success and TTR as ratios in [0, 1]. A missing or NaN value prints as ``-`` (e.g. TTR of
the kinematic baselines, which the paper does not define).
"""

from __future__ import annotations

import json
import math
from collections.abc import Mapping
from dataclasses import dataclass
from pathlib import Path
from typing import Final

from hoi_envs.util.io import write_text

PHASES: Final[tuple[str, ...]] = ("approach", "manipulation")


@dataclass(frozen=True)
class Column:
    """One metric column: input key, label, display unit, SI-to-unit scale, decimals, better."""

    key: str
    label: str
    unit: str
    scale: float
    decimals: int
    better: str


_COMMON: Final[tuple[Column, ...]] = (
    Column("gd", "GD", "cm", 100.0, 2, "↓"),
    Column("fs", "FS", "%", 100.0, 2, "↓"),
    Column("iv", "IV", "cm³", 1e6, 2, "↓"),
    Column("id", "ID", "mm", 1000.0, 2, "↓"),
    Column("cr", "CR", "ratio", 1.0, 3, "↑"),
)

COLUMNS: Final[dict[str, tuple[Column, ...]]] = {
    "approach": (*_COMMON, Column("success", "Success", "ratio", 1.0, 3, "↑")),
    "manipulation": (*_COMMON, Column("ttr", "TTR", "ratio", 1.0, 3, "↑")),
}
"""Columns per phase, in table order, with display units."""


def _validate(results: Mapping[str, Mapping[str, Mapping[str, float]]]) -> None:
    if not isinstance(results, Mapping) or not results:
        raise ValueError("results must be a non-empty {method: {phase: {metric: value}}} dict")
    for method, phases in results.items():
        if not isinstance(phases, Mapping):
            raise ValueError(f"results[{method!r}] must map phases to metric dicts")
        for phase, metrics in phases.items():
            if phase not in COLUMNS:
                raise ValueError(f"results[{method!r}] has phase {phase!r}; valid: {PHASES}")
            valid = [c.key for c in COLUMNS[phase]]
            unknown = sorted(set(metrics) - set(valid))
            if unknown:
                raise ValueError(
                    f"results[{method!r}][{phase!r}] has metrics {unknown}; valid: {valid}"
                )


def _scaled(value: float | None, column: Column) -> float | None:
    if value is None or math.isnan(float(value)):
        return None
    return float(value) * column.scale


def metrics_table_json(results: Mapping[str, Mapping[str, Mapping[str, float]]]) -> dict:
    """The table as a JSON-ready dict, values in display units.

    Args:
        results: ``{method: {phase: {metric: value_in_SI}}}``, phases ``"approach"`` /
            ``"manipulation"``, metric keys as in :data:`COLUMNS`.

    Returns:
        ``{"units": {phase: {metric: unit}}, "rows": {method: {phase: {metric: value}}}}``
        with missing values as None.

    Raises:
        ValueError: On unknown phases or metric keys.
    """
    _validate(results)
    units = {p: {c.key: c.unit for c in cols} for p, cols in COLUMNS.items()}
    rows = {
        method: {
            p: {c.key: _scaled(phases.get(p, {}).get(c.key), c) for c in cols}
            for p, cols in COLUMNS.items()
        }
        for method, phases in results.items()
    }
    return {"units": units, "rows": rows}


def metrics_table_markdown(results: Mapping[str, Mapping[str, Mapping[str, float]]]) -> str:
    """The table as markdown, one row per method, units in the header.

    Args:
        results: As for :func:`metrics_table_json`.

    Returns:
        Markdown text ending in a newline.
    """
    table = metrics_table_json(results)
    header = ["Method"]
    for phase, cols in COLUMNS.items():
        prefix = "Appr." if phase == "approach" else "Manip."
        header += [f"{prefix} {c.label} [{c.unit}] {c.better}" for c in cols]
    lines = ["| " + " | ".join(header) + " |", "|" + "---|" * len(header)]
    for method, phases in table["rows"].items():
        cells = [str(method)]
        for phase, cols in COLUMNS.items():
            for c in cols:
                v = phases[phase][c.key]
                cells.append("-" if v is None else f"{v:.{c.decimals}f}")
        lines.append("| " + " | ".join(cells) + " |")
    return "\n".join(lines) + "\n"


def write_metrics_table(
    results: Mapping[str, Mapping[str, Mapping[str, float]]],
    markdown_path: str | Path,
    json_path: str | Path | None = None,
) -> None:
    """Writes the markdown table and, if ``json_path`` is given, its JSON twin (atomically)."""
    write_text(markdown_path, metrics_table_markdown(results))
    if json_path is not None:
        text = json.dumps(metrics_table_json(results), indent=2, ensure_ascii=False)
        write_text(json_path, text + "\n")
