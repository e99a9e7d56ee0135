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


def test_longest_run():
    assert grasp.longest_run(np.array([], dtype=bool)) == 0
    assert grasp.longest_run(np.array([False, True, True, False, True])) == 2
    assert grasp.longest_run(np.ones(5, dtype=bool)) == 5
    assert grasp.longest_run(np.array([True, False, True, True, True])) == 3


def test_hold_frames_count_both_ends_of_the_hold():
    assert grasp.hold_frames(30) == 16  # 0.5 s at 30 Hz
    assert grasp.hold_frames(10) == 6
    with pytest.raises(ValueError, match="fps"):
        grasp.hold_frames(0)


def test_held_frames_need_lift_hand_and_no_support():
    z = np.array([0.80, 0.805, 0.82, 0.82, 0.82])
    hand = np.array([True, True, True, False, True])
    support = np.array([False, False, False, False, True])
    # frame 1: within the 1 cm support tolerance; frame 3: no hand; frame 4: on the table
    assert grasp.held_frames_mask(z, hand, support).tolist() == [False, False, True, False, False]
    assert grasp.held_frames_mask(z, hand).tolist() == [False, False, True, False, True]
    assert grasp.held_off_table(0.82, 0.80, True) and not grasp.held_off_table(
        0.82, 0.8, True, True
    )


def test_held_grasp_success_is_the_env_count_on_a_track():
    fps = 30
    z = np.r_[0.8, np.full(16, 0.85), 0.8]
    hand = np.ones(18, dtype=bool)
    assert grasp.held_grasp_success(z, hand, fps)
    hand[8] = False  # a gap: two stretches of 7 and 8 frames
    assert not grasp.held_grasp_success(z, hand, fps)
    # the same rule frame by frame, as the env counts it
    held = run = 0
    for k in range(len(z)):
        run = run + 1 if grasp.held_off_table(z[k], z[0], hand[k]) else 0
        held = max(held, run)
    assert (held >= grasp.hold_frames(fps)) == grasp.held_grasp_success(z, hand, fps)


def test_carried_seconds():
    z = np.r_[0.8, np.full(6, 0.95), 0.8]
    assert grasp.carried_seconds(z, np.ones(8, bool), 10) == pytest.approx(0.6)
    assert grasp.carried_seconds(z, np.zeros(8, bool), 10) == 0.0
    assert grasp.carried_seconds(z, np.ones(8, bool), 10, height=0.2) == 0.0
    with pytest.raises(ValueError, match="hand_contact"):
        grasp.carried_seconds(z, np.ones(3, bool), 10)
