"""Repair of user meshes: open meshes get the closed volume, degenerate faces do not open a
watertight mesh, approximations warn, decomposition pieces stay inside the hull."""

from __future__ import annotations

import warnings
from pathlib import Path

import numpy as np
import pytest
import trimesh

from smplx_assets.objects import decomposition as dc
from smplx_assets.objects.library import load_object
from smplx_assets.objects.mesh import MeshApproximationWarning, fill_holes, repair_mesh


def _open_top(mesh: trimesh.Trimesh) -> trimesh.Trimesh:
    top = (mesh.face_normals[:, 2] > 0.99) & (
        mesh.triangles_center[:, 2] > mesh.bounds[1, 2] - 1e-9
    )
    out = trimesh.Trimesh(mesh.vertices, mesh.faces[~top], process=False)
    out.apply_translation((0.02, -0.01, -mesh.bounds[0, 2]))  # standing on z = 0, off-centre
    return out


def _shapes() -> dict[str, tuple[trimesh.Trimesh, float]]:
    box = trimesh.creation.box(extents=(0.07, 0.07, 0.20))
    can = trimesh.creation.cylinder(radius=0.033, height=0.12, sections=48)
    both = trimesh.creation.cylinder(radius=0.03, height=0.10, sections=32)
    caps = np.abs(both.face_normals[:, 2]) > 0.99
    tube = trimesh.Trimesh(both.vertices, both.faces[~caps], process=False)
    return {"open_box": (_open_top(box), box.volume), "open_can": (_open_top(can), can.volume),
            "tube": (tube, both.volume)}  # fmt: skip


@pytest.mark.parametrize("name", ["open_box", "open_can", "tube"])
def test_open_mesh_gets_the_closed_volume(name, tmp_path: Path):
    mesh, truth = _shapes()[name]
    assert not mesh.is_watertight
    with pytest.warns(MeshApproximationWarning, match="closed by fans"):
        fixed = repair_mesh(mesh, name)
    assert fixed.is_watertight
    assert fixed.volume == pytest.approx(truth, rel=0.01)
    path = tmp_path / f"{name}.stl"
    mesh.export(path)
    with pytest.warns(MeshApproximationWarning, match=f"{name}.stl"):
        asset = load_object(path, cache_dir=tmp_path / "cache")
    assert asset.volume == pytest.approx(truth, rel=0.01)
    assert len(asset.collision_meshes) == 1  # convex once closed: no decomposition
    # No inflation beyond the hull simplification's (under 1 mm).
    np.testing.assert_allclose(asset.extents, mesh.extents, atol=1e-3)


def test_fill_holes_counts_and_keeps_winding():
    mesh, _ = _shapes()["tube"]
    m = mesh.copy()
    assert fill_holes(m) == 2
    assert m.is_watertight and m.is_winding_consistent
    assert fill_holes(m) == 0


def _sliver_box() -> trimesh.Trimesh:
    """A watertight box whose edge a-c is T-joined: one side split at its midpoint m, the
    zero-area face (c, m, a) closing the gap."""
    box = trimesh.creation.box(extents=(0.12, 0.03, 0.18))
    v, f = box.vertices.copy(), box.faces.copy()
    edges = {}
    for k, face in enumerate(f):
        for i in range(3):
            edges.setdefault((face[i], face[(i + 1) % 3]), k)
    a, c = next((u, w) for (u, w) in edges if (w, u) in edges)
    k1, k2 = edges[(a, c)], edges[(c, a)]
    d = next(x for x in f[k1] if x not in (a, c))
    m = len(v)
    v = np.vstack([v, (v[a] + v[c]) / 2])
    faces = [face for k, face in enumerate(f) if k != k1]
    faces += [[a, m, d], [m, c, d], [c, m, a]]
    assert k2 != k1
    return trimesh.Trimesh(v, np.array(faces), process=False)


def test_degenerate_faces_do_not_open_a_watertight_mesh():
    mesh = _sliver_box()
    assert mesh.is_watertight and not mesh.nondegenerate_faces(height=1e-12).all()
    with warnings.catch_warnings():
        warnings.simplefilter("error", MeshApproximationWarning)  # nothing approximated
        fixed = repair_mesh(mesh)
    assert fixed.is_watertight
    assert len(fixed.split(only_watertight=False)) == 1
    assert fixed.volume == pytest.approx(0.12 * 0.03 * 0.18, rel=1e-9)
    assert dc.is_convex(fixed)


def test_clip_to_hull_cuts_a_bulging_piece():
    hull = trimesh.creation.box(extents=(0.04, 0.03, 0.10))
    bulge = trimesh.creation.box(extents=(0.05, 0.03, 0.04))  # 5 mm out on either side
    cut = dc.clip_to_hull(bulge, hull)
    np.testing.assert_allclose(cut.bounds, [[-0.02, -0.015, -0.02], [0.02, 0.015, 0.02]], atol=1e-9)
    far = trimesh.creation.box(extents=(0.01, 0.01, 0.01))
    far.apply_translation((1.0, 0.0, 0.0))
    assert dc.clip_to_hull(far, hull) is None


def test_grid_mass_warns(tmp_path: Path):
    from smplx_assets.objects.mass import mass_properties

    a = trimesh.creation.box(extents=(0.04, 0.04, 0.04))
    b = a.copy()
    b.apply_translation((0.02, 0.0, 0.0))  # overlapping bodies
    both = trimesh.util.concatenate([a, b])
    with pytest.warns(MeshApproximationWarning, match="overlapping bodies"):
        props = mass_properties(both, [a, b.convex_hull], 700.0, "pair")
    assert props.method == "grid"
    assert props.volume == pytest.approx(0.06 * 0.04 * 0.04, rel=0.05)


HULL_TOLERANCE = 1e-3
"""Largest distance (m) a collision piece's vertex may lie outside the object's mesh."""


@pytest.mark.parametrize("name", ["sphere", "capsule", "cylinder", "mug_procedural"])
def test_collision_pieces_stay_inside_the_mesh(name: str):
    from smplx_assets.objects.sources import PRIMITIVES

    asset = load_object(name)
    mesh = asset.load_mesh()
    assert len(mesh.faces) == len(PRIMITIVES[name]().faces)  # the primitive, not decimated
    outside = max(
        float(-trimesh.proximity.signed_distance(mesh, piece.vertices).min())
        for piece in asset.load_collision_meshes()
    )
    assert outside <= HULL_TOLERANCE, f"{name}: a piece sticks out {outside * 1e3:.2f} mm"
