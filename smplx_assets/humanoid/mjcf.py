"""MJCF builder for the humanoid: one function per part, deterministic names and order.

Model variants (:data:`VARIANTS`):

* ``full`` -- body and right hand: pelvis free joint, 57 body + 48 hand hinges, 105
  position actuators.
* ``body`` -- the body prior's model: the same 37 bodies, but the right wrist and fingers are
  rigid (held in the rest pose); 57 actuators.
* ``hand`` -- the hand prior's model: the right hand detached from the body, its wrist body
  mounted at a fixed point in space, wrist rotation and fingers actuated (48 actuators),
  finger self-collision on by default.

Actuator order is deterministic and documented: body actuators first, in
:data:`~smplx_assets.humanoid.skeleton.ACTUATED_BODY_JOINTS` order, then hand actuators in
:data:`~smplx_assets.humanoid.skeleton.HAND_JOINTS` order; within a joint the hinges ``x, y, z``.
(Hinges nest in each joint's :func:`~smplx_assets.humanoid.actuation.hinge_order`.)
Actuator ``k`` is named after its hinge (``"left_knee_x"``); its control is the target angle.
NOTE: actuator order need not equal qpos order in general -- index qpos through
``model.jnt_qposadr[model.actuator_trnid[:, 0]]``, never by position.

Collision filtering uses contype/conaffinity bits (:class:`CollisionBits`): the humanoid
collides with the floor and the object, never with the table (paper appendix B.1) and not
with itself, except finger/palm pairs when hand self-collision is on (hand prior).
"""

from __future__ import annotations

import xml.etree.ElementTree as ET
from dataclasses import dataclass
from typing import Final, Literal

import mujoco
import numpy as np

from smplx_assets.contact import ContactModel, contact_model
from smplx_assets.humanoid.actuation import GAIN_GROUPS, JOINT_GROUP, JOINT_LIMITS, hinge_order
from smplx_assets.humanoid.body import BodySpec, GeomSpec
from smplx_assets.humanoid.skeleton import (
    ACTUATED_BODY_JOINTS,
    FINGERTIP_PARENTS,
    HAND_JOINTS,
    HINGE_AXES,
    children_of,
    hinge_joint_name,
)

Variant = Literal["full", "body", "hand"]
VARIANTS: Final[tuple[str, ...]] = ("full", "body", "hand")

PHYSICS_TIMESTEP: Final[float] = 1.0 / 120.0
"""Physics step (s): 120 Hz, as the paper (section 3.3)."""

CANONICAL_TO_WORLD_QUAT: Final[np.ndarray] = np.array([np.sqrt(0.5), np.sqrt(0.5), 0.0, 0.0])
"""Rotation (w, x, y, z) from the canonical SMPL-X frame (y up, z forward) to the MuJoCo world
(z up): +90 deg about x. In the rest pose the humanoid faces world -y with its left at +x."""

HAND_MOUNT_POS: Final[tuple[float, float, float]] = (0.0, 0.0, 1.0)
"""Where the hand variant's wrist is fixed in space (m)."""


HAND_CONTACT_EXCLUDES: Final[tuple[tuple[str, str], ...]] = (("right_wrist", "right_thumb2"),)
"""Body pairs that never collide: the thumb's second segment lies against the palm's thenar
region at rest (non-adjacent bodies, so MuJoCo's parent-child filter misses it)."""


@dataclass(frozen=True)
class CollisionBits:
    """contype/conaffinity groups. A pair collides iff ``(t1 & a2) or (t2 & a1)``."""

    human: int = 1
    floor: int = 2
    table: int = 4
    object: int = 8
    hand_self: int = 16


BITS: Final = CollisionBits()


@dataclass(frozen=True)
class SolverOptions:
    """MuJoCo ``<option>`` settings.

    The tuned defaults keep the Newton solver (measured faster than CG and PGS for this
    model) with a looser tolerance and fewer iterations; the lever that matters is fewer
    constraint rows,
    which the collision filtering provides. ``naive()`` is MuJoCo's default options, used by
    the benchmark as its baseline (with ``implicitfast`` kept: Euler with actuator ``kv`` is
    unstable for the light finger segments at 1/120 s).
    """

    timestep: float = PHYSICS_TIMESTEP
    integrator: str = "implicitfast"
    solver: str = "Newton"
    iterations: int = 20
    ls_iterations: int = 8
    tolerance: float = 1e-6
    jacobian: str = "auto"

    @staticmethod
    def naive() -> SolverOptions:
        """MuJoCo's defaults (iterations 100, ls_iterations 50, tolerance 1e-8)."""
        return SolverOptions(iterations=100, ls_iterations=50, tolerance=1e-8)

    def element(self, contact: ContactModel | None = None) -> ET.Element:
        """The ``<option>`` element, with the contact model's cone, impratio and no-slip pass."""
        return ET.Element(
            "option",
            timestep=_f(self.timestep),
            integrator=self.integrator,
            solver=self.solver,
            iterations=str(self.iterations),
            ls_iterations=str(self.ls_iterations),
            tolerance=_f(self.tolerance),
            jacobian=self.jacobian,
            **contact_model(contact).option_attributes(),
        )


def _f(x: float) -> str:
    return f"{float(x):.9g}"


def _v(xs) -> str:
    return " ".join(_f(x) for x in np.asarray(xs, dtype=float).ravel())


def actuated_joints(variant: Variant) -> tuple[str, ...]:
    """Joints with actuated hinges in ``variant``, in actuator order."""
    _check_variant(variant)
    if variant == "full":
        return ACTUATED_BODY_JOINTS + HAND_JOINTS
    if variant == "body":
        return ACTUATED_BODY_JOINTS
    return HAND_JOINTS


def actuator_names(variant: Variant) -> tuple[str, ...]:
    """Actuator names in actuator order (``"<joint>_<axis>"``)."""
    return tuple(hinge_joint_name(j, a) for j in actuated_joints(variant) for a in HINGE_AXES)


def _check_variant(variant: str) -> None:
    if variant not in VARIANTS:
        raise ValueError(f"variant must be one of {VARIANTS}, got {variant!r}")


def defaults_element(
    hand_self_collision: bool, all_contacts: bool = False, contact: ContactModel | None = None
) -> ET.Element:
    """``<default>`` classes: humanoid geoms, hand geoms, joints per gain group.

    The hand geoms carry the contact model's hand settings (condim, friction, solref,
    solimp, margin).
    """
    hand_contact = contact_model(contact).hand_geom_attributes()
    default = ET.Element("default")
    human = ET.SubElement(default, "default", {"class": "humanoid"})
    if all_contacts:
        ctype, caff = 1, 0xFFFF
    else:
        ctype, caff = BITS.human, BITS.floor | BITS.object
    ET.SubElement(
        human,
        "geom",
        contype=str(ctype),
        conaffinity=str(caff),
        condim="3",
        friction="1.0 0.02 0.001",
        material="skin",
        group="1",
    )
    ET.SubElement(human, "joint", type="hinge", limited="true")
    hand = ET.SubElement(human, "default", {"class": "hand"})
    if all_contacts:
        ET.SubElement(hand, "geom", **hand_contact)
    else:
        h_type = ctype | (BITS.hand_self if hand_self_collision else 0)
        h_aff = caff | (BITS.hand_self if hand_self_collision else 0)
        ET.SubElement(hand, "geom", contype=str(h_type), conaffinity=str(h_aff), **hand_contact)
    for name, g in GAIN_GROUPS.items():
        cls = ET.SubElement(human, "default", {"class": f"gain_{name}"})
        ET.SubElement(cls, "joint", armature=_f(g.armature), damping=_f(g.kd))
        ET.SubElement(
            cls,
            "position",
            kp=_f(g.kp),
            forcerange=f"{_f(-g.force_limit)} {_f(g.force_limit)}",
        )
    return default


def assets_element() -> ET.Element:
    """Materials of the humanoid."""
    asset = ET.Element("asset")
    ET.SubElement(asset, "material", name="skin", rgba="0.84 0.66 0.55 1", specular="0.2")
    return asset


def _geom_element(g: GeomSpec, name: str, cls: str | None) -> ET.Element:
    attrs: dict[str, str] = {"name": name, "type": g.type}
    if cls:
        attrs["class"] = cls
    if g.type == "capsule":
        attrs["size"] = _f(g.radius)
        attrs["fromto"] = _v(g.fromto)
    elif g.type == "sphere":
        attrs["size"] = _f(g.radius)
        attrs["pos"] = _v(g.pos)
    else:
        attrs["size"] = _v(g.half_size)
        attrs["pos"] = _v(g.pos)
    return ET.Element("geom", attrs)


def _body_element(
    body: BodySpec, joint: str, parent_pos: np.ndarray, actuated: frozenset[str]
) -> ET.Element:
    pos = body.position(joint)
    el = ET.Element("body", name=joint, pos=_v(pos - parent_pos))
    is_hand = joint in HAND_JOINTS
    if joint in actuated:
        group = JOINT_GROUP[joint]
        for axis in hinge_order(joint):
            k = HINGE_AXES.index(axis)
            lo, hi = JOINT_LIMITS[joint][k]
            vec = np.eye(3)[k]
            ET.SubElement(
                el,
                "joint",
                {
                    "name": hinge_joint_name(joint, axis),
                    "class": f"gain_{group}",
                    "axis": _v(vec),
                    "range": f"{_f(lo)} {_f(hi)}",
                },
            )
    for k, g in enumerate(body.geoms[joint]):
        el.append(_geom_element(g, f"{joint}_geom{k}", "hand" if is_hand else None))
    for tip, parent in FINGERTIP_PARENTS.items():
        if parent == joint:
            ET.SubElement(el, "site", name=tip, pos=_v(body.fingertips[tip] - pos), size="0.004")
    for child in children_of(joint):
        el.append(_body_element(body, child, pos, actuated))
    return el


def humanoid_body(body: BodySpec, variant: Variant) -> ET.Element:
    """The humanoid's root ``<body>`` element (pelvis, or the hand mount for ``hand``)."""
    actuated = frozenset(actuated_joints(variant))
    if variant == "hand":
        mount = ET.Element(
            "body",
            {
                "name": "hand_mount",
                "pos": _v(HAND_MOUNT_POS),
                "quat": _v(CANONICAL_TO_WORLD_QUAT),
                "childclass": "humanoid",
            },
        )
        wrist = _body_element(body, "right_wrist", body.position("right_wrist"), actuated)
        mount.append(wrist)
        return mount
    pelvis_pos = body.position("pelvis")
    # World position of the pelvis standing with the feet on the ground (canonical y -> z).
    world = np.array([pelvis_pos[0], -pelvis_pos[2], pelvis_pos[1]])
    root = _body_element(body, "pelvis", np.zeros(3), actuated)
    root.set("pos", _v(world))
    root.set("quat", _v(CANONICAL_TO_WORLD_QUAT))
    root.set("childclass", "humanoid")
    root.insert(0, ET.Element("freejoint", name="root"))
    return root


def actuators_element(variant: Variant) -> ET.Element:
    """``<actuator>``: one ``<position>`` per hinge in actuator order, ctrlrange = range."""
    act = ET.Element("actuator")
    for joint in actuated_joints(variant):
        group = JOINT_GROUP[joint]
        for axis, (lo, hi) in zip(HINGE_AXES, JOINT_LIMITS[joint]):
            name = hinge_joint_name(joint, axis)
            ET.SubElement(
                act,
                "position",
                {
                    "name": name,
                    "joint": name,
                    "class": f"gain_{group}",
                    "ctrlrange": f"{_f(lo)} {_f(hi)}",
                },
            )
    return act


def sensors_element(variant: Variant) -> ET.Element:
    """Fingertip position sensors (handy for users; features read bodies directly)."""
    sensor = ET.Element("sensor")
    for tip in FINGERTIP_PARENTS:
        ET.SubElement(sensor, "framepos", name=f"{tip}_pos", objtype="site", objname=tip)
    return sensor


def humanoid_mjcf(
    body: BodySpec,
    variant: Variant = "full",
    *,
    hand_self_collision: bool | None = None,
    options: SolverOptions | None = None,
    all_contacts: bool = False,
    model_name: str = "hoi_humanoid",
    contact: ContactModel | str | None = None,
) -> ET.Element:
    """The humanoid as a standalone MJCF ``<mujoco>`` element.

    Args:
        body: Body shape (see :mod:`smplx_assets.humanoid.body`).
        variant: ``"full"``, ``"body"`` or ``"hand"``.
        hand_self_collision: Finger/palm self-collision; default on for ``hand`` only.
        options: Solver options (default :class:`SolverOptions`).
        all_contacts: Every geom pair collides (the benchmark's naive baseline).
        model_name: The model's name attribute.
        contact: Contact model or its name (default
            :data:`~smplx_assets.contact.DEFAULT_CONTACT_MODEL`).

    Returns:
        The root element; serialise with :func:`to_xml`.
    """
    _check_variant(variant)
    if hand_self_collision is None:
        hand_self_collision = variant == "hand"
    root = ET.Element("mujoco", model=model_name)
    ET.SubElement(root, "compiler", angle="radian", autolimits="true", inertiafromgeom="true")
    contact = contact_model(contact)
    root.append((options or SolverOptions()).element(contact))
    ET.SubElement(root, "size", memory="64M")
    root.append(defaults_element(hand_self_collision, all_contacts, contact))
    root.append(assets_element())
    wb = ET.SubElement(root, "worldbody")
    wb.append(humanoid_body(body, variant))
    excludes = ET.SubElement(root, "contact")
    for b1, b2 in HAND_CONTACT_EXCLUDES:
        ET.SubElement(excludes, "exclude", body1=b1, body2=b2)
    root.append(actuators_element(variant))
    root.append(sensors_element(variant))
    # Mass from volume x the body density.
    for geom_default in root.iter("default"):
        if geom_default.get("class") == "humanoid":
            geom_default.find("geom").set("density", _f(body.density))
    return root


def to_xml(root: ET.Element) -> str:
    """Serialise an element as indented (2-space) MJCF text."""
    tree = ET.ElementTree(root)
    ET.indent(tree, space="  ")
    return ET.tostring(root, encoding="unicode") + "\n"


def compile_model(root: ET.Element, assets: dict[str, bytes] | None = None) -> mujoco.MjModel:
    """Compile an MJCF element into an ``MjModel``."""
    return mujoco.MjModel.from_xml_string(to_xml(root), assets or {})


def build_humanoid(
    body: BodySpec | None = None, variant: Variant = "full", **kwargs
) -> mujoco.MjModel:
    """Compile the humanoid (default: the neutral body) as a standalone model."""
    from smplx_assets.humanoid.body import neutral_body

    return compile_model(humanoid_mjcf(body or neutral_body(), variant, **kwargs))
