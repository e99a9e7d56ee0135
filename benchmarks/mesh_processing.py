"""Object mesh processing: volume of open meshes by three methods, and decomposition cost.

Prints JSON. ``volumes``: for open test shapes (the top of a box, a can and a bottle
removed; a sphere with a cap cut off) the closed volume (truth) against the volume after
:func:`~smplx_assets.objects.mesh.fill_holes`, the convex hull's, and a voxel fill
(``trimesh`` ``voxelized(pitch).fill()``, pitch = 1/64 of the largest extent).
``decomposition``: :func:`~smplx_assets.objects.decomposition.convex_decomposition` of
closed non-convex bodies with CoACD's manifold preprocessing (``auto``, the old setting)
and without it (``off``, used for closed bodies), in the same run: time, piece-union
volume against the body's volume, and how far the pieces reach outside the body's bounds.

Usage: ``python benchmarks/mesh_processing.py``
"""

from __future__ import annotations

import json
import time
import warnings

import numpy as np
import trimesh

from smplx_assets.objects import decomposition as dc
from smplx_assets.objects.library import PRIMITIVES
from smplx_assets.objects.mass import grid_mass_properties
from smplx_assets.objects.mesh import MeshApproximationWarning, repair_mesh


def _drop_top(mesh: trimesh.Trimesh, below: float | None = None) -> trimesh.Trimesh:
    """``mesh`` without its faces above ``below`` (default: the top cap)."""
    z = mesh.triangles_center[:, 2]
    if below is None:
        keep = ~((mesh.face_normals[:, 2] > 0.99) & (z > mesh.bounds[1, 2] - 1e-9))
    else:
        keep = mesh.triangles[:, :, 2].max(axis=1) <= below
    out = trimesh.Trimesh(mesh.vertices, mesh.faces[keep], process=False)
    out.remove_unreferenced_vertices()
    return out


def shapes() -> dict[str, tuple[trimesh.Trimesh, float]]:
    """Open test shapes and their true (closed) volumes (m^3)."""
    box = trimesh.creation.box(extents=(0.07, 0.07, 0.20))
    can = trimesh.creation.cylinder(radius=0.033, height=0.12, sections=48)
    prof = np.array([[0, 0], [0.035, 0], [0.035, 0.17], [0.014, 0.21], [0.014, 0.25], [0, 0.25]])
    bottle = trimesh.creation.revolve(prof, sections=48)
    sphere = trimesh.creation.icosphere(subdivisions=4, radius=0.04)
    cut = _drop_top(sphere, below=0.02)
    # The truth for the cut sphere: the sphere minus the cap above the lowest removed
    # vertex ring, closed by the flat disc (the fan's apex lies on that ring's plane
    # only approximately: the ring is not planar on an icosphere).
    top = float(cut.vertices[:, 2].max())
    h = 0.04 - top
    cap = np.pi * h * h * (3 * 0.04 - h) / 3
    return {
        "open_box": (_drop_top(box), box.volume),
        "open_can": (_drop_top(can), can.volume),
        "open_bottle": (_drop_top(bottle), bottle.volume),
        "cut_sphere": (cut, sphere.volume - cap),
    }


def volumes() -> dict[str, dict[str, float]]:
    """Volume (cm^3) of each open shape by each method, and the truth."""
    out = {}
    for name, (mesh, truth) in shapes().items():
        mesh.apply_translation((0.01, 0.02, -mesh.bounds[0, 2]))  # standing on z = 0
        with warnings.catch_warnings():
            warnings.simplefilter("ignore", MeshApproximationWarning)
            filled = repair_mesh(mesh, name)
        pitch = float(np.max(mesh.extents)) / 64
        voxel = float(mesh.voxelized(pitch).fill().volume)
        out[name] = {
            "truth_cm3": truth * 1e6,
            "fill_holes_cm3": float(filled.volume) * 1e6 if filled.is_watertight else float("nan"),
            "hull_cm3": float(mesh.convex_hull.volume) * 1e6,
            "voxel_fill_cm3": voxel * 1e6,
            "open_surface_cm3": float(abs(mesh.volume)) * 1e6,
        }
    return out


def _decompose(body: trimesh.Trimesh, preprocess: str) -> dict[str, float]:
    import coacd

    p = dc.DecompositionParams()
    coacd.set_log_level("error")
    mesh = dc.decimate(body, p.body_max_faces)
    t = time.perf_counter()
    parts = coacd.run_coacd(
        coacd.Mesh(np.asarray(mesh.vertices, float), np.asarray(mesh.faces, np.int32)),
        threshold=p.threshold, max_convex_hull=p.max_pieces, preprocess_mode=preprocess,
        preprocess_resolution=p.preprocess_resolution, resolution=p.resolution,
        mcts_nodes=p.mcts_nodes, mcts_iterations=p.mcts_iterations,
        mcts_max_depth=p.mcts_max_depth, max_ch_vertex=max(p.max_piece_vertices, 8), seed=p.seed,
    )  # fmt: skip
    seconds = time.perf_counter() - t
    pieces = [trimesh.convex.convex_hull(np.asarray(v)) for v, _ in parts]
    lo = np.min([q.bounds[0] for q in pieces], axis=0)
    hi = np.max([q.bounds[1] for q in pieces], axis=0)
    bulge = max(float(np.max(body.bounds[0] - lo)), float(np.max(hi - body.bounds[1])), 0.0)
    union = grid_mass_properties(pieces, 1.0).volume
    return {
        "seconds": seconds,
        "pieces": len(pieces),
        "union_over_body_volume": union / body.volume,
        "max_bulge_mm": 1000.0 * bulge,
    }


def decomposition() -> dict[str, dict[str, dict[str, float]]]:
    """CoACD with and without its manifold preprocessing on closed non-convex bodies."""
    prof = np.array([[0, 0], [0.035, 0], [0.035, 0.17], [0.014, 0.21], [0.014, 0.25], [0, 0.25]])
    bodies = {
        "mug_procedural_cup": PRIMITIVES["mug_procedural"]().split(only_watertight=False)[1],
        "bottle": trimesh.creation.revolve(prof, sections=48),
    }
    out = {}
    for name, body in bodies.items():
        body = repair_mesh(body, name)
        out[name] = {mode: _decompose(body, mode) for mode in ("auto", "off")}
        out[name]["speedup_off_vs_auto"] = (
            out[name]["auto"]["seconds"] / out[name]["off"]["seconds"]
        )
    return out


if __name__ == "__main__":
    print(json.dumps({"volumes": volumes(), "decomposition": decomposition()}, indent=1))
