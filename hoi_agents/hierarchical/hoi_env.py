"""The hand-object policy's envs: one latent-action env, and the vectorised training env.

A run's :class:`~hoi_agents.hierarchical.latent_env.LatentGraspEnv` wraps
``FullBodyGrasp-v0`` (with the config's kwargs and task-reward overrides) and drives it
through the run's frozen body and hand priors; the training env holds ``env.n_envs`` of them,
each in a ``Monitor``, with the objects of ``cfg.objects`` in turn and an observation
normaliser if the config asks for one.
"""

from __future__ import annotations

from collections.abc import Callable
from typing import Any

import gymnasium as gym
import torch as th
from stable_baselines3.common.monitor import Monitor
from stable_baselines3.common.utils import set_random_seed
from stable_baselines3.common.vec_env import VecEnv, VecNormalize

from hoi_agents.hierarchical.latent_env import LatentGraspEnv
from hoi_agents.training.hoi_config import HOIRunConfig
from hoi_agents.training.prior import load_prior
from hoi_envs.vector import vec_env_class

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
