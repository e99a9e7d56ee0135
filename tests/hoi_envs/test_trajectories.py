"""Procedural target trajectories: spacing, windows, segment geometry, noise, files."""

from __future__ import annotations

import numpy as np
import pytest

from hoi_envs.task import trajectories as tj

W0 = np.array([0.1, -0.6, 0.85])
R0 = np.array([0.0, 0.0, 0.95])
TABLE = 0.75


def test_paper_constants():
    assert tj.TARGET_SPACING_S == pytest.approx(1.0 / 15.0)  # paper B.2
    assert tj.WINDOW_S == 4.0  # paper B.2
    assert tj.N_WINDOW_TARGETS == 60
    assert tj.TARGET_NOISE_M == 0.02  # ours: the paper's value is lost in our copy


@pytest.mark.parametrize("kind", tj.KINDS)
def test_spacing_and_window_length(kind, rng):
    t = tj.procedural_trajectory(W0, R0, TABLE, rng, kind=kind)
    assert t.kind == kind
    assert len(t) == 60 and t.dt == pytest.approx(1.0 / 15.0)
    np.testing.assert_allclose(np.diff(t.times), 1.0 / 15.0, atol=1e-12)
    assert t.times[0] == pytest.approx(1.0 / 15.0) and t.duration == pytest.approx(4.0)
    # Smooth: no target jumps more than a carry could in one spacing.
    steps = np.linalg.norm(np.diff(np.vstack([W0, t.wrist_targets]), axis=0), axis=1)
    assert steps.max() < 0.1
    # Root rule: fixed horizontal offset from the wrist, constant height.
    offset = t.root_targets[:, :2] - t.wrist_targets[:, :2]
    np.testing.assert_allclose(offset, np.tile((R0 - W0)[:2], (60, 1)), atol=1e-12)
    np.testing.assert_allclose(t.root_targets[:, 2], R0[2])
    assert np.all(t.wrist_targets[:, 2] >= W0[2] - 1e-12)  # never below the start


def test_lift_ends_at_requested_height(rng):
    t = tj.procedural_trajectory(W0, R0, TABLE, rng, kind="lift", lift_height=0.2)
    np.testing.assert_allclose(t.wrist_targets[-1], W0 + np.array([0, 0, 0.2]), atol=1e-12)
    np.testing.assert_allclose(t.wrist_targets[:, :2], W0[:2][None].repeat(60, 0))
    assert np.all(np.diff(t.wrist_targets[:, 2]) >= -1e-12)  # monotone up


def test_place_returns_to_start_height_above_table(rng):
    t = tj.procedural_trajectory(W0, R0, TABLE, rng, kind="lift_line_place", carry_length=0.4)
    end = t.wrist_targets[-1]
    assert end[2] == pytest.approx(W0[2])
    assert np.linalg.norm(end[:2] - W0[:2]) == pytest.approx(0.4)
    assert t.wrist_targets[:, 2].max() >= W0[2] + tj.LIFT_HEIGHT_RANGE_M[0] - 1e-12


def test_arc_radius_constant():
    pts = tj.arc_points((0.3, 0.0, 1.0), (0.0, 0.0), np.pi / 2, 20)
    np.testing.assert_allclose(np.linalg.norm(pts[:, :2], axis=1), 0.3, atol=1e-12)
    np.testing.assert_allclose(pts[-1], (0.0, 0.3, 1.0), atol=1e-12)
    np.testing.assert_allclose(pts[:, 2], 1.0)


def test_procedural_arc_is_an_arc(rng):
    t = tj.procedural_trajectory(W0, R0, TABLE, rng, kind="lift_arc", carry_length=0.5)
    top = t.wrist_targets[t.wrist_targets[:, 2] >= t.wrist_targets[:, 2].max() - 1e-12]
    # Horizontal points of the carry: equidistant from a common centre (circle fit).
    xy = top[:, :2]
    A = np.c_[2 * xy, np.ones(len(xy))]
    sol, *_ = np.linalg.lstsq(A, (xy**2).sum(1), rcond=None)
    centre = sol[:2]
    r = np.linalg.norm(xy - centre, axis=1)
    np.testing.assert_allclose(r, r[0], atol=1e-9)
    assert tj.ARC_RADIUS_RANGE_M[0] - 1e-9 <= r[0] <= tj.ARC_RADIUS_RANGE_M[1] + 1e-9
    arc_len = r[0] * abs(np.arctan2(*(xy[-1] - centre)[::-1]) - np.arctan2(*(xy[0] - centre)[::-1]))
    assert arc_len == pytest.approx(0.5, abs=1e-9)


def test_min_jerk_profile():
    s = tj.min_jerk(30)
    assert s[-1] == 1.0 and 0 < s[0] < 1e-3
    assert np.all(np.diff(s) > 0)
    assert tj.min_jerk(2)[0] == pytest.approx(0.5)  # symmetric at mid-time


def test_deterministic_with_seed():
    a = tj.procedural_trajectory(W0, R0, TABLE, np.random.default_rng(5))
    b = tj.procedural_trajectory(W0, R0, TABLE, np.random.default_rng(5))
    np.testing.assert_array_equal(a.wrist_targets, b.wrist_targets)
    assert a.kind == b.kind


def test_sliding_windows(rng):
    long = tj.procedural_trajectory(W0, R0, TABLE, rng, kind="lift_arc_place", duration=6.0)
    assert len(long) == 90
    wins = tj.sliding_windows(long, window_s=4.0, stride_s=0.4)
    assert len(wins) == 6  # starts every 6 targets: 0, 6, ..., 30
    for k, w in enumerate(wins):
        assert len(w) == 60
        np.testing.assert_array_equal(w.wrist_targets, long.wrist_targets[6 * k : 6 * k + 60])
        np.testing.assert_array_equal(w.root_targets, long.root_targets[6 * k : 6 * k + 60])
    assert len(tj.sliding_windows(long)) == 3  # default stride 1 s
    assert len(tj.sliding_windows(wins[0], 4.0)) == 1
    with pytest.raises(ValueError, match="multiple of dt"):
        tj.sliding_windows(long, window_s=4.01)
    with pytest.raises(ValueError, match="longer than the trajectory"):
        tj.sliding_windows(wins[0], window_s=6.0)


def test_from_clip():
    fps = 30.0
    tt = np.arange(0, 121) / fps  # 4 s
    wrist = np.c_[tt, np.zeros_like(tt), 0.8 + 0.1 * tt]
    root = np.c_[tt - 0.3, np.zeros_like(tt), np.full_like(tt, 0.95)]
    t = tj.from_clip(root, wrist, fps)
    assert len(t) == 60 and t.kind == "clip"
    np.testing.assert_allclose(t.wrist_targets[:, 0], t.times, atol=1e-12)
    np.testing.assert_allclose(t.wrist_targets[-1], (4.0, 0.0, 1.2), atol=1e-12)


def test_noise_bounded(rng):
    t = tj.procedural_trajectory(W0, R0, TABLE, rng, kind="lift_line")
    noisy = tj.add_noise(t, rng=rng)
    for a, b in ((noisy.wrist_targets, t.wrist_targets), (noisy.root_targets, t.root_targets)):
        d = a - b
        assert np.abs(d).max() <= tj.TARGET_NOISE_M
        assert np.abs(d).max() > 0.5 * tj.TARGET_NOISE_M  # actually noisy
    same = tj.add_noise(t, sigma=0.0, rng=rng)
    np.testing.assert_array_equal(same.wrist_targets, t.wrist_targets)
    with pytest.raises(ValueError, match="sigma"):
        tj.add_noise(t, sigma=-1.0, rng=rng)
    with pytest.raises(ValueError, match="rng"):
        tj.add_noise(t)


def test_round_trip(rng, tmp_path):
    t = tj.procedural_trajectory(W0, R0, TABLE, rng)
    p = tmp_path / "t.npz"
    t.to_npz(p)
    back = tj.Trajectory.from_npz(p)
    np.testing.assert_array_equal(back.root_targets, t.root_targets)
    np.testing.assert_array_equal(back.wrist_targets, t.wrist_targets)
    assert (back.dt, back.kind) == (t.dt, t.kind)
    assert not list(tmp_path.glob("*.tmp*"))


def test_bad_files(rng, tmp_path):
    t = tj.procedural_trajectory(W0, R0, TABLE, rng)
    good = tmp_path / "good.npz"
    t.to_npz(good)
    data = dict(np.load(good))

    def write(name, drop=(), **changes):
        d = {k: v for k, v in data.items() if k not in drop}
        d.update(changes)
        p = tmp_path / name
        np.savez(p, **d)
        return p

    with pytest.raises(ValueError, match=r"nodt\.npz.*'dt'"):
        tj.Trajectory.from_npz(write("nodt.npz", drop=("dt",)))
    with pytest.raises(ValueError, match=r"ver\.npz.*'format_version'"):
        tj.Trajectory.from_npz(write("ver.npz", format_version=np.array(7)))
    with pytest.raises(ValueError, match=r"shape\.npz.*root_targets"):
        tj.Trajectory.from_npz(write("shape.npz", root_targets=np.zeros((60, 2))))
    with pytest.raises(ValueError, match=r"mismatch\.npz.*same shape"):
        tj.Trajectory.from_npz(write("mismatch.npz", root_targets=np.zeros((59, 3))))
    with pytest.raises(ValueError, match=r"text\.npz.*'wrist_targets'.*numeric"):
        tj.Trajectory.from_npz(write("text.npz", wrist_targets=np.array(["a"])))
    junk = tmp_path / "junk.npz"
    junk.write_text("nope")
    with pytest.raises(ValueError, match=r"junk\.npz"):
        tj.Trajectory.from_npz(junk)


def test_bad_arguments(rng):
    with pytest.raises(ValueError, match="kind"):
        tj.procedural_trajectory(W0, R0, TABLE, rng, kind="juggle")
    with pytest.raises(ValueError, match="above the table"):
        tj.procedural_trajectory(W0 - (0, 0, 0.5), R0, TABLE, rng)
    with pytest.raises(ValueError, match="too short"):
        tj.procedural_trajectory(W0, R0, TABLE, rng, kind="lift_arc_place", duration=0.1)
    with pytest.raises(ValueError, match="wrist_start"):
        tj.procedural_trajectory([0, 0], R0, TABLE, rng)
