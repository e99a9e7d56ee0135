"""Reach starts of FullBodyGrasp-v0 and the model-agnostic point IK under them."""

from __future__ import annotations

import mujoco
import numpy as np
import pytest

from hoi_agents.training.pretrained import PRETRAINED_DIR
from hoi_envs.envs import reach_start as rs
from hoi_envs.envs.full_body_grasp import FullBodyGraspEnv
from hoi_envs.envs.reach_start import (
    REFERENCE_REACH_TOLERANCE,
    YAW_SEARCH_REFINEMENTS,
    YAW_SEARCH_STEPS,
    minimise_over_yaw,
)
from hoi_envs.motion.rig import BodyRig, PointTask, solve_point_ik


@pytest.fixture(scope="module")
def env():
    e = FullBodyGraspEnv(object_name="sphere", stage=1, init_distance=(0.35, 0.45),
                         reach_start=1.0)  # fmt: skip
    yield e
    e.close()


def test_constants_are_pinned():
    assert rs.PRE_GRASP_RETREAT == 0.06
    assert rs.REACH_TOLERANCE == 0.05
    assert rs.PENETRATION_TOLERANCE == 0.005
    assert rs.REACH_POINTS == ("right_wrist", "right_index1", "right_pinky1")
    assert rs.REACH_JOINTS[:3] == ("spine1", "spine2", "spine3")
    assert rs.REFERENCE_REACH_TOLERANCE == 0.05
    assert rs.REACH_CHECK_POINTS == ("right_wrist", "right_index1", "right_middle1",
                                     "right_ring1", "right_pinky1")  # fmt: skip


def test_posture_weight_lookup_by_hinge_joint_and_spine_axis():
    assert rs.posture_weight("spine2_x") == rs.POSTURE["spine_x"]
    assert rs.posture_weight("spine3_z") == rs.POSTURE["spine_z"]
    assert rs.posture_weight("right_collar_y") == rs.POSTURE["right_collar"]
    assert rs.posture_weight("right_elbow_z") == rs.POSTURE["right_elbow_z"]
    assert rs.posture_weight("right_elbow_y") == rs.DEFAULT_POSTURE
    assert rs.posture_weight("right_shoulder_x") == rs.DEFAULT_POSTURE


def _standing_hinges(env: FullBodyGraspEnv) -> np.ndarray:
    """qpos addresses of the hinges a reach start must leave at the standing pose."""
    moved = set(env.reach_solver.qpos_adr.tolist())
    m = env.model
    adr = [int(m.jnt_qposadr[j]) for j in range(m.njnt)
           if m.jnt_type[j] == mujoco.mjtJoint.mjJNT_HINGE]  # fmt: skip
    return np.array([a for a in adr if a not in moved])


def test_reach_start_puts_the_wrist_at_the_pre_grasp_and_moves_only_spine_and_arm(env):
    accepted = 0
    keep = _standing_hinges(env)
    for seed in range(12):
        env.reset(seed=seed)
        if not env.reached_start:
            continue
        accepted += 1
        pos, _ = env.object_pose()
        ref = env.reference_world()[0]
        wrist = env.data.xpos[env.model.body("right_wrist").id]
        away = (ref[0] - pos) / np.linalg.norm(ref[0] - pos)
        target = ref[0] + rs.PRE_GRASP_RETREAT * away
        assert np.linalg.norm(wrist - target) <= rs.REACH_TOLERANCE + 1e-9
        # Legs, left arm and fingers keep the standing pose; the PD targets hold the pose.
        np.testing.assert_allclose(env.data.qpos[keep], env.standing_qpos()[keep], atol=1e-12)
        q = env.data.qpos[env.actuator_qpos_index]
        np.testing.assert_allclose(env.data.ctrl, np.clip(q, *env.model.actuator_ctrlrange.T))
        mujoco.mj_fwdPosition(env.model, env.data)
        assert not env.reach_solver.penetrates(env.data)
    assert accepted >= 4, f"only {accepted} of 12 reach starts accepted"


def test_rejected_reach_start_falls_back_to_standing():
    e = FullBodyGraspEnv(object_name="sphere", stage=1, init_distance=(1.4, 1.5), reach_start=1.0)
    try:
        for seed in range(3):  # 1.4 m away: no reach can touch the reference
            e.reset(seed=seed)
            assert not e.reached_start
            adr = e.reach_solver.qpos_adr
            np.testing.assert_array_equal(e.data.qpos[adr], e.standing_qpos()[adr])
    finally:
        e.close()


def test_reach_start_zero_never_poses_and_draws_no_extra_randomness():
    plain = FullBodyGraspEnv(object_name="sphere", stage=1)
    zero = FullBodyGraspEnv(object_name="sphere", stage=1, reach_start=0.0)
    try:
        for seed in range(3):
            a, _ = plain.reset(seed=seed)
            b, _ = zero.reset(seed=seed)
            assert not zero.reached_start
            np.testing.assert_array_equal(a, b)
    finally:
        plain.close()
        zero.close()


@pytest.mark.parametrize("bad", [-0.1, 1.5, float("nan")])
def test_reach_start_must_be_a_probability(bad):
    with pytest.raises(ValueError, match="reach_start"):
        FullBodyGraspEnv(reach_start=bad)


def test_reach_start_needs_the_standing_start():
    with pytest.raises(ValueError, match="init='standing'"):
        FullBodyGraspEnv(init="tpose", reach_start=0.5)


def test_point_ik_reaches_a_reachable_point_moving_only_its_dofs(env):
    m = env.model
    data = mujoco.MjData(m)
    q0 = env.standing_qpos()
    data.qpos[:] = q0
    mujoco.mj_kinematics(m, data)
    wrist = m.body("right_wrist").id
    goal = data.xpos[wrist] + np.array([0.0, -0.1, 0.15])  # forward and up: within reach
    r = env.reach_solver
    q, err = solve_point_ik(m, data, q0, [PointTask("right_wrist", np.zeros(3), goal)], r.dofs,
                            r.lo, r.hi, 1e-4, None, 200)  # fmt: skip
    data.qpos[:] = q
    mujoco.mj_kinematics(m, data)
    assert err < 1e-3
    assert np.linalg.norm(data.xpos[wrist] - goal) < 1e-3
    others = np.setdiff1d(np.arange(m.nq), r.qpos_adr)
    np.testing.assert_array_equal(q[others], q0[others])
    assert np.all(q[r.qpos_adr] >= r.lo[r.qpos_adr]) and np.all(q[r.qpos_adr] <= r.hi[r.qpos_adr])


def test_point_ik_refuses_free_joint_rotation_dofs():
    rig = BodyRig()
    with pytest.raises(ValueError, match="translation"):
        solve_point_ik(rig.model, rig.data, rig.standing, [], np.array([4]), rig.lo, rig.hi)


@pytest.mark.parametrize("pd_reference", ["standing", "limits_centre"])
def test_reach_poses_stay_within_what_the_actions_can_command(pd_reference):
    e = FullBodyGraspEnv(object_name="mug_procedural", stage=1, init_distance=(0.3, 0.4),
                         reach_start=1.0, pd_reference=pd_reference)  # fmt: skip
    try:
        act_qpos = e.actuator_qpos_index
        act = np.flatnonzero(np.isin(act_qpos, e.reach_solver.qpos_adr))
        ctrl_lo, ctrl_hi = e.model.actuator_ctrlrange.T
        offset, half = e.pd_offset[act], e.half_range[act]
        lo = np.maximum(ctrl_lo[act], offset - half)
        hi = np.minimum(ctrl_hi[act], offset + half)
        seen = 0
        for seed in range(6):
            e.reset(seed=seed)
            if e.reached_start:
                seen += 1
                q = e.data.qpos[act_qpos[act]]
                assert np.all(q >= lo - 1e-9) and np.all(q <= hi + 1e-9)
                # The env's own action space reaches the pose: the PD targets are the pose.
                a = (q - offset) / half
                assert np.all(np.abs(a) <= 1 + 1e-9)
        assert seen >= 1
    finally:
        e.close()


def test_bounds_leaving_no_angle_are_refused(env):
    lo = np.full(env.model.nq, 1.0)
    hi = np.full(env.model.nq, -1.0)
    with pytest.raises(ValueError, match="no admissible angle"):
        rs.ReachStart(env.model, [], np.array([1]), (lo, hi))


def test_reach_error_is_zero_for_the_humanoids_own_hand_pose(env):
    """A 'reference' read off a reachable arm pose is reached exactly (analytic case)."""
    env.reset(seed=0)
    q = env.standing_qpos()
    m, d = env.model, mujoco.MjData(env.model)
    posed = q.copy()
    for hinge, angle in (("right_shoulder_y", 0.6), ("right_elbow_y", 0.5), ("spine1_x", 0.2)):
        posed[m.jnt_qposadr[m.joint(hinge).id]] = angle
    d.qpos[:] = posed
    mujoco.mj_kinematics(m, d)
    from smplx_assets.humanoid.skeleton import HAND_JOINTS

    points = d.xpos[[m.body(j).id for j in HAND_JOINTS]]
    assert env.reach_solver.reach_error(q, points) < 0.005
    far = points + np.array([0.0, -1.0, 0.0])  # a metre beyond the arm
    assert env.reach_solver.reach_error(q, far) > 0.5


def test_reference_reach_keeps_only_reachable_references():
    kw = {
        "object_name": "sphere",
        "init_distance": (0.3, 0.45),
        "pd_reference": "standing",
        "object_yaw": "uniform",
    }  # unturned: some references are out of reach
    every = FullBodyGraspEnv(**kw)
    assert every.reference_reach_errors is None
    errors = FullBodyGraspEnv(reference_reach=10.0, **kw).reference_reach_errors
    assert len(errors) == len(every.references)
    tol = float(np.median(errors))
    some = FullBodyGraspEnv(reference_reach=tol, **kw)
    kept = [i for i, e in enumerate(errors) if e <= tol]
    assert 0 < len(kept) < len(errors)
    assert [r.hand_qpos.tobytes() for r in some.references] == [
        every.references[i].hand_qpos.tobytes() for i in kept]  # fmt: skip
    some.reset(seed=0)  # the per-reference tables follow the kept references
    assert some.ref_index < len(kept)
    with pytest.warns(UserWarning, match="none of its .* grasp references is reachable"):
        best = FullBodyGraspEnv(reference_reach=1e-6, **kw)
    assert len(best.references) == 1
    np.testing.assert_array_equal(best.references[0].hand_qpos,
                                  every.references[int(np.argmin(errors))].hand_qpos)  # fmt: skip
    for bad in (0.0, -0.1):
        with pytest.raises(ValueError, match="reference_reach"):
            FullBodyGraspEnv(reference_reach=bad, **kw)


def test_reach_retreat_draws_the_pre_grasp_distance_from_its_range():
    e = FullBodyGraspEnv(object_name="sphere", stage=1, init_distance=(0.3, 0.45), noise=False,
                         reach_start=1.0, reach_retreat=(0.1, 0.2))  # fmt: skip
    wrist = e.model.body("right_wrist").id
    seen = []
    for seed in range(16):
        e.reset(seed=seed)
        if not e.reached_start:
            continue
        ref = e.reference_world()[0]
        seen.append(float(np.linalg.norm(e.data.xpos[wrist] - ref[0])))
    assert len(seen) >= 3
    # The wrist sits a drawn distance back (IK tolerance aside), not the fixed 6 cm.
    assert min(seen) > 0.1 - rs.REACH_TOLERANCE and max(seen) < 0.2 + rs.REACH_TOLERANCE
    assert np.ptp(seen) > 0.01
    e.close()
    for bad in ((0.2, 0.1), (-0.1, 0.1), (0.1,), (0.0, float("inf"))):
        with pytest.raises(ValueError, match="reach_retreat"):
            FullBodyGraspEnv(object_name="sphere", reach_retreat=bad)


def test_minimise_over_yaw_finds_an_analytic_minimum_and_wraps():
    for target in (0.3, -2.0, np.pi - 0.01):
        calls = []

        def error(y, target=target, calls=calls):
            calls.append(y)
            return 1.0 - np.cos(y - target)

        yaw, err = minimise_over_yaw(error)
        assert -np.pi <= yaw < np.pi
        gap = (yaw - target + np.pi) % (2 * np.pi) - np.pi
        assert abs(gap) <= np.pi / (YAW_SEARCH_STEPS * 2**YAW_SEARCH_REFINEMENTS) + 1e-12
        assert err == pytest.approx(1.0 - np.cos(gap))
        assert len(calls) == YAW_SEARCH_STEPS + 2 * YAW_SEARCH_REFINEMENTS
    assert (YAW_SEARCH_STEPS, YAW_SEARCH_REFINEMENTS) == (12, 2)
    for bad in ((0, 2), (12, -1)):
        with pytest.raises(ValueError, match="steps"):
            minimise_over_yaw(np.cos, *bad)


def _object_yaw(e):
    w, _, _, z = e.data.joint("object_root").qpos[3:7]
    return 2.0 * np.arctan2(z, w)


def test_object_yaw_reach_turns_each_reference_to_its_best_reach():
    from hoi_envs.envs.full_body_grasp import (
        DEFAULT_OBJECT,
        GRASP_STANCE_DISTANCE,
        OBJECT_YAW_NOISE,
        REACH_YAW_NOISE,
    )

    assert (REACH_YAW_NOISE, OBJECT_YAW_NOISE) == (np.pi / 6, np.pi)
    assert (GRASP_STANCE_DISTANCE, DEFAULT_OBJECT) == (0.375, "mug_procedural")
    kw = {"object_name": "cylinder", "init_distance": (0.3, 0.45), "stage": 1}
    reach = FullBodyGraspEnv(noise=False, **kw)
    unturned = FullBodyGraspEnv(object_yaw="uniform", reference_reach=10.0, **kw)
    assert unturned.reference_yaws == [0.0] * len(unturned.references)
    grid = np.linspace(-np.pi, np.pi, YAW_SEARCH_STEPS, endpoint=False)
    for i, (yaw, err) in enumerate(zip(reach.reference_yaws, reach.reference_reach_errors)):
        assert err == pytest.approx(reach.stance_reach_error(i, yaw))
        assert err <= min(reach.stance_reach_error(i, y) for y in grid) + 1e-12
        assert err <= unturned.reference_reach_errors[i] + 1e-12
    # Measured: some of the cylinder's references are out of reach unturned, none turned.
    assert max(reach.reference_reach_errors) < REFERENCE_REACH_TOLERANCE
    assert max(unturned.reference_reach_errors) > REFERENCE_REACH_TOLERANCE
    for seed in range(4):  # no noise: exactly the reference's yaw
        reach.reset(seed=seed)
        gap = _object_yaw(reach) - reach.reference_yaws[reach.ref_index]
        assert abs((gap + np.pi) % (2 * np.pi) - np.pi) < 1e-9
    noisy = FullBodyGraspEnv(**kw)
    gaps = []
    for seed in range(30):
        noisy.reset(seed=seed)
        gap = _object_yaw(noisy) - noisy.reference_yaws[noisy.ref_index]
        gaps.append(abs((gap + np.pi) % (2 * np.pi) - np.pi))
    assert max(gaps) <= REACH_YAW_NOISE + 1e-9 and max(gaps) > REACH_YAW_NOISE / 2
    any_turn = FullBodyGraspEnv(object_yaw="uniform", **kw)
    turns = []
    for seed in range(30):
        any_turn.reset(seed=seed)
        turns.append(abs(_object_yaw(any_turn)))
    assert max(turns) > np.pi / 2
    with pytest.raises(ValueError, match="object_yaw must be one of"):
        FullBodyGraspEnv(object_yaw="random", **kw)


def test_facing_cost_is_zero_from_the_humanoid_one_from_the_far_side():
    from hoi_envs.envs.full_body_grasp import facing_cost

    toward = np.array([0.0, 1.0, 0.0])  # world +y: from the object to the humanoid
    assert facing_cost(toward, 0.0) == pytest.approx(0.0)
    assert facing_cost(toward, np.pi) == pytest.approx(1.0)
    assert facing_cost(np.array([0.0, 0.0, 1.0]), 1.3) == pytest.approx(0.5)  # from above
    # x turned by +90 deg about z is +y
    assert facing_cost(np.array([1.0, 0.0, 0.0]), np.pi / 2) == pytest.approx(0.0)


def test_reach_facing_trades_a_little_reach_for_an_approach_from_the_humanoid():
    from hoi_envs.envs.full_body_grasp import facing_cost, reference_rotations_obj

    # NOTE: the cylinder references the shipped hand-object policy carries (fixed data: the
    # figures below were measured on them, not on whatever the synthesiser finds today).
    refs = PRETRAINED_DIR / "hoi_cpu" / "references" / "cylinder.npz"
    kw = {"object_name": "cylinder", "init_distance": (0.3, 0.45), "stage": 1, "noise": False,
          "grasp_references": refs}  # fmt: skip
    plain = FullBodyGraspEnv(**kw)
    facing = FullBodyGraspEnv(reach_facing=0.02, **kw)
    assert facing.reach_facing == 0.02 and plain.reach_facing == 0.0
    costs = {}
    for name, e in (("plain", plain), ("facing", facing)):
        approach = [reference_rotations_obj(r)[0][:, 1] for r in e.references]  # wrist y axes
        costs[name] = [facing_cost(a, y) for a, y in zip(approach, e.reference_yaws)]
        for i, (yaw, err) in enumerate(zip(e.reference_yaws, e.reference_reach_errors)):
            assert err == pytest.approx(e.stance_reach_error(i, yaw))  # the reach error alone
    # Measured: the reach error alone turns the approach away (costs 0.70-0.73); with the
    # weight every approach comes from the humanoid's side (0.007-0.015) for 4.5-5.5 mm more.
    assert max(costs["facing"]) < 0.1 < min(costs["plain"])
    assert max(np.subtract(facing.reference_reach_errors, plain.reference_reach_errors)) < 0.01
    with pytest.raises(ValueError, match="reach_facing must be a finite weight >= 0"):
        FullBodyGraspEnv(reach_facing=-1.0, **kw)
