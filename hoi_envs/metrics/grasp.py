"""Grasp success from a simulated object track, paper section 5.2.2 / appendix C.1.

"A grasp is a success when the object is held for at least 0.5 s in the physics simulation
without dropping (to the ground or table)." The simulation protocol (for the baselines:
initialise the humanoid and object in the last generated frame, without the table, and hold
the pose with PD control; for our policy: the lift after the approach) is run by the env;
this module only decides from the recorded track.

Inputs are heights of the object's **lowest point** (or a reference point plus the
distance from it down to the lowest point): the object has dropped once its lowest point
comes within :data:`SUPPORT_TOLERANCE` of a support surface (the table top when a table is
present, else the ground).
"""

from __future__ import annotations

from typing import Final

import numpy as np

from hoi_envs.metrics._validation import as_array, check_non_negative, check_positive

GRASP_HOLD_S: Final[float] = 0.5
"""Time (s) the object must stay held (paper: 0.5 s)."""

SUPPORT_TOLERANCE: Final[float] = 0.01
"""Gap (m) between the object's lowest point and a support below which the object counts as
resting on it: 1 cm, above contact jitter of a resting object (mm) and far below the lift
height of a held one."""


def grasp_success_from_track(
    object_track: np.ndarray,
    fps: float,
    table_height: float | None = None,
    ground_z: float = 0.0,
    hold_s: float = GRASP_HOLD_S,
    lowest_offset: float = 0.0,
    tolerance: float = SUPPORT_TOLERANCE,
) -> bool:
    """Whether the object stayed off every support for the first ``hold_s`` of the track.

    The track starts when the hold starts (after the lift, or at the initialised frame).
    Success iff the track spans ``hold_s`` (``ceil(hold_s * fps) + 1`` frames) and in each of
    those frames ``lowest_z > support + tolerance``, where ``support`` is ``table_height``
    if given (an object below the table top has fallen past it) else ``ground_z``.

    Args:
        object_track: ``(T,)`` lowest-point heights, or ``(T, 3)`` positions of a reference
            point (its z minus ``lowest_offset`` is the lowest point's height).
        fps: Frame rate of the track (Hz).
        table_height: Height of the table top (m), or None without a table.
        ground_z: Height of the ground (m).
        hold_s: Required hold time (s).
        lowest_offset: Distance (m) from the reference point down to the object's lowest
            point (e.g. half the object height for its centre); used for both shapes.
        tolerance: See :data:`SUPPORT_TOLERANCE`.

    Returns:
        True if the grasp held.

    Raises:
        ValueError: On a malformed track, or one shorter than the hold window (the
            decision would be undefined).
    """
    track = as_array(object_track, "object_track", shape="(T,) or (T, 3)", ndims=(1, 2))
    if track.ndim == 2:
        if track.shape[1] != 3:
            raise ValueError(f"object_track must have shape (T,) or (T, 3), got {track.shape}")
        track = track[:, 2]
    fps = check_positive(fps, "fps")
    hold_s = check_positive(hold_s, "hold_s")
    tolerance = check_non_negative(tolerance, "tolerance")
    needed = int(np.ceil(hold_s * fps - 1e-9)) + 1
    if len(track) < needed:
        raise ValueError(
            f"object_track has {len(track)} frames; {hold_s} s at {fps} fps needs {needed}"
        )
    lowest = track[:needed] - float(lowest_offset)
    support = float(ground_z) if table_height is None else float(table_height)
    return bool(np.all(lowest > support + tolerance))
