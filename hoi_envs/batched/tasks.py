"""The two skill-prior tasks over ``n`` worlds at once: features, rewards, ends, targets.

A task wraps one instance of its environment (the *template*: same constructor arguments) and
computes a step of all worlds with that environment's own definitions: the step plan of
:mod:`hoi_envs.envs.prior_steps` on a batch, the reward functions of
:mod:`hoi_envs.task.rewards`, the fall rule and the target sampler of the env module. A task's
per-world state (the body's targets and their countdown) is kept in arrays with one row per
world; a world's reset is the template's own reset (run by
:class:`~hoi_envs.batched.vec_env.BatchedVecEnv` with the world's generator), after which
:meth:`BatchedTask.after_reset` copies what the template drew.
"""

from __future__ import annotations

from abc import ABC, abstractmethod
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from hoi_envs.envs.base import humanoid_fallen
from hoi_envs.envs.body_prior import BodyPriorEnv, sample_targets
from hoi_envs.envs.frame import StateFrame
from hoi_envs.envs.hand_prior import HandPriorEnv
from hoi_envs.envs.prior_steps import BodyPriorPlan, HandPriorPlan
from hoi_envs.task.features import BODY_FEATURES_SIZE
from hoi_envs.task.rewards import body_prior_task_reward

__all__ = ["BatchedTask", "BodyPriorTask", "HandPriorTask", "TaskStep", "make_task"]


@dataclass
class TaskStep:
    """One step of every world (rows: worlds)."""

    obs: np.ndarray
    """``(n, obs_dim)`` the observations after the step's bookkeeping (new targets' goals)."""
    disc_obs: np.ndarray
    """``(n, disc_obs_dim)`` the discriminator features."""
    reward: np.ndarray
    """``(n,)`` the task reward."""
    terms: dict[str, np.ndarray]
    """``reward_<name> -> (n,)``, summing to ``reward``."""
    terminated: np.ndarray
    """``(n,)`` bool: the task's termination."""
    info: dict[str, np.ndarray] = field(default_factory=dict)
    """Further info keys: ``name -> (n, ...)`` (one row per world)."""


class BatchedTask(ABC):
    """A task over ``n`` worlds (subclasses: one per environment).

    Args:
        env: The template environment.
        n: Number of worlds.
    """

    env_class: type = object
    """The environment class whose step this task computes."""
    plan_class: type = object
    """The class of the environment's step plan (its ``FIELDS``: the arrays it reads)."""

    def __init__(self, env: Any, n: int) -> None:
        if not isinstance(env, self.env_class):
            raise TypeError(f"{type(self).__name__} needs a {self.env_class.__name__}, "
                            f"got {type(env).__name__}")  # fmt: skip
        self.env = env
        self.n = n
        self.fields: tuple[str, ...] = self.plan_class.FIELDS
        """The derived ``MjData`` arrays of a world's flat state, in order."""
        self.plan = env.step_plan(StateFrame(env.data, self.fields, copy=True)).batched(n)
        self.reward_keys: tuple[str, ...] = tuple(env.reward_keys)

    @abstractmethod
    def step(self, src: np.ndarray, live: np.ndarray, rngs: list) -> TaskStep:
        """The step of worlds with flat states ``src (n, L)``.

        ``live`` marks the worlds whose step counts (the others diverged: their rows are
        overwritten by the caller and their bookkeeping is skipped); ``rngs`` are the worlds'
        generators.
        """

    def after_reset(self, i: int) -> None:  # noqa: B027  (a task without per-world state)
        """Copy world ``i``'s task state from the template, just reset for it (none here)."""

    def world_attr(self, name: str) -> list | None:
        """Per-world values of a task attribute, None where it has none."""
        return None


class HandPriorTask(BatchedTask):
    """``HandPrior-v0``: features only (no task reward, no termination)."""

    env_class = HandPriorEnv
    plan_class = HandPriorPlan

    def step(self, src: np.ndarray, live: np.ndarray, rngs: list) -> TaskStep:
        """See :meth:`BatchedTask.step`."""
        obs, disc = self.plan.features(src)
        zeros = np.zeros(self.n)
        return TaskStep(obs, disc, zeros, {}, np.zeros(self.n, dtype=bool))


class BodyPriorTask(BatchedTask):
    """``BodyPrior-v0``: targets, the target-following reward and the fall rule.

    Raises:
        ValueError: The template has an external drive (``share > 0`` or
            ``report_actions``), which the batched step does not compute.
    """

    env_class = BodyPriorEnv
    plan_class = BodyPriorPlan

    def __init__(self, env: BodyPriorEnv, n: int) -> None:
        drive = env.external_drive
        if drive.share > 0 or drive.report_actions:
            raise ValueError(
                "the batched core steps BodyPrior-v0 without an external drive; got "
                f"external_drive share={drive.share}, report_actions={drive.report_actions}"
            )
        super().__init__(env, n)
        self.targets = np.zeros((n, 2, 3))
        """``(n, 2, 3)`` each world's root and wrist targets (world)."""
        self.steps_to_resample = np.zeros(n, dtype=np.int64)
        """``(n,)`` steps until each world's targets are resampled."""

    def after_reset(self, i: int) -> None:
        """See :meth:`BatchedTask.after_reset`."""
        self.targets[i] = (self.env.root_target, self.env.wrist_target)
        self.steps_to_resample[i] = self.env.steps_to_resample

    def world_attr(self, name: str) -> list | None:
        """``root_target`` and ``wrist_target`` per world (copies)."""
        k = {"root_target": 0, "wrist_target": 1}.get(name)
        return None if k is None else list(self.targets[:, k].copy())

    def step(self, src: np.ndarray, live: np.ndarray, rngs: list) -> TaskStep:
        """See :meth:`BatchedTask.step`."""
        env, plan = self.env, self.plan
        targets = self.targets.copy()  # the targets the step's action pursued
        f = plan.features(src, targets)
        pos = plan.positions(src)
        reward, terms = body_prior_task_reward(
            root_pos=pos[:, 0], wrist_pos=pos[:, 1], root_target=targets[:, 0],
            wrist_target=targets[:, 1], wrist_linvel=f.wrist_linvel, config=env.reward_config,
        )  # fmt: skip
        terminated = humanoid_fallen(f.root_height, f.head_z, env.body_height)
        info = {"enc_cond": f.obs[:, BODY_FEATURES_SIZE:].copy(), "root_target": targets[:, 0],
                "wrist_target": targets[:, 1]}  # fmt: skip
        # After the reward (as the env): resample where the window ends; the observation
        # then shows the new targets' goal.
        self.steps_to_resample[live] -= 1
        due = np.flatnonzero(live & (self.steps_to_resample <= 0))
        obs = f.obs
        if len(due):
            rot = plan.root_rotation(src[due])
            for k, i in enumerate(due):
                t, self.steps_to_resample[i] = sample_targets(
                    rngs[i], pos[i, 0], rot[k, 0], rot[k, 3]
                )
                self.targets[i] = t
            obs[due, BODY_FEATURES_SIZE:] = plan.goal(src[due], self.targets[due], f.H[due])
        return TaskStep(obs, f.disc_obs, reward, dict(terms), terminated, info)


_TASKS: dict[type, type[BatchedTask]] = {HandPriorEnv: HandPriorTask, BodyPriorEnv: BodyPriorTask}


def make_task(env: Any, n: int) -> BatchedTask:
    """The batched task of a template environment.

    Raises:
        ValueError: An environment without a batched task (naming the ones that have one).
    """
    cls = _TASKS.get(type(env))
    if cls is None:
        names = ", ".join(c.__name__ for c in _TASKS)
        raise ValueError(f"no batched task for {type(env).__name__}; batched: {names}")
    return cls(env, n)
