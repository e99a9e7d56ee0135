"""A kinematic rig of the humanoid for generating clips: hinge access, root poses, IK, ground.

:class:`BodyRig` wraps the neutral ``body``-variant model (the body prior's humanoid) and
works on full ``qpos`` vectors: set hinge angles by name, place the root by position, yaw
and pitch, solve damped-least-squares inverse kinematics for point targets over chosen
hinges (with a posture pull, joint limits respected), plant the feet, and shift a
trajectory vertically so that its lowest point touches the ground.

World frame: z up; the humanoid at yaw 0 faces world -y with its left at +x
(:data:`~smplx_assets.humanoid.mjcf.CANONICAL_TO_WORLD_QUAT`). "Forward" below is the heading
direction ``(sin yaw, -cos yaw)``; "left" is ``(cos yaw, sin yaw)``.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Final

import mujoco
import numpy as np

from hoi_envs.motion.quality import BodyGeometry
from hoi_envs.util.rotations import (
    axis_angle_to_quat,
    euler_xyz_to_matrix,
    matrix_to_euler_xyz,
    quat_multiply,
    quat_to_matrix,
    rot_x,
)
from smplx_assets.humanoid.body import neutral_body
from smplx_assets.humanoid.mjcf import CANONICAL_TO_WORLD_QUAT
from smplx_assets.humanoid.skeleton import ACTUATED_BODY_JOINTS

STANDING_ARMS: Final[dict[str, float]] = {"left_shoulder_z": -1.25, "right_shoulder_z": 1.25}
"""Hinge angles that lower the arms from the T-pose to the sides (as BodyPrior-v0's start)."""
LIMIT_MARGIN: Final[float] = 1e-6
"""Generated hinge angles stay this far (rad) inside the joint limits."""
IK_DAMPING: Final[float] = 1e-4
"""Levenberg-Marquardt damping of the IK step (m^2 per rad^2)."""
IK_TOLERANCE: Final[float] = 1e-5
"""IK stops when every point is within this distance (m) of its target."""
LEG_REACH_SHARE: Final[float] = 0.995
"""Legs extend to at most this share of their straight hip-ankle length (knees unlocked)."""


@dataclass(frozen=True)
class PointTask:
    """An IK target: a point fixed on a body should reach a world position.

    Attributes:
        body: Body name.
        local: Point in the body frame (3,).
        target: World target (3,).
        weight: Relative weight.
    """

    body: str
    local: np.ndarray
    target: np.ndarray
    weight: float = 1.0


def solve_point_ik(
    model: mujoco.MjModel,
    data: mujoco.MjData,
    q: np.ndarray,
    tasks: list[PointTask],
    dofs: np.ndarray,
    lo: np.ndarray,
    hi: np.ndarray,
    posture_weights: np.ndarray | float = 1e-3,
    rest: np.ndarray | None = None,
    iterations: int = 30,
) -> tuple[np.ndarray, float]:
    """Damped-least-squares IK of point targets over chosen dofs of any MuJoCo model.

    Each iteration solves ``(J^T W J + lambda I + P) dq = J^T W e + P (q_rest - q)`` with the
    point errors ``e``, the posture weights ``P`` (a pull towards ``rest``, default the input
    ``q``) and clips the result into ``[lo, hi]`` (per ``qpos`` entry).

    Args:
        model: The model.
        data: Scratch data of ``model`` (its kinematics are overwritten).
        q: Start ``qpos``; only the ``dofs`` move.
        tasks: Point targets.
        dofs: Dof indices of hinges, or of the root's translation (0-2).
        lo: Lower ``qpos`` bounds ``(nq,)``.
        hi: Upper ``qpos`` bounds ``(nq,)``.
        posture_weights: Posture weight per dof (or one for all).
        rest: Posture ``qpos``.
        iterations: Maximum iterations.

    Returns:
        ``(qpos, max point error in m)``.

    Raises:
        ValueError: A dof of a free joint's rotation (only its translation can move).
    """
    m, d = model, data
    dofs = np.asarray(dofs, dtype=np.int64)
    jnt = m.dof_jntid[dofs]
    adr = m.jnt_qposadr[jnt] + dofs - m.jnt_dofadr[jnt]
    free = m.jnt_type[jnt] == mujoco.mjtJoint.mjJNT_FREE
    if np.any(free & (dofs - m.jnt_dofadr[jnt] > 2)):
        raise ValueError("only the root's translation dofs (0-2) can be IK variables")
    p_w = np.broadcast_to(np.asarray(posture_weights, dtype=float), dofs.shape)
    q = q.copy()
    q_rest = (q if rest is None else rest)[adr].copy()
    bodies = [m.body(t.body).id for t in tasks]
    jac = np.zeros((3, m.nv))
    err = np.inf
    for _ in range(iterations):
        d.qpos[:] = q
        mujoco.mj_kinematics(m, d)
        mujoco.mj_comPos(m, d)
        J, e = [], []
        for task, b in zip(tasks, bodies):
            p = d.xpos[b] + d.xmat[b].reshape(3, 3) @ task.local
            mujoco.mj_jac(m, d, jac, None, p, b)
            J.append(task.weight * jac[:, dofs])
            e.append(task.weight * (task.target - p))
        Jm, ev = np.concatenate(J), np.concatenate(e)
        err = float(np.abs(ev).max())
        if err < IK_TOLERANCE:
            break
        A = Jm.T @ Jm + np.diag(p_w + IK_DAMPING)
        dq = np.linalg.solve(A, Jm.T @ ev + p_w * (q_rest - q[adr]))
        q[adr] = np.clip(q[adr] + dq, lo[adr], hi[adr])
    return q, err


def _frame(primary: np.ndarray, secondary: np.ndarray) -> np.ndarray:
    """Orthonormal frame (columns): ``primary`` direction, ``secondary`` made orthogonal."""
    e1 = primary / np.linalg.norm(primary)
    e2 = secondary - (secondary @ e1) * e1
    e2 /= np.linalg.norm(e2)
    return np.column_stack([e1, e2, np.cross(e1, e2)])


def yaw_quat(yaw: float | np.ndarray) -> np.ndarray:
    """Quaternion(s) of a rotation about world z."""
    yaw = np.asarray(yaw, dtype=float)
    return axis_angle_to_quat(np.stack([0 * yaw, 0 * yaw, yaw], -1))


def heading_vectors(yaw: float) -> tuple[np.ndarray, np.ndarray]:
    """World ``(forward, left)`` unit vectors (xy) of a heading."""
    return np.array([np.sin(yaw), -np.cos(yaw)]), np.array([np.cos(yaw), np.sin(yaw)])


class BodyRig(BodyGeometry):
    """The neutral body-variant humanoid as a kinematic rig (see the module docstring)."""

    def __init__(self) -> None:
        super().__init__()
        m = self.model
        self.hinge_adr = {
            mujoco.mj_id2name(m, mujoco.mjtObj.mjOBJ_JOINT, j): int(m.jnt_qposadr[j])
            for j in range(1, m.njnt)
        }
        self.hinge_dof = {
            mujoco.mj_id2name(m, mujoco.mjtObj.mjOBJ_JOINT, j): int(m.jnt_dofadr[j])
            for j in range(1, m.njnt)
        }
        self.lo = np.full(m.nq, -np.inf)
        self.hi = np.full(m.nq, np.inf)
        for j in range(1, m.njnt):
            a = m.jnt_qposadr[j]
            self.lo[a] = m.jnt_range[j, 0] + LIMIT_MARGIN
            self.hi[a] = m.jnt_range[j, 1] - LIMIT_MARGIN
        self.standing = self.pose(STANDING_ARMS)
        self.forward(self.standing)
        ankle = {s: self.data.xpos[m.body(f"{s}_ankle").id].copy() for s in ("left", "right")}
        ball = {s: self.data.xpos[m.body(f"{s}_foot").id].copy() for s in ("left", "right")}
        pelvis = self.standing[:3]
        self.ankle_height = float(ankle["left"][2])
        # Ankle placement relative to the pelvis at yaw 0, and the ball offset (body frame).
        self.foot_offset = {s: (ankle[s] - pelvis)[:2] for s in ankle}
        c2w = quat_to_matrix(CANONICAL_TO_WORLD_QUAT)
        self.ball_local = {s: c2w.T @ (ball[s] - ankle[s]) for s in ankle}
        body = neutral_body()
        self._legs = {}
        for side in ("left", "right"):
            hip, knee, ank = (body.position(f"{side}_{j}") for j in ("hip", "knee", "ankle"))
            self._legs[side] = {
                "hip": hip - body.position("pelvis"),
                "thigh": knee - hip,
                "shank": ank - knee,
                "length": float(np.linalg.norm(ank - hip)),
            }

    # ----------------------------------------------------------------------- poses
    def pose(self, hinges: dict[str, float], base: np.ndarray | None = None) -> np.ndarray:
        """``qpos`` with the named hinges set (others from ``base``, default ``qpos0``)."""
        q = (self.model.qpos0 if base is None else base).copy()
        for name, value in hinges.items():
            q[self.hinge_adr[name]] = value
        return self.clip(q)

    def clip(self, q: np.ndarray) -> np.ndarray:
        """``q`` with every hinge inside its limits (by :data:`LIMIT_MARGIN`)."""
        return np.clip(q, self.lo, self.hi)

    @staticmethod
    def set_root(
        q: np.ndarray, pos: np.ndarray, yaw: float, pitch: float = 0.0, roll: float = 0.0
    ) -> None:
        """Place the pelvis: world position, heading, forward pitch and roll (rad).

        ``root_rot = Rz(yaw) * C2W * Rx(pitch) * Rz(roll)`` with the canonical axes of the
        pelvis (``+x`` pitch leans the trunk forward, ``+z`` roll tilts it to the left).
        """
        q[:3] = pos
        local = quat_multiply(
            axis_angle_to_quat([pitch, 0.0, 0.0]), axis_angle_to_quat([0.0, 0.0, roll])
        )
        q[3:7] = quat_multiply(yaw_quat(yaw), quat_multiply(CANONICAL_TO_WORLD_QUAT, local))

    # ------------------------------------------------------------------------- IK
    def solve_ik(
        self,
        q: np.ndarray,
        tasks: list[PointTask],
        hinges: tuple[str, ...] | np.ndarray,
        posture: dict[str, float] | None = None,
        rest: np.ndarray | None = None,
        iterations: int = 30,
    ) -> tuple[np.ndarray, float]:
        """Move ``hinges`` so the task points reach their targets (damped least squares).

        Each iteration solves ``(J^T W J + lambda I + P) dq = J^T W e + P (q_rest - q)``
        with the point errors ``e``, a per-hinge posture weight ``P`` (pull towards
        ``rest``, default the input ``q``) and clips the result into the joint limits.

        Args:
            q: Start ``qpos`` (the root and other hinges stay fixed).
            tasks: Point targets.
            hinges: Names of the hinges to move, or dof indices (hinges, root z 0-2).
            posture: Joint name (hinge, or ``"root"``) -> posture weight (default 1e-3).
            rest: Posture ``qpos``.
            iterations: Maximum iterations.

        Returns:
            ``(qpos, max point error in m)``.
        """
        m = self.model
        dofs = np.array([self.hinge_dof[h] if isinstance(h, str) else int(h) for h in hinges])
        names = [mujoco.mj_id2name(m, mujoco.mjtObj.mjOBJ_JOINT, j) for j in m.dof_jntid[dofs]]
        p_w = np.array([(posture or {}).get(n, 1e-3) for n in names])
        return solve_point_ik(m, self.data, q, tasks, dofs, self.lo, self.hi, p_w, rest,
                              iterations)  # fmt: skip

    def solve_leg(
        self,
        q: np.ndarray,
        side: str,
        ankle: np.ndarray,
        yaw: float = 0.0,
        foot_rot: np.ndarray | None = None,
    ) -> None:
        """Analytic leg IK (in place): ankle body at ``ankle``, flat, heading ``yaw``.

        With ``foot_rot`` (a world rotation of the ankle body) the foot takes that
        orientation instead of the flat one.

        The knee flexes about its ``x`` hinge to match the hip-ankle distance (law of
        cosines on the rest segment vectors); the hip rotation maps the bent leg onto the
        hip-ankle direction with the knee pointing along the foot's heading; the ankle
        rotation makes the foot's world rotation ``Rz(yaw) C2W`` (flat). Hinge values are
        clipped into the joint limits. The target must be reachable (see
        :meth:`reach_drop`); otherwise the leg is stretched towards it.
        """
        g = self._legs[side]
        R_p = quat_to_matrix(q[3:7])
        d = ankle - (q[:3] + R_p @ g["hip"])
        u1, u2 = g["thigh"], g["shank"]
        k, a, b = u1[0] * u2[0], u1[1] * u2[1] + u1[2] * u2[2], u1[2] * u2[1] - u1[1] * u2[2]
        gap = 0.5 * (d @ d - u1 @ u1 - u2 @ u2) - k
        r, phi = np.hypot(a, b), np.arctan2(b, a)
        theta = phi + np.arccos(np.clip(gap / r, -1.0, 1.0))
        knee_adr = self.hinge_adr[f"{side}_knee_x"]
        theta = float(np.clip(theta, self.lo[knee_adr], self.hi[knee_adr]))
        v = u1 + rot_x(theta) @ u2
        if foot_rot is None:
            R_a = quat_to_matrix(quat_multiply(yaw_quat(yaw), CANONICAL_TO_WORLD_QUAT))
        else:
            R_a = np.asarray(foot_rot, dtype=float)
        R_h = _frame(d, R_a[:, 2]) @ _frame(v, np.array([0.0, 0.0, 1.0])).T
        hip = self._set_euler(q, f"{side}_hip", R_p.T @ R_h)
        q[knee_adr] = theta
        for axis in "yz":
            q[self.hinge_adr[f"{side}_knee_{axis}"]] = 0.0
        self._set_euler(q, f"{side}_ankle", (R_p @ hip @ rot_x(theta)).T @ R_a)

    def _set_euler(self, q: np.ndarray, joint: str, local: np.ndarray) -> np.ndarray:
        """Write the (clipped) ``xyz`` hinge angles of a local rotation; returns the matrix."""
        adr = [self.hinge_adr[f"{joint}_{a}"] for a in "xyz"]
        ang = np.clip(matrix_to_euler_xyz(local), self.lo[adr], self.hi[adr])
        q[adr] = ang
        return euler_xyz_to_matrix(*ang)

    def reach_drop(self, q: np.ndarray, feet: dict[str, tuple[np.ndarray, float]]) -> float:
        """How far (m) the pelvis must come down for both legs to reach their ankles.

        Each leg may extend to :data:`LEG_REACH_SHARE` of its straight length.
        """
        R_p = quat_to_matrix(q[3:7])
        drop = 0.0
        for side, (ankle, _) in feet.items():
            g = self._legs[side]
            d = ankle - (q[:3] + R_p @ g["hip"])
            reach = LEG_REACH_SHARE * g["length"]
            horizontal = float(d[:2] @ d[:2])
            if d @ d > reach**2 and horizontal < reach**2:
                drop = max(drop, -d[2] - np.sqrt(reach**2 - horizontal))
        return drop

    def solve_legs(self, q: np.ndarray, feet: dict[str, tuple[np.ndarray, float]]) -> np.ndarray:
        """Both legs by :meth:`solve_leg` after lowering the pelvis by :meth:`reach_drop`."""
        q = q.copy()
        q[2] -= self.reach_drop(q, feet)
        for side, (ankle, yaw) in feet.items():
            self.solve_leg(q, side, ankle, yaw)
        return q

    def standing_feet(
        self, pelvis_xy: np.ndarray, yaw: float, spread: float = 0.0
    ) -> dict[str, tuple[np.ndarray, float]]:
        """Foot placements of the standing pose under a pelvis at ``pelvis_xy``, ``yaw``.

        Args:
            pelvis_xy: Pelvis ground position (2,).
            yaw: Heading.
            spread: Extra lateral distance (m) of each foot from the rest stance.

        Returns:
            Side -> (ankle world position (3,), foot yaw).
        """
        c, s = np.cos(yaw), np.sin(yaw)
        R = np.array([[c, -s], [s, c]])
        out = {}
        for side, sign in (("left", 1.0), ("right", -1.0)):
            off = self.foot_offset[side] + np.array([sign * spread, 0.0])
            xy = pelvis_xy + R @ off
            out[side] = (np.array([xy[0], xy[1], self.ankle_height]), yaw)
        return out

    # --------------------------------------------------------------------- ground
    def ground(self, qpos: np.ndarray) -> np.ndarray:
        """Shift every frame vertically so that its lowest geom point is at ``z = 0``."""
        out = qpos.copy()
        for t in range(out.shape[0]):
            self.forward(out[t])
            out[t, 2] -= self.lowest_z()
        return out


def body_joint_rot(rig: BodyRig, qpos: np.ndarray) -> dict[str, np.ndarray]:
    """Local axis-angle rotations ``(T, 3)`` of the 19 actuated body joints of ``qpos``."""
    from smplx_assets.humanoid.skeleton import SMPLX_BODY_POSE_JOINTS

    pose = rig.converter.to_smplx(qpos)["body_pose"]
    return {j: pose[:, SMPLX_BODY_POSE_JOINTS.index(j)] for j in ACTUATED_BODY_JOINTS}
