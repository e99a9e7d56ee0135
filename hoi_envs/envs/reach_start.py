"""Reach starts of FullBodyGrasp-v0: the standing humanoid with its right hand at a pre-grasp.

A training curriculum (ours, not the paper's, which always starts standing away from the
table): a share of the episodes begins with the spine and the right arm posed by inverse
kinematics so that the wrist and two knuckles sit at the episode's grasp reference, moved
:data:`PRE_GRASP_RETREAT` away from the object's centre along the centre-to-wrist direction
(the fingers keep their open standing pose, so the hand must not start inside the object).
The grasp itself -- the last few centimetres, closing the fingers, the contacts -- is then
seen from the first updates on, instead of only after the policy has learned to reach by
chance; episodes from the plain standing start teach the reach towards states it has
learned to grasp from (as reference-state initialisation does for motion imitation).

The IK keeps every hinge inside the range the env's actions can command (its PD reference
plus or minus half the joint range, within the limits: with ``pd_reference="standing"`` a
pose beyond that could not be held). A pose is rejected (the episode starts plainly
standing) when the wrist ends farther than
:data:`REACH_TOLERANCE` from its target or any geom of the humanoid penetrates the object by
more than :data:`PENETRATION_TOLERANCE` (the humanoid never collides with the table: paper
appendix B.1).
"""

from __future__ import annotations

import math
from collections.abc import Callable
from typing import Final

import mujoco
import numpy as np

from hoi_envs.motion.rig import PointTask, solve_point_ik
from smplx_assets.humanoid.skeleton import HAND_JOINTS

REACH_JOINTS: Final[tuple[str, ...]] = (
    "spine1", "spine2", "spine3", "right_collar", "right_shoulder", "right_elbow", "right_wrist",
)  # fmt: skip
"""Joints the reach IK moves (3 hinges each); the legs and the left arm keep standing."""
REACH_POINTS: Final[tuple[str, ...]] = ("right_wrist", "right_index1", "right_pinky1")
"""Hand joints placed at the reference (the wrist and two knuckles fix the hand's
orientation)."""
REACH_POINT_WEIGHTS: Final[tuple[float, ...]] = (1.0, 0.5, 0.5)
"""IK weights of :data:`REACH_POINTS` (the wrist position first)."""
POSTURE: Final[dict[str, float]] = {
    "spine_x": 2e-3, "spine_y": 2e-2, "spine_z": 2e-2, "right_collar": 5e-2,
    "right_elbow_z": 1e-2,
}  # fmt: skip
"""IK posture weights (a pull towards the standing pose) per hinge, or per joint, or
``spine_<axis>`` for the three spine joints; others :data:`DEFAULT_POSTURE`. The trunk may
bend forward cheaply (the reference lies beyond the arm's 0.53 m reach from a standing start
0.35-0.55 m from the object: with 1e-2 on the spine the wrist ended a median 4-10 cm short,
measured), the collar, spine twist / side bend and forearm twist are held back so that the
pose stays near the standing one in units of the joints' ranges (what a bounded residual
around the standing pose can hold)."""
DEFAULT_POSTURE: Final[float] = 1e-3
"""IK posture weight of the other hinges (shoulder, elbow flexion, wrist)."""
IK_ITERATIONS: Final[int] = 100
"""Damped-least-squares iterations (about 4 ms per start)."""
PRE_GRASP_RETREAT: Final[float] = 0.06
"""Offset (m) of the pre-grasp from the reference, away from the object's centre."""
REACH_TOLERANCE: Final[float] = 0.05
"""Largest wrist-to-pre-grasp distance (m) of an accepted pose."""
PENETRATION_TOLERANCE: Final[float] = 0.005
"""Deepest humanoid-object penetration (m) of an accepted pose."""
REACH_CHECK_POINTS: Final[tuple[str, ...]] = (
    "right_wrist", "right_index1", "right_middle1", "right_ring1", "right_pinky1",
)  # fmt: skip
"""Hand joints whose distance to the reference measures how well a reference can be reached
(the wrist and the four knuckles: rigid on the palm, so the hand's position and orientation
without the fingers' pose)."""
REFERENCE_REACH_TOLERANCE: Final[float] = 0.05
"""Largest mean distance (m) of :data:`REACH_CHECK_POINTS` from the reference in the IK
pose for a reference to count as reachable. Synthesised references (the hand alone, from
any side of the object) split into two groups on the library objects: reachable ones at
0.01-0.04 m and ones the arm's joint limits cannot turn the hand to at 0.07-0.13 m
(measured from the cpu preset's standing start, 0.375 m from the object, with the object
unturned)."""
YAW_SEARCH_STEPS: Final[int] = 12
"""Evenly spaced yaws (30 deg apart) of the coarse pass of :func:`minimise_over_yaw`."""
YAW_SEARCH_REFINEMENTS: Final[int] = 2
"""Halvings of the step around the best yaw after the coarse pass (to 7.5 deg)."""


def posture_weight(hinge: str) -> float:
    """The IK posture weight of a hinge (``<joint>_<axis>``) under :data:`POSTURE`."""
    joint, axis = hinge.rsplit("_", 1)
    for key in (hinge, joint, f"spine_{axis}" if joint.startswith("spine") else None):
        if key in POSTURE:
            return POSTURE[key]
    return DEFAULT_POSTURE


class ReachStart:
    """Solves reach-start poses on one MuJoCo model (a scratch ``MjData`` of its own).

    Args:
        model: The ``FullBodyGrasp-v0`` model.
        obstacle_bodies: Body ids the humanoid must not penetrate (the object; bodies it
            does not collide with, as the table, never show up in the contacts).
        humanoid_bodies: Body ids of the humanoid.
        bounds: ``(lo, hi)`` per ``qpos`` entry ``(nq,)`` the pose must stay within besides
            the joint limits (the commandable range); None: the limits only.
    """

    def __init__(
        self,
        model: mujoco.MjModel,
        obstacle_bodies: list[int],
        humanoid_bodies: np.ndarray,
        bounds: tuple[np.ndarray, np.ndarray] | None = None,
    ) -> None:
        self.model = model
        self.data = mujoco.MjData(model)
        hinges = [f"{j}_{a}" for j in REACH_JOINTS for a in "xyz"]
        self.dofs = np.array([model.jnt_dofadr[model.joint(h).id] for h in hinges])
        self.qpos_adr = np.array([model.jnt_qposadr[model.joint(h).id] for h in hinges])
        self.posture = np.array([posture_weight(h) for h in hinges])
        self.lo = np.full(model.nq, -np.inf)
        self.hi = np.full(model.nq, np.inf)
        jnt = model.dof_jntid[self.dofs]
        self.lo[self.qpos_adr], self.hi[self.qpos_adr] = model.jnt_range[jnt].T
        if bounds is not None:
            a = self.qpos_adr
            self.lo[a] = np.maximum(self.lo[a], np.asarray(bounds[0])[a])
            self.hi[a] = np.minimum(self.hi[a], np.asarray(bounds[1])[a])
            if np.any(self.lo[a] > self.hi[a]):
                raise ValueError("reach-start bounds leave a hinge no admissible angle")
        self.point_rows = [HAND_JOINTS.index(p) for p in REACH_POINTS]
        self.check_rows = [HAND_JOINTS.index(p) for p in REACH_CHECK_POINTS]
        self._check_bodies = np.array([model.body(p).id for p in REACH_CHECK_POINTS])
        self._obstacles = np.asarray(obstacle_bodies)
        self._humanoid = np.asarray(humanoid_bodies)
        self._wrist = model.body("right_wrist").id

    def pose(
        self,
        q: np.ndarray,
        reference_points: np.ndarray,
        object_pos: np.ndarray,
        retreat: float = PRE_GRASP_RETREAT,
        check_penetration: bool = True,
    ) -> np.ndarray | None:
        """``q`` with spine and right arm reaching the pre-grasp, or ``None`` if rejected.

        Args:
            q: Full ``qpos`` of the start (humanoid standing, object placed).
            reference_points: World positions of the reference's hand joints, wrist first, in
                :data:`~smplx_assets.humanoid.skeleton.HAND_JOINTS` order (extra rows ignored).
            object_pos: World position of the object's centre.
            retreat: Distance (m) of the pre-grasp from the reference, away from the
                object's centre.
            check_penetration: Reject poses in which the humanoid penetrates an obstacle
                (off for a grasped start, whose fingers are posed and the object moved after).
        """
        refs = np.asarray(reference_points, dtype=float)
        away = refs[0] - np.asarray(object_pos, dtype=float)
        norm = float(np.linalg.norm(away))
        away = away / norm if norm > 1e-9 else np.array([0.0, 0.0, 1.0])
        offset = float(retreat) * away
        out = self._solve(q, refs, offset)
        d = self.data
        if np.linalg.norm(d.xpos[self._wrist] - (refs[0] + offset)) > REACH_TOLERANCE:
            return None
        if check_penetration and self.penetrates(d):
            return None
        return out

    def reach_error(self, q: np.ndarray, reference_points: np.ndarray) -> float:
        """Mean distance (m) of :data:`REACH_CHECK_POINTS` from the reference at the IK pose.

        The IK places the hand at the reference itself (no retreat) from ``q``, within the
        same bounds as :meth:`pose`.

        Args:
            q: Full ``qpos`` of the start.
            reference_points: As for :meth:`pose`.
        """
        refs = np.asarray(reference_points, dtype=float)
        self._solve(q, refs, np.zeros(3))
        x = self.data.xpos[self._check_bodies]
        return float(np.linalg.norm(x - refs[self.check_rows], axis=1).mean())

    def _solve(self, q: np.ndarray, refs: np.ndarray, offset: np.ndarray) -> np.ndarray:
        """IK of :data:`REACH_POINTS` to ``refs + offset``; ``self.data`` holds the pose after."""
        rows = zip(REACH_POINTS, self.point_rows, REACH_POINT_WEIGHTS)
        tasks = [PointTask(name, np.zeros(3), refs[row] + offset, w) for name, row, w in rows]
        out, _ = solve_point_ik(self.model, self.data, q, tasks, self.dofs, self.lo, self.hi,
                                self.posture, None, IK_ITERATIONS)  # fmt: skip
        self.data.qpos[:] = out
        mujoco.mj_fwdPosition(self.model, self.data)
        return out

    def penetrates(self, d: mujoco.MjData) -> bool:
        """Whether a humanoid geom is inside an obstacle body (:func:`bodies_penetrate`)."""
        return bodies_penetrate(self.model, d, self._humanoid, self._obstacles)


def bodies_penetrate(
    model: mujoco.MjModel, data: mujoco.MjData, bodies: np.ndarray, obstacles: np.ndarray
) -> bool:
    """Whether a geom of ``bodies`` is inside one of ``obstacles`` (body ids).

    Inside means deeper than :data:`PENETRATION_TOLERANCE` in ``data``'s contacts; ``data``
    must hold the contacts of its state (after ``mj_fwdPosition`` or a step).
    """
    n = data.ncon
    if n == 0:
        return False
    b = model.geom_bodyid[data.contact.geom[:n]]
    ours = np.isin(b, bodies)
    other = np.isin(b, obstacles)
    pair = (ours[:, 0] & other[:, 1]) | (ours[:, 1] & other[:, 0])
    return bool(np.any(pair & (data.contact.dist[:n] < -PENETRATION_TOLERANCE)))


def minimise_over_yaw(
    error: Callable[[float], float],
    steps: int = YAW_SEARCH_STEPS,
    refinements: int = YAW_SEARCH_REFINEMENTS,
) -> tuple[float, float]:
    """The yaw (rad, in ``[-pi, pi)``) with the smallest ``error(yaw)``, and that error.

    A grid of ``steps`` yaws, then ``refinements`` passes that try the best yaw plus and
    minus half the previous step (``steps + 2 * refinements`` calls). Reach errors over the
    object's yaw are smooth with one or two basins on the library objects (measured at 15
    deg spacing), which this finds to within ``pi / (steps * 2**refinements)``.

    Raises:
        ValueError: ``steps`` < 1 or ``refinements`` < 0.
    """
    if steps < 1 or refinements < 0:
        raise ValueError(f"need steps >= 1 and refinements >= 0, got {steps}, {refinements}")
    step = 2.0 * math.pi / steps
    best_yaw, best = min(((y, error(y)) for y in (-math.pi + step * k for k in range(steps))),
                         key=lambda t: t[1])  # fmt: skip
    for _ in range(refinements):
        step /= 2.0
        for y in (best_yaw - step, best_yaw + step):
            e = error(y)
            if e < best:
                best_yaw, best = y, e
    return float((best_yaw + math.pi) % (2.0 * math.pi) - math.pi), float(best)
