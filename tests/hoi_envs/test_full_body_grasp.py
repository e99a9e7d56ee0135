"""FullBodyGrasp-v0 specifics: stages, references, targets, noise, termination."""

from __future__ import annotations

import gymnasium as gym
import numpy as np
import pytest

from hoi_envs.envs.base import FINGER_RESIDUAL_SCALE
from hoi_envs.envs.full_body_grasp import (
    INIT_DISTANCE_RANGE,
    OBJECT_EDGE_OFFSET,
    FullBodyGraspEnv,
    reference_rotations_obj,
)
from hoi_envs.task.phase import PHASE_VALUES, Phase
from hoi_envs.task.rewards import TARGET_REACHED_RADIUS
from hoi_envs.task.trajectories import Trajectory
from smplx_assets.scene import TABLE_HALF_SIZE, TABLE_HEIGHT


def _table(env: FullBodyGraspEnv) -> np.ndarray:
    """The table's mocap position (a view: writing it moves the table)."""
    return env.data.mocap_pos[env.model.body("table").mocapid[0]]


@pytest.fixture(scope="module")
def env():
    e = gym.make("hoi_envs:FullBodyGrasp-v0").unwrapped
    yield e
    e.close()


def test_object_on_table_in_front_and_table_moves_with_it(env):
    for seed in range(3):
        env.reset(seed=seed)
        obj, _ = env.object_pose()
        root = env.data.qpos[:3]
        dist = np.linalg.norm(obj[:2] - root[:2])
        assert INIT_DISTANCE_RANGE[0] - 0.1 < dist < INIT_DISTANCE_RANGE[1] + 0.1
        table = _table(env)
        # The table moves with the object: the object sits OBJECT_EDGE_OFFSET from its edge.
        assert table[1] + TABLE_HALF_SIZE[1] - obj[1] == pytest.approx(OBJECT_EDGE_OFFSET)
        assert table[2] + TABLE_HALF_SIZE[2] == pytest.approx(TABLE_HEIGHT)


def test_reference_follows_the_object(env):
    env.noise = False
    env.reset(seed=0)
    ref_pos, ref_rot = env.reference_world()
    ref = env.references[env.ref_index]
    obj_pos, obj_rot = env.object_pose()
    np.testing.assert_allclose(ref_pos[0], obj_rot @ ref.wrist_pos_obj + obj_pos, atol=1e-12)
    np.testing.assert_allclose(ref_rot[0], obj_rot @ ref.wrist_rot_obj, atol=1e-12)
    rots = reference_rotations_obj(ref)
    for r in rots:  # proper rotations
        np.testing.assert_allclose(r @ r.T, np.eye(3), atol=1e-9)
    env.noise = True


def test_stage_one_fixes_the_object():
    e = FullBodyGraspEnv(stage=1, noise=False)
    e.reset(seed=0)
    start, _ = e.object_pose()
    _table(e)[2] = -5.0  # pull the table away
    for _ in range(20):
        e.step(np.zeros(105))
    np.testing.assert_allclose(e.object_pose()[0], start, atol=0.01)
    free = FullBodyGraspEnv(stage=2, noise=False)
    free.reset(seed=0)
    _table(free)[2] = -5.0
    dropped = False
    for _ in range(20):
        _, _, terminated, _, info = free.step(np.zeros(105))
        dropped |= info["object_dropped"]
        if terminated:
            break
    assert dropped and terminated
    with pytest.raises(ValueError, match="stage"):
        FullBodyGraspEnv(stage=3)


def test_a_drop_is_reported_but_goes_on_without_terminate_on_drop():
    e = FullBodyGraspEnv(stage=2, noise=False, terminate_on_drop=False, pd_reference="standing")
    e.reset(seed=0)
    _table(e)[2] = -5.0  # the object falls to the floor
    seen = []
    for _ in range(40):
        _, _, terminated, _, info = e.step(np.zeros(105))
        seen.append(info["object_dropped"])
        assert not terminated  # standing under PD: neither a fall nor the drop ends it
    assert seen[-1] and sum(seen) >= 10


def test_targets_advance_when_the_wrist_reaches_them():
    wrist = np.array([0.0, -0.6, 1.0])
    traj = Trajectory(np.zeros((3, 3)), np.stack([wrist, wrist + 0.5, wrist + 1.0]))
    e = FullBodyGraspEnv(trajectory=traj, noise=False, trajectory_start="reached")
    e.reset(seed=0)
    at = e.kinematics().pos[e.joint_names.index("right_wrist")]
    far = np.linalg.norm(at - traj.wrist_targets[0]) > TARGET_REACHED_RADIUS
    assert far and e.target_index == 0
    np.testing.assert_array_equal(e.wrist_target, traj.wrist_targets[0])
    # Put the target on the wrist: the next step counts it and activates the next one.
    e.trajectory = Trajectory(traj.root_targets, np.stack([at, wrist + 0.5, wrist + 1.0]))
    _, _, _, _, info = e.step(np.zeros(105))
    assert info["n_success"] == 1 and info["target_index"] == 1
    np.testing.assert_array_equal(e.wrist_target, wrist + 0.5)
    np.testing.assert_array_equal(e.root_target, traj.root_targets[1])


def test_tpose_init_and_observation_blocks():
    e = FullBodyGraspEnv(init="tpose", noise=False)
    obs, info = e.reset(seed=0)
    assert np.allclose(e.data.qpos[e.actuator_qpos_index], 0.0)
    assert e.observation_structure["contact_forces"] == 39
    assert e.observation_structure["body"] == 319 and e.observation_structure["hand"] == 192
    assert info["disc_obs_body"].shape == (229,) and info["disc_obs_hand"].shape == (159,)
    # T-pose: the wrist is far from the object on the table, the first of the six states.
    assert info["phase"] == PHASE_VALUES[Phase.FAR]
    with pytest.raises(ValueError, match="init"):
        FullBodyGraspEnv(init="crouch")


def test_init_distance_sets_the_root_to_object_distance():
    e = FullBodyGraspEnv(init_distance=(0.4, 0.45), noise=False)
    for seed in range(5):
        e.reset(seed=seed)
        root, obj = e.data.qpos[:2], e.object_pose()[0][:2]
        assert 0.4 - 1e-9 <= np.linalg.norm(root - obj) <= 0.45 + 1e-9
    assert FullBodyGraspEnv(noise=False).init_distance == INIT_DISTANCE_RANGE == (0.6, 1.5)
    for bad in ((0.5, 0.4), (0.0, 1.0), (0.5,), (0.4, 0.5, 0.6)):
        with pytest.raises(ValueError, match="init_distance"):
            FullBodyGraspEnv(init_distance=bad)


def test_references_and_trajectory_from_files(tmp_path):
    from hoi_envs.grasp.cache import load_grasps
    from hoi_envs.grasp.reference import save_references

    refs = load_grasps("mug_procedural")
    save_references(tmp_path / "refs.npz", refs)
    traj = Trajectory(np.zeros((4, 3)), np.ones((4, 3)))
    traj.to_npz(tmp_path / "traj.npz")
    e = FullBodyGraspEnv(grasp_references=str(tmp_path / "refs.npz"),
                         trajectory=tmp_path / "traj.npz", noise=False)  # fmt: skip
    e.reset(seed=0)
    assert len(e.references) == len(refs)
    np.testing.assert_allclose(e.trajectory.wrist_targets, 1.0)
    with pytest.raises(ValueError):
        FullBodyGraspEnv(grasp_references=str(tmp_path / "missing.npz"))


def _lowered(ref, dz):
    import dataclasses

    shift = np.array([0.0, 0.0, dz])
    return dataclasses.replace(ref, joint_pos_obj=ref.joint_pos_obj + shift,
                               fingertip_pos_obj=ref.fingertip_pos_obj + shift,
                               wrist_pos_obj=ref.wrist_pos_obj + shift)  # fmt: skip


def test_references_under_the_table_are_refused_or_dropped():
    from hoi_envs.envs.full_body_grasp import REFERENCE_NOISE, wrist_table_clearance
    from hoi_envs.grasp.cache import load_grasps
    from smplx_assets.objects.library import load_object

    refs = load_grasps("mug_procedural")
    bottom = float(load_object("mug_procedural").bounds[0][2])
    # Put every wrist just below the noise margin: no usable reference, a clear error.
    low = [_lowered(r, REFERENCE_NOISE / 2 - wrist_table_clearance(r, bottom)) for r in refs]
    with pytest.raises(ValueError, match="no usable grasp reference for object 'mug_procedural'"):
        FullBodyGraspEnv(grasp_references=low)
    # Mixed: only the usable ones are kept, and resets never fail on the others.
    e = FullBodyGraspEnv(grasp_references=[*low, refs[0]])
    assert len(e.references) == 1 and e.references[0] is refs[0]
    for seed in range(20):
        e.reset(seed=seed)
        assert e.trajectory.wrist_targets[0][2] > TABLE_HEIGHT - 0.05
    # Without reference noise the margin is zero.
    assert len(FullBodyGraspEnv(grasp_references=low, noise=False).references) == len(low)


def test_reference_finger_hinges_are_the_references_hand_qpos_by_name(env):
    hand = gym.make("hoi_envs:HandPrior-v0").unwrapped
    hand_names = list(hand.actuator_names)  # the hand variant: GraspReference.hand_qpos's order
    hand.close()
    fingers = env.finger_actuators
    assert len(fingers) == 45
    for seed in range(3):
        env.reset(seed=seed)
        ref = env.references[env.ref_index]
        want = [ref.hand_qpos[hand_names.index(env.actuator_names[i])] for i in fingers]
        np.testing.assert_array_equal(env.reference_finger_hinges, want)


def test_finger_action_to_reaches_a_target_within_one_step(env):
    env.reset(seed=0)
    f = env.finger_actuators
    q = env.data.qpos[env.model.jnt_qposadr[env.model.actuator_trnid[f, 0]]].copy()
    step = FINGER_RESIDUAL_SCALE * 0.5 * np.diff(env.model.actuator_ctrlrange[f], axis=1)[:, 0]
    near = q + 0.5 * step
    np.testing.assert_allclose(env.finger_action_to(near), 0.5)
    action = np.zeros(env.model.nu)
    action[f] = env.finger_action_to(near)
    np.testing.assert_allclose(env.pd_targets(action)[f],
                               np.clip(near, *env.model.actuator_ctrlrange[f].T))  # fmt: skip
    far = q - 10.0 * step
    np.testing.assert_array_equal(env.finger_action_to(far), -1.0)


def test_targets_wait_for_the_object_to_be_held_by_default():
    from hoi_envs.metrics import SUPPORT_TOLERANCE

    e = FullBodyGraspEnv(noise=False, stage=2)
    assert e.trajectory_start == "lifted"
    e.reset(seed=0)
    wrist = e.kinematics().pos[e.joint_names.index("right_wrist")]
    # The first target on the wrist, the object on the table: not counted.
    e.trajectory = Trajectory(e.trajectory.root_targets[:2], np.stack([wrist, wrist + 0.5]))
    _, _, _, _, info = e.step(np.zeros(105))
    assert info["n_success"] == 0 and info["target_index"] == 0
    # Lifted but untouched: not counted either.
    z0 = e.object_start_position[2]
    obj = e.model.body("object").id
    e.data.xpos[obj, 2] = z0 + 2 * SUPPORT_TOLERANCE
    assert not e.hand_object_contacts().any() and not e.manipulating()
    touching = np.ones(16, dtype=bool)
    e.hand_object_contacts = lambda: touching  # the hand on it (contacts stubbed)
    assert e.manipulating()  # lifted and held: the manipulation phase
    e.data.xpos[obj, 2] = z0
    assert not e.manipulating()  # held but on the table
    with pytest.raises(ValueError, match="trajectory_start"):
        FullBodyGraspEnv(trajectory_start="never")
