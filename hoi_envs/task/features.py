"""State features of the hand prior, the body prior and the hand-object policy.

Pure functions on world-frame kinematic arrays (numpy in, numpy out); the environments
extract the arrays from MuJoCo and the reference-motion code from forward kinematics of a
clip, and both call the functions here, so demo and policy features share one code path.

Inputs, in :data:`~smplx_assets.humanoid.skeleton.HUMANOID_JOINTS` order (or a subset, as stated):
joint world positions ``pos (..., J, 3)``, world rotation matrices ``rot (..., J, 3, 3)``
(columns = the body's axes), world linear velocities ``linvel (..., J, 3)`` and world angular
velocities ``angvel (..., J, 3)``. Leading batch dimensions are allowed everywhere. Rotations
in outputs are 6D (:func:`~hoi_envs.util.rotations.matrix_to_rot6d`). Every function's output
size is a ``*_SIZE`` constant and its blocks are listed in ``*_STRUCTURE`` (name -> size,
in order), for ``observation_structure``.

Frames (where the paper is silent):

* "Root-relative" means the root's *heading frame* ``H = Rz(yaw of pelvis)``
  (:func:`~hoi_envs.util.rotations.heading_matrix`), as in AMP/ASE: translation-invariant and
  invariant to rotations about the vertical, while gravity stays ``-z``. A vector ``v``
  becomes ``H^T v``, a rotation ``R`` becomes ``H^T R``, a position ``H^T (p - p_root)``.
* Velocities are absolute world velocities expressed in ``H`` (ASE), not differences to
  the root velocity.
* "Local" (parent-relative) rotations are ``R_parent^T R_j``; local angular velocities are
  ``R_parent^T (w_j - w_parent)`` (3 numbers per joint, in the parent frame). The paper's
  ``theta_dot_h in R^{16x6}`` has no defined meaning for a rate in 6D; we use the 3-vector
  (a pure function of one state, no finite difference needed).
"""

from __future__ import annotations

from types import MappingProxyType
from typing import Final

import numpy as np
from numpy.typing import ArrayLike

from hoi_envs.util.rotations import FloatArray, check_shape, heading_matrix, matrix_to_rot6d
from smplx_assets.humanoid.skeleton import (
    BODY_JOINTS,
    FINGERTIPS,
    HAND_JOINTS,
    HUMANOID_JOINTS,
    HUMANOID_PARENTS,
    KEY_BODY_JOINTS,
)

# ----------------------------------------------------------------------------- indices
N_HUMANOID_JOINTS: Final[int] = len(HUMANOID_JOINTS)  # 37
N_BODY_JOINTS: Final[int] = len(BODY_JOINTS)  # 22, pelvis first
N_HAND_JOINTS: Final[int] = len(HAND_JOINTS)  # 16, right_wrist first
N_FINGERTIPS: Final[int] = len(FINGERTIPS)  # 5
ROOT_INDEX: Final[int] = 0

BODY_NONROOT_INDICES: Final = np.arange(1, N_BODY_JOINTS)
"""The 21 body joints after the pelvis, as indices into ``HUMANOID_JOINTS``."""
BODY_NONROOT_PARENTS: Final = np.array(HUMANOID_PARENTS[1:N_BODY_JOINTS])
"""Parent (index into ``HUMANOID_JOINTS``) of each of the 21 non-root body joints."""
KEY_BODY_INDICES: Final = np.array([HUMANOID_JOINTS.index(n) for n in KEY_BODY_JOINTS])
"""The 10 key joints of the body discriminator, as indices into ``HUMANOID_JOINTS``."""
HAND_JOINT_INDICES: Final = np.array([HUMANOID_JOINTS.index(n) for n in HAND_JOINTS])
"""The 16 hand joints (wrist first), as indices into ``HUMANOID_JOINTS``."""
WRIST_PARENT_INDEX: Final[int] = HUMANOID_PARENTS[HUMANOID_JOINTS.index("right_wrist")]
"""``right_elbow``: the wrist's parent in the full body."""
HAND_FINGER_PARENTS: Final = np.array(
    [HAND_JOINTS.index(HUMANOID_JOINTS[HUMANOID_PARENTS[i]]) for i in HAND_JOINT_INDICES[1:]]
)
"""Parent of each of the 15 finger joints, as an index into ``HAND_JOINTS``."""

for _a in (
    BODY_NONROOT_INDICES,
    BODY_NONROOT_PARENTS,
    KEY_BODY_INDICES,
    HAND_JOINT_INDICES,
    HAND_FINGER_PARENTS,
):
    _a.setflags(write=False)  # shared index tables: read-only
del _a

# ------------------------------------------------------------------- contact layout
CONTACT_BODIES: Final[tuple[str, ...]] = (*HUMANOID_JOINTS, "object", "table")
"""The 39 entries of the net contact force vector ``f``: 37 humanoid bodies, object, table."""
N_CONTACT_BODIES: Final[int] = len(CONTACT_BODIES)  # 39
CONTACT_OBJECT_INDEX: Final[int] = CONTACT_BODIES.index("object")  # 37
CONTACT_TABLE_INDEX: Final[int] = CONTACT_BODIES.index("table")  # 38
CONTACT_HAND_INDICES: Final = HAND_JOINT_INDICES
"""The 16 hand bodies in the contact vector (its first 37 entries follow ``HUMANOID_JOINTS``)."""

# ------------------------------------------------------------------ output layouts
HAND_FEATURES_STRUCTURE: Final = MappingProxyType(
    {"hand_local_rot": 16 * 6, "hand_local_angvel": 16 * 3, "hand_joint_pos": 16 * 3}
)
HAND_DISC_FEATURES_STRUCTURE: Final = MappingProxyType(
    {"hand_local_rot": 16 * 6, "hand_local_angvel": 16 * 3, "fingertip_pos": 5 * 3}
)
BODY_FEATURES_STRUCTURE: Final = MappingProxyType(
    {
        "body_rot": 21 * 6,
        "body_angvel": 21 * 3,
        "body_pos": 21 * 3,
        "body_linvel": 21 * 3,
        "root_height": 1,
        "root_linvel": 3,
    }
)
BODY_DISC_FEATURES_STRUCTURE: Final = MappingProxyType(
    {
        "body_local_rot": 21 * 6,
        "body_local_angvel": 21 * 3,
        "key_joint_pos": 10 * 3,
        "root_height": 1,
        "root_linvel": 3,
        "root_tilt": 6,
    }
)
OBJECT_FEATURES_STRUCTURE: Final = MappingProxyType(
    {"object_pos": 3, "object_rot": 6, "object_linvel": 3, "object_angvel": 3}
)
HOI_FEATURES_STRUCTURE: Final = MappingProxyType(
    {
        **OBJECT_FEATURES_STRUCTURE,
        "goal_position": 16 * 3,
        "goal_rotation": 16 * 6,
        "target_contacts": 16,
        "achieved_contacts": 16,
        "goal_trajectory": 6,
        "contact_forces": N_CONTACT_BODIES,
        "wrist_table_distance": 1,
        "phase": 1,
    }
)
HAND_FEATURES_SIZE: Final[int] = sum(HAND_FEATURES_STRUCTURE.values())  # 192
HAND_DISC_FEATURES_SIZE: Final[int] = sum(HAND_DISC_FEATURES_STRUCTURE.values())  # 159
BODY_FEATURES_SIZE: Final[int] = sum(BODY_FEATURES_STRUCTURE.values())  # 319
BODY_DISC_FEATURES_SIZE: Final[int] = sum(BODY_DISC_FEATURES_STRUCTURE.values())  # 229
OBJECT_FEATURES_SIZE: Final[int] = sum(OBJECT_FEATURES_STRUCTURE.values())  # 15
HOI_FEATURES_SIZE: Final[int] = sum(HOI_FEATURES_STRUCTURE.values())  # 238


def feature_sizes() -> dict[str, int]:
    """Output size of every feature function, keyed by feature name."""
    return {
        "hand": HAND_FEATURES_SIZE,
        "hand_disc": HAND_DISC_FEATURES_SIZE,
        "body": BODY_FEATURES_SIZE,
        "body_disc": BODY_DISC_FEATURES_SIZE,
        "object": OBJECT_FEATURES_SIZE,
        "hoi": HOI_FEATURES_SIZE,
    }


# ------------------------------------------------------------------------- helpers
def _inv_rotate(R: FloatArray, v: FloatArray) -> FloatArray:
    """``R^T v`` for stacks ``R (..., 3, 3)`` and ``v (..., 3)`` with equal batch dims."""
    return (v[..., None, :] @ R)[..., 0, :]


def _flat(x: FloatArray, batch: tuple[int, ...]) -> FloatArray:
    return x.reshape(*batch, -1)


def _check_body(name: str, value: ArrayLike, trailing: tuple[int, ...]) -> FloatArray:
    """Check a per-joint array whose joint axis holds 22 body joints or all 37 joints."""
    arr = np.asarray(value, dtype=np.float64)
    n = len(trailing) + 1
    ok = arr.ndim >= n and arr.shape[arr.ndim - n] in (N_BODY_JOINTS, N_HUMANOID_JOINTS)
    if not ok or arr.shape[arr.ndim - n + 1 :] != trailing:
        dims = ", ".join(map(str, trailing))
        raise ValueError(
            f"{name} must have shape (..., {N_BODY_JOINTS} or {N_HUMANOID_JOINTS}, {dims}) "
            f"in HUMANOID_JOINTS order, got {arr.shape}"
        )
    return arr


def root_heading(root_rot: ArrayLike) -> FloatArray:
    """Root heading frame ``H = Rz(yaw)`` ``(..., 3, 3)`` of pelvis rotations ``(..., 3, 3)``."""
    return heading_matrix(check_shape("root_rot", root_rot, (3, 3)))


# ---------------------------------------------------------------------------- hand
def _hand_local(
    hand_rot: FloatArray,
    hand_angvel: FloatArray,
    wrist_parent_rot: FloatArray,
    wrist_parent_angvel: FloatArray,
) -> tuple[FloatArray, FloatArray]:
    parent_rot = np.concatenate(
        (wrist_parent_rot[..., None, :, :], hand_rot.take(HAND_FINGER_PARENTS, axis=-3)), axis=-3
    )
    parent_w = np.concatenate(
        (wrist_parent_angvel[..., None, :], hand_angvel.take(HAND_FINGER_PARENTS, axis=-2)), axis=-2
    )
    local_rot = parent_rot.swapaxes(-1, -2) @ hand_rot
    local_w = _inv_rotate(parent_rot, hand_angvel - parent_w)
    return local_rot, local_w


def _hand_inputs(
    hand_rot: ArrayLike,
    hand_angvel: ArrayLike,
    wrist_parent_rot: ArrayLike,
    wrist_parent_angvel: ArrayLike | None,
) -> tuple[FloatArray, FloatArray, FloatArray, FloatArray]:
    hand_rot = check_shape("hand_rot", hand_rot, (N_HAND_JOINTS, 3, 3))
    hand_angvel = check_shape("hand_angvel", hand_angvel, (N_HAND_JOINTS, 3))
    wrist_parent_rot = check_shape("wrist_parent_rot", wrist_parent_rot, (3, 3))
    if wrist_parent_angvel is None:
        wrist_parent_angvel = np.zeros(wrist_parent_rot.shape[:-1])
    wrist_parent_angvel = check_shape("wrist_parent_angvel", wrist_parent_angvel, (3,))
    batch = hand_rot.shape[:-3]
    if wrist_parent_rot.shape[:-2] != batch:  # e.g. one fixed mount for a batch of hands
        wrist_parent_rot = np.broadcast_to(wrist_parent_rot, (*batch, 3, 3))
    if wrist_parent_angvel.shape[:-1] != batch:
        wrist_parent_angvel = np.broadcast_to(wrist_parent_angvel, (*batch, 3))
    return hand_rot, hand_angvel, wrist_parent_rot, wrist_parent_angvel


def _hand_vector(points, hand_pos, hand_rot, hand_angvel, wrist_parent_rot, wrist_parent_angvel):
    """``(6D local rotations, local angular velocities, points in the wrist frame)``."""
    hand_rot, hand_angvel, wp_rot, wp_w = _hand_inputs(
        hand_rot, hand_angvel, wrist_parent_rot, wrist_parent_angvel
    )
    local_rot, local_w = _hand_local(hand_rot, hand_angvel, wp_rot, wp_w)
    x = (points - hand_pos[..., :1, :]) @ hand_rot[..., 0, :, :]
    batch = hand_rot.shape[:-3]
    return np.concatenate(
        (_flat(matrix_to_rot6d(local_rot), batch), _flat(local_w, batch), _flat(x, batch)),
        axis=-1,
    )


def hand_features(
    hand_pos: ArrayLike,
    hand_rot: ArrayLike,
    hand_angvel: ArrayLike,
    wrist_parent_rot: ArrayLike,
    wrist_parent_angvel: ArrayLike | None = None,
) -> FloatArray:
    """Hand-prior state features ``phi_h = (theta_h, theta_dot_h, x_h)``, size 192.

    For hand joint ``j`` with parent ``p`` (the wrist's parent is the forearm: the fixed
    mount in HandPrior, ``right_elbow`` in the full body):

    * ``theta_h[j] = 6D(R_p^T R_j)`` (16x6; the wrist relative to its parent, so the
      global wrist orientation is excluded as in the paper),
    * ``theta_dot_h[j] = R_p^T (w_j - w_p)`` (16x3, see the module note),
    * ``x_h[j] = R_w^T (p_j - p_w)`` (16x3, in the wrist frame; row 0 is always zero
      and kept so the block is the paper's 16x3).

    Args:
        hand_pos: World positions ``(..., 16, 3)`` of :data:`HAND_JOINTS`.
        hand_rot: World rotations ``(..., 16, 3, 3)``.
        hand_angvel: World angular velocities ``(..., 16, 3)``.
        wrist_parent_rot: World rotation ``(..., 3, 3)`` of the wrist's parent frame
            (broadcast over the hand's batch dims).
        wrist_parent_angvel: Its world angular velocity ``(..., 3)``; zero if omitted.

    Returns:
        ``(..., 192)`` laid out as :data:`HAND_FEATURES_STRUCTURE`.
    """
    hand_pos = check_shape("hand_pos", hand_pos, (N_HAND_JOINTS, 3))
    return _hand_vector(hand_pos, hand_pos, hand_rot, hand_angvel, wrist_parent_rot,
                        wrist_parent_angvel)  # fmt: skip


def hand_disc_features(
    hand_pos: ArrayLike,
    hand_rot: ArrayLike,
    hand_angvel: ArrayLike,
    fingertip_pos: ArrayLike,
    wrist_parent_rot: ArrayLike,
    wrist_parent_angvel: ArrayLike | None = None,
) -> FloatArray:
    """Hand discriminator features ``phi_h^D = (theta_h, theta_dot_h, x_h^D)``, size 159.

    As :func:`hand_features` but ``x_h^D[k] = R_w^T (tip_k - p_w)`` for the 5 fingertip
    sites (:data:`FINGERTIPS` order) instead of all 16 joints (appendix A.1).

    Args:
        hand_pos: World positions ``(..., 16, 3)`` (only the wrist, row 0, is used).
        hand_rot: World rotations ``(..., 16, 3, 3)``.
        hand_angvel: World angular velocities ``(..., 16, 3)``.
        fingertip_pos: World positions ``(..., 5, 3)`` of the fingertip sites.
        wrist_parent_rot: World rotation ``(..., 3, 3)`` of the wrist's parent frame.
        wrist_parent_angvel: Its world angular velocity ``(..., 3)``; zero if omitted.

    Returns:
        ``(..., 159)`` laid out as :data:`HAND_DISC_FEATURES_STRUCTURE`.
    """
    hand_pos = check_shape("hand_pos", hand_pos, (N_HAND_JOINTS, 3))
    fingertip_pos = check_shape("fingertip_pos", fingertip_pos, (N_FINGERTIPS, 3))
    return _hand_vector(fingertip_pos, hand_pos, hand_rot, hand_angvel, wrist_parent_rot,
                        wrist_parent_angvel)  # fmt: skip


# ---------------------------------------------------------------------------- body
def body_features(
    pos: ArrayLike, rot: ArrayLike, linvel: ArrayLike, angvel: ArrayLike
) -> FloatArray:
    """Body-prior state features ``phi_b = (theta_b, theta_dot_b, x_b, x_dot_b, h_b, t_dot_b)``.

    With the root heading frame ``H`` and root ``r`` (pelvis), for the 21 non-root body
    joints ``j``: ``theta_b = 6D(H^T R_j)`` (126), ``theta_dot_b = H^T w_j`` (63),
    ``x_b = H^T (p_j - p_r)`` (63), ``x_dot_b = H^T v_j`` (63); ``h_b = p_r.z`` (1) and
    ``t_dot_b = H^T v_r`` (3). Size 319. The root's own orientation is left out, as in the
    paper; the heading-frame joint rotations still carry the direction of gravity.

    Args:
        pos: Joint world positions ``(..., J, 3)``, ``J`` = 22 body joints or all 37.
        rot: Joint world rotations ``(..., J, 3, 3)``.
        linvel: Joint world linear velocities ``(..., J, 3)``.
        angvel: Joint world angular velocities ``(..., J, 3)``.

    Returns:
        ``(..., 319)`` laid out as :data:`BODY_FEATURES_STRUCTURE`.
    """
    pos = _check_body("pos", pos, (3,))
    rot = _check_body("rot", rot, (3, 3))
    linvel = _check_body("linvel", linvel, (3,))
    angvel = _check_body("angvel", angvel, (3,))
    batch = rot.shape[:-3]
    H = heading_matrix(rot[..., ROOT_INDEX, :, :])
    Ht = H.swapaxes(-1, -2)
    sl = slice(1, N_BODY_JOINTS)
    theta = matrix_to_rot6d(Ht[..., None, :, :] @ rot[..., sl, :, :])
    omega = angvel[..., sl, :] @ H
    x = (pos[..., sl, :] - pos[..., :1, :]) @ H
    xdot = linvel[..., sl, :] @ H
    return np.concatenate(
        (
            _flat(theta, batch),
            _flat(omega, batch),
            _flat(x, batch),
            _flat(xdot, batch),
            pos[..., ROOT_INDEX, 2:3],
            _inv_rotate(H, linvel[..., ROOT_INDEX, :]),
        ),
        axis=-1,
    )


def body_disc_features(
    pos: ArrayLike, rot: ArrayLike, linvel: ArrayLike, angvel: ArrayLike
) -> FloatArray:
    """Body discriminator features ``phi_b^D``, size 229 (appendix A.1, plus root tilt).

    For the 21 non-root body joints ``j`` with parent ``p``: ``6D(R_p^T R_j)`` (126) and
    ``R_p^T (w_j - w_p)`` (63); key joints ``k`` (:data:`KEY_BODY_JOINTS`):
    ``H^T (p_k - p_r)`` (30); ``h_b = p_r.z`` (1); ``t_dot_b = H^T v_r`` (3); and the root
    tilt ``6D(H^T R_r)`` (6). The tilt is not in the paper's list; like ASE's AMP
    observation it is added because parent-relative rotations alone do not tell the
    discriminator which way is up.

    Args:
        pos: Joint world positions ``(..., J, 3)``, ``J`` = 22 body joints or all 37.
        rot: Joint world rotations ``(..., J, 3, 3)``.
        linvel: Joint world linear velocities ``(..., J, 3)``.
        angvel: Joint world angular velocities ``(..., J, 3)``.

    Returns:
        ``(..., 229)`` laid out as :data:`BODY_DISC_FEATURES_STRUCTURE`.
    """
    pos = _check_body("pos", pos, (3,))
    rot = _check_body("rot", rot, (3, 3))
    linvel = _check_body("linvel", linvel, (3,))
    angvel = _check_body("angvel", angvel, (3,))
    batch = rot.shape[:-3]
    root_rot = rot[..., ROOT_INDEX, :, :]
    H = heading_matrix(root_rot)
    parent_rot = rot.take(BODY_NONROOT_PARENTS, axis=-3)
    local_rot = parent_rot.swapaxes(-1, -2) @ rot[..., 1:N_BODY_JOINTS, :, :]
    local_w = _inv_rotate(
        parent_rot, angvel[..., 1:N_BODY_JOINTS, :] - angvel.take(BODY_NONROOT_PARENTS, axis=-2)
    )
    key = (pos.take(KEY_BODY_INDICES, axis=-2) - pos[..., :1, :]) @ H
    tilt = matrix_to_rot6d(H.swapaxes(-1, -2) @ root_rot)
    return np.concatenate(
        (
            _flat(matrix_to_rot6d(local_rot), batch),
            _flat(local_w, batch),
            _flat(key, batch),
            pos[..., ROOT_INDEX, 2:3],
            _inv_rotate(H, linvel[..., ROOT_INDEX, :]),
            tilt,
        ),
        axis=-1,
    )


# -------------------------------------------------------------- reference transforms
def reference_in_world(
    ref_joint_pos_obj_frame: ArrayLike, obj_pos: ArrayLike, obj_rot: ArrayLike
) -> FloatArray:
    """Object-relative reference positions in the world: ``x = p_o + R_o x^o``.

    The hand pose reference stores its targets in the object frame (appendix A.4.1), so
    they follow the current object pose.

    Args:
        ref_joint_pos_obj_frame: Positions ``(..., N, 3)`` in the object frame.
        obj_pos: Current object position ``(..., 3)``.
        obj_rot: Current object rotation ``(..., 3, 3)``.

    Returns:
        World positions ``(..., N, 3)``.
    """
    x = check_shape("ref_joint_pos_obj_frame", ref_joint_pos_obj_frame, (3,))
    obj_pos = check_shape("obj_pos", obj_pos, (3,))
    obj_rot = check_shape("obj_rot", obj_rot, (3, 3))
    return obj_pos[..., None, :] + x @ obj_rot.swapaxes(-1, -2)


def reference_rotations_in_world(ref_rot_obj_frame: ArrayLike, obj_rot: ArrayLike) -> FloatArray:
    """Object-relative reference rotations in the world: ``R = R_o R^o``.

    Args:
        ref_rot_obj_frame: Rotations ``(..., N, 3, 3)`` in the object frame.
        obj_rot: Current object rotation ``(..., 3, 3)``.

    Returns:
        World rotations ``(..., N, 3, 3)``.
    """
    r = check_shape("ref_rot_obj_frame", ref_rot_obj_frame, (3, 3))
    obj_rot = check_shape("obj_rot", obj_rot, (3, 3))
    return obj_rot[..., None, :, :] @ r


def to_object_frame(pos: ArrayLike, obj_pos: ArrayLike, obj_rot: ArrayLike) -> FloatArray:
    """World positions ``(..., N, 3)`` in the object frame: ``x^o = R_o^T (x - p_o)``."""
    pos = check_shape("pos", pos, (3,))
    obj_pos = check_shape("obj_pos", obj_pos, (3,))
    obj_rot = check_shape("obj_rot", obj_rot, (3, 3))
    return (pos - obj_pos[..., None, :]) @ obj_rot


def rotations_to_object_frame(rot: ArrayLike, obj_rot: ArrayLike) -> FloatArray:
    """World rotations ``(..., N, 3, 3)`` in the object frame: ``R^o = R_o^T R``."""
    rot = check_shape("rot", rot, (3, 3))
    obj_rot = check_shape("obj_rot", obj_rot, (3, 3))
    return obj_rot.swapaxes(-1, -2)[..., None, :, :] @ rot


# ---------------------------------------------------------------------- hand-object
def object_features(
    root_pos: ArrayLike,
    root_rot: ArrayLike,
    obj_pos: ArrayLike,
    obj_rot: ArrayLike,
    obj_linvel: ArrayLike,
    obj_angvel: ArrayLike,
) -> FloatArray:
    """Root-relative object pose and velocity ``(T_o, T_dot_o)``, size 15.

    ``(H^T (p_o - p_r), 6D(H^T R_o), H^T v_o, H^T w_o)``.

    Args:
        root_pos: Pelvis world position ``(..., 3)``.
        root_rot: Pelvis world rotation ``(..., 3, 3)``.
        obj_pos: Object world position ``(..., 3)``.
        obj_rot: Object world rotation ``(..., 3, 3)``.
        obj_linvel: Object world linear velocity ``(..., 3)``.
        obj_angvel: Object world angular velocity ``(..., 3)``.

    Returns:
        ``(..., 15)`` laid out as :data:`OBJECT_FEATURES_STRUCTURE`.
    """
    H = root_heading(root_rot)
    root_pos = check_shape("root_pos", root_pos, (3,))
    obj_pos = check_shape("obj_pos", obj_pos, (3,))
    obj_rot = check_shape("obj_rot", obj_rot, (3, 3))
    obj_linvel = check_shape("obj_linvel", obj_linvel, (3,))
    obj_angvel = check_shape("obj_angvel", obj_angvel, (3,))
    vecs = np.stack((obj_pos - root_pos, obj_linvel, obj_angvel), axis=-2) @ H
    rot6 = matrix_to_rot6d(H.swapaxes(-1, -2) @ obj_rot)
    return np.concatenate((vecs[..., 0, :], rot6, vecs[..., 1, :], vecs[..., 2, :]), axis=-1)


def hand_pose_rotations(hand_rot: ArrayLike) -> FloatArray:
    """Hand pose as compared with the reference: global wrist, parent-relative fingers.

    ``A_0 = R_wrist`` and ``A_j = R_p^T R_j`` for the 15 fingers (parent ``p`` in the
    hand). Apply it to both the current and the reference world rotations, so a wrist
    error does not leak into every finger.

    Args:
        hand_rot: World rotations ``(..., 16, 3, 3)`` of :data:`HAND_JOINTS`.

    Returns:
        ``(..., 16, 3, 3)``.
    """
    hand_rot = check_shape("hand_rot", hand_rot, (N_HAND_JOINTS, 3, 3))
    fingers = hand_rot.take(HAND_FINGER_PARENTS, axis=-3).swapaxes(-1, -2) @ hand_rot[..., 1:, :, :]
    return np.concatenate((hand_rot[..., :1, :, :], fingers), axis=-3)


def position_goal(root_rot: ArrayLike, hand_pos: ArrayLike, ref_hand_pos: ArrayLike) -> FloatArray:
    """``g_x = H^T (x_bar_j - x_j)`` for the 16 hand joints, size 48.

    Args:
        root_rot: Pelvis world rotation ``(..., 3, 3)``.
        hand_pos: Current hand joint world positions ``(..., 16, 3)``.
        ref_hand_pos: Reference hand joint world positions ``(..., 16, 3)`` (see
            :func:`reference_in_world`).

    Returns:
        ``(..., 48)``.
    """
    H = root_heading(root_rot)
    hand_pos = check_shape("hand_pos", hand_pos, (N_HAND_JOINTS, 3))
    ref_hand_pos = check_shape("ref_hand_pos", ref_hand_pos, (N_HAND_JOINTS, 3))
    return _flat((ref_hand_pos - hand_pos) @ H, H.shape[:-2])


def rotation_goal(hand_rot: ArrayLike, ref_hand_rot: ArrayLike) -> FloatArray:
    """``g_theta[j] = 6D(A_j^T A_bar_j)`` with ``A`` = :func:`hand_pose_rotations`, size 96.

    ``A_j^T A_bar_j`` is the rotation from the current to the target pose of joint ``j``
    in the current joint frame; it is the identity ``[1,0,0,0,1,0]`` when matched and is
    invariant to moving the whole scene.

    Args:
        hand_rot: Current hand joint world rotations ``(..., 16, 3, 3)``.
        ref_hand_rot: Reference world rotations ``(..., 16, 3, 3)`` (see
            :func:`reference_rotations_in_world`).

    Returns:
        ``(..., 96)``.
    """
    a = hand_pose_rotations(hand_rot)
    a_bar = hand_pose_rotations(ref_hand_rot)
    return _flat(matrix_to_rot6d(a.swapaxes(-1, -2) @ a_bar), a.shape[:-3])


def binary_contacts(forces: ArrayLike, threshold: float = 0.0) -> np.ndarray:
    """Binary contacts ``c_k = f_k > threshold`` from net contact force magnitudes.

    Args:
        forces: Net contact force magnitudes ``(..., K)`` in N (e.g. the 39-vector, or its
            16 hand entries ``forces[..., CONTACT_HAND_INDICES]``).
        threshold: Force in N above which a body is in contact (paper: 0).

    Returns:
        Boolean array ``(..., K)``.
    """
    f = np.asarray(forces, dtype=np.float64)
    if f.ndim < 1:
        raise ValueError(f"forces must have shape (..., K), got {f.shape}")
    return f > threshold


def contact_goal(target_contacts: ArrayLike, contacts: ArrayLike) -> FloatArray:
    """``g_c = (c_bar, c_bar AND c)`` as 0/1 floats, size 32 (appendix A.3).

    Args:
        target_contacts: Target contacts ``c_bar (..., 16)`` (bool or 0/1).
        contacts: Current hand contacts ``c (..., 16)`` (bool or 0/1).

    Returns:
        ``(..., 32)``.
    """
    c_bar = check_shape("target_contacts", target_contacts, (N_HAND_JOINTS,)) > 0.5
    c = check_shape("contacts", contacts, (N_HAND_JOINTS,)) > 0.5
    c_bar, c = np.broadcast_arrays(c_bar, c)
    return np.concatenate((c_bar, c_bar & c), axis=-1).astype(np.float64)


def trajectory_goal(
    root_pos: ArrayLike,
    root_rot: ArrayLike,
    wrist_pos: ArrayLike,
    root_target: ArrayLike,
    wrist_target: ArrayLike,
) -> FloatArray:
    """``g_xi = (H^T (t_b^i - t_b), H^T (t_h^i - t_h))``, size 6.

    Args:
        root_pos: Pelvis world position ``t_b (..., 3)``.
        root_rot: Pelvis world rotation ``(..., 3, 3)``.
        wrist_pos: Wrist world position ``t_h (..., 3)``.
        root_target: Next root target ``t_b^i (..., 3)`` (world).
        wrist_target: Next wrist target ``t_h^i (..., 3)`` (world).

    Returns:
        ``(..., 6)``.
    """
    H = root_heading(root_rot)
    d = np.stack(
        (
            check_shape("root_target", root_target, (3,)) - check_shape("root_pos", root_pos, (3,)),
            check_shape("wrist_target", wrist_target, (3,))
            - check_shape("wrist_pos", wrist_pos, (3,)),
        ),
        axis=-2,
    )
    return _flat(d @ H, H.shape[:-2])


def wrist_table_distance(
    wrist_pos: ArrayLike,
    table_pos: ArrayLike,
    table_rot: ArrayLike,
    table_half_extents: ArrayLike,
) -> FloatArray:
    """Signed distance from the wrist to the table box (negative inside), ``x_tab``.

    With ``q = |R_t^T (p_w - p_t)| - e`` (half extents ``e``):
    ``d = |max(q, 0)| + min(max_i q_i, 0)``. Above the table top this is the height of the
    wrist over the top surface; beside the table it is the Euclidean distance to the box.

    Args:
        wrist_pos: Wrist world position ``(..., 3)``.
        table_pos: Table box centre ``(..., 3)``.
        table_rot: Table box world rotation ``(..., 3, 3)``.
        table_half_extents: Box half sizes ``(..., 3)`` (MuJoCo ``geom_size``).

    Returns:
        Distances ``(...)`` in m.
    """
    wrist_pos = check_shape("wrist_pos", wrist_pos, (3,))
    table_pos = check_shape("table_pos", table_pos, (3,))
    table_rot = check_shape("table_rot", table_rot, (3, 3))
    e = check_shape("table_half_extents", table_half_extents, (3,))
    q = np.abs(_inv_rotate(table_rot, wrist_pos - table_pos)) - e
    out = np.maximum(q, 0.0)
    return np.sqrt((out * out).sum(-1)) + np.minimum(q.max(-1), 0.0)


def hoi_features(
    *,
    root_pos: ArrayLike,
    root_rot: ArrayLike,
    obj_pos: ArrayLike,
    obj_rot: ArrayLike,
    obj_linvel: ArrayLike,
    obj_angvel: ArrayLike,
    hand_pos: ArrayLike,
    hand_rot: ArrayLike,
    ref_hand_pos: ArrayLike,
    ref_hand_rot: ArrayLike,
    target_contacts: ArrayLike,
    contacts: ArrayLike,
    root_target: ArrayLike,
    wrist_target: ArrayLike,
    contact_forces: ArrayLike,
    wrist_table: ArrayLike,
    phase: ArrayLike,
) -> FloatArray:
    """Hand-object policy features ``phi_ho``, size 238 (section 4.2, appendix A.3).

    ``(T_o, T_dot_o, g_x, g_theta, g_c, g_xi, f, x_tab, eta)``: :func:`object_features`,
    :func:`position_goal`, :func:`rotation_goal`, :func:`contact_goal`,
    :func:`trajectory_goal`, the 39 net contact forces as given, the wrist-table distance
    (:func:`wrist_table_distance`) and the phase (:func:`hoi_envs.task.phase.phase_of`).

    Args:
        root_pos: Pelvis world position ``(..., 3)``.
        root_rot: Pelvis world rotation ``(..., 3, 3)``.
        obj_pos: Object world position ``(..., 3)``.
        obj_rot: Object world rotation ``(..., 3, 3)``.
        obj_linvel: Object world linear velocity ``(..., 3)``.
        obj_angvel: Object world angular velocity ``(..., 3)``.
        hand_pos: Hand joint world positions ``(..., 16, 3)``; row 0 is the wrist.
        hand_rot: Hand joint world rotations ``(..., 16, 3, 3)``.
        ref_hand_pos: Reference hand joint world positions ``(..., 16, 3)``.
        ref_hand_rot: Reference hand joint world rotations ``(..., 16, 3, 3)``.
        target_contacts: ``c_bar (..., 16)``.
        contacts: Current hand contacts ``(..., 16)``.
        root_target: Next root target ``(..., 3)``.
        wrist_target: Next wrist target ``(..., 3)``.
        contact_forces: Net contact forces ``(..., 39)`` in :data:`CONTACT_BODIES` order.
        wrist_table: Wrist-table distance ``(...)``.
        phase: Phase ``eta (...)``.

    Returns:
        ``(..., 238)`` laid out as :data:`HOI_FEATURES_STRUCTURE`. All inputs share the
        same leading batch dimensions.
    """
    root_pos = check_shape("root_pos", root_pos, (3,))
    H = root_heading(root_rot)
    obj_rot = check_shape("obj_rot", obj_rot, (3, 3))
    hand_pos = check_shape("hand_pos", hand_pos, (N_HAND_JOINTS, 3))
    ref_hand_pos = check_shape("ref_hand_pos", ref_hand_pos, (N_HAND_JOINTS, 3))
    forces = check_shape("contact_forces", contact_forces, (N_CONTACT_BODIES,))
    batch = H.shape[:-2]
    # NOTE: one stacked rotation into the heading frame for every vector block (hot path);
    # the rows are obj pos, obj linvel, obj angvel, 16 x g_x, root goal, wrist goal.
    vecs = np.concatenate(
        (
            (check_shape("obj_pos", obj_pos, (3,)) - root_pos)[..., None, :],
            check_shape("obj_linvel", obj_linvel, (3,))[..., None, :],
            check_shape("obj_angvel", obj_angvel, (3,))[..., None, :],
            ref_hand_pos - hand_pos,
            (check_shape("root_target", root_target, (3,)) - root_pos)[..., None, :],
            (check_shape("wrist_target", wrist_target, (3,)) - hand_pos[..., 0, :])[..., None, :],
        ),
        axis=-2,
    )
    flat = (vecs @ H).reshape(*batch, 3 * (N_HAND_JOINTS + 5))
    scalars = [np.asarray(v, dtype=np.float64) for v in (wrist_table, phase)]
    scalars = [(v if v.shape == batch else np.broadcast_to(v, batch))[..., None] for v in scalars]
    return np.concatenate(
        (
            flat[..., :3],
            matrix_to_rot6d(H.swapaxes(-1, -2) @ obj_rot),
            flat[..., 3 : 9 + 3 * N_HAND_JOINTS],
            rotation_goal(hand_rot, ref_hand_rot),
            contact_goal(target_contacts, contacts),
            flat[..., 9 + 3 * N_HAND_JOINTS :],
            forces,
            *scalars,
        ),
        axis=-1,
    )
