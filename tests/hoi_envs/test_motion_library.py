"""Default motion library: contents, quality bounds, joint limits, on-disk cache."""

from __future__ import annotations

import numpy as np
import pytest

from hoi_envs.motion import library
from hoi_envs.motion.clip import to_qpos
from hoi_envs.motion.hand_clips import HAND_CLIP_SECONDS, N_HAND_CLIPS
from hoi_envs.motion.library import clip_info, library_stats, list_clips, load_clip
from hoi_envs.motion.playback import converter_for, playback_env
from hoi_envs.motion.quality import (
    FLOATING_BOUND,
    PENETRATION_BOUND,
    body_clip_quality,
    skating_bound,
)


def test_hand_clips_within_joint_limits():
    names = list_clips("hand")
    assert len(names) == N_HAND_CLIPS
    env = playback_env("hand")
    m = env.model
    lo, hi = m.jnt_range.T
    for name in names:
        clip = load_clip(name)
        assert clip.category == "hand" and clip.duration == pytest.approx(HAND_CLIP_SECONDS)
        conv = to_qpos(clip, m, converter_for("hand"))
        assert conv.n_clipped == 0, name
        q = conv.qpos[:, m.jnt_qposadr]
        assert np.all(q >= lo) and np.all(q <= hi), name
        assert np.ptp(q, axis=0).max() > 0.3, name  # fingers actually move


def test_hand_clips_are_smooth_and_varied():
    env = playback_env("hand")
    conv = converter_for("hand")
    qs = [to_qpos(load_clip(n), env.model, conv).qpos for n in list_clips("hand")]
    speed = max(np.abs(np.diff(q, axis=0)).max() * 30.0 for q in qs)
    assert speed < 8.0  # rad/s: min-jerk transitions, no jumps
    firsts = np.stack([q[0] for q in qs])
    assert np.ptp(firsts, axis=0).max() > 0.5  # clips start from different poses


def _body_names():
    return list_clips("body")


def test_body_clips_quality_bounds():
    names = _body_names()
    assert len(names) >= 20
    for name in names:
        q = body_clip_quality(load_clip(name))
        assert q["penetration_max_m"] < PENETRATION_BOUND, (name, q)
        assert q["skating_share"] < skating_bound(name), (name, q)
        assert q["limit_violations"] == 0, (name, q)  # stored clips lie inside the limits
        if name.startswith("body_"):  # our own procedural clips: feet on the ground
            assert q["floating_mean_m"] < FLOATING_BOUND, (name, q)
        stored = clip_info(name)["quality"]
        assert {k: stored[k] for k in q} == pytest.approx(q)
        if name.startswith("deepmimic_"):
            assert stored["retarget_clipped"] >= 0


def test_body_clips_cover_the_motion_types():
    names = _body_names()
    for kind in ("idle", "reach", "bend", "step", "turn", "walk", "walk_reach"):
        assert any(n.startswith(f"body_{kind}_") for n in names), kind
    walk = load_clip(next(n for n in names if n.startswith("body_walk_0")))
    assert np.linalg.norm(walk.root_pos[-1, :2] - walk.root_pos[0, :2]) > 2.0
    turn = load_clip("body_turn_02")  # a half turn
    from hoi_envs.util.rotations import heading_angle, quat_to_matrix

    yaw = np.unwrap(heading_angle(quat_to_matrix(turn.root_rot)))
    assert abs(yaw[-1] - yaw[0]) == pytest.approx(np.pi, abs=0.1)


def test_stats_and_unknown_clip():
    stats = library_stats()
    assert stats["categories"]["hand"]["clips"] == N_HAND_CLIPS
    assert stats["categories"]["hand"]["seconds"] == pytest.approx(N_HAND_CLIPS * HAND_CLIP_SECONDS)
    assert stats["categories"]["body"]["clips"] == len(_body_names())
    with pytest.raises(KeyError, match="no clip"):
        load_clip("no_such_clip")


def test_cache_regenerates_missing_files(tmp_path, monkeypatch):
    monkeypatch.setenv("HOI_CACHE_DIR", str(tmp_path))
    monkeypatch.setattr(library, "_INDEX", {})
    monkeypatch.setattr(library, "_CLIPS", {})
    names = list_clips("hand")
    folder = library.library_dir()
    assert folder.is_relative_to(tmp_path) and (folder / "index_hand.json").exists()
    assert not list(folder.glob(".*"))  # no temp files left behind
    (folder / f"{names[3]}.npz").unlink()
    monkeypatch.setattr(library, "_INDEX", {})
    monkeypatch.setattr(library, "_CLIPS", {})
    assert list_clips("hand") == names
    assert (folder / f"{names[3]}.npz").exists()
    np.testing.assert_allclose(load_clip(names[3]).root_pos, load_clip(names[3]).root_pos)
