"""Physics grasp-reference synthesis: hand pose references Ψ for any library object.

The paper takes its hand-object pose references Ψ = (θ̄_h, t̄_h, T̄_o) from GRAB (section 3,
appendix B.2). Without GRAB, :func:`synthesize_grasps` finds references for any object by
simulation, and :func:`load_grasps` caches them per object.

Procedure (one MuJoCo model: the detached ``hand`` variant with finger self-collision, its
``hand_mount`` turned into a mocap body, the object upright on a free joint):

1. **Candidates.** Approach directions ``d`` (unit vectors from the object centre to the
   palm): straight from above, then rings at :data:`RING_ELEVATIONS_DEG` with a seeded
   azimuth offset. Each direction gets :data:`N_ROLLS` wrist rolls about ``d`` and one
   candidate per palm aim point (:data:`PALM_AIM_FRACTIONS`). The palm normal (canonical
   ``-y``) points at the object centre. Candidates whose forearm would go through the table
   (an elbow point :data:`ELBOW_REACH_M` up the forearm lower than
   :data:`ELBOW_CLEARANCE_M` above the table top) are dropped.
2. **Approach.** The aim point starts :data:`APPROACH_START_M` outside the stand-off on the
   ray to the object centre (surface from ``mj_ray`` on the collision geoms) and moves in
   at :data:`APPROACH_SPEED`, hand open (:data:`OPEN_POSE`: thumb swung away), until the
   palm or a proximal phalanx touches the object or the palm is :data:`STANDOFF_M` from the
   surface. Gravity is off and the object is pinned. A virtual table plane at the object's
   lowest point collides with the hand only; a hand that cannot clear it is raised.
3. **Close.** GraspIt-style auto-grasp under PD (:func:`_close_fingers`): finger targets
   ramp to :data:`CLOSED_POSE` over :data:`CLOSE_S`; a joint stops when its segment or a
   distal one touches, its target then :data:`SQUEEZE_RAD` beyond; :data:`SETTLE_S` to settle.
4. **Hold with the closing targets.** The object released, the table removed, gravity on,
   nothing else changed, for ``hold_s`` (the paper's 0.5 s success window,
   :data:`GRASP_HOLD_S`): the object must stay within :data:`MAX_SLIP_M` of its pose relative
   to the wrist. The settled, loaded state is the reference Ψ (hinges, wrist pose and
   hand-object contacts in the object frame).
5. **Replay test.** As a user of Ψ would: fresh simulation state, the object upright at its
   initial pose with the hand placed by Ψ, velocities zero, PD targets = the reference pose,
   gravity on, no table, ``hold_s`` again (also with the object 1 mm lower,
   :data:`REPLAY_OFFSETS_M`), then a shake of the mount
   (:data:`SHAKE_AMPLITUDE_M`, :data:`SHAKE_ANGLE_RAD`, :data:`SHAKE_FREQ_HZ`, :data:`SHAKE_S`).
6. **Keep.** Holding grasps with at least two contact bodies, one of them the thumb or the
   palm, are ranked by :func:`grasp_score`; the best ``n_keep`` distinct ones are returned.

Two tiers: the search above keeps the hand above the table (``table_clear``). Only if no
candidate of it holds is it repeated without the virtual table, over the whole sphere of
directions (:data:`LOWER_RING_ELEVATIONS_DEG`, plus straight from below). NOTE: MuJoCo's
soft contacts let friction-held objects creep out of the light fingers (measured: ~4 cm/s
with 4-40 N of grip; higher friction did not help, ``noslip`` did), and the replay keeps
only the grip stored as contact penetration; so friction-only grasps of the box and the
upright cylinder (vertical faces, no way under them on a table) fail, and those objects get
table-free references that support them from below. Everything is deterministic for a seed.
"""

from __future__ import annotations

import hashlib
import json
import math
import os
import xml.etree.ElementTree as ET
import zipfile
from dataclasses import dataclass
from pathlib import Path
from typing import Final

import mujoco
import numpy as np

from hoi_envs.util.io import cache_dir as io_cache_dir
from hoi_envs.util.io import write_npz
from hoi_envs.util.rotations import matrix_to_axis_angle, matrix_to_quat, quat_to_matrix
from smplx_assets.humanoid.actuation import JOINT_LIMITS
from smplx_assets.humanoid.body import BodySpec, neutral_body
from smplx_assets.humanoid.mjcf import BITS, actuator_names, compile_model
from smplx_assets.humanoid.pose import PoseConverter
from smplx_assets.humanoid.skeleton import FINGERTIPS, HAND_JOINTS
from smplx_assets.objects.library import ObjectAsset, load_object
from smplx_assets.scene import SceneConfig, scene_mjcf

__all__ = [
    "FILE_FORMAT_VERSION",
    "GRASP_HOLD_S",
    "SYNTHESIZER_VERSION",
    "GraspReference",
    "GraspSynthesisError",
    "approach_directions",
    "cache_key",
    "grasp_score",
    "load_grasps",
    "load_references",
    "save_references",
    "synthesize_grasps",
]

SYNTHESIZER_VERSION: Final[int] = 1
"""Bump when the procedure changes: it is part of the cache key."""

FILE_FORMAT_VERSION: Final[int] = 1
"""Version of the ``.npz`` layout written by :meth:`GraspReference.to_npz`."""

GRASP_HOLD_S: Final[float] = 0.5
"""Grasp success window (s): the object is held for 0.5 s without dropping (paper section
4.1 and appendix C)."""

RING_ELEVATIONS_DEG: Final[tuple[float, ...]] = (10.0, 45.0)
"""Elevations (deg above the horizontal) of the rings of approach directions after the
straight-from-above one (table-clear search)."""

LOWER_RING_ELEVATIONS_DEG: Final[tuple[float, ...]] = (-45.0, 0.0, 45.0)
"""Rings of the fallback search without a table (after straight from above and below)."""

N_ROLLS: Final[int] = 4
"""Wrist rolls about the approach direction tried per direction (evenly spaced)."""

PALM_AIM_FRACTIONS: Final[tuple[float, ...]] = (0.5, 0.75, 1.0)
"""Where on the palm (fraction of the way from the wrist to the finger bases) the object
centre is aimed at; one candidate per value (mid-palm power grasp ... finger-base wrap)."""

STANDOFF_M: Final[float] = 0.005
"""Closest approach of the palm to the object surface when nothing touches earlier (m)."""

APPROACH_START_M: Final[float] = 0.05
"""The approach starts this far outside the stand-off (m)."""

APPROACH_SPEED: Final[float] = 0.25
"""Palm approach speed (m/s)."""

CLOSE_S: Final[float] = 0.4
"""Ramp time of the finger targets from open to closed (s)."""

SETTLE_S: Final[float] = 0.25
"""Time at the closed targets before the reference is taken (s)."""

SQUEEZE_RAD: Final[float] = 0.08
"""How far beyond the contact angle a stopped joint's target is set (rad): the grip."""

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

ELBOW_REACH_M: Final[float] = 0.25
"""Distance from the wrist to the elbow used to drop candidates whose forearm would go
through the table (m)."""

ELBOW_CLEARANCE_M: Final[float] = 0.03
"""Least height of that elbow point above the table top (m)."""

TABLE_MARGIN_M: Final[float] = 0.002
"""Clearance kept between the open hand and the virtual table at the start (m)."""

DEDUP_POS_M: Final[float] = 0.015
DEDUP_ANGLE_RAD: Final[float] = math.radians(20.0)
"""Two kept grasps must differ by more than this in wrist position or rotation."""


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


_THUMB: Final[list[int]] = [HAND_JOINTS.index(f"right_thumb{k}") for k in (1, 2, 3)]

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


class GraspSynthesisError(RuntimeError):
    """No candidate grasp held the object."""


# --------------------------------------------------------------------------- the reference


_ARRAY_FIELDS: Final[dict[str, tuple[int, ...]]] = {
    "hand_qpos": (48,),
    "hand_pose_aa": (16, 3),
    "wrist_pos_obj": (3,),
    "wrist_rot_obj": (3, 3),
    "joint_pos_obj": (16, 3),
    "fingertip_pos_obj": (5, 3),
    "target_contacts": (16,),
    "object_pose": (7,),
}


@dataclass(frozen=True, eq=False)
class GraspReference:
    """One hand-object pose reference Ψ (paper section 3: θ̄_h, t̄_h, T̄_o and contacts).

    Attributes:
        object_name: The object's library name.
        hand_qpos: (48,) hinge angles of the ``hand`` variant in actuator order
            (:data:`~smplx_assets.humanoid.skeleton.HAND_JOINTS`, hinges x, y, z). The wrist's three
            are relative to the hand mount (about zero for synthesised grasps); the wrist's
            rotation relative to the object is ``wrist_rot_obj``.
        hand_pose_aa: (16, 3) SMPL-X axis-angle: ``[0]`` the wrist's rotation in the object
            frame, ``[1:]`` the fingers' parent-relative rotations (``right_hand_pose``).
        wrist_pos_obj: (3,) wrist joint position in the object frame (m).
        wrist_rot_obj: (3, 3) wrist body rotation in the object frame.
        joint_pos_obj: (16, 3) hand joint positions in the object frame (HAND_JOINTS order).
        fingertip_pos_obj: (5, 3) fingertip positions (FINGERTIPS order) in the object frame.
        target_contacts: (16,) bool, which hand bodies touch the object (HAND_JOINTS order).
        object_pose: (7,) object position + quaternion (w, x, y, z) when the reference was
            taken, in the world; the identity for synthesised references (object frame).
        score: Quality score (:func:`grasp_score`; higher is better).
        approach: How the grasp was made, e.g. ``"table_dir03_roll1_aim2"``.
        table_clear: Whether the hand stayed above the object's lowest point and the forearm
            above the table, i.e. the grasp is reachable with the object on a table.
    """

    object_name: str
    hand_qpos: np.ndarray
    hand_pose_aa: np.ndarray
    wrist_pos_obj: np.ndarray
    wrist_rot_obj: np.ndarray
    joint_pos_obj: np.ndarray
    fingertip_pos_obj: np.ndarray
    target_contacts: np.ndarray
    object_pose: np.ndarray
    score: float
    approach: str
    table_clear: bool = True

    def __post_init__(self) -> None:
        for name, shape in _ARRAY_FIELDS.items():
            dtype = bool if name == "target_contacts" else float
            value = np.array(getattr(self, name), dtype=dtype)
            if value.shape != shape:
                raise ValueError(
                    f"GraspReference.{name} must have shape {shape}, got {value.shape}"
                )
            if dtype is float and not np.all(np.isfinite(value)):
                raise ValueError(f"GraspReference.{name} contains non-finite values")
            value.setflags(write=False)
            object.__setattr__(self, name, value)

    def to_npz(self, path: os.PathLike | str) -> None:
        """Write this reference as a version-:data:`FILE_FORMAT_VERSION` ``.npz``."""
        save_references(path, [self])

    @classmethod
    def from_npz(cls, path: os.PathLike | str, index: int = 0) -> GraspReference:
        """Read reference ``index`` of a file from :meth:`to_npz` / :func:`save_references`.

        Raises:
            ValueError: The file is unreadable, of another format version, or lacks a key or
                has one of the wrong shape (the message names the file and the key).
        """
        refs = load_references(path)
        if not 0 <= index < len(refs):
            raise ValueError(f"grasp file {path}: index {index} out of range [0, {len(refs)})")
        return refs[index]


def save_references(path: os.PathLike | str, refs: list[GraspReference]) -> None:
    """Write references to one ``.npz`` (arrays stacked on a leading axis), atomically."""
    if not refs:
        raise ValueError("save_references needs at least one reference")
    data: dict[str, np.ndarray] = {
        "format_version": np.array(FILE_FORMAT_VERSION),
        "object_name": np.array([r.object_name for r in refs]),
        "score": np.array([r.score for r in refs], dtype=float),
        "approach": np.array([r.approach for r in refs]),
        "table_clear": np.array([r.table_clear for r in refs], dtype=bool),
    }
    for name in _ARRAY_FIELDS:
        data[name] = np.stack([getattr(r, name) for r in refs])
    write_npz(path, **data)


def load_references(path: os.PathLike | str) -> list[GraspReference]:
    """Read every reference of a file written by :func:`save_references`.

    Raises:
        ValueError: The file is unreadable, of another format version, or lacks a key or
            has one of the wrong shape (the message names the file and the key).
    """
    try:
        npz = np.load(path, allow_pickle=False)
    except (OSError, ValueError, zipfile.BadZipFile, EOFError) as e:
        raise ValueError(f"grasp file {path}: not a readable .npz ({e})") from e
    with npz:

        def get(key: str) -> np.ndarray:
            if key not in npz.files:
                raise ValueError(f"grasp file {path}: missing key {key!r} (has {npz.files})")
            try:
                return npz[key]
            except ValueError as e:
                raise ValueError(f"grasp file {path}: key {key!r} is unreadable ({e})") from e

        version = get("format_version")
        if version.shape != () or int(version) != FILE_FORMAT_VERSION:
            raise ValueError(
                f"grasp file {path}: key 'format_version' is {version.tolist()}, this code "
                f"reads version {FILE_FORMAT_VERSION}"
            )
        names = get("object_name")
        if names.ndim != 1 or len(names) == 0:
            raise ValueError(
                f"grasp file {path}: key 'object_name' must be a non-empty 1-D array, "
                f"got shape {names.shape}"
            )
        n = len(names)
        arrays: dict[str, np.ndarray] = {}
        for key, shape in (
            *_ARRAY_FIELDS.items(),
            ("score", ()),
            ("approach", ()),
            ("table_clear", ()),
        ):
            a = get(key)
            if a.shape != (n, *shape):
                raise ValueError(
                    f"grasp file {path}: key {key!r} must have shape {(n, *shape)}, got {a.shape}"
                )
            if key not in ("approach", "target_contacts", "table_clear") and not np.issubdtype(
                a.dtype, np.number
            ):
                raise ValueError(f"grasp file {path}: key {key!r} must be numeric, got {a.dtype}")
            arrays[key] = a
    refs = []
    for i in range(n):
        try:
            refs.append(
                GraspReference(
                    object_name=str(names[i]),
                    score=float(arrays["score"][i]),
                    approach=str(arrays["approach"][i]),
                    table_clear=bool(arrays["table_clear"][i]),
                    **{k: arrays[k][i] for k in _ARRAY_FIELDS},
                )
            )
        except ValueError as e:
            raise ValueError(f"grasp file {path}: reference {i}: {e}") from e
    return refs


# --------------------------------------------------------------------------- the model


@dataclass
class _Sim:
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
    palm_points: np.ndarray  # (len(PALM_AIM_FRACTIONS), 3) aim points, mount frame
    open_ctrl: np.ndarray
    closed_ctrl: np.ndarray
    table_z: float
    centre: np.ndarray  # object bounding-box centre (world)
    obj_pos0: np.ndarray


def _synthesis_model(obj: ObjectAsset, body: BodySpec) -> _Sim:
    root = scene_mjcf(SceneConfig(variant="hand", body=body, object=obj, table=False, floor=False))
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
    # Palm point: on the palm surface (box geom of the wrist), towards the finger bases.
    (palm,) = body.geoms["right_wrist"]
    cx, cy, cz = palm.pos
    hx, hy, _ = palm.half_size
    palm_points = np.array([[cx + hx - 2 * hx * f, cy - hy, cz] for f in PALM_AIM_FRACTIONS])
    open_ctrl = np.zeros(model.nu)
    for k, joint in enumerate(HAND_JOINTS[1:], start=1):
        open_ctrl[3 * k : 3 * k + 3] = OPEN_POSE.get(joint, (0.0, 0.0, 0.0))
    closed_ctrl = np.zeros(model.nu)
    for k, joint in enumerate(HAND_JOINTS[1:], start=1):
        closed_ctrl[3 * k : 3 * k + 3] = CLOSED_POSE[joint]
    closed_ctrl = np.clip(
        closed_ctrl, model.actuator_ctrlrange[:, 0], model.actuator_ctrlrange[:, 1]
    )
    lo, hi = obj.bounds
    return _Sim(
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
        act_qpos=model.jnt_qposadr[trn].copy(),
        act_dof=model.jnt_dofadr[trn].copy(),
        obj_qpos=int(model.jnt_qposadr[obj_jnt]),
        obj_dof=int(model.jnt_dofadr[obj_jnt]),
        tip_sites=np.array(
            [mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_SITE, t) for t in FINGERTIPS]
        ),
        palm_points=palm_points,
        open_ctrl=open_ctrl,
        closed_ctrl=closed_ctrl,
        table_z=table_z,
        centre=obj_pos0 + (lo + hi) / 2,
        obj_pos0=obj_pos0,
    )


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


def approach_directions(n: int, seed: int, *, lower: bool = False) -> list[np.ndarray]:
    """``n`` unit approach directions (object centre -> palm).

    The first is straight from above (then straight from below when ``lower``); the others
    are spread over the rings at :data:`RING_ELEVATIONS_DEG` (or
    :data:`LOWER_RING_ELEVATIONS_DEG` when ``lower``), evenly in azimuth with a seeded
    offset per ring.
    """
    if n < 1:
        raise ValueError(f"n_directions must be >= 1, got {n}")
    rng = np.random.default_rng(seed)
    dirs = [np.array([0.0, 0.0, 1.0])]
    if lower and n > 1:
        dirs.append(np.array([0.0, 0.0, -1.0]))
    rings = LOWER_RING_ELEVATIONS_DEG if lower else RING_ELEVATIONS_DEG
    rest = n - len(dirs)
    for r, elev in enumerate(rings):
        count = rest // len(rings) + (1 if r < rest % len(rings) else 0)
        offset = rng.uniform(0.0, 2.0 * math.pi)
        e = math.radians(elev)
        for k in range(count):
            az = offset + 2.0 * math.pi * k / count
            dirs.append(
                np.array([math.cos(e) * math.cos(az), math.cos(e) * math.sin(az), math.sin(e)])
            )
    return dirs


def _surface_distance(sim: _Sim, d: np.ndarray) -> float | None:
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


def _lowest_hand_z(sim: _Sim) -> float:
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


def _contact_bodies(sim: _Sim) -> np.ndarray:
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


def _touching_object(sim: _Sim, geoms: np.ndarray) -> bool:
    """Whether any of the hand ``geoms`` touches the object."""
    d = sim.data
    if d.ncon == 0:
        return False
    g = d.contact.geom
    hand = np.isin(g, geoms)
    other = np.isin(g, sim.obj_geoms)
    return bool(np.any((hand[:, 0] & other[:, 1]) | (hand[:, 1] & other[:, 0])))


def _step_object_held(sim: _Sim) -> None:
    """One step with the object pinned at its initial pose (kinematically, infinitely stiff).

    NOTE: the scene's ``object_fix`` weld is a soft constraint: the squeezing fingers moved
    the object by 5-10 mm against it, so the object's free joint is reset after each step.
    """
    d = sim.data
    mujoco.mj_step(sim.model, d)
    d.qpos[sim.obj_qpos : sim.obj_qpos + 7] = sim.obj_qpos0
    d.qvel[sim.obj_dof : sim.obj_dof + 6] = 0.0


def _close_fingers(sim: _Sim) -> None:
    """Auto-grasp under PD (GraspIt-style), the object pinned.

    The finger targets ramp from open to closed; a joint stops when its segment or one
    distal to it touches the object, its target then set :data:`SQUEEZE_RAD` beyond the
    angle reached (so the finger keeps pressing).
    """
    m, d = sim.model, sim.data
    dt = m.opt.timestep
    n_close = round(CLOSE_S / dt)
    ctrl = sim.open_ctrl.copy()
    span = sim.closed_ctrl - sim.open_ctrl
    rate = span / n_close
    unit = span / np.maximum(np.linalg.norm(span.reshape(-1, 3), axis=1).repeat(3), 1e-9)
    lo, hi = m.actuator_ctrlrange[:, 0], m.actuator_ctrlrange[:, 1]
    moving = np.ones(len(HAND_JOINTS), dtype=bool)
    moving[0] = False  # the wrist holds its pose
    for _ in range(n_close + round(SETTLE_S / dt)):
        touch = _contact_bodies(sim)
        for j in np.flatnonzero(moving):
            if touch[_DISTAL[j]].any():
                moving[j] = False
                sl = slice(3 * j, 3 * j + 3)
                ctrl[sl] = d.qpos[sim.act_qpos[sl]] + SQUEEZE_RAD * unit[sl]
        mask = moving.repeat(3)
        ctrl[mask] += rate[mask]
        ctrl = np.clip(ctrl, np.minimum(lo, sim.closed_ctrl), hi)
        ctrl[mask] = np.where(
            span[mask] >= 0,
            np.minimum(ctrl[mask], sim.closed_ctrl[mask]),
            np.maximum(ctrl[mask], sim.closed_ctrl[mask]),
        )
        d.ctrl[:] = ctrl
        _step_object_held(sim)


def _wrist_pose(sim: _Sim) -> tuple[np.ndarray, np.ndarray]:
    w = sim.hand_bodies[0]
    return sim.data.xpos[w].copy(), sim.data.xmat[w].reshape(3, 3).copy()


def _object_pose(sim: _Sim) -> tuple[np.ndarray, np.ndarray]:
    b = sim.obj_body
    return sim.data.xpos[b].copy(), sim.data.xmat[b].reshape(3, 3).copy()


def _obj_in_wrist(sim: _Sim) -> np.ndarray:
    wp, wR = _wrist_pose(sim)
    op, _ = _object_pose(sim)
    return wR.T @ (op - wp)


@dataclass(frozen=True)
class _Outcome:
    """What one candidate produced."""

    contacts: np.ndarray
    slip: float
    hand_qpos: np.ndarray
    wrist_pos_obj: np.ndarray
    wrist_rot_obj: np.ndarray
    joint_pos_obj: np.ndarray
    fingertip_pos_obj: np.ndarray


def _reset(sim: _Sim, mount_pos: np.ndarray, mount_R: np.ndarray, table: bool = True) -> None:
    m, d = sim.model, sim.data
    mujoco.mj_resetData(m, d)
    d.mocap_pos[sim.mocap] = mount_pos
    d.mocap_quat[sim.mocap] = matrix_to_quat(mount_R)
    d.ctrl[:] = sim.open_ctrl
    m.opt.gravity[:] = 0.0
    m.geom_contype[sim.plane_geom] = BITS.object if table else 0
    mujoco.mj_forward(m, d)


def _run_candidate(
    sim: _Sim, d_app: np.ndarray, roll: float, aim: int, hold_s: float, table: bool
) -> _Outcome | str:
    """Approach, close, record and test one candidate; the reason when it fails.

    Args:
        sim: The synthesis model.
        d_app: Approach direction (object centre -> palm, unit).
        roll: Wrist roll about ``d_app`` (rad).
        aim: Index into :data:`PALM_AIM_FRACTIONS`.
        hold_s: Hold-test duration (s).
        table: Keep the hand above the table (virtual table plane, forearm check).
    """
    m, d = sim.model, sim.data
    dt = m.opt.timestep
    R = _hand_orientation(d_app, roll)
    # Forearm through the table?
    arm = R[:, 0]
    _reset(sim, sim.centre + d_app, R)  # object at its initial pose for the ray
    surf = _surface_distance(sim, d_app)
    if surf is None:
        return "ray missed the object"
    palm_target = sim.centre + (surf + STANDOFF_M) * d_app
    start = palm_target + APPROACH_START_M * d_app
    mount_pos = start - R @ sim.palm_points[aim]
    if table:
        if mount_pos[2] + ELBOW_REACH_M * arm[2] < sim.table_z + ELBOW_CLEARANCE_M:
            return "forearm through the table"
        _reset(sim, mount_pos, R)
        lift = max(0.0, sim.table_z + TABLE_MARGIN_M - _lowest_hand_z(sim))
        mount_pos = mount_pos + np.array([0.0, 0.0, lift])
    _reset(sim, mount_pos, R, table)
    # Approach along -d until contact or the stand-off.
    step = APPROACH_SPEED * dt
    travel = APPROACH_START_M
    while travel > 0:
        _step_object_held(sim)
        if _touching_object(sim, sim.palm_geoms):
            break
        mv = min(step, travel)
        travel -= mv
        d.mocap_pos[sim.mocap] -= mv * d_app
    _close_fingers(sim)
    # Hold with the closing targets: the object released, gravity on, the table gone.
    m.geom_contype[sim.plane_geom] = 0
    m.opt.gravity[:] = GRAVITY
    slip = _hold(sim, round(hold_s / dt))
    if slip > MAX_SLIP_M:
        return "dropped (closing targets)"
    mujoco.mj_forward(m, d)
    contacts = _contact_bodies(sim)
    thumb_or_palm = contacts[0] or contacts[_THUMB].any()
    if contacts.sum() < 2 or not thumb_or_palm:
        return "too few contacts"
    # The reference: this instant, in the object frame.
    hand_qpos = d.qpos[sim.act_qpos].copy()
    op, oR = _object_pose(sim)
    wp, wR = _wrist_pose(sim)
    ref = {
        "contacts": contacts,
        "hand_qpos": hand_qpos,
        "wrist_pos_obj": oR.T @ (wp - op),
        "wrist_rot_obj": oR.T @ wR,
        "joint_pos_obj": (d.xpos[sim.hand_bodies] - op) @ oR,
        "fingertip_pos_obj": (d.site_xpos[sim.tip_sites] - op) @ oR,
    }
    # Replay as a user of the reference would: a fresh state (no solver warm start) with
    # this pose at rest, PD targets = the reference pose. NOTE: continuing from the hold's
    # state instead let marginal grasps pass here and fail in a fresh model.
    slip = 0.0
    for offset in REPLAY_OFFSETS_M:
        _restart(sim, d.qpos.copy(), hand_qpos, offset)
        slip = max(slip, _hold(sim, round(hold_s / dt)))
        if slip > MAX_SLIP_M:
            return "dropped (targets = reference pose)"
    if slip > MAX_SLIP_M:
        return "dropped (targets = reference pose)"
    slip = max(slip, _hold(sim, round(SHAKE_S / dt), shake=True))
    if slip > MAX_SLIP_M:
        return "lost in the shake"
    return _Outcome(slip=slip, **ref)


def _restart(sim: _Sim, qpos: np.ndarray, ctrl: np.ndarray, offset: float) -> None:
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


def _hold(sim: _Sim, n_steps: int, shake: bool = False) -> float:
    """Step with the current targets; the largest object displacement relative to the wrist.

    Returns the displacement (m), stopping early beyond :data:`MAX_SLIP_M`. ``shake`` moves
    the mount sinusoidally (:data:`SHAKE_AMPLITUDE_M` along a tilted vertical,
    :data:`SHAKE_ANGLE_RAD` about the world x axis, :data:`SHAKE_FREQ_HZ`) and puts it back
    at the end.
    """
    m, d = sim.model, sim.data
    mujoco.mj_forward(m, d)
    rel0 = _obj_in_wrist(sim)
    base_pos = d.mocap_pos[sim.mocap].copy()
    base_R = quat_to_matrix(d.mocap_quat[sim.mocap])
    axis = np.array([0.3, 0.0, 1.0]) / math.hypot(0.3, 1.0)
    slip = 0.0
    for i in range(n_steps):
        if shake:
            s = math.sin(2.0 * math.pi * SHAKE_FREQ_HZ * (i + 1) * m.opt.timestep)
            d.mocap_pos[sim.mocap] = base_pos + SHAKE_AMPLITUDE_M * s * axis
            c, sn = math.cos(SHAKE_ANGLE_RAD * s), math.sin(SHAKE_ANGLE_RAD * s)
            tilt = np.array([[1.0, 0.0, 0.0], [0.0, c, -sn], [0.0, sn, c]])
            d.mocap_quat[sim.mocap] = matrix_to_quat(tilt @ base_R)
        mujoco.mj_step(m, d)
        slip = max(slip, float(np.linalg.norm(_obj_in_wrist(sim) - rel0)))
        if slip > MAX_SLIP_M:
            break
    if shake:
        d.mocap_pos[sim.mocap] = base_pos
        d.mocap_quat[sim.mocap] = matrix_to_quat(base_R)
    return slip


def grasp_score(contacts: np.ndarray, slip: float) -> float:
    """Score of a holding grasp: more contact bodies, palm and thumb contact, less slip.

    ``score = n_contact_bodies + 2 [palm] + 1 [any thumb segment] - 100 slip_m``
    (1 cm of slip costs as much as one contact body).
    """
    c = np.asarray(contacts, dtype=bool)
    thumb = c[_THUMB].any()
    return float(c.sum() + 2.0 * c[0] + 1.0 * thumb - 100.0 * slip)


def _resolve_object(obj: ObjectAsset | str) -> ObjectAsset:
    if isinstance(obj, ObjectAsset):
        return obj
    if isinstance(obj, str):
        return load_object(obj)
    raise TypeError(f"obj must be an ObjectAsset or an object name, got {type(obj).__name__}")


def _distinct(a: _Outcome, kept: list[_Outcome]) -> bool:
    for b in kept:
        dp = np.linalg.norm(a.wrist_pos_obj - b.wrist_pos_obj)
        cos = (np.trace(a.wrist_rot_obj.T @ b.wrist_rot_obj) - 1.0) / 2.0
        ang = math.acos(max(-1.0, min(1.0, cos)))
        if dp < DEDUP_POS_M and ang < DEDUP_ANGLE_RAD:
            return False
    return True


def _search(
    sim: _Sim, n_directions: int, seed: int, hold_s: float, table: bool
) -> tuple[list[tuple[float, str, _Outcome]], dict[str, int]]:
    """Run every candidate of one search tier; (score, approach, outcome) and failures."""
    results: list[tuple[float, str, _Outcome]] = []
    failures: dict[str, int] = {}
    tier = "table" if table else "free"
    for i, d_app in enumerate(approach_directions(n_directions, seed, lower=not table)):
        for r in range(N_ROLLS):
            for a in range(len(PALM_AIM_FRACTIONS)):
                out = _run_candidate(sim, d_app, 2.0 * math.pi * r / N_ROLLS, a, hold_s, table)
                if isinstance(out, str):
                    failures[out] = failures.get(out, 0) + 1
                else:
                    name = f"{tier}_dir{i:02d}_roll{r}_aim{a}"
                    results.append((grasp_score(out.contacts, out.slip), name, out))
    return results, failures


def _simulate(
    obj: ObjectAsset, body: BodySpec, n_keep: int, n_directions: int, seed: int, hold_s: float
) -> tuple[list[GraspReference], dict[str, int]]:
    """Both search tiers (the table-free one only if the first found nothing).

    Returns:
        The kept references and the failure counts by reason (over all tried candidates).
    """
    sim = _synthesis_model(obj, body)
    conv = PoseConverter(sim.model, body.smplx_pelvis)
    failures: dict[str, int] = {}
    results: list[tuple[float, str, _Outcome]] = []
    for table in (True, False):
        results, fails = _search(sim, n_directions, seed, hold_s, table)
        for k, v in fails.items():
            failures[k] = failures.get(k, 0) + v
        if results:
            break
    results.sort(key=lambda t: (-t[0], t[1]))
    kept: list[tuple[float, str, _Outcome]] = []
    for item in results:
        if len(kept) == n_keep:
            break
        if _distinct(item[2], [k[2] for k in kept]):
            kept.append(item)
    refs = []
    for score, approach, out in kept:
        qpos = sim.model.qpos0.copy()
        qpos[sim.act_qpos] = out.hand_qpos
        fingers = conv.to_smplx(qpos)["right_hand_pose"]
        aa = np.vstack([matrix_to_axis_angle(out.wrist_rot_obj)[None], fingers])
        refs.append(
            GraspReference(
                object_name=obj.name,
                hand_qpos=out.hand_qpos,
                hand_pose_aa=aa,
                wrist_pos_obj=out.wrist_pos_obj,
                wrist_rot_obj=out.wrist_rot_obj,
                joint_pos_obj=out.joint_pos_obj,
                fingertip_pos_obj=out.fingertip_pos_obj,
                target_contacts=out.contacts,
                object_pose=np.array([0.0, 0.0, 0.0, 1.0, 0.0, 0.0, 0.0]),
                score=score,
                approach=approach,
                table_clear=approach.startswith("table"),
            )
        )
    return refs, failures


def _body_key(body: BodySpec) -> str:
    h = hashlib.sha256()
    h.update(np.ascontiguousarray(body.joint_positions, dtype=float).tobytes())
    h.update(repr(sorted((k, repr(v)) for k, v in body.geoms.items())).encode())
    h.update(repr(sorted((k, np.asarray(v).tolist()) for k, v in body.fingertips.items())).encode())
    return h.hexdigest()[:16]


def cache_key(
    obj: ObjectAsset, body: BodySpec, n_keep: int, n_directions: int, seed: int, hold_s: float
) -> str:
    """Cache key: object content hash, body, synthesiser version and every parameter."""
    params = {
        "object": obj.content_hash,
        "body": _body_key(body),
        "version": SYNTHESIZER_VERSION,
        "n_keep": int(n_keep),
        "n_directions": int(n_directions),
        "seed": int(seed),
        "hold_s": float(hold_s),
    }
    return hashlib.sha256(json.dumps(params, sort_keys=True).encode()).hexdigest()[:24]


def _check_args(n_keep: int, n_directions: int, hold_s: float) -> None:
    if not isinstance(n_keep, int) or n_keep < 1:
        raise ValueError(f"n_keep must be an integer >= 1, got {n_keep!r}")
    if not isinstance(n_directions, int) or n_directions < 1:
        raise ValueError(f"n_directions must be an integer >= 1, got {n_directions!r}")
    if not (math.isfinite(hold_s) and hold_s > 0):
        raise ValueError(f"hold_s must be a finite number > 0 (s), got {hold_s!r}")


def synthesize_grasps(
    obj: ObjectAsset | str,
    *,
    n_keep: int = 4,
    n_directions: int = 12,
    seed: int = 0,
    body: BodySpec | None = None,
    hold_s: float = GRASP_HOLD_S,
    cache_dir: os.PathLike | str | None = None,
) -> list[GraspReference]:
    """Synthesise grasp references by simulation (module docstring), best first.

    Args:
        obj: The object, or its library name.
        n_keep: How many distinct holding grasps to return at most.
        n_directions: Approach directions per search tier (each with :data:`N_ROLLS`
            rolls and len(:data:`PALM_AIM_FRACTIONS`) aim points).
        seed: Seed of the approach-direction azimuths.
        body: Body shape (default the neutral body).
        hold_s: Hold-test duration (s); the paper's grasp success window by default.
        cache_dir: If given, also store the result there (as :func:`load_grasps` does).

    Returns:
        Up to ``n_keep`` references, best score first. References with ``table_clear``
        keep the hand above the object's lowest point (reachable with the object on a
        table); only when no such grasp holds are table-free ones returned.

    Raises:
        GraspSynthesisError: No candidate held the object (names the object and how many
            candidates were tried, by failure reason).
        ValueError: On a bad argument.
    """
    _check_args(n_keep, n_directions, hold_s)
    asset = _resolve_object(obj)
    body = body or neutral_body()
    refs, failures = _simulate(asset, body, n_keep, n_directions, seed, hold_s)
    if not refs:
        tried = sum(failures.values())
        raise GraspSynthesisError(
            f"no holding grasp found for object {asset.name!r}: {tried} candidates tried "
            f"({', '.join(f'{v} {k}' for k, v in sorted(failures.items()))})"
        )
    if cache_dir is not None:
        key = cache_key(asset, body, n_keep, n_directions, seed, hold_s)
        save_references(Path(cache_dir) / f"{asset.name}-{key}.npz", refs)
    return refs


def load_grasps(
    obj: ObjectAsset | str,
    *,
    n_keep: int = 4,
    n_directions: int = 12,
    seed: int = 0,
    body: BodySpec | None = None,
    hold_s: float = GRASP_HOLD_S,
    cache: bool = True,
    cache_dir: os.PathLike | str | None = None,
) -> list[GraspReference]:
    """Grasp references of an object, synthesised on the first call and cached.

    The cache file is ``<cache_dir>/<object name>-<key>.npz`` with the key from
    :func:`cache_key` (object content hash, body, :data:`SYNTHESIZER_VERSION` and the
    parameters), written atomically. ``cache_dir`` defaults to ``cache_dir("grasps")``.

    Args:
        obj: The object, or its library name.
        n_keep: See :func:`synthesize_grasps`.
        n_directions: See :func:`synthesize_grasps`.
        seed: See :func:`synthesize_grasps`.
        body: See :func:`synthesize_grasps`.
        hold_s: See :func:`synthesize_grasps`.
        cache: Read and write the cache (``False``: always simulate, write nothing).
        cache_dir: Cache directory.

    Raises:
        GraspSynthesisError: No candidate held the object (failures are not cached).
        ValueError: A cache file exists but is malformed (the message names it).
    """
    _check_args(n_keep, n_directions, hold_s)
    asset = _resolve_object(obj)
    body = body or neutral_body()
    if not cache:
        return synthesize_grasps(
            asset, n_keep=n_keep, n_directions=n_directions, seed=seed, body=body, hold_s=hold_s
        )
    root = Path(cache_dir) if cache_dir is not None else io_cache_dir("grasps")
    path = root / f"{asset.name}-{cache_key(asset, body, n_keep, n_directions, seed, hold_s)}.npz"
    if path.exists():
        return load_references(path)
    return synthesize_grasps(
        asset,
        n_keep=n_keep,
        n_directions=n_directions,
        seed=seed,
        body=body,
        hold_s=hold_s,
        cache_dir=root,
    )
