import mujoco
import numpy as np
import pytest

from hoi_envs.metrics import surface
from hoi_envs.metrics.hand_shapes import shapes_from_mujoco

XML = """
<mujoco>
  <asset>
    <mesh name="cube" vertex="-.02 -.02 -.02  .02 -.02 -.02  -.02 .02 -.02  .02 .02 -.02
                               -.02 -.02 .02  .02 -.02 .02  -.02 .02 .02  .02 .02 .02"/>
  </asset>
  <worldbody>
    <geom name="floor" type="plane" size="1 1 .1"/>
    <body name="a" pos="0.3 -0.2 0.5" euler="0.4 0.2 -0.3">
      <freejoint/>
      <geom name="sphere" type="sphere" size="0.05"/>
      <geom name="capsule" type="capsule" size="0.02 0.04" pos="0.1 0 0" euler="0 1.2 0"/>
    </body>
    <body name="b" pos="-0.4 0 0.2">
      <geom name="box" type="box" size="0.03 0.02 0.01"/>
      <geom name="cyl" type="cylinder" size="0.02 0.03" pos="0 0.2 0"/>
      <geom name="ell" type="ellipsoid" size="0.03 0.02 0.01" pos="0 0.4 0"/>
      <geom name="mesh" type="mesh" mesh="cube" pos="0.2 0 0"/>
    </body>
  </worldbody>
</mujoco>
"""


@pytest.fixture(scope="module")
def sim():
    model = mujoco.MjModel.from_xml_string(XML)
    data = mujoco.MjData(model)
    mujoco.mj_forward(model, data)
    return model, data


def _gid(model, name):
    return mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_GEOM, name)


def _local(model, data, pts, g):
    return (pts - data.geom_xpos[g]) @ data.geom_xmat[g].reshape(3, 3)


def test_density_default_pinned():
    assert surface.DEFAULT_DENSITY_PER_M2 == 20_000.0


def test_sphere_points_lie_at_radius_when_posed(sim):
    model, data = sim
    g = _gid(model, "sphere")
    samples = surface.sample_geom_surface_points(model, geom_ids=[g], density_per_m2=5e4)
    pts = surface.posed_points(model, data, samples)
    assert len(pts) == round(4 * np.pi * 0.05**2 * 5e4)
    np.testing.assert_allclose(np.linalg.norm(pts - data.geom_xpos[g], axis=1), 0.05)
    np.testing.assert_allclose(pts.mean(axis=0), data.geom_xpos[g], atol=0.005)


def test_every_primitive_lies_on_its_surface(sim):
    model, data = sim
    samples = surface.sample_geom_surface_points(model, seed=3)
    pts = surface.posed_points(model, data, samples)
    assert _gid(model, "floor") not in samples.geom_ids  # planes skipped
    for name in ("capsule", "box", "cyl", "ell", "mesh"):
        g = _gid(model, name)
        p = _local(model, data, pts[samples.geom_of_point == g], g)
        if name == "capsule":
            z = np.clip(p[:, 2], -0.04, 0.04)
            d = np.linalg.norm(p - np.c_[np.zeros((len(p), 2)), z], axis=1) - 0.02
        elif name == "ell":
            d = np.linalg.norm(p / [0.03, 0.02, 0.01], axis=1) - 1.0
        elif name == "cyl":
            d = np.minimum(
                np.abs(np.hypot(p[:, 0], p[:, 1]) - 0.02), np.abs(np.abs(p[:, 2]) - 0.03)
            )
        else:
            half = np.array([0.03, 0.02, 0.01]) if name == "box" else np.full(3, 0.02)
            d = np.abs(np.abs(p) / half).max(axis=1) - 1.0
        assert np.abs(d).max() < 1e-6, name  # mesh_vert is float32


def test_deterministic_and_body_filter(sim):
    model, _ = sim
    body_b = mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_BODY, "b")
    s1 = surface.sample_geom_surface_points(model, body_ids=[body_b], seed=7)
    s2 = surface.sample_geom_surface_points(model, body_ids=[body_b], seed=7)
    np.testing.assert_array_equal(s1.points_local, s2.points_local)
    assert set(s1.geom_ids) == {_gid(model, n) for n in ("box", "cyl", "ell", "mesh")}


def test_lowest_points_and_mujoco_shapes(sim):
    model, data = sim
    pts = np.array([[[0, 0, 1.0], [1, 0, 0.2], [0, 1, 0.5]], [[0, 0, 0.1], [1, 0, 0.2], [0, 1, 0]]])
    low, idx = surface.lowest_points(pts)
    np.testing.assert_array_equal(idx, [1, 2])
    np.testing.assert_array_equal(low[0], [1, 0, 0.2])
    shapes = shapes_from_mujoco(model, data, [_gid(model, n) for n in ("sphere", "box", "mesh")])
    centres = np.array([data.geom_xpos[_gid(model, n)] for n in ("sphere", "box", "mesh")])
    assert all(s.contains(c[None])[0] for s, c in zip(shapes, centres))
    assert not shapes[1].contains(centres[0][None])[0]


def test_errors(sim):
    model, _ = sim
    with pytest.raises(ValueError, match="unsupported"):
        surface.sample_geom_surface_points(model, geom_ids=[_gid(model, "floor")])
    with pytest.raises(ValueError, match="out of range"):
        surface.sample_geom_surface_points(model, geom_ids=[99])
    with pytest.raises(ValueError, match="density_per_m2"):
        surface.sample_geom_surface_points(model, density_per_m2=0)
    with pytest.raises(ValueError, match="no geoms"):
        surface.sample_geom_surface_points(model, body_ids=[0])
    with pytest.raises(ValueError, match="points"):
        surface.lowest_points(np.zeros((4, 2)))
