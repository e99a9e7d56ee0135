"""Phase heuristic: pinned thresholds, transitions at the boundaries, batches."""

from __future__ import annotations

import numpy as np
import pytest

from hoi_envs.task import phase as ph
from hoi_envs.task.phase import Phase, phase_index_of, phase_of

ORIGIN = np.zeros(3)


def eta(d: float, contact: bool = False, dz: float = 0.0, n: int = 0) -> float:
    """Phase with the wrist at the origin and the object ``d`` m away along x."""
    return phase_of(ORIGIN, [d, 0.0, dz], ORIGIN, contact, n)


def test_constants_are_pinned():
    assert (ph.PHASE_FAR, ph.PHASE_NEAR, ph.LIFT_HEIGHT) == (0.5, 0.2, 0.03)
    assert ph.PHASE_VALUES == (0.0, 0.2, 0.4, 0.6, 0.8, 1.0)
    assert [p.name for p in Phase] == ["FAR", "NEAR", "CLOSE", "GRASP", "LIFT", "MOVE"]


@pytest.mark.parametrize(
    ("d", "want"),
    [
        (2.0, 0.0),
        (0.5000001, 0.0),
        (0.5, 0.2),
        (0.3, 0.2),
        (0.2000001, 0.2),
        (0.2, 0.4),
        (0.0, 0.4),
    ],
)
def test_distance_thresholds(d, want):
    assert eta(d) == want


def test_contact_needs_the_hand_close():
    assert eta(0.1, contact=True) == 0.6
    assert eta(0.3, contact=True) == 0.2


def test_lift_and_move():
    assert eta(0.05, contact=True, dz=0.03) == 0.6  # exactly 3 cm is not lifted
    assert eta(0.05, contact=True, dz=0.031) == 0.8
    assert eta(0.05, contact=True, dz=0.031, n=1) == 1.0
    assert eta(0.05, contact=True, dz=0.0, n=4) == 0.6  # targets need the object lifted
    assert eta(0.05, dz=-0.1) == 0.4  # knocked off the table: not lifted
    assert eta(0.8, dz=0.1) == 0.8  # lifted wins over distance


def test_scripted_episode_is_monotone():
    steps = [
        (1.0, False, 0.0, 0),
        (0.4, False, 0.0, 0),
        (0.15, False, 0.0, 0),
        (0.08, True, 0.01, 0),
        (0.08, True, 0.05, 0),
        (0.08, True, 0.2, 2),
    ]
    values = [eta(*s) for s in steps]
    assert values == list(ph.PHASE_VALUES)


def test_batched_and_index():
    obj = np.array(
        [[0.6, 0, 0], [0.3, 0, 0], [0.1, 0, 0], [0.1, 0, 0], [0.1, 0, 0.05], [0, 0, 0.05]]
    )
    contact = np.array([False, False, False, True, True, True])
    n = np.array([0, 0, 0, 0, 0, 1])
    out = phase_of(np.zeros((6, 3)), obj, np.zeros((6, 3)), contact, n)
    np.testing.assert_array_equal(out, ph.PHASE_VALUES)
    idx = phase_index_of(np.zeros((6, 3)), obj, np.zeros((6, 3)), contact, n)
    np.testing.assert_array_equal(idx, np.arange(6))
    assert phase_index_of(ORIGIN, [0.1, 0, 0], ORIGIN, True, 0) == Phase.GRASP
    assert isinstance(phase_of(ORIGIN, ORIGIN, ORIGIN, False, 0), float)


def test_errors_name_argument_and_shape():
    with pytest.raises(ValueError, match=r"obj_init_pos must have shape \(\.\.\., 3\), got \(2,\)"):
        phase_of(ORIGIN, ORIGIN, [0.0, 0.0], False, 0)
