"""Invariants of every registered environment, each in ~100-200 steps."""

from __future__ import annotations

import inspect
import pickle

import gymnasium as gym
import numpy as np
import pytest

import hoi_envs

PRIOR_IDS = ["hoi_envs:HandPrior-v0", "hoi_envs:BodyPrior-v0"]
ALL_IDS = [f"hoi_envs:{e}" for e in hoi_envs.ENV_IDS]


@pytest.fixture(params=ALL_IDS)
def env_id(request):
    return request.param


def _rollout(env, seed, n):
    obs, info = env.reset(seed=seed)
    env.action_space.seed(seed)
    out = [obs]
    for _ in range(n):
        obs, reward, terminated, truncated, info = env.step(env.action_space.sample() * 0.3)
        out.append(obs)
        if terminated or truncated:
            obs, info = env.reset()
    return np.array(out)


def test_registered_ids():
    for eid in ("HandPrior-v0", "BodyPrior-v0"):
        assert eid in gym.registry
    assert gym.spec("HandPrior-v0").max_episode_steps == hoi_envs.EPISODE_STEPS


def test_gymnasium_and_sb3_check_env(env_id):
    from gymnasium.utils.env_checker import check_env
    from stable_baselines3.common.env_checker import check_env as sb3_check_env

    env = gym.make(env_id)
    check_env(env.unwrapped, skip_render_check=True)
    sb3_check_env(env.unwrapped, warn=False)
    env.close()


def test_spaces_and_observation_structure(env_id):
    env = gym.make(env_id).unwrapped
    obs, info = env.reset(seed=0)
    assert env.action_space.low.min() == -1 and env.action_space.high.max() == 1
    assert sum(env.observation_structure.values()) == env.observation_space.shape[0] == obs.size
    assert info["disc_obs"].shape == (env.disc_obs_dim,)
    assert env.dt == pytest.approx(1 / 30)
    n_act = {"hoi_envs:HandPrior-v0": 48, "hoi_envs:BodyPrior-v0": 57,
             "hoi_envs:BodyTracking-v0": 57}.get(env_id, 105)
    assert env.action_space.shape == (n_act,)


def test_reward_terms_sum_to_reward(env_id):
    env = gym.make(env_id)
    env.reset(seed=1)
    rewards = []
    for _ in range(30):
        _, reward, terminated, truncated, info = env.step(env.action_space.sample() * 0.2)
        terms = [v for k, v in info.items() if k.startswith("reward_")]
        if env_id == "hoi_envs:HandPrior-v0":
            # The hand prior has no task reward: it learns from the style reward alone.
            assert terms == [] and reward == 0.0
        else:
            assert len(terms) >= 3, f"{env_id} reports {len(terms)} reward_* terms"
            assert reward == pytest.approx(sum(terms), abs=1e-12)
        rewards.append(reward)
        if terminated or truncated:
            env.reset()
    if env_id != "hoi_envs:HandPrior-v0":
        assert np.ptp(rewards) > 0  # the terms respond to the state


def test_determinism_under_seed(env_id):
    a = _rollout(gym.make(env_id), 7, 40)
    b = _rollout(gym.make(env_id), 7, 40)
    np.testing.assert_array_equal(a, b)
    c = _rollout(gym.make(env_id), 8, 5)
    assert not np.array_equal(a[:6], c)


def test_200_random_steps_are_stable(env_id):
    env = gym.make(env_id)
    env.reset(seed=3)
    for _ in range(200):
        obs, reward, terminated, truncated, info = env.step(env.action_space.sample())
        assert not info["sim_unstable"]
        assert np.all(np.isfinite(obs)) and np.isfinite(reward)
        if terminated or truncated:
            env.reset()


def test_non_finite_action_raises_and_env_stays_usable(env_id):
    env = gym.make(env_id)
    env.reset(seed=0)
    bad = np.zeros(env.action_space.shape)
    bad[3] = np.nan
    with pytest.raises(ValueError, match="non-finite"):
        env.step(bad)
    obs, *_ = env.step(np.zeros(env.action_space.shape))
    assert np.all(np.isfinite(obs))
    # Out-of-range actions are clipped, not rejected.
    obs, *_ = env.step(np.full(env.action_space.shape, 5.0))
    assert np.all(np.isfinite(obs))


def test_divergence_ends_the_episode_and_reset_recovers(env_id):
    env = gym.make(env_id).unwrapped
    env.reset(seed=0)
    env.data.qvel[:] = 1e6  # blow the state up
    obs, reward, terminated, truncated, info = env.step(np.zeros(env.action_space.shape))
    assert terminated and info["sim_unstable"] and reward == 0.0
    obs, info = env.reset(seed=1)
    assert np.all(np.isfinite(obs))
    _, _, _, _, info = env.step(np.zeros(env.action_space.shape))
    assert not info["sim_unstable"]


def test_pickle_and_subproc_vec_env(env_id):
    from stable_baselines3.common.env_util import make_vec_env
    from stable_baselines3.common.vec_env import SubprocVecEnv

    env = gym.make(env_id)
    clone = pickle.loads(pickle.dumps(env))
    assert clone.observation_space == env.observation_space
    venv = make_vec_env(env_id, n_envs=2, seed=0, vec_env_cls=SubprocVecEnv)
    try:
        obs = venv.reset()
        assert obs.shape == (2, *env.observation_space.shape)
        obs, rewards, dones, infos = venv.step(np.zeros((2, *env.action_space.shape)))
        assert rewards.shape == (2,) and "disc_obs" in infos[0]
    finally:
        venv.close()


def test_rgb_array_frame(env_id):
    env = gym.make(env_id, render_mode="rgb_array", width=160, height=120)
    env.reset(seed=0)
    frame = env.render()
    assert frame.shape == (120, 160, 3) and frame.dtype == np.uint8
    assert frame.std() > 0  # not a blank image
    env.close()


def test_hand_prior_starts_near_a_reference_pose():
    from hoi_envs.grasp.hand_poses import SYNERGY_POSES

    env = gym.make("hoi_envs:HandPrior-v0", reset_noise=0.0).unwrapped
    env.reset(seed=0)
    q = env.data.qpos[env.actuator_qpos_index]
    dists = np.abs(env.reference_poses - q).max(axis=1)
    assert dists.min() < 1e-9
    assert len(env.reference_poses) == len(SYNERGY_POSES)
    with pytest.raises(ValueError, match="reference_poses"):
        gym.make("hoi_envs:HandPrior-v0", reference_poses=np.zeros((2, 5)))


def test_body_prior_targets_and_fall_rule():
    from hoi_envs.envs.body_prior import FALL_PELVIS_HEIGHT, TARGET_PERIOD_S

    env = gym.make("hoi_envs:BodyPrior-v0", reset_noise=0.0).unwrapped
    _, info = env.reset(seed=0)
    assert info["enc_cond"].shape == (6,)
    first = env.root_target.copy()
    steps = int(TARGET_PERIOD_S[1] * 30) + 1
    changed = False
    for _ in range(steps):
        env.step(np.zeros(57))
        changed |= not np.allclose(env.root_target, first)
    assert changed  # targets are resampled during the episode
    env.reset(seed=0)
    env.data.qpos[2] = 0.3  # pelvis on the ground
    import mujoco

    mujoco.mj_kinematics(env.model, env.data)
    assert env.fallen() and 0.3 < FALL_PELVIS_HEIGHT * 1.7


def test_body_prior_standing_start_is_standing():
    env = gym.make("hoi_envs:BodyPrior-v0", reset_noise=0.0).unwrapped
    env.reset(seed=0)
    # Zero action = centre of the limits (the paper's reference): the body bends but the
    # episode should not end in the first steps from the standing start.
    for _ in range(5):
        _, _, terminated, _, _ = env.step(np.zeros(57))
    assert not terminated


def test_hand_features_see_the_wrist_rotation():
    """The wrist's rotation relative to the fixed mount is in the observation (not zeros)."""
    env = gym.make("hoi_envs:HandPrior-v0", reset_noise=0.0).unwrapped
    obs, _ = env.reset(seed=0)
    wrist_6d = obs[:6]
    np.testing.assert_allclose(wrist_6d, [1, 0, 0, 0, 1, 0], atol=1e-6)  # at rest: identity
    q = env.data.qpos.copy()
    q[env.actuator_qpos_index[env.actuator_names.index("right_wrist_z")]] = 0.5
    env.set_state(q, np.zeros(env.model.nv))
    assert not np.allclose(env.current_observation()[:6], wrist_6d)


def test_body_prior_reference_state_initialisation():
    env = gym.make("hoi_envs:BodyPrior-v0", init_qpos="library", reset_noise=0.0).unwrapped
    env.reset(seed=0)
    q = env.data.qpos.copy()
    dists = np.abs(env.init_qpos_bank[:, 2:] - q[2:]).max(axis=1)
    i = int(np.argmin(dists))
    assert dists[i] < 1e-9  # the start state is a library frame...
    np.testing.assert_allclose(env.data.qvel, env.init_qvel_bank[i])  # ...with its velocity
    assert env.init_qvel_bank.shape == (len(env.init_qpos_bank), env.model.nv)
    with pytest.raises(ValueError, match="library"):
        gym.make("hoi_envs:BodyPrior-v0", init_qpos="clips")


def test_pd_reference_standing_holds_the_standing_pose_at_zero_action():
    from hoi_envs.envs.base import DEFAULT_PD_REFERENCE, STANDING_POSE

    assert DEFAULT_PD_REFERENCE == "limits_centre"  # the paper's reference
    centre = gym.make("hoi_envs:BodyPrior-v0").unwrapped
    lo, hi = centre.model.actuator_ctrlrange.T
    np.testing.assert_allclose(centre.pd_targets(np.zeros(57)), 0.5 * (lo + hi))
    env = gym.make("hoi_envs:BodyPrior-v0", pd_reference="standing", reset_noise=0.0).unwrapped
    env.reset(seed=0)
    standing = env.standing_qpos()[env.actuator_qpos_index]
    assert (
        standing[env.actuator_names.index("right_shoulder_z")] == STANDING_POSE["right_shoulder_z"]
    )
    np.testing.assert_array_equal(env.pd_targets(np.zeros(57)), standing)
    env.step(np.zeros(57))
    np.testing.assert_array_equal(env.data.ctrl, standing)  # the PD targets of the step
    # The residual still spans the half range around the new reference (clipped).
    one = env.pd_targets(np.ones(57))
    np.testing.assert_allclose(one, np.minimum(standing + 0.5 * (hi - lo), hi))
    with pytest.raises(ValueError, match="pd_reference must be one of 'limits_centre'"):
        gym.make("hoi_envs:BodyPrior-v0", pd_reference="crouch")
    grasp = gym.make("hoi_envs:FullBodyGrasp-v0", pd_reference="standing").unwrapped
    assert grasp.pd_reference == "standing"
    assert pickle.loads(pickle.dumps(env)).pd_reference == "standing"


def test_body_targets_are_resampled_after_the_reward():
    env = gym.make("hoi_envs:BodyPrior-v0", reset_noise=0.0).unwrapped
    env.reset(seed=0)
    for _ in range(200):
        before = env.root_target.copy()
        obs, reward, _, _, info = env.step(np.zeros(57))
        if not np.array_equal(env.root_target, before):
            break
    else:
        pytest.fail("targets were never resampled")
    # The step's reward and infos use the targets its action pursued ...
    np.testing.assert_array_equal(info["root_target"], before)
    k = env.kinematics()
    expect, _ = body_prior_reward(env, before, info["wrist_target"])
    assert reward == pytest.approx(expect, abs=1e-12)
    # ... the observation's goal blocks show the new ones.
    goal_root = obs[-6:-3]
    from hoi_envs.util.rotations import heading_matrix

    H = heading_matrix(k.rot[0])
    np.testing.assert_allclose(goal_root, H.T @ (env.root_target - k.pos[0]), atol=1e-12)


def body_prior_reward(env, root_target, wrist_target):
    from hoi_envs.task.rewards import body_prior_task_reward

    k = env.kinematics()
    wrist = env.joint_names.index("right_wrist")
    return body_prior_task_reward(
        root_pos=k.pos[0],
        wrist_pos=k.pos[wrist],
        root_target=root_target,
        wrist_target=wrist_target,
        wrist_linvel=k.linvel[wrist],
        config=env.reward_config,
    )


def test_reward_keys_are_the_reward_functions_keys_also_on_divergence(env_id):
    from hoi_envs.task.rewards import BODY_PRIOR_REWARD_KEYS, HOI_REWARD_KEYS
    from hoi_envs.task.tracking import TRACKING_REWARD_KEYS

    env = gym.make(env_id).unwrapped
    expected = {"hoi_envs:BodyPrior-v0": BODY_PRIOR_REWARD_KEYS,
                "hoi_envs:FullBodyGrasp-v0": HOI_REWARD_KEYS,
                "hoi_envs:BodyTracking-v0": TRACKING_REWARD_KEYS}.get(env_id, ())  # fmt: skip
    assert env.reward_keys == expected
    env.reset(seed=0)
    _, _, _, _, info = env.step(np.zeros(env.action_space.shape))
    assert tuple(k for k in info if k.startswith("reward_")) == expected
    env.data.qvel[:] = 1e6
    _, reward, terminated, _, info = env.step(np.zeros(env.action_space.shape))
    assert info["sim_unstable"] and terminated and reward == 0.0
    assert tuple(k for k in info if k.startswith("reward_")) == expected
    assert all(info[k] == 0.0 for k in expected)


def test_class_docstring_is_the_manual(env_id):
    env = gym.make(env_id).unwrapped
    doc = type(env).__doc__
    for section in (
        "## Description",
        "## Action space",
        "## Observation space",
        "## Rewards",
        "## Starting state",
        "## Episode end",
        "## Arguments",
        "## Version history",
    ):
        assert section in doc, section  # fmt: skip
    for arg in inspect.signature(type(env).__init__).parameters:
        if arg != "self":
            assert f"``{arg}``" in doc, arg  # every argument is in the arguments table
