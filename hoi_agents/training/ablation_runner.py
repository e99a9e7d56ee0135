"""The ablation runner shared by every kind: train each variant once, score it, write the tables.

What differs between kinds (the skill priors, the hand-object policy) is an
:class:`AblationKind`: how a run is trained and resumed, which checkpoint is scored, the
report, the table's columns and baseline rows. This module owns what they share:

* run reuse (:func:`train_variant`): run folders ``<runs_root>/<cfg.name>-NNN`` are never
  reused; a run of the same config whose newest checkpoint reached the budget is kept, one
  killed part-way resumes from its newest checkpoint, one killed before its first checkpoint
  is left alone and a new one starts;
* the scoring cache: a run whose scored checkpoint (path and mtime) is unchanged keeps the
  report an earlier call wrote;
* the result (:func:`run_ablation`): ``ablation_<kind>.json`` and ``ablation_<kind>.md``,
  rewritten atomically after every variant; variants scored by an earlier call on the same
  setup stay in them, in file order; entries whose run no longer matches its variant
  (preset or variant file edited since) are dropped;
* the baseline rows: one set per distinct env setting, from the first variant in that setting.
"""

from __future__ import annotations

import json
import re
from abc import ABC, abstractmethod
from collections.abc import Callable, Mapping, Sequence
from pathlib import Path
from typing import Any

from hoi_agents.training.ablations import Variant, load_variants, select_variants, variant_config
from hoi_agents.training.checkpoint import checkpoint_timesteps, list_checkpoints
from hoi_agents.training.config_files import load_config
from hoi_envs.util.io import write_json, write_text

Column = tuple[str, str, str]
"""A table column: (row key, header, format spec)."""
Log = Callable[[str], None]


class AblationKind(ABC):
    """How the runner trains, scores and tabulates the variants of one kind.

    Attributes:
        kind: ``hand``, ``body`` or ``hoi``: the variant file and the tables' names.
        title: What is ablated, for the table's heading (``"hand prior"``).
        columns: The columns of a variant's row, in table order.
        baseline_actors: The report's no-policy actors, one row each per env setting.
        baseline_note: The table's note on the baseline rows (markdown).
    """

    kind: str
    title: str
    columns: tuple[Column, ...]
    baseline_actors: tuple[str, ...]
    baseline_note: str

    @abstractmethod
    def setup(self) -> dict[str, Any]:
        """The scoring settings that, with the preset and the budget, identify a result."""

    @abstractmethod
    def new_run(self, cfg: Any, runs_root: Path, progress_bar: bool) -> Path:
        """Train ``cfg`` in a new run folder under ``runs_root``; return the folder."""

    @abstractmethod
    def resume(self, run_dir: Path, progress_bar: bool) -> None:
        """Continue ``run_dir`` from its newest checkpoint to its config's budget."""

    @abstractmethod
    def scored_checkpoint(self, run_dir: Path) -> Path:
        """The checkpoint of a finished run that :meth:`score` reads."""

    @abstractmethod
    def score(self, run_dir: Path) -> dict[str, Any]:
        """The report of a finished run (JSON-ready)."""

    @abstractmethod
    def row(self, report: dict[str, Any]) -> dict[str, Any]:
        """A variant's row (at least every :attr:`columns` key) from its report."""

    @abstractmethod
    def baseline_figures(self, report: dict[str, Any], actor: str) -> dict[str, Any]:
        """The row figures of one of :attr:`baseline_actors` in a report."""

    @abstractmethod
    def baseline_env(self, cfg: Any, report: dict[str, Any]) -> dict[str, Any]:
        """The env setting of a variant's baselines (JSON-ready; equal: the same baselines)."""

    @abstractmethod
    def scored_by(self, setup: dict[str, Any]) -> str:
        """How the runs were scored, ending the table's first sentence (markdown)."""


def _same_config(run_dir: Path, cfg: Any) -> bool:
    path = run_dir / "config.yaml"
    try:
        return path.is_file() and load_config(path) == cfg
    except ValueError:  # a config of another code version: not a run of ``cfg``
        return False


def variant_runs(runs_root: Path, cfg: Any) -> list[Path]:
    """Run directories ``<runs_root>/<cfg.name>-NNN`` trained with exactly ``cfg``, oldest first."""
    pattern = re.compile(rf"{re.escape(cfg.name)}-(\d+)")
    numbered = [
        (int(m.group(1)), p)
        for p in runs_root.glob(f"{cfg.name}-*")
        if (m := pattern.fullmatch(p.name))
    ]
    return [run_dir for _, run_dir in sorted(numbered) if _same_config(run_dir, cfg)]


def run_finished(run_dir: Path, total_steps: int) -> bool:
    """Whether the newest checkpoint of ``run_dir`` is at ``total_steps`` or later."""
    ckpts = list_checkpoints(run_dir)
    return bool(ckpts) and checkpoint_timesteps(ckpts[-1]) >= total_steps


def train_variant(
    cfg: Any, runs_root: Path, kind: AblationKind, progress_bar: bool = False
) -> tuple[Path, str]:
    """The finished run of ``cfg``: an earlier one, a resumed one, or a new one.

    Returns:
        ``(run_dir, action)`` with action ``"kept"``, ``"resumed"`` or ``"trained"``.
    """
    runs = variant_runs(runs_root, cfg)
    finished = [r for r in runs if run_finished(r, cfg.total_steps)]
    if finished:
        return finished[-1], "kept"
    partial = [r for r in runs if list_checkpoints(r)]
    if partial:
        kind.resume(partial[-1], progress_bar)
        return partial[-1], "resumed"
    return kind.new_run(cfg, runs_root, progress_bar), "trained"


def cell(value: Any, fmt: str) -> str:
    """A table cell: ``value`` formatted, ``–`` for None."""
    if value is None:
        return "–"
    return format(value, fmt)


def baseline_rows(
    kind: AblationKind, entries: Mapping[str, dict[str, Any]]
) -> list[dict[str, Any]]:
    """The baseline rows: one per actor and distinct env setting, in variant order.

    Each set comes from the report of the first variant in that setting.
    """
    rows, seen = [], set()
    for name, entry in entries.items():
        env_key = json.dumps(entry["env"], sort_keys=True)
        if env_key in seen:
            continue
        seen.add(env_key)
        for actor in kind.baseline_actors:
            figures = kind.baseline_figures(entry["report"], actor)
            rows.append(
                {
                    "name": f"{actor} [{name}]",
                    "actor": actor,
                    "source_variant": name,
                    "env": entry["env"],
                    **figures,
                }
            )
    return rows


def markdown_table(kind: AblationKind, result: dict[str, Any]) -> str:
    """The ablation table of :func:`run_ablation`'s result as markdown."""
    setup, columns = result["setup"], kind.columns
    lines = [
        f"# Ablation: {kind.title} ({setup['preset']}, {setup['steps']} steps per variant)",
        "",
        "Each variant is the preset with its overrides, trained for the same budget and "
        + kind.scored_by(setup),
        "",
        "| variant | " + " | ".join(h for _, h, _ in columns) + " |",
        "|---|" + "---:|" * len(columns),
    ]
    for name, entry in result["variants"].items():
        row = entry["row"]
        lines.append(f"| {name} | " + " | ".join(cell(row[k], f) for k, _, f in columns) + " |")
    for row in result["baselines"]:
        lines.append(
            f"| {row['name']} | " + " | ".join(cell(row.get(k), f) for k, _, f in columns) + " |"
        )
    lines += ["", kind.baseline_note, "", "Variants:", ""]
    for name, entry in result["variants"].items():
        lines.append(f"- `{name}` (`{entry['run_dir']}`): {entry['description']}")
    return "\n".join(lines) + "\n"


def _existing(path: Path, setup: dict[str, Any]) -> dict[str, Any]:
    """Variant entries of an earlier result at ``path`` with the same setup ({} if none).

    Raises:
        ValueError: ``path`` holds a result of another setup (it is not overwritten).
    """
    if not path.is_file():
        return {}
    try:
        old = json.loads(path.read_text(encoding="utf-8"))
    except json.JSONDecodeError as exc:
        raise ValueError(f"{path} is not an ablation result (invalid JSON: {exc})") from exc
    if old.get("setup") != setup:
        raise ValueError(
            f"{path} holds an ablation of another setup ({old.get('setup')}, this one: "
            f"{setup}); choose another --out to keep both"
        )
    return dict(old.get("variants") or {})


def _score(
    kind: AblationKind,
    variant: Variant,
    cfg: Any,
    run_dir: Path,
    cached: dict[str, Any] | None,
    out: Path,
) -> dict[str, Any]:
    """The result entry of one finished run; the cached report when its checkpoint is unchanged."""
    ckpt_path = kind.scored_checkpoint(run_dir)
    ckpt = {"path": str(ckpt_path), "mtime_ns": ckpt_path.stat().st_mtime_ns}
    try:
        shown = str(run_dir.relative_to(out))
    except ValueError:
        shown = str(run_dir)
    if cached and cached.get("run_dir") == shown and cached.get("scored_checkpoint") == ckpt:
        res = cached["report"]
    else:
        res = kind.score(run_dir)
    return {
        "description": variant.description,
        "overrides": variant.overrides,
        "run_dir": shown,
        "env": kind.baseline_env(cfg, res),
        "scored_checkpoint": ckpt,
        "row": kind.row(res),
        "report": res,
    }


def run_ablation(
    kind: AblationKind,
    base: Any,
    out: str | Path,
    steps: int,
    variants: Sequence[str] | None = None,
    progress_bar: bool = False,
    log: Log = print,
) -> dict[str, Any]:
    """Train and score the variants of ``kind`` on ``base``; write the tables; return the result.

    Args:
        kind: What is ablated and how it is trained and scored.
        base: The preset config the variants' overrides apply to.
        out: Output folder: ``<out>/ablation_<kind>.{json,md}`` and the runs in ``<out>/runs``.
        steps: Env steps per variant (the one budget).
        variants: Variant names (default: every variant of the kind's file, in file order).
        progress_bar: Show SB3's progress bar while training.
        log: Called with one line per variant.

    Raises:
        ValueError: A bad variant file, an unknown variant, a budget < 1, or an earlier result
            of another setup in ``out``.
    """
    if steps < 1:
        raise ValueError(f"need steps >= 1, got {steps}")
    every = load_variants(kind.kind)
    chosen = select_variants(every, variants)
    configs = {v.name: variant_config(base, v, steps) for v in every}  # all valid up front
    out = Path(out)
    runs_root = out / "runs"
    json_path, md_path = out / f"ablation_{kind.kind}.json", out / f"ablation_{kind.kind}.md"
    setup = {"preset": base.name, "steps": steps, **kind.setup()}
    entries = {
        name: entry
        for name, entry in _existing(json_path, setup).items()
        if name in configs and _same_config(out / entry["run_dir"], configs[name])
    }
    result: dict[str, Any] = {"kind": kind.kind, "setup": setup}
    order = [v.name for v in every]
    for variant in chosen:
        cfg = configs[variant.name]
        run_dir, action = train_variant(cfg, runs_root, kind, progress_bar)
        entries[variant.name] = _score(kind, variant, cfg, run_dir, entries.get(variant.name), out)
        row = entries[variant.name]["row"]
        log(
            f"{kind.kind} {variant.name}: {action} {run_dir}; "
            + ", ".join(f"{k} {cell(row[k], f)}" for k, _, f in kind.columns)
        )
        ranked = sorted(entries, key=lambda n: order.index(n) if n in order else len(order))
        result["variants"] = {n: entries[n] for n in ranked}
        result["baselines"] = baseline_rows(kind, result["variants"])
        write_json(json_path, result, indent=2)
        write_text(md_path, markdown_table(kind, result))
    return result
