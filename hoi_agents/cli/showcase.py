"""``make demo``: build the default scene and film the humanoid in it under PD control.

Until trained policies ship, the demo drives the PD targets with a short scripted motion
(arms down, reach towards the object on the table, close the fingers) and writes an mp4 of
the rollout, a PNG still and a JSON summary, then prints where they are.

Usage::

    python -m hoi_agents.showcase --out out/demo [--object mug] [--seconds 4] [--width 640]
"""

from __future__ import annotations

import argparse
import json
import sys
import time
from pathlib import Path

import numpy as np

from hoi_envs.util.cli import make_parser
from hoi_envs.util.rendering import (
    DEFAULT_RENDER_SIZE,
    FollowCamera,
    ensure_headless_gl,
    make_renderer,
    render_frame,
    write_png,
    write_video,
)

ensure_headless_gl()

import mujoco  # noqa: E402

from hoi_envs.envs.base import FRAME_SKIP, POLICY_HZ  # noqa: E402
from smplx_assets.humanoid.body import neutral_body  # noqa: E402
from smplx_assets.humanoid.mjcf import actuator_names  # noqa: E402
from smplx_assets.scene import SceneConfig, build_scene  # noqa: E402

# Keyframes of PD targets (hinge name -> angle, rad), from the T-pose (all zeros).
_ARMS_DOWN = {"left_shoulder_z": -1.25, "right_shoulder_z": 1.25}
_REACH = {
    "left_shoulder_z": -1.25,
    "right_shoulder_z": 1.15,
    "right_shoulder_y": 1.25,
    "right_elbow_y": 0.5,
    "spine2_x": 0.15,
    "right_wrist_z": 0.2,
}
_GRASP = {
    **_REACH,
    **{f"right_{f}{k}_z": 0.9 for f in ("index", "middle", "ring", "pinky") for k in (1, 2, 3)},
    "right_thumb2_x": 0.5,
    "right_thumb3_x": 0.5,
}
KEYFRAMES: tuple[tuple[float, dict[str, float]], ...] = (
    (0.0, {}),
    (1.0, _ARMS_DOWN),
    (2.5, _REACH),
    (3.5, _GRASP),
)


def scripted_targets(t: float, names: tuple[str, ...], ctrlrange: np.ndarray) -> np.ndarray:
    """PD targets at time ``t``: smooth (cosine) interpolation between the keyframes."""

    def vec(frame: dict[str, float]) -> np.ndarray:
        return np.array([frame.get(n, 0.0) for n in names])

    times = [k[0] for k in KEYFRAMES]
    if t >= times[-1]:
        out = vec(KEYFRAMES[-1][1])
    else:
        i = int(np.searchsorted(times, t, side="right")) - 1
        (t0, a), (t1, b) = KEYFRAMES[i], KEYFRAMES[i + 1]
        w = 0.5 - 0.5 * np.cos(np.pi * (t - t0) / (t1 - t0))
        out = (1 - w) * vec(a) + w * vec(b)
    return np.clip(out, ctrlrange[:, 0], ctrlrange[:, 1])


def run_demo(
    out: Path,
    object_name: str = "mug",
    seconds: float = 4.0,
    width: int = DEFAULT_RENDER_SIZE[0],
    height: int = DEFAULT_RENDER_SIZE[1],
) -> dict:
    """Build the scene, roll out the scripted PD motion, write mp4 + PNG + JSON."""
    from smplx_assets.objects.library import load_object

    t0 = time.perf_counter()
    obj = load_object(object_name)
    model = build_scene(SceneConfig(variant="full", body=neutral_body(), object=obj,
                                    table_pos_xy=(-0.05, -0.62)))  # fmt: skip
    data = mujoco.MjData(model)
    mujoco.mj_forward(model, data)
    renderer = make_renderer(model, width, height)
    camera = FollowCamera()
    names = actuator_names("full")
    frames = []
    n_steps = int(seconds * POLICY_HZ)
    warnings = 0
    for step in range(n_steps):
        data.ctrl[:] = scripted_targets(step / POLICY_HZ, names, model.actuator_ctrlrange)
        for _ in range(FRAME_SKIP):
            mujoco.mj_step(model, data)
        frames.append(render_frame(renderer, data, camera))
        warnings += int(data.warning.number.sum())
    out.mkdir(parents=True, exist_ok=True)
    video = out / "demo.mp4"
    still = out / "demo.png"
    codec = write_video(frames, video, fps=POLICY_HZ)
    write_png(frames[int(2.6 * POLICY_HZ)] if n_steps > 80 else frames[-1], still)
    summary = {
        "video": str(video),
        "image": str(still),
        "codec": codec,
        "object": obj.name,
        "object_mass_kg": obj.mass,
        "frames": len(frames),
        "fps": POLICY_HZ,
        "pelvis_height_end_m": float(data.qpos[2]),
        "mujoco_warnings": warnings,
        "wall_s": time.perf_counter() - t0,
    }
    (out / "demo.json").write_text(json.dumps(summary, indent=2))
    renderer.close()
    return summary


def build_parser() -> argparse.ArgumentParser:
    """The parser of ``python -m hoi_agents.showcase``."""
    p = make_parser("python -m hoi_agents.showcase", __doc__)
    p.add_argument("--out", type=Path, default=Path("out/demo"), help="output folder")
    p.add_argument("--object", default="mug", help="object library name or mesh path")
    p.add_argument("--seconds", type=float, default=4.0, help="length of the video (s)")
    p.add_argument("--width", type=int, default=DEFAULT_RENDER_SIZE[0], help="frame width (px)")
    p.add_argument("--height", type=int, default=DEFAULT_RENDER_SIZE[1], help="frame height (px)")
    return p


def main(argv: list[str] | None = None) -> int:
    """CLI entry point."""
    args = build_parser().parse_args(argv)
    summary = run_demo(args.out, args.object, args.seconds, args.width, args.height)
    print(json.dumps(summary, indent=2))
    print(f"\nwrote {summary['video']} and {summary['image']}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
