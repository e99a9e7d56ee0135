"""Ablation table of a skill prior: each variant of a preset trained on one budget, then scored.

Every variant (``hoi_agents/training/presets/ablations/<kind>.yaml``: a name, a one-line
description and its preset overrides) is trained from the preset (``--preset``, default
``cpu``) for the same ``--steps``, then scored by the prior report
(:func:`hoi_agents.cli.report.report`: the run's kept-best checkpoint, or its newest with
``--latest``). The zero- and random-action baselines of the report come once per distinct
env setting. Output::

    <out>/runs/<preset>_<variant>-NNN/     one training run per variant (new_run_dir: never reused)
    <out>/ablation_<kind>.json             per variant: description, overrides, run, full report
    <out>/ablation_<kind>.md               the table: one row per variant, then the baselines

Resumable: a variant whose run (same config, same budget) finished is not retrained and,
when its checkpoint is unchanged, not re-scored; a run killed part-way resumes from its
newest checkpoint; a run killed before its first checkpoint is left alone and a new one
starts. The tables are rewritten (atomically) after every variant, and variants scored by
an earlier call on the same setup stay in them.

Usage::

    python -m hoi_agents.ablate {hand,body} [--steps N] [--out DIR] [--variants a,b,...]
        [--episodes N] [--preset LEVEL_OR_YAML] [--latest]
"""

from __future__ import annotations

import argparse
import json
import re
import sys
from collections.abc import Callable, Sequence
from pathlib import Path
from typing import Any

import torch as th

from hoi_agents.cli.report import report
from hoi_agents.cli.train import load_kind_config, resume_training, run_training
from hoi_agents.training.ablations import (
    Variant,
    load_variants,
    select_variants,
    variant_config,
)
from hoi_agents.training.checkpoint import (
    checkpoint_timesteps,
    latest_checkpoint,
    list_checkpoints,
)
from hoi_agents.training.config import KINDS, RunConfig, load_config
from hoi_agents.training.prior import resolve_checkpoint
from hoi_envs.util.cli import make_parser
from hoi_envs.util.io import write_json, write_text

DEFAULT_STEPS = 300_000
"""Env steps per variant: ~300 PPO updates of the cpu presets, minutes per variant on 2
cores. Short runs rank the fixes by how fast they learn, not by where they end up."""
BASELINES = ("zero_action", "random_action")
"""The report's do-nothing baselines, one pair of rows per distinct env setting."""
#: Table columns per kind: (report key, header, format). ``steps``, ``samples_per_s`` and
#: ``approx_kl`` come from the run, the others from the report's figures of one actor.
COLUMNS: dict[str, tuple[tuple[str, str, str], ...]] = {
    "body": (
        ("upright_share", "upright share", ".2f"),
        ("mean_episode_steps", "mean episode steps", ".0f"),
        ("root_target_reduction", "root target reduction", ".2f"),
        ("wrist_target_reduction", "wrist target reduction", ".2f"),
        ("alignment", "alignment", ".3f"),
        ("z_sensitivity_sigma", "z-sensitivity (σ)", ".2f"),
    ),
    "hand": (
        ("alignment", "alignment", ".3f"),
        ("z_sensitivity_sigma", "z-sensitivity (σ)", ".2f"),
        ("fingertip_spread_cm", "fingertip spread, 16 z (cm)", ".2f"),
        ("demo_pose_distance_cm", "demo-pose distance (cm)", ".2f"),
    ),
}
RUN_COLUMNS = (
    ("steps", "steps", "d"),
    ("samples_per_s", "samples/s", ".0f"),
    ("approx_kl", "approx KL (last 10 %)", ".3f"),
)
Log = Callable[[str], None]


def _same_config(run_dir: Path, cfg: RunConfig) -> bool:
    path = run_dir / "config.yaml"
    try:
        return path.is_file() and load_config(path) == cfg
    except ValueError:  # a config of another code version: not a run of ``cfg``
        return False


def variant_runs(runs_root: Path, cfg: RunConfig) -> list[Path]:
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


def train_variant(cfg: RunConfig, runs_root: Path, progress_bar: bool = False) -> tuple[Path, str]:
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
        resume_training(partial[-1], progress_bar=progress_bar)
        return partial[-1], "resumed"
    _, run_dir = run_training(cfg, runs_root, progress_bar=progress_bar)
    return run_dir, "trained"


def _scored_checkpoint(run_dir: Path, latest: bool) -> dict[str, Any]:
    ckpt = latest_checkpoint(run_dir) if latest else resolve_checkpoint(run_dir)
    return {"path": str(ckpt), "mtime_ns": ckpt.stat().st_mtime_ns}


def headline(kind: str, figures: dict[str, Any]) -> dict[str, Any]:
    """The table's figures of one actor (``report[actor]``); missing ones are None."""
    return {key: figures.get(key) for key, _, _ in COLUMNS[kind]}


def variant_row(kind: str, res: dict[str, Any]) -> dict[str, Any]:
    """Headline figures of the trained prior plus steps, samples/s and final approx KL."""
    training = res.get("training") or {}
    return {
        **headline(kind, res["prior"]),
        "steps": res.get("num_timesteps"),
        "samples_per_s": training.get("samples_per_s"),
        "approx_kl": training.get("train/approx_kl_update_last10pct"),
    }


def baseline_rows(kind: str, entries: dict[str, dict[str, Any]]) -> list[dict[str, Any]]:
    """Zero/random-action rows: one pair per distinct env (id and kwargs), in variant order.

    Each pair comes from the first variant trained in that env (its encoder scores the
    baselines' alignment).
    """
    rows, seen = [], set()
    for name, entry in entries.items():
        env_key = json.dumps(entry["env"], sort_keys=True)
        if env_key in seen:
            continue
        seen.add(env_key)
        for actor in BASELINES:
            figures = headline(kind, entry["report"][actor])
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


def _cell(value: Any, fmt: str) -> str:
    if value is None:
        return "–"
    return format(value, fmt)


def markdown_table(result: dict[str, Any]) -> str:
    """The ablation table of :func:`ablate`'s result as markdown."""
    kind, setup = result["kind"], result["setup"]
    columns = (*COLUMNS[kind], *RUN_COLUMNS)
    scored = "newest" if setup["latest"] else "kept-best"
    lines = [
        f"# Ablation: {kind} prior ({setup['preset']}, {setup['steps']} steps per variant)",
        "",
        f"Each variant is the preset with its overrides, trained for the same budget and scored "
        f"by `python -m hoi_agents.report` on its {scored} checkpoint"
        + (f" (`--episodes {setup['episodes']}`)." if setup["episodes"] else "."),
        "",
        "| variant | " + " | ".join(h for _, h, _ in columns) + " |",
        "|---|" + "---:|" * len(columns),
    ]
    for name, entry in result["variants"].items():
        row = entry["row"]
        lines.append(f"| {name} | " + " | ".join(_cell(row[k], f) for k, _, f in columns) + " |")
    for row in result["baselines"]:
        lines.append(
            f"| {row['name']} | " + " | ".join(_cell(row.get(k), f) for k, _, f in columns) + " |"
        )
    lines += [
        "",
        "`zero_action [V]` / `random_action [V]`: the report's baselines in the env of variant "
        "V (one pair per distinct env setting); their alignment is scored by V's encoder.",
        "",
        "Variants:",
        "",
    ]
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


def ablate(
    kind: str,
    out: str | Path,
    steps: int = DEFAULT_STEPS,
    variants: Sequence[str] | None = None,
    episodes: int | None = None,
    preset: str = "cpu",
    latest: bool = False,
    progress_bar: bool = False,
    log: Log = print,
) -> dict[str, Any]:
    """Train and score the variants; write ``<out>/ablation_<kind>.{json,md}``; return the result.

    Args:
        kind: ``"hand"`` or ``"body"``.
        out: Output folder; runs go to ``<out>/runs``.
        steps: Env steps per variant (the one budget).
        variants: Variant names (default: every variant of the kind's file, in file order).
        episodes: Report episodes (hand: latents, body: 10 s episodes; None: the report's
            defaults, 32 and 20).
        preset: Preset level, name or YAML file the overrides apply to.
        latest: Score each run's newest checkpoint instead of its kept-best one.
        progress_bar: Show SB3's progress bar while training.
        log: Called with one line per variant.

    Raises:
        ValueError: Unknown kind, preset or variant, a bad variant file, a budget < 1, or an
            earlier result of another setup in ``out``.
    """
    if kind not in KINDS:
        raise ValueError(f"kind must be one of {', '.join(KINDS)}, got {kind!r}")
    if steps < 1 or (episodes is not None and episodes < 1):
        raise ValueError(f"need steps >= 1 and episodes >= 1, got {steps} and {episodes}")
    base = load_kind_config(kind, preset)
    every = load_variants(kind)
    chosen = select_variants(every, variants)
    configs = {v.name: variant_config(base, v, steps) for v in every}  # all valid up front
    out = Path(out)
    runs_root = out / "runs"
    json_path, md_path = out / f"ablation_{kind}.json", out / f"ablation_{kind}.md"
    setup = {"preset": base.name, "steps": steps, "episodes": episodes, "latest": latest}
    # Earlier entries whose run no longer matches its variant (preset or variant file
    # edited since) are dropped, not shown beside runs of the current settings.
    entries = {
        name: entry
        for name, entry in _existing(json_path, setup).items()
        if name in configs and _same_config(out / entry["run_dir"], configs[name])
    }
    result: dict[str, Any] = {"kind": kind, "setup": setup}
    order = [v.name for v in every]
    for variant in chosen:
        cfg = configs[variant.name]
        run_dir, action = train_variant(cfg, runs_root, progress_bar)
        entries[variant.name] = _score(
            kind, variant, cfg, run_dir, entries.get(variant.name), episodes, latest, out
        )
        row = entries[variant.name]["row"]
        log(
            f"{kind} {variant.name}: {action} {run_dir}; "
            + ", ".join(f"{k} {_cell(row[k], f)}" for k, _, f in (*COLUMNS[kind], *RUN_COLUMNS))
        )
        ranked = sorted(entries, key=lambda n: order.index(n) if n in order else len(order))
        result["variants"] = {n: entries[n] for n in ranked}
        result["baselines"] = baseline_rows(kind, result["variants"])
        write_json(json_path, result, indent=2)
        write_text(md_path, markdown_table(result))
    return result


def _score(
    kind: str,
    variant: Variant,
    cfg: RunConfig,
    run_dir: Path,
    cached: dict[str, Any] | None,
    episodes: int | None,
    latest: bool,
    out: Path,
) -> dict[str, Any]:
    """The result entry of one finished run; the cached report when its checkpoint is unchanged."""
    ckpt = _scored_checkpoint(run_dir, latest)
    try:
        shown = str(run_dir.relative_to(out))
    except ValueError:
        shown = str(run_dir)
    if cached and cached.get("run_dir") == shown and cached.get("scored_checkpoint") == ckpt:
        res = cached["report"]
    else:
        kw = {} if episodes is None else {"latents": episodes, "episodes": episodes}
        res = report(run_dir, latest=latest, **kw)
    return {
        "description": variant.description,
        "overrides": variant.overrides,
        "run_dir": shown,
        "env": {"id": cfg.env.id, "kwargs": dict(cfg.env.kwargs)},
        "scored_checkpoint": ckpt,
        "row": variant_row(kind, res),
        "report": res,
    }


def build_parser() -> argparse.ArgumentParser:
    """The parser of ``python -m hoi_agents.ablate``."""
    p = make_parser("python -m hoi_agents.ablate", __doc__)
    p.add_argument("kind", choices=KINDS, help="skill prior to ablate")
    p.add_argument("--steps", type=int, default=DEFAULT_STEPS, help="env steps per variant")
    p.add_argument(
        "--out", type=Path, default=Path("out/ablation"), help="folder of the tables and runs/"
    )
    p.add_argument(
        "--variants",
        default=None,
        help="comma-separated variant names (default: every variant of the kind's file)",
    )
    p.add_argument(
        "--episodes",
        type=int,
        default=None,
        help="report episodes: hand latents, body 10 s episodes (default: the report's, 32 and 20)",
    )
    p.add_argument(
        "--preset", default="cpu", help="preset level (smoke, cpu, paper), name or YAML file"
    )
    p.add_argument(
        "--latest", action="store_true", help="score each run's newest checkpoint, not its best"
    )
    p.add_argument("--progress-bar", action="store_true", help="SB3's progress bar in training")
    p.add_argument(
        "--threads", type=int, default=1, help="torch CPU threads (as python -m hoi_agents.train)"
    )
    return p


def main(argv: Sequence[str] | None = None) -> int:
    """CLI entry point; returns the exit code."""
    args = build_parser().parse_args(argv)
    if args.threads < 1:
        print(f"error: --threads must be >= 1, got {args.threads}", file=sys.stderr)
        return 2
    th.set_num_threads(args.threads)
    names = None if args.variants is None else [n.strip() for n in args.variants.split(",")]
    try:
        ablate(
            args.kind,
            args.out,
            args.steps,
            names,
            args.episodes,
            args.preset,
            args.latest,
            args.progress_bar,
        )
    except ValueError as exc:
        print(f"error: {exc}", file=sys.stderr)
        return 2
    print(f"tables: {args.out / f'ablation_{args.kind}.md'} and .json")
    return 0


if __name__ == "__main__":
    sys.exit(main())
