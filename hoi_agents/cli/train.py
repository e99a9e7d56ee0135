"""Train a skill prior (hand, body) or the hand-object policy (hoi); resume a run.

Usage::

    python -m hoi_agents.train {hand,body,hoi} [--config PRESET_OR_YAML] [--total-steps N]
        [--n-envs N] [--out runs/]
    python -m hoi_agents.train --resume RUN_DIR [--total-steps N]
    python -m hoi_agents.train hoi --init-from POLICY [--config ...]   # warm start

``--config`` takes a YAML path, a preset name (``hand_cpu``) or a preset level (``smoke``,
``cpu``, ``paper``: prefixed with the kind). A bad config (a YAML error, an empty file, an
unknown key, a value out of range) is one line on stderr and exit status 2, before a run
folder is made. A resumed run killed before its first checkpoint starts again from its
``config.yaml``; a truncated newest checkpoint is set aside and the one before it used.
"""

from __future__ import annotations

import argparse
import sys
from collections.abc import Sequence
from pathlib import Path
from typing import Any

import torch as th

from hoi_agents.training.config import KINDS
from hoi_agents.training.config_files import AnyRunConfig, load_config, load_kind_config
from hoi_agents.training.run import resume_training, run_training
from hoi_agents.training.run_loop import apply_overrides
from hoi_envs.util.cli import make_parser


def build_parser() -> argparse.ArgumentParser:
    """The parser of ``python -m hoi_agents.train``."""
    parser = make_parser("python -m hoi_agents.train", __doc__)
    parser.add_argument(
        "kind",
        nargs="?",
        choices=(*KINDS, "hoi"),
        help="skill prior (hand, body) or the hand-object policy (hoi); optional with "
        "--resume, which reads it from the run",
    )
    parser.add_argument(
        "--config",
        default="cpu",
        help="YAML path, preset name (hand_cpu) or level (smoke, cpu, paper); ignored with "
        "--resume (the run's own config is used)",
    )
    parser.add_argument(
        "--resume", type=Path, default=None, metavar="RUN", help="run directory to continue"
    )
    parser.add_argument(
        "--total-steps", type=int, default=None, help="env steps in total (overrides the config)"
    )
    parser.add_argument(
        "--n-envs", type=int, default=None, help="parallel envs (overrides the config)"
    )
    parser.add_argument(
        "--init-from",
        type=Path,
        default=None,
        metavar="POLICY",
        help="hoi only: start from a trained HOI policy (checkpoint, run or policy folder; "
        "actions may be appended), overrides the config's init_from",
    )
    parser.add_argument("--out", type=Path, default=Path("runs"), help="folder of new run folders")
    parser.add_argument("--no-progress-bar", action="store_true", help="no progress bar")
    parser.add_argument(
        "--threads",
        type=int,
        default=1,
        help="torch CPU threads (default 1: the nets are small, and more threads "
        "oversubscribe the cores the simulation needs)",
    )
    return parser


def run_kind(run_dir: Path) -> str:
    """The kind (``hand``, ``body``, ``hoi``) a run directory was trained for.

    Raises:
        ValueError: ``run_dir`` is not a run directory (no readable ``config.yaml``).
    """
    cfg_path = Path(run_dir) / "config.yaml"
    if not cfg_path.is_file():
        raise ValueError(f"{run_dir} is not a run directory: no config.yaml in it")
    return load_config(cfg_path).kind


def _parse(argv: Sequence[str] | None) -> argparse.Namespace:
    parser = build_parser()
    args = parser.parse_args(argv)
    if args.resume is None:
        if args.kind is None:
            parser.error("kind (hand, body or hoi) is required unless --resume RUN is given")
        if args.init_from is not None and args.kind != "hoi":
            parser.error(f"--init-from is for the hand-object policy (hoi), not {args.kind}")
        return args
    try:
        kind = run_kind(args.resume)
    except ValueError as exc:
        parser.exit(2, f"error: {exc}\n")
    if args.kind is not None and args.kind != kind:
        parser.error(f"--resume {args.resume} is a {kind} run, not {args.kind}")
    args.kind = kind
    if args.init_from is not None:
        parser.error("--init-from starts a new run; a resumed run keeps its weights")
    return args


def _config(args: argparse.Namespace) -> AnyRunConfig:
    """The config the command trains with: the run's (``--resume``) or ``--config``'s.

    Raises:
        ValueError: A bad config file or override, or an ``init_from`` that does not exist.
    """
    if args.resume is not None:
        path = args.resume / "config.yaml"
        return apply_overrides(load_config(path), args.total_steps, args.n_envs)
    cfg = apply_overrides(load_kind_config(args.kind, args.config), args.total_steps, args.n_envs)
    if args.init_from is not None:
        cfg = cfg.replace(init_from=str(args.init_from))
    if getattr(cfg, "init_from", "") and not Path(cfg.init_from).exists():
        raise ValueError(f"init_from {cfg.init_from} does not exist (a HOI checkpoint, run "
                         f"or policy folder)")  # fmt: skip
    return cfg


def main(argv: Sequence[str] | None = None) -> int:
    """CLI entry point; returns the exit code."""
    args = _parse(argv)
    if args.threads < 1:
        print(f"error: --threads must be >= 1, got {args.threads}", file=sys.stderr)
        return 2
    try:
        cfg = _config(args)
    except ValueError as exc:
        print(f"error: {exc}", file=sys.stderr)
        return 2
    # NOTE: torch defaults to one thread per core; with the simulation on the same cores
    # that oversubscribes them (PPO updates measured 10x slower with two runs side by side).
    th.set_num_threads(args.threads)
    progress = not args.no_progress_bar
    if args.kind == "hoi":  # the hand-object policy over the frozen priors
        from hoi_agents.hierarchical.trainer import resume_hoi_training as resume
        from hoi_agents.hierarchical.trainer import run_hoi_training as run
    else:
        resume, run = resume_training, run_training
    if args.resume is not None:
        model: Any = resume(args.resume, args.total_steps, args.n_envs, progress)
        print(f"resumed {args.resume} to {model.num_timesteps} steps")
        return 0
    model, run_dir = run(cfg, args.out, progress)
    print(f"run {run_dir}: {model.num_timesteps} steps")
    return 0


if __name__ == "__main__":
    sys.exit(main())
