"""Mesh processing for simulation objects: validate, repair, scale, decimate, decompose, weigh.

Every step is a function of meshes in and meshes (or numbers) out; :func:`process_mesh`
chains them and :class:`CacheEntry` writes the result atomically under a content hash.

Pipeline (:func:`process_mesh`):

1. :func:`load_mesh` reads a file (trimesh, ``force="mesh"``: the geometries of a scene are
   concatenated into one mesh) and :func:`validate_mesh` rejects empty meshes and
   non-finite vertices.
2. :func:`repair_mesh` merges duplicate vertices, drops degenerate/duplicate faces, makes
   winding consistent and fills small holes.
3. :func:`transform_mesh` scales and rotates into metres, z up; :func:`check_extent`
   rejects a largest extent outside ``[MIN_EXTENT, MAX_EXTENT]`` (a file in millimetres or
   kilometres).
4. :func:`collision_pieces` splits the mesh into bodies; a convex body
   (:func:`is_convex`: volume / hull volume > ``CONVEX_RATIO``) becomes one piece (its hull),
   a non-convex one goes through CoACD (:func:`convex_decomposition`). Files that ship
   V-HACD hulls as separate bodies (pybullet's ``*_vhacd.obj``, ``teddy2_VHACD_CHs.obj``,
   the random objects) therefore keep their hulls without CoACD; a hull file shipped
   beside a visual mesh (pybullet's URDF collision mesh) goes through :func:`hull_pieces`
   instead, one piece per stored body. Pieces are capped
   (:func:`merge_pieces`) and simplified to few vertices (:func:`simplify_hull`): MuJoCo
   collides the convex hull of each mesh geom anyway.
5. :func:`mass_properties`: a watertight mesh whose bodies do not overlap is integrated
   exactly (divergence theorem); otherwise (open surfaces, or overlapping bodies such as
   V-HACD hulls, whose summed volumes would count the overlaps twice) the solid is taken to
   be the union of the convex collision pieces and integrated on a voxel grid
   (:func:`grid_mass_properties`, about 1% error; also used when hulls are shipped).
   Either way, mass = volume x density.
6. The visual mesh is decimated to ``max_faces`` (:func:`decimate`) and everything is
   moved so the centre of mass is the origin (the object frame).

Quadric decimation needs the ``fast_simplification`` package (used through trimesh);
without it :func:`vertex_cluster_decimate` is the fallback.

NOTE: for an open (non-watertight) mesh the volume is that of the union of its convex
pieces, i.e. what MuJoCo collides with; for a convex open mesh that is its convex hull.
"""

from __future__ import annotations

import contextlib
import hashlib
import json
import os
import shutil
import tempfile
from collections.abc import Iterator, Sequence
from dataclasses import asdict, dataclass
from pathlib import Path

import numpy as np
import trimesh

PROCESSING_VERSION: int = 1
"""Bumped whenever the pipeline's output changes; part of every cache key."""

MIN_EXTENT: float = 0.005
"""Smallest accepted largest extent (m) of a processed object."""

MAX_EXTENT: float = 2.0
"""Largest accepted largest extent (m) of a processed object."""

CONVEX_RATIO: float = 0.95
"""A body whose volume exceeds this fraction of its hull's volume is treated as convex."""

MESH_SUFFIXES: tuple[str, ...] = (".obj", ".stl", ".ply", ".off", ".glb", ".gltf")
"""File types accepted as user meshes."""

MIN_PIECE_FRACTION: float = 1e-3
"""Pieces smaller than this fraction of the total piece volume are dropped."""

MIN_PIECE_VOLUME: float = 1e-10
"""Pieces below this volume (m^3, 0.1 mm^3) are dropped: MuJoCo rejects tiny meshes."""


class ObjectError(ValueError):
    """A mesh file or mesh is unusable; the message names it and says what is valid."""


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


@dataclass(frozen=True)
class MassProperties:
    """Mass properties of a rigid object of constant density.

    Attributes:
        volume: Volume (m^3).
        mass: Mass (kg) = volume x density.
        com: Centre of mass (3,) in the frame of the mesh it was computed from.
        inertia: Inertia tensor (3, 3) about the centre of mass (kg m^2).
        method: ``"exact"`` (watertight mesh) or ``"grid"`` (union of convex pieces).
    """

    volume: float
    mass: float
    com: np.ndarray
    inertia: np.ndarray
    method: str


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


def load_mesh(path: os.PathLike | str) -> trimesh.Trimesh:
    """Read a mesh file into one triangle mesh (scene geometries are concatenated).

    Raises:
        ObjectError: Missing file, unknown type, unreadable or empty file, non-finite vertices.
    """
    p = Path(path)
    if not p.is_file():
        raise ObjectError(f"mesh file {str(p)!r} does not exist")
    if p.suffix.lower() not in MESH_SUFFIXES:
        raise ObjectError(f"mesh file {str(p)!r}: type {p.suffix!r} is not one of {MESH_SUFFIXES}")
    try:
        mesh = trimesh.load(p, force="mesh", process=False)
    except Exception as exc:  # trimesh raises many types for bad files
        raise ObjectError(f"mesh file {str(p)!r} could not be read: {exc}") from exc
    if not isinstance(mesh, trimesh.Trimesh):
        raise ObjectError(f"mesh file {str(p)!r} holds no triangle mesh")
    validate_mesh(mesh, str(p))
    return trimesh.Trimesh(mesh.vertices.copy(), mesh.faces.copy(), process=False)


def validate_mesh(mesh: trimesh.Trimesh, label: str) -> None:
    """Reject meshes no processing can save.

    Args:
        mesh: The mesh.
        label: Name used in the message (the file or object name).

    Raises:
        ObjectError: No faces, faces indexing missing vertices, or non-finite vertices.
    """
    if len(mesh.vertices) == 0 or len(mesh.faces) == 0:
        raise ObjectError(
            f"mesh {label!r} is empty ({len(mesh.vertices)} vertices, {len(mesh.faces)} faces); "
            "a mesh needs at least 4 faces enclosing a volume"
        )
    if not np.isfinite(mesh.vertices).all():
        bad = int((~np.isfinite(mesh.vertices)).any(axis=1).sum())
        raise ObjectError(f"mesh {label!r} has {bad} vertices with non-finite coordinates")
    if mesh.faces.min() < 0 or mesh.faces.max() >= len(mesh.vertices):
        raise ObjectError(f"mesh {label!r} has faces indexing missing vertices")


def repair_mesh(mesh: trimesh.Trimesh) -> trimesh.Trimesh:
    """Merge duplicate vertices, drop degenerate faces, fix winding, fill small holes.

    Returns:
        A repaired copy (it may still be open if holes are too large to fill).
    """
    out = trimesh.Trimesh(mesh.vertices.copy(), mesh.faces.copy(), process=False)
    out.merge_vertices()
    out.update_faces(out.nondegenerate_faces(height=1e-12))
    out.update_faces(out.unique_faces())
    out.remove_unreferenced_vertices()
    trimesh.repair.fix_normals(out, multibody=True)
    if not out.is_watertight:
        trimesh.repair.fill_holes(out)
    return out


def rotation_matrix(rotation_deg: Sequence[float]) -> np.ndarray:
    """Rotation (3, 3) from intrinsic x-y-z Euler angles in degrees."""
    rx, ry, rz = np.radians(np.asarray(rotation_deg, dtype=float))
    cx, sx, cy, sy, cz, sz = np.cos(rx), np.sin(rx), np.cos(ry), np.sin(ry), np.cos(rz), np.sin(rz)
    mx = np.array([[1, 0, 0], [0, cx, -sx], [0, sx, cx]])
    my = np.array([[cy, 0, sy], [0, 1, 0], [-sy, 0, cy]])
    mz = np.array([[cz, -sz, 0], [sz, cz, 0], [0, 0, 1]])
    return mx @ my @ mz


def transform_mesh(
    mesh: trimesh.Trimesh, scale: float, rotation_deg: Sequence[float] = (0.0, 0.0, 0.0)
) -> trimesh.Trimesh:
    """Scale uniformly, then rotate (Euler x-y-z, degrees); returns a copy."""
    v = (mesh.vertices * float(scale)) @ rotation_matrix(rotation_deg).T
    return trimesh.Trimesh(v, mesh.faces.copy(), process=False)


def check_extent(mesh: trimesh.Trimesh, label: str, scale: float) -> None:
    """Reject an absurd size after scaling.

    Raises:
        ObjectError: Largest extent outside ``[MIN_EXTENT, MAX_EXTENT]``; the message names the
            mesh, the extent, the scale and a scale that would give 10 cm.
    """
    ext = float(np.max(mesh.extents))
    if not MIN_EXTENT <= ext <= MAX_EXTENT:
        hint = scale * 0.1 / ext if ext > 0 else float("nan")
        raise ObjectError(
            f"mesh {label!r}: largest extent {ext:.4g} m at scale {scale:g} is outside the "
            f"valid range [{MIN_EXTENT:g}, {MAX_EXTENT:g}] m (scale={hint:.3g} gives 10 cm)"
        )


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


def farthest_points(points: np.ndarray, k: int) -> np.ndarray:
    """Indices of ``k`` points chosen by farthest-point sampling (deterministic)."""
    points = np.asarray(points, dtype=float)
    start = int(np.argmax(np.linalg.norm(points - points.mean(axis=0), axis=1)))
    chosen = [start]
    dist = np.linalg.norm(points - points[start], axis=1)
    for _ in range(min(k, len(points)) - 1):
        nxt = int(np.argmax(dist))
        chosen.append(nxt)
        dist = np.minimum(dist, np.linalg.norm(points - points[nxt], axis=1))
    return np.array(chosen)


def simplify_hull(piece: trimesh.Trimesh, max_vertices: int) -> trimesh.Trimesh:
    """Convex hull of a piece with at most ~``max_vertices`` vertices.

    With quadric decimation, the hull is decimated to ``2 * max_vertices - 4`` faces (the
    face count of a closed triangulated hull with that many vertices) and hulled again;
    without it (vertex clustering shrinks hulls badly), the hull of ``max_vertices``
    farthest-point-sampled hull vertices is used.
    """
    hull = piece.convex_hull
    if len(hull.vertices) <= max_vertices:
        return hull
    try:
        if decimator() == "vertex_cluster":
            points = hull.vertices[farthest_points(hull.vertices, max_vertices)]
        else:
            points = decimate(hull, max(2 * max_vertices - 4, 4)).vertices
        return trimesh.convex.convex_hull(points)
    except Exception:  # reduction collapsed it flat: keep the full hull
        return hull


def convex_decomposition(
    mesh: trimesh.Trimesh, params: DecompositionParams | None = None
) -> list[trimesh.Trimesh]:
    """CoACD approximate convex decomposition of one body (hulls, not yet simplified)."""
    import coacd

    p = params or DecompositionParams()
    coacd.set_log_level("error")
    body = decimate(mesh, p.body_max_faces)
    parts = coacd.run_coacd(
        coacd.Mesh(np.asarray(body.vertices, float), np.asarray(body.faces, np.int32)),
        threshold=p.threshold,
        max_convex_hull=p.max_pieces,
        preprocess_mode="auto",
        preprocess_resolution=p.preprocess_resolution,
        resolution=p.resolution,
        mcts_nodes=p.mcts_nodes,
        mcts_iterations=p.mcts_iterations,
        mcts_max_depth=p.mcts_max_depth,
        max_ch_vertex=max(p.max_piece_vertices, 8),
        seed=p.seed,
    )
    out = []
    for verts, _faces in parts:
        with contextlib.suppress(Exception):  # qhull fails on flat slivers: drop them
            out.append(trimesh.convex.convex_hull(np.asarray(verts)))
    return out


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
    mesh: trimesh.Trimesh, pieces: Sequence[trimesh.Trimesh], density: float
) -> MassProperties:
    """Exact properties for a watertight mesh with disjoint bodies, else grid over pieces.

    Raises:
        ObjectError: Zero or negative volume.
    """
    if mesh.is_watertight and mesh.volume > 0 and not _bodies_overlap(mesh):
        props = exact_mass_properties(mesh, density)
    else:
        props = grid_mass_properties(pieces, density)
    if not props.volume > 0:
        raise ObjectError(f"mesh has non-positive volume {props.volume:g} m^3 after repair")
    return props


def process_mesh(
    mesh: trimesh.Trimesh,
    *,
    density: float,
    max_faces: int,
    params: DecompositionParams | None = None,
    collision: Sequence[trimesh.Trimesh] | None = None,
) -> ProcessedMesh:
    """Run steps 4-6 of the pipeline on a repaired, scaled mesh (metres, z up).

    Args:
        mesh: The visual/solid mesh.
        density: Density (kg/m^3).
        max_faces: Face budget of the visual mesh.
        params: Decomposition settings.
        collision: Convex pieces given with the mesh, in its frame (e.g. :func:`hull_pieces`
            of a shipped V-HACD file); the mass then comes from their union.

    Returns:
        Visual mesh, pieces and mass properties, all in the object frame (origin at COM).
    """
    p = params or DecompositionParams()
    if collision is not None:
        pieces = list(collision)
        props = grid_mass_properties(pieces, density)
    else:
        pieces = collision_pieces(mesh, p)
        props = mass_properties(mesh, pieces, density)
    visual = decimate(mesh, max_faces)
    shift = -props.com
    visual.apply_translation(shift)
    moved = []
    for piece in pieces:
        piece = piece.copy()
        piece.apply_translation(shift)
        moved.append(piece)
    return ProcessedMesh(visual=visual, pieces=tuple(moved), mass=props)


def content_hash(*parts: bytes | str | float | int | dict) -> str:
    """sha256 hex of the parts (bytes as is, everything else by its JSON/repr form)."""
    digest = hashlib.sha256()
    digest.update(f"hoi-objects-v{PROCESSING_VERSION}".encode())
    for part in parts:
        if isinstance(part, bytes):
            data = part
        elif isinstance(part, dict):
            data = json.dumps(part, sort_keys=True).encode()
        else:
            data = repr(part).encode()
        digest.update(len(data).to_bytes(8, "little"))
        digest.update(data)
    return digest.hexdigest()


def params_dict(params: DecompositionParams) -> dict:
    """The decomposition settings as a plain dict (for hashing and metadata)."""
    return asdict(params)


def export_mesh(mesh: trimesh.Trimesh, path: Path) -> None:
    """Write a mesh as a plain OBJ (vertices and faces only)."""
    plain = trimesh.Trimesh(mesh.vertices, mesh.faces, process=False)
    text = trimesh.exchange.obj.export_obj(
        plain, include_normals=False, include_color=False, include_texture=False, digits=9
    )
    path.write_text(text)


class CacheEntry:
    """One content-addressed cache entry: a directory ``<cache>/<key>`` with ``meta.json``.

    Writers fill :meth:`writing`'s temporary directory, which is renamed into place only if
    the block finishes, so readers never see a half-written entry. If another process
    committed the same key first, its entry is kept and ours is discarded.
    """

    META = "meta.json"

    def __init__(self, cache_dir: os.PathLike | str, key: str) -> None:
        self.root = Path(cache_dir)
        self.key = key
        self.path = self.root / key

    def exists(self) -> bool:
        """Whether a complete entry is present."""
        return (self.path / self.META).is_file()

    def read_meta(self) -> dict:
        """The entry's metadata."""
        return json.loads((self.path / self.META).read_text())

    @contextlib.contextmanager
    def writing(self) -> Iterator[Path]:
        """Yield a temporary directory; on success it becomes the entry (atomic rename)."""
        self.root.mkdir(parents=True, exist_ok=True)
        tmp = Path(tempfile.mkdtemp(prefix=f".tmp-{self.key[:12]}-", dir=self.root))
        try:
            yield tmp
            if not (tmp / self.META).is_file():
                raise RuntimeError(f"cache entry {self.key} written without {self.META}")
            if self.path.exists() and not self.exists():
                shutil.rmtree(self.path, ignore_errors=True)  # debris, not an entry
            try:
                os.replace(tmp, self.path)
            except OSError:
                if not self.exists():  # not a lost race: a real failure
                    raise
        finally:
            if tmp.exists():
                shutil.rmtree(tmp, ignore_errors=True)
