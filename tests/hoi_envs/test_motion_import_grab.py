"""GRAB importer on small synthetic sequences written in GRAB's real layout (never real data).

The synthetic files are ``.npz`` archives with GRAB's keys, the nested dicts pickled as
0-d object arrays, as GRAB distributes them; synthetic SMPL-X model files carry random
arrays of the right shapes plus ``hands_componentsr`` / ``hands_meanr``.
"""

from __future__ import annotations

import time

import numpy as np
import pytest

from hoi_envs.motion.clip import load_npz
from hoi_envs.motion.importers.common import ImportFormatError
from hoi_envs.motion.importers.grab import (
    GOAL_TEST_OBJECTS,
    GRAB_CONTACT_LABELS,
    IMOS_TEST_SUBJECTS,
    expand_hand_pca,
    import_grab,
    split_of,
)
from hoi_envs.motion.importers.grab_refs import reference_frames
from hoi_envs.motion.importers.kinematics import NeutralKinematics
from hoi_envs.util.rotations import axis_angle_to_matrix, axis_angle_to_quat, quat_to_matrix
from smplx_assets.humanoid.skeleton import SMPLX_INDEX, SMPLX_PARENTS
from smplx_assets.smplx.lbs import SMPLXPoser

RATE = 120
V_OBJ = 20


def _grab_dict(seconds: float = 3.0, n_comps: int = 24, hand_components=None, seed: int = 0):
    """GRAB-layout dict: standing body, object on a table, contacts from 1.0 s on."""
    r = np.random.default_rng(seed)
    n = int(seconds * RATE) + 1
    t = np.arange(n) / RATE
    go = np.tile([np.pi / 2, 0.0, 0.0], (n, 1))
    go[:, 2] = 0.2 * np.sin(t)
    body_pose = r.normal(scale=0.05, size=(n, 63))
    coeffs = r.normal(scale=0.3, size=(n, n_comps))
    fullpose = np.zeros((n, 165))
    fullpose[:, 3:66] = body_pose
    if hand_components is not None:
        comps, mean, flat = hand_components
        fullpose[:, 120:165] = expand_hand_pca(coeffs, comps, mean, flat)
    else:
        fullpose[:, 120:165] = r.normal(scale=0.2, size=(n, 45))
    obj_aa = np.stack([0.3 * t, 0.1 + 0.0 * t, -0.2 * t], axis=1)
    obj_t = np.stack([0.1 + 0.05 * t, -0.4 + 0.0 * t, 0.8 + 0.02 * t], axis=1)
    labels = np.zeros((n, V_OBJ), dtype=np.int64)
    first = RATE  # contact from 1.0 s
    labels[first:, 0] = SMPLX_INDEX["right_index3"] + 1
    peak = int(1.5 * RATE)
    for k, joint in enumerate(("right_thumb3", "right_middle3", "right_wrist", "right_ring3")):
        labels[peak - 2 : peak + 3, 1 + k] = SMPLX_INDEX[joint] + 1
    labels[:, 10] = SMPLX_INDEX["left_index1"] + 1  # a left-hand contact: not ours
    params = {
        "transl": np.tile([0.0, 0.0, 0.9], (n, 1)) + 0.01 * r.normal(size=(n, 3)),
        "global_orient": go,
        "body_pose": body_pose,
        "jaw_pose": np.zeros((n, 3)),
        "leye_pose": np.zeros((n, 3)),
        "reye_pose": np.zeros((n, 3)),
        "left_hand_pose": np.zeros((n, n_comps)),
        "right_hand_pose": coeffs,
        "fullpose": fullpose,
        "expression": np.zeros((n, 10)),
    }
    return {
        "framerate": np.array(float(RATE)),
        "n_frames": np.array(n),
        "gender": np.array("male"),
        "sbj_id": np.array("s1"),
        "obj_name": np.array("banana"),
        "motion_intent": np.array("eat"),
        "n_comps": np.array(n_comps),
        "body": {"params": params, "vtemp": "tools/subject_meshes/male/s1.ply"},
        "object": {
            "params": {"transl": obj_t, "global_orient": obj_aa},
            "object_mesh": "tools/object_meshes/contact_meshes/banana.ply",
        },
        "table": {"params": {"transl": np.zeros((n, 3)), "global_orient": np.zeros((n, 3))}},
        "rhand": {"params": {"global_orient": go, "transl": np.zeros((n, 3))}},
        "lhand": {"params": {"global_orient": go, "transl": np.zeros((n, 3))}},
        "contact": {"body": np.zeros((n, 50), dtype=np.int64), "object": labels},
    }


def _write(path, data) -> None:
    """Write as GRAB does: every value a 0-d object array (dicts pickled)."""
    out = {}
    for k, v in data.items():
        a = np.empty((), dtype=object)
        a[()] = v
        out[k] = a
    np.savez(path, **out)


def _model_file(tmp_path, flat_mean_seed: int = 1):
    r = np.random.default_rng(flat_mean_seed)
    v = 200
    reg = r.random((55, v))
    w = r.random((v, 55)) ** 4
    comps = np.linalg.qr(r.normal(size=(45, 45)))[0]
    mean = r.normal(scale=0.2, size=45)
    arrays = {
        "v_template": r.normal(scale=0.3, size=(v, 3)),
        "f": r.integers(0, v, size=(2 * v, 3)),
        "shapedirs": r.normal(scale=0.02, size=(v, 3, 10)),
        "J_regressor": reg / reg.sum(axis=1, keepdims=True),
        "weights": w / w.sum(axis=1, keepdims=True),
        "kintree_table": np.array([SMPLX_PARENTS, np.arange(55)], dtype=np.int64),
        "hands_componentsr": comps,
        "hands_meanr": mean,
    }
    path = tmp_path / "SMPLX_SYNTH.npz"
    np.savez(path, **arrays)
    return path, comps, mean


@pytest.fixture(scope="module")
def neutral_import(tmp_path_factory):
    path = tmp_path_factory.mktemp("grab") / "s1" / "banana_eat_1.npz"
    path.parent.mkdir()
    data = _grab_dict()
    _write(path, data)
    return path, data, import_grab(path)


def test_contact_labels_are_smplx_index_plus_one():
    assert GRAB_CONTACT_LABELS[0] == 22  # GRAB 'R_Hand'
    assert GRAB_CONTACT_LABELS[1] == 41  # 'R_Index1'
    assert GRAB_CONTACT_LABELS[-1] == 55  # 'R_Thumb3'
    assert len(GRAB_CONTACT_LABELS) == 16


def test_splits():
    assert GOAL_TEST_OBJECTS == {"apple", "binoculars", "camera", "mug", "toothpaste"}
    assert IMOS_TEST_SUBJECTS == {"s10"}
    assert split_of("grab/s10/banana_eat_1.npz") == "test"
    assert split_of("/data/grab/s3/mug_drink_2.npz") == "test"
    assert split_of("grab/s3/banana_pass_1.npz") == "train"
    with pytest.raises(ValueError, match="not a GRAB sequence path"):
        split_of("motions/walk.npz")


def test_expand_hand_pca_formula():
    comps = np.arange(9.0).reshape(3, 3)
    mean = np.array([1.0, 2.0, 3.0])
    c = np.array([[1.0, 2.0]])
    np.testing.assert_allclose(expand_hand_pca(c, comps, mean, True), [[6.0, 9.0, 12.0]])
    np.testing.assert_allclose(expand_hand_pca(c, comps, mean, False), [[7.0, 11.0, 15.0]])


def test_clip_rates_rotations_and_contacts(neutral_import):
    _, data, res = neutral_import
    clip, p = res.clip, data["body"]["params"]
    assert clip.fps == 30.0 and clip.n_frames == 91  # 3 s at 30 Hz
    # 120 -> 30 Hz keeps every 4th frame exactly.
    np.testing.assert_allclose(
        clip.root_rot, axis_angle_to_quat(p["global_orient"][::4]), atol=1e-9
    )
    np.testing.assert_allclose(
        axis_angle_to_matrix(clip.joint_rot["right_index1"]),
        axis_angle_to_matrix(p["fullpose"][::4, 120:123]),
        atol=1e-9,
    )
    np.testing.assert_allclose(clip.joint_rot["left_knee"], p["body_pose"][::4, 9:12], atol=1e-9)
    c = clip.contacts
    assert not c[:30].any() and c[30:, 3].all()  # right_index3 from 1.0 s on
    assert c[45, [0, 3, 6, 12, 15]].all() and c[45].sum() == 5
    assert res.split == "train" and res.subject == "s1" and res.object_name == "banana"
    assert any("fullpose" in n for n in res.notes)


def test_ground_alignment_puts_lowest_point_on_floor(neutral_import):
    _, _, res = neutral_import
    low = NeutralKinematics().track(res.clip).lowest_z
    np.testing.assert_allclose(low, 0.0, atol=1e-9)


@pytest.mark.parametrize("transposed", [True, False])
def test_object_rotation_convention(tmp_path, transposed):
    path = tmp_path / "s2" / "banana_lift.npz"
    path.parent.mkdir()
    data = _grab_dict(seconds=1.2)
    _write(path, data)
    clip = import_grab(path, object_rotation_transposed=transposed).clip
    aa = data["object"]["params"]["global_orient"][::4]
    v = np.array([0.05, -0.02, 0.1])
    R = axis_angle_to_matrix(aa)
    grab_world = np.einsum("b,tbc->tc", v, R)  # GRAB: verts @ R
    ours = np.einsum("tab,b->ta", quat_to_matrix(clip.object_rot), v)
    if transposed:
        np.testing.assert_allclose(ours, grab_world, atol=1e-9)
    else:
        np.testing.assert_allclose(ours, np.einsum("tab,b->ta", R, v), atol=1e-9)
        assert np.abs(ours - grab_world).max() > 1e-3
    offset = clip.object_pos - data["object"]["params"]["transl"][::4]
    np.testing.assert_allclose(offset, offset[:1].repeat(len(offset), 0), atol=1e-12)


def test_references_chosen_frame_and_object_frame(neutral_import):
    _, _, res = neutral_import
    clip = res.clip
    assert reference_frames(clip.contacts, clip.fps) == [45, 43, 44, 46, 47]
    assert len(res.references) == 5
    ref = res.references[0]
    track = NeutralKinematics().track(clip)
    R_o, t_o = quat_to_matrix(clip.object_rot[45]), clip.object_pos[45]
    np.testing.assert_allclose(ref.wrist_pos_obj, R_o.T @ (track.joint_pos[45, 0] - t_o), atol=1e-9)
    np.testing.assert_allclose(R_o @ ref.wrist_rot_obj, track.joint_rot[45, 0], atol=1e-9)
    np.testing.assert_array_equal(ref.target_contacts, clip.contacts[45])
    np.testing.assert_allclose(ref.object_pose[:3], t_o)
    assert ref.object_name == "banana" and ref.score == 5.0


def test_trajectories_from_first_contact(tmp_path):
    path = tmp_path / "s1" / "banana_pass_1.npz"
    path.parent.mkdir()
    _write(path, _grab_dict(seconds=6.0))
    t0 = time.perf_counter()
    res = import_grab(path)
    assert time.perf_counter() - t0 < 10.0
    # 5 s after the first contact at 1 s: 75 targets, 4 s windows every 1 s -> 2 windows.
    assert len(res.trajectories) == 2
    assert all(len(t) == 60 for t in res.trajectories)
    np.testing.assert_allclose(
        res.trajectories[0].root_targets[0], res.clip.root_pos[32], atol=1e-9
    )
    np.testing.assert_allclose(
        res.trajectories[1].root_targets[0], res.clip.root_pos[62], atol=1e-9
    )


def test_pca_expansion_with_model_detects_the_hand_mean(tmp_path):
    model, comps, mean = _model_file(tmp_path)
    for flat in (False, True):
        path = tmp_path / "s1" / f"banana_eat_{int(flat)}.npz"
        path.parent.mkdir(exist_ok=True)
        data = _grab_dict(seconds=1.0, n_comps=12, hand_components=(comps, mean, flat))
        _write(path, data)
        res = import_grab(path, smplx_model=model)
        want = expand_hand_pca(data["body"]["params"]["right_hand_pose"][::4], comps, mean, flat)
        np.testing.assert_allclose(
            axis_angle_to_matrix(res.clip.joint_rot["right_thumb2"]),
            axis_angle_to_matrix(want[:, 39:42]),
            atol=1e-9,
        )
        assert any(f"flat_hand_mean={flat}" in n for n in res.notes)
        # Ground from the SMPL-X mesh: its lowest vertex is on the floor in every frame.
        poser = SMPLXPoser.from_file(model)
        from hoi_envs.motion.importers.kinematics import SMPLXKinematics

        verts = poser.pose(**SMPLXKinematics(poser).params(res.clip))
        np.testing.assert_allclose(verts[..., 2].min(axis=1), 0.0, atol=1e-9)
    del data["body"]["params"]["fullpose"]
    _write(path, data)
    res = import_grab(path, smplx_model=model)
    assert any("hands_meanr added" in n for n in res.notes)


def _drop(*keys):
    def f(d):
        node = d
        for k in keys[:-1]:
            node = node[k]
        del node[keys[-1]]

    return f


def _set(value, *keys):
    def f(d):
        node = d
        for k in keys[:-1]:
            node = node[k]
        node[keys[-1]] = value(node[keys[-1]]) if callable(value) else value

    return f


def _nan(a):
    a = np.array(a, dtype=float)
    a[3, 1] = np.nan
    return a


@pytest.mark.parametrize(
    ("mutate", "words"),
    [
        (_drop("body"), "missing key 'body'"),
        (_drop("body", "params", "transl"), "missing key 'transl'"),
        (_set(lambda a: a[:, :60], "body", "params", "body_pose"), "'body_pose' must have shape"),
        (_set(_nan, "object", "params", "transl"), "'transl' contains non-finite"),
        (_set(lambda a: a[:0], "body", "params", "transl"), "'transl' has zero frames"),
        (_set(lambda a: a + 60, "contact", "object"), "integer labels in [0, 55]"),
        (_set(lambda a: a[:-1], "object", "params", "global_orient"), "has 360 frames"),
        (_drop("body", "params", "fullpose"), "--smplx-model"),
        (_set("table", "contact"), "key 'contact' must be a dict"),
        (_set(np.array(7), "n_frames"), "key 'n_frames' is 7"),
    ],
)
def test_malformed_files_name_file_and_key(tmp_path, mutate, words):
    data = _grab_dict()
    mutate(data)
    path = tmp_path / "s1" / "bad_eat_1.npz"
    path.parent.mkdir()
    _write(path, data)
    with pytest.raises(ImportFormatError) as err:
        import_grab(path)
    assert str(path) in str(err.value) and words in str(err.value)


def test_saved_clip_round_trips(neutral_import, tmp_path):
    from hoi_envs.motion.clip import save_npz

    _, _, res = neutral_import
    back = load_npz(save_npz(res.clip, tmp_path / "c.npz"))
    np.testing.assert_array_equal(back.contacts, res.clip.contacts)
    np.testing.assert_allclose(back.object_pos, res.clip.object_pos)


def test_subject_thumb_alignment_keeps_hand_object_offset(tmp_path):
    from hoi_envs.motion.importers.kinematics import SMPLXKinematics
    from smplx_assets.smplx.model_file import load_smplx_arrays

    model, comps, mean = _model_file(tmp_path)
    path = tmp_path / "s1" / "banana_eat_1.npz"
    path.parent.mkdir()
    data = _grab_dict(seconds=2.0, n_comps=12, hand_components=(comps, mean, False))
    _write(path, data)
    arrays = load_smplx_arrays(model)
    vt = arrays["v_template"] * 1.1 + [0.02, 0.05, -0.03]
    res = import_grab(path, smplx_model=model, subject_vtemp=vt)
    ref = reference_frames(res.clip.contacts, 30.0)[0]
    p, k = data["body"]["params"], 4 * ref
    hand = expand_hand_pca(p["right_hand_pose"][k : k + 1], comps, mean, False)
    subj = SMPLXPoser({**arrays, "v_template": vt})
    j = subj.joints(p["global_orient"][k : k + 1], p["body_pose"][k : k + 1], hand,
                    p["transl"][k : k + 1])  # fmt: skip
    thumb_subject = j[0, [SMPLX_INDEX[f"right_thumb{i}"] for i in (1, 2, 3)]].mean(axis=0)
    thumb_neutral = SMPLXKinematics(SMPLXPoser(arrays)).track(res.clip).thumb_pos[ref]
    np.testing.assert_allclose(
        thumb_neutral - res.clip.object_pos[ref],
        thumb_subject - data["object"]["params"]["transl"][k],
        atol=1e-9,
    )
    assert any("subject's template mesh" in n for n in res.notes)


def test_cli_writes_clip_references_trajectories_without_overwriting(tmp_path, capsys):
    from hoi_envs.grasp.reference import load_references
    from hoi_envs.motion.__main__ import main
    from hoi_envs.task.trajectories import Trajectory

    path = tmp_path / "s1" / "banana_eat_1.npz"
    path.parent.mkdir()
    _write(path, _grab_dict(seconds=5.5))
    out = tmp_path / "out"
    assert main(["import", "grab", str(path), "--out", str(out)]) == 0
    first = capsys.readouterr().out
    assert main(["import", "grab", str(path), "--out", str(out)]) == 0
    second = capsys.readouterr().out
    name = "grab_s1_banana_eat_1"
    assert f"wrote {out / name}.npz" in first and f"wrote {out / name}-1.npz" in second
    assert load_npz(out / f"{name}.npz").n_frames == 166
    assert len(load_references(out / f"{name}-grasps.npz")) == 5
    assert len(Trajectory.from_npz(out / f"{name}-traj000.npz")) == 60
    assert (out / f"{name}-traj000-1.npz").exists() and not (out / f"{name}-traj001.npz").exists()
    assert main(["import", "grab", str(tmp_path / "missing.npz"), "--out", str(out)]) == 2
    assert "no such file" in capsys.readouterr().err
