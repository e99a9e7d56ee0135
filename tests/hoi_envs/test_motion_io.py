import numpy as np
import pytest
from scipy.spatial.transform import Rotation

from hoi_envs.motion.export import (
    FORMAT_VERSION,
    MotionFormatError,
    MotionRecord,
    load_smplx_npz,
    qpos_from_record,
    record_from_qpos,
    save_smplx_npz,
)
from smplx_assets.humanoid.body import neutral_body
from smplx_assets.humanoid.mjcf import build_humanoid

T = 6


@pytest.fixture(scope="module")
def full_model():
    return build_humanoid(neutral_body(), "full")


def _record(t: int = T, **kw) -> MotionRecord:
    rng = np.random.default_rng(1)
    args = dict(
        fps=30.0,
        transl=rng.normal(size=(t, 3)),
        global_orient=rng.normal(size=(t, 3)) * 0.3,
        body_pose=rng.normal(size=(t, 21, 3)) * 0.2,
        right_hand_pose=rng.normal(size=(t, 15, 3)) * 0.2,
        object_name="sphere",
        object_transl=rng.normal(size=(t, 3)),
        object_orient=rng.normal(size=(t, 3)) * 0.5,
        phase=np.linspace(0, 1, t),
        wrist_targets=rng.normal(size=(3, 3)),
        wrist_target_frames=np.array([0, 2, 4]),
        table_pos=np.array([0.0, -0.8, 0.73]),
    )
    args.update(kw)
    return MotionRecord(**args)


def _in_limit_qpos(model, rng, t):
    q = np.tile(model.qpos0, (t, 1))
    lo, hi = model.jnt_range[1:, 0], model.jnt_range[1:, 1]
    adr = model.jnt_qposadr[1:]
    q[:, adr] = lo + (hi - lo) * rng.uniform(0.05, 0.95, size=(t, len(adr)))
    q[:, :3] = rng.normal(size=(t, 3))
    quat = Rotation.random(t, random_state=2).as_quat()[:, [3, 0, 1, 2]]
    q[:, 3:7] = quat * np.sign(quat[:, :1])  # canonical sign (w >= 0), as from_rotvec gives
    return q


def test_save_load_round_trip_and_smplx_keys(tmp_path):
    rec = _record()
    path = save_smplx_npz(tmp_path / "m.npz", rec)
    with np.load(path) as f:
        assert f["body_pose"].shape == (T, 63) and f["right_hand_pose"].shape == (T, 45)
        assert f["left_hand_pose"].shape == (T, 45) and not f["left_hand_pose"].any()
        for key, width in (("jaw_pose", 3), ("leye_pose", 3), ("reye_pose", 3), ("expression", 10)):
            assert f[key].shape == (T, width) and not f[key].any()
        assert f["betas"].shape == (10,) and str(f["gender"]) == "neutral"
        assert (
            float(f["mocap_frame_rate"]) == 30.0 and int(f["hoi_format_version"]) == FORMAT_VERSION
        )
    back = load_smplx_npz(path)
    for name in ("transl", "global_orient", "body_pose", "right_hand_pose", "object_transl",
                 "object_orient", "phase", "wrist_targets", "wrist_target_frames", "table_pos",
                 "betas"):  # fmt: skip
        np.testing.assert_array_equal(getattr(back, name), getattr(rec, name), err_msg=name)
    assert back.fps == 30.0 and back.object_name == "sphere" and back.n_frames == T


def test_optional_keys_absent_round_trip(tmp_path):
    rec = MotionRecord(30.0, np.zeros((2, 3)), np.zeros((2, 3)), np.zeros((2, 63)),
                       np.zeros((2, 45)))  # fmt: skip
    back = load_smplx_npz(save_smplx_npz(tmp_path / "m.npz", rec))
    assert back.object_transl is None and back.phase is None and back.object_name is None
    assert back.body_pose.shape == (2, 21, 3)


def _write(path, **arrays):
    np.savez(path, **arrays)
    return path


def _valid_arrays(t=4):
    return dict(transl=np.zeros((t, 3)), global_orient=np.zeros((t, 3)),
                body_pose=np.zeros((t, 63)), right_hand_pose=np.zeros((t, 45)),
                mocap_frame_rate=np.array(30.0))  # fmt: skip


@pytest.mark.parametrize(
    ("change", "words"),
    [
        ({"drop": "body_pose"}, ["missing", "body_pose"]),
        ({"drop": "mocap_frame_rate"}, ["missing", "mocap_frame_rate"]),
        ({"body_pose": np.zeros((4, 62))}, ["body_pose", "(4, 62)", "(T, 63)"]),
        ({"global_orient": np.zeros((3, 3))}, ["global_orient", "3 frames", "transl has 4"]),
        ({"transl": np.full((4, 3), np.nan)}, ["transl", "non-finite", "frame 0"]),
        ({"object_transl": np.zeros((4, 3))}, ["object_orient", "together"]),
        ({"mocap_frame_rate": np.array(0.0)}, ["mocap_frame_rate", "positive"]),
    ],
)
def test_malformed_files_name_file_and_key(tmp_path, change, words):
    arrays = _valid_arrays()
    if "drop" in change:
        del arrays[change.pop("drop")]
    arrays.update(change)
    path = _write(tmp_path / "bad.npz", **arrays)
    with pytest.raises(MotionFormatError) as err:
        load_smplx_npz(path)
    msg = str(err.value)
    assert str(path) in msg
    for w in words:
        assert w in msg, msg


def test_zero_frames_and_unreadable(tmp_path):
    arrays = {k: (v[:0] if v.ndim else v) for k, v in _valid_arrays().items()}
    path = _write(tmp_path / "empty.npz", **arrays)
    with pytest.raises(MotionFormatError, match=r"empty\.npz: key 'transl' has 0 frames"):
        load_smplx_npz(path)
    junk = tmp_path / "junk.npz"
    junk.write_bytes(b"not a zip")
    with pytest.raises(MotionFormatError, match=r"junk\.npz: not a readable"):
        load_smplx_npz(junk)


def test_qpos_record_round_trip_exact(full_model):
    m = full_model
    q = _in_limit_qpos(m, np.random.default_rng(0), 8)
    pelvis = neutral_body().smplx_pelvis
    rec = record_from_qpos(q, m, pelvis, 30.0)
    assert rec.object_transl is None  # the humanoid model has no object
    np.testing.assert_allclose(qpos_from_record(rec, m, pelvis), q, atol=1e-9)


def test_scene_round_trip_with_object(tmp_path):
    from smplx_assets.objects.library import load_object
    from smplx_assets.scene import SceneConfig, build_scene

    body = neutral_body()
    m = build_scene(SceneConfig(variant="full", body=body, object=load_object("sphere")))
    rng = np.random.default_rng(3)
    q = _in_limit_qpos(m, rng, 5)
    adr = m.joint("object_root").qposadr[0]
    q[:, adr : adr + 3] = rng.normal(size=(5, 3))
    quat = Rotation.random(5, random_state=4).as_quat()[:, [3, 0, 1, 2]]
    q[:, adr + 3 : adr + 7] = quat * np.sign(quat[:, :1])
    rec = record_from_qpos(q, m, body.smplx_pelvis, 30.0, object_name="sphere")
    np.testing.assert_allclose(rec.object_transl, q[:, adr : adr + 3])
    back = load_smplx_npz(save_smplx_npz(tmp_path / "s.npz", rec))
    np.testing.assert_allclose(qpos_from_record(back, m, body.smplx_pelvis), q, atol=1e-9)


def test_record_validation_messages():
    with pytest.raises(MotionFormatError, match="right_hand_pose"):
        _record(right_hand_pose=np.zeros((T, 14, 3)))
    with pytest.raises(MotionFormatError, match="fps"):
        _record(fps=-1)
    with pytest.raises(MotionFormatError, match="wrist_target_frames"):
        _record(wrist_target_frames=np.array([0.5, 1.0, 2.0]))
    with pytest.raises(MotionFormatError, match="phase"):
        _record(phase=np.zeros(T + 1))
