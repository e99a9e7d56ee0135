import gymnasium as gym
import numpy as np
import toy_adversarial_env as toy
from stable_baselines3.common.vec_env import DummyVecEnv

from hoi_agents.adversarial.latents import LatentVecEnvWrapper, normalize_latents, sample_latents


def test_sample_latents_uniform_on_sphere(rng):
    z = sample_latents(20000, 64, rng)
    assert z.shape == (20000, 64) and z.dtype == np.float32
    np.testing.assert_allclose(np.linalg.norm(z, axis=1), 1.0, atol=1e-5)
    assert np.abs(z.mean(0)).max() < 0.03  # uniform on the sphere: zero mean
    # each coordinate has variance 1/dim
    np.testing.assert_allclose(z.var(0).mean(), 1 / 64, rtol=0.05)
    np.testing.assert_allclose(np.linalg.norm(normalize_latents(3 * z[:5]), axis=1), 1.0, atol=1e-6)


def _wrapped(n_envs=3, seed=0, **kw):
    venv = DummyVecEnv([lambda: gym.make(toy.MODULE_ENV_ID) for _ in range(n_envs)])
    venv.seed(seed)
    return LatentVecEnvWrapper(venv, seed=seed, **kw)


def test_wrapper_resampling_intervals_and_episode_start():
    env = _wrapped(dim=8)
    obs = env.reset()
    assert obs.shape == (3, 4 + 8)
    np.testing.assert_array_equal(obs[:, 4:], env.latents)
    runs = []
    current = np.ones(3, int)
    prev = env.latents
    for _ in range(600):
        obs, _, dones, infos = env.step(np.zeros((3, 2), np.float32))
        np.testing.assert_array_equal(env.step_latents, prev)  # latent the action used
        for i in np.flatnonzero(dones):  # terminal obs carries the latent of the final step
            np.testing.assert_array_equal(infos[i]["terminal_observation"][4:], prev[i])
        new = env.latents
        changed = np.any(new != prev, axis=1)
        assert np.all(changed[dones]), "latent must be resampled at episode start"
        for i in range(3):
            if changed[i] and not dones[i]:
                runs.append(current[i])
            current[i] = 1 if changed[i] else current[i] + 1
        np.testing.assert_array_equal(obs[:, 4:], new)
        prev = new
    runs = np.array(runs)
    assert runs.min() >= 1 and runs.max() <= 150
    assert env.steps_left.min() >= 0


def test_wrapper_interval_bounds_respected():
    env = _wrapped(n_envs=2, dim=4, steps_min=3, steps_max=5)
    env.reset()
    seen = np.zeros(2, int)
    prev = env.latents
    lengths = []
    for _ in range(200):
        _, _, dones, _ = env.step(np.zeros((2, 2), np.float32))
        seen += 1
        changed = np.any(env.latents != prev, axis=1)
        for i in np.flatnonzero(changed & ~dones):
            lengths.append(seen[i])
        seen[changed] = 0
        prev = env.latents
    assert set(lengths) <= {3, 4, 5} and len(set(lengths)) == 3


def test_wrapper_deterministic_with_seed():
    a, b = _wrapped(seed=7, dim=4), _wrapped(seed=7, dim=4)
    np.testing.assert_array_equal(a.reset(), b.reset())
    for _ in range(50):
        act = np.full((3, 2), 0.3, np.float32)
        np.testing.assert_array_equal(a.step(act)[0], b.step(act)[0])
    assert not np.array_equal(_wrapped(seed=8, dim=4).reset(), _wrapped(seed=7, dim=4).reset())
