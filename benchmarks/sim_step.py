"""mj_step throughput of the full scene, with the share of the constraint solver.

For the humanoid with table and each default object: ``mj_step`` per second on one core
(absolute, process CPU time), mean contacts and constraint rows, and where the time goes:
``solver_share`` (MuJoCo's constraint stage: building and solving the constraint rows),
``collision_share`` and ``forward_share`` of ``mj_step``, read from MuJoCo's stage timers
in one extra episode with ``mjcb_time`` set (the timer callback adds a little time to
every stage, so the rates come from the untimed episodes). The same figures are given for
a *naive* configuration for reference (MuJoCo's default solver options and every contact
pair on: self-collision, human-table) with ``tuned_over_naive``; this model has few
contacts, so the tuning saves little and no ratio is aimed at. Both keep ``implicitfast``
(Euler with the light finger segments diverges at 1/120 s). The control is the standing
T-pose plus smooth noise (0.03 rad steps), reset every 2 s, so the humanoid stays up and
the contact set is that of standing and swaying. Episodes of the two configurations are
interleaved.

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

from smplx_assets.humanoid.body import neutral_body
from smplx_assets.humanoid.mjcf import SolverOptions
from smplx_assets.objects.library import DEFAULT_OBJECTS, load_object
from smplx_assets.scene import SceneConfig, build_scene


class _Runner:
    """Steps one model in 2 s episodes from the standing start, accumulating statistics."""

    def __init__(self, model: mujoco.MjModel, seed: int) -> None:
        self.m, self.d = model, mujoco.MjData(model)
        self.rng = np.random.default_rng(seed)
        self.lo, self.hi = model.actuator_ctrlrange.T
        self.ctrl = np.zeros(model.nu)
        self.cpu = 0.0
        self.steps = self.ncon = self.nefc = self.episodes = self.fell = 0

    def episode(self) -> None:
        m, d = self.m, self.d
        mujoco.mj_resetData(m, d)
        self.ctrl[:] = 0.0
        for k in range(240):
            if k % 8 == 0:
                noise = 0.03 * self.rng.standard_normal(m.nu)
                self.ctrl = np.clip(0.8 * self.ctrl + noise, self.lo, self.hi)
            d.ctrl[:] = self.ctrl
            t0 = time.process_time()
            mujoco.mj_step(m, d)
            self.cpu += time.process_time() - t0
            self.ncon += d.ncon
            self.nefc += d.nefc
        self.steps += 240
        self.episodes += 1
        self.fell += int(d.qpos[2] < 0.6)

    def stage_shares(self) -> dict:
        """Shares of ``mj_step`` time per stage over one episode, from MuJoCo's timers."""
        mujoco.set_mjcb_time(time.perf_counter)
        try:
            self.episode()  # mj_resetData at its start clears the timers
        finally:
            mujoco.set_mjcb_time(None)
        t = self.d.timer
        step = t[mujoco.mjtTimer.mjTIMER_STEP].duration
        return {
            "solver_share": t[mujoco.mjtTimer.mjTIMER_CONSTRAINT].duration / step,
            "collision_share": t[mujoco.mjtTimer.mjTIMER_POS_COLLISION].duration / step,
            "forward_share": t[mujoco.mjtTimer.mjTIMER_FORWARD].duration / step,
        }

    def result(self) -> dict:
        return {
            "steps_per_s": self.steps / self.cpu,
            "us_per_step": 1e6 * self.cpu / self.steps,
            "mean_contacts": self.ncon / self.steps,
            "mean_constraint_rows": self.nefc / self.steps,
            "episodes": self.episodes,
            "fallen_episodes": self.fell,
            "warnings": int(self.d.warning.number.sum()),
            "finite": bool(np.all(np.isfinite(self.d.qpos))),
        }


def measure(models: dict[str, mujoco.MjModel], seconds: float) -> dict[str, dict]:
    """Interleave 2 s episodes of every model (so noise hits all alike), CPU time."""
    runners = {k: _Runner(m, seed=0) for k, m in models.items()}
    deadline = time.perf_counter() + seconds * len(models)
    while time.perf_counter() < deadline:
        for r in runners.values():
            r.episode()
    results = {k: r.result() for k, r in runners.items()}
    for k, r in runners.items():
        results[k].update(r.stage_shares())
    return results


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
        res = measure({"tuned": tuned, "naive": naive}, args.seconds)
        res["tuned_over_naive"] = res["tuned"]["steps_per_s"] / res["naive"]["steps_per_s"]
        results[name] = res
    print(
        json.dumps(
            {
                "benchmark": "sim_step",
                "mujoco": mujoco.__version__,
                "timestep_s": 1 / 120,
                "load_avg_1min": os.getloadavg()[0],
                "objects": results,
            },
            indent=2,
        )
    )


if __name__ == "__main__":
    main()
