"""The batched simulation core: one object steps ``n`` worlds of a skill-prior env together.

* :mod:`~hoi_envs.batched.worlds`: ``n`` worlds of one MuJoCo model stepped by one call on a
  C thread pool, or by MuJoCo Warp on a GPU or Warp's CPU device
  (:mod:`~hoi_envs.batched.warp_worlds`); :data:`~hoi_envs.batched.worlds.BACKENDS`;
* :mod:`~hoi_envs.batched.tasks`: a step's features, rewards, terminations and targets for all
  worlds as arrays, from the environments' own definitions;
* :mod:`~hoi_envs.batched.vec_env`: the SB3 ``VecEnv`` over them (auto-reset, time limit,
  Monitor statistics), built by :func:`make_batched_vec_env`.

A training run selects it with ``env.vec_env: batched`` (``n_workers`` threads).
"""

from __future__ import annotations

from hoi_envs.batched.vec_env import (
    BATCHED_ENV_IDS,
    CONFIG_ATTRS,
    BatchedVecEnv,
    make_batched_vec_env,
)
from hoi_envs.batched.worlds import BACKENDS, DEFAULT_BACKEND, WARP_BACKEND, check_backend

__all__ = ["BACKENDS", "BATCHED_ENV_IDS", "CONFIG_ATTRS", "DEFAULT_BACKEND", "WARP_BACKEND",
           "BatchedVecEnv", "check_backend", "make_batched_vec_env"]  # fmt: skip
