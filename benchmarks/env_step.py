"""Env steps/s of each environment vs raw ``mj_step x frame_skip`` in the same states.

Single core (``vs_raw``): a seeded rollout of the env (random actions in [-0.3, 0.3],
resets included) is timed step by step in process CPU time while the physics state before
each step (``qpos``, ``qvel``, warm start, mocap, equality flags) and the control it
applied are recorded; then ``mj_step x frame_skip`` is timed from exactly those states with
exactly those controls. So both sides do the same physics (same contacts, same solver
work) and ``vs_raw = raw time / env time`` is the share of an env step spent in MuJoCo's
stepping: 1.0 would be zero Python cost. Chunks of env and raw steps alternate so machine
noise hits both alike.

Floor (``floor_vs_raw``): the same states and controls stepped through the least a Python env
step can do -- clip the control into the actuator ranges, ``mj_step x frame_skip``, return a
``qpos, qvel`` observation, a reward and an empty info -- timed the same way. It is the
``vs_raw`` of an env with no features, rewards or checks at all: the most any env on this
model and binding can reach (the call into MuJoCo, the array copies and the cache misses
between steps count against it as against the real env).

Vectorised (``speedup_2``): env steps/s of :func:`hoi_envs.vector.make_vec_env` with
``n_envs`` envs on 1 worker (in-process ``DummyVecEnv``) and on 2 worker processes
(``MultiEnvSubprocVecEnv``), wall time, alternating runs; needs two free cores to reach 2x.

Prints JSON: ``python benchmarks/env_step.py [--seconds S] [--envs ids] [--n-envs N]``.
Run from the repository root with ``PYTHONPATH=.`` to measure the working tree.
"""

from __future__ import annotations

import argparse
import json
import os
import time

os.environ.setdefault("OMP_NUM_THREADS", "1")

import gymnasium as gym
import mujoco
import numpy as np

import hoi_envs


class _FloorStep:
    """The least a Python env step does (module docstring, floor) on its own ``MjData``."""

    def __init__(self, model: mujoco.MjModel, frame_skip: int) -> None:
        self.model, self.data, self.frame_skip = model, mujoco.MjData(model), frame_skip
        self.lo, self.hi = model.actuator_ctrlrange.T.copy()

    def step(self, ctrl: np.ndarray) -> tuple:
        d = self.data
        d.ctrl[:] = np.clip(ctrl, self.lo, self.hi)
        mujoco.mj_step(self.model, d, nstep=self.frame_skip)
        return np.concatenate((d.qpos, d.qvel)), 0.0, False, False, {}


def _set_state(d: mujoco.MjData, state: tuple) -> None:
    """Write a recorded ``(qpos, qvel, warm start, mocap pos, mocap quat, eq flags)``."""
    qpos, qvel, warm, mocap_pos, mocap_quat, eq = state
    d.qpos[:], d.qvel[:], d.qacc_warmstart[:] = qpos, qvel, warm
    d.mocap_pos[:], d.mocap_quat[:], d.eq_active[:] = mocap_pos, mocap_quat, eq


def _chunk(env, raw, n: int, rng, floor: _FloorStep | None = None) -> tuple[float, float, float]:
    """``n`` env steps (timed, states recorded), then ``n`` raw (and floor) steps from them."""
    d = env.data
    states = []
    t_env = 0.0
    for _ in range(n):
        pre = (d.qpos.copy(), d.qvel.copy(), d.qacc_warmstart.copy(), d.mocap_pos.copy(),
               d.mocap_quat.copy(), d.eq_active.copy())  # fmt: skip
        a = rng.uniform(-0.3, 0.3, env.action_space.shape)
        t0 = time.process_time()
        _, _, terminated, truncated, _ = env.step(a)
        if terminated or truncated:
            env.reset()
        t_env += time.process_time() - t0
        states.append((pre, d.ctrl.copy()))
    m, r = env.model, raw
    t_raw = t_floor = 0.0
    for pre, ctrl in states:
        _set_state(r, pre)
        r.ctrl[:] = ctrl
        t0 = time.process_time()
        mujoco.mj_step(m, r, nstep=env.frame_skip)
        t_raw += time.process_time() - t0
    if floor is not None:
        for pre, ctrl in states:
            _set_state(floor.data, pre)
            t0 = time.process_time()
            floor.step(ctrl)
            t_floor += time.process_time() - t0
    return t_env, t_raw, t_floor


def single_core(env_id: str, seconds: float) -> dict:
    """Env, raw and floor steps/s on one core; ``vs_raw`` and ``floor_vs_raw``."""
    env = gym.make(env_id).unwrapped
    env.reset(seed=0)
    raw = mujoco.MjData(env.model)
    floor = _FloorStep(env.model, env.frame_skip)
    rng = np.random.default_rng(0)
    t_env = t_raw = t_floor = 0.0
    n = 0
    deadline = time.perf_counter() + seconds
    while time.perf_counter() < deadline:
        a, b, c = _chunk(env, raw, 60, rng, floor)
        t_env, t_raw, t_floor, n = t_env + a, t_raw + b, t_floor + c, n + 60
    env.close()
    return {"env_steps_per_s": n / t_env, "raw_steps_per_s": n / t_raw, "vs_raw": t_raw / t_env,
            "env_step_us": 1e6 * t_env / n, "raw_step_us": 1e6 * t_raw / n,
            "floor_step_us": 1e6 * t_floor / n, "floor_vs_raw": t_raw / t_floor}  # fmt: skip


def vec_scaling(env_id: str, seconds: float, n_envs: int) -> dict:
    """Vectorised env steps/s with 1 and 2 workers (wall time) and ``speedup_2``."""
    from hoi_envs.vector import make_vec_env

    venvs = {w: make_vec_env(env_id, n_envs=n_envs, n_workers=w, seed=0) for w in (1, 2)}
    steps = dict.fromkeys(venvs, 0)
    wall = dict.fromkeys(venvs, 0.0)
    rng = np.random.default_rng(0)
    try:
        for v in venvs.values():
            v.reset()
        shape = (n_envs, *venvs[1].action_space.shape)
        deadline = time.perf_counter() + 2 * seconds
        while time.perf_counter() < deadline:
            for w, v in venvs.items():  # alternate: noise hits both alike
                t0 = time.perf_counter()
                for _ in range(10):
                    v.step(rng.uniform(-0.3, 0.3, shape))
                wall[w] += time.perf_counter() - t0
                steps[w] += 10 * n_envs
    finally:
        for v in venvs.values():
            v.close()
    rate = {w: steps[w] / wall[w] for w in venvs}
    return {"n_envs": n_envs, "workers_1_steps_per_s": rate[1], "workers_2_steps_per_s": rate[2],
            "speedup_2": rate[2] / rate[1]}  # fmt: skip


def main() -> None:
    """Print the JSON report."""
    p = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    p.add_argument("--seconds", type=float, default=4.0, help="per measurement and env")
    p.add_argument("--envs", default=",".join(f"hoi_envs:{e}" for e in hoi_envs.ENV_IDS),
                   help="comma-separated env ids")  # fmt: skip
    p.add_argument("--n-envs", type=int, default=8, help="envs of the vectorised measurement")
    p.add_argument("--no-vec", action="store_true", help="single-core figures only")
    args = p.parse_args()
    out = {}
    for env_id in args.envs.split(","):
        res = single_core(env_id, args.seconds)
        if not args.no_vec:
            res.update(vec_scaling(env_id, args.seconds, args.n_envs))
        out[env_id] = res
    load = os.getloadavg()[0]
    print(json.dumps({"benchmark": "env_step", "cpu_count": os.cpu_count(),
                      "load_avg_1min": load, "envs": out}, indent=2))  # fmt: skip


if __name__ == "__main__":
    main()
