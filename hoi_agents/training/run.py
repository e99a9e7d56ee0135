"""A skill prior's run: its env, its model, starting it in a new run folder and resuming it.

``python -m hoi_agents.train {hand,body}`` calls :func:`run_training`; ``--resume RUN``
calls :func:`resume_training`. Both train with :func:`hoi_agents.training.run_loop.learn`.
"""

from __future__ import annotations

import importlib
import math
from collections.abc import Callable
from pathlib import Path
from typing import Any

import torch as th
from stable_baselines3.common.env_util import make_vec_env
from stable_baselines3.common.vec_env import DummyVecEnv, SubprocVecEnv, VecEnv

from hoi_agents.adversarial.amp_ppo import AdversarialPPO
from hoi_agents.adversarial.demo import DemoSource
from hoi_agents.adversarial.latents import LatentVecEnvWrapper
from hoi_agents.training.checkpoint import load_checkpoint, new_run_dir, newest_intact_checkpoint
from hoi_agents.training.config import RunConfig, config_to_dict
from hoi_agents.training.config_files import dump_config, load_config
from hoi_agents.training.env_kwargs import check_env_kwargs
from hoi_agents.training.run_loop import apply_overrides, learn


def build_vec_env(cfg: RunConfig) -> VecEnv:
    """The configured vectorised env (Monitor per env), without the latent wrapper.

    Uses ``hoi_envs.make_vec_env`` (``auto``/``multi``: ``n_workers`` processes with several
    envs each) when the installed ``hoi_envs`` has it, else SB3's ``make_vec_env``
    (``subproc``, ``multi``: one process per env); ``batched``:
    :func:`hoi_envs.batched.make_batched_vec_env` on ``n_workers`` threads.
    """
    e = cfg.env
    if e.vec_env == "batched":
        from hoi_envs.batched import make_batched_vec_env

        return make_batched_vec_env(e.id, e.n_envs, n_threads=e.n_workers, seed=cfg.seed,
                                    env_kwargs=dict(e.kwargs), backend=e.backend)  # fmt: skip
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
    """:func:`build_vec_env` with the teacher's labels (``env.teacher``) and the latent sampler."""
    venv = build_vec_env(cfg)
    if cfg.env.teacher is not None:
        from hoi_agents.training.teacher import TrackerLabels

        venv = TrackerLabels(venv, cfg.env.teacher)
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


def apply_fixed_sigma(model: AdversarialPPO, cfg: RunConfig) -> bool:
    """Set a resumed model's constant log sigma to the config's ``ppo.log_std_init``.

    With ``ppo.fixed_log_std`` the policy's sigma never trains, so the config's value is the
    one the run means: a run folder seeded with a checkpoint and a config with another
    ``log_std_init`` continues with that sigma (e.g. a tracker's exploration lowered for a
    second stage). Returns whether the value changed (it never does for a run resumed with
    its own config).
    """
    log_std = getattr(model.policy, "log_std", None)
    if not cfg.ppo.fixed_log_std or log_std is None:
        return False
    target = float(cfg.ppo.log_std_init)
    if bool(th.all(log_std.detach() == target)):
        return False
    with th.no_grad():
        log_std.fill_(target)
    print(f"log sigma set to the config's {target} (fixed sigma {math.exp(target):.4f})",
          flush=True)  # fmt: skip
    return True


def run_training(
    cfg: RunConfig, out: str | Path = "runs", progress_bar: bool = True
) -> tuple[AdversarialPPO, Path]:
    """Start a new run under ``out``; returns the model and the run directory.

    Raises:
        ValueError: ``cfg.env.kwargs`` has a key the env does not take (no folder is made).
    """
    check_env_kwargs(cfg.env.id, cfg.env.kwargs, f"config {cfg.name!r}")
    run_dir = new_run_dir(out, cfg.name)
    dump_config(cfg, run_dir / "config.yaml")
    # NOTE: the demo source first: it builds (once, in this process) the motion-library
    # groups that the env workers' starting poses read too (the hand's grasp clips).
    demo_source = make_demo_source(cfg)
    env = build_env(cfg)
    try:
        model = build_model(cfg, env, demo_source)
        learn(model, cfg, run_dir, resumed=False, progress_bar=progress_bar)
    finally:
        env.close()
    return model, run_dir


def resume_training(
    run_dir: str | Path,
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

    A run with no checkpoint yet (killed before its first) starts again from step 0 in the
    same folder; a truncated or corrupt newest checkpoint is set aside with a warning and
    the run continues from the one before it
    (:func:`~hoi_agents.training.checkpoint.newest_intact_checkpoint`).
    """
    run_dir = Path(run_dir)
    cfg = apply_overrides(load_config(run_dir / "config.yaml"), total_steps, n_envs)
    ckpt = newest_intact_checkpoint(run_dir)
    demo_source = make_demo_source(cfg)  # before the env workers (see run_training)
    env = build_env(cfg)
    try:
        if ckpt is None:
            model = build_model(cfg, env, demo_source)
        else:
            model = load_checkpoint(ckpt, env=env, demo_source=demo_source, device=cfg.device,
                                    **training_settings(cfg))  # fmt: skip
            apply_fixed_sigma(model, cfg)
        learn(model, cfg, run_dir, resumed=ckpt is not None, progress_bar=progress_bar)
    finally:
        env.close()
    return model
