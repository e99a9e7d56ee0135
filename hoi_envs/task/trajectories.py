"""Target trajectories ξ: root/wrist position targets 1/15 s apart (paper appendix B.2).

A trajectory ξ = [t_b^i, t_h^i], i = 1..n, is n world-frame root and wrist targets spaced
:data:`TARGET_SPACING_S` apart; the paper cuts its GRAB clips to 4 s (:data:`WINDOW_S`, 60
targets) and shifts a window over each clip to get several target sets
(:func:`sliding_windows`). Without GRAB, :func:`procedural_trajectory` composes

* **lift**: straight up by :data:`LIFT_HEIGHT_RANGE_M`;
* **carry**: horizontally along a line or a circular arc, :data:`CARRY_LENGTH_RANGE_M` long;
* **place**: down onto the table plane, so that the wrist ends as high above the table as
  it started (the object back on a surface);

each segment with minimum-jerk timing (Flash & Hogan 1985: ``s = 10 τ³ - 15 τ⁴ + 6 τ⁵``),
followed by a hold at the end point. Root rule (ours): the root keeps its initial
horizontal offset from the wrist and its initial (standing) height, i.e. it translates
with the wrist's horizontal motion and never bobs; a lift needs no step, a carry is a walk
of the same length.

Target ``i`` (0-based) of a trajectory lies at time ``(i + 1) dt`` after its start, so a
4 s window holds exactly 60 targets and ends at 4 s. :func:`from_clip` extracts targets
from a recorded motion (e.g. GRAB) the same way; :func:`add_noise` adds the paper's uniform
training noise (appendix C; bound :data:`TARGET_NOISE_M`).
"""

from __future__ import annotations

import functools
import math
import os
import zipfile
from dataclasses import dataclass
from typing import Final

import numpy as np
from numpy.typing import ArrayLike

from hoi_envs.util.io import write_npz

__all__ = [
    "CARRY_LENGTH_RANGE_M",
    "FILE_FORMAT_VERSION",
    "KINDS",
    "LIFT_HEIGHT_RANGE_M",
    "N_WINDOW_TARGETS",
    "TARGET_NOISE_M",
    "TARGET_SPACING_S",
    "WINDOW_S",
    "Trajectory",
    "add_noise",
    "arc_points",
    "from_clip",
    "line_points",
    "min_jerk",
    "procedural_trajectory",
    "sliding_windows",
]

TARGET_SPACING_S: Final[float] = 1.0 / 15.0
"""Time between consecutive targets (s): 1/15 s (paper appendix B.2)."""

WINDOW_S: Final[float] = 4.0
"""Length of a target window (s): reference motions limited to 4 s (paper appendix B.2)."""

N_WINDOW_TARGETS: Final[int] = round(WINDOW_S / TARGET_SPACING_S)
"""Targets per window: 60."""

TARGET_NOISE_M: Final[float] = 0.02
"""Bound (m) of the uniform noise on trajectory targets during training. The paper (appendix
C) adds uniform noise but its value is lost in our copy of the text; 2 cm is ours: well
below the 12 cm reach radius of a target."""

LIFT_HEIGHT_RANGE_M: Final[tuple[float, float]] = (0.10, 0.30)
"""Lift heights sampled by :func:`procedural_trajectory` (m)."""

CARRY_LENGTH_RANGE_M: Final[tuple[float, float]] = (0.20, 0.60)
"""Horizontal carry lengths (m; arc length for arcs)."""

ARC_RADIUS_RANGE_M: Final[tuple[float, float]] = (0.25, 0.60)
"""Radii of carry arcs (m)."""

DEFAULT_WINDOW_STRIDE_S: Final[float] = 1.0
"""Default shift between sliding windows (s; ours, the paper does not give it): 15 targets."""

FILE_FORMAT_VERSION: Final[int] = 1
"""Version of the ``.npz`` layout of :meth:`Trajectory.to_npz`."""

KINDS: Final[tuple[str, ...]] = (
    "lift",
    "lift_line",
    "lift_arc",
    "lift_line_place",
    "lift_arc_place",
)
"""Procedural trajectory kinds: segments joined by ``_``."""

_SEGMENT_FRACTION: Final[dict[str, float]] = {"lift": 0.25, "line": 0.35, "arc": 0.35, "place": 0.2}
"""Share of the trajectory's duration per segment; the rest is a final hold."""


@dataclass(frozen=True, eq=False)
class Trajectory:
    """Root and wrist targets, world frame (z up), ``dt`` apart.

    Attributes:
        root_targets: (n, 3) root (pelvis) targets t_b^i (m).
        wrist_targets: (n, 3) right-wrist targets t_h^i (m).
        dt: Spacing (s), :data:`TARGET_SPACING_S` unless built otherwise.
        kind: How it was made (one of :data:`KINDS`, ``"clip"``, or a window/noise suffix).
    """

    root_targets: np.ndarray
    wrist_targets: np.ndarray
    dt: float = TARGET_SPACING_S
    kind: str = "custom"

    def __post_init__(self) -> None:
        for name in ("root_targets", "wrist_targets"):
            a = np.array(getattr(self, name), dtype=float)
            if a.ndim != 2 or a.shape[1] != 3 or len(a) == 0:
                raise ValueError(f"Trajectory.{name} must have shape (n, 3), n >= 1, got {a.shape}")
            if not np.isfinite(a).all():
                raise ValueError(f"Trajectory.{name} contains non-finite values")
            a.setflags(write=False)
            object.__setattr__(self, name, a)
        if self.root_targets.shape != self.wrist_targets.shape:
            raise ValueError(
                f"root_targets {self.root_targets.shape} and wrist_targets "
                f"{self.wrist_targets.shape} must have the same shape"
            )
        if not (math.isfinite(self.dt) and self.dt > 0):
            raise ValueError(f"Trajectory.dt must be a finite number > 0 (s), got {self.dt!r}")
        object.__setattr__(self, "dt", float(self.dt))

    def __len__(self) -> int:
        return len(self.wrist_targets)

    @property
    def times(self) -> np.ndarray:
        """(n,) time of each target after the trajectory's start: ``(i + 1) dt``."""
        return (np.arange(len(self)) + 1) * self.dt

    @property
    def duration(self) -> float:
        """Time of the last target (s)."""
        return len(self) * self.dt

    def to_npz(self, path: os.PathLike | str) -> None:
        """Write a version-:data:`FILE_FORMAT_VERSION` ``.npz`` atomically."""
        write_npz(
            path,
            format_version=np.array(FILE_FORMAT_VERSION),
            root_targets=self.root_targets,
            wrist_targets=self.wrist_targets,
            dt=np.array(self.dt),
            kind=np.array(self.kind),
        )

    @classmethod
    def from_npz(cls, path: os.PathLike | str) -> Trajectory:
        """Read a file written by :meth:`to_npz`.

        Raises:
            ValueError: Unreadable file, other format version, a missing key or a key of
                the wrong shape or values (the message names the file and the key).
        """
        try:
            npz = np.load(path, allow_pickle=False)
        except (OSError, ValueError, zipfile.BadZipFile, EOFError) as e:
            raise ValueError(f"trajectory file {path}: not a readable .npz ({e})") from e
        with npz:
            data = {}
            for key in ("format_version", "root_targets", "wrist_targets", "dt", "kind"):
                if key not in npz.files:
                    raise ValueError(
                        f"trajectory file {path}: missing key {key!r} (has {npz.files})"
                    )
                try:
                    data[key] = npz[key]
                except ValueError as e:
                    raise ValueError(f"trajectory file {path}: key {key!r} unreadable ({e})") from e
        version = data["format_version"]
        if version.shape != () or int(version) != FILE_FORMAT_VERSION:
            raise ValueError(
                f"trajectory file {path}: key 'format_version' is {version.tolist()}, this code "
                f"reads version {FILE_FORMAT_VERSION}"
            )
        for key in ("root_targets", "wrist_targets", "dt"):
            if not np.issubdtype(data[key].dtype, np.number):
                raise ValueError(
                    f"trajectory file {path}: key {key!r} must be numeric, got {data[key].dtype}"
                )
        if data["dt"].shape != ():
            raise ValueError(f"trajectory file {path}: key 'dt' must be a scalar")
        try:
            return cls(
                root_targets=data["root_targets"],
                wrist_targets=data["wrist_targets"],
                dt=float(data["dt"]),
                kind=str(data["kind"]),
            )
        except ValueError as e:
            raise ValueError(f"trajectory file {path}: {e}") from e


# --------------------------------------------------------------------------- segments


def min_jerk(n: int) -> np.ndarray:
    """(n,) minimum-jerk progress ``s(τ) = 10τ³ - 15τ⁴ + 6τ⁵`` at ``τ = (i + 1) / n``.

    Starts (just after) 0 with zero velocity and acceleration, ends exactly at 1.
    """
    return _min_jerk(n).copy()


@functools.lru_cache(maxsize=64)
def _min_jerk(n: int) -> np.ndarray:
    """:func:`min_jerk`, computed once per ``n`` (read-only).

    The segments of every procedural trajectory of a kind have the same lengths.
    """
    if n < 1:
        raise ValueError(f"n must be >= 1, got {n}")
    tau = (np.arange(n) + 1) / n
    s = tau**3 * (10.0 - 15.0 * tau + 6.0 * tau**2)
    s.setflags(write=False)
    return s


def line_points(start: ArrayLike, end: ArrayLike, n: int) -> np.ndarray:
    """(n, 3) points from ``start`` (excluded) to ``end`` (included), min-jerk timed."""
    a, b = _vec3("start", start), _vec3("end", end)
    return a + _min_jerk(n)[:, None] * (b - a)


def arc_points(start: ArrayLike, centre_xy: ArrayLike, sweep: float, n: int) -> np.ndarray:
    """(n, 3) points on a horizontal circular arc, min-jerk timed.

    Args:
        start: Start point (excluded); its height is kept.
        centre_xy: Arc centre (x, y); the radius is the start's horizontal distance to it.
        sweep: Signed angle swept (rad; positive = counter-clockwise seen from above).
        n: Number of points.
    """
    p = _vec3("start", start)
    c = np.asarray(centre_xy, dtype=float).reshape(2)
    rel = p[:2] - c
    radius = float(np.linalg.norm(rel))
    if radius <= 0:
        raise ValueError("arc start lies on its centre: radius 0")
    ang = math.atan2(rel[1], rel[0]) + sweep * _min_jerk(n)
    out = np.empty((n, 3))
    out[:, 0] = c[0] + radius * np.cos(ang)
    out[:, 1] = c[1] + radius * np.sin(ang)
    out[:, 2] = p[2]
    return out


def _vec3(name: str, v: ArrayLike) -> np.ndarray:
    a = np.asarray(v, dtype=float)
    if a.shape != (3,) or not np.isfinite(a).all():
        raise ValueError(f"{name} must be a finite (3,) position, got {np.asarray(v).tolist()}")
    return a


def root_targets_for(wrist: np.ndarray, wrist0: np.ndarray, root0: np.ndarray) -> np.ndarray:
    """Root targets from wrist targets: the initial horizontal offset and height kept."""
    root = np.empty_like(wrist)
    root[:, :2] = wrist[:, :2] + (root0[:2] - wrist0[:2])
    root[:, 2] = root0[2]
    return root


def procedural_trajectory(
    wrist_start: ArrayLike,
    root_start: ArrayLike,
    table_height: float,
    rng: np.random.Generator,
    *,
    kind: str | None = None,
    duration: float = WINDOW_S,
    lift_height: float | None = None,
    carry_length: float | None = None,
    dt: float = TARGET_SPACING_S,
) -> Trajectory:
    """A procedural lift / carry / place trajectory (module docstring).

    Args:
        wrist_start: Initial wrist position (world, m), i.e. at the grasp.
        root_start: Initial root position (world, m).
        table_height: Height of the table top (m): the plane a ``place`` goes down to.
        rng: Source of every random choice (kind, heights, lengths, directions).
        kind: One of :data:`KINDS` (default: drawn uniformly).
        duration: Length (s); ``round(duration / dt)`` targets.
        lift_height: Lift (m; default drawn from :data:`LIFT_HEIGHT_RANGE_M`).
        carry_length: Carry length (m; default drawn from :data:`CARRY_LENGTH_RANGE_M`).
        dt: Target spacing (s).

    Returns:
        The trajectory; ``kind`` records the segments.

    Raises:
        ValueError: Unknown kind, non-finite inputs, a wrist below the table, or a duration
            too short for one target per segment.
    """
    w0, r0 = _vec3("wrist_start", wrist_start), _vec3("root_start", root_start)
    if not math.isfinite(table_height) or w0[2] < table_height:
        raise ValueError(
            f"the wrist must start above the table: wrist z {w0[2]} < table {table_height}"
        )
    kind = KINDS[int(rng.integers(len(KINDS)))] if kind is None else kind
    if kind not in KINDS:
        raise ValueError(f"kind must be one of {KINDS}, got {kind!r}")
    n = round(duration / dt)
    segments = kind.split("_")
    counts = [max(1, round(n * _SEGMENT_FRACTION[s])) for s in segments]
    if not (math.isfinite(duration) and n >= sum(counts)):
        raise ValueError(f"duration {duration} s is too short for a {kind!r} trajectory")
    lift = float(rng.uniform(*LIFT_HEIGHT_RANGE_M)) if lift_height is None else lift_height
    length = float(rng.uniform(*CARRY_LENGTH_RANGE_M)) if carry_length is None else carry_length
    if lift <= 0 or length <= 0:
        raise ValueError(f"lift_height and carry_length must be > 0, got {lift}, {length}")
    heading = float(rng.uniform(0.0, 2.0 * math.pi))
    radius = float(rng.uniform(*ARC_RADIUS_RANGE_M))
    turn = 1.0 if rng.uniform() < 0.5 else -1.0
    pos = w0
    parts = []
    for seg, k in zip(segments, counts):
        if seg == "lift":
            pts = line_points(pos, pos + np.array([0.0, 0.0, lift]), k)
        elif seg == "line":
            pts = line_points(
                pos, pos + length * np.array([math.cos(heading), math.sin(heading), 0]), k
            )
        elif seg == "arc":
            # Centre to the left (turn = +1) or right of the heading, at the radius.
            normal = turn * np.array([-math.sin(heading), math.cos(heading)])
            pts = arc_points(pos, pos[:2] + radius * normal, turn * length / radius, k)
        else:  # place: back down to the initial height above the table
            pts = line_points(pos, np.array([pos[0], pos[1], w0[2]]), k)
        parts.append(pts)
        pos = pts[-1]
    hold = n - sum(counts)
    if hold:
        parts.append(np.repeat(pos[None], hold, axis=0))
    wrist = np.concatenate(parts)
    return Trajectory(root_targets_for(wrist, w0, r0), wrist, dt=dt, kind=kind)


# --------------------------------------------------------------------------- clips


def from_clip(
    root_pos: ArrayLike, wrist_pos: ArrayLike, fps: float, *, dt: float = TARGET_SPACING_S
) -> Trajectory:
    """Targets from a recorded motion: positions every ``dt`` after its first frame.

    Args:
        root_pos: (T, 3) root positions at ``fps``.
        wrist_pos: (T, 3) wrist positions at ``fps``.
        fps: Frame rate of the clip (Hz).
        dt: Target spacing (s).

    Returns:
        Targets at ``(i + 1) dt``, linearly interpolated, up to the clip's last frame.
    """
    root = np.asarray(root_pos, dtype=float)
    wrist = np.asarray(wrist_pos, dtype=float)
    if root.ndim != 2 or root.shape[1] != 3 or root.shape != wrist.shape or len(root) < 2:
        raise ValueError(
            f"root_pos and wrist_pos must both have shape (T, 3), T >= 2, "
            f"got {root.shape} and {wrist.shape}"
        )
    if not (math.isfinite(fps) and fps > 0):
        raise ValueError(f"fps must be a finite number > 0, got {fps!r}")
    t_clip = np.arange(len(root)) / fps
    n = math.floor(t_clip[-1] / dt + 1e-9)
    if n < 1:
        raise ValueError(f"clip of {t_clip[-1]:.3f} s is shorter than one target spacing {dt} s")
    t = (np.arange(n) + 1) * dt

    def interp(a: np.ndarray) -> np.ndarray:
        return np.stack([np.interp(t, t_clip, a[:, k]) for k in range(3)], axis=1)

    return Trajectory(interp(root), interp(wrist), dt=dt, kind="clip")


def sliding_windows(
    traj: Trajectory, window_s: float = WINDOW_S, stride_s: float = DEFAULT_WINDOW_STRIDE_S
) -> list[Trajectory]:
    """Windows of ``window_s`` shifted by ``stride_s`` over a trajectory (paper B.2).

    Both lengths must be whole multiples of ``traj.dt``; the windows that fit entirely are
    returned (one when ``window_s`` equals the trajectory's duration).

    Raises:
        ValueError: A length that is not a positive multiple of ``dt``, or a window longer
            than the trajectory.
    """
    steps = {}
    for name, value in (("window_s", window_s), ("stride_s", stride_s)):
        k = value / traj.dt
        if not (math.isfinite(k) and k >= 1 - 1e-9 and abs(k - round(k)) < 1e-6):
            raise ValueError(
                f"{name} must be a positive multiple of dt = {traj.dt:.6g} s, got {value!r}"
            )
        steps[name] = round(k)
    w, s = steps["window_s"], steps["stride_s"]
    if w > len(traj):
        raise ValueError(
            f"window of {w} targets ({window_s} s) is longer than the trajectory ({len(traj)})"
        )
    return [
        Trajectory(
            traj.root_targets[i : i + w],
            traj.wrist_targets[i : i + w],
            dt=traj.dt,
            kind=f"{traj.kind}@{i}",
        )
        for i in range(0, len(traj) - w + 1, s)
    ]


def add_noise(
    traj: Trajectory, sigma: float = TARGET_NOISE_M, rng: np.random.Generator | None = None
) -> Trajectory:
    """Uniform noise in ``[-sigma, sigma]`` on every target coordinate (paper appendix C).

    Args:
        traj: The trajectory.
        sigma: Noise bound (m), :data:`TARGET_NOISE_M` by default.
        rng: Random generator (required; the argument order follows the paper's notation).

    Raises:
        ValueError: ``sigma`` negative or not finite, or no ``rng``.
    """
    if not (math.isfinite(sigma) and sigma >= 0):
        raise ValueError(f"sigma must be a finite number >= 0 (m), got {sigma!r}")
    if rng is None:
        raise ValueError("add_noise needs an explicit rng (all randomness is seeded)")
    shape = traj.wrist_targets.shape
    return Trajectory(
        traj.root_targets + rng.uniform(-sigma, sigma, shape),
        traj.wrist_targets + rng.uniform(-sigma, sigma, shape),
        dt=traj.dt,
        kind=f"{traj.kind}+noise",
    )
