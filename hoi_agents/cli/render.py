"""``make render``: a headless video of a motion file or of a policy rollout.

Usage::

    python -m hoi_agents.render (--motion FILE.npz | --policy RUN_DIR [--env ENV_ID])
        --out FILE.mp4 [--width 640] [--height 480] [--fps auto] [--overlay]
        [--object NAME] [--episode-steps N] [--seed S]

A motion (our SMPL-X export format, :mod:`hoi_envs.motion.export`) is replayed kinematically
in the full scene with its object (``--object`` overrides the record's ``object_name``;
the table stands at the record's ``table_pos``, else under the object's first pose). A
policy is rolled out deterministically as in :func:`hoi_agents.cli.evaluate.rollout_policy` and
its states are replayed in the env's own model. A camera follows the pelvis (the wrist for
the detached hand); each frame goes to the mp4 encoder as it is rendered
(:class:`hoi_envs.util.rendering.VideoWriter`: H.264 when available, else mp4v; the file
appears only once complete) at the motion's frame rate (``--fps auto``; the sim's 30 Hz for
rollouts).

``--overlay`` adds the frame / time and the task phase as text, and the wrist targets as
red spheres (the active one opaque) through MuJoCo scene user geoms.
"""

from __future__ import annotations

import argparse
import json
import sys
from collections.abc import Sequence
from pathlib import Path
from typing import Any

import numpy as np

from hoi_envs.util.cli import make_parser
from hoi_envs.util.rendering import (
    DEFAULT_HEIGHT,
    DEFAULT_WIDTH,
    FollowCamera,
    VideoWriter,
    ensure_headless_gl,
    make_renderer,
)

ensure_headless_gl()

import mujoco  # noqa: E402

from hoi_envs.motion.export import MotionRecord, load_smplx_npz, qpos_from_record  # noqa: E402
from hoi_envs.task.phase import PHASE_VALUES, Phase  # noqa: E402

TARGET_RADIUS_VIS: float = 0.025
"""Radius (m) of the wrist-target marker spheres."""


def _phase_name(eta: float) -> str:
    return Phase(int(np.argmin(np.abs(np.asarray(PHASE_VALUES) - eta)))).name


def active_targets(record: MotionRecord) -> np.ndarray:
    """``(T,)`` index of the wrist target active in each frame (-1 before the first).

    Without activation frames every target counts as shown from frame 0 (index -1 then
    means "show all alike").
    """
    n = record.n_frames
    if record.wrist_targets is None or record.wrist_target_frames is None:
        return np.full(n, -1)
    frames = record.wrist_target_frames
    return np.searchsorted(frames, np.arange(n), side="right") - 1


def _add_marker(scene: Any, pos: np.ndarray, rgba: tuple[float, float, float, float]) -> None:
    if scene.ngeom >= scene.maxgeom:
        return
    mujoco.mjv_initGeom(
        scene.geoms[scene.ngeom],
        mujoco.mjtGeom.mjGEOM_SPHERE,
        np.array([TARGET_RADIUS_VIS, 0.0, 0.0]),
        np.asarray(pos, dtype=np.float64),
        np.eye(3).reshape(-1),
        np.asarray(rgba, dtype=np.float32),
    )
    scene.ngeom += 1


def _overlay_text(frame: np.ndarray, lines: Sequence[str]) -> np.ndarray:
    import cv2

    h = frame.shape[0]
    scale = max(0.3, h / 960)
    out = np.ascontiguousarray(frame)
    for i, text in enumerate(lines):
        y = int((i + 1) * 26 * scale * 1.6)
        cv2.putText(out, text, (8, y), cv2.FONT_HERSHEY_SIMPLEX, scale, (0, 0, 0), 3, cv2.LINE_AA)
        cv2.putText(out, text, (8, y), cv2.FONT_HERSHEY_SIMPLEX, scale, (255, 255, 255), 1,
                    cv2.LINE_AA)  # fmt: skip
    return out


def render_states(
    model: mujoco.MjModel,
    qpos: np.ndarray,
    fps: float,
    out: str | Path,
    *,
    width: int = DEFAULT_WIDTH,
    height: int = DEFAULT_HEIGHT,
    record: MotionRecord | None = None,
    overlay: bool = False,
    camera: FollowCamera | None = None,
) -> dict[str, Any]:
    """Render ``(T, nq)`` states of ``model`` to an mp4 (kinematic replay).

    Args:
        model: The model the states belong to.
        qpos: ``(T, nq)`` states.
        fps: Video frame rate.
        out: mp4 path.
        width: Frame width (px).
        height: Frame height (px).
        record: The motion the states come from (phase and targets for the overlay).
        overlay: Draw frame/phase text and wrist-target markers.
        camera: Follow camera (default :class:`FollowCamera`).

    Returns:
        ``{"video", "codec", "frames", "fps", "width", "height"}``.
    """
    q = np.asarray(qpos, dtype=np.float64)
    if q.ndim != 2 or q.shape[1] != model.nq or len(q) == 0:
        raise ValueError(f"qpos must have shape (T >= 1, {model.nq}), got {q.shape}")
    data = mujoco.MjData(model)
    camera = camera or FollowCamera()
    active = active_targets(record) if record is not None else np.full(len(q), -1)
    renderer = make_renderer(model, width, height)
    try:
        with VideoWriter(out, fps=fps) as video:
            for t, state in enumerate(q):
                data.qpos[:] = state
                mujoco.mj_forward(model, data)
                cam = mujoco.MjvCamera()
                camera.apply(model, data, cam)
                renderer.update_scene(data, camera=cam)
                lines = [f"frame {t}  t={t / fps:.2f}s"]
                if overlay and record is not None:
                    if record.wrist_targets is not None:
                        for k, target in enumerate(record.wrist_targets):
                            alpha = 0.9 if k == active[t] or active[t] < 0 else 0.25
                            _add_marker(renderer.scene, target, (0.9, 0.1, 0.1, alpha))
                    if record.phase is not None:
                        eta = float(record.phase[t])
                        lines.append(f"phase {eta:.1f} {_phase_name(eta)}")
                frame = renderer.render()
                video.append(_overlay_text(frame.copy(), lines) if overlay else frame)
    finally:
        renderer.close()
    w, h = video.size
    return {"video": str(out), "codec": video.codec, "frames": video.frames, "fps": fps,
            "width": w, "height": h}  # fmt: skip


def _table_pos(record: MotionRecord, obj: Any) -> tuple[tuple[float, float], float] | None:
    """Table centre (x, y) and top height: the record's, else under the first object pose."""
    from smplx_assets.scene import TABLE_HALF_SIZE

    if record.table_pos is not None:
        x, y, z = record.table_pos
        return (float(x), float(y)), float(z) + TABLE_HALF_SIZE[2]
    if not record.has_object:
        return None
    rot = record.object_rotations()[0]
    mesh = obj.load_mesh()
    lowest = float((mesh.vertices @ rot.T + record.object_transl[0])[:, 2].min())
    x, y = record.object_transl[0, :2]
    return (float(x), float(y)), lowest


def render_motion(
    record: MotionRecord,
    out: str | Path,
    *,
    object_name: str | None = None,
    width: int = DEFAULT_WIDTH,
    height: int = DEFAULT_HEIGHT,
    fps: float | None = None,
    overlay: bool = False,
) -> dict[str, Any]:
    """Replay a motion in the full scene (with its object and table) to an mp4.

    Args:
        record: The motion.
        out: mp4 path.
        object_name: Object to show (default ``record.object_name``; none: no object).
        width: Frame width (px).
        height: Frame height (px).
        fps: Video frame rate (default the motion's).
        overlay: See :func:`render_states`.

    Returns:
        As :func:`render_states`.
    """
    from smplx_assets.humanoid.body import neutral_body
    from smplx_assets.objects.library import load_object
    from smplx_assets.scene import SceneConfig, build_scene

    name = object_name or record.object_name
    obj = load_object(name) if name is not None and record.has_object else None
    body = neutral_body()
    cfg = SceneConfig(variant="full", body=body, object=obj)
    if obj is not None:
        placed = _table_pos(record, obj)
        if placed is not None:
            cfg = SceneConfig(variant="full", body=body, object=obj, table_pos_xy=placed[0],
                              table_height=placed[1])  # fmt: skip
    model = build_scene(cfg)
    qpos = qpos_from_record(record, model, body.smplx_pelvis)
    return render_states(model, qpos, fps or record.fps, out, width=width, height=height,
                         record=record, overlay=overlay)  # fmt: skip


#: Follow camera of a model without a pelvis (the detached hand): close on the wrist.
HAND_CAMERA = FollowCamera(body="right_wrist", distance=0.35, azimuth=60.0, elevation=-20.0,
                           lookat_offset=(-0.07, 0.0, -0.02))  # fmt: skip


def camera_for(model) -> FollowCamera:
    """The pelvis camera for the humanoid; :data:`HAND_CAMERA` for a model without a pelvis."""
    if mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_BODY, "pelvis") >= 0:
        return FollowCamera()
    return HAND_CAMERA


def build_parser() -> argparse.ArgumentParser:
    """The parser of ``python -m hoi_agents.render``."""
    p = make_parser("python -m hoi_agents.render", __doc__)
    src = p.add_mutually_exclusive_group(required=True)
    src.add_argument("--motion", type=Path, help="motion .npz (our SMPL-X export format)")
    src.add_argument(
        "--policy", type=Path, help="run directory, shipped prior folder or checkpoint of a policy"
    )
    p.add_argument("--env", default=None, help="env id of --policy (default: the run's)")
    p.add_argument("--out", type=Path, required=True, help="mp4 path")
    p.add_argument("--width", type=int, default=DEFAULT_WIDTH, help="frame width (px)")
    p.add_argument("--height", type=int, default=DEFAULT_HEIGHT, help="frame height (px)")
    p.add_argument("--fps", default="auto", help="'auto' (the motion's / sim's) or a number")
    p.add_argument("--overlay", action="store_true", help="phase text and target markers")
    p.add_argument("--object", default=None, help="object to show (default the motion's)")
    p.add_argument("--episode-steps", type=int, default=150, help="policy steps to film")
    p.add_argument("--seed", type=int, default=0, help="seed of the policy rollout")
    return p


def _parse(argv: Sequence[str] | None) -> argparse.Namespace:
    p = build_parser()
    args = p.parse_args(argv)
    if args.fps != "auto":
        try:
            args.fps = float(args.fps)
        except ValueError:
            p.error(f"--fps must be 'auto' or a number, got {args.fps!r}")
        if args.fps <= 0:
            p.error(f"--fps must be positive, got {args.fps}")
    else:
        args.fps = None
    if args.width < 16 or args.height < 16:
        p.error(f"--width/--height must be >= 16, got {args.width}x{args.height}")
    return args


def main(argv: Sequence[str] | None = None) -> int:
    """CLI entry point; returns the exit code."""
    args = _parse(argv)
    try:
        if args.motion is not None:
            record = load_smplx_npz(args.motion)
            summary = render_motion(record, args.out, object_name=args.object, width=args.width,
                                    height=args.height, fps=args.fps,
                                    overlay=args.overlay)  # fmt: skip
        else:
            from hoi_agents.cli.evaluate import rollout_policy

            (episode,) = rollout_policy(args.policy, episodes=1, seed=args.seed, env_id=args.env,
                                        max_steps=args.episode_steps)  # fmt: skip
            summary = render_states(episode.model, episode.qpos, args.fps or episode.record.fps,
                                    args.out, width=args.width, height=args.height,
                                    record=episode.record, overlay=args.overlay,
                                    camera=camera_for(episode.model))  # fmt: skip
    except (FileNotFoundError, ValueError) as exc:
        print(f"error: {exc}", file=sys.stderr)
        return 2
    print(json.dumps(summary, indent=2))
    return 0


if __name__ == "__main__":
    sys.exit(main())
