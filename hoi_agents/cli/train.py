"""Train a hand or body skill prior, or the hand-object policy over both (``hoi``).

Usage::

    python -m hoi_agents.train {hand,body,hoi} --config PRESET_OR_YAML [--resume DIR]
        [--total-steps N] [--n-envs N] [--out runs/]

``--config`` takes a YAML path, a preset name (``hand_cpu``) or a preset level (``smoke``,
``cpu``, ``paper``: prefixed with the kind).
"""

from __future__ import annotations

import argparse
import csv
import importlib
import sys
from collections.abc import Callable, Sequence
from pathlib import Path
from typing import Any

import matplotlib
import torch as th

matplotlib.use("Agg")
import matplotlib.pyplot as plt
from stable_baselines3.common.callbacks import BaseCallback, CallbackList
from stable_baselines3.common.env_util import make_vec_env
from stable_baselines3.common.logger import configure
from stable_baselines3.common.vec_env import DummyVecEnv, SubprocVecEnv

from hoi_agents.adversarial.amp_ppo import AdversarialPPO
from hoi_agents.adversarial.demo import DemoSource
from hoi_agents.adversarial.latents import LatentVecEnvWrapper
from hoi_agents.training.checkpoint import (
    CheckpointCallback,
    latest_checkpoint,
    load_checkpoint,
    new_run_dir,
)
from hoi_agents.training.config import (
    KINDS,
    RunConfig,
    config_to_dict,
    dump_config,
    load_config,
)
from hoi_envs.util.io import atomic_path

PRESET_LEVELS = ("smoke", "cpu", "paper")
#: Curves plotted into ``learning_curves.png``: (title, logger keys).
CURVES = (
    ("task reward", ("reward/task",)),
    ("style reward", ("reward/style",)),
    ("encoder reward", ("reward/enc",)),
    ("total reward", ("reward/total",)),
    ("discriminator accuracy", ("disc/agent_acc", "disc/demo_acc")),
    ("encoder alignment E[z·q]", ("enc/alignment",)),
    ("diversity bonus", ("train/diversity_bonus",)),
    ("approx KL per update", ("train/approx_kl_update",)),
    ("episode length", ("rollout/ep_len_mean",)),
)


def build_env(cfg: RunConfig) -> LatentVecEnvWrapper:
    """Vectorised env (Monitor per env) wrapped with the latent sampler."""
    e = cfg.env
    vec = e.vec_env if e.vec_env != "auto" else ("dummy" if e.n_workers == 1 else "subproc")
    venv = make_vec_env(
        e.id,
        n_envs=e.n_envs,
        seed=cfg.seed,
        env_kwargs=dict(e.kwargs),
        vec_env_cls=DummyVecEnv if vec == "dummy" else SubprocVecEnv,
    )
    return LatentVecEnvWrapper(
        venv, cfg.latent.dim, cfg.latent.steps_min, cfg.latent.steps_max, seed=cfg.seed
    )


def load_factory(dotted: str) -> Callable[..., DemoSource]:
    """Import ``"package.module:function"`` (or ``"package.module.function"``).

    Raises:
        ValueError: If the path cannot be imported or does not name a callable.
    """
    module_name, sep, attr = dotted.partition(":")
    if not sep:
        module_name, _, attr = dotted.rpartition(".")
    try:
        obj = getattr(importlib.import_module(module_name), attr)
    except (ImportError, AttributeError, ValueError) as exc:
        raise ValueError(
            f"cannot import demo-source factory {dotted!r} (expected 'module:function'): {exc}"
        ) from exc
    if not callable(obj):
        raise ValueError(f"demo-source factory {dotted!r} is not callable: {obj!r}")
    return obj


def make_demo_source(cfg: RunConfig) -> DemoSource | None:
    """Call the configured factory ``(kind, history_len)``; None with ``task_reward_only``."""
    if cfg.rewards.task_reward_only:
        return None
    return load_factory(cfg.demo_source_factory)(cfg.kind, cfg.disc.history_len)


def build_model(
    cfg: RunConfig, env: LatentVecEnvWrapper, demo_source: DemoSource | None
) -> AdversarialPPO:
    """A fresh :class:`AdversarialPPO` from the config."""
    p = cfg.ppo
    return AdversarialPPO(
        "MlpPolicy",
        env,
        adversarial=cfg.adversarial,
        demo_source=demo_source,
        fixed_log_std=p.fixed_log_std,
        run_config=config_to_dict(cfg),
        n_steps=p.n_steps,
        batch_size=p.batch_size,
        n_epochs=p.n_epochs,
        learning_rate=p.learning_rate,
        gamma=p.gamma,
        gae_lambda=p.gae_lambda,
        clip_range=p.clip_range,
        ent_coef=p.ent_coef,
        vf_coef=p.vf_coef,
        max_grad_norm=p.max_grad_norm,
        target_kl=p.target_kl,
        policy_kwargs={
            "net_arch": {"pi": list(p.pi_net_arch), "vf": list(p.vf_net_arch)},
            "log_std_init": p.log_std_init,
        },
        seed=cfg.seed,
        device=cfg.device,
        verbose=0,
    )


def _read_progress(run_dir: Path) -> dict[str, list[tuple[float, float]]]:
    series: dict[str, list[tuple[float, float]]] = {}
    for csv_path in sorted((run_dir / "logs").glob("seg-*/progress.csv")):
        with open(csv_path, newline="", encoding="utf-8") as fh:
            for row in csv.DictReader(fh):
                x = row.get("time/total_timesteps") or ""
                if not x:
                    continue
                for key, value in row.items():
                    if key and value not in ("", None):
                        try:
                            series.setdefault(key, []).append((float(x), float(value)))
                        except ValueError:
                            continue
    return series


def plot_learning_curves(
    run_dir: str | Path, curves: Sequence[tuple[str, tuple[str, ...]]] = CURVES
) -> Path:
    """Write ``<run_dir>/learning_curves.png`` from all log segments (atomic)."""
    run_dir = Path(run_dir)
    series = _read_progress(run_dir)
    rows = max(1, -(-len(curves) // 3))
    fig, axes = plt.subplots(rows, 3, figsize=(13, 3.4 * rows), squeeze=False)
    for ax, (title, keys) in zip(axes.flat, curves):
        for key in keys:
            points = sorted(series.get(key, []))
            if points:
                xs, ys = zip(*points)
                ax.plot(xs, ys, label=key)
        ax.set_title(title)
        ax.set_xlabel("env steps")
        if len(keys) > 1 and ax.get_lines():
            ax.legend(fontsize=8)
    fig.tight_layout()
    out = run_dir / "learning_curves.png"
    with atomic_path(out) as tmp:
        fig.savefig(tmp, dpi=80)
    plt.close(fig)
    return out


def _new_log_segment(run_dir: Path) -> Path:
    logs = run_dir / "logs"
    logs.mkdir(parents=True, exist_ok=True)
    k = len(list(logs.glob("seg-*")))
    while (logs / f"seg-{k:03d}").exists():
        k += 1
    seg = logs / f"seg-{k:03d}"
    seg.mkdir()
    return seg


def _learn(
    model: AdversarialPPO,
    cfg: RunConfig,
    run_dir: Path,
    resumed: bool,
    progress_bar: bool,
    extra_callbacks: Sequence[BaseCallback] = (),
    curves: Sequence[tuple[str, tuple[str, ...]]] = CURVES,
) -> AdversarialPPO:
    seg = _new_log_segment(run_dir)
    dump_config(cfg, seg / "config.yaml")
    model.set_logger(configure(str(seg), ["csv", "tensorboard"]))
    callback = CallbackList(
        [
            CheckpointCallback(
                run_dir,
                cfg.checkpoint_every,
                on_save=lambda _p: plot_learning_curves(run_dir, curves),
                best_metric=getattr(cfg, "best_metric", None),
            ),
            *extra_callbacks,
        ]
    )
    remaining = cfg.total_steps - model.num_timesteps
    if remaining > 0:
        # NOTE: with reset_num_timesteps=False SB3 adds num_timesteps to the budget itself.
        model.learn(
            remaining,
            callback=callback,
            reset_num_timesteps=not resumed,
            progress_bar=progress_bar,
        )
    plot_learning_curves(run_dir, curves)
    return model


def _apply_overrides(
    cfg: RunConfig, total_steps: int | None = None, n_envs: int | None = None
) -> RunConfig:
    if total_steps is not None:
        cfg = cfg.replace(total_steps=total_steps)
    if n_envs is not None:
        cfg = cfg.replace(env={"n_envs": n_envs})
    return cfg


def run_training(
    cfg: RunConfig, out: str | Path = "runs", progress_bar: bool = True
) -> tuple[AdversarialPPO, Path]:
    """Start a new run under ``out``; returns the model and the run directory."""
    run_dir = new_run_dir(out, cfg.name)
    dump_config(cfg, run_dir / "config.yaml")
    env = build_env(cfg)
    try:
        model = build_model(cfg, env, make_demo_source(cfg))
        _learn(model, cfg, run_dir, resumed=False, progress_bar=progress_bar)
    finally:
        env.close()
    return model, run_dir


def resume_training(
    run_dir: Path,
    total_steps: int | None = None,
    n_envs: int | None = None,
    progress_bar: bool = False,
) -> AdversarialPPO:
    """Continue ``run_dir`` from its newest checkpoint until ``total_steps``."""
    cfg = _apply_overrides(load_config(run_dir / "config.yaml"), total_steps, n_envs)
    ckpt = latest_checkpoint(run_dir)
    env = build_env(cfg)
    try:
        model = load_checkpoint(ckpt, env=env, demo_source=make_demo_source(cfg), device=cfg.device)
        _learn(model, cfg, run_dir, resumed=True, progress_bar=progress_bar)
    finally:
        env.close()
    return model


def _parse(argv: Sequence[str] | None) -> argparse.Namespace:
    parser = argparse.ArgumentParser(prog="python -m hoi_agents.train", description=__doc__)
    parser.add_argument(
        "kind", choices=(*KINDS, "hoi"), help="skill prior, or the hand-object policy"
    )
    parser.add_argument("--config", default="cpu", help="YAML path, preset, or smoke/cpu/paper")
    parser.add_argument("--resume", type=Path, default=None, help="run directory to continue")
    parser.add_argument("--total-steps", type=int, default=None)
    parser.add_argument("--n-envs", type=int, default=None)
    parser.add_argument("--out", type=Path, default=Path("runs"))
    parser.add_argument("--no-progress-bar", action="store_true")
    parser.add_argument(
        "--threads",
        type=int,
        default=1,
        help="torch CPU threads (default 1: the nets are small, and more threads "
        "oversubscribe the cores the simulation needs)",
    )
    return parser.parse_args(argv)


def main(argv: Sequence[str] | None = None) -> int:
    """CLI entry point; returns the exit code."""
    args = _parse(argv)
    if args.threads < 1:
        print(f"error: --threads must be >= 1, got {args.threads}", file=sys.stderr)
        return 2
    # NOTE: torch defaults to one thread per core; with the simulation on the same cores
    # that oversubscribes them (PPO updates measured 10x slower with two runs side by side).
    th.set_num_threads(args.threads)
    progress = not args.no_progress_bar
    if args.kind == "hoi":
        return _main_hoi(args, progress)
    if args.resume is not None:
        model: Any = resume_training(args.resume, args.total_steps, args.n_envs, progress)
        print(f"resumed {args.resume} to {model.num_timesteps} steps")
        return 0
    name = f"{args.kind}_{args.config}" if args.config in PRESET_LEVELS else args.config
    cfg = _apply_overrides(load_config(name), args.total_steps, args.n_envs)
    if cfg.kind != args.kind:
        print(
            f"error: config {name!r} is for kind {cfg.kind!r}, not {args.kind!r}", file=sys.stderr
        )
        return 2
    model, run_dir = run_training(cfg, args.out, progress)
    print(f"run {run_dir}: {model.num_timesteps} steps")
    return 0


def _main_hoi(args: argparse.Namespace, progress: bool) -> int:
    """``train hoi``: the hand-object policy over the frozen priors."""
    from hoi_agents.hierarchical.trainer import resume_hoi_training, run_hoi_training

    if args.resume is not None:
        model: Any = resume_hoi_training(args.resume, args.total_steps, args.n_envs, progress)
        print(f"resumed {args.resume} to {model.num_timesteps} steps")
        return 0
    name = f"hoi_{args.config}" if args.config in PRESET_LEVELS else args.config
    cfg = _apply_overrides(load_config(name), args.total_steps, args.n_envs)
    if cfg.kind != "hoi":
        print(f"error: config {name!r} is for kind {cfg.kind!r}, not 'hoi'", file=sys.stderr)
        return 2
    model, run_dir = run_hoi_training(cfg, args.out, progress)
    print(f"run {run_dir}: {model.num_timesteps} steps")
    return 0


if __name__ == "__main__":
    sys.exit(main())
