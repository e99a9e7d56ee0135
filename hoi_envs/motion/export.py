"""Our SMPL-X motion export format: :class:`MotionRecord` and its ``.npz`` file.

A motion is a sequence of SMPL-X pose parameters of the humanoid plus the object's pose,
the format every tool of the toolkit reads and writes (policy rollouts, reference clips,
motions from other methods given to ``python -m hoi_agents.evaluate --motion``).

File keys (``np.savez``; no pickles, so ``np.load(path)`` opens it anywhere):

====================  ==========  ===========================================================
key                   shape       meaning
====================  ==========  ===========================================================
``transl``            (T, 3)      SMPL-X ``transl`` (pelvis world position minus ``J0``)
``global_orient``     (T, 3)      pelvis rotation, axis-angle, MuJoCo's z-up world
``body_pose``         (T, 63)     21 body joints x axis-angle (SMPL-X order)
``right_hand_pose``   (T, 45)     15 right-hand joints x axis-angle (MANO order)
``left_hand_pose``    (T, 45)     zeros (our humanoid has no left fingers)
``jaw_pose``          (T, 3)      zeros; likewise ``leye_pose`` and ``reye_pose``
``expression``        (T, 10)     zeros
``betas``             (B,)        shape coefficients (10 zeros for the neutral body)
``gender``            ()          ``"neutral"``
``mocap_frame_rate``  ()          frames per second (AMASS's key)
``surface_model_type``  ()        ``"smplx"``
``hoi_format_version``  ()        :data:`FORMAT_VERSION`
``object_name``       ()          object library name or mesh stem (optional)
``object_transl``     (T, 3)      object frame origin in the world (optional)
``object_orient``     (T, 3)      object rotation, axis-angle: ``x_world = R x_obj + t``
``phase``             (T,)        task phase ``eta`` per frame (optional)
``wrist_targets``     (n, 3)      trajectory targets of the right wrist (optional)
``wrist_target_frames``  (n,)     frame each target was activated, -1: never (optional)
``table_pos``         (3,)        world position of the table body (optional)
``hand_contact``      (T,)        whether the simulated hand touched the object (optional;
                                  a physics rollout's own contacts, from which the
                                  evaluation decides its grasp success)
``on_support``        (T,)        whether the simulated object touched the table or the
                                  floor (optional, with ``hand_contact``)
====================  ==========  ===========================================================

The conversion to and from simulation ``qpos`` (:func:`record_from_qpos`,
:func:`qpos_from_record`) goes through :class:`~.PoseConverter` and is exact
for poses inside the joint limits (the hinge decomposition of a rotation is unique there).
"""

from __future__ import annotations

import dataclasses
import os
from dataclasses import dataclass, field
from pathlib import Path
from typing import TYPE_CHECKING, Final

import mujoco
import numpy as np
from scipy.spatial.transform import Rotation

from hoi_envs.motion.archive import NpzFileError, read_npz
from hoi_envs.util.io import write_npz
from smplx_assets.humanoid.pose import PoseConverter

if TYPE_CHECKING:
    from hoi_envs.motion.clip import MotionClip

FORMAT_VERSION: Final[int] = 1
"""Version of the file layout above (bump when keys change meaning)."""

N_BETAS: Final[int] = 10
"""Shape coefficients written when the record has none (SMPL-X's usual 10)."""

OBJECT_JOINT: Final[str] = "object_root"
"""Name of the object's free joint in our scenes (:mod:`smplx_assets.scene`)."""

_REQUIRED: Final[tuple[str, ...]] = ("transl", "global_orient", "body_pose", "right_hand_pose")
_FPS_KEYS: Final[tuple[str, ...]] = ("mocap_frame_rate", "mocap_framerate", "fps")
_JOINTS: Final[dict[str, int]] = {
    "body_pose": 21,
    "right_hand_pose": 15,
    "left_hand_pose": 15,
}


class MotionFormatError(ValueError):
    """A motion file or record is malformed (the message names the file and key)."""


def _as_frames(value: object, key: str, width: tuple[int, ...], frames: int | None) -> np.ndarray:
    """``value`` as a finite float array of shape ``(T, *width)``; raises MotionFormatError."""
    a = np.asarray(value, dtype=np.float64)
    if len(width) == 2 and a.ndim == 2 and a.shape[1] == width[0] * width[1]:
        a = a.reshape(a.shape[0], *width)
    want = "(T, " + ", ".join(map(str, width)) + ")"
    if len(width) == 2:
        want += f" or (T, {width[0] * width[1]})"
    if a.ndim != 1 + len(width) or a.shape[1:] != width:
        raise MotionFormatError(f"key {key!r} has shape {a.shape}; expected {want}")
    if a.shape[0] == 0:
        raise MotionFormatError(f"key {key!r} has 0 frames; a motion needs at least 1")
    if frames is not None and a.shape[0] != frames:
        raise MotionFormatError(f"key {key!r} has {a.shape[0]} frames, transl has {frames}")
    bad = ~np.isfinite(a.reshape(a.shape[0], -1)).all(axis=1)
    if bad.any():
        raise MotionFormatError(
            f"key {key!r} contains non-finite values (first at frame {int(np.argmax(bad))})"
        )
    return a


@dataclass(frozen=True, eq=False)
class MotionRecord:
    """A humanoid + object motion in SMPL-X parameters (see the module docstring).

    Attributes:
        fps: Frame rate (Hz).
        transl: ``(T, 3)`` SMPL-X translation.
        global_orient: ``(T, 3)`` pelvis axis-angle in the z-up world.
        body_pose: ``(T, 21, 3)`` body joint axis-angles.
        right_hand_pose: ``(T, 15, 3)`` right-hand joint axis-angles.
        left_hand_pose: ``(T, 15, 3)`` left-hand joint axis-angles (zeros for ours).
        betas: ``(B,)`` shape coefficients (zeros: the neutral body).
        object_name: Object library name or mesh stem, if any.
        object_transl: ``(T, 3)`` object position, if any.
        object_orient: ``(T, 3)`` object axis-angle, if any (given with ``object_transl``).
        phase: ``(T,)`` task phase ``eta`` per frame, if known.
        wrist_targets: ``(n, 3)`` right-wrist trajectory targets, if any.
        wrist_target_frames: ``(n,)`` activation frame of each target (-1: never
            activated), if known.
        table_pos: ``(3,)`` world position of the table body, if known.
        hand_contact: ``(T,)`` whether the simulated hand touched the object in each frame
            (a physics rollout's own contacts), if known.
        on_support: ``(T,)`` whether the simulated object touched the table or the floor in
            each frame, if known.

    Raises:
        MotionFormatError: On wrong shapes, non-finite values, zero frames or a
            non-positive frame rate (the message names the field).
    """

    fps: float
    transl: np.ndarray
    global_orient: np.ndarray
    body_pose: np.ndarray
    right_hand_pose: np.ndarray
    left_hand_pose: np.ndarray | None = None
    betas: np.ndarray = field(default_factory=lambda: np.zeros(N_BETAS))
    object_name: str | None = None
    object_transl: np.ndarray | None = None
    object_orient: np.ndarray | None = None
    phase: np.ndarray | None = None
    wrist_targets: np.ndarray | None = None
    wrist_target_frames: np.ndarray | None = None
    table_pos: np.ndarray | None = None
    hand_contact: np.ndarray | None = None
    on_support: np.ndarray | None = None

    def __post_init__(self) -> None:
        def put(name: str, value: object) -> None:
            object.__setattr__(self, name, value)

        fps = float(self.fps)
        if not np.isfinite(fps) or fps <= 0:
            raise MotionFormatError(f"fps must be a positive number, got {self.fps!r}")
        put("fps", fps)
        transl = _as_frames(self.transl, "transl", (3,), None)
        put("transl", transl)
        t = transl.shape[0]
        put("global_orient", _as_frames(self.global_orient, "global_orient", (3,), t))
        for key, n in _JOINTS.items():
            value = getattr(self, key)
            if value is None:
                value = np.zeros((t, n, 3))
            put(key, _as_frames(value, key, (n, 3), t))
        betas = np.asarray(self.betas, dtype=np.float64).reshape(-1)
        if betas.size == 0 or not np.all(np.isfinite(betas)):
            raise MotionFormatError(f"betas must be a non-empty finite (B,) array, got {betas}")
        put("betas", betas)
        if (self.object_transl is None) != (self.object_orient is None):
            raise MotionFormatError("object_transl and object_orient must be given together")
        if self.object_transl is not None:
            put("object_transl", _as_frames(self.object_transl, "object_transl", (3,), t))
            put("object_orient", _as_frames(self.object_orient, "object_orient", (3,), t))
        if self.object_name is not None:
            put("object_name", str(self.object_name))
        if self.phase is not None:
            phase = np.asarray(self.phase, dtype=np.float64)
            if phase.shape != (t,):
                raise MotionFormatError(f"key 'phase' has shape {phase.shape}; expected ({t},)")
            put("phase", _as_frames(phase[:, None], "phase", (1,), t)[:, 0])
        if self.wrist_targets is not None:
            put("wrist_targets", _as_frames(self.wrist_targets, "wrist_targets", (3,), None))
        if self.wrist_target_frames is not None:
            frames = np.asarray(self.wrist_target_frames)
            n = None if self.wrist_targets is None else len(self.wrist_targets)
            if (
                n is None
                or frames.shape != (n,)
                or not np.issubdtype(frames.dtype, np.integer)
                or (n and frames.min() < -1)
            ):
                raise MotionFormatError(
                    f"wrist_target_frames must be ({n},) integers >= -1 (-1: never activated) "
                    f"beside wrist_targets, got shape {frames.shape} dtype {frames.dtype}"
                )
            put("wrist_target_frames", frames.astype(np.int64))
        if self.table_pos is not None:
            pos = np.asarray(self.table_pos, dtype=np.float64)
            if pos.shape != (3,) or not np.all(np.isfinite(pos)):
                raise MotionFormatError(f"table_pos must be a finite (3,) array, got {pos}")
            put("table_pos", pos)
        for key in ("hand_contact", "on_support"):
            track = getattr(self, key)
            if track is None:
                continue
            track = np.asarray(track)
            if track.shape != (t,) or track.dtype.kind not in "bui":
                raise MotionFormatError(
                    f"{key} must be a ({t},) boolean array, got shape {track.shape} "
                    f"dtype {track.dtype}"
                )
            put(key, track.astype(bool))

    @property
    def n_frames(self) -> int:
        """Number of frames ``T``."""
        return int(self.transl.shape[0])

    @property
    def duration(self) -> float:
        """Length of the motion (s): ``T / fps``."""
        return self.n_frames / self.fps

    @property
    def has_object(self) -> bool:
        """Whether the record carries object poses."""
        return self.object_transl is not None

    def replace(self, **changes: object) -> MotionRecord:
        """A validated copy with fields replaced."""
        return dataclasses.replace(self, **changes)

    def object_rotations(self) -> np.ndarray:
        """``(T, 3, 3)`` object-to-world rotations.

        Raises:
            MotionFormatError: If the record has no object poses.
        """
        if self.object_orient is None:
            raise MotionFormatError("the motion has no object poses (object_transl/orient)")
        return Rotation.from_rotvec(self.object_orient).as_matrix()


def save_smplx_npz(path: str | os.PathLike, record: MotionRecord) -> Path:
    """Write ``record`` as an SMPL-X ``.npz`` (keys in the module docstring), atomically.

    Returns:
        The path written.
    """
    t = record.n_frames
    arrays: dict[str, np.ndarray] = {
        "transl": record.transl,
        "global_orient": record.global_orient,
        "body_pose": record.body_pose.reshape(t, -1),
        "right_hand_pose": record.right_hand_pose.reshape(t, -1),
        "left_hand_pose": record.left_hand_pose.reshape(t, -1),
        "jaw_pose": np.zeros((t, 3)),
        "leye_pose": np.zeros((t, 3)),
        "reye_pose": np.zeros((t, 3)),
        "expression": np.zeros((t, 10)),
        "betas": record.betas,
        "gender": np.array("neutral"),
        "mocap_frame_rate": np.array(record.fps),
        "surface_model_type": np.array("smplx"),
        "hoi_format_version": np.array(FORMAT_VERSION),
    }
    optional = {
        "object_transl": record.object_transl,
        "object_orient": record.object_orient,
        "phase": record.phase,
        "wrist_targets": record.wrist_targets,
        "wrist_target_frames": record.wrist_target_frames,
        "table_pos": record.table_pos,
        "hand_contact": record.hand_contact,
        "on_support": record.on_support,
    }
    arrays.update({k: v for k, v in optional.items() if v is not None})
    if record.object_name is not None:
        arrays["object_name"] = np.array(record.object_name)
    return write_npz(path, **arrays)


_BVH_NEXT_STEP: Final[str] = (
    ", then write the clip as an SMPL-X motion with `python -m hoi_envs.motion export "
    "CLIP.npz OUT.npz`"
)


def _format_hint(path: Path, keys: set[str]) -> str:
    """What a file lacking the SMPL-X keys is instead, when its keys tell (else ``""``)."""
    if {"root_pos", "root_rot", "joint_rot"} <= keys:
        return (
            "; this file is a motion-library clip: write it as an SMPL-X motion with "
            f"`python -m hoi_envs.motion export {path} OUT.npz`"
        )
    return ""


def load_smplx_npz(path: str | os.PathLike) -> MotionRecord:
    """Read a motion written by :func:`save_smplx_npz` (or any SMPL-X ``.npz`` with its keys).

    ``left_hand_pose``, ``betas`` and the optional keys may be missing; the frame rate is
    read from ``mocap_frame_rate`` (or ``mocap_framerate`` / ``fps``).

    Raises:
        FileNotFoundError: The file does not exist or is a directory.
        MotionFormatError: The file is not a readable ``.npz`` (empty, truncated, corrupt,
            a BVH or other text file: the message says which, and how to import a BVH), a
            required key is missing, or a key has the wrong shape, non-finite values or
            zero frames; the message names the file and the key.
    """
    path = Path(path)
    try:
        npz = read_npz(path, bvh_next_step=_BVH_NEXT_STEP)
    except NpzFileError as exc:
        raise MotionFormatError(str(exc)) from exc
    keys = set(npz)
    missing = [k for k in _REQUIRED if k not in keys]
    fps_key = next((k for k in _FPS_KEYS if k in keys), None)
    if fps_key is None:
        missing.append("mocap_frame_rate")
    if missing:
        raise MotionFormatError(
            f"{path}: missing key(s) {missing} (it has {sorted(keys)}); an SMPL-X motion needs "
            f"{list(_REQUIRED)} and a frame rate ({' / '.join(_FPS_KEYS)})"
            f"{_format_hint(path, keys)}"
        )
    try:
        version = int(npz["hoi_format_version"]) if "hoi_format_version" in keys else None
        if version is not None and version > FORMAT_VERSION:
            raise MotionFormatError(
                f"key 'hoi_format_version' is {version}; this toolkit reads up to {FORMAT_VERSION}"
            )
        fps_arr = npz[fps_key]
        if fps_arr.size != 1:
            raise MotionFormatError(f"key {fps_key!r} must be a scalar, got {fps_arr.shape}")
        fields: dict[str, object] = {
            k: npz[k]
            for k in (
                *_REQUIRED,
                "left_hand_pose",
                "betas",
                "object_transl",
                "object_orient",
                "phase",
                "wrist_targets",
                "wrist_target_frames",
                "table_pos",
                "hand_contact",
                "on_support",
            )
            if k in keys
        }
        if "object_name" in keys:
            fields["object_name"] = str(npz["object_name"])
        try:
            fps = float(fps_arr.reshape(()))
        except (TypeError, ValueError) as exc:
            raise MotionFormatError(f"key {fps_key!r} is not a number: {fps_arr!r}") from exc
        if not np.isfinite(fps) or fps <= 0:
            raise MotionFormatError(f"key {fps_key!r} must be positive, got {fps}")
        return MotionRecord(fps=fps, **fields)
    except MotionFormatError as exc:
        raise MotionFormatError(f"{path}: {exc}") from None


# --------------------------------------------------------------------------- qpos <-> record


def _object_qpos_adr(model: mujoco.MjModel) -> int | None:
    jid = mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_JOINT, OBJECT_JOINT)
    return None if jid < 0 else int(model.jnt_qposadr[jid])


def _quat_wxyz_to_rotvec(q: np.ndarray) -> np.ndarray:
    return Rotation.from_quat(np.asarray(q, float)[..., [1, 2, 3, 0]]).as_rotvec()


def _rotvec_to_quat_wxyz(r: np.ndarray) -> np.ndarray:
    return Rotation.from_rotvec(np.asarray(r, float)).as_quat()[..., [3, 0, 1, 2]]


def record_from_qpos(
    qpos: np.ndarray,
    model: mujoco.MjModel,
    smplx_pelvis: np.ndarray,
    fps: float,
    *,
    object_pos: np.ndarray | None = None,
    object_quat: np.ndarray | None = None,
    object_name: str | None = None,
    betas: np.ndarray | None = None,
    phase: np.ndarray | None = None,
    wrist_targets: np.ndarray | None = None,
    wrist_target_frames: np.ndarray | None = None,
    table_pos: np.ndarray | None = None,
    hand_contact: np.ndarray | None = None,
    on_support: np.ndarray | None = None,
) -> MotionRecord:
    """A :class:`MotionRecord` from simulation states.

    Args:
        qpos: ``(T, nq)`` states of ``model`` (a humanoid or scene model).
        model: The compiled model the states belong to.
        smplx_pelvis: ``BodySpec.smplx_pelvis`` of the body the model was built from.
        fps: Frame rate of the states (Hz).
        object_pos: ``(T, 3)`` object positions; default: from the model's ``object_root``
            free joint in ``qpos`` when it has one, else no object poses.
        object_quat: ``(T, 4)`` object orientations (MuJoCo's ``w, x, y, z``), with
            ``object_pos``.
        object_name: Object name stored in the record.
        betas: Shape coefficients (default zeros: the neutral body).
        phase: ``(T,)`` task phase per frame.
        wrist_targets: ``(n, 3)`` wrist targets.
        wrist_target_frames: ``(n,)`` activation frames of the targets.
        table_pos: ``(3,)`` table body position.
        hand_contact: ``(T,)`` simulated hand-object contact per state.
        on_support: ``(T,)`` simulated object-support (table, floor) contact per state.

    Returns:
        The record.

    Raises:
        ValueError: On malformed ``qpos`` or object poses.
    """
    q = np.asarray(qpos, dtype=np.float64)
    if q.ndim != 2 or q.shape[1] != model.nq:
        raise ValueError(f"qpos must have shape (T, {model.nq}), got {q.shape}")
    params = PoseConverter(model, smplx_pelvis).to_smplx(q)
    if (object_pos is None) != (object_quat is None):
        raise ValueError("object_pos and object_quat must be given together")
    adr = _object_qpos_adr(model)
    if object_pos is None and adr is not None:
        object_pos, object_quat = q[:, adr : adr + 3], q[:, adr + 3 : adr + 7]
    obj_t = obj_r = None
    if object_pos is not None:
        obj_t = np.asarray(object_pos, dtype=np.float64)
        quat = np.asarray(object_quat, dtype=np.float64)
        if quat.shape != (len(q), 4) or obj_t.shape != (len(q), 3):
            raise ValueError(
                f"object_pos must be ({len(q)}, 3) and object_quat ({len(q)}, 4), got "
                f"{obj_t.shape} and {quat.shape}"
            )
        obj_r = _quat_wxyz_to_rotvec(quat)
    return MotionRecord(
        fps=fps,
        transl=params["transl"],
        global_orient=params["global_orient"],
        body_pose=params["body_pose"],
        right_hand_pose=params["right_hand_pose"],
        betas=np.zeros(N_BETAS) if betas is None else betas,
        object_name=object_name,
        object_transl=obj_t,
        object_orient=obj_r,
        phase=phase,
        wrist_targets=wrist_targets,
        wrist_target_frames=wrist_target_frames,
        table_pos=table_pos,
        hand_contact=hand_contact,
        on_support=on_support,
    )


def qpos_from_record(
    record: MotionRecord, model: mujoco.MjModel, smplx_pelvis: np.ndarray
) -> np.ndarray:
    """Simulation states ``(T, nq)`` of ``model`` that replay ``record``.

    The humanoid comes from the SMPL-X parameters (joints the model lacks are ignored, hinge
    angles are not clipped, so a kinematic replay is exact); the object free joint, when
    the model has one and the record has object poses, from ``object_transl`` /
    ``object_orient``; everything else keeps ``model.qpos0``.

    Raises:
        ValueError: From :meth:`PoseConverter.from_smplx` on malformed parameters.
    """
    converter = PoseConverter(model, smplx_pelvis)
    q = converter.from_smplx(
        {
            "transl": record.transl,
            "global_orient": record.global_orient,
            "body_pose": record.body_pose,
            "right_hand_pose": record.right_hand_pose,
        }
    )
    q = np.atleast_2d(q)
    if len(q) != record.n_frames:  # a 1-frame record comes back as (nq,)
        q = np.broadcast_to(q, (record.n_frames, model.nq)).copy()
    adr = _object_qpos_adr(model)
    if adr is not None and record.has_object:
        q[:, adr : adr + 3] = record.object_transl
        q[:, adr + 3 : adr + 7] = _rotvec_to_quat_wxyz(record.object_orient)
    return q


def clip_record(clip: MotionClip) -> MotionRecord:
    """The SMPL-X parameters of a motion clip (a library clip or an imported one).

    The clip is posed on the neutral ``full`` humanoid (:func:`~hoi_envs.motion.clip.to_qpos`;
    hinge values outside the joint limits are clipped, as the simulator would) and read
    back with :func:`record_from_qpos`, so the record is what the simulator plays.
    """
    from hoi_envs.motion.clip import to_qpos
    from smplx_assets.humanoid.body import neutral_body
    from smplx_assets.humanoid.mjcf import build_humanoid

    body = neutral_body()
    model = build_humanoid(body, "full")
    qpos = to_qpos(clip, model, PoseConverter(model, body.smplx_pelvis)).qpos
    return record_from_qpos(qpos, model, body.smplx_pelvis, clip.fps)
