"""Distil ``BodyPrior-v0``'s external drive into a body prior (a new run folder).

The prior is rolled out with every episode driven (its config's ``wrist_target`` drive, or
the default one: the spine and right arm reach for the wrist target in closed loop), and its
policy is fitted to command what the drive commands, its own actions elsewhere; then, for
``--rounds`` DAgger rounds, the fitted policy acts and the states it reaches are labelled too.
The new run folder's checkpoint loads as any prior and resumes as any run (adversarial
fine-tuning).

Usage::

    python -m hoi_agents.distill PRIOR [--out runs] [--episodes 150] [--rounds 3] [--drive JSON]
    python -m hoi_agents.report runs/<name>_distilled-000
"""

from __future__ import annotations

import argparse
import json
import sys

from hoi_agents.training.distill import (
    DEFAULT_EPISODES,
    DEFAULT_EPOCHS,
    DEFAULT_NOISE,
    DEFAULT_ROUNDS,
    distill_drive,
)
from hoi_envs.util.cli import make_parser
from hoi_envs.util.io import write_json


def build_parser() -> argparse.ArgumentParser:
    """The ``python -m hoi_agents.distill`` parser."""
    p = make_parser("python -m hoi_agents.distill", __doc__)
    p.add_argument("prior", help="body prior: run folder, shipped folder, checkpoint or 'body'")
    p.add_argument("--out", default="runs", help="root of the new run folder")
    p.add_argument("--episodes", type=int, default=DEFAULT_EPISODES, help="episodes per round")
    p.add_argument("--epochs", type=int, default=DEFAULT_EPOCHS, help="passes of each fit")
    p.add_argument("--rounds", type=int, default=DEFAULT_ROUNDS,
                   help="DAgger rounds after the first fit (the fitted policy acts)")  # fmt: skip
    p.add_argument("--noise", type=float, default=DEFAULT_NOISE,
                   help="std of the noise on the executed actions")  # fmt: skip
    p.add_argument("--seed", type=int, default=0)
    p.add_argument("--drive", type=json.loads, default=None, metavar="JSON",
                   help="ExternalDrive fields of the drive distilled, e.g. "
                   "'{\"track_spine_weight\": 0.0}' (default: the prior's own wrist_target "
                   "drive, else the default one)")  # fmt: skip
    return p


def main(argv: list[str] | None = None) -> int:
    """CLI entry point."""
    args = build_parser().parse_args(argv)
    if args.episodes < 1 or args.epochs < 1:
        print(f"error: --episodes and --epochs must be >= 1, got {args.episodes} and "
              f"{args.epochs}", file=sys.stderr)  # fmt: skip
        return 2
    try:
        run_dir, figures = distill_drive(args.prior, args.out, args.episodes, args.epochs,
                                         args.noise, args.seed, drive=args.drive,
                                         rounds=args.rounds)  # fmt: skip
    except (ValueError, FileNotFoundError) as exc:
        print(f"error: {exc}", file=sys.stderr)
        return 2
    write_json(run_dir / "distill.json", figures, indent=2)
    print(json.dumps({"run": str(run_dir), **figures}, indent=2))
    return 0


if __name__ == "__main__":
    sys.exit(main())
