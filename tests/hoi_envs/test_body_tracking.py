"""The motion tracker's clips, reward, features and env (``BodyTracking-v0``)."""

from __future__ import annotations

import gymnasium as gym
import numpy as np
import pytest

from hoi_envs.motion.walk_clips import (
    TURN_WHILE_WALKING_RAD,
    WALK_SEED,
    generate_walk_clips,
    segment_path,
    walk_plan,
)
from hoi_envs.task.tracking import (
    TRACK_HORIZON,
    TRACK_KEY_BODIES,
    TRACKING_REWARD_KEYS,
    TrackingRewardConfig,
    tracking_features,
    tracking_features_size,
    tracking_reward,
)


def _forward(yaw):
    return np.array([np.sin(yaw), -np.cos(yaw)])


# ------------------------------------------------------------------ goal-directed walks
@pytest.mark.parametrize("bearing", [0.3, -0.5, 1.6, -2.8, np.pi])
def test_segment_arrives_at_its_target_facing_along_the_path(bearing):
    times = np.arange(0, 12, 1 / 30)
    xy, yaw = np.zeros((len(times), 2)), np.full(len(times), 0.4)
    target = 1.2 * _forward(0.4 + bearing)
    seg = segment_path(times, xy, yaw, 0.5, target, speed=0.6, turn_rate=2.0)
    done = times >= seg.t_end
    np.testing.assert_allclose(xy[done], np.tile(target, (done.sum(), 1)), atol=1e-9)
    # The heading at arrival points along the chord from the start to the target.
    chord_yaw = np.arctan2(target[0], -target[1])
    assert abs(np.angle(np.exp(1j * (yaw[done][0] - chord_yaw)))) < 1e-6
    # Bearings past the walking turn are turned on the spot first: the pelvis stays put.
    turning = (times >= seg.t_start) & (times < seg.t_walk)
    np.testing.assert_allclose(xy[turning], 0.0, atol=1e-12)
    if abs(bearing) > TURN_WHILE_WALKING_RAD + 1e-9:
        assert seg.t_walk > seg.t_start
        spot = yaw[times < seg.t_walk][-1] - 0.4
        assert abs(abs(spot) - (abs(bearing) - TURN_WHILE_WALKING_RAD)) < 0.05
    else:
        assert seg.t_walk == seg.t_start
    # Before the segment nothing moves.
    np.testing.assert_allclose(yaw[times < 0.5], 0.4)


def test_walks_are_deterministic_prefixes_and_clean():
    from hoi_envs.motion.quality import body_clip_quality

    a, b = generate_walk_clips(3), generate_walk_clips(2)
    assert [c.name for c in a] == ["walk_goal_000", "walk_goal_001", "walk_goal_002"]
    for x, y in zip(a[:2], b, strict=True):
        np.testing.assert_array_equal(x.root_pos, y.root_pos)
    for clip in a:
        q = body_clip_quality(clip)
        assert q["limit_violations"] == 0 and q["penetration_max_m"] < 1e-6
        assert q["skating_share"] < 0.05
        assert "walk_clips" in clip.source


def test_walk_plan_segments_go_where_the_pelvis_goes():
    from hoi_envs.motion.rig import BodyRig

    plan, segments = walk_plan(BodyRig(), np.random.default_rng(WALK_SEED))
    assert 1 <= len(segments) <= 3
    for seg in segments:
        k = int(np.searchsorted(plan.times, seg.t_end))
        # Within the gait's sway of the segment's target once it arrives.
        assert np.linalg.norm(plan.pelvis[k, :2] - seg.target) < 0.06


# ------------------------------------------------------------------ reward and features
def test_tracking_reward_perfect_is_the_sum_of_weights_and_decreases():
    cfg = TrackingRewardConfig()
    z = np.zeros(57), np.zeros(57), np.zeros((9, 3)), np.zeros(3), np.zeros(3)
    total, terms = tracking_reward(*z, cfg)
    assert set(terms) == set(TRACKING_REWARD_KEYS)
    assert total == pytest.approx(cfg.w_pose + cfg.w_vel + cfg.w_key + cfg.w_root + cfg.w_root_vel)
    assert total == pytest.approx(1.0)
    worse, _ = tracking_reward(z[0] + 0.1, *z[1:], cfg)
    assert worse < total
    # Analytic: the pose term of a 0.1 rad error on every hinge.
    _, t = tracking_reward(np.full(57, 0.1), *z[1:], cfg)
    assert t["reward_pose"] == pytest.approx(cfg.w_pose * np.exp(-cfg.k_pose * 57 * 0.01))
    with pytest.raises(ValueError, match="scales > 0"):
        TrackingRewardConfig(k_pose=0.0)


def test_tracking_features_vanish_when_the_state_is_its_reference():
    rng = np.random.default_rng(0)
    J, K = len(TRACK_HORIZON), len(TRACK_KEY_BODIES)
    root, hinges = rng.normal(size=3), rng.normal(size=57)
    yaw = 0.7
    H = np.array([[np.cos(yaw), -np.sin(yaw), 0], [np.sin(yaw), np.cos(yaw), 0], [0, 0, 1]])
    key_rel = rng.normal(size=(K, 3))
    fwd = np.tile(-H[:, 1], (J, 1))
    f = tracking_features(root, H, hinges, key_rel, np.tile(root, (J, 1)), fwd,
                          np.tile(key_rel, (J, 1, 1)), hinges, np.zeros(3))  # fmt: skip
    assert f.shape == (tracking_features_size(57),) == (156,)
    per = 5 + 3 * K
    for j in range(J):
        block = f[j * per : (j + 1) * per]
        np.testing.assert_allclose(block[:3], 0, atol=1e-12)  # root offset
        np.testing.assert_allclose(block[3:5], [0, -1], atol=1e-12)  # facing its own forward
        np.testing.assert_allclose(block[5:], 0, atol=1e-12)
    np.testing.assert_allclose(f[J * per :], 0, atol=1e-12)


# ------------------------------------------------------------------ the env
@pytest.fixture(scope="module")
def env():
    e = gym.make("hoi_envs:BodyTracking-v0").unwrapped
    e.reset(seed=0)
    yield e
    e.close()


def test_reset_state_is_its_reference_frame(env):
    env.set_reference_frame(10)
    snap = env._snapshot()
    assert snap.error_m == pytest.approx(0.0, abs=1e-9)
    assert env.reference_index == 10
    np.testing.assert_allclose(env.data.qpos, env.reference.qpos[10])
    assert env.observation_space.shape == (325 + 156,)


def test_zero_action_commands_the_next_reference_pose(env):
    env.set_reference_frame(20)
    lo, hi = env.model.actuator_ctrlrange.T
    nxt = env.reference.hinges[21]
    np.testing.assert_allclose(env.pd_targets(np.zeros(57)), np.clip(nxt, lo, hi))
    a = np.linspace(-1, 1, 57)
    expected = np.clip(nxt + a * env.residual_scale * 0.5 * (hi - lo), lo, hi)
    np.testing.assert_allclose(env.pd_targets(a), expected)


def test_episode_truncates_at_the_clip_end_and_terminates_off_track(env):
    ref = env.reference
    last = int(ref.clip_end[0])
    env.set_reference_frame(last - 1)
    _, reward, terminated, truncated, info = env.step(np.zeros(57))
    assert truncated and not terminated
    assert info["reference_frame"] == last
    assert 0 < reward <= 1
    env.set_reference_frame(5)
    env.data.qpos[0] += 1.0  # the whole body 1 m off its reference
    _, _, terminated, _, info = env.step(np.zeros(57))
    assert terminated and info["tracking_error_m"] > env.termination_distance


def test_bad_arguments_name_what_is_valid():
    from hoi_envs.envs.body_tracking import BodyTrackingEnv

    with pytest.raises(ValueError, match="hand clips"):
        BodyTrackingEnv(clips=("hand",))
    with pytest.raises(ValueError, match="neither a body clip group"):
        BodyTrackingEnv(clips=("no_such_clip",))
    with pytest.raises(ValueError, match="action_mode"):
        BodyTrackingEnv(action_mode="teacher")
    with pytest.raises(ValueError, match="residual_scale"):
        BodyTrackingEnv(residual_scale=0.0)
    with pytest.raises(ValueError, match="hand clip"):
        BodyTrackingEnv(clips=("hand_synergy_00",))


def test_walk_group_count_variable(monkeypatch):
    from hoi_envs.motion import library

    monkeypatch.setenv(library.WALK_CLIPS_ENV_VAR, "0")
    with pytest.raises(ValueError, match="HOI_WALK_CLIPS"):
        library.walk_clip_count()
    monkeypatch.setenv(library.WALK_CLIPS_ENV_VAR, "3")
    assert library.walk_clip_count() == 3
    monkeypatch.delenv(library.WALK_CLIPS_ENV_VAR)
    assert library.walk_clip_count() == 160


def test_own_clip_files_are_tracked_at_the_policy_rate(tmp_path):
    from hoi_envs.envs.body_tracking import tracking_clips
    from hoi_envs.motion.clip import resample, save_npz
    from hoi_envs.motion.library import load_clip

    clip = resample(load_clip("body_walk_00"), 60.0)  # a user's 60 fps import
    path = tmp_path / "my_walk.npz"
    save_npz(clip, path)
    (got,) = tracking_clips([str(path)])
    assert got.fps == 30.0 and got.n_frames == pytest.approx(clip.n_frames / 2, abs=1)
    names = [c.name for c in tracking_clips(["walk"])]
    assert names == sorted(names)  # the stored index's order, the same in every process
    assert {n for n in names if "deepmimic" in n} == {
        "walk_deepmimic_forward", "walk_deepmimic_turn_left0", "walk_deepmimic_turn_left1",
        "walk_deepmimic_turn_right0", "walk_deepmimic_turn_right1",
    }  # fmt: skip
    with pytest.raises(ValueError, match=r"nor a clip \.npz file"):
        tracking_clips(["walk_nowhere"])


def test_clips_the_body_cannot_follow_are_named_and_left_out(env):
    import dataclasses

    from hoi_envs.envs.tracking_reference import ReferenceBank, reference_problem
    from hoi_envs.motion.library import load_clip

    ok = np.full((20, 2), 0.08), np.zeros((20, 3))
    assert reference_problem("a", 0.0, *ok, 30.0) is None
    assert "outside its joint range" in reference_problem("a", 0.3, *ok, 30.0)
    flying = np.full((20, 2), 0.5)
    assert "the root flies" in reference_problem("a", 0.0, flying, ok[1], 30.0)
    fast = np.column_stack([np.arange(20) * 0.2, np.zeros(20), np.zeros(20)])  # 6 m/s
    assert "6.0 m/s" in reference_problem("a", 0.0, ok[0], fast, 30.0)
    idle = load_clip("body_idle_00")
    up = idle.root_pos + np.array([0.0, 0.0, 1.0])
    lifted = dataclasses.replace(idle, name="lifted", root_pos=up)
    with pytest.warns(UserWarning, match="lifted: the root flies"):
        bank = ReferenceBank.build(env.model, [idle, lifted], env.actuator_qpos_index,
                                   ("head",))  # fmt: skip
    assert bank.names == ("body_idle_00",) and bank.rejected[0][0] == "lifted"
    with pytest.warns(UserWarning), pytest.raises(ValueError, match="no reference clip"):
        ReferenceBank.build(env.model, [lifted], env.actuator_qpos_index, ("head",))


def test_goal_frames_are_where_a_walk_stops():
    from hoi_envs.envs.tracking_reference import goal_frames

    # 1 s standing, 2 s walking at 0.75 m/s, 2 s standing (30 Hz).
    x = np.concatenate([np.zeros(30), np.linspace(0, 1.5, 60), np.full(60, 1.5)])
    goal = goal_frames(np.column_stack([x, np.zeros_like(x)]), 30.0)
    stop = goal[0]
    assert 85 <= stop <= 95  # the walk's end (the speed filter spans 0.3 s)
    assert np.all(goal[:80] == stop)  # standing before and walking: the same place of rest
    assert goal[-1] == len(x) - 1 and goal[120] == len(x) - 1  # no walk follows: the end


def test_walk_demo_source_holds_the_walks():
    from hoi_envs.motion.demo import body_walk_demo_source

    src = body_walk_demo_source("body", 1)
    assert sum(n.startswith("walk_") for n in src.names) == 4 + 5  # HOI_WALK_CLIPS=4
    assert src.sample(3, np.random.default_rng(0)).shape == (3, 2 * src.feat_dim)
    with pytest.raises(ValueError, match="serves the body prior"):
        body_walk_demo_source("hand", 1)
