"""``make evaluate``: the paper's metrics (Table 2 layout) for policies or motion files.

Usage::

    python -m hoi_agents.evaluate (--policy RUN_DIR | --motion FILE.npz [FILE ...]
        | --reference-clips PATH [PATH ...]) --object NAME --out DIR [--split NAME]
        [--episodes N] [--episode-steps N] [--smooth SIGMA | --with-and-without-smoothing]
        [--seed S] [--label NAME] [--env ENV_ID] [--smplx-model SMPLX_NEUTRAL.npz]

* ``--motion``: motions from anywhere in our SMPL-X export format
  (:mod:`hoi_envs.motion.export`), e.g. another method's output.
* ``--reference-clips``: reference motions (files or folders of ``.npz`` in the same
  format); their row is labelled ``GT`` as in the paper's Table 2.
* ``--policy``: rolls out a trained policy. A skill-prior run directory
  (:mod:`hoi_agents.training.checkpoint`) is loaded with
  :func:`~hoi_agents.training.prior.load_prior` and driven with one latent ``z`` per
  episode, drawn uniformly on the sphere from the seed. The env is the run's own
  (``config.yaml``) or ``--env``. Every episode's states become a
  :class:`~hoi_envs.motion.export.MotionRecord` (exported to ``DIR/motions``) and are
  evaluated like any motion file. A FullBodyGrasp policy plugs into the same path: an env
  whose model has the ``object_root`` joint gives the object poses from its states, and
  ``info["phase"]`` / ``info["wrist_target"]`` give the phase and wrist targets; for envs
  without an object (the priors) the object stands still where the evaluation scene puts it.

* ``--smplx-model``: your own SMPL-X model file (``SMPLX_NEUTRAL.npz`` from
  https://smpl-x.is.tue.mpg.de, licensed for non-commercial research; never shipped with
  this toolkit, never commit it). With it GD, FS, CR, IV and ID are computed on the SMPL-X
  mesh posed by linear blend skinning of each motion's parameters and betas, as in the
  paper (appendix C.1); without it on surface points of the simulated humanoid
  (:mod:`hoi_envs.metrics.protocol`). ``metrics.json`` records which (``info.vertices``).

Outputs in ``DIR`` (a new ``DIR/eval-NNN`` subfolder when ``DIR`` exists, so an earlier
evaluation is never overwritten): ``metrics.json`` (table in display units, per-object and
per-motion results in SI units, the arguments), ``metrics.md`` (the table) and
``metrics.png`` (bar charts). ``--split`` names the evaluation split in the outputs
(default ``test``). A run that fails leaves no output folder behind.
Everything is deterministic for a seed.
"""

from __future__ import annotations

import argparse
import json
import shutil
import sys
from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from hoi_envs.metrics import DEFAULT_SIGMA_FRAMES, metrics_table_json, write_metrics_table
from hoi_envs.metrics.aggregation import aggregate, table_row
from hoi_envs.metrics.protocol import EvaluationConfig, MotionEvaluator
from hoi_envs.motion.export import MotionRecord, load_smplx_npz, record_from_qpos, save_smplx_npz
from hoi_envs.util.cli import make_parser
from hoi_envs.util.io import json_safe, write_text

GT_LABEL = "GT"

DEFAULT_SPLIT = "test"
"""``--split`` when none is given: the name recorded in the outputs."""


@dataclass
class PolicyEpisode:
    """One rollout: the env's states and model, and the motion record made from them.

    Attributes:
        qpos: ``(T, nq)`` states of the env's model, the reset state first.
        model: The env's ``MjModel``.
        record: The motion in our export format (object poses in the evaluation scene).
        returns: Sum of the env rewards (NaN for a hand-object rollout, which records none).
        summary: A hand-object rollout's task figures (``Rollout.summary``), None for a prior.
    """

    qpos: np.ndarray
    model: Any
    record: MotionRecord
    returns: float
    summary: dict[str, Any] | None = None


def rollout_hoi_policy(
    folder: str | Path, *, episodes: int, seed: int, object_name: str
) -> list[PolicyEpisode]:
    """Roll out a hand-object policy folder on ``object_name`` as its report does.

    Episode ``k`` is ``rollout(env, policy, seed + k)`` in the policy's own env
    (``HOIPolicy.make_env``: the standing start, stage 2, a drop ends the episode), and its
    record is ``Rollout.motion_record``, so the protocol's grasp success and TTR are the
    rollout summary's.

    Args:
        folder: HOI run folder or shipped policy folder.
        episodes: Number of episodes.
        seed: Seed of the first episode.
        object_name: Library object name or mesh path.
    """
    from hoi_agents.hierarchical.rollout import HOIPolicy, rollout

    pol = HOIPolicy(folder)
    env = pol.make_env(object_name=object_name, stage=2)
    try:
        out = []
        for k in range(episodes):
            run = rollout(env, pol, seed + k)
            model = env.unwrapped.model
            record = run.motion_record(model, object_name=object_name)
            out.append(PolicyEpisode(run.qpos, model, record, float("nan"), run.summary()))
        return out
    finally:
        env.close()


def output_dir(path: str | Path) -> Path:
    """``path`` if it can be created now, else a new ``path/eval-NNN`` (never reused)."""
    from hoi_agents.training.checkpoint import new_run_dir

    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    try:
        path.mkdir()
        return path
    except FileExistsError:
        return new_run_dir(path, "eval")


def collect_motion_files(paths: Sequence[str | Path]) -> list[Path]:
    """``.npz`` files from files and folders (sorted within a folder).

    Raises:
        FileNotFoundError: For a missing path or a folder without ``.npz`` files.
    """
    files: list[Path] = []
    for p in map(Path, paths):
        if p.is_dir():
            found = sorted(p.glob("*.npz"))
            if not found:
                raise FileNotFoundError(f"no .npz motion files in {p}")
            files += found
        elif p.is_file():
            files.append(p)
        else:
            raise FileNotFoundError(f"motion file {p} does not exist")
    return files


def rollout_policy(
    run_dir: str | Path,
    *,
    episodes: int,
    seed: int,
    env_id: str | None = None,
    max_steps: int | None = None,
    object_name: str | None = None,
    object_rest: np.ndarray | None = None,
) -> list[PolicyEpisode]:
    """Roll out a trained prior deterministically, one latent per episode.

    Args:
        run_dir: Run directory, shipped prior folder, checkpoint file, or ``hand``/``body``.
        episodes: Number of episodes.
        seed: Episode ``k`` resets the env with ``seed + k`` and draws its latent from
            ``default_rng([seed, k])``.
        env_id: Env id (default: the one stored in the checkpoint, with its kwargs).
        max_steps: Cap on the policy steps per episode (default: the env's time limit).
        object_name: Object name stored in the records.
        object_rest: ``(7,)`` object pose (position, quaternion ``w, x, y, z``) recorded
            for every frame when the env has no object (e.g. the evaluation scene's resting
            pose, :func:`object_rest_pose`); None: no object poses then.

    Returns:
        The episodes.
    """
    import gymnasium as gym

    from hoi_agents.adversarial.latents import sample_latents
    from hoi_agents.training.prior import load_prior
    from hoi_envs.motion.export import OBJECT_JOINT
    from smplx_assets.humanoid.body import neutral_body

    prior = load_prior(run_dir)
    # The env the prior was trained in (id and kwargs from its checkpoint) unless overridden.
    if env_id is None or env_id == prior.env_id:
        env = prior.make_env()
    else:
        env = gym.make(env_id)
    try:
        base = env.unwrapped
        model = base.model
        # NOTE: the envs keep their SceneConfig private; its body interprets SMPL-X transl.
        scene = getattr(base, "_scene", None)
        body = getattr(scene, "body", None) or neutral_body()
        fps = float(base.metadata.get("render_fps", 30))
        has_object = OBJECT_JOINT in [model.joint(j).name for j in range(model.njnt)]
        out = []
        for k in range(episodes):
            obs, info = env.reset(seed=seed + k)
            z = sample_latents(1, prior.latent_dim, np.random.default_rng([seed, k]))[0]
            qpos, phases, targets, total = [base.data.qpos.copy()], [], [], 0.0
            phases.append(info.get("phase"))
            targets.append(info.get("wrist_target"))
            steps = 0
            while True:
                obs, reward, terminated, truncated, info = env.step(prior(obs, z))
                total += float(reward)
                steps += 1
                qpos.append(base.data.qpos.copy())
                phases.append(info.get("phase"))
                targets.append(info.get("wrist_target"))
                if terminated or truncated or (max_steps is not None and steps >= max_steps):
                    break
            q = np.array(qpos)
            kwargs: dict[str, Any] = {"object_name": object_name}
            if not has_object and object_rest is not None:
                kwargs["object_pos"] = np.tile(object_rest[:3], (len(q), 1))
                kwargs["object_quat"] = np.tile(object_rest[3:], (len(q), 1))
            if all(p is not None for p in phases):
                kwargs["phase"] = np.asarray(phases, dtype=float)
            if all(t is not None for t in targets):
                tg = np.asarray(targets, dtype=float)
                change = np.r_[True, np.any(tg[1:] != tg[:-1], axis=1)]
                kwargs["wrist_targets"] = tg[change]
                kwargs["wrist_target_frames"] = np.flatnonzero(change)
            record = record_from_qpos(q, model, body.smplx_pelvis, fps, **kwargs)
            out.append(PolicyEpisode(q, model, record, total))
        return out
    finally:
        env.close()


def object_rest_pose(model: Any) -> np.ndarray:
    """``(7,)`` resting pose of the object in a scene model (``qpos0`` of its free joint)."""
    from hoi_envs.motion.export import OBJECT_JOINT

    adr = int(model.joint(OBJECT_JOINT).qposadr[0])
    return model.qpos0[adr : adr + 7].copy()


def evaluate_records(
    records: Sequence[MotionRecord],
    names: Sequence[str],
    evaluator: MotionEvaluator,
    sigmas: Sequence[float],
) -> dict[float, dict[str, Any]]:
    """Per smoothing sigma: per-motion results, per-object and overall aggregates."""
    out = {}
    for sigma in sigmas:
        per_motion = []
        for name, rec in zip(names, records):
            res = evaluator.evaluate(rec, smooth_sigma=sigma)
            per_motion.append({"name": name, "object": evaluator.obj.name, **res})
        out[sigma] = {
            "per_motion": per_motion,
            "per_object": {evaluator.obj.name: aggregate(per_motion)},
            "overall": aggregate(per_motion),
        }
    return out


def _row_label(label: str, sigma: float, both: bool) -> str:
    if not both:
        return label
    return f"{label} w/o smoothing" if sigma == 0 else label


def build_parser() -> argparse.ArgumentParser:
    """The parser of ``python -m hoi_agents.evaluate``."""
    p = make_parser("python -m hoi_agents.evaluate", __doc__)
    src = p.add_mutually_exclusive_group(required=True)
    src.add_argument("--policy", type=Path, help="run directory (or checkpoint) of a policy")
    src.add_argument("--motion", type=Path, nargs="+", help="motion .npz files / folders")
    src.add_argument("--reference-clips", type=Path, nargs="+", help="reference motions (GT)")
    p.add_argument("--object", required=True, help="object library name or mesh path")
    p.add_argument("--split", default=DEFAULT_SPLIT, help="name of the evaluation split (recorded)")
    p.add_argument("--out", type=Path, required=True, help="output folder")
    p.add_argument(
        "--episodes",
        type=int,
        default=None,
        help="policy episodes (default 10) / first N motion files (default all)",
    )
    p.add_argument("--episode-steps", type=int, default=None, help="cap on policy steps")
    p.add_argument("--env", default=None, help="env id of --policy (default: the run's)")
    smooth = p.add_mutually_exclusive_group()
    smooth.add_argument(
        "--smooth",
        type=float,
        default=0.0,
        metavar="SIGMA",
        help="Gaussian smoothing sigma in frames (0: none)",
    )
    smooth.add_argument("--with-and-without-smoothing", action="store_true",
                        help=f"two rows: raw and smoothed (sigma {DEFAULT_SIGMA_FRAMES} "
                             "frames, or --sigma)")  # fmt: skip
    p.add_argument("--sigma", type=float, default=DEFAULT_SIGMA_FRAMES,
                   help="sigma of --with-and-without-smoothing")  # fmt: skip
    p.add_argument("--seed", type=int, default=0, help="seed of the policy rollouts")
    p.add_argument("--label", default=None, help="row label (default Ours, GT for references)")
    p.add_argument(
        "--sdf-resolution",
        type=int,
        default=EvaluationConfig.sdf_resolution,
        help="nodes per axis of the object's signed-distance grid",
    )
    p.add_argument(
        "--smplx-model",
        type=Path,
        default=None,
        help="your own licensed SMPL-X .npz model file (never shipped): evaluate on the "
        "posed SMPL-X mesh instead of the simulated humanoid's geoms",
    )
    return p


def _parse(argv: Sequence[str] | None) -> argparse.Namespace:
    p = build_parser()
    args = p.parse_args(argv)
    if args.smplx_model is not None and not args.smplx_model.is_file():
        what = "a directory" if args.smplx_model.is_dir() else "missing"
        p.error(f"--smplx-model {args.smplx_model} is {what}; expected an SMPL-X .npz file")
    if args.policy is not None and not args.policy.exists():
        p.error(f"--policy {args.policy} does not exist; expected a run directory or checkpoint")
    if args.out.exists() and not args.out.is_dir():
        p.error(f"--out {args.out} is a file; expected a folder")
    if args.episodes is not None and args.episodes < 1:
        p.error(f"--episodes must be >= 1, got {args.episodes}")
    if args.smooth < 0 or args.sigma <= 0:
        p.error("--smooth must be >= 0 and --sigma > 0")
    return args


def run(args: argparse.Namespace) -> Path:
    """Evaluate as the parsed arguments say; returns the output folder."""
    from hoi_agents.cli.plots import plot_metrics
    from smplx_assets.objects.library import load_object

    if args.policy is None:
        # NOTE: the motion files are read first: a bad file stops the run before the object's
        # signed-distance grid is built.
        files = collect_motion_files(args.motion or args.reference_clips)
        files = files[: args.episodes] if args.episodes else files
        records = [load_smplx_npz(f) for f in files]
    obj = load_object(args.object)
    evaluator = MotionEvaluator(
        obj,
        config=EvaluationConfig(sdf_resolution=args.sdf_resolution),
        smplx_model=args.smplx_model,
    )
    if args.policy is not None:
        from hoi_agents.hierarchical.trainer import is_hoi_run

        if is_hoi_run(args.policy):
            episodes = rollout_hoi_policy(
                args.policy, episodes=args.episodes or 10, seed=args.seed, object_name=args.object
            )
        else:
            episodes = rollout_policy(
                args.policy,
                episodes=args.episodes or 10,
                seed=args.seed,
                env_id=args.env,
                max_steps=args.episode_steps,
                object_name=obj.name,
                object_rest=object_rest_pose(evaluator.model),
            )
        records = [e.record for e in episodes]
        names = [f"episode_{k:03d}" for k in range(len(records))]
        motion_files = dict(zip(names, records))
        source = {"policy": str(args.policy), "returns": [e.returns for e in episodes]}
        if all(e.summary is not None for e in episodes):
            source["rollouts"] = [e.summary for e in episodes]
    else:
        names = [str(f) for f in files]
        motion_files = {}
        source = {"motion_files": names}
    label = args.label or (GT_LABEL if args.reference_clips else "Ours")
    both = args.with_and_without_smoothing
    sigmas = [0.0, args.sigma] if both else [args.smooth]
    results = evaluate_records(records, names, evaluator, sigmas)
    rows = {_row_label(label, s, both): table_row(r["overall"]) for s, r in results.items()}
    doc = {
        "split": args.split,
        "object": obj.name,
        "seed": args.seed,
        "source": source,
        "table": metrics_table_json(rows),
        "results": {
            _row_label(label, s, both): {"smooth_sigma": s, **r} for s, r in results.items()
        },
        "args": vars(args),
    }
    text = json.dumps(json_safe(doc), indent=2, ensure_ascii=False)
    # NOTE: the folder is created only now, once everything is computed, and removed if
    # writing fails: a failed run must not leave a folder that pushes the next to eval-NNN.
    out = output_dir(args.out)
    try:
        for name, rec in motion_files.items():
            save_smplx_npz(out / "motions" / f"{name}.npz", rec)
        write_text(out / "metrics.json", text + "\n")
        write_metrics_table(rows, out / "metrics.md")
        plot_metrics(out / "metrics.json", out / "metrics.png")
    except BaseException:
        shutil.rmtree(out, ignore_errors=True)
        raise
    return out


def main(argv: Sequence[str] | None = None) -> int:
    """CLI entry point; returns the exit code."""
    args = _parse(argv)
    try:
        out = run(args)
    except (OSError, ValueError) as exc:
        # ObjectError / MotionFormatError are ValueErrors naming the file; an OSError
        # (a folder where a file was expected, no permission) names its path too.
        print(f"error: {exc}", file=sys.stderr)
        return 2
    print((out / "metrics.md").read_text(encoding="utf-8"))
    print(f"wrote {out / 'metrics.json'}, {out / 'metrics.md'} and {out / 'metrics.png'}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
