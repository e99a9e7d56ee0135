"""Open meshes get the volume of their outline: winding numbers, marching tetrahedra, and the
pipeline's use of them (volume, mass method, collision pieces)."""

from __future__ import annotations

import json
import warnings
from collections.abc import Callable
from pathlib import Path

import numpy as np
import pytest
import trimesh

from smplx_assets.objects.library import load_object
from smplx_assets.objects.mesh import MeshApproximationWarning
from smplx_assets.objects.solid import (
    SOLID_RESOLUTION,
    closed_solid,
    marching_tetrahedra,
    outline_solid,
    winding_numbers,
)

BOTTLE_PROFILE = np.array([
    [0.0, 0.0], [0.028, 0.0], [0.028, 0.10], [0.024, 0.115], [0.016, 0.125],
    [0.0125, 0.13], [0.0125, 0.16], [0.0, 0.16],
])  # fmt: skip
"""(radius, height) of a 5.6 x 16 cm bottle with a 2.5 cm neck, bottom and mouth on the axis."""


def _cylinder() -> trimesh.Trimesh:
    return trimesh.creation.cylinder(radius=0.03, height=0.10, sections=48)


def _bottle() -> trimesh.Trimesh:
    return trimesh.creation.revolve(BOTTLE_PROFILE, sections=48)


def _without(mesh: trimesh.Trimesh, drop: np.ndarray) -> trimesh.Trimesh:
    out = trimesh.Trimesh(mesh.vertices, mesh.faces[~drop], process=False)
    out.remove_unreferenced_vertices()
    return out


def _one_cap(closed: trimesh.Trimesh) -> trimesh.Trimesh:
    return _without(closed, closed.face_normals[:, 2] > 0.99)


def _no_caps(closed: trimesh.Trimesh) -> trimesh.Trimesh:
    return _without(closed, np.abs(closed.face_normals[:, 2]) > 0.99)


def _bottle_open(closed: trimesh.Trimesh) -> trimesh.Trimesh:
    """The bottle without its bottom and mouth (the fans around the axis)."""
    on_axis = np.linalg.norm(closed.vertices[:, :2], axis=1) < 1e-9
    return _without(closed, on_axis[closed.faces].any(axis=1))


def _bottle_pinched(closed: trimesh.Trimesh) -> trimesh.Trimesh:
    """The open bottle less one wall triangle touching the bottom rim at a single vertex: the
    rim's boundary passes that vertex twice, a hole no fan of faces closes."""
    mesh = _bottle_open(closed)
    on_rim = (np.abs(mesh.vertices[:, 2]) < 1e-9)[mesh.faces].sum(axis=1)
    return _without(mesh, np.arange(len(mesh.faces)) == np.flatnonzero(on_rim == 1)[0])


SHAPES: dict[str, tuple[Callable[[], trimesh.Trimesh], Callable]] = {
    "cylinder_one_cap": (_cylinder, _one_cap),
    "cylinder_no_caps": (_cylinder, _no_caps),
    "bottle": (_bottle, _bottle_open),
    "bottle_pinched": (_bottle, _bottle_pinched),
}
"""Open test meshes: (closed solid of the same outline, how to open it)."""


def _shape(name: str) -> tuple[trimesh.Trimesh, trimesh.Trimesh]:
    make, opened = SHAPES[name]
    closed = make()
    assert closed.is_watertight
    mesh = opened(closed)
    assert not mesh.is_watertight
    return mesh, closed


def test_winding_number_is_one_inside_zero_outside_half_on_a_hole() -> None:
    closed = _cylinder()
    w = winding_numbers(closed.triangles, [[0, 0, 0], [0.02, 0, 0.04], [0.1, 0, 0], [0, 0, 0.2]])
    np.testing.assert_allclose(w, [1, 1, 0, 0], atol=1e-9)
    # Without its top cap, the centre of the missing cap sees the rest of the closed surface,
    # i.e. one minus the cap's half of the full solid angle.
    w_hole = winding_numbers(_one_cap(closed).triangles, [[0, 0, 0.05]])
    np.testing.assert_allclose(w_hole, [0.5], atol=1e-9)


def test_marching_tetrahedra_meshes_a_ball_closed_and_outward() -> None:
    pitch, origin = 0.1, np.full(3, -1.5)
    nodes = origin + pitch * np.stack(np.meshgrid(*[np.arange(31)] * 3, indexing="ij"), axis=-1)
    surface = marching_tetrahedra(1.0 - np.linalg.norm(nodes, axis=-1), origin, pitch, 0.0)
    assert surface.is_watertight and surface.is_winding_consistent
    assert surface.volume == pytest.approx(4 / 3 * np.pi, rel=0.01)  # > 0: faces point out
    radii = np.linalg.norm(surface.vertices, axis=1)
    np.testing.assert_allclose(radii, 1.0, atol=pitch / 2)


@pytest.mark.parametrize("name", list(SHAPES))
def test_outline_solid_has_the_closed_volume(name: str) -> None:
    mesh, closed = _shape(name)
    solid = outline_solid(mesh)
    assert solid.is_watertight and solid.is_winding_consistent
    assert solid.volume == pytest.approx(closed.volume, rel=0.10)
    pitch = float(np.max(closed.extents)) / SOLID_RESOLUTION
    np.testing.assert_allclose(solid.bounds, closed.bounds, atol=pitch)


def test_outline_solid_of_an_inward_wound_mesh() -> None:
    mesh, closed = _shape("bottle")
    inverted = trimesh.Trimesh(mesh.vertices, mesh.faces[:, ::-1], process=False)
    assert outline_solid(inverted).volume == pytest.approx(closed.volume, rel=0.10)


def test_watertight_mesh_is_unchanged() -> None:
    closed = _bottle()
    with warnings.catch_warnings():
        warnings.simplefilter("error", MeshApproximationWarning)
        assert closed_solid(closed, "bottle") is closed


@pytest.mark.parametrize("name", list(SHAPES))
def test_open_mesh_loads_with_the_closed_volume_and_filling_pieces(
    name: str, tmp_path: Path
) -> None:
    mesh, closed = _shape(name)
    path = tmp_path / f"{name}.stl"
    mesh.export(path)
    with pytest.warns(MeshApproximationWarning, match=f"{name}.stl"):
        asset = load_object(path, cache_dir=tmp_path / "cache")
    assert asset.volume == pytest.approx(closed.volume, rel=0.10)
    pieces = sum(p.volume for p in asset.load_collision_meshes())
    assert pieces == pytest.approx(closed.volume, rel=0.15)
    meta = json.loads((asset.visual_mesh.parent / "meta.json").read_text())
    # Fans close simple holes exactly; the pinched rim needs the outline.
    expected = "outline" if name == "bottle_pinched" else "exact"
    assert meta["mass_method"] == expected


def test_pinched_bottle_warns_about_the_outline(tmp_path: Path) -> None:
    mesh, _ = _shape("bottle_pinched")
    path = tmp_path / "pinched.obj"
    mesh.export(path)
    with pytest.warns(MeshApproximationWarning, match=r"pinched\.obj: the surface is open"):
        load_object(path, cache_dir=tmp_path / "cache")
