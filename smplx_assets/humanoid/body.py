"""Body parameters of the humanoid: rest joint positions and collision geometry per joint.

A :class:`BodySpec` is everything the MJCF builder needs to know about a body shape. It is
produced either by :func:`neutral_body` (open anthropometric defaults, shipped) or by
:func:`smplx_assets.smplx.importer.body_from_smplx` (from the user's own SMPL-X model file,
never shipped).

Frames. Everything in a :class:`BodySpec` is expressed in the *canonical* SMPL-X frame of
the rest pose (T-pose): ``x`` points to the body's left, ``y`` up, ``z`` forward, with the
ground at ``y = 0``. Every MuJoCo body frame of the humanoid is parallel to this frame in
the rest pose, so a joint's hinge angles are exactly SMPL-X's local rotation of that joint
(decomposed as ``Rx @ Ry @ Rz``) and conversion to SMPL-X parameters is exact.

Anthropometry (:func:`neutral_body`). Joint heights and segment lengths are fractions of
standing height ``H`` from Drillis & Contini (1966), as tabulated in D. A. Winter,
*Biomechanics and Motor Control of Human Movement*, 4th ed. (2009), Fig. 4.1: knee
0.285 H, ankle 0.039 H, hip (greater trochanter) 0.530 H, shoulder 0.818 H, chin 0.870 H,
shoulder width 0.259 H, hip width 0.191 H, foot length 0.152 H, foot width 0.055 H, upper
arm 0.186 H, forearm 0.146 H, hand 0.108 H. Joint centres sit inside the surface landmarks
(e.g. the SMPL-style hip joint below and medial to the trochanter), so some fractions
below are adjusted by a few 0.01 H and say so. Limb radii were chosen so that the total
mass at the body density (:data:`BODY_DENSITY`) lands near the 50th-percentile mass for the
height (about 65 kg at 1.70 m); segment mass shares then follow Dempster's order (thighs
heaviest limbs, hands ~0.6 %).
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Literal

import numpy as np

from smplx_assets.humanoid.skeleton import FINGERTIP_PARENTS, HUMANOID_JOINTS

GeomType = Literal["capsule", "box", "sphere"]

BODY_DENSITY: float = 1000.0
"""Constant density (kg/m^3) of every humanoid segment. Human tissue averages about
1,010-1,070 kg/m^3 (Dempster 1955); the collision primitives overlap a little at the
joints, so 1,000 keeps the total mass plausible."""

DEFAULT_HEIGHT: float = 1.70
"""Default standing height (m) of the neutral body."""

MIN_HEIGHT: float = 1.0
MAX_HEIGHT: float = 2.3


@dataclass(frozen=True)
class GeomSpec:
    """One collision primitive of a body, in that body's frame (canonical axes).

    Attributes:
        type: ``"capsule"`` (``fromto`` + ``radius``), ``"box"`` (``pos`` + ``half_size``)
            or ``"sphere"`` (``pos`` + ``radius``).
        radius: Capsule or sphere radius (m).
        fromto: Capsule end points (6,), body frame.
        pos: Box or sphere centre (3,), body frame.
        half_size: Box half extents (3,).
    """

    type: GeomType
    radius: float = 0.0
    fromto: tuple[float, ...] = ()
    pos: tuple[float, ...] = (0.0, 0.0, 0.0)
    half_size: tuple[float, ...] = ()

    def volume(self) -> float:
        """Volume of the primitive (m^3)."""
        if self.type == "capsule":
            a, b = np.asarray(self.fromto[:3]), np.asarray(self.fromto[3:])
            length = float(np.linalg.norm(b - a))
            return float(np.pi * self.radius**2 * length + 4.0 / 3.0 * np.pi * self.radius**3)
        if self.type == "sphere":
            return float(4.0 / 3.0 * np.pi * self.radius**3)
        return float(8.0 * np.prod(self.half_size))


@dataclass(frozen=True)
class BodySpec:
    """A body shape for the humanoid, in the canonical rest frame (see module docstring).

    Attributes:
        joint_positions: (37, 3) rest positions of :data:`HUMANOID_JOINTS`.
        geoms: Collision primitives per joint name (each in that joint's body frame).
        fingertips: Fingertip site positions (canonical frame) keyed by fingertip name.
        smplx_pelvis: The pelvis joint in the SMPL-X model's own coordinates (the ``J0``
            that SMPL-X's ``transl`` is relative to): ``transl = pelvis_world - J0``.
        density: Segment density (kg/m^3).
        source: Where the shape came from (for model files and logs).
    """

    joint_positions: np.ndarray
    geoms: dict[str, tuple[GeomSpec, ...]]
    fingertips: dict[str, np.ndarray]
    smplx_pelvis: np.ndarray
    density: float = BODY_DENSITY
    source: str = "neutral"
    meta: dict[str, float] = field(default_factory=dict)

    def __post_init__(self) -> None:
        jp = np.asarray(self.joint_positions, dtype=float)
        if jp.shape != (len(HUMANOID_JOINTS), 3) or not np.all(np.isfinite(jp)):
            raise ValueError(
                f"joint_positions must be a finite ({len(HUMANOID_JOINTS)}, 3) array, "
                f"got shape {jp.shape}"
            )
        missing = [n for n in HUMANOID_JOINTS if not self.geoms.get(n)]
        if missing:
            raise ValueError(f"every joint needs at least one geom; missing: {missing}")
        missing_tips = sorted(set(FINGERTIP_PARENTS) - set(self.fingertips))
        if missing_tips:
            raise ValueError(f"fingertip positions missing: {missing_tips}")
        object.__setattr__(self, "joint_positions", jp)

    def position(self, joint: str) -> np.ndarray:
        """Rest position (3,) of ``joint`` in the canonical frame."""
        return self.joint_positions[HUMANOID_JOINTS.index(joint)]

    def segment_masses(self) -> dict[str, float]:
        """Mass (kg) of every body from its primitives' volume times the density."""
        return {n: self.density * sum(g.volume() for g in self.geoms[n]) for n in HUMANOID_JOINTS}

    def total_mass(self) -> float:
        """Total mass (kg)."""
        return float(sum(self.segment_masses().values()))


def _capsule_to(offset: np.ndarray, radius: float, start: float = 0.0, end: float = 1.0):
    """Capsule along ``offset`` (body frame) from ``start`` to ``end`` fractions of it."""
    a, b = start * offset, end * offset
    return GeomSpec("capsule", radius=radius, fromto=(*a.tolist(), *b.tolist()))


# Right-hand layout at 1.70 m (metres, canonical frame: the right hand points to -x, the
# palm faces -y, the thumb +z). Finger bases relative to the wrist and phalanx offsets; the
# last offset is the fingertip. Proportions follow the MANO template hand (palm ~9 cm,
# middle finger ~9 cm), scaled with height.
_FINGER_LAYOUT: dict[str, tuple[tuple[float, float, float], ...]] = {
    "index": ((-0.088, 0.004, 0.024), (-0.036, 0.0, 0.002), (-0.022, 0.0, 0.0), (-0.021, 0, 0)),
    "middle": ((-0.092, 0.004, 0.004), (-0.040, 0.0, 0.0), (-0.025, 0.0, 0.0), (-0.023, 0, 0)),
    "pinky": ((-0.076, -0.002, -0.031), (-0.027, 0.0, -0.003), (-0.018, 0.0, 0.0), (-0.018, 0, 0)),
    "ring": ((-0.086, 0.002, -0.014), (-0.036, 0.0, -0.002), (-0.023, 0.0, 0.0), (-0.021, 0, 0)),
    "thumb": (
        (-0.022, -0.012, 0.022),
        (-0.026, -0.006, 0.021),
        (-0.024, -0.003, 0.013),
        (-0.021, -0.002, 0.009),
    ),
}
_FINGER_RADIUS: dict[str, tuple[float, float, float]] = {
    "index": (0.0092, 0.0084, 0.0076),
    "middle": (0.0094, 0.0086, 0.0078),
    "pinky": (0.0078, 0.0072, 0.0066),
    "ring": (0.0088, 0.0080, 0.0072),
    "thumb": (0.0115, 0.0100, 0.0088),
}


def neutral_body(height: float = DEFAULT_HEIGHT) -> BodySpec:
    """The open default body: anthropometric proportions for a given standing height.

    Args:
        height: Standing height in metres, within [1.0, 2.3].

    Returns:
        The body shape (joint positions, collision primitives, fingertip sites).

    Raises:
        ValueError: If ``height`` is not finite or outside the supported range.
    """
    if not np.isfinite(height) or not MIN_HEIGHT <= height <= MAX_HEIGHT:
        raise ValueError(f"height must be within [{MIN_HEIGHT}, {MAX_HEIGHT}] m, got {height!r}")
    H = float(height)
    s = H / DEFAULT_HEIGHT  # hand layout scale
    p: dict[str, np.ndarray] = {}

    def put(name: str, x: float, y: float, z: float) -> None:
        p[name] = np.array([x, y, z]) * H

    # Trunk. Pelvis joint a little above the hip joints (SMPL-style), 0.56 H.
    put("pelvis", 0.0, 0.560, 0.0)
    put("spine1", 0.0, 0.615, -0.006)
    put("spine2", 0.0, 0.680, 0.0)
    put("spine3", 0.0, 0.730, 0.004)
    put("neck", 0.0, 0.835, -0.012)  # ~0.017 H above the shoulder joints (0.818 H)
    put("head", 0.0, 0.885, 0.004)  # skull base, below the chin line (0.870 H) + 0.015 H
    for side, sx in (("left", 1.0), ("right", -1.0)):
        # Hip joint centres: 0.51 H high (0.02 H below the trochanter), 0.046 H lateral.
        put(f"{side}_hip", sx * 0.046, 0.510, -0.004)
        put(f"{side}_knee", sx * 0.050, 0.285, -0.004)
        put(f"{side}_ankle", sx * 0.050, 0.047, -0.018)  # joint centre above the malleoli
        put(f"{side}_foot", sx * 0.054, 0.014, 0.060)  # ball of the foot
        put(f"{side}_collar", sx * 0.018, 0.800, -0.008)
        # Shoulder joint inside the acromion: half the shoulder width minus 0.025 H.
        put(f"{side}_shoulder", sx * 0.105, 0.808, -0.012)
        # Upper arm and forearm: Winter's lengths less the part inside the joints.
        put(f"{side}_elbow", sx * (0.105 + 0.170), 0.808, -0.014)
        put(f"{side}_wrist", sx * (0.105 + 0.170 + 0.140), 0.808, -0.010)

    tips: dict[str, np.ndarray] = {}
    for finger, layout in _FINGER_LAYOUT.items():
        pos = p["right_wrist"].copy()
        for k, off in enumerate(layout):
            pos = pos + np.asarray(off) * s
            if k < 3:
                p[f"right_{finger}{k + 1}"] = pos.copy()
            else:
                tips[f"right_{finger}_tip"] = pos.copy()

    geoms: dict[str, list[GeomSpec]] = {n: [] for n in HUMANOID_JOINTS}

    def off(child: str, parent: str) -> np.ndarray:
        return p[child] - p[parent]

    def cap(name: str, child: str, radius: float, start: float = 0.0, end: float = 1.0) -> None:
        geoms[name].append(_capsule_to(off(child, name), radius * H, start, end))

    def across(name: str, half: float, dy: float, dz: float, radius: float) -> None:
        geoms[name].append(
            GeomSpec(
                "capsule",
                radius=radius * H,
                fromto=(-half * H, dy * H, dz * H, half * H, dy * H, dz * H),
            )
        )

    def box(name: str, centre: np.ndarray, half: tuple[float, float, float]) -> None:
        geoms[name].append(
            GeomSpec("box", pos=tuple(centre.tolist()), half_size=tuple(h * H for h in half))
        )

    across("pelvis", 0.045, -0.018, -0.004, 0.052)
    across("spine1", 0.040, 0.025, 0.004, 0.052)
    across("spine2", 0.045, 0.020, 0.006, 0.056)
    across("spine3", 0.050, 0.045, -0.004, 0.054)
    cap("neck", "head", 0.026)
    geoms["head"].append(GeomSpec("sphere", radius=0.061 * H, pos=(0.0, 0.058 * H, 0.012 * H)))
    for side in ("left", "right"):
        cap(f"{side}_hip", f"{side}_knee", 0.044, 0.12, 0.88)
        cap(f"{side}_knee", f"{side}_ankle", 0.030, 0.08, 0.86)
        # Foot: heel-to-ball box whose sole is on the ground (y = 0) at rest.
        ankle, ball = p[f"{side}_ankle"], p[f"{side}_foot"]
        heel_z, top_y = ankle[2] - 0.026 * H, ankle[1] - 0.006 * H
        box(
            f"{side}_ankle",
            np.array([ball[0] - ankle[0], top_y / 2 - ankle[1], (heel_z + ball[2]) / 2 - ankle[2]]),
            (0.028, top_y / (2 * H), (ball[2] - heel_z) / (2 * H)),
        )
        toe_len = (0.152 * H - (ball[2] - heel_z)) / 2  # foot length 0.152 H
        box(
            f"{side}_foot",
            np.array([0.0, 0.009 * H - ball[1], toe_len]),
            (0.027, 0.009, toe_len / H),
        )
        cap(f"{side}_collar", f"{side}_shoulder", 0.026, 0.15, 0.7)
        cap(f"{side}_shoulder", f"{side}_elbow", 0.026, 0.12, 0.9)
        cap(f"{side}_elbow", f"{side}_wrist", 0.021, 0.1, 0.92)
    # Left hand: rigid block (no fingers). Hand length 0.108 H.
    box("left_wrist", np.array([0.05 * H, -0.003 * H, 0.0]), (0.05, 0.009, 0.026))
    # Right palm: box from the wrist to the finger bases; thumb base carried by the palm.
    palm_len = 0.088 * s
    box("right_wrist", np.array([-palm_len / 2, -0.001 * s, -0.003 * s]), (
        palm_len / 2 / H, 0.0125 * s / H, 0.041 * s / H))  # fmt: skip
    for finger in _FINGER_LAYOUT:
        for k in range(3):
            name = f"right_{finger}{k + 1}"
            nxt = f"right_{finger}{k + 2}" if k < 2 else None
            end = p[nxt] if nxt else tips[f"right_{finger}_tip"]
            r = _FINGER_RADIUS[finger][k] * s
            o = end - p[name]
            geoms[name].append(_capsule_to(o, r, 0.0, 1.0 - r / np.linalg.norm(o)))

    joint_positions = np.stack([p[n] for n in HUMANOID_JOINTS])
    return BodySpec(
        joint_positions=joint_positions,
        geoms={n: tuple(g) for n, g in geoms.items()},
        fingertips=tips,
        smplx_pelvis=np.array([0.0, -0.35 * s, 0.0]),
        source=f"neutral anthropometric body, height {H:.3f} m (Drillis & Contini via Winter)",
        meta={"height": H},
    )
