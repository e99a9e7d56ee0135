"""BVH import: retargeting a parsed BVH to an SMPL-X clip, ground contact, quality figures.

**Joint map.** BVH joint -> SMPL-X joint, detected from the names and the tree
(:func:`~hoi_envs.motion.importers.bvh_names.detect_joint_map`) or given (a dict, or a
YAML/JSON file for the CLI's ``--joint-map``). A map that lacks one of
:data:`~hoi_envs.motion.importers.bvh_names.CORE_JOINTS` is refused with the list of the
missing joints, since those limbs would stay rigid in the clip.

**Axes.** BVH rest poses have every joint frame aligned with the BVH world, as SMPL-X's
rest pose has every joint frame aligned with its canonical frame (y up, z forward, x
left). ``to_canonical`` rotates the first into the second; by default it is read from the
rest pose: "up" is the axis nearest pelvis -> head, "left" the axis nearest right hip ->
left hip (identity for CMU files: y up, facing +z; a z-up Unreal file gets its own).

**Rotations.** Transferred joint by joint: ``G_smplx = C G_bvh C^T A``, where ``A`` is the
rest-frame alignment, the smallest rotation that turns the SMPL-X rest bone (joint to its
only child, neutral body) onto the BVH rest bone (e.g. arms of a T-pose vs SMPL-X's). So
every mapped bone points where the BVH bone points. An SMPL-X joint without a BVH joint
takes its parent's global rotation (the rotations of unmapped BVH joints flow into their
mapped descendants). Local rotations are then ``G_parent^T G``; the root goes to our z-up
world through :data:`~smplx_assets.humanoid.mjcf.CANONICAL_TO_WORLD_QUAT`. The pelvis
position is the pelvis joint's (it need not be the file's root).

**Scale** is metres per file unit (0.01 for centimetres, 0.0254 for inches; ``None`` =
estimated so that the hip-to-ankle length equals the neutral body's).

**Ground.** The clip is shifted by one constant height so that its feet stand on z = 0:
per frame the lowest point of the foot and ankle geoms, and the ground is the
:data:`FOOT_CONTACT_PERCENTILE` percentile of that over the clip (a low percentile, not the
minimum, so that one frame whose toe dips through the floor does not lift every other).

**Quality** (:class:`BvhQuality`, printed by ``python -m hoi_envs.motion import bvh``): the
floor offset removed, the lowest foot point after it, the hinge values clipped into the
humanoid's joint limits, and per bone the angle between the BVH bone and the clip's bone
as the simulator poses it (clipped), i.e. what the joint limits cost.
"""

from __future__ import annotations

import os
from dataclasses import dataclass, field, replace
from pathlib import Path
from typing import Final

import numpy as np
from scipy.spatial.transform import Rotation

from hoi_envs.motion.clip import CLIP_JOINTS, DEFAULT_FPS, MotionClip, resample, to_qpos
from hoi_envs.motion.importers.bvh import BvhMotion, parse_bvh
from hoi_envs.motion.importers.bvh_names import detect_joint_map, missing_core_joints
from hoi_envs.motion.importers.common import ImportFormatError
from hoi_envs.motion.importers.kinematics import NeutralKinematics
from hoi_envs.util.rotations import matrix_to_axis_angle, matrix_to_quat, quat_to_matrix
from smplx_assets.humanoid.body import neutral_body
from smplx_assets.humanoid.mjcf import CANONICAL_TO_WORLD_QUAT
from smplx_assets.humanoid.skeleton import HUMANOID_JOINTS, HUMANOID_PARENTS

__all__ = [
    "FOOT_CONTACT_PERCENTILE",
    "BvhImport",
    "BvhQuality",
    "canonical_axes",
    "import_bvh",
    "retarget",
]

FOOT_CONTACT_PERCENTILE: Final[float] = 5.0
"""Percentile (over frames) of the per-frame lowest foot point that is put on the ground.
Ours: a standing or walking clip has a foot down in far more than 5 % of its frames, and
single frames that dip lower (marker noise, a toe through the floor) do not lift the rest."""

FOOT_BODIES: Final[tuple[str, ...]] = ("left_ankle", "left_foot", "right_ankle", "right_foot")
"""Bodies whose collision geoms are the feet."""


@dataclass(frozen=True)
class BvhQuality:
    """Figures of one BVH import (module docstring, "Quality").

    Attributes:
        joint_map: BVH joint -> SMPL-X joint used.
        scale: Metres per file unit used.
        floor_offset_m: Height of the feet's ground contact before the shift (m; positive:
            the retargeted clip floated, negative: it was sunk).
        lowest_foot_m: Lowest foot point over the clip after the shift (m; negative values
            are frames whose foot goes through the floor).
        clipped_hinges: Hinge values (frames x hinges) clipped into the joint limits.
        clipped_max_rad: Largest excess of a clipped hinge value over its limit (rad).
        bone_error_deg: Per bone (named by its SMPL-X parent joint), the mean angle (deg)
            between the BVH bone and the simulated clip's bone.
        bone_error_max_deg: Per bone, the largest such angle (deg).
    """

    joint_map: dict[str, str]
    scale: float
    floor_offset_m: float
    lowest_foot_m: float
    clipped_hinges: int
    clipped_max_rad: float
    bone_error_deg: dict[str, float] = field(default_factory=dict)
    bone_error_max_deg: dict[str, float] = field(default_factory=dict)

    def summary(self) -> list[str]:
        """Human-readable lines (the CLI prints them)."""
        worst = sorted(self.bone_error_max_deg.items(), key=lambda t: -t[1])[:4]
        mean = np.mean(list(self.bone_error_deg.values())) if self.bone_error_deg else 0.0
        return [
            f"joint map: {len(self.joint_map)} BVH joints -> SMPL-X "
            + ", ".join(f"{b}={s}" for b, s in self.joint_map.items()),
            f"scale {self.scale:.6g} m per unit; floor offset removed {self.floor_offset_m:+.4f} m;"
            f" lowest foot point after {self.lowest_foot_m:+.4f} m",
            f"hinge values clipped to the joint limits: {self.clipped_hinges} "
            f"(largest excess {np.degrees(self.clipped_max_rad):.1f} deg)",
            f"bone direction error: mean {mean:.2f} deg; worst "
            + ", ".join(f"{b} {v:.1f} deg" for b, v in worst),
        ]


@dataclass(frozen=True)
class BvhImport:
    """Result of :func:`import_bvh`: the clip and its quality figures."""

    clip: MotionClip
    quality: BvhQuality


def _align(d_from: np.ndarray, d_to: np.ndarray) -> np.ndarray:
    """Smallest rotation turning direction ``d_from`` onto ``d_to``."""
    a, b = d_from / np.linalg.norm(d_from), d_to / np.linalg.norm(d_to)
    axis = np.cross(a, b)
    s, c = np.linalg.norm(axis), float(np.dot(a, b))
    if s < 1e-9:
        if c > 0:
            return np.eye(3)
        perp = np.cross(a, [1.0, 0.0, 0.0] if abs(a[0]) < 0.9 else [0.0, 1.0, 0.0])
        return Rotation.from_rotvec(np.pi * perp / np.linalg.norm(perp)).as_matrix()
    return Rotation.from_rotvec(axis / s * np.arctan2(s, c)).as_matrix()


def _check_map(where: str, motion: BvhMotion, joint_map: dict[str, str]) -> dict[str, int]:
    """SMPL-X joint -> BVH joint index, validated (unknown names, duplicates, core joints)."""
    valid = ("pelvis", *CLIP_JOINTS)
    bad = sorted(v for v in joint_map.values() if v not in valid)
    if bad:
        raise ImportFormatError(
            f"{where}: joint map names unknown SMPL-X joints {bad}; valid: {valid}"
        )
    names = motion.names
    out: dict[str, int] = {}
    for b, s in joint_map.items():
        if b not in names:
            continue
        if s in out:
            raise ImportFormatError(f"{where}: SMPL-X joint {s!r} mapped from two BVH joints")
        out[s] = names.index(b)
    used = {b: s for b, s in joint_map.items() if b in names}
    missing = missing_core_joints(used)
    if missing:
        raise ImportFormatError(
            f"{where}: no BVH joint for the core SMPL-X joints {missing}; the clip would keep "
            f"those limbs rigid. Mapped: {used or 'nothing'}. BVH joints: {names}. Pass a "
            "joint map (BVH name -> SMPL-X name; CLI: --joint-map FILE.yaml|.json)"
        )
    return out


def _snap(v: np.ndarray) -> np.ndarray:
    """The signed coordinate axis nearest ``v``."""
    k = int(np.argmax(np.abs(v)))
    out = np.zeros(3)
    out[k] = np.sign(v[k])
    return out


def canonical_axes(motion: BvhMotion, jm: dict[str, int]) -> np.ndarray:
    """``(3, 3)`` rotation BVH world -> SMPL-X canonical, read from the rest pose.

    See the module docstring, "Axes"; ``jm`` is SMPL-X joint -> BVH joint index.
    """
    rest = motion.rest_positions()
    up = _snap(rest[jm["head"]] - rest[jm["pelvis"]])
    left = rest[jm["left_hip"]] - rest[jm["right_hip"]]
    left = _snap(left - left.dot(up) * up)
    if abs(left.dot(up)) > 0.5:
        raise ImportFormatError("BVH rest pose: the hips lie along the pelvis-head axis")
    return np.stack([left, up, np.cross(left, up)])


def retarget(
    motion: BvhMotion,
    joint_map: dict[str, str] | None = None,
    *,
    scale: float | None = None,
    to_canonical: np.ndarray | None = None,
    name: str = "bvh",
    where: str = "BVH motion",
) -> tuple[MotionClip, dict[str, str], float]:
    """A clip at the file's rate from a parsed BVH (module docstring).

    Returns:
        The clip, the joint map used (BVH -> SMPL-X, present joints only) and the scale.

    Raises:
        ImportFormatError: Unknown SMPL-X names in the map, one SMPL-X joint mapped twice,
            or core joints without a BVH joint (the message lists them).
    """
    given = detect_joint_map(motion.names, motion.parents) if joint_map is None else joint_map
    jm = _check_map(where, motion, dict(given))
    C = canonical_axes(motion, jm) if to_canonical is None else np.asarray(to_canonical, float)
    rest = motion.rest_positions() @ C.T
    body = neutral_body()
    if scale is None:
        leg = np.linalg.norm(rest[jm["left_ankle"]] - rest[jm["left_hip"]])
        scale = float(np.linalg.norm(body.position("left_ankle") - body.position("left_hip")) / leg)
    G_bvh = motion.global_rotations()
    n = len(G_bvh)
    G = np.zeros((n, len(HUMANOID_JOINTS), 3, 3))
    for k, joint in enumerate(HUMANOID_JOINTS):
        if joint not in jm:
            G[:, k] = G[:, HUMANOID_PARENTS[k]]
            continue
        b = jm[joint]
        A = np.eye(3)
        kids = [c for c, p in zip(HUMANOID_JOINTS, HUMANOID_PARENTS) if p == k]
        if len(kids) == 1 and kids[0] in jm:
            A = _align(body.position(kids[0]) - body.position(joint), rest[jm[kids[0]]] - rest[b])
        G[:, k] = C @ G_bvh[:, b] @ C.T @ A
    W = quat_to_matrix(CANONICAL_TO_WORLD_QUAT)
    joint_rot = {
        j: matrix_to_axis_angle(np.swapaxes(G[:, HUMANOID_PARENTS[k]], 1, 2) @ G[:, k])
        for k, j in enumerate(HUMANOID_JOINTS)
        if k > 0
    }
    pelvis = motion.global_positions(G_bvh)[:, jm["pelvis"]]
    clip = MotionClip(
        name=name,
        fps=1.0 / motion.frame_time,
        root_pos=scale * pelvis @ C.T @ W.T,
        root_rot=matrix_to_quat(W @ G[:, 0]),
        joint_rot=joint_rot,
        category="body",
        source=f"{where} (user data), scale {scale:.6g} m per unit",
    )
    used = {motion.names[b]: s for s, b in sorted(jm.items(), key=lambda t: t[1])}
    return clip, used, scale


def _bone_errors(
    motion: BvhMotion, jm: dict[str, int], C: np.ndarray, clip: MotionClip, kin: NeutralKinematics
) -> tuple[dict[str, float], dict[str, float], np.ndarray]:
    """Per-bone mean and max angle (deg) between BVH and simulated bones; the qpos used."""
    bones = [
        (HUMANOID_JOINTS[p], j)
        for j, p in zip(HUMANOID_JOINTS, HUMANOID_PARENTS)
        if p >= 0 and j in jm and HUMANOID_JOINTS[p] in jm
    ]
    joints = tuple(dict.fromkeys(x for b in bones for x in b))
    qpos = kin.qpos(clip)
    pos, _ = kin.body_track(qpos, joints, FOOT_BODIES)
    W = quat_to_matrix(CANONICAL_TO_WORLD_QUAT)
    bvh = motion.global_positions() @ C.T @ W.T
    mean, worst = {}, {}
    for a, b in bones:
        ours = pos[:, joints.index(b)] - pos[:, joints.index(a)]
        theirs = bvh[:, jm[b]] - bvh[:, jm[a]]
        cos = np.einsum("ij,ij->i", ours, theirs) / (
            np.linalg.norm(ours, axis=1) * np.linalg.norm(theirs, axis=1) + 1e-12
        )
        ang = np.degrees(np.arccos(np.clip(cos, -1.0, 1.0)))
        mean[a], worst[a] = float(ang.mean()), float(ang.max())
    return mean, worst, qpos


def import_bvh(
    path: str | os.PathLike,
    *,
    joint_map: dict[str, str] | None = None,
    scale: float | None = None,
    to_canonical: np.ndarray | None = None,
    fps: float = DEFAULT_FPS,
    align_ground: bool = True,
) -> BvhImport:
    """Parse, retarget and resample a BVH file; put its feet on z = 0; measure the quality.

    Args:
        path: The ``.bvh`` file.
        joint_map: BVH joint -> SMPL-X joint (default: detected from the names).
        scale: Metres per file unit (``None``: estimated from the leg length).
        to_canonical: ``(3, 3)`` rotation from the BVH world to SMPL-X's canonical frame
            (``None``: read from the rest pose).
        fps: Output frame rate.
        align_ground: Shift the clip (one constant) so that its feet touch z = 0.

    Raises:
        FileNotFoundError: ``path`` does not exist.
        ImportFormatError: Naming the file, on a malformed file, a directory, or a joint
            map that misses core joints (listed).
    """
    path = Path(path)
    motion = parse_bvh(path)
    where = f"BVH file {path}"
    raw, used, scale = retarget(motion, joint_map, scale=scale, to_canonical=to_canonical,
                                name=f"bvh_{path.stem}", where=where)  # fmt: skip
    jm = {s: motion.names.index(b) for b, s in used.items()}
    C = canonical_axes(motion, jm) if to_canonical is None else np.asarray(to_canonical, float)
    kin = NeutralKinematics()
    mean, worst, _ = _bone_errors(motion, jm, C, raw, kin)
    clip = resample(raw, fps)
    conv = to_qpos(clip, kin.model, kin.converter)
    _, low = kin.body_track(conv.qpos, (), FOOT_BODIES)
    offset = float(np.percentile(low, FOOT_CONTACT_PERCENTILE)) if align_ground else 0.0
    clip = replace(clip, root_pos=clip.root_pos - np.array([0.0, 0.0, offset]))
    quality = BvhQuality(
        joint_map=used,
        scale=scale,
        floor_offset_m=offset,
        lowest_foot_m=float(low.min() - offset),
        clipped_hinges=conv.n_clipped,
        clipped_max_rad=conv.max_violation,
        bone_error_deg=mean,
        bone_error_max_deg=worst,
    )
    return BvhImport(clip, quality)
