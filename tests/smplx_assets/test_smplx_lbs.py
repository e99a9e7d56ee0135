"""SMPL-X linear blend skinning on synthetic model files (never real SMPL-X data).

The synthetic models are random arrays with SMPL-X's keys and shapes (V = 300): random
template, shape directions, pose correctives, a row-normalised random joint regressor and
random skinning weights, with chosen vertices weighted 100 % to one joint where a test
needs an analytic answer. Expected values are computed here from the formulas, not from
the module's code paths.
"""

from __future__ import annotations

import numpy as np
import pytest
import trimesh
from scipy.spatial.transform import Rotation

from smplx_assets.humanoid.skeleton import SMPLX_INDEX, SMPLX_PARENTS
from smplx_assets.smplx.lbs import (
    FOOT_SKIN_JOINTS,
    N_POSE_FEATURES,
    RIGHT_HAND_SKIN_JOINTS,
    SMPLXPoser,
)
from smplx_assets.smplx.model_file import load_smplx_arrays

V = 300
N_COMPONENTS = 12
BETAS = np.array([0.8, -1.2, 0.5, 0.0, 0.3])


def _arrays(seed: int = 0, n_vertices: int = V, posedirs: bool = True) -> dict[str, np.ndarray]:
    """Random SMPL-X-shaped arrays (as load_smplx_arrays returns them)."""
    r = np.random.default_rng(seed)
    reg = r.random((55, n_vertices))
    w = r.random((n_vertices, 55)) ** 4
    out = {
        "v_template": r.normal(scale=0.3, size=(n_vertices, 3)),
        "f": r.integers(0, n_vertices, size=(2 * n_vertices, 3)),
        "shapedirs": r.normal(scale=0.02, size=(n_vertices, 3, N_COMPONENTS)),
        "J_regressor": reg / reg.sum(axis=1, keepdims=True),
        "weights": w / w.sum(axis=1, keepdims=True),
        "kintree_table": np.array([SMPLX_PARENTS, np.arange(55)], dtype=np.int64),
    }
    if posedirs:
        out["posedirs"] = r.normal(scale=0.01, size=(n_vertices, 3, N_POSE_FEATURES))
    return out


def _zero_pose(t: int) -> dict[str, np.ndarray]:
    return {
        "global_orient": np.zeros((t, 3)),
        "body_pose": np.zeros((t, 21, 3)),
        "right_hand_pose": np.zeros((t, 15, 3)),
        "transl": np.zeros((t, 3)),
    }


def _shaped(a: dict[str, np.ndarray], betas: np.ndarray) -> np.ndarray:
    return a["v_template"] + np.einsum("vck,k->vc", a["shapedirs"][:, :, : betas.size], betas)


def _rot(aa) -> np.ndarray:
    return Rotation.from_rotvec(aa).as_matrix()


def test_zero_pose_is_shaped_vertices_plus_transl():
    a = _arrays()
    poser = SMPLXPoser(a, BETAS)
    p = _zero_pose(3)
    p["transl"] = np.array([[0.0, 0.0, 0.0], [0.1, -0.2, 0.3], [1.0, 2.0, -3.0]])
    verts = poser.pose(**p)
    shaped = _shaped(a, BETAS)
    assert verts.shape == (3, V, 3)
    np.testing.assert_allclose(verts, shaped[None] + p["transl"][:, None], atol=1e-12)
    np.testing.assert_allclose(poser.rest_joints, a["J_regressor"] @ shaped, atol=1e-12)
    joints = poser.joints(**p)
    np.testing.assert_allclose(joints, poser.rest_joints[None] + p["transl"][:, None], atol=1e-12)


def test_rigid_rotation_of_fully_weighted_vertices_about_joint():
    a = _arrays(1, posedirs=False)
    j = SMPLX_INDEX["right_elbow"]
    rigid = np.arange(40)
    a["weights"][rigid] = 0.0
    a["weights"][rigid, j] = 1.0
    poser = SMPLXPoser(a, BETAS)
    p = _zero_pose(1)
    aa_j, aa_go = np.array([0.3, -1.1, 0.7]), np.array([np.pi / 2, 0.2, -0.4])
    p["body_pose"][0, j - 1] = aa_j
    p["global_orient"][0] = aa_go
    p["transl"][0] = [0.4, -0.5, 0.9]
    verts = poser.pose(**p)[0]
    x, J = _shaped(a, BETAS)[rigid], poser.rest_joints
    # p = R_go (R_j (x - J_j) + J_j - J_0) + J_0 + transl: rotation about the joint, then
    # the root's rotation about J_0, then the translation.
    local = (x - J[j]) @ _rot(aa_j).T + J[j]
    expected = (local - J[0]) @ _rot(aa_go).T + J[0] + p["transl"][0]
    np.testing.assert_allclose(verts[rigid], expected, atol=1e-12)
    # the posed pelvis joint is J_0 + transl (transl = pelvis_world - J_0; see PoseConverter)
    np.testing.assert_allclose(poser.joints(**p)[0, 0], J[0] + p["transl"][0], atol=1e-12)


def test_posed_joints_follow_forward_kinematics_of_a_chain():
    a = _arrays(2)
    poser = SMPLXPoser(a, BETAS)
    r = np.random.default_rng(3)
    p = {
        "global_orient": r.normal(size=(4, 3)),
        "body_pose": r.normal(size=(4, 21, 3)),
        "right_hand_pose": r.normal(size=(4, 15, 3)),
        "transl": r.normal(size=(4, 3)),
        "left_hand_pose": r.normal(size=(4, 15, 3)),
        "jaw_pose": r.normal(size=(4, 3)),
    }
    joints = poser.joints(**p)
    J = poser.rest_joints
    # right arm + index finger chain, walked by hand
    chain = ["pelvis", "spine1", "spine2", "spine3", "right_collar", "right_shoulder",
             "right_elbow", "right_wrist", "right_index1", "right_index2",
             "right_index3"]  # fmt: skip
    for t in range(4):
        full = np.concatenate(
            [p["global_orient"][t, None], p["body_pose"][t], p["jaw_pose"][t, None],
             np.zeros((2, 3)), p["left_hand_pose"][t], p["right_hand_pose"][t]]
        )  # fmt: skip
        rot, pos = _rot(full[0]), J[0] + p["transl"][t]
        np.testing.assert_allclose(joints[t, 0], pos, atol=1e-12)
        prev = 0
        for name in chain[1:]:
            k = SMPLX_INDEX[name]
            assert SMPLX_PARENTS[k] == prev
            pos = pos + rot @ (J[k] - J[prev])
            rot = rot @ _rot(full[k])
            np.testing.assert_allclose(joints[t, k], pos, atol=1e-12)
            prev = k
    # every bone keeps its rest length
    bones = joints[:, 1:] - joints[:, list(SMPLX_PARENTS[1:])]
    rest = J[1:] - J[list(SMPLX_PARENTS[1:])]
    np.testing.assert_allclose(
        np.linalg.norm(bones, axis=-1), np.broadcast_to(np.linalg.norm(rest, axis=-1), (4, 54))
    )


def test_pose_correctives_add_posedirs_times_feature():
    a = _arrays(4)
    leaf = SMPLX_INDEX["right_thumb3"]
    a["weights"][:, leaf] = 0.0  # no vertex follows the leaf: its rotation only acts via posedirs
    a["weights"] /= a["weights"].sum(axis=1, keepdims=True)
    without = {k: v for k, v in a.items() if k != "posedirs"}
    p = _zero_pose(1)
    aa_leaf, aa_go = np.array([0.5, 0.2, -0.9]), np.array([0.3, -0.6, 1.2])
    p["right_hand_pose"][0, -1] = aa_leaf
    p["global_orient"][0] = aa_go
    p["transl"][0] = [0.2, 0.1, -0.3]
    with_pd = SMPLXPoser(a, BETAS).pose(**p)[0]
    no_pd = SMPLXPoser(without, BETAS).pose(**p)[0]
    # the root is not in the feature; joint k's block is vec(R_k - I) at (k - 1) * 9
    feature = np.zeros(N_POSE_FEATURES)
    feature[(leaf - 1) * 9 : leaf * 9] = (_rot(aa_leaf) - np.eye(3)).ravel()
    offsets = np.einsum("vcp,p->vc", a["posedirs"], feature)
    np.testing.assert_allclose(with_pd - no_pd, offsets @ _rot(aa_go).T, atol=1e-12)
    assert np.abs(offsets).max() > 1e-3  # the check above is not vacuous


def test_region_masks_and_submesh_faces():
    a = _arrays(5)
    hand, foot = (
        [SMPLX_INDEX[j] for j in RIGHT_HAND_SKIN_JOINTS],
        [SMPLX_INDEX[j] for j in FOOT_SKIN_JOINTS],
    )
    owner = np.argmax(a["weights"], axis=1)
    poser = SMPLXPoser(a)
    np.testing.assert_array_equal(poser.hand_vertex_mask(), np.isin(owner, hand))
    np.testing.assert_array_equal(poser.foot_vertex_mask(), np.isin(owner, foot))
    mask = np.zeros(V, dtype=bool)
    mask[[3, 7, 9, 20]] = True
    a["f"] = np.array([[3, 7, 9], [3, 7, 10], [20, 9, 3], [0, 1, 2]])
    faces = SMPLXPoser(a).submesh_faces(mask)
    np.testing.assert_array_equal(faces, [[0, 1, 2], [3, 2, 0]])
    with pytest.raises(ValueError, match=r"mask must be a boolean array of shape \(300,\)"):
        poser.submesh_faces(np.ones(V))


@pytest.mark.parametrize(
    ("key", "value", "match"),
    [
        ("body_pose", np.zeros((2, 20, 3)), r"body_pose must have shape \(2, 21, 3\)"),
        ("right_hand_pose", np.zeros((2, 15)), r"right_hand_pose must have shape \(2, 15, 3\)"),
        ("global_orient", np.zeros((2, 4)), r"global_orient must have shape \(T, 3\)"),
        ("transl", np.zeros((3, 3)), r"transl must have shape \(2, 3\)"),
        ("left_hand_pose", np.zeros((1, 15, 3)), r"left_hand_pose must have shape \(2, 15, 3\)"),
        ("jaw_pose", np.full((2, 3), np.nan), "jaw_pose has 6 non-finite"),
    ],
)
def test_pose_argument_errors_name_argument_and_shape(key, value, match):
    poser = SMPLXPoser(_arrays(6, posedirs=False))
    p = _zero_pose(2)
    p[key] = value
    with pytest.raises(ValueError, match=match):
        poser.pose(**p)
    with pytest.raises(ValueError, match=match):
        poser.joints(**p)


def test_flat_pose_layout_accepted_and_model_errors():
    a = _arrays(7)
    poser = SMPLXPoser(a)
    p = _zero_pose(2)
    p["body_pose"][:, 5] = [0.1, 0.2, 0.3]
    flat = dict(p, body_pose=p["body_pose"].reshape(2, 63))
    np.testing.assert_array_equal(poser.pose(**flat), poser.pose(**p))
    with pytest.raises(ValueError, match=r"posedirs'\] must have shape \(V, 3, 486\)"):
        SMPLXPoser(dict(a, posedirs=a["posedirs"][:, :, :10]))
    with pytest.raises(ValueError, match=r"arrays\['weights'\] must have shape \(300, 55\)"):
        SMPLXPoser(dict(a, weights=a["weights"][:-1]))
    with pytest.raises(ValueError, match="lacks \\['J_regressor'\\]"):
        SMPLXPoser({k: v for k, v in a.items() if k != "J_regressor"})
    with pytest.raises(ValueError, match="betas has 13 values"):
        SMPLXPoser(a, np.zeros(13))


def test_from_file_matches_arrays(tmp_path):
    a = _arrays(8)
    kt = a["kintree_table"].astype(np.uint32)
    kt[0, 0] = 2**32 - 1  # the real files' root marker
    path = tmp_path / "synthetic_smplx.npz"
    np.savez(path, **dict(a, kintree_table=kt))
    p = _zero_pose(2)
    p["body_pose"][:, 3] = [0.4, -0.2, 0.1]
    np.testing.assert_allclose(
        SMPLXPoser.from_file(path, BETAS).pose(**p), SMPLXPoser(a, BETAS).pose(**p), atol=1e-12
    )
    np.testing.assert_allclose(load_smplx_arrays(path)["v_template"], a["v_template"])


# --------------------------------------------------------------------------- evaluator

HAND_RADIUS = 0.015


def _mesh_body_file(tmp_path) -> tuple:
    """A synthetic model whose right hand is a closed icosphere around the right wrist."""
    a = _arrays(9, posedirs=True)
    sphere = trimesh.creation.icosphere(subdivisions=2, radius=HAND_RADIUS)
    n_body, n_hand = V, len(sphere.vertices)
    hand_cols = [SMPLX_INDEX[j] for j in RIGHT_HAND_SKIN_JOINTS]
    w = a["weights"].copy()
    w[:, hand_cols] = 0.0
    w /= w.sum(axis=1, keepdims=True)
    wrist = SMPLX_INDEX["right_wrist"]
    w_hand = np.zeros((n_hand, 55))
    w_hand[:, wrist] = 1.0
    reg = a["J_regressor"].copy()
    centre = reg[wrist] @ a["v_template"]
    a["v_template"] = np.vstack([a["v_template"], sphere.vertices + centre])
    a["weights"] = np.vstack([w, w_hand])
    a["J_regressor"] = np.hstack([reg, np.zeros((55, n_hand))])
    a["shapedirs"] = np.vstack([a["shapedirs"], np.zeros((n_hand, 3, N_COMPONENTS))])
    a["posedirs"] = np.vstack([a["posedirs"], np.zeros((n_hand, 3, N_POSE_FEATURES))])
    a["f"] = np.vstack([a["f"], sphere.faces + n_body])  # random faces stay among the body
    path = tmp_path / "synthetic_smplx.npz"
    np.savez(path, **a)
    return path, a, sphere


@pytest.fixture(scope="module")
def mesh_eval(tmp_path_factory):
    from hoi_envs.metrics.protocol import EvaluationConfig, MotionEvaluator
    from smplx_assets.objects.library import load_object

    tmp = tmp_path_factory.mktemp("lbs")
    path, a, sphere = _mesh_body_file(tmp)
    ev = MotionEvaluator(
        load_object("box"), config=EvaluationConfig(sdf_resolution=24), sdf_cache_dir=tmp,
        smplx_model=path,
    )  # fmt: skip
    return ev, a, sphere


def _standing_record(a, height: float, object_at=None, t: int = 4):
    """Zero body pose, the rest orientation of our world, lowest vertex at ``height``."""
    from hoi_envs.motion.export import MotionRecord

    go = np.array([np.pi / 2, 0.0, 0.0])  # canonical y-up -> world z-up (mjcf)
    shaped = _shaped(a, np.zeros(10))
    J0 = a["J_regressor"][0] @ shaped
    world = (shaped - J0) @ _rot(go).T + J0
    transl = np.array([0.3, -0.2, height - world[:, 2].min()])
    hand = world[V:].mean(axis=0) + transl
    obj = hand if object_at == "hand" else np.array([3.0, 3.0, 0.5])
    return MotionRecord(
        fps=30.0, transl=np.tile(transl, (t, 1)), global_orient=np.tile(go, (t, 1)),
        body_pose=np.zeros((t, 21, 3)), right_hand_pose=np.zeros((t, 15, 3)),
        object_name="box", object_transl=np.tile(obj, (t, 1)),
        object_orient=np.zeros((t, 3)),
    )  # fmt: skip


def test_evaluator_on_smplx_mesh_floating_3cm(mesh_eval):
    ev, a, _ = mesh_eval
    res = ev.evaluate(_standing_record(a, 0.03))
    app = res["approach"]
    assert res["info"]["vertices"] == "smplx_mesh"
    assert app["gd"] == pytest.approx(0.03, abs=1e-9)
    assert res["info"]["ground_distance"]["approach"]["floating_frames"] == 1.0
    assert app["fs"] == 0.0 and app["cr"] == 0.0 and app["iv"] == 0.0 and app["id"] == 0.0
    assert ev.smplx.hand_mask.sum() == len(a["v_template"]) - V


def test_evaluator_on_smplx_mesh_hand_inside_object(mesh_eval):
    ev, a, sphere = mesh_eval
    res = ev.evaluate(_standing_record(a, 0.0, object_at="hand"))
    app = res["approach"]
    assert app["gd"] == pytest.approx(0.0, abs=1e-9)
    assert res["info"]["first_contact_frame"] == 0
    assert app["cr"] == 1.0  # every hand vertex is inside the box
    # IV: the hand's own closed mesh (all inside the 8 x 6 x 5 cm box), voxelised at 2 mm
    assert app["iv"] == pytest.approx(sphere.volume, rel=0.03)
    # ID: deepest hand vertex below the nearest box face (box half sizes 4, 3, 2.5 cm)
    rel = sphere.vertices @ _rot([np.pi / 2, 0.0, 0.0]).T  # the hand in the world (box) axes
    depth = np.min(np.array([0.04, 0.03, 0.025]) - np.abs(rel), axis=1).max()
    assert app["id"] == pytest.approx(-ev.sdf(rel).min(), abs=1e-9)  # these very vertices
    assert app["id"] == pytest.approx(depth, abs=3e-3)  # up to the coarse (24^3) SDF grid


def test_model_without_skinnable_posedirs_is_refused_naming_the_file(tmp_path):
    from hoi_envs.metrics.smplx_vertices import SMPLXVertices
    from smplx_assets.smplx.model_file import SMPLXModelError

    a = _arrays()
    a["posedirs"] = a["posedirs"][:, :, :18]  # loads (any P) but cannot be skinned
    path = tmp_path / "short_posedirs.npz"
    np.savez(path, **a)
    with pytest.raises(SMPLXModelError, match=r"short_posedirs\.npz.*posedirs.*486"):
        SMPLXVertices(path)
