"""Walking figures of a body track: root targets reached, heading at arrival, steps per metre.

The body prior's env (``BodyPrior-v0``) gives a root target ``t_b`` that it resamples every
2-4 s; a *target window* is a run of steps pursuing the same root target. These functions
score each window and the feet of a whole track (all horizontal quantities in the world
``xy`` plane, ``z`` up, the ground at ``z = 0``):

* :func:`window_reaches`: per window whose root target starts
  :data:`ROOT_REACH_DISTANCE_M` away, whether the root (pelvis) came within
  :data:`ROOT_REACH_RADIUS_M` of it within :data:`ROOT_REACH_WINDOW_S`, when, and the heading
  error at that moment (:func:`heading_error_deg`); :func:`reach_summary` pools windows;
* :func:`track_walking` all of a :class:`BodyTrack`'s figures, :func:`walking_summary` and
  :func:`feet_summary` those of many tracks pooled;
* :func:`lift_offs`: how often a foot leaves the ground (:data:`FOOT_LIFT_HEIGHT_M`,
  :data:`FOOT_PLANT_HEIGHT_M`, :data:`FOOT_PLANT_MIN_S`), :func:`horizontal_travel` the
  root's path length and :func:`steps_per_metre` the two together.

Foot skating is :func:`hoi_envs.metrics.ground.foot_skating` (the paper's FS).

Track convention: ``root`` holds ``n + 1`` states and ``targets`` the ``n`` steps between
them; step ``i`` pursues ``targets[i]`` from state ``i`` to state ``i + 1`` (state 0 is the
episode's start), as ``info["root_target"]`` of ``BodyPrior-v0`` is the target the step's
action pursued.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass
from typing import Final

import numpy as np

from hoi_envs.metrics._validation import as_array, check_last_dim, check_positive
from hoi_envs.metrics.ground import foot_skating, lowest_heights
from hoi_envs.task.features.prior import root_heading

ROOT_REACH_RADIUS_M: Final[float] = 0.25
"""Horizontal root-to-target distance (m) at which a root target counts as reached (ours:
about a foot length, well inside the 0.6 m of the nearest scored target)."""

ROOT_REACH_WINDOW_S: Final[float] = 4.0
"""Time (s) from the window's start within which the target must be reached (ours: the
env's longest target period, ``TARGET_PERIOD_S[1]``; windows last 2-4 s, so in practice the
target must be reached before it is resampled)."""

ROOT_REACH_DISTANCE_M: Final[tuple[float, float]] = (0.6, 1.5)
"""Range (m) of the horizontal target distance at a window's start for the window to be
scored (ours): nearer targets are reached by leaning or a shuffle, not by walking; 1.5 m is
the env's farthest target (``TARGET_ROOT_RANGE[1]``)."""

FOOT_LIFT_HEIGHT_M: Final[float] = 0.03
"""Height (m) above the ground of a foot's lowest point above which the foot is lifted (ours).

A planted foot's lowest point rests within a few millimetres of the ground (contact
penetration, a heel or toe rocking on its edge keeps its lowest point down); the library's
walking clips lift the lowest point of a swinging foot 5-8 cm. 3 cm is above the first and
below the second, and below :data:`~hoi_envs.metrics.ground.FOOT_CONTACT_HEIGHT` (5 cm, which
some clip swings barely pass)."""

FOOT_PLANT_HEIGHT_M: Final[float] = 0.01
"""Height (m) of a foot's lowest point below which the foot is planted on the ground (ours)."""

FOOT_PLANT_MIN_S: Final[float] = 0.1
"""Time (s) a foot must stay planted before its next lift counts as a lift-off (ours).

NOTE: a swinging foot can brush the floor for a frame (``deepmimic_walk``'s toe touches
the ground mid-swing at 30 fps), and a shuffling simulated foot can bounce; neither is a
step. A stance phase of walking lasts 0.3 s or more, so 0.1 s (3 frames at 30 Hz) keeps every
real step."""

MIN_TRAVEL_M: Final[float] = 0.1
"""Horizontal root travel (m) below which steps per metre are undefined (None)."""

BODY_FORWARD: Final[tuple[float, float, float]] = (0.0, -1.0, 0.0)
"""The body's forward direction in its root heading frame: the humanoid faces ``-y``."""


@dataclass(frozen=True)
class WindowReach:
    """One scored target window (see :func:`window_reaches`).

    Attributes:
        start: Index of the window's first step (its start state).
        start_distance: Horizontal root-target distance (m) at the start state.
        time_s: Time (s) from the start state to the first state within the radius, None
            when the target was not reached in time.
        heading_error_deg: :func:`heading_error_deg` at that state, None when not reached.
    """

    start: int
    start_distance: float
    time_s: float | None
    heading_error_deg: float | None

    @property
    def reached(self) -> bool:
        """Whether the root came within the radius in time."""
        return self.time_s is not None


def _track(value: object, name: str) -> np.ndarray:
    """A ``(T, 2)`` horizontal track of a ``(T, 2)`` or ``(T, 3)`` array."""
    arr = as_array(value, name, shape="(T, 2) or (T, 3)", ndims=(2,))
    if arr.shape[1] not in (2, 3):
        raise ValueError(f"{name} must have shape (T, 2) or (T, 3), got shape {arr.shape}")
    return arr[:, :2]


def forward_directions(root_rot: np.ndarray) -> np.ndarray:
    """The body's heading: unit forward directions ``(T, 2)`` on the ground.

    The root heading frame ``H`` (:func:`~hoi_envs.task.features.prior.root_heading`, the
    yaw of the pelvis as the features and targets of the body env use it) applied to
    :data:`BODY_FORWARD`.

    Args:
        root_rot: ``(T, 3, 3)`` pelvis rotation matrices (world).

    Raises:
        ValueError: If ``root_rot`` is not ``(T, 3, 3)``.
    """
    rot = as_array(root_rot, "root_rot", shape="(T, 3, 3)", ndims=(3,))
    if rot.shape[1:] != (3, 3):
        raise ValueError(f"root_rot must have shape (T, 3, 3), got shape {rot.shape}")
    return (root_heading(rot) @ np.array(BODY_FORWARD))[:, :2]


def heading_error_deg(forward: np.ndarray, direction: np.ndarray) -> np.ndarray | float:
    """Unsigned angle (degrees, ``[0, 180]``) between horizontal directions.

    Args:
        forward: ``(..., 2)`` the body's forward directions (any length > 0).
        direction: ``(..., 2)`` the directions to compare with, broadcast against ``forward``.

    Returns:
        A float for single vectors, else an array of the broadcast leading shape.

    Raises:
        ValueError: On a last axis other than 2, non-finite or zero-length vectors.
    """
    f = as_array(forward, "forward", shape="(..., 2)", ndims=(1, 2, 3))
    d = as_array(direction, "direction", shape="(..., 2)", ndims=(1, 2, 3))
    check_last_dim(f, "forward", 2, shape="(..., 2)")
    check_last_dim(d, "direction", 2, shape="(..., 2)")
    for arr, name in ((f, "forward"), (d, "direction")):
        if np.any(np.linalg.norm(arr, axis=-1) == 0):
            raise ValueError(f"{name} holds a zero-length vector; a direction needs a length")
    cross = f[..., 0] * d[..., 1] - f[..., 1] * d[..., 0]
    dot = (f * d).sum(-1)
    angle = np.degrees(np.abs(np.arctan2(cross, dot)))
    return float(angle) if angle.ndim == 0 else angle


def target_windows(targets: np.ndarray) -> np.ndarray:
    """``(n_windows, 2)`` ``[start, stop)`` step ranges of runs of equal targets.

    Args:
        targets: ``(n, 2)`` or ``(n, 3)`` the target each step pursued.

    Raises:
        ValueError: If ``targets`` is not ``(n, 2|3)``.
    """
    t = as_array(targets, "targets", shape="(n, 2) or (n, 3)", ndims=(2,))
    if t.shape[1] not in (2, 3):
        raise ValueError(f"targets must have shape (n, 2) or (n, 3), got shape {t.shape}")
    change = np.flatnonzero(np.any(~np.isclose(t[1:], t[:-1]), axis=1)) + 1
    bounds = np.concatenate(([0], change, [len(t)]))
    return np.stack((bounds[:-1], bounds[1:]), axis=1)


def window_reaches(
    root: np.ndarray,
    forward: np.ndarray,
    targets: np.ndarray,
    fps: float,
    last_window_cut: bool = False,
    radius: float = ROOT_REACH_RADIUS_M,
    window_s: float = ROOT_REACH_WINDOW_S,
    distance_range: tuple[float, float] = ROOT_REACH_DISTANCE_M,
) -> list[WindowReach]:
    """The scored target windows of a track (the module's track convention).

    A window (:func:`target_windows`) is scored when the horizontal distance from its start
    state's root to its target lies in ``distance_range``. It is reached at the first of
    its states ``start + 1 .. stop`` (the states its steps lead to) within ``radius`` of the
    target, no later than ``window_s`` after the start state. A window that ends before it
    is reached (the target resampled, or the body fell and the track ends) is a miss.

    The heading error at arrival is the angle between the body's forward direction at the
    arrival state and the direction from the window's start root to the target: the
    direction a body walking straight to the target faces. The env defines no target
    heading; the start-to-target direction is fixed per window (the direction from the
    current root to the target turns wildly within the radius).

    Args:
        root: ``(n + 1, 2|3)`` root (pelvis) positions of the states.
        forward: ``(n + 1, 2)`` the body's forward directions (:func:`forward_directions`).
        targets: ``(n, 2|3)`` the root target of each step.
        fps: Steps per second.
        last_window_cut: The track's last window was cut short by the episode's time limit
            (not by a resampling or a fall): it is left out, as its time was the report's.
        radius: Reach radius (m).
        window_s: Reach time limit (s).
        distance_range: ``(lo, hi)`` start distances (m) of the scored windows.

    Raises:
        ValueError: On wrong shapes or lengths, naming the argument.
    """
    xy = _track(root, "root")
    fwd = as_array(forward, "forward", shape="(n + 1, 2)", ndims=(2,))
    check_last_dim(fwd, "forward", 2, shape="(n + 1, 2)")
    goal = _track(targets, "targets")
    fps = check_positive(fps, "fps")
    radius = check_positive(radius, "radius")
    window_s = check_positive(window_s, "window_s")
    if len(xy) != len(goal) + 1:
        raise ValueError(f"root must hold one more state than targets has steps: root "
                         f"{xy.shape}, targets {goal.shape}")  # fmt: skip
    if len(fwd) != len(xy):
        raise ValueError(f"forward must have one row per root state: forward {fwd.shape}, "
                         f"root {xy.shape}")  # fmt: skip
    lo, hi = distance_range
    windows = target_windows(goal)
    if last_window_cut:
        windows = windows[:-1]
    out = []
    for start, stop in windows:
        target = goal[start]
        start_distance = float(np.linalg.norm(target - xy[start]))
        if not lo <= start_distance <= hi:
            continue
        last = min(int(stop), start + int(np.floor(window_s * fps + 1e-9)))
        dist = np.linalg.norm(target - xy[start + 1 : last + 1], axis=1)
        within = np.flatnonzero(dist <= radius)
        time_s = heading = None
        if within.size:
            k = start + 1 + int(within[0])
            time_s = (k - start) / fps
            heading = heading_error_deg(fwd[k], target - xy[start])
        out.append(WindowReach(int(start), start_distance, time_s, heading))
    return out


def reach_summary(windows: Sequence[WindowReach]) -> dict[str, float | int | None]:
    """Pooled figures of scored windows (of any number of tracks).

    Returns:
        ``root_reach_share`` (reached / scored, None without windows),
        ``root_reach_windows`` (scored windows), ``time_to_reach_s`` and
        ``heading_error_deg_at_arrival`` (means over the reached windows, None without).
    """
    reached = [w for w in windows if w.reached]
    return {
        "root_reach_share": len(reached) / len(windows) if windows else None,
        "root_reach_windows": len(windows),
        "time_to_reach_s": float(np.mean([w.time_s for w in reached])) if reached else None,
        "heading_error_deg_at_arrival": (
            float(np.mean([w.heading_error_deg for w in reached])) if reached else None
        ),
    }


def lift_offs(
    heights: np.ndarray,
    fps: float,
    lift_height: float = FOOT_LIFT_HEIGHT_M,
    plant_height: float = FOOT_PLANT_HEIGHT_M,
    plant_min_s: float = FOOT_PLANT_MIN_S,
) -> int:
    """How often one foot leaves the ground.

    A lift-off is a frame whose height exceeds ``lift_height`` after the foot was planted
    (below ``plant_height``) for at least ``plant_min_s`` without rising above
    ``lift_height`` since. The two heights form a hysteresis: a foot hovering at one
    threshold does not count twice.

    Args:
        heights: ``(T,)`` height of the foot's lowest point above the ground per frame
            (:func:`~hoi_envs.metrics.ground.lowest_heights` of the foot's points).
        fps: Frame rate (Hz).
        lift_height: Lifted above this (m).
        plant_height: Planted below this (m), at most ``lift_height``.
        plant_min_s: Shortest plant (s) before a lift counts.

    Raises:
        ValueError: If ``heights`` is not a non-empty ``(T,)`` array or the thresholds are
            not ordered.
    """
    h = as_array(heights, "heights", shape="(T,)", ndims=(1,))
    fps = check_positive(fps, "fps")
    if not 0.0 < plant_height <= lift_height:
        raise ValueError(f"need 0 < plant_height <= lift_height, got plant_height "
                         f"{plant_height} and lift_height {lift_height}")  # fmt: skip
    need = max(1, int(np.ceil(plant_min_s * fps - 1e-9)))
    count = planted = 0
    armed = False
    for z in h:
        planted = planted + 1 if z < plant_height else 0
        if planted >= need:
            armed = True
        if z > lift_height:
            count += armed
            armed = False
    return count


def horizontal_travel(root: np.ndarray) -> float:
    """Horizontal path length (m) of a ``(T, 2|3)`` root track.

    Raises:
        ValueError: If ``root`` is not ``(T, 2)`` or ``(T, 3)``.
    """
    xy = _track(root, "root")
    return float(np.linalg.norm(np.diff(xy, axis=0), axis=1).sum())


def steps_per_metre(n_lift_offs: int, travel_m: float, min_travel: float = MIN_TRAVEL_M) -> (
        float | None):  # fmt: skip
    """Foot lift-offs per metre of horizontal root travel; None below ``min_travel`` m.

    Raises:
        ValueError: On a negative count or travel.
    """
    if n_lift_offs < 0 or not travel_m >= 0:
        raise ValueError(f"n_lift_offs and travel_m must be >= 0, got {n_lift_offs} and "
                         f"{travel_m}")  # fmt: skip
    return None if travel_m < min_travel else float(n_lift_offs / travel_m)


@dataclass(frozen=True)
class BodyTrack:
    """What the walking figures read of a motion, per state (world frame).

    Attributes:
        root: ``(T, 3)`` root (pelvis) positions.
        root_rot: ``(T, 3, 3)`` root rotations.
        feet: One ``(T, N_k, 3)`` array of surface points per foot (left, right).
    """

    root: np.ndarray
    root_rot: np.ndarray
    feet: tuple[np.ndarray, ...]


@dataclass(frozen=True)
class TrackWalking:
    """The walking figures of one :class:`BodyTrack` (see :func:`track_walking`).

    Attributes:
        foot_skating: FS (:func:`~hoi_envs.metrics.ground.foot_skating`) of both feet.
        lift_offs: Lift-offs (:func:`lift_offs`) of all feet together.
        travel_m: :func:`horizontal_travel` of the root.
        windows: The scored target windows (empty without targets).
    """

    foot_skating: float
    lift_offs: int
    travel_m: float
    windows: tuple[WindowReach, ...]


def track_walking(
    track: BodyTrack,
    fps: float,
    targets: np.ndarray | None = None,
    last_window_cut: bool = False,
) -> TrackWalking:
    """The walking figures of a track (the module's track convention for ``targets``).

    Args:
        track: The motion, ``T >= 2`` states.
        fps: States per second.
        targets: ``(T - 1, 2|3)`` the root target of each step, or None (no windows).
        last_window_cut: See :func:`window_reaches`.

    Raises:
        ValueError: On inconsistent shapes, naming the argument.
    """
    n = len(track.root)
    if not track.feet:
        raise ValueError("track.feet must hold at least one foot's points, got none")
    for k, foot in enumerate(track.feet):
        if np.shape(foot)[:1] != (n,):
            raise ValueError(f"track.feet[{k}] must have one frame per root state ({n}), got "
                             f"shape {np.shape(foot)}")  # fmt: skip
    feet = np.concatenate(track.feet, axis=1)
    windows: tuple[WindowReach, ...] = ()
    if targets is not None and len(targets):
        forward = forward_directions(track.root_rot)
        windows = tuple(window_reaches(track.root, forward, targets, fps, last_window_cut))
    return TrackWalking(
        foot_skating=foot_skating(feet, fps),
        lift_offs=sum(lift_offs(lowest_heights(foot), fps) for foot in track.feet),
        travel_m=horizontal_travel(track.root),
        windows=windows,
    )


def feet_summary(tracks: Sequence[TrackWalking]) -> dict[str, float | int | None]:
    """The feet's figures of many tracks pooled.

    ``foot_skating`` is the mean over tracks (each a motion, as the paper averages FS over
    motions); ``steps_per_metre`` the ratio of sums ``Σ lift-offs / Σ travel`` (None below
    :data:`MIN_TRAVEL_M` in all), ``lift_offs_per_half_metre`` half of it, with the sums
    ``lift_offs`` and ``root_travel_m``.

    Raises:
        ValueError: Without tracks.
    """
    if not tracks:
        raise ValueError("feet_summary needs at least one track, got none")
    lifts = sum(t.lift_offs for t in tracks)
    travel = float(sum(t.travel_m for t in tracks))
    spm = steps_per_metre(lifts, travel)
    return {
        "foot_skating": float(np.mean([t.foot_skating for t in tracks])),
        "steps_per_metre": spm,
        "lift_offs_per_half_metre": None if spm is None else spm / 2.0,
        "lift_offs": lifts,
        "root_travel_m": travel,
    }


def walking_summary(tracks: Sequence[TrackWalking]) -> dict[str, float | int | None]:
    """:func:`reach_summary` of all the tracks' windows and their :func:`feet_summary`.

    Raises:
        ValueError: Without tracks.
    """
    return {**reach_summary([w for t in tracks for w in t.windows]), **feet_summary(tracks)}
