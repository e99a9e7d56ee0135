"""SMPL-X mesh posed by linear blend skinning (LBS) of exported SMPL-X parameters.

Given the user's own SMPL-X model file (read by
:func:`~smplx_assets.smplx.model_file.load_smplx_arrays`; never shipped, see the licence note
there) and a motion's SMPL-X parameters, :class:`SMPLXPoser` gives the posed mesh vertices
and joints per frame, as the reference ``smplx`` package computes them (Loper et al. 2015,
Pavlakos et al. 2019):

1. Shape: ``v_s = v_template + shapedirs[:, :, :B] @ betas`` and rest joints
   ``J = J_regressor @ v_s`` (55, 3), precomputed once per ``betas``.
2. Joint rotations ``R_j`` (Rodrigues) of the 55 axis-angles in SMPL-X order:
   ``global_orient``, ``body_pose`` (21), ``jaw``, ``leye``, ``reye``, ``left_hand_pose``
   (15), ``right_hand_pose`` (15); the ones not given are the identity.
3. Pose correctives (when the file has ``posedirs``, P = 486):
   ``v_p = v_s + posedirs @ f`` with the pose feature ``f = vec(R_j - I), j = 1..54``
   (row-major 3x3 per joint, joints in order; the root is excluded).
4. Forward kinematics down the tree: ``G_0 = [R_0 | J_0]``,
   ``G_j = G_parent(j) [R_j | J_j - J_parent(j)]``; the posed joints are ``G_j``'s
   translations.
5. Skinning with transforms relative to the rest joints, ``A_j = G_j [I | -J_j]``:
   ``v = sum_j w_vj A_j [v_p; 1]``, then ``+ transl``.

Frames and ``transl``. Everything is in the SMPL-X model frame rotated by
``global_orient``; our exports store ``global_orient`` in MuJoCo's z-up world (the rest
pose includes :data:`~smplx_assets.humanoid.mjcf.CANONICAL_TO_WORLD_QUAT`), so the output is in
the world of our scenes with no further change. For a vertex skinned to the root alone,
step 5 gives ``A_0 = [R_0 | J_0 - R_0 J_0]``, so

    ``p = R_go (x - J_0) + J_0 + transl``:

the body rotates about the root joint ``J_0``, then translates, and the posed pelvis joint
is ``J_0 + transl``, i.e. ``transl = pelvis_world - J_0`` -- the convention of
:mod:`smplx_assets.humanoid.pose` (``transl`` = pelvis body world position minus
``BodySpec.smplx_pelvis``), since our pelvis body carries the model-frame geometry
relative to ``J_0`` rotated by ``R_go``. NOTE: the ``J_0`` here is the SMPL-X file's (for
the record's betas); a record exported from a body with another ``smplx_pelvis`` (e.g.
the neutral body) puts this mesh where SMPL-X itself would, which is where the exported
parameters say, not necessarily on top of the simulated body.

Everything is vectorised over frames and vertices (BLAS products); the only Python loop
is the 55-joint kinematic chain, batched over frames.
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from pathlib import Path
from typing import Final

import numpy as np
from scipy.spatial.transform import Rotation

from smplx_assets.humanoid.skeleton import (
    RIGHT_HAND_FINGER_JOINTS,
    SMPLX_INDEX,
    SMPLX_JOINT_NAMES,
)
from smplx_assets.smplx.model_file import load_smplx_arrays, shaped_vertices

N_JOINTS: Final[int] = len(SMPLX_JOINT_NAMES)
"""Joints of SMPL-X (55)."""

N_POSE_FEATURES: Final[int] = 9 * (N_JOINTS - 1)
"""Length of the pose-corrective feature ``vec(R_j - I), j = 1..54`` (486)."""

POSE_SLOTS: Final[tuple[tuple[str, int, int], ...]] = (
    ("global_orient", 0, 1),
    ("body_pose", 1, 21),
    ("jaw_pose", 22, 1),
    ("leye_pose", 23, 1),
    ("reye_pose", 24, 1),
    ("left_hand_pose", 25, 15),
    ("right_hand_pose", 40, 15),
)
"""(argument, first joint, number of joints) of every pose argument in SMPL-X order."""

RIGHT_HAND_SKIN_JOINTS: Final[tuple[str, ...]] = ("right_wrist", *RIGHT_HAND_FINGER_JOINTS)
"""Joints whose vertices (by largest skinning weight) are the right hand (16)."""

FOOT_SKIN_JOINTS: Final[tuple[str, ...]] = ("left_ankle", "right_ankle", "left_foot", "right_foot")
"""Joints whose vertices (by largest skinning weight) are the feet."""

DEFAULT_CHUNK_FRAMES: Final[int] = 32
"""Frames posed per block: bounds the ``(frames, V, 12)`` skinning buffer (~32 MB for
V = 10,475) while keeping every product a large BLAS call."""


def _check_array(value: object, name: str, shape: Sequence[int | None]) -> np.ndarray:
    """``value`` as a finite float64 array of ``shape`` (``None`` = any size >= 1)."""
    want = "(" + ", ".join("T" if s is None else str(s) for s in shape) + ")"
    try:
        a = np.asarray(value, dtype=np.float64)
    except (TypeError, ValueError) as exc:
        raise ValueError(f"{name} must be a numeric array of shape {want}: {exc}") from exc
    ok = a.ndim == len(shape) and all(
        (s is None and d >= 1) or d == s for d, s in zip(a.shape, shape)
    )
    if not ok:
        raise ValueError(f"{name} must have shape {want}, got {a.shape}")
    if not np.all(np.isfinite(a)):
        raise ValueError(f"{name} has {int((~np.isfinite(a)).sum())} non-finite values")
    return a


def _pose_arg(value: object, name: str, n_joints: int, frames: int) -> np.ndarray:
    """A pose argument as ``(frames, n_joints, 3)``; ``(T, 3 n)`` (smplx's flat) accepted."""
    a = np.asarray(value, dtype=np.float64) if value is not None else None
    if a is not None and a.ndim == 2 and a.shape[1] == 3 * n_joints and n_joints > 1:
        a = a.reshape(a.shape[0], n_joints, 3)
    shape = (frames, 3) if n_joints == 1 else (frames, n_joints, 3)
    a = _check_array(a, name, shape)
    return a.reshape(frames, n_joints, 3)


def _mask_of(weights: np.ndarray, joints: Sequence[str]) -> np.ndarray:
    owner = np.argmax(weights, axis=1)
    return np.isin(owner, [SMPLX_INDEX[j] for j in joints])


class SMPLXPoser:
    """Poses an SMPL-X mesh of fixed shape by linear blend skinning (module docstring).

    Args:
        arrays: The model arrays of :func:`~smplx_assets.smplx.model_file.load_smplx_arrays`
            (``v_template``, ``f``, ``shapedirs``, ``J_regressor``, ``weights``,
            ``kintree_table``, optional ``posedirs`` with P = 486).
        betas: Shape coefficients (default zeros; at most the components of
            ``shapedirs``); expression components stay zero.

    Attributes:
        shaped_vertices: ``(V, 3)`` rest vertices of this shape.
        rest_joints: ``(55, 3)`` rest joints ``J_regressor @ shaped_vertices``.
        parents: ``(55,)`` parent of every joint (-1 for the root).
        faces: ``(F, 3)`` triangles.
        has_posedirs: Whether pose correctives are applied.

    Raises:
        ValueError: If a key is missing, shapes disagree, ``posedirs`` does not have 486
            components, or the betas are bad (:class:`SMPLXModelError`).
    """

    def __init__(
        self,
        arrays: Mapping[str, np.ndarray],
        betas: Sequence[float] | np.ndarray | None = None,
    ) -> None:
        required = ("v_template", "f", "shapedirs", "J_regressor", "weights", "kintree_table")
        missing = [k for k in required if k not in arrays]
        if missing:
            raise ValueError(f"arrays lacks {missing}; pass the output of load_smplx_arrays(path)")
        v_template = _check_array(arrays["v_template"], "arrays['v_template']", (None, 3))
        V = v_template.shape[0]
        weights = _check_array(arrays["weights"], "arrays['weights']", (V, N_JOINTS))
        regressor = _check_array(arrays["J_regressor"], "arrays['J_regressor']", (N_JOINTS, V))
        table = np.asarray(arrays["kintree_table"])
        if table.shape != (2, N_JOINTS):
            raise ValueError(
                f"arrays['kintree_table'] must have shape (2, {N_JOINTS}), got {table.shape}"
            )
        parents = table[0].astype(np.int64)
        parents[0] = -1
        if np.any(parents[1:] >= np.arange(1, N_JOINTS)) or np.any(parents[1:] < 0):
            raise ValueError(
                "arrays['kintree_table'] row 0 must list each joint's parent before it "
                f"(SMPL-X order), got {parents.tolist()}"
            )
        shaped = shaped_vertices(dict(arrays), betas)
        self.shaped_vertices: np.ndarray = shaped
        self.rest_joints: np.ndarray = regressor @ shaped
        self.parents: np.ndarray = parents
        self.faces: np.ndarray = np.asarray(arrays["f"], dtype=np.int64)
        self.weights: np.ndarray = weights
        self._rel_rest = self.rest_joints.copy()
        self._rel_rest[1:] -= self.rest_joints[parents[1:]]
        self.has_posedirs: bool = "posedirs" in arrays
        self._posedirs: np.ndarray | None = None
        if self.has_posedirs:
            posedirs = _check_array(arrays["posedirs"], "arrays['posedirs']", (V, 3, None))
            if posedirs.shape[2] != N_POSE_FEATURES:
                raise ValueError(
                    f"arrays['posedirs'] must have shape (V, 3, {N_POSE_FEATURES}) (9 values "
                    f"of R_j - I for joints 1..54), got {posedirs.shape}"
                )
            # (P, V*3), C-contiguous: one (frames, P) @ (P, V*3) product per block.
            self._posedirs = np.ascontiguousarray(posedirs.reshape(V * 3, -1).T)

    @classmethod
    def from_file(
        cls, path: str | Path, betas: Sequence[float] | np.ndarray | None = None
    ) -> SMPLXPoser:
        """Poser of the user's own SMPL-X ``.npz`` model file (never shipped)."""
        return cls(load_smplx_arrays(path), betas)

    @property
    def num_vertices(self) -> int:
        """Vertices ``V`` of the mesh."""
        return int(self.shaped_vertices.shape[0])

    # ------------------------------------------------------------------ inputs
    def full_pose(
        self,
        global_orient: np.ndarray,
        body_pose: np.ndarray,
        right_hand_pose: np.ndarray,
        left_hand_pose: np.ndarray | None = None,
        jaw_pose: np.ndarray | None = None,
        leye_pose: np.ndarray | None = None,
        reye_pose: np.ndarray | None = None,
    ) -> np.ndarray:
        """The ``(T, 55, 3)`` axis-angles in SMPL-X joint order (missing parts zero).

        Args:
            global_orient: ``(T, 3)`` root axis-angle.
            body_pose: ``(T, 21, 3)`` (or ``(T, 63)``) body joints 1..21.
            right_hand_pose: ``(T, 15, 3)`` (or ``(T, 45)``) right-hand joints, MANO order.
            left_hand_pose: ``(T, 15, 3)`` left-hand joints; default zeros.
            jaw_pose: ``(T, 3)`` jaw axis-angle; default zeros.
            leye_pose: ``(T, 3)`` left-eye axis-angle; default zeros.
            reye_pose: ``(T, 3)`` right-eye axis-angle; default zeros.

        Raises:
            ValueError: Naming the argument, on a wrong shape, a frame count other than
                ``global_orient``'s, or non-finite values.
        """
        go = _check_array(global_orient, "global_orient", (None, 3))
        n = go.shape[0]
        given = {
            "global_orient": go,
            "body_pose": body_pose,
            "jaw_pose": jaw_pose,
            "leye_pose": leye_pose,
            "reye_pose": reye_pose,
            "left_hand_pose": left_hand_pose,
            "right_hand_pose": right_hand_pose,
        }
        out = np.zeros((n, N_JOINTS, 3))
        for name, first, count in POSE_SLOTS:
            if given[name] is None:
                continue
            out[:, first : first + count] = _pose_arg(given[name], name, count, n)
        return out

    def _transl(self, transl: np.ndarray, frames: int) -> np.ndarray:
        return _check_array(transl, "transl", (frames, 3))

    # ------------------------------------------------------------------ kinematics
    def _global_transforms(self, pose: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Rotations ``(n, 55, 3, 3)`` and global transforms ``G`` ``(n, 55, 3, 4)``."""
        n = pose.shape[0]
        rot = Rotation.from_rotvec(pose.reshape(-1, 3)).as_matrix().reshape(n, N_JOINTS, 3, 3)
        g_rot = np.empty_like(rot)
        g_pos = np.empty((n, N_JOINTS, 3))
        g_rot[:, 0] = rot[:, 0]
        g_pos[:, 0] = self.rest_joints[0]
        for j in range(1, N_JOINTS):
            p = self.parents[j]
            g_rot[:, j] = g_rot[:, p] @ rot[:, j]
            g_pos[:, j] = g_pos[:, p] + g_rot[:, p] @ self._rel_rest[j]
        return rot, np.concatenate([g_rot, g_pos[..., None]], axis=-1)

    def joints(
        self,
        global_orient: np.ndarray,
        body_pose: np.ndarray,
        right_hand_pose: np.ndarray,
        transl: np.ndarray,
        left_hand_pose: np.ndarray | None = None,
        jaw_pose: np.ndarray | None = None,
        leye_pose: np.ndarray | None = None,
        reye_pose: np.ndarray | None = None,
    ) -> np.ndarray:
        """Posed joints ``(T, 55, 3)`` (forward kinematics of the rest joints + ``transl``).

        Args: as :meth:`pose`.

        Raises:
            ValueError: On a malformed argument (named in the message).
        """
        pose = self.full_pose(
            global_orient, body_pose, right_hand_pose, left_hand_pose, jaw_pose, leye_pose,
            reye_pose,
        )  # fmt: skip
        t = self._transl(transl, pose.shape[0])
        _, g = self._global_transforms(pose)
        return g[..., 3] + t[:, None]

    def pose(
        self,
        global_orient: np.ndarray,
        body_pose: np.ndarray,
        right_hand_pose: np.ndarray,
        transl: np.ndarray,
        left_hand_pose: np.ndarray | None = None,
        jaw_pose: np.ndarray | None = None,
        leye_pose: np.ndarray | None = None,
        reye_pose: np.ndarray | None = None,
        *,
        chunk_frames: int = DEFAULT_CHUNK_FRAMES,
    ) -> np.ndarray:
        """Posed mesh vertices ``(T, V, 3)`` by linear blend skinning (module docstring).

        Args:
            global_orient: ``(T, 3)`` root axis-angle (our exports: MuJoCo's z-up world).
            body_pose: ``(T, 21, 3)`` (or ``(T, 63)``) body joints 1..21, axis-angle.
            right_hand_pose: ``(T, 15, 3)`` (or ``(T, 45)``) right-hand joints.
            transl: ``(T, 3)`` SMPL-X translation, added after the rotation about ``J_0``.
            left_hand_pose: ``(T, 15, 3)`` left-hand joints; default zeros.
            jaw_pose: ``(T, 3)`` jaw axis-angle; default zeros.
            leye_pose: ``(T, 3)`` left-eye axis-angle; default zeros.
            reye_pose: ``(T, 3)`` right-eye axis-angle; default zeros.
            chunk_frames: Frames skinned per block (memory bound, see
                :data:`DEFAULT_CHUNK_FRAMES`).

        Returns:
            World vertices per frame.

        Raises:
            ValueError: On a malformed argument (named in the message).
        """
        pose = self.full_pose(
            global_orient, body_pose, right_hand_pose, left_hand_pose, jaw_pose, leye_pose,
            reye_pose,
        )  # fmt: skip
        n = pose.shape[0]
        t = self._transl(transl, n)
        if not (isinstance(chunk_frames, (int, np.integer)) and chunk_frames >= 1):
            raise ValueError(f"chunk_frames must be an integer >= 1, got {chunk_frames!r}")
        V = self.num_vertices
        out = np.empty((n, V, 3))
        eye = np.eye(3)
        for s in range(0, n, int(chunk_frames)):
            sl = slice(s, min(n, s + int(chunk_frames)))
            rot, g = self._global_transforms(pose[sl])
            k = rot.shape[0]
            if self._posedirs is not None:
                feature = (rot[:, 1:] - eye).reshape(k, N_POSE_FEATURES)
                v_posed = self.shaped_vertices + (feature @ self._posedirs).reshape(k, V, 3)
            else:
                v_posed = np.broadcast_to(self.shaped_vertices, (k, V, 3))
            # A_j = G_j [I | -J_j]: translation t_j - R_j J_j.
            a = g.copy()
            a[..., 3] -= np.einsum("kjab,jb->kja", g[..., :3], self.rest_joints)
            # (V, 55) @ (55, k*12): every vertex's blended 3x4 transform per frame.
            blend = (self.weights @ a.transpose(1, 0, 2, 3).reshape(N_JOINTS, -1)).reshape(
                V, k, 3, 4
            )
            verts = np.einsum("vkab,kvb->kva", blend[..., :3], v_posed) + blend[..., 3].transpose(
                1, 0, 2
            )
            out[sl] = verts + t[sl, None]
        return out

    # ------------------------------------------------------------------ regions
    def hand_vertex_mask(self) -> np.ndarray:
        """``(V,)`` vertices whose largest skinning weight is a right-hand joint.

        Right hand = :data:`RIGHT_HAND_SKIN_JOINTS` (right wrist + the 15 finger joints).
        """
        return _mask_of(self.weights, RIGHT_HAND_SKIN_JOINTS)

    def foot_vertex_mask(self) -> np.ndarray:
        """``(V,)`` vertices whose largest skinning weight is an ankle or foot joint."""
        return _mask_of(self.weights, FOOT_SKIN_JOINTS)

    def submesh_faces(self, mask: np.ndarray) -> np.ndarray:
        """Faces with all three vertices in ``mask``, re-indexed into ``vertices[mask]``.

        Args:
            mask: ``(V,)`` boolean vertex mask (e.g. :meth:`hand_vertex_mask`).

        Raises:
            ValueError: If ``mask`` is not a ``(V,)`` boolean array.
        """
        m = np.asarray(mask)
        if m.dtype != bool or m.shape != (self.num_vertices,):
            raise ValueError(
                f"mask must be a boolean array of shape ({self.num_vertices},), got "
                f"{m.dtype} {m.shape}"
            )
        keep = m[self.faces].all(axis=1)
        index = np.cumsum(m) - 1
        return index[self.faces[keep]]
