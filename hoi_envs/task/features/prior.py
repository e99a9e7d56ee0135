"""State features of the hand prior and the body prior (pure functions, batched).

See :mod:`hoi_envs.task.features` for the input conventions and frames.
"""

from __future__ import annotations

import numpy as np
from numpy.typing import ArrayLike

from hoi_envs.task.features.layout import (
    BODY_NONROOT_PARENTS,
    HAND_FINGER_PARENTS,
    KEY_BODY_INDICES,
    N_BODY_JOINTS,
    N_FINGERTIPS,
    N_HAND_JOINTS,
    N_HUMANOID_JOINTS,
    ROOT_INDEX,
)
from hoi_envs.util.rotations import FloatArray, check_shape, heading_matrix, matrix_to_rot6d

# ------------------------------------------------------------------------- helpers
__all__ = [
    "body_disc_features",
    "body_features",
    "hand_disc_features",
    "hand_features",
    "root_heading",
]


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
