"""Conversions between quaternions, rotation matrices, rotation vectors and 6D rotations.

See :mod:`hoi_envs.util.rotations` for the conventions.
"""

from __future__ import annotations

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
