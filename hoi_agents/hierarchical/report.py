"""Figures of a trained hand-object policy per object, against no-policy baselines.

Usage::

    python -m hoi_agents.hierarchical.report POLICY_DIR [--objects box cylinder sphere
        mug_procedural] [--episodes 10] [--seed 10000] [--out POLICY_DIR/report.json]

For every object, on held-out reset seeds (``seed``, ``seed + 1``, ...; training resets use
``config.seed + env rank``) and for the policy, the zero action and uniform random actions
of the env's joint space (the baselines without any policy, under the same env settings),
and uniform random actions of the policy's own action space (:data:`POLICIES`):

* ``stage1_grasp_rate`` -- stage-1 episodes (object fixed) in which the hand reached the
  reference (wrist within 5 cm, at least half of the target contacts);
* ``grasp_success_rate`` -- stage-2 episodes (free object) in which the object was held off
  the table for 0.5 s;
* ``ttr`` -- trajectory targets reached (paper C.1) in stage 2, mean over the episodes where a
  manipulation target became active (None when none did);
* ``episode_s`` -- mean episode length (s) in stage 2 (falls and drops end an episode);
* ``samples_per_s`` -- high-level env steps per second of the evaluation rollouts (the
  training throughput is ``train_samples_per_s``, from the run's logs);
* ``error`` (instead of the figures) -- the env cannot be built for the object (e.g. no
  usable grasp reference);
* ``failed_resets`` -- episodes the env could not start (e.g. a grasp reference below the
  table top), left out of the rates.

``baseline_env`` records what the zero and random rows depend on (:func:`baseline_env`):
reports with equal settings there have the same baseline rows.
"""

from __future__ import annotations

import argparse
import csv
import sys
from collections.abc import Sequence
from pathlib import Path
from typing import Any, Final

import numpy as np

from hoi_agents.hierarchical.latent_env import LatentEnvConfig, joint_mode
from hoi_agents.hierarchical.rollout import (
    EVAL_ENV_KWARGS,
    HOIPolicy,
    random_policy,
    rollout,
    zero_policy,
)
from hoi_agents.hierarchical.trainer import with_body_pd_reference
from hoi_envs.util.cli import make_parser
from hoi_envs.util.io import json_safe, write_json

DEFAULT_OBJECTS: Final[tuple[str, ...]] = ("box", "cylinder", "sphere", "mug_procedural")
"""The default objects of the report."""
DEFAULT_EPISODES: Final[int] = 10
"""Held-out episodes per object and stage."""
DEFAULT_EVAL_SEED: Final[int] = 10_000
"""First held-out reset seed (far from the training seeds ``config.seed + rank``)."""
POLICIES: Final[tuple[str, ...]] = ("policy", "zero", "random", "random_policy_actions")
"""The trained policy; zero and random joint-space actions (no policy, no priors); random
actions in the policy's own action space (for a latent policy: the priors driven by random
skills, i.e. what the high-level policy adds over its priors)."""


def _mean(values: Sequence[float]) -> float | None:
    v = [x for x in values if x is not None and np.isfinite(x)]
    return float(np.mean(v)) if v else None


def _policy_for(name: str, pol: HOIPolicy, env: Any, seed: int) -> Any:
    if name == "policy":
        return pol
    return zero_policy(env) if name == "zero" else random_policy(env, seed)


def row_env_config(name: str, pol: HOIPolicy) -> Any:
    """The latent-env config of a row: the policy's own, or joint mode for the baselines.

    Joint mode has no latents, so the policy's ``residual_joints`` and ``finger_blend`` are
    dropped there (the baselines act on all 105 PD residuals directly).
    """
    if name in ("policy", "random_policy_actions"):
        return None
    return joint_mode(pol.config.policy)


def baseline_env(pol: HOIPolicy) -> dict[str, Any]:
    """The settings the zero and random rows of ``pol``'s report run under (JSON-ready).

    The env id, its kwargs as evaluated (the plain standing start, the body prior's PD
    reference unless the run sets one), the task-reward overrides (the target-reached radius
    decides TTR) and the decision rate: all that a joint-space row depends on. It uses no
    latents, so target guidance, residuals, the finger blend and the reward weights play no
    part (they change the policy's rows, or a reward the figures do not read).
    """
    cfg = pol.config
    kwargs = with_body_pd_reference({**cfg.env.kwargs, **EVAL_ENV_KWARGS}, pol.priors[0])
    return json_safe({"id": cfg.env.id, "kwargs": kwargs, "task_reward": cfg.task_reward,
                      "llc_steps": cfg.policy.llc_steps})  # fmt: skip


def evaluate_object(pol: HOIPolicy, object_name: str, episodes: int, seed: int) -> dict[str, Any]:
    """The report's figures for one object (module docstring)."""
    out: dict[str, Any] = {}
    for name in POLICIES:
        row: dict[str, list[Any]] = {"stage1": [], "success": [], "ttr": [], "len": []}
        steps = wall = 0.0
        failed: list[str] = []
        for stage in (1, 2):
            try:
                env = pol.make_env(row_env_config(name, pol), object_name=object_name, stage=stage)
            except ValueError as exc:  # e.g. no grasp reference the env can start from
                return {"error": str(exc)}
            try:
                for k in range(episodes):
                    act = _policy_for(name, pol, env, seed + k)
                    try:
                        run = rollout(env, act, seed + k)
                    except ValueError as exc:  # an episode the env cannot start
                        failed.append(f"stage {stage} seed {seed + k}: {exc}")
                        continue
                    steps, wall = steps + run.policy_steps, wall + run.wall_s
                    if stage == 1:
                        row["stage1"].append(run.grasp_reached)
                    else:
                        row["success"].append(run.grasp_success)
                        row["ttr"].append(run.ttr())
                        row["len"].append(run.n_frames / run.fps)
            finally:
                env.close()
        out[name] = {"stage1_grasp_rate": _mean(row["stage1"]),
                     "grasp_success_rate": _mean(row["success"]), "ttr": _mean(row["ttr"]),
                     "episode_s": _mean(row["len"]), "episodes": episodes,
                     "failed_resets": failed,
                     "samples_per_s": steps / wall if wall else None}  # fmt: skip
    return out


def train_samples_per_s(run_dir: Path) -> float | None:
    """Mean SB3 ``time/fps`` over the log segments of a run (None without logs)."""
    values = []
    for path in sorted(run_dir.glob("logs/seg-*/progress.csv")):
        with open(path, newline="", encoding="utf-8") as fh:
            values += [float(r["time/fps"]) for r in csv.DictReader(fh) if r.get("time/fps")]
    return float(np.mean(values)) if values else None


def build_report(folder: str | Path, objects: Sequence[str] = DEFAULT_OBJECTS,
                 episodes: int = DEFAULT_EPISODES,
                 seed: int = DEFAULT_EVAL_SEED) -> dict[str, Any]:  # fmt: skip
    """The report of a policy folder over ``objects``."""
    pol = HOIPolicy(folder)
    cfg = pol.config
    assert isinstance(cfg.policy, LatentEnvConfig)
    per_object = {name: evaluate_object(pol, name, episodes, seed) for name in objects}
    usable = [o for o in objects if "error" not in per_object[o]]
    overall = {
        p: {key: _mean([per_object[o][p][key] for o in usable])
            for key in ("stage1_grasp_rate", "grasp_success_rate", "ttr", "episode_s",
                        "samples_per_s")}
        for p in POLICIES
    }  # fmt: skip
    return {"policy": str(folder), "num_timesteps": int(pol.model.num_timesteps),
            "action_mode": cfg.policy.action_mode, "target_guidance": cfg.policy.target_guidance,
            "two_stage": cfg.stages.two_stage, "eval_seeds": [seed, seed + episodes - 1],
            "train_samples_per_s": train_samples_per_s(Path(folder)),
            "baseline_env": baseline_env(pol), "per_object": per_object,
            "overall": overall}  # fmt: skip


def report_markdown(report: dict[str, Any]) -> str:
    """The per-object table of a report (markdown)."""

    def f(v: Any) -> str:
        return "-" if v is None else f"{v:.2f}"

    lines = ["| object | policy | stage-1 grasp | grasp success | TTR | episode (s) | samples/s |",
             "|---|---|---|---|---|---|---|"]  # fmt: skip
    rows = {**report["per_object"], "all": report["overall"]}
    for obj, by_policy in rows.items():
        if "error" in by_policy:
            lines.append(f"| {obj} | (not evaluated: {by_policy['error']}) | | | | | |")
            continue
        for name, r in by_policy.items():
            lines.append(f"| {obj} | {name} | {f(r['stage1_grasp_rate'])} | "
                         f"{f(r['grasp_success_rate'])} | {f(r['ttr'])} | {f(r['episode_s'])} | "
                         f"{f(r['samples_per_s'])} |")  # fmt: skip
    return "\n".join(lines)


def build_parser() -> argparse.ArgumentParser:
    """The ``python -m hoi_agents.hierarchical.report`` argument parser."""
    p = make_parser("python -m hoi_agents.hierarchical.report", __doc__)
    p.add_argument("policy", type=Path, help="HOI run or policy folder")
    p.add_argument("--objects", nargs="+", default=list(DEFAULT_OBJECTS),
                   help="library objects (or mesh paths) to report on")  # fmt: skip
    p.add_argument("--episodes", type=int, default=DEFAULT_EPISODES,
                   help="held-out episodes per object and stage")  # fmt: skip
    p.add_argument("--seed", type=int, default=DEFAULT_EVAL_SEED,
                   help="first held-out seed (one per episode)")  # fmt: skip
    p.add_argument("--out", type=Path, default=None, help="JSON path (default POLICY/report.json)")
    return p


def main(argv: Sequence[str] | None = None) -> int:
    """CLI entry point."""
    import torch as th

    args = build_parser().parse_args(argv)
    if args.episodes < 1:
        print(f"error: --episodes must be >= 1, got {args.episodes}", file=sys.stderr)
        return 2
    th.set_num_threads(1)
    try:
        report = build_report(args.policy, args.objects, args.episodes, args.seed)
    except (ValueError, FileNotFoundError) as exc:
        print(f"error: {exc}", file=sys.stderr)
        return 2
    out = args.out or args.policy / "report.json"
    write_json(out, json_safe(report), indent=2)
    print(report_markdown(report))
    print(f"\nwrote {out}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
