"""The contact model of every scene: friction cones, no-slip pass, hand and object contacts.

One place for the settings that decide whether a grip holds: MuJoCo's friction cone type,
``impratio`` (the friction-to-normal impedance ratio: larger values make frictional
contacts stiffer and let less slip through), the ``noslip_iterations`` of the no-slip
post-pass, the contact dimensionality ``condim`` of the hand and object geoms (3: sliding
friction only; 4: plus torsional friction about the normal, which a finger pad needs to
stop an object spinning in a pinch), their friction coefficients and the hand geoms'
``solref`` / ``solimp`` / ``margin`` (how soft the fingertip contacts are and how deep the
fingertips settle into an object).

:data:`CONTACT_MODELS` names the models: ``legacy`` is the setting every model used before
the contact model was chosen by measurement (kept so that old checkpoints replay on the
physics they were trained on); :data:`DEFAULT_CONTACT_MODEL` is the default of every env and
scene. ``python -m hoi_envs.grasp hold`` and ``benchmarks/grasp_hold.py`` measure them.
"""

from __future__ import annotations

import dataclasses
import math
from dataclasses import dataclass
from typing import Final, Literal

CONE_TYPES: Final[tuple[str, ...]] = ("pyramidal", "elliptic")
"""MuJoCo's friction cone types."""

CONDIMS: Final[tuple[int, ...]] = (1, 3, 4, 6)
"""Contact dimensionalities MuJoCo accepts."""


class ContactModelError(ValueError):
    """A contact model value MuJoCo would reject (the message names the field and value)."""


@dataclass(frozen=True)
class ContactModel:
    """Contact settings of a scene (module docstring).

    Attributes:
        name: Name of the model (recorded with checkpoints and caches).
        cone: Friction cone type, ``"pyramidal"`` or ``"elliptic"``.
        impratio: Ratio of frictional to normal constraint impedance (>= 1 is sensible;
            MuJoCo needs > 0). MuJoCo recommends elliptic cones with a large ``impratio``
            for grasping.
        noslip_iterations: Iterations of the no-slip post-pass (0: off).
        hand_condim: ``condim`` of the hand geoms.
        object_condim: ``condim`` of the object's collision geoms (a pair uses the larger).
        hand_friction: Sliding, torsional, rolling friction of the hand geoms.
        object_friction: Sliding, torsional, rolling friction of the object geoms (a pair
            uses the larger of each).
        hand_solref: ``solref`` (time constant s, damping ratio) of the hand geoms; None:
            MuJoCo's default (0.02, 1).
        hand_solimp: ``solimp`` (dmin, dmax, width m, midpoint, power) of the hand geoms;
            None: MuJoCo's default (0.9, 0.95, 0.001, 0.5, 2).
        hand_margin: Contact ``margin`` of the hand geoms (m): contacts activate this far
            before the geoms touch.
    """

    name: str
    cone: Literal["pyramidal", "elliptic"] = "pyramidal"
    impratio: float = 1.0
    noslip_iterations: int = 0
    hand_condim: int = 3
    object_condim: int = 4
    hand_friction: tuple[float, float, float] = (1.2, 0.02, 0.001)
    object_friction: tuple[float, float, float] = (1.0, 0.01, 0.001)
    hand_solref: tuple[float, float] | None = None
    hand_solimp: tuple[float, float, float, float, float] | None = None
    hand_margin: float = 0.0

    def __post_init__(self) -> None:
        def bad(field: str, value: object, valid: str) -> ContactModelError:
            return ContactModelError(
                f"contact model {self.name!r}: {field} = {value!r} is not valid; expected {valid}"
            )

        if self.cone not in CONE_TYPES:
            raise bad("cone", self.cone, f"one of {CONE_TYPES}")
        if not (math.isfinite(self.impratio) and self.impratio > 0):
            raise bad("impratio", self.impratio, "a finite number > 0")
        if not isinstance(self.noslip_iterations, int) or self.noslip_iterations < 0:
            raise bad("noslip_iterations", self.noslip_iterations, "an integer >= 0")
        for field in ("hand_condim", "object_condim"):
            if getattr(self, field) not in CONDIMS:
                raise bad(field, getattr(self, field), f"one of {CONDIMS}")
        for field in ("hand_friction", "object_friction"):
            value = tuple(getattr(self, field))
            if len(value) != 3 or not all(math.isfinite(v) and v >= 0 for v in value):
                raise bad(field, value, "3 finite numbers >= 0 (sliding, torsional, rolling)")
            object.__setattr__(self, field, tuple(float(v) for v in value))
        if self.hand_solref is not None:
            ref = tuple(self.hand_solref)
            if len(ref) != 2 or not all(math.isfinite(v) for v in ref) or ref[0] == 0:
                raise bad("hand_solref", ref, "2 finite numbers (time constant != 0, damping)")
            object.__setattr__(self, "hand_solref", tuple(float(v) for v in ref))
        if self.hand_solimp is not None:
            imp = tuple(self.hand_solimp)
            ok = (
                len(imp) == 5
                and all(math.isfinite(v) for v in imp)
                and 0 < imp[0] < 1
                and 0 < imp[1] < 1
                and imp[2] >= 0
                and 0 < imp[3] < 1
                and imp[4] >= 1
            )
            if not ok:
                raise bad(
                    "hand_solimp",
                    imp,
                    "dmin, dmax in (0, 1), width >= 0, midpoint in (0, 1), power >= 1",
                )
            object.__setattr__(self, "hand_solimp", tuple(float(v) for v in imp))
        if not (math.isfinite(self.hand_margin) and self.hand_margin >= 0):
            raise bad("hand_margin", self.hand_margin, "a finite number >= 0 (m)")

    def replace(self, **changes: object) -> ContactModel:
        """A validated copy with fields replaced."""
        return dataclasses.replace(self, **changes)

    def option_attributes(self) -> dict[str, str]:
        """The ``<option>`` attributes this model sets."""
        return {
            "cone": self.cone,
            "impratio": f"{self.impratio:.9g}",
            "noslip_iterations": str(self.noslip_iterations),
        }

    def hand_geom_attributes(self) -> dict[str, str]:
        """The attributes of the hand geoms' default class this model sets."""
        out = {"condim": str(self.hand_condim), "friction": _v(self.hand_friction)}
        if self.hand_solref is not None:
            out["solref"] = _v(self.hand_solref)
        if self.hand_solimp is not None:
            out["solimp"] = _v(self.hand_solimp)
        if self.hand_margin:
            out["margin"] = f"{self.hand_margin:.9g}"
        return out

    def object_geom_attributes(self) -> dict[str, str]:
        """The attributes of the object's collision geoms this model sets."""
        return {"condim": str(self.object_condim), "friction": _v(self.object_friction)}


def _v(values: tuple[float, ...]) -> str:
    return " ".join(f"{float(v):.9g}" for v in values)


LEGACY: Final[ContactModel] = ContactModel(name="legacy")
"""The settings before the contact model was chosen by measurement: pyramidal cones,
``impratio`` 1, no no-slip pass, ``condim`` 3 on the hand (4 on the object), MuJoCo's
default soft contacts. Held objects creep out of a grip within seconds with them."""

ELLIPTIC_NOSLIP: Final[ContactModel] = LEGACY.replace(
    name="elliptic_noslip", cone="elliptic", impratio=10.0, noslip_iterations=5
)
"""The legacy contacts under the solver settings MuJoCo recommends for grasping: elliptic
cones, ``impratio`` 10, 5 no-slip iterations (the Menagerie's grasping scenes use
``impratio`` 10-20 with elliptic cones)."""

GRIP: Final[ContactModel] = ELLIPTIC_NOSLIP.replace(
    name="grip",
    hand_condim=4,
    hand_friction=(1.2, 0.005, 0.0001),
    object_friction=(1.0, 0.005, 0.0001),
)
"""The default: :data:`ELLIPTIC_NOSLIP` with finger-pad-sized torsional and rolling friction.

The torque a contact resists about its normal is the torsional coefficient (a length) times
its normal force: 5 mm is a fingertip pad's radius (the legacy 2 cm acts like a palm-sized
patch; rolling 0.1 mm instead of 1 mm). ``condim`` 4 on the hand states the pads' torsional
friction on the hand side too (a hand-object pair takes the larger ``condim``; the object's
was already 4). Chosen with the hold benchmark (``benchmarks/grasp_hold.py --quick``: box,
cylinder, sphere, procedural mug, three random meshes; each model on the references
synthesised under it) and the physics cost per step, in one run:

=========================  ======  ======  ======  =======  ===========  ============
model                      static  carry   shake   pen. mm  cost (hand)  cost (scene)
=========================  ======  ======  ======  =======  ===========  ============
legacy                     0.74    0.74    0.91    3.2      1.00         1.00
elliptic_noslip            0.96    0.96    1.00    4.2      1.69         1.51
grip                       1.00    1.00    1.00    3.9      1.73         1.52
grip without no-slip pass  0.89    0.93    1.00    3.6      1.21         1.37
=========================  ======  ======  ======  =======  ===========  ============

On the whole library set (the 5 primitives, 5 named meshes and 30 random meshes; 106
legacy references, 160 grip references) legacy held 0.72 / 0.78 / 0.86 and ``grip``
0.975 / 0.975 / 0.975, with a median fingertip penetration of 2.6 mm and 5.3 mm and a
cost of 1.69x (held hand) and 1.51x (full scene).

The no-slip pass is kept although it costs: with the shipped hand-object policy on the box
(seeds 10000-10009) the box stayed 10 cm up for 4.4-5.0 s with it (legacy 0.03-1.8 s),
0-4.9 s without it (2 of 10 episodes under 2 s; 1 iteration: 2.0-4.9 s; ``impratio`` 5, 20
or 30 without it: 0-4.9 s). Harder contacts (``solimp`` 0.95-0.99) held 0.82 of that
policy's references against 1.0 and a 3 mm hand margin lowered the penetration only to
2.3 mm at 1.45x the cost, so ``solref`` / ``solimp`` stay MuJoCo's defaults (its time
constant may not go below two physics steps, 1/60 s here)."""

CONTACT_MODELS: Final[dict[str, ContactModel]] = {
    m.name: m for m in (LEGACY, ELLIPTIC_NOSLIP, GRIP)
}
"""The named contact models."""

DEFAULT_CONTACT_MODEL: Final[str] = "grip"
"""Name of the contact model of every env and scene unless given."""


def contact_model(spec: str | ContactModel | None = None) -> ContactModel:
    """The contact model named ``spec`` (a model passes through; None: the default).

    Raises:
        ContactModelError: An unknown name (the message lists the valid ones).
    """
    if spec is None:
        spec = DEFAULT_CONTACT_MODEL
    if isinstance(spec, ContactModel):
        return spec
    try:
        return CONTACT_MODELS[spec]
    except KeyError:
        raise ContactModelError(
            f"unknown contact model {spec!r}; valid: {', '.join(CONTACT_MODELS)}"
        ) from None
