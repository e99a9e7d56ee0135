"""make_vec_env / MultiEnvSubprocVecEnv: the VecEnv contract, episode ends, seeding."""

from __future__ import annotations

import numpy as np
import pytest
from gymnasium import spaces
from stable_baselines3.common.monitor import Monitor
from stable_baselines3.common.vec_env import DummyVecEnv, SubprocVecEnv, VecNormalize

import hoi_envs
from hoi_envs.vector import MultiEnvSubprocVecEnv, make_vec_env, split_contiguous
from hoi_envs.vector_link import SharedStepArrays
from hoi_envs.vector_worker import WorkerError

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
    assert split_contiguous(5, 2) == [range(0, 3), range(3, 5)]
    assert split_contiguous(4, 4) == [range(i, i + 1) for i in range(4)]
    assert sum(len(r) for r in split_contiguous(17, 3)) == 17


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


def _record(venv, steps, seed=0):
    """Obs, rewards, dones, infos and reset infos of a seeded rollout, every step kept."""
    rng = np.random.default_rng(seed)
    venv.seed(seed)
    record = [(venv.reset(), None, None, None, list(venv.reset_infos))]
    for _ in range(steps):
        a = rng.uniform(-0.5, 0.5, (venv.num_envs, *venv.action_space.shape))
        obs, rewards, dones, infos = venv.step(a)
        record.append((obs, rewards, dones, infos, list(venv.reset_infos)))
    return record


def _assert_same_infos(got: list[dict], expected: list[dict]) -> None:
    assert len(got) == len(expected)
    for g, e in zip(got, expected, strict=True):
        assert g.keys() == e.keys()
        for key in e:
            if isinstance(e[key], np.ndarray):
                np.testing.assert_array_equal(g[key], e[key], err_msg=key)
            elif key == "episode":  # Monitor's record; "t" is the wall time since its start
                assert (g[key]["r"], g[key]["l"]) == (e[key]["r"], e[key]["l"])
            else:
                assert g[key] == e[key], key


@pytest.mark.parametrize("env_id", [f"hoi_envs:{e}" for e in hoi_envs.ENV_IDS])
@pytest.mark.parametrize(
    ("local_worker", "spin_s"),
    [(True, 1e-3), (False, 0.0)],
    ids=["local-polling", "remote-sleeping"],
)
def test_rollout_with_episode_ends_is_dummys(env_id, local_worker, spin_s):
    # Episodes of 3 steps end (and reset) twice in 7 steps. The infos of every step are
    # compared after the whole rollout, so an info array changed by a later step would fail.
    from stable_baselines3.common.env_util import make_vec_env as sb3_make_vec_env

    kwargs = {"env_kwargs": {"max_episode_steps": 3}, "seed": 3}
    vec_kwargs = {"n_workers": 2, "local_worker": local_worker, "spin_s": spin_s}
    multi = sb3_make_vec_env(env_id, n_envs=3, vec_env_cls=MultiEnvSubprocVecEnv, **kwargs,
                             vec_env_kwargs=vec_kwargs)  # fmt: skip
    try:
        got = _record(multi, 7)
    finally:
        multi.close()
    dummy = sb3_make_vec_env(env_id, n_envs=3, vec_env_cls=DummyVecEnv, **kwargs)
    expected = _record(dummy, 7)
    assert any(r[2].all() for r in expected[1:])  # the rollout has episode ends
    for (obs, rew, done, infos, resets), (e_obs, e_rew, e_done, e_infos, e_resets) in zip(
        got, expected, strict=True
    ):
        np.testing.assert_array_equal(obs, e_obs)
        if rew is not None:
            assert rew.dtype == e_rew.dtype and done.dtype == e_done.dtype
            np.testing.assert_array_equal(rew, e_rew)
            np.testing.assert_array_equal(done, e_done)
            _assert_same_infos(infos, e_infos)
        _assert_same_infos(resets, e_resets)


def test_returned_arrays_are_not_overwritten_by_the_next_step():
    venv = make_vec_env(HAND, n_envs=2, n_workers=2)
    try:
        obs = venv.reset()
        kept = obs.copy()
        obs2, rewards, dones, _ = venv.step(np.zeros((2, 48)))
        kept2 = (obs2.copy(), rewards.copy(), dones.copy())
        venv.step(np.full((2, 48), 0.5))
        np.testing.assert_array_equal(obs, kept)
        for a, b in zip((obs2, rewards, dones), kept2, strict=True):
            np.testing.assert_array_equal(a, b)
    finally:
        venv.close()


def test_sb3_trains_on_it_with_nan_checks():
    from stable_baselines3 import PPO
    from stable_baselines3.common.vec_env import VecCheckNan

    inner = make_vec_env(HAND, n_envs=3, n_workers=2, seed=0, env_kwargs={"max_episode_steps": 5})
    venv = VecCheckNan(inner, raise_exception=True)
    try:
        model = PPO("MlpPolicy", venv, n_steps=8, batch_size=12, n_epochs=1, seed=0,
                    policy_kwargs={"net_arch": [16]}, device="cpu")  # fmt: skip
        model.learn(48)
        assert model.num_timesteps == 48
        assert len(model.ep_info_buffer) > 0  # Monitor's episodes reached the trainer
    finally:
        venv.close()


def test_a_worker_error_names_the_worker_and_the_cause():
    venv = make_vec_env(HAND, n_envs=3, n_workers=2)
    try:
        with pytest.raises(WorkerError, match=r"worker 1 \(envs 2\.\.2\)[\s\S]*no_such_method"):
            venv.env_method("no_such_method", indices=[2])
        assert venv.reset().shape == (3, 192)  # the worker still serves
    finally:
        venv.close()


def test_close_frees_the_shared_arrays():
    from multiprocessing.shared_memory import SharedMemory

    venv = make_vec_env(HAND, n_envs=2, n_workers=2)
    name = venv.arrays.name
    venv.close()
    with pytest.raises(FileNotFoundError):
        SharedMemory(name=name)
    venv.close()  # twice is harmless


def test_shared_arrays_lay_out_dict_observations():
    space = spaces.Dict({"a": spaces.Box(-1, 1, (2, 3)), "rewards": spaces.Discrete(4)})
    owner = SharedStepArrays(5, space)
    other = SharedStepArrays(5, space, name=owner.name)
    try:
        obs = {"a": np.ones((2, 2, 3), np.float32), "rewards": np.array([3, 1])}
        other.write(range(3, 5), obs, np.array([0.5, 1.5]), np.array([True, False]))
        np.testing.assert_array_equal(owner.obs["a"][3:], obs["a"])
        np.testing.assert_array_equal(owner.obs["rewards"][3:], [3, 1])  # not the rewards
        assert owner.obs["rewards"].dtype == np.int64 and owner.rewards.dtype == np.float32
        np.testing.assert_array_equal(owner.rewards, [0, 0, 0, 0.5, 1.5])
        np.testing.assert_array_equal(owner.dones, [False] * 3 + [True, False])
        assert all(a.ctypes.data % 64 == 0 for a in (*owner.obs.values(), owner.rewards))
    finally:
        other.close()
        owner.close()


def test_workers_end_when_the_parent_is_killed(tmp_path):
    import os
    import signal
    import subprocess
    import sys
    import time

    script = tmp_path / "parent.py"
    script.write_text(
        "import time\n"
        "from hoi_envs.vector import make_vec_env\n"
        "if __name__ == '__main__':\n"
        f"    venv = make_vec_env({HAND!r}, n_envs=2, n_workers=2)\n"
        "    venv.reset()\n"
        "    print(venv.processes[0].pid, flush=True)\n"
        "    time.sleep(120)\n"
    )
    parent = subprocess.Popen([sys.executable, str(script)], stdout=subprocess.PIPE, text=True)
    try:
        worker = int(parent.stdout.readline())
    finally:
        parent.send_signal(signal.SIGKILL)
        parent.wait()
    deadline = time.monotonic() + 10
    while time.monotonic() < deadline:
        try:
            os.kill(worker, 0)
        except ProcessLookupError:
            return
        time.sleep(0.1)
    os.kill(worker, signal.SIGKILL)
    pytest.fail(f"worker {worker} still ran 10 s after its parent was killed")
