"""Hand pose references Ψ and target trajectories ξ from an imported GRAB clip (paper B.2).

* **Reference frame.** "The frame within a time-window after the initial hand-object
  contact with the highest number of hand-object contacts": the first frame with any of
  the 16 hand contacts, then within :data:`REFERENCE_WINDOW_S` after it the frame with the
  most contacts (the earliest on ties). "Multiple hand pose references close to the
  chosen frame in time": the frames :data:`REFERENCE_NEIGHBOUR_FRAMES` around it that are
  inside the clip and have at least one contact. (The paper then refines them with
  ContactOpt; we do not.)
* **Trajectories.** Root and wrist targets 1/15 s apart from the first contact frame
  (:func:`hoi_envs.task.trajectories.from_clip`), cut into 4 s windows shifted by ``stride_s``
  (:func:`hoi_envs.task.trajectories.sliding_windows`); a remainder shorter than 4 s gives
  one shorter trajectory.
"""

from __future__ import annotations

from typing import Final

import numpy as np

from hoi_envs.grasp.reference import GraspReference
from hoi_envs.motion.clip import MotionClip
from hoi_envs.motion.importers.kinematics import HandTrack
from hoi_envs.task.trajectories import (
    DEFAULT_WINDOW_STRIDE_S,
    TARGET_SPACING_S,
    WINDOW_S,
    Trajectory,
    from_clip,
    sliding_windows,
)
from hoi_envs.util.rotations import matrix_to_axis_angle, quat_to_matrix
from smplx_assets.humanoid.skeleton import SMPLX_RIGHT_HAND_POSE_JOINTS

__all__ = [
    "REFERENCE_NEIGHBOUR_FRAMES",
    "REFERENCE_WINDOW_S",
    "first_contact_frame",
    "grasp_references",
    "reference_frames",
    "target_trajectories",
]

REFERENCE_WINDOW_S: Final[float] = 1.0
"""Time window (s) after the first hand-object contact searched for the frame with the
most contacts. The paper does not give its length; 1 s is ours (a GRAB grasp closes
within well under a second after first touch)."""

REFERENCE_NEIGHBOUR_FRAMES: Final[tuple[int, ...]] = (-2, -1, 0, 1, 2)
"""Frame offsets (at the clip's rate, 30 Hz: +-67 ms) of the extra references around the
chosen frame ("multiple hand pose references close to the chosen frame"; count ours)."""


def first_contact_frame(contacts: np.ndarray) -> int | None:
    """Index of the first frame with any hand contact, ``None`` if there is none."""
    hit = np.flatnonzero(np.asarray(contacts, dtype=bool).any(axis=1))
    return int(hit[0]) if hit.size else None


def reference_frames(
    contacts: np.ndarray,
    fps: float,
    window_s: float = REFERENCE_WINDOW_S,
    neighbours: tuple[int, ...] = REFERENCE_NEIGHBOUR_FRAMES,
) -> list[int]:
    """Frames of the hand pose references (module docstring), chosen frame first.

    Args:
        contacts: ``(T, 16)`` hand contacts.
        fps: Frame rate of ``contacts``.
        window_s: Search window after the first contact (s).
        neighbours: Offsets of the extra references.

    Returns:
        Frame indices (empty when the hand never touches the object).
    """
    c = np.asarray(contacts, dtype=bool)
    f0 = first_contact_frame(c)
    if f0 is None:
        return []
    last = min(len(c) - 1, f0 + round(window_s * fps))
    counts = c[f0 : last + 1].sum(axis=1)
    best = f0 + int(np.argmax(counts))
    frames = [best]
    for k in neighbours:
        f = best + k
        if k != 0 and 0 <= f < len(c) and c[f].any():
            frames.append(f)
    return frames


def grasp_references(
    clip: MotionClip,
    track: HandTrack,
    hand_qpos: np.ndarray,
    frames: list[int],
    object_name: str,
) -> list[GraspReference]:
    """One :class:`GraspReference` per frame, in the object frame of that frame.

    Args:
        clip: The aligned clip (object track and contacts required).
        track: Its hand kinematics (aligned, same frames).
        hand_qpos: ``(T, 48)`` hand hinges of the ``full`` humanoid (actuator order); the
            wrist's three are relative to the forearm, as in the full body.
        frames: Frame indices (:func:`reference_frames`).
        object_name: GRAB object name.
    """
    if clip.object_pos is None or clip.object_rot is None or clip.contacts is None:
        raise ValueError(f"clip {clip.name!r} has no object track or contacts")
    fingers = clip.joint_rot_array(SMPLX_RIGHT_HAND_POSE_JOINTS)
    refs = []
    for f in frames:
        R_o = quat_to_matrix(clip.object_rot[f])
        t_o = clip.object_pos[f]
        wrist_rot = R_o.T @ track.joint_rot[f, 0]
        refs.append(
            GraspReference(
                object_name=object_name,
                hand_qpos=hand_qpos[f],
                hand_pose_aa=np.vstack([matrix_to_axis_angle(wrist_rot)[None], fingers[f]]),
                wrist_pos_obj=R_o.T @ (track.joint_pos[f, 0] - t_o),
                wrist_rot_obj=wrist_rot,
                joint_pos_obj=(track.joint_pos[f] - t_o) @ R_o,
                fingertip_pos_obj=(track.fingertip_pos[f] - t_o) @ R_o,
                target_contacts=clip.contacts[f],
                object_pose=np.concatenate([t_o, clip.object_rot[f]]),
                score=float(clip.contacts[f].sum()),
                approach=f"grab:{clip.name}@frame{f}",
                table_clear=True,
            )
        )
    return refs


def target_trajectories(
    clip: MotionClip,
    track: HandTrack,
    window_s: float = WINDOW_S,
    stride_s: float = DEFAULT_WINDOW_STRIDE_S,
) -> list[Trajectory]:
    """Root/wrist target windows from the first hand contact on (module docstring).

    Returns:
        The windows (empty without contact or with less than one target spacing left).
    """
    f0 = first_contact_frame(clip.contacts) if clip.contacts is not None else None
    if f0 is None or (clip.n_frames - 1 - f0) / clip.fps < TARGET_SPACING_S:
        return []
    traj = from_clip(clip.root_pos[f0:], track.joint_pos[f0:, 0], clip.fps)
    if len(traj) < round(window_s / traj.dt):
        return [traj]
    return sliding_windows(traj, window_s, stride_s)
