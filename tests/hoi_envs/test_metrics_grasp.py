import numpy as np
import pytest

from hoi_envs.metrics import grasp


def test_hold_time_pinned():
    assert grasp.GRASP_HOLD_S == 0.5


def test_held_object_succeeds_and_dropped_fails():
    held = np.full(20, 0.95)  # lowest point 15 cm above a 0.8 m table
    assert grasp.grasp_success_from_track(held, fps=30, table_height=0.8)
    dropped = held.copy()
    dropped[10:] = 0.802  # back on the table within 0.5 s
    assert not grasp.grasp_success_from_track(dropped, fps=30, table_height=0.8)
    # Dropping after the 0.5 s window (frame 16 at 30 fps) does not count.
    late = held.copy()
    late[16:] = 0.8
    assert grasp.grasp_success_from_track(late, fps=30, table_height=0.8)


def test_without_table_uses_ground_and_positions_with_offset():
    centre = np.zeros((31, 3))
    centre[:, 2] = np.linspace(0.5, 0.035, 31)  # falls to rest on the ground (half height 3 cm)
    assert not grasp.grasp_success_from_track(centre, fps=60, lowest_offset=0.03)
    centre[:, 2] = 0.5
    assert grasp.grasp_success_from_track(centre, fps=60, lowest_offset=0.03)


def test_errors():
    with pytest.raises(ValueError, match="needs 16"):
        grasp.grasp_success_from_track(np.ones(10), fps=30)
    with pytest.raises(ValueError, match="object_track"):
        grasp.grasp_success_from_track(np.ones((20, 2)), fps=30)
    with pytest.raises(ValueError, match="fps"):
        grasp.grasp_success_from_track(np.ones(20), fps=-1)
