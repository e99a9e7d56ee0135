"""What a recorded rollout measures: carried stretches, the object's rise, stage-1 holds."""

from __future__ import annotations

import numpy as np
import pytest

from hoi_agents.hierarchical.rollout import CARRY_HEIGHT, Rollout


def _run(object_z, contact, fps=10.0, on_support=None):
    n = len(object_z)
    support = np.zeros(n, dtype=bool) if on_support is None else np.asarray(on_support)
    return Rollout(
        qpos=np.zeros((n, 1)), phase=np.zeros(n), wrist=np.zeros((n, 3)),
        target_index=np.zeros(n, dtype=int), object_z=np.asarray(object_z, dtype=float),
        hand_contact=np.asarray(contact, dtype=bool), on_support=support,
        wrist_targets=np.zeros((1, 3)),
        table_pos=np.zeros(3), fps=fps, grasp_reached=False, grasp_frame=-1,
        grasp_success=False, terminated=False, policy_steps=n, wall_s=1.0,
    )  # fmt: skip


def test_carry_seconds_is_the_longest_stretch_high_and_in_hand():
    z0 = 0.8
    high = z0 + CARRY_HEIGHT + 0.01
    z = [z0, high, high, high, z0, high, high, high, high, high]
    contact = [True, True, True, True, True, True, True, False, True, True]
    run = _run(z, contact)
    assert run.carry_seconds() == pytest.approx(0.3)  # frames 1-3; 5-6 and 8-9 are shorter
    assert run.carry_seconds(height=0.5) == 0.0
    assert run.max_rise() == pytest.approx(CARRY_HEIGHT + 0.01)
    assert _run([z0] * 4, [True] * 4).carry_seconds() == 0.0  # in hand, never lifted
    flung = _run([z0, z0 + 0.3, z0 + 0.3, z0], [False] * 4)
    assert flung.carry_seconds() == 0.0 and flung.max_rise() == pytest.approx(0.3)
    summary = run.summary()
    assert summary["carry_s"] == pytest.approx(0.3)
    assert summary["max_rise_m"] == pytest.approx(CARRY_HEIGHT + 0.01)


def test_carry_height_is_ten_centimetres():
    assert CARRY_HEIGHT == 0.10


def test_stage1_hold_seconds_is_the_longest_run_of_held_decisions():
    run = _run([0.8] * 4, [False] * 4)
    assert run.stage1_hold_seconds() == 0.0  # nothing recorded
    run.stage1 = np.array([True, False, True, True, True, False, True, True])
    run.decision_s = 2 / 30
    assert run.stage1_hold_seconds() == pytest.approx(3 * 2 / 30)
    assert run.summary()["stage1_hold_s"] == pytest.approx(0.2)


def test_held_grasp_success_needs_half_a_second_off_the_table_in_hand():
    z0, up = 0.8, 0.83
    # 10 fps: 0.5 s is 6 consecutive frames (both ends included)
    run = _run([z0] + [up] * 6, [True] * 7)
    assert run.held_grasp_success()
    assert not _run([z0] + [up] * 5, [True] * 6).held_grasp_success()
    # tipped onto an edge: the centre rose, but the object still rests on the table
    tipped = _run([z0] + [up] * 6, [True] * 7, on_support=[True] * 7)
    assert not tipped.held_grasp_success()
