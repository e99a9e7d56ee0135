"""Command line of the motion library.

Usage::

    python -m hoi_envs.motion list [--category hand|body] [--group hand|body|deepmimic|grasp]
    python -m hoi_envs.motion info CLIP
    python -m hoi_envs.motion render CLIP OUT.mp4 [--width W --height H --every N]
    python -m hoi_envs.motion export CLIP OUT.npz
    python -m hoi_envs.motion stats [--json]
    python -m hoi_envs.motion import grab|amass|bvh PATH [--out DIR] [--smplx-model PATH]
        [--fps 30] [--subject-mesh PLY] [--object-rotation-as-given] [--scale S]
        [--joint-map MAP.yaml|MAP.json]

``CLIP`` is a library name (``list``) or a clip ``.npz`` file (what ``import`` writes).
``render`` plays the clip on the environment model of its category (BodyPrior-v0's
humanoid on the floor, or HandPrior-v0's detached hand) with a follow camera, headless.
``export`` writes the clip's SMPL-X parameters (``transl``, ``global_orient``,
``body_pose``, ``right_hand_pose``, ...; :mod:`hoi_envs.motion.export`) as it plays on the
neutral humanoid.

``import bvh`` maps the file's joints to SMPL-X by their names and the tree (cgspeed /
Mixamo, 3ds-Max / CMU, ASF, Blender / Rigify, Unreal and Rokoko namings), or by
``--joint-map`` (a YAML/JSON mapping ``BVH name: SMPL-X name``); it refuses a file whose
core joints it cannot map, and prints the quality figures (floor offset removed, hinge
values clipped to the joint limits, per-bone direction error).

``import`` converts one of the user's own (licensed) files into a clip ``.npz`` in
``--out`` (default ``~/.cache/hoi/motion/user``; nothing is added to the shipped library);
for GRAB also the hand pose references (one ``.npz``) and one trajectory ``.npz`` per
window, loadable by ``FullBodyGrasp-v0`` (``grasp_references=`` / ``trajectory=``). Files
are written atomically and never overwrite: an existing name gets ``-1``, ``-2`` ...
"""

from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path
from typing import TYPE_CHECKING, Any

import numpy as np

from hoi_envs.util.rendering import DEFAULT_RENDER_SIZE, ensure_headless_gl

if TYPE_CHECKING:
    from hoi_envs.motion.clip import MotionClip

ensure_headless_gl()  # before anything imports mujoco (the backend is chosen at import)

HAND_CAMERA: dict[str, Any] = {
    "body": "right_wrist",
    "distance": 0.38,
    "azimuth": 70.0,
    "elevation": -10.0,
    "lookat_offset": (-0.09, 0.0, 0.0),
}
"""Follow-camera settings for finger clips (the hand is ~20 cm long)."""


CLIP_GROUPS = ("hand", "body", "deepmimic", "grasp", "walk")
"""The library's groups (``hoi_envs.motion.library.ALL_GROUPS``; not imported here, so that
``render`` can select the GL backend before anything imports mujoco)."""


def _cmd_list(args: argparse.Namespace) -> int:
    from hoi_envs.motion.library import clip_info, list_clips

    groups = None if args.group is None else tuple(args.group)
    for name in list_clips(args.category, groups):
        info = clip_info(name)
        print(f"{name:28s} {info['category']:5s} {info['seconds']:6.2f} s  {info['source']}")
    return 0


def _is_file_spec(spec: str) -> bool:
    return spec.endswith((".npz", ".bvh")) or "/" in spec or Path(spec).exists()


def _load(spec: str) -> MotionClip:
    """A library clip by name, or a clip ``.npz`` file."""
    from hoi_envs.motion.clip import load_npz
    from hoi_envs.motion.library import load_clip

    if not _is_file_spec(spec):
        return load_clip(spec)
    path = Path(spec)
    if path.is_dir():
        raise ValueError(f"clip {spec!r} is a directory; give a clip .npz file or a library name")
    return load_npz(path)


def _cmd_info(args: argparse.Namespace) -> int:
    from hoi_envs.motion.library import clip_info

    clip = _load(args.clip)
    if _is_file_spec(args.clip):
        info = {"name": clip.name, "file": str(Path(args.clip).resolve()),
                "category": clip.category, "fps": clip.fps, "frames": clip.n_frames,
                "seconds": clip.duration, "source": clip.source}  # fmt: skip
    else:
        info = clip_info(args.clip)
    info["joints"] = sorted(clip.joint_rot)
    info["root_start"] = clip.root_pos[0].round(3).tolist()
    info["root_end"] = clip.root_pos[-1].round(3).tolist()
    print(json.dumps(info, indent=1))
    return 0


def _cmd_render(args: argparse.Namespace) -> int:
    from hoi_envs.motion.playback import clip_states, playback_env
    from hoi_envs.util.rendering import FollowCamera, VideoWriter, make_renderer, render_frame

    if args.every < 1:
        raise ValueError(f"--every must be a whole number >= 1, got {args.every}")
    clip = _load(args.clip)
    env = playback_env(clip.category)
    qpos, qvel, _ = clip_states(clip, clip.category)
    camera = FollowCamera(**HAND_CAMERA) if clip.category == "hand" else FollowCamera()
    renderer = make_renderer(env.model, args.width, args.height)
    try:
        with VideoWriter(args.out, clip.fps / args.every) as video:
            for t in range(0, qpos.shape[0], args.every):
                env.set_state(qpos[t], qvel[t])
                video.append(render_frame(renderer, env.data, camera))
    finally:
        renderer.close()
    print(f"wrote {args.out}: {video.frames} frames, {video.codec}")
    return 0


def _cmd_export(args: argparse.Namespace) -> int:
    from hoi_envs.motion.export import clip_record, save_smplx_npz

    clip = _load(args.clip)
    out = Path(args.out)
    if out.suffix != ".npz":
        raise ValueError(f"output {args.out!r} must be a .npz file")
    if out.exists():
        raise ValueError(f"output {args.out!r} exists; give a new file name (nothing overwritten)")
    path = save_smplx_npz(out, clip_record(clip))
    print(f"wrote {path}: {clip.n_frames} frames at {clip.fps:g} Hz, SMPL-X parameters")
    return 0


def _cmd_stats(args: argparse.Namespace) -> int:
    from hoi_envs.motion.library import library_stats

    stats = library_stats()
    if args.json:
        print(json.dumps(stats, indent=1))
        return 0
    print(f"motion library {stats['key']}")
    for cat, c in stats["categories"].items():
        print(f"  {cat:5s}: {c['clips']:3d} clips, {c['seconds']:7.1f} s")
    for group, g in stats["groups"].items():
        worst = ", ".join(f"{k}={v:.3g}" for k, v in g["quality_worst"].items())
        print(f"  [{group}] {g['clips']} clips, {g['seconds']:.1f} s; worst: {worst}")
    return 0


def _cmd_import(args: argparse.Namespace) -> int:
    from hoi_envs.grasp.reference import save_references
    from hoi_envs.motion.clip import save_npz
    from hoi_envs.motion.importers.common import unique_path
    from hoi_envs.util.io import cache_dir

    out = Path(args.out) if args.out else cache_dir("motion/user")
    written: list[str] = []
    if args.format == "grab":
        from hoi_envs.motion.importers.grab import import_grab

        vtemp = None
        if args.subject_mesh:
            import trimesh

            vtemp = np.asarray(trimesh.load(args.subject_mesh, process=False).vertices)
        res = import_grab(
            args.path,
            smplx_model=args.smplx_model,
            subject_vtemp=vtemp,
            fps=args.fps,
            object_rotation_transposed=not args.object_rotation_as_given,
        )
        clip = res.clip
        for note in res.notes:
            print(f"note: {note}")
        print(f"split: {res.split} (object {res.object_name}, subject {res.subject})")
    elif args.format == "amass":
        from hoi_envs.motion.importers.amass import import_amass

        clip, res = import_amass(args.path, smplx_model=args.smplx_model, fps=args.fps), None
    else:
        from hoi_envs.motion.importers.bvh_names import load_joint_map
        from hoi_envs.motion.importers.bvh_retarget import import_bvh

        jmap = load_joint_map(args.joint_map) if args.joint_map else None
        imported = import_bvh(args.path, joint_map=jmap, scale=args.scale, fps=args.fps)
        clip, res = imported.clip, None
        for line in imported.quality.summary():
            print(line)
    written.append(str(save_npz(clip, unique_path(out, clip.name))))
    if res is not None and res.references:
        path = unique_path(out, f"{clip.name}-grasps")
        save_references(path, res.references)
        written.append(str(path))
    for k, traj in enumerate(res.trajectories if res is not None else []):
        path = unique_path(out, f"{clip.name}-traj{k:03d}")
        traj.to_npz(path)
        written.append(str(path))
    print(f"{clip.name}: {clip.n_frames} frames at {clip.fps:g} Hz ({clip.duration:.2f} s)")
    for w in written:
        print(f"wrote {w}")
    return 0


def main(argv: list[str] | None = None) -> int:
    """Entry point; returns the exit status."""
    parser = argparse.ArgumentParser(
        prog="python -m hoi_envs.motion",
        description=__doc__,
        formatter_class=argparse.RawDescriptionHelpFormatter,
    )
    sub = parser.add_subparsers(dest="command", required=True)
    p = sub.add_parser("list", help="list the default clips")
    p.add_argument("--category", choices=("hand", "body"), default=None)
    p.add_argument(
        "--group",
        action="append",
        choices=CLIP_GROUPS,
        default=None,
        help="list these groups (repeatable; default: hand, body, deepmimic). The grasp "
        "group is built on first use: grasps of 200 objects, ~5 s each, cached",
    )
    p.set_defaults(func=_cmd_list)
    p = sub.add_parser("info", help="show one clip's index entry (or a clip file's figures)")
    p.add_argument("clip", help="library name or clip .npz file")
    p.set_defaults(func=_cmd_info)
    p = sub.add_parser("render", help="render a clip to mp4 (headless)")
    p.add_argument("clip", help="library name or clip .npz file")
    p.add_argument("out")
    p.add_argument("--width", type=int, default=DEFAULT_RENDER_SIZE[0])
    p.add_argument("--height", type=int, default=DEFAULT_RENDER_SIZE[1])
    p.add_argument("--every", type=int, default=1, help="render every N-th frame")
    p.set_defaults(func=_cmd_render)
    p = sub.add_parser("export", help="write a clip's SMPL-X parameters (.npz)")
    p.add_argument("clip", help="library name or clip .npz file")
    p.add_argument("out", help="output .npz (must not exist)")
    p.set_defaults(func=_cmd_export)
    p = sub.add_parser("stats", help="clip counts, seconds and quality figures")
    p.add_argument("--json", action="store_true")
    p.set_defaults(func=_cmd_stats)
    p = sub.add_parser("import", help="import a user's GRAB / AMASS / BVH file")
    p.add_argument("format", choices=("grab", "amass", "bvh"))
    p.add_argument("path")
    p.add_argument("--out", default=None, help="output folder (default ~/.cache/hoi/motion/user)")
    p.add_argument("--smplx-model", default=None, help="your SMPL-X .npz (GRAB PCA hands, mesh)")
    p.add_argument("--fps", type=float, default=30.0)
    p.add_argument("--subject-mesh", default=None, help="GRAB: the subject's template .ply")
    p.add_argument(
        "--object-rotation-as-given",
        action="store_true",
        help="GRAB: object rotation R(global_orient), not GRAB's R^T",
    )
    p.add_argument("--scale", type=float, default=None, help="BVH: metres per unit (auto)")
    p.add_argument(
        "--joint-map",
        default=None,
        help="BVH: YAML/JSON file mapping BVH joint names to SMPL-X names (default: detected)",
    )
    p.set_defaults(func=_cmd_import)
    args = parser.parse_args(argv)
    try:
        return args.func(args)
    except KeyError as exc:
        print(f"error: {exc.args[0]}", file=sys.stderr)
        return 2
    except (ValueError, FileNotFoundError) as exc:
        print(f"error: {exc}", file=sys.stderr)
        return 2


if __name__ == "__main__":
    sys.exit(main())
