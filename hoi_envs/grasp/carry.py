"""The carry of the hold benchmark: a mount path and its loads in the mount's frame.

:class:`CarryPath` is a sequence of segments done one after the other: straight legs of the
mount along world axes, each with a trapezoidal speed profile (accelerate at
:data:`CARRY_ACCEL_M_S2` to at most :data:`CARRY_SPEED_M_S`, cruise, brake at the same rate),
and turns of the mount about its own axes by :data:`TURN_ANGLE_RAD` with a raised-cosine
angular speed (:func:`turn_profile`), then a rest in the final pose. :func:`mount_motion`
gives the mount's motion at a time, in closed form.

The detached hand's mount is a mocap body, and MuJoCo gives a mocap body no velocity, so a
moved mount drags nothing by friction (:func:`hoi_envs.grasp.verify.lift`). The carry is
therefore simulated in the mount's frame, which stays still, with the loads of that moving
frame on every body (:func:`moving_frame_loads`): gravity minus the mount's acceleration,
turned into the frame, plus the Euler, centrifugal and Coriolis forces and the matching
torques. With them a free body at rest in the world moves in the simulation exactly as the
world does relative to the mount.
"""

from __future__ import annotations

import functools
import math
from dataclasses import dataclass, field
from typing import Final

import numpy as np

from hoi_envs.util.rotations import axis_angle_to_matrix

__all__ = [
    "CARRY_ACCEL_M_S2",
    "CARRY_LEGS",
    "CARRY_REST_S",
    "CARRY_SPEED_M_S",
    "TURN_ANGLE_RAD",
    "TURN_AXES",
    "TURN_S",
    "CarryPath",
    "MountMotion",
    "mount_motion",
    "moving_frame_loads",
    "trapezoid_profile",
    "turn_profile",
]

CARRY_SPEED_M_S: Final[float] = 1.0
"""Top speed of the mount on a leg (m/s): a brisk arm movement."""

CARRY_ACCEL_M_S2: Final[float] = 3.0
"""Acceleration and braking of the mount on a leg (m/s^2)."""

CARRY_LEGS: Final[tuple[tuple[tuple[float, float, float], float], ...]] = (
    ((1.0, 0.0, 0.0), 0.4),
    ((0.0, 0.0, 1.0), 0.3),
    ((0.0, 1.0, 0.0), 0.3),
)
"""The legs (world direction, length m): forward (+x), up (+z) and sideways (+y), 1 m in all."""

TURN_ANGLE_RAD: Final[float] = math.pi / 2
"""Angle of each turn of the mount about one of its own axes (rad)."""

TURN_S: Final[float] = 0.75
"""Duration of each turn (s): peak angular speed ``2 * TURN_ANGLE_RAD / TURN_S`` (4.2 rad/s),
peak angular acceleration ``2 pi TURN_ANGLE_RAD / TURN_S^2`` (17.5 rad/s^2)."""

TURN_AXES: Final[tuple[tuple[float, float, float], ...]] = ((1.0, 0.0, 0.0), (0.0, 0.0, 1.0))
"""Axes of the turns in the mount frame: ``x``, the forearm axis (the fingers point along
``-x``: a pouring roll), then ``z``, in the palm plane across the forearm (a wrist flexion)."""

CARRY_REST_S: Final[float] = 0.5
"""Rest in the final pose (s), so that a slip started by the last braking shows."""


def _unit(v: tuple[float, float, float], what: str) -> tuple[float, float, float]:
    a = np.asarray(v, dtype=float)
    n = float(np.linalg.norm(a)) if a.shape == (3,) else 0.0
    if not (math.isfinite(n) and n > 0):
        raise ValueError(f"{what} must be a non-zero finite 3-vector, got {v!r}")
    return tuple(float(x) for x in a / n)  # type: ignore[return-value]


@dataclass(frozen=True)
class CarryPath:
    """The carry (module docstring): legs and turns in alternation, then a rest.

    Segments run in the order leg 0, turn 0, leg 1, turn 1, ... (the longer list's remainder
    at the end), then :attr:`rest_s`.

    Attributes:
        legs: (world direction, length m) of each straight leg; directions are normalised.
        turn_axes: Mount-frame axis of each turn; normalised.
        speed: Top speed on a leg (m/s).
        accel: Acceleration and braking on a leg (m/s^2).
        turn_angle: Angle of each turn (rad).
        turn_s: Duration of each turn (s).
        rest_s: Rest in the final pose (s).
    """

    legs: tuple[tuple[tuple[float, float, float], float], ...] = CARRY_LEGS
    turn_axes: tuple[tuple[float, float, float], ...] = TURN_AXES
    speed: float = CARRY_SPEED_M_S
    accel: float = CARRY_ACCEL_M_S2
    turn_angle: float = TURN_ANGLE_RAD
    turn_s: float = TURN_S
    rest_s: float = CARRY_REST_S
    _segments: tuple = field(init=False, repr=False, compare=False)

    def __post_init__(self) -> None:
        for name in ("speed", "accel", "turn_s"):
            value = getattr(self, name)
            if not (math.isfinite(value) and value > 0):
                raise ValueError(f"CarryPath.{name} must be a finite number > 0, got {value!r}")
        for name in ("turn_angle", "rest_s"):
            value = getattr(self, name)
            if not (math.isfinite(value) and value >= 0):
                raise ValueError(f"CarryPath.{name} must be a finite number >= 0, got {value!r}")
        legs = []
        for k, (direction, length) in enumerate(self.legs):
            if not (math.isfinite(length) and length >= 0):
                raise ValueError(f"CarryPath.legs[{k}] length must be >= 0 (m), got {length!r}")
            legs.append((_unit(direction, f"CarryPath.legs[{k}] direction"), float(length)))
        axes = tuple(_unit(a, f"CarryPath.turn_axes[{k}]") for k, a in enumerate(self.turn_axes))
        object.__setattr__(self, "legs", tuple(legs))
        object.__setattr__(self, "turn_axes", axes)
        object.__setattr__(self, "_segments", _segments(self.legs, axes, self))

    @property
    def duration(self) -> float:
        """Total time of the carry, rest included (s)."""
        return self._segments[-1][1] + self.rest_s if self._segments else self.rest_s


def _segments(
    legs: tuple, axes: tuple, path: CarryPath
) -> tuple[tuple[float, float, str, np.ndarray, float], ...]:
    """(start s, end s, kind, direction or axis, length or angle) of each segment in order."""
    out = []
    t = 0.0
    for k in range(max(len(legs), len(axes))):
        if k < len(legs):
            direction, length = legs[k]
            T = _trapezoid_time(length, path.speed, path.accel)
            out.append((t, t + T, "leg", np.asarray(direction), length))
            t += T
        if k < len(axes):
            out.append((t, t + path.turn_s, "turn", np.asarray(axes[k]), path.turn_angle))
            t += path.turn_s
    return tuple(out)


def _trapezoid_time(length: float, speed: float, accel: float) -> float:
    if length >= speed * speed / accel:
        return length / speed + speed / accel
    return 2.0 * math.sqrt(length / accel)


def trapezoid_profile(
    t: float, length: float, speed: float, accel: float
) -> tuple[float, float, float]:
    """Distance, speed and acceleration at ``t`` of a rest-to-rest trapezoidal move.

    Accelerates at ``accel`` up to ``speed`` (or to the peak of a triangle on a short move),
    cruises, brakes at ``accel``; before 0 and after the end it is at rest.
    """
    T = _trapezoid_time(length, speed, accel)
    v_top = min(speed, math.sqrt(length * accel))
    ta = v_top / accel
    if t <= 0.0:
        return 0.0, 0.0, 0.0
    if t >= T:
        return length, 0.0, 0.0
    if t < ta:
        return 0.5 * accel * t * t, accel * t, accel
    if t <= T - ta:
        return 0.5 * accel * ta * ta + v_top * (t - ta), v_top, 0.0
    r = T - t
    return length - 0.5 * accel * r * r, accel * r, -accel


def turn_profile(t: float, angle: float, duration: float) -> tuple[float, float, float]:
    """Angle, angular speed and angular acceleration at ``t`` of a raised-cosine turn.

    ``omega(t) = (angle / T) (1 - cos(2 pi t / T))``: it starts and ends at rest with zero
    angular acceleration; at rest before 0 and after ``duration``.
    """
    if t <= 0.0:
        return 0.0, 0.0, 0.0
    if t >= duration:
        return angle, 0.0, 0.0
    w = 2.0 * math.pi / duration
    return (
        angle * (t / duration - math.sin(w * t) / (2.0 * math.pi)),
        angle / duration * (1.0 - math.cos(w * t)),
        angle / duration * w * math.sin(w * t),
    )


@dataclass(frozen=True)
class MountMotion:
    """The mount's motion at one time of a :class:`CarryPath`.

    Attributes:
        displacement: (3,) mount position relative to its start, world frame (m).
        velocity: (3,) world frame (m/s).
        acceleration: (3,) world frame (m/s^2).
        rotation: (3, 3) mount orientation relative to its start, in its start frame: the
            mount's world rotation is ``R_start @ rotation``.
        angular_velocity: (3,) in the mount's own frame (rad/s).
        angular_acceleration: (3,) in the mount's own frame (rad/s^2).
    """

    displacement: np.ndarray
    velocity: np.ndarray
    acceleration: np.ndarray
    rotation: np.ndarray
    angular_velocity: np.ndarray
    angular_acceleration: np.ndarray


@functools.lru_cache(maxsize=8)
def _completed(path: CarryPath) -> tuple[np.ndarray, ...]:
    """Mount rotation after each segment (identity before the first)."""
    R = np.eye(3)
    out = [R]
    for _, _, kind, axis, amount in path._segments:
        if kind == "turn":
            R = R @ axis_angle_to_matrix(axis * amount)
        out.append(R)
    return tuple(out)


def mount_motion(path: CarryPath, t: float) -> MountMotion:
    """The mount's motion at ``t`` s into ``path`` (at rest before 0 and after the end)."""
    pos, vel, acc = np.zeros(3), np.zeros(3), np.zeros(3)
    omega, alpha = np.zeros(3), np.zeros(3)
    rots = _completed(path)
    R = rots[0]
    for k, (t0, t1, kind, axis, amount) in enumerate(path._segments):
        if t < t0:
            break
        if kind == "leg":
            s, v, a = trapezoid_profile(t - t0, amount, path.speed, path.accel)
            pos = pos + s * axis
            if t < t1:
                vel, acc = v * axis, a * axis
        else:
            th, w, dw = turn_profile(t - t0, amount, t1 - t0)
            R = rots[k] @ axis_angle_to_matrix(axis * th)
            if t < t1:
                omega, alpha = w * axis, dw * axis
    return MountMotion(pos, vel, acc, R, omega, alpha)


def moving_frame_loads(
    motion: MountMotion,
    mount_pos: np.ndarray,
    mount_rot: np.ndarray,
    gravity: np.ndarray,
    mass: np.ndarray,
    com: np.ndarray,
    inertia: np.ndarray,
    ang_vel: np.ndarray,
    lin_vel: np.ndarray,
) -> tuple[np.ndarray, np.ndarray]:
    """Gravity and the inertial wrenches of bodies simulated in a carried mount's frame.

    The simulation frame ``S`` holds the mount still at ``mount_pos``, ``mount_rot``; in the
    world it moves so that the mount follows ``motion``. With the frame's acceleration
    ``A = Q^T a`` (``Q`` the frame's rotation since the start), angular velocity ``w`` and
    angular acceleration ``dw`` (both ``mount_rot @`` the mount-frame ones), a body of mass
    ``m``, centre of mass ``c`` (``r = c - mount_pos``), velocity ``v``, angular velocity
    ``u`` and inertia ``I`` (all in ``S``) feels:

    * gravity ``Q^T g - A`` (the same for every body: returned as the frame's gravity);
    * force ``-m (dw x r + w x (w x r) + 2 w x v)`` (Euler, centrifugal, Coriolis);
    * torque ``-(I dw + w x I w + u x I w + w x I u - I (u x w))`` (the difference between
      Euler's equation in the world and in ``S``).

    Args:
        motion: The mount's motion (:func:`mount_motion`).
        mount_pos: (3,) mount position in ``S``.
        mount_rot: (3, 3) mount rotation in ``S``.
        gravity: (3,) world gravity (m/s^2).
        mass: (n,) body masses (kg).
        com: (n, 3) centres of mass in ``S``.
        inertia: (n, 3, 3) inertia tensors about the centres of mass in ``S`` axes.
        ang_vel: (n, 3) body angular velocities in ``S``.
        lin_vel: (n, 3) centre-of-mass velocities in ``S``.

    Returns:
        ``(gravity_s, wrench)``: the gravity to simulate (3,) and the (n, 6) force and torque
        to apply at each centre of mass (MuJoCo's ``xfrc_applied`` layout).
    """
    Q = mount_rot @ motion.rotation @ mount_rot.T
    gravity_s = Q.T @ (np.asarray(gravity, dtype=float) - motion.acceleration)
    w = mount_rot @ motion.angular_velocity
    dw = mount_rot @ motion.angular_acceleration
    r = com - mount_pos
    wb = np.broadcast_to(w, r.shape)
    force = -mass[:, None] * (
        np.cross(np.broadcast_to(dw, r.shape), r)
        + np.cross(wb, np.cross(wb, r))
        + 2.0 * np.cross(wb, lin_vel)
    )
    Iw = inertia @ w
    Iu = np.einsum("nij,nj->ni", inertia, ang_vel)
    torque = -(
        inertia @ dw
        + np.cross(wb, Iw)
        + np.cross(ang_vel, Iw)
        + np.cross(wb, Iu)
        - np.einsum("nij,nj->ni", inertia, np.cross(ang_vel, wb))
    )
    return gravity_s, np.concatenate([force, torque], axis=1)
