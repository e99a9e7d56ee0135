import numpy as np
import pytest

from hoi_envs.metrics import ground


def _body(z_lowest: np.ndarray, rng: np.random.Generator) -> np.ndarray:
    """(T, 50, 3) points whose lowest point per frame is z_lowest."""
    pts = rng.uniform(0.0, 1.7, size=(len(z_lowest), 50, 3))
    pts[..., 2] += z_lowest[:, None]
    pts[:, 7, 2] = z_lowest
    return pts


def test_constants_pinned():
    assert ground.FOOT_SKATING_VELOCITY == 0.1
    assert ground.FOOT_CONTACT_HEIGHT == 0.05


def test_floating_body_has_gd_of_its_height(rng):
    gd = ground.ground_distance(_body(np.full(20, 0.03), rng))
    assert gd.gd == pytest.approx(0.03)
    assert gd.floating == pytest.approx(0.03)
    assert gd.penetration == 0.0
    assert gd.floating_frames == 1.0


def test_penetrating_body(rng):
    gd = ground.ground_distance(_body(np.full(10, -0.02), rng))
    assert gd.penetration == pytest.approx(0.02)
    assert gd.floating == 0.0
    assert gd.gd == pytest.approx(0.02)
    assert gd.penetrating_frames == 1.0


def test_mixed_split_adds_up_and_ground_offset():
    z = np.array([0.04, 0.0, -0.02, 0.0]) + 0.5
    gd = ground.ground_distance(z, ground_z=0.5)
    assert gd.floating == pytest.approx(0.01)
    assert gd.penetration == pytest.approx(0.005)
    assert gd.gd == pytest.approx(0.015)
    assert gd.floating_frames == 0.25 and gd.penetrating_frames == 0.25


def _foot(track: np.ndarray) -> np.ndarray:
    """Foot points (T, 3, 3): the track plus two points above it."""
    offsets = np.array([[0.0, 0.0, 0.0], [0.0, 0.0, 0.05], [0.1, 0.0, 0.08]])
    return track[:, None, :] + offsets


def test_sliding_foot_in_contact_skates():
    t = np.arange(31) / 30.0
    track = np.stack([0.3 * t, np.zeros_like(t), np.full_like(t, 0.01)], axis=1)  # 0.3 m/s
    assert ground.foot_skating(_foot(track), fps=30) == 1.0
    assert ground.foot_skating(track, fps=30) == 1.0


def test_lifted_fast_foot_and_planted_foot_do_not_skate():
    t = np.arange(31) / 30.0
    lifted = np.stack([1.0 * t, np.zeros_like(t), np.full_like(t, 0.2)], axis=1)
    planted = np.tile([0.2, 0.1, 0.0], (31, 1)) + 1e-4 * np.sin(t)[:, None]
    assert ground.foot_skating(_foot(lifted), fps=30) == 0.0
    assert ground.foot_skating(_foot(planted), fps=30) == 0.0


def test_half_sliding_sequence_and_vertical_motion():
    t = np.arange(21) / 30.0
    x = np.where(np.arange(21) < 10, 0.3 * t, 0.3 * t[10])
    track = np.stack([x, np.zeros_like(t), np.full_like(t, 0.0)], axis=1)
    assert ground.foot_skating(track, fps=30) == pytest.approx(0.5)
    rising = np.stack([np.zeros_like(t), np.zeros_like(t), 0.002 * np.arange(21)], axis=1)
    assert ground.foot_skating(rising, fps=30) == 0.0


def test_lowest_vertex_switch_is_not_a_velocity():
    # Heel lowest, then toe lowest, 20 cm apart, both planted: no skating.
    heel, toe = np.array([0.0, 0.0, 0.001]), np.array([0.2, 0.0, 0.002])
    frames = np.array([[heel, toe]] * 5 + [[heel + np.array([0, 0, 0.002]), toe]] * 5)
    assert ground.foot_skating(frames, fps=30) == 0.0


@pytest.mark.parametrize(
    ("call", "match"),
    [
        (lambda: ground.ground_distance(np.zeros((0,))), "heights_or_points"),
        (lambda: ground.ground_distance(np.zeros((3, 4))), r"\(T,\) or \(T, N, 3\)"),
        (lambda: ground.lowest_heights(np.zeros((3, 4, 2))), r"\(T, N, 3\)"),
        (lambda: ground.foot_skating(np.zeros((1, 3)), fps=30), "at least 2 frames"),
        (lambda: ground.foot_skating(np.zeros((5, 3)), fps=0), "fps"),
        (lambda: ground.foot_skating(np.zeros((5, 2)), fps=30), "foot"),
    ],
)
def test_errors(call, match):
    with pytest.raises(ValueError, match=match):
        call()
