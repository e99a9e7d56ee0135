"""The object library: resolving a spec to a processed, cached asset.

Three kinds of source (:mod:`smplx_assets.objects.sources`):

* procedural primitives built with ``trimesh.creation`` (:data:`PRIMITIVES`): ``box``,
  ``cylinder``, ``sphere``, ``capsule`` and ``mug_procedural`` (an open cup on a base with a
  C-shaped handle: non-convex, so it exercises the convex decomposition);
* meshes shipped in pybullet's ``pybullet_data`` (zlib licence): the named ones in
  :data:`PYBULLET_MESHES` and the 1000 ``random_urdfs`` as ``random_000`` ... ``random_999``;
* any user mesh file (.obj/.stl/.ply/.off/.glb/.gltf), or a folder holding exactly one.

:func:`load_object` turns a spec into an :class:`ObjectAsset`: the mesh is validated,
repaired, scaled to metres, decimated, decomposed into convex pieces and weighed at
constant density (:mod:`~smplx_assets.objects.mesh`, :mod:`~smplx_assets.objects.pipeline`),
then cached under a content hash (:mod:`~smplx_assets.objects.cache`). A mesh whose mass
comes from an approximation (holes closed, the outline of a mesh left open, a voxel union
of pieces) warns with
:class:`~smplx_assets.objects.mesh.MeshApproximationWarning`; the method is in the
entry's ``meta.json`` (``mass_method``).

Object frame: metres, z up, origin at the centre of mass. ``bounds[0, 2]`` is the lowest
point of the object (visual or collision), so an object rests on a surface at height h
when its origin is at ``h - bounds[0, 2]``.

Scales: a pybullet mesh uses the ``<mesh scale>`` of the URDF that ships with it where one
exists (mug 1, duck 0.05, teddy 0.1, random objects 0.015), else the table below; every
default object's largest extent lies in 5-20 cm (hand-graspable). ``scale=`` overrides it
(it multiplies the file's raw units). User meshes default to scale 1 (metres).
"""

from __future__ import annotations

import json
import math
import os
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import trimesh

from smplx_assets.common.io import cache_dir as io_cache_dir
from smplx_assets.objects import cache as oc
from smplx_assets.objects import decomposition as dc
from smplx_assets.objects import mesh as mp
from smplx_assets.objects import pipeline as pl
from smplx_assets.objects.mesh import ObjectError
from smplx_assets.objects.sources import PRIMITIVES, PYBULLET_MESHES, Source, list_objects, resolve

__all__ = [
    "DEFAULT_DENSITY",
    "DEFAULT_OBJECTS",
    "PRIMITIVES",
    "PYBULLET_MESHES",
    "ObjectAsset",
    "ObjectError",
    "describe",
    "list_objects",
    "load_object",
]

DEFAULT_DENSITY: float = 700.0
"""Object density (kg/m^3). The paper uses a constant density without stating it; 700 is
light wood / dense plastic foam, giving 0.1-0.4 kg for the default objects (a mug or a toy)."""

DEFAULT_OBJECTS: tuple[str, ...] = (
    "box",
    "cylinder",
    "sphere",
    "mug_procedural",
    "mug",
    "duck",
    "teddy",
    "bunny",
)
"""A handful of objects for tests and benchmarks."""


@dataclass(frozen=True, eq=False)
class ObjectAsset:
    """A processed object, ready for the scene builder.

    Attributes:
        name: Library name (``"mug"``, ``"random_012"``) or the file stem of a user mesh.
        visual_mesh: Decimated mesh (.obj) in the object frame.
        collision_meshes: Convex pieces (.obj) in the object frame; one if the object is
            convex. MuJoCo collides the convex hull of each mesh geom.
        mass: Mass (kg) = volume x density.
        volume: Volume (m^3) of the solid (see :mod:`smplx_assets.objects.mesh`).
        density: Density (kg/m^3).
        bounds: (2, 3) min/max corner of visual and collision geometry in the object frame.
        source: ``"primitive:box"``, ``"pybullet_data:objects/mug.obj"`` or the user path.
        content_hash: sha256 of the source bytes and every processing setting.
        inertia: (3, 3) inertia tensor (kg m^2) about the COM in the object frame, from the
            same solid as ``mass`` (for a body ``<inertial fullinertia>``).
    """

    name: str
    visual_mesh: Path
    collision_meshes: tuple[Path, ...]
    mass: float
    volume: float
    density: float
    bounds: np.ndarray
    source: str
    content_hash: str
    inertia: np.ndarray

    def load_mesh(self) -> trimesh.Trimesh:
        """The visual mesh."""
        return trimesh.load(self.visual_mesh, force="mesh", process=False)

    def load_collision_meshes(self) -> list[trimesh.Trimesh]:
        """The convex collision pieces."""
        return [trimesh.load(p, force="mesh", process=False) for p in self.collision_meshes]

    @property
    def extents(self) -> np.ndarray:
        """Size (3,) of the bounding box (m)."""
        return self.bounds[1] - self.bounds[0]

    def __eq__(self, other: object) -> bool:
        if not isinstance(other, ObjectAsset):
            return NotImplemented
        return (self.name, self.source, self.content_hash) == (
            other.name,
            other.source,
            other.content_hash,
        )

    def __hash__(self) -> int:
        return hash((self.name, self.source, self.content_hash))


def _check_number(name: str, value: float, valid: str, ok: bool) -> None:
    if not ok:
        raise ObjectError(f"{name}={value!r} is invalid: must be {valid}")


def _prepared(src: Source, load: Callable[[], trimesh.Trimesh], scale: float) -> trimesh.Trimesh:
    mesh = mp.repair_mesh(load(), src.label)
    mesh = mp.transform_mesh(mesh, scale, src.rotation)
    mp.check_extent(mesh, src.label, scale)
    return mesh


def _build_entry(
    src: Source,
    entry: oc.CacheEntry,
    scale: float,
    density: float,
    max_faces: int,
    params: dc.DecompositionParams,
) -> None:
    try:
        mesh = _prepared(src, src.load, scale)
        hulls = None
        if src.load_collision is not None:
            # Shipped hull files: one piece per body as stored (no vertex merging, which
            # would fuse hulls that touch).
            raw = mp.transform_mesh(src.load_collision(), scale, src.rotation)
            hulls = dc.hull_pieces(raw, params)
        out = pl.process_mesh(
            mesh,
            density=density,
            max_faces=max_faces,
            params=params,
            collision=hulls,
            label=src.label,
        )
    except ObjectError as exc:
        msg = str(exc)
        raise ObjectError(msg if src.label in msg else f"{src.label!r}: {msg}") from exc
    all_bounds = np.array([out.visual.bounds, *[p.bounds for p in out.pieces]])
    bounds = np.array([all_bounds[:, 0].min(axis=0), all_bounds[:, 1].max(axis=0)])
    with entry.writing() as tmp:
        oc.export_mesh(out.visual, tmp / "visual.obj")
        pieces = []
        for k, piece in enumerate(out.pieces):
            fname = f"collision_{k:02d}.obj"
            oc.export_mesh(piece, tmp / fname)
            pieces.append(fname)
        meta = {
            "processing_version": oc.PROCESSING_VERSION,
            "source_label": src.label,
            "scale": scale,
            "rotation_deg": list(src.rotation),
            "density": density,
            "max_faces": max_faces,
            "decomposition": dc.params_dict(params),
            "decimator": dc.decimator(),
            "volume": out.mass.volume,
            "mass": out.mass.mass,
            "mass_method": out.mass.method,
            "com_in_source_frame": out.mass.com.tolist(),
            "inertia": out.mass.inertia.tolist(),
            "bounds": bounds.tolist(),
            "n_faces": len(out.visual.faces),
            "visual": "visual.obj",
            "collision": pieces,
        }
        (tmp / oc.CacheEntry.META).write_text(json.dumps(meta, indent=1))


def load_object(
    spec: str | os.PathLike,
    *,
    scale: float | None = None,
    density: float = DEFAULT_DENSITY,
    max_faces: int = 2000,
    cache_dir: os.PathLike | None = None,
    decomposition: dc.DecompositionParams | None = None,
) -> ObjectAsset:
    """Resolve a spec to a processed asset, processing it on the first call only.

    Args:
        spec: A name from :func:`list_objects`, or a mesh file path (or a folder with one).
        scale: Multiplier on the file's units (default: the library's scale; 1 for files).
        density: Density (kg/m^3).
        max_faces: Face budget of the visual mesh.
        cache_dir: Cache directory (default ``$HOI_CACHE_DIR/objects`` or ``~/.cache/hoi/objects``).
        decomposition: Convex-decomposition settings (default :class:`DecompositionParams`).

    Returns:
        The asset; its files live in the cache entry ``<cache_dir>/<content_hash>``.

    Raises:
        ObjectError: Unknown name, missing/unreadable/empty file, non-finite vertices, zero
            volume, an extent outside 5 mm - 2 m after scaling, or a bad argument.
    """
    _check_number(
        "density", density, "a finite number > 0 (kg/m^3)", math.isfinite(density) and density > 0
    )
    _check_number(
        "max_faces", max_faces, "an integer >= 4", isinstance(max_faces, int) and max_faces >= 4
    )
    if scale is not None:
        _check_number("scale", scale, "a finite number > 0", math.isfinite(scale) and scale > 0)
    params = decomposition or dc.DecompositionParams()
    src = resolve(spec)
    used_scale = float(scale) if scale is not None else src.scale
    key = oc.content_hash(
        src.key,
        used_scale,
        tuple(src.rotation),
        float(density),
        int(max_faces),
        dc.params_dict(params),
        dc.decimator(),
    )
    entry = oc.CacheEntry(cache_dir if cache_dir is not None else io_cache_dir("objects"), key)
    if not entry.exists():
        _build_entry(src, entry, used_scale, float(density), int(max_faces), params)
    meta = entry.read_meta()
    return ObjectAsset(
        name=src.name,
        visual_mesh=entry.path / meta["visual"],
        collision_meshes=tuple(entry.path / f for f in meta["collision"]),
        mass=float(meta["mass"]),
        volume=float(meta["volume"]),
        density=float(meta["density"]),
        bounds=np.asarray(meta["bounds"], dtype=float),
        source=src.source,
        content_hash=key,
        inertia=np.asarray(meta["inertia"], dtype=float),
    )


def describe(asset: ObjectAsset) -> dict:
    """Summary for the CLI: name, mass, volume, extents, n_faces, n_pieces, source."""
    return {
        "name": asset.name,
        "mass": asset.mass,
        "volume": asset.volume,
        "density": asset.density,
        "extents": [float(x) for x in asset.extents],
        "n_faces": len(asset.load_mesh().faces),
        "n_pieces": len(asset.collision_meshes),
        "source": asset.source,
        "content_hash": asset.content_hash,
    }
