"""``hoi_agents.load_prior``: shipped priors, run folders and checkpoint files."""

from __future__ import annotations

from pathlib import Path

import gymnasium as gym
import numpy as np
import pytest
import toy_adversarial_env as toy

import hoi_agents
from hoi_agents.adversarial.latents import sample_latents
from hoi_agents.adversarial.style_rewards import style_reward
from hoi_agents.training.checkpoint import latest_checkpoint
from hoi_agents.training.prior import load_prior, resolve_checkpoint
from hoi_agents.training.run import run_training


@pytest.fixture(scope="module")
def toy_run(tmp_path_factory):
    model, run_dir = run_training(
        toy.toy_config(total_steps=256), tmp_path_factory.mktemp("runs"), progress_bar=False
    )
    return model, run_dir


@pytest.mark.parametrize(("kind", "env_id"), [("hand", "HandPrior-v0"), ("body", "BodyPrior-v0")])
def test_shipped_priors_load_by_name(kind, env_id):
    prior = hoi_agents.load_prior(kind)
    assert prior.kind == kind and prior.env_id.endswith(env_id)
    env = prior.make_env()
    obs, info = env.reset(seed=0)
    assert obs.shape == (prior.obs_dim,)
    assert np.asarray(info["disc_obs"]).shape == (prior.disc_obs_dim,)
    z = sample_latents(3, prior.latent_dim, np.random.default_rng(0))
    actions = prior(np.repeat(obs[None], 3, 0), 7.0 * z)  # unnormalised z is projected
    np.testing.assert_allclose(actions, prior(np.repeat(obs[None], 3, 0), z), atol=1e-6)
    assert actions.shape == (3, prior.act_dim) == (3, *env.action_space.shape)
    # Style reward on a batch of (φ(s), φ(s')) pairs: shape, range, and the 3-D form agrees.
    obs2, _, _, _, info2 = env.step(actions[0])
    pair = np.stack([info["disc_obs"], info2["disc_obs"]])[None]
    r = prior.style_reward(np.repeat(pair, 2, 0))
    assert r.shape == (2,) and np.all(r >= 0)
    np.testing.assert_allclose(r, prior.style_reward(pair.reshape(1, -1).repeat(2, 0)))


def test_load_prior_matches_the_model_and_discriminator(toy_run):
    model, run_dir = toy_run
    for spec in (run_dir, latest_checkpoint(run_dir), str(run_dir)):
        prior = load_prior(spec)
        assert (prior.latent_dim, prior.obs_dim, prior.act_dim) == (8, 4, 2)
        assert prior.env_id == toy.MODULE_ENV_ID and prior.env_kwargs == {}
        assert prior.disc_obs_dim == 4 and prior.transition_dim == 8
    rng = np.random.default_rng(1)
    obs, z = rng.normal(size=(6, 4)).astype(np.float32), sample_latents(6, 8, rng)
    expected, _ = model.predict(np.concatenate([obs, z], 1), deterministic=True)
    np.testing.assert_allclose(prior(obs, z), np.clip(expected, -1, 1), rtol=1e-5, atol=1e-6)
    x = rng.normal(size=(5, 8)).astype(np.float32)
    import torch as th

    with th.no_grad():
        logits = model.discriminator.disc_logits(th.as_tensor(x)).numpy()
    np.testing.assert_allclose(prior.style_reward(x), style_reward(logits, 2.0), rtol=1e-5)
    np.testing.assert_allclose(prior.style_reward(x, scale=1.0), style_reward(logits, 1.0))
    q = prior.encode(x)
    np.testing.assert_allclose(np.linalg.norm(q, axis=1), 1.0, rtol=1e-5)
    assert isinstance(prior.make_env().unwrapped, toy.ToyPointEnv)


def test_relative_paths_fall_back_to_the_shipped_priors_folder(tmp_path, monkeypatch):
    from hoi_agents.training.prior import PRETRAINED_DIR

    monkeypatch.chdir(tmp_path)  # nothing of that name here
    shipped = resolve_checkpoint("hoi_cpu/priors/body.zip")
    assert shipped == PRETRAINED_DIR / "hoi_cpu" / "priors" / "body.zip"
    assert resolve_checkpoint("body_cpu") == PRETRAINED_DIR / "body_cpu" / "checkpoint.zip"
    # A path of the working directory wins.
    (tmp_path / "hoi_cpu" / "priors").mkdir(parents=True)
    (tmp_path / "hoi_cpu" / "priors" / "body.zip").write_bytes(b"x")
    assert resolve_checkpoint("hoi_cpu/priors/body.zip") == Path("hoi_cpu/priors/body.zip")
    with pytest.raises(FileNotFoundError, match=r"and in .*pretrained"):
        resolve_checkpoint("no_such_prior.zip")


def test_load_prior_errors(tmp_path, toy_run):
    with pytest.raises(FileNotFoundError, match="neither"):
        resolve_checkpoint(tmp_path / "missing")
    with pytest.raises(FileNotFoundError, match="no checkpoints"):
        resolve_checkpoint(tmp_path)
    prior = load_prior(toy_run[1])
    with pytest.raises(ValueError, match=r"expected obs \(B, 4\)"):
        prior(np.zeros((2, 5)), np.zeros((2, 8)))
    with pytest.raises(ValueError, match="batch sizes differ"):
        prior(np.zeros((2, 4)), np.ones((3, 8)))
    with pytest.raises(ValueError, match="transitions must be"):
        prior.style_reward(np.zeros((2, 7)))
    assert isinstance(gym.make(toy.MODULE_ENV_ID).unwrapped, toy.ToyPointEnv)
