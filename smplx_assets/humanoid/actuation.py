"""Joint limits and PD gains: one table per joint and one per joint group.

Axes are the canonical SMPL-X axes of the rest pose (``x`` left, ``y`` up, ``z`` forward);
each joint is three hinges, nested ``x, y, z`` (rotation ``Rx(a) @ Ry(b) @ Rz(c)``) except
where :data:`HINGE_ORDER` says otherwise. Useful signs, derived from those axes:

* legs and spine: ``+x`` bends the knee / pitches the trunk forward; hip flexion is ``-x``;
  ``y`` twists about the long axis; ``z`` abducts (``+z`` is left).
* arms (left along ``+x``, right along ``-x`` at rest): ``x`` twists; ``y`` swings in the
  horizontal plane (left ``-y`` / right ``+y`` is forward, also elbow flexion); ``z``
  raises/lowers (left ``-z`` / right ``+z`` lowers the arm to the side).
* right fingers (pointing ``-x``, palm ``-y``): ``+z`` flexes, ``y`` spreads, ``x`` twists.

Limits are in radians and bound the ranges of everyday motion (AAOS / Kapandji joint-range
tables, rounded and widened a little so that mocap poses stay inside); the paper derives its
limits from the GRAB distribution, which we cannot ship. The body PD reference is the centre
of these limits (paper section 3.1), so they also set the policy's neutral pose.

Gains: the P term is a MuJoCo ``<position>`` actuator (``kp``, torque-limited by
``force_limit``); the D term is the joint's passive ``damping`` (= ``kd``), which MuJoCo
integrates implicitly. NOTE: an actuator ``kv`` is implicit only while the actuator force is
not clipped by ``forcerange``; once a light segment (fingers, hand twist) saturates, the
damping turns explicit and the step diverges at 1/120 s. Joint damping has no such cliff and
gives the same torque ``-kd * qdot`` (PD with zero target velocity).
Values follow public SMPL-based humanoids (PHC/ASE-style: legs and trunk stiffest, fingers
softest) and were raised for the body so that a passive standing pose holds (measured: with
body kp 500 it falls within 3 s, with kp 1,000-2,000 it stands most of 10 s).
"""

from __future__ import annotations

from dataclasses import dataclass
from types import MappingProxyType
from typing import Final

from smplx_assets.humanoid.skeleton import ACTUATED_BODY_JOINTS, HAND_JOINTS

Range = tuple[float, float]


@dataclass(frozen=True)
class GainGroup:
    """PD gains and limits shared by a group of joints.

    Attributes:
        kp: Position gain (N m / rad).
        kd: Velocity gain (N m s / rad), applied as joint damping.
        force_limit: Bound of the actuator's P torque (N m).
        armature: Rotor inertia added to each hinge (kg m^2); stabilises light segments.
    """

    kp: float
    kd: float
    force_limit: float
    armature: float


GAIN_GROUPS: Final = MappingProxyType(
    {
        "leg": GainGroup(kp=1500.0, kd=150.0, force_limit=600.0, armature=0.02),
        "foot": GainGroup(kp=600.0, kd=60.0, force_limit=200.0, armature=0.01),
        "torso": GainGroup(kp=1500.0, kd=150.0, force_limit=600.0, armature=0.02),
        "head": GainGroup(kp=500.0, kd=50.0, force_limit=100.0, armature=0.01),
        "arm": GainGroup(kp=600.0, kd=60.0, force_limit=200.0, armature=0.01),
        "wrist": GainGroup(kp=200.0, kd=20.0, force_limit=50.0, armature=0.002),
        "finger": GainGroup(kp=10.0, kd=0.5, force_limit=5.0, armature=2e-4),
    }
)
"""PD gain groups (see module docstring for the sources)."""

JOINT_GROUP: Final = MappingProxyType(
    {
        **{j: "leg" for j in ("left_hip", "right_hip", "left_knee", "right_knee")},
        **{j: "foot" for j in ("left_ankle", "right_ankle", "left_foot", "right_foot")},
        **{j: "torso" for j in ("spine1", "spine2", "spine3")},
        **{j: "head" for j in ("neck", "head")},
        **{
            j: "arm"
            for j in (
                "left_collar",
                "right_collar",
                "left_shoulder",
                "right_shoulder",
                "left_elbow",
                "right_elbow",
            )
        },
        "right_wrist": "wrist",
        **{j: "finger" for j in HAND_JOINTS[1:]},
    }
)
"""Gain group of every actuated joint."""

_SPINE: Final = ((-0.4, 0.9), (-0.6, 0.6), (-0.4, 0.4))
_FINGER1: Final = ((-0.2, 0.2), (-0.35, 0.35), (-0.3, 1.6))
_FINGER2: Final = ((-0.1, 0.1), (-0.1, 0.1), (-0.05, 1.9))
_FINGER3: Final = ((-0.1, 0.1), (-0.1, 0.1), (-0.05, 1.4))


def _mirror(lim: tuple[Range, Range, Range]) -> tuple[Range, Range, Range]:
    """Limits of the right-side joint from the left one: mirror about the sagittal plane.

    Mirroring ``x -> -x`` keeps rotations about ``x`` and flips those about ``y`` and ``z``.
    """
    (x, y, z) = lim
    return (x, (-y[1], -y[0]), (-z[1], -z[0]))


_LEFT: Final[dict[str, tuple[Range, Range, Range]]] = {
    "left_hip": ((-2.4, 0.6), (-0.8, 0.8), (-0.5, 1.2)),
    "left_knee": ((-0.05, 2.6), (-0.3, 0.3), (-0.2, 0.2)),
    "left_ankle": ((-0.7, 0.9), (-0.5, 0.5), (-0.5, 0.5)),
    "left_foot": ((-0.7, 0.5), (-0.2, 0.2), (-0.2, 0.2)),
    "left_collar": ((-0.3, 0.3), (-0.5, 0.4), (-0.4, 0.5)),
    "left_shoulder": ((-1.5, 1.5), (-2.4, 1.0), (-1.6, 1.4)),
    "left_elbow": ((-1.6, 1.6), (-2.6, 0.05), (-0.3, 0.3)),
}

JOINT_LIMITS: Final = MappingProxyType(
    {
        **_LEFT,
        **{k.replace("left_", "right_"): _mirror(v) for k, v in _LEFT.items()},
        "spine1": _SPINE,
        "spine2": _SPINE,
        "spine3": _SPINE,
        "neck": ((-0.6, 0.8), (-1.0, 1.0), (-0.6, 0.6)),
        "head": ((-0.5, 0.5), (-0.6, 0.6), (-0.4, 0.4)),
        "right_wrist": ((-1.2, 1.2), (-0.5, 0.6), (-1.2, 1.2)),
        **{f"right_{f}1": _FINGER1 for f in ("index", "middle", "pinky", "ring")},
        **{f"right_{f}2": _FINGER2 for f in ("index", "middle", "pinky", "ring")},
        **{f"right_{f}3": _FINGER3 for f in ("index", "middle", "pinky", "ring")},
        "right_thumb1": ((-0.8, 0.8), (-0.8, 0.8), (-0.6, 0.9)),
        "right_thumb2": ((-0.2, 1.0), (-0.5, 0.5), (-0.2, 1.0)),
        "right_thumb3": ((-0.2, 1.0), (-0.3, 0.3), (-0.2, 1.0)),
    }
)
"""Per-joint hinge limits ``((x_lo, x_hi), (y_lo, y_hi), (z_lo, z_hi))`` in radians."""


HINGE_ORDER: Final = MappingProxyType(
    {
        **{j: "zxy" for j in ("left_shoulder", "right_shoulder")},
        **{j: "yzx" for j in ("left_elbow", "right_elbow")},
    }
)
"""Nesting order of a joint's hinges where it is not ``"xyz"``.

A ball joint as 3 hinges is an intrinsic Euler decomposition whose *middle* angle must stay
within +-90 deg for the decomposition (and so the qpos <-> SMPL-X conversion) to be unique.
Shoulders and elbows need more than 90 deg about ``y`` (forward flexion, elbow bend), so they
nest ``y`` first or last: shoulders raise/lower (``z``), twist (``x``), then swing (``y``:
forward flexion once the arm is lowered); elbows bend (``y``), carry (``z``), then twist about
the forearm (``x``, pronation/supination)."""


def hinge_order(joint: str) -> str:
    """Nesting order of ``joint``'s hinges, e.g. ``"xyz"`` (rotation ``Rx @ Ry @ Rz``)."""
    return HINGE_ORDER.get(joint, "xyz")


def _check_tables() -> None:
    actuated = set(ACTUATED_BODY_JOINTS) | set(HAND_JOINTS)
    for table, name in ((JOINT_LIMITS, "JOINT_LIMITS"), (JOINT_GROUP, "JOINT_GROUP")):
        if set(table) != actuated:
            raise RuntimeError(f"{name} must cover exactly the actuated joints")
    for joint, axes in JOINT_LIMITS.items():
        for lo, hi in axes:
            if not lo < hi:
                raise RuntimeError(f"empty range for {joint}: {lo} >= {hi}")
        middle = "xyz".index(hinge_order(joint)[1])
        if max(abs(v) for v in axes[middle]) >= 1.5708:
            raise RuntimeError(f"{joint}: middle hinge range must stay within +-pi/2")


_check_tables()
