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

Batched (``batched_vs_raw_2core``, skill-prior envs): env steps/s (wall time) of the batched
core (:func:`hoi_envs.batched.make_batched_vec_env`, ``n_envs`` worlds on 2 threads) and, in
alternating chunks of the same run, of today's vectorised env on 2 workers (``batched_vs_vec``)
and of raw ``mj_step x frame_skip`` from the states and controls the batched worlds stepped:
on two threads with one ``MjData`` each (``raw_2core_steps_per_s``, wall time: what two cores
give raw stepping in this run, under the same load) and on one core in process CPU time
(``raw_1core_steps_per_s``; ``batched_vs_2x_raw_1core`` divides by twice it, the ideal of two
idle cores). ``batched_vs_raw_2core`` = batched / raw on two threads. The batched core on one
thread runs in the same chunks (``batched_1thread_steps_per_s``).

Prints JSON: ``python benchmarks/env_step.py [--seconds S] [--envs ids] [--n-envs N]``.
Run from the repository root with ``PYTHONPATH=.`` to measure the working tree.
"""

from __future__ import annotations

import argparse
import json
import os
import threading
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


def _raw_threads(
    model: mujoco.MjModel, rows: np.ndarray, ctrls: np.ndarray, frame_skip: int, n: int
) -> float:
    """Wall seconds of ``mj_step x frame_skip`` from each state row and control, ``n`` threads."""
    spec = mujoco.mjtState.mjSTATE_INTEGRATION

    def work(chunk: np.ndarray) -> None:
        d = mujoco.MjData(model)
        for k in chunk:
            mujoco.mj_setState(model, d, rows[k], spec)
            d.ctrl[:] = ctrls[k]
            mujoco.mj_step(model, d, nstep=frame_skip)

    chunks = np.array_split(np.arange(len(rows)), n)
    threads = [threading.Thread(target=work, args=(c,)) for c in chunks]
    t0 = time.perf_counter()
    for t in threads:
        t.start()
    for t in threads:
        t.join()
    return time.perf_counter() - t0


def _raw_cpu(model: mujoco.MjModel, rows: np.ndarray, ctrls: np.ndarray, frame_skip: int) -> float:
    """Process CPU seconds of ``mj_step x frame_skip`` from each state row and control."""
    spec, d, total = mujoco.mjtState.mjSTATE_INTEGRATION, mujoco.MjData(model), 0.0
    for row, ctrl in zip(rows, ctrls, strict=True):
        mujoco.mj_setState(model, d, row, spec)
        d.ctrl[:] = ctrl
        t0 = time.process_time()
        mujoco.mj_step(model, d, nstep=frame_skip)
        total += time.process_time() - t0
    return total


def batched_scaling(env_id: str, seconds: float, n_envs: int, threads: int = 2) -> dict:
    """Batched core vs today's vec env vs raw stepping of the same states (module docstring)."""
    from hoi_envs.batched import make_batched_vec_env
    from hoi_envs.vector import make_vec_env

    batched = make_batched_vec_env(env_id, n_envs, n_threads=threads, seed=0)
    one_thread = make_batched_vec_env(env_id, n_envs, n_threads=1, seed=0)
    vec = make_vec_env(env_id, n_envs=n_envs, n_workers=threads, seed=0)
    model, frame_skip = batched.env.model, batched.env.frame_skip
    rng = np.random.default_rng(0)
    wall = {"batched": 0.0, "batched_1": 0.0, "vec": 0.0, "raw_2": 0.0}
    steps = dict.fromkeys(wall, 0)
    raw_cpu = 0.0
    try:
        for v in (batched, one_thread, vec):
            v.reset()
        shape = (n_envs, *batched.action_space.shape)
        deadline = time.perf_counter() + 2 * seconds
        while time.perf_counter() < deadline:
            rows, ctrls = [], []
            for _ in range(10):  # batched, its states recorded outside the timing
                a = rng.uniform(-0.3, 0.3, shape)
                pre = batched.worlds.state_rows()
                t0 = time.perf_counter()
                dones = batched.step(a)[2]
                wall["batched"] += time.perf_counter() - t0
                rows.append(pre[~dones])  # the reset worlds' controls are the reset's
                ctrls.append(batched.worlds.ctrl[~dones])
            steps["batched"] += 10 * n_envs
            for key, v in (("batched_1", one_thread), ("vec", vec)):
                t0 = time.perf_counter()
                for _ in range(10):
                    v.step(rng.uniform(-0.3, 0.3, shape))
                wall[key] += time.perf_counter() - t0
                steps[key] += 10 * n_envs
            rows, ctrls = np.concatenate(rows), np.concatenate(ctrls)
            wall["raw_2"] += _raw_threads(model, rows, ctrls, frame_skip, threads)
            steps["raw_2"] += len(rows)
            raw_cpu += _raw_cpu(model, rows, ctrls, frame_skip)
    finally:
        for v in (batched, one_thread, vec):
            v.close()
    rate = {k: steps[k] / wall[k] for k in wall}
    raw_1 = steps["raw_2"] / raw_cpu
    return {"n_envs": n_envs, "threads": threads, "batched_steps_per_s": rate["batched"],
            "batched_1thread_steps_per_s": rate["batched_1"],
            "vec_steps_per_s": rate["vec"], "raw_2core_steps_per_s": rate["raw_2"],
            "raw_1core_steps_per_s": raw_1,
            "batched_vs_raw_2core": rate["batched"] / rate["raw_2"],
            "batched_vs_2x_raw_1core": rate["batched"] / (2 * raw_1),
            "batched_vs_vec": rate["batched"] / rate["vec"]}  # fmt: skip


def main() -> None:
    """Print the JSON report."""
    p = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    p.add_argument("--seconds", type=float, default=4.0, help="per measurement and env")
    p.add_argument("--envs", default=",".join(f"hoi_envs:{e}" for e in hoi_envs.ENV_IDS),
                   help="comma-separated env ids")  # fmt: skip
    p.add_argument("--n-envs", type=int, default=8, help="envs of the vectorised measurement")
    p.add_argument("--no-vec", action="store_true", help="single-core figures only")
    p.add_argument("--no-batched", action="store_true", help="skip the batched core")
    p.add_argument("--batched-only", action="store_true", help="the batched figures only")
    args = p.parse_args()
    from hoi_envs.batched import BATCHED_ENV_IDS

    out = {}
    for env_id in args.envs.split(","):
        res = {}
        if not args.batched_only:
            res.update(single_core(env_id, args.seconds))
            if not args.no_vec:
                res.update(vec_scaling(env_id, args.seconds, args.n_envs))
        if not args.no_batched and env_id.rpartition(":")[2] in BATCHED_ENV_IDS:
            res["batched"] = batched_scaling(env_id, args.seconds, args.n_envs)
        out[env_id] = res
    load = os.getloadavg()[0]
    print(json.dumps({"benchmark": "env_step", "cpu_count": os.cpu_count(),
                      "load_avg_1min": load, "envs": out}, indent=2))  # fmt: skip


if __name__ == "__main__":
    main()
