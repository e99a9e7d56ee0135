"""Gymnasium environments for full-body hand-object interaction on MuJoCo.

Importing the package registers ``HandPrior-v0``, ``BodyPrior-v0`` and ``FullBodyGrasp-v0``,
so ``gym.make("hoi_envs:FullBodyGrasp-v0")`` works from any project (Gymnasium 1.x has no
plugin entry points: registration happens on import). ``hoi_envs.make_vec_env`` (from
:mod:`hoi_envs.vector`) builds vectorised copies with several envs per worker process.
"""

from __future__ import annotations

from typing import Any

from gymnasium.envs.registration import register, registry

EPISODE_STEPS: int = 300
"""Time limit of the prior envs: 300 policy steps = 10 s at 30 Hz."""

GRASP_EPISODE_STEPS: int = 300
"""Time limit of FullBodyGrasp-v0: 10 s (approach + grasp + a 4 s trajectory window)."""

_ENVS = {
    "HandPrior-v0": ("hoi_envs.envs.hand_prior:HandPriorEnv", EPISODE_STEPS),
    "BodyPrior-v0": ("hoi_envs.envs.body_prior:BodyPriorEnv", EPISODE_STEPS),
    "FullBodyGrasp-v0": ("hoi_envs.envs.full_body_grasp:FullBodyGraspEnv", GRASP_EPISODE_STEPS),
    "BodyTracking-v0": ("hoi_envs.envs.body_tracking:BodyTrackingEnv", EPISODE_STEPS),
}

for _id, (_entry, _steps) in _ENVS.items():
    if _id not in registry:
        register(id=_id, entry_point=_entry, max_episode_steps=_steps)

ENV_IDS: tuple[str, ...] = tuple(_ENVS)


def __getattr__(name: str) -> Any:
    # NOTE: lazy, so that importing the envs (e.g. in every worker process) does not import
    # Stable-Baselines3 and torch.
    if name == "make_vec_env":
        from hoi_envs.vector import make_vec_env

        return make_vec_env
    raise AttributeError(f"module 'hoi_envs' has no attribute {name!r}")
