"""Rotation conversions shared by the environments and the reference-motion code.

Conventions (the whole toolkit uses them):

* Quaternions are MuJoCo-ordered ``(w, x, y, z)``, Hamilton product, unit norm. Functions
  that return quaternions return the canonical sign ``w >= 0``; functions that take them
  normalise their input (so ``q`` and ``-q`` and non-unit inputs are accepted).
* Rotation matrices act on column vectors, ``v_world = R @ v_local``; a body's world
  rotation has the body's local axes as its columns.
* Axis-angle is the rotation vector ``theta * axis`` with ``theta`` in ``[0, pi]``.
* 6D (Zhou et al., 2019) is the first two *columns* of the matrix, flattened as
  ``[R[:, 0], R[:, 1]] = [R00, R10, R20, R01, R11, R21]``; back to a matrix by
  Gram-Schmidt.
* Euler: each humanoid ball joint is 3 hinges about the body's x, y, z axes, applied in
  this order (intrinsic), so ``R = Rx(a) @ Ry(b) @ Rz(c)``.
* Heading: the yaw of the body's local x axis projected on the ground plane (as ASE's
  ``calc_heading``); ``z`` is up.

Every function accepts leading batch dimensions: ``(..., 4)`` quaternions, ``(..., 3, 3)``
matrices, ``(..., 3)`` rotation vectors and ``(..., 6)`` 6D rotations. Wrong trailing shapes
raise ``ValueError`` naming the argument.
"""

from __future__ import annotations

from typing import Literal

import numpy as np
from numpy.typing import ArrayLike, NDArray

FloatArray = NDArray[np.float64]

_EPS = 1e-12
_SMALL_ANGLE = 1e-6


def check_shape(name: str, value: ArrayLike, trailing: tuple[int, ...]) -> FloatArray:
    """Convert ``value`` to a float array and check its trailing dimensions.

    Args:
        name: Argument name used in the error message.
        value: Array-like input.
        trailing: Required trailing shape, e.g. ``(16, 3)``; leading batch dims are free.

    Returns:
        ``value`` as a float64 array.

    Raises:
        ValueError: If the trailing shape differs, naming ``name`` and the expected shape.
    """
    arr = np.asarray(value, dtype=np.float64)
    n = len(trailing)
    if arr.ndim < n or arr.shape[arr.ndim - n :] != trailing:
        want = ", ".join(["...", *map(str, trailing)])
        raise ValueError(f"{name} must have shape ({want}), got {arr.shape}")
    return arr


def _normalize(q: FloatArray, name: str) -> FloatArray:
    n = np.linalg.norm(q, axis=-1, keepdims=True)
    if np.any(n < _EPS):
        raise ValueError(f"{name} contains a zero-norm quaternion")
    return q / n


def quat_normalize(q: ArrayLike) -> FloatArray:
    """Unit quaternion with canonical sign: ``q / |q|``, flipped so that ``w >= 0``.

    Args:
        q: Quaternions ``(..., 4)`` in ``(w, x, y, z)`` order.

    Returns:
        Unit quaternions ``(..., 4)`` with ``w >= 0``.
    """
    q = _normalize(check_shape("q", q, (4,)), "q")
    return np.where(q[..., :1] < 0.0, -q, q)


def quat_conjugate(q: ArrayLike) -> FloatArray:
    """Conjugate ``q* = (w, -x, -y, -z)``; the inverse of a unit quaternion.

    Args:
        q: Quaternions ``(..., 4)``.

    Returns:
        Conjugates ``(..., 4)``.
    """
    q = check_shape("q", q, (4,))
    return q * np.array([1.0, -1.0, -1.0, -1.0])


def quat_multiply(q1: ArrayLike, q2: ArrayLike) -> FloatArray:
    """Hamilton product ``q1 ∘ q2`` (rotate by ``q2`` first, then by ``q1``).

    ``(w1 w2 - v1·v2, w1 v2 + w2 v1 + v1 × v2)``; matches MuJoCo's ``mju_mulQuat``.

    Args:
        q1: Quaternions ``(..., 4)``.
        q2: Quaternions ``(..., 4)``, broadcastable against ``q1``.

    Returns:
        Products ``(..., 4)`` (not renormalised).
    """
    q1 = check_shape("q1", q1, (4,))
    q2 = check_shape("q2", q2, (4,))
    w1, x1, y1, z1 = np.moveaxis(q1, -1, 0)
    w2, x2, y2, z2 = np.moveaxis(q2, -1, 0)
    return np.stack(
        (
            w1 * w2 - x1 * x2 - y1 * y2 - z1 * z2,
            w1 * x2 + x1 * w2 + y1 * z2 - z1 * y2,
            w1 * y2 - x1 * z2 + y1 * w2 + z1 * x2,
            w1 * z2 + x1 * y2 - y1 * x2 + z1 * w2,
        ),
        axis=-1,
    )


def quat_apply(q: ArrayLike, v: ArrayLike) -> FloatArray:
    """Rotate vectors by quaternions: ``v' = q ∘ (0, v) ∘ q*``.

    Args:
        q: Quaternions ``(..., 4)`` (normalised here).
        v: Vectors ``(..., 3)``, broadcastable against ``q``'s batch.

    Returns:
        Rotated vectors ``(..., 3)``.
    """
    q = _normalize(check_shape("q", q, (4,)), "q")
    v = check_shape("v", v, (3,))
    w, u = q[..., :1], q[..., 1:]
    t = 2.0 * np.cross(u, v)
    return v + w * t + np.cross(u, t)


def quat_to_matrix(q: ArrayLike) -> FloatArray:
    """Rotation matrix of a quaternion (normalised first).

    ``R = I + 2 w [v]x + 2 [v]x^2`` with ``v = (x, y, z)``.

    Args:
        q: Quaternions ``(..., 4)`` in ``(w, x, y, z)`` order.

    Returns:
        Rotation matrices ``(..., 3, 3)``.
    """
    q = _normalize(check_shape("q", q, (4,)), "q")
    w, x, y, z = np.moveaxis(q, -1, 0)
    xx, yy, zz = x * x, y * y, z * z
    xy, xz, yz = x * y, x * z, y * z
    wx, wy, wz = w * x, w * y, w * z
    m = np.stack(
        (
            1.0 - 2.0 * (yy + zz),
            2.0 * (xy - wz),
            2.0 * (xz + wy),
            2.0 * (xy + wz),
            1.0 - 2.0 * (xx + zz),
            2.0 * (yz - wx),
            2.0 * (xz - wy),
            2.0 * (yz + wx),
            1.0 - 2.0 * (xx + yy),
        ),
        axis=-1,
    )
    return m.reshape(*q.shape[:-1], 3, 3)


def matrix_to_quat(R: ArrayLike) -> FloatArray:
    """Quaternion of a rotation matrix (Shepperd's method), canonical sign ``w >= 0``.

    Of the four candidates ``4 q_k q`` (``k`` = the largest of ``tr R, R00, R11, R22``),
    the best-conditioned one is normalised, so the result is exact near 180° too.

    Args:
        R: Rotation matrices ``(..., 3, 3)``.

    Returns:
        Unit quaternions ``(..., 4)`` with ``w >= 0``.
    """
    R = check_shape("R", R, (3, 3))
    m00, m01, m02 = R[..., 0, 0], R[..., 0, 1], R[..., 0, 2]
    m10, m11, m12 = R[..., 1, 0], R[..., 1, 1], R[..., 1, 2]
    m20, m21, m22 = R[..., 2, 0], R[..., 2, 1], R[..., 2, 2]
    tr = m00 + m11 + m22
    cands = np.stack(
        (
            np.stack((1.0 + tr, m21 - m12, m02 - m20, m10 - m01), axis=-1),
            np.stack((m21 - m12, 1.0 + m00 - m11 - m22, m01 + m10, m02 + m20), axis=-1),
            np.stack((m02 - m20, m01 + m10, 1.0 - m00 + m11 - m22, m12 + m21), axis=-1),
            np.stack((m10 - m01, m02 + m20, m12 + m21, 1.0 - m00 - m11 + m22), axis=-1),
        ),
        axis=-2,
    )
    k = np.argmax(np.stack((tr, m00, m11, m22), axis=-1), axis=-1)
    q = np.take_along_axis(cands, k[..., None, None], axis=-2)[..., 0, :]
    q = q / np.linalg.norm(q, axis=-1, keepdims=True)
    return np.where(q[..., :1] < 0.0, -q, q)


def axis_angle_to_matrix(aa: ArrayLike) -> FloatArray:
    """Rodrigues' formula: ``R = I + sin(t)/t K + (1 - cos t)/t^2 K^2``, ``K = [aa]x``.

    Series expansions are used below ``t = 1e-6`` rad.

    Args:
        aa: Rotation vectors ``(..., 3)`` (angle times unit axis).

    Returns:
        Rotation matrices ``(..., 3, 3)``.
    """
    aa = check_shape("aa", aa, (3,))
    t2 = np.sum(aa * aa, axis=-1)
    t = np.sqrt(t2)
    small = t < _SMALL_ANGLE
    ts = np.where(small, 1.0, t)
    a = np.where(small, 1.0 - t2 / 6.0, np.sin(ts) / ts)
    b = np.where(small, 0.5 - t2 / 24.0, (1.0 - np.cos(ts)) / (ts * ts))
    x, y, z = np.moveaxis(aa, -1, 0)
    zero = np.zeros_like(x)
    K = np.stack((zero, -z, y, z, zero, -x, -y, x, zero), axis=-1).reshape(*aa.shape[:-1], 3, 3)
    return np.eye(3) + a[..., None, None] * K + b[..., None, None] * (K @ K)


def axis_angle_to_quat(aa: ArrayLike) -> FloatArray:
    """Quaternion ``(cos(t/2), sin(t/2) aa/t)`` of a rotation vector, ``t = |aa|``.

    Args:
        aa: Rotation vectors ``(..., 3)``.

    Returns:
        Unit quaternions ``(..., 4)`` (``w >= 0`` for ``t <= pi``).
    """
    aa = check_shape("aa", aa, (3,))
    t2 = np.sum(aa * aa, axis=-1, keepdims=True)
    t = np.sqrt(t2)
    small = t < _SMALL_ANGLE
    ts = np.where(small, 1.0, t)
    s = np.where(small, 0.5 - t2 / 48.0, np.sin(0.5 * ts) / ts)
    return np.concatenate((np.cos(0.5 * t), s * aa), axis=-1)


def quat_to_axis_angle(q: ArrayLike) -> FloatArray:
    """Rotation vector of a quaternion, angle in ``[0, pi]``.

    With the canonical sign ``w >= 0``: ``t = 2 atan2(|v|, w)``, ``aa = t v / |v|``
    (``aa ≈ 2 v / w`` for ``|v| < 1e-9``).

    Args:
        q: Quaternions ``(..., 4)``; ``q`` and ``-q`` give the same result.

    Returns:
        Rotation vectors ``(..., 3)``.
    """
    q = quat_normalize(q)
    w, v = q[..., :1], q[..., 1:]
    s = np.linalg.norm(v, axis=-1, keepdims=True)
    small = s < 1e-9
    ss = np.where(small, 1.0, s)
    scale = np.where(small, 2.0 / np.maximum(w, _EPS), 2.0 * np.arctan2(ss, w) / ss)
    return scale * v


def matrix_to_axis_angle(R: ArrayLike) -> FloatArray:
    """Rotation vector of a rotation matrix (via :func:`matrix_to_quat`), angle in ``[0, pi]``.

    Args:
        R: Rotation matrices ``(..., 3, 3)``.

    Returns:
        Rotation vectors ``(..., 3)``.
    """
    return quat_to_axis_angle(matrix_to_quat(R))


def matrix_to_rot6d(R: ArrayLike) -> FloatArray:
    """6D representation: the first two columns ``[R[:, 0], R[:, 1]]``, flattened.

    Args:
        R: Rotation matrices ``(..., 3, 3)``.

    Returns:
        ``(..., 6)`` = ``[R00, R10, R20, R01, R11, R21]``.
    """
    R = check_shape("R", R, (3, 3))
    return R[..., :, :2].swapaxes(-1, -2).reshape(*R.shape[:-2], 6)


def rot6d_to_matrix(d6: ArrayLike) -> FloatArray:
    """Rotation matrix from 6D by Gram-Schmidt (Zhou et al., 2019).

    ``b1 = a1/|a1|``, ``b2 = (a2 - (b1·a2) b1)/|...|``, ``b3 = b1 × b2``, ``R = [b1 b2 b3]``
    (columns), where ``a1 = d6[0:3]`` and ``a2 = d6[3:6]``.

    Args:
        d6: 6D rotations ``(..., 6)``.

    Returns:
        Rotation matrices ``(..., 3, 3)``.

    Raises:
        ValueError: If a column is zero or the two columns are parallel.
    """
    d6 = check_shape("d6", d6, (6,))
    a1, a2 = d6[..., :3], d6[..., 3:]
    n1 = np.linalg.norm(a1, axis=-1, keepdims=True)
    if np.any(n1 < _EPS):
        raise ValueError("d6 has a zero first column")
    b1 = a1 / n1
    u2 = a2 - np.sum(b1 * a2, axis=-1, keepdims=True) * b1
    n2 = np.linalg.norm(u2, axis=-1, keepdims=True)
    if np.any(n2 < _EPS):
        raise ValueError("d6 has a zero second column or parallel columns")
    b2 = u2 / n2
    b3 = np.cross(b1, b2)
    return np.stack((b1, b2, b3), axis=-1)


def quat_to_rot6d(q: ArrayLike) -> FloatArray:
    """6D representation of quaternions ``(..., 4) -> (..., 6)``."""
    return matrix_to_rot6d(quat_to_matrix(q))


def rot6d_to_quat(d6: ArrayLike) -> FloatArray:
    """Quaternions (``w >= 0``) of 6D rotations ``(..., 6) -> (..., 4)``."""
    return matrix_to_quat(rot6d_to_matrix(d6))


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
