"""The shipped cpu priors load as frozen priors and act in their environments."""

from __future__ import annotations

import json

import gymnasium as gym
import numpy as np
import pytest

from hoi_agents.adversarial.latents import sample_latents
from hoi_agents.training.pretrained import PRETRAINED_DIR, prior_path
from hoi_agents.training.prior import load_prior


@pytest.mark.parametrize(
    ("kind", "env_id"), [("hand", "hoi_envs:HandPrior-v0"), ("body", "hoi_envs:BodyPrior-v0")]
)
def test_shipped_prior_acts(kind, env_id):
    prior = load_prior(prior_path(kind))
    env = gym.make(env_id)
    obs, _ = env.reset(seed=0)
    z = sample_latents(1, prior.latent_dim, np.random.default_rng(0))[0]
    action = prior(obs, z)
    assert action.shape == env.action_space.shape
    assert np.all(np.abs(action) <= 1.0)
    obs2, *_ = env.step(action)
    assert np.all(np.isfinite(obs2))
    # Deterministic: the same input gives the same action; another latent another action.
    np.testing.assert_array_equal(prior(obs, z), action)
    z2 = sample_latents(1, prior.latent_dim, np.random.default_rng(1))[0]
    assert not np.allclose(prior(obs, z2), action)
    report = json.loads((PRETRAINED_DIR / f"{kind}_cpu" / "report.json").read_text())
    assert report["kind"] == kind


def test_prior_path_errors():
    with pytest.raises(ValueError, match="kind"):
        prior_path("foot")


def test_shipped_tracker_follows_its_reference_better_than_zero_action():
    """The shipped motion tracker (``track_cpu``): loads, acts, and its report says it follows."""
    tracker = load_prior("track_cpu")
    assert tracker.train_env_id == "hoi_envs:BodyTracking-v0" and tracker.latent_dim == 1
    env = tracker.make_env()
    obs, _ = env.reset(seed=0)
    action = tracker(obs, np.array([1.0]))
    assert action.shape == (57,) and np.all(np.abs(action) <= 1.0)
    report = json.loads((PRETRAINED_DIR / "track_cpu" / "report.json").read_text())
    assert report["kind"] == "tracker"
    assert report["prior"]["followed_s"] > 2 * report["zero_action"]["followed_s"]
