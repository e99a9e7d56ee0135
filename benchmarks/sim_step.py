"""mj_step throughput of the full scene: tuned configuration vs a naive one, same run.

For the humanoid with table and each default object: ``mj_step`` per second on one core,
mean contacts and constraint rows, and the ratio tuned / naive where *naive* is the same
model with MuJoCo's default solver options and every contact pair on (self-collision,
human-table). Both keep ``implicitfast`` (Euler with the light finger segments diverges at
1/120 s). The control is the standing pose plus smooth noise (sigma 0.1 rad), reset every
2 s, so the humanoid stays up and the contact set is that of standing and swaying.

Prints JSON. ``python benchmarks/sim_step.py [--seconds S] [--objects a,b]``.
"""

from __future__ import annotations

import argparse
import json
import os
import time

os.environ.setdefault("OMP_NUM_THREADS", "1")

import mujoco
import numpy as np

from smplx_assets.body import neutral_body
from smplx_assets.mjcf import SolverOptions
from smplx_assets.objects import DEFAULT_OBJECTS, load_object
from smplx_assets.scene import SceneConfig, build_scene


def measure(model: mujoco.MjModel, seconds: float, seed: int = 0) -> dict:
    data = mujoco.MjData(model)
    rng = np.random.default_rng(seed)
    lo, hi = model.actuator_ctrlrange.T
    ncon, nefc, steps, fell, warnings = 0, 0, 0, 0, 0
    ctrl = np.zeros(model.nu)
    t_sim = 0.0
    deadline = time.perf_counter() + seconds
    while time.perf_counter() < deadline:
        mujoco.mj_resetData(model, data)
        for k in range(240):
            if k % 8 == 0:
                ctrl = np.clip(0.8 * ctrl + 0.1 * rng.standard_normal(model.nu), lo, hi)
            data.ctrl[:] = ctrl
            t0 = time.perf_counter()
            mujoco.mj_step(model, data)
            t_sim += time.perf_counter() - t0
            ncon += data.ncon
            nefc += data.nefc
            steps += 1
        fell += int(data.qpos[2] < 0.6)
        warnings += int(sum(w.number for w in data.warning))
    return {
        "steps_per_s": steps / t_sim,
        "mean_contacts": ncon / steps,
        "mean_constraint_rows": nefc / steps,
        "episodes": steps // 240,
        "fallen_episodes": fell,
        "warnings": warnings,
        "finite": bool(np.all(np.isfinite(data.qpos))),
    }


def main() -> None:
    p = argparse.ArgumentParser()
    p.add_argument("--seconds", type=float, default=3.0, help="per configuration and object")
    p.add_argument("--objects", default=",".join(DEFAULT_OBJECTS))
    args = p.parse_args()
    body = neutral_body()
    results = {}
    for name in args.objects.split(","):
        obj = load_object(name)
        tuned = build_scene(SceneConfig(body=body, object=obj))
        naive = build_scene(
            SceneConfig(body=body, object=obj, options=SolverOptions.naive(), all_contacts=True)
        )
        a = measure(tuned, args.seconds)
        b = measure(naive, args.seconds)
        results[name] = {"tuned": a, "naive": b, "ratio": a["steps_per_s"] / b["steps_per_s"]}
    ratios = [r["ratio"] for r in results.values()]
    print(
        json.dumps(
            {
                "benchmark": "sim_step",
                "mujoco": mujoco.__version__,
                "timestep_s": 1 / 120,
                "objects": results,
                "ratio_min": min(ratios),
                "ratio_geomean": float(np.exp(np.mean(np.log(ratios)))),
            },
            indent=2,
        )
    )


if __name__ == "__main__":
    main()
