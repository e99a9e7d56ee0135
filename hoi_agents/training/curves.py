"""Learning curves of a run: ``<run_dir>/learning_curves.png`` from its log segments.

The training loop (:func:`hoi_agents.training.run_loop.learn`) redraws the figure at every
checkpoint; ``python -m hoi_agents.plots curves RUN_DIR`` draws it on demand.
"""

from __future__ import annotations

import csv
from collections.abc import Mapping, Sequence
from pathlib import Path
from typing import Any

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt

from hoi_envs.util.io import atomic_path

#: Curves plotted into ``learning_curves.png``: (title, logger keys).
CURVES = (
    ("task reward", ("reward/task",)),
    ("style reward", ("reward/style",)),
    ("encoder reward", ("reward/enc",)),
    ("total reward", ("reward/total",)),
    ("discriminator accuracy", ("disc/agent_acc", "disc/demo_acc")),
    ("encoder alignment E[z·q]", ("enc/alignment",)),
    ("diversity bonus", ("train/diversity_bonus",)),
    ("approx KL per update", ("train/approx_kl_update",)),
    ("episode length", ("rollout/ep_len_mean",)),
    ("teacher-action loss", ("train/drive_bc_loss",)),
)


def _read_progress(run_dir: Path) -> dict[str, list[tuple[float, float]]]:
    series: dict[str, list[tuple[float, float]]] = {}
    for csv_path in sorted((run_dir / "logs").glob("seg-*/progress.csv")):
        with open(csv_path, newline="", encoding="utf-8") as fh:
            for row in csv.DictReader(fh):
                x = row.get("time/total_timesteps") or ""
                if not x:
                    continue
                for key, value in row.items():
                    if key and value not in ("", None):
                        try:
                            series.setdefault(key, []).append((float(x), float(value)))
                        except ValueError:
                            continue
    return series


def curves_with_data(
    curves: Sequence[tuple[str, tuple[str, ...]]], series: Mapping[str, Sequence[Any]]
) -> list[tuple[str, tuple[str, ...]]]:
    """The panels of ``curves`` with at least one logged point; all of them when none has."""
    kept = [c for c in curves if any(series.get(key) for key in c[1])]
    return kept or list(curves)


def plot_learning_curves(
    run_dir: str | Path, curves: Sequence[tuple[str, tuple[str, ...]]] = CURVES
) -> Path:
    """Write ``<run_dir>/learning_curves.png`` from all log segments (atomic).

    Panels whose keys the logs lack (e.g. the teacher-action loss of a run without that term)
    are left out; with no data at all every panel is drawn, empty.
    """
    run_dir = Path(run_dir)
    series = _read_progress(run_dir)
    curves = curves_with_data(curves, series)
    rows = max(1, -(-len(curves) // 3))
    fig, axes = plt.subplots(rows, 3, figsize=(13, 3.4 * rows), squeeze=False)
    for ax, (title, keys) in zip(axes.flat, curves):
        for key in keys:
            points = sorted(series.get(key, []))
            if points:
                xs, ys = zip(*points)
                ax.plot(xs, ys, label=key)
        ax.set_title(title)
        ax.set_xlabel("env steps")
        if len(keys) > 1 and ax.get_lines():
            ax.legend(fontsize=8)
    for ax in axes.flat[len(curves) :]:
        ax.axis("off")
    fig.tight_layout()
    out = run_dir / "learning_curves.png"
    with atomic_path(out) as tmp:
        fig.savefig(tmp, dpi=80)
    plt.close(fig)
    return out
