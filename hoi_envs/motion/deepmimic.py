"""DeepMimic clips from ``pybullet_data`` retargeted to our skeleton (zlib licence).

``pybullet_data/data/motions/humanoid3d_<name>.txt`` is JSON with ``"Loop"`` and
``"Frames"``; each frame is ``[duration, root pos (3), root quat (4), chest quat (4), neck
quat (4), right hip quat (4), right knee (1), right ankle quat (4), right shoulder quat (4),
right elbow (1), left hip quat (4), left knee (1), left ankle quat (4), left shoulder quat
(4), left elbow (1)]``, quaternions ``(w, x, y, z)``, knees and elbows revolute about the
joint's local ``z``. DeepMimic's world is y-up with the character facing ``+x`` (its right
is ``+z``), and every joint frame is aligned with the world in its rest pose, which has the
arms hanging down.

Retargeting (rotations only; segment lengths are ours):

* Axes: a DeepMimic vector ``v`` is ``M v`` in our canonical frame (``x`` left, ``y`` up,
  ``z`` forward) with ``M = [[0, 0, -1], [0, 1, 0], [1, 0, 0]]``; a DeepMimic world
  rotation ``G`` of a segment becomes ``C2W M G M^T`` in the MuJoCo world.
* Rest poses: DeepMimic's rest has the arms down, ours is the T-pose, so the upper arm,
  forearm and hand get the offset ``A`` (``Rz(-pi/2)`` left, ``Rz(+pi/2)`` right, which
  lowers a T-pose arm): ``G_ours = C2W M G M^T A``. Local rotations then follow from
  ``R_parent^T R_child``: the shoulder's is ``M L M^T A``, the elbow's ``A^T M L M^T A``.
* Joints: root -> pelvis; chest -> spine1, spine2, spine3 (a third of the rotation each);
  neck -> neck and head (half each); hips, knees, ankles, shoulders, elbows one to one;
  collars, wrists and toes stay at rest.
* Root: DeepMimic's root is at hip level; our pelvis joint is ``PELVIS_ABOVE_HIPS`` above
  it (along the pelvis' up axis). Translations are scaled by the ratio of hip heights.
* Loops (``"Loop": "wrap"``) are repeated with the heading and ground displacement of one
  cycle accumulated; clips are resampled to 30 Hz; hinge values outside our joint limits
  are clipped (counted in the quality figures); the clip is put on the ground -- every
  frame (clips with a foot always on the ground) or with one offset for the whole clip
  (clips with flight phases: the lowest frame touches the ground).
"""

from __future__ import annotations

import dataclasses
import json
from pathlib import Path
from types import MappingProxyType
from typing import Final

import numpy as np

from hoi_envs.motion.clip import DEFAULT_FPS, MotionClip, resample, to_qpos
from hoi_envs.util.rotations import (
    axis_angle_to_quat,
    heading_angle,
    matrix_to_axis_angle,
    matrix_to_quat,
    quat_multiply,
    quat_to_matrix,
    rot_z,
)
from smplx_assets.humanoid.body import neutral_body
from smplx_assets.humanoid.mjcf import CANONICAL_TO_WORLD_QUAT

DEEPMIMIC_CLIPS: Final = MappingProxyType(
    {
        "walk": ("humanoid3d_walk.txt", 4, True),
        "run": ("humanoid3d_run.txt", 6, False),
    }
)
"""Retargeted clips in the default library: name -> (file, loop repetitions, grounded every
frame). Measured (``python -m hoi_envs.motion stats``): walk 5.0 s, skating 26 %; run
4.8 s, skating 8 %, mean floating 8 cm (flight phases); no penetration, 0 clipped values
for the walk, 36 for the run.

NOTE: ``jump``, ``spin``, ``punch`` and ``kick`` (also in ``pybullet_data``) retarget with
correct poses (:data:`OTHER_CLIPS`), but their foot skating under our metric is 36-84 %
(pivoting and sliding feet; our feet are longer than DeepMimic's), beyond
:data:`~hoi_envs.motion.quality.SKATING_BOUND`, so they are left out."""

OTHER_CLIPS: Final = MappingProxyType(
    {
        "jump": ("humanoid3d_jump.txt", 1, False),
        "spin": ("humanoid3d_spin.txt", 1, True),
        "punch": ("humanoid3d_punch.txt", 1, True),
        "kick": ("humanoid3d_kick.txt", 1, True),
    }
)
"""DeepMimic clips :func:`retarget` handles that are not in the default library."""

WALKER_CLIPS: Final = MappingProxyType(
    {
        "forward": ("walker/0walk_forward.txt", 4, True),
        "turn_left0": ("walker/turn_left0.txt", 4, True),
        "turn_left1": ("walker/turn_left1.txt", 4, True),
        "turn_right0": ("walker/turn_right0.txt", 4, True),
        "turn_right1": ("walker/turn_right1.txt", 4, True),
    }
)
"""``pybullet_data``'s DeepMimic walking and turning cycles (the ``walker`` folder, the
humanoid's format, zlib licence), looped 4 times: the motion library's ``walk`` group holds
them beside the procedural walks (:func:`generate_walker_clips`). Measured: 4.9 s each,
foot skating 24-34 % (the default ``walk``: 26 %), no penetration or clipped values but 12
in ``turn_right0``; the turns curve 90-180 degrees over 2-5 m."""

DM_HIP_HEIGHT: Final[float] = (1.686184 + 1.639480 + 0.2) / 4.0
"""Hip height (m) of DeepMimic's humanoid standing straight: thigh + shank + ankle-to-sole,
from ``pybullet_data/humanoid/humanoid.urdf`` (a model at 4x scale, loaded at 0.25)."""

LIMIT_MARGIN: Final[float] = 1e-6
"""Retargeted hinge angles are clipped this far (rad) inside the joint limits."""
TOE_BISECTIONS: Final[int] = 12
"""Bisection steps of :func:`lift_toes` (toe range / 2^12 < 0.3 mrad)."""

CONTACT_HEIGHT: Final[float] = 0.03
"""A foot is in ground contact below this height (m) above the clip's lowest foot point."""
CONTACT_TIE: Final[float] = 0.01
"""... and no more than this (m) above the other foot ..."""
CONTACT_ANKLE: Final[float] = 0.04
"""... and its ankle at most this much (m) higher above the foot's lowest point than in
the standing pose (a swing foot pointing its toes down is not in contact)."""
MIN_CONTACT_FRAMES: Final[int] = 3
"""Shorter contacts are not locked."""
LOCK_BLEND_FRAMES: Final[int] = 4
"""Frames over which a foot lock blends in and out."""

_M: Final = np.array([[0.0, 0.0, -1.0], [0.0, 1.0, 0.0], [1.0, 0.0, 0.0]])
_C2W: Final = quat_to_matrix(CANONICAL_TO_WORLD_QUAT)
_ARM_DOWN: Final = {"left": rot_z(-np.pi / 2), "right": rot_z(np.pi / 2)}

_QUAT_FIELDS: Final = {
    "root": 4,
    "chest": 8,
    "neck": 12,
    "right_hip": 16,
    "right_ankle": 21,
    "right_shoulder": 25,
    "left_hip": 30,
    "left_ankle": 35,
    "left_shoulder": 39,
}
_ANGLE_FIELDS: Final = {"right_knee": 20, "right_elbow": 29, "left_knee": 34, "left_elbow": 43}
FRAME_WIDTH: Final[int] = 44


def motions_dir() -> Path:
    """``pybullet_data``'s DeepMimic motion folder."""
    import pybullet_data

    return Path(pybullet_data.getDataPath()) / "data" / "motions"


def read_frames(path: Path) -> tuple[np.ndarray, bool]:
    """``(T, 44)`` frames and whether the clip loops.

    Raises:
        ValueError: If the file is not a DeepMimic motion (naming the file).
    """
    data = json.loads(Path(path).read_text())
    frames = np.asarray(data.get("Frames", []), dtype=float)
    if frames.ndim != 2 or frames.shape[1] != FRAME_WIDTH or frames.shape[0] < 2:
        raise ValueError(
            f"{path}: 'Frames' must be a (T >= 2, {FRAME_WIDTH}) list, got shape {frames.shape}"
        )
    return frames, data.get("Loop") == "wrap"


def _conj(R: np.ndarray) -> np.ndarray:
    """DeepMimic rotation(s) in our canonical axes: ``M R M^T``."""
    return _M @ R @ _M.T


def _fraction(R: np.ndarray, f: float) -> np.ndarray:
    """``R^f`` as axis-angle (same axis, a fraction of the angle)."""
    return f * matrix_to_axis_angle(R)


def retarget_frames(frames: np.ndarray) -> tuple[np.ndarray, np.ndarray, dict[str, np.ndarray]]:
    """One pass of the frames: root position, root rotation and local axis-angle rotations.

    Returns:
        ``(root_pos (T, 3), root_rot (T, 4), joint_rot)`` in our conventions (before the
        ground is fixed).
    """
    q = {k: quat_to_matrix(frames[:, i : i + 4]) for k, i in _QUAT_FIELDS.items()}
    ang = {k: frames[:, i] for k, i in _ANGLE_FIELDS.items()}
    local = {k: _conj(v) for k, v in q.items() if k != "root"}
    joints: dict[str, np.ndarray] = {}
    for k in (1, 2, 3):
        joints[f"spine{k}"] = _fraction(local["chest"], 1.0 / 3.0)
    joints["neck"] = _fraction(local["neck"], 0.5)
    joints["head"] = _fraction(local["neck"], 0.5)
    zero = np.zeros_like(ang["left_knee"])
    for side in ("left", "right"):
        A = _ARM_DOWN[side]
        joints[f"{side}_hip"] = matrix_to_axis_angle(local[f"{side}_hip"])
        # Revolute about DeepMimic z = our -x: Rx(-theta) (knee flexion is our +x).
        joints[f"{side}_knee"] = np.stack([-ang[f"{side}_knee"], zero, zero], axis=1)
        joints[f"{side}_ankle"] = matrix_to_axis_angle(local[f"{side}_ankle"])
        joints[f"{side}_shoulder"] = matrix_to_axis_angle(local[f"{side}_shoulder"] @ A)
        knee_like = np.stack([-ang[f"{side}_elbow"], zero, zero], axis=1)
        elbow = A.T @ quat_to_matrix(axis_angle_to_quat(knee_like)) @ A
        joints[f"{side}_elbow"] = matrix_to_axis_angle(elbow)
    root_rot = matrix_to_quat(_C2W @ _conj(q["root"]))
    body = neutral_body()
    hips = 0.5 * (body.position("left_hip") + body.position("right_hip"))
    scale = float(hips[1]) / DM_HIP_HEIGHT
    pelvis_offset = body.position("pelvis") - hips  # canonical, in the pelvis frame
    root_pos = (_C2W @ _M @ (scale * frames[:, 1:4]).T).T
    root_pos += (quat_to_matrix(root_rot) @ pelvis_offset[:, None])[..., 0]
    return root_pos, root_rot, joints


def loop(
    root_pos: np.ndarray, root_rot: np.ndarray, joints: dict[str, np.ndarray], repeats: int
) -> tuple[np.ndarray, np.ndarray, dict[str, np.ndarray]]:
    """Repeat a looping cycle, carrying its heading change and ground displacement on.

    The last frame of a cycle is the first of the next, so a cycle contributes ``T - 1``
    frames and the result has ``repeats * (T - 1) + 1``.
    """
    if repeats <= 1:
        return root_pos, root_rot, joints
    R = quat_to_matrix(root_rot[[0, -1]])
    dyaw = float(np.diff(heading_angle(R))[0])
    step = root_pos[-1, :2] - root_pos[0, :2]
    pos, rot, offset = [root_pos[:-1]], [root_rot[:-1]], np.zeros(2)
    for k in range(1, repeats):
        Rk = rot_z(k * dyaw)
        offset = offset + rot_z((k - 1) * dyaw)[:2, :2] @ step
        p = root_pos - root_pos[0] * np.array([1.0, 1.0, 0.0])
        p = (Rk @ p.T).T + np.array([*(root_pos[0, :2] + offset), 0.0])
        qz = axis_angle_to_quat(np.array([0.0, 0.0, k * dyaw]))
        r = quat_multiply(qz, root_rot)
        last = k == repeats - 1
        pos.append(p if last else p[:-1])
        rot.append(r if last else r[:-1])
    joints = {j: np.concatenate([v[:-1]] * (repeats - 1) + [v]) for j, v in joints.items()}
    return np.concatenate(pos), np.concatenate(rot), joints


def retarget(name: str, fps: float = DEFAULT_FPS) -> tuple[MotionClip, int]:
    """Retarget one DeepMimic clip (see the module docstring).

    Returns:
        ``(clip, n_clipped)``: the clip (inside our joint limits, on the ground) and how
        many hinge values were clipped into the limits.
    """
    from hoi_envs.motion.rig import BodyRig, body_joint_rot

    file, repeats, every_frame = {**DEEPMIMIC_CLIPS, **OTHER_CLIPS, **WALKER_CLIPS}[name]
    frames, loops = read_frames(motions_dir() / file)
    root_pos, root_rot, joints = retarget_frames(frames)
    if loops:
        root_pos, root_rot, joints = loop(root_pos, root_rot, joints, repeats)
    # NOTE: the last frame's duration is that of a frame that does not exist (0 or a copy).
    native = 1.0 / float(np.median(frames[:-1, 0]))
    clip = MotionClip(
        f"deepmimic_{name}",
        native,
        root_pos,
        root_rot,
        joints,
        "body",
        f"DeepMimic {file} (pybullet_data, zlib licence), retargeted",
    )
    clip = resample(clip, fps)
    geo = BodyRig()
    conv = to_qpos(clip, geo.model, geo.converter)
    hinge = geo.model.jnt_qposadr[1:]
    lo, hi = geo.model.jnt_range[1:].T
    qpos = conv.qpos
    qpos[:, hinge] = np.clip(qpos[:, hinge], lo + LIMIT_MARGIN, hi - LIMIT_MARGIN)
    for t in range(qpos.shape[0]):
        lift_toes(geo, qpos[t])
    qpos = lock_feet(geo, geo.ground(qpos) if every_frame else qpos, fps)
    for t in range(qpos.shape[0]):
        lift_toes(geo, qpos[t])
    if every_frame:
        qpos = geo.ground(qpos)
    else:
        low, _ = geo.track(qpos)
        qpos[:, 2] -= low.min()
    out = MotionClip(
        clip.name, fps, qpos[:, :3], qpos[:, 3:7], body_joint_rot(geo, qpos), "body", clip.source
    )
    return out, conv.n_clipped


def _foot_lowest(geo, body: str) -> float:
    """Lowest point (m) of the box geoms of one foot body in the current state."""
    m, d = geo.model, geo.data
    g = geo.foot_geoms[m.geom_bodyid[geo.foot_geoms] == m.body(body).id]
    R = d.geom_xmat[g].reshape(-1, 3, 3)
    return float((d.geom_xpos[g, 2] - np.abs(R[:, 2, :] * m.geom_size[g]).sum(1)).min())


def lift_toes(geo, q: np.ndarray) -> None:
    """Raise a toe box that dips below both heel-to-ball boxes (in place).

    Our feet are longer than DeepMimic's (the toe box is a segment DeepMimic lacks), so
    a retargeted swing foot can scrape the ground with its toes. The toe hinge (``x``,
    negative lifts the toes) is set, by bisection, so that the toe box's lowest point is
    no lower than the lower of the two heel-to-ball boxes (or to its limit).
    """
    m = geo.model
    geo.forward(q)
    ref = min(_foot_lowest(geo, f"{s}_ankle") for s in ("left", "right"))
    for side in ("left", "right"):
        adr = m.jnt_qposadr[m.joint(f"{side}_foot_x").id]
        if _foot_lowest(geo, f"{side}_foot") >= ref:
            continue
        lo, hi = m.jnt_range[m.joint(f"{side}_foot_x").id][0] + LIMIT_MARGIN, q[adr]
        for _ in range(TOE_BISECTIONS):
            q[adr] = 0.5 * (lo + hi)
            geo.forward(q)
            if _foot_lowest(geo, f"{side}_foot") >= ref:
                lo = q[adr]
            else:
                hi = q[adr]
        q[adr] = lo
    geo.forward(q)


def _segments(mask: np.ndarray) -> list[tuple[int, int]]:
    """``[first, last]`` frame ranges where ``mask`` is true."""
    edges = np.diff(np.concatenate([[0], mask.astype(int), [0]]))
    return list(zip(np.flatnonzero(edges == 1), np.flatnonzero(edges == -1) - 1))


def lock_feet(rig, qpos: np.ndarray, fps: float) -> np.ndarray:
    """Hold each foot's ankle still over the ground while the foot is in contact.

    A foot is in contact where its lowest box corner is below :data:`CONTACT_HEIGHT` (above
    the clip's lowest), within :data:`CONTACT_TIE` of the other foot's, and its ankle
    within :data:`CONTACT_ANKLE` of the standing ankle height above that corner (contacts
    shorter than :data:`MIN_CONTACT_FRAMES` are ignored). During a contact the ankle's
    ground position is held at its position in the contact's slowest frame, blended in and
    out over :data:`LOCK_BLEND_FRAMES`; heights and foot orientations stay as retargeted
    and the leg is re-solved analytically (:meth:`~hoi_envs.motion.rig.BodyRig.solve_leg`).
    NOTE: DeepMimic's walk has one-frame jumps of hip abduction at heel strike (8 cm of
    foot motion); the lock removes them.
    """
    m, d = rig.model, rig.data
    n = qpos.shape[0]
    sides = ("left", "right")
    ankle = {s: np.zeros((n, 3)) for s in sides}
    rot = {s: np.zeros((n, 3, 3)) for s in sides}
    low = {s: np.zeros(n) for s in sides}
    for t in range(n):
        rig.forward(qpos[t])
        corners = rig.foot_points().reshape(4, 8, 3)  # boxes: l_ankle, l_foot, r_ankle, r_foot
        for k, s in enumerate(sides):
            b = m.body(f"{s}_ankle").id
            ankle[s][t] = d.xpos[b]
            rot[s][t] = d.xmat[b].reshape(3, 3)
            low[s][t] = corners[2 * k : 2 * k + 2, :, 2].min()
    lowest = np.minimum(low["left"], low["right"])
    out = qpos.copy()
    ramp = min_jerk_weights(LOCK_BLEND_FRAMES)
    for s in sides:
        speed = np.linalg.norm(np.gradient(ankle[s][:, :2], axis=0), axis=1) * fps
        contact = (low[s] - lowest < CONTACT_TIE) & (low[s] - low[s].min() < CONTACT_HEIGHT)
        contact &= ankle[s][:, 2] - low[s] < rig.ankle_height + CONTACT_ANKLE
        weight = np.zeros(n)
        locked = ankle[s][:, :2].copy()
        for a, b in _segments(contact):
            if b - a + 1 < MIN_CONTACT_FRAMES:
                continue
            hold = ankle[s][a + int(np.argmin(speed[a : b + 1])), :2]
            for t in range(max(a - LOCK_BLEND_FRAMES, 0), min(b + LOCK_BLEND_FRAMES, n - 1) + 1):
                w = 1.0 if a <= t <= b else ramp[min(abs(t - a), abs(t - b)) - 1]
                if w > weight[t]:
                    weight[t], locked[t] = w, hold
        for t in np.flatnonzero(weight > 0):
            target = ankle[s][t].copy()
            target[:2] = (1.0 - weight[t]) * target[:2] + weight[t] * locked[t]
            rig.solve_leg(out[t], s, target, foot_rot=rot[s][t])
    return out


def min_jerk_weights(n: int) -> np.ndarray:
    """``n`` blend weights falling from 1 to 0 (exclusive) along a min-jerk profile."""
    from hoi_envs.motion.hand_clips import min_jerk

    return 1.0 - min_jerk(np.arange(1, n + 1) / (n + 1))


def generate_deepmimic_clips(fps: float = DEFAULT_FPS) -> list[tuple[MotionClip, int]]:
    """All :data:`DEEPMIMIC_CLIPS` present in the installed ``pybullet_data``.

    Returns:
        ``(clip, n_clipped)`` pairs (see :func:`retarget`).
    """
    return [
        retarget(name, fps)
        for name, (file, _, _) in DEEPMIMIC_CLIPS.items()
        if (motions_dir() / file).exists()
    ]


def generate_walker_clips(fps: float = DEFAULT_FPS) -> list[tuple[MotionClip, int]]:
    """The :data:`WALKER_CLIPS` present in the installed ``pybullet_data``.

    The clips are named ``walk_deepmimic_<name>`` (the ``walk`` group's names).

    Returns:
        ``(clip, n_clipped)`` pairs (see :func:`retarget`).
    """
    out = []
    for name, (file, _, _) in WALKER_CLIPS.items():
        if (motions_dir() / file).exists():
            clip, n = retarget(name, fps)
            out.append((dataclasses.replace(clip, name=f"walk_deepmimic_{name}"), n))
    return out
