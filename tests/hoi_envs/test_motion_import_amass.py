"""AMASS importer on small synthetic ``.npz`` files in AMASS's layouts (never real data)."""

from __future__ import annotations

import numpy as np
import pytest

from hoi_envs.motion.importers.amass import POSE_LAYOUTS, import_amass
from hoi_envs.motion.importers.common import ImportFormatError
from hoi_envs.motion.importers.kinematics import NeutralKinematics
from hoi_envs.util.rotations import axis_angle_to_matrix, axis_angle_to_quat
from smplx_assets.humanoid.body import neutral_body


def _amass(n: int = 121, width: int = 165, rate_key: str = "mocap_frame_rate", seed: int = 0):
    r = np.random.default_rng(seed)
    poses = r.normal(scale=0.1, size=(n, width))
    poses[:, :3] = [np.pi / 2, 0.0, 0.0]
    return {
        "poses": poses,
        "trans": np.stack([np.linspace(0, 1, n), np.zeros(n), np.full(n, 0.9)], axis=1),
        rate_key: np.array(60.0),
        "betas": np.zeros(16),
        "gender": np.array("neutral"),
    }


@pytest.mark.parametrize(
    ("width", "rate_key"), [(165, "mocap_frame_rate"), (156, "mocap_framerate")]
)
def test_layouts_rates_and_ground(tmp_path, width, rate_key):
    data = _amass(width=width, rate_key=rate_key)
    path = tmp_path / "CMU" / "walk_poses.npz"
    path.parent.mkdir()
    np.savez(path, **data)
    clip = import_amass(path)
    assert clip.fps == 30.0 and clip.n_frames == 61  # 2 s at 60 Hz -> 30 Hz
    lay = POSE_LAYOUTS[width]
    np.testing.assert_allclose(clip.root_rot, axis_angle_to_quat(data["poses"][::2, :3]), atol=1e-9)
    np.testing.assert_allclose(clip.joint_rot["left_hip"], data["poses"][::2, 3:6], atol=1e-9)
    hand = data["poses"][::2, lay["right_hand_pose"]]
    np.testing.assert_allclose(
        axis_angle_to_matrix(clip.joint_rot["right_thumb3"]),
        axis_angle_to_matrix(hand[:, 42:45]),
        atol=1e-9,
    )
    # Pelvis = J0 + trans up to one vertical shift that grounds the clip.
    d = clip.root_pos - (data["trans"][::2] + neutral_body().smplx_pelvis)
    np.testing.assert_allclose(d[:, :2], 0.0, atol=1e-12)
    np.testing.assert_allclose(d[:, 2], d[0, 2], atol=1e-12)
    assert NeutralKinematics().track(clip).lowest_z.min() == pytest.approx(0.0, abs=1e-9)
    assert clip.name == "amass_CMU_walk_poses"
    assert "SMPL-X" in clip.source if width == 165 else "SMPL-H" in clip.source


@pytest.mark.parametrize(
    ("mutate", "words"),
    [
        (lambda d: d.pop("poses"), "missing key 'poses'"),
        (lambda d: d.update(poses=d["poses"][:, :100]), "(T, 165) (SMPL-X) or (T, 156)"),
        (lambda d: d.update(trans=d["trans"][:-3]), "'trans' has 118 frames"),
        (lambda d: d.pop("mocap_frame_rate"), "missing key 'mocap_frame_rate'"),
        (lambda d: d.update(mocap_frame_rate=np.array(0.0)), "must be > 0"),
        (lambda d: d.update(poses=np.full((0, 165), 0.0), trans=np.zeros((0, 3))), "zero frames"),
        (lambda d: d["trans"].__setitem__((5, 2), np.nan), "'trans' contains non-finite"),
    ],
)
def test_malformed_files_name_file_and_key(tmp_path, mutate, words):
    data = _amass()
    mutate(data)
    path = tmp_path / "bad.npz"
    np.savez(path, **data)
    with pytest.raises(ImportFormatError) as err:
        import_amass(path)
    assert str(path) in str(err.value) and words in str(err.value)


def test_not_an_archive(tmp_path):
    path = tmp_path / "junk.npz"
    path.write_text("not a zip")
    with pytest.raises(ImportFormatError, match=r"not a readable \.npz"):
        import_amass(path)
