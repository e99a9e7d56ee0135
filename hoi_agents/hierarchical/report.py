"""Figures of a trained hand-object policy per object, against no-policy baselines.

Usage::

    python -m hoi_agents.hierarchical.report POLICY_DIR [--objects box cylinder sphere
        mug_procedural] [--episodes 10] [--seed 10000] [--grasped-start] [--scripted]
        [--out POLICY_DIR/report.json]

For every object, on held-out reset seeds (``seed``, ``seed + 1``, ...; training resets use
``config.seed + env rank``) and for the policy, the zero action and uniform random actions
of the env's joint space (the baselines without any policy, under the same env settings),
and zero and uniform random actions of the policy's own action space (:data:`POLICIES`):

* ``stage1_grasp_rate`` -- stage-1 episodes (object fixed) in which the hand reached the
  reference (wrist within 5 cm, at least half of the target contacts);
* ``stage1_hold_s`` -- the longest stretch (s) of consecutive decisions in a stage-1 episode
  after which that condition held, mean over the episodes (0 where it never held): a hand
  that stays at the reference against one that sweeps through it;
* ``grasp_success_rate`` -- stage-2 episodes (free object) in which the object was held off
  the table for 0.5 s;
* ``ttr`` -- trajectory targets reached (paper C.1) in stage 2, mean over the episodes where a
  manipulation target became active (None when none did);
* ``episode_s`` -- mean episode length (s) in stage 2 (falls and drops end an episode);
* ``samples_per_s`` -- high-level env steps per second of the evaluation rollouts (the
  training throughput is ``train_samples_per_s``, from the run's logs);
* with ``--grasped-start``, from stage-2 episodes that start with the object in the hand
  (``grasp_start=1``: what lifting and carrying alone achieve, without the approach):
  ``grasped_success_rate``, ``grasped_ttr``, ``grasped_carry_s`` (mean longest stretch with
  the object :data:`~hoi_agents.hierarchical.rollout.CARRY_HEIGHT` above its start in the
  hand) and ``grasped_carry_rate`` (episodes where that stretch lasts the grasp hold time,
  0.5 s), over the episodes that did start grasped; ``grasped_start_rate`` is their share
  (the env falls back to the standing start where it rejects the grasped pose). There a
  hand held still already scores grasp successes (hand and arm settle and raise the object
  by a few cm), which the ``zero_policy_actions`` row shows;
* with ``--scripted``, the ``scripted_grasp`` row: the same figures for a hand-written
  controller in the policy's action space (:mod:`hoi_agents.hierarchical.scripted`: zero
  latents, the wrist steered by the twist actions to a pre-grasp and the reference, fingers
  closed by the blend, a lift in stage 2), what reaching by wrist twist allows without
  learning;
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

from hoi_agents.hierarchical.hoi_env import with_body_pd_reference
from hoi_agents.hierarchical.latent_env import LatentEnvConfig, joint_mode
from hoi_agents.hierarchical.rollout import (
    EVAL_ENV_KWARGS,
    HOIPolicy,
    random_policy,
    rollout,
    zero_policy,
)
from hoi_agents.hierarchical.scripted import check_scripted_config
from hoi_agents.hierarchical.scripted_target import scripted_teacher
from hoi_envs.metrics import GRASP_HOLD_S
from hoi_envs.util.cli import make_parser
from hoi_envs.util.io import json_safe, write_json

DEFAULT_OBJECTS: Final[tuple[str, ...]] = ("box", "cylinder", "sphere", "mug_procedural")
"""The default objects of the report."""
DEFAULT_EPISODES: Final[int] = 10
"""Held-out episodes per object and stage."""
DEFAULT_EVAL_SEED: Final[int] = 10_000
"""First held-out reset seed (far from the training seeds ``config.seed + rank``)."""
POLICIES: Final[tuple[str, ...]] = ("policy", "zero", "random", "zero_policy_actions",
                                    "random_policy_actions")  # fmt: skip
"""The trained policy; zero and random joint-space actions (no policy, no priors); zero and
random actions in the policy's own action space (for a latent policy: the priors driven by
zero or random skills, residuals zero or random, i.e. what the high-level policy adds over
its priors; with ``residual_mode: hold`` zero holds the residual joints still)."""
GRASPED_KEYS: Final[tuple[str, ...]] = ("grasped_start_rate", "grasped_success_rate",
                                        "grasped_ttr", "grasped_carry_s",
                                        "grasped_carry_rate")  # fmt: skip
"""Figures from grasped starts (``--grasped-start``)."""
SCRIPTED: Final[str] = "scripted_grasp"
"""The row of the scripted grasp (``--scripted``; :func:`~hoi_agents.hierarchical.
scripted_target.scripted_teacher`): a hand-written approach, close and lift in the policy's
own action space."""


def _mean(values: Sequence[float]) -> float | None:
    v = [x for x in values if x is not None and np.isfinite(x)]
    return float(np.mean(v)) if v else None


def _policy_for(name: str, pol: HOIPolicy, env: Any, seed: int) -> Any:
    if name == "policy":
        return pol
    if name == SCRIPTED:
        return scripted_teacher(env)
    return zero_policy(env) if name.startswith("zero") else random_policy(env, seed)


def row_env_config(name: str, pol: HOIPolicy) -> Any:
    """The latent-env config of a row: the policy's own, or joint mode for the baselines.

    Joint mode has no latents, so the policy's ``residual_joints`` and ``finger_blend`` are
    dropped there (the baselines act on all 105 PD residuals directly).
    """
    if name in ("policy", "zero_policy_actions", "random_policy_actions", SCRIPTED):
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


#: The episode sets of a row: (label, stage, extra env kwargs).
_PLAIN_SETS = (("stage 1", 1, {}), ("stage 2", 2, {}))
_GRASPED_SET = ("grasped", 2, {"grasp_start": 1.0})


def report_rows(scripted: bool = False) -> tuple[str, ...]:
    """The report's rows: :data:`POLICIES`, and :data:`SCRIPTED` with ``scripted``."""
    return POLICIES + ((SCRIPTED,) if scripted else ())


def evaluate_object(pol: HOIPolicy, object_name: str, episodes: int, seed: int,
                    grasped_start: bool = False,
                    scripted: bool = False) -> dict[str, Any]:  # fmt: skip
    """The report's figures for one object (module docstring)."""
    out: dict[str, Any] = {}
    sets = _PLAIN_SETS + ((_GRASPED_SET,) if grasped_start else ())
    for name in report_rows(scripted):
        row: dict[str, list[Any]] = {}
        steps = wall = 0.0
        failed: list[str] = []
        for label, stage, extra in sets:
            try:
                env = pol.make_env(row_env_config(name, pol), object_name=object_name,
                                   stage=stage, **extra)  # fmt: skip
            except ValueError as exc:  # e.g. no grasp reference the env can start from
                return {"error": str(exc)}
            try:
                for k in range(episodes):
                    act = _policy_for(name, pol, env, seed + k)
                    try:
                        run = rollout(env, act, seed + k)
                    except ValueError as exc:  # an episode the env cannot start
                        failed.append(f"{label} seed {seed + k}: {exc}")
                        continue
                    steps, wall = steps + run.policy_steps, wall + run.wall_s
                    held = bool(getattr(env.unwrapped, "grasped_start", False))
                    for key, value in _episode_figures(label, run, held).items():
                        row.setdefault(key, []).append(value)
            finally:
                env.close()
        figures = {"stage1_grasp_rate": _mean(row.get("stage1", [])),
                   "stage1_hold_s": _mean(row.get("stage1_hold", [])),
                   "grasp_success_rate": _mean(row.get("success", [])),
                   "ttr": _mean(row.get("ttr", [])), "episode_s": _mean(row.get("len", [])),
                   "episodes": episodes, "failed_resets": failed,
                   "samples_per_s": steps / wall if wall else None}  # fmt: skip
        if grasped_start:
            figures.update({k: _mean(row.get(k, [])) for k in GRASPED_KEYS})
        out[name] = figures
    return out


def _episode_figures(label: str, run: Any, started_grasped: bool) -> dict[str, Any]:
    """What one episode of an episode set adds to its row.

    An episode of the grasped set whose grasped pose the env rejected (it started standing)
    adds only to ``grasped_start_rate``.
    """
    if label == "stage 1":
        return {"stage1": run.grasp_reached, "stage1_hold": run.stage1_hold_seconds()}
    if label == "stage 2":
        return {"success": run.grasp_success, "ttr": run.ttr(), "len": run.n_frames / run.fps}
    if not started_grasped:
        return {"grasped_start_rate": False}
    carry = run.carry_seconds()
    return {"grasped_start_rate": True, "grasped_success_rate": run.grasp_success,
            "grasped_ttr": run.ttr(),
            "grasped_carry_s": carry, "grasped_carry_rate": carry >= GRASP_HOLD_S}  # fmt: skip


def train_samples_per_s(run_dir: Path) -> float | None:
    """Mean SB3 ``time/fps`` over the log segments of a run (None without logs)."""
    values = []
    for path in sorted(run_dir.glob("logs/seg-*/progress.csv")):
        with open(path, newline="", encoding="utf-8") as fh:
            values += [float(r["time/fps"]) for r in csv.DictReader(fh) if r.get("time/fps")]
    return float(np.mean(values)) if values else None


def build_report(folder: str | Path, objects: Sequence[str] = DEFAULT_OBJECTS,
                 episodes: int = DEFAULT_EPISODES, seed: int = DEFAULT_EVAL_SEED,
                 grasped_start: bool = False,
                 scripted: bool = False) -> dict[str, Any]:  # fmt: skip
    """The report of a policy folder over ``objects``.

    ``grasped_start`` adds the :data:`GRASPED_KEYS` figures, ``scripted`` the
    :data:`SCRIPTED` row (the policy's env needs ``wrist_control``, ``finger_blend`` and
    ``residual_mode: hold``; ``ValueError`` otherwise, before any rollout).
    """
    pol = HOIPolicy(folder)
    cfg = pol.config
    assert isinstance(cfg.policy, LatentEnvConfig)
    if scripted:
        check_scripted_config(cfg.policy)
    per_object = {name: evaluate_object(pol, name, episodes, seed, grasped_start, scripted)
                  for name in objects}  # fmt: skip
    usable = [o for o in objects if "error" not in per_object[o]]
    keys = ("stage1_grasp_rate", "stage1_hold_s", "grasp_success_rate", "ttr", "episode_s",
            "samples_per_s")  # fmt: skip
    keys += GRASPED_KEYS if grasped_start else ()
    overall = {p: {key: _mean([per_object[o][p][key] for o in usable]) for key in keys}
               for p in report_rows(scripted)}  # fmt: skip
    return {"policy": str(folder), "num_timesteps": int(pol.model.num_timesteps),
            "action_mode": cfg.policy.action_mode, "target_guidance": cfg.policy.target_guidance,
            "two_stage": cfg.stages.two_stage, "eval_seeds": [seed, seed + episodes - 1],
            "train_samples_per_s": train_samples_per_s(Path(folder)),
            "grasped_start": grasped_start, "baseline_env": baseline_env(pol),
            "per_object": per_object, "overall": overall}  # fmt: skip


def report_markdown(report: dict[str, Any]) -> str:
    """The per-object table of a report (markdown)."""

    def f(v: Any) -> str:
        return "-" if v is None else f"{v:.2f}"

    grasped = report.get("grasped_start", False)
    head = ["object", "policy", "stage-1 grasp", "stage-1 hold (s)", "grasp success", "TTR",
            "episode (s)", "samples/s"]  # fmt: skip
    keys = ["stage1_grasp_rate", "stage1_hold_s", "grasp_success_rate", "ttr", "episode_s",
            "samples_per_s"]  # fmt: skip
    if grasped:
        head += ["grasped: started", "grasped: success", "grasped: TTR", "grasped: carry (s)",
                 "grasped: carry rate"]  # fmt: skip
        keys += list(GRASPED_KEYS)
    lines = ["| " + " | ".join(head) + " |", "|" + "---|" * len(head)]
    rows = {**report["per_object"], "all": report["overall"]}
    for obj, by_policy in rows.items():
        if "error" in by_policy:
            lines.append(f"| {obj} | (not evaluated: {by_policy['error']}) |" + " |" * len(keys))
            continue
        for name, r in by_policy.items():
            lines.append(f"| {obj} | {name} | " + " | ".join(f(r.get(k)) for k in keys) + " |")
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
    p.add_argument(
        "--grasped-start",
        action="store_true",
        help="also evaluate stage 2 from starts with the object in the hand",
    )
    p.add_argument(
        "--scripted",
        action="store_true",
        help="add the scripted_grasp row: a hand-written approach, close and lift by wrist "
        "twist (needs wrist_control, finger_blend and residual_mode hold)",
    )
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
        report = build_report(args.policy, args.objects, args.episodes, args.seed,
                              args.grasped_start, args.scripted)  # fmt: skip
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
