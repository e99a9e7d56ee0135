"""Hand and ground kinematics of imported clips: the neutral humanoid or the user's SMPL-X.

Two backends with one interface, :meth:`track` -> :class:`HandTrack`:

* :class:`NeutralKinematics` -- MuJoCo forward kinematics of
  ``build_humanoid(neutral_body(), "full")`` with the clip converted by
  :class:`~smplx_assets.humanoid.pose.PoseConverter` (:func:`~hoi_envs.motion.clip.to_qpos`; hinge
  values outside the joint limits are clipped, as the simulator would). The lowest point
  is that of the collision geoms.
* :class:`SMPLXKinematics` -- the user's own SMPL-X model (``--smplx-model``) posed by
  :class:`~smplx_assets.smplx.lbs.SMPLXPoser`: joints by forward kinematics, the lowest
  point that of the skinned mesh (paper appendix B.2: "the lowest SMPL-X vertex").
  Fingertips, which SMPL-X has no joints for, are the neutral body's fingertip offsets
  carried by the posed distal finger joints.
"""

from __future__ import annotations

from dataclasses import dataclass

import mujoco
import numpy as np

from hoi_envs.motion.clip import MotionClip, to_qpos
from hoi_envs.util.rotations import axis_angle_to_matrix, quat_to_axis_angle, quat_to_matrix
from smplx_assets.humanoid.body import BodySpec, neutral_body
from smplx_assets.humanoid.mjcf import build_humanoid
from smplx_assets.humanoid.pose import PoseConverter
from smplx_assets.humanoid.skeleton import (
    FINGERTIP_PARENTS,
    FINGERTIPS,
    HAND_JOINTS,
    HINGE_AXES,
    SMPLX_BODY_POSE_JOINTS,
    SMPLX_INDEX,
    SMPLX_JOINT_NAMES,
    SMPLX_PARENTS,
    SMPLX_RIGHT_HAND_POSE_JOINTS,
    hinge_joint_name,
)
from smplx_assets.smplx.lbs import SMPLXPoser

__all__ = ["HandTrack", "NeutralKinematics", "SMPLXKinematics"]


@dataclass(frozen=True)
class HandTrack:
    """World-frame hand kinematics of a clip, per frame.

    Attributes:
        joint_pos: ``(T, 16, 3)`` positions of :data:`HAND_JOINTS` (m).
        joint_rot: ``(T, 16, 3, 3)`` world rotations of those joints' bodies.
        fingertip_pos: ``(T, 5, 3)`` positions of :data:`FINGERTIPS`.
        thumb_pos: ``(T, 3)`` mean of the three right thumb joints (object alignment).
        lowest_z: ``(T,)`` height of the body's lowest point (m).
    """

    joint_pos: np.ndarray
    joint_rot: np.ndarray
    fingertip_pos: np.ndarray
    thumb_pos: np.ndarray
    lowest_z: np.ndarray


_THUMB = [HAND_JOINTS.index(f"right_thumb{k}") for k in (1, 2, 3)]


def _fingertip_offsets(body: BodySpec) -> np.ndarray:
    """``(5, 3)`` fingertip offsets from their distal joints (canonical rest frame)."""
    return np.stack([body.fingertips[t] - body.position(FINGERTIP_PARENTS[t]) for t in FINGERTIPS])


class NeutralKinematics:
    """MuJoCo FK of the neutral ``full`` humanoid (module docstring)."""

    def __init__(self) -> None:
        self.body = neutral_body()
        self.model = build_humanoid(self.body, "full")
        self.data = mujoco.MjData(self.model)
        self.converter = PoseConverter(self.model, self.body.smplx_pelvis)
        m = self.model
        self._bodies = np.array([m.body(j).id for j in HAND_JOINTS])
        self._sites = np.array([m.site(t).id for t in FINGERTIPS])
        self.hand_hinge_adr = np.array(
            [
                m.jnt_qposadr[m.joint(hinge_joint_name(j, a)).id]
                for j in HAND_JOINTS
                for a in HINGE_AXES
            ]
        )
        """(48,) ``qpos`` addresses of the hand hinges in actuator order (HAND_JOINTS, x y z)."""

    @property
    def smplx_pelvis(self) -> np.ndarray:
        """The neutral body's SMPL-X pelvis joint ``J0`` (model coordinates)."""
        return self.body.smplx_pelvis

    def qpos(self, clip: MotionClip) -> np.ndarray:
        """``(T, nq)`` of the clip on the ``full`` model (hinges clipped into their limits)."""
        return to_qpos(clip, self.model, self.converter).qpos

    def _lowest_z(self, geoms: np.ndarray | None = None) -> float:
        """Lowest point of the collision geoms (all, or the ``geoms`` ids) at ``self.data``."""
        m, d = self.model, self.data
        sel = np.arange(m.ngeom) if geoms is None else np.asarray(geoms)
        R = d.geom_xmat[sel].reshape(-1, 3, 3)
        z = d.geom_xpos[sel, 2].copy()
        size, t = m.geom_size[sel], m.geom_type[sel]
        box = t == mujoco.mjtGeom.mjGEOM_BOX
        cap = (t == mujoco.mjtGeom.mjGEOM_CAPSULE) | (t == mujoco.mjtGeom.mjGEOM_CYLINDER)
        sph = t == mujoco.mjtGeom.mjGEOM_SPHERE
        z[box] -= np.abs(R[box, 2, :] * size[box]).sum(axis=1)
        z[cap] -= np.abs(R[cap, 2, 2]) * size[cap, 1] + size[cap, 0]
        z[sph] -= size[sph, 0]
        return float(z.min())

    def body_track(
        self, qpos: np.ndarray, joints: tuple[str, ...], low_bodies: tuple[str, ...]
    ) -> tuple[np.ndarray, np.ndarray]:
        """Joint positions and the lowest point of some bodies, per frame of ``qpos``.

        Args:
            qpos: ``(T, nq)`` of the ``full`` model (e.g. :meth:`qpos`).
            joints: Bodies (SMPL-X joint names) whose positions are returned.
            low_bodies: Bodies whose collision geoms give the lowest point.

        Returns:
            ``(T, len(joints), 3)`` positions and ``(T,)`` lowest heights (m).
        """
        m = self.model
        ids = np.array([m.body(j).id for j in joints], dtype=int)
        geoms = np.flatnonzero(np.isin(m.geom_bodyid, [m.body(b).id for b in low_bodies]))
        pos, low = np.zeros((len(qpos), len(joints), 3)), np.zeros(len(qpos))
        for t in range(len(qpos)):
            self.data.qpos[:] = qpos[t]
            mujoco.mj_kinematics(m, self.data)
            pos[t] = self.data.xpos[ids]
            low[t] = self._lowest_z(geoms)
        return pos, low

    def track(self, clip: MotionClip) -> HandTrack:
        """Hand kinematics and lowest point of every frame of ``clip``."""
        qpos = self.qpos(clip)
        n = len(qpos)
        pos, rot = np.zeros((n, 16, 3)), np.zeros((n, 16, 3, 3))
        tips, low = np.zeros((n, 5, 3)), np.zeros(n)
        for t in range(n):
            self.data.qpos[:] = qpos[t]
            mujoco.mj_kinematics(self.model, self.data)
            pos[t] = self.data.xpos[self._bodies]
            rot[t] = self.data.xmat[self._bodies].reshape(-1, 3, 3)
            tips[t] = self.data.site_xpos[self._sites]
            low[t] = self._lowest_z()
        return HandTrack(pos, rot, tips, pos[:, _THUMB].mean(axis=1), low)


class SMPLXKinematics:
    """The user's SMPL-X model posed by LBS (module docstring).

    Args:
        poser: Poser of the user's model (shape fixed by its ``betas``).
    """

    def __init__(self, poser: SMPLXPoser) -> None:
        self.poser = poser
        self._tip_offsets = _fingertip_offsets(neutral_body())
        self._hand = np.array([SMPLX_INDEX[j] for j in HAND_JOINTS])
        self._tip_parent = np.array([HAND_JOINTS.index(FINGERTIP_PARENTS[t]) for t in FINGERTIPS])

    @property
    def smplx_pelvis(self) -> np.ndarray:
        """The model's rest pelvis joint ``J0`` for its betas."""
        return self.poser.rest_joints[0]

    def params(self, clip: MotionClip) -> dict[str, np.ndarray]:
        """SMPL-X parameters of the clip for this model (``transl = root_pos - J0``)."""
        return {
            "global_orient": quat_to_axis_angle(clip.root_rot),
            "body_pose": clip.joint_rot_array(SMPLX_BODY_POSE_JOINTS),
            "right_hand_pose": clip.joint_rot_array(SMPLX_RIGHT_HAND_POSE_JOINTS),
            "transl": clip.root_pos - self.smplx_pelvis,
        }

    def track(self, clip: MotionClip) -> HandTrack:
        """Hand kinematics and lowest mesh vertex of every frame of ``clip``."""
        p = self.params(clip)
        joints = self.poser.joints(**p)
        verts = self.poser.pose(**p)
        n = clip.n_frames
        local = np.zeros((n, len(SMPLX_JOINT_NAMES), 3, 3))
        local[:] = np.eye(3)
        local[:, 0] = quat_to_matrix(clip.root_rot)
        for j in (*SMPLX_BODY_POSE_JOINTS, *SMPLX_RIGHT_HAND_POSE_JOINTS):
            if j in clip.joint_rot:
                local[:, SMPLX_INDEX[j]] = axis_angle_to_matrix(clip.joint_rot[j])
        glob = local.copy()
        for j in range(1, len(SMPLX_JOINT_NAMES)):
            glob[:, j] = glob[:, SMPLX_PARENTS[j]] @ local[:, j]
        rot = glob[:, self._hand]
        pos = joints[:, self._hand]
        tips = pos[:, self._tip_parent] + np.einsum(
            "tkab,kb->tka", rot[:, self._tip_parent], self._tip_offsets
        )
        return HandTrack(pos, rot, tips, pos[:, _THUMB].mean(axis=1), verts[..., 2].min(axis=1))
