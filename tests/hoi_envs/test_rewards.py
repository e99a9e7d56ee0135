"""Reward terms: paper constants, hand-computed values, exact term sums, error paths."""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest

from hoi_envs.task import rewards as rw
from hoi_envs.task.rewards import BodyPriorRewardConfig, HOIRewardConfig
from hoi_envs.util.rotations import rot_x, rot_y, rot_z

M, G = 0.5, 9.81


def test_paper_constants_are_pinned():
    assert (rw.BETA_B, rw.BETA_H, rw.ALPHA_B, rw.ALPHA_H) == (0.2, 0.005, 2.0, 3.0)
    assert (rw.BETA_X, rw.BETA_THETA) == (0.01, 0.1)
    assert (rw.BETA_B_T, rw.BETA_H_T, rw.ALPHA_B_T, rw.ALPHA_H_T, rw.ALPHA_S) == (
        0.01,
        0.01,
        1.25,
        3.0,
        0.008,
    )
    assert rw.TARGET_REACHED_RADIUS == 0.12
    b = BodyPriorRewardConfig()
    assert (b.beta_b, b.beta_h, b.alpha_b, b.alpha_h, b.root_xy_only) == (
        0.2,
        0.005,
        2.0,
        3.0,
        True,
    )
    h = HOIRewardConfig()
    assert (h.beta_x, h.beta_theta, h.beta_b, h.beta_h) == (0.01, 0.1, 0.01, 0.01)
    assert (h.alpha_b, h.alpha_h, h.alpha_s, h.target_reached_radius) == (1.25, 3.0, 0.008, 0.12)
    with pytest.raises(dataclasses.FrozenInstanceError):
        h.beta_x = 1.0  # type: ignore[misc]


def body_reward(**kw):
    args = dict(
        root_pos=[0.0, 0.0, 0.9],
        wrist_pos=[0.3, -0.2, 1.1],
        root_target=[0.0, 0.0, 0.9],
        wrist_target=[0.3, -0.2, 1.1],
        wrist_linvel=[0.0, 0.0, 0.0],
    )
    args.update(kw)
    return rw.body_prior_task_reward(**args)


def test_body_prior_reward_hand_computed():
    total, terms = body_reward()
    assert total == pytest.approx(5.0)
    total, terms = body_reward(root_target=[0.2, 0.0, 0.9])
    assert terms["reward_root"] == pytest.approx(2.0 * np.exp(-0.04 / 0.2))
    assert terms["reward_wrist"] == pytest.approx(3.0)
    total, terms = body_reward(wrist_target=[0.3, -0.2, 1.2], wrist_linvel=[2.0, 0.0, 0.0])
    assert terms["reward_wrist"] == pytest.approx(3.0 * np.exp(-0.01 / 0.005))
    assert terms["reward_wrist_velocity"] == pytest.approx(-rw.W_WRIST_VEL * 4.0)
    assert total == sum(terms.values())
    assert set(terms) == {"reward_root", "reward_wrist", "reward_wrist_velocity"}


def test_body_prior_root_distance_is_horizontal_by_default():
    _, terms = body_reward(root_target=[0.0, 0.0, 0.5])
    assert terms["reward_root"] == pytest.approx(2.0)
    _, terms = body_reward(
        root_target=[0.0, 0.0, 0.5], config=BodyPriorRewardConfig(root_xy_only=False)
    )
    assert terms["reward_root"] == pytest.approx(2.0 * np.exp(-0.16 / 0.2))


def test_position_reward_mean_over_joints_wrist_included():
    x = np.zeros((21, 3))
    x_bar = x.copy()
    x_bar[:, 0] = 0.1
    assert rw.position_reward(x, x_bar) == pytest.approx(np.exp(-1.0))
    x_bar = x.copy()
    x_bar[0] = [0.0, 0.0, 0.2]  # only the wrist (j = 1) is off
    assert rw.position_reward(x, x_bar) == pytest.approx(np.exp(-0.04 / 21 / 0.01))
    assert rw.position_reward(x, x) == 1.0


def test_orientation_reward_geodesic():
    R = np.tile(rot_z(0.7), (16, 1, 1))
    assert rw.orientation_reward(R, R) == pytest.approx(1.0)
    assert rw.orientation_reward(R, R @ rot_x(0.1)) == pytest.approx(np.exp(-1.0))
    ref = R.copy()
    ref[5] = R[5] @ rot_y(0.8)
    assert rw.orientation_reward(R, ref) == pytest.approx(np.exp(-0.8 / 16 / 0.1))


def contacts(*idx):
    c = np.zeros(16)
    c[list(idx)] = 1.0
    return c


def test_contact_mask_reward():
    c_bar = contacts(0, 1, 2, 3)
    assert rw.contact_mask_reward(c_bar, contacts(0, 1, 5), contacts()) == pytest.approx(0.5)
    assert rw.contact_mask_reward(c_bar, contacts(0, 1, 5), contacts(1, 2)) == pytest.approx(0.75)
    assert rw.contact_mask_reward(c_bar, c_bar, c_bar) == pytest.approx(2.0)
    assert rw.contact_mask_reward(contacts(), c_bar, c_bar) == 0.0
    as_bool = rw.contact_mask_reward(c_bar > 0, contacts(0, 1, 5) > 0, contacts(1, 2) > 0)
    assert as_bool == pytest.approx(0.75)
    with pytest.raises(ValueError, match=r"prev_contacts must have shape \(\.\.\., 16\)"):
        rw.contact_mask_reward(c_bar > 0, c_bar > 0, np.zeros(15, dtype=bool))
    batch = rw.contact_mask_reward(np.stack([c_bar, contacts()]), c_bar, c_bar)
    np.testing.assert_allclose(batch, [2.0, 0.0])


def test_contact_force_reward():
    f = np.zeros(16)
    f[[0, 1]] = [1.0, 0.5 * M * G - 1.0]
    f[7] = 100.0  # not a target contact: ignored
    assert rw.contact_force_reward(f, contacts(0, 1), M) == pytest.approx(0.5)
    assert rw.contact_force_reward(10 * f, contacts(0, 1), M) == 1.0
    assert rw.contact_force_reward(f, contacts(0, 1), M, k=0.5) == pytest.approx(1.0)
    assert rw.contact_force_reward(f, contacts(), M) == 0.0


def test_table_contact_reward():
    assert rw.table_contact_reward(contacts(3), 0.0, M) == 1.0
    assert rw.table_contact_reward(contacts(3), 0.5 * M * G, M) == pytest.approx(0.5)
    assert rw.table_contact_reward(contacts(3), 3 * M * G, M) == 0.0
    assert rw.table_contact_reward(contacts(), 0.0, M) == 0.0


def test_wrist_jerk_of_a_cubic():
    dt = 1.0 / 30.0
    t = np.arange(4)[:, None] * dt
    x = np.hstack([t**3, 2 * t**2, -t])  # jerk (6, 0, 0)
    np.testing.assert_allclose(rw.wrist_jerk(x, dt), [6.0, 0.0, 0.0], atol=1e-6)
    np.testing.assert_allclose(rw.wrist_jerk(np.stack([x, x]), dt).shape, (2, 3))


def test_target_reached():
    assert rw.target_reached([0.11, 0, 1.0], [0, 0, 1.0])
    assert rw.target_reached([0.12, 0, 0], [0, 0, 0])
    assert not rw.target_reached([0.13, 0, 1.0], [0, 0, 1.0])
    assert not rw.target_reached([0.0, 0.0, 0.05], [0, 0, 0], radius=0.04)
    np.testing.assert_array_equal(
        rw.target_reached([[0.0, 0, 0], [0.2, 0, 0]], [0.0, 0, 0]), [True, False]
    )


def hoi_args(**kw):
    """A perfect grasp: the hand on its reference, object lifted, on the trajectory."""
    hand_rot = np.tile(rot_z(0.3), (16, 1, 1))
    joint = np.linspace(0.0, 0.2, 63).reshape(21, 3)
    c_bar = contacts(0, 1, 4, 7)
    f = 2.0 * c_bar
    args = dict(
        joint_pos=joint,
        ref_joint_pos=joint,
        hand_rot=hand_rot,
        ref_hand_rot=hand_rot,
        target_contacts=c_bar,
        contacts=c_bar,
        prev_contacts=c_bar,
        hand_forces=f,
        table_force=0.0,
        object_mass=M,
        root_pos=[0.0, 0.0, 0.9],
        wrist_pos=[0.3, -0.2, 1.1],
        root_target=[0.0, 0.0, 0.9],
        wrist_target=[0.3, -0.2, 1.1],
        n_success=5,
        object_linvel=[0.0, 0.0, 0.0],
        wrist_history=np.zeros((4, 3)),
        dt=1.0 / 30.0,
    )
    args.update(kw)
    return args


def test_hoi_task_reward_perfect_state_hand_computed():
    total, terms = rw.hoi_task_reward(**hoi_args())
    want = 1.0 + 1.0 + 2.0 + 1.0 + 1.0 + 1.25 + 3.0 + 0.008 * 5
    assert total == pytest.approx(want)
    assert total == sum(terms.values())
    assert all(k.startswith("reward_") for k in terms)
    assert terms["reward_jerk"] == 0.0 and terms["reward_object_velocity"] == 0.0


def test_hoi_trajectory_wrist_is_root_relative():
    # root and wrist both 10 cm off their targets in the same direction
    _, terms = rw.hoi_task_reward(**hoi_args(root_pos=[0.1, 0.0, 0.9], wrist_pos=[0.4, -0.2, 1.1]))
    assert terms["reward_trajectory_root"] == pytest.approx(1.25 * np.exp(-0.01 / 0.01))
    assert terms["reward_trajectory_wrist"] == pytest.approx(3.0)
    _, terms = rw.hoi_task_reward(**hoi_args(wrist_pos=[0.3, -0.1, 1.1]))
    assert terms["reward_trajectory_wrist"] == pytest.approx(3.0 * np.exp(-1.0))
    assert terms["reward_trajectory_root"] == pytest.approx(1.25)


def test_hoi_costs_hand_computed():
    dt = 1.0 / 30.0
    hist = np.zeros((4, 3))
    hist[3, 2] = 0.001  # a 1 mm step: jerk 0.001 / dt^3
    _, terms = rw.hoi_task_reward(**hoi_args(object_linvel=[0.0, 3.0, 0.0], wrist_history=hist))
    assert terms["reward_object_velocity"] == pytest.approx(-rw.W_OBJ_VEL * 9.0)
    assert terms["reward_jerk"] == pytest.approx(-rw.W_JERK * (0.001 / dt**3) ** 2)
    cfg = HOIRewardConfig(w_reg=2.0, w_xi=0.5)
    _, t2 = rw.hoi_task_reward(
        **hoi_args(object_linvel=[0.0, 3.0, 0.0], wrist_history=hist, config=cfg)
    )
    assert t2["reward_object_velocity"] == pytest.approx(2.0 * terms["reward_object_velocity"])
    assert t2["reward_trajectory_success"] == pytest.approx(0.5 * 0.008 * 5)


def test_hoi_terms_sum_exactly_random_and_batched(rng):
    args = hoi_args(
        joint_pos=rng.normal(scale=0.1, size=(2, 21, 3)),
        hand_rot=np.stack([np.tile(rot_x(0.2), (16, 1, 1)), np.tile(rot_y(-1.0), (16, 1, 1))]),
        contacts=np.stack([contacts(0, 3), contacts(1)]),
        hand_forces=rng.uniform(0, 3, size=(2, 16)),
        table_force=np.array([1.0, 4.0]),
        root_pos=rng.normal(size=(2, 3)),
        wrist_history=rng.normal(scale=0.01, size=(2, 4, 3)),
        n_success=np.array([0, 3]),
    )
    total, terms = rw.hoi_task_reward(**args)
    assert total.shape == (2,)
    np.testing.assert_array_equal(total, sum(terms.values()))
    single = {
        k: (v[1] if isinstance(v, np.ndarray) and v.ndim and v.shape[0] == 2 else v)
        for k, v in args.items()
    }
    total1, terms1 = rw.hoi_task_reward(**single)
    assert isinstance(total1, float)
    assert total1 == sum(terms1.values())
    assert total1 == pytest.approx(total[1])
    assert terms1["reward_jerk"] < 0.0 and terms1["reward_object_velocity"] == 0.0


@pytest.mark.parametrize(
    ("call", "msg"),
    [
        (
            lambda: rw.position_reward(np.zeros((21, 3)), np.zeros((16, 3))),
            r"joint_pos and ref_joint_pos must both have shape \(\.\.\., J, 3\)",
        ),
        (
            lambda: rw.orientation_reward(np.zeros((16, 3, 3)), np.zeros((16, 3))),
            r"must both have shape \(\.\.\., J, 3, 3\)",
        ),
        (
            lambda: rw.wrist_jerk(np.zeros((3, 3)), 0.1),
            r"wrist_history must have shape \(\.\.\., 4, 3\), got \(3, 3\)",
        ),
        (lambda: rw.wrist_jerk(np.zeros((4, 3)), 0.0), r"dt must be > 0"),
        (
            lambda: rw.contact_mask_reward(np.zeros(16), np.zeros(15), np.zeros(16)),
            r"contacts must have shape \(\.\.\., 16\), got \(15,\)",
        ),
        (
            lambda: rw.contact_force_reward(np.zeros(39), np.zeros(16), 1.0),
            r"hand_forces must have shape \(\.\.\., 16\)",
        ),
        (
            lambda: body_reward(wrist_linvel=[0.0, 1.0]),
            r"wrist_linvel must have shape \(\.\.\., 3\)",
        ),
        (
            lambda: rw.hoi_task_reward(**hoi_args(root_target=[0, 0])),
            r"root_target must have shape",
        ),
    ],
)
def test_errors_name_argument_and_shape(call, msg):
    with pytest.raises(ValueError, match=msg):
        call()


def test_body_prior_env_takes_reward_fields_from_a_mapping():
    from hoi_envs.envs.body_prior import BodyPriorEnv

    env = BodyPriorEnv(reward_config={"beta_h": 0.05})
    assert env.reward_config.beta_h == 0.05
    env.close()


def test_table_contact_reward_is_the_share_of_the_weight_off_the_table():
    w = M * rw.GRAVITY
    c = contacts(0, 1)
    assert rw.table_contact_reward(c, 0.0, M) == 1.0
    assert rw.table_contact_reward(c, w, M) == 0.0
    assert rw.table_contact_reward(c, 2.0 * w, M) == 0.0  # pressed into the table
    assert rw.table_contact_reward(c, 0.25 * w, M) == pytest.approx(0.75)
    assert rw.table_contact_reward(np.zeros(16, bool), 0.0, M) == 0.0  # falling, not held


TRAJECTORY_KEYS = ("reward_trajectory_root", "reward_trajectory_wrist",
                   "reward_trajectory_success")  # fmt: skip


def test_carried_gate_scales_only_the_trajectory_terms_while_the_object_is_free():
    gated = HOIRewardConfig(trajectory_gate="carried")
    w = M * rw.GRAVITY
    _, plain = rw.hoi_task_reward(**hoi_args(table_force=0.4 * w))
    _, half = rw.hoi_task_reward(**hoi_args(table_force=0.4 * w, config=gated))
    for k in plain:
        want = plain[k] * (0.6 if k in TRAJECTORY_KEYS else 1.0)
        assert half[k] == pytest.approx(want), k
    _, lifted = rw.hoi_task_reward(**hoi_args(config=gated))
    assert lifted == rw.hoi_task_reward(**hoi_args())[1]
    _, on_table = rw.hoi_task_reward(**hoi_args(table_force=w, config=gated))
    assert all(on_table[k] == 0.0 for k in TRAJECTORY_KEYS)
    _, fixed = rw.hoi_task_reward(**hoi_args(table_force=w, config=gated, object_fixed=True))
    assert fixed == rw.hoi_task_reward(**hoi_args(table_force=w))[1]
    _, away = rw.hoi_task_reward(**hoi_args(contacts=np.zeros(16, bool), config=gated))
    assert all(away[k] == 0.0 for k in TRAJECTORY_KEYS)


def test_carried_gate_batched_per_state():
    gated = HOIRewardConfig(trajectory_gate="carried")
    w = M * rw.GRAVITY
    _, terms = rw.hoi_task_reward(**hoi_args(
        table_force=np.array([0.0, w, w]), object_fixed=np.array([False, False, True]),
        root_pos=np.tile([0.0, 0.0, 0.9], (3, 1)), config=gated,
    ))  # fmt: skip
    np.testing.assert_allclose(terms["reward_trajectory_root"], [1.25, 0.0, 1.25])


def test_trajectory_gate_default_and_bad_value():
    assert HOIRewardConfig().trajectory_gate == "none"
    assert rw.TRAJECTORY_GATES == ("none", "carried")
    with pytest.raises(ValueError, match="trajectory_gate must be one of"):
        HOIRewardConfig(trajectory_gate="held")
