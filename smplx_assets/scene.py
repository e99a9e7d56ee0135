"""Scene builder: floor, a floating table (box), one object and the humanoid.

The table is a mocap body (static for the physics, movable by the env at reset: the paper
moves the table with the object's position noise). The object is a free body whose
collision geometry is its convex pieces; an equality weld ``object_fix`` (inactive by
default; its ``eq_data[3:10]`` is the fixed world pose) fixes it in place for the paper's
first training stage.

Collision rules (paper appendix B.1): no human-table contacts; no hand self-collision in the
HOI scene unless asked for; the object collides with everything.

Scenes are plain MJCF: :func:`scene_mjcf` returns the element (write it with
:func:`smplx_assets.humanoid.mjcf.to_xml`), :func:`build_scene` compiles it.
"""

from __future__ import annotations

import xml.etree.ElementTree as ET
from dataclasses import dataclass, field
from pathlib import Path
from typing import TYPE_CHECKING

import mujoco
import numpy as np

from smplx_assets.contact import ContactModel, contact_model
from smplx_assets.humanoid.body import BodySpec, neutral_body
from smplx_assets.humanoid.mjcf import BITS, SolverOptions, Variant, _f, _v, humanoid_mjcf

if TYPE_CHECKING:
    from smplx_assets.objects.library import ObjectAsset

TABLE_HEIGHT: float = 0.75
"""Default table-top height (m): a standard dining/office table."""

TABLE_HALF_SIZE: tuple[float, float, float] = (0.35, 0.30, 0.02)
"""Default table half extents (m): 70 x 60 x 4 cm top, no legs (the paper's floating box)."""

TABLE_DISTANCE: float = 0.8
"""Default distance (m) from the humanoid's root to the table centre, in front (-y)."""


@dataclass(frozen=True)
class SceneConfig:
    """What goes into a scene.

    Attributes:
        variant: Humanoid variant (``"full"`` for the HOI scene).
        body: Body shape (default: the neutral body at 1.70 m).
        object: Processed object, or ``None`` for no object (and no table unless
            ``table`` is set).
        table: Include the table. Default: when there is an object.
        table_height: Table-top height (m).
        table_half_size: Table half extents (m).
        table_pos_xy: Table centre (x, y) in the world (m).
        object_offset_xy: Object position on the table relative to its centre (m).
        hand_self_collision: Finger/palm self-collision (default off except ``hand``).
        floor: Include the floor plane.
        options: Solver options.
        all_contacts: Every geom pair collides (benchmark baseline).
        contact: Contact model or its name (:mod:`smplx_assets.contact`; default
            :data:`~smplx_assets.contact.DEFAULT_CONTACT_MODEL`).
    """

    variant: Variant = "full"
    body: BodySpec | None = None
    object: ObjectAsset | None = None
    table: bool | None = None
    table_height: float = TABLE_HEIGHT
    table_half_size: tuple[float, float, float] = TABLE_HALF_SIZE
    table_pos_xy: tuple[float, float] = (0.0, -TABLE_DISTANCE)
    object_offset_xy: tuple[float, float] = (0.0, 0.0)
    hand_self_collision: bool | None = None
    floor: bool = True
    options: SolverOptions = field(default_factory=SolverOptions)
    all_contacts: bool = False
    contact: ContactModel | str | None = None

    def __post_init__(self) -> None:
        object.__setattr__(self, "contact", contact_model(self.contact))

    @property
    def has_table(self) -> bool:
        """Whether the scene has a table."""
        return self.object is not None if self.table is None else self.table


def _visual(root: ET.Element) -> None:
    vis = ET.SubElement(root, "visual")
    ET.SubElement(vis, "headlight", ambient="0.35 0.35 0.35", diffuse="0.6 0.6 0.6")
    ET.SubElement(vis, "quality", shadowsize="2048")
    ET.SubElement(vis, "global", offwidth="1280", offheight="960")


def _floor(asset: ET.Element, wb: ET.Element, all_contacts: bool) -> None:
    ET.SubElement(
        asset,
        "texture",
        name="grid",
        type="2d",
        builtin="checker",
        rgb1="0.32 0.34 0.38",
        rgb2="0.26 0.28 0.32",
        width="512",
        height="512",
    )
    ET.SubElement(
        asset, "material", name="floor", texture="grid", texrepeat="8 8", reflectance="0.0"
    )
    ET.SubElement(
        wb,
        "geom",
        name="floor",
        type="plane",
        size="0 0 0.05",
        material="floor",
        contype=str(1 if all_contacts else BITS.floor),
        conaffinity=str(0xFFFF if all_contacts else BITS.human | BITS.object),
        condim="3",
    )
    ET.SubElement(wb, "light", name="sun", pos="0 0 4", dir="0 0 -1", directional="true")


def _table(asset: ET.Element, wb: ET.Element, cfg: SceneConfig) -> None:
    ET.SubElement(asset, "material", name="table", rgba="0.55 0.42 0.30 1")
    hx, hy, hz = cfg.table_half_size
    x, y = cfg.table_pos_xy
    body = ET.SubElement(
        wb, "body", name="table", mocap="true", pos=_v((x, y, cfg.table_height - hz))
    )
    ET.SubElement(
        body,
        "geom",
        name="table_top",
        type="box",
        size=_v((hx, hy, hz)),
        material="table",
        contype=str(1 if cfg.all_contacts else BITS.table),
        conaffinity=str(0xFFFF if cfg.all_contacts else BITS.object),
        condim="3",
    )
    ET.SubElement(body, "site", name="table_top_site", pos=_v((0, 0, hz)), size="0.01")


def object_inertial(obj: ObjectAsset) -> tuple[float, np.ndarray]:
    """Mass and full inertia (6,: xx yy zz xy xz yz) about the COM, from the asset.

    The asset's inertia comes from the same solid as its mass (the closed mesh, or the
    union of the convex pieces for open meshes), not from the possibly open visual mesh.
    """
    inertia = np.asarray(obj.inertia, dtype=float)
    full = np.array(
        [inertia[0, 0], inertia[1, 1], inertia[2, 2], inertia[0, 1], inertia[0, 2], inertia[1, 2]]
    )
    # Guard against degenerate thin shells: MuJoCo requires a positive-definite inertia.
    full[:3] = np.maximum(full[:3], obj.mass * 1e-6)
    return obj.mass, full


def _object(asset: ET.Element, wb: ET.Element, eq: ET.Element, cfg: SceneConfig) -> None:
    obj = cfg.object
    assert obj is not None
    ET.SubElement(asset, "material", name="object", rgba="0.25 0.55 0.85 1", specular="0.3")
    ET.SubElement(asset, "mesh", name="object_visual", file=str(Path(obj.visual_mesh)))
    for k, piece in enumerate(obj.collision_meshes):
        ET.SubElement(asset, "mesh", name=f"object_col{k}", file=str(Path(piece)))
    x, y = cfg.table_pos_xy
    ox, oy = cfg.object_offset_xy
    z = cfg.table_height - float(obj.bounds[0][2]) if cfg.has_table else -float(obj.bounds[0][2])
    body = ET.SubElement(wb, "body", name="object", pos=_v((x + ox, y + oy, z + 1e-4)))
    ET.SubElement(body, "freejoint", name="object_root")
    mass, full = object_inertial(obj)
    ET.SubElement(body, "inertial", pos="0 0 0", mass=_f(mass), fullinertia=_v(full))
    ET.SubElement(
        body,
        "geom",
        name="object_visual",
        type="mesh",
        mesh="object_visual",
        material="object",
        contype="0",
        conaffinity="0",
        group="2",
        mass="0",
    )
    for k in range(len(obj.collision_meshes)):
        ET.SubElement(
            body,
            "geom",
            name=f"object_col{k}",
            type="mesh",
            mesh=f"object_col{k}",
            contype=str(1 if cfg.all_contacts else BITS.object),
            conaffinity=str(0xFFFF if cfg.all_contacts else BITS.human | BITS.floor | BITS.table),
            **cfg.contact.object_geom_attributes(),
            mass="0",
            group="3",
            rgba="0.25 0.55 0.85 0.3",
        )
    ET.SubElement(body, "site", name="object_site", size="0.01")
    # NOTE: body1 is the world and body2 the object: then eq_data[3:10] is the object's fixed
    # world pose (pos, quat wxyz); set it at reset to fix the object wherever it was placed.
    # (With body2 omitted, MuJoCo 4 welds the object to an unexpected target.)
    ET.SubElement(eq, "weld", name="object_fix", body1="world", body2="object", active="false")


def look_at_xyaxes(pos: np.ndarray, target: np.ndarray) -> str:
    """MJCF ``xyaxes`` of a camera at ``pos`` looking at ``target`` with z up."""
    fwd = np.asarray(target, float) - np.asarray(pos, float)
    fwd /= np.linalg.norm(fwd)
    right = np.cross(fwd, [0.0, 0.0, 1.0])
    right /= np.linalg.norm(right)
    up = np.cross(right, fwd)
    return _v(np.concatenate([right, up]))


def scene_mjcf(cfg: SceneConfig | None = None, *, include: str | None = None) -> ET.Element:
    """The scene as an MJCF ``<mujoco>`` element.

    Args:
        cfg: What goes into the scene.
        include: Instead of embedding the humanoid, ``<include>`` this model file
            (Menagerie-style ``scene.xml`` next to the humanoid's own file).
    """
    cfg = cfg or SceneConfig()
    body = cfg.body or neutral_body()
    if include is None:
        root = humanoid_mjcf(
            body,
            cfg.variant,
            hand_self_collision=cfg.hand_self_collision,
            options=cfg.options,
            all_contacts=cfg.all_contacts,
            model_name="hoi_scene",
            contact=cfg.contact,
        )
    else:
        root = ET.Element("mujoco", model="hoi_scene")
        ET.SubElement(root, "include", file=include)
        ET.SubElement(root, "asset")
        ET.SubElement(root, "worldbody")
    _visual(root)
    asset = root.find("asset")
    wb = root.find("worldbody")
    assert asset is not None and wb is not None
    eq = ET.Element("equality")
    if cfg.floor:
        _floor(asset, wb, cfg.all_contacts)
    if cfg.has_table:
        _table(asset, wb, cfg)
    if cfg.object is not None:
        _object(asset, wb, eq, cfg)
    if len(eq):
        # MJCF wants <equality> after <worldbody>.
        root.insert(list(root).index(wb) + 1, eq)
    cam_pos = np.array([2.4, -1.6, 1.6])
    ET.SubElement(
        wb,
        "camera",
        name="side",
        pos=_v(cam_pos),
        xyaxes=look_at_xyaxes(cam_pos, np.array([0.0, -0.4, 0.8])),
        mode="fixed",
    )
    return root


def build_scene(cfg: SceneConfig | None = None) -> mujoco.MjModel:
    """Compile a scene."""
    from smplx_assets.humanoid.mjcf import compile_model

    return compile_model(scene_mjcf(cfg))
