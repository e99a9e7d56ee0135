"""AMASS ``.npz`` (SMPL-X "G" or SMPL-H layout) -> :class:`MotionClip` at 30 Hz.

Keys: ``poses`` ``(T, 165)`` SMPL-X (global 0:3, body 3:66, jaw 66:69, eyes 69:75, left
hand 75:120, right hand 120:165) or ``(T, 156)`` SMPL-H (global 0:3, body 3:66, left
hand 66:111, right hand 111:156), ``trans (T, 3)``, ``mocap_frame_rate`` (SMPL-X files)
or ``mocap_framerate`` (SMPL-H files), optional ``betas`` and ``gender``.

AMASS's world is z up, as ours, and its parameters are SMPL-X's: ``root_rot =
global_orient`` and the pelvis at ``J0 + trans`` with ``J0`` the pelvis joint of the body
used (the user's model with the file's betas if ``smplx_model`` is given, else the neutral
body: the clip is played on the neutral humanoid either way). The body's 21 joints and
the right hand's 15 are kept (the humanoid has no left fingers, jaw or eyes). With
``align_ground`` the whole clip is shifted vertically (one constant, so jumps stay jumps)
so that the lowest point over the clip touches the ground. NOTE: SMPL-H's body joints
match SMPL-X's 1..21 but its rest skeleton differs slightly; retargeting is by name.
"""

from __future__ import annotations

import os
from dataclasses import replace
from pathlib import Path
from typing import Final

import numpy as np

from hoi_envs.motion.clip import DEFAULT_FPS, MotionClip, resample
from hoi_envs.motion.importers.common import ImportFormatError, get_array, load_archive
from hoi_envs.motion.importers.kinematics import NeutralKinematics, SMPLXKinematics
from hoi_envs.util.rotations import axis_angle_to_quat
from smplx_assets.humanoid.skeleton import SMPLX_BODY_POSE_JOINTS, SMPLX_RIGHT_HAND_POSE_JOINTS
from smplx_assets.smplx.lbs import SMPLXPoser
from smplx_assets.smplx.model_file import load_smplx_arrays

__all__ = ["POSE_LAYOUTS", "import_amass"]

POSE_LAYOUTS: Final[dict[int, dict[str, slice]]] = {
    165: {
        "global_orient": slice(0, 3),
        "body_pose": slice(3, 66),
        "right_hand_pose": slice(120, 165),
    },
    156: {
        "global_orient": slice(0, 3),
        "body_pose": slice(3, 66),
        "right_hand_pose": slice(111, 156),
    },
}
"""Slices of ``poses`` by width: 165 = SMPL-X (G), 156 = SMPL-H."""

FRAME_RATE_KEYS: Final[tuple[str, ...]] = ("mocap_frame_rate", "mocap_framerate")
"""Frame-rate keys of AMASS's SMPL-X and SMPL-H files."""


def import_amass(
    path: str | os.PathLike,
    *,
    smplx_model: str | os.PathLike | None = None,
    fps: float = DEFAULT_FPS,
    align_ground: bool = True,
) -> MotionClip:
    """Import one AMASS sequence (module docstring).

    Args:
        path: The AMASS ``.npz``.
        smplx_model: The user's SMPL-X ``.npz`` (pelvis ``J0`` for the file's betas, and
            the mesh for the ground); ``None`` uses the neutral humanoid.
        fps: Output frame rate.
        align_ground: Shift the clip so that its lowest point is at z = 0.

    Raises:
        FileNotFoundError: ``path`` does not exist.
        ImportFormatError: Naming the file and the key, on a malformed file.
    """
    path = Path(path)
    where = f"AMASS file {path}"
    npz = load_archive(path, allow_pickle=False)
    if "poses" not in npz:
        raise ImportFormatError(
            f"{where}: missing key 'poses' (has {sorted(npz)}); AMASS 'shape.npz' files hold "
            "no motion"
        )
    width = np.shape(npz["poses"])[-1] if np.ndim(npz["poses"]) == 2 else None
    if width not in POSE_LAYOUTS:
        raise ImportFormatError(
            f"{where}: key 'poses' must have shape (T, 165) (SMPL-X) or (T, 156) (SMPL-H), "
            f"got {np.shape(npz['poses'])}"
        )
    poses = get_array(where, npz, "poses", (width,))
    n = poses.shape[0]
    trans = get_array(where, npz, "trans", (3,), frames=n)
    rate_key = next((k for k in FRAME_RATE_KEYS if k in npz), None)
    if rate_key is None:
        raise ImportFormatError(f"{where}: missing key 'mocap_frame_rate' (or 'mocap_framerate')")
    rate = float(get_array(where, npz, rate_key))
    if rate <= 0:
        raise ImportFormatError(f"{where}: key {rate_key!r} must be > 0, got {rate}")
    if smplx_model is not None:
        betas = None
        if "betas" in npz:
            betas = get_array(where, {"betas": np.atleast_2d(npz["betas"])}, "betas",
                              (np.size(npz["betas"]),))[0]  # fmt: skip
        arrays = load_smplx_arrays(smplx_model)
        betas = None if betas is None else betas[: arrays["shapedirs"].shape[2]]
        kin: NeutralKinematics | SMPLXKinematics = SMPLXKinematics(SMPLXPoser(arrays, betas))
    else:
        kin = NeutralKinematics()
    lay = POSE_LAYOUTS[width]
    body = poses[:, lay["body_pose"]].reshape(n, 21, 3)
    hand = poses[:, lay["right_hand_pose"]].reshape(n, 15, 3)
    joint_rot = {j: body[:, k] for k, j in enumerate(SMPLX_BODY_POSE_JOINTS)}
    joint_rot.update({j: hand[:, k] for k, j in enumerate(SMPLX_RIGHT_HAND_POSE_JOINTS)})
    gender = str(npz["gender"]) if "gender" in npz else "unknown"
    clip = MotionClip(
        name=f"amass_{path.parent.name}_{path.stem}",
        fps=rate,
        root_pos=trans + kin.smplx_pelvis,
        root_rot=axis_angle_to_quat(poses[:, lay["global_orient"]]),
        joint_rot=joint_rot,
        category="body",
        source=f"AMASS {path.name} ({'SMPL-X' if width == 165 else 'SMPL-H'}, gender {gender}; "
        "user data, AMASS licence: no redistribution)",
    )
    clip = resample(clip, fps)
    if align_ground:
        low = float(kin.track(clip).lowest_z.min())
        clip = replace(clip, root_pos=clip.root_pos - np.array([0.0, 0.0, low]))
    return clip
