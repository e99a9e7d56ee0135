"""``BodyPrior-v0``'s external drive: the trunk and right arm follow a script from outside."""

from __future__ import annotations

import gymnasium as gym
import numpy as np
import pytest

from hoi_envs.envs.base import HumanoidEnv
from hoi_envs.envs.external_drive import (
    EXTERNAL_JOINTS,
    GRAVITY,
    ExternalDrive,
    ScriptedPoses,
    min_jerk,
)

BODY = "hoi_envs:BodyPrior-v0"
KW = {"init_qpos": "library", "pd_reference": "standing"}


def _env(**kwargs):
    return gym.make(BODY, **{**KW, **kwargs}).unwrapped


def _rollout(env, seed: int, steps: int = 60) -> list[bytes]:
    """Observation, reward and disc_obs bytes of a seeded random-action rollout."""
    rng = np.random.default_rng(seed)
    obs, info = env.reset(seed=seed)
    out = [obs.tobytes(), info["disc_obs"].tobytes()]
    for _ in range(steps):
        obs, r, term, _, info = env.step(rng.uniform(-0.5, 0.5, env.action_space.shape))
        out += [obs.tobytes(), np.float64(r).tobytes(), info["disc_obs"].tobytes()]
        if term:
            break
    return out


def test_off_changes_nothing_bitwise():
    plain = _env()
    off = _env(external_drive={"share": 0.0, "amplitude": 1.0, "load_kg": (1.0, 2.0)})
    for seed in (0, 1):
        assert _rollout(off, seed) == _rollout(plain, seed)
        assert not off.external_driven and off.external_targets is None
        # no extra random draws: the generators are in the same state after the episode
        assert off.np_random.random() == plain.np_random.random()
    assert not off.data.xfrc_applied.any()


def test_off_targets_are_the_base_pd_targets():
    env = _env()
    env.reset(seed=0)
    assert len(env.finger_actuators) == 0  # the body variant: every hinge a body residual
    a = np.random.default_rng(0).uniform(-1, 1, env.action_space.shape)
    lo, hi = env.model.actuator_ctrlrange.T
    np.testing.assert_allclose(
        env.pd_targets(a), np.clip(env.pd_offset + env.half_range * a, lo, hi), rtol=0, atol=1e-12
    )


def test_driven_hinges_are_the_spine_and_right_arm():
    env = _env(external_drive={"share": 1.0})
    names = [env.actuator_names[i] for i in env.external_actuators]
    assert len(names) == 18  # spine1-3, right collar, shoulder, elbow; the wrist is rigid
    assert {n[:-2] for n in names} == set(EXTERNAL_JOINTS) - {"right_wrist"}


def _driven_run(env, seed: int, actions: np.ndarray) -> np.ndarray:
    """The driven hinges' PD targets of each step (asserted to follow the script)."""
    env.reset(seed=seed)
    ext = env.external_actuators
    start = env.data.qpos[env.actuator_qpos_index[ext]].copy()
    np.testing.assert_array_equal(env.external_targets, start)  # no jump at the start
    seen = []
    for a in actions:
        expected = env.external_targets
        env.step(a)
        np.testing.assert_array_equal(env.data.ctrl[ext], expected)
        seen.append(expected)
    return np.array(seen)


def test_driven_targets_follow_the_script_whatever_the_action():
    env = _env(external_drive={"share": 1.0})
    assert env.external_drive.share == 1.0
    steps, nu = 90, env.model.nu
    rng = np.random.default_rng(3)
    runs = [_driven_run(env, 5, a) for a in (np.zeros((steps, nu)), np.ones((steps, nu)),
                                               rng.uniform(-1, 1, (steps, nu)))]  # fmt: skip
    for run in runs[1:]:
        np.testing.assert_array_equal(run, runs[0])
    ext = env.external_actuators
    lo, hi = env.model.actuator_ctrlrange[ext].T
    assert np.all(runs[0] >= lo) and np.all(runs[0] <= hi)
    # it moves, smoothly: a minimum-jerk move peaks at 1.875 x its span / its duration
    step = np.abs(np.diff(runs[0], axis=0))
    assert step.max() > 1e-3
    assert np.all(step <= 1.875 * (hi - lo) / (env.external_drive.move_s[0] * 30) + 1e-12)
    # the other hinges follow the action as without the drive
    env.reset(seed=5)
    a = rng.uniform(-1, 1, nu)
    other = np.setdiff1d(np.arange(nu), ext)
    np.testing.assert_array_equal(env.pd_targets(a)[other],
                                  HumanoidEnv.pd_targets(env, a)[other])  # fmt: skip


def test_driven_poses_stay_in_the_shrunk_ranges():
    env = _env(external_drive={"share": 1.0, "amplitude": 0.5, "spine_amplitude": 0.0})
    ext = env.external_actuators
    spine = np.array([env.actuator_names[i].startswith("spine") for i in ext])
    env.reset(seed=2)
    start = env.external_targets
    rest = env.standing_hinges[ext]
    lo, hi = env.model.actuator_ctrlrange[ext].T
    targets = []
    for _ in range(150):
        env.step(np.zeros(env.model.nu))
        targets.append(env.external_targets)
    targets = np.array(targets)
    # the spine stays between its start and the standing pose; the arm within the ranges
    # halfway between standing and the limits (or between start and those)
    lo_s = np.minimum(start, rest + 0.5 * (lo - rest)) - 1e-12
    hi_s = np.maximum(start, rest + 0.5 * (hi - rest)) + 1e-12
    assert np.all(targets[:, ~spine] >= lo_s[~spine]) and np.all(targets[:, ~spine] <= hi_s[~spine])
    s_lo, s_hi = np.minimum(start, rest)[spine], np.maximum(start, rest)[spine]
    assert np.all(targets[:, spine] >= s_lo - 1e-12) and np.all(targets[:, spine] <= s_hi + 1e-12)
    np.testing.assert_allclose(targets[-1][spine], rest[spine], atol=1e-12)


def test_share_is_respected_over_many_resets():
    env = _env(external_drive={"share": 0.3})
    n = 400
    driven = []
    for seed in range(n):
        env.reset(seed=seed)
        driven.append(env.external_driven)
    p = np.mean(driven)
    assert abs(p - 0.3) < 4 * np.sqrt(0.3 * 0.7 / n), p


def test_load_pulls_the_hand_down_in_driven_episodes_only():
    env = _env(external_drive={"share": 0.5, "load_kg": (0.5, 0.5)})
    hand = env.model.body("right_wrist").id
    seen = set()
    for seed in range(12):
        env.reset(seed=seed)
        f = env.data.xfrc_applied[hand]
        if env.external_driven:
            assert env.external_load_kg == 0.5
            np.testing.assert_array_equal(f, [0, 0, -0.5 * GRAVITY, 0, 0, 0])
            env.step(np.zeros(env.model.nu))
            assert env.data.xfrc_applied[hand, 2] == -0.5 * GRAVITY  # held all episode
        else:
            assert env.external_load_kg == 0.0 and not f.any()
        seen.add(env.external_driven)
    assert seen == {True, False}


@pytest.mark.parametrize(
    ("value", "message"),
    [
        ({"share": -0.1}, "share must lie in [0, 1], got -0.1"),
        ({"share": 1.5}, "share must lie in [0, 1], got 1.5"),
        ({"amplitude": 2.0}, "amplitude must lie in [0, 1], got 2.0"),
        ({"spine_amplitude": -1}, "spine_amplitude must lie in [0, 1], got -1"),
        ({"move_s": (0.0, 1.0)}, "move_s must be > 0 s"),
        ({"move_s": (2.0, 1.0)}, "move_s must be a (min, max) pair with 0.0 <= min <= max"),
        ({"hold_s": (-1.0, 0.0)}, "hold_s must be a (min, max) pair"),
        ({"hold_s": 1.0}, "hold_s must be a (min, max) pair of numbers, got 1.0"),
        ({"load_kg": (0.0, float("nan"))}, "load_kg must be a (min, max) pair"),
        ({"shares": 0.5}, "unknown external_drive field(s) ['shares']"),
    ],
)
def test_bad_values_raise_clear_errors(value, message):
    with pytest.raises(ValueError, match=message.replace("(", r"\(").replace(")", r"\)")
                       .replace("[", r"\[").replace("]", r"\]")):  # fmt: skip
        _env(external_drive=value)


def test_bad_types_raise_clear_errors():
    message = "external_drive must be None, an instance of ExternalDrive or a mapping of its fields"
    with pytest.raises(ValueError, match=message + ", got float"):
        _env(external_drive=0.5)
    drive = ExternalDrive(share=0.5)
    assert _env(external_drive=drive).external_drive is drive
    assert _env(external_drive=None).external_drive.share == 0


def test_min_jerk_profile():
    u = np.linspace(0, 1, 101)
    s = min_jerk(u)
    assert s[0] == 0.0 and s[-1] == 1.0 and np.all(np.diff(s) >= 0)
    assert min_jerk(-1.0) == 0.0 and min_jerk(2.0) == 1.0
    assert abs(min_jerk(0.01) - min_jerk(0.0)) < 1e-5  # starts at rest
    assert min_jerk(0.5) == pytest.approx(0.5)


def test_scripted_poses_check_their_arrays():
    drive = ExternalDrive()
    with pytest.raises(ValueError, match="equal-shaped"):
        ScriptedPoses(np.zeros(2), np.ones(3), np.zeros(2), np.ones(2), drive, 1 / 30)
    with pytest.raises(ValueError, match="amplitude must lie in"):
        ScriptedPoses(np.zeros(2), np.ones(2), np.zeros(2), np.full(2, 2.0), drive, 1 / 30)
    with pytest.raises(ValueError, match="dt must be > 0 s, got 0"):
        ScriptedPoses(np.zeros(2), np.ones(2), np.zeros(2), np.ones(2), drive, 0)


# --------------------------------------------------------------- per-axis spine, reach poses
REACH = {"right_collar_x": -0.22, "right_collar_z": 0.29, "right_shoulder_z": 1.31}


def _script(env, n: int = 3000, seed: int = 0) -> tuple[np.ndarray, list[str]]:
    """``n`` pose draws of ``env``'s script and the driven hinges' names."""
    rng = np.random.default_rng(seed)
    names = [env.actuator_names[i] for i in env.external_actuators]
    return np.array([env.external_script.sample_pose(rng) for _ in range(n)]), names


def test_new_options_at_their_defaults_change_nothing_bitwise():
    drive = ExternalDrive(share=1.0)
    assert drive.spine_axis_amplitude is None and drive.reach_share == 0.0
    assert drive.reach_pose == () and drive.spine_amplitudes() == (0.2, 0.2, 0.2)
    plain = _env(external_drive={"share": 1.0})
    same = _env(external_drive={"share": 1.0, "spine_axis_amplitude": (0.2, 0.2, 0.2),
                                "reach_pose": REACH, "reach_share": 0.0})  # fmt: skip
    for seed in (0, 1):
        assert _rollout(same, seed) == _rollout(plain, seed)
        assert same.np_random.random() == plain.np_random.random()


def test_spine_axis_amplitude_sets_each_axis_range():
    env = _env(external_drive={"share": 1.0, "amplitude": 0.0,
                               "spine_axis_amplitude": (0.0, 0.5, 1.0)})  # fmt: skip
    poses, names = _script(env)
    ext = env.external_actuators
    (lo, hi), rest = env.model.actuator_ctrlrange[ext].T, env.standing_hinges[ext]
    for k, name in enumerate(names):
        scale = {"x": 0.0, "y": 0.5, "z": 1.0}[name[-1]] if name.startswith("spine") else 0.0
        a, b = rest[k] + scale * (lo[k] - rest[k]), rest[k] + scale * (hi[k] - rest[k])
        assert poses[:, k].min() >= a - 1e-12 and poses[:, k].max() <= b + 1e-12, name
        if scale > 0:  # the draws cover the range: within 2 % of both ends
            assert poses[:, k].min() < a + 0.02 * (b - a) and poses[:, k].max() > b - 0.02 * (b - a)
    twist = [k for k, n in enumerate(names) if n.startswith("spine") and n.endswith("_z")]
    np.testing.assert_allclose(np.abs(poses[:, twist]).max(0), 0.4, atol=0.01)  # +-0.4 rad


def test_reach_draws_lie_around_the_reach_pose():
    spread = 0.25
    env = _env(external_drive={"share": 1.0, "amplitude": 1.0, "reach_share": 1.0,
                               "reach_pose": REACH, "reach_spread": spread})  # fmt: skip
    poses, names = _script(env)
    ext = env.external_actuators
    lo, hi = env.model.actuator_ctrlrange[ext].T
    for name, reach in REACH.items():
        k = names.index(name)
        a, b = reach + spread * (lo[k] - reach), reach + spread * (hi[k] - reach)
        assert a - 1e-12 <= poses[:, k].min() < a + 0.02 * (b - a), name
        assert b - 0.02 * (b - a) < poses[:, k].max() <= b + 1e-12, name
    other = names.index("right_elbow_y")  # not in the reach pose: the full range
    assert poses[:, other].min() < lo[other] + 0.05 and poses[:, other].max() > hi[other] - 0.05


def test_reach_share_is_the_share_of_reach_draws():
    drive = {"share": 1.0, "amplitude": 1.0, "reach_share": 0.3, "reach_spread": 0.0,
             "reach_pose": {"right_collar_x": -0.3}}  # fmt: skip
    env = _env(external_drive=drive)
    poses, names = _script(env, n=2000)
    at_reach = np.mean(poses[:, names.index("right_collar_x")] == -0.3)
    assert abs(at_reach - 0.3) < 4 * np.sqrt(0.3 * 0.7 / 2000), at_reach


@pytest.mark.parametrize(
    ("value", "message"),
    [
        ({"spine_axis_amplitude": (0.1, 0.2)}, "spine_axis_amplitude must be None or 3 numbers"),
        ({"spine_axis_amplitude": 0.5}, "spine_axis_amplitude must be None or 3 numbers"),
        ({"spine_axis_amplitude": (0.1, 0.2, 1.5)}, "spine_axis_amplitude[2] must lie in [0, 1]"),
        ({"spine_axis_amplitude": (0.1, "a", 0.1)}, "spine_axis_amplitude[1] must be a number"),
        ({"reach_share": 1.5, "reach_pose": REACH}, "reach_share must lie in [0, 1], got 1.5"),
        ({"reach_spread": -0.5}, "reach_spread must lie in [0, 1], got -0.5"),
        ({"reach_share": 0.5}, "reach_share 0.5 needs a reach_pose"),
        ({"reach_pose": 3.0}, "reach_pose must map hinge names to angles"),
        ({"reach_pose": {"right_knee_x": 0.1}}, "names unknown hinge(s) ['right_knee_x']"),
        ({"reach_pose": {"right_collar_x": "far"}}, "['right_collar_x'] must be a finite"),
        ({"reach_pose": {"right_collar_x": -0.5}}, "['right_collar_x'] = -0.5 lies outside"),
        ({"reach_pose": {"right_wrist_x": 0.1}}, "names 'right_wrist_x', not a driven"),
    ],
)
def test_bad_new_values_raise_clear_errors(value, message):
    with pytest.raises(ValueError, match=message.replace("(", r"\(").replace(")", r"\)")
                       .replace("[", r"\[").replace("]", r"\]")):  # fmt: skip
        _env(external_drive=value)


def test_reach_pose_is_stored_as_sorted_pairs():
    drive = ExternalDrive(reach_pose={"right_elbow_y": 1, "right_collar_x": -0.2})
    assert drive.reach_pose == (("right_collar_x", -0.2), ("right_elbow_y", 1.0))
    assert ExternalDrive(reach_pose=drive.reach_pose) == drive
    assert hash(drive) == hash(ExternalDrive(reach_pose=dict(drive.reach_pose)))
    with pytest.raises(ValueError, match=r"reach_share 0\.5 needs a reach pose, got None"):
        ScriptedPoses(np.zeros(2), np.ones(2), np.zeros(2), np.ones(2),
                      ExternalDrive(reach_share=0.5, reach_pose=REACH), 1 / 30)  # fmt: skip
    with pytest.raises(ValueError, match="reach must be shaped as lo"):
        ScriptedPoses(np.zeros(2), np.ones(2), np.zeros(2), np.ones(2), drive, 1 / 30,
                      reach=[2.0, np.nan])  # fmt: skip
