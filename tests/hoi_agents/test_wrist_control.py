"""Wrist twist commands: the damped-least-squares step, and the latent env's wrist_control."""

from __future__ import annotations

import gymnasium as gym
import mujoco
import numpy as np
import pytest
from hoi_priors import BODY_PRIOR

from hoi_agents.hierarchical import wrist_control as wc
from hoi_agents.hierarchical.latent_env import LatentEnvConfig, LatentGraspEnv
from hoi_agents.training.prior import load_prior

ARM = ("spine1", "spine2", "spine3", "right_collar", "right_shoulder", "right_elbow",
       "right_wrist")  # fmt: skip


def test_dls_step_solves_a_full_rank_system_and_stays_bounded_when_singular():
    rng = np.random.default_rng(0)
    J = rng.normal(size=(6, 21))
    dx = rng.normal(scale=0.01, size=6)
    np.testing.assert_allclose(J @ wc.dls_step(J, dx, damping=1e-6), dx, atol=1e-9)
    # Minimum norm: no component in J's null space.
    dq = wc.dls_step(J, dx, damping=1e-6)
    null = np.linalg.svd(J)[2][6:]
    np.testing.assert_allclose(null @ dq, 0.0, atol=1e-9)
    # A singular Jacobian (one direction unreachable): the step stays finite and small.
    J1 = np.zeros((3, 2))
    J1[0, 0] = 1.0
    step = wc.dls_step(J1, np.array([0.0, 1.0, 0.0]), damping=0.01)
    np.testing.assert_allclose(step, 0.0)


def test_twist_step_frames_units_and_cap():
    J = np.block([[np.eye(3), np.zeros((3, 3))], [np.zeros((3, 3)), np.eye(3)]])
    quarter = np.array([[0.0, -1.0, 0.0], [1.0, 0.0, 0.0], [0.0, 0.0, 1.0]])  # facing +y
    half = np.full(6, 2.0)
    cmd = np.array([1.0, 0.0, 0.0, 0.0, 0.0, 0.5])
    step = wc.twist_step(J, quarter, cmd, dt=0.1, half_range=half, cap=1.0, damping=1e-9)
    # Forward in the heading frame is +y in the world; units of half ranges.
    np.testing.assert_allclose(step, [0.0, 0.3 * 0.1 / 2, 0.0, 0.0, 0.0, 0.5 * 0.1 / 2],
                               atol=1e-9)  # fmt: skip
    capped = wc.twist_step(J, quarter, cmd, dt=0.1, half_range=half, cap=0.005, damping=1e-9)
    np.testing.assert_allclose(capped, step * (0.005 / 0.025), atol=1e-12)  # the peak: 0.025
    clipped = wc.twist_step(J, np.eye(3), 3 * cmd, dt=0.1, half_range=half, cap=1.0)
    np.testing.assert_allclose(
        clipped,
        wc.twist_step(J, np.eye(3), np.clip(3 * cmd, -1, 1), dt=0.1, half_range=half, cap=1.0),
    )


def test_a_hinge_at_its_bound_is_taken_out_and_the_others_make_up_its_share():
    # Two hinges move the wrist along x alike, a third along y; the first is at its upper bound.
    J = np.zeros((6, 3))
    J[0, 0] = J[0, 1] = J[1, 2] = 1.0
    half = np.ones(3)
    cmd = np.array([0.5, 0.0, 0.0, 0.0, 0.0, 0.0])
    kw = dict(dt=0.1, half_range=half, cap=1.0, damping=1e-9)
    free = wc.twist_step(J, np.eye(3), cmd, **kw)
    np.testing.assert_allclose(free, [0.0075, 0.0075, 0.0], atol=1e-9)  # shared: 1.5 cm
    at_bound = np.array([1.0, 0.2, 0.0])
    clamped = wc.twist_step(J, np.eye(3), cmd, position=at_bound, **kw)
    np.testing.assert_allclose(clamped, [0.0, 0.015, 0.0], atol=1e-9)  # all on the second
    np.testing.assert_allclose(J @ clamped, J @ free, atol=1e-9)  # the same wrist motion
    away = wc.twist_step(J, np.eye(3), -cmd, position=at_bound, **kw)  # off the bound: free
    np.testing.assert_allclose(away, -free, atol=1e-9)
    inside = wc.twist_step(J, np.eye(3), cmd, position=np.zeros(3), **kw)
    np.testing.assert_allclose(inside, free, atol=1e-12)  # nothing at a bound: one solve
    both = wc.twist_step(J, np.eye(3), cmd, position=np.array([1.0, 1.0, 0.5]),
                         **kw)  # fmt: skip
    np.testing.assert_allclose(both, 0.0, atol=1e-9)  # both x hinges at their upper bounds


def test_bounds_other_than_the_unit_box_take_a_hinge_out_at_its_own_bound():
    # As above, with the first hinge's upper bound at 0.3 (a joint limit inside [-1, 1]).
    J = np.zeros((6, 3))
    J[0, 0] = J[0, 1] = J[1, 2] = 1.0
    cmd = np.array([0.5, 0.0, 0.0, 0.0, 0.0, 0.0])
    kw = dict(dt=0.1, half_range=np.ones(3), cap=1.0, damping=1e-9)
    bounds = (np.full(3, -1.0), np.array([0.3, 1.0, 1.0]))
    q = np.array([0.3, 0.2, 0.0])
    at_own = wc.twist_step(J, np.eye(3), cmd, position=q, bounds=bounds, **kw)
    np.testing.assert_allclose(at_own, [0.0, 0.015, 0.0], atol=1e-9)
    unit = wc.twist_step(J, np.eye(3), cmd, position=q, **kw)  # default bounds -1 and 1
    np.testing.assert_allclose(unit, [0.0075, 0.0075, 0.0], atol=1e-9)
    near = np.array([0.3, 0.295, 0.0])  # the second hinge's step would pass a scalar 0.3
    scalar = wc.twist_step(J, np.eye(3), cmd, position=near, bounds=(-1.0, 0.3), **kw)
    np.testing.assert_allclose(scalar, 0.0, atol=1e-9)


def test_twist_constants():
    assert wc.WRIST_SPEED == 0.3 and wc.WRIST_TURN_SPEED == 1.0 and wc.DLS_DAMPING == 0.01
    assert wc.CLAMP_ITERATIONS == 4


@pytest.fixture(scope="module")
def priors():
    return load_prior(BODY_PRIOR), load_prior("hand")


def make(priors, env_kwargs=None, **cfg):
    config = LatentEnvConfig(residual_joints=ARM, residual_mode="hold", residual_scale=0.1,
                             finger_blend=True, **cfg)  # fmt: skip
    base = gym.make("hoi_envs:FullBodyGrasp-v0", object_name="sphere", **(env_kwargs or {}))
    return LatentGraspEnv(base, *priors, config)


def test_wrist_control_appends_six_actions_and_zero_twist_is_plain_hold(priors):
    on, off = make(priors, wrist_control=True), make(priors)
    try:
        assert on.action_space.shape[0] == off.action_space.shape[0] + 6
        o1, _ = on.reset(seed=3)
        o2, _ = off.reset(seed=3)
        np.testing.assert_array_equal(o1, o2)
        rng = np.random.default_rng(1)
        for _ in range(3):
            a = rng.uniform(-1, 1, off.action_space.shape)
            o1, r1, *_ = on.step(np.concatenate([a, np.zeros(6)]))
            o2, r2, *_ = off.step(a)
            np.testing.assert_array_equal(o1, o2)
            assert r1 == r2
    finally:
        on.close()
        off.close()


def test_a_twist_moves_the_held_targets_by_its_dls_step_and_the_wrist_that_way(priors):
    env = make(priors, wrist_control=True)
    try:
        env.reset(seed=0)
        base = env.unwrapped
        wrist = base.model.body("right_wrist").id
        n = env.action_space.shape[0]
        up = np.zeros(n)
        up[-4] = 0.5  # linear z: 0.15 m/s
        before = env.held_targets
        expect = env.twist_step(up[-6:])
        J = wc.wrist_jacobian(base.model, base.data, wrist,
                              wc.hinge_dofs(base.model, env.residual_index))  # fmt: skip
        dq = expect * base.half_range[env.residual_index]
        dt = env.config.llc_steps / 30.0
        np.testing.assert_allclose((J @ dq)[:3], [0.0, 0.0, 0.15 * dt], atol=2e-4)
        env.step(up)
        np.testing.assert_allclose(env.held_targets, np.clip(before + expect, -1, 1), atol=1e-12)
        z0 = base.data.xpos[wrist, 2]
        for _ in range(15):
            env.step(up)
        assert base.data.xpos[wrist, 2] - z0 > 0.05  # 1 s at 15 cm/s, PD lag included
    finally:
        env.close()


def test_the_env_takes_the_held_targets_at_their_bounds_out_of_the_twist(priors):
    steps = {}
    for clamp in (True, False, None):  # None: the default
        env = make(priors, wrist_control=True, **({} if clamp is None else {"twist_clamp": clamp}))
        try:
            env.reset(seed=0)
            forward = np.zeros(env.action_space.shape[0])
            forward[-6] = 1.0
            free = env.twist_step(forward[-6:])
            top = int(np.argmax(np.abs(free)))
            held = env.held_targets
            held[top] = np.sign(free[top])  # the hinge doing most of it at its bound
            env.set_held_targets(held)  # (clipped to its bound)
            before = env.held_targets
            clamped = env.twist_step(forward[-6:], before)
            env.step(forward)
            steps[clamp] = env.held_targets - before
            bounds = env.held_bounds
            if clamp is False:
                np.testing.assert_allclose(steps[clamp], np.clip(before + free, *bounds) - before,
                                           atol=1e-12)  # fmt: skip
            else:
                assert clamped[top] == 0.0 and np.abs(clamped).max() > 0.0
                np.testing.assert_allclose(steps[clamp],
                                           np.clip(before + clamped, *bounds) - before,
                                           atol=1e-12)  # fmt: skip
        finally:
            env.close()
    np.testing.assert_array_equal(steps[None], steps[True])  # the default clamps
    # The other hinges make up the share the bound dropped.
    assert np.abs(steps[True]).sum() > np.abs(steps[False]).sum()


def test_held_targets_stay_within_the_control_range_with_hold_limits(priors):
    standing = {"pd_reference": "standing"}  # a reference off the ranges' centres
    env = make(priors, standing, wrist_control=True)  # the default hold_limits
    legacy = make(priors, standing, wrist_control=True, hold_limits=False)
    try:
        idx = env.residual_index
        lo, hi = env.held_bounds
        ctrl_lo, ctrl_hi = env.unwrapped.model.actuator_ctrlrange[idx].T
        off, half = env.unwrapped.pd_offset[idx], env.unwrapped.half_range[idx]
        np.testing.assert_allclose(lo, np.maximum((ctrl_lo - off) / half, -1.0))
        np.testing.assert_allclose(hi, np.minimum((ctrl_hi - off) / half, 1.0))
        elbow = env.unwrapped.actuator_names.index("right_elbow_y")
        k = int(np.flatnonzero(idx == elbow)[0])
        # The elbow's flexion hinge goes 0.05 rad past straight, a standing reference of 0.
        assert lo[k] == pytest.approx(-0.05 / half[k]) and hi[k] == 1.0
        np.testing.assert_array_equal(legacy.held_bounds[0], -1.0)
        np.testing.assert_array_equal(legacy.held_bounds[1], 1.0)
        obs, _ = env.reset(seed=0)
        legacy.reset(seed=0)
        for e in (env, legacy):
            e.set_held_targets(np.full(len(idx), -5.0))  # far past every lower bound
            np.testing.assert_array_equal(e.held_targets, e.held_bounds[0])
            e.set_held_targets(np.full(len(idx), 5.0))
            np.testing.assert_array_equal(e.held_targets, e.held_bounds[1])
        # All held targets at their upper bounds: the PD targets stay in the control range.
        ctrl = env.decode(obs, np.zeros(env.action_space.shape[0]))
        q_ctrl = off + ctrl[idx] * half
        assert np.all(q_ctrl <= ctrl_hi + 1e-12) and np.all(q_ctrl >= ctrl_lo - 1e-12)
    finally:
        env.close()
        legacy.close()


def test_wrist_control_config_errors():
    with pytest.raises(ValueError, match="wrist_control needs residual_mode 'hold'"):
        LatentEnvConfig(residual_joints=ARM, wrist_control=True)
    with pytest.raises(ValueError, match="wrist_control needs"):
        LatentEnvConfig(residual_mode="hold", wrist_control=True)
    with pytest.raises(ValueError, match="wrist_speed"):
        LatentEnvConfig(residual_joints=ARM, residual_mode="hold", wrist_control=True,
                        wrist_speed=0.0)  # fmt: skip


def test_hinge_dofs_are_the_actuated_joints_dofs():
    env = gym.make("hoi_envs:FullBodyGrasp-v0", object_name="sphere").unwrapped
    m = env.model
    ids = np.array([mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_ACTUATOR, n)
                    for n in ("right_elbow_y", "spine1_x")])  # fmt: skip
    dofs = wc.hinge_dofs(m, ids)
    for i, d in zip(ids, dofs, strict=True):
        assert m.jnt_dofadr[m.actuator_trnid[i, 0]] == d
    env.close()


def test_joint_mode_drops_the_wrist_control():
    from hoi_agents.hierarchical.latent_env import joint_mode

    cfg = LatentEnvConfig(residual_joints=ARM, residual_mode="hold", wrist_control=True,
                          twist_joint_weights={"spine1": 0.01})  # fmt: skip
    joint = joint_mode(cfg)
    assert joint.action_mode == "joint" and not joint.wrist_control and not joint.residual_joints
    assert joint.twist_joint_weights == {}


def test_weighted_dls_step_is_the_weighted_minimum_norm_step():
    rng = np.random.default_rng(2)
    J = rng.normal(size=(3, 6))
    dx = rng.normal(scale=0.01, size=3)
    np.testing.assert_allclose(wc.dls_step(J, dx, weights=np.ones(6)), wc.dls_step(J, dx))
    w = np.array([1e-4, 1.0, 1.0, 2.0, 1.0, 1.0])
    dq = wc.dls_step(J, dx, damping=1e-6, weights=w)
    np.testing.assert_allclose(J @ dq, dx, atol=1e-9)  # still solves the task
    # Weighted minimum norm: W^-1/2 dq has no component in the null space of J W^1/2.
    s = np.sqrt(w)
    null = np.linalg.svd(J * s)[2][3:]
    np.testing.assert_allclose(null @ (dq / s), 0.0, atol=1e-8)
    assert abs(dq[0]) < 1e-3 * np.abs(dq[1:]).max()  # the dear hinge barely moves


def test_twist_joint_weights_reach_the_twist_step_and_are_checked(priors):
    env = make(priors, wrist_control=True, twist_joint_weights={"spine1": 0.01})
    try:
        env.reset(seed=0)
        np.testing.assert_allclose(env.twist_weights[:3], 0.01)
        np.testing.assert_allclose(env.twist_weights[3:], 1.0)
        twist = np.array([0.5, 0.0, 0.5, 0.0, 0.0, 0.0])
        base = env.unwrapped
        J = wc.wrist_jacobian(base.model, base.data, base.model.body("right_wrist").id,
                              wc.hinge_dofs(base.model, env.residual_index))  # fmt: skip
        dq = env.twist_step(twist) * base.half_range[env.residual_index]
        expect = wc.dls_step(J, np.concatenate((np.eye(3) @ [0.15, 0, 0.15], np.zeros(3))),
                             weights=env.twist_weights)  # fmt: skip
        assert np.abs(dq[:3]).max() < 0.2 * np.abs(dq[3:]).max()
        assert expect.shape == dq.shape
    finally:
        env.close()
    with pytest.raises(ValueError, match="twist_joint_weights"):
        LatentEnvConfig(residual_joints=ARM, residual_mode="hold", wrist_control=True,
                        twist_joint_weights={"left_knee": 0.5})  # fmt: skip
    with pytest.raises(ValueError, match="twist_joint_weights"):
        LatentEnvConfig(residual_joints=ARM, residual_mode="hold", wrist_control=True,
                        twist_joint_weights={"spine1": 0.0})  # fmt: skip


def test_without_residual_actions_only_the_twist_moves_the_held_targets(priors):
    on, off = make(priors, wrist_control=True), make(priors, wrist_control=True,
                                                     residual_actions=False)  # fmt: skip
    try:
        assert off.n_residual_actions == 0 and on.n_residual_actions == 3 * len(ARM)
        assert off.action_space.shape[0] == on.action_space.shape[0] - 3 * len(ARM)
        off.reset(seed=0)
        held = off.held_targets
        off.step(np.zeros(off.action_space.shape))
        np.testing.assert_array_equal(off.held_targets, held)  # zero action: held where they start
        up = np.zeros(off.action_space.shape)
        up[-4] = 0.5
        expect = off.twist_step(up[-6:])
        off.step(up)
        np.testing.assert_allclose(off.held_targets, np.clip(held + expect, -1, 1), atol=1e-12)
    finally:
        on.close()
        off.close()
    with pytest.raises(ValueError, match="residual_actions false needs residual_mode 'hold'"):
        LatentEnvConfig(residual_joints=ARM, residual_actions=False)
