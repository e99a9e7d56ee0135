"""Teacher action labels per rollout step, and the loss that pulls the policy towards them.

Kickstarting (Schmitt et al. 2018, "Kickstarting deep reinforcement learning"): beside its own
objective the policy is fitted to a teacher's actions on the states it visits itself, so the
labels follow the student's state distribution as DAgger's do, without a separate collection
phase. Here the teacher is a controller in the env (``BodyPrior-v0``'s closed-loop reach for
its wrist target), which reports the actions it would command from each state reached in the
step and reset infos (``info["drive_action"]``, NaN in the rows it does not command).

:class:`ActionLabelCollector` lines those labels up with SB3's rollout buffer: the label of
rollout row ``t`` is the one of the state the action of row ``t`` was chosen in, i.e. the
previous step's info, or the reset info at an episode's first step.
:class:`IndexedRolloutBuffer` remembers which rows each minibatch holds, so the PPO update's
extra loss can take those rows' labels (:func:`label_loss`).
"""

from __future__ import annotations

from collections.abc import Sequence
from typing import Any

import numpy as np
import torch as th
from stable_baselines3.common.buffers import RolloutBuffer
from stable_baselines3.common.type_aliases import RolloutBufferSamples

from hoi_agents.adversarial.replay import info_vector

#: Info key under which ``BodyPrior-v0`` reports its reach's actions.
DRIVE_ACTION_KEY = "drive_action"


def _label(info: dict[str, Any], key: str, env_idx: int, where: str) -> np.ndarray:
    needs = (f"policy.drive_bc_coef > 0 needs the env to report teacher actions under {key!r} "
             f"from reset() and step() (BodyPrior-v0: external_drive mode 'wrist_target' with "
             f"report_actions: true)")  # fmt: skip
    return info_vector(info, key, env_idx, where, needs)


class ActionLabelCollector:
    """The teacher's action label of every rollout row, aligned with SB3's rollout buffer.

    Args:
        n_envs: Number of envs.
        key: Info key of the labels.
    """

    def __init__(self, n_envs: int, key: str = DRIVE_ACTION_KEY) -> None:
        self.n_envs = int(n_envs)
        self.key = key
        self._current: np.ndarray | None = None  # (n_envs, action_dim): labels of s_t
        self.labels = np.zeros((0, self.n_envs, 0), np.float32)

    @property
    def started(self) -> bool:
        """Whether :meth:`start` has seen the reset labels."""
        return self._current is not None

    def start(self, reset_infos: Sequence[dict[str, Any]]) -> None:
        """Begin all episodes from the reset infos of a full ``VecEnv.reset()``."""
        self._current = np.stack(
            [_label(reset_infos[i], self.key, i, "reset") for i in range(self.n_envs)]
        )

    def begin_rollout(self, n_steps: int) -> None:
        """Allocate storage for a rollout of ``n_steps`` steps per env."""
        if self._current is None:
            raise RuntimeError("ActionLabelCollector.start() must be called after the env reset")
        self.labels = np.zeros((n_steps, self.n_envs, self._current.shape[1]), np.float32)

    def record(
        self,
        step: int,
        infos: Sequence[dict[str, Any]],
        dones: np.ndarray,
        reset_infos: Sequence[dict[str, Any]],
    ) -> None:
        """Store row ``step``'s labels (of the states its actions were chosen in) and advance.

        Args:
            step: Rollout step index (row of the rollout buffer).
            infos: Step infos of all envs (labels of the states reached).
            dones: Episode-end flags of all envs.
            reset_infos: Reset infos of the base VecEnv (read for envs that are done).
        """
        assert self._current is not None
        self.labels[step] = self._current
        for i in range(self.n_envs):
            where = (reset_infos, "reset") if dones[i] else (infos, "step")
            self._current[i] = _label(where[0][i], self.key, i, where[1])

    def flat(self) -> np.ndarray:
        """``(n_steps * n_envs, action_dim)`` in the row order of the buffer's minibatches.

        SB3's ``RolloutBuffer.get`` swaps the step and env axes before flattening.
        """
        n_steps, n_envs, dim = self.labels.shape
        return self.labels.swapaxes(0, 1).reshape(n_steps * n_envs, dim)


class IndexedRolloutBuffer(RolloutBuffer):
    """SB3's rollout buffer that keeps the flat row indices of the last minibatch it gave.

    The samples are exactly :class:`RolloutBuffer`'s; :attr:`last_indices` lets a loss term
    take per-row data the buffer does not hold (teacher labels).
    """

    last_indices: np.ndarray | None = None

    def _get_samples(self, batch_inds: np.ndarray, env=None) -> RolloutBufferSamples:
        self.last_indices = np.asarray(batch_inds)
        return super()._get_samples(batch_inds, env)


def label_loss(mean: th.Tensor, labels: th.Tensor) -> th.Tensor:
    """``mean over rows of Σ (μ − label)²`` over the labelled (finite) entries of each row.

    Args:
        mean: ``(B, A)`` the policy's action means.
        labels: ``(B, A)`` teacher actions, NaN where the teacher has none.

    Returns:
        Scalar tensor (0 when no entry is labelled).
    """
    known = th.isfinite(labels)
    diff = th.where(known, mean - th.nan_to_num(labels), th.zeros_like(mean))
    return diff.square().sum(dim=1).mean()
