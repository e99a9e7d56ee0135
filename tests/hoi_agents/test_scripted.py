"""The scripted grasp: its steering law, the pre-grasp, its config check and a short episode."""

from __future__ import annotations

import gymnasium as gym
import mujoco
import numpy as np
import pytest
from hoi_priors import BODY_PRIOR
from scipy.spatial.transform import Rotation

from hoi_agents.hierarchical import scripted as sc
from hoi_agents.hierarchical.latent_env import LatentEnvConfig, LatentGraspEnv
from hoi_agents.hierarchical.report import POLICIES, SCRIPTED, report_rows
from hoi_agents.training.prior import load_prior

ARM = ("spine1", "spine2", "spine3", "right_collar", "right_shoulder", "right_elbow",
       "right_wrist")  # fmt: skip


def test_constants():
    assert sc.PRE_GRASP_TOLERANCE == 0.02
    assert sc.CLOSE_DISTANCE == 0.02 and sc.SETTLE_DECISIONS == 8
    assert sc.LIFT_HEIGHT == 0.25 and sc.LIFT_S == 2.5
    assert sc.STALL_DECISIONS == 10 and sc.STALL_PROGRESS == 0.005
    assert sc.FUNNEL_LATERAL == 0.02 and sc.FUNNEL_ANGLE_DEG == 10.0 and sc.FUNNEL_STEP == 0.01
    assert sc.FREEZE_ON_CLOSE is True


def test_pre_grasp_point_retreats_along_the_approach_direction():
    ref = np.array([0.1, 0.0, 1.0])
    np.testing.assert_allclose(sc.pre_grasp_point(ref, np.eye(3), 0.06), [0.1, 0.06, 1.0])
    top = Rotation.from_euler("x", 90, degrees=True).as_matrix()  # wrist y up: from above
    np.testing.assert_allclose(sc.pre_grasp_point(ref, top, 0.06), [0.1, 0.0, 1.06], atol=1e-12)
    assert sc.PRE_GRASP_RETREAT == 0.06


def test_funnel_target_moves_in_along_the_axis_only_inside_the_funnel():
    ref = np.array([0.2, 0.0, 1.0])
    eye = np.eye(3)  # approach axis: world +y

    def back(y: float) -> np.ndarray:
        return ref + np.array([0.0, y, 0.0])

    on_axis = ref + np.array([0.005, 0.05, 0.0])  # 5 mm off the axis, 5 cm back
    np.testing.assert_allclose(sc.funnel_target(on_axis, eye, ref, eye), back(0.04))
    off_axis = ref + np.array([0.03, 0.05, 0.0])  # 3 cm off: stay at 5 cm back, on the axis
    np.testing.assert_allclose(sc.funnel_target(off_axis, eye, ref, eye), back(0.05))
    turned = Rotation.from_euler("y", 15, degrees=True).as_matrix()  # 15 deg off: stay back
    np.testing.assert_allclose(sc.funnel_target(on_axis, turned, ref, eye), back(0.05))
    near = ref + np.array([0.0, 0.004, 0.0])  # the last step ends at the reference, never beyond it
    np.testing.assert_allclose(sc.funnel_target(near, eye, ref, eye), ref)
    past = ref - np.array([0.0, 0.03, 0.0])  # in front of the reference: target the reference
    np.testing.assert_allclose(sc.funnel_target(past, eye, ref, eye), ref)
    top = Rotation.from_euler("x", 90, degrees=True).as_matrix()  # axis up: from above
    above = ref + np.array([0.0, 0.0, 0.05])
    np.testing.assert_allclose(sc.funnel_target(above, top, ref, top), ref + np.array([0, 0, 0.04]),
                               atol=1e-12)  # fmt: skip


def test_config_check_names_what_is_missing():
    sc.check_scripted_config(LatentEnvConfig(residual_joints=ARM, residual_mode="hold",
                                             finger_blend=True, wrist_control=True))  # fmt: skip
    with pytest.raises(ValueError, match="missing: wrist_control, finger_blend"):
        sc.check_scripted_config(LatentEnvConfig(residual_joints=ARM, residual_mode="hold"))
    with pytest.raises(ValueError, match="action_mode: latent"):
        sc.check_scripted_config(LatentEnvConfig(action_mode="joint"))


def test_the_scripted_row_is_opt_in():
    assert report_rows() == POLICIES and report_rows(scripted=True) == (*POLICIES, SCRIPTED)


@pytest.fixture(scope="module")
def env():
    config = LatentEnvConfig(residual_joints=ARM, residual_mode="hold", residual_scale=0.1,
                             finger_blend=True, wrist_control=True)  # fmt: skip
    e = LatentGraspEnv(gym.make("hoi_envs:FullBodyGrasp-v0", object_name="sphere",
                                init_distance=(0.3, 0.45)),
                       load_prior(BODY_PRIOR), load_prior("hand"), config)  # fmt: skip
    yield e
    e.close()


def test_scripted_grasp_steers_only_the_twist_and_blend_and_closes_the_distance(env):
    obs, _ = env.reset(seed=0)
    base = env.unwrapped
    wrist = base.model.body("right_wrist").id
    ctrl = sc.ScriptedGrasp(env)
    ref = base.reference_world()[0][0]
    pre = sc.pre_grasp_point(ref, base.reference_world()[1][0])
    d0 = np.linalg.norm(pre - base.data.xpos[wrist])
    n_z = env.body_prior.latent_dim + env.hand_prior.latent_dim
    blend = n_z + env.n_residual_actions
    for _ in range(30):
        a = ctrl(obs)
        assert a.shape == env.action_space.shape and np.all(np.abs(a) <= 1.0)
        np.testing.assert_array_equal(a[:blend], 0.0)  # zero latents, zero residuals
        obs, _, terminated, truncated, _ = env.step(a)
        assert not (terminated or truncated)
    assert ctrl.phase in ("approach", "align")
    pre = sc.pre_grasp_point(*(x[0] for x in base.reference_world()))
    assert np.linalg.norm(pre - base.data.xpos[wrist]) < 0.5 * d0  # measured: 0.42 -> 0.18 m


def test_the_wrist_target_stays_where_the_reference_was_when_the_closing_began(env):
    obs, _ = env.reset(seed=1)
    base = env.unwrapped
    ctrl = sc.ScriptedGrasp(env)
    ctrl(obs)
    ctrl.start_closing()
    assert ctrl.phase == "align" and ctrl.closing
    ref_pos, ref_rot = (x[0].copy() for x in base.reference_world())
    np.testing.assert_allclose(ctrl.wrist_target()[0], ref_pos)
    q = base.data.qpos
    adr = base.model.jnt_qposadr[base.model.body("object").jntadr[0]]
    q[adr : adr + 3] += [0.03, -0.02, 0.01]  # the object moves: the reference with it
    mujoco.mj_forward(base.model, base.data)
    assert np.linalg.norm(base.reference_world()[0][0] - ref_pos) > 0.03
    target_pos, target_rot, _ = ctrl.wrist_target()
    np.testing.assert_allclose(target_pos, ref_pos)
    np.testing.assert_allclose(target_rot, ref_rot)
    blend = env.body_prior.latent_dim + env.hand_prior.latent_dim + env.n_residual_actions
    assert ctrl(obs)[blend] == 1.0  # the fingers close


def test_the_lift_rises_from_where_the_wrist_was_held(env, monkeypatch):
    stage = env.stage
    env.set_stage(2)
    try:
        obs, _ = env.reset(seed=2)
        base = env.unwrapped
        ctrl = sc.ScriptedGrasp(env)
        ctrl(obs)
        held_pos = base.reference_world()[0][0] + np.array([0.02, 0.0, -0.01])
        held_rot = Rotation.from_euler("z", 0.3).as_matrix()
        ctrl.start_closing(hold=(held_pos, held_rot))
        monkeypatch.setattr(sc, "stage1_grasp", lambda *args: True)  # grasped from now on
        for _ in range(sc.SETTLE_DECISIONS):
            ctrl(obs)
            assert ctrl.phase == "align"
        ctrl(obs)  # the lift's first decision, at zero rise
        assert ctrl.phase == "lift"
        target_pos, target_rot, _ = ctrl.wrist_target()
        one = sc.LIFT_HEIGHT * env.decision_s / sc.LIFT_S  # one decision into the rise
        np.testing.assert_allclose(target_pos, held_pos + np.array([0.0, 0.0, one]))
        np.testing.assert_allclose(target_rot, held_rot)  # the rise starts there
        for _ in range(round(sc.LIFT_S / env.decision_s)):
            ctrl(obs)
        top = held_pos + np.array([0.0, 0.0, sc.LIFT_HEIGHT])
        np.testing.assert_allclose(ctrl.wrist_target()[0], top, atol=1e-9)
    finally:
        env.set_stage(stage)


def test_scripted_grasp_refuses_an_env_without_the_twist():
    class Fake:
        config = LatentEnvConfig(residual_joints=ARM, residual_mode="hold", finger_blend=True)

    with pytest.raises(ValueError, match="missing: wrist_control"):
        sc.ScriptedGrasp(Fake())
