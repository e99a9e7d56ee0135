"""NumPy copies of frozen prior networks equal the torch modules they copy."""

from __future__ import annotations

import numpy as np
import pytest
import torch as th
from gymnasium import spaces
from stable_baselines3.common.policies import ActorCriticPolicy
from torch import nn

from hoi_agents.adversarial.discriminator import DiscriminatorEncoder
from hoi_agents.adversarial.policy_inputs import LatentPolicyInput
from hoi_agents.training import numpy_nets
from hoi_agents.training.prior import load_prior


def _torch_mode(policy: ActorCriticPolicy, x: np.ndarray) -> np.ndarray:
    with th.no_grad():
        return policy.get_distribution(th.as_tensor(x)).mode().numpy()


def _policy(embed: tuple[int, ...], normalize: bool) -> ActorCriticPolicy:
    space = spaces.Box(-np.inf, np.inf, (12,), np.float32)
    pol = ActorCriticPolicy(
        space, spaces.Box(-1, 1, (3,), np.float32), lambda _: 1e-3, net_arch=[16, 16],
        features_extractor_class=LatentPolicyInput,
        features_extractor_kwargs={"latent_dim": 4, "normalize_obs": normalize,
                                   "latent_scale": 3.0, "latent_embed": embed},
    )  # fmt: skip
    ext = pol.pi_features_extractor
    ext.obs_norm.update(th.randn(64, 8, dtype=th.float64) * 3 + 1)
    return pol


@pytest.mark.parametrize("embed,normalize", [((), True), ((6, 5), True), ((), False)])
def test_actor_mean_equals_sb3_mode(embed, normalize):
    th.manual_seed(0)
    pol = _policy(embed, normalize)
    x = np.random.default_rng(0).normal(0, 2, (7, 12)).astype(np.float32)
    np.testing.assert_allclose(numpy_nets.actor_mean(pol)(x), _torch_mode(pol, x), atol=1e-5)


def test_disc_logits_equal_torch_with_and_without_a_mask():
    th.manual_seed(1)
    mask = th.tensor([True, False, True, True, False, True])
    for m in (None, mask):
        disc = DiscriminatorEncoder(6, 3, hidden=(8, 5), input_mask=m)
        disc.update_input_stats(th.randn(50, 6) * 2 - 1)
        x = np.random.default_rng(1).normal(0, 3, (9, 6)).astype(np.float32)
        with th.no_grad():
            want = disc.disc_logits(th.as_tensor(x)).numpy()
        got = numpy_nets.disc_logits(disc)(x)
        assert got.shape == (9,)
        np.testing.assert_allclose(got, want, atol=1e-5)


def test_running_norm_clips():
    disc = DiscriminatorEncoder(2, 1, hidden=(2,), norm_clip=2.0)
    out = numpy_nets.running_norm(disc.input_norm)(np.array([[100.0, -100.0]], np.float32))
    np.testing.assert_array_equal(out, [[2.0, -2.0]])


def test_unsupported_modules_are_refused():
    with pytest.raises(numpy_nets.UnsupportedModuleError, match="ELU"):
        numpy_nets.sequential(nn.Sequential(nn.Linear(2, 2), nn.ELU()))


@pytest.mark.parametrize("kind", ["hand", "body"])
def test_shipped_priors_use_the_numpy_copies_and_match_torch(kind):
    prior = load_prior(kind)
    assert prior.uses_numpy_copies
    rng = np.random.default_rng(2)
    obs = rng.normal(0, 1, (5, prior.obs_dim)).astype(np.float32)
    z = rng.normal(0, 1, (5, prior.latent_dim)).astype(np.float32)
    zn = z / np.linalg.norm(z, axis=1, keepdims=True)
    want = np.clip(_torch_mode(prior.policy, np.concatenate([obs, zn], 1)),
                   prior.action_low, prior.action_high)  # fmt: skip
    np.testing.assert_allclose(prior(obs, z), want, atol=1e-5)
    tr = rng.normal(0, 1, (4, prior.transition_dim)).astype(np.float32)
    with th.no_grad():
        logits = prior.discriminator.disc_logits(th.as_tensor(tr)).numpy()
    np.testing.assert_allclose(prior.disc_logits(tr), logits, atol=1e-4)


def test_prior_without_numpy_copies_keeps_the_torch_path():
    prior, torch_prior = load_prior("hand"), load_prior("hand", numpy_copies=False)
    assert not torch_prior.uses_numpy_copies
    rng = np.random.default_rng(3)
    obs = rng.normal(0, 1, (2, prior.obs_dim)).astype(np.float32)
    z = rng.normal(0, 1, (2, prior.latent_dim)).astype(np.float32)
    tr = rng.normal(0, 1, (2, prior.transition_dim)).astype(np.float32)
    np.testing.assert_allclose(torch_prior(obs, z), prior(obs, z), atol=1e-5)
    np.testing.assert_allclose(torch_prior.disc_logits(tr), prior.disc_logits(tr), atol=1e-4)
