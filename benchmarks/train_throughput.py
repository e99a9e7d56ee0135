"""Trainer throughput of the cpu presets vs their vectorised envs alone, hand and body.

In one run, per prior: env-only steps/s of the preset's vectorised env (zero actions, the
preset's ``n_envs``) with 1 and 2 worker processes, alternating (``env_speedup_2_workers``
= 2 workers / 1), then end-to-end training samples/s of the preset as configured
(``e2e_samples_per_s``) and its ratio to the env-only rate of the same worker count
(``e2e_over_env``), with the trainer's time split (rollout, relabel, PPO update,
discriminator update). Wall-clock; the machine's other load hits all figures alike. Prints
JSON::

    python benchmarks/train_throughput.py [--updates 6] [--kinds hand body]
"""

from __future__ import annotations

import argparse
import json
import os
import time

os.environ.setdefault("OMP_NUM_THREADS", "1")

import numpy as np
import torch as th
from stable_baselines3.common.logger import configure

from hoi_agents.cli.train import build_env, build_model, build_vec_env, make_demo_source
from hoi_agents.training.config import RunConfig, load_config


def env_only(cfg: RunConfig, seconds: float) -> dict[int, float]:
    """Env steps/s (all envs together) of the preset's vectorised env with 1 and 2 workers.

    Both vec envs step zero actions in alternating chunks of 10 steps for ``seconds`` each,
    so the machine's other load hits both alike.
    """
    venvs = {w: build_vec_env(cfg.replace(env={"n_workers": w, "vec_env": "auto"})) for w in (1, 2)}
    steps = dict.fromkeys(venvs, 0)
    wall = dict.fromkeys(venvs, 0.0)
    actions = np.zeros((cfg.env.n_envs, *venvs[1].action_space.shape), np.float32)
    try:
        for venv in venvs.values():
            venv.reset()
            for _ in range(5):
                venv.step(actions)
        deadline = time.perf_counter() + 2 * seconds
        while time.perf_counter() < deadline:
            for w, venv in venvs.items():
                t0 = time.perf_counter()
                for _ in range(10):
                    venv.step(actions)
                wall[w] += time.perf_counter() - t0
                steps[w] += 10 * venv.num_envs
    finally:
        for venv in venvs.values():
            venv.close()
    return {w: steps[w] / wall[w] for w in venvs}


def end_to_end(cfg: RunConfig, updates: int) -> dict[str, float]:
    """Training samples/s of the preset over ``updates`` PPO updates (after one warm-up)."""
    env = build_env(cfg)
    try:
        model = build_model(cfg, env, make_demo_source(cfg))
        model.set_logger(configure(None, []))
        per_update = cfg.ppo.n_steps * cfg.env.n_envs
        model.learn(per_update)
        before = dict(model.time_totals)
        t0 = time.perf_counter()
        model.learn(updates * per_update, reset_num_timesteps=False)
        elapsed = time.perf_counter() - t0
    finally:
        env.close()
    parts = ("rollout_s", "relabel_s", "ppo_update_s", "disc_update_s")
    split = {k: model.time_totals.get(k, 0.0) - before.get(k, 0.0) for k in parts}
    total = sum(split.values()) or 1.0
    return {"e2e_samples_per_s": updates * per_update / elapsed,
            **{f"share_{k[:-2]}": v / total for k, v in split.items()}}  # fmt: skip


def main() -> None:
    """Print the JSON figures."""
    p = argparse.ArgumentParser(description=__doc__)
    p.add_argument("--updates", type=int, default=6, help="timed PPO updates per prior")
    p.add_argument("--kinds", nargs="+", default=["hand", "body"], choices=["hand", "body"])
    p.add_argument("--threads", type=int, default=1, help="torch threads of the trainer")
    p.add_argument("--env-seconds", type=float, default=4.0,
                   help="env-only stepping per worker count and prior")  # fmt: skip
    args = p.parse_args()
    th.set_num_threads(args.threads)
    out: dict[str, object] = {"torch_threads": args.threads}
    for kind in args.kinds:
        cfg = load_config(f"{kind}_cpu")
        rates = env_only(cfg, args.env_seconds)
        one, two = rates[1], rates[2]
        res = {
            "n_envs": cfg.env.n_envs,
            "preset_workers": cfg.env.n_workers,
            "env_steps_per_s_1_worker": one,
            "env_steps_per_s_2_workers": two,
            "env_speedup_2_workers": two / one,
        }
        res.update(end_to_end(cfg, args.updates))
        env_rate = one if cfg.env.n_workers == 1 else two
        res["e2e_over_env"] = res["e2e_samples_per_s"] / env_rate
        out[kind] = res
    print(json.dumps(out, indent=2))


if __name__ == "__main__":
    main()
