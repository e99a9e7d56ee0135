"""The closed solid of an open mesh: its generalized winding number, filled on a grid.

A mesh that is still open after :func:`~smplx_assets.objects.mesh.repair_mesh` (a hole
whose boundary is not a simple loop, open patches, missing faces) has no volume of its
own, and the convex decomposition of its surface follows the surface, not the solid: the
pieces of an open bottle hold a fraction of its volume. :func:`closed_solid` replaces such
a mesh, for volume, mass and decomposition, by the solid its outline encloses:

1. the generalized winding number ``w`` (Jacobson et al. 2013, "Robust inside-outside
   segmentation using generalized winding numbers") of the surface is evaluated at the
   nodes of a grid (:func:`winding_numbers`). ``w`` is 1 inside and 0 outside a closed
   surface; across a hole it falls smoothly from 1 to 0 and is about 1/2 on a planar
   hole's plane, so the level ``w = 1/2`` closes each hole by a surface spanning it.
   Unlike ray parity it is not fooled by holes, and unlike a morphological closing of
   surface voxels it keeps concavities (a handle's hole, a bottle's shoulder) as they are;
2. the level set ``w = 1/2`` is meshed by marching tetrahedra (:func:`marching_tetrahedra`),
   a closed, consistently wound surface whose volume is integrated exactly.

Resolution: :data:`SOLID_RESOLUTION` = 64 cells along the largest extent. The nodes are
interpolated linearly, so the surface lies within half a cell of the level set (1.25 mm
on a 16 cm bottle), and features thinner than about a cell may vanish. The volume comes
out 1-3 % low (a cylinder open at one end: 0.8 %, at both ends, whose holes see each other
so that ``w`` on each hole is a little under 1/2: 3.3 %; a bottle with a neck: 1.9 %);
48 cells double these errors, 96 cells cost three times as long for 0.3-0.7 % less. Each
node costs one solid angle per face, so the surface is decimated to
:data:`WINDING_MAX_FACES` faces first (about 2 s on one core at that budget).
"""

from __future__ import annotations

import itertools
import warnings

import numpy as np
import trimesh

from smplx_assets.objects.decomposition import decimate
from smplx_assets.objects.mesh import MeshApproximationWarning, ObjectError

SOLID_RESOLUTION: int = 64
"""Grid cells along the largest extent of an open mesh's outline (see module docstring)."""

WINDING_MAX_FACES: int = 2000
"""Face budget of the surface whose winding number is evaluated."""

_PAIRS_PER_CHUNK = 200_000  # node-face pairs per vectorised step (fits in the CPU cache)

_CORNERS = np.array([[(k >> a) & 1 for a in range(3)] for k in range(8)])
"""Offsets (8, 3) of a cube's corners; corner ``k`` has bit ``a`` set along axis ``a``."""

_TETS = np.array(
    [[0, 1 << i, (1 << i) | (1 << j), 7] for i, j, _ in itertools.permutations(range(3))]
)
"""The 6 tetrahedra (Freudenthal/Kuhn) of a cube, by corner; neighbouring cubes' split
their shared faces along the same diagonal, so the tetrahedra tile the grid."""


def winding_numbers(triangles: np.ndarray, points: np.ndarray) -> np.ndarray:
    """Generalized winding number of a triangle surface at each point.

    ``w(p) = sum_f Omega_f(p) / (4 pi)`` with ``Omega_f`` the signed solid angle of
    triangle ``f`` seen from ``p`` (Van Oosterom and Strackee's formula).

    Args:
        triangles: ``(F, 3, 3)`` triangle corners, wound counter-clockwise seen from outside.
        points: ``(P, 3)`` query points.

    Returns:
        ``(P,)`` winding numbers: 1 inside a closed surface, 0 outside.
    """
    tri = np.asarray(triangles, dtype=float)
    pts = np.asarray(points, dtype=float)
    corner = [tri[:, k, i] for k in range(3) for i in range(3)]
    out = np.empty(len(pts))
    step = max(1, _PAIRS_PER_CHUNK // max(len(tri), 1))
    for s in range(0, len(pts), step):
        p = pts[s : s + step]
        px, py, pz = p[:, 0:1], p[:, 1:2], p[:, 2:3]
        ax, ay, az = corner[0] - px, corner[1] - py, corner[2] - pz
        bx, by, bz = corner[3] - px, corner[4] - py, corner[5] - pz
        cx, cy, cz = corner[6] - px, corner[7] - py, corner[8] - pz
        la = np.sqrt(ax * ax + ay * ay + az * az)
        lb = np.sqrt(bx * bx + by * by + bz * bz)
        lc = np.sqrt(cx * cx + cy * cy + cz * cz)
        det = ax * (by * cz - bz * cy) + ay * (bz * cx - bx * cz) + az * (bx * cy - by * cx)
        den = (
            la * lb * lc
            + (ax * bx + ay * by + az * bz) * lc
            + (bx * cx + by * cy + bz * cz) * la
            + (cx * ax + cy * ay + cz * az) * lb
        )
        out[s : s + step] = np.arctan2(det, den).sum(axis=1)
    return out / (2.0 * np.pi)


def marching_tetrahedra(
    values: np.ndarray, origin: np.ndarray, pitch: float, level: float
) -> trimesh.Trimesh:
    """Closed surface ``values = level`` of a field sampled on a regular grid.

    Each cube splits into the 6 tetrahedra of :data:`_TETS`; a tetrahedron with nodes on
    both sides gets one triangle (one node apart from the other three) or two (two and
    two), with vertices interpolated linearly on its edges and shared between neighbours
    (one vertex per grid edge), so the surface is closed wherever the grid's border is
    outside. Each triangle is wound to face from the inside (``values > level``) out; the
    winding follows from the tetrahedron's orientation, not from the triangle's (possibly
    degenerate) normal.

    Args:
        values: ``(nx, ny, nz)`` samples at ``origin + pitch * (i, j, k)``.
        origin: ``(3,)`` position of node ``(0, 0, 0)``.
        pitch: Node spacing.
        level: Iso-value; nodes above it are inside.

    Returns:
        The surface (no faces if no tetrahedron crosses the level).
    """
    shape = values.shape
    flat = values.ravel()
    inside = flat > level
    strides = np.array([shape[1] * shape[2], shape[2], 1])
    cubes = np.stack(np.meshgrid(*[np.arange(n - 1) for n in shape], indexing="ij"), axis=-1)
    corners = (cubes.reshape(-1, 1, 3) + _CORNERS[None]) @ strides  # (C, 8) node ids
    n_in = inside[corners].sum(axis=1)
    corners = corners[(n_in > 0) & (n_in < 8)]
    tets = corners[:, _TETS].reshape(-1, 4)
    count = inside[tets].sum(axis=1)
    tets, count = tets[(count > 0) & (count < 4)], count[(count > 0) & (count < 4)]
    # Nodes inside first (a stable sort), then the tetrahedron's orientation in that order.
    nodes = np.take_along_axis(tets, np.argsort(~inside[tets], axis=1, kind="stable"), axis=1)
    lattice = np.stack(np.unravel_index(nodes, shape), axis=-1).astype(float)  # (T, 4, 3)
    positive = np.linalg.det(lattice[:, 1:] - lattice[:, :1]) > 0
    tris, keep_order = [], []
    for k, pick in ((1, [[0, 1], [0, 2], [0, 3]]), (3, [[0, 3], [1, 3], [2, 3]]),
                    (2, [[0, 2], [0, 3], [1, 3]]), (2, [[0, 2], [1, 3], [1, 2]])):  # fmt: skip
        sel = count == k
        tris.append(nodes[sel][:, np.array(pick)])  # (n, 3, 2): each vertex's grid edge
        keep_order.append(positive[sel])
    edges = np.concatenate(tris)
    if len(edges) == 0:
        return trimesh.Trimesh(np.zeros((0, 3)), np.zeros((0, 3), dtype=np.int64), process=False)
    keys, vertex_of = np.unique(np.sort(edges.reshape(-1, 2), axis=1), axis=0, return_inverse=True)
    faces = vertex_of.reshape(-1, 3)
    flip = ~np.concatenate(keep_order)
    faces[flip] = faces[flip][:, ::-1]
    f0, f1 = flat[keys[:, 0]], flat[keys[:, 1]]
    t = ((level - f0) / (f1 - f0))[:, None]
    p0, p1 = (np.stack(np.unravel_index(keys[:, i], shape), axis=-1) for i in (0, 1))
    verts = origin + pitch * (p0 + t * (p1 - p0))
    return trimesh.Trimesh(verts, faces, process=False)


def outline_solid(mesh: trimesh.Trimesh, resolution: int = SOLID_RESOLUTION) -> trimesh.Trimesh:
    """The solid enclosed by a (possibly open) surface: ``w > 1/2`` meshed on a grid.

    Args:
        mesh: The surface, consistently wound (outward or inward: a negative total winding
            number is flipped).
        resolution: Grid cells along the largest extent.

    Returns:
        A closed mesh of the solid.

    Raises:
        ObjectError: The outline encloses no grid node (a flat or degenerate surface).
    """
    surface = decimate(mesh, WINDING_MAX_FACES)
    lo, hi = surface.bounds
    pitch = float(np.max(hi - lo)) / resolution
    origin = lo - pitch
    shape = np.ceil((hi - lo) / pitch).astype(int) + 3
    grid = np.stack(np.meshgrid(*[np.arange(n) for n in shape], indexing="ij"), axis=-1)
    nodes = origin + pitch * grid.reshape(-1, 3)
    w = winding_numbers(surface.triangles, nodes)
    if w.sum() < 0:  # wound inward
        w = -w
    solid = marching_tetrahedra(w.reshape(tuple(shape)), origin, pitch, 0.5)
    if len(solid.faces) == 0:
        raise ObjectError(
            f"the outline of the open mesh ({len(mesh.faces)} faces) encloses no cell of a "
            f"{pitch * 1000:.3g} mm grid: it is flat or degenerate"
        )
    return solid


def closed_solid(
    mesh: trimesh.Trimesh, label: str = "mesh", resolution: int = SOLID_RESOLUTION
) -> trimesh.Trimesh:
    """``mesh`` itself if watertight, else the solid its outline encloses (:func:`outline_solid`).

    The outline case warns (:class:`~smplx_assets.objects.mesh.MeshApproximationWarning`,
    naming ``label``).
    """
    if mesh.is_watertight:
        return mesh
    solid = outline_solid(mesh, resolution)
    warnings.warn(
        f"{label}: the surface is open after repair; volume, mass and collision pieces come "
        f"from the solid its outline encloses (winding number > 1/2 on a {resolution}-cell "
        "grid; the volume comes out 1-3% low)",
        MeshApproximationWarning,
        stacklevel=2,
    )
    return solid
