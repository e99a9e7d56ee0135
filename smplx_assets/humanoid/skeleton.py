"""SMPL-X vocabulary: the 55-joint kinematic tree and the subset our humanoid keeps.

SMPL-X (Pavlakos et al., 2019) orders its joints as below; the parent table is SMPL-X's
``kintree_table[0]``. Joint names are the vocabulary of the whole toolkit: motions,
features, rewards and exports all key joints by these names.

The humanoid keeps the 22 body joints (``pelvis`` ... ``right_wrist``) and the 15 right-hand
finger joints in MANO order (index, middle, pinky, ring, thumb; 1-3 each): 37 bodies. Jaw,
eyes and the left-hand fingers are dropped (the paper, section 3.1); the left wrist stays
as a rigid body.

Actuation (paper section 3.1): the pelvis is a free joint (not actuated); the other 19
body joints (both wrists excluded) have 3 hinges each = 57 body DoF; the right wrist and
the 15 fingers have 3 hinges each = 48 hand DoF; 105 actuated DoF in all.
"""

from __future__ import annotations

from typing import Final

SMPLX_JOINT_NAMES: Final[tuple[str, ...]] = (
    "pelvis",
    "left_hip",
    "right_hip",
    "spine1",
    "left_knee",
    "right_knee",
    "spine2",
    "left_ankle",
    "right_ankle",
    "spine3",
    "left_foot",
    "right_foot",
    "neck",
    "left_collar",
    "right_collar",
    "head",
    "left_shoulder",
    "right_shoulder",
    "left_elbow",
    "right_elbow",
    "left_wrist",
    "right_wrist",
    "jaw",
    "left_eye_smplhf",
    "right_eye_smplhf",
    "left_index1",
    "left_index2",
    "left_index3",
    "left_middle1",
    "left_middle2",
    "left_middle3",
    "left_pinky1",
    "left_pinky2",
    "left_pinky3",
    "left_ring1",
    "left_ring2",
    "left_ring3",
    "left_thumb1",
    "left_thumb2",
    "left_thumb3",
    "right_index1",
    "right_index2",
    "right_index3",
    "right_middle1",
    "right_middle2",
    "right_middle3",
    "right_pinky1",
    "right_pinky2",
    "right_pinky3",
    "right_ring1",
    "right_ring2",
    "right_ring3",
    "right_thumb1",
    "right_thumb2",
    "right_thumb3",
)
"""All 55 SMPL-X joints in SMPL-X order."""

SMPLX_PARENTS: Final[tuple[int, ...]] = (
    -1, 0, 0, 0, 1, 2, 3, 4, 5, 6, 7, 8, 9, 9, 9, 12, 13, 14, 16, 17, 18, 19, 15, 15, 15,
    20, 25, 26, 20, 28, 29, 20, 31, 32, 20, 34, 35, 20, 37, 38,
    21, 40, 41, 21, 43, 44, 21, 46, 47, 21, 49, 50, 21, 52, 53,
)  # fmt: skip
"""Parent index of every SMPL-X joint (``-1`` for the root), as SMPL-X's kintree_table."""

SMPLX_INDEX: Final[dict[str, int]] = {n: i for i, n in enumerate(SMPLX_JOINT_NAMES)}

BODY_JOINTS: Final[tuple[str, ...]] = SMPLX_JOINT_NAMES[:22]
"""The 22 SMPL-X body joints, pelvis first."""

RIGHT_HAND_FINGER_JOINTS: Final[tuple[str, ...]] = SMPLX_JOINT_NAMES[40:55]
"""The 15 right-hand finger joints in MANO order."""

HUMANOID_JOINTS: Final[tuple[str, ...]] = BODY_JOINTS + RIGHT_HAND_FINGER_JOINTS
"""The 37 joints (= bodies) of the humanoid, in SMPL-X order."""

HUMANOID_PARENTS: Final[tuple[int, ...]] = tuple(
    -1
    if SMPLX_PARENTS[SMPLX_INDEX[n]] < 0
    else HUMANOID_JOINTS.index(SMPLX_JOINT_NAMES[SMPLX_PARENTS[SMPLX_INDEX[n]]])
    for n in HUMANOID_JOINTS
)
"""Parent of every humanoid joint as an index into :data:`HUMANOID_JOINTS`."""

ACTUATED_BODY_JOINTS: Final[tuple[str, ...]] = tuple(
    n for n in BODY_JOINTS if n not in ("pelvis", "left_wrist", "right_wrist")
)
"""The 19 body joints with 3 actuated hinges each (57 DoF)."""

HAND_JOINTS: Final[tuple[str, ...]] = ("right_wrist", *RIGHT_HAND_FINGER_JOINTS)
"""The 16 right-hand joints (wrist first) with 3 actuated hinges each (48 DoF)."""

FINGERTIP_PARENTS: Final[dict[str, str]] = {
    "right_index_tip": "right_index3",
    "right_middle_tip": "right_middle3",
    "right_pinky_tip": "right_pinky3",
    "right_ring_tip": "right_ring3",
    "right_thumb_tip": "right_thumb3",
}
"""Fingertip sites (not SMPL-X joints) and the distal finger body that carries each."""

FINGERTIPS: Final[tuple[str, ...]] = tuple(FINGERTIP_PARENTS)

HINGE_AXES: Final[tuple[str, ...]] = ("x", "y", "z")
"""Each ball joint is 3 hinges about the body's x, y, z axes (actuators and names in this
order; the nesting order per joint is :func:`smplx_assets.humanoid.actuation.hinge_order`)."""

N_BODY_DOF: Final[int] = 3 * len(ACTUATED_BODY_JOINTS)
N_HAND_DOF: Final[int] = 3 * len(HAND_JOINTS)
N_ACTUATORS: Final[int] = N_BODY_DOF + N_HAND_DOF

# SMPL-X parameter layout (body_pose = 21 joints after the pelvis, right_hand_pose = 15).
SMPLX_BODY_POSE_JOINTS: Final[tuple[str, ...]] = SMPLX_JOINT_NAMES[1:22]
SMPLX_RIGHT_HAND_POSE_JOINTS: Final[tuple[str, ...]] = RIGHT_HAND_FINGER_JOINTS

KEY_BODY_JOINTS: Final[tuple[str, ...]] = (
    "left_elbow",
    "right_elbow",
    "left_wrist",
    "right_wrist",
    "left_knee",
    "right_knee",
    "left_ankle",
    "right_ankle",
    "left_foot",
    "right_foot",
)
"""Key joints of the body-prior discriminator features (paper appendix A.1)."""


def hinge_joint_name(joint: str, axis: str) -> str:
    """Name of the MuJoCo hinge of ``joint`` about ``axis`` (``"x"``, ``"y"`` or ``"z"``)."""
    if axis not in HINGE_AXES:
        raise ValueError(f"hinge axis must be one of {HINGE_AXES}, got {axis!r}")
    return f"{joint}_{axis}"


def children_of(joint: str) -> tuple[str, ...]:
    """Humanoid joints whose parent is ``joint`` (in SMPL-X order)."""
    i = HUMANOID_JOINTS.index(joint)
    return tuple(n for n, p in zip(HUMANOID_JOINTS, HUMANOID_PARENTS) if p == i)
