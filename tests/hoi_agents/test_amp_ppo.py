import csv
import dataclasses
import threading

import gymnasium as gym
import numpy as np
import pytest
import torch as th
import toy_adversarial_env as toy
from stable_baselines3 import PPO
from stable_baselines3.common.logger import configure
from stable_baselines3.common.utils import obs_as_tensor
from stable_baselines3.common.vec_env import DummyVecEnv

from hoi_agents.adversarial.amp_ppo import AdversarialPPO
from hoi_agents.adversarial.discriminator import demo_constant_mask
from hoi_agents.adversarial.latents import LatentVecEnvWrapper, sample_latents
from hoi_agents.adversarial.policy_inputs import LatentPolicyInput
from hoi_agents.adversarial.policy_losses import bounds_loss, diversity_bonus
from hoi_agents.adversarial.ppo_update import adapt_learning_rate, ppo_update
from hoi_agents.adversarial.style_rewards import encoder_reward, style_reward
from hoi_agents.training.config import (
    AdversarialConfig,
    DiscConfig,
    DiversityConfig,
    LatentConfig,
    PolicyConfig,
    RewardConfig,
)

DIM = 4
GAMMA, LAM = 0.9, 0.8


def make_env(n_envs=2, reward="zero", max_steps=1000, seed=0):
    venv = DummyVecEnv(
        [lambda: gym.make(toy.MODULE_ENV_ID, reward=reward, max_episode_steps=max_steps)] * n_envs
    )
    venv.seed(seed)
    return LatentVecEnvWrapper(venv, dim=DIM, seed=seed)


def make_model(env, rewards=None, demo=True, n_steps=16, diversity=0.01, policy=None,
               demo_source=None):  # fmt: skip
    adv = AdversarialConfig(
        latent=LatentConfig(dim=DIM),
        disc=DiscConfig(hidden=(8, 8, 8), learning_rate=1e-3, batch_size=16, minibatches=2,
                        replay_capacity=256, replay_keep_prob=1.0),
        rewards=rewards or RewardConfig(),
        diversity=DiversityConfig(weight=diversity),
        policy=policy or PolicyConfig(),
    )  # fmt: skip
    return AdversarialPPO(
        "MlpPolicy",
        env,
        adversarial=adv,
        demo_source=demo_source or (toy.demo_source("hand", 1) if demo else None),
        n_steps=n_steps,
        batch_size=16,
        n_epochs=1,
        gamma=GAMMA,
        gae_lambda=LAM,
        policy_kwargs={"net_arch": [8]},
        seed=0,
    )


def collect(model):
    _, cb = model._setup_learn(model.n_steps * model.n_envs, callback=None)
    cb.on_training_start(locals(), globals())
    assert model.collect_rollouts(model.env, cb, model.rollout_buffer, model.n_steps)
    with th.no_grad():
        last_values = model.policy.predict_values(obs_as_tensor(model._last_obs, "cpu"))
    return last_values.numpy().ravel(), model._last_episode_starts.astype(np.float32)


def gae_returns(rewards, values, starts, last_values, dones):
    adv, last = np.zeros_like(rewards), 0.0
    for t in reversed(range(rewards.shape[0])):
        if t == rewards.shape[0] - 1:
            nonterm, next_v = 1.0 - dones, last_values
        else:
            nonterm, next_v = 1.0 - starts[t + 1], values[t + 1]
        delta = rewards[t] + GAMMA * next_v * nonterm - values[t]
        last = delta + GAMMA * LAM * nonterm * last
        adv[t] = last
    return adv + values


def constant_logits(model, logit):
    with th.no_grad():
        model.discriminator.disc_head.weight.zero_()
        model.discriminator.disc_head.bias.fill_(logit)


def test_relabelled_rewards_reach_returns():
    # env reward 0, style reward constant c: a callback-only relabel would leave returns ~ 0.
    model = make_model(make_env(), RewardConfig(task=0.0, style=1.0, enc=0.0))
    constant_logits(model, 1.5)
    c = float(style_reward(np.array([1.5]), 2.0)[0])
    last_values, dones = collect(model)
    buf = model.rollout_buffer
    np.testing.assert_allclose(buf.rewards, c, rtol=1e-6)
    expected = gae_returns(buf.rewards, buf.values, buf.episode_starts, last_values, dones)
    np.testing.assert_allclose(buf.returns, expected, rtol=1e-5, atol=1e-5)
    zero_reward = gae_returns(
        np.zeros_like(buf.rewards), buf.values, buf.episode_starts, last_values, dones
    )
    assert np.all(buf.returns - zero_reward > 0.9 * c)  # the first step alone adds c
    np.testing.assert_allclose(buf.advantages, buf.returns - buf.values, rtol=1e-5, atol=1e-6)


@pytest.mark.parametrize(("reward", "w_task"), [("zero", 0.0), ("one", 0.5)])
def test_timeout_bootstrap_preserved(reward, w_task):
    model = make_model(make_env(reward=reward, max_steps=5), RewardConfig(w_task, 1.0, 0.0))
    constant_logits(model, 0.0)
    v = 3.0
    with th.no_grad():  # V(s) == v everywhere
        model.policy.value_net.weight.zero_()
        model.policy.value_net.bias.fill_(v)
    collect(model)
    c = w_task * 1.0 * (reward == "one") + 2.0 * np.log(2.0)
    truncated = np.zeros(model.n_steps, bool)
    truncated[[4, 9, 14]] = True  # episodes of exactly 5 steps
    r = model.rollout_buffer.rewards
    np.testing.assert_allclose(r[~truncated], c, rtol=1e-5)
    np.testing.assert_allclose(r[truncated], c + GAMMA * v, rtol=1e-5)


def test_transitions_and_latents_align_with_rollout_buffer():
    model = make_model(make_env(max_steps=6), RewardConfig(0.0, 0.0, 1.0))
    collect(model)
    buf, ro = model.rollout_buffer, model.last_rollout
    trans = ro["transitions"].reshape(model.n_steps, model.n_envs, 8)
    np.testing.assert_allclose(trans[..., :4], buf.observations[..., :4])  # φ(s_t) = obs_t
    starts = buf.episode_starts.astype(bool)
    cont = ~starts[1:]  # step t did not end an episode
    np.testing.assert_allclose(trans[:-1, ..., 4:][cont], buf.observations[1:, ..., :4][cont])
    z = ro["latents"].reshape(model.n_steps, model.n_envs, DIM)
    np.testing.assert_allclose(z, buf.observations[..., 4:])
    with th.no_grad():
        q = model.discriminator.encode(th.as_tensor(ro["transitions"])).numpy()
    expected = encoder_reward(ro["latents"], q).reshape(model.n_steps, model.n_envs)
    # truncated steps (5, 11) also carry SB3's bootstrap; compare the others
    np.testing.assert_allclose(buf.rewards[:-1][cont], expected[:-1][cont], rtol=1e-5, atol=1e-6)
    assert np.all(~cont[[5, 11]]) and np.any(expected > 0)


def test_task_reward_only_is_plain_ppo():
    model = make_model(make_env(reward="neg_dist"), RewardConfig(task_reward_only=True), demo=False)
    before = {k: v.clone() for k, v in model.discriminator.state_dict().items()}
    collect(model)
    trans = model.last_rollout["transitions"].reshape(model.n_steps, model.n_envs, 8)
    np.testing.assert_allclose(
        model.rollout_buffer.rewards, -np.linalg.norm(trans[..., 4:6], axis=-1), rtol=1e-5
    )
    model.learn(2 * model.n_steps * model.n_envs, reset_num_timesteps=False)
    for k, v in model.discriminator.state_dict().items():
        th.testing.assert_close(v, before[k])


def test_diversity_bonus_and_its_gradient_vanish_when_policy_ignores_latent():
    model = make_model(make_env())
    with th.no_grad():
        model.policy.mlp_extractor.policy_net[0].weight[:, -DIM:] = 0.0
    rng = np.random.default_rng(0)
    obs = np.concatenate([rng.normal(size=(32, 4)), sample_latents(32, DIM, rng)], 1)
    obs = th.as_tensor(obs, dtype=th.float32)
    mu = model.policy.get_distribution(obs).distribution.mean
    bonus = diversity_bonus(model.policy, obs, mu, DIM, np.random.default_rng(0))
    assert float(bonus.detach().abs().max()) == pytest.approx(0.0, abs=1e-7)
    # The objective (1 - bonus)^2 is at a stationary point: its gradient is zero.
    (1.0 - bonus).square().mean().backward()
    grads = [p.grad for p in model.policy.parameters() if p.grad is not None]
    assert grads and max(float(g.abs().max()) for g in grads) < 1e-6
    # Once z moves the actions the bonus is positive and has a gradient.
    model.policy.zero_grad()
    with th.no_grad():
        model.policy.mlp_extractor.policy_net[0].weight[:, -DIM:] = 1.0
    mu = model.policy.get_distribution(obs).distribution.mean
    bonus = diversity_bonus(model.policy, obs, mu, DIM, np.random.default_rng(0))
    (1.0 - bonus).square().mean().backward()
    assert float(bonus.detach().min()) >= 0 and float(bonus.detach().mean()) > 1e-5
    assert (
        max(float(p.grad.abs().max()) for p in model.policy.parameters() if p.grad is not None)
        > 1e-4
    )


def test_diversity_bonus_with_drawn_alternate_latents_equals_its_own_draw():
    model = make_model(make_env())
    rng = np.random.default_rng(0)
    obs = np.concatenate([rng.normal(size=(8, 4)), sample_latents(8, DIM, rng)], 1)
    obs = th.as_tensor(obs, dtype=th.float32)
    mu = model.policy.get_distribution(obs).distribution.mean
    own = diversity_bonus(model.policy, obs, mu, DIM, np.random.default_rng(3))
    alt = sample_latents(8, DIM, np.random.default_rng(3))
    assert th.equal(own, diversity_bonus(model.policy, obs, mu, DIM, alt_latents=alt))
    with pytest.raises(ValueError, match="exactly one"):
        diversity_bonus(model.policy, obs, mu, DIM)
    with pytest.raises(ValueError, match="shape"):
        diversity_bonus(model.policy, obs, mu, DIM, alt_latents=alt[:4])


def _trained_three_updates(concurrent: bool):
    model = make_model(make_env(reward="neg_dist", max_steps=7), diversity=0.5)
    model.concurrent_updates = concurrent
    model.batch_size, model.n_epochs = 12, 2  # minibatches of 12, 12 and 8 rows
    model.set_logger(configure(None, []))
    model.learn(3 * model.n_steps * model.n_envs)
    return model


def _update_threads() -> set[threading.Thread]:
    return {t for t in threading.enumerate() if t.name.startswith("disc-update")}


def test_concurrent_updates_equal_sequential_updates_bitwise():
    before = _update_threads()
    seq = _trained_three_updates(concurrent=False)
    assert not _update_threads() - before  # the sequential updates start no thread
    con = _trained_three_updates(concurrent=True)
    assert len(_update_threads() - before) == 1  # the discriminator's update thread
    for name in ("policy", "discriminator"):
        _assert_same(getattr(seq, name).state_dict(), getattr(con, name).state_dict(), name)
    for name in ("disc_optimizer", "enc_optimizer"):
        _assert_same(getattr(seq, name).state_dict(), getattr(con, name).state_dict(), name)
    _assert_same(seq.policy.optimizer.state_dict(), con.policy.optimizer.state_dict())
    assert np.array_equal(seq.agent_replay.oldest_first(), con.agent_replay.oldest_first())
    assert seq.adversarial_rng.bit_generator.state == con.adversarial_rng.bit_generator.state
    logged_seq, logged_con = seq.logger.name_to_value, con.logger.name_to_value
    assert "disc/loss" in logged_con and "train/diversity_bonus" in logged_con
    assert {k: v for k, v in logged_seq.items() if not k.startswith("time/")} == {
        k: v for k, v in logged_con.items() if not k.startswith("time/")
    }


def test_built_models_update_concurrently_with_more_than_one_worker():
    from hoi_agents.training.config_files import load_config
    from hoi_agents.training.run import build_env, build_model

    cfg = load_config("hand_smoke").replace(
        rewards={"task_reward_only": True}, env={"n_envs": 2, "n_workers": 1}
    )
    env = build_env(cfg)
    try:
        for workers in (1, 2):
            model = build_model(cfg.replace(env={"n_workers": workers}), env, None)
            assert model.concurrent_updates == (workers > 1)
    finally:
        env.close()


def test_bounds_loss_analytic():
    mu = th.tensor([[0.5, -0.2], [1.5, -3.0]])
    assert float(bounds_loss(mu)) == pytest.approx((0.0 + 0.25 + 4.0) / 2)


def test_ppo_update_equals_sb3_when_extra_terms_are_off():
    off = PolicyConfig(bounds_coef=0.0, normalize_obs=False)
    model = make_model(make_env(reward="neg_dist"), diversity=0.0, policy=off)
    model.n_epochs = 3
    collect(model)
    state = {k: v.clone() for k, v in model.policy.state_dict().items()}
    opt = model.policy.optimizer.state_dict()
    np.random.seed(5)  # noqa: NPY002  (SB3 shuffles minibatches with np.random)
    ppo_update(model)
    ours = {k: v.clone() for k, v in model.policy.state_dict().items()}
    model.policy.load_state_dict(state)
    model.policy.optimizer.load_state_dict(opt)
    np.random.seed(5)  # noqa: NPY002  (SB3 shuffles minibatches with np.random)
    PPO.train(model)
    _assert_same(ours, model.policy.state_dict())
    assert any(not th.equal(state[k], ours[k]) for k in state)


def test_extra_terms_change_the_update_and_are_logged(tmp_path):
    model = make_model(make_env(reward="neg_dist"), diversity=0.5)
    model.set_logger(configure(str(tmp_path / "log"), ["csv"]))
    collect(model)
    state = {k: v.clone() for k, v in model.policy.state_dict().items()}
    np.random.seed(5)  # noqa: NPY002  (SB3 shuffles minibatches with np.random)
    model.train()
    values = model.logger.name_to_value
    assert values["train/diversity_bonus"] >= 0 and "train/bounds_loss" in values
    with_terms = {k: v.clone() for k, v in model.policy.state_dict().items()}
    model.policy.load_state_dict(state)
    np.random.seed(5)  # noqa: NPY002  (SB3 shuffles minibatches with np.random)
    ppo_update(model)
    assert any(
        not th.equal(with_terms[k], v)
        for k, v in model.policy.state_dict().items()
        if "norm" not in k
    )


def test_kl_adaptive_learning_rate_rule():
    assert adapt_learning_rate(1e-4, 0.05, 0.01, 1e-6, 1e-3) == pytest.approx(1e-4 / 1.5)
    assert adapt_learning_rate(1e-4, 0.001, 0.01, 1e-6, 1e-3) == pytest.approx(1.5e-4)
    assert adapt_learning_rate(1e-4, 0.01, 0.01, 1e-6, 1e-3) == 1e-4
    assert adapt_learning_rate(9e-4, 0.0, 0.01, 1e-6, 1e-3) == 1e-3
    assert adapt_learning_rate(1e-6, 1.0, 0.01, 1e-6, 1e-3) == 1e-6


def test_kl_adaptive_lr_moves_and_persists(tmp_path):
    cfg = PolicyConfig(kl_adaptive_target=1e-9)  # any real update overshoots: lr shrinks
    model = make_model(make_env(reward="neg_dist"), policy=cfg)
    model.learn(2 * model.n_steps * model.n_envs)
    assert model.adaptive_lr < model.learning_rate
    assert model.policy.optimizer.param_groups[0]["lr"] == pytest.approx(model.adaptive_lr)
    model.save(tmp_path / "m.zip")
    loaded = AdversarialPPO.load(tmp_path / "m.zip", env=make_env(), demo_source=model.demo_source)
    assert loaded.adaptive_lr == model.adaptive_lr


def test_observation_normalisation_learns_and_travels(tmp_path):
    model = make_model(make_env(reward="neg_dist"))
    ext = model.policy.features_extractor
    assert isinstance(ext, LatentPolicyInput) and float(ext.obs_norm.count) == 0
    model.learn(2 * model.n_steps * model.n_envs)
    obs = model.rollout_buffer.observations.reshape(-1, 4 + DIM)
    assert float(ext.obs_norm.count) == 2 * obs.shape[0]
    # The latent passes through unnormalised; the observation is standardised.
    x = th.as_tensor(obs[:5])
    out = ext(x)
    np.testing.assert_allclose(out[:, 4:].numpy(), obs[:5, 4:], rtol=1e-6)
    mean, std = ext.obs_norm.mean.numpy(), np.sqrt(ext.obs_norm.var.numpy() + 1e-5)
    np.testing.assert_allclose(
        out[:, :4].numpy(), np.clip((obs[:5, :4] - mean) / std, -5, 5), rtol=1e-4, atol=1e-5
    )
    model.save(tmp_path / "m.zip")
    loaded = AdversarialPPO.load(tmp_path / "m.zip")
    th.testing.assert_close(loaded.policy.features_extractor.obs_norm.mean, ext.obs_norm.mean)


def test_latent_scale_and_embedding_shape_the_input():
    space = gym.spaces.Box(-np.inf, np.inf, (4 + DIM,), np.float32)
    x = th.as_tensor(np.random.default_rng(0).normal(size=(3, 4 + DIM)), dtype=th.float32)
    scaled = LatentPolicyInput(space, DIM, normalize_obs=False, latent_scale=4.0)
    np.testing.assert_allclose(scaled(x)[:, 4:].numpy(), 4.0 * x[:, 4:].numpy(), rtol=1e-6)
    embedded = LatentPolicyInput(space, DIM, latent_embed=(8, 3))
    assert embedded.features_dim == 4 + 3 and embedded(x).shape == (3, 7)
    assert float(embedded(x)[:, 4:].detach().abs().max()) <= 1.0  # tanh output
    with pytest.raises(ValueError, match="latent_dim"):
        LatentPolicyInput(space, 4 + DIM)


def test_demo_constant_features_are_masked_and_saved(tmp_path):
    class HalfConstantDemo:
        def sample(self, n, rng):
            x = toy.demo_source("hand", 1).sample(n, rng)
            x[:, [2, 6]] = 0.25  # vx never changes in the demos
            return x

    model = make_model(make_env(), demo_source=HalfConstantDemo())
    assert model.disc_input_mask.tolist() == [True, True, False, True, True, True, False, True]
    assert model.discriminator.input_dim == 6
    model.learn(model.n_steps * model.n_envs)
    model.save(tmp_path / "m.zip")
    loaded = AdversarialPPO.load(tmp_path / "m.zip")
    np.testing.assert_array_equal(loaded.disc_input_mask, model.disc_input_mask)
    x = th.as_tensor(np.random.default_rng(0).normal(size=(4, 8)), dtype=th.float32)
    th.testing.assert_close(loaded.discriminator.disc_logits(x), model.discriminator.disc_logits(x))
    y = x.clone()
    y[:, [2, 6]] += 10.0  # masked features do not change the output
    th.testing.assert_close(
        loaded.discriminator.disc_logits(y), loaded.discriminator.disc_logits(x)
    )
    assert demo_constant_mask(np.ones((5, 3))).tolist() == [False] * 3


def _assert_same(a, b, path="") -> None:
    if isinstance(a, th.Tensor):
        assert th.equal(a, b), path
    elif isinstance(a, dict):
        assert a.keys() == b.keys(), path
        for k in a:
            _assert_same(a[k], b[k], f"{path}.{k}")
    elif isinstance(a, list | tuple):
        assert len(a) == len(b), path
        for i, (x, y) in enumerate(zip(a, b)):
            _assert_same(x, y, f"{path}[{i}]")
    else:
        assert a == b, path


def test_learn_logs_and_save_load_round_trip(tmp_path):
    model = make_model(make_env(reward="neg_dist", max_steps=7))
    model.set_logger(configure(str(tmp_path / "log"), ["csv"]))
    model.learn(3 * model.n_steps * model.n_envs)
    with open(tmp_path / "log" / "progress.csv") as fh:
        keys = set(next(csv.reader(fh)))
    expected_keys = (
        "reward/task", "reward/style", "reward/enc", "reward/total", "disc/agent_acc",
        "disc/demo_acc", "disc/grad_penalty", "disc/loss", "disc/agent_logit",
        "enc/alignment", "enc/loss", "train/approx_kl", "train/diversity_loss",
        "train/diversity_bonus", "train/bounds_loss", "train/approx_kl_update",
    )  # fmt: skip
    for key in expected_keys:
        assert key in keys, key
    assert float(model.discriminator.input_norm.count) > 0
    model.run_config = {"name": "x", "nested": {"a": [1, 2]}}
    model.save(tmp_path / "m.zip")
    loaded = AdversarialPPO.load(tmp_path / "m.zip", env=make_env(), demo_source=model.demo_source)
    for name in ("policy", "discriminator"):
        _assert_same(getattr(model, name).state_dict(), getattr(loaded, name).state_dict(), name)
    _assert_same(model.policy.optimizer.state_dict(), loaded.policy.optimizer.state_dict())
    _assert_same(model.disc_optimizer.state_dict(), loaded.disc_optimizer.state_dict())
    _assert_same(model.enc_optimizer.state_dict(), loaded.enc_optimizer.state_dict())
    assert loaded.disc_optimizer.state_dict()["state"], "optimiser state must not be empty"
    assert loaded.adversarial == model.adversarial and dataclasses.is_dataclass(loaded.adversarial)
    assert loaded.run_config == model.run_config and loaded.disc_obs_dim == 4
    assert loaded.num_timesteps == model.num_timesteps
    loaded.learn(model.n_steps * model.n_envs, reset_num_timesteps=False)  # trains on after load
    assert loaded.num_timesteps == model.num_timesteps + model.n_steps * model.n_envs
