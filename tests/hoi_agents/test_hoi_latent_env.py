"""The latent-action env over the frozen priors: spaces, decoding, reward mixing, stages."""

from __future__ import annotations

import dataclasses

import gymnasium as gym
import numpy as np
import pytest
from hoi_priors import BODY_PRIOR

from hoi_agents.adversarial.latents import normalize_latents
from hoi_agents.hierarchical.grasp_status import obs_block
from hoi_agents.hierarchical.latent_env import (
    BODY_GOAL_SIZE,
    LatentEnvConfig,
    LatentGraspEnv,
    pd_offset,
)
from hoi_agents.training.prior import load_prior
from hoi_envs.grasp.hand_sim import CLOSED_POSE
from smplx_assets.humanoid.skeleton import HAND_JOINTS


@pytest.fixture(scope="module")
def priors():
    return load_prior(BODY_PRIOR), load_prior("hand")


def make(priors, **cfg):
    return LatentGraspEnv(
        gym.make("hoi_envs:FullBodyGrasp-v0", object_name="sphere"), *priors, LatentEnvConfig(**cfg)
    )


@pytest.fixture(scope="module")
def env(priors):
    e = make(priors)
    yield e
    e.close()


def test_spaces(env, priors):
    body, hand = priors
    assert env.action_space.shape == (body.latent_dim + hand.latent_dim,)
    assert np.all(env.action_space.low == -1) and np.all(env.action_space.high == 1)
    assert env.observation_space == env.unwrapped.observation_space
    obs, _ = env.reset(seed=0)
    assert env.observation_space.contains(obs)


def test_each_actuator_driven_exactly_once_by_the_right_prior(env):
    names = env.unwrapped.actuator_names
    body, hand = set(env.body_index.tolist()), set(env.hand_index.tolist())
    assert not body & hand and body | hand == set(range(len(names))) and len(names) == 105
    assert len(body) == 57 and len(hand) == 48
    hand_joints = {names[i][:-2] for i in hand}
    assert hand_joints == set(HAND_JOINTS)  # the right wrist and the 15 finger joints
    assert not {names[i][:-2] for i in body} & set(HAND_JOINTS)


def test_decoding_equals_the_priors_on_the_sliced_observations(env, priors, rng):
    body, hand = priors
    obs, _ = env.reset(seed=1)
    s = env.unwrapped.observation_structure
    action = rng.uniform(-1, 1, env.action_space.shape).astype(np.float32)
    low = env.decode(obs, action)
    z_b = normalize_latents(action[: body.latent_dim])
    z_h = normalize_latents(action[body.latent_dim :])
    body_obs = np.concatenate([obs_block(obs, s, "body"), obs_block(obs, s, "goal_trajectory")])
    prior_actions = np.zeros(105)
    prior_actions[env.body_index] = body(body_obs, z_b)
    prior_actions[env.hand_index] = hand(obs_block(obs, s, "hand"), z_h)
    # The priors' actions, re-expressed around the env's PD reference (same PD targets).
    np.testing.assert_allclose(low, env.to_env_actions(prior_actions), atol=1e-6)
    # An unnormalised latent decodes like its projection onto the sphere.
    np.testing.assert_allclose(env.decode(obs, 3.0 * action), low, atol=1e-5)


def _other_reference(prior) -> str:
    return "limits_centre" if prior.env_kwargs.get("pd_reference") == "standing" else "standing"


@pytest.mark.parametrize("same_reference", [True, False])
def test_pd_targets_are_the_prior_envs_targets(priors, rng, same_reference):
    """The env's PD targets of a decoded action equal the prior envs' own targets, whether the
    env's PD reference is the body prior's or the other one (then the actions are converted)."""
    body, hand = priors
    prior_ref = body.env_kwargs.get("pd_reference", "limits_centre")
    env_ref = prior_ref if same_reference else _other_reference(body)
    e = LatentGraspEnv(gym.make("hoi_envs:FullBodyGrasp-v0", object_name="sphere",
                                pd_reference=env_ref), body, hand)  # fmt: skip
    body_env, hand_env = body.make_env().unwrapped, hand.make_env().unwrapped
    try:
        base = e.unwrapped
        assert base.pd_reference == env_ref and body_env.pd_reference == prior_ref
        obs, _ = e.reset(seed=4)
        action = rng.uniform(-1, 1, e.action_space.shape)
        low = e.decode(obs, action)
        (b_obs, h_obs), (z_b, z_h) = e.prior_observations(obs), e.split_latents(action)
        target = base.pd_targets(low)
        np.testing.assert_allclose(target[e.body_index], body_env.pd_targets(body(b_obs, z_b)),
                                   atol=1e-9)  # fmt: skip
        wrist = [k for k, i in enumerate(e.hand_index) if i not in base.finger_actuators]
        assert len(wrist) == 3
        expected = hand_env.pd_targets(hand(h_obs, z_h))[wrist]
        np.testing.assert_allclose(target[e.hand_index[wrist]], expected, atol=1e-9)
        converted = not np.allclose(pd_offset(base)[e.body_index], pd_offset(body_env))
        assert converted != same_reference  # the conversion is exercised exactly when needed
    finally:
        e.close()
        body_env.close()
        hand_env.close()


def test_target_guidance_off_zeroes_the_body_goal(priors):
    e = make(priors, target_guidance=False)
    try:
        obs, _ = e.reset(seed=0)
        body_obs, _ = e.prior_observations(obs)
        assert np.all(body_obs[-BODY_GOAL_SIZE:] == 0)
        assert np.any(obs_block(obs, e.structure, "goal_trajectory") != 0)
    finally:
        e.close()


def test_reward_is_the_weighted_sum_of_task_and_style(priors, rng):
    e = make(priors, llc_steps=2, task_weight=0.7, style_weight=0.3, style_body_weight=0.25,
             style_hand_weight=0.75)  # fmt: skip
    calls = []
    e.substep_hook = calls.append
    try:
        e.reset(seed=0)
        calls.clear()
        done_steps = 0
        for _ in range(3):
            _, r, term, trunc, info = e.step(rng.uniform(-1, 1, e.action_space.shape))
            done_steps += info["llc_steps_done"]
            assert r == pytest.approx(0.7 * info["reward_task"] + 0.3 * info["reward_style"])
            style = 0.25 * info["reward_style_body"] + 0.75 * info["reward_style_hand"]
            assert info["reward_style"] == pytest.approx(style)
            terms = [v for k, v in info.items() if k.startswith("reward_")
                     and not k.startswith(("reward_task", "reward_style"))]  # fmt: skip
            assert info["reward_task"] == pytest.approx(sum(terms), abs=1e-9)
            assert info["reward_style_body"] > 0 and info["reward_style_hand"] > 0
            if term or trunc:
                break
        assert len(calls) == done_steps and done_steps >= 2  # the hook sees every sim step
    finally:
        e.close()


def test_style_reward_is_the_discriminators_on_the_transition(priors, rng):
    body, hand = priors
    e = make(priors)
    try:
        _, info0 = e.reset(seed=3)
        _, _, _, _, info1 = e.step(rng.uniform(-1, 1, e.action_space.shape))
        for prior, key, got in ((body, "disc_obs_body", info1["reward_style_body"]),
                                (hand, "disc_obs_hand", info1["reward_style_hand"])):  # fmt: skip
            pair = np.concatenate([info0[key], info1[key]])[None].astype(np.float32)
            assert got == pytest.approx(float(prior.style_reward(pair)[0]), rel=1e-5)
    finally:
        e.close()


def test_joint_mode_passes_the_residuals_through(priors, rng):
    e = make(priors, action_mode="joint")
    try:
        assert e.action_space.shape == (105,)
        obs, _ = e.reset(seed=0)
        a = rng.uniform(-1, 1, 105)
        expected = e.unwrapped.pd_targets(a)
        e.step(a)
        np.testing.assert_allclose(e.unwrapped.data.ctrl, expected, atol=1e-9)
    finally:
        e.close()


def test_stage_switch_applies_at_reset(env):
    with pytest.raises(ValueError, match="stage must be 1"):
        env.set_stage(3)
    env.set_stage(1)
    env.reset(seed=0)
    base = env.unwrapped
    assert env.stage == 1 and base.data.eq_active[base.model.equality("object_fix").id] == 1
    env.set_stage(2)
    env.reset(seed=0)
    assert base.data.eq_active[base.model.equality("object_fix").id] == 0


def test_bad_inputs(priors, env):
    body, hand = priors
    small = dataclasses.make_dataclass("P", [])()
    for attr in ("latent_dim", "env_id", "env_kwargs", "disc_obs_dim", "history_len"):
        setattr(small, attr, getattr(body, attr))
    small.obs_dim = 10
    with pytest.raises(ValueError, match="body prior expects obs of size 10"):
        LatentGraspEnv(gym.make("hoi_envs:FullBodyGrasp-v0", object_name="sphere"), small, hand)
    with pytest.raises(ValueError, match="body and hand priors must drive"):
        LatentGraspEnv(
            gym.make("hoi_envs:FullBodyGrasp-v0", object_name="sphere"),
            body,
            body_as_hand(body, hand),
        )
    env.reset(seed=0)
    with pytest.raises(ValueError, match="finite array of shape"):
        env.step(np.full(env.action_space.shape, np.nan))
    with pytest.raises(ValueError, match="llc_steps"):
        LatentEnvConfig(llc_steps=0)
    with pytest.raises(ValueError, match="action_mode"):
        LatentEnvConfig(action_mode="joints")


def body_as_hand(body, hand):
    """A 'hand' prior that claims the body prior's env (its actuators overlap the body's)."""
    fake = dataclasses.make_dataclass("H", [])()
    for attr in ("latent_dim", "obs_dim", "env_kwargs", "disc_obs_dim", "history_len"):
        setattr(fake, attr, getattr(hand, attr))
    fake.env_id = body.env_id
    return fake


def test_residual_joints_add_to_the_body_priors_action(priors, rng):
    body, hand = priors
    e = make(priors, residual_joints=("right_shoulder", "right_elbow"), residual_scale=0.3)
    names = e.unwrapped.actuator_names
    assert [names[i] for i in e.residual_index] == [f"right_{j}_{a}" for j in ("shoulder",
                                                    "elbow") for a in "xyz"]  # fmt: skip
    n_z = body.latent_dim + hand.latent_dim
    assert e.action_space.shape == (n_z + 6,)
    plain = make(priors)
    obs, _ = e.reset(seed=0)
    z = rng.normal(size=n_z)
    res = np.array([0.5, -0.5, 1.0, -1.0, 3.0, 0.0])  # 3.0 is clipped to 1
    got = e.decode(obs, np.concatenate([z, res]))
    low = np.zeros(105)
    b_obs, h_obs = plain.prior_observations(obs)
    low[plain.body_index] = body(b_obs, normalize_latents(z[: body.latent_dim]))
    low[plain.hand_index] = hand(h_obs, normalize_latents(z[body.latent_dim :]))
    low[e.residual_index] += 0.3 * np.clip(res, -1, 1)
    np.testing.assert_allclose(got, plain.to_env_actions(low), atol=1e-6)
    np.testing.assert_allclose(plain.decode(obs, z), e.decode(obs, np.concatenate([z, 0 * res])),
                               atol=1e-6)  # fmt: skip
    for bad in ({"residual_joints": ("right_index1",)}, {"residual_joints": ("elbow",)}):
        with pytest.raises(ValueError, match="not non-finger joints"):
            make(priors, **bad)
    with pytest.raises(ValueError, match="repeat"):
        LatentEnvConfig(residual_joints=("right_elbow", "right_elbow"))
    with pytest.raises(ValueError, match="residual_scale"):
        LatentEnvConfig(residual_joints=("right_elbow",), residual_scale=0.0)
    with pytest.raises(ValueError, match="latent"):
        LatentEnvConfig(action_mode="joint", residual_joints=("right_elbow",))
    e.close()
    plain.close()


def test_hold_residuals_own_their_hinges_and_hold_the_pose_at_zero(priors, rng):
    body, hand = priors
    joints = ("right_shoulder", "right_elbow")
    e = make(priors, residual_joints=joints, residual_scale=0.25, residual_mode="hold")
    base = e.unwrapped
    n_z = body.latent_dim + hand.latent_dim
    obs, _ = e.reset(seed=0)
    idx = e.residual_index
    q = base.data.qpos[base.actuator_qpos_index[idx]]
    offset, half = base.pd_offset[idx], base.half_range[idx]
    start = np.clip((q - offset) / half, -1.0, 1.0)
    # Before any step the held targets are the reset pose, whatever z says.
    for _ in range(2):
        got = e.decode(obs, np.concatenate([rng.normal(size=n_z), np.zeros(6)]))
        np.testing.assert_allclose(got[idx], start, atol=1e-12)
    # The other hinges follow the priors as without residuals.
    plain = make(priors)
    plain.reset(seed=0)
    z = rng.normal(size=n_z)
    rest = np.setdiff1d(np.arange(105), idx)
    np.testing.assert_allclose(e.decode(obs, np.concatenate([z, np.zeros(6)]))[rest],
                               plain.decode(obs, z)[rest], atol=1e-6)  # fmt: skip
    # Each decision moves the targets by residual_scale x action (clipped), and zero holds.
    res = np.array([1.0, -1.0, 0.5, 3.0, 0.0, -0.2])
    applied = []
    e.substep_hook = lambda info: applied.append(base.data.ctrl[idx].copy())
    e.step(np.concatenate([z, res]))
    expect = np.clip(start + 0.25 * np.clip(res, -1, 1), -1.0, 1.0)
    np.testing.assert_allclose(e.held_targets, expect, atol=1e-12)
    target = offset + expect * half
    np.testing.assert_allclose(applied[-1], np.clip(target, *base.model.actuator_ctrlrange[idx].T),
                               atol=1e-9)  # fmt: skip
    e.step(np.concatenate([z, np.zeros(6)]))
    np.testing.assert_allclose(e.held_targets, expect, atol=1e-12)
    for _ in range(10):
        e.step(np.concatenate([z, np.ones(6)]))
    held = e.held_targets
    assert np.all(held <= 1.0) and np.isclose(held.max(), 1.0)
    with pytest.raises(ValueError, match="residual_mode"):
        LatentEnvConfig(residual_joints=joints, residual_mode="add")
    e.close()
    plain.close()


def test_wrist_residual_adds_to_the_hand_priors_wrist(priors, rng):
    body, hand = priors
    e = make(priors, residual_joints=("right_wrist",), residual_scale=0.5)
    plain = make(priors)
    names = e.unwrapped.actuator_names
    assert [names[i] for i in e.residual_index] == ["right_wrist_x", "right_wrist_y",
                                                    "right_wrist_z"]  # fmt: skip
    assert set(e.residual_index.tolist()) <= set(e.hand_index.tolist())
    obs, _ = e.reset(seed=1)
    z = rng.normal(size=body.latent_dim + hand.latent_dim)
    res = np.array([0.4, -2.0, 0.2])
    low = np.zeros(105)
    b_obs, h_obs = plain.prior_observations(obs)
    low[plain.body_index] = body(b_obs, normalize_latents(z[: body.latent_dim]))
    low[plain.hand_index] = hand(h_obs, normalize_latents(z[body.latent_dim :]))
    low[e.residual_index] += 0.5 * np.clip(res, -1, 1)
    np.testing.assert_allclose(e.decode(obs, np.concatenate([z, res])), plain.to_env_actions(low),
                               atol=1e-6)  # fmt: skip
    e.close()
    plain.close()


def test_finger_blend_mixes_the_hand_prior_with_the_reference_pose(priors, rng):
    body, hand = priors
    e = make(priors, finger_blend=True, finger_blend_squeeze=0.3)
    plain = make(priors)
    n_z = body.latent_dim + hand.latent_dim
    assert e.action_space.shape == (n_z + 1,)
    obs, _ = e.reset(seed=2)
    base = e.unwrapped
    f = base.finger_actuators
    np.testing.assert_array_equal(f, e.finger_index)
    z = rng.normal(size=n_z)
    prior = plain.decode(obs, z)
    ref = base.reference_finger_hinges
    target = e.finger_blend_target()
    assert np.all(np.abs(target - ref) <= 0.3 + 1e-12)
    # towards the closed hand, by at most the squeeze: all the way where it is nearer
    names = [base.actuator_names[i] for i in f]
    closed = np.array([CLOSED_POSE[n[:-2]]["xyz".index(n[-1])] for n in names])
    np.testing.assert_allclose(target, ref + np.clip(closed - ref, -0.3, 0.3))
    assert np.any(target != ref)
    to_ref = base.finger_action_to(target)
    # b = -1: the hand prior alone; b = +1: the fingers' way to the reference; 0: halfway.
    np.testing.assert_allclose(e.decode(obs, np.append(z, -1.0)), prior, atol=1e-6)
    for b, w in ((1.0, 1.0), (0.0, 0.5), (5.0, 1.0)):
        got = e.decode(obs, np.append(z, b))
        np.testing.assert_allclose(got[f], (1 - w) * prior[f] + w * to_ref, atol=1e-6)
        body_rows = np.setdiff1d(np.arange(105), f)
        np.testing.assert_allclose(got[body_rows], prior[body_rows], atol=1e-6)
    # Fully blended without the squeeze, the fingers arrive at the reference pose (away from
    # the object): a finger moves about 0.125 rad per decision, so the reference's largest
    # flexion from the start pose (~1.5 rad) takes about 12 decisions.
    zero = make(priors, finger_blend=True)  # the default: no squeeze
    zero.reset(seed=2)
    zb = zero.unwrapped
    np.testing.assert_array_equal(zero.finger_blend_target(), zb.reference_finger_hinges)
    a = np.append(np.zeros(n_z), 1.0)
    for _ in range(20):
        zero.step(a)
    q = zb.data.qpos[zb.model.jnt_qposadr[zb.model.actuator_trnid[f, 0]]]
    assert np.abs(q - zb.reference_finger_hinges).max() < 0.05
    zero.close()
    with pytest.raises(ValueError, match="finger_blend"):
        LatentEnvConfig(action_mode="joint", finger_blend=True)
    with pytest.raises(ValueError, match="finger_blend_squeeze"):
        LatentEnvConfig(finger_blend=True, finger_blend_squeeze=-0.1)
    # Every reset renews the target: the blend follows the new episode's reference.
    seen = set()
    for seed in range(3, 9):
        obs, _ = e.reset(seed=seed)
        seen.add(base.ref_index)
        got = e.decode(obs, np.append(z, 1.0))[f]
        np.testing.assert_allclose(got, base.finger_action_to(e.finger_blend_target()),
                                   atol=1e-6)  # fmt: skip
    assert len(seen) > 1
    e.close()
    plain.close()


def test_finger_blend_opens_to_the_references_preshape(priors, rng):
    from hoi_envs.grasp.grips import grip_for
    from hoi_envs.grasp.hand_sim import hand_grips
    from smplx_assets.humanoid.body import neutral_body

    body, hand = priors
    e = make(priors, finger_blend=True, finger_blend_open="preshape")
    n_z = body.latent_dim + hand.latent_dim
    grips = hand_grips(neutral_body())
    # GraspReference.hand_qpos's and the grips' columns: the hand's 48 hinges by name.
    hinges = [f"{j}_{a}" for j in HAND_JOINTS for a in "xyz"]
    names = e.unwrapped.actuator_names
    cols = [hinges.index(names[i]) for i in e.unwrapped.finger_actuators]
    seen = set()
    for seed in range(4):
        obs, _ = e.reset(seed=seed)
        base = e.unwrapped
        ref = base.references[base.ref_index]
        seen.add(ref.approach)
        want = grip_for(grips, ref.approach).open_ctrl[cols]
        np.testing.assert_allclose(base.reference_preshape_hinges, want, atol=1e-9)
        f = e.finger_index
        z = rng.normal(size=n_z)
        to_pre = base.finger_action_to(want)
        to_ref = base.finger_action_to(e.finger_blend_target())
        # b = -1: the pre-shape (the hand prior's fingers unused); +1: the reference; 0: halfway
        for b, w in ((-1.0, 0.0), (0.0, 0.5), (1.0, 1.0)):
            got = e.decode(obs, np.append(z, b))[f]
            np.testing.assert_allclose(got, (1 - w) * to_pre + w * to_ref, atol=1e-6)
    assert len(seen) > 1  # each episode's own reference and grip
    e.close()
    with pytest.raises(ValueError, match="finger_blend_open"):
        LatentEnvConfig(finger_blend=True, finger_blend_open="fist")


def test_finger_blend_ramp_limits_the_weights_change_per_decision(priors):
    body, hand = priors
    n_z = body.latent_dim + hand.latent_dim
    e = make(priors, finger_blend=True, finger_blend_ramp_s=0.2, llc_steps=2)
    e.reset(seed=0)
    assert e.blend_weight == 0.0  # a standing start: open
    step = 2 / 30 / 0.2  # two 30 Hz steps per decision over 0.2 s: a third per decision
    seen = []
    for b in (1.0, 1.0, 1.0, 1.0, -1.0, 0.0):
        e.step(np.append(np.zeros(n_z), b))
        seen.append(e.blend_weight)
    np.testing.assert_allclose(seen, [step, 2 * step, 1.0, 1.0, 1.0 - step, 0.5], atol=1e-12)
    e.close()
    held = LatentGraspEnv(
        gym.make("hoi_envs:FullBodyGrasp-v0", object_name="sphere", stage=2, grasp_start=1.0),
        *priors, LatentEnvConfig(finger_blend=True, finger_blend_ramp_s=0.2),
    )  # fmt: skip
    starts = []
    for seed in range(3):
        held.reset(seed=seed)
        starts.append((held.unwrapped.grasped_start, held.blend_weight))
    assert any(g for g, _ in starts)  # the object in the hand: the blend starts closed
    assert all(w == (1.0 if g else 0.0) for g, w in starts)
    held.close()
    now = make(priors, finger_blend=True)  # 0: the action's weight at once
    now.reset(seed=0)
    now.step(np.append(np.zeros(n_z), 0.5))
    assert now.blend_weight == 0.75
    now.close()
    for bad in (-0.1, float("nan")):
        with pytest.raises(ValueError, match="finger_blend_ramp_s"):
            LatentEnvConfig(finger_blend=True, finger_blend_ramp_s=bad)


def test_joint_mode_drops_the_latent_only_additions():
    from hoi_agents.hierarchical.latent_env import joint_mode

    cfg = LatentEnvConfig(llc_steps=2, target_guidance=False, residual_joints=("right_wrist",),
                          finger_blend=True, finger_blend_open="preshape",
                          style_weight=0.1)  # fmt: skip
    joint = joint_mode(cfg)
    assert joint.finger_blend_open == "prior"
    assert (joint.action_mode, joint.residual_joints, joint.finger_blend) == ("joint", (), False)
    assert (joint.llc_steps, joint.target_guidance, joint.style_weight) == (2, False, 0.1)
