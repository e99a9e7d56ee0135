"""Synthesise a full-body grasp motion for any object with the trained hand-object policy.

Usage::

    python -m hoi_agents.synthesize --object NAME|MESH_PATH [--trajectory KIND|PATH]
        [--seed N] [--policy DIR] [--grasp-start] --out DIR [--seconds S] [--width W]
        [--height H]

The policy (default: the shipped ``cpu`` policy, ``hoi_agents/training/pretrained/hoi_cpu``)
approaches the table, grasps the object with the right hand and carries it along a target
trajectory in ``FullBodyGrasp-v0``, driving the frozen body and hand priors. ``--object``
is a library name (``python -m smplx_assets objects list`` shows them: box, cylinder,
sphere, mug_procedural, mug, ...) or a mesh file (.obj/.stl/.ply); grasp references for it are
synthesised on first use and cached. ``--trajectory`` is a procedural kind (``lift``,
``lift_line``, ``lift_arc``, ``lift_line_place``, ``lift_arc_place``) or a trajectory
``.npz`` (:meth:`hoi_envs.task.trajectories.Trajectory.to_npz`, world frame); default: the
env's own draw for the seed. ``--grasp-start`` starts with the object already in the right
hand (``FullBodyGrasp-v0(grasp_start=1)``: arm posed by IK at the episode's grasp reference,
fingers at its hinges, table under the object): lifting and carrying without the approach.
Where the env rejects that pose for the seed it starts from the standing pose;
``metrics.json`` says which (``start``).

Writes into ``DIR`` (a new ``DIR/synth-NNN`` when ``DIR`` exists: nothing is overwritten;
``DIR`` naming an existing file is refused before anything runs). The files are written
into a hidden staging folder beside ``DIR`` that is renamed to ``DIR`` once everything is
written (:mod:`hoi_envs.util.staging`): on an error, Ctrl-C or ``SIGTERM`` it is removed,
and one left by a killed run is removed by the next run.

* ``synthesis.mp4`` -- headless render of the rollout (30 fps), encoded while the rollout
  runs (no frames are kept in memory);
* ``motion.npz`` -- per-frame SMPL-X parameters and object poses (the project's export
  format, :mod:`hoi_envs.motion.export`);
* ``contact_sheet.png`` -- twelve frames of the rollout;
* ``metrics.json`` -- the rollout's task figures (stage-1 grasp, grasp success, TTR) and
  the paper's metrics of the motion (:mod:`hoi_envs.metrics.protocol`), also printed.
"""

from __future__ import annotations

import argparse
import os
import sys
import time
from collections.abc import Sequence
from pathlib import Path
from typing import Any

import numpy as np

from hoi_envs.util.cli import make_parser
from hoi_envs.util.contact_sheet import ContactSheet
from hoi_envs.util.io import json_safe, write_json
from hoi_envs.util.rendering import DEFAULT_RENDER_SIZE, ensure_headless_gl
from hoi_envs.util.staging import sigterm_as_exit, staged_dir

ensure_headless_gl()

CONTACT_SHEET_GRID: tuple[int, int] = (3, 4)
"""Rows and columns of the contact sheet."""
DEFAULT_SECONDS: float = 10.0
"""Default length of a synthesis (s): the env's episode (approach, grasp, trajectory)."""


class SynthesisError(ValueError):
    """A bad input of the synthesis (the message names it and what would be valid)."""


def resolve_trajectory(spec: str | None) -> tuple[str | None, Any]:
    """``(kind, None)`` for a procedural kind, ``(None, Trajectory)`` for a file, or neither.

    Raises:
        SynthesisError: Neither a known kind nor a readable trajectory file.
    """
    from hoi_envs.task.trajectories import KINDS, Trajectory

    if spec is None:
        return None, None
    if spec in KINDS:
        return spec, None
    path = Path(spec)
    if not path.is_file():
        raise SynthesisError(
            f"--trajectory {spec!r} is neither a procedural kind ({', '.join(KINDS)}) nor an "
            "existing trajectory .npz file"
        )
    try:
        return None, Trajectory.from_npz(path)
    except ValueError as exc:
        raise SynthesisError(f"--trajectory: {exc}") from exc


def trajectory_of_kind(kind: str) -> Any:
    """An ``after_reset`` hook replacing the episode's trajectory by one of ``kind``.

    The new trajectory starts where the env's own draw starts (the grasp's wrist and root
    targets). NOTE: the reset observation still shows the first target of the env's draw,
    which is the same point up to the env's target noise.
    """
    from hoi_envs.task.trajectories import procedural_trajectory
    from smplx_assets.scene import TABLE_HEIGHT

    def apply(env: Any, rng: np.random.Generator) -> None:
        base = env.unwrapped
        old = base.trajectory
        base.trajectory = procedural_trajectory(
            old.wrist_targets[0], old.root_targets[0], TABLE_HEIGHT, rng, kind=kind
        )

    return apply


def check_output(out: Path) -> None:
    """Check that the results can go to ``out`` (before anything runs).

    ``out`` may be missing (it is created) or an existing folder (the results then go to a
    new ``out/synth-NNN``).

    Raises:
        SynthesisError: ``out`` or a folder above it is a file, or the nearest existing
            folder is not writable.
    """
    if out.exists() and not out.is_dir():
        raise SynthesisError(
            f"--out {out} is an existing file; give a new folder name, or an existing "
            f"folder (the results then go to a new {out}/synth-NNN)"
        )
    parent = out.parent
    while not parent.exists() and parent != parent.parent:
        parent = parent.parent
    if not parent.is_dir():
        raise SynthesisError(f"--out {out}: {parent} is a file, not a folder")
    if not os.access(parent, os.W_OK | os.X_OK):
        raise SynthesisError(f"--out {out}: no permission to write in {parent}")


def _final_dir(out: Path) -> Path:
    """``out`` if it does not exist yet, else a new ``out/synth-NNN`` (never reused)."""
    from hoi_agents.training.checkpoint import new_run_dir

    return out if not out.exists() else new_run_dir(out, "synth")


def synthesize(
    object_spec: str,
    out: str | Path,
    *,
    trajectory: str | None = None,
    seed: int = 0,
    policy: str | Path | None = None,
    seconds: float = DEFAULT_SECONDS,
    width: int = DEFAULT_RENDER_SIZE[0],
    height: int = DEFAULT_RENDER_SIZE[1],
    render: bool = True,
    paper_metrics: bool = True,
    progress_bar: bool = True,
    grasp_start: bool = False,
    scale: float | None = None,
) -> tuple[Path, dict[str, Any]]:
    """Synthesise, render, export and evaluate one rollout (module docstring).

    Returns:
        The output folder and the metrics written to ``metrics.json``.

    Raises:
        SynthesisError: A bad object, trajectory or policy (nothing is written).
    """
    from hoi_agents.hierarchical.rollout import SHIPPED_POLICY, HOIPolicy
    from smplx_assets.objects.library import load_object

    t0 = time.perf_counter()
    out = Path(out)
    check_output(out)
    if seconds <= 0 or width < 16 or height < 16:
        raise SynthesisError(f"need seconds > 0 and a frame of at least 16x16, got {seconds} s, "
                             f"{width}x{height}")  # fmt: skip
    try:
        asset = load_object(object_spec, scale=scale)
    except ValueError as exc:
        raise SynthesisError(f"--object: {exc}") from exc
    kind, traj = resolve_trajectory(trajectory)
    folder = Path(policy) if policy is not None else SHIPPED_POLICY
    try:
        pol = HOIPolicy(folder)
    except (ValueError, FileNotFoundError) as exc:
        raise SynthesisError(f"--policy: {exc}") from exc
    overrides: dict[str, Any] = {"object_name": str(object_spec), "stage": 2}
    if scale is not None:
        overrides["object_scale"] = scale
    if grasp_start:
        overrides.update(grasp_start=1.0, reach_start=0.0)
    if traj is not None:
        overrides["trajectory"] = traj
    print(f"object {asset.name}: preparing the scene (grasp references are synthesised on "
          "first use)", flush=True)  # fmt: skip
    from hoi_envs.grasp.synthesis import GraspSynthesisError

    try:
        env = pol.make_env(**overrides)
    except (ValueError, GraspSynthesisError) as exc:  # e.g. no grasp holds the object
        raise SynthesisError(f"--object {object_spec!r}: {exc}") from exc
    try:
        with staged_dir(out) as tmp:
            try:
                metrics = _run(env, pol, asset, tmp, kind, seed, seconds, width, height, render,
                               paper_metrics, progress_bar)  # fmt: skip
            except ValueError as exc:  # e.g. the env cannot start this episode
                raise SynthesisError(f"--object {object_spec!r} seed {seed}: {exc}") from exc
            metrics.update(object=asset.name, object_spec=str(object_spec), seed=seed,
                           policy=str(folder), trajectory=trajectory or "env",
                           wall_s=time.perf_counter() - t0)  # fmt: skip
            write_json(tmp / "metrics.json", json_safe(metrics), indent=2)
            final = _final_dir(out)
            os.replace(tmp, final)
    finally:
        env.close()
    return final, metrics


def _run(env: Any, pol: Any, asset: Any, tmp: Path, kind: str | None, seed: int,
         seconds: float, width: int, height: int, render: bool, paper_metrics: bool,
         progress_bar: bool) -> dict[str, Any]:  # fmt: skip
    from tqdm import tqdm

    from hoi_agents.hierarchical.rollout import rollout
    from hoi_envs.motion.export import save_smplx_npz
    from hoi_envs.util.rendering import (
        FollowCamera,
        VideoWriter,
        make_renderer,
        render_frame,
        write_png,
    )

    base = env.unwrapped
    fps = float(base.metadata.get("render_fps", 30))
    max_frames = round(seconds * fps) + 1
    renderer = make_renderer(base.model, width, height) if render else None
    if renderer is not None:
        import mujoco

        # NOTE: shadows cost 1.6-2.6x per frame in software rendering (measured, 640x480).
        renderer.scene.flags[mujoco.mjtRndFlag.mjRND_SHADOW] = False
    camera = FollowCamera()
    video = VideoWriter(tmp / "synthesis.mp4", fps=fps) if renderer is not None else None
    sheet = ContactSheet(CONTACT_SHEET_GRID)

    def film(e: Any) -> None:
        # Each frame goes to the encoder and the sheet's sampler at once; returning None
        # keeps it out of the rollout's frame list.
        frame = render_frame(renderer, e.unwrapped.data, camera)
        video.append(frame)
        sheet.add(frame)

    bar = tqdm(total=max_frames, desc="synthesising", unit="frame", disable=not progress_bar)
    try:
        run = rollout(
            env, pol, seed, max_frames=max_frames,
            on_frame=film if video is not None else None,
            after_reset=trajectory_of_kind(kind) if kind is not None else None,
            progress=bar.update,
        )  # fmt: skip
        if video is not None:
            video.close()
    except BaseException:
        if video is not None:
            video.abort()
        raise
    finally:
        bar.close()
        if renderer is not None:
            renderer.close()
    record = run.motion_record(base.model, object_name=asset.name)
    save_smplx_npz(tmp / "motion.npz", record)
    start = "grasped" if getattr(base, "grasped_start", False) else "standing"
    metrics: dict[str, Any] = {"rollout": run.summary(), "fps": fps, "start": start}
    if video is not None:
        metrics["video_codec"] = video.codec
        write_png(sheet.image(fps), tmp / "contact_sheet.png")
    if paper_metrics:
        from hoi_envs.metrics.protocol import MotionEvaluator

        metrics["paper_metrics"] = MotionEvaluator(asset).evaluate(record)
    return metrics


def format_metrics(metrics: dict[str, Any]) -> str:
    """A short human-readable table of ``metrics``."""
    r = metrics["rollout"]
    ended = "by a fall/drop" if r["terminated"] else "at the time limit"
    lines = [f"object {metrics['object']}  seed {metrics['seed']}  {r['seconds']:.1f} s "
             f"({r['frames']} frames, {metrics.get('start', 'standing')} start)",
             f"  stage-1 grasp      {r['stage1_grasp']} (frame {r['stage1_grasp_frame']})",
             f"  grasp success      {r['grasp_success']}",
             f"  TTR                {r['ttr']}  ({r['targets_reached']}/{r['targets']} targets)",
             f"  carried (10 cm up) {r['carry_s']:.2f} s  (highest rise {r['max_rise_m']:.3f} m)",
             f"  episode ended      {ended}"]  # fmt: skip
    for phase, values in metrics.get("paper_metrics", {}).items():
        if phase == "info" or not isinstance(values, dict):
            continue
        shown = ", ".join(f"{k}={v:.4g}" for k, v in values.items() if isinstance(v, float))
        lines.append(f"  {phase:<18} {shown}")
    return "\n".join(lines)


def build_parser() -> argparse.ArgumentParser:
    """The ``python -m hoi_agents.synthesize`` argument parser."""
    p = make_parser("python -m hoi_agents.synthesize", __doc__)
    p.add_argument("--object", required=True, help="library object name or mesh file path")
    p.add_argument("--scale", type=float, default=None,
                   help="multiplier on the mesh's units (default: library's; files 1)")  # fmt: skip
    p.add_argument("--trajectory", default=None, help="procedural kind or trajectory .npz")
    p.add_argument("--seed", type=int, default=0, help="scene and episode seed")
    p.add_argument("--policy", type=Path, default=None,
                   help="HOI policy folder (default: the shipped cpu policy)")  # fmt: skip
    p.add_argument("--grasp-start", action="store_true",
                   help="start with the object in the right hand (no approach)")  # fmt: skip
    p.add_argument("--out", type=Path, required=True, help="output folder")
    p.add_argument("--seconds", type=float, default=DEFAULT_SECONDS,
                   help="length of the synthesised sequence (s)")  # fmt: skip
    p.add_argument("--width", type=int, default=DEFAULT_RENDER_SIZE[0], help="video width (px)")
    p.add_argument("--height", type=int, default=DEFAULT_RENDER_SIZE[1],
                   help="video height (px)")  # fmt: skip
    p.add_argument("--no-video", action="store_true", help="skip rendering (mp4, contact sheet)")
    p.add_argument("--no-paper-metrics", action="store_true",
                   help="skip the paper's motion metrics (GD, FS, IV, ID, CR)")  # fmt: skip
    p.add_argument("--no-progress-bar", action="store_true", help="no progress bar")
    return p


def main(argv: Sequence[str] | None = None) -> int:
    """CLI entry point; returns the exit code (2 on bad input, nothing written)."""
    import torch as th

    args = build_parser().parse_args(argv)
    th.set_num_threads(1)
    # SIGTERM ends the run through the clean-up code (the staging folder is removed).
    with sigterm_as_exit():
        try:
            final, metrics = synthesize(
                args.object, args.out, trajectory=args.trajectory, seed=args.seed,
                policy=args.policy, seconds=args.seconds, width=args.width, height=args.height,
                render=not args.no_video, paper_metrics=not args.no_paper_metrics,
                progress_bar=not args.no_progress_bar, grasp_start=args.grasp_start,
                scale=args.scale,
            )  # fmt: skip
        except SynthesisError as exc:
            print(f"error: {exc}", file=sys.stderr)
            return 2
    print(format_metrics(metrics))
    print(f"\nwrote {final}/ ({', '.join(sorted(p.name for p in final.iterdir()))})")
    return 0


if __name__ == "__main__":
    sys.exit(main())
