"""Ablation table of a prior or the HOI policy: each variant of a preset trained, then scored.

Every variant (``hoi_agents/training/presets/ablations/<kind>.yaml``: a name, a one-line
description and its preset overrides) is trained from the preset (``--preset``, default
``cpu``) for the same ``--steps``, then scored by its kind's report: for a prior
:func:`hoi_agents.cli.report.report` (the run's kept-best checkpoint, or its newest with
``--latest``), for ``hoi`` :func:`hoi_agents.hierarchical.report.build_report` (the newest
checkpoint, over ``--objects``; :mod:`hoi_agents.hierarchical.ablate`). The report's
no-policy baselines come once per distinct env setting. Output::

    <out>/runs/<preset>_<variant>-NNN/     one training run per variant (new_run_dir: never reused)
    <out>/ablation_<kind>.json             per variant: description, overrides, run, full report
    <out>/ablation_<kind>.md               the table: one row per variant, then the baselines

Resumable: a variant whose run (same config, same budget) finished is not retrained and,
when its checkpoint is unchanged, not re-scored; a run killed part-way resumes from its
newest checkpoint; a run killed before its first checkpoint is left alone and a new one
starts. The tables are rewritten (atomically) after every variant, and variants scored by
an earlier call on the same setup stay in them (:mod:`hoi_agents.training.ablation_runner`).

Usage::

    python -m hoi_agents.ablate {hand,body,hoi} [--steps N] [--out DIR] [--variants a,b,...]
        [--episodes N] [--preset LEVEL_OR_YAML] [--latest (priors)] [--objects A B (hoi)]
"""

from __future__ import annotations

import argparse
import sys
from collections.abc import Sequence
from pathlib import Path
from typing import Any

import torch as th

from hoi_agents.cli.report import report
from hoi_agents.hierarchical.ablate import HOIAblation
from hoi_agents.hierarchical.report import DEFAULT_OBJECTS
from hoi_agents.training.ablation_runner import AblationKind, Column, Log, run_ablation
from hoi_agents.training.ablations import ABLATION_KINDS
from hoi_agents.training.checkpoint import latest_checkpoint
from hoi_agents.training.config import KINDS, RunConfig
from hoi_agents.training.config_files import load_kind_config
from hoi_agents.training.prior import resolve_checkpoint
from hoi_agents.training.run import resume_training, run_training
from hoi_envs.util.cli import make_parser

DEFAULT_STEPS = 300_000
"""Env steps per variant: ~300 PPO updates of the cpu presets, minutes per variant on 2
cores (hoi_cpu: ~15 min; why the HOI policy gets the same budget:
:mod:`hoi_agents.hierarchical.ablate`). Short runs rank the fixes by how fast they learn, not
by where they end up."""
BASELINES = ("zero_action", "random_action")
"""The report's do-nothing baselines, one pair of rows per distinct env setting."""
#: Table columns per kind: (report key, header, format). ``steps``, ``samples_per_s`` and
#: ``approx_kl`` come from the run, the others from the report's figures of one actor.
COLUMNS: dict[str, tuple[Column, ...]] = {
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
RUN_COLUMNS: tuple[Column, ...] = (
    ("steps", "steps", "d"),
    ("samples_per_s", "samples/s", ".0f"),
    ("approx_kl", "approx KL (last 10 %)", ".3f"),
)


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


class PriorAblation(AblationKind):
    """A skill prior's ablation: its trainer, scored by :func:`hoi_agents.cli.report.report`.

    Args:
        kind: ``"hand"`` or ``"body"``.
        episodes: Report episodes (hand: latents, body: 10 s episodes; None: the report's
            defaults, 32 and 20).
        latest: Score each run's newest checkpoint instead of its kept-best one.
    """

    baseline_actors = BASELINES
    baseline_note = (
        "`zero_action [V]` / `random_action [V]`: the report's baselines in the env of variant "
        "V (one pair per distinct env setting); their alignment is scored by V's encoder."
    )

    def __init__(self, kind: str, episodes: int | None = None, latest: bool = False) -> None:
        if kind not in KINDS:
            raise ValueError(f"a skill prior's kind is one of {', '.join(KINDS)}, not {kind!r}")
        self.kind, self.title = kind, f"{kind} prior"
        self.columns = (*COLUMNS[kind], *RUN_COLUMNS)
        self.episodes, self.latest = episodes, latest

    def setup(self) -> dict[str, Any]:
        """Report episodes and which checkpoint is scored."""
        return {"episodes": self.episodes, "latest": self.latest}

    def new_run(self, cfg: RunConfig, runs_root: Path, progress_bar: bool) -> Path:
        """A new prior run (:func:`hoi_agents.training.run.run_training`)."""
        return run_training(cfg, runs_root, progress_bar=progress_bar)[1]

    def resume(self, run_dir: Path, progress_bar: bool) -> None:
        """:func:`hoi_agents.training.run.resume_training`."""
        resume_training(run_dir, progress_bar=progress_bar)

    def scored_checkpoint(self, run_dir: Path) -> Path:
        """The kept-best checkpoint (the newest without one, or with ``latest``)."""
        return latest_checkpoint(run_dir) if self.latest else resolve_checkpoint(run_dir)

    def score(self, run_dir: Path) -> dict[str, Any]:
        """The prior report of the run."""
        kw = {} if self.episodes is None else {"latents": self.episodes, "episodes": self.episodes}
        return report(run_dir, latest=self.latest, **kw)

    def row(self, report: dict[str, Any]) -> dict[str, Any]:
        """:func:`variant_row`."""
        return variant_row(self.kind, report)

    def baseline_figures(self, report: dict[str, Any], actor: str) -> dict[str, Any]:
        """:func:`headline` of the actor."""
        return headline(self.kind, report[actor])

    def baseline_env(self, cfg: RunConfig, report: dict[str, Any]) -> dict[str, Any]:
        """The run's env id and kwargs (the report rolls the baselines out in the prior's env)."""
        return {"id": cfg.env.id, "kwargs": dict(cfg.env.kwargs)}

    def scored_by(self, setup: dict[str, Any]) -> str:
        """The prior report on the kept-best or newest checkpoint."""
        scored = "newest" if setup["latest"] else "kept-best"
        episodes = f" (`--episodes {setup['episodes']}`)." if setup["episodes"] else "."
        return f"scored by `python -m hoi_agents.report` on its {scored} checkpoint{episodes}"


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
    objects: Sequence[str] | None = None,
) -> dict[str, Any]:
    """Train and score the variants; write ``<out>/ablation_<kind>.{json,md}``; return the result.

    Args:
        kind: ``"hand"``, ``"body"`` or ``"hoi"``.
        out: Output folder; runs go to ``<out>/runs``.
        steps: Env steps per variant (the one budget).
        variants: Variant names (default: every variant of the kind's file, in file order).
        episodes: Report episodes (hand: latents, body: 10 s episodes, hoi: episodes per
            object and stage; None: the report's defaults, 32, 20 and 10).
        preset: Preset level, name or YAML file the overrides apply to.
        latest: Score each run's newest checkpoint instead of its kept-best one (priors
            only: a HOI run keeps no best checkpoint, its newest is scored).
        progress_bar: Show SB3's progress bar while training.
        log: Called with one line per variant.
        objects: Objects of the HOI report (hoi only; None: the report's defaults).

    Raises:
        ValueError: Unknown kind, preset, variant or object, a bad variant file, a budget or
            episode count < 1, an option of another kind, or an earlier result of another
            setup in ``out``.
    """
    if kind not in ABLATION_KINDS:
        raise ValueError(f"kind must be one of {', '.join(ABLATION_KINDS)}, got {kind!r}")
    if steps < 1 or (episodes is not None and episodes < 1):
        raise ValueError(f"need steps >= 1 and episodes >= 1, got {steps} and {episodes}")
    spec: AblationKind
    if kind == HOIAblation.kind:
        if latest:
            raise ValueError(
                "--latest is for the priors: a HOI run keeps no best checkpoint (its newest "
                "is scored)"
            )
        spec = HOIAblation(objects, episodes)
    else:
        if objects is not None:
            raise ValueError(f"--objects is for hoi (the HOI report), not {kind}")
        spec = PriorAblation(kind, episodes, latest)
    base = load_kind_config(kind, preset)
    return run_ablation(spec, base, out, steps, variants, progress_bar, log)


def build_parser() -> argparse.ArgumentParser:
    """The parser of ``python -m hoi_agents.ablate``."""
    p = make_parser("python -m hoi_agents.ablate", __doc__)
    p.add_argument(
        "kind", choices=ABLATION_KINDS, help="skill prior (hand, body) or hand-object policy (hoi)"
    )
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
        help="report episodes: hand latents, body 10 s episodes, hoi episodes per object and "
        "stage (default: the report's, 32, 20 and 10)",
    )
    p.add_argument(
        "--preset", default="cpu", help="preset level (smoke, cpu, paper), name or YAML file"
    )
    p.add_argument(
        "--latest",
        action="store_true",
        help="priors: score each run's newest checkpoint, not its best",
    )
    p.add_argument(
        "--objects",
        nargs="+",
        default=None,
        help="hoi: library objects or mesh paths of the report (default: the report's, "
        f"{' '.join(DEFAULT_OBJECTS)})",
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
            objects=args.objects,
        )
    except ValueError as exc:
        print(f"error: {exc}", file=sys.stderr)
        return 2
    print(f"tables: {args.out / f'ablation_{args.kind}.md'} and .json")
    return 0


if __name__ == "__main__":
    sys.exit(main())
