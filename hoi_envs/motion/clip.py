"""The reference-motion clip: format, validation, ``.npz`` storage, resampling, ``qpos``.

A :class:`MotionClip` is a sequence of humanoid poses at a fixed frame rate, keyed by
SMPL-X joint names (:data:`~smplx_assets.humanoid.skeleton.HUMANOID_JOINTS`):

* ``root_pos (T, 3)``: the pelvis joint's world position (MuJoCo world, z up, metres);
* ``root_rot (T, 4)``: the pelvis body's world rotation, quaternion ``(w, x, y, z)``. In the
  rest pose this is :data:`~smplx_assets.humanoid.mjcf.CANONICAL_TO_WORLD_QUAT` (facing world -y);
* ``joint_rot``: joint name -> ``(T, 3)`` axis-angle *local* (parent-relative) rotation, the
  same quantity as SMPL-X's ``body_pose`` / ``right_hand_pose`` entries; joints that are
  missing are the identity (rest pose);
* optionally an object's world pose ``object_pos (T, 3)`` / ``object_rot (T, 4)`` and hand
  contacts ``contacts (T, 16)`` (:data:`~smplx_assets.humanoid.skeleton.HAND_JOINTS` order).

Storage: :func:`save_npz` writes one ``.npz`` (atomically) with a ``version`` field
(:data:`CLIP_FORMAT_VERSION`); :func:`load_npz` checks every key and raises
:class:`ClipFormatError` naming the file and the key on missing keys, wrong shapes,
non-finite values, zero frames and unknown joint names.

Time: frame ``k`` is at ``t = k / fps``; a clip of ``T`` frames lasts ``(T - 1) / fps``.
"""

from __future__ import annotations

import os
from dataclasses import dataclass, field
from pathlib import Path
from typing import Final, NamedTuple

import mujoco
import numpy as np

from hoi_envs.motion.archive import NpzFileError, read_npz
from hoi_envs.util.io import write_npz
from hoi_envs.util.rotations import axis_angle_to_quat, quat_normalize, quat_to_axis_angle
from smplx_assets.humanoid.mjcf import CANONICAL_TO_WORLD_QUAT
from smplx_assets.humanoid.pose import PoseConverter
from smplx_assets.humanoid.skeleton import (
    HAND_JOINTS,
    HUMANOID_JOINTS,
    SMPLX_BODY_POSE_JOINTS,
    SMPLX_RIGHT_HAND_POSE_JOINTS,
)

CLIP_FORMAT_VERSION: Final[int] = 1
"""Version of the ``.npz`` layout written by :func:`save_npz` (checked by :func:`load_npz`)."""

CATEGORIES: Final[tuple[str, ...]] = ("body", "hand")
"""Clip categories: whole-body motion (body prior) or finger motion (hand prior)."""

DEFAULT_FPS: Final[float] = 30.0
"""Frame rate of the library and of the demo features: the policy rate (30 Hz)."""

CLIP_JOINTS: Final[tuple[str, ...]] = HUMANOID_JOINTS[1:]
"""Joints a clip may carry local rotations for: every humanoid joint but the pelvis (whose
rotation is ``root_rot``)."""

N_CONTACTS: Final[int] = len(HAND_JOINTS)

_REQUIRED_KEYS: Final = (
    "version",
    "name",
    "fps",
    "category",
    "source",
    "root_pos",
    "root_rot",
    "joint_names",
    "joint_rot",
)
_OPTIONAL_KEYS: Final = ("object_pos", "object_rot", "contacts")


class ClipFormatError(ValueError):
    """A clip (in memory or in a file) that does not follow the format."""


def _check_array(
    where: str, key: str, value: object, trailing: tuple[int, ...], frames: int | None
) -> np.ndarray:
    arr = np.asarray(value, dtype=np.float64)
    if arr.ndim != 1 + len(trailing) or arr.shape[1:] != trailing:
        want = ", ".join(["T", *map(str, trailing)])
        raise ClipFormatError(f"{where}: {key!r} must have shape ({want}), got {arr.shape}")
    if arr.shape[0] == 0:
        raise ClipFormatError(f"{where}: {key!r} has zero frames")
    if frames is not None and arr.shape[0] != frames:
        raise ClipFormatError(f"{where}: {key!r} has {arr.shape[0]} frames, root_pos has {frames}")
    if not np.all(np.isfinite(arr)):
        bad = np.argwhere(~np.isfinite(arr))[0].tolist()
        raise ClipFormatError(f"{where}: {key!r} contains non-finite values (first at {bad})")
    return arr


@dataclass
class MotionClip:
    """A humanoid motion clip (see the module docstring for the conventions).

    Attributes:
        name: Clip name (library key).
        fps: Frame rate (Hz), > 0.
        root_pos: ``(T, 3)`` pelvis world positions (m).
        root_rot: ``(T, 4)`` pelvis world rotations ``(w, x, y, z)`` (normalised here).
        joint_rot: Joint name -> ``(T, 3)`` local axis-angle rotations; missing = identity.
        category: ``"body"`` or ``"hand"``.
        source: Where the clip came from (generator, file, licence).
        object_pos: Optional ``(T, 3)`` object world positions.
        object_rot: Optional ``(T, 4)`` object world rotations ``(w, x, y, z)``.
        contacts: Optional ``(T, 16)`` bool hand-object contacts (:data:`HAND_JOINTS`).

    Raises:
        ClipFormatError: On wrong shapes, non-finite values, zero frames, unknown joints,
            an unknown category or a non-positive frame rate.
    """

    name: str
    fps: float
    root_pos: np.ndarray
    root_rot: np.ndarray
    joint_rot: dict[str, np.ndarray] = field(default_factory=dict)
    category: str = "body"
    source: str = ""
    object_pos: np.ndarray | None = None
    object_rot: np.ndarray | None = None
    contacts: np.ndarray | None = None

    def __post_init__(self) -> None:
        self.validate(f"clip {self.name!r}")

    def validate(self, where: str) -> None:
        """Check (and normalise) every field; ``where`` prefixes the error messages."""
        fps = float(self.fps)
        if not np.isfinite(fps) or fps <= 0:
            raise ClipFormatError(f"{where}: 'fps' must be a positive number, got {self.fps!r}")
        self.fps = fps
        if self.category not in CATEGORIES:
            raise ClipFormatError(
                f"{where}: 'category' must be one of {CATEGORIES}, got {self.category!r}"
            )
        self.root_pos = _check_array(where, "root_pos", self.root_pos, (3,), None)
        n = self.root_pos.shape[0]
        rot = _check_array(where, "root_rot", self.root_rot, (4,), n)
        if np.any(np.linalg.norm(rot, axis=1) < 1e-9):
            raise ClipFormatError(f"{where}: 'root_rot' contains a zero quaternion")
        self.root_rot = quat_normalize(rot)
        unknown = sorted(set(self.joint_rot) - set(CLIP_JOINTS))
        if unknown:
            raise ClipFormatError(
                f"{where}: unknown joints {unknown} in 'joint_rot'; valid: SMPL-X names of "
                f"the humanoid except the pelvis ({', '.join(CLIP_JOINTS[:3])}, ...)"
            )
        self.joint_rot = {
            j: _check_array(where, f"joint_rot[{j!r}]", self.joint_rot[j], (3,), n)
            for j in CLIP_JOINTS
            if j in self.joint_rot
        }
        if self.object_pos is not None:
            self.object_pos = _check_array(where, "object_pos", self.object_pos, (3,), n)
        if self.object_rot is not None:
            orot = _check_array(where, "object_rot", self.object_rot, (4,), n)
            self.object_rot = quat_normalize(orot)
        if self.contacts is not None:
            c = np.asarray(self.contacts)
            _check_array(where, "contacts", c.astype(np.float64), (N_CONTACTS,), n)
            self.contacts = c.astype(bool)

    @property
    def n_frames(self) -> int:
        """Number of frames ``T``."""
        return int(self.root_pos.shape[0])

    @property
    def duration(self) -> float:
        """Duration ``(T - 1) / fps`` in seconds."""
        return (self.n_frames - 1) / self.fps

    def joint_rot_array(self, joints: tuple[str, ...]) -> np.ndarray:
        """``(T, len(joints), 3)`` local axis-angle rotations (identity where missing)."""
        out = np.zeros((self.n_frames, len(joints), 3))
        for k, j in enumerate(joints):
            if j in self.joint_rot:
                out[:, k] = self.joint_rot[j]
        return out


# ------------------------------------------------------------------------- storage
def save_npz(clip: MotionClip, path: str | os.PathLike) -> Path:
    """Write ``clip`` as an ``.npz`` file (atomically: temp file + rename).

    Args:
        clip: The clip.
        path: Destination (``.npz`` is appended by numpy if missing, so pass it).

    Returns:
        The path written.
    """
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    joints = tuple(j for j in CLIP_JOINTS if j in clip.joint_rot)
    arrays: dict[str, np.ndarray] = {
        "version": np.array(CLIP_FORMAT_VERSION),
        "name": np.array(clip.name),
        "fps": np.array(clip.fps),
        "category": np.array(clip.category),
        "source": np.array(clip.source),
        "root_pos": clip.root_pos,
        "root_rot": clip.root_rot,
        "joint_names": np.array(joints, dtype=str),
        "joint_rot": clip.joint_rot_array(joints),
    }
    for key in _OPTIONAL_KEYS:
        value = getattr(clip, key)
        if value is not None:
            arrays[key] = value
    return write_npz(path, **arrays)


def _format_hint(arrays: dict[str, np.ndarray]) -> str:
    """What a file lacking the clip keys is instead, when its keys tell (else ``""``)."""
    if {"transl", "global_orient", "body_pose"} <= set(arrays):
        return (
            "; this file is an SMPL-X motion (hoi_envs.motion.export's format), which "
            "`python -m hoi_agents.render --motion` and `python -m hoi_agents.evaluate "
            "--motion` read"
        )
    return ""


def _scalar(where: str, arrays: dict[str, np.ndarray], key: str, kind: type) -> int | float:
    try:
        return kind(np.asarray(arrays[key]).reshape(()))
    except (TypeError, ValueError) as exc:
        raise ClipFormatError(
            f"{where}: {key!r} must be a single number, got {arrays[key]!r}"
        ) from exc


def load_npz(path: str | os.PathLike) -> MotionClip:
    """Read a clip written by :func:`save_npz`.

    Raises:
        ClipFormatError: Naming the file and the key, on a file that is not a readable
            ``.npz`` (empty, truncated, corrupt, a BVH or other text file: the message says
            which, and how to import a BVH), a missing key, an unsupported version, wrong
            shapes, non-finite values, zero frames or unknown joints.
        FileNotFoundError: If the file does not exist or is a directory.
    """
    path = Path(path)
    where = f"clip file {path}"
    try:
        npz = read_npz(path, where)
    except NpzFileError as exc:
        raise ClipFormatError(str(exc)) from exc
    missing = [k for k in _REQUIRED_KEYS if k not in npz]
    if missing:
        raise ClipFormatError(
            f"{where}: missing key(s) {missing} (it has {sorted(npz)}); a clip file has "
            f"{list(_REQUIRED_KEYS)}{_format_hint(npz)}"
        )
    version = _scalar(where, npz, "version", int)
    if version != CLIP_FORMAT_VERSION:
        raise ClipFormatError(
            f"{where}: 'version' is {version}; this code reads version {CLIP_FORMAT_VERSION}"
        )
    names = [str(n) for n in np.atleast_1d(npz["joint_names"])] if npz["joint_names"].size else []
    jr = np.asarray(npz["joint_rot"], dtype=np.float64)
    if jr.ndim != 3 or jr.shape[1:] != (len(names), 3):
        raise ClipFormatError(
            f"{where}: 'joint_rot' must have shape (T, {len(names)}, 3) for the "
            f"{len(names)} 'joint_names', got {jr.shape}"
        )
    if len(set(names)) != len(names):
        raise ClipFormatError(f"{where}: 'joint_names' has duplicates: {names}")
    clip = MotionClip.__new__(MotionClip)
    clip.name = str(npz["name"])
    clip.fps = _scalar(where, npz, "fps", float)
    clip.category = str(npz["category"])
    clip.source = str(npz["source"])
    clip.root_pos = npz["root_pos"]
    clip.root_rot = npz["root_rot"]
    clip.joint_rot = {n: jr[:, k] for k, n in enumerate(names)}
    for key in _OPTIONAL_KEYS:
        setattr(clip, key, npz.get(key))
    clip.validate(where)
    return clip


# ---------------------------------------------------------------------- resampling
def _slerp(q0: np.ndarray, q1: np.ndarray, alpha: np.ndarray) -> np.ndarray:
    """Spherical interpolation of unit quaternions ``(..., 4)`` with weights ``alpha (...)``."""
    dot = np.sum(q0 * q1, axis=-1, keepdims=True)
    q1 = np.where(dot < 0.0, -q1, q1)
    dot = np.abs(dot).clip(max=1.0)
    theta = np.arccos(dot)
    sin = np.sin(theta)
    a = alpha[..., None]
    small = sin < 1e-8
    s = np.where(small, 1.0, sin)
    w0 = np.where(small, 1.0 - a, np.sin((1.0 - a) * theta) / s)
    w1 = np.where(small, a, np.sin(a * theta) / s)
    out = w0 * q0 + w1 * q1
    return out / np.linalg.norm(out, axis=-1, keepdims=True)


def _sample_times(n_frames: int, fps: float, times: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Left frame index and blend weight of every time (seconds) in a clip."""
    x = np.clip(times * fps, 0.0, n_frames - 1)
    i = np.minimum(np.floor(x).astype(int), max(n_frames - 2, 0))
    return i, x - i


def resample(clip: MotionClip, fps: float = DEFAULT_FPS) -> MotionClip:
    """The clip at another frame rate: linear for positions, slerp for rotations.

    New frames are at ``k / fps`` for ``k = 0 .. floor(duration * fps)``: the first frame
    is kept exactly, the duration shrinks by less than one new frame (exactly kept, with
    the last frame, when ``duration * fps`` is an integer).

    Args:
        clip: Source clip.
        fps: Target frame rate (Hz).

    Returns:
        A new clip (the source is unchanged); contacts are taken from the nearest frame.
    """
    if not np.isfinite(fps) or fps <= 0:
        raise ValueError(f"fps must be positive, got {fps!r}")
    n_new = int(np.floor(clip.duration * fps + 1e-6)) + 1
    times = np.arange(n_new) / fps
    times[-1] = min(times[-1], clip.duration)
    if clip.n_frames == 1:
        i, a = np.zeros(n_new, int), np.zeros(n_new)
        j = i
    else:
        i, a = _sample_times(clip.n_frames, clip.fps, times)
        j = i + 1

    def lin(x: np.ndarray) -> np.ndarray:
        return x[i] * (1.0 - a[:, None]) + x[j] * a[:, None]

    def slerp_quat(q: np.ndarray) -> np.ndarray:
        return _slerp(q[i], q[j], a)

    def slerp_aa(aa: np.ndarray) -> np.ndarray:
        q = axis_angle_to_quat(aa)
        return quat_to_axis_angle(_slerp(q[i], q[j], a))

    nearest = np.rint(times * clip.fps).astype(int).clip(0, clip.n_frames - 1)
    return MotionClip(
        name=clip.name,
        fps=float(fps),
        root_pos=lin(clip.root_pos),
        root_rot=slerp_quat(clip.root_rot),
        joint_rot={k: slerp_aa(v) for k, v in clip.joint_rot.items()},
        category=clip.category,
        source=clip.source,
        object_pos=None if clip.object_pos is None else lin(clip.object_pos),
        object_rot=None if clip.object_rot is None else slerp_quat(clip.object_rot),
        contacts=None if clip.contacts is None else clip.contacts[nearest],
    )


def window(clip: MotionClip, start_s: float, length_s: float) -> MotionClip:
    """The frames of ``[start_s, start_s + length_s]`` (nearest frames, both ends included).

    Args:
        clip: Source clip.
        start_s: Start time (s), ``>= 0``.
        length_s: Window length (s), ``> 0``; the window has ``round(length_s * fps) + 1``
            frames.

    Returns:
        A new clip named ``"<name>@<start>s"``.

    Raises:
        ValueError: If the window does not lie inside the clip.
    """
    first = round(start_s * clip.fps)
    n = round(length_s * clip.fps) + 1
    if start_s < 0 or length_s <= 0 or first + n > clip.n_frames:
        raise ValueError(
            f"window [{start_s}, {start_s + length_s}] s is outside clip {clip.name!r} "
            f"(0 to {clip.duration:.3f} s, {clip.n_frames} frames at {clip.fps} Hz)"
        )
    sl = slice(first, first + n)

    def cut(x: np.ndarray | None) -> np.ndarray | None:
        return None if x is None else x[sl].copy()

    return MotionClip(
        name=f"{clip.name}@{start_s:g}s",
        fps=clip.fps,
        root_pos=clip.root_pos[sl].copy(),
        root_rot=clip.root_rot[sl].copy(),
        joint_rot={k: v[sl].copy() for k, v in clip.joint_rot.items()},
        category=clip.category,
        source=clip.source,
        object_pos=cut(clip.object_pos),
        object_rot=cut(clip.object_rot),
        contacts=cut(clip.contacts),
    )


# ---------------------------------------------------------------------------- qpos
class QposConversion(NamedTuple):
    """Result of :func:`to_qpos`.

    Attributes:
        qpos: ``(T, nq)`` joint positions.
        n_clipped: Number of hinge values (frames x hinges) moved into the joint limits.
        max_violation: Largest distance (rad) of a hinge value outside its limits (0 if none).
    """

    qpos: np.ndarray
    n_clipped: int
    max_violation: float


def to_qpos(
    clip: MotionClip, model: mujoco.MjModel, converter: PoseConverter | None = None
) -> QposConversion:
    """``qpos`` of a clip for a humanoid model (``full``, ``body`` or ``hand`` variant).

    The clip becomes SMPL-X parameters (``transl = root_pos - J0``, ``global_orient``,
    ``body_pose``, ``right_hand_pose``) and goes through :class:`PoseConverter`, so the
    conversion is exact for poses inside the joint limits. Only the hinges the model has
    are set (the ``hand`` variant: the 16 :data:`HAND_JOINTS`; no root); everything else
    keeps ``model.qpos0`` (an object's free joint included). Hinge values outside the
    joint limits are clipped into them and counted.

    Args:
        clip: The clip.
        model: A compiled humanoid or scene model.
        converter: Converter of that model (default: built with the neutral body's ``J0``).

    Returns:
        :class:`QposConversion` with ``(T, nq)`` ``qpos`` and the clipping counts.
    """
    if converter is None:
        from smplx_assets.humanoid.body import neutral_body

        converter = PoseConverter(model, neutral_body().smplx_pelvis)
    if converter.model is not model:
        raise ValueError("converter was built for another model")
    global_orient = quat_to_axis_angle(clip.root_rot)
    params = {
        "transl": clip.root_pos - converter.smplx_pelvis,
        "global_orient": global_orient,
        "body_pose": clip.joint_rot_array(SMPLX_BODY_POSE_JOINTS),
        "right_hand_pose": clip.joint_rot_array(SMPLX_RIGHT_HAND_POSE_JOINTS),
    }
    qpos = np.atleast_2d(converter.from_smplx(params))
    if qpos.shape[0] != clip.n_frames:  # a single-frame clip comes back as (nq,)
        qpos = qpos.reshape(clip.n_frames, -1)
    hinge = (model.jnt_type == mujoco.mjtJoint.mjJNT_HINGE) & (model.jnt_limited > 0)
    adr = model.jnt_qposadr[hinge]
    lo, hi = model.jnt_range[hinge].T
    values = qpos[:, adr]
    excess = np.maximum(lo - values, values - hi)
    n_clipped = int(np.count_nonzero(excess > 0))
    qpos[:, adr] = np.clip(values, lo, hi)
    return QposConversion(qpos, n_clipped, float(max(excess.max(initial=0.0), 0.0)))


def rest_clip(name: str, n_frames: int, fps: float = DEFAULT_FPS, **kwargs) -> MotionClip:
    """A clip holding the rest pose (T-pose, standing at the origin facing -y).

    Args:
        name: Clip name.
        n_frames: Number of frames.
        fps: Frame rate.
        **kwargs: Further :class:`MotionClip` fields (``joint_rot``, ``category``, ...).

    Returns:
        The clip; ``root_pos`` is the neutral body's standing pelvis position.
    """
    from smplx_assets.humanoid.body import neutral_body

    p = neutral_body().position("pelvis")
    root = np.array([p[0], -p[2], p[1]])
    return MotionClip(
        name=name,
        fps=fps,
        root_pos=np.tile(root, (n_frames, 1)),
        root_rot=np.tile(CANONICAL_TO_WORLD_QUAT, (n_frames, 1)),
        **kwargs,
    )
