"""One grasp candidate: approach along a direction, close the fingers, test the hold.

:func:`run_candidate` turns (approach direction, wrist roll, grip, aim point) into an
:class:`Outcome` (the reference pose and its slip) or the reason it failed; the
steps are those of :mod:`hoi_envs.grasp.synthesis` (module docstring, steps 2-5).
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Final

import mujoco
import numpy as np

from hoi_envs.grasp.grips import Grip
from hoi_envs.grasp.hand_sim import (
    GRAVITY,
    MAX_SLIP_M,
    REPLAY_OFFSETS_M,
    SHAKE_S,
    THUMB_BODIES,
    GraspSim,
    close_fingers,
    contact_bodies,
    hold,
    lowest_hand_z,
    object_pose,
    restart,
    step_object_held,
    touching_object,
    wrist_pose,
)
from hoi_envs.util.rotations import matrix_to_quat
from smplx_assets.humanoid.mjcf import BITS

APPROACH_START_M: Final[float] = 0.05
"""The approach starts this far outside the stand-off (m)."""

APPROACH_SPEED: Final[float] = 0.25
"""Palm approach speed (m/s)."""

ELBOW_REACH_M: Final[float] = 0.25
"""Distance from the wrist to the elbow used to drop candidates whose forearm would go
through the table (m)."""

ELBOW_CLEARANCE_M: Final[float] = 0.03
"""Least height of that elbow point above the table top (m)."""

TABLE_MARGIN_M: Final[float] = 0.002
"""Clearance kept between the open hand and the virtual table at the start (m)."""

REFERENCE_SQUEEZE_FRACTION: Final[float] = 0.5
"""The reference hinges lie this fraction of the way from the settled angles to the closing
targets. With the settled angles themselves (0), a replay (targets = reference) keeps only
the grip stored as contact penetration, about half the holding grip: on tripod grips of a
6 cm box 0 held 0 of 82 candidates in the replay, 0.5 held 2-4, 1.0 held 1-2."""


def _hand_orientation(d: np.ndarray, roll: float) -> np.ndarray:
    """Mount rotation (canonical -> world) with the palm normal (-y) along ``-d``.

    The fingers (canonical ``-x``) point along ``f``, perpendicular to ``d``: the world's
    downward direction projected off ``d`` (world x when ``d`` is vertical), rolled by
    ``roll`` about ``d``. Columns: ``R e_x = -f``, ``R e_y = d``, ``R e_z = -f x d``.
    """
    ref = np.array([0.0, 0.0, -1.0])
    f0 = ref - ref.dot(d) * d
    if np.linalg.norm(f0) < 1e-6:
        f0 = np.array([1.0, 0.0, 0.0]) - d[0] * d
    f0 /= np.linalg.norm(f0)
    f = math.cos(roll) * f0 + math.sin(roll) * np.cross(d, f0)
    return np.column_stack([-f, d, np.cross(-f, d)])


def _surface_distance(sim: GraspSim, d: np.ndarray) -> float | None:
    """Distance from the object centre to its surface along ``d`` (None if missed)."""
    reach = 2.0 * float(np.linalg.norm(sim.obj.extents)) + 0.1
    start = sim.centre + reach * d
    group = np.zeros(6, dtype=np.uint8)
    group[3] = 1  # the object's collision geoms
    geomid = np.zeros(1, dtype=np.int32)
    dist = mujoco.mj_ray(sim.model, sim.data, start, -d, group, 1, -1, geomid)
    if dist < 0:
        return None
    return reach - float(dist)


@dataclass(frozen=True)
class Outcome:
    """What one candidate produced."""

    contacts: np.ndarray
    slip: float
    hand_qpos: np.ndarray
    wrist_pos_obj: np.ndarray
    wrist_rot_obj: np.ndarray
    joint_pos_obj: np.ndarray
    fingertip_pos_obj: np.ndarray


def _reset(
    sim: GraspSim, mount_pos: np.ndarray, mount_R: np.ndarray, grip: Grip, table: bool = True
) -> None:
    """Fresh data: the mount at the pose, the hand in the grip's pre-shape, gravity off."""
    m, d = sim.model, sim.data
    mujoco.mj_resetData(m, d)
    d.mocap_pos[sim.mocap] = mount_pos
    d.mocap_quat[sim.mocap] = matrix_to_quat(mount_R)
    d.qpos[sim.act_qpos] = grip.open_ctrl
    d.ctrl[:] = grip.open_ctrl
    m.opt.gravity[:] = 0.0
    m.geom_contype[sim.plane_geom] = BITS.object if table else 0
    mujoco.mj_forward(m, d)


def _start_pose(
    sim: GraspSim, d_app: np.ndarray, R: np.ndarray, grip: Grip, aim: int
) -> np.ndarray | None:
    """Mount position at the start of the approach (None if the ray misses the object)."""
    point = R @ grip.aim_points[aim]
    if grip.on_surface:
        surf = _surface_distance(sim, d_app)
        if surf is None:
            return None
        target = sim.centre + (surf + grip.offsets[aim]) * d_app
    else:
        target = sim.centre + grip.offsets[aim] * d_app
    return target + APPROACH_START_M * d_app - point


def run_candidate(
    sim: GraspSim,
    d_app: np.ndarray,
    roll: float,
    grip: Grip,
    aim: int,
    hold_s: float,
    table: bool,
) -> Outcome | str:
    """Approach, close, record and test one candidate; the reason when it fails.

    Args:
        sim: The synthesis model.
        d_app: Approach direction (object centre -> palm, unit).
        roll: Wrist roll about ``d_app`` (rad).
        grip: The grip type (pre-shape, closing targets, aim points).
        aim: Index into the grip's aim points.
        hold_s: Hold-test duration (s).
        table: Keep the hand above the table (virtual table plane, forearm check).
    """
    m, d = sim.model, sim.data
    dt = m.opt.timestep
    R = _hand_orientation(d_app, roll)
    _reset(sim, sim.centre + d_app, R, grip)  # object at its initial pose for the ray
    mount_pos = _start_pose(sim, d_app, R, grip, aim)
    if mount_pos is None:
        return "ray missed the object"
    if table:
        # Forearm through the table?
        if mount_pos[2] + ELBOW_REACH_M * R[2, 0] < sim.table_z + ELBOW_CLEARANCE_M:
            return "forearm through the table"
        _reset(sim, mount_pos, R, grip)
        lift = max(0.0, sim.table_z + TABLE_MARGIN_M - lowest_hand_z(sim))
        mount_pos = mount_pos + np.array([0.0, 0.0, lift])
    _reset(sim, mount_pos, R, grip, table)
    # Approach along -d until the palm touches or the aim point is reached.
    step = APPROACH_SPEED * dt
    travel = APPROACH_START_M
    while travel > 0:
        step_object_held(sim)
        if touching_object(sim, sim.palm_geoms):
            break
        mv = min(step, travel)
        travel -= mv
        d.mocap_pos[sim.mocap] -= mv * d_app
    close_fingers(sim, grip)
    # Hold with the closing targets: the object released, gravity on, the table gone.
    m.geom_contype[sim.plane_geom] = 0
    m.opt.gravity[:] = GRAVITY
    slip = hold(sim, round(hold_s / dt))
    if slip > MAX_SLIP_M:
        return "dropped (closing targets)"
    # The reference pose: the settled hinges moved REFERENCE_SQUEEZE_FRACTION of the way to
    # the closing targets, so that a replay with targets = the reference keeps a grip.
    q = d.qpos[sim.act_qpos]
    lo, hi = m.actuator_ctrlrange[:, 0], m.actuator_ctrlrange[:, 1]
    hand_qpos = np.clip(q + REFERENCE_SQUEEZE_FRACTION * (d.ctrl - q), lo, hi)
    settled = d.qpos.copy()
    settled[sim.act_qpos] = hand_qpos
    # Replay as a user of the reference would: a fresh state (no solver warm start) with
    # this pose at rest, PD targets = the reference pose. NOTE: continuing from the hold's
    # state instead let marginal grasps pass here and fail in a fresh model.
    slip = 0.0
    ref: dict[str, np.ndarray] = {}
    for offset in REPLAY_OFFSETS_M:
        restart(sim, settled, hand_qpos, offset)
        if not ref:
            ref = _record(sim, hand_qpos)
            thumb_or_palm = ref["contacts"][0] or ref["contacts"][THUMB_BODIES].any()
            if ref["contacts"].sum() < 2 or not thumb_or_palm:
                return "too few contacts"
        slip = max(slip, hold(sim, round(hold_s / dt)))
        if slip > MAX_SLIP_M:
            return "dropped (targets = reference pose)"
    slip = max(slip, hold(sim, round(SHAKE_S / dt), shake=True))
    if slip > MAX_SLIP_M:
        return "lost in the shake"
    return Outcome(slip=slip, **ref)


def _record(sim: GraspSim, hand_qpos: np.ndarray) -> dict[str, np.ndarray]:
    """The reference at the current (replay start) state, in the object frame."""
    d = sim.data
    op, oR = object_pose(sim)
    wp, wR = wrist_pose(sim)
    return {
        "contacts": contact_bodies(sim),
        "hand_qpos": hand_qpos.copy(),
        "wrist_pos_obj": oR.T @ (wp - op),
        "wrist_rot_obj": oR.T @ wR,
        "joint_pos_obj": (d.xpos[sim.hand_bodies] - op) @ oR,
        "fingertip_pos_obj": (d.site_xpos[sim.tip_sites] - op) @ oR,
    }
