"""Object library and mesh processing: sizes, masses, errors, cache, MuJoCo loading."""

from __future__ import annotations

import math
import os
from pathlib import Path

import mujoco
import numpy as np
import pytest
import trimesh

from hoi_envs.util.io import cache_dir
from smplx_assets.objects import cache as oc
from smplx_assets.objects import decomposition as dc
from smplx_assets.objects import library as obj
from smplx_assets.objects import mass as ms
from smplx_assets.objects import mesh as mp
from smplx_assets.objects import pipeline as pl
from smplx_assets.objects import sources as srcs
from smplx_assets.objects.library import ObjectError, load_object

BOX = (0.08, 0.06, 0.05)


@pytest.fixture(scope="session")
def cache(tmp_path_factory: pytest.TempPathFactory) -> Path:
    return tmp_path_factory.mktemp("objects_cache")


def _load(name: str, cache: Path, **kw) -> obj.ObjectAsset:
    return load_object(name, cache_dir=cache, **kw)


def _write_obj(path: Path, vertices: np.ndarray, faces: np.ndarray) -> Path:
    lines = [f"v {x:.12g} {y:.12g} {z:.12g}" for x, y, z in vertices]
    lines += [f"f {a + 1} {b + 1} {c + 1}" for a, b, c in faces]
    path.write_text("\n".join(lines) + "\n")
    return path


def _regular_polygon_area(r: float, n: int = 32) -> float:
    return 0.5 * n * r * r * math.sin(2 * math.pi / n)


# --------------------------------------------------------------------------- library


def mp_close(a: float | None, b: float) -> bool:
    return a is not None and abs(a - b) < 1e-12


def test_list_objects_has_primitives_named_and_1000_random() -> None:
    names = obj.list_objects()
    assert names[: len(obj.PRIMITIVES)] == list(obj.PRIMITIVES)
    for name in ("mug", "duck", "teddy", "bunny", "torus", "random_000", "random_999"):
        assert name in names
    assert sum(n.startswith("random_") for n in names) == 1000 - len(srcs.BROKEN_RANDOM)
    assert set(obj.DEFAULT_OBJECTS) <= set(names)
    assert len(set(names)) == len(names)


def test_urdf_scales_are_read() -> None:
    root = srcs._pybullet_root()
    assert root is not None
    assert mp_close(srcs.urdf_mesh_scale(root / "duck_vhacd.urdf", "duck.obj"), 0.05)
    assert mp_close(srcs.urdf_mesh_scale(root / "teddy_vhacd.urdf", "teddy2_VHACD_CHs.obj"), 0.1)
    assert mp_close(
        srcs.urdf_mesh_scale(root / "random_urdfs/012/012.urdf", "random_urdfs/012/012.obj"), 0.015
    )
    assert srcs.urdf_mesh_scale(root / "objects/mug.urdf", "mug.obj") is None


def test_box_volume_mass_inertia_are_analytic(cache: Path) -> None:
    asset = _load("box", cache, density=1000.0)
    a, b, c = BOX
    volume = a * b * c
    assert asset.volume == pytest.approx(volume, rel=1e-9)
    assert asset.mass == pytest.approx(volume * 1000.0, rel=1e-9)
    m = asset.mass
    expected = np.diag([m * (b * b + c * c), m * (a * a + c * c), m * (a * a + b * b)]) / 12
    np.testing.assert_allclose(asset.inertia, expected, rtol=1e-9, atol=1e-15)
    np.testing.assert_allclose(asset.bounds, [[-a / 2, -b / 2, -c / 2], [a / 2, b / 2, c / 2]])
    assert asset.source == "primitive:box"
    assert len(asset.collision_meshes) == 1


@pytest.mark.parametrize("name", obj.DEFAULT_OBJECTS)
def test_default_objects_are_graspable_and_consistent(name: str, cache: Path) -> None:
    asset = _load(name, cache)
    assert asset.name == name
    assert asset.mass == pytest.approx(asset.volume * obj.DEFAULT_DENSITY, rel=1e-12)
    assert 0.05 <= float(np.max(asset.extents)) <= 0.20
    assert 0.01 < asset.mass < 1.0
    assert np.all(asset.bounds[0] < 0) and np.all(asset.bounds[1] > 0)  # COM inside the box
    assert len(asset.load_mesh().faces) <= 2000
    pieces = asset.load_collision_meshes()
    assert 1 <= len(pieces) <= dc.DecompositionParams().max_pieces
    for piece in pieces:
        assert len(piece.vertices) <= 40
        assert piece.volume > 0
    np.testing.assert_allclose(asset.inertia, asset.inertia.T)
    assert np.all(np.linalg.eigvalsh(asset.inertia) > 0)


def test_mug_procedural_is_decomposed_and_weighed_exactly(cache: Path) -> None:
    asset = _load("mug_procedural", cache)
    pieces = asset.load_collision_meshes()
    assert len(pieces) > 1  # non-convex: CoACD pieces for the wall
    r_in, r_out, wall_h, base_h, t, reach, w = 0.033, 0.038, 0.085, 0.007, 0.008, 0.030, 0.012
    base = _regular_polygon_area(r_out - 0.0005) * base_h
    wall = (_regular_polygon_area(r_out) - _regular_polygon_area(r_in)) * wall_h
    z_low, z_high = base_h + 0.015 + t / 2, base_h + wall_h - 0.012 - t / 2
    handle = 2 * (reach - t) * w * t + t * (w + 0.002) * (z_high - z_low + t)
    assert asset.volume == pytest.approx(base + wall + handle, rel=1e-6)
    # Convex pieces cover the solid: their volumes sum to at least the solid's.
    assert sum(p.volume for p in pieces) >= asset.volume * 0.99


def test_assets_compare_by_content(cache: Path) -> None:
    a = _load("sphere", cache)
    b = _load("sphere", cache)
    assert a == b and hash(a) == hash(b)
    assert a != _load("sphere", cache, density=500.0)


def test_describe(cache: Path) -> None:
    asset = _load("cylinder", cache)
    info = obj.describe(asset)
    assert info["name"] == "cylinder"
    assert info["mass"] == asset.mass and info["volume"] == asset.volume
    assert info["n_pieces"] == 1
    assert info["n_faces"] == len(asset.load_mesh().faces)
    assert info["source"] == "primitive:cylinder"
    np.testing.assert_allclose(info["extents"], [0.06, 0.06, 0.10], atol=1e-3)


# --------------------------------------------------------------------------- user files


def test_user_mesh_in_millimetres_round_trips(tmp_path: Path, cache: Path) -> None:
    box = trimesh.creation.box(extents=np.array(BOX) * 1000)
    path = _write_obj(tmp_path / "box_mm.obj", box.vertices, box.faces)
    with pytest.raises(ObjectError, match=r"box_mm\.obj.*outside the valid range"):
        load_object(path, cache_dir=cache)
    for spec in (path, str(path), tmp_path):  # Path, str, folder holding one mesh
        asset = load_object(spec, scale=0.001, cache_dir=cache)
        assert asset.name == "box_mm"
        assert asset.source == str(path.resolve())
        np.testing.assert_allclose(asset.extents, BOX, rtol=1e-9)
        assert asset.volume == pytest.approx(np.prod(BOX), rel=1e-9)


def test_soup_and_inverted_meshes_are_repaired(tmp_path: Path, cache: Path) -> None:
    box = trimesh.creation.box(extents=BOX)
    soup_v = box.vertices[box.faces].reshape(-1, 3)  # every face has its own vertices
    soup_f = np.arange(len(soup_v)).reshape(-1, 3)[:, ::-1]  # and inverted winding
    raw = trimesh.Trimesh(soup_v, soup_f, process=False)
    assert not raw.is_watertight
    fixed = mp.repair_mesh(raw)
    assert fixed.is_watertight
    assert fixed.volume == pytest.approx(np.prod(BOX), rel=1e-9)
    asset = load_object(_write_obj(tmp_path / "soup.stl.obj", soup_v, soup_f), cache_dir=cache)
    assert asset.volume == pytest.approx(np.prod(BOX), rel=1e-9)


def _bad_file(kind: str, tmp_path: Path) -> Path:
    if kind == "missing":
        return tmp_path / "nowhere.obj"
    if kind == "suffix":
        p = tmp_path / "mesh.txt"
        p.write_text("v 0 0 0\n")
        return p
    if kind == "empty":
        p = tmp_path / "empty.obj"
        p.write_text("# nothing\n")
        return p
    if kind == "nan":
        box = trimesh.creation.box(extents=BOX)
        v = box.vertices.copy()
        v[3, 1] = np.nan
        return _write_obj(tmp_path / "nan.obj", v, box.faces)
    if kind == "flat":
        v = np.array([[0, 0, 0], [0.1, 0, 0], [0.1, 0.1, 0], [0, 0.1, 0]], dtype=float)
        return _write_obj(tmp_path / "flat.obj", v, np.array([[0, 1, 2], [0, 2, 3]]))
    if kind == "garbage":
        p = tmp_path / "garbage.stl"
        p.write_bytes(os.urandom(80) + (10**6).to_bytes(4, "little") + os.urandom(100))
        return p
    raise AssertionError(kind)


@pytest.mark.parametrize(
    ("kind", "message"),
    [
        ("missing", "does not exist"),
        ("suffix", "is not one of"),
        ("empty", "empty"),
        ("nan", "non-finite"),
        ("flat", "zero volume"),
        ("garbage", "is not an STL mesh: neither binary"),
    ],
)
def test_bad_files_raise_object_error_naming_the_file(
    kind: str, message: str, tmp_path: Path, cache: Path
) -> None:
    path = _bad_file(kind, tmp_path)
    with pytest.raises(ObjectError, match=message) as info:
        load_object(path, cache_dir=cache)
    assert path.name in str(info.value)
    assert isinstance(info.value, ValueError)


@pytest.mark.parametrize(
    ("kwargs", "message"),
    [
        ({"scale": 100.0}, r"extent 8 m .*\[0.005, 2\] m"),
        ({"scale": 0.01}, r"extent 0.0008 m .*\[0.005, 2\] m"),
        ({"scale": -1.0}, "scale=-1.0 is invalid"),
        ({"scale": math.nan}, "scale=nan is invalid"),
        ({"density": 0.0}, "density=0.0 is invalid"),
        ({"max_faces": 3}, "max_faces=3 is invalid"),
    ],
)
def test_bad_arguments_raise_object_error(kwargs: dict, message: str, cache: Path) -> None:
    with pytest.raises(ObjectError, match=message):
        load_object("box", cache_dir=cache, **kwargs)


@pytest.mark.parametrize("spec", ["no_such_object", "random_1234"])
def test_unknown_names_list_what_is_valid(spec: str, cache: Path) -> None:
    with pytest.raises(ObjectError, match=f"unknown object '{spec}'.*list_objects"):
        load_object(spec, cache_dir=cache)


def test_broken_random_object_is_unlisted_and_rejected(cache: Path) -> None:
    assert "random_168" not in obj.list_objects()
    with pytest.raises(ObjectError, match=r"168\.obj' has 35 vertices with non-finite"):
        load_object("random_168", cache_dir=cache)


def test_folder_with_several_meshes_is_rejected(tmp_path: Path, cache: Path) -> None:
    for name in ("a.obj", "b.stl"):
        (tmp_path / name).write_text("")
    with pytest.raises(ObjectError, match="holds 2 mesh files"):
        load_object(tmp_path, cache_dir=cache)


# --------------------------------------------------------------------------- processing


def test_decimation_respects_budget_and_shape() -> None:
    sphere = trimesh.creation.icosphere(subdivisions=4, radius=0.05)
    assert len(sphere.faces) == 5120
    quadric = dc.decimate(sphere, 500)
    assert 100 < len(quadric.faces) <= 500
    assert quadric.volume == pytest.approx(sphere.volume, rel=0.05)
    cluster = dc.vertex_cluster_decimate(sphere, 500)
    assert 50 < len(cluster.faces) <= 500
    np.testing.assert_allclose(cluster.extents, sphere.extents, rtol=0.15)
    assert len(dc.decimate(sphere, 10_000).faces) == 5120


def test_decimation_falls_back_without_fast_simplification(
    monkeypatch: pytest.MonkeyPatch,
) -> None:
    def missing(*args, **kwargs):
        raise ImportError("fast_simplification")

    monkeypatch.setattr(trimesh.Trimesh, "simplify_quadric_decimation", missing)
    sphere = trimesh.creation.icosphere(subdivisions=4, radius=0.05)
    out = dc.decimate(sphere, 300)
    assert 30 < len(out.faces) <= 300


def test_convexity_test() -> None:
    assert dc.is_convex(trimesh.creation.box(extents=BOX))
    assert dc.is_convex(trimesh.creation.icosphere(subdivisions=2))
    ring = trimesh.creation.annulus(r_min=0.03, r_max=0.04, height=0.05)
    assert not dc.is_convex(ring)
    open_box = trimesh.creation.box(extents=BOX)
    open_box.update_faces(np.arange(len(open_box.faces)) > 1)
    assert not dc.is_convex(open_box)


def test_grid_mass_properties_of_overlapping_boxes() -> None:
    a = trimesh.creation.box(extents=(0.1, 0.1, 0.1))
    b = trimesh.creation.box(extents=(0.1, 0.1, 0.1))
    b.apply_translation((0.05, 0, 0))  # overlaps a by half
    props = ms.grid_mass_properties([a, b], density=1000.0, resolution=60)
    assert props.volume == pytest.approx(0.15 * 0.1 * 0.1, rel=0.02)
    assert props.mass == pytest.approx(props.volume * 1000.0)
    np.testing.assert_allclose(props.com, [0.025, 0, 0], atol=1e-3)
    m = props.mass
    assert props.inertia[0, 0] == pytest.approx(m * (0.01 + 0.01) / 12, rel=0.03)
    assert props.inertia[1, 1] == pytest.approx(m * (0.15**2 + 0.01) / 12, rel=0.03)
    assert props.method == "grid"
    # Overlapping bodies are not summed: mass_properties takes the grid route.
    both = trimesh.util.concatenate([a, b])
    assert ms.mass_properties(both, [a, b], 1000.0).method == "grid"
    assert ms.mass_properties(a, [a], 1000.0).method == "exact"


def test_hull_pieces_and_merge_cap() -> None:
    boxes = []
    for k in range(5):
        box = trimesh.creation.box(extents=(0.02, 0.02, 0.02))
        box.apply_translation((0.03 * k, 0, 0))
        boxes.append(box)
    soup = trimesh.util.concatenate(boxes)
    assert len(dc.hull_pieces(soup)) == 5
    merged = dc.hull_pieces(soup, dc.DecompositionParams(max_pieces=3))
    assert len(merged) == 3
    covered = trimesh.util.concatenate(merged).bounds
    np.testing.assert_allclose(covered, soup.bounds)


def test_simplify_hull_keeps_a_subset_of_the_hull_vertices() -> None:
    sphere = trimesh.creation.icosphere(subdivisions=3, radius=0.05)
    hull = dc.simplify_hull(sphere, 32)
    assert len(hull.vertices) == 32
    assert hull.is_watertight and dc.is_convex(hull)
    # Every vertex is one of the sphere's: nothing sticks out (quadric placement: 5 mm).
    gap = np.min(np.linalg.norm(hull.vertices[:, None] - sphere.vertices[None], axis=2), axis=1)
    np.testing.assert_allclose(gap, 0.0, atol=1e-12)
    # A sphere is the worst case for an inscribed hull: 32 vertices hold ~80% of it.
    assert 0.78 * sphere.volume < hull.volume < sphere.volume
    box = trimesh.creation.box(extents=BOX)
    assert len(dc.simplify_hull(box, 32).vertices) == 8


def test_content_hash_changes_with_every_part() -> None:
    base = oc.content_hash(b"mesh", 1.0, 700.0, 2000)
    assert base == oc.content_hash(b"mesh", 1.0, 700.0, 2000)
    for other in [
        (b"mesh!", 1.0, 700.0, 2000),
        (b"mesh", 1.1, 700.0, 2000),
        (b"mesh", 1.0, 701.0, 2000),
        (b"mesh", 1.0, 700.0, 1999),
    ]:
        assert oc.content_hash(*other) != base


# --------------------------------------------------------------------------- cache


def test_second_load_hits_the_cache(tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    first = load_object("mug_procedural", cache_dir=tmp_path)
    mtime = first.visual_mesh.stat().st_mtime_ns

    def forbidden(*args, **kwargs):
        raise AssertionError("processing ran on a cache hit")

    monkeypatch.setattr(pl, "process_mesh", forbidden)
    second = load_object("mug_procedural", cache_dir=tmp_path)
    assert second == first and second.visual_mesh == first.visual_mesh
    assert second.visual_mesh.stat().st_mtime_ns == mtime
    with pytest.raises(AssertionError, match="processing ran"):  # another key processes
        load_object("mug_procedural", cache_dir=tmp_path, max_faces=100)
    assert [p.name for p in tmp_path.iterdir()] == [first.content_hash]


def test_failure_mid_write_leaves_no_entry(tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    real_export = oc.export_mesh
    calls = []

    def fail_second(mesh: trimesh.Trimesh, path: Path) -> None:
        calls.append(path)
        if len(calls) == 2:
            raise OSError("disk full")
        real_export(mesh, path)

    monkeypatch.setattr(oc, "export_mesh", fail_second)
    with pytest.raises(OSError, match="disk full"):
        load_object("box", cache_dir=tmp_path)
    assert len(calls) == 2
    assert list(tmp_path.iterdir()) == []  # neither an entry nor a temp dir
    monkeypatch.setattr(oc, "export_mesh", real_export)
    asset = load_object("box", cache_dir=tmp_path)
    assert asset.visual_mesh.is_file()


def test_lost_race_keeps_the_first_entry(tmp_path: Path) -> None:
    entry = oc.CacheEntry(tmp_path, "k" * 64)
    with entry.writing() as tmp:
        (tmp / oc.CacheEntry.META).write_text('{"who": 1}')
    with entry.writing() as tmp:
        (tmp / oc.CacheEntry.META).write_text('{"who": 2}')
    assert entry.read_meta() == {"who": 1}
    assert [p.name for p in tmp_path.iterdir()] == ["k" * 64]


def test_cache_dir_from_environment(tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    monkeypatch.setenv("HOI_CACHE_DIR", str(tmp_path / "env_cache"))
    assert cache_dir("objects") == tmp_path / "env_cache" / "objects"
    asset = load_object("box")
    assert asset.visual_mesh.parent.parent == tmp_path / "env_cache" / "objects"


# --------------------------------------------------------------------------- MuJoCo


def _mjcf(asset: obj.ObjectAsset, z0: float) -> str:
    i = asset.inertia
    full = " ".join(repr(float(x)) for x in (i[0, 0], i[1, 1], i[2, 2], i[0, 1], i[0, 2], i[1, 2]))
    meshes = [f'<mesh name="visual" file="{asset.visual_mesh}"/>']
    geoms = ['<geom type="mesh" mesh="visual" contype="0" conaffinity="0" mass="0"/>']
    for k, piece in enumerate(asset.collision_meshes):
        meshes.append(f'<mesh name="col{k}" file="{piece}"/>')
        geoms.append(f'<geom type="mesh" mesh="col{k}" mass="0" condim="4"/>')
    return f"""
<mujoco>
  <option timestep="0.002"/>
  <asset>{"".join(meshes)}</asset>
  <worldbody>
    <geom name="floor" type="plane" size="1 1 0.1"/>
    <body name="object" pos="0 0 {z0!r}" euler="3 5 0">
      <freejoint/>
      <inertial pos="0 0 0" mass="{asset.mass!r}" fullinertia="{full}"/>
      {"".join(geoms)}
    </body>
  </worldbody>
</mujoco>"""


@pytest.mark.parametrize(
    "name", ["box", "sphere", "mug_procedural", "mug", "duck", "teddy", "bunny", "random_000"]
)
def test_object_settles_on_the_floor_in_mujoco(name: str, cache: Path) -> None:
    asset = _load(name, cache)
    z0 = 0.02 - float(asset.bounds[0, 2])
    model = mujoco.MjModel.from_xml_string(_mjcf(asset, z0))
    data = mujoco.MjData(model)
    assert model.body_mass[1] == pytest.approx(asset.mass)
    for _ in range(500):  # 1 s
        mujoco.mj_step(model, data)
    assert np.isfinite(data.qpos).all() and np.isfinite(data.qvel).all()
    assert [int(w.number) for w in data.warning] == [0] * len(data.warning)
    assert np.linalg.norm(data.qvel[:3]) < 0.05  # at rest (or barely rolling)
    height = float(data.qpos[2])
    assert 0.0 < height < z0  # fell, and stays above the floor
    assert data.ncon > 0
