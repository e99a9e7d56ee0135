import numpy as np
import pytest
import trimesh

from hoi_envs.metrics import ObjectSDF, contact
from hoi_envs.metrics.surface import sample_sphere

R = 0.05


@pytest.fixture(scope="module")
def sphere_sdf():
    return ObjectSDF.from_function(
        lambda p: np.linalg.norm(p, axis=1) - R, np.array([[-R] * 3, [R] * 3]), resolution=32
    )


def test_threshold_pinned():
    assert contact.CONTACT_THRESHOLD == 0.005


def test_points_on_near_far_and_inside(sphere_sdf, rng):
    dirs = sample_sphere(1.0, 40, rng)
    on, near, far = R * dirs[:10], (R + 0.004) * dirs[10:20], (R + 0.02) * dirs[20:30]
    inside = (R - 0.02) * dirs[30:]
    pts = np.concatenate([on, near, far, inside])
    assert contact.contact_ratio(pts, sphere_sdf) == pytest.approx(0.75)
    assert contact.contact_ratio(far, sphere_sdf) == 0.0
    # Averaged over frames: 1.0 and 0.0.
    assert contact.contact_ratio(np.stack([near, far]), sphere_sdf) == pytest.approx(0.5)


def test_mesh_and_grid_agree(rng):
    mesh = trimesh.creation.icosphere(subdivisions=2, radius=R)
    grid = ObjectSDF.from_mesh(mesh, resolution=16)
    pts = sample_sphere(1.0, 60, rng) * rng.uniform(R - 0.01, R + 0.015, (60, 1))
    pts = pts[np.abs(np.linalg.norm(pts, axis=1) - R - 0.005) > 0.0015]  # avoid ties
    assert contact.contact_ratio(pts, mesh) == pytest.approx(contact.contact_ratio(pts, grid))
    d = contact.signed_distance(np.zeros((1, 3)), mesh)
    assert d[0] < -0.04  # negative inside, unlike trimesh's own convention


def test_errors(sphere_sdf):
    with pytest.raises(ValueError, match="hand_points"):
        contact.contact_ratio(np.zeros((4, 2)), sphere_sdf)
    with pytest.raises(ValueError, match="hand_points"):
        contact.contact_ratio(np.zeros((0, 3)), sphere_sdf)
    with pytest.raises(ValueError, match="threshold"):
        contact.contact_ratio(np.zeros((4, 3)), sphere_sdf, threshold=-1.0)
    with pytest.raises(ValueError, match="ObjectSDF or trimesh"):
        contact.contact_ratio(np.zeros((4, 3)), "sphere")
