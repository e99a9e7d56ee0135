"""Env steps/s of each environment vs raw ``mj_step x frame_skip`` of the same model.

Both measured in the same run, interleaved in chunks so machine noise hits both alike, with
process CPU time (one core). Also SubprocVecEnv scaling 1 -> 2 workers (wall time; needs
two free cores to reach 2x). Prints JSON: ``python benchmarks/env_step.py [--seconds S]``.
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


def _env_chunk(env, n: int, rng) -> float:
    t0 = time.process_time()
    for _ in range(n):
        _, _, terminated, truncated, _ = env.step(rng.uniform(-0.3, 0.3, env.action_space.shape))
        if terminated or truncated:
            env.reset()
    return time.process_time() - t0


def _raw_chunk(model, data, n: int, frame_skip: int, rng) -> float:
    lo, hi = model.actuator_ctrlrange.T
    t0 = time.process_time()
    for _ in range(n):
        data.ctrl[:] = np.clip(rng.uniform(-0.3, 0.3, model.nu), lo, hi)
        mujoco.mj_step(model, data, nstep=frame_skip)
        if data.qpos[2] < 0.5 and model.nq > 48:
            mujoco.mj_resetData(model, data)
    return time.process_time() - t0


def single_core(env_id: str, seconds: float) -> dict:
    env = gym.make(env_id).unwrapped
    env.reset(seed=0)
    model = env.model
    data = mujoco.MjData(model)
    rng = np.random.default_rng(0)
    t_env = t_raw = 0.0
    n_env = n_raw = 0
    chunk = 60
    deadline = time.perf_counter() + seconds
    while time.perf_counter() < deadline:
        t_env += _env_chunk(env, chunk, rng)
        n_env += chunk
        t_raw += _raw_chunk(model, data, chunk, env.frame_skip, rng)
        n_raw += chunk
    env.close()
    env_rate, raw_rate = n_env / t_env, n_raw / t_raw
    return {"env_steps_per_s": env_rate, "raw_steps_per_s": raw_rate,
            "ratio_env_over_raw": env_rate / raw_rate}  # fmt: skip


def subproc_scaling(env_id: str, seconds: float) -> dict:
    from stable_baselines3.common.env_util import make_vec_env
    from stable_baselines3.common.vec_env import SubprocVecEnv

    rates = {}
    for n in (1, 2):
        venv = make_vec_env(env_id, n_envs=n, seed=0, vec_env_cls=SubprocVecEnv)
        venv.reset()
        act = np.zeros((n, *venv.action_space.shape))
        steps = 0
        t0 = time.perf_counter()
        while time.perf_counter() - t0 < seconds:
            venv.step(act)
            steps += n
        rates[n] = steps / (time.perf_counter() - t0)
        venv.close()
    return {"workers_1_steps_per_s": rates[1], "workers_2_steps_per_s": rates[2],
            "scaling_1_to_2": rates[2] / rates[1]}  # fmt: skip


def main() -> None:
    p = argparse.ArgumentParser()
    p.add_argument("--seconds", type=float, default=4.0)
    p.add_argument("--envs", default=",".join(f"hoi_envs:{e}" for e in hoi_envs.ENV_IDS))
    args = p.parse_args()
    out = {}
    for env_id in args.envs.split(","):
        try:
            gym.spec(env_id.split(":")[-1])
        except gym.error.Error:
            continue
        res = single_core(env_id, args.seconds)
        res.update(subproc_scaling(env_id, args.seconds / 2))
        out[env_id] = res
    print(json.dumps({"benchmark": "env_step", "cpu_count": os.cpu_count(), "envs": out}, indent=2))


if __name__ == "__main__":
    main()
