"""Steps/s of the batched core on MuJoCo Warp beside MuJoCo C's thread pool, same states.

For each world count ``n``: two batched vec envs of the same skill-prior env
(:func:`hoi_envs.batched.make_batched_vec_env`, the same seed, so the same start states), one
on ``mujoco_warp:<device>`` (CUDA when Warp sees a GPU, else Warp's CPU device; ``--device``
chooses) and one on ``mujoco_batch`` with 2 threads, take the same random actions in
[-0.3, 0.3] (auto-resets included) in alternating chunks of 5 steps, so machine noise hits
both alike. Reported per ``n`` (wall time):

* ``env_steps_per_s``: world steps/s of the whole vec env step (physics, features, rewards,
  resets), per backend, and ``warp_vs_mujoco_batch`` of it;
* ``physics_steps_per_s``: world steps/s of the worlds' own calls in those steps (``step``,
  ``flat_state``, ``new_warnings``: stepping, the kinematics and, on CUDA, the copies to the
  host), per backend, and ``physics_warp_vs_mujoco_batch``.

``first_build_s`` is the first Warp build: MuJoCo Warp's kernels compiled for the device (or
loaded from Warp's cache, ``~/.cache/warp``) and the step recorded as a graph.

Prints JSON; without ``mujoco_warp`` installed, JSON saying so (exit status 0).
``python benchmarks/warp_step.py [--seconds S] [--env ID] [--n-worlds 8,32] [--device cpu]``.
Run from the repository root with ``PYTHONPATH=.`` to measure the working tree.
"""

from __future__ import annotations

import argparse
import contextlib
import importlib.util
import json
import os
import platform
import sys
import time

os.environ.setdefault("OMP_NUM_THREADS", "1")

import numpy as np

BASELINE_THREADS = 2
"""Threads of the ``mujoco_batch`` baseline."""
CHUNK = 5
"""Steps per backend before the other backend's turn."""
DEFAULT_WORLDS = {"cpu": (8, 32, 128), "cuda": (1024, 4096, 8192)}
"""World counts measured by default on each kind of device (8192: the paper's ``n_envs``)."""


class _TimedWorlds:
    """A batched core's worlds whose ``step``, ``flat_state`` and ``new_warnings`` are timed."""

    def __init__(self, worlds) -> None:
        self._worlds = worlds
        self.seconds = 0.0

    def __getattr__(self, name: str):
        value = getattr(self._worlds, name)
        if name not in ("step", "flat_state", "new_warnings"):
            return value

        def timed(*args):
            t0 = time.perf_counter()
            out = value(*args)
            self.seconds += time.perf_counter() - t0
            return out

        return timed


def _device_name(wp, device: str) -> str:
    """The device's own name (the GPU's, or the CPU model)."""
    if device.startswith("cuda"):
        return wp.get_device(device).name
    with contextlib.suppress(OSError):
        with open("/proc/cpuinfo") as f:
            for line in f:
                if line.startswith("model name"):
                    return line.partition(":")[2].strip()
    return platform.processor() or platform.machine()


def measure(env_id: str, n: int, device: str, seconds: float) -> dict:
    """Env and physics steps/s of both backends at ``n`` worlds (module docstring)."""
    from hoi_envs.batched import make_batched_vec_env

    backends = {"warp": f"mujoco_warp:{device}", "mujoco_batch": "mujoco_batch"}
    venvs = {k: make_batched_vec_env(env_id, n, n_threads=BASELINE_THREADS, seed=0, backend=b)
             for k, b in backends.items()}  # fmt: skip
    wall = dict.fromkeys(venvs, 0.0)
    steps = 0
    try:
        for v in venvs.values():
            v.reset()
            v.worlds = _TimedWorlds(v.worlds)
        rng = np.random.default_rng(0)
        shape = (n, *venvs["warp"].action_space.shape)
        deadline = time.perf_counter() + 2 * seconds
        while steps == 0 or time.perf_counter() < deadline:
            actions = rng.uniform(-0.3, 0.3, (CHUNK, *shape))
            for k, v in venvs.items():
                t0 = time.perf_counter()
                for a in actions:
                    v.step(a)
                wall[k] += time.perf_counter() - t0
            steps += CHUNK * n
        physics = {k: v.worlds.seconds for k, v in venvs.items()}
    finally:
        for v in venvs.values():
            v.close()
    env_rate = {k: steps / wall[k] for k in venvs}
    phys_rate = {k: steps / physics[k] for k in venvs}
    return {
        "n_worlds": n,
        "world_steps": steps,
        "env_steps_per_s": env_rate,
        "warp_vs_mujoco_batch": env_rate["warp"] / env_rate["mujoco_batch"],
        "physics_steps_per_s": phys_rate,
        "physics_warp_vs_mujoco_batch": phys_rate["warp"] / phys_rate["mujoco_batch"],
    }


def main() -> None:
    """Print the JSON report."""
    p = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    p.add_argument("--seconds", type=float, default=3.0, help="per world count and backend")
    p.add_argument("--env", default="hoi_envs:BodyPrior-v0", help="a batched skill-prior env")
    p.add_argument("--n-worlds", default=None, help="comma-separated world counts")
    p.add_argument("--device", default=None, help="Warp device (default: cuda if seen, else cpu)")
    args = p.parse_args()
    report = {"benchmark": "warp_step", "env": args.env, "cpu_count": os.cpu_count()}
    if importlib.util.find_spec("mujoco_warp") is None:
        report["skipped"] = "mujoco_warp is not installed (pip install mujoco-warp)"
        print(json.dumps(report, indent=2))
        return
    import mujoco_warp
    import warp as wp

    wp.config.log_level = wp.LOG_WARNING
    # NOTE: Warp reports on stdout (its start-up banner, kernel builds); the JSON alone goes there.
    with contextlib.redirect_stdout(sys.stderr):
        wp.init()
        device = args.device or ("cuda" if wp.is_cuda_available() else "cpu")
        kind = "cuda" if device.startswith("cuda") else "cpu"
        counts = (tuple(int(c) for c in args.n_worlds.split(",")) if args.n_worlds
                  else DEFAULT_WORLDS[kind])  # fmt: skip
        import gymnasium as gym

        from hoi_envs.batched.warp_worlds import WarpWorlds

        env = gym.make(args.env).unwrapped
        t0 = time.perf_counter()
        WarpWorlds(env.model, 2, device, ("xpos",), env.frame_skip).close()
        first_build = time.perf_counter() - t0
        env.close()
        results = [measure(args.env, n, device, args.seconds) for n in counts]
    report.update({
        "device": device, "device_name": _device_name(wp, device),
        "mujoco_warp": mujoco_warp.__version__, "warp": wp.__version__,
        "baseline": f"mujoco_batch on {BASELINE_THREADS} threads",
        "first_build_s": first_build, "load_avg_1min": os.getloadavg()[0], "worlds": results,
    })  # fmt: skip
    print(json.dumps(report, indent=2))


if __name__ == "__main__":
    main()
