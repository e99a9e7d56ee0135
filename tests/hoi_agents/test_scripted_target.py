"""The scripted grasp through the kept wrist target: its approach goal and its decisions."""

from __future__ import annotations

import dataclasses

import mujoco
import numpy as np
import pytest
from scipy.spatial.transform import Rotation

from hoi_agents.hierarchical import scripted as sc
from hoi_agents.hierarchical import scripted_target as st
from hoi_agents.hierarchical.latent_env import LatentEnvConfig
from hoi_agents.hierarchical.wrist_target import advance_target

ARM = ("spine1", "spine2", "spine3", "right_collar", "right_shoulder", "right_elbow",
       "right_wrist")  # fmt: skip


def test_constants():
    assert st.APPROACH_BLEND_M == 0.03 and st.LIFT_LEAD == 0.06
    assert st.LIFT_SPEED == pytest.approx(0.1) and st.SNAP_ON_CLOSE is True
    assert st.BLEND_OPEN == 0.1 and st.BLEND_CLOSED == 0.9


def test_approach_goal_is_the_pre_grasp_far_off_the_axis_and_the_funnel_on_it():
    ref, eye = np.array([0.2, 0.0, 1.0]), np.eye(3)  # approach axis: world +y
    far = ref + np.array([0.3, 0.01, 0.0])  # beside the object: out to the pre-grasp first
    np.testing.assert_allclose(st.approach_target(far, eye, ref, eye),
                               sc.pre_grasp_point(ref, eye))  # fmt: skip
    near = ref + np.array([0.005, 0.2, 0.0])  # on the axis, 20 cm out: in along it
    np.testing.assert_allclose(st.approach_target(near, eye, ref, eye),
                               sc.funnel_target(near, eye, ref, eye))  # fmt: skip
    between = ref + np.array([0.035, 0.2, 0.0])  # halfway through the blend
    np.testing.assert_allclose(st.approach_target(between, eye, ref, eye),
                               ref + np.array([0.0, 0.5 * 0.2 + 0.5 * 0.06, 0.0]))  # fmt: skip


def test_the_target_grasp_needs_the_kept_target():
    config = LatentEnvConfig(residual_joints=ARM, residual_mode="hold", finger_blend=True,
                             wrist_control=True)  # fmt: skip
    st.check_target_config(dataclasses.replace(config, wrist_target=True))
    with pytest.raises(ValueError, match="needs a latent env with wrist_target"):
        st.check_target_config(config)
    with pytest.raises(ValueError, match="missing: finger_blend"):
        st.check_target_config(LatentEnvConfig(residual_joints=ARM, residual_mode="hold",
                                               wrist_control=True, wrist_target=True))  # fmt: skip


@pytest.fixture(scope="module")
def env(wrist_target_env_for):
    return wrist_target_env_for("box")


def _wrist_part(env) -> slice:
    return slice(env.action_space.shape[0] - 6, None)


def test_the_teacher_is_chosen_by_the_action_space(env):
    assert isinstance(st.scripted_teacher(env), st.TargetGrasp)


def test_decisions_depend_on_the_state_alone_and_approach_the_pre_grasp(env):
    obs, _ = env.reset(seed=0)
    teacher = st.TargetGrasp(env)
    base = env.unwrapped

    def to_pre() -> float:
        ref_pos, ref_rot = (x[0] for x in base.reference_world())
        return float(np.linalg.norm(sc.pre_grasp_point(ref_pos, ref_rot) - env.wrist_pose()[0]))

    d0 = to_pre()
    for _ in range(20):
        a = teacher(obs)
        np.testing.assert_array_equal(a, teacher(obs))  # nothing remembered
        np.testing.assert_array_equal(a, st.TargetGrasp(env)(obs))
        assert a[-7] == -1.0 and np.all(a[:-7] == 0.0)  # open, zero latents
        a = a.copy()
        a[-7] = -0.9  # a policy's inexact "open": a weight of 0.05 still counts as open
        obs, _, terminated, truncated, _ = env.step(a)
        assert 0.0 < env.blend_weight <= st.BLEND_OPEN
        assert not (terminated or truncated)
    # measured (seed 0, box, 20 steps): 0.48 -> 0.35 m with the shipped hand prior, whose
    # fingers move more at the zero latent this teacher sends than the 2026-12-15 prior's did
    # (0.27 m with that one)
    assert to_pre() < 0.8 * d0


def _place_reference(env, offset: np.ndarray) -> None:
    """Move the object so that the reference wrist sits ``offset`` from the wrist."""
    base = env.unwrapped
    shift = env.wrist_pose()[0] + offset - base.reference_world()[0][0]
    adr = base.model.jnt_qposadr[base.model.body("object").jntadr[0]]
    base.data.qpos[adr : adr + 3] += shift
    mujoco.mj_forward(base.model, base.data)


def test_closing_snaps_the_target_onto_the_reference_then_holds_it(env):
    obs, _ = env.reset(seed=1)
    _place_reference(env, np.array([0.01, 0.0, -0.005]))
    a = st.TargetGrasp(env)(obs)
    assert a[-7] == 1.0  # the fingers close
    cfg = env.config
    moved = advance_target(*env.wrist_target, a[_wrist_part(env)], env.heading(),
                           cfg.wrist_speed * env.decision_s,
                           cfg.wrist_turn_speed * env.decision_s)  # fmt: skip
    ref_pos, ref_rot = (x[0] for x in env.unwrapped.reference_world())
    np.testing.assert_allclose(moved[0], ref_pos, atol=1e-9)

    def angle(rot: np.ndarray) -> float:
        return float(Rotation.from_matrix(ref_rot @ rot.T).magnitude())

    # the orientation turns towards the reference's at the full rate (here far off it)
    turn = cfg.wrist_turn_speed * env.decision_s
    assert angle(moved[1]) < angle(env.wrist_target[1]) - 0.5 * turn
    env.blend_weight = 0.4  # closing under way: the target stays, wherever the object goes
    _place_reference(env, np.array([0.0, 0.05, 0.03]))
    a = st.TargetGrasp(env)(obs)
    assert a[-7] == 1.0
    np.testing.assert_array_equal(a[_wrist_part(env)], 0.0)


def test_the_lift_rises_at_its_speed_while_grasped_and_within_its_lead(env, monkeypatch):
    obs, _ = env.reset(seed=2)
    env.blend_weight = st.BLEND_CLOSED  # a policy's inexact "closed" counts as closed
    teacher = st.TargetGrasp(env)
    monkeypatch.setattr(st, "stage1_grasp", lambda *args: False)
    np.testing.assert_array_equal(teacher(obs)[_wrist_part(env)], 0.0)  # not grasped: hold
    monkeypatch.setattr(st, "stage1_grasp", lambda *args: True)
    up = st.LIFT_SPEED / env.config.wrist_speed  # per unit of the linear action
    np.testing.assert_allclose(teacher(obs)[_wrist_part(env)], [0, 0, up, 0, 0, 0], atol=1e-6)
    pos, rot = env.wrist_pose()
    env.wrist_target = (pos + np.array([0.0, 0.0, st.LIFT_LEAD]), Rotation.identity().as_matrix())
    np.testing.assert_array_equal(teacher(obs)[_wrist_part(env)], 0.0)  # far enough ahead
