"""An SB3 ``VecEnv`` whose ``n`` environments are the worlds of one batched core.

:class:`BatchedVecEnv` steps ``HandPrior-v0`` or ``BodyPrior-v0`` in ``n`` worlds of one model
with one call into MuJoCo's thread pool (:mod:`hoi_envs.batched.worlds`) and computes every
world's observation, ``info["disc_obs"]``, reward and termination as arrays
(:mod:`hoi_envs.batched.tasks`). For the same seeds and actions it returns what
``make_vec_env(env_id, n, seed=seed)`` (SB3's ``DummyVecEnv`` over ``gym.make`` envs, each in a
``Monitor``) returns, within floating-point rounding of the features (tests compare them at
1e-9 across episode ends):

* world ``i``'s first reset uses ``seed + i`` (``seed()``), later resets continue its generator;
  a reset is the environment's own reset (a template instance with the same arguments, run
  with the world's generator), its state then loaded into the world;
* a world whose state diverges (a MuJoCo warning, ``|qvel|`` above
  :data:`~hoi_envs.envs.base.QVEL_LIMIT`, non-finite ``qpos``) ends its episode with a zero
  observation, zero reward and ``info["sim_unstable"] = True``, as the environment does;
* episodes are truncated after the registration's ``max_episode_steps``;
* on an episode end the finished episode's last observation is in
  ``infos[i]["terminal_observation"]``, ``infos[i]["episode"]`` holds Monitor's statistics
  (``r``, ``l``, ``t``), the world is reset at once and the reset's info is in
  ``reset_infos[i]``; ``infos[i]["TimeLimit.truncated"]`` is set on every step.

Rewards are float32 and dones bool, as ``DummyVecEnv``'s. ``get_attr`` serves the template's
configuration (:data:`CONFIG_ATTRS`) and the task's per-world state (the body's targets);
``set_attr`` and ``env_method`` raise: every world shares one configuration, and a method of
one environment instance would act on the template, not on a world.
"""

from __future__ import annotations

import time
from collections.abc import Sequence
from typing import Any

import gymnasium as gym
import numpy as np
from gymnasium.utils import seeding
from stable_baselines3.common.monitor import Monitor
from stable_baselines3.common.vec_env import VecEnv
from stable_baselines3.common.vec_env.base_vec_env import (
    VecEnvIndices,
    VecEnvObs,
    VecEnvStepReturn,
)

from hoi_envs.batched.tasks import BatchedTask, make_task
from hoi_envs.batched.worlds import DEFAULT_BACKEND, check_backend, make_worlds, state_row
from hoi_envs.envs.base import QVEL_LIMIT

__all__ = ["BATCHED_ENV_IDS", "CONFIG_ATTRS", "BatchedVecEnv", "make_batched_vec_env"]

BATCHED_ENV_IDS: tuple[str, ...] = ("HandPrior-v0", "BodyPrior-v0")
"""Registered ids the batched core steps (with or without the ``hoi_envs:`` prefix)."""

CONFIG_ATTRS: tuple[str, ...] = (
    "render_mode", "disc_obs_dim", "observation_structure", "reward_keys", "actuator_names",
    "joint_names", "frame_skip", "dt", "pd_reference", "reset_noise", "reward_config",
    "reference_poses", "init_qpos_bank", "init_qvel_bank", "external_drive", "variant",
    "observation_space", "action_space", "metadata", "spec",
)  # fmt: skip
"""Template attributes :meth:`BatchedVecEnv.get_attr` serves (the same for every world)."""


class BatchedVecEnv(VecEnv):
    """``n`` worlds of one skill-prior env stepped together (see the module docstring).

    Args:
        env: The template environment (an unwrapped ``HandPriorEnv`` or ``BodyPriorEnv``;
            the worlds take its arguments; it is stepped by nobody, reset for each world).
        n_envs: Number of worlds (>= 1).
        n_threads: Threads stepping the physics (>= 1; the caller's thread is one).
        max_episode_steps: Truncation length (None: never truncated).
        backend: The physics engine (:data:`~hoi_envs.batched.worlds.BACKENDS`).

    Raises:
        ValueError: A bad count, an unknown backend, a template with rendering or an option
            the batched step does not compute.
    """

    def __init__(
        self,
        env: gym.Env,
        n_envs: int,
        n_threads: int = 1,
        max_episode_steps: int | None = None,
        backend: str = DEFAULT_BACKEND,
    ) -> None:
        if env.render_mode is not None:
            raise ValueError(f"the batched core does not render; got render_mode "
                             f"{env.render_mode!r} (use another vec_env_cls)")  # fmt: skip
        if n_envs < 1:
            raise ValueError(f"n_envs must be >= 1, got {n_envs}")
        self.env = env
        self.task: BatchedTask = make_task(env, n_envs)
        self.worlds = make_worlds(backend, env.model, n_envs, n_threads, self.task.fields,
                                  env.frame_skip)  # fmt: skip
        self.backend = backend
        self.max_episode_steps = max_episode_steps
        super().__init__(n_envs, env.observation_space, env.action_space)
        m = env.model
        self._rngs: list[np.random.Generator | None] = [None] * n_envs
        self._obs = np.zeros((n_envs, *env.observation_space.shape))
        self._actions = np.zeros((n_envs, m.nu))
        self._elapsed = np.zeros(n_envs, dtype=np.int64)
        self._ep_return = np.zeros(n_envs)
        self._t_start = time.time()
        self._zero_terms = dict.fromkeys(self.task.reward_keys, 0.0)
        self.closed = False

    # ------------------------------------------------------------------ resets
    def _reset_worlds(self, ids: Sequence[int], seeds: Sequence[int | None],
                      options: Sequence[dict]) -> None:  # fmt: skip
        """Reset worlds ``ids`` (ascending) with the template's own reset."""
        env, rows = self.env, []
        for i, seed, opts in zip(ids, seeds, options, strict=True):
            if seed is None:
                if self._rngs[i] is None:  # as an env never seeded: fresh entropy
                    self._rngs[i] = seeding.np_random()[0]
                env.np_random = self._rngs[i]
            obs, info = env.reset(seed=seed, options=opts or None)
            self._rngs[i] = env.np_random
            rows.append(state_row(env.model, env.data))
            self.task.after_reset(i)
            self._obs[i] = obs
            self.reset_infos[i] = info
        self.worlds.load(np.asarray(ids), np.stack(rows))
        self._elapsed[ids] = 0
        self._ep_return[ids] = 0.0

    def reset(self) -> VecEnvObs:
        """Reset every world (with the seeds and options set for this reset)."""
        self._reset_worlds(range(self.num_envs), self._seeds, self._options)
        self._reset_seeds()
        self._reset_options()
        return self._obs.copy()

    # ------------------------------------------------------------------ stepping
    def step_async(self, actions: np.ndarray) -> None:
        """Take the actions of the next :meth:`step_wait` (``(n_envs, nu)``)."""
        a = np.asarray(actions)
        if a.shape != self._actions.shape:
            raise ValueError(f"actions must have shape {self._actions.shape}, got {a.shape}")
        if not np.all(np.isfinite(a)):
            bad = np.flatnonzero(~np.all(np.isfinite(a), axis=1))[:5].tolist()
            raise ValueError(f"actions contain non-finite values in envs {bad}")
        np.clip(a, -1.0, 1.0, out=self._actions)

    def step_wait(self) -> VecEnvStepReturn:
        """Step every world; auto-reset the finished ones (see the module docstring)."""
        env, w, n = self.env, self.worlds, self.num_envs
        env._pd_targets_into(self._actions, w.ctrl, w.qpos)
        w.step()
        v2 = np.einsum("ij,ij->i", w.qvel, w.qvel)
        q2 = np.einsum("ij,ij->i", w.qpos, w.qpos)
        # NaN fails every comparison: "not (v2 <= limit^2)" catches it too.
        unstable = w.new_warnings() | ~(v2 <= QVEL_LIMIT * QVEL_LIMIT) | ~np.isfinite(q2)
        live = ~unstable
        with np.errstate(all="ignore"):  # diverged rows are overwritten below
            out = self.task.step(w.flat_state(), live, self._rngs)
        terminated = out.terminated | unstable
        if unstable.any():
            for arr in (out.obs, out.disc_obs, out.reward, *out.terms.values()):
                arr[unstable] = 0.0
        self._elapsed += 1
        truncated = np.zeros(n, bool)
        if self.max_episode_steps is not None:
            truncated = self._elapsed >= self.max_episode_steps
        dones = terminated | truncated
        rewards = out.reward
        self._ep_return += rewards
        infos = self._infos(out, unstable, truncated & ~terminated)
        self._obs[:] = out.obs
        done = np.flatnonzero(dones)
        if len(done):
            t = round(time.time() - self._t_start, 6)
            for i in done:
                infos[i]["episode"] = {"r": round(float(self._ep_return[i]), 6),
                                       "l": int(self._elapsed[i]), "t": t}  # fmt: skip
                infos[i]["terminal_observation"] = out.obs[i].copy()
            k = len(done)
            self._reset_worlds(done, [None] * k, [{}] * k)
        return self._obs.copy(), rewards.astype(np.float32), dones, infos

    def _infos(self, out, unstable: np.ndarray, time_limit: np.ndarray) -> list[dict[str, Any]]:
        """Each world's info dict, as its environment and ``DummyVecEnv`` give it."""
        disc, terms = out.disc_obs, {k: v.tolist() for k, v in out.terms.items()}
        extra = out.info
        infos = []
        for i in range(self.num_envs):
            if unstable[i]:
                info = {"sim_unstable": True, "disc_obs": disc[i], **self._zero_terms}
            else:
                info = {"sim_unstable": False, "disc_obs": disc[i]}
                for k, v in terms.items():
                    info[k] = v[i]
                for k, v in extra.items():
                    info[k] = v[i]
            info["TimeLimit.truncated"] = bool(time_limit[i])
            infos.append(info)
        return infos

    def close(self) -> None:
        """Free the worlds and the template."""
        if self.closed:
            return
        self.worlds.close()
        self.env.close()
        self.closed = True

    # ------------------------------------------------------------------ attributes
    def get_attr(self, attr_name: str, indices: VecEnvIndices = None) -> list[Any]:
        """A configuration attribute (:data:`CONFIG_ATTRS`) or a task's per-world value.

        Raises:
            AttributeError: Any other name (naming the ones served).
        """
        idx = self._get_indices(indices)
        per_world = self.task.world_attr(attr_name)
        if per_world is not None:
            return [per_world[i] for i in idx]
        if attr_name not in CONFIG_ATTRS or not hasattr(self.env, attr_name):
            served = [a for a in CONFIG_ATTRS if hasattr(self.env, a)]
            raise AttributeError(
                f"BatchedVecEnv serves no attribute {attr_name!r}; configuration: {served}"
            )
        value = getattr(self.env, attr_name)
        return [value for _ in idx]

    def has_attr(self, attr_name: str) -> bool:
        """Whether :meth:`get_attr` serves ``attr_name``."""
        try:
            self.get_attr(attr_name, [0])
        except AttributeError:
            return False
        return True

    def set_attr(self, attr_name: str, value: Any, indices: VecEnvIndices = None) -> None:
        """Refused: every world shares the template's configuration.

        Raises:
            AttributeError: Always (naming the attribute).
        """
        raise AttributeError(f"BatchedVecEnv cannot set {attr_name!r}: its worlds share one "
                             f"configuration; build it with the env_kwargs instead")  # fmt: skip

    def env_method(self, method_name: str, *method_args, indices: VecEnvIndices = None,
                   **method_kwargs) -> list[Any]:  # fmt: skip
        """Refused: a method of one environment instance would act on the template.

        Raises:
            AttributeError: Always (naming the method).
        """
        raise AttributeError(f"BatchedVecEnv has no per-world env method {method_name!r}: "
                             f"its worlds are not environment instances")  # fmt: skip

    def env_is_wrapped(self, wrapper_class: type[gym.Wrapper],
                       indices: VecEnvIndices = None) -> list[bool]:  # fmt: skip
        """True for ``Monitor`` only: the worlds report Monitor's ``info["episode"]``."""
        return [wrapper_class is Monitor] * len(self._get_indices(indices))

    def get_images(self) -> Sequence[np.ndarray | None]:
        """No images: the batched core does not render."""
        return [None] * self.num_envs


def _env_name(env_id: str) -> str:
    return env_id.rpartition(":")[2]


def make_batched_vec_env(
    env_id: str,
    n_envs: int,
    n_threads: int = 1,
    seed: int | None = 0,
    env_kwargs: dict | None = None,
    backend: str = DEFAULT_BACKEND,
) -> BatchedVecEnv:
    """``n_envs`` worlds of a registered skill-prior env on the batched core.

    Seeded as :func:`hoi_envs.vector.make_vec_env`: world ``i``'s first reset uses
    ``seed + i``.

    Args:
        env_id: ``"hoi_envs:HandPrior-v0"`` or ``"hoi_envs:BodyPrior-v0"`` (prefix optional).
        n_envs: Number of worlds.
        n_threads: Threads stepping the physics (one per free core).
        seed: Base seed (None: unseeded).
        env_kwargs: The environment's constructor arguments (as ``gym.make``'s).
        backend: One of :data:`~hoi_envs.batched.worlds.BACKENDS`.

    Raises:
        ValueError: An env id the core does not step (naming the ones it does), or any
            error of :class:`BatchedVecEnv`.
    """
    name = _env_name(env_id)
    if name not in BATCHED_ENV_IDS:
        raise ValueError(f"the batched core steps {', '.join(BATCHED_ENV_IDS)}; got {env_id!r}")
    check_backend(backend)
    spec = gym.spec(name)
    env = gym.make(name, **(env_kwargs or {})).unwrapped
    try:
        venv = BatchedVecEnv(env, n_envs, n_threads, spec.max_episode_steps, backend)
    except Exception:
        env.close()
        raise
    if seed is not None:
        venv.seed(seed)
    return venv
