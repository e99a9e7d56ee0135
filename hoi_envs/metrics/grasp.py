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


# --------------------------------------------------------------------------- simulated grasps
# The figures of a physics rollout, decided from the simulated track itself: the env's
# per-step grasp status, a rollout's summary, the hand-object report, the synthesis output
# and the evaluation protocol all call these, so they agree on every episode.

CARRY_HEIGHT: Final[float] = 0.10
"""Height (m) above its start at which a held object counts as *carried*.

Ours, for figures from grasped starts: there a hand held still raises the object by 2-7 cm
as hand and arm settle under their PD targets (measured on the four default objects), enough
for the 1 cm lift of a grasp success, and random actions fling it up to 8 cm without
holding it; 10 cm with hand contact is a lift neither does."""


def held_off_table(
    object_z: float, object_z0: float, hand_touches: bool, on_support: bool = False
) -> bool:
    """Whether the object is lifted off its support with the hand on it.

    Lifted: its centre more than :data:`SUPPORT_TOLERANCE` above its starting height and
    touching no support (an object tipped onto an edge raises its centre but still rests
    on the table).

    Args:
        object_z: Height of the object's centre (m).
        object_z0: Its height at the start of the episode (m).
        hand_touches: Whether any hand body touches the object.
        on_support: Whether the object touches the table or the floor.
    """
    return bool(hand_touches and not on_support and object_z - object_z0 > SUPPORT_TOLERANCE)


def hold_frames(fps: float, hold_s: float = GRASP_HOLD_S) -> int:
    """Consecutive frames a held object must last: ``ceil(hold_s * fps) + 1``.

    The same count as :func:`grasp_success_from_track` (``hold_s`` spans that many frames).
    """
    return int(np.ceil(check_positive(hold_s, "hold_s") * check_positive(fps, "fps") - 1e-9)) + 1


def longest_run(mask: np.ndarray) -> int:
    """Length of the longest stretch of consecutive ``True`` in ``mask`` (0 when none)."""
    m = np.asarray(mask, dtype=bool).ravel()
    if not m.any():
        return 0
    edges = np.flatnonzero(np.diff(np.r_[0, m.astype(np.int8), 0]))
    return int(np.max(edges[1::2] - edges[::2]))


def _bool_track(track: np.ndarray, name: str, n: int) -> np.ndarray:
    out = np.asarray(track, dtype=bool)
    if out.shape != (n,):
        raise ValueError(f"{name} must be a ({n},) track beside object_z, got {out.shape}")
    return out


def _z_track(object_z: np.ndarray) -> np.ndarray:
    z = as_array(object_z, "object_z", shape="(T,)", ndims=(1,))
    if not len(z):
        raise ValueError("object_z must be a non-empty (T,) track")
    return z


def held_frames_mask(
    object_z: np.ndarray, hand_contact: np.ndarray, on_support: np.ndarray | None = None
) -> np.ndarray:
    """``(T,)`` frames in which the object is held off its support (:func:`held_off_table`).

    Args:
        object_z: ``(T,)`` heights of the object's centre; frame 0 is its start.
        hand_contact: ``(T,)`` whether any hand body touches the object.
        on_support: ``(T,)`` whether the object touches the table or the floor (None:
            unknown, decided by height alone).
    """
    z = _z_track(object_z)
    held = _bool_track(hand_contact, "hand_contact", len(z)) & (z - z[0] > SUPPORT_TOLERANCE)
    if on_support is not None:
        held &= ~_bool_track(on_support, "on_support", len(z))
    return held


def held_grasp_success(
    object_z: np.ndarray,
    hand_contact: np.ndarray,
    fps: float,
    hold_s: float = GRASP_HOLD_S,
    on_support: np.ndarray | None = None,
) -> bool:
    """Grasp success of a simulated episode (paper 5.2.2).

    The object was lifted off the table and held for ``hold_s`` without dropping: some
    :func:`hold_frames` consecutive frames of :func:`held_frames_mask`.
    """
    held = held_frames_mask(object_z, hand_contact, on_support)
    return longest_run(held) >= hold_frames(fps, hold_s)


def carried_seconds(
    object_z: np.ndarray, hand_contact: np.ndarray, fps: float, height: float = CARRY_HEIGHT
) -> float:
    """Longest stretch (s) in which the object was ``height`` above its start, in hand."""
    z = _z_track(object_z)
    contact = _bool_track(hand_contact, "hand_contact", len(z))
    return longest_run(contact & (z - z[0] > height)) / check_positive(fps, "fps")
