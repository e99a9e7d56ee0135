"""The grasp reference Ψ: its data type, its ``.npz`` file format, and which are usable.

A :class:`GraspReference` is one hand-object pose reference (paper section 3: θ̄_h, t̄_h,
T̄_o and the target contacts) in the object frame. :func:`save_references` /
:func:`load_references` read and write a version-:data:`FILE_FORMAT_VERSION` ``.npz`` of
several (arrays stacked on a leading axis). :func:`usable_references` says which of them an
episode can start from with the object upright on a table.
"""

from __future__ import annotations

import os
import zipfile
from dataclasses import dataclass
from typing import Final

import numpy as np

from hoi_envs.util.io import write_npz

__all__ = [
    "FILE_FORMAT_VERSION",
    "GraspReference",
    "load_references",
    "save_references",
]

FILE_FORMAT_VERSION: Final[int] = 1
"""Version of the ``.npz`` layout written by :meth:`GraspReference.to_npz`."""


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
