"""Measure what a trained skill prior learned, beside baselines that do nothing.

Every figure is computed for the trained prior and, under the same env settings (the env
and kwargs stored in the checkpoint, same seeds), for a *zero-action* and a
*random-action* (uniform in the action box) baseline, so a figure a do-nothing policy also
reaches is visible as such.

Hand prior (``HandPrior-v0``), one latent per 5 s episode:

* ``alignment``: encoder alignment ``E[z·q(s, s')]`` on fresh latents (baselines: the
  trained encoder on their transitions, scored against the latents they were handed);
* ``z_sensitivity_sigma``: mean ``|μ(s, z₁) − μ(s, z₂)|`` over action dims for two fresh
  latents at the same observation, in units of the policy's σ;
* ``fingertip_spread_cm``: final fingertip configurations of 16 latents from one start:
  mean distance of each fingertip to its mean over the 16 (zero action gets 16 different
  starts instead, since from one start it has no spread), averaged over ``SPREAD_STARTS``
  starts (``fingertip_spread_cm_per_start`` lists each);
* ``demo_pose_distance_cm``: RMS fingertip distance from each final pose to the closest
  demo pose (lower: reached poses look like the demos);
* discriminator accuracy on agent and demo transitions;
* ``latent_grasp``: the latent grasp test (:mod:`hoi_agents.latent_grasp`): the share of
  grasp references lifted and held 2 s with the prior's fingers on a searched latent
  (``latent_grasp_share``), on the skill encoder's latent of the reference's closing clip
  (``encoder_grasp_share``), with the scripted finger blend (``blend_grasp_share``) and at
  zero action (``zero_grasp_share``), for training objects (``seen``) and the held-out split
  (``held_out``). ``--grasp-objects NAME|NAME@SCALE|MESH ...`` runs only this test, on any
  objects (references synthesised on first use), and prints its JSON.

Body prior (``BodyPrior-v0``), 20 ten-second episodes from the env's starts (library
states with ``init_qpos: library``):

* ``upright_share``: episodes that last the full 10 s without falling;
* ``mean_episode_steps``;
* ``root_/wrist_target_reduction``: relative reduction ``1 − Σ d_end / Σ d_start`` of the
  horizontal root-target and the wrist-target distance from the start to the end of each
  target window (and the mean distances at both ends);
* ``alignment`` (encoder conditioned on the targets), ``z_sensitivity_sigma``, style reward;
* walking (:mod:`hoi_envs.metrics.locomotion`, per target window): ``root_reach_share``, the
  share of the ``root_reach_windows`` windows whose root target starts 0.6-1.5 m away
  (horizontal) in which the pelvis comes within 0.25 m of it within 4 s (windows last
  2-4 s; the last window of an episode cut by the time limit is left out, a fall is a
  miss); ``time_to_reach_s``, the mean time to first come within 0.25 m over the windows
  that did; ``heading_error_deg_at_arrival``, the mean angle then between the body's
  heading (the pelvis heading frame's forward, ``-y``) and the direction from the window's
  start root to its target;
* ``foot_skating``: the paper's FS (:func:`hoi_envs.metrics.ground.foot_skating` on points
  of both feet, the protocol's bodies and density), the mean over episodes, beside
  ``foot_skating_walking_clips``, the same for the motion library's walking clips (names
  with ``walk``; their figures under ``walking_clips``), ``foot_skating_vs_clips`` (the
  ratio) and ``skates_within_2x_clips``;
* ``steps_per_metre``: foot lift-offs (a foot's lowest point above 3 cm after at least
  0.1 s planted below 1 cm) per metre of horizontal root path, None under 0.1 m;
  ``lift_offs_per_half_metre``, ``lift_offs`` and ``root_travel_m``.

``--seed N`` (default 0) seeds the report's latents, env resets, random baseline and demo
sample (``seed`` in the JSON): reports on seeds other than the fixed one. The latent grasp
test's references and search are fixed by the objects and :mod:`hoi_agents.latent_grasp`.

Both: samples/s, time split and first/last trends of the logged curves (rewards,
alignment, diversity bonus, approx KL) from the run's logs when a run folder is given.

Usage::

    python -m hoi_agents.report PRIOR [--latents 32] [--episodes 20] [--out FILE]
    python -m hoi_agents.report hand --grasp-objects mug random_990 my_cup.obj [--out F]
    python -m hoi_agents.report body --env-kwargs '{"external_drive": {"share": 1}}' --out F
    python -m hoi_agents.report body --seed 123 --out F

``PRIOR`` is a run directory, a shipped prior folder, a checkpoint or ``hand``/``body``. A
motion tracker (a ``BodyTracking-v0`` run) gets the tracker figures of
:mod:`hoi_agents.tracking_report`.
"""

from __future__ import annotations

import argparse
import csv
import json
import sys
from collections.abc import Mapping
from pathlib import Path
from typing import Any

import numpy as np
import torch as th

import hoi_envs  # noqa: F401  (registers the envs)
from hoi_agents.adversarial.latents import sample_latents
from hoi_agents.latent_grasp import object_grasp_test, split_grasp_test
from hoi_agents.report_rollouts import (
    baseline_actors,
    rollout,
    vs_clips,
    walking_clips_figures,
)
from hoi_agents.tracking_report import is_tracker, tracker_report
from hoi_agents.training.checkpoint import latest_checkpoint
from hoi_agents.training.prior import FrozenPrior, load_prior
from hoi_envs.envs.base import POLICY_HZ
from hoi_envs.metrics.body_track import BodyTrackRecorder
from hoi_envs.metrics.locomotion import track_walking, walking_summary
from hoi_envs.task.features import HAND_DISC_FEATURES_STRUCTURE
from hoi_envs.util.cli import make_parser
from hoi_envs.util.io import write_json

HAND_EPISODE_STEPS: int = 150
"""Steps (5 s) per latent in the hand report: one latent per episode, as ASE evaluates."""
BODY_EPISODE_STEPS: int = 300
"""Steps (10 s) per body episode: long enough for 2-4 target windows of 2-4 s each."""
SPREAD_LATENTS: int = 16
"""Latents rolled out from one start for the fingertip spread."""
SPREAD_STARTS: int = 8
"""Starts the fingertip spread is measured from, each with its own 16 latents (ours): the
spread from one start depends on that start (2.2-3.2 cm for one prior over 8 starts)."""


def _fingertip_slice() -> slice:
    start = 0
    for name, size in HAND_DISC_FEATURES_STRUCTURE.items():
        if name == "fingertip_pos":
            return slice(start, start + size)
        start += size
    raise KeyError("fingertip_pos")  # pragma: no cover


def alignment(prior: FrozenPrior, runs: list[dict[str, Any]], zs: np.ndarray) -> float:
    """Mean ``z·q`` of the frozen encoder over the transitions of each latent's rollout."""
    vals = []
    for r, z in zip(runs, zs):
        q = prior.encode(r["transitions"], r["cond"] if prior.cond_dim else None)
        vals.append(q @ z)
    return float(np.mean(np.concatenate(vals)))


def z_sensitivity(prior: FrozenPrior, obs: np.ndarray, seed: int = 0) -> float:
    """Mean ``|μ(s, z₁) − μ(s, z₂)|`` (over action dims and ``obs`` rows) in units of σ."""
    rng = np.random.default_rng(seed)
    z1, z2 = (sample_latents(len(obs), prior.latent_dim, rng) for _ in range(2))
    diff = np.abs(prior(obs, z1) - prior(obs, z2)).mean()
    log_std = getattr(prior.policy, "log_std", None)
    sigma = float(th.exp(log_std).mean()) if log_std is not None else 1.0
    return float(diff / sigma)


def disc_accuracy(prior: FrozenPrior, agent: np.ndarray, demo: np.ndarray | None) -> dict:
    """Share of agent transitions scored ``D < 0.5`` and of demo transitions ``D > 0.5``."""
    out = {"disc_agent_accuracy": float(np.mean(prior.disc_logits(agent) < 0))}
    if demo is not None:
        out["disc_demo_accuracy"] = float(np.mean(prior.disc_logits(demo) > 0))
    return out


def _demo(prior: FrozenPrior, n: int, seed: int) -> np.ndarray | None:
    """``n`` demo transitions of the motions the prior was trained on (its config's factory)."""
    from hoi_agents.training.run import load_factory

    if prior.kind is None:
        return None
    run = dict(getattr(prior.model, "run_config", None) or {})
    factory = load_factory(run.get("demo_source_factory") or "hoi_envs.motion:demo_source")
    return factory(prior.kind, prior.history_len).sample(n, np.random.default_rng(seed))


def _spread_cm(tips: np.ndarray) -> float:
    """Mean distance (cm) of each fingertip to its mean over rollouts; ``tips`` ``(n, 5, 3)``."""
    return float(100.0 * np.linalg.norm(tips - tips.mean(0), axis=-1).mean())


def _demo_distance_cm(tips: np.ndarray, demo_tips: np.ndarray) -> float:
    """Mean over ``tips`` ``(n, 5, 3)`` of the RMS fingertip distance to the closest demo pose."""
    d = np.sqrt(((tips[:, None] - demo_tips[None]) ** 2).sum(-1).mean(-1))  # (n, m)
    return float(100.0 * d.min(1).mean())


def hand_report(prior: FrozenPrior, n_latents: int = 32, steps: int = HAND_EPISODE_STEPS,
                seed: int = 0) -> dict[str, Any]:  # fmt: skip
    """Hand figures for the prior and both baselines."""
    env = prior.make_env()
    tips = _fingertip_slice()
    frame = slice(prior.transition_dim - prior.disc_obs_dim, prior.transition_dim)
    demo = _demo(prior, 4096, seed)
    demo_tips = None if demo is None else demo[:, frame][:, tips].reshape(-1, 5, 3)
    zs = sample_latents(n_latents, prior.latent_dim, np.random.default_rng(seed))
    spread_rng = np.random.default_rng(seed + 1)
    spread_z = [sample_latents(SPREAD_LATENTS, prior.latent_dim, spread_rng)
                for _ in range(SPREAD_STARTS)]  # fmt: skip
    out: dict[str, Any] = {"kind": "hand", "latents": n_latents, "steps_per_latent": steps}
    for name, act in baseline_actors(prior, seed).items():
        runs = [rollout(env, act, z, steps, seed + i) for i, z in enumerate(zs)]
        agent = np.concatenate([r["transitions"] for r in runs])
        res = {"alignment": alignment(prior, runs, zs)}
        res.update(disc_accuracy(prior, agent, demo if name == "prior" else None))
        if name == "prior":
            res["z_sensitivity_sigma"] = z_sensitivity(
                prior, np.concatenate([r["obs"] for r in runs])
            )
        # One start for all 16 latents, repeated from SPREAD_STARTS starts; zero action has
        # no spread from one start, so each repeat gets 16 starts (the spread the start
        # distribution alone gives).
        spreads = []
        for k in range(SPREAD_STARTS):
            first = seed + 1000 + k * SPREAD_LATENTS
            starts = [first + (i if name == "zero_action" else 0) for i in range(SPREAD_LATENTS)]
            finals = np.stack([
                rollout(env, act, z, steps, s)["transitions"][-1, frame][tips].reshape(5, 3)
                for z, s in zip(spread_z[k], starts)
            ])  # fmt: skip
            spreads.append(_spread_cm(finals))
        res["fingertip_spread_cm"] = float(np.mean(spreads))
        res["fingertip_spread_cm_per_start"] = spreads
        res["spread_from"] = "16 starts" if name == "zero_action" else "one start"
        if demo_tips is not None:
            reached = np.stack([r["transitions"][-1, frame][tips].reshape(5, 3) for r in runs])
            res["demo_pose_distance_cm"] = _demo_distance_cm(reached, demo_tips)
        out[name] = res
    env.close()
    return out


def _windows(infos: list[dict[str, Any]]) -> tuple[np.ndarray, np.ndarray]:
    """Root (horizontal) and wrist target distances at the start and end of each window.

    A window is a run of steps with the same root target (one step windows are skipped).

    Returns:
        ``(root, wrist)``, each ``(n_windows, 2)``: distance at the first and last step.
    """
    root, wrist = [], []
    start = 0
    for t in range(1, len(infos) + 1):
        if t == len(infos) or not np.allclose(infos[t]["root_target"], infos[start]["root_target"]):
            c0, c1 = infos[start]["enc_cond"], infos[t - 1]["enc_cond"]
            if t - 1 > start:
                root.append((np.linalg.norm(c0[:2]), np.linalg.norm(c1[:2])))
                wrist.append((np.linalg.norm(c0[3:]), np.linalg.norm(c1[3:])))
            start = t
    return np.reshape(root, (-1, 2)), np.reshape(wrist, (-1, 2))


def reduction(windows: np.ndarray) -> float | None:
    """``1 − Σ d_end / Σ d_start`` over windows ``(n, 2)`` (None without windows).

    A ratio of sums, not a mean of per-window ratios: a window that starts next to its
    target would otherwise dominate the mean.
    """
    if len(windows) == 0 or windows[:, 0].sum() <= 0:
        return None
    return float(1.0 - windows[:, 1].sum() / windows[:, 0].sum())


def body_report(prior: FrozenPrior, episodes: int = 20, steps: int = BODY_EPISODE_STEPS,
                seed: int = 0, env_overrides: Mapping[str, Any] | None = None,
                ) -> dict[str, Any]:  # fmt: skip
    """Body figures for the prior and both baselines.

    ``env_overrides`` replace the stored env kwargs of the checkpoint for all three (e.g.
    ``{"external_drive": {"share": 1.0}}``: every episode's trunk and right arm driven).
    ``seed`` seeds the latents, the env resets (``seed + i`` for episode ``i``), the random
    baseline, the demo sample and the z-sensitivity latents.
    """
    overrides = dict(env_overrides or {})
    # The recorder only reads each state (pelvis pose, foot points) for the walking figures.
    env = BodyTrackRecorder(prior.make_env(max_episode_steps=steps, **overrides))
    zs = sample_latents(episodes, prior.latent_dim, np.random.default_rng(seed))
    demo = _demo(prior, 4096, seed)
    clips = walking_clips_figures()
    out: dict[str, Any] = {"kind": "body", "episodes": episodes, "episode_s": steps / 30.0,
                           "seed": seed, "env_kwargs": {**prior.env_kwargs, **overrides},
                           "walking_clips": clips}  # fmt: skip
    for name, act in baseline_actors(prior, seed).items():
        runs, walks = [], []
        for i, z in enumerate(zs):
            runs.append(rollout(env, act, z, steps, seed + i))
            # An episode that did not fall ended at the time limit: its last window is cut.
            walks.append(track_walking(env.track(), POLICY_HZ, env.targets,
                                       last_window_cut=not runs[-1]["terminated"]))  # fmt: skip
        lengths = [len(r["infos"]) for r in runs]
        pairs = [_windows(r["infos"]) for r in runs]
        root = np.concatenate([p[0] for p in pairs])
        wrist = np.concatenate([p[1] for p in pairs])
        agent = np.concatenate([r["transitions"] for r in runs])
        res = {
            "upright_share": float(
                np.mean([not r["terminated"] and len(r["infos"]) == steps for r in runs])
            ),
            "mean_episode_steps": float(np.mean(lengths)),
            "root_target_reduction": reduction(root),
            "wrist_target_reduction": reduction(wrist),
            "root_target_dist_start_end_m": root.mean(0).tolist() if len(root) else None,
            "wrist_target_dist_start_end_m": wrist.mean(0).tolist() if len(wrist) else None,
            "target_windows": len(wrist),
            "alignment": alignment(prior, runs, zs),
            "style_reward_mean": float(np.mean(prior.style_reward(agent))),
        }
        res.update(disc_accuracy(prior, agent, demo if name == "prior" else None))
        if name == "prior":
            res["z_sensitivity_sigma"] = z_sensitivity(
                prior, np.concatenate([r["obs"] for r in runs]), seed
            )
        res.update(walking_summary(walks))
        res.update(vs_clips(res["foot_skating"], clips.get("foot_skating")))
        out[name] = res
    env.close()
    return out


#: Logged curves summarised by their first and last 10 % of updates.
TREND_KEYS = ("reward/style", "reward/enc", "reward/task", "enc/alignment", "disc/agent_acc",
              "disc/demo_acc", "train/diversity_bonus", "train/approx_kl_update",
              "train/learning_rate", "rollout/ep_len_mean")  # fmt: skip


def training_log_figures(run_dir: Path) -> dict[str, Any]:
    """samples/s, time split and first/last trends from a run's progress.csv files."""
    rows: list[dict[str, str]] = []
    for path in sorted((run_dir / "logs").glob("seg-*/progress.csv")):
        with open(path, newline="", encoding="utf-8") as fh:
            rows += list(csv.DictReader(fh))

    def col(key: str) -> np.ndarray:
        return np.array([float(r[key]) for r in rows if r.get(key) not in (None, "")])

    out: dict[str, Any] = {"log_rows": len(rows)}
    if not rows:
        return out
    fps = col("time/fps")
    out["samples_per_s"] = float(fps[-1]) if fps.size else None
    steps = col("time/total_timesteps")
    out["steps"] = int(steps[-1]) if steps.size else None
    parts = {k: col(f"time/{k}") for k in ("rollout_s", "ppo_update_s", "disc_update_s",
                                             "relabel_s", "update_s")}  # fmt: skip
    # Shares of the trainer's wall time. NOTE: concurrent PPO and discriminator updates
    # overlap; `update_s` (both together) is their wall time where every row logs it.
    updates = ["update_s"] if parts["update_s"].size == parts["ppo_update_s"].size else [
        "ppo_update_s", "disc_update_s"]  # fmt: skip
    total = sum(float(parts[k].sum()) for k in ("rollout_s", "relabel_s", *updates))
    if total > 0:
        out["time_split"] = {k: float(v.sum()) / total for k, v in parts.items() if v.size}
    for key in TREND_KEYS:
        v = col(key)
        if v.size:
            k = max(1, v.size // 10)
            out[f"{key}_first10pct"] = float(v[:k].mean())
            out[f"{key}_last10pct"] = float(v[-k:].mean())
            out[f"{key}_max"] = float(v.max())
    return out


def report(
    spec: str | Path,
    latents: int = 32,
    episodes: int = 20,
    latest: bool = False,
    env_overrides: Mapping[str, Any] | None = None,
    grasp_test: bool = False,
    seed: int = 0,
) -> dict[str, Any]:
    """The report of a prior (see the module docstring); raises ValueError on an unknown kind.

    A run directory is scored on its kept-best checkpoint, or its newest with ``latest``.
    ``env_overrides`` (body priors only) replace env kwargs of the checkpoint's env.
    ``grasp_test`` (hand priors) adds the latent grasp test on the seen and held-out objects.
    ``seed`` (body priors only; 0 is the fixed seed) seeds the body report.
    """
    run_dir = Path(spec)
    is_run = run_dir.is_dir() and (run_dir / "logs").is_dir()
    prior = load_prior(latest_checkpoint(run_dir) if latest and is_run else spec)
    if is_tracker(prior):
        if env_overrides:
            raise ValueError(f"{prior.source} is a motion tracker: its report takes no env "
                             "overrides")  # fmt: skip
        res = tracker_report(prior, episodes=episodes, seed=seed)
    elif prior.kind == "hand":
        if env_overrides:
            raise ValueError(f"env overrides {dict(env_overrides)} are for body priors; "
                             f"{prior.source} is a hand prior")  # fmt: skip
        res = hand_report(prior, n_latents=latents, seed=seed)
        res["seed"] = seed
        if grasp_test:
            res["latent_grasp"] = split_grasp_test(prior, _progress)
    elif prior.kind == "body":
        res = body_report(prior, episodes=episodes, seed=seed, env_overrides=env_overrides)
    else:
        raise ValueError(f"{prior.source}: config kind {prior.kind!r}; expected hand or body")
    res["checkpoint"] = str(prior.source)
    res["num_timesteps"] = int(prior.model.num_timesteps)
    if is_run:
        res["training"] = training_log_figures(run_dir)
    return res


def _progress(line: str) -> None:
    print(f"latent grasp test: {line}", file=sys.stderr, flush=True)


def grasp_objects_report(spec: str | Path, objects: list[str], latest: bool = False) -> dict:
    """``--grasp-objects``: only the latent grasp test of a hand prior, on these objects.

    Raises:
        ValueError: The prior is not a hand prior.
    """
    run_dir = Path(spec)
    is_run = run_dir.is_dir() and (run_dir / "logs").is_dir()
    prior = load_prior(latest_checkpoint(run_dir) if latest and is_run else spec)
    if prior.kind != "hand":
        raise ValueError(f"--grasp-objects tests hand priors; {prior.source} is a {prior.kind} "
                         "prior")  # fmt: skip
    return {"checkpoint": str(prior.source), **object_grasp_test(prior, objects, _progress)}


def build_parser() -> argparse.ArgumentParser:
    """The parser of ``python -m hoi_agents.report``."""
    p = make_parser("python -m hoi_agents.report", __doc__)
    p.add_argument("prior", help="run directory, shipped prior folder, checkpoint, hand or body")
    p.add_argument("--latents", type=int, default=32, help="hand: fresh latents (episodes)")
    p.add_argument("--episodes", type=int, default=20, help="body: 10 s episodes")
    p.add_argument(
        "--seed",
        type=int,
        default=0,
        help="seed of the latents, env resets and random baseline (default 0)",
    )
    p.add_argument("--out", type=Path, default=None, help="JSON file (default PRIOR/report.json)")
    p.add_argument(
        "--latest", action="store_true", help="a run's newest checkpoint, not its kept-best one"
    )
    p.add_argument(
        "--env-kwargs",
        type=_json_object,
        default=None,
        metavar="JSON",
        help="body: env kwargs over the checkpoint's, a JSON object, e.g. "
        '\'{"external_drive": {"share": 1}}\' (needs --out)',
    )
    p.add_argument(
        "--grasp-objects",
        nargs="+",
        default=None,
        metavar="OBJECT",
        help="hand: run only the latent grasp test on these objects (library names, "
        "NAME@SCALE or mesh paths) and print its JSON (written only with --out)",
    )
    p.add_argument(
        "--no-grasp-test",
        action="store_true",
        help="hand: leave out the latent grasp test (seen and held-out objects, ~2 min)",
    )
    return p


def _json_object(text: str) -> dict[str, Any]:
    """``--env-kwargs``: a JSON object (argparse reports the ValueError as a usage error)."""
    try:
        value = json.loads(text)
    except json.JSONDecodeError as exc:
        raise argparse.ArgumentTypeError(f"not JSON ({exc}): {text!r}") from None
    if not isinstance(value, dict):
        raise argparse.ArgumentTypeError(f"must be a JSON object, got {text!r}")
    return value


def main(argv: list[str] | None = None) -> int:
    """CLI entry point."""
    parser = build_parser()
    args = parser.parse_args(argv)
    if args.env_kwargs and args.out is None:
        parser.error("--env-kwargs needs --out (the prior's own report.json is the one of its "
                     "training env)")  # fmt: skip
    if args.grasp_objects and args.seed:
        parser.error("--seed seeds the report's rollouts; --grasp-objects takes none")
    try:
        if args.grasp_objects:
            res = grasp_objects_report(args.prior, args.grasp_objects, args.latest)
            if args.out is not None:
                write_json(args.out, res, indent=2)
            print(json.dumps(res, indent=2))
            return 0
        res = report(args.prior, args.latents, args.episodes, args.latest, args.env_kwargs,
                     grasp_test=not args.no_grasp_test, seed=args.seed)  # fmt: skip
    except (ValueError, FileNotFoundError) as exc:
        print(f"error: {exc}", file=sys.stderr)
        return 2
    out = args.out
    if out is None:
        folder = Path(args.prior)
        out = (folder if folder.is_dir() else Path(".")) / "report.json"
    write_json(out, res, indent=2)
    print(json.dumps(res, indent=2))
    return 0


if __name__ == "__main__":
    sys.exit(main())
