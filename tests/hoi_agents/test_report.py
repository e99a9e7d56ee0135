"""Pure figures of the prior report: target windows, fingertip spread, demo-pose distance."""

from __future__ import annotations

import numpy as np
import pytest

from hoi_agents.cli.report import _demo_distance_cm, _spread_cm, _windows, reduction


def _info(root, cond):
    return {"root_target": np.asarray(root, float), "enc_cond": np.asarray(cond, float)}


def test_windows_relative_reduction():
    # Window 1: root 2 -> 1, wrist 1 -> 0.25; window 2: root 1 -> 1.5, wrist 2 -> 2.
    infos = [
        _info([5, 0], [2, 0, 0, 1, 0, 0]),
        _info([5, 0], [1.5, 0, 0, 0.5, 0, 0]),
        _info([5, 0], [1, 0, 0, 0, 0.25, 0]),
        _info([7, 0], [0, 1, 0, 0, 0, 2]),
        _info([7, 0], [0, 1.5, 0, 0, 0, 2]),
    ]
    root, wrist = _windows(infos)
    np.testing.assert_allclose(root, [[2, 1], [1, 1.5]])
    np.testing.assert_allclose(wrist, [[1, 0.25], [2, 2]])
    assert reduction(root) == pytest.approx(1 - 2.5 / 3) and reduction(wrist) == pytest.approx(0.25)
    one_step = _windows(infos[:1])  # a one-step window has no reduction
    assert one_step[0].shape == (0, 2) and reduction(one_step[0]) is None


def test_spread_and_demo_distance():
    tips = np.zeros((2, 5, 3))
    tips[1, :, 0] = 0.02  # every fingertip 2 cm apart: 1 cm from the mean each
    assert _spread_cm(tips) == pytest.approx(1.0)
    assert _spread_cm(np.repeat(tips[:1], 4, 0)) == 0.0
    demo = np.stack([tips[0], tips[0] + 0.1])
    assert _demo_distance_cm(tips, demo) == pytest.approx((0.0 + 2.0) / 2)
