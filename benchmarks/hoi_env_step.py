"""Cost of the priors in the loop: LatentGraspEnv vs plain FullBodyGrasp-v0 steps.

Both sides run the same number of simulation steps in process CPU time, chunks alternating
so machine noise hits both alike: FullBodyGrasp-v0 with random residuals (``raw``), and the
latent env (``llc_steps=1``) with random latents, i.e. the same physics plus decoding by both
priors and both style rewards. ``latent_over_raw = raw time / latent time`` is the share of a
latent step spent outside the priors (1.0: the priors cost nothing). A third side runs the
latent env with the priors' torch modules instead of their NumPy copies
(:mod:`hoi_agents.training.numpy_nets`): ``numpy_over_torch`` = torch time / NumPy time.
Resets are included.

Prints JSON: ``python benchmarks/hoi_env_step.py [--seconds S] [--object NAME]``. Run from
the repository root with ``PYTHONPATH=.`` to measure the working tree.
"""

from __future__ import annotations

import argparse
import json
import os
import time

os.environ.setdefault("OMP_NUM_THREADS", "1")

import gymnasium as gym
import numpy as np
import torch as th

from hoi_agents.hierarchical.latent_env import LatentGraspEnv
from hoi_agents.training.prior import load_prior


def _chunk(env, n: int, rng: np.random.Generator) -> float:
    """CPU seconds of ``n`` steps of ``env`` (random actions, resets on episode end)."""
    t = 0.0
    for _ in range(n):
        a = rng.uniform(-1, 1, env.action_space.shape)
        t0 = time.process_time()
        _, _, term, trunc, _ = env.step(a)
        if term or trunc:
            env.reset()
        t += time.process_time() - t0
    return t


def main() -> None:
    """Measure and print the JSON."""
    p = argparse.ArgumentParser(description=__doc__)
    p.add_argument("--seconds", type=float, default=20.0, help="total CPU budget (approx.)")
    p.add_argument("--object", default="sphere")
    args = p.parse_args()
    th.set_num_threads(1)
    raw = gym.make("hoi_envs:FullBodyGrasp-v0", object_name=args.object)

    def latent_env(numpy_copies: bool) -> LatentGraspEnv:
        priors = (
            load_prior("body", numpy_copies=numpy_copies),
            load_prior("hand", numpy_copies=numpy_copies),
        )
        env = gym.make("hoi_envs:FullBodyGrasp-v0", object_name=args.object)
        return LatentGraspEnv(env, *priors)

    latent, torch_latent = latent_env(True), latent_env(False)
    for env in (raw, latent, torch_latent):
        env.reset(seed=0)
    rng = np.random.default_rng(0)
    t_raw = t_lat = t_torch = 0.0
    steps = 0
    while t_raw + t_lat + t_torch < args.seconds:
        t_raw += _chunk(raw, 50, rng)
        t_lat += _chunk(latent, 50, rng)
        t_torch += _chunk(torch_latent, 50, rng)
        steps += 50
    print(json.dumps({
        "object": args.object, "steps_each": steps,
        "raw_steps_per_s": steps / t_raw, "latent_steps_per_s": steps / t_lat,
        "latent_torch_steps_per_s": steps / t_torch,
        "latent_over_raw": t_raw / t_lat,
        "numpy_over_torch": t_torch / t_lat,
        "priors_ms_per_step": 1e3 * (t_lat - t_raw) / steps,
        "priors_torch_ms_per_step": 1e3 * (t_torch - t_raw) / steps,
    }, indent=2))  # fmt: skip


if __name__ == "__main__":
    main()
