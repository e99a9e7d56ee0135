"""Body tracks (:class:`~hoi_envs.metrics.locomotion.BodyTrack`) read from MuJoCo.

The walking figures of :mod:`hoi_envs.metrics.locomotion` read the root (pelvis) pose and
points on both feet per state. :class:`BodyTrackReader` reads them from a model's data: the
feet are surface points sampled by area on the geoms of :data:`LEFT_FOOT_BODIES` and
:data:`RIGHT_FOOT_BODIES` (together the bodies of the protocol's foot skating,
:data:`hoi_envs.metrics.protocol.FOOT_BODIES`, at its density). :class:`BodyTrackRecorder`
records the track of an env's episodes, :func:`clip_track` that of a library clip played on
the body env's model (:func:`hoi_envs.motion.playback.play`).
"""

from __future__ import annotations

import itertools
from typing import Any, Final

import gymnasium as gym
import mujoco
import numpy as np

from hoi_envs.metrics.locomotion import BodyTrack
from hoi_envs.metrics.surface import (
    DEFAULT_DENSITY_PER_M2,
    body_geoms,
    posed_points,
    sample_geom_surface_points,
)

ROOT_BODY: Final[str] = "pelvis"
"""The root body (the body env's root and its targets' reference)."""
LEFT_FOOT_BODIES: Final[tuple[str, ...]] = ("left_ankle", "left_foot")
"""Bodies whose geoms make the left foot."""
RIGHT_FOOT_BODIES: Final[tuple[str, ...]] = ("right_ankle", "right_foot")
"""Bodies whose geoms make the right foot."""


class BodyTrackReader:
    """Reads one state's root pose and foot points from a model's data as one flat row.

    Args:
        model: The compiled model (with :data:`ROOT_BODY` and the foot bodies).
        density_per_m2: Foot surface samples per m^2 (the protocol's default).
        seed: Seed of the samples.

    Raises:
        ValueError: The model lacks one of the bodies.
    """

    def __init__(
        self, model: mujoco.MjModel, density_per_m2: float = DEFAULT_DENSITY_PER_M2, seed: int = 0
    ) -> None:
        self.model = model
        self._root = mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_BODY, ROOT_BODY)
        if self._root < 0:
            raise ValueError(f"the model has no root body {ROOT_BODY!r}")
        self._feet = [
            sample_geom_surface_points(
                model, geom_ids=body_geoms(model, bodies), density_per_m2=density_per_m2,
                seed=seed,
            )
            for bodies in (LEFT_FOOT_BODIES, RIGHT_FOOT_BODIES)
        ]  # fmt: skip
        self._sizes = [len(s.points_local) for s in self._feet]

    def read(self, data: mujoco.MjData) -> np.ndarray:
        """The row of ``data``'s current state (positions current: after a step or kinematics)."""
        feet = [posed_points(self.model, data, s).ravel() for s in self._feet]
        return np.concatenate((data.xpos[self._root], data.xmat[self._root], *feet))

    def track(self, rows: np.ndarray) -> BodyTrack:
        """The :class:`BodyTrack` of stacked rows ``(T, row size)``.

        Raises:
            ValueError: The rows are not this reader's.
        """
        rows = np.asarray(rows, dtype=np.float64)
        width = 12 + 3 * sum(self._sizes)
        if rows.ndim != 2 or rows.shape[1] != width:
            raise ValueError(f"rows must have shape (T, {width}), got shape {rows.shape}")
        cut = np.cumsum([12, *(3 * n for n in self._sizes)])
        feet = tuple(rows[:, a:b].reshape(len(rows), -1, 3) for a, b in itertools.pairwise(cut))
        return BodyTrack(rows[:, :3], rows[:, 3:12].reshape(-1, 3, 3), feet)


class BodyTrackRecorder(gym.Wrapper):
    """Records the body track of the current episode: its start state and each step's.

    A step that diverged (``info["sim_unstable"]``) is not recorded (its state is not a
    state). With ``info["root_target"]`` (``BodyPrior-v0``) each recorded step's root target
    is kept too (:attr:`targets`, the module convention of
    :mod:`hoi_envs.metrics.locomotion`). Observations, rewards and infos pass unchanged.
    """

    def __init__(self, env: gym.Env) -> None:
        super().__init__(env)
        self.reader = BodyTrackReader(env.unwrapped.model)
        self._rows: list[np.ndarray] = []
        self._targets: list[np.ndarray] = []

    def reset(self, **kwargs: Any) -> tuple[Any, dict[str, Any]]:
        """Reset the env and start a new track at its start state."""
        obs, info = self.env.reset(**kwargs)
        self._rows = [self.reader.read(self.env.unwrapped.data)]
        self._targets = []
        return obs, info

    def step(self, action: Any) -> tuple[Any, float, bool, bool, dict[str, Any]]:
        """Step the env and record the state it reached."""
        obs, reward, terminated, truncated, info = self.env.step(action)
        if not info.get("sim_unstable", False):
            self._rows.append(self.reader.read(self.env.unwrapped.data))
            if "root_target" in info:
                self._targets.append(np.array(info["root_target"], dtype=np.float64))
        return obs, reward, terminated, truncated, info

    def track(self) -> BodyTrack:
        """The current episode's track so far.

        Raises:
            ValueError: Before the first reset.
        """
        if not self._rows:
            raise ValueError("no episode recorded yet: reset the env first")
        return self.reader.track(np.stack(self._rows))

    @property
    def targets(self) -> np.ndarray | None:
        """``(n, 3)`` the recorded steps' root targets, None where the env gives none."""
        if not self._targets and len(self._rows) > 1:
            return None
        return np.array(self._targets, dtype=np.float64).reshape(-1, 3)


def clip_track(name: str) -> tuple[BodyTrack, float]:
    """A library body clip's track on the body env's model, and its frame rate.

    Raises:
        KeyError: No clip of this name.
    """
    from hoi_envs.motion.library import load_clip
    from hoi_envs.motion.playback import play, playback_env

    clip = load_clip(name)
    reader = BodyTrackReader(playback_env("body").model)
    return reader.track(play(clip, "body", lambda env: reader.read(env.data))), float(clip.fps)


WALKING_CLIP_TAG: Final[str] = "walk"
"""Library body clips whose names contain this are the walking clips (``body_walk_00``,
``body_walk_reach_00``, ``deepmimic_walk``, ...)."""


def walking_clip_names() -> list[str]:
    """Names of the motion library's walking body clips (:data:`WALKING_CLIP_TAG`)."""
    from hoi_envs.motion.library import list_clips

    return [name for name in list_clips("body") if WALKING_CLIP_TAG in name]
