"""Figures: metric bar charts from an evaluation's ``metrics.json``; learning curves.

Usage::

    python -m hoi_agents.cli.plots metrics OUT_DIR/metrics.json [--out metrics.png]
    python -m hoi_agents.cli.plots curves RUN_DIR          # -> RUN_DIR/learning_curves.png

The bar charts show one panel per metric column of the paper's Table 2 (approach phase,
then manipulation phase), one bar per table row (method), in the table's display units;
undefined values (``-`` in the table) are left out. The learning curves
(:func:`hoi_agents.training.curves.plot_learning_curves`) are also written by the training
loop at every checkpoint.
"""

from __future__ import annotations

import argparse
import json
import sys
from collections.abc import Sequence
from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt

from hoi_agents.training.curves import CURVES, plot_learning_curves
from hoi_envs.metrics.table import COLUMNS
from hoi_envs.util.cli import add_command, make_parser
from hoi_envs.util.io import atomic_path


def plot_metrics(metrics_json: str | Path, out: str | Path) -> Path:
    """Bar charts of every metric column for every row of an evaluation (PNG, atomic).

    Args:
        metrics_json: ``metrics.json`` written by :mod:`hoi_agents.cli.evaluate` (its
            ``"table"`` entry: ``{"units": ..., "rows": {method: {phase: {metric: v}}}}``).
        out: PNG path.

    Returns:
        The PNG path.

    Raises:
        ValueError: If the file has no table rows.
    """
    doc = json.loads(Path(metrics_json).read_text(encoding="utf-8"))
    table = doc.get("table", doc)
    rows = table.get("rows") or {}
    if not rows:
        raise ValueError(f"{metrics_json}: no table rows to plot")
    panels = [(phase, col) for phase, cols in COLUMNS.items() for col in cols]
    ncols = 6
    nrows = -(-len(panels) // ncols)
    fig, axes = plt.subplots(nrows, ncols, figsize=(2.4 * ncols, 2.6 * nrows), squeeze=False)
    methods = list(rows)
    colors = plt.rcParams["axes.prop_cycle"].by_key()["color"]
    for ax, (phase, col) in zip(axes.flat, panels):
        values = [rows[m].get(phase, {}).get(col.key) for m in methods]
        xs = [i for i, v in enumerate(values) if v is not None]
        ax.bar(xs, [values[i] for i in xs], color=[colors[i % len(colors)] for i in xs])
        ax.set_xticks(range(len(methods)), methods, rotation=30, ha="right", fontsize=7)
        prefix = "Appr." if phase == "approach" else "Manip."
        ax.set_title(f"{prefix} {col.label} [{col.unit}] {col.better}", fontsize=8)
        ax.tick_params(axis="y", labelsize=7)
        if not xs:
            ax.text(0.5, 0.5, "n/a", ha="center", va="center", transform=ax.transAxes)
    for ax in list(axes.flat)[len(panels) :]:
        ax.axis("off")
    fig.tight_layout()
    out = Path(out)
    with atomic_path(out) as tmp:
        fig.savefig(tmp, dpi=90)
    plt.close(fig)
    return out


def build_parser() -> argparse.ArgumentParser:
    """The parser of ``python -m hoi_agents.plots``."""
    p = make_parser("python -m hoi_agents.plots", __doc__)
    sub = p.add_subparsers(dest="what", required=True, help="what to plot")
    pm = add_command(sub, "metrics", "bar charts from metrics.json")
    pm.add_argument("metrics_json", type=Path, help="metrics.json of an evaluation")
    pm.add_argument("--out", type=Path, default=None, help="PNG (default: metrics.png beside it)")
    pc = add_command(sub, "curves", "learning curves of a training run")
    pc.add_argument("run_dir", type=Path, help="run directory (writes RUN_DIR/learning_curves.png)")
    return p


def run_curves(run_dir: str | Path) -> Sequence[tuple[str, tuple[str, ...]]]:
    """The curves a run's training loop plots: the HOI policy's for a HOI run, else the priors'."""
    from hoi_agents.hierarchical.trainer import HOI_CURVES, is_hoi_run

    return HOI_CURVES if is_hoi_run(run_dir) else CURVES


def main(argv: Sequence[str] | None = None) -> int:
    """CLI entry point; returns the exit code."""
    args = build_parser().parse_args(argv)
    if args.what == "metrics":
        out = plot_metrics(args.metrics_json, args.out or args.metrics_json.with_suffix(".png"))
    else:
        out = plot_learning_curves(args.run_dir, run_curves(args.run_dir))
    print(f"wrote {out}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
