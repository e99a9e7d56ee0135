"""Goal-directed walks: procedural clips that turn towards a root target and walk to it.

The body prior is asked to bring its root to a target 0-1.5 m away in any direction, a new
one every 2-4 s (``BodyPrior-v0``). The default body clips walk straight ahead from rest
(:mod:`hoi_envs.motion.body_clips`); these clips instead chain 1-3 *segments*, each to a
target drawn as the body prior draws its root targets (distance, bearing relative to the
heading), so that a motion tracker trained on them performs exactly what the prior's goal
asks for: turning on the spot towards a target behind, curving towards one to the side,
walking, stopping, and sometimes reaching at table height at the end.

A segment's pelvis path (:func:`segment_path`): a turn on the spot by the part of the bearing
beyond :data:`TURN_WHILE_WALKING_RAD`, then a cubic Hermite curve from the pelvis (tangent:
the heading after the turn) to the target (tangent: the chord), travelled with a
minimum-jerk profile at the clip's mean speed, the heading along the curve's tangent. The
feet step on one gait rhythm over all segments (pauses between segments are stepping in
place), placed by :func:`~hoi_envs.motion.body_clips.gait`, so planted feet do not skate.
All draws come from one seeded generator per clip (:data:`WALK_SEED` + index): the set is
deterministic.
"""

from __future__ import annotations

from dataclasses import dataclass, replace
from typing import Final

import numpy as np

from hoi_envs.motion.body_clips import (
    WALK_DROP,
    add_reach,
    frame_times,
    locomotion_plan,
    plan_clip,
)
from hoi_envs.motion.clip import DEFAULT_FPS, MotionClip
from hoi_envs.motion.hand_clips import min_jerk
from hoi_envs.motion.rig import BodyRig

WALK_SEED: Final[int] = 9100
"""Seed of the first clip's generator (clip ``i`` uses ``WALK_SEED + i``)."""
N_WALK_CLIPS: Final[int] = 160
"""Clips in the library's ``walk`` group (about 1,000 s of motion, ~25 s to build)."""
SEGMENT_DISTANCE_M: Final[tuple[float, float]] = (0.4, 1.8)
"""Range of a segment's target distance (m): the body prior's root targets (0-1.5 m) with
room either side (targets closer than 0.4 m need no walk: the standing clips cover them)."""
WALK_SPEED_MS: Final[tuple[float, float]] = (0.5, 0.85)
"""Range of a clip's mean walking speed (m/s) over a segment's curve (ours: unhurried
indoor walking; at 0.5 m/s a 1.5 m target is reached in about 3 s of walking)."""
TURN_RATE_RADS: Final[tuple[float, float]] = (1.4, 2.4)
"""Range of a clip's rate (rad/s) of turning on the spot (a half turn in 1.3-2.2 s)."""
TURN_WHILE_WALKING_RAD: Final[float] = 0.7
"""Bearing (rad) a segment's curve takes up while walking; the rest is turned on the spot."""
GAIT_CYCLE_S: Final[tuple[float, float]] = (0.95, 1.15)
"""Range of the gait cycle (two steps, s), as the default walking clips."""
PAUSE_S: Final[tuple[float, float]] = (0.0, 0.8)
"""Range of the pause between segments (s; stepping in place)."""
REACH_SHARE: Final[float] = 0.4
"""Share of the clips that end with a reach at table height after the last segment."""


@dataclass(frozen=True)
class Segment:
    """One segment of a walk: where it goes and when.

    Attributes:
        target: ``(2,)`` the segment's pelvis target on the ground (world).
        t_start: Time (s) the turn (or, without one, the walk) starts.
        t_walk: Time (s) the walk along the curve starts.
        t_end: Time (s) the pelvis arrives.
    """

    target: np.ndarray
    t_start: float
    t_walk: float
    t_end: float


def _forward(yaw: float) -> np.ndarray:
    return np.array([np.sin(yaw), -np.cos(yaw)])


def _yaw_of(direction: np.ndarray) -> float:
    """The heading whose forward vector ``(sin yaw, -cos yaw)`` points along ``direction``."""
    return float(np.arctan2(direction[0], -direction[1]))


def _wrap(angle: float) -> float:
    return float((angle + np.pi) % (2 * np.pi) - np.pi)


def segment_path(
    times: np.ndarray,
    xy: np.ndarray,
    yaw: np.ndarray,
    t0: float,
    target: np.ndarray,
    speed: float,
    turn_rate: float,
) -> Segment:
    """Write one segment into the pelvis path ``xy``/``yaw`` from ``t0`` on (in place).

    Frames from ``t0`` take the segment's pose; frames after its end hold the arrival pose
    (a later segment overwrites them).

    Args:
        times: ``(T,)`` seconds.
        xy: ``(T, 2)`` pelvis ground path (written from ``t0``).
        yaw: ``(T,)`` heading (written from ``t0``; continuous, not wrapped).
        t0: Start time (s); the pose at the frame before ``t0`` is the start.
        target: ``(2,)`` ground target.
        speed: Mean speed (m/s) along the curve.
        turn_rate: Rate of the turn on the spot (rad/s).

    Returns:
        The segment's times.
    """
    k = int(np.searchsorted(times, t0))
    p0, yaw0 = xy[max(k - 1, 0)].copy(), float(yaw[max(k - 1, 0)])
    chord = np.asarray(target, float) - p0
    bearing = _wrap(_yaw_of(chord) - yaw0)
    spot = bearing - float(np.clip(bearing, -TURN_WHILE_WALKING_RAD, TURN_WHILE_WALKING_RAD))
    t_turn = abs(spot) / turn_rate
    t_turn = max(t_turn, 0.5) if abs(spot) > 1e-6 else 0.0
    yaw1 = yaw0 + spot
    dist = float(np.linalg.norm(chord))
    # Hermite curve p0 -> target, tangents the heading after the turn and the chord.
    m0, m1 = dist * _forward(yaw1), chord
    t_walk = t0 + t_turn
    t_end = t_walk + dist / speed + 0.6  # min-jerk: peak speed 1.9x the mean; ramps
    sel = times >= t0
    u_turn = min_jerk((times[sel] - t0) / t_turn) if t_turn > 0 else np.ones(sel.sum())
    s = min_jerk((times[sel] - t_walk) / (t_end - t_walk))[:, None]
    h00, h10 = 2 * s**3 - 3 * s**2 + 1, s**3 - 2 * s**2 + s
    h01, h11 = -2 * s**3 + 3 * s**2, s**3 - s**2
    xy[sel] = h00 * p0 + h10 * m0 + h01 * target + h11 * m1
    d00, d10, d01, d11 = 6 * s**2 - 6 * s, 3 * s**2 - 4 * s + 1, 6 * s - 6 * s**2, 3 * s**2 - 2 * s
    tangent = d00 * p0 + d10 * m0 + d01 * target + d11 * m1
    curve_yaw = np.array([_yaw_of(t) for t in tangent])
    # Unwrap around the turned heading (the tangent starts along it).
    curve_yaw = yaw1 + np.array([_wrap(a - yaw1) for a in curve_yaw])
    walking = times[sel] >= t_walk
    yaw[sel] = np.where(walking, curve_yaw, yaw0 + spot * u_turn)
    # After arrival hold the final heading (the tangent of a stopped curve is the chord's).
    return Segment(np.asarray(target, float).copy(), t0, t_walk, t_end)


def walk_plan(rig: BodyRig, rng: np.random.Generator, fps: float = DEFAULT_FPS):
    """A random goal-directed walk: its plan and its segments (see the module docstring)."""
    n_seg = int(rng.integers(1, 4))
    speed = rng.uniform(*WALK_SPEED_MS)
    turn_rate = rng.uniform(*TURN_RATE_RADS)
    # Generous length first; trimmed after the last segment's end is known.
    horizon = 1.0 + n_seg * (2.5 + SEGMENT_DISTANCE_M[1] / speed + PAUSE_S[1]) + 4.0
    times = frame_times(horizon, fps)
    n = times.shape[0]
    xy, yaw = np.zeros((n, 2)), np.full(n, rng.uniform(-np.pi, np.pi))
    t = rng.uniform(0.3, 1.0)
    t_first = t
    segments = []
    for _ in range(n_seg):
        p = xy[max(int(np.searchsorted(times, t)) - 1, 0)]
        heading = float(yaw[max(int(np.searchsorted(times, t)) - 1, 0)])
        dist = rng.uniform(*SEGMENT_DISTANCE_M)
        ang = heading + rng.uniform(-np.pi, np.pi)
        seg = segment_path(times, xy, yaw, t, p + dist * _forward(ang), speed, turn_rate)
        segments.append(seg)
        t = seg.t_end + rng.uniform(*PAUSE_S)
    t_stop = segments[-1].t_end
    reach = rng.random() < REACH_SHARE
    end = t_stop + (3.2 if reach else rng.uniform(1.0, 2.0))
    keep = times <= end
    times, xy, yaw = times[keep], xy[keep], yaw[keep]
    cycle = rng.uniform(*GAIT_CYCLE_S)
    plan = locomotion_plan(rig, rng, times, xy, yaw, t_first, t_stop, cycle,
                           rng.uniform(0.06, 0.09), WALK_DROP)  # fmt: skip
    if reach:
        t0 = t_stop + cycle + 0.2
        add_reach(plan, rng, t0, t0 + rng.uniform(0.8, 1.1), rng.uniform(0.4, 0.8), 0.9)
    return plan, segments


def generate_walk_clips(n: int = N_WALK_CLIPS, fps: float = DEFAULT_FPS) -> list[MotionClip]:
    """The library's ``walk`` group: ``n`` goal-directed walks (deterministic)."""
    rig = BodyRig()
    clips = []
    for i in range(n):
        plan, segments = walk_plan(rig, np.random.default_rng(WALK_SEED + i), fps)
        what = f"goal-directed walk, {len(segments)} segment{'s' * (len(segments) > 1)}"
        clip = plan_clip(rig, plan, f"walk_goal_{i:03d}", what, fps)
        clips.append(replace(clip, source=f"procedural: {what} (hoi_envs.motion.walk_clips)"))
    return clips
