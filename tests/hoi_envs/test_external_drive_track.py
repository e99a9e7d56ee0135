"""``BodyPrior-v0``'s external drive in ``wrist_target`` mode: a closed-loop reach."""

from __future__ import annotations

import gymnasium as gym
import mujoco
import numpy as np
import pytest

from hoi_envs.envs.external_drive import (
    DEFAULT_TRACK_SPINE_WEIGHT,
    DRIVE_MODES,
    ExternalDrive,
    track_targets,
)

BODY = "hoi_envs:BodyPrior-v0"
KW = {"init_qpos": "library", "pd_reference": "standing"}
TRACK = {"share": 1.0, "mode": "wrist_target"}


def _env(**drive):
    return gym.make(BODY, **KW, external_drive={**TRACK, **drive}).unwrapped


def test_track_step_analytic():
    n = 3
    q, hold = np.array([0.1, -0.2, 0.3]), np.zeros(n)
    lo, hi = -np.ones(n), np.ones(n)
    err = np.array([0.01, -0.02, 0.03])
    # identity Jacobian, no damping worth the name: the step is gain * error
    out = track_targets(q, np.eye(n), err, np.ones(n), hold, lo, hi, 0.5, 1e-9, 1.0)
    np.testing.assert_allclose(out, q + 0.5 * err, atol=1e-9)
    # a zero weight keeps that hinge still; the others still solve their part
    w = np.array([1.0, 0.0, 1.0])
    out = track_targets(q, np.eye(n), err, w, hold, lo, hi, 1.0, 1e-9, 1.0)
    np.testing.assert_allclose(out, q + np.array([0.01, 0.0, 0.03]), atol=1e-6)
    # steps are clipped per hinge, the hold added, the result clipped to the ranges
    out = track_targets(q, np.eye(n), 10 * np.ones(n), np.ones(n), np.full(n, 0.05), lo,
                        np.array([1.0, 1.0, 0.4]), 1.0, 1e-9, 0.2)  # fmt: skip
    np.testing.assert_allclose(out, [0.35, 0.05, 0.4])


def test_damping_shrinks_the_step():
    q, z = np.zeros(2), np.zeros(2)
    jac = np.array([[1.0, 0.0], [0.0, 1.0], [0.0, 0.0]])
    err = np.array([0.1, 0.1, 0.0])
    loose = track_targets(q, jac, err, np.ones(2), z, -np.ones(2), np.ones(2), 1.0, 1e-6, 1.0)
    tight = track_targets(q, jac, err, np.ones(2), z, -np.ones(2), np.ones(2), 1.0, 0.1, 1.0)
    np.testing.assert_allclose(loose, [0.1, 0.1], atol=1e-6)
    np.testing.assert_allclose(tight, [0.1 / 1.01] * 2, rtol=1e-9)


def test_driven_targets_are_the_reach_of_the_state_whatever_the_action():
    env = _env()
    env.reset(seed=0)
    assert env.external_driven and env.external_drive.mode == "wrist_target"
    m, d = env.model, env.data
    ext = env.external_actuators
    dofs = m.jnt_dofadr[m.actuator_trnid[ext, 0]]
    hand = m.body("right_wrist").id
    jac = np.zeros((3, m.nv))
    mujoco.mj_jacBody(m, d, jac, None, hand)
    names = [env.actuator_names[i] for i in ext]
    w = np.array([DEFAULT_TRACK_SPINE_WEIGHT if n.startswith("spine") else 1.0 for n in names])
    lo, hi = m.actuator_ctrlrange[ext].T
    want = track_targets(d.qpos[m.jnt_qposadr[m.actuator_trnid[ext, 0]]], jac[:, dofs],
                         env.wrist_target - d.xpos[hand], w,
                         d.qfrc_bias[dofs] / m.actuator_gainprm[ext, 0], lo, hi)  # fmt: skip
    for a in (np.zeros(m.nu), np.ones(m.nu), -np.ones(m.nu)):
        np.testing.assert_array_equal(env.pd_targets(a)[ext], want)
    np.testing.assert_array_equal(env.external_targets, want)
    others = np.setdiff1d(np.arange(m.nu), ext)
    assert not np.allclose(env.pd_targets(np.ones(m.nu))[others],
                           env.pd_targets(np.zeros(m.nu))[others])  # fmt: skip


def test_the_reach_brings_the_wrist_to_its_target():
    env = _env(track_spine_weight=0.0)
    start, end = [], []
    for seed in range(4):
        env.reset(seed=seed)
        hand = env.model.body("right_wrist").id
        target = env.wrist_target.copy()
        start.append(np.linalg.norm(target - env.data.xpos[hand]))
        for _ in range(20):  # 0.67 s, inside the first target window (>= 2 s)
            env.step(np.zeros(env.action_space.shape))
        assert np.array_equal(env.wrist_target, target)
        end.append(np.linalg.norm(target - env.data.xpos[hand]))
    assert np.sum(end) < 0.7 * np.sum(start), (start, end)


def test_the_spine_is_still_at_weight_zero_and_moves_above():
    moved = {}
    for w in (0.0, 0.5):
        env = _env(track_spine_weight=w)
        env.reset(seed=1)
        m, ext = env.model, env.external_actuators
        spine = [i for i, k in enumerate(ext) if env.actuator_names[k].startswith("spine")]
        joints = m.actuator_trnid[ext, 0]
        target = env.pd_targets(np.zeros(env.action_space.shape))[ext]
        q = env.data.qpos[m.jnt_qposadr[joints]]
        bias = env.data.qfrc_bias[m.jnt_dofadr[joints]] / m.actuator_gainprm[ext, 0]
        moved[w] = np.abs(target - q - bias)[spine].max()
    assert moved[0.0] < 1e-12 < moved[0.5]


def test_pose_mode_is_the_default_and_tracking_draws_no_random_numbers():
    assert ExternalDrive().mode == "poses" == DRIVE_MODES[0]
    env = _env()
    env.reset(seed=3)
    state = env.np_random.bit_generator.state
    for _ in range(5):  # inside the first target window: no target draws either
        env.step(np.zeros(env.action_space.shape))
    assert env.np_random.bit_generator.state == state


@pytest.mark.parametrize(
    ("value", "message"),
    [
        ({"mode": "joints"}, "mode must be one of ['poses', 'wrist_target'], got 'joints'"),
        ({"track_gain": 0}, "track_gain must be a number > 0, got 0"),
        ({"track_damping": "x"}, "track_damping must be a number > 0, got 'x'"),
        ({"track_max_step": float("inf")}, "track_max_step must be a number > 0, got inf"),
        ({"track_spine_weight": 2}, "track_spine_weight must lie in [0, 1], got 2"),
    ],
)
def test_bad_track_values_raise_clear_errors(value, message):
    with pytest.raises(ValueError, match=message.replace("(", r"\(").replace(")", r"\)")
                       .replace("[", r"\[").replace("]", r"\]")):  # fmt: skip
        _env(**value)


@pytest.mark.parametrize("drive", [TRACK, {"share": 1.0}])
def test_driven_action_commands_the_drive(drive):
    env = gym.make(BODY, **KW, external_drive=drive).unwrapped
    env.reset(seed=2)
    ext = env.external_actuators
    a = np.random.default_rng(0).uniform(-1, 1, env.action_space.shape)
    out = env.driven_action(a)
    others = np.setdiff1d(np.arange(env.model.nu), ext)
    np.testing.assert_array_equal(out[others], a[others])
    assert np.all(np.abs(out) <= 1.0)
    # where the drive's target lies within the residual's reach, the action commands it
    undriven = gym.make(BODY, **KW).unwrapped
    undriven.reset(seed=2)
    want = env.pd_targets(a)[ext]
    got = undriven.pd_targets(out)[ext]
    inside = np.abs(out[ext]) < 1.0
    assert inside.sum() >= len(ext) // 2
    np.testing.assert_allclose(got[inside], want[inside], atol=1e-12)
    poses_off = gym.make(BODY, **KW, external_drive={"share": 0.0}).unwrapped
    poses_off.reset(seed=2)
    assert poses_off.driven_action(a) is None
    if drive.get("mode") == "wrist_target":
        # the reach's targets depend on the state alone: an undriven episode gets them too
        off = _env(share=0.0)
        off.reset(seed=2)
        assert not off.external_driven
        env.reset(seed=2)
        np.testing.assert_array_equal(off.driven_action(a), env.driven_action(a))


def test_reported_actions_label_every_state_without_changing_the_episode():
    labelled = _env(share=0.0, report_actions=True)
    plain = gym.make(BODY, **KW).unwrapped
    obs, info = labelled.reset(seed=4)
    obs0, _ = plain.reset(seed=4)
    np.testing.assert_array_equal(obs, obs0)
    ext = labelled.external_actuators
    others = np.setdiff1d(np.arange(labelled.model.nu), ext)
    rng = np.random.default_rng(0)
    for _ in range(40):
        label = info["drive_action"]
        assert label.shape == (labelled.model.nu,) and np.isnan(label[others]).all()
        # The label is what the reach commands from this state for the targets ahead.
        np.testing.assert_array_equal(label[ext], labelled.driven_action(label)[ext])
        assert np.all(np.abs(label[ext]) <= 1.0)
        a = rng.uniform(-1, 1, labelled.action_space.shape)
        obs, _, term, _, info = labelled.step(a)
        obs0, _, term0, _, _ = plain.step(a)
        np.testing.assert_array_equal(obs, obs0)
        assert term == term0
        if term:
            break


def test_reported_actions_change_with_the_wrist_target():
    env = _env(share=0.0, report_actions=True)
    env.reset(seed=1)
    ext = env.external_actuators
    first = env.drive_labels()[ext]
    env.set_targets(env.root_target, env.wrist_target + np.array([0.0, 0.0, 0.2]))
    assert not np.allclose(env.drive_labels()[ext], first)


def test_reported_actions_need_the_reach():
    with pytest.raises(ValueError, match="report_actions needs mode 'wrist_target'"):
        gym.make(BODY, **KW, external_drive={"report_actions": True})
    with pytest.raises(ValueError, match="report_actions must be true/false, got 'yes'"):
        _env(report_actions="yes")
    poses = gym.make(BODY, **KW, external_drive={"share": 0.5}).unwrapped
    with pytest.raises(ValueError, match="drive_labels needs external_drive mode"):
        poses.drive_labels()
