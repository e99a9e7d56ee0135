import numpy as np
import pytest
from scipy.spatial.transform import Rotation

from hoi_envs.metrics import smoothing


def test_default_sigma_pinned():
    assert smoothing.DEFAULT_SIGMA_FRAMES == 2.0


def test_constant_is_preserved_and_noise_reduced(rng):
    const = np.tile([0.1, -0.2, 1.0], (50, 1))
    np.testing.assert_allclose(smoothing.gaussian_smooth(const), const, atol=1e-12)
    noise = rng.normal(size=(2000, 3))
    smoothed = smoothing.gaussian_smooth(noise, 2.0)
    assert smoothed.var() < 0.25 * noise.var()
    assert smoothed.shape == noise.shape
    np.testing.assert_array_equal(smoothing.gaussian_smooth(noise, 0.0), noise)


def test_quaternion_sign_flips_are_harmless():
    q = Rotation.from_euler("xyz", [0.3, -0.2, 0.5]).as_quat()
    seq = np.tile(q, (20, 1))
    seq[1::2] *= -1.0  # same rotation, alternating sign
    out = smoothing.smooth_quaternions(seq)
    np.testing.assert_allclose(np.abs(out @ q), 1.0, atol=1e-9)
    np.testing.assert_allclose(np.linalg.norm(out, axis=-1), 1.0)


def test_axis_angle_smoothing_handles_the_pi_wrap(rng):
    axis = np.array([0.0, 0.0, 1.0])
    # Angles around pi: rotvecs jump between +pi*axis and -pi*axis representations.
    angles = np.pi + 0.01 * rng.normal(size=30)
    rotvecs = Rotation.from_rotvec(angles[:, None] * axis).as_rotvec()[:, None, :]
    out = smoothing.smooth_axis_angle(rotvecs)
    rel = Rotation.from_rotvec(out[:, 0]) * Rotation.from_rotvec(np.pi * axis).inv()
    assert rel.magnitude().max() < 0.03  # stays near the rotation by pi, no collapse to 0
    assert out.shape == rotvecs.shape


def test_errors():
    with pytest.raises(ValueError, match="sequence"):
        smoothing.gaussian_smooth(np.zeros((0, 3)))
    with pytest.raises(ValueError, match="sigma_frames"):
        smoothing.gaussian_smooth(np.zeros((5, 3)), -1.0)
    with pytest.raises(ValueError, match="quaternions"):
        smoothing.smooth_quaternions(np.zeros((5, 3)))
    with pytest.raises(ValueError, match="non-zero"):
        smoothing.smooth_quaternions(np.zeros((5, 4)))
    with pytest.raises(ValueError, match="rotvecs"):
        smoothing.smooth_axis_angle(np.zeros((5, 4)))
