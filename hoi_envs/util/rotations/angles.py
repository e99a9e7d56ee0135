"""Angles between rotations, angular velocity, elementary and Euler rotations, heading.

See :mod:`hoi_envs.util.rotations` for the conventions.
"""

from __future__ import annotations

from typing import Literal

import numpy as np
from numpy.typing import ArrayLike

from hoi_envs.util.rotations.conversions import (
    _EPS,
    FloatArray,
    _normalize,
    check_shape,
    matrix_to_axis_angle,
    quat_conjugate,
    quat_multiply,
)


def geodesic_angle(R1: ArrayLike, R2: ArrayLike) -> FloatArray:
    """Geodesic distance on SO(3): the angle of ``R1^T R2``, in ``[0, pi]``.

    With ``M = R1^T R2``: ``t = atan2(|vee(M - M^T)|, tr(M) - 1)``, which equals
    ``arccos((tr M - 1)/2)`` but stays accurate near 0 and pi.

    Args:
        R1: Rotation matrices ``(..., 3, 3)``.
        R2: Rotation matrices ``(..., 3, 3)``, broadcastable against ``R1``.

    Returns:
        Angles ``(...)`` in radians.
    """
    R1 = check_shape("R1", R1, (3, 3))
    R2 = check_shape("R2", R2, (3, 3))
    M = R1.swapaxes(-1, -2) @ R2
    A = M - M.swapaxes(-1, -2)  # |A|_F^2 = 2 |vee(A)|^2
    vee_norm = np.sqrt(0.5 * (A * A).sum((-2, -1)))
    return np.arctan2(vee_norm, M.trace(axis1=-2, axis2=-1) - 1.0)


def quat_geodesic_angle(q1: ArrayLike, q2: ArrayLike) -> FloatArray:
    """Geodesic angle between quaternion rotations, robust to the sign ``q``/``-q``.

    With ``d = q1* ∘ q2`` (both normalised): ``t = 2 atan2(|d_xyz|, |d_w|)`` in ``[0, pi]``.

    Args:
        q1: Quaternions ``(..., 4)``.
        q2: Quaternions ``(..., 4)``, broadcastable against ``q1``.

    Returns:
        Angles ``(...)`` in radians.
    """
    q1 = _normalize(check_shape("q1", q1, (4,)), "q1")
    q2 = _normalize(check_shape("q2", q2, (4,)), "q2")
    d = quat_multiply(quat_conjugate(q1), q2)
    return 2.0 * np.arctan2(np.linalg.norm(d[..., 1:], axis=-1), np.abs(d[..., 0]))


def angular_velocity(
    R_prev: ArrayLike,
    R_next: ArrayLike,
    dt: float,
    frame: Literal["world", "body"] = "world",
) -> FloatArray:
    """Constant angular velocity that takes ``R_prev`` to ``R_next`` in ``dt`` seconds.

    ``world``: ``w = log(R_next R_prev^T) / dt`` (so ``R_next = exp([w]x dt) R_prev``);
    ``body``: ``w = log(R_prev^T R_next) / dt``, expressed in the ``R_prev`` body frame.
    The rotation between the frames must be below pi (the usual finite-difference
    assumption).

    Args:
        R_prev: Rotation matrices ``(..., 3, 3)`` at time ``t``.
        R_next: Rotation matrices ``(..., 3, 3)`` at time ``t + dt``.
        dt: Time step in seconds, ``> 0``.
        frame: ``"world"`` or ``"body"``.

    Returns:
        Angular velocities ``(..., 3)`` in rad/s.

    Raises:
        ValueError: On a non-positive ``dt`` or an unknown ``frame``.
    """
    R_prev = check_shape("R_prev", R_prev, (3, 3))
    R_next = check_shape("R_next", R_next, (3, 3))
    if not dt > 0.0:
        raise ValueError(f"dt must be > 0, got {dt}")
    if frame == "world":
        dR = R_next @ R_prev.swapaxes(-1, -2)
    elif frame == "body":
        dR = R_prev.swapaxes(-1, -2) @ R_next
    else:
        raise ValueError(f"frame must be 'world' or 'body', got {frame!r}")
    return matrix_to_axis_angle(dR) / dt


def rot_x(a: ArrayLike) -> FloatArray:
    """Rotation about x by ``a`` rad: ``[[1,0,0],[0,c,-s],[0,s,c]]``; ``(...) -> (..., 3, 3)``."""
    a = np.asarray(a, dtype=np.float64)
    c, s, o, z = np.cos(a), np.sin(a), np.ones_like(a), np.zeros_like(a)
    return np.stack((o, z, z, z, c, -s, z, s, c), axis=-1).reshape(*a.shape, 3, 3)


def rot_y(a: ArrayLike) -> FloatArray:
    """Rotation about y by ``a`` rad: ``[[c,0,s],[0,1,0],[-s,0,c]]``; ``(...) -> (..., 3, 3)``."""
    a = np.asarray(a, dtype=np.float64)
    c, s, o, z = np.cos(a), np.sin(a), np.ones_like(a), np.zeros_like(a)
    return np.stack((c, z, s, z, o, z, -s, z, c), axis=-1).reshape(*a.shape, 3, 3)


def rot_z(a: ArrayLike) -> FloatArray:
    """Rotation about z by ``a`` rad: ``[[c,-s,0],[s,c,0],[0,0,1]]``; ``(...) -> (..., 3, 3)``."""
    a = np.asarray(a, dtype=np.float64)
    c, s, o, z = np.cos(a), np.sin(a), np.ones_like(a), np.zeros_like(a)
    return np.stack((c, -s, z, s, c, z, z, z, o), axis=-1).reshape(*a.shape, 3, 3)


def euler_xyz_to_matrix(a: ArrayLike, b: ArrayLike, c: ArrayLike) -> FloatArray:
    """Rotation of three intrinsic hinges x, y, z: ``R = Rx(a) @ Ry(b) @ Rz(c)``.

    Closed form (``ca = cos a`` etc.)::

        [[ cb cc,             -cb sc,              sb   ],
         [ ca sc + sa sb cc,   ca cc - sa sb sc,  -sa cb],
         [ sa sc - ca sb cc,   sa cc + ca sb sc,   ca cb]]

    Args:
        a: Hinge angle about x in rad, ``(...)``.
        b: Hinge angle about y in rad, broadcastable against ``a``.
        c: Hinge angle about z in rad, broadcastable against ``a``.

    Returns:
        Rotation matrices ``(..., 3, 3)``.
    """
    a, b, c = np.broadcast_arrays(*(np.asarray(v, dtype=np.float64) for v in (a, b, c)))
    ca, sa, cb, sb, cc, sc = np.cos(a), np.sin(a), np.cos(b), np.sin(b), np.cos(c), np.sin(c)
    m = np.stack(
        (
            cb * cc,
            -cb * sc,
            sb,
            ca * sc + sa * sb * cc,
            ca * cc - sa * sb * sc,
            -sa * cb,
            sa * sc - ca * sb * cc,
            sa * cc + ca * sb * sc,
            ca * cb,
        ),
        axis=-1,
    )
    return m.reshape(*a.shape, 3, 3)


def matrix_to_euler_xyz(R: ArrayLike) -> FloatArray:
    """Inverse of :func:`euler_xyz_to_matrix`: hinge angles ``(a, b, c)`` of ``R``.

    ``b = atan2(R02, hypot(R00, R01))`` in ``[-pi/2, pi/2]``, ``a = atan2(-R12, R22)`` and
    ``c = atan2(-R01, R00)`` in ``(-pi, pi]``. At gimbal lock (``|cos b| < 1e-9``) the
    split between ``a`` and ``c`` is free; ``c = 0`` and ``a = atan2(R21, R11)``.

    Args:
        R: Rotation matrices ``(..., 3, 3)``.

    Returns:
        Angles ``(..., 3)`` = ``(a, b, c)`` in rad.
    """
    R = check_shape("R", R, (3, 3))
    cb = np.hypot(R[..., 0, 0], R[..., 0, 1])
    b = np.arctan2(R[..., 0, 2], cb)
    lock = cb < 1e-9
    a = np.where(
        lock, np.arctan2(R[..., 2, 1], R[..., 1, 1]), np.arctan2(-R[..., 1, 2], R[..., 2, 2])
    )
    c = np.where(lock, 0.0, np.arctan2(-R[..., 0, 1], R[..., 0, 0]))
    return np.stack((a, b, c), axis=-1)


def heading_angle(R: ArrayLike) -> FloatArray:
    """Heading (yaw about world z) of a body: the ground-plane angle of its local x axis.

    ``psi = atan2(R10, R00)`` (ASE's ``calc_heading``). Undefined when the local x axis is
    vertical (a body lying on its side for the SMPL-X pelvis, whose x axis is lateral).

    Args:
        R: Body world rotations ``(..., 3, 3)``.

    Returns:
        Heading angles ``(...)`` in ``(-pi, pi]``.
    """
    R = check_shape("R", R, (3, 3))
    return np.arctan2(R[..., 1, 0], R[..., 0, 0])


def heading_matrix(R: ArrayLike) -> FloatArray:
    """Heading frame ``H = Rz(heading_angle(R))``: yaw-only, z stays world up.

    The identity where the local x axis is vertical (heading undefined).

    Args:
        R: Body world rotations ``(..., 3, 3)``.

    Returns:
        Rotation matrices ``(..., 3, 3)``.
    """
    R = check_shape("R", R, (3, 3))
    x, y = R[..., 0, 0], R[..., 1, 0]
    n = np.sqrt(x * x + y * y)
    vertical = n < _EPS
    if np.any(vertical):  # rare: x axis vertical, heading undefined -> identity
        n = np.where(vertical, 1.0, n)
        x = np.where(vertical, 1.0, x)
        y = np.where(vertical, 0.0, y)
    c, s = x / n, y / n
    H = np.zeros(R.shape)
    H[..., 0, 0] = c
    H[..., 0, 1] = -s
    H[..., 1, 0] = s
    H[..., 1, 1] = c
    H[..., 2, 2] = 1.0
    return H
