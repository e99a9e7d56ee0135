"""BVH motion files: the parser and the forward kinematics of the file's skeleton.

**Format.** ``HIERARCHY`` with one ``ROOT`` and nested ``JOINT`` / ``End Site`` blocks,
each with ``OFFSET x y z`` and (not End Sites) ``CHANNELS n ...`` in any order of
``X/Y/Zposition`` and ``X/Y/Zrotation``; then ``MOTION``, ``Frames: F``, ``Frame Time: dt``
and ``F`` lines of values. A joint's local rotation is the product of its rotation
channels in the listed order (intrinsic; ``Zrotation Yrotation Xrotation`` gives
``Rz @ Ry @ Rx``), in degrees. The root's position is its position channels (its
``OFFSET`` when it has none); a non-root joint with position channels is placed by them
instead of its offset.

Joint names are mapped to SMPL-X by :mod:`~hoi_envs.motion.importers.bvh_names`; the
retargeting and the import are :mod:`~hoi_envs.motion.importers.bvh_retarget`.
"""

from __future__ import annotations

import os
from dataclasses import dataclass
from pathlib import Path
from typing import Final

import numpy as np
from scipy.spatial.transform import Rotation

from hoi_envs.motion.importers.common import ImportFormatError

__all__ = ["BvhJoint", "BvhMotion", "parse_bvh"]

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

    @property
    def names(self) -> list[str]:
        """Joint names in file order."""
        return [j.name for j in self.joints]

    @property
    def parents(self) -> list[int]:
        """Parent index per joint (-1 for the root)."""
        return [j.parent for j in self.joints]

    def global_positions(self, rotations: np.ndarray | None = None) -> np.ndarray:
        """``(F, J, 3)`` world positions of every joint in every frame (file units).

        Args:
            rotations: :meth:`global_rotations` if already computed.
        """
        G = self.global_rotations() if rotations is None else rotations
        n = len(self.values)
        out = np.zeros((n, len(self.joints), 3))
        for k, j in enumerate(self.joints):
            local = np.tile(j.offset, (n, 1))
            cols = self.values[:, self.channel_slice(k)]
            for i, c in enumerate(j.channels):
                if "position" in c:
                    local[:, "XYZ".index(c[0])] = cols[:, i]
            if j.parent < 0:
                out[:, k] = local
            else:
                out[:, k] = out[:, j.parent] + np.einsum("fab,fb->fa", G[:, j.parent], local)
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
    if path.is_dir():
        raise ImportFormatError(f"BVH file {path} is a directory; give the .bvh file itself")
    if not path.is_file():
        raise FileNotFoundError(f"BVH file {path}: no such file")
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
