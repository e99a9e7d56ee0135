"""A wrist target pose the latent env keeps, and the proportional steering of the wrist to it.

With ``wrist_control`` the six twist actions of
:class:`~hoi_agents.hierarchical.latent_env.LatentGraspEnv` ask for a wrist velocity. With
``wrist_target`` as well (ours, not the paper's) they move a wrist target pose instead, which
the env keeps from decision to decision, and the env steers the wrist towards it
(:func:`wrist_twist`, the error closed at ``error / TIME_CONSTANT_S``). The target is the
controller's memory in the env's state, and the observation shows it (the error of the wrist to
it): a policy that holds its action at zero holds the wrist where it was put, pushed or not,
and a controller deciding from the observation alone can hold, approach and lift. Without it a
held wrist pose lives only in the controller (the scripted grasp's frozen target), which a
policy cloned from that controller cannot see.

All functions are pure; poses are world positions ``(3,)`` and rotation matrices ``(3, 3)``,
twist and error vectors are given in the humanoid's heading frame ``H`` (columns: its axes in
world), linear part first.
"""

from __future__ import annotations

from typing import Final

import numpy as np
from scipy.spatial.transform import Rotation

TIME_CONSTANT_S: Final[float] = 0.4
"""Time constant (s) of the proportional wrist steering: the twist asks for the remaining
error divided by it (ours: faster steering, 0.3 s, left the scripted grasp's wrist 4-9 cm off
the sphere's reference)."""
TARGET_LEASH_M: Final[float] = 0.15
"""Largest distance (m) the kept target may lead the wrist (ours): a target the arm cannot
follow is pulled back to this distance, so it cannot wind up far beyond the arm's reach. The
steering's lag at full speed is ``TIME_CONSTANT_S x WRIST_SPEED`` = 0.12 m."""
TARGET_LEASH_RAD: Final[float] = 0.6
"""Largest angle (rad) the kept target may lead the wrist's orientation (ours; the lag at full
turn rate is 0.4 rad)."""


def rotation_error(target_rot: np.ndarray, rot: np.ndarray) -> np.ndarray:
    """Rotation vector ``(3,)`` (world) that turns ``rot`` into ``target_rot``."""
    return Rotation.from_matrix(np.asarray(target_rot) @ np.asarray(rot).T).as_rotvec()


def wrist_twist(pos: np.ndarray, rot: np.ndarray, target_pos: np.ndarray,
                target_rot: np.ndarray, heading: np.ndarray, speed: float, turn_speed: float,
                time_constant: float = TIME_CONSTANT_S) -> np.ndarray:  # fmt: skip
    """The twist action (``(6,)``, in [-1, 1]) that steers a wrist pose towards a target.

    Args:
        pos: ``(3,)`` wrist position (world).
        rot: ``(3, 3)`` wrist rotation (world).
        target_pos: ``(3,)`` target position (world).
        target_rot: ``(3, 3)`` target rotation (world).
        heading: ``(3, 3)`` heading frame the twist actions are given in.
        speed: m/s per unit linear action (``wrist_speed``).
        turn_speed: rad/s per unit angular action (``wrist_turn_speed``).
        time_constant: The error is asked to close at ``error / time_constant``.

    Returns:
        Linear then angular action, each clipped to [-1, 1].
    """
    H = np.asarray(heading, dtype=np.float64)
    err = np.asarray(target_pos, dtype=np.float64) - np.asarray(pos, dtype=np.float64)
    lin = H.T @ err / (time_constant * speed)
    ang = H.T @ rotation_error(target_rot, rot) / (time_constant * turn_speed)
    return np.clip(np.concatenate((lin, ang)), -1.0, 1.0)


def advance_target(target_pos: np.ndarray, target_rot: np.ndarray, action: np.ndarray,
                   heading: np.ndarray, step_m: float,
                   step_rad: float) -> tuple[np.ndarray, np.ndarray]:  # fmt: skip
    """The target moved by one decision's action.

    Args:
        target_pos: ``(3,)`` target position (world).
        target_rot: ``(3, 3)`` target rotation (world).
        action: ``(6,)`` linear then angular action in [-1, 1] (heading frame).
        heading: ``(3, 3)`` heading frame.
        step_m: Distance (m) a unit linear action moves the target in one decision.
        step_rad: Angle (rad) a unit angular action turns it in one decision.

    Returns:
        The new position and rotation; the turn is applied in world axes (left-multiplied).
    """
    H = np.asarray(heading, dtype=np.float64)
    a = np.clip(np.asarray(action, dtype=np.float64), -1.0, 1.0)
    pos = np.asarray(target_pos, dtype=np.float64) + step_m * (H @ a[:3])
    turn = Rotation.from_rotvec(step_rad * (H @ a[3:6])).as_matrix()
    return pos, turn @ np.asarray(target_rot, dtype=np.float64)


def leash_target(target_pos: np.ndarray, target_rot: np.ndarray, pos: np.ndarray,
                 rot: np.ndarray, max_m: float = TARGET_LEASH_M,
                 max_rad: float = TARGET_LEASH_RAD) -> tuple[np.ndarray, np.ndarray]:  # fmt: skip
    """The target pulled back to within ``max_m`` and ``max_rad`` of the wrist pose.

    A target within both limits is returned unchanged; one beyond is moved onto the limit
    along the straight line (position) or the shortest turn (rotation) from the wrist.
    """
    p = np.asarray(pos, dtype=np.float64)
    r = np.asarray(rot, dtype=np.float64)
    off = np.asarray(target_pos, dtype=np.float64) - p
    dist = float(np.linalg.norm(off))
    out_pos = p + off * (max_m / dist) if dist > max_m else p + off
    turn = rotation_error(target_rot, r)
    angle = float(np.linalg.norm(turn))
    if angle > max_rad:
        out_rot = Rotation.from_rotvec(turn * (max_rad / angle)).as_matrix() @ r
    else:
        out_rot = np.asarray(target_rot, dtype=np.float64).copy()
    return out_pos, out_rot


def target_error(target_pos: np.ndarray, target_rot: np.ndarray, pos: np.ndarray,
                 rot: np.ndarray, heading: np.ndarray) -> np.ndarray:  # fmt: skip
    """``(6,)`` target minus wrist in the heading frame: position (m), then rotation vector."""
    H = np.asarray(heading, dtype=np.float64)
    lin = H.T @ (np.asarray(target_pos, dtype=np.float64) - np.asarray(pos, dtype=np.float64))
    return np.concatenate((lin, H.T @ rotation_error(target_rot, rot)))


def move_target_action(target_pos: np.ndarray, target_rot: np.ndarray, goal_pos: np.ndarray,
                       goal_rot: np.ndarray, heading: np.ndarray, step_m: float,
                       step_rad: float) -> np.ndarray:  # fmt: skip
    """The action (``(6,)``, in [-1, 1]) that moves the target towards a goal pose.

    Exactly onto the goal when it lies within one decision's steps (``step_m``, ``step_rad``),
    else at the full rate of the clipped axes.
    """
    err = target_error(goal_pos, goal_rot, target_pos, target_rot, heading)
    return np.clip(np.concatenate((err[:3] / step_m, err[3:] / step_rad)), -1.0, 1.0)
