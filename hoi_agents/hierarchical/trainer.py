"""Training of the hand-object policy: plain SB3 PPO on :class:`LatentGraspEnv`.

``python -m hoi_agents.train hoi --config cpu`` (``make train-hoi``) calls
:func:`run_hoi_training`; ``--resume RUN`` calls :func:`resume_hoi_training`. Run folders,
atomic checkpoints, log segments and learning curves are the skill priors' own
(:mod:`hoi_agents.training.checkpoint`, :mod:`hoi_agents.cli.train`); this module adds the
env factory, the observation normaliser stored inside each checkpoint (``model.obs_rms``),
the two-stage schedule and the HOI logs.
"""

from __future__ import annotations

from collections.abc import Callable
from pathlib import Path
from typing import Any

import gymnasium as gym
import torch as th
from stable_baselines3 import PPO
from stable_baselines3.common.monitor import Monitor
from stable_baselines3.common.utils import set_random_seed
from stable_baselines3.common.vec_env import VecEnv, VecNormalize

from hoi_agents.hierarchical.callbacks import HOILogger, StageSchedule
from hoi_agents.hierarchical.latent_env import LatentGraspEnv
from hoi_agents.training.checkpoint import latest_checkpoint, list_checkpoints, new_run_dir
from hoi_agents.training.config import config_to_dict, dump_config, load_config
from hoi_agents.training.hoi_config import HOIRunConfig
from hoi_agents.training.prior import load_prior
from hoi_envs.util.io import write_json
from hoi_envs.vector import vec_env_class

#: Curves of ``learning_curves.png`` for HOI runs: (title, logger keys).
HOI_CURVES = (
    ("task reward", ("task/total",)),
    ("style reward", ("style/body", "style/hand")),
    ("total reward", ("reward/total",)),
    ("grasp outcomes", ("grasp/reached_rate", "grasp/success_rate")),
    ("hand-reference rewards", ("task/position", "task/orientation", "task/contact_mask")),
    ("episode length (high-level steps)", ("rollout/ep_len_mean",)),
)
#: Episode outcomes Monitor copies into ``info["episode"]``.
EPISODE_KEYS = ("grasp_reached", "grasp_success")


def env_kwargs(cfg: HOIRunConfig) -> dict[str, Any]:
    """``gym.make`` kwargs of ``FullBodyGrasp-v0`` for a run (task-reward overrides applied)."""
    kwargs = dict(cfg.env.kwargs)
    if cfg.task_reward:
        from hoi_envs.task.rewards import HOIRewardConfig
        from hoi_envs.util.options import dataclass_option

        kwargs["reward_config"] = dataclass_option(
            HOIRewardConfig, cfg.task_reward, "reward_config"
        )
    return kwargs


def load_priors(cfg: HOIRunConfig) -> tuple[Any, Any]:
    """The run's frozen ``(body, hand)`` priors (``cfg.body_prior``, ``cfg.hand_prior``)."""
    return load_prior(cfg.body_prior), load_prior(cfg.hand_prior)


def make_hoi_env(cfg: HOIRunConfig, priors: tuple[Any, Any] | None = None,
                 **overrides: Any) -> LatentGraspEnv:  # fmt: skip
    """One latent-action env of a run (``overrides`` go to ``gym.make``).

    Args:
        cfg: Run config.
        priors: ``(body, hand)`` already loaded (shared between the envs of a process);
            default: loaded from ``cfg.body_prior`` / ``cfg.hand_prior``.
        **overrides: ``FullBodyGrasp-v0`` kwargs replacing the config's.
    """
    body, hand = priors if priors is not None else load_priors(cfg)
    kwargs = with_body_pd_reference({**env_kwargs(cfg), **overrides}, body)
    return LatentGraspEnv(gym.make(cfg.env.id, **kwargs), body, hand, cfg.policy)


def with_body_pd_reference(kwargs: dict[str, Any], body: Any) -> dict[str, Any]:
    """``FullBodyGrasp-v0`` kwargs with the body prior's PD reference unless they set one.

    NOTE: the body prior's PD reference is the natural one for the env's body actions too
    (the latent env converts between references either way).

    Args:
        kwargs: ``gym.make`` kwargs (not modified).
        body: The frozen body prior (its ``env_kwargs`` may hold a ``pd_reference``).
    """
    pd = body.env_kwargs.get("pd_reference")
    if pd is None or "pd_reference" in kwargs:
        return dict(kwargs)
    return {**kwargs, "pd_reference": pd}


def _env_fns(cfg: HOIRunConfig, n_envs: int, seed: int) -> list[Callable[[], gym.Env]]:
    shared: dict[str, Any] = {}
    threads = th.get_num_threads()

    def make(rank: int) -> Callable[[], gym.Env]:
        def thunk() -> gym.Env:
            # NOTE: a SubprocVecEnv worker is a fresh interpreter whose torch would start one
            # thread per core; the frozen priors there run with the trainer's thread count
            # (several spinning threads per worker made a subproc run ~20x slower).
            th.set_num_threads(threads)
            if "priors" not in shared:  # one copy of the frozen nets per process
                shared["priors"] = load_priors(cfg)
            objects = cfg.objects
            overrides = {"object_name": objects[rank % len(objects)]} if objects else {}
            env = make_hoi_env(cfg, shared["priors"], **overrides)
            env = Monitor(env, info_keywords=EPISODE_KEYS)
            env.reset(seed=seed + rank)
            env.action_space.seed(seed + rank)
            return env

        return thunk

    return [make(k) for k in range(n_envs)]


def build_vec_env(cfg: HOIRunConfig, n_envs: int | None = None, seed: int | None = None) -> VecEnv:
    """The run's vectorised env (Monitor per env; ``VecNormalize`` of observations if set).

    ``env.vec_env`` / ``env.n_workers`` as :func:`hoi_envs.vector.make_vec_env` reads them;
    with fewer ``n_envs`` than the config's, at most one worker per env.
    """
    n = cfg.env.n_envs if n_envs is None else n_envs
    s = cfg.seed if seed is None else seed
    set_random_seed(s)
    workers = cfg.env.n_workers if n_envs is None else min(cfg.env.n_workers, n)
    cls, vec_kwargs = vec_env_class(cfg.env.vec_env, n, workers)
    venv: VecEnv = cls(_env_fns(cfg, n, s), **(vec_kwargs or {}))
    venv.seed(s)
    if cfg.normalize_obs:
        venv = VecNormalize(venv, norm_obs=True, norm_reward=False, clip_obs=cfg.obs_clip,
                            gamma=cfg.ppo.gamma)  # fmt: skip
    return venv


def _freeze_log_std(model: PPO, fixed: bool) -> None:
    if fixed and hasattr(model.policy, "log_std"):
        model.policy.log_std.requires_grad_(False)  # Adam skips params whose grad stays None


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
    _freeze_log_std(model, p.fixed_log_std)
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


def attach_normalizer(model: PPO, venv: VecEnv) -> None:
    """Share the observation statistics between env and model (saved with the model).

    NOTE: SB3 pickles every model attribute it does not exclude into the checkpoint zip, so
    ``model.obs_rms`` travels with the policy; a loaded model hands it back to a new env.
    """
    if isinstance(venv, VecNormalize):
        if getattr(model, "obs_rms", None) is not None:
            venv.obs_rms = model.obs_rms
        model.obs_rms = venv.obs_rms
    else:
        model.obs_rms = None


def load_hoi_model(path: str | Path, venv: VecEnv | None = None, device: str = "cpu") -> PPO:
    """A HOI checkpoint (zip, run folder: newest checkpoint, or shipped folder)."""
    path = Path(path)
    if path.is_dir():
        shipped = path / "checkpoint.zip"
        path = shipped if shipped.is_file() else latest_checkpoint(path)
    model = PPO.load(path, env=venv, device=device)
    cfg = getattr(model, "run_config", None) or {}
    _freeze_log_std(model, bool(cfg.get("ppo", {}).get("fixed_log_std", True)))
    if venv is not None:
        attach_normalizer(model, venv)
    return model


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
    from hoi_agents.cli.train import _learn

    model = build_model(cfg, venv)
    if cfg.imitate_episodes:
        from hoi_agents.hierarchical.imitate import imitate_scripted

        done = imitate_scripted(model, cfg, venv, run_dir / IMITATION_CACHE)
        write_json(run_dir / "imitation.json", done, indent=2)
    _learn(model, cfg, run_dir, resumed=False, progress_bar=progress_bar,
           extra_callbacks=_callbacks(cfg, run_dir), curves=HOI_CURVES)  # fmt: skip
    return model


def resume_hoi_training(run_dir: str | Path, total_steps: int | None = None,
                        n_envs: int | None = None, progress_bar: bool = False) -> PPO:  # fmt: skip
    """Continue a HOI run from its newest checkpoint (and recorded stage) to ``total_steps``.

    A run with an imitation phase that was killed before its first checkpoint starts again,
    from the teacher episodes its :data:`IMITATION_CACHE` already holds.
    """
    from hoi_agents.cli.train import _learn

    run_dir = Path(run_dir)
    cfg = load_hoi_run_config(run_dir)
    if total_steps is not None:
        cfg = cfg.replace(total_steps=total_steps)
    if n_envs is not None:
        cfg = cfg.replace(env={"n_envs": n_envs})
    checkpoints = list_checkpoints(run_dir)
    if not (checkpoints or cfg.imitate_episodes):
        latest_checkpoint(run_dir)  # raises: nothing to resume from
    venv = build_vec_env(cfg)
    try:
        if not checkpoints:  # killed in the imitation phase: start it again
            return _start(cfg, run_dir, venv, progress_bar)
        model = load_hoi_model(checkpoints[-1], venv, device=cfg.device)
        _learn(model, cfg, run_dir, resumed=True, progress_bar=progress_bar,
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
