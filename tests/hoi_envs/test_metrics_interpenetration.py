import importlib
import itertools

import numpy as np
import pytest
import trimesh

from hoi_envs.metrics.broad_phase import grid_reach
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


# --------------------------------------------------------------------------- FCL stage
# An L-shaped object of two convex boxes (object frame): arm A along x, arm B along y, 4 cm
# tall; the notch is the quadrant x > -0.03, y > -0.03 with its inner corner at (-0.03, -0.03).
L_ARMS = (((0.0, -0.04, 0.0), (0.05, 0.01, 0.02)), ((-0.04, 0.0, 0.0), (0.01, 0.05, 0.02)))


def _box_sdf(points, centre, half):
    q = np.abs(points - np.asarray(centre)) - np.asarray(half)
    return np.linalg.norm(np.maximum(q, 0.0), axis=1) + np.minimum(q.max(axis=1), 0.0)


@pytest.fixture(scope="module")
def l_shape():
    pieces = [trimesh.creation.box(2 * np.asarray(h)).apply_translation(c) for c, h in L_ARMS]

    def sdf(points):
        return np.min([_box_sdf(points, c, h) for c, h in L_ARMS], axis=0)

    bounds = np.array([[-0.05, -0.05, -0.02], [0.05, 0.05, 0.02]])
    grid = ObjectSDF.from_function(sdf, bounds, resolution=40)
    return pieces, grid, ip.FclBroadPhase.for_sdf(grid, pieces, name="L")


def _surrogate_hand(offset, rotation):
    """A palm box and 15 finger capsules (about a 10 cm hand), posed rigidly."""
    shapes = [Box(offset, rotation, np.array([0.01, 0.04, 0.045]))]
    for z in (-0.03, -0.01, 0.01, 0.03, -0.05):
        ang = np.linspace(0.3, 2.4, 4)
        pts = np.stack([0.046 * np.cos(ang) - 0.04, 0.046 * np.sin(ang), np.full(4, z)], axis=1)
        pts = pts @ rotation.T + offset
        shapes += [Capsule.from_endpoints(a, b, 0.008) for a, b in itertools.pairwise(pts)]
    return shapes


def _rotation(rng):
    q, _ = np.linalg.qr(rng.normal(size=(3, 3)))
    return q * np.sign(np.linalg.det(q))


def test_fcl_stage_leaves_iv_and_id_unchanged_over_poses(l_shape, rng):
    _, grid, broad = l_shape
    kinds = {"deep": 0, "contact": 0, "near": 0, "far": 0}
    rejected = 0
    for _ in range(60):
        hand = _surrogate_hand(rng.uniform(-0.09, 0.09, 3), _rotation(rng))
        obj_rot, obj_pos = _rotation(rng), rng.normal(scale=0.005, size=3)
        pose = {"object_rotation": obj_rot, "object_translation": obj_pos}
        pts = np.concatenate([s.surface_points() for s in hand])
        for points in (None, pts):
            plain = ip.interpenetration(hand, grid, points=points, **pose)
            staged = ip.interpenetration(hand, grid, points=points, broad_phase=broad, **pose)
            assert staged == plain
        closest = grid.query_world(pts, obj_rot, obj_pos).min()
        kind = "deep" if closest < -0.004 else "contact" if closest < 0 else "near"
        kinds["far" if closest > 0.02 else kind] += 1
        kept = ip.measured_pieces(hand, grid, broad_phase=broad, **pose)
        cheap = ip.measured_pieces(hand, grid, **pose)
        assert set(kept) <= set(cheap)
        rejected += len(cheap) - len(kept)
    assert min(kinds.values()) >= 3, kinds  # every kind of pose was tried
    assert rejected > 0  # and the FCL stage had pieces to reject


def test_fcl_rejects_a_piece_the_aabb_and_sphere_tests_keep(l_shape):
    pieces, grid, broad = l_shape
    broad.set_object_pose(np.eye(3), np.zeros(3))
    # An 8 cm capsule in the notch pointing at its inner corner: its tip 21 mm from the
    # corner (15 mm from each arm's face minus the radius: 10 mm gap), beyond the grid's
    # reach; its AABB lies in the object's and its bounding sphere reaches into both arms.
    diagonal = np.array([1.0, 1.0, 0.0]) / np.sqrt(2.0)
    corner = np.array([-0.03, -0.03, 0.0])
    tip = corner + 0.021 * diagonal
    finger = Capsule.from_endpoints(tip, tip + 0.08 * diagonal, 0.005)
    gap = 0.021 / np.sqrt(2.0) - 0.005
    assert broad.margin < gap
    assert broad.distance(finger) == pytest.approx(gap, abs=1e-6)
    assert not broad.collides(finger) and not broad.within_margin(finger)
    assert ip.measured_pieces(finger, grid) == [0]
    assert ip.measured_pieces(finger, grid, broad_phase=broad) == []
    assert ip.interpenetration(finger, grid) == ip.Interpenetration(0.0, 0.0)
    # Nearer than the reach it is kept; once it dips into an arm, FCL finds the collision.
    closer = Capsule.from_endpoints(corner + 0.012 * diagonal, corner + 0.09 * diagonal, 0.005)
    assert broad.within_margin(closer) and not broad.collides(closer)
    inside = Capsule.from_endpoints(corner, corner + 0.08 * diagonal, 0.005)
    assert broad.collides(inside) and broad.within_margin(inside)
    # The hull of the whole L would not tell the notch from the object.
    assert ip.FclBroadPhase(trimesh.util.concatenate(pieces)).collides(finger)


def test_grid_reach_covers_what_the_pieces_miss(cube, cube_sdf):
    diagonal = float(np.linalg.norm(cube_sdf.spacing))
    whole = [ConvexPiece.from_trimesh(cube)]
    assert grid_reach(cube_sdf, whole) == pytest.approx(diagonal, abs=1e-9)
    # A decomposition that leaves the cube's upper half out: the reach grows by about it.
    half = trimesh.creation.box((2 * HALF, 2 * HALF, HALF)).apply_translation([0, 0, -HALF / 2])
    gap = grid_reach(cube_sdf, [ConvexPiece.from_trimesh(half)]) - diagonal
    assert HALF - cube_sdf.spacing[2] < gap <= HALF
    # So a box sunk into the left-out half is still measured, as the grid sees it; FCL on
    # the pieces alone, without the reach, would drop it.
    hand = Box(np.array([0.0, 0.0, HALF + 0.01]), np.eye(3), np.array([0.02, 0.02, 0.02]))
    plain = ip.interpenetration(hand, cube_sdf)
    assert plain.volume == pytest.approx(0.04 * 0.04 * 0.01, rel=0.05)
    assert ip.interpenetration(hand, cube_sdf, broad_phase=ip.FclBroadPhase.for_sdf(
        cube_sdf, [half])) == plain  # fmt: skip
    no_reach = ip.FclBroadPhase(None, [half])
    assert ip.interpenetration(hand, cube_sdf, broad_phase=no_reach).volume == 0.0


@pytest.mark.parametrize(
    ("vertices", "match"),
    [
        ([[0, 0, 0], [0.1, 0, 0], [0, 0.1, 0], [0.1, 0.1, 0]], "piece 1 is flat"),
        ([[0, 0, 0], [0.1, 0, 0], [0, 0.1, 0]], "piece 1 has 3 distinct vertices"),
        ([[0, 0, 0], [0.1, 0, 0], [0, 0.1, 0], [0, 0, np.nan]], "piece 1 has non-finite"),
    ],
)
def test_degenerate_object_piece_is_named(cube, cube_sdf, vertices, match):
    faces = [[0, 1, 2], [1, 3, 2]] if len(vertices) == 4 else [[0, 1, 2]]
    bad = trimesh.Trimesh(vertices, faces, process=False)
    with pytest.raises(ValueError, match=f"object 'mug': convex collision {match}"):
        ip.FclBroadPhase(None, [cube, bad], name="mug")
    with pytest.raises(ValueError, match=f"object 'mug': convex collision {match}"):
        ip.FclBroadPhase.for_sdf(cube_sdf, [cube, bad], name="mug")
    with pytest.raises(ValueError, match="'mug' has no convex collision pieces"):
        ip.FclBroadPhase(None, [], name="mug")
