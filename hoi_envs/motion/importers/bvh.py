"""BVH motion files: parser, forward kinematics and retargeting to SMPL-X joint names.

**Format.** ``HIERARCHY`` with one ``ROOT`` and nested ``JOINT`` / ``End Site`` blocks,
each with ``OFFSET x y z`` and (not End Sites) ``CHANNELS n ...`` in any order of
``X/Y/Zposition`` and ``X/Y/Zrotation``; then ``MOTION``, ``Frames: F``, ``Frame Time: dt``
and ``F`` lines of values. A joint's local rotation is the product of its rotation
channels in the listed order (intrinsic; ``Zrotation Yrotation Xrotation`` gives
``Rz @ Ry @ Rx``), in degrees. The root's position is its position channels (its
``OFFSET`` when it has none).

**Retargeting** (:func:`retarget`). The joint map (:data:`CMU_JOINT_MAP` by default)
names the SMPL-X joint of some BVH joints; the others are ignored. BVH rest poses have
every joint frame aligned with the BVH world, as SMPL-X's rest pose has every joint frame
aligned with its canonical frame (y up, z forward, x left); ``to_canonical`` rotates the
first into the second (identity for CMU-style files: y up, facing +z, left at +x). Global
rotations are transferred joint by joint: ``G_smplx = C G_bvh C^T A``, where ``A`` is the
rest-frame alignment, the smallest rotation that turns the SMPL-X rest bone (joint to its
only child, neutral body) onto the BVH rest bone (e.g. arms of a T-pose vs SMPL-X's). An
SMPL-X joint without a BVH joint takes its parent's global rotation (so the rotations of
unmapped BVH joints flow into their mapped descendants). Local SMPL-X rotations are then
``G_parent^T G``; the root rotation and position go to our z-up world through
:data:`~smplx_assets.humanoid.mjcf.CANONICAL_TO_WORLD_QUAT`. Positions are scaled by ``scale``
(0.01 for centimetres, 0.0254 for inches; ``None`` = estimated so that the hip-to-ankle
length equals the neutral body's).
"""

from __future__ import annotations

import os
from dataclasses import dataclass, replace
from pathlib import Path
from types import MappingProxyType
from typing import Final

import numpy as np
from scipy.spatial.transform import Rotation

from hoi_envs.motion.clip import CLIP_JOINTS, DEFAULT_FPS, MotionClip, resample
from hoi_envs.motion.importers.common import ImportFormatError
from hoi_envs.motion.importers.kinematics import NeutralKinematics
from hoi_envs.util.rotations import matrix_to_axis_angle, matrix_to_quat, quat_to_matrix
from smplx_assets.humanoid.body import neutral_body
from smplx_assets.humanoid.mjcf import CANONICAL_TO_WORLD_QUAT
from smplx_assets.humanoid.skeleton import HUMANOID_JOINTS, HUMANOID_PARENTS

__all__ = ["CMU_JOINT_MAP", "BvhJoint", "BvhMotion", "import_bvh", "parse_bvh", "retarget"]

CMU_JOINT_MAP: Final = MappingProxyType(
    {
        "Hips": "pelvis",
        "LeftUpLeg": "left_hip",
        "LeftLeg": "left_knee",
        "LeftFoot": "left_ankle",
        "LeftToeBase": "left_foot",
        "RightUpLeg": "right_hip",
        "RightLeg": "right_knee",
        "RightFoot": "right_ankle",
        "RightToeBase": "right_foot",
        "Spine": "spine1",
        "Spine1": "spine2",
        "Spine2": "spine3",
        "Neck": "neck",
        "Head": "head",
        "LeftShoulder": "left_collar",
        "LeftArm": "left_shoulder",
        "LeftForeArm": "left_elbow",
        "LeftHand": "left_wrist",
        "RightShoulder": "right_collar",
        "RightArm": "right_shoulder",
        "RightForeArm": "right_elbow",
        "RightHand": "right_wrist",
    }
)
"""BVH joint -> SMPL-X joint for CMU-style skeletons; entries absent from a file are
skipped (CMU's cgspeed files have ``LowerBack, Spine, Spine1``: spine3 is then left to
follow spine2)."""

_CHANNELS: Final[frozenset[str]] = frozenset(
    f"{a}{k}" for a in "XYZ" for k in ("position", "rotation")
)


@dataclass(frozen=True)
class BvhJoint:
    """One BVH joint.

    Attributes:
        name: Joint name.
        parent: Index of the parent joint (-1 for the root).
        offset: ``(3,)`` offset from the parent in the rest pose (file units).
        channels: Channel names in file order.
    """

    name: str
    parent: int
    offset: np.ndarray
    channels: tuple[str, ...]


@dataclass(frozen=True)
class BvhMotion:
    """A parsed BVH file.

    Attributes:
        joints: Joints in file order (parents first).
        frame_time: Seconds per frame.
        values: ``(F, n_channels)`` channel values, joints' channels in file order.
    """

    joints: tuple[BvhJoint, ...]
    frame_time: float
    values: np.ndarray

    def channel_slice(self, joint: int) -> slice:
        """Columns of ``values`` that belong to joint ``joint``."""
        start = sum(len(j.channels) for j in self.joints[:joint])
        return slice(start, start + len(self.joints[joint].channels))

    def rest_positions(self) -> np.ndarray:
        """``(J, 3)`` joint positions of the rest pose (file units, root at its offset)."""
        out = np.zeros((len(self.joints), 3))
        for k, j in enumerate(self.joints):
            out[k] = j.offset + (out[j.parent] if j.parent >= 0 else 0.0)
        return out

    def global_rotations(self) -> np.ndarray:
        """``(F, J, 3, 3)`` world rotations of every joint in every frame."""
        n = len(self.values)
        out = np.zeros((n, len(self.joints), 3, 3))
        for k, j in enumerate(self.joints):
            cols = self.values[:, self.channel_slice(k)]
            rots = [(c[0].lower(), cols[:, i]) for i, c in enumerate(j.channels) if "rotation" in c]
            local = np.broadcast_to(np.eye(3), (n, 3, 3)).copy()
            if rots:
                seq = "".join(a.upper() for a, _ in rots)  # upper case: intrinsic
                angles = np.stack([v for _, v in rots], axis=1)
                local = Rotation.from_euler(seq, angles, degrees=True).as_matrix()
            out[:, k] = local if j.parent < 0 else out[:, j.parent] @ local
        return out

    def root_positions(self) -> np.ndarray:
        """``(F, 3)`` root positions (file units)."""
        root = self.joints[0]
        pos = np.tile(root.offset, (len(self.values), 1))
        cols = self.values[:, self.channel_slice(0)]
        for i, c in enumerate(root.channels):
            if "position" in c:
                pos[:, "XYZ".index(c[0])] = cols[:, i]
        return pos


class _Tokens:
    def __init__(self, text: str, where: str) -> None:
        self.where = where
        self.items = [
            (tok, n + 1) for n, line in enumerate(text.splitlines()) for tok in line.split()
        ]
        self.pos = 0

    def next(self, what: str) -> tuple[str, int]:
        if self.pos >= len(self.items):
            raise ImportFormatError(f"{self.where}: unexpected end of file, expected {what}")
        self.pos += 1
        return self.items[self.pos - 1]

    def expect(self, word: str) -> int:
        tok, line = self.next(repr(word))
        if tok != word:
            raise ImportFormatError(f"{self.where}: line {line}: expected {word!r}, got {tok!r}")
        return line

    def number(self, what: str) -> float:
        tok, line = self.next(what)
        try:
            value = float(tok)
        except ValueError:
            raise ImportFormatError(
                f"{self.where}: line {line}: {what} must be a number, got {tok!r}"
            ) from None
        if not np.isfinite(value):
            raise ImportFormatError(f"{self.where}: line {line}: {what} is not finite ({tok})")
        return value


def _parse_joint(tk: _Tokens, name: str, parent: int, joints: list[BvhJoint]) -> None:
    tk.expect("{")
    tk.expect("OFFSET")
    offset = np.array([tk.number(f"OFFSET of {name!r}") for _ in range(3)])
    tk.expect("CHANNELS")
    count = tk.number(f"CHANNELS count of {name!r}")
    channels = tuple(tk.next(f"channel of {name!r}")[0] for _ in range(int(count)))
    bad = [c for c in channels if c not in _CHANNELS]
    if bad or count != int(count) or not 0 <= count <= 6:
        raise ImportFormatError(
            f"{tk.where}: joint {name!r}: bad CHANNELS {int(count)} {list(channels)}; valid "
            f"names are {sorted(_CHANNELS)}"
        )
    if any(j.name == name for j in joints):
        raise ImportFormatError(f"{tk.where}: joint name {name!r} appears twice")
    index = len(joints)
    joints.append(BvhJoint(name, parent, offset, channels))
    while True:
        tok, line = tk.next(f"JOINT, End Site or '}}' in {name!r}")
        if tok == "}":
            return
        if tok == "JOINT":
            _parse_joint(tk, tk.next("joint name")[0], index, joints)
        elif tok == "End":
            tk.expect("Site")
            tk.expect("{")
            tk.expect("OFFSET")
            for _ in range(3):
                tk.number(f"End Site OFFSET in {name!r}")
            tk.expect("}")
        else:
            raise ImportFormatError(
                f"{tk.where}: line {line}: expected JOINT, End Site or '}}' in {name!r}, "
                f"got {tok!r}"
            )


def parse_bvh(path: str | os.PathLike) -> BvhMotion:
    """Parse a BVH file (module docstring).

    Raises:
        FileNotFoundError: ``path`` does not exist.
        ImportFormatError: Naming the file (and line) on any malformed part: missing
            sections, bad channels, duplicate joints, zero frames, a frame count or a
            line length that does not match, non-finite values.
    """
    path = Path(path)
    if not path.is_file():
        raise FileNotFoundError(f"{path}: no such file")
    where = f"BVH file {path}"
    text = path.read_text(encoding="utf-8", errors="replace")
    head, sep, motion = text.partition("MOTION")
    if not sep:
        raise ImportFormatError(f"{where}: no MOTION section")
    tk = _Tokens(head, where)
    tk.expect("HIERARCHY")
    tk.expect("ROOT")
    joints: list[BvhJoint] = []
    _parse_joint(tk, tk.next("root name")[0], -1, joints)
    lines = [ln for ln in motion.splitlines() if ln.strip()]
    if len(lines) < 2 or not lines[0].strip().startswith("Frames:"):
        raise ImportFormatError(f"{where}: MOTION must start with 'Frames: F' and 'Frame Time: dt'")
    try:
        frames = int(lines[0].split(":", 1)[1])
        if not lines[1].strip().startswith("Frame Time:"):
            raise ValueError(lines[1])
        dt = float(lines[1].split(":", 1)[1])
    except ValueError as exc:
        raise ImportFormatError(f"{where}: bad 'Frames' / 'Frame Time' lines ({exc})") from None
    if frames <= 0:
        raise ImportFormatError(f"{where}: 'Frames' is {frames}; a motion needs at least one frame")
    if not (np.isfinite(dt) and dt > 0):
        raise ImportFormatError(f"{where}: 'Frame Time' must be > 0 s, got {dt}")
    rows = lines[2:]
    if len(rows) != frames:
        raise ImportFormatError(
            f"{where}: 'Frames' says {frames} but {len(rows)} frame lines follow"
        )
    width = sum(len(j.channels) for j in joints)
    values = np.zeros((frames, width))
    for k, row in enumerate(rows):
        parts = row.split()
        if len(parts) != width:
            raise ImportFormatError(
                f"{where}: frame {k} has {len(parts)} values, the hierarchy has {width} channels"
            )
        try:
            values[k] = [float(p) for p in parts]
        except ValueError as exc:
            raise ImportFormatError(f"{where}: frame {k}: {exc}") from None
    if not np.all(np.isfinite(values)):
        k = int(np.argwhere(~np.isfinite(values))[0, 0])
        raise ImportFormatError(f"{where}: frame {k} contains non-finite values")
    return BvhMotion(tuple(joints), dt, values)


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
    """SMPL-X joint -> BVH joint index, validated."""
    valid = ("pelvis", *CLIP_JOINTS)
    bad = sorted(v for v in joint_map.values() if v not in valid)
    if bad:
        raise ImportFormatError(
            f"{where}: joint map names unknown SMPL-X joints {bad}; valid: {valid}"
        )
    names = [j.name for j in motion.joints]
    out: dict[str, int] = {}
    for b, s in joint_map.items():
        if b not in names:
            continue
        if s in out:
            raise ImportFormatError(f"{where}: SMPL-X joint {s!r} mapped from two BVH joints")
        out[s] = names.index(b)
    if out.get("pelvis") != 0:
        raise ImportFormatError(
            f"{where}: the root joint {names[0]!r} must map to 'pelvis' (joint map: "
            f"{ {b: s for b, s in joint_map.items() if b in names} })"
        )
    return out


def retarget(
    motion: BvhMotion,
    joint_map: dict[str, str] | None = None,
    *,
    scale: float | None = None,
    to_canonical: np.ndarray | None = None,
    name: str = "bvh",
    where: str = "BVH motion",
) -> MotionClip:
    """A clip at the file's rate from a parsed BVH (module docstring, "Retargeting").

    Raises:
        ImportFormatError: Unknown SMPL-X names in the map, a root not mapped to the
            pelvis, or ``scale=None`` without mapped left hip and ankle.
    """
    jm = _check_map(where, motion, dict(CMU_JOINT_MAP if joint_map is None else joint_map))
    C = np.eye(3) if to_canonical is None else np.asarray(to_canonical, dtype=float)
    rest = motion.rest_positions() @ C.T
    body = neutral_body()
    if scale is None:
        if "left_hip" not in jm or "left_ankle" not in jm:
            raise ImportFormatError(f"{where}: pass scale= (no left hip and ankle to estimate it)")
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
    return MotionClip(
        name=name,
        fps=1.0 / motion.frame_time,
        root_pos=scale * motion.root_positions() @ C.T @ W.T,
        root_rot=matrix_to_quat(W @ G[:, 0]),
        joint_rot=joint_rot,
        category="body",
        source=f"{where} (user data), scale {scale:.6g} m per unit",
    )


def import_bvh(
    path: str | os.PathLike,
    *,
    joint_map: dict[str, str] | None = None,
    scale: float | None = None,
    to_canonical: np.ndarray | None = None,
    fps: float = DEFAULT_FPS,
    align_ground: bool = True,
) -> MotionClip:
    """Parse, retarget and resample a BVH file; optionally put its lowest point on z = 0.

    Args:
        path: The ``.bvh`` file.
        joint_map: BVH joint -> SMPL-X joint (default :data:`CMU_JOINT_MAP`).
        scale: Metres per file unit (``None``: estimated from the leg length).
        to_canonical: ``(3, 3)`` rotation from the BVH world to SMPL-X's canonical frame.
        fps: Output frame rate.
        align_ground: Shift the clip (one constant) so that its lowest point is at z = 0.

    Raises:
        FileNotFoundError: ``path`` does not exist.
        ImportFormatError: Naming the file, on a malformed file or joint map.
    """
    path = Path(path)
    motion = parse_bvh(path)
    clip = resample(
        retarget(motion, joint_map, scale=scale, to_canonical=to_canonical,
                 name=f"bvh_{path.stem}", where=f"BVH file {path}"),
        fps,
    )  # fmt: skip
    if align_ground:
        low = float(NeutralKinematics().track(clip).lowest_z.min())
        clip = replace(clip, root_pos=clip.root_pos - np.array([0.0, 0.0, low]))
    return clip
