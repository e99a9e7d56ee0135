"""The MuJoCo Warp backend of the batched core: its names, its errors, and its physics on CPU.

The error tests need neither Warp's kernel compiler nor (except the device test) Warp itself.
The physics tests step our scenes on Warp's CPU device and skip where ``mujoco_warp`` is not
installed (``pip install mujoco-warp``); the first of them compiles MuJoCo Warp's kernels for
the CPU (about 25 s on a loaded 2-core machine; Warp caches them under ``~/.cache/warp``).
"""

from __future__ import annotations

import importlib.util
import sys

import gymnasium as gym
import mujoco
import numpy as np
import pytest

from hoi_envs.batched import BACKENDS, DEFAULT_BACKEND, make_batched_vec_env
from hoi_envs.batched.tasks import make_task
from hoi_envs.batched.worlds import (
    MujocoBatchWorlds,
    backend_device,
    check_backend,
    make_worlds,
    state_row,
)

HAND, BODY = "hoi_envs:HandPrior-v0", "hoi_envs:BodyPrior-v0"
HAS_WARP = importlib.util.find_spec("mujoco_warp") is not None
needs_warp = pytest.mark.skipif(
    not HAS_WARP, reason="mujoco_warp is not installed (pip install mujoco-warp)"
)
#: Tolerances of Warp CPU (float32) against MuJoCo C (float64) over 5 steps of our body scene:
#: ``qpos``, ``qvel`` and the kinematics (10x the measured differences, see
#: test_warp_cpu_steps_as_mujoco_c).
QPOS_TOL, QVEL_TOL, KIN_TOL = 3e-5, 5e-4, 6e-4


def test_backend_names():
    assert BACKENDS[0] == DEFAULT_BACKEND == "mujoco_batch"
    assert {"mujoco_warp:cpu", "mujoco_warp:cuda"} <= set(BACKENDS)
    assert backend_device("mujoco_batch") is None
    assert backend_device("mujoco_warp:cpu") == "cpu"
    assert backend_device("mujoco_warp:cuda:1") == "cuda:1"
    for name in BACKENDS:
        check_backend(name)


@pytest.mark.parametrize("name", ["warp", "mujoco_warp", "mujoco_warp:gpu", "mujoco_warp:cuda:x"])
def test_unknown_backends_are_refused_by_name(name):
    with pytest.raises(ValueError, match=rf"unknown batched backend '{name}'.*'mujoco_warp:cpu'"):
        check_backend(name)
    with pytest.raises(ValueError, match="unknown batched backend"):
        make_batched_vec_env(HAND, 2, backend=name)  # before any env is built


@pytest.mark.parametrize("package", ["mujoco_warp", "warp"])
def test_a_missing_package_is_named_with_its_install_command(monkeypatch, package):
    monkeypatch.setitem(sys.modules, package, None)  # `import <package>` now fails
    missing = package if HAS_WARP else "mujoco_warp"  # without it, the first import fails
    model = gym.make(HAND).unwrapped.model
    with pytest.raises(ModuleNotFoundError, match=rf"mujoco-warp and warp-lang; {missing} .*"
                                                  r"pip install mujoco-warp"):  # fmt: skip
        make_worlds("mujoco_warp:cpu", model, 2, 1, ("xpos",), 4)
    with pytest.raises(ModuleNotFoundError, match="pip install mujoco-warp"):
        make_batched_vec_env(HAND, 2, backend="mujoco_warp:cpu")


def test_the_warp_backend_refuses_bad_counts_as_the_c_backend():
    model = gym.make(HAND).unwrapped.model
    with pytest.raises(ValueError, match="nthread >= 1"):
        make_worlds("mujoco_warp:cpu", model, 2, 0, ("xpos",), 4)
    with pytest.raises(ValueError, match="n >= 1 worlds"):
        make_worlds("mujoco_warp:cpu", model, 0, 1, ("xpos",), 4)


@needs_warp
def test_an_absent_device_is_named_with_the_devices_warp_sees():
    import warp as wp

    from hoi_envs.batched.warp_worlds import warp_device

    model = gym.make(HAND).unwrapped.model
    with pytest.raises(ValueError, match=r"Warp device 'cuda:99' is absent.*Warp sees: cpu"):
        make_worlds("mujoco_warp:cuda:99", model, 2, 1, ("xpos",), 4)
    if not wp.is_cuda_available():
        with pytest.raises(ValueError, match=r"'cuda' is absent on this machine; Warp sees: cpu$"):
            make_worlds("mujoco_warp:cuda", model, 2, 1, ("xpos",), 4)
    with pytest.raises(ValueError, match="'cpu', 'cuda' or 'cuda:<k>'; got 'tpu'"):
        warp_device(wp, "tpu")
    assert str(warp_device(wp, "cpu")) == "cpu"


@needs_warp
def test_a_model_warp_cannot_step_is_refused_naming_the_feature():
    model = mujoco.MjModel.from_xml_string(
        "<mujoco><option solver='PGS'/><worldbody><body><freejoint/>"
        "<geom size='0.1'/></body></worldbody></mujoco>"
    )
    with pytest.raises(NotImplementedError, match="cannot step this model: mjSOL_PGS"):
        make_worlds("mujoco_warp:cpu", model, 2, 1, ("xpos",), 1)


@needs_warp
def test_a_field_warp_does_not_hold_is_refused():
    model = gym.make(HAND).unwrapped.model
    with pytest.raises(ValueError, match="holds no field 'qfrc_typo' in the layout of MjData"):
        make_worlds("mujoco_warp:cpu", model, 2, 1, ("xpos", "qfrc_typo"), 4)


def _start_rows(env, n: int) -> np.ndarray:
    rows = []
    for i in range(n):
        env.reset(seed=i)
        rows.append(state_row(env.model, env.data))
    return np.stack(rows)


@needs_warp
def test_warp_cpu_steps_as_mujoco_c():
    """Warp CPU steps our body scene as MuJoCo C does, within float32 rounding.

    Three worlds start from the body prior's reset states (seeds 0-2) and take 5 steps (20
    substeps of implicitfast, Newton, elliptic cones, 5 noslip iterations) with the same
    random PD targets. Measured on this scene: loading a state rounds it by 6e-8, and after 5
    steps Warp's float32 ``qpos`` differs from MuJoCo C's by at most 2.4e-6 and ``qvel`` by
    3.8e-5 (of ``|qvel|`` about 4), the kinematics (``xpos``, ``xmat``, ``cvel``,
    ``subtree_com``) by 5.7e-5. The tolerances are 10-13x those differences, and 8x below the
    smallest physics change tried: the same 5 steps in MuJoCo C without noslip differ by
    2.4e-4 (``qpos``) and 4.2e-3 (``qvel``); 0.1% longer timesteps by 2.2e-3 and 4.6e-2.
    (Over longer rollouts the two diverge as any two float paths through contacts do: a
    contact event 18 steps in moved one world by 1e-3.)
    """
    env = gym.make(BODY).unwrapped
    n, fields = 3, make_task(env, 3).fields
    rows = _start_rows(env, n)
    ref = MujocoBatchWorlds(env.model, n, 1, fields, env.frame_skip)
    got = make_worlds("mujoco_warp:cpu", env.model, n, 1, fields, env.frame_skip)
    ids = np.arange(n)
    try:
        ref.load(ids, rows)
        got.load(ids, rows)
        np.testing.assert_allclose(got.state_rows(), rows, rtol=0, atol=1e-6)
        np.testing.assert_allclose(got.flat_state(), ref.flat_state(), rtol=0, atol=1e-5)
        rng = np.random.default_rng(0)
        for t in range(5):
            a = rng.uniform(-0.5, 0.5, (n, env.model.nu))
            env._pd_targets_into(a, ref.ctrl, ref.qpos)
            got.ctrl[:] = ref.ctrl
            ref.step()
            got.step()
            np.testing.assert_allclose(got.qpos, ref.qpos, rtol=0, atol=QPOS_TOL, err_msg=f"{t}")
            np.testing.assert_allclose(got.qvel, ref.qvel, rtol=0, atol=QVEL_TOL, err_msg=f"{t}")
            kin_got, kin_ref = got.flat_state(), ref.flat_state()
            np.testing.assert_allclose(kin_got, kin_ref, rtol=0, atol=KIN_TOL,
                                       err_msg=f"kinematics at {t}")  # fmt: skip
            assert not got.new_warnings().any()
        with pytest.raises(ValueError, match="read-only"):
            got.qpos[0, 0] = 1.0  # a state is set with load()
    finally:
        got.close()
        ref.close()


@needs_warp
@pytest.mark.parametrize("env_id", [HAND, BODY], ids=["hand", "body"])
def test_the_batched_vec_env_on_warp_cpu(env_id):
    """``make_batched_vec_env(..., backend="mujoco_warp:cpu")`` steps as the C backend does,
    and ends a diverged world.

    Measured over these 3 steps: observations and ``disc_obs`` differ by at most 4e-6 (hand)
    and 9e-5 (body), rewards by 2e-6; the tolerance is 1e-3.
    """
    kw = {"n_threads": 1, "seed": 3}
    ref = make_batched_vec_env(env_id, 2, **kw)
    got = make_batched_vec_env(env_id, 2, backend="mujoco_warp:cpu", **kw)
    try:
        assert got.backend == "mujoco_warp:cpu" and got.worlds.device == "cpu"
        np.testing.assert_allclose(got.reset(), ref.reset(), rtol=0, atol=1e-5)
        rng = np.random.default_rng(0)
        shape = (2, *got.action_space.shape)
        for _ in range(3):
            a = rng.uniform(-0.3, 0.3, shape)
            o1, r1, d1, i1 = ref.step(a)
            o2, r2, d2, i2 = got.step(a)
            np.testing.assert_allclose(o2, o1, rtol=0, atol=1e-3)
            np.testing.assert_allclose(r2, r1, rtol=0, atol=1e-3)
            for k in range(2):
                np.testing.assert_allclose(i2[k]["disc_obs"], i1[k]["disc_obs"], rtol=0, atol=1e-3)
            np.testing.assert_array_equal(d2, d1)
        m = got.env.model
        row = got.worlds.state_rows()[:1]
        row[0, 1 + m.nq : 1 + m.nq + m.nv] = 1e5  # qvel (after time and qpos)
        got.worlds.load([0], row)
        _, rewards, dones, infos = got.step(np.zeros(shape))
        assert dones[0] and infos[0]["sim_unstable"] and rewards[0] == 0.0
        assert not dones[1] and not infos[1]["sim_unstable"]
        assert np.all(np.isfinite(got.worlds.qpos))  # the diverged world was reset
    finally:
        got.close()
        ref.close()
