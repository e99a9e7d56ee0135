"""Play clips through MuJoCo forward kinematics on the environments' own models.

Demo features and policy features come from the same function. A clip is
converted to ``qpos`` (:func:`~hoi_envs.motion.clip.to_qpos`), velocities come from finite
differences of ``qpos`` (``mj_differentiatePos``, so the free joint's rotation is handled on
SO(3)), and every frame is written into an environment instance with
``env.set_state(qpos, qvel)``; the features are then read with the env's own
``_disc_obs()`` / ``_observation()``. There is no second implementation of the features.

Velocities: central differences ``(q[t+1] - q[t-1]) / (2 dt)`` inside the clip (second-order
accurate), one-sided differences at the two ends; ``dt = 1 / fps``.

One environment per kind is created on first use and kept (:func:`playback_env`);
:data:`PLAYBACK_ENVS` maps the kinds to the registered env ids.
"""

from __future__ import annotations

from collections.abc import Callable
from types import MappingProxyType
from typing import Final

import mujoco
import numpy as np

from hoi_envs.envs.base import HumanoidEnv
from hoi_envs.motion.clip import MotionClip, QposConversion, to_qpos
from smplx_assets.humanoid.pose import PoseConverter

PLAYBACK_ENVS: Final = MappingProxyType({"hand": "HandPrior-v0", "body": "BodyPrior-v0"})
"""Feature kind -> the environment whose model and feature functions playback uses."""

_ENV_CACHE: dict[str, HumanoidEnv] = {}
_CONVERTERS: dict[str, PoseConverter] = {}


def _check_kind(kind: str) -> None:
    if kind not in PLAYBACK_ENVS:
        raise ValueError(f"kind must be one of {tuple(PLAYBACK_ENVS)}, got {kind!r}")


def playback_env(kind: str) -> HumanoidEnv:
    """The (cached, per process) environment instance used to play clips of ``kind``.

    Args:
        kind: ``"hand"`` (HandPrior-v0) or ``"body"`` (BodyPrior-v0).

    Returns:
        The unwrapped env; callers may change its state freely.
    """
    _check_kind(kind)
    env = _ENV_CACHE.get(kind)
    if env is None:
        import gymnasium as gym

        import hoi_envs  # noqa: F401  (registers the envs)

        env = gym.make(f"hoi_envs:{PLAYBACK_ENVS[kind]}").unwrapped
        env.reset(seed=0)
        _ENV_CACHE[kind] = env
    return env


def converter_for(kind: str) -> PoseConverter:
    """The :class:`PoseConverter` of :func:`playback_env`'s model."""
    conv = _CONVERTERS.get(kind)
    if conv is None:
        env = playback_env(kind)
        body = env._scene.body
        if body is None:
            from smplx_assets.humanoid.body import neutral_body

            body = neutral_body()
        conv = PoseConverter(env.model, body.smplx_pelvis)
        _CONVERTERS[kind] = conv
    return conv


def finite_difference_qvel(model: mujoco.MjModel, qpos: np.ndarray, dt: float) -> np.ndarray:
    """``(T, nv)`` velocities of a ``(T, nq)`` trajectory sampled every ``dt`` seconds.

    Central differences inside, one-sided at the ends, via ``mj_differentiatePos``; a single
    frame has zero velocity.
    """
    q = np.asarray(qpos, dtype=np.float64)
    n = q.shape[0]
    qvel = np.zeros((n, model.nv))
    if n < 2:
        return qvel
    for t in range(n):
        a, b = max(t - 1, 0), min(t + 1, n - 1)
        mujoco.mj_differentiatePos(model, qvel[t], (b - a) * dt, q[a], q[b])
    return qvel


def clip_states(clip: MotionClip, kind: str) -> tuple[np.ndarray, np.ndarray, QposConversion]:
    """``qpos (T, nq)``, ``qvel (T, nv)`` of a clip on the ``kind`` env's model.

    Args:
        clip: The clip (its own frame rate sets ``dt``).
        kind: ``"hand"`` or ``"body"``.

    Returns:
        ``(qpos, qvel, conversion)``; ``conversion`` reports clipping into joint limits.
    """
    env = playback_env(kind)
    conv = to_qpos(clip, env.model, converter_for(kind))
    qvel = finite_difference_qvel(env.model, conv.qpos, 1.0 / clip.fps)
    return conv.qpos, qvel, conv


def play(clip: MotionClip, kind: str, read: Callable[[HumanoidEnv], np.ndarray]) -> np.ndarray:
    """Set every frame of ``clip`` on the ``kind`` env and stack ``read(env)``.

    Args:
        clip: The clip.
        kind: ``"hand"`` or ``"body"``.
        read: Called after ``env.set_state(qpos[t], qvel[t])``; returns a 1-D array.

    Returns:
        ``(T, D)`` stacked results.
    """
    env = playback_env(kind)
    qpos, qvel, _ = clip_states(clip, kind)
    rows = []
    for t in range(qpos.shape[0]):
        env.set_state(qpos[t], qvel[t])
        rows.append(np.array(read(env), dtype=np.float64))
    return np.stack(rows)


def clip_disc_features(clip: MotionClip, kind: str) -> np.ndarray:
    """Discriminator features ``phi^D`` of every frame: ``(T, D)``.

    Exactly what the ``kind`` env reports as ``info["disc_obs"]`` in the same state
    (``D`` = 159 for ``"hand"``, 229 for ``"body"``).
    """
    return play(clip, kind, lambda env: env._disc_obs())


def clip_observations(clip: MotionClip, kind: str) -> np.ndarray:
    """Policy observations of every frame: ``(T, obs_dim)`` from the env's ``_observation()``.

    NOTE: for ``"body"`` the last 6 entries (``goal_root``, ``goal_wrist``) are relative to
    the playback env's current targets, which a clip does not define.
    """
    return play(clip, kind, lambda env: env._observation())
