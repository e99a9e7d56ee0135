import numpy as np
import pytest

from hoi_envs.metrics import trajectory as tr


def test_constants_pinned():
    assert tr.TARGET_RADIUS == 0.12
    assert tr.TARGET_WINDOW_S == 0.2


def test_path_through_targets_with_a_miss():
    fps = 30  # window W = 6 frames
    targets = np.array([[0.0, 0.0, 1.0], [5.0, 0.0, 1.0], [0.3, 0.0, 1.0]])
    wrist = np.tile([0.0, 0.0, 1.0], (40, 1))
    wrist[:, 0] = np.minimum(np.arange(40) * 0.02, 0.3)  # walks to x = 0.3 by frame 15
    res = tr.targets_reached(wrist, targets, fps)
    # Target 0 reached on frame 0; target 1 (far away) active 1..7, missed;
    # target 2 activated on frame 8 (x = 0.16, 0.14 away), reached a frame or two later.
    assert res.status.tolist() == [1, 0, 1]
    assert res.activation_frames.tolist() == [0, 1, 8]
    assert (res.n_success, res.n_targets) == (2, 3)
    assert res.ttr == pytest.approx(2 / 3)


def test_target_reached_only_after_window_fails():
    wrist = np.zeros((30, 3))
    wrist[7:, 0] = 1.0  # arrives on frame 7, window covers frames 0..6 at 30 fps
    res = tr.targets_reached(wrist, np.array([[1.0, 0.0, 0.0]]), fps=30)
    assert res.status.tolist() == [0] and res.ttr == 0.0
    wrist[6:, 0] = 1.0
    assert tr.targets_reached(wrist, np.array([[1.0, 0.0, 0.0]]), fps=30).ttr == 1.0


def test_start_frames_and_unfinished_targets():
    wrist = np.zeros((10, 3))
    targets = np.array([[0.1, 0.0, 0.0], [1.0, 0.0, 0.0], [0.0, 0.0, 0.0]])
    res = tr.targets_reached(wrist, targets, fps=30, start_frames=np.array([0, 2, 50]))
    # A target activated after the track ends is given but not reached.
    assert res.status.tolist() == [1, 0, tr.NOT_EVALUATED]
    assert res.n_targets == 3 and res.ttr == pytest.approx(1 / 3)
    # A target the env never activated (-1) counts as not reached, and so does one whose
    # window the end of the track cuts short.
    res = tr.targets_reached(wrist, targets, fps=30, start_frames=np.array([0, -1, 8]))
    assert res.status.tolist() == [1, tr.NOT_EVALUATED, 1]
    assert res.activation_frames.tolist() == [0, -1, 8] and res.ttr == pytest.approx(2 / 3)
    res = tr.targets_reached(wrist[:4], targets[1:2], fps=30)
    assert res.status.tolist() == [tr.NOT_EVALUATED] and res.ttr == 0.0


def test_ttr_is_reached_over_given_targets():
    """21 of 60 targets reached is a TTR of 0.35, whatever was left undecided."""
    fps, n = 30, 60
    targets = np.zeros((n, 3))
    targets[:, 0] = np.arange(n)  # 1 m apart: only the wrist's own position can reach one
    wrist = np.zeros((21, 3))
    wrist[:, 0] = np.arange(21)
    starts = np.full(n, -1)
    starts[:22] = np.arange(22)  # target 21 activated on the last frame + 1: undecided
    res = tr.targets_reached(wrist, targets, fps, start_frames=starts)
    assert (res.n_success, res.n_targets) == (21, 60) and res.ttr == pytest.approx(0.35)


def test_errors():
    with pytest.raises(ValueError, match="wrist"):
        tr.targets_reached(np.zeros((5, 2)), np.zeros((1, 3)), fps=30)
    with pytest.raises(ValueError, match="targets"):
        tr.targets_reached(np.zeros((5, 3)), np.zeros((0, 3)), fps=30)
    with pytest.raises(ValueError, match="start_frames"):
        tr.targets_reached(np.zeros((5, 3)), np.zeros((2, 3)), 30, start_frames=np.array([0]))
    with pytest.raises(ValueError, match="-1"):
        tr.targets_reached(np.zeros((5, 3)), np.zeros((2, 3)), 30, start_frames=np.array([0, -2]))
