"""Scalar-cheap helpers of the environments' per-step path (one state, no shape checks).

The per-step features themselves are gathered and rotated in one batched product
(:mod:`hoi_envs.envs.frame`, :mod:`hoi_envs.envs.step_features`); the helpers here equal
their reference functions within floating-point rounding (tests compare them at 1e-10),
and the reference functions stay the definition and serve batched callers (demo clips).
"""

from __future__ import annotations

import math

import numpy as np

from hoi_envs.util.rotations import FloatArray

__all__ = ["heading_frame", "rotation_angles"]

_EPS = 1e-12  # as heading_matrix: heading undefined below this horizontal x-axis length


def heading_frame(x: float, y: float) -> FloatArray:
    """``H = Rz(yaw)`` of a pelvis rotation ``R`` with ``(x, y) = (R[0, 0], R[1, 0])``.

    As :func:`heading_matrix`.
    """
    n = math.sqrt(x * x + y * y)
    if n < _EPS:
        c, s = 1.0, 0.0
    else:
        c, s = x / n, y / n
    return np.array(((c, -s, 0.0), (s, c, 0.0), (0.0, 0.0, 1.0)))


_ANGLE_ENTRIES = np.array([1, 2, 5, 3, 6, 7, 0, 4, 8])
"""Flat entries of a 3x3 matrix: above the diagonal, their mirror images, the diagonal."""


def rotation_angles(m: FloatArray) -> FloatArray:
    """Angles ``(N,)`` of rotation matrices ``(N, 3, 3)``; as :func:`geodesic_angle`.

    ``atan2(|vee(R - R^T)| , tr R - 1)``: the off-diagonal differences and the trace from
    one gather of the entries.
    """
    g = m.reshape(-1, 9).take(_ANGLE_ENTRIES, axis=1)
    a = g[:, :3] - g[:, 3:6]
    a *= a
    # NOTE: sums of 3 columns as two adds: numpy's row reductions cost more per row.
    tr = g[:, 6] + g[:, 7]
    tr += g[:, 8]
    tr -= 1.0
    vee2 = a[:, 0] + a[:, 1]
    vee2 += a[:, 2]
    return np.arctan2(np.sqrt(vee2), tr)
