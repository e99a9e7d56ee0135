"""Mass properties of an object at constant density: exact for closed meshes, else a grid.

:func:`mass_properties`: a watertight mesh whose bodies do not overlap is integrated
exactly (divergence theorem); otherwise (overlapping bodies such as V-HACD hulls, whose
summed volumes would count the overlaps twice, or an open mesh, which the pipeline closes
first with :mod:`~smplx_assets.objects.solid`) the solid is taken to be the union of the
convex collision pieces and integrated on a voxel grid (:func:`grid_mass_properties`,
about 1% error), with a
:class:`~smplx_assets.objects.mesh.MeshApproximationWarning`. Either way, mass = volume x
density.
"""

from __future__ import annotations

import warnings
from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np
import trimesh

from smplx_assets.objects.mesh import MeshApproximationWarning, ObjectError


@dataclass(frozen=True)
class MassProperties:
    """Mass properties of a rigid object of constant density.

    Attributes:
        volume: Volume (m^3).
        mass: Mass (kg) = volume x density.
        com: Centre of mass (3,) in the frame of the mesh it was computed from.
        inertia: Inertia tensor (3, 3) about the centre of mass (kg m^2).
        method: ``"exact"`` (watertight mesh), ``"grid"`` (union of convex pieces) or
            ``"outline"`` (exact, on the closed solid of an open mesh's outline; set by
            :func:`~smplx_assets.objects.pipeline.process_mesh`).
    """

    volume: float
    mass: float
    com: np.ndarray
    inertia: np.ndarray
    method: str


def _bodies_overlap(mesh: trimesh.Trimesh) -> bool:
    bodies = mesh.split(only_watertight=False)
    boxes = np.array([b.bounds for b in bodies])
    scale = float(np.max(mesh.extents))
    for i in range(len(boxes)):
        for j in range(i + 1, len(boxes)):
            gap = np.minimum(boxes[i, 1], boxes[j, 1]) - np.maximum(boxes[i, 0], boxes[j, 0])
            if (gap > 1e-6 * scale).all():
                return True
    return False


def exact_mass_properties(mesh: trimesh.Trimesh, density: float) -> MassProperties:
    """Mass properties of a watertight mesh (divergence theorem, trimesh)."""
    props = trimesh.triangles.mass_properties(mesh.triangles, density=density)
    inertia = np.asarray(props["inertia"], dtype=float)
    return MassProperties(
        volume=float(props["volume"]),
        mass=float(props["volume"]) * density,
        com=np.asarray(props["center_mass"], dtype=float),
        inertia=inertia,
        method="exact",
    )


def grid_mass_properties(
    pieces: Sequence[trimesh.Trimesh], density: float, resolution: int = 64
) -> MassProperties:
    """Mass properties of the union of convex pieces, integrated on a voxel grid.

    Args:
        pieces: Convex meshes (watertight, outward normals).
        density: Density (kg/m^3).
        resolution: Cells along the largest extent of the union.
    """
    lo = np.min([p.bounds[0] for p in pieces], axis=0)
    hi = np.max([p.bounds[1] for p in pieces], axis=0)
    h = float(np.max(hi - lo)) / resolution
    axes = [np.arange(lo[a] + h / 2, hi[a], h) for a in range(3)]
    grid = np.stack(np.meshgrid(*axes, indexing="ij"), axis=-1).reshape(-1, 3)
    inside = np.zeros(len(grid), dtype=bool)
    for piece in pieces:
        box = np.all((grid >= piece.bounds[0]) & (grid <= piece.bounds[1]), axis=1)
        idx = np.flatnonzero(box & ~inside)
        if len(idx) == 0:
            continue
        normals = piece.face_normals
        offsets = np.einsum("ij,ij->i", normals, piece.triangles[:, 0])
        pts = grid[idx]
        ok = np.ones(len(idx), dtype=bool)
        for n, d in zip(normals, offsets):
            ok &= pts @ n <= d + 1e-12
        inside[idx[ok]] = True
    pts = grid[inside]
    if len(pts) == 0:
        raise ObjectError("convex pieces enclose no grid cell: volume too small")
    cell_mass = density * h**3
    volume = len(pts) * h**3
    com = pts.mean(axis=0)
    r = pts - com
    inertia = cell_mass * (np.eye(3) * np.einsum("ij,ij->", r, r) - r.T @ r)
    inertia += np.eye(3) * len(pts) * cell_mass * h**2 / 6.0  # each cell's own inertia
    return MassProperties(
        volume=volume, mass=volume * density, com=com, inertia=inertia, method="grid"
    )


def mass_properties(
    mesh: trimesh.Trimesh,
    pieces: Sequence[trimesh.Trimesh],
    density: float,
    label: str = "mesh",
) -> MassProperties:
    """Exact properties for a watertight mesh with disjoint bodies, else grid over pieces.

    The grid case warns (:class:`~smplx_assets.objects.mesh.MeshApproximationWarning`,
    naming ``label`` and the reason).

    Raises:
        ObjectError: Zero or negative volume.
    """
    if mesh.is_watertight and mesh.volume > 0 and not _bodies_overlap(mesh):
        props = exact_mass_properties(mesh, density)
    else:
        why = "overlapping bodies" if mesh.is_watertight else "an open surface"
        warnings.warn(
            f"{label}: {why}; volume and mass from the voxel union of its "
            f"{len(pieces)} convex collision pieces (about 1% error)",
            MeshApproximationWarning,
            stacklevel=2,
        )
        props = grid_mass_properties(pieces, density)
    if not props.volume > 0:
        raise ObjectError(f"mesh has non-positive volume {props.volume:g} m^3 after repair")
    return props
