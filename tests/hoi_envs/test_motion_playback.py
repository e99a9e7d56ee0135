"""Playback: clip features are exactly the env's features in the same state."""

from __future__ import annotations

import gymnasium as gym
import mujoco
import numpy as np
import pytest

import hoi_envs  # noqa: F401
from hoi_envs.motion.clip import MotionClip, rest_clip
from hoi_envs.motion.playback import (
    PLAYBACK_ENVS,
    clip_disc_features,
    clip_observations,
    clip_states,
    finite_difference_qvel,
)
from hoi_envs.util.rotations import axis_angle_to_quat, quat_multiply


def _moving_clip(kind: str, n: int = 12) -> MotionClip:
    t = np.arange(n) / 30.0
    s = np.sin(2 * np.pi * t)
    if kind == "hand":
        joints = {
            "right_wrist": np.stack([0.3 * s, 0.1 * s, 0.2 * s], 1),
            "right_index1": np.stack([0 * s, 0.1 * s, 0.6 + 0.5 * s], 1),
            "right_thumb2": np.stack([0.4 + 0.2 * s, 0 * s, 0.3 * s], 1),
        }
    else:
        joints = {
            "left_knee": np.stack([0.5 + 0.4 * s, 0 * s, 0 * s], 1),
            "spine2": np.stack([0.2 * s, 0.1 * s, 0 * s], 1),
            "right_shoulder": np.stack([0 * s, 0.3 * s, -1.0 + 0 * s], 1),
        }
    clip = rest_clip("moving", n, joint_rot=joints, category=kind)
    yaw = axis_angle_to_quat(np.stack([0 * t, 0 * t, 0.8 * t], 1))
    clip.root_rot = quat_multiply(yaw, clip.root_rot)
    clip.root_pos = clip.root_pos + np.stack([0.3 * t, 0 * t, 0.02 * s], 1)
    return clip


@pytest.mark.parametrize("kind", ["hand", "body"])
def test_clip_features_equal_env_features(kind):
    clip = _moving_clip(kind)
    feats = clip_disc_features(clip, kind)
    obs = clip_observations(clip, kind)
    qpos, qvel, conv = clip_states(clip, kind)
    assert conv.n_clipped == 0
    env = gym.make(f"hoi_envs:{PLAYBACK_ENVS[kind]}").unwrapped  # a separate instance
    env.reset(seed=1)
    assert feats.shape == (clip.n_frames, env.disc_obs_dim)
    for t in range(clip.n_frames):
        env.set_state(qpos[t], qvel[t])
        np.testing.assert_allclose(feats[t], env._disc_obs(), rtol=0, atol=1e-9)
        n = obs.shape[1] - (6 if kind == "body" else 0)  # body goal block: env targets
        np.testing.assert_allclose(obs[t, :n], env._observation()[:n], rtol=0, atol=1e-9)
    assert np.ptp(feats, axis=0).max() > 0.1  # the clip moves, features follow
    env.close()


@pytest.mark.parametrize("kind", ["hand", "body"])
def test_set_state_features_equal_stepped_features(kind):
    """The env's post-step features equal set_state(qpos, qvel) + _disc_obs()."""
    env = gym.make(f"hoi_envs:{PLAYBACK_ENVS[kind]}").unwrapped
    env.reset(seed=2)
    rng = np.random.default_rng(0)
    other = gym.make(f"hoi_envs:{PLAYBACK_ENVS[kind]}").unwrapped
    other.reset(seed=3)
    for _ in range(3):
        _, _, _, _, info = env.step(rng.uniform(-0.3, 0.3, env.action_space.shape))
        other.set_state(env.data.qpos.copy(), env.data.qvel.copy())
        np.testing.assert_allclose(other._disc_obs(), info["disc_obs"], rtol=0, atol=1e-9)
    env.close()
    other.close()


def test_finite_difference_velocities():
    model = mujoco.MjModel.from_xml_string(
        "<mujoco><worldbody><body><freejoint/><geom size='0.1'/></body>"
        "<body pos='1 0 0'><joint type='hinge'/><geom size='0.1'/></body></worldbody></mujoco>"
    )
    n, dt = 9, 0.1
    t = np.arange(n) * dt
    q = np.zeros((n, model.nq))
    q[:, 0] = 2.0 * t  # x velocity 2
    w = 0.7  # yaw rate
    q[:, 3] = np.cos(w * t / 2)
    q[:, 6] = np.sin(w * t / 2)
    q[:, 7] = 0.5 * t**2  # hinge accelerates: central difference is exact for a quadratic
    v = finite_difference_qvel(model, q, dt)
    np.testing.assert_allclose(v[:, 0], 2.0, atol=1e-12)
    np.testing.assert_allclose(v[:, 5], w, atol=1e-9)
    np.testing.assert_allclose(v[1:-1, 6], t[1:-1], atol=1e-12)
    assert np.all(v[:, [1, 2, 3, 4]] == 0.0)
