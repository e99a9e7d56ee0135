"""Trajectory targets reached (TTR), paper section 5.2.2 / appendix C.1.

The manipulation task shows the agent one target of a trajectory at a time. A target is
*reached* when the wrist comes within :data:`TARGET_RADIUS` of it no later than
:data:`TARGET_WINDOW_S` after the target was activated; otherwise it is a failure. Either
way the next target is activated (in the sequential protocol: on the frame after the
target was reached, or on the frame after its window closed).

``TTR = N_reached / N_given``: the share of the trajectory's targets reached. Every target
the trajectory gives counts, so a target the episode never activated (it ended first, or
the agent never got past an earlier target) and a target whose window the track cuts short
count as not reached, as a missed one does.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Final

import numpy as np

from hoi_envs.metrics._validation import as_array, check_last_dim, check_positive

TARGET_RADIUS: Final[float] = 0.12
"""Wrist-to-target distance (m) at which a target counts as reached (paper: 12 cm)."""

TARGET_WINDOW_S: Final[float] = 0.2
"""Time (s) after activation within which a target must be reached (paper: 0.2 s)."""

NOT_EVALUATED: Final[int] = -1
"""Status of a target the track ended before deciding, or never activated (not reached)."""


@dataclass(frozen=True)
class TargetsReached:
    """Result of :func:`targets_reached`.

    Attributes:
        ttr: ``n_success / n_targets``.
        n_success: Targets reached in time.
        n_targets: Targets the trajectory gave (all of ``targets``).
        status: ``(n,)`` per target: 1 reached, 0 missed after a full window,
            :data:`NOT_EVALUATED` never activated or cut short by the end of the track.
        activation_frames: ``(n,)`` frame each target was activated (-1 if never).
    """

    ttr: float
    n_success: int
    n_targets: int
    status: np.ndarray
    activation_frames: np.ndarray


def targets_reached(
    wrist: np.ndarray,
    targets: np.ndarray,
    fps: float,
    start_frames: np.ndarray | None = None,
    radius: float = TARGET_RADIUS,
    window_s: float = TARGET_WINDOW_S,
) -> TargetsReached:
    """Trajectory targets reached for a wrist track.

    A target activated on frame ``a`` is reached if ``||wrist_t - target|| <= radius`` for
    some frame ``t`` with ``a <= t <= a + W``, ``W = floor(window_s * fps)`` frames.

    Args:
        wrist: ``(T, 3)`` wrist positions at ``fps``.
        targets: ``(n, 3)`` target positions in activation order.
        fps: Frame rate (Hz).
        start_frames: Optional ``(n,)`` activation frame of every target (as logged by the
            env; -1 for a target the env never activated). Without it the sequential
            protocol is replayed: target 0 on frame 0 and each next one on the frame after
            the previous one was reached or missed.
        radius: Reach distance (m).
        window_s: Reach time window (s).

    Returns:
        The :class:`TargetsReached`. Targets whose window the track cuts short without a
        reach, and targets never activated, are not reached.

    Raises:
        ValueError: On malformed arrays, an empty ``targets``, non-positive
            fps/radius/window or start frames that are not ``(n,)`` integers >= -1.
    """
    w = as_array(wrist, "wrist", shape="(T, 3)", ndims=(2,))
    check_last_dim(w, "wrist", 3, shape="(T, 3)")
    tg = as_array(targets, "targets", shape="(n, 3)", ndims=(2,))
    check_last_dim(tg, "targets", 3, shape="(n, 3)")
    fps = check_positive(fps, "fps")
    radius = check_positive(radius, "radius")
    window = int(np.floor(check_positive(window_s, "window_s") * fps + 1e-9))
    n_frames, n = len(w), len(tg)
    if start_frames is not None:
        starts = np.asarray(start_frames)
        if (
            starts.shape != (n,)
            or not np.issubdtype(starts.dtype, np.integer)
            or (n and starts.min() < -1)
        ):
            raise ValueError(
                f"start_frames must be ({n},) integers >= -1 (-1: never activated), got "
                f"{starts.shape} {starts.dtype}"
            )

    status = np.full(n, NOT_EVALUATED, dtype=np.int64)
    activation = np.full(n, -1, dtype=np.int64)
    a = 0
    for k in range(n):
        if start_frames is not None:
            a = int(starts[k])
            if a < 0:
                continue
        if a >= n_frames:
            if start_frames is None:
                break
            continue
        activation[k] = a
        end = min(a + window, n_frames - 1)
        dist = np.linalg.norm(w[a : end + 1] - tg[k], axis=1)
        hit = np.flatnonzero(dist <= radius)
        if hit.size:
            status[k] = 1
            a = a + int(hit[0]) + 1
        elif a + window <= n_frames - 1:
            status[k] = 0
            a = a + window + 1
        elif start_frames is None:
            break
    n_success = int(np.sum(status == 1))
    return TargetsReached(n_success / n, n_success, n, status, activation)
