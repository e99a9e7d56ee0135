"""Trainer throughput of the cpu presets vs their vectorised envs alone, hand and body.

In one run, per prior: env-only steps/s of the preset's vectorised env (zero actions, the
preset's ``n_envs``) with 1 and 2 worker processes, alternating (``env_speedup_2_workers``
= 2 workers / 1), then end-to-end training samples/s of the preset as configured
(``e2e_samples_per_s``) and its ratio to the env-only rate of the same worker count
(``e2e_over_env``), with the trainer's time split (rollout, relabel, the updates'
wall time; the PPO and discriminator updates' own times, which overlap when they run
concurrently). The same model also trains with its discriminator update after the PPO
update instead of beside it, in alternating chunks (``e2e_samples_per_s_sequential_updates``,
``concurrent_over_sequential``). ``--options`` adds learning settings other than the
preset's (they change what is learned), each alternating with the preset in its own run:
``epochs2`` (``ppo.n_epochs=2``), ``disc4`` (``disc.minibatches=4``). The preset also
trains on the batched core (``env.vec_env: batched``, :mod:`hoi_envs.batched`, the preset's
``n_workers`` as threads) in the same alternation: ``e2e_samples_per_s_batched`` and
``batched_over_vec`` (over the preset's vectorised envs); ``--no-batched`` leaves it out.
Wall-clock; the machine's other load hits all figures alike. Prints JSON::

    python benchmarks/train_throughput.py [--updates 6] [--kinds hand body] [--options epochs2]

Run from the repository root with ``PYTHONPATH=.`` to measure the working tree (the script's
own folder comes first on ``sys.path``, so an editable install elsewhere would be imported).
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

from hoi_agents.adversarial.amp_ppo import AdversarialPPO
from hoi_agents.training.config import RunConfig
from hoi_agents.training.config_files import load_config
from hoi_agents.training.run import build_env, build_model, build_vec_env, make_demo_source

#: Learning-setting alternatives of ``--options`` (overrides of the preset).
OPTIONS: dict[str, dict[str, dict[str, int]]] = {
    "epochs2": {"ppo": {"n_epochs": 2}},
    "disc4": {"disc": {"minibatches": 4}},
}
#: Trainer time parts (``AdversarialPPO.time_totals`` keys).
PARTS = ("rollout_s", "relabel_s", "update_s", "ppo_update_s", "disc_update_s")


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


class _Tally:
    """Samples, wall seconds and trainer time parts summed over timed chunks."""

    def __init__(self) -> None:
        self.samples, self.wall = 0, 0.0
        self.parts = dict.fromkeys(PARTS, 0.0)

    def figures(self, prefix: str = "") -> dict[str, float]:
        """samples/s and each part's share of the wall time."""
        out = {f"e2e_samples_per_s{prefix}": self.samples / self.wall}
        out.update({f"share_{k[:-2]}{prefix}": v / self.wall for k, v in self.parts.items()})
        return out


class _Run:
    """A preset's model, trained in timed chunks."""

    def __init__(self, cfg: RunConfig) -> None:
        self.env = build_env(cfg)
        self.model: AdversarialPPO = build_model(cfg, self.env, make_demo_source(cfg))
        self.model.set_logger(configure(None, []))
        self.per_update = cfg.ppo.n_steps * cfg.env.n_envs
        self.model.learn(self.per_update)  # warm-up

    def train(self, updates: int, tally: _Tally, concurrent: bool = True) -> None:
        """``updates`` PPO iterations, added to ``tally``."""
        self.model.concurrent_updates = concurrent
        before = dict(self.model.time_totals)
        t0 = time.perf_counter()
        self.model.learn(updates * self.per_update, reset_num_timesteps=False)
        tally.wall += time.perf_counter() - t0
        tally.samples += updates * self.per_update
        for k in PARTS:
            tally.parts[k] += self.model.time_totals.get(k, 0.0) - before.get(k, 0.0)

    def close(self) -> None:
        self.env.close()


def end_to_end(cfg: RunConfig, updates: int, options: list[str],
               batched: bool = True) -> dict[str, float]:  # fmt: skip
    """Samples/s of the preset (concurrent updates, as shipped) and of its alternatives.

    Chunks of two updates alternate between the preset, the preset with sequential updates,
    each option's own model and (``batched``) the preset on the batched core.
    """
    runs = {"": _Run(cfg)}
    for name in options:
        runs[name] = _Run(cfg.replace(**OPTIONS[name]))
    if batched:
        options = [*options, "batched"]
        runs["batched"] = _Run(cfg.replace(env={"vec_env": "batched"}))
    tallies = {"": _Tally(), "_sequential_updates": _Tally()}
    tallies.update({f"_{name}": _Tally() for name in options})
    try:
        for _ in range(max(1, updates // 2)):
            runs[""].train(2, tallies[""])
            runs[""].train(2, tallies["_sequential_updates"], concurrent=False)
            for name in options:
                runs[name].train(2, tallies[f"_{name}"])
    finally:
        for run in runs.values():
            run.close()
    out: dict[str, float] = {}
    for prefix, tally in tallies.items():
        out.update(tally.figures(prefix))
    base = out["e2e_samples_per_s"]
    out["concurrent_over_sequential"] = base / out["e2e_samples_per_s_sequential_updates"]
    for name in options:
        key = "batched_over_vec" if name == "batched" else f"{name}_over_preset"
        out[key] = out[f"e2e_samples_per_s_{name}"] / base
    return out


def main() -> None:
    """Print the JSON figures."""
    p = argparse.ArgumentParser(description=__doc__)
    p.add_argument("--updates", type=int, default=6, help="timed PPO updates per variant")
    p.add_argument("--kinds", nargs="+", default=["hand", "body"], choices=["hand", "body"])
    p.add_argument("--options", nargs="*", default=[], choices=sorted(OPTIONS),
                   help="learning-setting alternatives to time beside the preset")  # fmt: skip
    p.add_argument("--threads", type=int, default=1, help="torch threads of the trainer")
    p.add_argument("--env-seconds", type=float, default=4.0,
                   help="env-only stepping per worker count and prior")  # fmt: skip
    p.add_argument("--no-batched", action="store_true",
                   help="leave out the preset on the batched core")  # fmt: skip
    args = p.parse_args()
    th.set_num_threads(args.threads)
    out: dict[str, object] = {"torch_threads": args.threads, "cpu_count": os.cpu_count(),
                              "load_avg_1min_start": os.getloadavg()[0]}  # fmt: skip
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
        res.update(end_to_end(cfg, args.updates, args.options, batched=not args.no_batched))
        env_rate = one if cfg.env.n_workers == 1 else two
        res["e2e_over_env"] = res["e2e_samples_per_s"] / env_rate
        out[kind] = res
    out["load_avg_1min_end"] = os.getloadavg()[0]
    print(json.dumps(out, indent=2))


if __name__ == "__main__":
    main()
