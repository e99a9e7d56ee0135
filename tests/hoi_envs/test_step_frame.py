"""The step plan's building blocks: the flat state view and the batched frame product."""

from __future__ import annotations

import gymnasium as gym
import numpy as np
import pytest

from hoi_envs.envs.frame import ROWS, FrameProduct, StateFrame

NAMES = ("xpos", "xmat", "cvel", "site_xpos", "qvel")


@pytest.fixture(scope="module")
def env():
    e = gym.make("hoi_envs:BodyPrior-v0").unwrapped
    e.reset(seed=1)
    for _ in range(3):
        e.step(e.action_space.sample() * 0.3)
    return e


@pytest.mark.parametrize("copy", [False, True])
def test_state_frame_indices_read_the_mjdata_arrays(env, copy):
    f = StateFrame(env.data, NAMES, copy=copy)
    assert f.zero_copy is not copy  # MuJoCo 3 keeps these arrays in one block
    src = f.array()
    d = env.data
    for name in NAMES:
        a = getattr(d, name)
        a2 = a if a.ndim == 2 else a[:, None]
        rows = np.arange(len(a2))
        np.testing.assert_array_equal(src.take(f.index(name, rows)), a2)
    b = 7
    np.testing.assert_array_equal(src.take(f.matrix("xmat", b)), d.xmat[b].reshape(3, 3))
    np.testing.assert_array_equal(src.take(f.matrix("xmat", b, True)), d.xmat[b].reshape(3, 3).T)
    np.testing.assert_array_equal(src.take(f.index("cvel", [2, 5], [3, 4, 5])), d.cvel[[2, 5], 3:])


def test_state_frame_view_follows_the_state_and_is_read_only(env):
    f = StateFrame(env.data, NAMES)
    src = f.array()
    before = src.take(f.index("xpos", [1]))[0].copy()
    env.step(env.action_space.sample())
    after = f.array().take(f.index("xpos", [1]))[0]
    np.testing.assert_array_equal(after, env.data.xpos[1])
    assert not np.array_equal(before, after)
    with pytest.raises(ValueError):
        src[0] = 1.0


def test_state_frame_refuses_non_float_arrays(env):
    with pytest.raises(ValueError, match="contact"):
        StateFrame(env.data, ("xpos", "contact"))


def test_frame_product_expresses_rows_in_their_frames(env, rng):
    f = StateFrame(env.data, NAMES)
    src = f.array()
    d = env.data
    plan = FrameProduct()
    j = plan.joint(f.matrix("xmat", 5, True), f.index("cvel", [5], [0, 1, 2])[0],
                   f.index("cvel", [4], [0, 1, 2])[0], f.matrix("xmat", 4))  # fmt: skip
    pts = plan.add(f.index("xpos", np.arange(1, 8)), f.matrix("xmat", 2))
    head = plan.add(f.index("cvel", np.arange(1, 13), [3, 4, 5]), None)
    plan.build()
    assert pts.start == ROWS and head.start == 3 * ROWS and head.stop - head.start == 12
    H = np.linalg.qr(rng.normal(size=(3, 3)))[0]
    V = plan.gather(src)
    M = plan.product(src, V, H)
    Mf = M.reshape(-1, 3)
    R, Rp = d.xmat[5].reshape(3, 3), d.xmat[4].reshape(3, 3)
    np.testing.assert_allclose(M[j, :3], (Rp.T @ R).T, atol=1e-14)
    np.testing.assert_allclose(M[j, 3] - M[j, 4], Rp.T @ (d.cvel[5, :3] - d.cvel[4, :3]),
                               atol=1e-12)  # fmt: skip
    np.testing.assert_allclose(Mf[pts], d.xpos[1:8] @ d.xmat[2].reshape(3, 3), atol=1e-14)
    np.testing.assert_allclose(Mf[head], d.cvel[1:13, 3:] @ H, atol=1e-12)


def test_frame_product_keeps_heading_blocks_together(env):
    f = StateFrame(env.data, NAMES)
    plan = FrameProduct()
    plan.add(f.index("xpos", [1]), None)
    plan.add(f.index("xpos", [2]), f.matrix("xmat", 1))
    with pytest.raises(ValueError, match="one after another"):
        plan.add(f.index("xpos", [3]), None)


@pytest.mark.parametrize("env_id", ["HandPrior-v0", "FullBodyGrasp-v0"])
def test_env_copies_read_their_own_state(env_id):
    import copy
    import pickle

    env = gym.make(f"hoi_envs:{env_id}").unwrapped
    twin = copy.deepcopy(env)  # EzPickle: a new env from the same arguments
    assert twin.data is not env.data
    env.reset(seed=2)
    twin.reset(seed=2)
    a = np.full(env.action_space.shape, 0.3, dtype=np.float32)
    obs = env.step(a)[0]
    np.testing.assert_array_equal(twin.step(a)[0], obs)
    assert not np.array_equal(twin.step(-a)[0], obs)  # the twin's step reads the twin's state
    np.testing.assert_array_equal(env.current_observation(), obs)  # the original stays
    frame = pickle.loads(pickle.dumps(StateFrame(env.data, NAMES)))  # reads its copied data
    assert frame.zero_copy and frame.data is not env.data
    np.testing.assert_array_equal(frame.array().take(frame.index("xpos", [2]))[0],
                                  env.data.xpos[2])  # fmt: skip
    before = frame.array().copy()
    env.step(a)
    np.testing.assert_array_equal(frame.array(), before)


@pytest.mark.parametrize("env_id", ["HandPrior-v0", "BodyPrior-v0", "FullBodyGrasp-v0"])
def test_envs_step_the_same_on_a_copied_state_frame(env_id, monkeypatch):
    # Where MuJoCo's arrays are not one block the frame is a per-step copy: same outputs.
    import hoi_envs.envs.frame as frame_module

    made: list[StateFrame] = []
    init = frame_module.StateFrame.__init__

    def recording_init(self, *args, **kwargs):
        init(self, *args, **kwargs)
        made.append(self)

    monkeypatch.setattr(frame_module.StateFrame, "__init__", recording_init)
    envs = [gym.make(f"hoi_envs:{env_id}").unwrapped]
    n = len(made)
    monkeypatch.setattr(frame_module, "_MAX_SPAN", 0)
    envs.append(gym.make(f"hoi_envs:{env_id}").unwrapped)
    for env, frames in zip(envs, (made[:n], made[n:]), strict=True):
        assert frames and all(f.data is env.data for f in frames)
    assert all(f.zero_copy for f in made[:n]) and not any(f.zero_copy for f in made[n:])
    outs = []
    for env in envs:
        obs, info = env.reset(seed=4)
        rng = np.random.default_rng(4)
        out = [obs, info["disc_obs"]]
        for _ in range(15):
            obs, reward, terminated, _, info = env.step(rng.uniform(-0.4, 0.4, env.model.nu))
            out += [obs, info["disc_obs"], [reward, terminated]]
            if terminated:
                out.append(env.reset()[0])
        outs.append(np.concatenate(out))
    np.testing.assert_array_equal(outs[0], outs[1])
