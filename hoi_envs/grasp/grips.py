"""Grip types of the synthesiser: a pre-shape, closing targets and where the object goes.

Every grip closes with the thumb pad opposing the fingers (:mod:`hoi_envs.grasp.opposition`
defines the pads, their normals and the solves):

* ``power`` — the palm against the object, the fingers closing to a fist and the thumb to
  the tripod's opposing pose (:data:`~hoi_envs.grasp.hand_sim.CLOSED_POSE`), from the open
  hand with the thumb swung back (:data:`~hoi_envs.grasp.hand_sim.OPEN_POSE`); the object
  centre aimed at points on the palm (:data:`PALM_AIM_FRACTIONS`).
* ``tripod`` — the thumb pad facing the index and middle pads across the object, the
  thumb standing out from the palm with its pad towards the fingertips (:data:`DISTAL`).
* ``pinch`` — the same with the index alone.
* ``lateral`` — the thumb pad on the radial side of the index's middle phalanx, all fingers
  curled (:data:`LATERAL_FLEXION`).

For the last three (:data:`OPPOSED_GRIPS`) the closing targets are solved on the hand's
kinematics (:func:`opposed_targets`): the thumb's 9 hinges and the opposed fingers' flexions
put the thumb tip :attr:`OpposedGripSpec.gap` from the fingers' target point (the mean of
their fingertips, or the index's side) with the thumb pad normal facing theirs
(:func:`~hoi_envs.grasp.opposition.solve_opposition`). The pre-shape opens that pose to the
grip's aperture with the pads still facing each other across the gap
(:func:`~hoi_envs.grasp.opposition.solve_opening`), and the object centre is aimed near the
meeting point, midway between the thumb tip and the target point at the closing targets
(:attr:`OpposedGripSpec.depths`).

NOTE: in this hand model the thumb's flexion (``thumb2``/``thumb3`` about ``+x``/``+z``)
moves the tip towards the palm (``-y``), so a thumb that only flexes sweeps its tip across
the palm towards the little finger and back to the wrist (the former power grip's closed
thumb: pad at cosine +0.04 to the index and middle pads, tip 1.6 cm from the wrist over the
ring finger), and the curled fingers push the object out over the thenar. Pad opposition
needs the CMC (``thumb1``) to stand the thumb out from the palm with its pad facing the
fingertips' way (:data:`DISTAL`) while the fingers bend at the knuckles to face back; so
facing, the pads come no nearer than about 4 cm (:data:`CLOSED_GAP_M`). Tip on tip, the only
opposed pose has the fingers curled back onto a thumb lying along the palm, the pads facing
across the palm normal; as the tripod and the pinch it held none of the box, the cylinder and
the sphere (12 directions, seed 0).
"""

from __future__ import annotations

import hashlib
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field
from types import MappingProxyType
from typing import Final

import mujoco
import numpy as np

from hoi_envs.grasp.opposition import (
    HandKinematics,
    Opposition,
    flexion_pose,
    solve_opening,
    solve_opposition,
)

PALM_AIM_FRACTIONS: Final[tuple[float, ...]] = (0.5, 0.75, 1.0)
"""Where on the palm (fraction of the way from the wrist to the finger bases) the object
centre is aimed at by the power grip; one candidate per value (mid-palm power grasp ...
finger-base wrap)."""

PINCH_APERTURE_M: Final[float] = 0.12
"""Distance asked of the tripod's and the pinch's pre-shape between the thumb tip and the
opposed fingers' target point (m): room for objects up to about 9 cm across between the pads
(measured on a 6 cm box with the former tripod: 8.5 cm left the open thumb on the object's
front face during the approach, 10.4-12.3 cm did not). Within the hinge ranges, with the pads
facing, the solves reach 10.9 cm (tripod) and 11.1 cm (pinch)."""

LATERAL_APERTURE_M: Final[float] = 0.05
"""Distance asked of the lateral pre-shape between the thumb tip and the index's radial side
(m): the lateral grip holds thin objects (a mug's handle) between the thumb pad and the side
of the index. The thumb, opening alone, reaches 4.3 cm with its pad at cos -0.83 to the side
(the opening trades the distance against the pads facing)."""

OPPOSED_DEPTHS_M: Final[tuple[float, ...]] = (-0.02, -0.03)
"""Where an opposed grip aims the object centre along the palm normal (m), from the
meeting point of the thumb and the fingers: 2 and 3 cm nearer the palm; one candidate per
value (measured, 12 directions, seed 0: the meeting point itself and 1 cm nearer gave no
table-clear reference of the box and 2 of the sphere; 2 and 3 cm gave 4 each for the box,
cylinder, sphere and procedural mug, all lifting the free object)."""

CLOSED_GAP_M: Final[float] = 0.03
"""Thumb-target distance asked of the tripod's and the pinch's closing targets (m): below
the smallest library object (5 cm), so the closing squeezes. With the thumb pad facing
:data:`DISTAL` the solves stop at 4.2 cm (tripod, pads at cosine -0.89) and 4.0 cm (pinch,
-0.90): nearer, the knuckles are at their flexion limit."""

DISTAL: Final[tuple[float, float, float]] = (-1.0, 0.0, 0.0)
"""The fingers' direction in the flat hand (wrist frame): the tripod's and the pinch's
thumb pad faces it, the finger pads face back, the object between them in front of the
palm."""

N_OPPOSED_ROLLS: Final[int] = 4
"""Wrist rolls per approach direction of an opposed grip: the tripod holds only within
about 45 deg of a roll that puts the thumb-finger line across the object."""

_FOUR: Final[tuple[str, ...]] = ("index", "middle", "ring", "pinky")

LATERAL_FLEXION: Final[tuple[float, float, float]] = (1.1, 1.2, 0.7)
"""Flexion (rad, joints 1-3 about ``z``) of all four fingers in the lateral grip: the
curled fingers of the ``lateral`` synergy pose (:mod:`hoi_envs.grasp.hand_poses`)."""


def _flexions(fingers: Sequence[str]) -> tuple[str, ...]:
    return tuple(f"right_{f}{k}_z" for f in fingers for k in (1, 2, 3))


@dataclass(frozen=True)
class OpposedGripSpec:
    """One grip whose closing targets are solved for thumb opposition.

    Attributes:
        name: Grip name (part of a reference's ``approach`` string).
        opposition: What the thumb pad meets.
        solved: Hinges solved with the thumb's (the opposed fingers' flexions).
        posed: Fixed hinge angles of the other fingers (rad; unnamed hinges are 0).
        gap: Thumb-target distance of the closing targets (m; 0: tip on the target).
        facing: Direction (wrist frame) the thumb pad faces, or None (free).
        aperture: Thumb-target distance of the pre-shape (m).
        depths: Object-centre shifts along the palm normal from the meeting point (m).
        n_rolls: Wrist rolls tried per approach direction.
    """

    name: str
    opposition: Opposition
    solved: tuple[str, ...]
    posed: Mapping[str, float] = field(default_factory=dict)
    gap: float = 0.0
    facing: tuple[float, float, float] | None = None
    aperture: float = PINCH_APERTURE_M
    depths: tuple[float, ...] = OPPOSED_DEPTHS_M
    n_rolls: int = N_OPPOSED_ROLLS


OPPOSED_GRIPS: Final[tuple[OpposedGripSpec, ...]] = (
    OpposedGripSpec(
        "tripod",
        Opposition(("index", "middle")),
        _flexions(("index", "middle")),
        gap=CLOSED_GAP_M,
        facing=DISTAL,
    ),
    OpposedGripSpec(
        "pinch", Opposition(("index",)), _flexions(("index",)), gap=CLOSED_GAP_M, facing=DISTAL
    ),
    OpposedGripSpec(
        "lateral",
        Opposition(("index",), "side"),
        (),
        MappingProxyType(dict(zip(_flexions(_FOUR), LATERAL_FLEXION * len(_FOUR)))),
        aperture=LATERAL_APERTURE_M,
    ),
)
"""The opposed grips, in the synthesiser's order (after the power grip)."""


def opposed_spec(name: str) -> OpposedGripSpec:
    """The :data:`OPPOSED_GRIPS` entry called ``name``.

    Raises:
        KeyError: No such grip (names the valid ones).
    """
    for spec in OPPOSED_GRIPS:
        if spec.name == name:
            return spec
    raise KeyError(f"no opposed grip {name!r}; valid: {[s.name for s in OPPOSED_GRIPS]}")


@dataclass(frozen=True)
class Grip:
    """One grip type.

    Attributes:
        name: ``"power"``, ``"tripod"``, ``"pinch"`` or ``"lateral"`` (part of a reference's
            ``approach`` string).
        open_ctrl: (nu,) pre-shape targets (hand actuator order).
        closed_ctrl: (nu,) closing targets.
        aim_points: (k, 3) points in the hand-mount frame aimed at the object.
        on_surface: ``True``: an aim point goes to the object's surface plus the stand-off
            (palm points); ``False``: to the object centre shifted by ``offsets`` along the
            approach direction.
        offsets: (k,) per aim point: the stand-off or the shift (m).
        n_rolls: Wrist rolls tried per approach direction (evenly spaced).
        opposition: What the thumb pad opposes at the closing targets (the power grip: the
            index and middle pads of the tripod pose, whose opposing thumb it closes to).
    """

    name: str
    open_ctrl: np.ndarray
    closed_ctrl: np.ndarray
    aim_points: np.ndarray
    on_surface: bool
    offsets: tuple[float, ...]
    n_rolls: int
    opposition: Opposition


def grip_for(grips: Sequence[Grip], approach: str) -> Grip:
    """The grip named in a reference's ``approach`` (e.g. ``table_tripod_dir01_roll1_aim1``).

    References from elsewhere (imported GRAB grasps) name no grip: they get the first one,
    the power grip, whose pre-shape is the open hand.
    """
    for grip in grips:
        if f"_{grip.name}_" in f"_{approach}_":
            return grip
    return grips[0]


_SOLVE_CACHE: dict[tuple[str, str], tuple[np.ndarray, np.ndarray, np.ndarray]] = {}


def _hand_key(model: mujoco.MjModel) -> str:
    """Hash of what the solves depend on: the hand's kinematics and hinge ranges."""
    h = hashlib.sha256()
    for a in (
        model.body_pos,
        model.body_quat,
        model.site_pos,
        model.jnt_axis,
        model.jnt_range,
        model.geom_size,
        model.actuator_ctrlrange,
    ):
        h.update(np.ascontiguousarray(a).tobytes())
    return h.hexdigest()


def opposed_targets(
    model: mujoco.MjModel,
    act_qpos: np.ndarray,
    wrist_body: int,
    tip_sites: np.ndarray,
    spec: OpposedGripSpec,
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Closing and pre-shape targets of an opposed grip and the thumb's meeting point.

    Solved once per hand kinematics and grip in a process (under a second), then reused.

    Returns:
        ``(closed, open, meeting point)``: (nu,) targets (the wrist hinges zero) and (3,)
        the point in the wrist frame (midway between the thumb tip and the target point at
        the closing targets).
    """
    key = (_hand_key(model), spec.name)
    if key not in _SOLVE_CACHE:
        kin = HandKinematics(model, act_qpos, wrist_body, tip_sites)
        free = kin.hinges(spec.solved)
        base = flexion_pose(kin, spec.posed)
        closed = solve_opposition(kin, spec.opposition, base, free, spec.gap, spec.facing)
        opened = solve_opening(kin, spec.opposition, closed, free, spec.aperture, spec.facing)
        kin.set(closed)
        point = (kin.tip("thumb") + kin.target(spec.opposition)[0]) / 2
        _SOLVE_CACHE[key] = (closed, opened, point)
    closed, opened, point = _SOLVE_CACHE[key]
    return closed.copy(), opened.copy(), point.copy()
