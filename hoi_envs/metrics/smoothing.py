"""Gaussian smoothing of output motion (paper section 5.2 and appendix D).

The paper applies Gaussian smoothing to the generated motion as post-processing and reports
metrics with and without it, without giving the kernel width. Positions are smoothed per
coordinate; rotations are smoothed as unit quaternions made sign-continuous first (``q`` and
``-q`` are the same rotation; averaging across a sign flip would cancel them) and
renormalised after (normalised linear blending, accurate for the small angular spread
within a kernel).
"""

from __future__ import annotations

from typing import Final

import numpy as np
from scipy.ndimage import gaussian_filter1d
from scipy.spatial.transform import Rotation

from hoi_envs.metrics._validation import as_array, check_last_dim, check_non_negative

DEFAULT_SIGMA_FRAMES: Final[float] = 2.0
"""Kernel standard deviation (frames). Not given by the paper; 2 frames at 30 fps (67 ms)
removes frame-to-frame jitter (half-power cut-off ``sqrt(ln 2) * fps / (2 pi sigma)``, about
2 Hz at 30 fps) while keeping reach and grasp motions, which last several tenths of a
second. Scale it with the frame rate (4 frames at 60 fps)."""


def gaussian_smooth(
    sequence: np.ndarray, sigma_frames: float = DEFAULT_SIGMA_FRAMES, mode: str = "nearest"
) -> np.ndarray:
    """Gaussian filter along time (axis 0) of a ``(T, ...)`` sequence.

    NOTE: ``mode="nearest"`` extends the end frames, so a constant stays constant and the
    first / last poses are not pulled toward zero (``"constant"`` would).

    Args:
        sequence: ``(T, ...)`` values, e.g. ``(T, J, 3)`` joint positions.
        sigma_frames: Kernel standard deviation in frames (0 returns a copy).
        mode: Boundary mode of :func:`scipy.ndimage.gaussian_filter1d`.

    Returns:
        The smoothed sequence, same shape.
    """
    seq = as_array(sequence, "sequence", shape="(T, ...)", ndims=tuple(range(1, 8)))
    sigma = check_non_negative(sigma_frames, "sigma_frames")
    if sigma == 0.0:
        return seq.copy()
    return gaussian_filter1d(seq, sigma, axis=0, mode=mode)


def make_sign_continuous(quaternions: np.ndarray) -> np.ndarray:
    """Flips quaternions so that consecutive ones have a non-negative dot product.

    Args:
        quaternions: ``(T, ..., 4)`` unit quaternions (any component order).

    Returns:
        The sign-continuous copy.
    """
    q = np.array(quaternions, dtype=np.float64)
    for t in range(1, len(q)):
        flip = np.sum(q[t] * q[t - 1], axis=-1) < 0.0
        q[t][flip] *= -1.0
    return q


def smooth_quaternions(
    quaternions: np.ndarray, sigma_frames: float = DEFAULT_SIGMA_FRAMES
) -> np.ndarray:
    """Smooths ``(T, ..., 4)`` unit quaternions (either component order) over time.

    Returns:
        ``(T, ..., 4)`` unit quaternions, sign-continuous.
    """
    q = as_array(quaternions, "quaternions", shape="(T, ..., 4)", ndims=tuple(range(2, 8)))
    check_last_dim(q, "quaternions", 4, shape="(T, ..., 4)")
    norms = np.linalg.norm(q, axis=-1, keepdims=True)
    if np.any(norms < 1e-9):
        raise ValueError("quaternions must be non-zero (unit) quaternions")
    q = gaussian_smooth(make_sign_continuous(q / norms), sigma_frames)
    return q / np.linalg.norm(q, axis=-1, keepdims=True)


def smooth_axis_angle(
    rotvecs: np.ndarray, sigma_frames: float = DEFAULT_SIGMA_FRAMES
) -> np.ndarray:
    """Smooths ``(T, ..., 3)`` axis-angle rotations (SMPL-X pose parameters) over time.

    The rotations go through sign-continuous quaternions, so the wrap of axis-angle at pi
    (``pi * n`` and ``-pi * n`` are the same rotation) is handled.

    Returns:
        ``(T, ..., 3)`` axis-angle rotations with angles in ``[0, pi]``.
    """
    r = as_array(rotvecs, "rotvecs", shape="(T, ..., 3)", ndims=tuple(range(2, 8)))
    check_last_dim(r, "rotvecs", 3, shape="(T, ..., 3)")
    q = Rotation.from_rotvec(r.reshape(-1, 3)).as_quat().reshape(*r.shape[:-1], 4)
    q = smooth_quaternions(q, sigma_frames)
    return Rotation.from_quat(q.reshape(-1, 4)).as_rotvec().reshape(r.shape)
