"""Conversion between simulation state (``qpos``) and SMPL-X pose parameters.

Because every body frame of the humanoid is parallel to SMPL-X's canonical frame in the
rest pose and each ball joint is three hinges ``Rx(a) @ Ry(b) @ Rz(c)``
(:mod:`smplx_assets.humanoid.mjcf`), the conversion is exact in both directions:

* ``global_orient`` = the pelvis body's world rotation (axis-angle, MuJoCo's z-up world);
* ``transl`` = pelvis world position minus the SMPL-X pelvis joint ``J0`` in model
  coordinates (:attr:`BodySpec.smplx_pelvis`), SMPL-X's convention for ``transl``;
* ``body_pose`` (21, 3) and ``right_hand_pose`` (15, 3): each joint's local rotation as
  axis-angle; joints without hinges in the model (left wrist; right wrist and fingers in the
  ``body`` variant) export the identity.

Inputs and outputs are batched: ``qpos`` of shape ``(nq,)`` or ``(T, nq)``.
"""

from __future__ import annotations

from dataclasses import dataclass

import mujoco
import numpy as np
from scipy.spatial.transform import Rotation

from smplx_assets.humanoid.actuation import hinge_order
from smplx_assets.humanoid.skeleton import (
    HINGE_AXES,
    SMPLX_BODY_POSE_JOINTS,
    SMPLX_RIGHT_HAND_POSE_JOINTS,
    hinge_joint_name,
)

_ORDERED = frozenset(SMPLX_BODY_POSE_JOINTS + SMPLX_RIGHT_HAND_POSE_JOINTS)

SMPLX_KEYS: tuple[str, ...] = ("transl", "global_orient", "body_pose", "right_hand_pose")


def _quat_wxyz_to_rot(q: np.ndarray) -> Rotation:
    return Rotation.from_quat(q[..., [1, 2, 3, 0]])


def _rot_to_quat_wxyz(r: Rotation) -> np.ndarray:
    q = r.as_quat()
    return q[..., [3, 0, 1, 2]]


@dataclass
class PoseConverter:
    """Converts between ``qpos`` of a compiled humanoid model and SMPL-X parameters.

    Args:
        model: A compiled humanoid or scene model (any variant with a ``root`` free joint,
            or the ``hand`` variant).
        smplx_pelvis: The SMPL-X pelvis joint ``J0`` in model coordinates (3,).
    """

    model: mujoco.MjModel
    smplx_pelvis: np.ndarray

    def __post_init__(self) -> None:
        m = self.model
        self.smplx_pelvis = np.asarray(self.smplx_pelvis, dtype=float).reshape(3)
        root = mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_JOINT, "root")
        self.root_adr = int(m.jnt_qposadr[root]) if root >= 0 else None
        joints = (*SMPLX_BODY_POSE_JOINTS, *SMPLX_RIGHT_HAND_POSE_JOINTS)
        self._joints = joints
        ids = np.array(
            [
                [mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_JOINT, hinge_joint_name(j, a))
                 for a in HINGE_AXES]
                for j in joints
            ],
            dtype=int,
        )  # fmt: skip
        partial = (ids >= 0).any(axis=1) & ~(ids >= 0).all(axis=1)
        if partial.any():
            bad = [joints[i] for i in np.flatnonzero(partial)]
            raise ValueError(f"joints with only some of their 3 hinges in the model: {bad}")
        self._has = (ids >= 0).all(axis=1)
        safe = np.maximum(ids, 0)
        self._adr = np.where(ids >= 0, m.jnt_qposadr[safe], -1)
        self._lo = np.where(ids >= 0, m.jnt_range[safe, 0], 0.0)
        self._hi = np.where(ids >= 0, m.jnt_range[safe, 1], 0.0)
        # Joints grouped by hinge nesting order: (scipy intrinsic sequence, joint indices,
        # permutation from sequence order to x, y, z).
        groups: dict[str, list[int]] = {}
        for i, joint in enumerate(joints):
            groups.setdefault(hinge_order(joint) if joint in _ORDERED else "xyz", []).append(i)
        self._groups = [
            (order.upper(), np.array(idx), np.array(["xyz".index(c) for c in order]))
            for order, idx in groups.items()
        ]

    def _euler_to_rotvec(self, euler_xyz: np.ndarray) -> np.ndarray:
        """(n, J, 3) hinge angles (x, y, z) -> (n, J, 3) axis-angle."""
        out = np.zeros_like(euler_xyz)
        for seq, idx, perm in self._groups:
            angles = euler_xyz[:, idx][..., perm].reshape(-1, 3)
            rv = Rotation.from_euler(seq, angles).as_rotvec()
            out[:, idx] = rv.reshape(euler_xyz.shape[0], len(idx), 3)
        return out

    def _rotvec_to_euler(self, rotvec: np.ndarray) -> np.ndarray:
        """(n, J, 3) axis-angle -> (n, J, 3) hinge angles (x, y, z)."""
        out = np.zeros_like(rotvec)
        for seq, idx, perm in self._groups:
            ang = Rotation.from_rotvec(np.array(rotvec[:, idx]).reshape(-1, 3)).as_euler(seq)
            ang = ang.reshape(rotvec.shape[0], len(idx), 3)
            out[:, idx[:, None], perm[None, :]] = ang
        return out

    def _check_qpos(self, qpos: np.ndarray) -> np.ndarray:
        q = np.asarray(qpos, dtype=float)
        if q.shape[-1] != self.model.nq or q.ndim not in (1, 2):
            raise ValueError(f"qpos must have shape (nq,) or (T, nq) with nq={self.model.nq}, "
                             f"got {q.shape}")  # fmt: skip
        if not np.all(np.isfinite(q)):
            raise ValueError("qpos contains non-finite values")
        return q

    def to_smplx(self, qpos: np.ndarray) -> dict[str, np.ndarray]:
        """SMPL-X parameters of one pose ``(nq,)`` or a sequence ``(T, nq)``.

        Returns:
            ``transl`` (…, 3), ``global_orient`` (…, 3), ``body_pose`` (…, 21, 3) and
            ``right_hand_pose`` (…, 15, 3), axis-angle in radians.
        """
        q = self._check_qpos(qpos)
        single = q.ndim == 1
        q = q.reshape(-1, q.shape[-1])
        n = q.shape[0]
        euler = np.zeros((n, len(self._joints), 3))
        euler[:, self._has] = q[:, self._adr[self._has]]
        aa = self._euler_to_rotvec(euler)
        nb = len(SMPLX_BODY_POSE_JOINTS)
        out = {"body_pose": aa[:, :nb], "right_hand_pose": aa[:, nb:]}
        if self.root_adr is not None:
            pos = q[:, self.root_adr : self.root_adr + 3]
            quat = q[:, self.root_adr + 3 : self.root_adr + 7]
            out["transl"] = pos - self.smplx_pelvis
            out["global_orient"] = _quat_wxyz_to_rot(quat).as_rotvec()
        else:
            out["transl"] = np.zeros((n, 3))
            out["global_orient"] = np.zeros((n, 3))
        return {k: (v[0] if single else v) for k, v in out.items()}

    def from_smplx(
        self,
        params: dict[str, np.ndarray],
        qpos_template: np.ndarray | None = None,
        *,
        clip_to_limits: bool = False,
    ) -> np.ndarray:
        """``qpos`` from SMPL-X parameters (missing keys keep the template's values).

        Args:
            params: Any of :data:`SMPLX_KEYS`, single-frame or with a leading time axis.
            qpos_template: Values for everything the parameters do not set (default the
                model's ``qpos0``).
            clip_to_limits: Clip hinge angles into the joint ranges.

        Returns:
            ``(nq,)`` or ``(T, nq)``.

        Raises:
            ValueError: On unknown keys, wrong shapes or non-finite values.
        """
        unknown = set(params) - set(SMPLX_KEYS)
        if unknown:
            raise ValueError(f"unknown SMPL-X keys {sorted(unknown)}; valid: {SMPLX_KEYS}")
        shapes = {"transl": (3,), "global_orient": (3,), "body_pose": (21, 3),
                  "right_hand_pose": (15, 3)}  # fmt: skip
        arrays: dict[str, np.ndarray] = {}
        frames = None
        single = True
        for key, value in params.items():
            a = np.asarray(value, dtype=float)
            want = shapes[key]
            if key.endswith("_pose") and a.shape[-1] != 3 and a.shape[-1] == 3 * want[0]:
                a = a.reshape(*a.shape[:-1], want[0], 3)
            if a.shape[-len(want) :] != want or a.ndim - len(want) > 1:
                raise ValueError(f"SMPL-X {key!r} must have shape {want} or (T, *{want}), "
                                 f"got {np.shape(value)}")  # fmt: skip
            if not np.all(np.isfinite(a)):
                raise ValueError(f"SMPL-X {key!r} contains non-finite values")
            if a.ndim > len(want):
                single = False
                if frames is not None and a.shape[0] != frames:
                    raise ValueError(f"SMPL-X {key!r} has {a.shape[0]} frames, others {frames}")
                frames = a.shape[0]
            arrays[key] = a
        n = frames or 1
        base = self.model.qpos0 if qpos_template is None else self._check_qpos(qpos_template)
        q = np.broadcast_to(base, (n, self.model.nq)).copy()
        if self.root_adr is not None:
            r = self.root_adr
            if "transl" in arrays:
                q[:, r : r + 3] = np.broadcast_to(arrays["transl"], (n, 3)) + self.smplx_pelvis
            if "global_orient" in arrays:
                rot = Rotation.from_rotvec(np.broadcast_to(arrays["global_orient"], (n, 3)).copy())
                q[:, r + 3 : r + 7] = _rot_to_quat_wxyz(rot)
        nb = len(SMPLX_BODY_POSE_JOINTS)
        for key, sl in (("body_pose", slice(0, nb)), ("right_hand_pose", slice(nb, None))):
            if key not in arrays:
                continue
            aa = np.zeros((n, len(self._joints), 3))
            aa[:, sl] = np.broadcast_to(arrays[key], (n, *shapes[key]))
            euler = self._rotvec_to_euler(aa)[:, sl]
            has = self._has[sl]
            adr = self._adr[sl][has]
            euler = euler[:, has]
            if clip_to_limits:
                euler = np.clip(euler, self._lo[sl][has], self._hi[sl][has])
            q[:, adr] = euler
        return q[0] if single else q
