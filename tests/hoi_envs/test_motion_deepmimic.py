"""DeepMimic retargeting: rest pose, joint signs, heading, loops, library quality."""

from __future__ import annotations

import numpy as np
import pytest

from hoi_envs.motion.deepmimic import FRAME_WIDTH, loop, retarget, retarget_frames
from hoi_envs.motion.library import list_clips
from hoi_envs.util.rotations import heading_angle, quat_to_matrix
from smplx_assets.humanoid.mjcf import CANONICAL_TO_WORLD_QUAT


def _rest_frames(n: int = 3) -> np.ndarray:
    f = np.zeros((n, FRAME_WIDTH))
    f[:, 0] = 1 / 30
    f[:, 2] = 0.88
    for start in (4, 8, 12, 16, 21, 25, 30, 35, 39):
        f[:, start] = 1.0  # identity quaternions (w first)
    return f


def test_rest_pose_is_standing_with_arms_down():
    root_pos, root_rot, joints = retarget_frames(_rest_frames())
    np.testing.assert_allclose(root_rot, np.tile(CANONICAL_TO_WORLD_QUAT, (3, 1)), atol=1e-12)
    for j, aa in joints.items():
        if j.endswith("shoulder"):
            sign = -1.0 if j.startswith("left") else 1.0
            np.testing.assert_allclose(aa, np.tile([0, 0, sign * np.pi / 2], (3, 1)), atol=1e-9)
        else:
            np.testing.assert_allclose(aa, 0.0, atol=1e-12, err_msg=j)
    assert root_pos[0, 2] == pytest.approx(0.952, abs=0.03)  # our standing pelvis height


def test_joint_signs():
    f = _rest_frames(1)
    f[0, 20] = -0.5  # right knee (DeepMimic flexion is negative)
    f[0, 29] = 0.5  # right elbow
    f[0, 43] = 0.5  # left elbow
    _, _, joints = retarget_frames(f)
    np.testing.assert_allclose(joints["right_knee"][0], [0.5, 0, 0], atol=1e-12)  # our +x
    np.testing.assert_allclose(joints["right_elbow"][0], [0, 0.5, 0], atol=1e-9)  # right +y
    np.testing.assert_allclose(joints["left_elbow"][0], [0, -0.5, 0], atol=1e-9)  # left -y
    # Forward translation in DeepMimic (+x) is forward for us (world -y).
    f = _rest_frames(2)
    f[1, 1] = 1.0
    pos, _, _ = retarget_frames(f)
    d = pos[1] - pos[0]
    assert d[1] < -0.9 and abs(d[0]) < 1e-9 and abs(d[2]) < 1e-9


def test_loop_is_continuous():
    t = np.arange(11) / 10
    pos = np.stack([0.1 * t, -t, 0.9 + 0.01 * np.sin(2 * np.pi * t)], 1)
    rot = np.tile(CANONICAL_TO_WORLD_QUAT, (11, 1))
    joints = {"left_knee": np.stack([np.sin(2 * np.pi * t), 0 * t, 0 * t], 1)}
    p, r, j = loop(pos, rot, joints, 3)
    assert p.shape == (31, 3) and r.shape == (31, 4) and j["left_knee"].shape == (31, 3)
    steps = np.linalg.norm(np.diff(p, axis=0), axis=1)
    assert steps.max() < 1.01 * steps.min() + 1e-9
    np.testing.assert_allclose(p[-1, :2], 3 * (pos[-1, :2] - pos[0, :2]), atol=1e-12)


def test_walk_walks_forward():
    clip, n_clipped = retarget("walk")
    assert n_clipped == 0 and clip.fps == 30.0 and clip.duration > 4.0
    R = quat_to_matrix(clip.root_rot)
    yaw = heading_angle(R)  # heading of the pelvis' left axis; forward is 90 deg from it
    forward = np.stack([-np.sin(yaw), np.cos(yaw)], 1) * -1.0
    step = np.diff(clip.root_pos[:, :2], axis=0)
    along = np.sum(step * forward[:-1], axis=1)
    assert along.sum() > 0.8 * np.linalg.norm(step.sum(0)) and along.sum() > 3.0
    assert "deepmimic_walk" in list_clips("body") and "deepmimic_run" in list_clips("body")
