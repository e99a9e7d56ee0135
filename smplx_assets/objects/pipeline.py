"""The object pipeline after repair: collision pieces, mass properties, visual mesh.

:func:`process_mesh` runs, on a repaired mesh in metres (z up): the closed solid of a mesh
still open after repair (:mod:`~smplx_assets.objects.solid`), the solid's convex collision
pieces (:mod:`~smplx_assets.objects.decomposition`) and mass properties
(:mod:`~smplx_assets.objects.mass`), the decimated visual mesh (of the mesh as given), and
moves everything so the centre of mass is the origin (the object frame).
"""

from __future__ import annotations

import dataclasses
import warnings
from collections.abc import Sequence
from dataclasses import dataclass

import trimesh

from smplx_assets.objects.decomposition import DecompositionParams, collision_pieces, decimate
from smplx_assets.objects.mass import MassProperties, grid_mass_properties, mass_properties
from smplx_assets.objects.mesh import MeshApproximationWarning
from smplx_assets.objects.solid import closed_solid


@dataclass(frozen=True)
class ProcessedMesh:
    """Output of :func:`process_mesh`, in the object frame (origin at the COM).

    Attributes:
        visual: Decimated visual mesh.
        pieces: Convex collision pieces.
        mass: Mass properties (``com`` is the offset removed from the input frame).
    """

    visual: trimesh.Trimesh
    pieces: tuple[trimesh.Trimesh, ...]
    mass: MassProperties


def process_mesh(
    mesh: trimesh.Trimesh,
    *,
    density: float,
    max_faces: int,
    params: DecompositionParams | None = None,
    collision: Sequence[trimesh.Trimesh] | None = None,
    label: str = "mesh",
) -> ProcessedMesh:
    """Pieces, mass and visual mesh of a repaired, scaled mesh (metres, z up).

    A mesh that is not watertight is replaced, for the pieces and the mass, by the solid
    its outline encloses (:func:`~smplx_assets.objects.solid.closed_solid`; mass method
    ``"outline"``); the visual mesh stays the mesh as given.

    Args:
        mesh: The visual/solid mesh.
        density: Density (kg/m^3).
        max_faces: Face budget of the visual mesh.
        params: Decomposition settings.
        collision: Convex pieces given with the mesh, in its frame (e.g. :func:`hull_pieces`
            of a shipped V-HACD file); the mass then comes from their union.
        label: Name used in warnings (the file or object name).

    Returns:
        Visual mesh, pieces and mass properties, all in the object frame (origin at COM).
    """
    p = params or DecompositionParams()
    if collision is not None:
        pieces = list(collision)
        warnings.warn(
            f"{label}: volume and mass from the voxel union of the {len(pieces)} convex "
            "pieces shipped with it (about 1% error)",
            MeshApproximationWarning,
            stacklevel=2,
        )
        props = grid_mass_properties(pieces, density)
    else:
        solid = closed_solid(mesh, label)
        pieces = collision_pieces(solid, p)
        props = mass_properties(solid, pieces, density, label)
        if solid is not mesh:
            props = dataclasses.replace(props, method="outline")
    visual = decimate(mesh, max_faces)
    shift = -props.com
    visual.apply_translation(shift)
    moved = []
    for piece in pieces:
        piece = piece.copy()
        piece.apply_translation(shift)
        moved.append(piece)
    return ProcessedMesh(visual=visual, pieces=tuple(moved), mass=props)
