"""Frames/s of the full scene (humanoid, table, mug) at 640x480, floor reflection on vs off.

Both settings are measured in the same run, interleaved in chunks so that machine noise
hits both alike (wall time: Mesa's llvmpipe renders on several threads). The scene ships
with reflectance 0 (``make_renderer`` also forces it); "on" sets the floor material's
reflectance to 0.2, a typical MuJoCo demo value. Prints JSON:
``python benchmarks/render_fps.py [--seconds S]``.
"""

from __future__ import annotations

import argparse
import json
import time

from hoi_envs.util.rendering import (
    DEFAULT_RENDER_SIZE,
    FollowCamera,
    ensure_headless_gl,
    make_renderer,
    render_frame,
)

ensure_headless_gl()

import mujoco  # noqa: E402

from smplx_assets.humanoid.body import neutral_body  # noqa: E402
from smplx_assets.objects.library import load_object  # noqa: E402
from smplx_assets.scene import SceneConfig, build_scene  # noqa: E402

REFLECTANCE_ON = 0.2
WIDTH, HEIGHT = DEFAULT_RENDER_SIZE


def _chunk(renderer, data, camera, n: int) -> float:
    t0 = time.perf_counter()
    for _ in range(n):
        render_frame(renderer, data, camera)
    return time.perf_counter() - t0


def main() -> None:
    p = argparse.ArgumentParser()
    p.add_argument("--seconds", type=float, default=20.0, help="total budget (both settings)")
    args = p.parse_args()
    model = build_scene(SceneConfig(variant="full", body=neutral_body(), object=load_object("mug")))
    data = mujoco.MjData(model)
    mujoco.mj_forward(model, data)
    renderer = make_renderer(model, WIDTH, HEIGHT)  # sets every reflectance to 0
    floor = model.material("floor").id
    camera = FollowCamera()
    times = {"on": 0.0, "off": 0.0}
    frames = {"on": 0, "off": 0}
    render_frame(renderer, data, camera)  # warm-up
    start = time.perf_counter()
    while time.perf_counter() - start < args.seconds:
        for mode in ("off", "on"):
            model.mat_reflectance[floor] = REFLECTANCE_ON if mode == "on" else 0.0
            times[mode] += _chunk(renderer, data, camera, 5)
            frames[mode] += 5
    renderer.close()
    fps = {k: frames[k] / times[k] for k in times}
    print(json.dumps({
        "width": WIDTH,
        "height": HEIGHT,
        "gl": __import__("os").environ.get("MUJOCO_GL"),
        "frames_per_setting": frames["on"],
        "fps_reflection_off": fps["off"],
        "fps_reflection_on": fps["on"],
        "speedup_reflection_off": fps["off"] / fps["on"],
    }, indent=2))  # fmt: skip


if __name__ == "__main__":
    main()
