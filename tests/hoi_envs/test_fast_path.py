"""The envs' per-step path equals the straightforward reference functions.

For a seeded rollout of each env (resets included), every step's observation,
discriminator features, reward terms, termination and infos are recomputed from the
post-step MuJoCo state with the reference feature, reward and rule functions
(:mod:`hoi_envs.task.features`, :mod:`hoi_envs.task.rewards`, the fall and drop rules)
and compared at 1e-10; the info keys must be exactly the documented ones.
"""

from __future__ import annotations

import gymnasium as gym
import numpy as np
import pytest

from hoi_envs.envs.base import POLICY_HZ, humanoid_fallen
from hoi_envs.task import features as F  # noqa: N812
from hoi_envs.task.phase import phase_of, phase_value
from hoi_envs.task.rewards import (
    BODY_PRIOR_REWARD_KEYS,
    HOI_REWARD_KEYS,
    body_prior_task_reward,
    hoi_task_reward,
)

TOL = 1e-10
STEPS = 60
HAND_INFO = {"sim_unstable", "disc_obs"}
BODY_INFO = HAND_INFO | {"enc_cond", "root_target", "wrist_target"}
GRASP_INFO = HAND_INFO | {"disc_obs_body", "disc_obs_hand", "phase", "n_success",
                          "target_index", "object_dropped", "wrist_target"}  # fmt: skip


def _kin(env):
    k = env.kinematics()
    return k.pos, k.rot, k.linvel, k.angvel


def _rollout(env_id, check, seed=3, steps=STEPS, between=None, scale=0.4, **kwargs):
    """A seeded rollout; ``check`` each step (and reset); ``between(env, state)`` changes the
    state after each check (then the reset's own output is not checked)."""
    env = gym.make(env_id, **kwargs).unwrapped
    obs, info = env.reset(seed=seed)
    env.action_space.seed(seed)
    state = {"prev_contacts": np.zeros(16, bool), "hist": None, "reset": True}
    if between is None:
        check(env, obs, info, None, None, state)
    else:
        between(env, state)
    for _ in range(steps):
        obs, reward, terminated, truncated, info = env.step(env.action_space.sample() * scale)
        assert not truncated and not info["sim_unstable"]
        state["reset"] = False
        check(env, obs, info, reward, terminated, state)
        if terminated:
            obs, info = env.reset()
            state.update(prev_contacts=np.zeros(16, bool), hist=None, reset=True)
            if between is None:
                check(env, obs, info, None, None, state)
        if between is not None:
            between(env, state)
    return env, state


def _close(a, b):
    np.testing.assert_allclose(a, b, rtol=0, atol=TOL)


def _terms(info, keys):
    return np.array([info[k] for k in keys])


def test_hand_prior_fast_path_equals_reference():
    def check(env, obs, info, reward, terminated, state):
        pos, rot, _, angvel = _kin(env)
        mount = env.data.xmat[env.model.body("hand_mount").id].reshape(3, 3)
        _close(obs, F.hand_features(pos, rot, angvel, mount))
        tips = env.fingertip_positions()
        _close(info["disc_obs"], F.hand_disc_features(pos, rot, angvel, tips, mount))
        assert set(info) == HAND_INFO
        if reward is not None:
            assert reward == 0.0 and terminated is False

    _rollout("hoi_envs:HandPrior-v0", check)


@pytest.mark.parametrize("pd_reference", ["limits_centre", "standing"])
def test_body_prior_fast_path_equals_reference(pd_reference):
    def check(env, obs, info, reward, terminated, state):
        pos, rot, linvel, angvel = _kin(env)
        wrist = env.joint_names.index("right_wrist")
        assert set(info) == BODY_INFO | (
            set(BODY_PRIOR_REWARD_KEYS) if reward is not None else set()
        )
        goal = F.trajectory_goal(pos[0], rot[0], pos[wrist], env.root_target, env.wrist_target)
        _close(obs, np.concatenate([F.body_features(pos, rot, linvel, angvel), goal]))
        _close(info["disc_obs"], F.body_disc_features(pos, rot, linvel, angvel))
        # The infos and the reward use the targets of the step (before any resampling).
        cond = F.trajectory_goal(pos[0], rot[0], pos[wrist], info["root_target"],
                                 info["wrist_target"])  # fmt: skip
        _close(info["enc_cond"], cond)
        if reward is not None:
            total, terms = body_prior_task_reward(
                root_pos=pos[0], wrist_pos=pos[wrist], root_target=info["root_target"],
                wrist_target=info["wrist_target"], wrist_linvel=linvel[wrist],
                config=env.reward_config,
            )  # fmt: skip
            assert reward == pytest.approx(total, abs=TOL)
            _close(_terms(info, BODY_PRIOR_REWARD_KEYS), _terms(terms, BODY_PRIOR_REWARD_KEYS))
            head = env.joint_names.index("head")
            assert terminated is humanoid_fallen(pos[0, 2], pos[head, 2])
            state["falls"] = state.get("falls", 0) + terminated

    _, state = _rollout("hoi_envs:BodyPrior-v0", check, steps=120, pd_reference=pd_reference)
    assert state["falls"] >= 1  # the resets are covered


def _object_in_hand(env, state):
    """Teleport the object onto the right wrist (touching the hand), zero velocity."""
    q, v = env.data.qpos.copy(), env.data.qvel.copy()
    m = env.model
    wrist = env.data.xpos[m.body("right_wrist").id]
    a, b = int(m.joint("object_root").qposadr[0]), int(m.joint("object_root").dofadr[0])
    q[a : a + 3] = wrist
    v[b : b + 6] = 0.0
    env.set_state(q, v)
    if state["reset"]:  # the env's wrist history of the reset
        state["hist"] = np.repeat(wrist[None], 4, 0)
        state["reset"] = False


def _grasp_checker():
    hand = F.HAND_JOINT_INDICES

    def check(env, obs, info, reward, terminated, state):
        pos, rot, linvel, angvel = _kin(env)
        obj_pos, obj_rot = env.object_pose()
        v = env.data.joint("object_root").qvel
        ref_pos, ref_rot = env.reference_world()
        forces = env.contact_forces()
        contacts = env.hand_object_contacts()
        ref = env.references[env.ref_index]
        i = min(env.target_index, len(env.trajectory) - 1)  # the active target
        root_t, wrist_t = env.trajectory.root_targets[i], env.trajectory.wrist_targets[i]
        m, d = env.model, env.data
        table = m.geom("table_top").id
        table_rot = d.geom_xmat[table].reshape(3, 3)
        wrist_table = F.wrist_table_distance(pos[hand[0]], d.geom_xpos[table], table_rot,
                                             m.geom_size[table])  # fmt: skip
        phase = phase_of(pos[hand[0]], obj_pos, env.object_start_position,
                         bool(np.any(contacts & ref.target_contacts)), env.n_success)  # fmt: skip
        hoi = F.hoi_features(
            root_pos=pos[0], root_rot=rot[0], obj_pos=obj_pos, obj_rot=obj_rot,
            obj_linvel=v[:3], obj_angvel=v[3:], hand_pos=pos[hand], hand_rot=rot[hand],
            ref_hand_pos=ref_pos[:16], ref_hand_rot=ref_rot, target_contacts=ref.target_contacts,
            contacts=contacts, root_target=root_t, wrist_target=wrist_t, contact_forces=forces,
            wrist_table=wrist_table, phase=phase,
        )  # fmt: skip
        elbow = env.joint_names.index("right_elbow")
        body = F.body_features(pos[:22], rot[:22], linvel[:22], angvel[:22])
        hand_f = F.hand_features(pos[hand], rot[hand], angvel[hand], rot[elbow], angvel[elbow])
        _close(obs, np.concatenate([hoi, body, hand_f]))
        tips = env.fingertip_positions()
        disc = np.concatenate([
            F.body_disc_features(pos[:22], rot[:22], linvel[:22], angvel[:22]),
            F.hand_disc_features(pos[hand], rot[hand], angvel[hand], tips, rot[elbow],
                                 angvel[elbow]),
        ])  # fmt: skip
        _close(info["disc_obs"], disc)
        _close(info["disc_obs_body"], disc[: F.BODY_DISC_FEATURES_SIZE])
        _close(info["disc_obs_hand"], disc[F.BODY_DISC_FEATURES_SIZE :])
        assert info["phase"] == phase
        assert info["n_success"] == env.n_success and info["target_index"] == env.target_index
        assert info["object_dropped"] is env.object_dropped()
        np.testing.assert_array_equal(info["wrist_target"], wrist_t)
        keys = GRASP_INFO | (set(HOI_REWARD_KEYS) if reward is not None else set())
        assert set(info) == keys
        state["contact_steps"] = state.get("contact_steps", 0) + bool(np.any(contacts))
        state["hit_steps"] = state.get("hit_steps", 0) + bool(
            np.any(contacts & ref.target_contacts)
        )
        hist = np.repeat(pos[hand[0]][None], 4, 0) if state["reset"] else state["hist"]
        if not state["reset"]:
            hist = np.concatenate([hist[1:], pos[hand[0]][None]])
        state["hist"] = hist
        if reward is not None:
            total, terms = hoi_task_reward(
                joint_pos=np.concatenate([pos[hand], tips]), ref_joint_pos=ref_pos,
                hand_rot=rot[hand], ref_hand_rot=ref_rot, target_contacts=ref.target_contacts,
                contacts=contacts, prev_contacts=state["prev_contacts"],
                hand_forces=forces[F.CONTACT_HAND_INDICES],
                table_force=forces[F.CONTACT_TABLE_INDEX], object_mass=env.object_asset.mass,
                root_pos=pos[0], wrist_pos=pos[hand[0]], root_target=root_t,
                wrist_target=wrist_t, n_success=env.n_success, object_linvel=v[:3],
                wrist_history=hist, dt=1.0 / POLICY_HZ, config=env.reward_config,
                object_fixed=env.stage == 1,
            )  # fmt: skip
            _close(_terms(info, HOI_REWARD_KEYS), _terms(terms, HOI_REWARD_KEYS))
            assert reward == pytest.approx(total, abs=TOL)
            head = env.joint_names.index("head")
            fallen = humanoid_fallen(pos[0, 2], pos[head, 2])
            assert terminated is (fallen or env.object_dropped())
            state["ends"] = state.get("ends", 0) + terminated
        state["prev_contacts"] = contacts

    return check


def test_full_body_grasp_fast_path_equals_reference():
    _, state = _rollout("hoi_envs:FullBodyGrasp-v0", _grasp_checker(), steps=90)
    assert state["ends"] >= 1  # the resets are covered


def test_full_body_grasp_fast_path_with_hand_object_contacts():
    _, state = _rollout("hoi_envs:FullBodyGrasp-v0", _grasp_checker(), steps=40,
                        between=_object_in_hand, scale=0.1)  # fmt: skip
    assert state["contact_steps"] >= 10 and state["hit_steps"] >= 5


def test_fast_path_helpers_equal_reference(rng):
    from hoi_envs.task.features.fused import heading_frame, rotation_angles
    from hoi_envs.util.rotations import geodesic_angle, heading_matrix, rot6d_to_matrix

    r = rot6d_to_matrix(rng.normal(size=(50, 6)))
    for R in r:
        # bitwise: the targets of BodyPrior-v0 are drawn in this frame
        np.testing.assert_array_equal(heading_frame(float(R[0, 0]), float(R[1, 0])),
                                      heading_matrix(R))  # fmt: skip
    vertical = np.array([[0.0, 0, 1], [0, 1, 0], [-1, 0, 0]])  # local x axis points up
    _close(heading_frame(vertical[0, 0], vertical[1, 0]), np.eye(3))
    _close(rotation_angles(r[:25].swapaxes(1, 2) @ r[25:]), geodesic_angle(r[:25], r[25:]))
    for _ in range(200):
        w, o, o0 = rng.uniform(-0.6, 0.6, (3, 3))
        c, n = bool(rng.integers(2)), int(rng.integers(3))
        assert phase_value(w, o, o0, c, n) == phase_of(w, o, o0, c, n)


@pytest.mark.parametrize("env_id", ["HandPrior-v0", "BodyPrior-v0", "FullBodyGrasp-v0"])
def test_reset_forward_stages_give_the_same_rollout_as_mj_forward(env_id):
    # The reset runs MuJoCo's position and velocity stages only; completing the forward
    # pass (mj_forward) after it must change neither the reset's outputs nor the physics.
    import mujoco

    runs = []
    for full in (False, True):
        env = gym.make(f"hoi_envs:{env_id}").unwrapped
        obs, _ = env.reset(seed=5)
        if full:
            mujoco.mj_forward(env.model, env.data)
            obs = env.current_observation()
        env.action_space.seed(5)
        out = [obs]
        for _ in range(40):
            obs, reward, terminated, _, _ = env.step(env.action_space.sample() * 0.4)
            out += [obs, [reward]]
            if terminated:
                obs, _ = env.reset()
                if full:
                    mujoco.mj_forward(env.model, env.data)
                    obs = env.current_observation()
                out.append(obs)
        runs.append(np.concatenate(out))
    np.testing.assert_array_equal(runs[0], runs[1])


@pytest.mark.parametrize("stage", [1, 2])
def test_full_body_grasp_fast_path_with_carried_trajectory_gate(stage):
    _, state = _rollout("hoi_envs:FullBodyGrasp-v0", _grasp_checker(), steps=40,
                        between=_object_in_hand, scale=0.1, stage=stage,
                        reward_config={"trajectory_gate": "carried"})  # fmt: skip
    assert state["contact_steps"] >= 10
