"""Does a grasp hold the object in the air? Three checks of a grasp reference.

Each check uses the synthesis model (:func:`~hoi_envs.grasp.hand_sim.synthesis_model`: the
detached hand on a mocap mount, the object on a free joint) without its table plane, starts
from the hand placed by the reference (:func:`~hoi_envs.grasp.verify.place_hand`) and lets it
settle for :attr:`HoldProtocol.settle_s` under :data:`~hoi_envs.grasp.hand_sim.GRAVITY` with the
object pinned (:func:`~hoi_envs.grasp.hand_sim.step_object_held`), then releases the object:

* :func:`static_check` -- gravity, the mount still, for :data:`STATIC_S`;
* :func:`carry_check` -- the mount carried along :class:`~hoi_envs.grasp.carry.CarryPath`
  (1 m forward, up and sideways at up to 1 m/s and 3 m/s^2, two 90-degree turns about the
  mount's own axes, a rest), simulated in the mount's frame with the loads of the moving
  frame (:func:`~hoi_envs.grasp.carry.moving_frame_loads`: a moved mocap mount drags nothing
  by friction);
* :func:`shake_check` -- as DexGraspNet validates grasps: gravity along each of the six
  axis directions of the *wrist* frame at release (:data:`SHAKE_DIRECTIONS`), the mount
  still, for :data:`SHAKE_DIRECTION_S` each, every direction from a fresh placement.

Each gives a :class:`CheckResult`: ``held`` (the object's position in the wrist frame,
:func:`~hoi_envs.grasp.hand_sim.object_in_wrist`, stayed within
:data:`~hoi_envs.grasp.hand_sim.MAX_SLIP_M` of its value at release throughout), the slip
(the largest such displacement) and the fingertip penetration (:func:`fingertip_depths`).
A check stops once the slip passes ``MAX_SLIP_M`` (the object is lost), so a dropped
object's slip is the first value beyond it.
"""

from __future__ import annotations

import contextlib
import math
import statistics
from collections.abc import Iterator, Sequence
from dataclasses import dataclass, field
from typing import Final

import mujoco
import numpy as np

from hoi_envs.grasp.carry import CarryPath, mount_motion, moving_frame_loads
from hoi_envs.grasp.hand_sim import (
    GRAVITY,
    MAX_SLIP_M,
    GraspSim,
    object_in_wrist,
    step_object_held,
    synthesis_model,
)
from hoi_envs.grasp.reference import GraspReference
from hoi_envs.grasp.synthesis import resolve_object
from hoi_envs.grasp.verify import place_hand
from hoi_envs.util.rotations import quat_to_matrix
from smplx_assets.contact import ContactModel
from smplx_assets.humanoid.body import BodySpec, neutral_body
from smplx_assets.objects.library import ObjectAsset

__all__ = [
    "RELEASE_SETTLE_S",
    "SHAKE_DIRECTIONS",
    "SHAKE_DIRECTION_S",
    "STATIC_S",
    "CarryLoad",
    "CheckResult",
    "HoldProtocol",
    "HoldResult",
    "carry_check",
    "fingertip_depths",
    "hold_checks",
    "hold_reference",
    "in_air",
    "release",
    "shake_check",
    "static_check",
    "summarize",
    "watch",
]

RELEASE_SETTLE_S: Final[float] = 0.25
"""Settling time of the placed hand on the pinned object before release (s)."""

STATIC_S: Final[float] = 5.0
"""Duration of the static hold (s)."""

SHAKE_DIRECTION_S: Final[float] = 1.0
"""Time under each gravity direction of the shake (s)."""

SHAKE_DIRECTIONS: Final[dict[str, tuple[float, float, float]]] = {
    "+x": (1.0, 0.0, 0.0),
    "-x": (-1.0, 0.0, 0.0),
    "+y": (0.0, 1.0, 0.0),
    "-y": (0.0, -1.0, 0.0),
    "+z": (0.0, 0.0, 1.0),
    "-z": (0.0, 0.0, -1.0),
}
"""Gravity directions of the shake in the wrist frame at release (the palm faces ``-y``, the
fingers point along ``-x``), each with the magnitude of :data:`GRAVITY`."""


@dataclass(frozen=True)
class HoldProtocol:
    """Durations of the checks and the carry's path (defaults: the module's constants).

    Attributes:
        settle_s: Settling before release (s).
        static_s: Static hold (s).
        shake_s: Time per shake direction (s).
        carry: The carry's path.
    """

    settle_s: float = RELEASE_SETTLE_S
    static_s: float = STATIC_S
    shake_s: float = SHAKE_DIRECTION_S
    carry: CarryPath = field(default_factory=CarryPath)

    def __post_init__(self) -> None:
        for name in ("settle_s", "static_s", "shake_s"):
            value = getattr(self, name)
            if not (math.isfinite(value) and value >= 0):
                raise ValueError(f"HoldProtocol.{name} must be a finite number >= 0, got {value}")


@dataclass(frozen=True)
class CheckResult:
    """One check's outcome (module docstring).

    Attributes:
        held: The object stayed within ``MAX_SLIP_M`` of its release pose in the wrist frame.
        slip_mm: Largest displacement of the object in the wrist frame (mm).
        penetration_mm: Median fingertip penetration (:func:`fingertip_depths`, mm); NaN when
            no fingertip penetrated the object.
    """

    held: bool
    slip_mm: float
    penetration_mm: float

    def to_dict(self) -> dict:
        """JSON-ready, NaN and infinity as None."""
        return {"held": self.held, "slip_mm": _finite(self.slip_mm),
                "penetration_mm": _finite(self.penetration_mm)}  # fmt: skip


@dataclass(frozen=True)
class HoldResult:
    """The three checks of one reference."""

    object_name: str
    approach: str
    static: CheckResult
    carry: CheckResult
    shake: CheckResult

    def to_dict(self) -> dict:
        """JSON-ready row: object, approach and each check's figures."""
        return {"object": self.object_name, "approach": self.approach,
                **{k: getattr(self, k).to_dict() for k in CHECKS}}  # fmt: skip


CHECKS: Final[tuple[str, ...]] = ("static", "carry", "shake")
"""The checks, in the order of :class:`HoldResult`'s fields."""


def _finite(x: float) -> float | None:
    return float(x) if math.isfinite(x) else None


def fingertip_geoms(sim: GraspSim) -> np.ndarray:
    """The geoms of the five fingertip bodies (the distal segments carrying the tip sites)."""
    tips = sim.model.site_bodyid[sim.tip_sites]
    return np.flatnonzero(np.isin(sim.model.geom_bodyid, tips))


def fingertip_depths(sim: GraspSim, tip_geoms: np.ndarray) -> np.ndarray:
    """Penetration depth (m) of each fingertip geom in the object, for those penetrating it.

    From MuJoCo's current contacts: for each geom of ``tip_geoms`` with a contact against an
    object collision geom with ``dist < 0``, the largest ``-dist`` of those contacts. A
    check's ``penetration_mm`` is the median of these depths over all its frames (physics
    steps) and fingertips, i.e. over the (frame, fingertip) pairs in penetrating contact.
    """
    d = sim.data
    if d.ncon == 0:
        return np.zeros(0)
    g = d.contact.geom
    dist = d.contact.dist
    depths = []
    for tip in tip_geoms:
        hit = ((g[:, 0] == tip) & np.isin(g[:, 1], sim.obj_geoms)) | (
            (g[:, 1] == tip) & np.isin(g[:, 0], sim.obj_geoms)
        )
        hit &= dist < 0
        if hit.any():
            depths.append(-float(dist[hit].min()))
    return np.asarray(depths)


@contextlib.contextmanager
def in_air(sim: GraspSim) -> Iterator[None]:
    """The synthesis table plane off, gravity :data:`GRAVITY`; restored after, loads cleared."""
    m = sim.model
    saved = (int(m.geom_contype[sim.plane_geom]), m.opt.gravity.copy())
    m.geom_contype[sim.plane_geom] = 0
    m.opt.gravity[:] = GRAVITY
    try:
        yield
    finally:
        m.geom_contype[sim.plane_geom] = saved[0]
        m.opt.gravity[:] = saved[1]
        sim.data.xfrc_applied[:] = 0.0


def release(sim: GraspSim, ref: GraspReference, settle_s: float) -> None:
    """Place the hand by ``ref``, settle on the pinned object under gravity; then it is free.

    The state after is the start of every check (module docstring); the object at rest.
    """
    sim.model.opt.gravity[:] = GRAVITY
    place_hand(sim, ref)
    for _ in range(round(settle_s / sim.model.opt.timestep)):
        step_object_held(sim)
    mujoco.mj_forward(sim.model, sim.data)


class CarryLoad:
    """The moving-frame loads of a carry on every massive body of ``sim``.

    The mount's pose in ``sim`` when this is made is the carry's start. Before each step
    :meth:`set_gravity` sets the frame's gravity (which MuJoCo's velocity stage uses); after
    ``mj_step1`` :meth:`set_wrenches` writes the Euler, centrifugal and Coriolis wrenches from
    that stage's positions and velocities
    (:func:`~hoi_envs.grasp.carry.moving_frame_loads`).

    NOTE: the wrenches are explicit (from the state at the step's start), so they are exact
    to first order in the timestep: a free body 15 cm from the mount, at rest in the world,
    ends up to 14 cm off its exact path in the frame over the carry at 1/120 s (4 cm at
    1/480 s). A held body hardly moves in the frame: its Coriolis load is small, and its
    Euler and centrifugal loads are those of its position.

    Args:
        sim: The synthesis model, the hand placed.
        path: The carry.
        gravity: World gravity (default :data:`GRAVITY`).
    """

    def __init__(self, sim: GraspSim, path: CarryPath, gravity: np.ndarray | None = None) -> None:
        m, d = sim.model, sim.data
        self.sim, self.path = sim, path
        self.bodies = np.flatnonzero(m.body_mass > 0)
        self.gravity = np.asarray(GRAVITY if gravity is None else gravity, dtype=float)
        self.mount_pos = d.mocap_pos[sim.mocap].copy()
        self.mount_rot = quat_to_matrix(d.mocap_quat[sim.mocap])
        self.motion = mount_motion(path, 0.0)

    def set_gravity(self, t: float) -> None:
        """The frame's gravity at ``t`` s into the carry (and the motion for the wrenches)."""
        self.motion = mount_motion(self.path, t)
        R = self.mount_rot
        Q = R @ self.motion.rotation @ R.T
        self.sim.model.opt.gravity[:] = Q.T @ (self.gravity - self.motion.acceleration)

    def set_wrenches(self) -> None:
        """Write the wrenches of the current positions and velocities to ``xfrc_applied``."""
        m, d, b = self.sim.model, self.sim.data, self.bodies
        R = d.ximat[b].reshape(-1, 3, 3)
        inertia = R @ (m.body_inertia[b][:, :, None] * R.transpose(0, 2, 1))
        cvel = d.cvel[b]
        # NOTE: cvel is the spatial velocity at the subtree centre of mass of each body's
        # root; the linear velocity at the body's own centre of mass adds w x (c - root).
        lin = cvel[:, 3:] + np.cross(cvel[:, :3], d.xipos[b] - d.subtree_com[m.body_rootid[b]])
        _, wrench = moving_frame_loads(self.motion, self.mount_pos, self.mount_rot,
                                       self.gravity, m.body_mass[b], d.xipos[b], inertia,
                                       cvel[:, :3], lin)  # fmt: skip
        d.xfrc_applied[b] = wrench


def watch(
    sim: GraspSim, duration_s: float, carry: CarryLoad | None = None
) -> tuple[float, list[float]]:
    """Step for ``duration_s`` from the current state; the largest slip (m) and tip depths.

    The slip is the largest displacement of :func:`object_in_wrist` from its current value;
    stepping stops once it passes :data:`MAX_SLIP_M`. ``carry`` adds a carry's loads, its
    time taken at each step's midpoint. Returns the slip and the depths of
    :func:`fingertip_depths` of every step, in m.
    """
    m, d = sim.model, sim.data
    dt = m.opt.timestep
    tips = fingertip_geoms(sim)
    mujoco.mj_forward(m, d)
    rel0 = object_in_wrist(sim)
    slip, depths = 0.0, []
    for i in range(round(duration_s / dt)):
        if carry is not None:
            carry.set_gravity((i + 0.5) * dt)
        mujoco.mj_step1(m, d)
        rel = object_in_wrist(sim)
        moved = float(np.linalg.norm(rel - rel0))
        slip = max(slip, moved) if math.isfinite(moved) else math.inf
        depths.extend(fingertip_depths(sim, tips).tolist())
        if slip > MAX_SLIP_M:
            break
        if carry is not None:
            carry.set_wrenches()
        mujoco.mj_step2(m, d)
    return slip, depths


def _result(slip: float, depths: list[float]) -> CheckResult:
    pen = 1e3 * statistics.median(depths) if depths else math.nan
    return CheckResult(held=slip <= MAX_SLIP_M, slip_mm=1e3 * slip, penetration_mm=pen)


def static_check(
    sim: GraspSim, ref: GraspReference, protocol: HoldProtocol | None = None
) -> CheckResult:
    """Hold in the air with the mount still for ``protocol.static_s`` (module docstring)."""
    protocol = protocol or HoldProtocol()
    with in_air(sim):
        release(sim, ref, protocol.settle_s)
        return _result(*watch(sim, protocol.static_s))


def carry_check(
    sim: GraspSim, ref: GraspReference, protocol: HoldProtocol | None = None
) -> CheckResult:
    """The mount carried along ``protocol.carry`` (module docstring)."""
    protocol = protocol or HoldProtocol()
    with in_air(sim):
        release(sim, ref, protocol.settle_s)
        carry = CarryLoad(sim, protocol.carry)
        return _result(*watch(sim, protocol.carry.duration, carry))


def shake_check(
    sim: GraspSim, ref: GraspReference, protocol: HoldProtocol | None = None
) -> CheckResult:
    """Gravity along each of :data:`SHAKE_DIRECTIONS` of the wrist frame (module docstring).

    Held when every direction held; the slip is the largest, the penetration the median over
    the frames of all directions.
    """
    protocol = protocol or HoldProtocol()
    g = float(np.linalg.norm(GRAVITY))
    slip, depths = 0.0, []
    with in_air(sim):
        for direction in SHAKE_DIRECTIONS.values():
            release(sim, ref, protocol.settle_s)
            R_w = sim.data.xmat[sim.hand_bodies[0]].reshape(3, 3)
            sim.model.opt.gravity[:] = g * (R_w @ np.asarray(direction))
            s, dd = watch(sim, protocol.shake_s)
            slip, depths = max(slip, s), depths + dd
    return _result(slip, depths)


def hold_reference(
    sim: GraspSim, ref: GraspReference, protocol: HoldProtocol | None = None
) -> HoldResult:
    """The three checks of one reference."""
    return HoldResult(
        object_name=ref.object_name,
        approach=ref.approach,
        static=static_check(sim, ref, protocol),
        carry=carry_check(sim, ref, protocol),
        shake=shake_check(sim, ref, protocol),
    )


def hold_checks(
    obj: ObjectAsset | str,
    refs: Sequence[GraspReference],
    contact: ContactModel | str | None = None,
    body: BodySpec | None = None,
    protocol: HoldProtocol | None = None,
) -> list[HoldResult]:
    """The three checks of each reference of ``obj`` (module docstring), in order.

    Args:
        obj: The object, or its library name.
        refs: Its references.
        contact: Contact model or its name (default: the default contact model).
        body: Body shape (default: the neutral body).
        protocol: Durations and the carry's path (default: the module's constants).

    Raises:
        ValueError: A reference belongs to another object (names both).
        ContactModelError: An unknown contact model name.
    """
    asset = resolve_object(obj)
    for ref in refs:
        if ref.object_name != asset.name:
            raise ValueError(
                f"reference for object {ref.object_name!r} given to the hold checks of "
                f"object {asset.name!r}"
            )
    sim = synthesis_model(asset, body or neutral_body(), contact)
    return [hold_reference(sim, ref, protocol) for ref in refs]


def summarize(results: Sequence[HoldResult]) -> dict:
    """Shares of references held per check, the median penetration, and one row each.

    Returns:
        ``n_references``; ``static_share``, ``carry_share``, ``shake_share`` (held / all
        references; None without references); ``median_penetration_mm``: the median of the
        checks' ``penetration_mm`` over all three checks of all references, those without
        fingertip penetration left out (None if none has one); ``rows``: each result's
        :meth:`HoldResult.to_dict`.
    """
    n = len(results)
    out: dict = {"n_references": n}
    for check in CHECKS:
        held = sum(getattr(r, check).held for r in results)
        out[f"{check}_share"] = held / n if n else None
    pens = [getattr(r, c).penetration_mm for r in results for c in CHECKS]
    pens = [p for p in pens if math.isfinite(p)]
    out["median_penetration_mm"] = statistics.median(pens) if pens else None
    out["rows"] = [r.to_dict() for r in results]
    return out
