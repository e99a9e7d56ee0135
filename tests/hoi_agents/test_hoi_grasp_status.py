"""Grasp-status rules of the hand-object policy (pure functions)."""

from __future__ import annotations

import numpy as np
import pytest

from hoi_agents.hierarchical.grasp_status import (
    GRASP_CONTACT_SHARE,
    GRASP_REACH_M,
    obs_block,
    stage1_grasp,
)
from hoi_envs.metrics.grasp import held_off_table, hold_frames


def test_constants_pinned():
    assert GRASP_REACH_M == 0.05 and GRASP_CONTACT_SHARE == 0.5
    assert hold_frames(30) == 16  # 0.5 s at 30 Hz, both ends included
    assert hold_frames(120) == 61


def test_stage1_grasp_needs_reach_and_half_the_contacts():
    g = np.zeros(48)
    target = np.zeros(16)
    target[[0, 3, 6, 9]] = 1
    hit = np.zeros(16)
    hit[[0, 3]] = 1
    assert stage1_grasp(g, target, hit)
    g[:3] = [0.03, 0.03, 0.03]  # |d| = 5.2 cm > 5 cm
    assert not stage1_grasp(g, target, hit)
    g[:3] = [0.0, 0.0, 0.049]
    assert stage1_grasp(g, target, hit)
    assert not stage1_grasp(g, target, np.eye(16)[0])  # 1 of 4 contacts
    assert not stage1_grasp(g, target, np.where(target > 0, 0, 1))  # only non-target contacts
    assert not stage1_grasp(g, np.zeros(16), hit)  # a reference without contacts


def test_held_off_table():
    assert held_off_table(0.80, 0.78, True)
    assert not held_off_table(0.80, 0.78, False)
    assert not held_off_table(0.785, 0.78, True)  # 5 mm: within the support tolerance


def test_obs_block_slices_by_name():
    s = {"a": 2, "b": 3, "c": 1}
    x = np.arange(12.0).reshape(2, 6)
    np.testing.assert_array_equal(obs_block(x, s, "b"), x[:, 2:5])
    with pytest.raises(KeyError, match="no block 'd'"):
        obs_block(x, s, "d")
