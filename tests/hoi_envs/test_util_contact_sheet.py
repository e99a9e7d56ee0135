"""Contact sheets from a stream: bounded memory, first and last frames, even spacing."""

from __future__ import annotations

import numpy as np
import pytest

from hoi_envs.util.contact_sheet import ContactSheet, contact_sheet


def _frame(k: int) -> np.ndarray:
    return np.full((48, 64, 3), k % 256, np.uint8)


def test_a_long_stream_holds_a_bounded_number_of_frames():
    sheet = ContactSheet((3, 4), keep_per_tile=2)
    most = 0
    for k in range(1000):
        sheet.add(_frame(k))
        most = max(most, sheet.held)
    assert most <= 2 * 12 + 1
    picks = [i for i, _ in sheet.picks()]
    assert picks[0] == 0 and picks[-1] == 999 and picks == sorted(picks)
    ideal = np.linspace(0, 999, 12)
    assert np.max(np.abs(np.array(picks) - ideal)) < 1000 / (2 * 12)
    assert sheet.image(30.0).shape == (3 * 24, 4 * 32, 3)


def test_a_short_stream_shows_the_exact_even_frames():
    frames = [_frame(40 * k) for k in range(6)]
    sheet = ContactSheet((2, 3))
    for f in frames:
        sheet.add(f)
    assert [i for i, _ in sheet.picks()] == [0, 1, 2, 3, 4, 5]
    np.testing.assert_array_equal(sheet.image(30.0), contact_sheet(frames, 30.0, (2, 3)))


def test_image_twice_is_the_same_and_no_frames_is_an_error():
    sheet = ContactSheet((1, 3))
    with pytest.raises(ValueError, match="no frames"):
        sheet.picks()
    sheet.add(_frame(100))
    first = sheet.image(30.0)
    np.testing.assert_array_equal(first, sheet.image(30.0))  # labels drawn on copies
    assert first.shape == (24, 96, 3)
