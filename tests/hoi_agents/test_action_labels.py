import gymnasium as gym
import numpy as np
import pytest
import torch as th
import toy_adversarial_env as toy
from gymnasium import spaces
from stable_baselines3.common.buffers import RolloutBuffer
from stable_baselines3.common.logger import configure
from stable_baselines3.common.vec_env import DummyVecEnv

from hoi_agents.adversarial.action_labels import (
    ActionLabelCollector,
    IndexedRolloutBuffer,
    label_loss,
)
from hoi_agents.adversarial.amp_ppo import AdversarialPPO
from hoi_agents.adversarial.latents import LatentVecEnvWrapper
from hoi_agents.training.config import (
    AdversarialConfig,
    DiscConfig,
    LatentConfig,
    PolicyConfig,
    RewardConfig,
)

DIM = 4


def test_label_loss_sums_the_labelled_entries_and_averages_rows():
    mean = th.tensor([[0.5, 1.0, -1.0], [0.0, 0.0, 2.0]])
    labels = th.tensor([[0.0, float("nan"), 0.0], [float("nan")] * 3])
    # Row 0: 0.5^2 + 1^2; row 1: nothing labelled.
    assert label_loss(mean, labels).item() == pytest.approx((0.25 + 1.0 + 0.0) / 2)
    assert label_loss(mean, th.full((2, 3), float("nan"))).item() == 0.0


def test_label_loss_gradient_reaches_only_labelled_entries():
    mean = th.zeros(1, 2, requires_grad=True)
    label_loss(mean, th.tensor([[1.0, float("nan")]])).backward()
    assert mean.grad.tolist() == [[-2.0, 0.0]]


def _infos(values):
    return [{"drive_action": np.array(v, np.float32)} for v in values]


def test_collector_labels_each_row_with_the_state_the_action_was_chosen_in():
    c = ActionLabelCollector(2)
    c.start(_infos([[0.0], [10.0]]))
    c.begin_rollout(3)
    c.record(0, _infos([[1.0], [11.0]]), np.array([False, False]), _infos([[-1], [-1]]))
    # Env 1's episode ends at step 1: its next row is labelled from the reset info.
    c.record(1, _infos([[2.0], [12.0]]), np.array([False, True]), _infos([[-1], [20.0]]))
    c.record(2, _infos([[3.0], [21.0]]), np.array([False, False]), _infos([[-1], [-1]]))
    assert c.labels[:, :, 0].tolist() == [[0, 10], [1, 11], [2, 20]]


def test_collector_flat_order_is_the_rollout_buffers():
    c = ActionLabelCollector(3)
    c.start(_infos([[0.0, 0.0]] * 3))
    c.begin_rollout(4)
    c.labels[:] = np.arange(4 * 3 * 2, dtype=np.float32).reshape(4, 3, 2)
    np.testing.assert_array_equal(c.flat(), RolloutBuffer.swap_and_flatten(c.labels))


def test_collector_errors_name_the_key_and_the_fix():
    c = ActionLabelCollector(1)
    with pytest.raises(RuntimeError, match="start"):
        c.begin_rollout(2)
    with pytest.raises(KeyError, match=r"drive_action.*report_actions"):
        c.start([{"disc_obs": np.zeros(2)}])


def test_indexed_buffer_gives_sb3s_samples_and_remembers_their_rows():
    box = spaces.Box(-1, 1, (2,))
    bufs = [cls(4, box, box, n_envs=2) for cls in (RolloutBuffer, IndexedRolloutBuffer)]
    rng = np.random.default_rng(0)
    rows = [(rng.normal(size=(2, 2)), rng.normal(size=(2, 2)), rng.normal(size=2))
            for _ in range(4)]  # fmt: skip
    for buf in bufs:
        for obs, act, rew in rows:
            buf.add(obs, act, rew, np.zeros(2), th.zeros(2), th.zeros(2))
        buf.compute_returns_and_advantage(th.zeros(2), np.zeros(2))
    np.random.seed(3)  # noqa: NPY002  (SB3 shuffles minibatches with np.random)
    plain = list(bufs[0].get(3))
    np.random.seed(3)  # noqa: NPY002
    indexed = bufs[1]
    flat_obs = RolloutBuffer.swap_and_flatten(np.stack([r[0] for r in rows]))
    for a, b in zip(plain, indexed.get(3), strict=True):
        assert th.equal(a.observations, b.observations) and th.equal(a.actions, b.actions)
        np.testing.assert_allclose(b.observations.numpy(), flat_obs[indexed.last_indices])


def _model(coef, labels=True, n_envs=2):
    venv = DummyVecEnv([lambda: gym.make(toy.MODULE_ENV_ID, reward="zero", labels=labels)] * n_envs)
    venv.seed(0)
    adv = AdversarialConfig(
        latent=LatentConfig(dim=DIM),
        disc=DiscConfig(hidden=(8, 8, 8), batch_size=16, minibatches=1, replay_capacity=256),
        rewards=RewardConfig(task=1.0, style=0.0, enc=0.0),
        policy=PolicyConfig(drive_bc_coef=coef),
    )
    return AdversarialPPO(
        "MlpPolicy", LatentVecEnvWrapper(venv, dim=DIM, seed=0), adversarial=adv,
        demo_source=toy.demo_source("hand", 1), n_steps=32, batch_size=32, n_epochs=4,
        learning_rate=3e-3, policy_kwargs={"net_arch": [32]}, seed=0,
    )  # fmt: skip


def _teacher_gap(model, n=200):
    """Mean squared gap of the policy's mean first action to the teacher's, on fresh states."""
    rng = np.random.default_rng(1)
    pos = rng.uniform(-1.0, 1.0, (n, 2))
    states = np.concatenate([pos, rng.uniform(-0.2, 0.2, (n, 2))], 1).astype(np.float32)
    z = rng.normal(size=(n, DIM)).astype(np.float32)
    obs = th.as_tensor(np.concatenate([states, z / np.linalg.norm(z, axis=1, keepdims=True)], 1))
    with th.no_grad():
        mean = model.policy.get_distribution(obs).distribution.mean[:, 0].numpy()
    target = np.array([toy.teacher_action(s)[0] for s in states])
    return float(np.mean((mean - target) ** 2))


def test_teacher_term_fits_the_labelled_actions_and_is_logged(tmp_path):
    model = _model(coef=5.0)
    model.set_logger(configure(str(tmp_path / "log"), ["csv"]))
    before = _teacher_gap(model)
    model.learn(32 * 2 * 12)
    after = _teacher_gap(model)
    # Zero env reward: only the teacher term moves the first action's mean towards -x.
    assert after < 0.2 * before, (before, after)
    assert model.logger.name_to_value["train/drive_bc_loss"] >= 0
    # Off: the same run does not fit the teacher.
    plain = _model(coef=0.0)
    plain.learn(32 * 2 * 12)
    assert _teacher_gap(plain) > 0.5 * before


def test_teacher_term_needs_the_envs_labels():
    with pytest.raises(KeyError, match="drive_action"):
        _model(coef=1.0, labels=False).learn(64)


def test_teacher_labels_are_not_saved_with_the_model(tmp_path):
    model = _model(coef=5.0)
    model.learn(64)
    model.save(tmp_path / "m.zip")
    loaded = AdversarialPPO.load(
        tmp_path / "m.zip", env=model.env, demo_source=toy.demo_source("hand", 1)
    )
    assert loaded.adversarial.policy.drive_bc_coef == 5.0
    assert isinstance(loaded.rollout_buffer, IndexedRolloutBuffer)
    loaded.learn(64)  # collects its own labels
