"""demo_source: shapes, history ordering, weighting, the hand library's demo buffer."""

from __future__ import annotations

import time

import numpy as np
import pytest

from hoi_agents.adversarial.demo import DemoSource
from hoi_envs.motion.demo import MotionDemoSource, demo_source
from hoi_envs.task.features import HAND_DISC_FEATURES_SIZE


def _toy(history_len):
    a = np.arange(10, dtype=float)[:, None] * np.ones((1, 3))  # frame k holds k
    b = 100 + np.arange(4, dtype=float)[:, None] * np.ones((1, 3))
    return MotionDemoSource([a, b], history_len, ["a", "b"])


@pytest.mark.parametrize("history_len", [1, 2, 3])
def test_history_ordering_and_no_cross_clip_windows(history_len, rng):
    src = _toy(history_len)
    assert src.dim == 3 * (history_len + 1)
    assert src.n_transitions == (10 - history_len) + (4 - history_len)
    x = src.sample(500, rng).reshape(500, history_len + 1, 3)
    assert np.all(x[..., 0] == x[..., 1])
    steps = np.diff(x[..., 0], axis=1)
    assert np.all(steps == 1.0)  # consecutive frames, oldest first
    first = x[:, 0, 0]
    assert np.all((first < 10 - history_len) | ((first >= 100) & (first < 104 - history_len)))


def test_weighted_by_clip_length(rng):
    src = _toy(1)
    x = src.sample(20000, rng)
    share_b = np.mean(x[:, 0] >= 100)
    assert share_b == pytest.approx(3 / 12, abs=0.02)


def test_rejects_too_short_clips():
    with pytest.raises(ValueError, match="history_len"):
        MotionDemoSource([np.zeros((2, 3))], 2)
    with pytest.raises(ValueError, match="history_len"):
        MotionDemoSource([np.zeros((5, 3))], 0)


@pytest.mark.parametrize("history_len", [1, 2])
def test_hand_demo_source(history_len, rng):
    t0 = time.perf_counter()
    src = demo_source("hand", history_len)
    assert time.perf_counter() - t0 < 30.0
    assert isinstance(src, DemoSource)
    x = src.sample(64, rng)
    assert x.shape == (64, (history_len + 1) * HAND_DISC_FEATURES_SIZE)
    assert x.dtype == np.float32 and np.all(np.isfinite(x))
    frames = x.reshape(64, history_len + 1, HAND_DISC_FEATURES_SIZE)
    # Consecutive 30 Hz frames of smooth motion: neighbours differ, but not by much.
    step = np.abs(np.diff(frames[..., :96], axis=1)).max()
    assert 0 < step < 0.5


def test_body_demo_source(rng):
    from hoi_envs.task.features import BODY_DISC_FEATURES_SIZE, BODY_DISC_FEATURES_STRUCTURE

    t0 = time.perf_counter()
    src = demo_source("body", 1)
    assert time.perf_counter() - t0 < 60.0
    x = src.sample(32, rng)
    assert x.shape == (32, 2 * BODY_DISC_FEATURES_SIZE) and np.all(np.isfinite(x))
    # The root height block: a standing or walking human's pelvis.
    blocks = list(BODY_DISC_FEATURES_STRUCTURE)
    k = sum(BODY_DISC_FEATURES_STRUCTURE[b] for b in blocks[: blocks.index("root_height")])
    height = x[:, k]
    assert np.all((height > 0.7) & (height < 1.05))


def test_demo_source_rejects_unknown_kind():
    with pytest.raises(ValueError, match="kind"):
        demo_source("tail")
