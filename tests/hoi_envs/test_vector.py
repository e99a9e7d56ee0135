"""make_vec_env / MultiEnvSubprocVecEnv: the VecEnv contract, episode ends, seeding."""

from __future__ import annotations

import numpy as np
import pytest
from stable_baselines3.common.monitor import Monitor
from stable_baselines3.common.vec_env import DummyVecEnv, SubprocVecEnv, VecNormalize

import hoi_envs
from hoi_envs.vector import MultiEnvSubprocVecEnv, _split, make_vec_env

HAND = "hoi_envs:HandPrior-v0"


def _run(venv, steps, seed=0):
    rng = np.random.default_rng(seed)
    out = [venv.reset()]
    for _ in range(steps):
        a = rng.uniform(-0.5, 0.5, (venv.num_envs, *venv.action_space.shape))
        obs, rewards, dones, infos = venv.step(a)
        out.append(obs)
    return np.stack(out)


def test_split_is_contiguous_and_balanced():
    assert _split(5, 2) == [range(0, 3), range(3, 5)]
    assert _split(4, 4) == [range(i, i + 1) for i in range(4)]
    assert sum(len(r) for r in _split(17, 3)) == 17


def test_vec_env_contract_and_same_rollouts_as_dummy():
    venv = make_vec_env(HAND, n_envs=3, n_workers=2, seed=5)
    try:
        assert isinstance(venv, MultiEnvSubprocVecEnv) and venv.n_workers == 2
        assert venv.num_envs == 3 and venv.observation_space.shape == (192,)
        obs = venv.reset()
        assert obs.shape == (3, 192) and obs.dtype == np.float64
        obs, rewards, dones, infos = venv.step(np.zeros((3, 48)))
        assert rewards.shape == (3,) and dones.shape == (3,) and dones.dtype == bool
        assert len(infos) == 3 and all(i["disc_obs"].shape == (159,) for i in infos)
        # Per-env access by global index, across the two workers.
        assert venv.get_attr("reset_noise", indices=[2, 0]) == [0.1, 0.1]
        venv.set_attr("reset_noise", 0.0, indices=2)
        assert venv.get_attr("reset_noise") == [0.1, 0.1, 0.0]
        assert venv.env_method("get_wrapper_attr", "disc_obs_dim", indices=[1, 2]) == [159, 159]
        assert venv.env_is_wrapped(Monitor) == [True] * 3
        assert venv.has_attr("reference_poses")
        venv.seed(5)
        multi = _run(venv, 12)
    finally:
        venv.close()
    dummy = make_vec_env(HAND, n_envs=3, seed=5)
    assert isinstance(dummy, DummyVecEnv)
    dummy.seed(5)
    np.testing.assert_array_equal(multi, _run(dummy, 12))  # same seeds, same rollouts
    other = make_vec_env(HAND, n_envs=3, seed=6)
    assert not np.array_equal(multi[:2], _run(other, 1))


def test_episode_end_gives_terminal_observation_and_resets():
    venv = make_vec_env(HAND, n_envs=2, n_workers=2, seed=0,
                        env_kwargs={"max_episode_steps": 4})  # fmt: skip
    try:
        venv.reset()
        for _ in range(4):
            obs, _, dones, infos = venv.step(np.zeros((2, 48)))
        assert dones.all()
        for i in range(2):
            assert infos[i]["TimeLimit.truncated"]
            assert infos[i]["terminal_observation"].shape == (192,)
            assert not np.array_equal(infos[i]["terminal_observation"], obs[i])  # reset obs
            assert "disc_obs" in venv.reset_infos[i]
            assert infos[i]["episode"]["l"] == 4  # Monitor's episode record
        _, _, dones, _ = venv.step(np.zeros((2, 48)))
        assert not dones.any()
    finally:
        venv.close()


def test_subproc_stays_available_and_wrappers_compose():
    venv = make_vec_env(HAND, n_envs=2, n_workers=2, vec_env_cls="subproc")
    try:
        assert isinstance(venv, SubprocVecEnv)
        assert venv.reset().shape == (2, 192)
    finally:
        venv.close()
    norm = VecNormalize(make_vec_env(HAND, n_envs=2, n_workers=2, vec_env_cls="multi"))
    try:
        assert norm.reset().shape == (2, 192)
        norm.step(np.zeros((2, 48)))
    finally:
        norm.close()


def test_bad_arguments_are_refused():
    with pytest.raises(ValueError, match="n_workers must be in"):
        make_vec_env(HAND, n_envs=2, n_workers=3)
    with pytest.raises(ValueError, match="vec_env_cls must be one of"):
        make_vec_env(HAND, n_envs=2, vec_env_cls="threads")
    with pytest.raises(ValueError, match="one process per env"):
        make_vec_env(HAND, n_envs=4, n_workers=2, vec_env_cls="subproc")
    with pytest.raises(ValueError, match="n_envs must be >= 1"):
        make_vec_env(HAND, n_envs=0)


def test_exported_from_the_package():
    assert hoi_envs.make_vec_env is make_vec_env


def test_all_workers_in_subprocesses_give_the_same_rollouts():
    from stable_baselines3.common.env_util import make_vec_env as sb3_make_vec_env

    venv = sb3_make_vec_env(HAND, n_envs=3, seed=2, vec_env_cls=MultiEnvSubprocVecEnv,
                            vec_env_kwargs={"n_workers": 2, "local_worker": False})  # fmt: skip
    try:
        assert len(venv.processes) == 2
        assert venv.get_attr("reset_noise", indices=[0, 2]) == [0.1, 0.1]
        remote = _run(venv, 6)
    finally:
        venv.close()
    np.testing.assert_array_equal(remote, _run(make_vec_env(HAND, n_envs=3, seed=2), 6))
