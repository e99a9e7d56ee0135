"""Walking figures on analytic tracks: reach, heading at arrival, lift-offs, steps per metre."""

from __future__ import annotations

import numpy as np
import pytest

from hoi_envs.metrics import locomotion as lc

FPS = 30.0


def _rz(yaw: float) -> np.ndarray:
    c, s = np.cos(yaw), np.sin(yaw)
    return np.array([[c, -s, 0.0], [s, c, 0.0], [0.0, 0.0, 1.0]])


def _walk(start, target, speed: float, n: int) -> tuple[np.ndarray, np.ndarray]:
    """``n + 1`` root states moving from ``start`` straight to ``target`` at ``speed``."""
    start, target = np.asarray(start, float), np.asarray(target, float)
    d = np.linalg.norm(target - start)
    s = np.minimum(speed * np.arange(n + 1) / FPS, d)
    root = start + (target - start) / d * s[:, None]
    return np.column_stack([root, np.full(n + 1, 0.9)]), np.tile([*target, 0.9], (n, 1))


def _facing(yaw: float, n: int) -> np.ndarray:
    return lc.forward_directions(np.repeat(_rz(yaw)[None], n, 0))


def test_forward_is_minus_y_of_the_heading_frame():
    np.testing.assert_allclose(_facing(0.0, 1), [[0.0, -1.0]], atol=1e-12)
    np.testing.assert_allclose(_facing(np.pi / 2, 1), [[1.0, 0.0]], atol=1e-12)
    tilted = _rz(0.3) @ np.array([[1, 0, 0], [0, np.cos(0.4), -np.sin(0.4)],
                                  [0, np.sin(0.4), np.cos(0.4)]])  # fmt: skip
    np.testing.assert_allclose(lc.forward_directions(tilted[None]), _facing(0.3, 1), atol=1e-12)


def test_root_walking_straight_to_its_target():
    # 1.2 m at 0.6 m/s: within 0.25 m after 0.95 / 0.6 = 1.583 s, the frame at 1.6 s.
    root, targets = _walk([0.0, 0.0], [1.2, 0.0], 0.6, 90)
    (w,) = lc.window_reaches(root, _facing(np.pi / 2, 91), targets, FPS)
    assert w.start_distance == pytest.approx(1.2) and w.reached
    assert w.time_s == pytest.approx(1.6) and abs(w.time_s - 0.95 / 0.6) <= 1 / FPS
    assert w.heading_error_deg == pytest.approx(0.0, abs=1e-9)  # facing the target
    (back,) = lc.window_reaches(root, _facing(-np.pi / 2, 91), targets, FPS)
    assert back.heading_error_deg == pytest.approx(180.0)
    (side,) = lc.window_reaches(root, _facing(0.0, 91), targets, FPS)
    assert side.heading_error_deg == pytest.approx(90.0)
    s = lc.reach_summary([w, back])
    assert s["root_reach_share"] == 1.0 and s["root_reach_windows"] == 2
    assert s["time_to_reach_s"] == pytest.approx(1.6)
    assert s["heading_error_deg_at_arrival"] == pytest.approx(90.0)


def test_root_that_never_moves_reaches_nothing():
    root, targets = np.tile([0.0, 0.0, 0.9], (91, 1)), np.tile([1.0, 0.0, 0.9], (90, 1))
    (w,) = lc.window_reaches(root, _facing(0.0, 91), targets, FPS)
    assert not w.reached and w.time_s is None and w.heading_error_deg is None
    s = lc.reach_summary([w])
    assert s == {"root_reach_share": 0.0, "root_reach_windows": 1, "time_to_reach_s": None,
                 "heading_error_deg_at_arrival": None}  # fmt: skip
    assert lc.reach_summary([])["root_reach_share"] is None


def test_reach_radius_time_limit_and_scored_distances():
    fwd = _facing(0.0, 181)
    stop = np.zeros((181, 3))
    for end, reached in [(0.26, False), (0.24, True)]:
        root, targets = _walk([0.0, 0.0], [1.0, 0.0], 1.0, 180)
        root[:, 0] = np.minimum(root[:, 0], 1.0 - end)  # stops `end` short of the target
        assert lc.window_reaches(root, fwd, targets, FPS)[0].reached is reached
    # Arriving after 5 s of a 6 s window is too late (the limit is 4 s).
    root, targets = _walk([0.0, 0.0], [1.0, 0.0], 0.15, 180)
    assert not lc.window_reaches(root, fwd, targets, FPS)[0].reached
    # Windows starting nearer than 0.6 m or farther than 1.5 m are not scored.
    for d, scored in [(0.59, False), (0.61, True), (1.49, True), (1.51, False)]:
        targets = np.tile([d, 0.0, 0.0], (180, 1))
        assert len(lc.window_reaches(stop, fwd, targets, FPS)) == int(scored)


def test_windows_split_on_new_targets_and_the_cut_window_is_left_out():
    root = np.zeros((61, 3))
    targets = np.array([[1.0, 0, 0]] * 20 + [[0, 1.0, 0]] * 25 + [[-1.0, 0, 0]] * 15)
    np.testing.assert_array_equal(lc.target_windows(targets), [[0, 20], [20, 45], [45, 60]])
    fwd = _facing(0.0, 61)
    assert [w.start for w in lc.window_reaches(root, fwd, targets, FPS)] == [0, 20, 45]
    cut = lc.window_reaches(root, fwd, targets, FPS, last_window_cut=True)
    assert [w.start for w in cut] == [0, 20]
    # The second window's start is its first step's state: the root walks to it there.
    root[21:, 1] = 1.0
    w = lc.window_reaches(root, _facing(np.pi, 61), targets, FPS)[1]
    assert w.time_s == pytest.approx(1 / FPS) and w.heading_error_deg == pytest.approx(0.0)


def _steps(k: int, plant: int = 10, swing: int = 10, lift: float = 0.06) -> np.ndarray:
    return np.tile(np.r_[np.zeros(plant), np.full(swing, lift)], k)


def test_lift_offs_count_steps():
    assert lc.lift_offs(_steps(5), FPS) == 5
    assert lc.lift_offs(np.zeros(50), FPS) == 0
    assert lc.lift_offs(_steps(4, lift=0.02), FPS) == 0  # 2 cm is not lifted
    # A swing that brushes the floor for one frame, or hovers about the lift height, is one.
    brush = np.r_[np.zeros(10), [0.05, 0.06, 0.0, 0.06, 0.05], np.zeros(10)]
    assert lc.lift_offs(brush, FPS) == 1
    hover = np.r_[np.zeros(10), [0.031, 0.029, 0.031, 0.029, 0.031], np.zeros(10)]
    assert lc.lift_offs(hover, FPS) == 1
    # A foot in the air from the first frame has not lifted off.
    assert lc.lift_offs(np.r_[np.full(5, 0.1), np.zeros(5)], FPS) == 0


def test_steps_per_metre_of_a_foot_lifting_k_times_over_d_metres():
    k, d = 6, 2.5
    heights = _steps(k)
    root = np.zeros((len(heights), 3))
    root[:, 0] = np.linspace(0.0, d, len(heights))
    assert lc.horizontal_travel(root) == pytest.approx(d)
    assert lc.steps_per_metre(lc.lift_offs(heights, FPS), d) == pytest.approx(k / d)
    assert lc.steps_per_metre(3, 0.09) is None


def _track(n: int, speed: float, lifted_frames=()) -> lc.BodyTrack:
    root = np.zeros((n, 3))
    root[:, 0] = speed * np.arange(n) / FPS
    foot = np.zeros((n, 4, 3))
    foot[..., 0] = root[:, :1] + np.array([0.0, 0.1, 0.2, 0.3])
    foot[lifted_frames, :, 2] = 0.2
    return lc.BodyTrack(
        root, np.repeat(_rz(np.pi / 2)[None], n, 0), (foot, foot + np.array([0, 0.2, 0]))
    )


def test_track_walking_and_pooled_summary():
    # Feet dragged over the floor at 1 m/s: every frame skates, no lift-off.
    slide = lc.track_walking(_track(31, 1.0), FPS)
    assert slide.foot_skating == 1.0 and slide.lift_offs == 0 and slide.windows == ()
    assert slide.travel_m == pytest.approx(1.0)
    # Standing feet lifted 3 times (both feet together: 6 lift-offs), then back down.
    lifted = [f for s in (10, 30, 50) for f in range(s, s + 5)]
    stand = lc.track_walking(_track(61, 0.0, lifted), FPS)
    assert stand.foot_skating == 0.0 and stand.lift_offs == 6 and stand.travel_m == 0.0
    s = lc.walking_summary([slide, stand])
    assert s["foot_skating"] == 0.5 and s["root_travel_m"] == pytest.approx(1.0)
    assert s["steps_per_metre"] == pytest.approx(6.0)
    assert s["lift_offs_per_half_metre"] == pytest.approx(3.0)
    assert s["root_reach_windows"] == 0 and s["root_reach_share"] is None
    reach = lc.track_walking(_track(61, 1.0), FPS, np.tile([1.0, 0.0, 0.9], (60, 1)))
    assert len(reach.windows) == 1 and reach.windows[0].time_s == pytest.approx(23 / FPS)


@pytest.mark.parametrize(
    ("call", "name"),
    [
        (lambda: lc.window_reaches(np.zeros((5, 4)), np.zeros((5, 2)), np.zeros((4, 3)), FPS),
         "root"),
        (lambda: lc.window_reaches(np.zeros((5, 3)), np.zeros((4, 2)), np.zeros((4, 3)), FPS),
         "forward"),
        (lambda: lc.window_reaches(np.zeros((5, 3)), np.zeros((5, 2)), np.zeros((5, 3)), FPS),
         "targets"),
        (lambda: lc.window_reaches(np.zeros((5, 3)), np.zeros((5, 2)), np.zeros((4, 3)), 0.0),
         "fps"),
        (lambda: lc.forward_directions(np.eye(3)), "root_rot"),
        (lambda: lc.heading_error_deg([1.0, 0.0, 0.0], [1.0, 0.0]), "forward"),
        (lambda: lc.heading_error_deg([1.0, 0.0], [0.0, 0.0]), "direction"),
        (lambda: lc.target_windows(np.zeros(4)), "targets"),
        (lambda: lc.lift_offs(np.zeros((4, 2)), FPS), "heights"),
        (lambda: lc.lift_offs(np.zeros(4), FPS, plant_height=0.05), "plant_height"),
        (lambda: lc.horizontal_travel(np.zeros((4, 1))), "root"),
        (lambda: lc.steps_per_metre(-1, 1.0), "n_lift_offs"),
        (lambda: lc.track_walking(lc.BodyTrack(np.zeros((4, 3)), np.zeros((4, 3, 3)),
                                               (np.zeros((3, 2, 3)),)), FPS), "track.feet[0]"),
        (lambda: lc.walking_summary([]), "at least one track"),
    ],
)  # fmt: skip
def test_bad_arguments_name_the_argument(call, name):
    with pytest.raises(ValueError, match=name.replace("[", r"\[").replace("]", r"\]")):
        call()
