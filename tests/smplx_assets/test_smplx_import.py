"""SMPL-X importer on synthetic model files (never real SMPL-X data: its licence forbids it).

The synthetic "stick figure" samples the surfaces of the neutral body's collision primitives
(so the importer should recover roughly that body), puts jaw, eyes and left fingers near the
head and left hand, and gives every joint a symmetric octahedron of vertices whose average
is the joint: the J_regressor rows average those, so ``J_regressor @ v_template`` reproduces
the joints. V is whatever the sampling gives (~2,000; the real model has 10,475).
"""

from __future__ import annotations

import mujoco
import numpy as np
import pytest
import scipy.sparse

from smplx_assets.humanoid.body import GeomSpec, neutral_body
from smplx_assets.humanoid.mjcf import build_humanoid
from smplx_assets.humanoid.skeleton import (
    FINGERTIP_PARENTS,
    HUMANOID_JOINTS,
    RIGHT_HAND_FINGER_JOINTS,
    SMPLX_INDEX,
    SMPLX_JOINT_NAMES,
    SMPLX_PARENTS,
)
from smplx_assets.scene import SceneConfig, build_scene
from smplx_assets.smplx.importer import body_from_smplx
from smplx_assets.smplx.model_file import (
    REQUIRED_KEYS,
    SMPLXModelError,
    load_smplx_arrays,
    smplx_joints,
)

N_COMPONENTS = 12
PELVIS_IN_MODEL = np.array([0.003, -0.351, 0.012])  # roughly where SMPL-X puts J0
BETAS = np.array([1.5, -1.0, 0.4, -0.3, 0.2])
KEPT = [SMPLX_INDEX[n] for n in HUMANOID_JOINTS]


def _sample_geom(g: GeomSpec, n_ring: int) -> np.ndarray:
    """Points on the surface of a primitive (body frame): rings of ``n_ring`` points."""
    ang = np.linspace(0.0, 2.0 * np.pi, n_ring, endpoint=False)
    circle = np.stack([np.cos(ang), np.sin(ang)], axis=1)
    lat = np.deg2rad([30.0, 60.0])
    if g.type == "box":
        corners = np.array(np.meshgrid([-1, 1], [-1, 1], [-1, 1])).reshape(3, -1).T
        mids = np.vstack([np.eye(3), -np.eye(3)])  # face centres
        return np.asarray(g.pos) + np.vstack([corners, mids]) * np.asarray(g.half_size)
    if g.type == "sphere":
        pts = [[0.0, 0.0, 1.0], [0.0, 0.0, -1.0]]
        for phi in np.deg2rad([-60.0, -30.0, 0.0, 30.0, 60.0]):
            pts += np.column_stack([np.cos(phi) * circle, np.full(n_ring, np.sin(phi))]).tolist()
        return np.asarray(g.pos) + g.radius * np.asarray(pts)
    a, b = np.asarray(g.fromto[:3]), np.asarray(g.fromto[3:])
    d = (b - a) / np.linalg.norm(b - a)
    e1 = np.cross(d, [1.0, 0.0, 0.0] if abs(d[0]) < 0.9 else [0.0, 1.0, 0.0])
    e1 /= np.linalg.norm(e1)
    e2 = np.cross(d, e1)
    ring = circle @ np.stack([e1, e2])  # unit circle around the axis
    pts = [a + t * (b - a) + g.radius * ring for t in np.linspace(0.0, 1.0, 4)]
    for end, sign in ((a, -1.0), (b, 1.0)):  # hemispherical caps: latitude rings and pole
        pts += [end + g.radius * (np.cos(p) * ring + sign * np.sin(p) * d) for p in lat]
        pts.append((end + sign * g.radius * d)[None])
    return np.vstack(pts)


def _octahedron(centre: np.ndarray, r: float) -> np.ndarray:
    return centre + r * np.vstack([np.eye(3), -np.eye(3)])


def synthetic_arrays(seed: int = 0) -> dict[str, np.ndarray]:
    """Arrays of a synthetic SMPL-X model file (keys and shapes of the real one)."""
    rng = np.random.default_rng(seed)
    nb = neutral_body()
    pos = {n: nb.position(n) for n in HUMANOID_JOINTS}
    head = pos["head"]
    pos["jaw"] = head + np.array([0.0, 0.03, 0.07])
    pos["left_eye_smplhf"] = head + np.array([0.03, 0.10, 0.08])
    pos["right_eye_smplhf"] = head + np.array([-0.03, 0.10, 0.08])
    for n in RIGHT_HAND_FINGER_JOINTS:
        pos[n.replace("right_", "left_")] = pos[n] * np.array([-1.0, 1.0, 1.0])

    verts, owner, rings = [], [], {}
    for j, name in enumerate(SMPLX_JOINT_NAMES):
        is_finger = "index" in name or "middle" in name or "pinky" in name
        is_finger |= "ring" in name or "thumb" in name
        ring = _octahedron(pos[name], 0.003 if is_finger else 0.008)
        rings[j] = np.arange(len(ring)) + sum(len(v) for v in verts)
        verts.append(ring)
        owner += [j] * len(ring)
        if name in HUMANOID_JOINTS:
            for g in nb.geoms[name]:
                pts = pos[name] + _sample_geom(g, 8 if is_finger else 12)
                verts.append(pts)
                owner += [j] * len(pts)
    v = np.vstack(verts) + (PELVIS_IN_MODEL - pos["pelvis"])
    owner = np.asarray(owner)
    V = len(v)

    weights = np.zeros((V, 55))
    parents = np.array([max(p, 0) for p in SMPLX_PARENTS])
    weights[np.arange(V), parents[owner]] += 0.2
    weights[np.arange(V), owner] += 0.8
    j_reg = np.zeros((55, V))
    for j, idx in rings.items():
        j_reg[j, idx] = 1.0 / len(idx)
    shapedirs = rng.normal(scale=1e-3, size=(V, 3, N_COMPONENTS))
    shapedirs[:, :, 0] = 0.05 * v  # a scale direction
    shapedirs[:, 0, 1] = 0.05 * v[:, 0]  # wider
    kintree = np.array([SMPLX_PARENTS, np.arange(55)], dtype=np.int64)
    kintree[0, 0] = 4294967295  # as the real file stores the root
    return {
        "v_template": v,
        "f": rng.integers(0, V, size=(2 * V, 3)).astype(np.int32),
        "shapedirs": shapedirs,
        "J_regressor": j_reg,
        "weights": weights,
        "kintree_table": kintree,
        "posedirs": np.zeros((V, 3, 18)),
        "hands_componentsr": rng.normal(size=(45, 45)),  # an extra key: ignored
    }


@pytest.fixture(scope="module")
def arrays() -> dict[str, np.ndarray]:
    return synthetic_arrays()


@pytest.fixture(scope="module")
def model_file(tmp_path_factory, arrays):
    path = tmp_path_factory.mktemp("smplx") / "SMPLX_NEUTRAL.npz"
    np.savez(path, **arrays)
    return path


@pytest.fixture(scope="module")
def body(model_file):
    return body_from_smplx(model_file)


def _expected_joints(arrays, betas):
    nb = len(betas)
    verts = arrays["v_template"] + arrays["shapedirs"][:, :, :nb] @ betas
    return arrays["J_regressor"] @ verts, verts[:, 1].min()


def test_joints_are_regressed_from_shaped_template_and_grounded(model_file, arrays):
    b = body_from_smplx(model_file, BETAS)
    joints, ground = _expected_joints(arrays, BETAS)
    np.testing.assert_allclose(b.joint_positions, joints[KEPT] - [0, ground, 0], atol=1e-9)
    np.testing.assert_allclose(b.smplx_pelvis, joints[0], atol=1e-12)
    np.testing.assert_allclose(smplx_joints(load_smplx_arrays(model_file), BETAS), joints)
    assert b.meta["ground_offset"] == pytest.approx(-ground)
    assert b.meta["num_betas"] == len(BETAS)


def test_betas_move_joints_as_shapedirs_predict(arrays, model_file):
    loaded = load_smplx_arrays(model_file)
    j0 = smplx_joints(loaded, np.zeros(3))
    j1 = smplx_joints(loaded, [0.0, 2.0, 0.0])
    np.testing.assert_allclose(j1 - j0, 2.0 * arrays["J_regressor"] @ arrays["shapedirs"][:, :, 1])
    # Through the importer: x (the widening direction) moves, y keeps its ground reference.
    b0, b1 = body_from_smplx(model_file), body_from_smplx(model_file, [0.0, 2.0])
    moved = (b1.joint_positions - b0.joint_positions)[:, 0]
    np.testing.assert_allclose(moved, (j1 - j0)[KEPT, 0], atol=1e-12)
    assert np.abs(moved).max() > 0.01  # the wrists move outwards by centimetres


def test_loaded_arrays_are_validated_and_normalised(model_file, arrays):
    loaded = load_smplx_arrays(model_file)
    assert loaded["kintree_table"][0, 0] == -1
    V = len(arrays["v_template"])
    assert loaded["f"].dtype == np.int64 and loaded["J_regressor"].shape == (55, V)
    assert loaded["posedirs"].shape[:2] == (V, 3) and "hands_componentsr" not in loaded


@pytest.mark.parametrize(
    "variant,n_bodies,n_act", [("full", 37, 105), ("body", 37, 57), ("hand", 16, 48)]
)
def test_compiles_every_variant(body, variant, n_bodies, n_act):
    m = build_humanoid(body, variant)
    names = [mujoco.mj_id2name(m, mujoco.mjtObj.mjOBJ_BODY, i) for i in range(m.nbody)]
    ours = [i for i, n in enumerate(names) if n in HUMANOID_JOINTS]
    assert len(ours) == n_bodies
    assert m.nu == n_act
    assert np.all(m.body_mass[ours] > 0)


def test_geoms_positive_and_volume_matched_to_hulls(body):
    for joint in HUMANOID_JOINTS:
        for g in body.geoms[joint]:
            sizes = [g.radius] if g.type != "box" else list(g.half_size)
            assert min(sizes) > 0 and np.all(np.isfinite([*sizes, *g.fromto, *g.pos]))
        vol = sum(g.volume() for g in body.geoms[joint])
        assert vol == pytest.approx(body.meta[f"hull_volume_{joint}"], rel=1e-6), joint
    # The figure was sampled from the neutral body: similar mass (hulls of surface samples
    # are a little smaller; the left hand gains its fingers).
    ratio = body.total_mass() / neutral_body().total_mass()
    assert 0.88 < ratio < 1.02, ratio


def test_every_vertex_goes_to_its_largest_weight_body(body, arrays):
    owner = np.argmax(arrays["weights"], axis=1)
    counts = {n: body.meta[f"num_vertices_{n}"] for n in HUMANOID_JOINTS}
    assert sum(counts.values()) == len(arrays["v_template"])
    left_hand = [j for j, n in enumerate(SMPLX_JOINT_NAMES) if n.startswith("left_") and j >= 25]
    assert counts["left_wrist"] == np.isin(owner, [SMPLX_INDEX["left_wrist"], *left_hand]).sum()
    assert counts["head"] == np.isin(owner, [15, 22, 23, 24]).sum()
    assert counts["right_index3"] == (owner == SMPLX_INDEX["right_index3"]).sum()


def test_fitted_primitives_recover_the_sampled_ones(body):
    nb = neutral_body()
    for joint in HUMANOID_JOINTS:
        (fit,), (ref,) = body.geoms[joint], nb.geoms[joint]
        assert fit.type == ref.type, joint
        if fit.type in ("capsule", "sphere"):
            assert fit.radius == pytest.approx(ref.radius, rel=0.15), joint
        else:
            assert fit.half_size == pytest.approx(ref.half_size, rel=0.15), joint
    heel = body.position("left_ankle") + np.asarray(body.geoms["left_ankle"][0].pos)
    assert heel[1] - body.geoms["left_ankle"][0].half_size[1] == pytest.approx(0.0, abs=1e-9)


def test_fingertips_are_the_farthest_distal_vertices(body, arrays):
    nb = neutral_body()
    verts = arrays["v_template"] - [0, arrays["v_template"][:, 1].min(), 0]
    owner = np.argmax(arrays["weights"], axis=1)
    for tip, distal in FINGERTIP_PARENTS.items():
        seg = verts[owner == SMPLX_INDEX[distal]]
        mid = distal[:-1] + "2"
        d = body.position(distal) - body.position(mid)
        assert np.min(np.linalg.norm(seg - body.fingertips[tip], axis=1)) < 1e-12
        assert body.fingertips[tip] @ d == pytest.approx((seg @ d).max())
        shift = body.position("pelvis") - nb.position("pelvis")  # the template's x, z offset
        assert np.linalg.norm(body.fingertips[tip] - shift - nb.fingertips[tip]) < 0.005, tip


def test_stands_one_second_on_a_floor(body):
    m = build_scene(SceneConfig(body=body))
    d = mujoco.MjData(m)
    mujoco.mj_forward(m, d)
    assert d.ncon > 0 and min(d.contact[i].dist for i in range(d.ncon)) > -1e-3
    z0 = d.qpos[2]
    d.ctrl[:] = np.clip(0.0, m.actuator_ctrlrange[:, 0], m.actuator_ctrlrange[:, 1])
    for _ in range(round(1.0 / m.opt.timestep)):
        mujoco.mj_step(m, d)
    assert np.all(np.isfinite(d.qpos)) and np.all(np.isfinite(d.qvel))
    assert all(w.number == 0 for w in d.warning)
    assert d.qpos[2] > 0.9 * z0  # still standing


def test_sparse_j_regressor_matches_dense(tmp_path, arrays, body):
    path = tmp_path / "SMPLX_NEUTRAL.npz"
    np.savez(path, **{**arrays, "J_regressor": scipy.sparse.csr_matrix(arrays["J_regressor"])})
    sparse_body = body_from_smplx(path)
    np.testing.assert_allclose(sparse_body.joint_positions, body.joint_positions, atol=1e-12)


@pytest.mark.parametrize(
    "root,dtype", [(-1, np.int32), (2**32 - 1, np.uint32), (2**64 - 1, np.uint64)]
)
def test_kintree_root_encodings(tmp_path, arrays, root, dtype):
    kt = arrays["kintree_table"].astype(dtype)
    kt[0, 0] = root
    path = tmp_path / "m.npz"
    np.savez(path, **{**arrays, "kintree_table": kt})
    assert load_smplx_arrays(path)["kintree_table"][0, 0] == -1


def _broken(arrays, key, value):
    out = dict(arrays)
    if value is None:
        del out[key]
    else:
        out[key] = value(arrays[key]) if callable(value) else value
    return out


def _with(arr, index, value):
    arr = arr.copy()
    arr[index] = value
    return arr


BAD_ARRAYS = [
    *[(k, k, None) for k in REQUIRED_KEYS],
    ("J_regressor rows", "J_regressor", lambda a: a[:54]),
    ("J_regressor V", "J_regressor", lambda a: a[:, :-1]),
    ("J_regressor nan", "J_regressor", lambda a: _with(a, (3, 5), np.nan)),
    ("J_regressor objects", "J_regressor", np.array({"a": 1}, dtype=object)),
    ("weights joints", "weights", lambda a: a[:, :54]),
    ("weights inf", "weights", lambda a: _with(a, (0, 0), np.inf)),
    ("shapedirs 2d", "shapedirs", lambda a: a[:, :, 0]),
    ("shapedirs V", "shapedirs", lambda a: a[1:]),
    ("shapedirs inf", "shapedirs", lambda a: _with(a, (1, 1, 1), -np.inf)),
    ("v_template 2 cols", "v_template", lambda a: a[:, :2]),
    ("v_template nan", "v_template", lambda a: _with(a, (7, 1), np.nan)),
    ("f range", "f", lambda a: _with(a, (0, 0), 10**7)),
    ("f float", "f", lambda a: a.astype(float)),
    ("kintree parents", "kintree_table", lambda a: _with(a, (0, SMPLX_INDEX["left_knee"]), 2)),
    ("kintree smplh", "kintree_table", lambda a: a[:, :52]),
    ("posedirs V", "posedirs", lambda a: a[1:]),
]


@pytest.mark.parametrize("case,key,value", BAD_ARRAYS, ids=[c[0] for c in BAD_ARRAYS])
def test_bad_arrays_raise_naming_file_and_key(tmp_path, arrays, case, key, value):
    path = tmp_path / "bad_model.npz"
    np.savez(path, **_broken(arrays, key, value))
    with pytest.raises(SMPLXModelError, match=key) as err:
        body_from_smplx(path)
    assert "bad_model.npz" in str(err.value)
    if "parents" in case:
        assert "left_knee" in str(err.value)


@pytest.mark.parametrize(
    "kwargs,words",
    [
        (
            {"betas": np.ones(N_COMPONENTS + 1)},
            (f"betas has {N_COMPONENTS + 1}", f"'shapedirs' has only {N_COMPONENTS}"),
        ),
        ({"betas": [0.0, np.nan]}, ("betas", "finite")),
        ({"betas": np.ones(4), "num_betas": 3}, ("betas has 4 values", "num_betas = 3")),
        ({"betas": ["tall"]}, ("betas must be numbers",)),
        ({"num_betas": N_COMPONENTS + 1}, ("num_betas", str(N_COMPONENTS))),
        ({"betas": np.ones((2, 3))}, ("betas", "1-D")),
        ({"density": -1.0}, ("density",)),
    ],
)
def test_bad_betas_raise_naming_file(model_file, kwargs, words):
    with pytest.raises(SMPLXModelError) as err:
        body_from_smplx(model_file, **kwargs)
    for w in (model_file.name, *words):
        assert w in str(err.value)


def test_bad_files_raise_with_guidance(tmp_path):
    with pytest.raises(SMPLXModelError, match="does not exist") as err:
        body_from_smplx(tmp_path / "SMPLX_NEUTRAL.npz")
    assert "SMPLX_NEUTRAL.npz" in str(err.value)
    pkl = tmp_path / "SMPLX_NEUTRAL.pkl"
    pkl.write_bytes(b"\x80\x04N.")
    with pytest.raises(SMPLXModelError, match=r"only \.npz.*convert"):
        body_from_smplx(pkl)
    text = tmp_path / "notes.npz"
    text.write_text("not an archive")
    with pytest.raises(SMPLXModelError, match=r"notes\.npz is not a valid \.npz"):
        body_from_smplx(text)
    single = tmp_path / "single.npz"
    with single.open("wb") as fh:
        np.save(fh, np.zeros(3))
    with pytest.raises(SMPLXModelError, match=r"single\.npz holds a single \.npy"):
        body_from_smplx(single)
    with pytest.raises(SMPLXModelError, match="is a directory"):
        body_from_smplx(tmp_path)


def test_joint_without_vertices_raises_naming_joint(tmp_path, arrays):
    w = arrays["weights"].copy()
    j = SMPLX_INDEX["right_index3"]
    w[:, SMPLX_INDEX["right_index2"]] += w[:, j]
    w[:, j] = 0.0
    path = tmp_path / "no_tip.npz"
    np.savez(path, **{**arrays, "weights": w})
    with pytest.raises(
        SMPLXModelError, match=r"no_tip\.npz: joint 'right_index3' owns 0.*'weights'"
    ):
        body_from_smplx(path)
