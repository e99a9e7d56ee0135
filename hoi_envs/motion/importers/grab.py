"""GRAB sequences (Taheri et al. 2020) -> clip, hand pose references Ψ, trajectories ξ.

Input: one GRAB sequence ``.npz`` as distributed (``grab/<subject>/<object>_<intent>_<k>
.npz``): ``framerate`` (120), ``n_frames``, ``gender``, ``sbj_id``, ``obj_name``,
``motion_intent``, ``n_comps`` and pickled dicts ``body`` / ``object`` / ``table`` /
``rhand`` / ``lhand`` (``{"params": {...}}``) and ``contact`` (``{"body": (T, 10475),
"object": (T, n_object_vertices)}``). NOTE: the dicts are pickled object arrays and
unpickling can run arbitrary code: only import files you trust (your own GRAB download).

Conventions we rely on (checked against GRAB's own loaders, github.com/otaheri/GRAB):

* **World.** GRAB's (Vicon) world is z up, as ours; the body's ``global_orient`` /
  ``transl`` are SMPL-X's, so ``root_rot = global_orient`` and the pelvis is at
  ``J0 + transl`` (``J0`` the SMPL-X pelvis joint of the body used; the neutral one here).
* **Hands.** ``right_hand_pose`` holds ``n_comps`` (24) MANO PCA coefficients. GRAB's
  loaders build the body with ``smplx.create(..., num_pca_comps=n_comps)``, i.e. smplx's
  default ``flat_hand_mean=False``: ``pose = coeffs @ hands_componentsr[:n] +
  hands_meanr`` (components and mean from the user's SMPL-X ``.npz``). When ``fullpose``
  (T, 165) is present the choice is checked against its right-hand slice and the closer
  one is used (``flat_hand_mean=None``, the default); pass ``True``/``False`` to force it.
  Without a model file, ``fullpose[:, 120:165]`` is used directly.
* **Object rotation.** GRAB's ``ObjectModel`` computes ``verts @ R + transl`` with
  ``R = rodrigues(global_orient)`` (row vectors), so the object's world rotation is
  ``R^T``: ``object_rotation_transposed=True`` (default); ``False`` takes ``R`` itself.
* **Contacts.** ``contact["object"][t, v]`` is 0 or the SMPL-X body part touching object
  vertex ``v``, numbered ``SMPLX_JOINT_NAMES`` index + 1 (GRAB ``tools/utils.py``
  ``contact_ids``: ``R_Hand`` = 22 = right_wrist, ``R_Index1`` = 41 ... ``R_Thumb3`` = 55).
  Hand joint ``k`` of :data:`HAND_JOINTS` is in contact when any vertex carries its label.

Preprocessing (paper appendix B.2), after resampling to ``fps``:

1. **Ground.** Each frame is lifted or lowered by the height of the body's lowest point
   (the SMPL-X mesh with ``smplx_model``, else the neutral humanoid's collision geoms).
2. **Object.** Object (and, in the paper, table) translated by the difference between the
   neutral body's thumb after step 1 and the subject's thumb, at the chosen reference
   frame (one constant offset, so a resting object stays put). The subject's thumb needs
   the subject's template mesh (``subject_vtemp``, GRAB ``tools/subject_meshes``) and the
   model; without them the subject is taken as neutral and only step 1's shift applies.
3. **References and trajectories** (:mod:`~hoi_envs.motion.importers.grab_refs`).

Splits: :data:`GOAL_TEST_OBJECTS` (object split, GOAL) and :data:`IMOS_TEST_SUBJECTS`
(subject split, IMoS); the paper trains on subjects s1-s9 minus the GOAL test objects
(section 5.1) -- :func:`split_of`.
"""

from __future__ import annotations

import os
from dataclasses import dataclass, field, replace
from pathlib import Path
from typing import Any, Final

import numpy as np

from hoi_envs.grasp.reference import GraspReference
from hoi_envs.motion.clip import DEFAULT_FPS, MotionClip, resample
from hoi_envs.motion.importers.common import ImportFormatError, get_array, load_archive
from hoi_envs.motion.importers.grab_refs import (
    grasp_references,
    reference_frames,
    target_trajectories,
)
from hoi_envs.motion.importers.kinematics import NeutralKinematics, SMPLXKinematics
from hoi_envs.task.trajectories import DEFAULT_WINDOW_STRIDE_S, WINDOW_S, Trajectory
from hoi_envs.util.rotations import axis_angle_to_quat
from smplx_assets.humanoid.skeleton import (
    HAND_JOINTS,
    SMPLX_BODY_POSE_JOINTS,
    SMPLX_INDEX,
    SMPLX_RIGHT_HAND_POSE_JOINTS,
)
from smplx_assets.smplx.lbs import SMPLXPoser
from smplx_assets.smplx.model_file import load_smplx_arrays

__all__ = [
    "GOAL_TEST_OBJECTS",
    "GRAB_CONTACT_LABELS",
    "GRAB_FRAMERATE",
    "IMOS_TEST_SUBJECTS",
    "GrabImport",
    "expand_hand_pca",
    "import_grab",
    "load_hand_components",
    "split_of",
]

GRAB_FRAMERATE: Final[float] = 120.0
"""GRAB's capture rate (Hz); the file's ``framerate`` is used, this is only documentation."""

GRAB_CONTACT_LABELS: Final[tuple[int, ...]] = tuple(SMPLX_INDEX[j] + 1 for j in HAND_JOINTS)
"""GRAB contact label of each of the 16 :data:`HAND_JOINTS` (SMPL-X joint index + 1)."""

GOAL_TEST_OBJECTS: Final[frozenset[str]] = frozenset(
    {"apple", "binoculars", "camera", "mug", "toothpaste"}
)
"""GOAL's test objects (Taheri et al. 2022, ``data/process_gnet_data.py``: ``grab_splits
['test']``); its validation objects (fryingpan, toothbrush, elephant, hand) train here."""

IMOS_TEST_SUBJECTS: Final[frozenset[str]] = frozenset({"s10"})
"""IMoS's test subject (Ghosh et al. 2023); the paper trains on "subjects S1-S9"."""

_N_HAND = len(SMPLX_RIGHT_HAND_POSE_JOINTS) * 3  # 45


@dataclass
class GrabImport:
    """Result of :func:`import_grab`.

    Attributes:
        clip: The preprocessed clip at ``fps`` (body, right hand, object, contacts).
        references: Hand pose references Ψ (chosen frame first; empty without contact).
        trajectories: Target windows ξ (empty without contact).
        split: ``"train"`` or ``"test"`` (:func:`split_of`).
        object_name: GRAB object name.
        subject: GRAB subject id.
        notes: What was assumed or skipped (hand mean, thumb alignment, ...).
    """

    clip: MotionClip
    references: list[GraspReference]
    trajectories: list[Trajectory]
    split: str
    object_name: str
    subject: str
    notes: list[str] = field(default_factory=list)


def split_of(sequence_path: str | os.PathLike) -> str:
    """``"test"`` for a GOAL test object or the IMoS test subject, else ``"train"``.

    Args:
        sequence_path: A GRAB path ``.../<subject>/<object>_<intent>[_k].npz``.

    Raises:
        ValueError: The path does not look like a GRAB sequence path.
    """
    p = Path(sequence_path)
    subject, obj = p.parent.name, p.stem.split("_")[0]
    if not (subject.startswith("s") and subject[1:].isdigit()) or not obj:
        raise ValueError(
            f"{p}: not a GRAB sequence path (expected .../s<N>/<object>_<intent>_<k>.npz)"
        )
    return grab_split(subject, obj)


def grab_split(subject: str, object_name: str) -> str:
    """The split of a sequence by subject id and object name (see :func:`split_of`)."""
    return "test" if subject in IMOS_TEST_SUBJECTS or object_name in GOAL_TEST_OBJECTS else "train"


def load_hand_components(smplx_model: str | os.PathLike) -> tuple[np.ndarray, np.ndarray]:
    """``hands_componentsr (45, 45)`` and ``hands_meanr (45,)`` of an SMPL-X ``.npz``."""
    arrays = load_archive(smplx_model, allow_pickle=False)
    where = f"SMPL-X model file {smplx_model}"
    comps = get_array(where, arrays, "hands_componentsr", (_N_HAND,))
    if comps.shape[0] != _N_HAND:
        raise ImportFormatError(
            f"{where}: key 'hands_componentsr' must have shape (45, 45), got {comps.shape}"
        )
    if "hands_meanr" not in arrays:
        raise ImportFormatError(f"{where}: missing key 'hands_meanr' (has {sorted(arrays)})")
    mean = get_array(where, {"hands_meanr": np.atleast_2d(arrays["hands_meanr"])}, "hands_meanr",
                     (_N_HAND,))[0]  # fmt: skip
    return comps, mean


def expand_hand_pca(
    coeffs: np.ndarray, components: np.ndarray, mean: np.ndarray, flat_hand_mean: bool
) -> np.ndarray:
    """``(T, 45)`` MANO axis-angle from ``(T, n)`` PCA coefficients (smplx's formula).

    ``pose = coeffs @ components[:n]``, plus ``mean`` unless ``flat_hand_mean``.
    """
    n = coeffs.shape[1]
    pose = coeffs @ components[:n]
    return pose if flat_hand_mean else pose + mean


def _item(where: str, container: dict[str, Any], key: str) -> Any:
    if key not in container:
        raise ImportFormatError(f"{where}: missing key {key!r} (has {sorted(container)})")
    v = container[key]
    if isinstance(v, np.ndarray) and v.dtype == object and v.shape == ():
        v = v.item()
    return v


def _dict(where: str, container: dict[str, Any], key: str) -> dict[str, Any]:
    v = _item(where, container, key)
    if not isinstance(v, dict):
        raise ImportFormatError(f"{where}: key {key!r} must be a dict, got {type(v).__name__}")
    return v


def _string(where: str, container: dict[str, Any], key: str) -> str:
    v = _item(where, container, key)
    return str(v.item() if isinstance(v, np.ndarray) and v.size == 1 else v)


def _right_hand(
    where: str,
    params: dict[str, Any],
    n: int,
    components: tuple[np.ndarray, np.ndarray] | None,
    flat_hand_mean: bool | None,
    notes: list[str],
) -> np.ndarray:
    """``(T, 45)`` right-hand axis-angle (module docstring, "Hands")."""
    key = "right_hand_pose"
    raw = np.asarray(params.get(key, np.zeros((0, 0))))
    k = raw.shape[1] if raw.ndim == 2 else -1
    if not 1 <= k <= _N_HAND:
        raise ImportFormatError(
            f"{where}: key 'body.params.{key}' must have shape (T, n) with n PCA components "
            f"(<= 45) or 45 axis-angles, got {raw.shape}"
        )
    coeffs = get_array(where, params, key, (k,), frames=n)
    full = get_array(where, params, "fullpose", (165,), frames=n) if "fullpose" in params else None
    if k == _N_HAND and (flat_hand_mean is not False or components is None):
        notes.append("right hand: 45 axis-angles used as given")
        return coeffs
    if components is None:
        if full is None:
            raise ImportFormatError(
                f"{where}: key 'body.params.{key}' holds {k} PCA coefficients; pass the SMPL-X "
                "model file (--smplx-model) for the MANO components, or a file with 'fullpose'"
            )
        notes.append("right hand: fullpose[:, 120:165] used (no SMPL-X model for PCA)")
        return full[:, 120:165]
    comps, mean = components
    if flat_hand_mean is None:
        if full is not None:
            errs = {f: np.abs(expand_hand_pca(coeffs, comps, mean, f) - full[:, 120:165]).max()
                    for f in (False, True)}  # fmt: skip
            flat_hand_mean = bool(errs[True] < errs[False])
            notes.append(
                f"right hand: flat_hand_mean={flat_hand_mean} chosen against fullpose "
                f"(max |error| {errs[flat_hand_mean]:.2g} rad vs {errs[not flat_hand_mean]:.2g})"
            )
        else:
            flat_hand_mean = False
            notes.append("right hand: hands_meanr added (smplx default, as GRAB's loaders)")
    return expand_hand_pca(coeffs, comps, mean, flat_hand_mean)


def _object_labels(where: str, contact: dict[str, Any], n: int) -> np.ndarray:
    """``(T, n_vertices)`` integer contact labels of the object vertices."""
    shape = np.shape(contact["object"]) if "object" in contact else ()
    if len(shape) != 2 or shape[1] == 0:
        raise ImportFormatError(
            f"{where}: key 'contact.object' must have shape (T, n_object_vertices), got "
            f"{shape if 'object' in contact else 'nothing (missing)'}"
        )
    labels = get_array(f"{where}: 'contact'", contact, "object", (shape[1],), frames=n)
    if np.any(labels != np.round(labels)) or labels.min() < 0 or labels.max() > 55:
        raise ImportFormatError(
            f"{where}: key 'contact.object' must hold integer labels in [0, 55] (0 = no "
            f"contact, else SMPL-X joint index + 1), got values in [{labels.min()}, {labels.max()}]"
        )
    return labels.astype(np.int64)


def import_grab(
    path: str | os.PathLike,
    *,
    smplx_model: str | os.PathLike | None = None,
    subject_vtemp: np.ndarray | None = None,
    fps: float = DEFAULT_FPS,
    object_rotation_transposed: bool = True,
    flat_hand_mean: bool | None = None,
    window_s: float = WINDOW_S,
    stride_s: float = DEFAULT_WINDOW_STRIDE_S,
) -> GrabImport:
    """Import one GRAB sequence (module docstring for the conventions and steps).

    Args:
        path: The GRAB ``.npz`` (trusted: it is unpickled).
        smplx_model: The user's SMPL-X ``.npz`` (MANO components, mesh for the ground
            and joints); ``None`` uses the neutral humanoid and ``fullpose`` for the hand.
        subject_vtemp: ``(V, 3)`` the subject's template vertices for the thumb alignment
            (needs ``smplx_model``).
        fps: Output frame rate.
        object_rotation_transposed: Object world rotation is ``R(global_orient)^T``.
        flat_hand_mean: Add ``hands_meanr`` to expanded PCA poses (``None``: decide).
        window_s: Trajectory window length (s).
        stride_s: Trajectory window shift (s).

    Raises:
        FileNotFoundError: ``path`` does not exist.
        ImportFormatError: Naming the file and the key, on a malformed file.
    """
    path = Path(path)
    where = f"GRAB file {path}"
    top = load_archive(path, allow_pickle=True)
    rate = float(get_array(where, {"framerate": _item(where, top, "framerate")}, "framerate"))
    if rate <= 0:
        raise ImportFormatError(f"{where}: key 'framerate' must be > 0, got {rate}")
    subject, obj_name = _string(where, top, "sbj_id"), _string(where, top, "obj_name")
    params = _dict(f"{where}: 'body'", _dict(where, top, "body"), "params")
    bw = f"{where}: 'body.params'"
    transl = get_array(bw, params, "transl", (3,))
    n = transl.shape[0]
    if "n_frames" in top and int(get_array(where, {"n_frames": _item(where, top, "n_frames")},
                                           "n_frames")) != n:  # fmt: skip
        raise ImportFormatError(
            f"{where}: key 'n_frames' is {int(_item(where, top, 'n_frames'))}, but "
            f"'body.params.transl' has {n} frames"
        )
    go = get_array(bw, params, "global_orient", (3,), frames=n)
    body_pose = get_array(bw, params, "body_pose", (63,), frames=n).reshape(n, 21, 3)
    notes: list[str] = []
    comps = load_hand_components(smplx_model) if smplx_model is not None else None
    hand = _right_hand(where, params, n, comps, flat_hand_mean, notes).reshape(n, 15, 3)
    oparams = _dict(f"{where}: 'object'", _dict(where, top, "object"), "params")
    ow = f"{where}: 'object.params'"
    obj_t = get_array(ow, oparams, "transl", (3,), frames=n)
    obj_aa = get_array(ow, oparams, "global_orient", (3,), frames=n)
    labels = _object_labels(where, _dict(where, top, "contact"), n)
    contacts = np.stack([(labels == lab).any(axis=1) for lab in GRAB_CONTACT_LABELS], axis=1)

    neutral = NeutralKinematics()
    if smplx_model is not None:
        kin: NeutralKinematics | SMPLXKinematics = SMPLXKinematics(
            SMPLXPoser.from_file(smplx_model)
        )
    else:
        kin = neutral
    joint_rot = {j: body_pose[:, k] for k, j in enumerate(SMPLX_BODY_POSE_JOINTS)}
    joint_rot.update({j: hand[:, k] for k, j in enumerate(SMPLX_RIGHT_HAND_POSE_JOINTS)})
    raw = MotionClip(
        name=f"grab_{subject}_{path.stem}",
        fps=rate,
        root_pos=transl + kin.smplx_pelvis,
        root_rot=axis_angle_to_quat(go),
        joint_rot=joint_rot,
        category="body",
        source=f"GRAB {path.name} (user data, GRAB licence: non-commercial, no redistribution)",
        object_pos=obj_t,
        object_rot=axis_angle_to_quat(-obj_aa if object_rotation_transposed else obj_aa),
        contacts=contacts,
    )
    clip = resample(raw, fps)
    track = kin.track(clip)
    shift = track.lowest_z
    root = clip.root_pos.copy()
    root[:, 2] -= shift
    frames = reference_frames(clip.contacts, clip.fps)
    ref = frames[0] if frames else 0
    thumb_before = track.thumb_pos[ref]
    if subject_vtemp is not None and isinstance(kin, SMPLXKinematics):
        arrays = dict(load_smplx_arrays(smplx_model))
        arrays["v_template"] = np.asarray(subject_vtemp, dtype=float)
        subj = SMPLXKinematics(SMPLXPoser(arrays))
        one = MotionClip(
            clip.name,
            clip.fps,
            clip.root_pos[ref : ref + 1] - kin.smplx_pelvis + subj.smplx_pelvis,
            clip.root_rot[ref : ref + 1],
            {j: v[ref : ref + 1] for j, v in clip.joint_rot.items()},
        )
        thumb_before = subj.track(one).thumb_pos[0]
        notes.append("object aligned to the thumb of the subject's template mesh")
    else:
        notes.append("object aligned with the subject taken as neutral (ground shift only)")
    joint_pos = track.joint_pos.copy()
    joint_pos[..., 2] -= shift[:, None]
    tips = track.fingertip_pos.copy()
    tips[..., 2] -= shift[:, None]
    offset = track.thumb_pos[ref] - np.array([0.0, 0.0, shift[ref]]) - thumb_before
    clip = replace(clip, root_pos=root, object_pos=clip.object_pos + offset)
    up = np.array([0.0, 0.0, 1.0])
    track = replace(
        track,
        joint_pos=joint_pos,
        fingertip_pos=tips,
        thumb_pos=track.thumb_pos - shift[:, None] * up,
        lowest_z=track.lowest_z - shift,
    )
    hand_qpos = neutral.qpos(clip)[:, neutral.hand_hinge_adr]
    refs = grasp_references(clip, track, hand_qpos, frames, obj_name)
    trajs = target_trajectories(clip, track, window_s, stride_s)
    if not frames:
        notes.append("no hand-object contact: no references, no trajectories")
    return GrabImport(clip, refs, trajs, grab_split(subject, obj_name), obj_name, subject, notes)
