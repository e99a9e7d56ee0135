"""The grasp-synthesis simulation: the hand-object model and the physics steps on it.

One MuJoCo model per object (:func:`synthesis_model`): the detached ``hand`` variant with
finger self-collision, its ``hand_mount`` turned into a mocap body, the object upright on a
free joint, and a virtual table plane that collides with the hand only. The steps the
synthesiser chains: pinned-object stepping, the GraspIt-style finger closing, the hold and
shake tests and the fresh-state restart of a replay.
"""

from __future__ import annotations

import math
import xml.etree.ElementTree as ET
from dataclasses import dataclass
from typing import Final

import mujoco
import numpy as np

from hoi_envs.grasp.grips import (
    PALM_AIM_FRACTIONS,
    PINCH_DEPTHS_M,
    Grip,
    pinch_targets,
)
from hoi_envs.util.rotations import matrix_to_quat, quat_to_matrix
from smplx_assets.contact import ContactModel
from smplx_assets.humanoid.actuation import JOINT_LIMITS
from smplx_assets.humanoid.body import BodySpec
from smplx_assets.humanoid.mjcf import BITS, actuator_names, compile_model
from smplx_assets.humanoid.skeleton import FINGERTIPS, HAND_JOINTS
from smplx_assets.objects.library import ObjectAsset
from smplx_assets.scene import SceneConfig, scene_mjcf

CLOSE_S: Final[float] = 0.4
"""Ramp time of the finger targets from open to closed (s)."""

SETTLE_S: Final[float] = 0.25
"""Time at the closed targets before the reference is taken (s)."""

SQUEEZE_RAD: Final[float] = 0.2
"""How far beyond the contact angle a stopped joint's target is set (rad): the grip
(measured on tripod grips of a 6 cm box: 0.08 and 0.2 rad hold as often, 0.4 less; 0.2 holds
with more finger contacts)."""

STANDOFF_M: Final[float] = 0.005
"""Closest approach of the palm to the object surface when nothing touches earlier (m)."""

N_POWER_ROLLS: Final[int] = 4
N_TRIPOD_ROLLS: Final[int] = 4
"""Wrist rolls per approach direction of the power and the tripod grip: the tripod holds
only within about 45 deg of a roll that puts the thumb-index line across the object."""

REPLAY_OFFSETS_M: Final[tuple[float, ...]] = (0.0, 0.001)
"""Object offsets (m, downwards) of the replay tests: exact, and 1 mm lower, so that
grasps on a knife's edge (passing only from the exact state) are rejected."""

SHAKE_S: Final[float] = 0.5
"""Duration of the shake test (s)."""

SHAKE_AMPLITUDE_M: Final[float] = 0.02
"""Translation amplitude of the shake (m), along a tilted vertical axis."""

SHAKE_ANGLE_RAD: Final[float] = math.radians(5.0)
"""Rotation amplitude of the shake (rad) about a horizontal axis."""

SHAKE_FREQ_HZ: Final[float] = 1.0
"""Shake frequency (Hz): one full period in :data:`SHAKE_S`."""

MAX_SLIP_M: Final[float] = 0.02
"""Largest displacement of the object relative to the wrist during the tests (m)."""

_PALM_BODIES: Final[list[int]] = [
    HAND_JOINTS.index(j)
    for j in ("right_wrist", "right_index1", "right_middle1", "right_ring1", "right_pinky1")
]


_DISTAL: Final[list[list[int]]] = [
    [j]
    if j == 0
    else [
        i
        for i, n in enumerate(HAND_JOINTS)
        if n[:-1] == HAND_JOINTS[j][:-1] and n >= HAND_JOINTS[j]
    ]
    for j in range(len(HAND_JOINTS))
]
"""Per hand joint, itself and the joints distal to it on the same finger."""


THUMB_BODIES: Final[list[int]] = [HAND_JOINTS.index(f"right_thumb{k}") for k in (1, 2, 3)]

GRAVITY: Final[tuple[float, float, float]] = (0.0, 0.0, -9.81)
"""Gravity switched on for the tests (m/s^2), MuJoCo's default."""


def _closed_pose() -> dict[str, tuple[float, float, float]]:
    """Finger hinge targets of the closed hand: flexion at its upper limit, no spread."""
    pose: dict[str, tuple[float, float, float]] = {}
    for joint in HAND_JOINTS[1:]:
        (_, x_hi), _, (_, z_hi) = JOINT_LIMITS[joint]
        if "thumb" in joint:
            # Thumb flexion is about +x and +z together (it points -x+z, the palm faces -y);
            # the CMC (thumb1) also rotates about x to oppose the fingers.
            pose[joint] = (x_hi, 0.0, z_hi)
        else:
            pose[joint] = (0.0, 0.0, z_hi)
    return pose


CLOSED_POSE: Final[dict[str, tuple[float, float, float]]] = _closed_pose()
"""Closing targets (x, y, z hinge angles, rad) per finger joint."""

OPEN_POSE: Final[dict[str, tuple[float, float, float]]] = {
    "right_thumb1": (-0.5, 0.0, 0.0),
    "right_thumb2": (-0.2, 0.0, -0.2),
    "right_thumb3": (-0.2, 0.0, -0.2),
}
"""Open-hand targets where not zero: the thumb swung away from the palm side (``-x``), so
that the palm, not the thumb, meets the object first."""


@dataclass
class GraspSim:
    """The synthesis model and the indices the procedure needs."""

    model: mujoco.MjModel
    data: mujoco.MjData
    obj: ObjectAsset
    mocap: int
    obj_body: int
    hand_bodies: np.ndarray  # (16,) body ids, HAND_JOINTS order
    hand_geoms: np.ndarray
    palm_geoms: np.ndarray  # palm and proximal finger segments: they end the approach
    obj_geoms: np.ndarray
    plane_geom: int
    obj_qpos0: np.ndarray
    act_qpos: np.ndarray  # (48,) qpos address per actuator
    act_dof: np.ndarray
    obj_qpos: int
    obj_dof: int
    tip_sites: np.ndarray
    grips: tuple[Grip, ...]  # power first
    table_z: float
    centre: np.ndarray  # object bounding-box centre (world)
    obj_pos0: np.ndarray


def synthesis_model(
    obj: ObjectAsset, body: BodySpec, contact: ContactModel | str | None = None
) -> GraspSim:
    """The synthesis model of ``obj`` for ``body`` (module docstring) and its indices.

    Args:
        obj: The object.
        body: Body shape.
        contact: Contact model or its name (default
            :data:`~smplx_assets.contact.DEFAULT_CONTACT_MODEL`).
    """
    cfg = SceneConfig(
        variant="hand", body=body, object=obj, table=False, floor=False, contact=contact
    )
    root = scene_mjcf(cfg)
    wb = root.find("worldbody")
    assert wb is not None
    mount = next(b for b in wb.iter("body") if b.get("name") == "hand_mount")
    # NOTE: a mocap body must be a child of the world; its children may carry joints, so the
    # wrist hinges and fingers stay simulated while the mount is moved kinematically.
    mount.set("mocap", "true")
    obj_el = next(b for b in wb.iter("body") if b.get("name") == "object")
    obj_pos0 = np.array([float(v) for v in obj_el.get("pos", "0 0 0").split()])
    table_z = float(obj_pos0[2] + obj.bounds[0][2])
    # Virtual table: collides with the hand only. NOTE: a pair collides iff
    # (contype1 & conaffinity2) or (contype2 & conaffinity1); contype = the object bit with
    # conaffinity 0 meets the hand (whose conaffinity has the object bit) but not the object.
    ET.SubElement(
        wb,
        "geom",
        name="synthesis_table",
        type="plane",
        size="0 0 0.05",
        pos=f"0 0 {table_z:.9g}",
        contype=str(BITS.object),
        conaffinity="0",
        group="4",
    )
    model = compile_model(root)
    data = mujoco.MjData(model)

    def bid(name: str) -> int:
        return mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_BODY, name)

    def gid(name: str) -> int:
        return mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_GEOM, name)

    hand_bodies = np.array([bid(j) for j in HAND_JOINTS])
    hand_geoms = np.flatnonzero(np.isin(model.geom_bodyid, hand_bodies))
    obj_body = bid("object")
    obj_geoms = np.array([gid(f"object_col{k}") for k in range(len(obj.collision_meshes))])
    trn = model.actuator_trnid[:, 0]
    names = actuator_names("hand")
    act_ids = [mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_ACTUATOR, n) for n in names]
    if min(act_ids) < 0 or act_ids != list(range(len(names))):
        raise RuntimeError("hand actuators are missing or out of order in the synthesis model")
    obj_jnt = mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_JOINT, "object_root")
    tip_sites = np.array(
        [mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_SITE, t) for t in FINGERTIPS]
    )
    act_qpos = model.jnt_qposadr[trn].copy()
    grips = (
        _power_grip(model, body),
        _tripod_grip(model, act_qpos, int(hand_bodies[0]), tip_sites, bid("hand_mount")),
    )
    lo, hi = obj.bounds
    return GraspSim(
        model=model,
        data=data,
        obj=obj,
        mocap=int(model.body_mocapid[bid("hand_mount")]),
        obj_body=obj_body,
        hand_bodies=hand_bodies,
        hand_geoms=hand_geoms,
        palm_geoms=np.flatnonzero(np.isin(model.geom_bodyid, hand_bodies[_PALM_BODIES])),
        obj_geoms=obj_geoms,
        plane_geom=gid("synthesis_table"),
        obj_qpos0=model.qpos0[model.jnt_qposadr[obj_jnt] :][:7].copy(),
        act_qpos=act_qpos,
        act_dof=model.jnt_dofadr[trn].copy(),
        obj_qpos=int(model.jnt_qposadr[obj_jnt]),
        obj_dof=int(model.jnt_dofadr[obj_jnt]),
        tip_sites=tip_sites,
        grips=grips,
        table_z=table_z,
        centre=obj_pos0 + (lo + hi) / 2,
        obj_pos0=obj_pos0,
    )


def hand_grips(body: BodySpec) -> tuple[Grip, ...]:
    """The grips of :func:`synthesis_model` (power, tripod) for ``body``'s hand, no object.

    What an env needs to pre-shape the hand for a reference (``Grip.open_ctrl``, hand
    actuator order); the tripod's pinch solve runs once per hand in a process.
    """
    model = compile_model(
        scene_mjcf(SceneConfig(variant="hand", body=body, object=None, table=False, floor=False))
    )

    def bid(name: str) -> int:
        return mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_BODY, name)

    tips = np.array([mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_SITE, t) for t in FINGERTIPS])
    act_qpos = model.jnt_qposadr[model.actuator_trnid[:, 0]].copy()
    return (
        _power_grip(model, body),
        _tripod_grip(model, act_qpos, bid(HAND_JOINTS[0]), tips, bid("hand_mount")),
    )


def _power_grip(model: mujoco.MjModel, body: BodySpec) -> Grip:
    """Fist closing; aim points on the palm surface (box geom of the wrist, mount frame)."""
    (palm,) = body.geoms["right_wrist"]
    cx, cy, cz = palm.pos
    hx, hy, _ = palm.half_size
    points = np.array([[cx + hx - 2 * hx * f, cy - hy, cz] for f in PALM_AIM_FRACTIONS])
    open_ctrl, closed_ctrl = np.zeros(model.nu), np.zeros(model.nu)
    for k, joint in enumerate(HAND_JOINTS[1:], start=1):
        open_ctrl[3 * k : 3 * k + 3] = OPEN_POSE.get(joint, (0.0, 0.0, 0.0))
        closed_ctrl[3 * k : 3 * k + 3] = CLOSED_POSE[joint]
    lo, hi = model.actuator_ctrlrange[:, 0], model.actuator_ctrlrange[:, 1]
    return Grip(
        name="power",
        open_ctrl=open_ctrl,
        closed_ctrl=np.clip(closed_ctrl, lo, hi),
        aim_points=points,
        on_surface=True,
        offsets=(STANDOFF_M,) * len(points),
        n_rolls=N_POWER_ROLLS,
    )


def _tripod_grip(
    model: mujoco.MjModel, act_qpos: np.ndarray, wrist: int, tips: np.ndarray, mount: int
) -> Grip:
    """Thumb-index opposition grip (:func:`~hoi_envs.grasp.grips.pinch_targets`).

    Its aim point is the thumb-index meeting point in the mount frame.
    """
    closed, opened, point = pinch_targets(model, act_qpos, wrist, tips)
    data = mujoco.MjData(model)
    mujoco.mj_kinematics(model, data)  # hinges at zero: wrist frame -> mount frame
    Rm, Rw = data.xmat[mount].reshape(3, 3), data.xmat[wrist].reshape(3, 3)
    p_mount = Rm.T @ (data.xpos[wrist] + Rw @ point - data.xpos[mount])
    return Grip(
        name="tripod",
        open_ctrl=opened,
        closed_ctrl=closed,
        aim_points=np.repeat(p_mount[None], len(PINCH_DEPTHS_M), axis=0),
        on_surface=False,
        offsets=PINCH_DEPTHS_M,
        n_rolls=N_TRIPOD_ROLLS,
    )


def lowest_hand_z(sim: GraspSim) -> float:
    """Lowest world height of any hand collision geom (capsules, boxes, spheres)."""
    m, d = sim.model, sim.data
    low = math.inf
    for g in sim.hand_geoms:
        z = d.geom_xpos[g, 2]
        R = d.geom_xmat[g].reshape(3, 3)
        size = m.geom_size[g]
        gtype = m.geom_type[g]
        if gtype == mujoco.mjtGeom.mjGEOM_CAPSULE:
            z -= abs(R[2, 2]) * size[1] + size[0]
        elif gtype == mujoco.mjtGeom.mjGEOM_BOX:
            z -= float(np.abs(R[2]) @ size)
        else:
            z -= size[0]
        low = min(low, z)
    return low


def contact_bodies(sim: GraspSim) -> np.ndarray:
    """(16,) bool: hand bodies touching the object."""
    d = sim.data
    out = np.zeros(len(HAND_JOINTS), dtype=bool)
    if d.ncon == 0:
        return out
    geom = d.contact.geom
    b1 = sim.model.geom_bodyid[geom[:, 0]]
    b2 = sim.model.geom_bodyid[geom[:, 1]]
    for a, b in ((b1, b2), (b2, b1)):
        hit = a[b == sim.obj_body]
        out |= np.isin(sim.hand_bodies, hit)
    return out


def touching_object(sim: GraspSim, geoms: np.ndarray) -> bool:
    """Whether any of the hand ``geoms`` touches the object."""
    d = sim.data
    if d.ncon == 0:
        return False
    g = d.contact.geom
    hand = np.isin(g, geoms)
    other = np.isin(g, sim.obj_geoms)
    return bool(np.any((hand[:, 0] & other[:, 1]) | (hand[:, 1] & other[:, 0])))


def step_object_held(sim: GraspSim) -> None:
    """One step with the object pinned at its initial pose (kinematically, infinitely stiff).

    NOTE: the scene's ``object_fix`` weld is a soft constraint: the squeezing fingers moved
    the object by 5-10 mm against it, so the object's free joint is reset after each step.
    """
    d = sim.data
    mujoco.mj_step(sim.model, d)
    d.qpos[sim.obj_qpos : sim.obj_qpos + 7] = sim.obj_qpos0
    d.qvel[sim.obj_dof : sim.obj_dof + 6] = 0.0


def close_fingers(sim: GraspSim, grip: Grip) -> None:
    """Auto-grasp under PD (GraspIt-style), the object pinned.

    The targets ramp from the grip's pre-shape to its closing targets; a joint stops when
    its segment or one distal to it touches the object, its target then set
    :data:`SQUEEZE_RAD` beyond the angle reached (so the finger keeps pressing).
    """
    m, d = sim.model, sim.data
    dt = m.opt.timestep
    n_close = round(CLOSE_S / dt)
    ctrl = grip.open_ctrl.copy()
    span = grip.closed_ctrl - grip.open_ctrl
    rate = span / n_close
    unit = span / np.maximum(np.linalg.norm(span.reshape(-1, 3), axis=1).repeat(3), 1e-9)
    lo, hi = m.actuator_ctrlrange[:, 0], m.actuator_ctrlrange[:, 1]
    moving = np.ones(len(HAND_JOINTS), dtype=bool)
    moving[0] = False  # the wrist holds its pose
    for _ in range(n_close + round(SETTLE_S / dt)):
        touch = contact_bodies(sim)
        for j in np.flatnonzero(moving):
            if touch[_DISTAL[j]].any():
                moving[j] = False
                sl = slice(3 * j, 3 * j + 3)
                ctrl[sl] = d.qpos[sim.act_qpos[sl]] + SQUEEZE_RAD * unit[sl]
        mask = moving.repeat(3)
        ctrl[mask] += rate[mask]
        ctrl = np.clip(ctrl, lo, hi)
        ctrl[mask] = np.where(
            span[mask] >= 0,
            np.minimum(ctrl[mask], grip.closed_ctrl[mask]),
            np.maximum(ctrl[mask], grip.closed_ctrl[mask]),
        )
        d.ctrl[:] = ctrl
        step_object_held(sim)


def wrist_pose(sim: GraspSim) -> tuple[np.ndarray, np.ndarray]:
    """World position and rotation of the wrist body."""
    w = sim.hand_bodies[0]
    return sim.data.xpos[w].copy(), sim.data.xmat[w].reshape(3, 3).copy()


def object_pose(sim: GraspSim) -> tuple[np.ndarray, np.ndarray]:
    """World position and rotation of the object body."""
    b = sim.obj_body
    return sim.data.xpos[b].copy(), sim.data.xmat[b].reshape(3, 3).copy()


def object_in_wrist(sim: GraspSim) -> np.ndarray:
    """The object's position in the wrist frame."""
    wp, wR = wrist_pose(sim)
    op, _ = object_pose(sim)
    return wR.T @ (op - wp)


def restart(sim: GraspSim, qpos: np.ndarray, ctrl: np.ndarray, offset: float) -> None:
    """Fresh data with the hand-object configuration of ``qpos``, the object upright.

    The hand mount is moved with the object back to the object's initial upright pose (so
    gravity acts on the grasp as in a replay of the reference with the object upright),
    the object then lowered by ``offset`` (m); at rest, targets ``ctrl``, gravity on, no
    table.
    """
    m, d = sim.model, sim.data
    a = sim.obj_qpos
    p_o, R_o = qpos[a : a + 3], quat_to_matrix(qpos[a + 3 : a + 7])
    p_o0, R_o0 = sim.obj_qpos0[:3], quat_to_matrix(sim.obj_qpos0[3:])
    R_c = R_o0 @ R_o.T
    mount_pos = R_c @ (d.mocap_pos[sim.mocap] - p_o) + p_o0
    mount_R = R_c @ quat_to_matrix(d.mocap_quat[sim.mocap])
    mujoco.mj_resetData(m, d)
    d.qpos[:] = qpos
    d.qpos[a : a + 7] = sim.obj_qpos0
    d.qpos[a + 2] -= offset
    d.mocap_pos[sim.mocap] = mount_pos
    d.mocap_quat[sim.mocap] = matrix_to_quat(mount_R)
    d.ctrl[:] = ctrl
    m.geom_contype[sim.plane_geom] = 0
    m.opt.gravity[:] = GRAVITY
    mujoco.mj_forward(m, d)


SHAKE_AXIS: Final[tuple[float, float, float]] = (
    0.3 / math.hypot(0.3, 1.0),
    0.0,
    1.0 / math.hypot(0.3, 1.0),
)
"""Direction of the shake's translation: the vertical tilted towards world x."""


def shake_gravity(t: float) -> np.ndarray:
    """Gravity in the frame of a mount shaken for ``t`` seconds (the shake test's load).

    The mount moves by ``SHAKE_AMPLITUDE_M * sin(w t)`` along :data:`SHAKE_AXIS` and tilts by
    ``SHAKE_ANGLE_RAD * sin(w t)`` about world x (``w = 2 pi SHAKE_FREQ_HZ``). In its frame the
    object feels gravity minus the mount's acceleration, turned by the tilt:
    ``R(t)^T (g - a(t))``. The rotation's centrifugal and Euler terms (below 0.4 m/s^2 at
    10 cm from the wrist) are left out.

    NOTE: why a load and not a moved mount: the mount is a mocap body, and MuJoCo gives a
    mocap body no velocity, so friction with it never drags the object along (measured: a box
    resting on a mocap plate moved 10 cm at 10 cm/s stays where it was). Shaking the mount
    itself tested only the grip's normal forces, and a grasp whose object stayed behind
    passed with a slip of the shake's amplitude.
    """
    w = 2.0 * math.pi * SHAKE_FREQ_HZ
    s = math.sin(w * t)
    acc = -SHAKE_AMPLITUDE_M * w * w * s * np.asarray(SHAKE_AXIS)
    c, sn = math.cos(SHAKE_ANGLE_RAD * s), math.sin(SHAKE_ANGLE_RAD * s)
    tilt = np.array([[1.0, 0.0, 0.0], [0.0, c, -sn], [0.0, sn, c]])
    return tilt.T @ (np.asarray(GRAVITY) - acc)


def hold(sim: GraspSim, n_steps: int, shake: bool = False) -> float:
    """Step with the current targets; the largest object displacement relative to the wrist.

    Returns the displacement (m), stopping early beyond :data:`MAX_SLIP_M`. ``shake`` loads
    the grasp as a shaken mount would (:func:`shake_gravity`: :data:`SHAKE_AMPLITUDE_M`
    along a tilted vertical, :data:`SHAKE_ANGLE_RAD` about the world x axis,
    :data:`SHAKE_FREQ_HZ`); gravity is :data:`GRAVITY` again at the end.
    """
    m, d = sim.model, sim.data
    mujoco.mj_forward(m, d)
    rel0 = object_in_wrist(sim)
    slip = 0.0
    try:
        for i in range(n_steps):
            if shake:
                m.opt.gravity[:] = shake_gravity((i + 1) * m.opt.timestep)
            mujoco.mj_step(m, d)
            slip = max(slip, float(np.linalg.norm(object_in_wrist(sim) - rel0)))
            if slip > MAX_SLIP_M:
                break
    finally:
        if shake:
            m.opt.gravity[:] = GRAVITY
    return slip
