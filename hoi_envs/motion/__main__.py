"""Command line of the motion library.

Usage::

    python -m hoi_envs.motion list [--category hand|body]
    python -m hoi_envs.motion info CLIP
    python -m hoi_envs.motion render CLIP OUT.mp4 [--width W --height H --every N]
    python -m hoi_envs.motion stats [--json]

``render`` plays the clip on the environment model of its category (BodyPrior-v0's
humanoid on the floor, or HandPrior-v0's detached hand) with a follow camera, headless.
"""

from __future__ import annotations

import argparse
import json
import sys
from typing import Any

from hoi_envs.rendering import ensure_headless_gl

ensure_headless_gl()  # before anything imports mujoco (the backend is chosen at import)

HAND_CAMERA: dict[str, Any] = {
    "body": "right_wrist",
    "distance": 0.38,
    "azimuth": 70.0,
    "elevation": -10.0,
    "lookat_offset": (-0.09, 0.0, 0.0),
}
"""Follow-camera settings for finger clips (the hand is ~20 cm long)."""


def _cmd_list(args: argparse.Namespace) -> int:
    from hoi_envs.motion.library import clip_info, list_clips

    for name in list_clips(args.category):
        info = clip_info(name)
        print(f"{name:28s} {info['category']:5s} {info['seconds']:6.2f} s  {info['source']}")
    return 0


def _cmd_info(args: argparse.Namespace) -> int:
    from hoi_envs.motion.library import clip_info, load_clip

    info = clip_info(args.clip)
    clip = load_clip(args.clip)
    info["joints"] = sorted(clip.joint_rot)
    info["root_start"] = clip.root_pos[0].round(3).tolist()
    info["root_end"] = clip.root_pos[-1].round(3).tolist()
    print(json.dumps(info, indent=1))
    return 0


def _cmd_render(args: argparse.Namespace) -> int:
    from hoi_envs.motion.library import load_clip
    from hoi_envs.motion.playback import clip_states, playback_env
    from hoi_envs.rendering import FollowCamera, make_renderer, render_frame, write_video

    clip = load_clip(args.clip)
    env = playback_env(clip.category)
    qpos, qvel, _ = clip_states(clip, clip.category)
    camera = FollowCamera(**HAND_CAMERA) if clip.category == "hand" else FollowCamera()
    renderer = make_renderer(env.model, args.width, args.height)
    frames = []
    try:
        for t in range(0, qpos.shape[0], args.every):
            env.set_state(qpos[t], qvel[t])
            frames.append(render_frame(renderer, env.data, camera))
    finally:
        renderer.close()
    codec = write_video(frames, args.out, clip.fps / args.every)
    print(f"wrote {args.out}: {len(frames)} frames, {codec}")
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
    p.set_defaults(func=_cmd_list)
    p = sub.add_parser("info", help="show one clip's index entry")
    p.add_argument("clip")
    p.set_defaults(func=_cmd_info)
    p = sub.add_parser("render", help="render a clip to mp4 (headless)")
    p.add_argument("clip")
    p.add_argument("out")
    p.add_argument("--width", type=int, default=640)
    p.add_argument("--height", type=int, default=480)
    p.add_argument("--every", type=int, default=1, help="render every N-th frame")
    p.set_defaults(func=_cmd_render)
    p = sub.add_parser("stats", help="clip counts, seconds and quality figures")
    p.add_argument("--json", action="store_true")
    p.set_defaults(func=_cmd_stats)
    args = parser.parse_args(argv)
    try:
        return args.func(args)
    except KeyError as exc:
        print(f"error: {exc.args[0]}", file=sys.stderr)
        return 2


if __name__ == "__main__":
    sys.exit(main())
