"""Clip format: save/load round trip, malformed files, resampling, windows, qpos."""

from __future__ import annotations

import numpy as np
import pytest

from hoi_envs.motion.clip import (
    CLIP_FORMAT_VERSION,
    ClipFormatError,
    MotionClip,
    load_npz,
    resample,
    rest_clip,
    save_npz,
    to_qpos,
    window,
)
from hoi_envs.util.rotations import axis_angle_to_quat, quat_multiply
from smplx_assets.humanoid.body import neutral_body
from smplx_assets.humanoid.mjcf import build_humanoid
from smplx_assets.humanoid.pose import PoseConverter


def _clip(rng: np.random.Generator, n: int = 31, fps: float = 30.0) -> MotionClip:
    t = np.arange(n) / fps
    yaw = np.stack([np.zeros(n), np.zeros(n), 0.5 * t], 1)
    base = np.array([np.sqrt(0.5), np.sqrt(0.5), 0.0, 0.0])
    return MotionClip(
        name="test",
        fps=fps,
        root_pos=np.stack([0.1 * t, -0.2 * t, 0.95 + 0.01 * np.sin(t)], 1),
        root_rot=quat_multiply(axis_angle_to_quat(yaw), base),
        joint_rot={
            "left_knee": np.stack([0.5 * np.sin(t) + 0.6, np.zeros(n), np.zeros(n)], 1),
            "right_index1": rng.uniform(-0.1, 0.1, (n, 3)),
        },
        category="body",
        source="unit test",
        object_pos=rng.normal(size=(n, 3)),
        object_rot=np.tile([1.0, 0.0, 0.0, 0.0], (n, 1)),
        contacts=rng.random((n, 16)) > 0.5,
    )


def test_save_load_round_trip(tmp_path, rng):
    clip = _clip(rng)
    path = save_npz(clip, tmp_path / "c.npz")
    back = load_npz(path)
    assert back.name == clip.name and back.fps == clip.fps and back.category == "body"
    assert back.source == clip.source
    for key in ("root_pos", "root_rot", "object_pos", "object_rot"):
        np.testing.assert_array_equal(getattr(back, key), getattr(clip, key))
    np.testing.assert_array_equal(back.contacts, clip.contacts)
    assert back.contacts.dtype == bool
    assert set(back.joint_rot) == set(clip.joint_rot)
    for j, v in clip.joint_rot.items():
        np.testing.assert_array_equal(back.joint_rot[j], v)
    assert int(np.load(path)["version"]) == CLIP_FORMAT_VERSION


def _write(path, **arrays):
    np.savez(path, **arrays)
    return path


def _good_arrays(n=5):
    return {
        "version": np.array(CLIP_FORMAT_VERSION),
        "name": np.array("x"),
        "fps": np.array(30.0),
        "category": np.array("body"),
        "source": np.array("t"),
        "root_pos": np.zeros((n, 3)),
        "root_rot": np.tile([1.0, 0, 0, 0], (n, 1)),
        "joint_names": np.array(["left_knee"]),
        "joint_rot": np.zeros((n, 1, 3)),
    }


@pytest.mark.parametrize(
    ("change", "key"),
    [
        ({"root_rot": None}, "root_rot"),
        ({"root_pos": np.zeros((5, 2))}, "root_pos"),
        ({"root_pos": np.full((5, 3), np.nan)}, "root_pos"),
        (
            {
                "root_pos": np.zeros((0, 3)),
                "root_rot": np.zeros((0, 4)),
                "joint_rot": np.zeros((0, 1, 3)),
            },
            "root_pos",
        ),
        ({"joint_names": np.array(["left_tail"])}, "left_tail"),
        ({"joint_rot": np.zeros((5, 2, 3))}, "joint_rot"),
        ({"root_rot": np.tile([1.0, 0, 0, 0], (4, 1))}, "root_rot"),
        ({"version": np.array(99)}, "version"),
        ({"category": np.array("dance")}, "category"),
        ({"contacts": np.zeros((5, 3))}, "contacts"),
    ],
)
def test_malformed_files_name_file_and_key(tmp_path, change, key):
    arrays = _good_arrays()
    for k, v in change.items():
        if v is None:
            del arrays[k]
        else:
            arrays[k] = v
    path = _write(tmp_path / "bad.npz", **arrays)
    with pytest.raises(ClipFormatError) as err:
        load_npz(path)
    assert str(path) in str(err.value) and key in str(err.value)


def test_good_file_loads(tmp_path):
    clip = load_npz(_write(tmp_path / "ok.npz", **_good_arrays()))
    assert clip.n_frames == 5 and set(clip.joint_rot) == {"left_knee"}


def test_not_an_npz(tmp_path):
    path = tmp_path / "junk.npz"
    path.write_bytes(b"not a zip")
    with pytest.raises(ClipFormatError, match=r"junk\.npz"):
        load_npz(path)


def test_in_memory_validation_names_clip():
    with pytest.raises(ClipFormatError, match="'root_rot'"):
        MotionClip("c", 30.0, np.zeros((3, 3)), np.zeros((3, 4)))
    with pytest.raises(ClipFormatError, match="fps"):
        MotionClip("c", 0.0, np.zeros((3, 3)), np.tile([1.0, 0, 0, 0], (3, 1)))


def test_resample_preserves_duration_and_endpoints(rng):
    clip = _clip(rng, n=121, fps=120.0)  # 1.0 s
    out = resample(clip, 30.0)
    assert out.fps == 30.0 and out.n_frames == 31
    assert out.duration == pytest.approx(clip.duration)
    for key in ("root_pos", "root_rot", "object_pos"):
        np.testing.assert_allclose(
            getattr(out, key)[[0, -1]], getattr(clip, key)[[0, -1]], atol=1e-12
        )
    for j in clip.joint_rot:
        np.testing.assert_allclose(
            out.joint_rot[j][[0, -1]], clip.joint_rot[j][[0, -1]], atol=1e-12
        )
    # Interior frames coincide with source frames every 4th frame.
    np.testing.assert_allclose(out.root_pos, clip.root_pos[::4], atol=1e-12)
    np.testing.assert_allclose(
        out.joint_rot["left_knee"], clip.joint_rot["left_knee"][::4], atol=1e-12
    )


def test_resample_upsampling_interpolates(rng):
    clip = _clip(rng, n=11, fps=10.0)
    out = resample(clip, 30.0)
    assert out.n_frames == 31 and out.duration == pytest.approx(1.0)
    mid = 0.5 * (clip.root_pos[0] + clip.root_pos[1])
    np.testing.assert_allclose(out.root_pos[[1, 2]].mean(0), mid, atol=1e-12)
    # Slerp of a rotation about a fixed axis is linear in the angle.
    knee = clip.joint_rot["left_knee"][:, 0]
    np.testing.assert_allclose(out.joint_rot["left_knee"][3, 0], knee[1], atol=1e-12)
    np.testing.assert_allclose(
        out.joint_rot["left_knee"][1, 0], knee[0] + (knee[1] - knee[0]) / 3, atol=1e-12
    )
    # A non-integer number of target frames: the duration shrinks by less than a frame.
    odd = resample(clip, 7.0)
    assert clip.duration - 1 / 7 < odd.duration <= clip.duration


def test_window_length(rng):
    clip = _clip(rng, n=91)
    w = window(clip, 0.5, 1.0)
    assert w.n_frames == 31 and w.duration == pytest.approx(1.0)
    np.testing.assert_array_equal(w.root_pos, clip.root_pos[15:46])
    with pytest.raises(ValueError, match="outside"):
        window(clip, 2.5, 1.0)


@pytest.mark.parametrize("variant", ["full", "body", "hand"])
def test_to_qpos_round_trip_and_clipping(variant):
    model = build_humanoid(variant=variant)
    conv = PoseConverter(model, neutral_body().smplx_pelvis)
    rng = np.random.default_rng(1)
    lo, hi = model.jnt_range[1:].T if variant != "hand" else model.jnt_range.T
    adr = model.jnt_qposadr[1:] if variant != "hand" else model.jnt_qposadr
    q = np.tile(model.qpos0, (4, 1))
    q[:, adr] = rng.uniform(0.8 * lo + 0.2 * hi, 0.2 * lo + 0.8 * hi, (4, len(adr)))
    smplx = conv.to_smplx(q)
    joints = {}
    from smplx_assets.humanoid.skeleton import SMPLX_BODY_POSE_JOINTS, SMPLX_RIGHT_HAND_POSE_JOINTS

    for k, j in enumerate(SMPLX_BODY_POSE_JOINTS):
        joints[j] = smplx["body_pose"][:, k]
    for k, j in enumerate(SMPLX_RIGHT_HAND_POSE_JOINTS):
        joints[j] = smplx["right_hand_pose"][:, k]
    root_pos = q[:, :3] if variant != "hand" else np.zeros((4, 3))
    root_rot = q[:, 3:7] if variant != "hand" else np.tile([1.0, 0, 0, 0], (4, 1))
    clip = MotionClip("rt", 30.0, root_pos, root_rot, joints)
    out = to_qpos(clip, model, conv)
    np.testing.assert_allclose(out.qpos, q, atol=1e-9)
    assert out.n_clipped == 0 and out.max_violation == 0.0
    # Push one knee (or a finger) past its limit: clipped, counted.
    joint = "left_knee" if variant != "hand" else "right_index1"
    clip.joint_rot[joint] = np.tile([0.0, 0.0, 4.0] if variant == "hand" else [4.0, 0, 0], (4, 1))
    out = to_qpos(clip, model, conv)
    assert out.n_clipped >= 4 and out.max_violation > 1.0
    assert np.all(out.qpos[:, adr] >= lo - 1e-12) and np.all(out.qpos[:, adr] <= hi + 1e-12)


def test_rest_clip_is_standing():
    clip = rest_clip("r", 3)
    model = build_humanoid(variant="body")
    out = to_qpos(clip, model)
    np.testing.assert_allclose(out.qpos, np.tile(model.qpos0, (3, 1)), atol=1e-12)
