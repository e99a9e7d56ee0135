"""The batched core steps the same rollouts as today's vectorised envs, as an SB3 VecEnv."""

from __future__ import annotations

import gymnasium as gym
import numpy as np
import pytest
from stable_baselines3.common.monitor import Monitor
from stable_baselines3.common.vec_env import DummyVecEnv

from hoi_envs.batched import BACKENDS, DEFAULT_BACKEND, BatchedVecEnv, make_batched_vec_env
from hoi_envs.batched.worlds import state_row
from hoi_envs.envs.frame import FrameProduct, StateFrame
from hoi_envs.vector import make_vec_env

TOL = 1e-9
HAND, BODY = "hoi_envs:HandPrior-v0", "hoi_envs:BodyPrior-v0"


def _close(a, b, what):
    a, b = np.asarray(a, dtype=np.float64), np.asarray(b, dtype=np.float64)
    assert a.shape == b.shape, what
    np.testing.assert_allclose(a, b, rtol=0, atol=TOL, err_msg=what)


def _same_info(ref: dict, got: dict, what: str) -> None:
    assert set(got) == set(ref), f"{what}: keys {sorted(set(got) ^ set(ref))}"
    for k, v in ref.items():
        if k == "episode":
            assert got[k]["r"] == pytest.approx(v["r"], abs=1e-6) and got[k]["l"] == v["l"]
        elif isinstance(v, bool | np.bool_):
            assert got[k] == v, f"{what}: {k}"
        else:
            _close(got[k], v, f"{what}: {k}")


def _compare(env_id, kwargs, steps, scale, n=3, seed=5):
    """Step make_vec_env and the batched core with the same actions; returns the dones."""
    ref = make_vec_env(env_id, n, seed=seed, env_kwargs=kwargs)
    got = make_batched_vec_env(env_id, n, n_threads=2, seed=seed, env_kwargs=kwargs)
    assert isinstance(ref, DummyVecEnv) and isinstance(got, BatchedVecEnv)
    rng = np.random.default_rng(seed)
    dones, targets = [], []
    try:
        _close(got.reset(), ref.reset(), "reset obs")
        for i in range(n):
            _same_info(ref.reset_infos[i], got.reset_infos[i], f"reset info {i}")
        for t in range(steps):
            a = (scale * rng.uniform(-1, 1, (n, *ref.action_space.shape))).astype(np.float32)
            o1, r1, d1, i1 = ref.step(a)
            o2, r2, d2, i2 = got.step(a)
            _close(o2, o1, f"obs at {t}")
            assert r2.dtype == r1.dtype and d2.dtype == d1.dtype
            _close(r2, r1, f"reward at {t}")
            np.testing.assert_array_equal(d2, d1, err_msg=f"dones at {t}")
            for i in range(n):
                _same_info(i1[i], i2[i], f"step {t} env {i}")
                if d1[i]:
                    _same_info(ref.reset_infos[i], got.reset_infos[i], f"reset {t} env {i}")
            dones.append(d1)
            targets.append([info.get("root_target") for info in i1])
    finally:
        ref.close()
        got.close()
    return np.array(dones), targets


@pytest.mark.parametrize(
    ("kwargs", "scale"),
    [({}, 0.5), ({"init_qpos": "library"}, 0.3), ({"pd_reference": "standing"}, 0.3)],
    ids=["default", "library", "standing"],
)
def test_body_prior_rollouts_equal_make_vec_env_across_falls(kwargs, scale):
    dones, _ = _compare(BODY, kwargs, steps=90, scale=scale)
    assert dones.sum() >= 2  # episodes ended and the worlds were reset


def test_body_prior_rollouts_equal_make_vec_env_across_resampling_and_time_limit():
    # Standing reference, zero actions: the body stays up long enough for new targets and
    # the 300-step time limit.
    dones, targets = _compare(BODY, {"pd_reference": "standing"}, steps=305, scale=0.0, n=2)
    assert dones[299].any() and not dones[:299].all()
    changed = [
        t for t in range(1, 299) for i in range(2)
        if not dones[t - 1, i] and not np.array_equal(targets[t][i], targets[t - 1][i])
    ]  # fmt: skip
    assert changed  # targets resampled within an episode


def test_hand_prior_rollouts_equal_make_vec_env_across_the_time_limit():
    dones, _ = _compare(HAND, {}, steps=303, scale=0.5, n=2)
    assert dones[299].all() and not dones[:299].any()


def test_thread_count_does_not_change_the_rollout():
    outs = []
    for threads in (1, 2):
        venv = make_batched_vec_env(BODY, 4, n_threads=threads, seed=1)
        rng = np.random.default_rng(1)
        out = [venv.reset()]
        for _ in range(20):
            out.append(venv.step(rng.uniform(-0.5, 0.5, (4, 57)))[0])
        venv.close()
        outs.append(np.array(out))
    np.testing.assert_array_equal(outs[0], outs[1])


def test_episode_end_semantics():
    env = gym.make(HAND).unwrapped
    venv = BatchedVecEnv(env, 2, max_episode_steps=4)
    venv.seed(0)
    first = venv.reset()
    assert venv.reset_infos[0]["sim_unstable"] is False and venv.reset_infos[0]["disc_obs"].shape
    total = np.zeros(2)
    for t in range(4):
        obs, rewards, dones, infos = venv.step(np.zeros((2, 48)))
        total += rewards
        assert all("TimeLimit.truncated" in info for info in infos)
        assert dones.all() == (t == 3)
    for i, info in enumerate(infos):
        assert info["TimeLimit.truncated"] is True
        assert info["episode"]["l"] == 4 and info["episode"]["r"] == pytest.approx(total[i])
        assert info["terminal_observation"].shape == obs[i].shape
        assert not np.array_equal(info["terminal_observation"], obs[i])  # obs is the reset's
    assert not np.array_equal(obs, first)  # seeds are used once: new start poses
    # Returned arrays are copies: the next step does not change them.
    keep = obs.copy()
    venv.step(np.zeros((2, 48)))
    np.testing.assert_array_equal(obs, keep)
    venv.close()


def test_a_diverged_world_ends_as_the_env_does():
    env = gym.make(BODY).unwrapped
    env.reset(seed=3)
    venv = make_batched_vec_env(BODY, 2, seed=3)
    venv.reset()
    env.data.qvel[:] = 1e5
    venv.worlds.load([0], state_row(env.model, env.data)[None])
    a = np.zeros((2, 57))
    ref = env.step(a[0])
    obs, rewards, dones, infos = venv.step(a)
    assert ref[4]["sim_unstable"] and infos[0]["sim_unstable"] and not infos[1]["sim_unstable"]
    assert dones[0] and not dones[1] and rewards[0] == 0.0
    np.testing.assert_array_equal(infos[0]["terminal_observation"], ref[0])
    expected = {**ref[4], "TimeLimit.truncated": False, "episode": infos[0]["episode"]}
    got = {k: v for k, v in infos[0].items() if k != "terminal_observation"}
    _same_info(expected, got, "diverged")
    assert np.all(np.isfinite(obs))  # the world was reset
    venv.close()


def test_attributes_and_wrappers():
    venv = make_batched_vec_env(BODY, 3, seed=0)
    venv.reset()
    assert venv.get_attr("disc_obs_dim") == [229] * 3
    assert venv.get_attr("render_mode", [1]) == [None]
    roots = venv.get_attr("root_target")
    for i in range(3):
        np.testing.assert_array_equal(roots[i], venv.reset_infos[i]["root_target"])
    assert venv.has_attr("reward_config") and not venv.has_attr("data")
    with pytest.raises(AttributeError, match="'data'"):
        venv.get_attr("data")
    with pytest.raises(AttributeError, match="reset_noise"):
        venv.set_attr("reset_noise", 0.0)
    with pytest.raises(AttributeError, match="set_targets"):
        venv.env_method("set_targets", np.zeros(3), np.zeros(3))
    assert venv.env_is_wrapped(Monitor) == [True] * 3
    assert venv.env_is_wrapped(gym.wrappers.TimeLimit) == [False] * 3
    venv.close()


def test_bad_input_is_refused():
    with pytest.raises(ValueError, match=r"'warp'.*'mujoco_batch'"):
        make_batched_vec_env(HAND, 2, backend="warp")
    assert BACKENDS[0] == DEFAULT_BACKEND == "mujoco_batch"
    with pytest.raises(ValueError, match=r"HandPrior-v0, BodyPrior-v0; got .*FullBodyGrasp"):
        make_batched_vec_env("hoi_envs:FullBodyGrasp-v0", 2)
    with pytest.raises(ValueError, match="external drive"):
        make_batched_vec_env(BODY, 2, env_kwargs={"external_drive": {"share": 0.5}})
    with pytest.raises(ValueError, match="render"):
        make_batched_vec_env(HAND, 2, env_kwargs={"render_mode": "rgb_array"})
    with pytest.raises(ValueError, match="n_envs"):
        make_batched_vec_env(HAND, 0)
    with pytest.raises(ValueError, match="nthread"):
        make_batched_vec_env(HAND, 2, n_threads=0)
    venv = make_batched_vec_env(HAND, 2)
    venv.reset()
    with pytest.raises(ValueError, match=r"shape \(2, 48\)"):
        venv.step(np.zeros((3, 48)))
    bad = np.zeros((2, 48))
    bad[1, 4] = np.nan
    with pytest.raises(ValueError, match=r"non-finite values in envs \[1\]"):
        venv.step(bad)
    venv.close()


def test_a_batched_plan_equals_the_plan_of_each_state(rng):
    env = gym.make(BODY).unwrapped
    env.reset(seed=0)
    frame = StateFrame(env.data, ("xpos", "xmat", "cvel"), copy=True)
    plan = FrameProduct()
    rows = plan.add(frame.index("cvel", np.arange(1, 8), [0, 1, 2]), frame.matrix("xmat", 3))
    plan.add(frame.index("xpos", np.arange(4)), None)
    plan.build()
    src = rng.normal(size=(4, frame.array().size))
    H = rng.normal(size=(4, 3, 3))
    batched = plan.batched(4)
    M = batched.product(src, batched.gather(src), H)
    for i in range(4):
        np.testing.assert_array_equal(M[i], plan.product(src[i], plan.gather(src[i]), H[i]))
    assert M.reshape(4, -1, 3)[:, rows].shape == (4, 7, 3)
    assert np.shares_memory(M, batched.workspace) and not np.shares_memory(M, plan.workspace)
    with pytest.raises(ValueError, match="n >= 1"):
        plan.batched(0)
    with pytest.raises(ValueError, match="build"):
        FrameProduct().batched(2)
