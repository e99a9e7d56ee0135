"""Training of the hand-object policy: plain SB3 PPO on :class:`LatentGraspEnv`.

``python -m hoi_agents.train hoi --config cpu`` (``make train-hoi``) calls
:func:`run_hoi_training`; ``--resume RUN`` calls :func:`resume_hoi_training`. Run folders,
atomic checkpoints, log segments and learning curves are the skill priors' own
(:mod:`hoi_agents.training.checkpoint`, :mod:`hoi_agents.training.run_loop`); this module
adds the model, the two-stage schedule and the HOI logs, over the envs of
:mod:`hoi_agents.hierarchical.hoi_env` and the observation normaliser stored inside each
checkpoint (:mod:`hoi_agents.hierarchical.hoi_model`).
"""

from __future__ import annotations

from pathlib import Path
from typing import Any

import torch as th
from stable_baselines3 import PPO
from stable_baselines3.common.vec_env import VecEnv

from hoi_agents.hierarchical.callbacks import HOILogger, StageSchedule
from hoi_agents.hierarchical.hoi_env import build_vec_env
from hoi_agents.hierarchical.hoi_model import attach_normalizer, freeze_log_std, load_hoi_model
from hoi_agents.training.checkpoint import new_run_dir, newest_intact_checkpoint
from hoi_agents.training.config import config_to_dict
from hoi_agents.training.config_files import dump_config, load_config
from hoi_agents.training.env_kwargs import check_env_kwargs
from hoi_agents.training.hoi_config import HOIRunConfig
from hoi_agents.training.run_loop import apply_overrides, learn
from hoi_envs.util.io import write_json

# The trainer's names, and the env and model helpers the rollouts and reports take from here.
__all__ = [
    "HOI_CURVES",
    "IMITATION_CACHE",
    "build_model",
    "is_hoi_run",
    "load_hoi_run_config",
    "resume_hoi_training",
    "run_hoi_training",
]

#: Curves of ``learning_curves.png`` for HOI runs: (title, logger keys).
HOI_CURVES = (
    ("task reward", ("task/total",)),
    ("style reward", ("style/body", "style/hand")),
    ("total reward", ("reward/total",)),
    ("grasp outcomes", ("grasp/reached_rate", "grasp/success_rate")),
    ("hand-reference rewards", ("task/position", "task/orientation", "task/contact_mask")),
    ("episode length (high-level steps)", ("rollout/ep_len_mean",)),
)


def build_model(cfg: HOIRunConfig, venv: VecEnv) -> PPO:
    """A fresh PPO for the high-level policy; ``model.obs_rms`` is the env's normaliser."""
    p = cfg.ppo
    model = PPO(
        "MlpPolicy", venv, n_steps=p.n_steps, batch_size=p.batch_size, n_epochs=p.n_epochs,
        learning_rate=p.learning_rate, gamma=p.gamma, gae_lambda=p.gae_lambda,
        clip_range=p.clip_range, ent_coef=p.ent_coef, vf_coef=p.vf_coef,
        max_grad_norm=p.max_grad_norm, target_kl=p.target_kl,
        policy_kwargs={"net_arch": {"pi": list(p.pi_net_arch), "vf": list(p.vf_net_arch)},
                       "log_std_init": p.log_std_init},
        seed=cfg.seed, device=cfg.device, verbose=0,
    )  # fmt: skip
    freeze_log_std(model, p.fixed_log_std)
    model.run_config = config_to_dict(cfg)
    attach_normalizer(model, venv)
    if cfg.init_from:
        from hoi_agents.hierarchical.warm_start import warm_start

        warm_start(model, cfg.init_from, venv)
    if cfg.init_hold_still:
        _start_holding_still(model, cfg)
    _set_held_log_std(model, cfg)
    return model


def _start_holding_still(model: PPO, cfg: HOIRunConfig) -> None:
    """``init_hold_still``: held-target rows at zero, the finger blend's at +1."""
    from hoi_agents.hierarchical.warm_start import blend_row, held_rows, zero_action_rows

    n, run = model.action_space.shape[0], config_to_dict(cfg)
    blend = blend_row(run, n)
    assert blend is not None  # HOIRunConfig checks init_hold_still needs the finger blend
    zero_action_rows(model, [*held_rows(run, n), blend])
    with th.no_grad():
        model.policy.action_net.bias[blend] = 1.0


def _set_held_log_std(model: PPO, cfg: HOIRunConfig) -> None:
    """``ppo.log_std_held`` on the held-target actions' rows (after any warm start)."""
    from hoi_agents.hierarchical.warm_start import held_rows

    value = cfg.ppo.log_std_held
    rows = held_rows(config_to_dict(cfg), model.action_space.shape[0])
    if value is None or not rows or not hasattr(model.policy, "log_std"):
        return
    with th.no_grad():
        model.policy.log_std[rows] = float(value)


IMITATION_CACHE = "imitation"
"""Sub-folder of a run that keeps its teacher episodes (:func:`~hoi_agents.hierarchical.
imitate.collect_scripted`)."""


def _callbacks(cfg: HOIRunConfig, run_dir: Path) -> list[Any]:
    return [StageSchedule(cfg.stages, run_dir), HOILogger()]


def run_hoi_training(cfg: HOIRunConfig, out: str | Path = "runs",
                     progress_bar: bool = True) -> tuple[PPO, Path]:  # fmt: skip
    """Start a new HOI run under ``out``; returns the model and the run directory."""
    if cfg.imitate_episodes:  # before anything is written
        from hoi_agents.hierarchical.scripted import check_scripted_config

        check_scripted_config(cfg.policy)
    check_env_kwargs(cfg.env.id, cfg.env.kwargs, f"config {cfg.name!r}")
    run_dir = new_run_dir(out, cfg.name)
    dump_config(cfg, run_dir / "config.yaml")
    venv = build_vec_env(cfg)
    try:
        model = _start(cfg, run_dir, venv, progress_bar)
    finally:
        venv.close()
    return model, run_dir


def _start(cfg: HOIRunConfig, run_dir: Path, venv: VecEnv, progress_bar: bool) -> PPO:
    """A fresh model in ``run_dir``: the imitation phase (if any), then PPO from step 0.

    The teacher episodes are kept under :data:`IMITATION_CACHE` as they are rolled out, so a
    run killed before its first checkpoint starts again from them (``resume``).
    """
    model = build_model(cfg, venv)
    if cfg.imitate_episodes:
        from hoi_agents.hierarchical.imitate import imitate_scripted

        done = imitate_scripted(model, cfg, venv, run_dir / IMITATION_CACHE)
        write_json(run_dir / "imitation.json", done, indent=2)
    learn(model, cfg, run_dir, resumed=False, progress_bar=progress_bar,
          extra_callbacks=_callbacks(cfg, run_dir), curves=HOI_CURVES)  # fmt: skip
    return model


def resume_hoi_training(run_dir: str | Path, total_steps: int | None = None,
                        n_envs: int | None = None, progress_bar: bool = False) -> PPO:  # fmt: skip
    """Continue a HOI run from its newest checkpoint (and recorded stage) to ``total_steps``.

    A run killed before its first checkpoint starts again in the same folder (one with an
    imitation phase from the teacher episodes its :data:`IMITATION_CACHE` already holds); a
    truncated or corrupt newest checkpoint is set aside with a warning and the run continues
    from the one before it (:func:`~hoi_agents.training.checkpoint.newest_intact_checkpoint`).
    """
    run_dir = Path(run_dir)
    cfg = apply_overrides(load_hoi_run_config(run_dir), total_steps, n_envs)
    ckpt = newest_intact_checkpoint(run_dir)
    venv = build_vec_env(cfg)
    try:
        if ckpt is None:
            return _start(cfg, run_dir, venv, progress_bar)
        model = load_hoi_model(ckpt, venv, device=cfg.device)
        learn(model, cfg, run_dir, resumed=True, progress_bar=progress_bar,
              extra_callbacks=_callbacks(cfg, run_dir), curves=HOI_CURVES)  # fmt: skip
    finally:
        venv.close()
    return model


def load_hoi_run_config(run_dir: str | Path) -> HOIRunConfig:
    """The config of a HOI run folder (or a shipped HOI policy folder).

    Raises:
        ValueError: The folder has no config, or it is not a HOI config.
    """
    path = Path(run_dir) / "config.yaml"
    if not path.is_file():
        raise ValueError(f"{run_dir}: no config.yaml (not a HOI run or policy folder)")
    cfg = load_config(path)
    if not isinstance(cfg, HOIRunConfig):
        raise ValueError(f"{path}: kind {cfg.kind!r} is not a hand-object policy ('hoi')")
    return cfg


def is_hoi_run(run_dir: str | Path) -> bool:
    """Whether ``run_dir`` holds a HOI run (its ``config.yaml`` says ``kind: hoi``)."""
    try:
        load_hoi_run_config(run_dir)
    except ValueError:
        return False
    return True
