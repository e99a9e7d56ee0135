"""Train a skill prior (hand, body) or the hand-object policy (hoi); resume a run.

Usage::

    python -m hoi_agents.train {hand,body,hoi} [--config PRESET_OR_YAML] [--total-steps N]
        [--n-envs N] [--out runs/]
    python -m hoi_agents.train --resume RUN_DIR [--total-steps N]
    python -m hoi_agents.train hoi --init-from POLICY [--config ...]   # warm start

``--config`` takes a YAML path, a preset name (``hand_cpu``) or a preset level (``smoke``,
``cpu``, ``paper``: prefixed with the kind).
"""

from __future__ import annotations

import argparse
import importlib
import sys
from collections.abc import Callable, Sequence
from pathlib import Path
from typing import Any

import torch as th
from stable_baselines3.common.callbacks import BaseCallback, CallbackList
from stable_baselines3.common.env_util import make_vec_env
from stable_baselines3.common.logger import configure
from stable_baselines3.common.vec_env import DummyVecEnv, SubprocVecEnv, VecEnv

from hoi_agents.adversarial.amp_ppo import AdversarialPPO
from hoi_agents.adversarial.demo import DemoSource
from hoi_agents.adversarial.latents import LatentVecEnvWrapper
from hoi_agents.cli.plots import CURVES, plot_learning_curves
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
from hoi_agents.training.hoi_config import HOIRunConfig
from hoi_envs.util.cli import make_parser

PRESET_LEVELS = ("smoke", "cpu", "paper")


def build_vec_env(cfg: RunConfig) -> VecEnv:
    """The configured vectorised env (Monitor per env), without the latent wrapper.

    Uses ``hoi_envs.make_vec_env`` (``auto``/``multi``: ``n_workers`` processes with several
    envs each) when the installed ``hoi_envs`` has it, else SB3's ``make_vec_env``
    (``subproc``, ``multi``: one process per env).
    """
    e = cfg.env
    hoi_make = getattr(importlib.import_module("hoi_envs"), "make_vec_env", None)
    if hoi_make is not None:
        return hoi_make(e.id, e.n_envs, n_workers=e.n_workers, seed=cfg.seed,
                        env_kwargs=dict(e.kwargs), vec_env_cls=e.vec_env)  # fmt: skip
    vec = e.vec_env if e.vec_env != "auto" else ("dummy" if e.n_workers == 1 else "subproc")
    return make_vec_env(
        e.id,
        n_envs=e.n_envs,
        seed=cfg.seed,
        env_kwargs=dict(e.kwargs),
        vec_env_cls=DummyVecEnv if vec == "dummy" else SubprocVecEnv,
    )


def build_env(cfg: RunConfig) -> LatentVecEnvWrapper:
    """:func:`build_vec_env` wrapped with the latent sampler."""
    return LatentVecEnvWrapper(
        build_vec_env(cfg), cfg.latent.dim, cfg.latent.steps_min, cfg.latent.steps_max,
        seed=cfg.seed,
    )  # fmt: skip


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
    """A fresh :class:`AdversarialPPO` from the config.

    The discriminator update runs beside the PPO update (a second thread) when the env has
    more than one worker: ``n_workers`` is the number of cores the run may use.
    """
    p = cfg.ppo
    return AdversarialPPO(
        "MlpPolicy",
        env,
        demo_source=demo_source,
        policy_kwargs={
            "net_arch": {"pi": list(p.pi_net_arch), "vf": list(p.vf_net_arch)},
            "log_std_init": p.log_std_init,
        },
        seed=cfg.seed,
        device=cfg.device,
        verbose=0,
        **training_settings(cfg),
    )


def training_settings(cfg: RunConfig) -> dict[str, Any]:
    """The model attributes the config sets that a resumed run may change (not the nets).

    :func:`build_model` builds with them and :func:`resume_training` loads the checkpoint
    with them, so a continued run trains with its ``config.yaml`` (e.g. a fine-tune with
    another diversity weight) rather than the settings pickled in the checkpoint.
    """
    p = cfg.ppo
    return {
        "adversarial": cfg.adversarial,
        "fixed_log_std": p.fixed_log_std,
        "run_config": config_to_dict(cfg),
        "concurrent_updates": cfg.env.n_workers > 1,
        "n_steps": p.n_steps,
        "batch_size": p.batch_size,
        "n_epochs": p.n_epochs,
        "learning_rate": p.learning_rate,
        "gamma": p.gamma,
        "gae_lambda": p.gae_lambda,
        "clip_range": p.clip_range,
        "ent_coef": p.ent_coef,
        "vf_coef": p.vf_coef,
        "max_grad_norm": p.max_grad_norm,
        "target_kl": p.target_kl,
    }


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
    cfg: RunConfig | HOIRunConfig,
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
                # HOI runs keep no best checkpoint: their figures come from the report.
                best_metric=cfg.best_metric if isinstance(cfg, RunConfig) else None,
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


def load_kind_config(kind: str, config: str | Path) -> RunConfig | HOIRunConfig:
    """The config a ``--config`` value names for ``kind``.

    ``config`` is a preset level (``cpu`` -> ``<kind>_cpu``), a preset name or a YAML path.

    Raises:
        ValueError: Unknown preset/file or bad content (from :func:`load_config`), or a
            config of another kind.
    """
    name = f"{kind}_{config}" if str(config) in PRESET_LEVELS else config
    cfg = load_config(name)
    if cfg.kind != kind:
        raise ValueError(f"config {str(name)!r} is for kind {cfg.kind!r}, not {kind!r}")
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
    """Continue ``run_dir`` from its newest checkpoint until ``total_steps``.

    The run's ``config.yaml`` (with the overrides) is the config the continued run trains
    with and the one its new checkpoints record (``run_config``, the env :func:`load_prior
    <hoi_agents.training.prior.load_prior>` rebuilds), also where the checkpoint it continues
    from recorded another (a run seeded with another run's checkpoint, e.g. to fine-tune a
    prior in a changed env).
    """
    cfg = _apply_overrides(load_config(run_dir / "config.yaml"), total_steps, n_envs)
    ckpt = latest_checkpoint(run_dir)
    env = build_env(cfg)
    try:
        model = load_checkpoint(ckpt, env=env, demo_source=make_demo_source(cfg),
                                device=cfg.device, **training_settings(cfg))  # fmt: skip
        _learn(model, cfg, run_dir, resumed=True, progress_bar=progress_bar)
    finally:
        env.close()
    return model


def build_parser() -> argparse.ArgumentParser:
    """The parser of ``python -m hoi_agents.train``."""
    parser = make_parser("python -m hoi_agents.train", __doc__)
    parser.add_argument(
        "kind",
        nargs="?",
        choices=(*KINDS, "hoi"),
        help="skill prior (hand, body) or the hand-object policy (hoi); optional with "
        "--resume, which reads it from the run",
    )
    parser.add_argument(
        "--config",
        default="cpu",
        help="YAML path, preset name (hand_cpu) or level (smoke, cpu, paper); ignored with "
        "--resume (the run's own config is used)",
    )
    parser.add_argument(
        "--resume", type=Path, default=None, metavar="RUN", help="run directory to continue"
    )
    parser.add_argument(
        "--total-steps", type=int, default=None, help="env steps in total (overrides the config)"
    )
    parser.add_argument(
        "--n-envs", type=int, default=None, help="parallel envs (overrides the config)"
    )
    parser.add_argument(
        "--init-from",
        type=Path,
        default=None,
        metavar="POLICY",
        help="hoi only: start from a trained HOI policy (checkpoint, run or policy folder; "
        "actions may be appended), overrides the config's init_from",
    )
    parser.add_argument("--out", type=Path, default=Path("runs"), help="folder of new run folders")
    parser.add_argument("--no-progress-bar", action="store_true", help="no progress bar")
    parser.add_argument(
        "--threads",
        type=int,
        default=1,
        help="torch CPU threads (default 1: the nets are small, and more threads "
        "oversubscribe the cores the simulation needs)",
    )
    return parser


def run_kind(run_dir: Path) -> str:
    """The kind (``hand``, ``body``, ``hoi``) a run directory was trained for.

    Raises:
        ValueError: ``run_dir`` is not a run directory (no readable ``config.yaml``).
    """
    cfg_path = Path(run_dir) / "config.yaml"
    if not cfg_path.is_file():
        raise ValueError(f"{run_dir} is not a run directory: no config.yaml in it")
    return load_config(cfg_path).kind


def _parse(argv: Sequence[str] | None) -> argparse.Namespace:
    parser = build_parser()
    args = parser.parse_args(argv)
    if args.resume is None:
        if args.kind is None:
            parser.error("kind (hand, body or hoi) is required unless --resume RUN is given")
        if args.init_from is not None and args.kind != "hoi":
            parser.error(f"--init-from is for the hand-object policy (hoi), not {args.kind}")
        return args
    try:
        kind = run_kind(args.resume)
    except ValueError as exc:
        parser.error(str(exc))
    if args.kind is not None and args.kind != kind:
        parser.error(f"--resume {args.resume} is a {kind} run, not {args.kind}")
    args.kind = kind
    if args.init_from is not None:
        parser.error("--init-from starts a new run; a resumed run keeps its weights")
    return args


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
    if args.kind == "hoi":  # the hand-object policy over the frozen priors
        from hoi_agents.hierarchical.trainer import resume_hoi_training as resume
        from hoi_agents.hierarchical.trainer import run_hoi_training as run
    else:
        resume, run = resume_training, run_training
    if args.resume is not None:
        model: Any = resume(args.resume, args.total_steps, args.n_envs, progress)
        print(f"resumed {args.resume} to {model.num_timesteps} steps")
        return 0
    try:
        cfg = _apply_overrides(load_kind_config(args.kind, args.config), args.total_steps,
                               args.n_envs)  # fmt: skip
        if args.init_from is not None:
            cfg = cfg.replace(init_from=str(args.init_from))
        if getattr(cfg, "init_from", "") and not Path(cfg.init_from).exists():
            raise ValueError(f"init_from {cfg.init_from} does not exist (a HOI checkpoint, run "
                             f"or policy folder)")  # fmt: skip
    except ValueError as exc:
        print(f"error: {exc}", file=sys.stderr)
        return 2
    model, run_dir = run(cfg, args.out, progress)
    print(f"run {run_dir}: {model.num_timesteps} steps")
    return 0


if __name__ == "__main__":
    sys.exit(main())
