"""The kept wrist target: its pure moves and, in the latent env, its observation block."""

from __future__ import annotations

import numpy as np
import pytest
from scipy.spatial.transform import Rotation

from hoi_agents.hierarchical import wrist_target as wt
from hoi_agents.hierarchical.grasp_status import obs_block
from hoi_agents.hierarchical.latent_env import (
    CONTROLLER_BLOCK,
    CONTROLLER_REFERENCE_SIZE,
    CONTROLLER_SIZE,
    LatentEnvConfig,
    joint_mode,
)

ARM = ("spine1", "spine2", "spine3", "right_collar", "right_shoulder", "right_elbow",
       "right_wrist")  # fmt: skip
QUARTER = Rotation.from_euler("z", 90, degrees=True).as_matrix()
"""A heading frame facing world +y: its forward (+x) axis is world +y."""


def test_constants():
    assert wt.TIME_CONSTANT_S == 0.4
    assert wt.TARGET_LEASH_M == 0.15 and wt.TARGET_LEASH_RAD == 0.6
    assert CONTROLLER_BLOCK == "controller" and CONTROLLER_SIZE == 7
    assert CONTROLLER_REFERENCE_SIZE == 9


def test_advance_moves_by_the_step_in_the_heading_frame():
    eye = np.eye(3)
    pos, rot = wt.advance_target(np.zeros(3), eye, np.array([1.0, 0, 0, 0, 0, 0.5]), QUARTER,
                                 step_m=0.02, step_rad=0.1)  # fmt: skip
    np.testing.assert_allclose(pos, [0.0, 0.02, 0.0], atol=1e-12)  # forward is world +y
    np.testing.assert_allclose(Rotation.from_matrix(rot).as_rotvec(), [0, 0, 0.05], atol=1e-12)
    clipped, _ = wt.advance_target(np.zeros(3), eye, np.array([0, 0, -7.0, 0, 0, 0]), eye,
                                   0.02, 0.1)  # fmt: skip
    np.testing.assert_allclose(clipped, [0.0, 0.0, -0.02])


def test_move_action_lands_the_target_on_a_near_goal_and_saturates_towards_a_far_one():
    start_rot = Rotation.from_euler("x", 0.2).as_matrix()
    goal_rot = Rotation.from_euler("xyz", [0.25, -0.03, 0.04]).as_matrix()
    start, goal = np.array([0.1, 0.2, 0.9]), np.array([0.11, 0.195, 0.905])
    a = wt.move_target_action(start, start_rot, goal, goal_rot, QUARTER, 0.02, 0.1)
    assert np.all(np.abs(a) < 1.0)
    pos, rot = wt.advance_target(start, start_rot, a, QUARTER, 0.02, 0.1)
    np.testing.assert_allclose(pos, goal, atol=1e-12)
    np.testing.assert_allclose(rot, goal_rot, atol=1e-12)
    ahead = start + np.array([0.0, 0.5, 0.0])
    far = wt.move_target_action(start, start_rot, ahead, start_rot, QUARTER, 0.02, 0.1)
    np.testing.assert_allclose(far, [1.0, 0, 0, 0, 0, 0], atol=1e-12)


def test_leash_keeps_a_near_target_and_pulls_a_far_one_onto_the_limit():
    wrist, wrist_rot = np.array([0.0, 0.0, 1.0]), np.eye(3)
    near_rot = Rotation.from_euler("y", 0.3).as_matrix()
    pos, rot = wt.leash_target(wrist + np.array([0.1, 0.0, 0.0]), near_rot, wrist, wrist_rot)
    np.testing.assert_allclose(pos, wrist + np.array([0.1, 0.0, 0.0]))
    np.testing.assert_allclose(rot, near_rot)
    far_rot = Rotation.from_euler("y", 1.5).as_matrix()
    pos, rot = wt.leash_target(wrist + np.array([0.3, 0.4, 0.0]), far_rot, wrist, wrist_rot)
    on_limit = wrist + np.array([0.09, 0.12, 0.0])  # 0.15 m along the line
    np.testing.assert_allclose(pos, on_limit, atol=1e-12)
    np.testing.assert_allclose(Rotation.from_matrix(rot).as_rotvec(), [0, 0.6, 0], atol=1e-12)


def test_target_error_is_target_minus_wrist_in_the_heading_frame():
    err = wt.target_error(np.array([0.0, 0.03, 1.0]), Rotation.from_euler("z", 0.2).as_matrix(),
                          np.array([0.0, 0.0, 1.0]), np.eye(3), QUARTER)  # fmt: skip
    np.testing.assert_allclose(err, [0.03, 0.0, 0.0, 0.0, 0.0, 0.2], atol=1e-12)


def test_wrist_twist_is_the_error_over_the_time_constant_in_the_heading_frame():
    eye = np.eye(3)
    np.testing.assert_allclose(wt.wrist_twist(np.zeros(3), eye, np.zeros(3), eye, eye, 0.3, 1.0),
                               0.0, atol=1e-12)  # fmt: skip
    target_rot = Rotation.from_euler("z", 0.1).as_matrix()
    a = wt.wrist_twist(np.zeros(3), eye, np.array([0.0, 0.012, 0.0]), target_rot, QUARTER,
                       speed=0.3, turn_speed=1.0, time_constant=0.4)  # fmt: skip
    # +y in the world is forward (+x) in that heading frame; 1.2 cm / 0.4 s = 0.03 m/s = 0.1.
    np.testing.assert_allclose(a, [0.1, 0.0, 0.0, 0.0, 0.0, 0.25], atol=1e-12)
    far = wt.wrist_twist(np.zeros(3), eye, np.array([0.0, 0.0, -5.0]), eye, eye, 0.3, 1.0)
    np.testing.assert_allclose(far, [0.0, 0.0, -1.0, 0.0, 0.0, 0.0])  # clipped


def test_wrist_target_needs_the_twist_and_joint_mode_drops_it():
    with pytest.raises(ValueError, match="wrist_target needs wrist_control"):
        LatentEnvConfig(residual_joints=ARM, residual_mode="hold", wrist_target=True)
    config = LatentEnvConfig(residual_joints=ARM, residual_mode="hold", wrist_control=True,
                             wrist_target=True)  # fmt: skip
    joint = joint_mode(config)  # what the report's zero and random rows run
    assert joint.action_mode == "joint" and not (joint.wrist_control or joint.wrist_target)


@pytest.fixture(scope="module")
def env(wrist_target_env_for):
    return wrist_target_env_for("sphere")


def test_the_controller_block_ends_the_observation_and_starts_at_the_wrist(env):
    base = env.unwrapped
    n_base = base.observation_space.shape[0]
    assert env.observation_space.shape == (n_base + CONTROLLER_SIZE,)
    assert list(env.structure)[-1] == CONTROLLER_BLOCK
    assert list(env.structure)[:-1] == list(base.observation_structure)
    obs, _ = env.reset(seed=0)
    assert env.observation_space.contains(obs)
    np.testing.assert_array_equal(obs_block(obs, env.structure, CONTROLLER_BLOCK), 0.0)
    pos, rot = env.wrist_pose()
    target_pos, target_rot = env.wrist_target
    np.testing.assert_array_equal(target_pos, pos)
    np.testing.assert_array_equal(target_rot, rot)


def test_a_zero_action_holds_the_target_and_a_move_shifts_it_by_its_step(env):
    env.reset(seed=1)
    start = env.wrist_target
    zero = np.zeros(env.action_space.shape, dtype=np.float32)
    zero[-7] = -1.0  # finger blend open
    for _ in range(3):
        obs, *_ = env.step(zero)
        np.testing.assert_array_equal(env.wrist_target[0], start[0])
        block = obs_block(obs, env.structure, CONTROLLER_BLOCK)
        expected = wt.target_error(*env.wrist_target, *env.wrist_pose(), env.heading())
        np.testing.assert_allclose(block[1:], expected, rtol=1e-6, atol=1e-7)
        assert block[0] == 0.0  # the blend weight
    up = zero.copy()
    up[-4] = 0.5  # heading-frame z is world up
    target_before = env.wrist_target[0]
    wrist_before = env.wrist_pose()[0]
    obs, *_ = env.step(up)
    moved = target_before + np.array([0.0, 0.0, 0.5 * env.config.wrist_speed * env.decision_s])
    assert np.linalg.norm(moved - wrist_before) < wt.TARGET_LEASH_M  # no leash in this step
    np.testing.assert_allclose(env.wrist_target[0], moved, atol=1e-12)
    # The controller now steers the wrist upwards: the target error it observes (heading
    # frame, z = world up) points up. NOTE: not the wrist's height after one step, which the
    # body's sway moves by a few mm either way.
    error = obs_block(obs, env.structure, CONTROLLER_BLOCK)[1:4]
    assert error[2] > 0.0
    close = zero.copy()
    close[-7] = 1.0
    obs, *_ = env.step(close)
    w = obs_block(obs, env.structure, CONTROLLER_BLOCK)[0]
    assert w == pytest.approx(env.blend_weight) and w > 0.0


def test_controller_reference_adds_the_reference_minus_the_target_and_its_approach_axis(
    wrist_target_env_for,
):
    env = wrist_target_env_for("box", controller_reference=True)
    n_base = env.unwrapped.observation_space.shape[0]
    assert env.observation_space.shape == (n_base + CONTROLLER_SIZE + CONTROLLER_REFERENCE_SIZE,)
    assert not LatentEnvConfig().controller_reference  # off by default
    obs, _ = env.reset(seed=2)
    a = np.zeros(env.action_space.shape, dtype=np.float32)
    a[-7] = -1.0
    a[-6] = 0.5  # move the target forward, so that target and wrist differ
    for _ in range(2):
        obs, *_ = env.step(a)
    block = obs_block(obs, env.structure, CONTROLLER_BLOCK)
    heading = env.heading()
    points, rots = env.unwrapped.reference_world()
    target = env.wrist_target
    np.testing.assert_allclose(block[1:7], wt.target_error(*target, *env.wrist_pose(), heading),
                               rtol=1e-6, atol=1e-7)  # fmt: skip
    np.testing.assert_allclose(block[7:13], wt.target_error(points[0], rots[0], *target, heading),
                               rtol=1e-6, atol=1e-7)  # fmt: skip
    np.testing.assert_allclose(block[13:], heading.T @ rots[0][:, 1], rtol=1e-6, atol=1e-7)
    assert np.linalg.norm(block[13:]) == pytest.approx(1.0, abs=1e-6)
    with pytest.raises(ValueError, match="controller_reference needs wrist_target"):
        LatentEnvConfig(controller_reference=True)
    config = LatentEnvConfig(residual_joints=ARM, residual_mode="hold", wrist_control=True,
                             wrist_target=True, controller_reference=True)  # fmt: skip
    assert not joint_mode(config).controller_reference
