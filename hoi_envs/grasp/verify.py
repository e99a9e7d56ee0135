"""Does a grasp reference lift a free object? Two checks with the object resting on a table.

The synthesiser (:mod:`hoi_envs.grasp.synthesis`) closes the fingers on a pinned object and
tests the hold in the air. In ``FullBodyGrasp-v0`` the object rests free on the table, so
a reference is only useful there if the hand can lift it from that state. Both checks below
use the synthesis model (:func:`~hoi_envs.grasp.hand_sim.synthesis_model`: the detached
hand on a mocap mount) with its table plane colliding with the object as well as the hand,
gravity on, and the object at its initial upright pose on that table:

* :func:`replay_lift` -- the hand placed by the reference (wrist pose relative to the
  object, hinges and PD targets at the reference angles, fingertips inside the object as
  the reference stores them); after :data:`SETTLE_S` the mount rises :data:`LIFT_M` over
  :data:`LIFT_S` and holds still for :data:`HOLD_S`. This is the situation of a grasped
  start (:mod:`hoi_envs.envs.grasped_start`).
* :func:`close_lift` -- the hand in the pre-shape of the reference's grip
  (:mod:`hoi_envs.grasp.grips`, named in ``reference.approach``; the power grip's for
  references from elsewhere), its mount backed off
  :data:`~hoi_envs.grasp.candidate.APPROACH_START_M` along the palm normal, approaches the
  reference pose at :data:`~hoi_envs.grasp.candidate.APPROACH_SPEED`, ramps the finger
  targets from the pre-shape to the reference's hinges (:func:`close_to`) with the object
  free, then the same lift. This is what a policy approaching the object has to achieve.

A check passes (``held``) when the object rose at least ``LIFT_M - MAX_SLIP_M`` and never
moved more than :data:`~hoi_envs.grasp.hand_sim.MAX_SLIP_M` in the wrist frame during the
lift and hold. The still mount is an upper bound on what an arm achieves.

Command line (prints one row per reference; ``--json`` also writes them)::

    python -m hoi_envs.grasp verify OBJECT [--references FILE.npz] [--json OUT.json]
"""

from __future__ import annotations

import contextlib
from collections.abc import Callable, Iterator
from dataclasses import asdict, dataclass
from typing import Final

import mujoco
import numpy as np

from hoi_envs.grasp.candidate import APPROACH_SPEED, APPROACH_START_M
from hoi_envs.grasp.grips import Grip, grip_for
from hoi_envs.grasp.hand_sim import (
    CLOSE_S,
    GRAVITY,
    MAX_SLIP_M,
    SETTLE_S,
    GraspSim,
    contact_bodies,
    object_in_wrist,
    synthesis_model,
)
from hoi_envs.grasp.reference import GraspReference
from hoi_envs.util.rotations import matrix_to_quat, quat_to_matrix
from smplx_assets.contact import ContactModel
from smplx_assets.humanoid.body import BodySpec, neutral_body
from smplx_assets.humanoid.mjcf import BITS
from smplx_assets.objects.library import ObjectAsset

__all__ = [
    "HOLD_S",
    "LIFT_M",
    "LIFT_S",
    "LiftResult",
    "ReferenceCheck",
    "approach_preshaped",
    "close_lift",
    "close_to",
    "lift",
    "place_hand",
    "real_table",
    "replay_lift",
    "verify_references",
]

LIFT_M: Final[float] = 0.10
"""Height (m) a check lifts the object by relative to the table (:func:`lift`)."""
LIFT_S: Final[float] = 1.0
"""Duration (s) of the rise: 10 cm/s, the speed of the scripted lift in ``FullBodyGrasp-v0``
(:data:`hoi_agents.hierarchical.scripted.LIFT_HEIGHT` over ``LIFT_S`` there)."""
HOLD_S: Final[float] = 0.5
"""Still hold (s) after the rise: the paper's grasp success window."""

Step = Callable[[mujoco.MjModel, mujoco.MjData], None]


@dataclass(frozen=True)
class LiftResult:
    """One check's outcome.

    Attributes:
        push: How far (m) the object moved before the lift (settling, approach and closing).
        rise: Height (m) the object gained from the start of the lift to the end of the hold.
        slip: Largest displacement (m) of the object in the wrist frame during lift and hold.
        contacts: Hand bodies touching the object when the lift starts.
    """

    push: float
    rise: float
    slip: float
    contacts: int

    @property
    def held(self) -> bool:
        """The object came up with the hand and stayed in it."""
        return self.slip <= MAX_SLIP_M and self.rise >= LIFT_M - MAX_SLIP_M


@dataclass(frozen=True)
class ReferenceCheck:
    """Both checks of one reference."""

    approach: str
    grip: str
    replay: LiftResult
    close: LiftResult

    def to_dict(self) -> dict:
        """JSON-ready: the fields, each check with its ``held``."""
        out: dict = {"approach": self.approach, "grip": self.grip}
        for name in ("replay", "close"):
            res = getattr(self, name)
            out[name] = {**asdict(res), "held": res.held}
        return out


@contextlib.contextmanager
def real_table(sim: GraspSim) -> Iterator[None]:
    """The synthesis table plane collides with the object too, gravity on; restored after.

    NOTE: MuJoCo's broad phase also filters by each body's OR of its geoms' bits, computed
    at compile time; the plane belongs to the world body, so ``body_contype[0]`` is widened
    too (changing only the geom's bits leaves the object falling through the plane).
    """
    m = sim.model
    saved = (int(m.geom_contype[sim.plane_geom]), int(m.body_contype[0]), m.opt.gravity.copy())
    bits = BITS.object | BITS.table  # the hand's and the object's conaffinity bits
    m.geom_contype[sim.plane_geom] = bits
    m.body_contype[0] = saved[1] | bits
    m.opt.gravity[:] = GRAVITY
    try:
        yield
    finally:
        m.geom_contype[sim.plane_geom], m.body_contype[0] = saved[0], saved[1]
        m.opt.gravity[:] = saved[2]


def _wrist_in_mount(sim: GraspSim, hand_qpos: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """The wrist body's position and rotation in the mount frame at these hinge angles."""
    m, d = sim.model, sim.data
    mujoco.mj_resetData(m, d)
    d.qpos[sim.act_qpos] = hand_qpos
    d.mocap_pos[sim.mocap] = 0.0
    d.mocap_quat[sim.mocap] = (1.0, 0.0, 0.0, 0.0)
    mujoco.mj_kinematics(m, d)
    w = sim.hand_bodies[0]
    return d.xpos[w].copy(), d.xmat[w].reshape(3, 3).copy()


def place_hand(sim: GraspSim, ref: GraspReference) -> None:
    """Fresh state: the object at its initial pose, the hand placed by ``ref``, at rest.

    The mount is put where the wrist lands at the reference's wrist pose relative to the
    object, with the hinges and PD targets at ``ref.hand_qpos``.
    """
    m, d = sim.model, sim.data
    p_mw, R_mw = _wrist_in_mount(sim, ref.hand_qpos)
    p_o, R_o = sim.obj_qpos0[:3], quat_to_matrix(sim.obj_qpos0[3:])
    R_w = R_o @ ref.wrist_rot_obj
    p_w = p_o + R_o @ ref.wrist_pos_obj
    R_m = R_w @ R_mw.T
    mujoco.mj_resetData(m, d)
    d.qpos[sim.act_qpos] = ref.hand_qpos
    d.ctrl[:] = ref.hand_qpos
    d.mocap_pos[sim.mocap] = p_w - R_m @ p_mw
    d.mocap_quat[sim.mocap] = matrix_to_quat(R_m)
    mujoco.mj_forward(m, d)


def lift(sim: GraspSim, step: Step = mujoco.mj_step, hold_s: float = HOLD_S) -> tuple[float, float]:
    """Lift the object by :data:`LIFT_M` over :data:`LIFT_S` relative to the table, then hold.

    The hand stays still and the table plane is lowered instead: the mount is a mocap body,
    and MuJoCo gives a mocap body no velocity, so contact friction with a moved mount brakes
    the object instead of carrying it (measured: the object stayed behind a mount moved by
    10 cm at 10 cm/s up, down or sideways, with the hand holding it statically). At constant
    speed the two lifts are the same motion in frames moving with the hand or the table.

    Args:
        sim: The synthesis model, in the state to lift from (its table plane colliding).
        step: The physics step (``mujoco.mj_step``; tests pass a kinematic one, a driven
            hand one that also sets the PD targets).
        hold_s: Hold after the lift (s).

    Returns:
        ``(rise, slip)``: the object's height gain over the table (m) and its largest
        displacement in the wrist frame (m).
    """
    m, d = sim.model, sim.data
    dt = m.opt.timestep
    mujoco.mj_forward(m, d)
    plane_z0 = float(m.geom_pos[sim.plane_geom, 2])
    z0 = float(d.xpos[sim.obj_body][2])
    rel0 = object_in_wrist(sim)
    n_lift, n_hold = max(1, round(LIFT_S / dt)), round(hold_s / dt)
    slip = 0.0
    try:
        for i in range(n_lift + n_hold):
            m.geom_pos[sim.plane_geom, 2] = plane_z0 - LIFT_M * min(1.0, (i + 1) / n_lift)
            step(m, d)
            mujoco.mj_kinematics(m, d)
            slip = max(slip, float(np.linalg.norm(object_in_wrist(sim) - rel0)))
        lowered = plane_z0 - float(m.geom_pos[sim.plane_geom, 2])
        rise = float(d.xpos[sim.obj_body][2]) - z0 + lowered
    finally:
        m.geom_pos[sim.plane_geom, 2] = plane_z0
    return rise, slip


def replay_lift(sim: GraspSim, ref: GraspReference) -> LiftResult:
    """The reference replayed on the free object resting on the table, then lifted."""
    m, d = sim.model, sim.data
    with real_table(sim):
        place_hand(sim, ref)
        p0 = d.xpos[sim.obj_body].copy()
        for _ in range(round(SETTLE_S / m.opt.timestep)):
            mujoco.mj_step(m, d)
        push = float(np.linalg.norm(d.xpos[sim.obj_body] - p0))
        contacts = int(contact_bodies(sim).sum())
        rise, slip = lift(sim)
    return LiftResult(push=push, rise=rise, slip=slip, contacts=contacts)


def close_to(sim: GraspSim, start: np.ndarray, goal: np.ndarray) -> None:
    """Ramp the PD targets from ``start`` to ``goal`` over ``CLOSE_S``, then ``SETTLE_S``.

    The object moves freely. This is how ``FullBodyGrasp-v0``'s finger blend closes the hand
    (targets from the open hand towards the reference's hinges), not the synthesiser's
    stop-on-touch closing (:func:`~hoi_envs.grasp.hand_sim.close_fingers`), whose first
    touching finger presses on alone: from the same pre-shapes it formed no grasp of the
    free sphere or procedural mug (0 of 6 each; the ramp: 2 and 1 of 6).
    """
    m, d = sim.model, sim.data
    dt = m.opt.timestep
    lo, hi = m.actuator_ctrlrange[:, 0], m.actuator_ctrlrange[:, 1]
    n = max(1, round(CLOSE_S / dt))
    for k in range(n + round(SETTLE_S / dt)):
        d.ctrl[:] = np.clip(start + min(1.0, (k + 1) / n) * (goal - start), lo, hi)
        mujoco.mj_step(m, d)


def approach_preshaped(sim: GraspSim, ref: GraspReference, grip: Grip) -> np.ndarray:
    """Fresh state with the hand in ``grip``'s pre-shape, moved in to ``ref``'s wrist pose.

    The mount starts :data:`~hoi_envs.grasp.candidate.APPROACH_START_M` back along the palm
    normal and approaches at :data:`~hoi_envs.grasp.candidate.APPROACH_SPEED`; the wrist
    hinges keep the reference's angles.

    Returns:
        The pre-shape's PD targets (where a closing starts from).
    """
    m, d = sim.model, sim.data
    place_hand(sim, ref)
    R_m = quat_to_matrix(d.mocap_quat[sim.mocap])
    away = R_m[:, 1]  # object centre -> palm: the palm normal (mount -y) faces the object
    target = d.mocap_pos[sim.mocap].copy()
    open_ctrl = ref.hand_qpos.copy()
    open_ctrl[3:] = grip.open_ctrl[3:]  # the wrist hinges keep the reference's angles
    d.qpos[sim.act_qpos] = open_ctrl
    d.ctrl[:] = open_ctrl
    d.mocap_pos[sim.mocap] = target + APPROACH_START_M * away
    mujoco.mj_forward(m, d)
    n = max(1, round(APPROACH_START_M / (APPROACH_SPEED * m.opt.timestep)))
    for k in range(n):
        d.mocap_pos[sim.mocap] = target + APPROACH_START_M * (1.0 - (k + 1) / n) * away
        mujoco.mj_step(m, d)
    return open_ctrl


def close_lift(sim: GraspSim, ref: GraspReference, grip: Grip | None = None) -> LiftResult:
    """Approach in the grip's pre-shape, close on the free object, then lift (module doc)."""
    grip = grip or grip_for(sim.grips, ref.approach)
    with real_table(sim):
        p0 = sim.obj_qpos0[:3].copy()
        open_ctrl = approach_preshaped(sim, ref, grip)
        close_to(sim, open_ctrl, ref.hand_qpos)
        push = float(np.linalg.norm(sim.data.xpos[sim.obj_body] - p0))
        contacts = int(contact_bodies(sim).sum())
        rise, slip = lift(sim)
    return LiftResult(push=push, rise=rise, slip=slip, contacts=contacts)


def verify_references(
    obj: ObjectAsset,
    refs: list[GraspReference],
    body: BodySpec | None = None,
    contact: ContactModel | str | None = None,
) -> list[ReferenceCheck]:
    """Both checks for each reference of ``obj`` (module docstring), in order.

    Raises:
        ValueError: A reference belongs to another object (names both).
    """
    for ref in refs:
        if ref.object_name != obj.name:
            raise ValueError(
                f"reference for object {ref.object_name!r} given to verify object {obj.name!r}"
            )
    sim = synthesis_model(obj, body or neutral_body(), contact)
    out = []
    for ref in refs:
        grip = grip_for(sim.grips, ref.approach)
        out.append(ReferenceCheck(approach=ref.approach, grip=grip.name,
                                  replay=replay_lift(sim, ref),
                                  close=close_lift(sim, ref, grip)))  # fmt: skip
    return out
