import importlib

import numpy as np
import pytest
import trimesh

from hoi_envs.metrics.hand_shapes import Box, Capsule, ConvexPiece, MeshShape, Sphere
from hoi_envs.metrics.sdf import ObjectSDF

# NOTE: the package re-exports the function `interpenetration`, which shadows the submodule
# attribute of the same name; import_module goes through sys.modules instead.
ip = importlib.import_module("hoi_envs.metrics.interpenetration")

HALF = 0.05  # object: cube of 10 cm
PITCH = ip.DEFAULT_VOXEL_PITCH


@pytest.fixture(scope="module")
def cube():
    return trimesh.creation.box((2 * HALF,) * 3)


@pytest.fixture(scope="module")
def cube_sdf(cube):
    return ObjectSDF.from_mesh(cube, resolution=20)


def test_constants_pinned():
    assert ip.DEFAULT_VOXEL_PITCH == 0.002
    assert ip.EVAL_FRAMES == 5


def test_sdf_grid_matches_exact_sphere_sdf(rng, tmp_path):
    r = 0.05
    mesh = trimesh.creation.icosphere(subdivisions=3, radius=r)
    sdf = ObjectSDF.from_mesh(mesh, resolution=24)
    dirs = rng.normal(size=(500, 3))
    dirs /= np.linalg.norm(dirs, axis=1, keepdims=True)
    pts = dirs * rng.uniform(r - 0.015, r + 0.015, (500, 1))
    exact = np.linalg.norm(pts, axis=1) - r
    assert np.abs(sdf(pts) - exact).max() < 1e-3
    assert np.mean(np.sign(sdf(pts)) == np.sign(exact)) > 0.97
    # Outside the grid: still positive and about the true distance.
    far = np.array([[0.3, 0.0, 0.0]])
    assert sdf(far)[0] == pytest.approx(0.25, abs=2e-3)
    sdf.to_npz(tmp_path / "sphere.npz")
    loaded = ObjectSDF.from_npz(tmp_path / "sphere.npz")
    np.testing.assert_array_equal(loaded(pts), sdf(pts))


def test_box_half_sunk_into_cube(cube, cube_sdf):
    hand = Box(np.array([0.0, 0.0, HALF]), np.eye(3), np.array([0.02, 0.02, 0.02]))
    res = ip.interpenetration(hand, cube_sdf)
    assert res.volume == pytest.approx(0.04 * 0.04 * 0.02, rel=0.05)
    assert res.depth == pytest.approx(0.02, abs=5e-4)
    # Same box as a convex trimesh piece, as a (winding-number) mesh, and with FCL.
    box_mesh = trimesh.creation.box((0.04,) * 3)
    box_mesh.apply_translation([0.0, 0.0, HALF])
    for h in ([box_mesh], box_mesh):
        other = ip.interpenetration(h, cube_sdf, broad_phase=ip.FclBroadPhase(cube))
        assert other.volume == pytest.approx(res.volume, rel=0.05)
        assert other.depth == pytest.approx(0.02, abs=5e-4)


def test_object_pose_moves_the_object(cube_sdf):
    hand = Box(np.array([0.0, 0.0, HALF]), np.eye(3), np.array([0.02, 0.02, 0.02]))
    lifted = ip.interpenetration(hand, cube_sdf, object_translation=np.array([0.0, 0.0, 0.01]))
    assert lifted.volume == pytest.approx(0.04 * 0.04 * 0.03, rel=0.05)
    assert lifted.depth == pytest.approx(0.03, abs=5e-4)


def test_overlapping_pieces_are_not_counted_twice(cube_sdf):
    a, inner = Sphere(np.zeros(3), 0.01), Sphere(np.zeros(3), 0.005)
    res = ip.interpenetration([a, a, inner], cube_sdf)
    assert res.volume == pytest.approx(4 / 3 * np.pi * 0.01**3, rel=0.08)
    # Deepest vertex: on the inner sphere; cube depth of p is HALF - max_i |p_i|.
    pts = np.concatenate([s.surface_points() for s in (a, inner)])
    assert res.depth == pytest.approx(np.max(HALF - np.abs(pts).max(axis=1)), abs=5e-4)


def test_capsule_fully_inside_has_its_volume(cube_sdf):
    cap = Capsule.from_endpoints(np.array([-0.02, 0.0, 0.0]), np.array([0.02, 0.01, 0.0]), 0.008)
    exact = np.pi * 0.008**2 * 2 * cap.half_length + 4 / 3 * np.pi * 0.008**3
    assert ip.interpenetration(cap, cube_sdf).volume == pytest.approx(exact, rel=0.08)


def test_separated_hand_has_zero_and_fcl_agrees(cube, cube_sdf):
    bp = ip.FclBroadPhase(cube)
    near = Box(np.array([0.0, 0.0, HALF + 0.021]), np.eye(3), np.array([0.02, 0.02, 0.02]))
    res = ip.interpenetration(near, cube_sdf, broad_phase=bp)
    assert res == ip.Interpenetration(0.0, 0.0)
    assert not bp.collides(near)
    assert bp.collides(Sphere(np.zeros(3), 0.001))  # fully inside: solid, not surface test
    piece = ConvexPiece.from_trimesh(trimesh.creation.icosphere(1, 0.01), None, [0, 0, 0.3])
    assert ip.interpenetration(piece, cube_sdf).volume == 0.0


def test_mesh_shape_contains_uses_winding_number():
    mesh = trimesh.creation.icosphere(subdivisions=2, radius=0.02)
    shape = MeshShape(mesh)
    pts = np.array([[0.0, 0.0, 0.0], [0.0, 0.0, 0.019], [0.0, 0.0, 0.021], [0.1, 0.0, 0.0]])
    assert shape.contains(pts).tolist() == [True, True, False, False]


def test_frame_protocol_helpers():
    np.testing.assert_array_equal(ip.approach_frames(100), [95, 96, 97, 98, 99])
    np.testing.assert_array_equal(ip.approach_frames(3), [0, 1, 2])
    np.testing.assert_array_equal(ip.manipulation_frames(100, 181), [100, 120, 140, 160, 180])
    np.testing.assert_array_equal(ip.manipulation_frames(10, 13), [10, 11, 12])
    mean = ip.mean_interpenetration([ip.Interpenetration(1.0, 0.5), ip.Interpenetration(3.0, 0)])
    assert mean == ip.Interpenetration(2.0, 0.25)


def test_errors(cube_sdf):
    with pytest.raises(ValueError, match="hand must be"):
        ip.interpenetration([], cube_sdf)
    with pytest.raises(ValueError, match=r"hand\[1\]"):
        ip.interpenetration([Sphere(np.zeros(3), 0.01), "finger"], cube_sdf)
    with pytest.raises(ValueError, match="pitch"):
        ip.interpenetration(Sphere(np.zeros(3), 0.01), cube_sdf, pitch=0.0)
    with pytest.raises(ValueError, match="points"):
        ip.interpenetration(Sphere(np.zeros(3), 0.01), cube_sdf, points=np.zeros((3, 2)))
    with pytest.raises(ValueError, match="start < end"):
        ip.manipulation_frames(5, 5)
    with pytest.raises(ValueError, match="n_frames"):
        ip.approach_frames(0)
    with pytest.raises(ValueError, match="results"):
        ip.mean_interpenetration([])
    with pytest.raises(ValueError, match="watertight"):
        ObjectSDF.from_mesh(trimesh.Trimesh([[0, 0, 0], [1, 0, 0], [0, 1, 0]], [[0, 1, 2]]))
