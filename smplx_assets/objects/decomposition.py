"""Convex collision pieces of an object mesh: hulls of convex bodies, CoACD for the rest.

:func:`collision_pieces` splits the mesh into bodies; a convex body (:func:`is_convex`:
volume / hull volume > ``CONVEX_RATIO``) becomes one piece (its hull), a non-convex one
goes through CoACD (:func:`convex_decomposition`), whose pieces are clipped to the body's
convex hull (CoACD's pieces may bulge out of the surface by up to a sampling cell). Files
that ship V-HACD hulls as separate bodies go through :func:`hull_pieces` instead, one piece
per stored body. Pieces are capped (:func:`merge_pieces`) and simplified to few vertices
(:func:`simplify_hull`, a subset of each piece's hull vertices, so no piece grows): MuJoCo
collides the convex hull of each mesh geom anyway.

Quadric decimation needs the ``fast_simplification`` package (used through trimesh);
without it :func:`vertex_cluster_decimate` is the fallback.
"""

from __future__ import annotations

import contextlib
from collections.abc import Sequence
from dataclasses import asdict, dataclass

import numpy as np
import trimesh

from smplx_assets.objects.mesh import ObjectError

CONVEX_RATIO: float = 0.95
"""A body whose volume exceeds this fraction of its hull's volume is treated as convex."""

MIN_PIECE_FRACTION: float = 1e-3
"""Pieces smaller than this fraction of the total piece volume are dropped."""

MIN_PIECE_VOLUME: float = 1e-10
"""Pieces below this volume (m^3, 0.1 mm^3) are dropped: MuJoCo rejects tiny meshes."""


@dataclass(frozen=True)
class DecompositionParams:
    """CoACD settings and caps on the collision pieces.

    The defaults trade accuracy for speed (a 2k-face mug in well under 10 s on one core);
    CoACD's own defaults (resolution 2000, 150 MCTS iterations) are ~3x slower.

    Attributes:
        threshold: CoACD concavity threshold (smaller: more, tighter pieces).
        max_pieces: Cap on the number of convex pieces of one object.
        max_piece_vertices: Cap on the vertices of each piece (its hull is simplified).
        body_max_faces: A non-convex body is decimated to this many faces before CoACD.
        preprocess_resolution: CoACD manifold-preprocessing voxel resolution.
        resolution: CoACD sampling resolution.
        mcts_iterations: CoACD MCTS iterations.
        mcts_nodes: CoACD MCTS nodes.
        mcts_max_depth: CoACD MCTS depth.
        seed: CoACD random seed (deterministic output).
    """

    threshold: float = 0.08
    max_pieces: int = 16
    max_piece_vertices: int = 32
    body_max_faces: int = 1000
    preprocess_resolution: int = 40
    resolution: int = 1000
    mcts_iterations: int = 40
    mcts_nodes: int = 10
    mcts_max_depth: int = 2
    seed: int = 0


def is_convex(mesh: trimesh.Trimesh, ratio: float = CONVEX_RATIO) -> bool:
    """Whether a watertight body is (nearly) convex: volume / hull volume > ``ratio``.

    Open bodies have no volume and count as non-convex.
    """
    if not mesh.is_watertight:
        return False
    try:
        hull_volume = mesh.convex_hull.volume
    except Exception:  # qhull fails on flat input
        return False
    return hull_volume > 0 and abs(mesh.volume) / hull_volume > ratio


def vertex_cluster_decimate(mesh: trimesh.Trimesh, max_faces: int) -> trimesh.Trimesh:
    """Decimate by vertex clustering on a grid coarsened until ``<= max_faces`` faces remain.

    Used when ``fast_simplification`` (quadric decimation) is not installed. Each grid cell's
    vertices collapse to their mean; faces that degenerate are dropped.
    """
    if len(mesh.faces) <= max_faces:
        return mesh.copy()
    cell = float(np.max(mesh.extents)) / max(np.sqrt(max_faces), 2.0)
    lo = mesh.vertices.min(axis=0)
    out = mesh
    for _ in range(60):
        keys = np.floor((mesh.vertices - lo) / cell).astype(np.int64)
        _, inverse, counts = np.unique(keys, axis=0, return_inverse=True, return_counts=True)
        inverse = inverse.reshape(-1)
        verts = np.zeros((len(counts), 3))
        np.add.at(verts, inverse, mesh.vertices)
        verts /= counts[:, None]
        faces = inverse[mesh.faces]
        keep = (faces[:, 0] != faces[:, 1]) & (faces[:, 1] != faces[:, 2])
        keep &= faces[:, 0] != faces[:, 2]
        out = trimesh.Trimesh(verts, faces[keep], process=False)
        out.update_faces(out.unique_faces())
        out.remove_unreferenced_vertices()
        if len(out.faces) <= max_faces:
            break
        cell *= 1.2
    return out


def decimator() -> str:
    """Which decimator :func:`decimate` uses here (part of every cache key)."""
    try:
        import fast_simplification
    except ImportError:
        return "vertex_cluster"
    return f"fast_simplification-{getattr(fast_simplification, '__version__', '?')}"


def decimate(mesh: trimesh.Trimesh, max_faces: int) -> trimesh.Trimesh:
    """Reduce a mesh to at most ``max_faces`` faces.

    Quadric decimation (``fast_simplification`` through trimesh) when installed, else (or if
    it overshoots) :func:`vertex_cluster_decimate`.
    """
    if len(mesh.faces) <= max_faces:
        return mesh.copy()
    try:
        out = mesh.simplify_quadric_decimation(face_count=max_faces)
        if len(out.faces) > max_faces:
            out = mesh.simplify_quadric_decimation(face_count=int(max_faces * 0.9))
    except ImportError:
        out = mesh
    if len(out.faces) > max_faces or len(out.faces) < 4:
        out = vertex_cluster_decimate(mesh, max_faces)
    return trimesh.Trimesh(out.vertices, out.faces, process=False)


def _plane_offsets(hull: trimesh.Trimesh) -> np.ndarray:
    """``d`` of each face plane ``n . x = d`` of a convex mesh (outward normals ``n``)."""
    return np.einsum("ij,ij->i", hull.face_normals, hull.triangles[:, 0])


def _seed_simplex(points: np.ndarray) -> list[int]:
    """Indices of 4 points spanning a large tetrahedron: extreme, far, off-line, off-plane."""
    a = int(np.argmin(points[:, 0]))
    b = int(np.argmax(np.linalg.norm(points - points[a], axis=1)))
    ab = points[b] - points[a]
    c = int(np.argmax(np.linalg.norm(np.cross(points - points[a], ab), axis=1)))
    n = np.cross(ab, points[c] - points[a])
    d = int(np.argmax(np.abs((points - points[a]) @ n)))
    return [a, b, c, d]


def simplify_hull(piece: trimesh.Trimesh, max_vertices: int) -> trimesh.Trimesh:
    """Convex hull of at most ``max_vertices`` of the vertices of ``piece``'s hull.

    Vertices are inserted greedily (a truncated quickhull): from a seed tetrahedron, the hull
    vertex farthest outside the current hull is added until ``max_vertices`` are chosen or
    every vertex is inside. The result is the hull of a subset of the piece's own hull
    vertices, so it lies inside the piece and never sticks out of the mesh; the greedy order
    keeps the inset small (a 3.5 cm sphere: 4.2 mm at 32 vertices, 1.9 mm at 64). Decimating
    the hull instead (quadric placement puts each vertex where the neighbouring tangent planes
    meet, outside a curved surface) made that sphere's hull stick out by 5 mm.
    """
    hull = piece.convex_hull
    points = np.asarray(hull.vertices, dtype=float)
    if len(points) <= max_vertices:
        return hull
    try:
        chosen = _seed_simplex(points)
        out = trimesh.convex.convex_hull(points[chosen])
        tol = 1e-9 * float(np.max(hull.extents))
        while len(chosen) < max_vertices:
            outside = np.max(points @ out.face_normals.T - _plane_offsets(out), axis=1)
            k = int(np.argmax(outside))
            if outside[k] <= tol:
                break
            chosen.append(k)
            out = trimesh.convex.convex_hull(points[chosen])
        return out
    except Exception:  # qhull fails on a flat seed: keep the full hull
        return hull


def convex_decomposition(
    mesh: trimesh.Trimesh, params: DecompositionParams | None = None
) -> list[trimesh.Trimesh]:
    """CoACD approximate convex decomposition of one body (hulls, not yet simplified)."""
    import coacd

    p = params or DecompositionParams()
    coacd.set_log_level("error")
    body = decimate(mesh, p.body_max_faces)
    # NOTE: CoACD's manifold preprocessing remeshes on a voxel grid, which moves the
    # surface out by up to a cell (5 mm on a 20 cm object at resolution 40); a closed
    # manifold body does not need it.
    closed = body.is_watertight and body.is_winding_consistent
    parts = coacd.run_coacd(
        coacd.Mesh(np.asarray(body.vertices, float), np.asarray(body.faces, np.int32)),
        threshold=p.threshold,
        max_convex_hull=p.max_pieces,
        preprocess_mode="off" if closed else "auto",
        preprocess_resolution=p.preprocess_resolution,
        resolution=p.resolution,
        mcts_nodes=p.mcts_nodes,
        mcts_iterations=p.mcts_iterations,
        mcts_max_depth=p.mcts_max_depth,
        max_ch_vertex=max(p.max_piece_vertices, 8),
        seed=p.seed,
    )
    hull = mesh.convex_hull
    out = []
    for verts, _faces in parts:
        with contextlib.suppress(Exception):  # qhull fails on flat slivers: drop them
            piece = clip_to_hull(trimesh.convex.convex_hull(np.asarray(verts)), hull)
            if piece is not None:
                out.append(piece)
    return out


def clip_to_hull(piece: trimesh.Trimesh, hull: trimesh.Trimesh) -> trimesh.Trimesh | None:
    """The intersection of two convex meshes (``None`` if it has no interior).

    A decomposition piece cut back to the body's convex hull: whatever of it lies outside
    the hull is outside the body too.
    """
    from scipy.optimize import linprog
    from scipy.spatial import HalfspaceIntersection

    faces = np.vstack([piece.face_normals, hull.face_normals])
    offsets = np.concatenate([_plane_offsets(piece), _plane_offsets(hull)])
    # Chebyshev centre: the interior point farthest from every plane (n.x <= d).
    norm = np.linalg.norm(faces, axis=1, keepdims=True)
    res = linprog(
        np.r_[0.0, 0.0, 0.0, -1.0],
        A_ub=np.hstack([faces, norm]),
        b_ub=offsets,
        bounds=[(None, None)] * 3 + [(0.0, None)],
    )
    if not res.success or res.x[3] < 1e-6:
        return None
    inter = HalfspaceIntersection(np.hstack([faces, -offsets[:, None]]), res.x[:3])
    return trimesh.convex.convex_hull(inter.intersections)


def merge_pieces(pieces: Sequence[trimesh.Trimesh], max_pieces: int) -> list[trimesh.Trimesh]:
    """Cap the number of pieces: merge the smallest into the nearest (hull of both)."""
    out = list(pieces)
    while len(out) > max_pieces:
        k = int(np.argmin([p.volume for p in out]))
        small = out.pop(k)
        d = [np.linalg.norm(p.centroid - small.centroid) for p in out]
        j = int(np.argmin(d))
        out[j] = trimesh.convex.convex_hull(np.vstack([out[j].vertices, small.vertices]))
    return out


def collision_pieces(
    mesh: trimesh.Trimesh, params: DecompositionParams | None = None
) -> list[trimesh.Trimesh]:
    """Convex collision pieces of a mesh: hulls of convex bodies, CoACD for the others.

    Raises:
        ObjectError: No piece with positive volume (a flat or degenerate mesh).
    """
    p = params or DecompositionParams()
    bodies = mesh.split(only_watertight=False) if len(mesh.faces) else []
    raw: list[trimesh.Trimesh] = []
    for body in bodies:
        if len(body.faces) < 4:
            continue
        if is_convex(body):
            raw.append(body.convex_hull)
        else:
            raw.extend(convex_decomposition(body, p))
    return _finish_pieces(raw, p)


def hull_pieces(
    mesh: trimesh.Trimesh, params: DecompositionParams | None = None
) -> list[trimesh.Trimesh]:
    """Pieces of a mesh that stores convex hulls as separate bodies (a V-HACD file).

    Bodies are found by shared vertex indices as stored, each replaced by its hull, then
    filtered, capped and simplified as in :func:`collision_pieces`.

    Raises:
        ObjectError: No body with positive volume.
    """
    p = params or DecompositionParams()
    raw = []
    for body in mesh.split(only_watertight=False):
        with contextlib.suppress(Exception):  # qhull fails on flat bodies: drop them
            raw.append(trimesh.convex.convex_hull(body.vertices))
    return _finish_pieces(raw, p)


def _finish_pieces(
    raw: Sequence[trimesh.Trimesh], params: DecompositionParams
) -> list[trimesh.Trimesh]:
    total = sum(max(r.volume, 0.0) for r in raw)
    kept = [r for r in raw if r.volume > max(MIN_PIECE_VOLUME, MIN_PIECE_FRACTION * total)]
    if not kept:
        raise ObjectError(
            "mesh has zero volume (flat or degenerate): no convex piece with volume > 0"
        )
    kept = merge_pieces(kept, params.max_pieces)
    return [simplify_hull(k, params.max_piece_vertices) for k in kept]


def params_dict(params: DecompositionParams) -> dict:
    """The decomposition settings as a plain dict (for hashing and metadata)."""
    return asdict(params)
