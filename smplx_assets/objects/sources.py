"""Where object meshes come from: procedural primitives, ``pybullet_data``, user files.

* procedural primitives built with ``trimesh.creation`` (:data:`PRIMITIVES`): ``box``,
  ``cylinder``, ``sphere``, ``capsule`` and ``mug_procedural`` (an open cup on a base with a
  C-shaped handle: non-convex, so it exercises the convex decomposition);
* meshes shipped in pybullet's ``pybullet_data`` (zlib licence): the named ones in
  :data:`PYBULLET_MESHES` and the 1000 ``random_urdfs`` as ``random_000`` ... ``random_999``;
* any user mesh file (.obj/.stl/.ply/.off/.glb/.gltf), or a folder holding exactly one.

:func:`resolve` turns a spec (name or path) into a :class:`Source`: how to load the raw
mesh, the bytes that key the cache, and the default scale and rotation.
"""

from __future__ import annotations

import functools
import os
import re
import xml.etree.ElementTree as ET
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import trimesh

from smplx_assets.objects import mesh as mp
from smplx_assets.objects.mesh import ObjectError

# --------------------------------------------------------------------------- primitives


def _box() -> trimesh.Trimesh:
    return trimesh.creation.box(extents=(0.08, 0.06, 0.05))


def _cylinder() -> trimesh.Trimesh:
    return trimesh.creation.cylinder(radius=0.03, height=0.10, sections=32)


def _sphere() -> trimesh.Trimesh:
    return trimesh.creation.icosphere(subdivisions=3, radius=0.035)


def _capsule() -> trimesh.Trimesh:
    return trimesh.creation.capsule(height=0.08, radius=0.025, count=(16, 16))


def _mug_procedural() -> trimesh.Trimesh:
    """Open cup (annulus on a disc base) with a C-shaped box handle; bodies touch only."""
    r_in, r_out, wall_h, base_h = 0.033, 0.038, 0.085, 0.007
    # NOTE: the base is 0.5 mm narrower than the wall so no edge is shared by four faces
    # (trimesh would split the base's cap off as an open body).
    base = trimesh.creation.cylinder(radius=r_out - 0.0005, height=base_h, sections=32)
    base.apply_translation((0, 0, base_h / 2))
    wall = trimesh.creation.annulus(r_min=r_in, r_max=r_out, height=wall_h, sections=32)
    wall.apply_translation((0, 0, base_h + wall_h / 2))
    t, reach, w = 0.008, 0.030, 0.012  # bar thickness, handle reach, handle width
    z_low, z_high = base_h + 0.015 + t / 2, base_h + wall_h - 0.012 - t / 2  # arm centres
    arms = []
    for z in (z_low, z_high):  # arms run from the wall to the upright bar
        arm = trimesh.creation.box(extents=(reach - t, w, t))
        arm.apply_translation((r_out + (reach - t) / 2, 0, z))
        arms.append(arm)
    bar = trimesh.creation.box(extents=(t, w + 0.002, z_high - z_low + t))  # no shared edges
    bar.apply_translation((r_out + reach - t / 2, 0, (z_low + z_high) / 2))
    return trimesh.util.concatenate([base, wall, *arms, bar])


PRIMITIVES: dict[str, Callable[[], trimesh.Trimesh]] = {
    "box": _box,
    "cylinder": _cylinder,
    "sphere": _sphere,
    "capsule": _capsule,
    "mug_procedural": _mug_procedural,
}
"""Procedural objects (metres, z up): box 8x6x5 cm, cylinder r 3 cm x 10 cm, sphere r 3.5 cm,
capsule r 2.5 cm x 13 cm, mug_procedural 7.6 cm cup (9.2 cm tall) with a 3 cm handle."""


# --------------------------------------------------------------------------- pybullet_data


@dataclass(frozen=True)
class PybulletMesh:
    """A named mesh in ``pybullet_data``.

    Attributes:
        path: Visual mesh, relative to ``pybullet_data.getDataPath()``.
        collision: Collision mesh shipped beside it (convex hulls as separate bodies), if any.
        urdf: URDF whose ``<mesh scale>`` gives the physical scale.
        scale: Default scale when there is no URDF scale.
        rotation: Euler x-y-z (degrees) turning the file's up axis into z.
    """

    path: str
    collision: str | None = None
    urdf: str | None = None
    scale: float = 1.0
    rotation: tuple[float, float, float] = (0.0, 0.0, 0.0)


Y_UP: tuple[float, float, float] = (90.0, 0.0, 0.0)
"""Rotation taking a y-up file to z up."""

PYBULLET_MESHES: dict[str, PybulletMesh] = {
    # Mug: metres already; pybullet pairs it with 6 hull-like collision bodies.
    "mug": PybulletMesh("objects/mug.obj", "objects/mug_col.obj", "objects/mug.urdf"),
    # Duck: the glTF sample duck, y up; URDF scale 0.05 gives 8 cm; V-HACD collision file.
    "duck": PybulletMesh("duck.obj", "duck_vhacd.obj", "duck_vhacd.urdf", rotation=Y_UP),
    # Teddy: 15 V-HACD hulls (the only mesh); URDF scale 0.1 gives 9 cm.
    "teddy": PybulletMesh("teddy2_VHACD_CHs.obj", None, "teddy_vhacd.urdf"),
    # Stanford bunny, y up, 1.5 units tall: 0.06 gives 12 cm.
    "bunny": PybulletMesh("bunny.obj", None, None, scale=0.06, rotation=Y_UP),
    # Torus, 1.5 units across with its axis along y: 0.06 gives a 9 cm ring lying flat.
    "torus": PybulletMesh("torus/torus_textured.obj", None, None, scale=0.06, rotation=Y_UP),
}
"""Named pybullet_data meshes."""

_RANDOM = re.compile(r"random_(\d{3})")

BROKEN_RANDOM: frozenset[str] = frozenset({"random_168"})
"""Random objects whose file is unusable (``168.obj``: every vertex is NaN). They are left out
of :func:`list_objects`; loading one raises :class:`ObjectError`."""


@functools.lru_cache(maxsize=1)
def _pybullet_root() -> Path | None:
    try:
        import pybullet_data
    except ImportError:  # pragma: no cover - pybullet is a hard dependency
        return None
    return Path(pybullet_data.getDataPath())


def _random_entry(index: str) -> PybulletMesh:
    return PybulletMesh(
        f"random_urdfs/{index}/{index}.obj", None, f"random_urdfs/{index}/{index}.urdf"
    )


@functools.lru_cache(maxsize=1)
def _random_names() -> tuple[str, ...]:
    root = _pybullet_root()
    if root is None or not (root / "random_urdfs").is_dir():
        return ()
    names = []
    for d in sorted((root / "random_urdfs").iterdir()):
        if re.fullmatch(r"\d{3}", d.name) and (d / f"{d.name}.obj").is_file():
            names.append(f"random_{d.name}")
    return tuple(names)


def urdf_mesh_scale(urdf: os.PathLike | str, mesh_file: str) -> float | None:
    """Uniform ``<mesh scale>`` of the first mesh in ``urdf`` named ``mesh_file``, if any.

    Non-uniform scales are reduced to their geometric mean.
    """
    try:
        root = ET.parse(urdf).getroot()
    except (OSError, ET.ParseError):
        return None
    for mesh in root.iter("mesh"):
        if Path(mesh.get("filename", "")).name == Path(mesh_file).name and mesh.get("scale"):
            values = [float(s) for s in mesh.get("scale", "").split()]
            return float(np.prod(values) ** (1.0 / len(values)))
    return None


def list_objects() -> list[str]:
    """Every usable library name: primitives, named pybullet meshes, then ``random_NNN``."""
    root = _pybullet_root()
    if root is None:  # pragma: no cover - pybullet is a hard dependency
        return list(PRIMITIVES)
    named = [n for n, e in PYBULLET_MESHES.items() if (root / e.path).is_file()]
    return [*PRIMITIVES, *named, *(n for n in _random_names() if n not in BROKEN_RANDOM)]


# --------------------------------------------------------------------------- resolving


@dataclass(frozen=True)
class Source:
    """What a spec resolved to (raw units, before scaling)."""

    name: str
    source: str
    label: str
    load: Callable[[], trimesh.Trimesh]
    key: bytes
    scale: float
    rotation: tuple[float, float, float] = (0.0, 0.0, 0.0)
    load_collision: Callable[[], trimesh.Trimesh] | None = None


def _pybullet_source(name: str, entry: PybulletMesh) -> Source:
    root = _pybullet_root()
    if root is None:  # pragma: no cover
        raise ObjectError(f"object {name!r} needs pybullet_data (pip install pybullet)")
    path = root / entry.path
    if not path.is_file():
        raise ObjectError(f"object {name!r}: mesh file {str(path)!r} is missing")
    scale = entry.scale
    if entry.urdf is not None:
        scale = urdf_mesh_scale(root / entry.urdf, entry.path) or scale
    key = path.read_bytes()
    load_collision = None
    if entry.collision is not None:
        col = root / entry.collision
        key += b"\0collision\0" + col.read_bytes()
        load_collision = functools.partial(mp.load_mesh, col)
    return Source(
        name=name,
        source=f"pybullet_data:{entry.path}",
        label=str(path),
        load=functools.partial(mp.load_mesh, path),
        key=key,
        scale=scale,
        rotation=entry.rotation,
        load_collision=load_collision,
    )


def _file_source(path: Path) -> Source:
    if path.is_dir():
        meshes = sorted(p for p in path.iterdir() if p.suffix.lower() in mp.MESH_SUFFIXES)
        if len(meshes) != 1:
            raise ObjectError(
                f"folder {str(path)!r} holds {len(meshes)} mesh files "
                f"({[m.name for m in meshes]}); give one file of type {mp.MESH_SUFFIXES}"
            )
        path = meshes[0]
    if not path.is_file():
        raise ObjectError(f"mesh file {str(path)!r} does not exist")
    if path.suffix.lower() not in mp.MESH_SUFFIXES:
        raise ObjectError(
            f"mesh file {str(path)!r}: type {path.suffix!r} is not one of {mp.MESH_SUFFIXES}"
        )
    try:
        key = path.read_bytes()
    except OSError as exc:
        raise ObjectError(f"mesh file {str(path)!r} could not be read: {exc}") from exc
    return Source(
        name=path.stem,
        source=str(path.resolve()),
        label=str(path),
        load=functools.partial(mp.load_mesh, path),
        key=key,
        scale=1.0,
    )


def resolve(spec: str | os.PathLike) -> Source:
    """What a spec (library name, mesh path or folder) refers to.

    Raises:
        ObjectError: Unknown name, or a path that is no usable mesh file (names it).
    """
    if isinstance(spec, os.PathLike):
        return _file_source(Path(spec))
    if not isinstance(spec, str):
        raise ObjectError(f"object spec {spec!r} is neither a library name nor a path")
    if spec in PRIMITIVES:
        mesh = PRIMITIVES[spec]()
        key = mesh.vertices.astype("<f8").tobytes() + mesh.faces.astype("<i8").tobytes()
        return Source(spec, f"primitive:{spec}", spec, PRIMITIVES[spec], key, 1.0)
    if spec in PYBULLET_MESHES:
        return _pybullet_source(spec, PYBULLET_MESHES[spec])
    match = _RANDOM.fullmatch(spec)
    if match:
        if spec not in _random_names():
            raise ObjectError(
                f"object {spec!r} is not in pybullet_data/random_urdfs "
                f"({len(_random_names())} random objects found)"
            )
        return _pybullet_source(spec, _random_entry(match.group(1)))
    path = Path(spec).expanduser()
    if path.exists() or path.suffix.lower() in mp.MESH_SUFFIXES or os.sep in spec:
        return _file_source(path)
    raise ObjectError(
        f"unknown object {spec!r}: valid are the library names "
        f"({', '.join([*PRIMITIVES, *PYBULLET_MESHES])}, random_000..random_999; see "
        f"list_objects()) or a mesh file path of type {mp.MESH_SUFFIXES}"
    )
