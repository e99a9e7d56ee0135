"""Hand-object features: object-frame reference transforms and the goal blocks of ``phi_ho``.

See :mod:`hoi_envs.task.features` for the input conventions and frames.
"""

from __future__ import annotations

import numpy as np
from numpy.typing import ArrayLike

from hoi_envs.task.features.layout import HAND_FINGER_PARENTS, N_CONTACT_BODIES, N_HAND_JOINTS
from hoi_envs.task.features.prior import _flat, _inv_rotate, root_heading
from hoi_envs.util.rotations import FloatArray, check_shape, matrix_to_rot6d

# -------------------------------------------------------------- reference transforms
__all__ = [
    "binary_contacts",
    "contact_goal",
    "hand_pose_rotations",
    "hoi_features",
    "object_features",
    "position_goal",
    "reference_in_world",
    "reference_rotations_in_world",
    "rotation_goal",
    "rotations_to_object_frame",
    "to_object_frame",
    "trajectory_goal",
    "wrist_table_distance",
]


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
