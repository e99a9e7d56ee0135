"""Ground distance (GD) and foot skating (FS), paper section 5.2.2 and appendix C.1.

Both metrics look at the lowest point of the body ("the lowest SMPL-X vertex"). Inputs are
either whole point clouds per frame, ``(T, N, 3)``, from which the lowest point is taken,
or an already extracted per-frame track. The up axis is world ``z`` (MuJoCo's convention)
and the ground is the plane ``z = ground_z``.
"""

from __future__ import annotations

from dataclasses import asdict, dataclass
from typing import Final

import numpy as np

from hoi_envs.metrics._validation import (
    as_array,
    check_last_dim,
    check_non_negative,
    check_positive,
)

FOOT_SKATING_VELOCITY: Final[float] = 0.1
"""Horizontal speed (m/s) above which a foot point in ground contact counts as skating.

The paper cites a threshold velocity without giving its value. 0.1 m/s (10 cm/s) is the
usual choice of kinematic-synthesis evaluations that report foot skating: a planted foot
moves well below it even with mocap jitter (1 mm/frame at 30 fps is 0.03 m/s), while a
visible slide of a few centimetres per second-fraction exceeds it."""

FOOT_CONTACT_HEIGHT: Final[float] = 0.05
"""Height (m) above the ground below which the lowest foot point is in ground contact.

5 cm, the contact height commonly paired with the velocity threshold above. It must exceed
the resting height of the lowest surface point of a planted foot (a few millimetres for
sampled collision geometry) and stay below the height of a foot in swing."""


@dataclass(frozen=True)
class GroundDistance:
    """Ground distance of a sequence, in metres.

    Attributes:
        gd: ``mean_i |z_i|``, the mean distance of the lowest point from the ground.
        floating: ``mean_i max(z_i, 0)``, the floating part (averaged over all frames).
        penetration: ``mean_i max(-z_i, 0)``, the penetration part (all frames).
        floating_frames: Fraction of frames with ``z_i > 0``.
        penetrating_frames: Fraction of frames with ``z_i < 0``.
    """

    gd: float
    floating: float
    penetration: float
    floating_frames: float
    penetrating_frames: float

    def as_dict(self) -> dict[str, float]:
        """Returns the fields as a plain dict (for JSON)."""
        return asdict(self)


def lowest_heights(points: np.ndarray, ground_z: float = 0.0) -> np.ndarray:
    """Height of the lowest point of every frame above the ground plane.

    Args:
        points: ``(T, N, 3)`` world points per frame.
        ground_z: Height of the ground plane (m).

    Returns:
        ``(T,)`` array ``z_i = min_z(V_i) - ground_z``.

    Raises:
        ValueError: If ``points`` is not a non-empty ``(T, N, 3)`` array.
    """
    pts = as_array(points, "points", shape="(T, N, 3)", ndims=(3,))
    check_last_dim(pts, "points", 3, shape="(T, N, 3)")
    return pts[..., 2].min(axis=1) - float(ground_z)


def ground_distance(heights_or_points: np.ndarray, ground_z: float = 0.0) -> GroundDistance:
    """Ground distance GD of a motion (paper appendix C.1).

    With ``z_i`` the height of the lowest vertex of frame ``i`` over ``T`` frames:

    ``floating = (1/T) sum_i max(z_i, 0)``, ``penetration = (1/T) sum_i max(-z_i, 0)`` and
    ``GD = floating + penetration = (1/T) sum_i |z_i|``.

    The paper's own formula is lost from our copy; its text combines "the average floating
    height" and "the average ground penetration depth". We normalise both parts by all
    ``T`` frames (not by the number of floating / penetrating frames) so that the two parts
    add up exactly to GD and a motion that floats in only a few frames is not rated as badly
    as one that floats throughout. The per-part frame fractions are returned as well, so
    the conditional means are ``floating / floating_frames`` when needed.

    Args:
        heights_or_points: Either ``(T,)`` lowest heights per frame (absolute world z), or
            ``(T, N, 3)`` points per frame from which the lowest is taken.
        ground_z: Height of the ground plane (m).

    Returns:
        The :class:`GroundDistance` in metres.

    Raises:
        ValueError: If the input is empty or not ``(T,)`` / ``(T, N, 3)``.
    """
    arr = as_array(heights_or_points, "heights_or_points", shape="(T,) or (T, N, 3)", ndims=(1, 3))
    if arr.ndim == 3:
        z = lowest_heights(arr, ground_z)
    else:
        z = arr - float(ground_z)
    floating = float(np.maximum(z, 0.0).mean())
    penetration = float(np.maximum(-z, 0.0).mean())
    return GroundDistance(
        gd=floating + penetration,
        floating=floating,
        penetration=penetration,
        floating_frames=float(np.mean(z > 0.0)),
        penetrating_frames=float(np.mean(z < 0.0)),
    )


def lowest_point_track(points: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Per frame, the lowest point and its displacement to the next frame.

    NOTE: the lowest vertex changes from frame to frame (heel, then toe). Differencing the
    *track of lowest points* would turn that switch into a spurious jump, so the velocity
    of frame ``t`` is taken on the same vertex ``k_t = argmin_z(V_t)`` between ``t`` and
    ``t + 1``.

    Args:
        points: ``(T, N, 3)`` foot points per frame, ``T >= 2``.

    Returns:
        ``(lowest, step)``: ``(T - 1, 3)`` lowest points of frames ``0 .. T-2`` and their
        ``(T - 1, 3)`` displacement to the next frame.

    Raises:
        ValueError: If ``points`` is not ``(T, N, 3)`` with ``T >= 2``.
    """
    pts = as_array(points, "points", shape="(T, N, 3)", ndims=(3,))
    check_last_dim(pts, "points", 3, shape="(T, N, 3)")
    if pts.shape[0] < 2:
        raise ValueError(f"points needs at least 2 frames for a velocity, got shape {pts.shape}")
    k = pts[:-1, :, 2].argmin(axis=1)
    t = np.arange(pts.shape[0] - 1)
    lowest = pts[t, k]
    return lowest, pts[t + 1, k] - lowest


def foot_skating(
    foot: np.ndarray,
    fps: float,
    velocity_threshold: float = FOOT_SKATING_VELOCITY,
    contact_height: float = FOOT_CONTACT_HEIGHT,
    ground_z: float = 0.0,
) -> float:
    """Foot skating FS: fraction of frames in which the lowest foot point slides.

    Frame ``t`` (of the ``T - 1`` frames that have a successor) skates when the lowest foot
    point is in ground contact, ``z_t - ground_z < contact_height``, and its horizontal
    speed ``||(p_{t+1} - p_t)_{xy}|| * fps`` exceeds ``velocity_threshold``. Vertical
    motion does not count: lifting a foot is not skating.

    Args:
        foot: ``(T, N, 3)`` points of both feet per frame (the lowest is used, see
            :func:`lowest_point_track`), or a ``(T, 3)`` track of the lowest foot point.
        fps: Frame rate of the sequence (Hz).
        velocity_threshold: Skating speed threshold (m/s).
        contact_height: Ground-contact height threshold (m).
        ground_z: Height of the ground plane (m).

    Returns:
        FS as a fraction in ``[0, 1]`` (multiply by 100 for the paper's percentage).

    Raises:
        ValueError: On wrong shapes, fewer than 2 frames or non-positive thresholds.
    """
    arr = as_array(foot, "foot", shape="(T, N, 3) or (T, 3)", ndims=(2, 3))
    check_last_dim(arr, "foot", 3, shape="(T, N, 3) or (T, 3)")
    fps = check_positive(fps, "fps")
    velocity_threshold = check_non_negative(velocity_threshold, "velocity_threshold")
    contact_height = check_positive(contact_height, "contact_height")
    if arr.shape[0] < 2:
        raise ValueError(f"foot needs at least 2 frames for a velocity, got shape {arr.shape}")
    if arr.ndim == 3:
        lowest, step = lowest_point_track(arr)
    else:
        lowest, step = arr[:-1], np.diff(arr, axis=0)
    speed = np.linalg.norm(step[:, :2], axis=1) * fps
    in_contact = lowest[:, 2] - float(ground_z) < contact_height
    return float(np.mean(in_contact & (speed > velocity_threshold)))
