"""A trained motion tracker as the teacher of a body prior: its actions as per-step labels.

``BodyTracking-v0`` with ``action_mode="prior"`` shows its reference-following episodes to a
body prior (``BodyPrior-v0``'s observation and actions) and reports in every step and reset
info what a tracker would see (``tracker_obs``) and how a tracker's action maps to the
prior's (``tracker_offset``, the env's ``residual_scale``). :class:`TrackerLabels` runs the
frozen tracker on those observations, once per vectorised step for all envs, and writes its
actions in the prior's action space under ``info["drive_action"]``: the labels of the
kickstarting term (:mod:`hoi_agents.adversarial.action_labels`,
``policy.drive_bc_coef``), which fits the prior to the tracker on the states the prior
visits itself (DAgger's distribution). A run names its tracker with ``env.teacher``.
"""

from __future__ import annotations

from collections.abc import Sequence
from pathlib import Path
from typing import Any

import numpy as np
from stable_baselines3.common.vec_env import VecEnv, VecEnvWrapper

from hoi_agents.adversarial.action_labels import DRIVE_ACTION_KEY
from hoi_agents.training.prior import FrozenPrior, load_prior

TRACKER_OBS_KEY = "tracker_obs"
"""Info key of the tracker's observation of the state."""
TRACKER_OFFSET_KEY = "tracker_offset"
"""Info key of the offset that maps a tracker action to the prior's action space."""


def tracker_labels(
    tracker: FrozenPrior, obs: np.ndarray, offset: np.ndarray, residual_scale: float
) -> np.ndarray:
    """``(B, A)`` the tracker's mean actions on ``obs`` in the prior's action space.

    The tracker commands PD targets ``reference + residual_scale * half * a``, the prior
    ``standing + half * b``: ``b = offset + residual_scale * a`` with ``offset = (reference -
    standing) / half``, clipped to the prior's [-1, 1]. The tracker's latent (an input it was
    trained to ignore) is held at the unit vector along its first axis.

    Args:
        tracker: The frozen tracker.
        obs: ``(B, obs_dim)`` tracker observations.
        offset: ``(B, A)`` the envs' ``tracker_offset``.
        residual_scale: The env's ``residual_scale``.
    """
    z = np.zeros((len(obs), tracker.latent_dim), np.float32)
    z[:, 0] = 1.0
    a = tracker(obs, z)
    return np.clip(offset + residual_scale * a, -1.0, 1.0).astype(np.float32)


class TrackerLabels(VecEnvWrapper):
    """Adds the tracker's actions as ``info["drive_action"]`` to every step and reset info.

    Args:
        venv: A vectorised ``BodyTracking-v0`` with ``action_mode="prior"``.
        tracker: The frozen tracker, or a spec :func:`~hoi_agents.training.prior.load_prior`
            resolves (a checkpoint, a run directory, a shipped folder).
        key: Info key of the labels.

    Raises:
        ValueError: The env is not a student's view of ``BodyTracking-v0``, or the tracker's
            observation or action sizes do not fit it.
    """

    def __init__(self, venv: VecEnv, tracker: FrozenPrior | str | Path,
                 key: str = DRIVE_ACTION_KEY) -> None:  # fmt: skip
        super().__init__(venv)
        mode = venv.get_attr("action_mode", [0])[0] if venv.has_attr("action_mode") else None
        if mode != "prior":
            raise ValueError(f"env.teacher needs BodyTracking-v0 with action_mode 'prior' (a "
                             f"student's view of the tracking episodes), got action_mode "
                             f"{mode!r}")  # fmt: skip
        self.tracker = tracker if isinstance(tracker, FrozenPrior) else load_prior(tracker)
        self.residual_scale = float(venv.get_attr("residual_scale", [0])[0])
        obs_dim = int(np.prod(venv.get_attr("tracker_observation_shape", [0])[0]))
        if self.tracker.obs_dim != obs_dim or self.tracker.act_dim != venv.action_space.shape[0]:
            raise ValueError(f"teacher {self.tracker.source} observes {self.tracker.obs_dim} and "
                             f"acts in {self.tracker.act_dim} dims; this env's tracker sees "
                             f"{obs_dim} and acts in {venv.action_space.shape[0]}: not a "
                             "tracker of this env")  # fmt: skip
        self.key = key

    def _label(self, infos: Sequence[dict[str, Any]], rows: Sequence[int]) -> None:
        if not rows:
            return
        obs = np.stack([np.asarray(infos[i][TRACKER_OBS_KEY], np.float32) for i in rows])
        off = np.stack([np.asarray(infos[i][TRACKER_OFFSET_KEY], np.float32) for i in rows])
        labels = tracker_labels(self.tracker, obs, off, self.residual_scale)
        for k, i in enumerate(rows):
            infos[i][self.key] = labels[k]

    # NOTE: the labels are written into the wrapped env's own reset infos (in place): the
    # trainers read the reset infos of the innermost VecEnv, under every wrapper.
    def reset(self) -> np.ndarray:
        """Reset all envs; their reset infos carry the labels."""
        obs = self.venv.reset()
        self.reset_infos = self.venv.reset_infos
        self._label(self.reset_infos, range(self.num_envs))
        return obs

    def step_wait(self):
        """Step; the step infos and the reset infos of the envs that ended carry labels."""
        obs, rewards, dones, infos = self.venv.step_wait()
        infos = list(infos)
        unstable = [i for i in range(self.num_envs) if TRACKER_OBS_KEY not in infos[i]]
        for i in unstable:  # a diverged step has no state to label
            infos[i][self.key] = np.full(self.action_space.shape, np.nan, np.float32)
        self._label(infos, [i for i in range(self.num_envs) if i not in unstable])
        self.reset_infos = self.venv.reset_infos
        self._label(self.reset_infos, [int(i) for i in np.flatnonzero(dones)])
        return obs, rewards, dones, infos

