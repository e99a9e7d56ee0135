"""The envs' fused per-step path equals the straightforward reference functions.

For a seeded rollout of each env, every step's observation, discriminator features and
reward terms are recomputed from the post-step MuJoCo state with the reference feature and
reward functions (:mod:`hoi_envs.task.features`, :mod:`hoi_envs.task.rewards`) and compared
at 1e-10.
"""

from __future__ import annotations

import gymnasium as gym
import numpy as np
import pytest

from hoi_envs.envs.base import POLICY_HZ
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


def _kin(env):
    k = env.kinematics()
    return k.pos, k.rot, k.linvel, k.angvel


def _rollout(env_id, check, seed=3, **kwargs):
    env = gym.make(env_id, **kwargs).unwrapped
    obs, info = env.reset(seed=seed)
    env.action_space.seed(seed)
    state = {"prev_contacts": np.zeros(16, bool), "hist": None, "reset": True}
    check(env, obs, info, None, state)
    for _ in range(STEPS):
        obs, reward, terminated, truncated, info = env.step(env.action_space.sample() * 0.4)
        state["reset"] = False
        check(env, obs, info, reward, state)
        if terminated or truncated:
            obs, info = env.reset()
            state.update(prev_contacts=np.zeros(16, bool), hist=None, reset=True)
            check(env, obs, info, None, state)


def _close(a, b):
    np.testing.assert_allclose(a, b, rtol=0, atol=TOL)


def _terms(info, keys):
    return np.array([info[k] for k in keys])


def test_hand_prior_fast_path_equals_reference():
    def check(env, obs, info, reward, state):
        pos, rot, _, angvel = _kin(env)
        _close(obs, F.hand_features(pos, rot, angvel, env._mount_rot))
        tips = env.fingertip_positions()
        _close(info["disc_obs"], F.hand_disc_features(pos, rot, angvel, tips, env._mount_rot))
        if reward is not None:
            assert reward == 0.0

    _rollout("hoi_envs:HandPrior-v0", check)


@pytest.mark.parametrize("pd_reference", ["limits_centre", "standing"])
def test_body_prior_fast_path_equals_reference(pd_reference):
    def check(env, obs, info, reward, state):
        pos, rot, linvel, angvel = _kin(env)
        wrist = env.joint_names.index("right_wrist")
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

    _rollout("hoi_envs:BodyPrior-v0", check, pd_reference=pd_reference)


def test_full_body_grasp_fast_path_equals_reference():
    hand = F.HAND_JOINT_INDICES

    def check(env, obs, info, reward, state):
        pos, rot, linvel, angvel = _kin(env)
        obj_pos, obj_rot = env._object_pose()
        v = env.data.qvel[env._obj_vadr : env._obj_vadr + 6]
        ref_pos, ref_rot = env._reference_world()
        forces = env.contact_forces()
        contacts = env.hand_object_contacts()
        ref = env.references[env.ref_index]
        root_t, wrist_t = env._targets()
        m, d = env.model, env.data
        table = env._table_geom
        table_rot = d.geom_xmat[table].reshape(3, 3)
        wrist_table = F.wrist_table_distance(pos[hand[0]], d.geom_xpos[table], table_rot,
                                             m.geom_size[table])  # fmt: skip
        phase = phase_of(pos[hand[0]], obj_pos, env._obj_init,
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
        assert info["phase"] == phase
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
            )  # fmt: skip
            _close(_terms(info, HOI_REWARD_KEYS), _terms(terms, HOI_REWARD_KEYS))
            assert reward == pytest.approx(total, abs=TOL)
        state["prev_contacts"] = contacts

    _rollout("hoi_envs:FullBodyGrasp-v0", check)


def test_fast_path_helpers_equal_reference(rng):
    from hoi_envs.task.features.fused import heading_frame, rotation_angles
    from hoi_envs.util.rotations import geodesic_angle, heading_matrix, rot6d_to_matrix

    r = rot6d_to_matrix(rng.normal(size=(50, 6)))
    for R in r:
        _close(heading_frame(R[0, 0], R[1, 0]), heading_matrix(R))
    vertical = np.array([[0.0, 0, 1], [0, 1, 0], [-1, 0, 0]])  # local x axis points up
    _close(heading_frame(vertical[0, 0], vertical[1, 0]), np.eye(3))
    _close(rotation_angles(r[:25].swapaxes(1, 2) @ r[25:]), geodesic_angle(r[:25], r[25:]))
    for _ in range(200):
        w, o, o0 = rng.uniform(-0.6, 0.6, (3, 3))
        c, n = bool(rng.integers(2)), int(rng.integers(3))
        assert phase_value(w, o, o0, c, n) == phase_of(w, o, o0, c, n)
