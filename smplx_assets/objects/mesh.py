"""Mesh preparation for simulation objects: load, validate, repair (close holes), scale.

Each step is a function of meshes in and meshes out; :mod:`smplx_assets.objects.pipeline`
chains them with the decomposition (:mod:`~smplx_assets.objects.decomposition`) and the
mass properties (:mod:`~smplx_assets.objects.mass`).

:func:`repair_mesh` merges duplicate vertices first, then drops faces that repeat a vertex
and duplicate faces, and drops zero-area faces only where that does not open the mesh (a
zero-area sliver between two T-joined faces is part of a closed surface); it makes the
winding consistent and closes the holes of an open mesh (:func:`fill_holes`), so that an
open can or bottle gets the volume of the closed solid and not that of its open surface.
Holes it cannot close (a boundary that is not a simple loop) are left to
:mod:`~smplx_assets.objects.solid`, which fills the outline on a grid.
"""

from __future__ import annotations

import os
import warnings
from collections.abc import Sequence
from pathlib import Path

import numpy as np
import trimesh

MIN_EXTENT: float = 0.005
"""Smallest accepted largest extent (m) of a processed object."""

MAX_EXTENT: float = 2.0
"""Largest accepted largest extent (m) of a processed object."""

MESH_SUFFIXES: tuple[str, ...] = (".obj", ".stl", ".ply", ".off", ".glb", ".gltf")
"""File types accepted as user meshes."""


class ObjectError(ValueError):
    """A mesh file or mesh is unusable; the message names it and says what is valid."""


class MeshApproximationWarning(UserWarning):
    """A mesh's volume, mass or shape comes from an approximation.

    Raised (as a warning) for filled holes and for a voxel union of convex pieces; the
    message names the mesh and the method.
    """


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
    if p.suffix.lower() == ".stl":
        _check_stl(p)
    try:
        mesh = trimesh.load(p, force="mesh", process=False)
    except Exception as exc:  # trimesh raises many types for bad files
        # NOTE: on undecodable bytes trimesh reaches for optional text-encoding packages,
        # and the ImportError says nothing about the file.
        why = "" if isinstance(exc, ImportError) else f": {exc}"
        raise ObjectError(
            f"mesh file {str(p)!r} is not a readable {p.suffix.lower()} mesh{why}"
        ) from exc
    if not isinstance(mesh, trimesh.Trimesh):
        raise ObjectError(f"mesh file {str(p)!r} holds no triangle mesh")
    validate_mesh(mesh, str(p))
    return trimesh.Trimesh(mesh.vertices.copy(), mesh.faces.copy(), process=False)


def _check_stl(path: Path) -> None:
    """Reject a file that is neither a binary nor an ASCII STL (before trimesh parses it)."""
    data = path.read_bytes()
    if len(data) >= 84:
        n = int(np.frombuffer(data[80:84], dtype="<u4")[0])
        if len(data) == 84 + 50 * n and n > 0:
            return  # binary STL: header, count, 50 bytes per triangle
    head = data[:1024].lstrip()
    if head[:5].lower() == b"solid" and b"facet" in data[:4096]:
        try:
            data.decode("ascii")
            return
        except UnicodeDecodeError:
            pass
    raise ObjectError(
        f"mesh file {str(path)!r} is not an STL mesh: neither binary (84-byte header + 50 "
        f"bytes per triangle; {len(data)} bytes) nor ASCII ('solid ... facet ...')"
    )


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


def _boundary_edges(mesh: trimesh.Trimesh) -> np.ndarray:
    """``(B, 2)`` directed edges ``(u, v)`` of faces whose reverse ``(v, u)`` no face has."""
    e = mesh.faces[:, [0, 1, 1, 2, 2, 0]].reshape(-1, 2)
    n = int(e.max(initial=0)) + 1
    key = e[:, 0].astype(np.int64) * n + e[:, 1]
    rev = e[:, 1].astype(np.int64) * n + e[:, 0]
    return e[~np.isin(rev, key)]


def fill_holes(mesh: trimesh.Trimesh) -> int:
    """Close every hole of ``mesh`` in place by a fan of faces around the hole's centroid.

    Holes are the loops of boundary edges; each boundary edge ``u -> v`` gets the face
    ``(v, u, c)`` with ``c`` the loop's centroid, so the winding continues the mesh's. A
    planar convex hole (a can's missing lid, a box's open top) is closed exactly; a
    curved one by the cone to its centroid. Loops that branch (non-manifold boundary
    vertices) are left open.

    Returns:
        The number of holes closed.
    """
    edges = _boundary_edges(mesh)
    if len(edges) == 0:
        return 0
    nxt: dict[int, int] = {}
    for u, v in edges:
        if u in nxt:  # a vertex starting two boundary edges: not a simple loop
            nxt[u] = -1
        else:
            nxt[int(u)] = int(v)
    verts, faces = [mesh.vertices], [mesh.faces]
    count, n_v, seen = 0, len(mesh.vertices), set()
    for start in list(nxt):
        if start in seen or nxt[start] < 0:
            continue
        loop, u = [start], nxt[start]
        while u != start and u in nxt and nxt[u] >= 0 and u not in seen and len(loop) <= len(nxt):
            loop.append(u)
            u = nxt[u]
        seen.update(loop)
        if u != start or len(loop) < 3:
            continue
        ring = np.array(loop)
        verts.append(mesh.vertices[ring].mean(axis=0, keepdims=True))
        faces.append(np.column_stack([np.roll(ring, -1), ring, np.full(len(ring), n_v)]))
        n_v += 1
        count += 1
    if count:
        mesh.vertices = np.vstack(verts)
        mesh.faces = np.vstack(faces)
    return count


def repair_mesh(mesh: trimesh.Trimesh, label: str = "mesh") -> trimesh.Trimesh:
    """Merge vertices, drop degenerate faces without opening the mesh, fix winding, close holes.

    Order matters (module docstring): vertices are merged before any face is dropped; a
    zero-area face whose three vertices differ is dropped only if the mesh is not
    watertight with it. Holes left are closed by :func:`fill_holes`, with a
    :class:`MeshApproximationWarning` naming ``label``.

    Returns:
        A repaired copy (it may still be open where a hole's boundary is not a simple loop).
    """
    out = trimesh.Trimesh(mesh.vertices.copy(), mesh.faces.copy(), process=False)
    out.merge_vertices()
    f = out.faces
    out.update_faces((f[:, 0] != f[:, 1]) & (f[:, 1] != f[:, 2]) & (f[:, 0] != f[:, 2]))
    out.update_faces(out.unique_faces())
    out.remove_unreferenced_vertices()
    if not out.is_watertight:
        slim = out.copy()
        slim.update_faces(slim.nondegenerate_faces(height=1e-12))
        if len(_boundary_edges(slim)) <= len(_boundary_edges(out)):
            out = slim
            out.remove_unreferenced_vertices()
    trimesh.repair.fix_normals(out, multibody=True)
    if not out.is_watertight:
        before = len(_boundary_edges(out))
        holes = fill_holes(out)
        out = trimesh.Trimesh(out.vertices, out.faces, process=False)
        trimesh.repair.fix_normals(out, multibody=True)
        if holes:
            warnings.warn(
                f"{label}: {holes} hole(s) ({before} open edges) closed by fans to their "
                f"centroids; the volume and mass are those of the closed solid"
                + ("" if out.is_watertight else " (some edges are still open)"),
                MeshApproximationWarning,
                stacklevel=2,
            )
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
            mesh, the extent, the scale, a scale that would give 10 cm and where a scale
            is accepted (``--scale`` of ``python -m smplx_assets objects info``, ``scale=`` of
            ``load_object``; commands without a scale option need the file in metres).
    """
    ext = float(np.max(mesh.extents))
    if not MIN_EXTENT <= ext <= MAX_EXTENT:
        if ext > 0:
            hint = f"{scale * 0.1 / ext:.3g}"
            fix = (
                f"scale {hint} gives 10 cm: pass '--scale {hint}' to 'python -m smplx_assets "
                f"objects info' or 'python -m hoi_agents.synthesize', object_scale={hint} to "
                f"FullBodyGrasp-v0 or scale={hint} to load_object, or save the mesh in metres "
                "for commands without a scale option"
            )
        else:
            fix = "the mesh is a single point"
        raise ObjectError(
            f"mesh {label!r}: largest extent {ext:.4g} m at scale {scale:g} is outside the "
            f"valid range [{MIN_EXTENT:g}, {MAX_EXTENT:g}] m; {fix}"
        )
