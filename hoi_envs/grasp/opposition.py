"""Thumb opposition on the hand's kinematics: finger pads, their normals, and thumb solves.

Frames: everything is in the wrist frame (canonical axes: the fingers point ``-x``, the palm
faces ``-y``, the thumb lies towards ``+z``), at hinge angles given in hand actuator order.

**Pad normal.** A distal phalanx is a capsule from its joint to its fingertip site, round
all the way, so the pad is defined by the kinematics: the pad is the side of the phalanx
that the finger's flexion hinges move forward. For the fingers (flexion about ``+z``) and the
thumb (flexion about ``+x`` and ``+z`` together) that side faces ``-y``, the palm's way, in
the flat hand. :func:`pad_normal_local` is canonical ``-y`` made orthogonal to the segment
axis (joint -> fingertip site), fixed in the distal body's frame; its world direction follows
the segment. The pad point is the fingertip site.

**Side normal.** The lateral grip presses the thumb pad on the radial side of the index's
middle phalanx: the side facing the thumb (``+z``) in the flat hand, at the middle of that
segment, on the capsule's surface (:meth:`HandKinematics.side`).

**Opposition** (:func:`opposition_cosine`): the cosine between the thumb pad normal and the
target normal (the normalised mean of the finger pads' normals, or the side normal); -1 is
pad facing pad. :func:`solve_opposition` puts the thumb tip a given gap from the target
point (on it for a zero gap) with the thumb pad facing the target and, if asked, a given
direction; :func:`solve_opening` opens such a pose to an aperture with the pads still facing
each other across the gap; :func:`reach_tip` is the plain kinematic reach of the thumb tip to
one fingertip. Every solve keeps the thumb tip in front of the palm
(:attr:`HandKinematics.palm_limit_y`), on the side the finger pads close towards.
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field
from typing import Final, Literal

import mujoco
import numpy as np
from scipy.optimize import minimize

from smplx_assets.humanoid.mjcf import actuator_names
from smplx_assets.humanoid.skeleton import FINGERTIPS

FINGERS: Final[tuple[str, ...]] = ("thumb", "index", "middle", "ring", "pinky")
"""Digit names, as in the SMPL-X joint names ``right_<finger><1-3>``."""

PAD_DIRECTION: Final[tuple[float, float, float]] = (0.0, -1.0, 0.0)
"""Canonical direction of every pad in the flat hand (the palm's normal): the way the
flexion hinges move the fingertips (module docstring)."""

OPPOSITION_WEIGHT: Final[float] = 1e-2
"""Weight (m^2) of each opposition term such as ``(1 + cos)^2`` against the squared distance
error in the solves: ``cos = -0.9`` costs as much as 1 cm of distance error (on the neutral
hand the lateral solve puts the thumb tip 0.2 mm from the index's side at ``cos = -0.995``)."""

REGULARISATION: Final[float] = 1e-5
"""Weight (m^2 / rad^2) of ``|x|^2`` (the solved hinge angles) in :func:`solve_opposition`:
picks the least-bent of equally good poses (1 rad costs as much as 3 mm of distance)."""

PALM_WEIGHT: Final[float] = 10.0
"""Weight of the squared depth (m^2) by which the thumb tip lies behind
:attr:`HandKinematics.palm_limit_y`: a hard wall in practice (1 mm costs as much as 3 mm of
tip distance)."""

OPEN_WEIGHT: Final[float] = 1e-3
"""Weight (m^2 / rad^2) keeping a pre-shape near its closed pose (:func:`solve_opening`)."""

SEED: Final[int] = 0
RESTARTS: Final[int] = 20
"""Seeded random restarts of :func:`solve_opposition` and :func:`reach_tip`."""

Surface = Literal["pad", "side"]


@dataclass(frozen=True)
class Opposition:
    """What the thumb pad meets in a grip.

    Attributes:
        fingers: Fingers whose pads (``surface="pad"``; the target point is the mean of their
            fingertip sites) or whose middle phalanx's radial side (``"side"``, one finger)
            the thumb opposes.
        surface: ``"pad"`` or ``"side"``.
    """

    fingers: tuple[str, ...]
    surface: Surface = "pad"

    def __post_init__(self) -> None:
        bad = [f for f in self.fingers if f not in FINGERS[1:]]
        if not self.fingers or bad:
            raise ValueError(f"opposed fingers must be some of {FINGERS[1:]}, got {self.fingers}")
        if self.surface not in ("pad", "side"):
            raise ValueError(f"surface must be 'pad' or 'side', got {self.surface!r}")
        if self.surface == "side" and len(self.fingers) != 1:
            raise ValueError(f"a side opposition names one finger, got {self.fingers}")


def pad_normal_local(model: mujoco.MjModel, tip_site: int) -> np.ndarray:
    """(3,) unit pad normal in the distal body's frame: :data:`PAD_DIRECTION` off the axis."""
    axis = model.site_pos[tip_site] / np.linalg.norm(model.site_pos[tip_site])
    n = np.asarray(PAD_DIRECTION) - np.dot(PAD_DIRECTION, axis) * axis
    return n / np.linalg.norm(n)


@dataclass
class HandKinematics:
    """Forward kinematics of the hand's fingertips, pads and sides in the wrist frame.

    Attributes:
        model: A model with the hand (actuators in hand actuator order).
        act_qpos: (nu,) qpos address per hand actuator.
        wrist: Body id of ``right_wrist``.
        tip_sites: Site ids of :data:`~smplx_assets.humanoid.skeleton.FINGERTIPS`, in order.
    """

    model: mujoco.MjModel
    act_qpos: np.ndarray
    wrist: int
    tip_sites: np.ndarray
    data: mujoco.MjData = field(init=False)
    columns: dict[str, int] = field(init=False)
    palm_limit_y: float = field(init=False)

    def __post_init__(self) -> None:
        self.data = mujoco.MjData(self.model)
        self.columns = {n: i for i, n in enumerate(actuator_names("hand"))}
        m = self.model
        palm = [
            g
            for g in range(m.ngeom)
            if m.geom_bodyid[g] == self.wrist and m.geom_type[g] == mujoco.mjtGeom.mjGEOM_BOX
        ]
        if len(palm) != 1:
            raise ValueError(f"expected one box geom (the palm) on the wrist body, got {palm}")
        thumb = mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_GEOM, "right_thumb3_geom0")
        face = m.geom_pos[palm[0], 1] - m.geom_size[palm[0], 1]
        self.palm_limit_y = float(face - m.geom_size[thumb, 0])
        """Wrist-frame ``y`` the thumb tip stays below (in front of the palm face by the
        distal thumb's radius): the thumb on the palm side, never across the palm's plane."""

    def _site(self, finger: str) -> int:
        return int(self.tip_sites[FINGERTIPS.index(f"right_{finger}_tip")])

    def _body(self, name: str) -> int:
        return mujoco.mj_name2id(self.model, mujoco.mjtObj.mjOBJ_BODY, name)

    def _to_wrist(self, p: np.ndarray) -> np.ndarray:
        d = self.data
        return d.xmat[self.wrist].reshape(3, 3).T @ (p - d.xpos[self.wrist])

    def _dir_to_wrist(self, v: np.ndarray) -> np.ndarray:
        return self.data.xmat[self.wrist].reshape(3, 3).T @ v

    def set(self, ctrl: np.ndarray) -> None:
        """Pose the hand: the model's ``qpos0`` with the hand hinges at ``ctrl``."""
        self.data.qpos[:] = self.model.qpos0
        self.data.qpos[self.act_qpos] = ctrl
        mujoco.mj_kinematics(self.model, self.data)

    def tip(self, finger: str) -> np.ndarray:
        """(3,) fingertip site of ``finger`` (wrist frame, at the last :meth:`set`)."""
        return self._to_wrist(self.data.site_xpos[self._site(finger)])

    def pad_normal(self, finger: str) -> np.ndarray:
        """(3,) unit pad normal of ``finger``'s distal phalanx (module docstring)."""
        site = self._site(finger)
        R = self.data.xmat[self.model.site_bodyid[site]].reshape(3, 3)
        return self._dir_to_wrist(R @ pad_normal_local(self.model, site))

    def side(self, finger: str) -> tuple[np.ndarray, np.ndarray]:
        """Point and unit normal of the radial side (``+z``) of ``finger``'s middle phalanx."""
        m, d = self.model, self.data
        body, child = self._body(f"right_{finger}2"), self._body(f"right_{finger}3")
        geom = mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_GEOM, f"right_{finger}2_geom0")
        R = d.xmat[body].reshape(3, 3)
        local = m.body_pos[child] / 2 + np.array([0.0, 0.0, m.geom_size[geom, 0]])
        return self._to_wrist(d.xpos[body] + R @ local), self._dir_to_wrist(R[:, 2])

    def target(self, opp: Opposition) -> tuple[np.ndarray, np.ndarray]:
        """Point and unit normal that the thumb pad meets in ``opp`` (at the last :meth:`set`)."""
        if opp.surface == "side":
            return self.side(opp.fingers[0])
        point = np.mean([self.tip(f) for f in opp.fingers], axis=0)
        normal = np.sum([self.pad_normal(f) for f in opp.fingers], axis=0)
        return point, normal / np.linalg.norm(normal)

    def hinges(self, names: Sequence[str]) -> list[int]:
        """Actuator columns of hinge names such as ``right_index1_z``."""
        return [self.columns[n] for n in names]

    def thumb_hinges(self) -> list[int]:
        """The 9 thumb hinge columns."""
        return [i for n, i in self.columns.items() if n.startswith("right_thumb")]


def opposition_cosine(kin: HandKinematics, ctrl: np.ndarray, opp: Opposition) -> float:
    """Cosine between the thumb pad normal and ``opp``'s target normal at ``ctrl``."""
    kin.set(ctrl)
    return float(kin.pad_normal("thumb") @ kin.target(opp)[1])


def _bounds(kin: HandKinematics, cols: Sequence[int]) -> tuple[np.ndarray, np.ndarray]:
    rng = kin.model.actuator_ctrlrange[list(cols)]
    return rng[:, 0], rng[:, 1]


def _best_of_restarts(cost, lo: np.ndarray, hi: np.ndarray, starts: Sequence[np.ndarray]):
    best = None
    for x0 in starts:
        r = minimize(cost, x0, bounds=list(zip(lo, hi)), method="L-BFGS-B")
        if best is None or r.fun < best.fun:
            best = r
    assert best is not None
    return best.x


def _palm_term(kin: HandKinematics, tip: np.ndarray) -> float:
    """Squared depth of the thumb tip behind :attr:`HandKinematics.palm_limit_y`."""
    return max(0.0, float(tip[1]) - kin.palm_limit_y) ** 2


def _facing_term(n_thumb: np.ndarray, facing: np.ndarray | None) -> float:
    return 0.0 if facing is None else float((1.0 - n_thumb @ facing) ** 2)


def solve_opposition(
    kin: HandKinematics,
    opp: Opposition,
    base: np.ndarray,
    free: Sequence[int],
    gap: float = 0.0,
    facing: Sequence[float] | None = None,
) -> np.ndarray:
    """Closing pose: the thumb tip ``gap`` from ``opp``'s point, the thumb pad facing it.

    Minimises, over the thumb's 9 hinges and the ``free`` columns within the hinge ranges,
    from :data:`RESTARTS` seeded random starts::

        (|point - tip| - gap)^2 + PALM_WEIGHT max(0, tip_y - palm_limit_y)^2
          + OPPOSITION_WEIGHT [(1 + n_thumb . n)^2 + (1 - n_thumb . u)^2 + (1 - n_thumb . f)^2]
          + REGULARISATION |x|^2

    with ``n`` the target normal, ``u`` the unit vector from the thumb tip to the point
    (its term only for ``gap > 0``) and ``f`` the unit ``facing`` (its term only if given).

    Args:
        kin: The hand's kinematics.
        opp: What the thumb opposes.
        base: (nu,) hinge angles of everything not solved for.
        free: Further actuator columns solved for (e.g. the index's flexions).
        gap: Distance between the thumb tip and the target point (m): 0 puts tip on tip.
        facing: Direction (wrist frame) the thumb pad should face, or None.

    Returns:
        (nu,) ``base`` with the solved hinges.
    """
    cols = kin.thumb_hinges() + list(free)
    lo, hi = _bounds(kin, cols)
    f = None if facing is None else np.asarray(facing, dtype=float) / np.linalg.norm(facing)

    def cost(x: np.ndarray) -> float:
        q = base.copy()
        q[cols] = x
        kin.set(q)
        point, normal = kin.target(opp)
        tip, n_thumb = kin.tip("thumb"), kin.pad_normal("thumb")
        dist = float(np.linalg.norm(point - tip))
        opposed = (1.0 + n_thumb @ normal) ** 2 + _facing_term(n_thumb, f)
        if gap > 0:
            opposed += (1.0 - n_thumb @ (point - tip) / max(dist, 1e-9)) ** 2
        return float(
            (dist - gap) ** 2
            + PALM_WEIGHT * _palm_term(kin, tip)
            + OPPOSITION_WEIGHT * opposed
            + REGULARISATION * np.sum(x**2)
        )

    rng = np.random.default_rng(SEED)
    x = _best_of_restarts(cost, lo, hi, [rng.uniform(lo, hi) for _ in range(RESTARTS)])
    out = base.copy()
    out[cols] = x
    return out


def solve_opening(
    kin: HandKinematics,
    opp: Opposition,
    closed: np.ndarray,
    free: Sequence[int],
    aperture: float,
    facing: Sequence[float] | None = None,
) -> np.ndarray:
    """Pre-shape: ``closed`` opened to ``aperture`` about the same midpoint, pads facing.

    From ``closed``, the thumb's hinges and the ``free`` columns minimise::

        |mid - mid_closed|^2 + (|point - tip| - aperture)^2 + PALM_WEIGHT (palm term)
          + OPPOSITION_WEIGHT [(1 - n_thumb . u)^2 + (1 + n . u)^2 + (1 - n_thumb . f)^2]
          + OPEN_WEIGHT |x - x_closed|^2

    (``mid`` the midpoint of the thumb tip and the target point, its term only with ``free``
    columns: with the fingers fixed the thumb alone opens; the pads face each other across
    the gap; ``f`` the unit ``facing``, its term only if given).

    Returns:
        (nu,) ``closed`` with the opened hinges.
    """
    cols = kin.thumb_hinges() + list(free)
    lo, hi = _bounds(kin, cols)
    f = None if facing is None else np.asarray(facing, dtype=float) / np.linalg.norm(facing)
    kin.set(closed)
    middle = (kin.tip("thumb") + kin.target(opp)[0]) / 2
    shift = 1.0 if len(free) else 0.0  # a fixed target: the thumb alone opens
    x0 = closed[cols]

    def cost(x: np.ndarray) -> float:
        q = closed.copy()
        q[cols] = x
        kin.set(q)
        point, normal = kin.target(opp)
        tip, n_thumb = kin.tip("thumb"), kin.pad_normal("thumb")
        dist = float(np.linalg.norm(point - tip))
        u = (point - tip) / max(dist, 1e-9)
        opposed = (1.0 - n_thumb @ u) ** 2 + (1.0 + normal @ u) ** 2 + _facing_term(n_thumb, f)
        return float(
            shift * np.sum(((tip + point) / 2 - middle) ** 2)
            + (dist - aperture) ** 2
            + PALM_WEIGHT * _palm_term(kin, tip)
            + OPPOSITION_WEIGHT * opposed
            + OPEN_WEIGHT * np.sum((x - x0) ** 2)
        )

    out = closed.copy()
    out[cols] = minimize(cost, x0, bounds=list(zip(lo, hi)), method="L-BFGS-B").x
    return out


def reach_tip(kin: HandKinematics, finger: str, base: np.ndarray) -> tuple[np.ndarray, float]:
    """Thumb hinges that bring the thumb tip nearest ``finger``'s tip, the finger as in ``base``.

    Minimises the squared tip distance over the thumb's 9 hinges within their ranges, from
    :data:`RESTARTS` seeded random starts.

    Returns:
        ``(ctrl, distance)``: (nu,) ``base`` with the thumb hinges, and the distance (m).
    """
    cols = kin.thumb_hinges()
    lo, hi = _bounds(kin, cols)

    def cost(x: np.ndarray) -> float:
        q = base.copy()
        q[cols] = x
        kin.set(q)
        return float(np.sum((kin.tip("thumb") - kin.tip(finger)) ** 2))

    rng = np.random.default_rng(SEED)
    out = base.copy()
    out[cols] = _best_of_restarts(cost, lo, hi, [rng.uniform(lo, hi) for _ in range(RESTARTS)])
    kin.set(out)
    return out, float(np.linalg.norm(kin.tip("thumb") - kin.tip(finger)))


def flexion_pose(kin: HandKinematics, flexion: Mapping[str, float]) -> np.ndarray:
    """(nu,) hinge angles from ``{hinge name: angle}``, zero elsewhere."""
    q = np.zeros(kin.model.nu)
    for name, angle in flexion.items():
        q[kin.columns[name]] = angle
    return q
