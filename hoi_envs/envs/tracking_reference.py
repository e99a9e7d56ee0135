"""Reference motions for tracking: every frame of a set of body clips on one model, as arrays.

:class:`ReferenceBank` converts clips to the model's ``qpos``
(:func:`~hoi_envs.motion.clip.to_qpos`), takes velocities by the playback's finite
differences and runs the model's kinematics once per frame, so that a tracking step reads
its reference (hinges, root, heading, key bodies) by index. Frames of all clips are
concatenated; ``clip_end[i]`` is the last frame of frame ``i``'s clip, so a look-ahead never
runs into the next clip.
"""

from __future__ import annotations

import warnings
from collections.abc import Sequence
from dataclasses import dataclass

import mujoco
import numpy as np

from hoi_envs.envs.base import POLICY_HZ
from hoi_envs.motion.clip import MotionClip, to_qpos
from hoi_envs.motion.playback import finite_difference_qvel
from hoi_envs.task.tracking import relative_key_positions
from hoi_envs.util.rotations import heading_matrix

REST_SPEED_MS: float = 0.25
"""The root is at rest where its horizontal speed, averaged over :data:`REST_WINDOW` frames,
is below this (m/s): a stepping gait's pelvis sways at about 0.15 m/s, walking is faster."""
REST_WINDOW: int = 9
"""Frames (0.3 s at 30 Hz) the rest test averages the speed over."""
GOAL_HORIZON: int = 150
"""The goal frame lies at most this many frames (5 s) ahead."""
MAX_LIMIT_VIOLATION_RAD: float = 0.1
"""A clip with a hinge value further than this (rad) outside its joint range is left out: the
body cannot take the pose (values within it are clipped into the range, as playback does)."""
FLY_ANKLE_HEIGHT_M: float = 0.3
"""A clip whose both ankles are above this height (m) for :data:`FLY_FRAMES` frames in a row
is left out: its root flies (standing ankles are about 8 cm up, a run's flight phase 20 cm)."""
FLY_FRAMES: int = 6
"""Frames (0.2 s) both ankles must be above :data:`FLY_ANKLE_HEIGHT_M` for a clip to fly."""
MAX_ROOT_SPEED_MS: float = 4.0
"""A clip whose root moves faster than this (m/s, between two frames) is left out."""


def reference_problem(
    name: str, max_violation: float, ankle_z: np.ndarray, root: np.ndarray, fps: float
) -> str | None:
    """Why a clip cannot be tracked, or None: the checks of the module's constants.

    Args:
        name: The clip's name (for the message).
        max_violation: Largest distance (rad) of a hinge value outside its range.
        ankle_z: ``(T, 2)`` heights of both ankles.
        root: ``(T, 3)`` root positions.
        fps: Frame rate.
    """
    if max_violation > MAX_LIMIT_VIOLATION_RAD:
        return (f"{name}: a hinge value {max_violation:.2f} rad outside its joint range "
                f"(at most {MAX_LIMIT_VIOLATION_RAD} rad is clipped)")  # fmt: skip
    run = longest_run(np.all(ankle_z > FLY_ANKLE_HEIGHT_M, axis=1))
    if run >= FLY_FRAMES:
        return (f"{name}: the root flies (both ankles above {FLY_ANKLE_HEIGHT_M} m for {run} "
                "frames)")  # fmt: skip
    if len(root) > 1:
        speed = float(np.max(np.linalg.norm(np.diff(root, axis=0), axis=1)) * fps)
        if speed > MAX_ROOT_SPEED_MS:
            return f"{name}: the root moves at {speed:.1f} m/s (at most {MAX_ROOT_SPEED_MS})"
    return None


def longest_run(mask: np.ndarray) -> int:
    """Length of the longest run of True in a 1-D mask."""
    best = cur = 0
    for v in np.asarray(mask, bool):
        cur = cur + 1 if v else 0
        best = max(best, cur)
    return best


def goal_frames(root_xy: np.ndarray, fps: float, horizon: int = GOAL_HORIZON) -> np.ndarray:
    """``(T,)`` per frame of one clip, the frame where the root next comes to rest.

    The goal of frame ``i`` is the first frame after it at rest (:data:`REST_SPEED_MS`)
    that follows a frame in motion after ``i``: during a walk its end, while standing (or
    turning on the spot) the end of the next walk; the clip's last frame when no walk
    follows; never more than ``horizon`` frames ahead. A body prior's root target is such
    a place: where a walk stops.

    Args:
        root_xy: ``(T, 2)`` root positions on the ground.
        fps: Frame rate.
        horizon: Furthest goal, in frames.
    """
    n = len(root_xy)
    speed = np.linalg.norm(np.gradient(root_xy, axis=0), axis=1) * fps if n > 1 else np.zeros(n)
    smooth = np.convolve(speed, np.ones(REST_WINDOW) / REST_WINDOW, mode="same")
    moving = smooth >= REST_SPEED_MS
    next_moving, next_rest = np.full(n + 1, n), np.full(n + 1, n)
    for k in range(n - 1, -1, -1):
        next_moving[k] = k if moving[k] else next_moving[k + 1]
        next_rest[k] = k if not moving[k] else next_rest[k + 1]
    i = np.arange(n)
    first_move = next_moving[np.minimum(i + 1, n)]
    goal = next_rest[first_move]
    return np.minimum(np.minimum(goal, i + horizon), n - 1)


@dataclass(frozen=True)
class ReferenceBank:
    """Every frame of the reference clips (``N`` frames in all, ``n`` actuated hinges).

    Attributes:
        names: The clips' names, in order.
        starts: ``(C,)`` first frame of each clip.
        clip_end: ``(N,)`` last frame of each frame's clip.
        qpos: ``(N, nq)``; ``qvel``: ``(N, nv)``.
        hinges: ``(N, n)`` actuated hinge angles; ``hinge_vel``: their velocities.
        root: ``(N, 3)`` root (pelvis) positions; ``root_vel``: ``(N, 3)`` its world velocity.
        forward: ``(N, 3)`` the root's horizontal heading direction (unit).
        heading: ``(N, 3, 3)`` the root's heading frames.
        key_pos: ``(N, K, 3)`` world key-body positions; ``key_rel``: relative to the root in
            the heading frame.
        wrist: ``(N, 3)`` right-wrist positions.
        goal: ``(N,)`` per frame the frame where the root next comes to rest
            (:func:`goal_frames`): its root and wrist are the frame's root and wrist targets.
        rejected: ``(name, reason)`` of the clips left out (:func:`reference_problem`).
        clipped: Hinge values the conversion clipped into the joint limits (all clips).
    """

    names: tuple[str, ...]
    starts: np.ndarray
    clip_end: np.ndarray
    qpos: np.ndarray
    qvel: np.ndarray
    hinges: np.ndarray
    hinge_vel: np.ndarray
    root: np.ndarray
    root_vel: np.ndarray
    forward: np.ndarray
    heading: np.ndarray
    key_pos: np.ndarray
    key_rel: np.ndarray
    wrist: np.ndarray
    goal: np.ndarray
    rejected: tuple[tuple[str, str], ...]
    clipped: int

    @property
    def n_frames(self) -> int:
        """Frames of all clips."""
        return int(self.qpos.shape[0])

    def ahead(self, i: int, steps: Sequence[int] | np.ndarray) -> np.ndarray:
        """Frame indices ``steps`` after frame ``i``, held at its clip's last frame."""
        return np.minimum(i + np.asarray(steps), self.clip_end[i])

    @classmethod
    def build(
        cls,
        model: mujoco.MjModel,
        clips: Sequence[MotionClip],
        act_qpos: np.ndarray,
        key_bodies: Sequence[str],
        root_body: str = "pelvis",
        wrist_body: str = "right_wrist",
    ) -> ReferenceBank:
        """The bank of ``clips`` on ``model``.

        A clip the body cannot follow (:func:`reference_problem`: a pose outside the joint
        ranges, a root that flies or jumps) is left out with a warning naming it and why,
        and listed in :attr:`rejected`.

        Raises:
            ValueError: No clips (or none left), a clip of fewer than 2 frames, or a clip
                whose frame rate is not the policy rate (its name and rate; resample it).
        """
        if not clips:
            raise ValueError("a reference bank needs at least one body clip")
        act_dof = model.jnt_dofadr[model.actuator_trnid[:, 0]]
        keys = np.array([model.body(n).id for n in key_bodies])
        rid, wid = model.body(root_body).id, model.body(wrist_body).id
        data = mujoco.MjData(model)
        parts: dict[str, list[np.ndarray]] = {k: [] for k in ("q", "v", "root", "R", "key",
                                                              "wrist", "end", "goal")}  # fmt: skip
        ankles = np.array([model.body(a).id for a in ("left_ankle", "right_ankle")])
        starts, clipped, n = [], 0, 0
        kept: list[str] = []
        rejected: list[tuple[str, str]] = []
        for clip in clips:
            if abs(clip.fps - POLICY_HZ) > 1e-6:
                raise ValueError(f"reference clip {clip.name!r} runs at {clip.fps} fps; "
                                 f"tracking needs {POLICY_HZ} fps (the policy rate)")  # fmt: skip
            if clip.n_frames < 2:
                raise ValueError(f"reference clip {clip.name!r} has {clip.n_frames} frame(s); "
                                 "tracking needs at least 2")  # fmt: skip
            conv = to_qpos(clip, model)
            q = conv.qpos
            frames: dict[str, list[np.ndarray]] = {k: [] for k in ("root", "R", "key", "wrist",
                                                                   "ankles")}  # fmt: skip
            for t in range(len(q)):
                data.qpos[:] = q[t]
                mujoco.mj_kinematics(model, data)
                frames["root"].append(data.xpos[rid].copy())
                frames["R"].append(data.xmat[rid].reshape(3, 3).copy())
                frames["key"].append(data.xpos[keys].copy())
                frames["wrist"].append(data.xpos[wid].copy())
                frames["ankles"].append(data.xpos[ankles, 2].copy())
            root_c = np.array(frames["root"])
            problem = reference_problem(clip.name, conv.max_violation,
                                        np.array(frames["ankles"]), root_c, clip.fps)  # fmt: skip
            if problem is not None:
                warnings.warn(f"reference clip left out: {problem}", stacklevel=2)
                rejected.append((clip.name, problem))
                continue
            kept.append(clip.name)
            clipped += int(conv.n_clipped)
            parts["q"].append(q)
            parts["v"].append(finite_difference_qvel(model, q, 1.0 / clip.fps))
            for k in ("root", "R", "key", "wrist"):
                parts[k] += frames[k]
            parts["goal"].append(n + goal_frames(root_c[:, :2], clip.fps))
            starts.append(n)
            n += len(q)
            parts["end"].append(np.full(len(q), n - 1))
        if not kept:
            reasons = "; ".join(r for _, r in rejected)
            raise ValueError(f"no reference clip can be tracked: {reasons}")
        qpos, qvel = np.concatenate(parts["q"]), np.concatenate(parts["v"])
        root = np.array(parts["root"])
        H = heading_matrix(np.array(parts["R"]))
        key_pos = np.array(parts["key"])
        # The forward direction: the heading frame's y axis points backwards (the humanoid
        # faces -y at zero heading), so forward is -H[:, :, 1].
        forward = -H[:, :, 1]
        return cls(
            names=tuple(kept),
            starts=np.array(starts),
            clip_end=np.concatenate(parts["end"]),
            qpos=qpos,
            qvel=qvel,
            hinges=qpos[:, act_qpos],
            hinge_vel=qvel[:, act_dof],
            root=root,
            root_vel=qvel[:, :3].copy(),
            forward=forward,
            heading=H,
            key_pos=key_pos,
            key_rel=relative_key_positions(key_pos, root, H),
            wrist=np.array(parts["wrist"]),
            goal=np.concatenate(parts["goal"]),
            rejected=tuple(rejected),
            clipped=clipped,
        )
