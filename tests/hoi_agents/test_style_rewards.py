import numpy as np
import pytest

from hoi_agents.adversarial.style_rewards import (
    STYLE_EPS,
    encoder_reward,
    mix_rewards,
    style_reward,
)


def test_style_reward_at_half_is_log2():
    assert style_reward(np.array([0.0]), scale=1.0)[0] == pytest.approx(np.log(2.0), rel=1e-6)
    assert style_reward(np.array([0.0]), scale=2.0)[0] == pytest.approx(2 * np.log(2.0), rel=1e-6)


def test_style_reward_matches_definition_and_clamps():
    logits = np.array([-30.0, -2.0, 0.5, 3.0, 9.0, 50.0])
    d = 1.0 / (1.0 + np.exp(-logits))
    expected = -np.log(np.maximum(1.0 - d, STYLE_EPS))
    np.testing.assert_allclose(style_reward(logits, scale=1.0), expected, rtol=1e-5, atol=1e-7)
    # D -> 1 saturates at -log(1e-4)
    assert style_reward(np.array([100.0]), scale=1.0)[0] == pytest.approx(-np.log(1e-4), rel=1e-6)
    assert style_reward(np.array([-100.0]), scale=1.0)[0] == pytest.approx(0.0, abs=1e-12)


def test_encoder_reward_hand_computed():
    z = np.array([[1.0, 0.0], [1.0, 0.0], [0.6, 0.8]])
    q = np.array([[0.6, 0.8], [-1.0, 0.0], [0.6, 0.8]])
    np.testing.assert_allclose(encoder_reward(z, q), [0.6, 0.0, 1.0], rtol=1e-6)
    np.testing.assert_allclose(encoder_reward(z, q, scale=2.0), [1.2, 0.0, 2.0], rtol=1e-6)
    with pytest.raises(ValueError, match="shapes differ"):
        encoder_reward(z, q[:, :1])


def test_mix_rewards():
    out = mix_rewards(np.array([1.0]), np.array([2.0]), np.array([4.0]), 0.5, 0.25, 0.125)
    assert out[0] == pytest.approx(0.5 + 0.5 + 0.5)
