"""Behaviour cloning of the scripted grasp: returns, the fit, the run option and its checks."""

from __future__ import annotations

import hashlib
import json

import numpy as np
import pytest
import torch as th

from hoi_agents.hierarchical import imitate
from hoi_agents.hierarchical.hoi_env import build_vec_env
from hoi_agents.hierarchical.trainer import (
    IMITATION_CACHE,
    build_model,
    resume_hoi_training,
    run_hoi_training,
)
from hoi_agents.training.checkpoint import list_checkpoints
from hoi_agents.training.config_files import load_config
from hoi_agents.training.prior import PRETRAINED_DIR as PRETRAINED
from hoi_agents.training.prior import resolve_checkpoint

pytestmark = pytest.mark.xdist_group("hoi_training")

POLICY = {"residual_joints": ("right_elbow",), "residual_mode": "hold", "finger_blend": True,
          "wrist_control": True}  # fmt: skip


def test_discounted_returns():
    np.testing.assert_allclose(imitate.discounted_returns(np.array([1.0, 0.0, 2.0]), 0.5),
                               [1.5, 1.0, 2.0])  # fmt: skip
    assert imitate.discounted_returns(np.array([]), 0.9).shape == (0,)


def test_constants():
    assert imitate.BC_BATCH_SIZE == 256 and imitate.BC_LEARNING_RATE == 1e-3


def _clone_problem(seed: int):
    """A fresh hoi_smoke model, 512 random observations and actions that are a function of
    four of their inputs."""
    cfg = load_config("hoi_smoke").replace(policy=POLICY)
    venv = build_vec_env(cfg, n_envs=1)
    try:
        model = build_model(cfg, venv)
    finally:
        venv.close()
    rng = np.random.default_rng(seed)
    n_obs, n_act = model.observation_space.shape[0], model.action_space.shape[0]
    obs = rng.normal(size=(512, n_obs)).astype(np.float32)
    proj = rng.normal(size=(4, n_act)) / 2.0
    return model, obs, np.tanh(obs[:, :4] @ proj).astype(np.float32)


def test_fit_clone_fits_mean_and_value_and_leaves_log_std():
    model, obs, actions = _clone_problem(0)
    returns = (obs[:, 0] * 2.0 + 1.0).astype(np.float32)
    log_std = model.policy.log_std.detach().clone()
    out = imitate.fit_clone(model, obs, actions, returns, epochs=40)
    assert out["action_mse"] < 0.5 * out["action_mse_first"]
    assert out["value_mse"] < 0.5 * out["value_mse_first"]
    th.testing.assert_close(model.policy.log_std.detach(), log_std)
    with th.no_grad():
        mean = model.policy.get_distribution(th.as_tensor(obs)).distribution.mean.numpy()
    assert np.mean((mean - actions) ** 2) == pytest.approx(out["action_mse"], rel=0.5)


def test_fit_clone_without_returns_leaves_the_critic_as_it_is():
    model, obs, actions = _clone_problem(1)
    pol = model.policy
    critic = [*pol.mlp_extractor.value_net.parameters(), *pol.value_net.parameters()]
    before = [p.detach().clone() for p in critic]
    out = imitate.fit_clone(model, obs, actions, None, epochs=40)
    assert set(out) == {"action_mse_first", "action_mse"}
    assert out["action_mse"] < 0.5 * out["action_mse_first"]
    for p, q in zip(critic, before, strict=True):
        th.testing.assert_close(p.detach(), q, rtol=0, atol=0)


def test_dagger_steps_the_actor_and_keeps_the_teachers_labels():
    near = {"kwargs": {"init_distance": [0.3, 0.45]}}
    cfg = load_config("hoi_smoke").replace(policy=POLICY, imitate_episodes=1, env=near)
    teacher = imitate.collect_scripted(cfg, 1, seed=7)
    seen = []

    def still(obs):
        seen.append(obs.copy())
        return np.zeros(teacher.actions.shape[1], dtype=np.float32)

    own = imitate.collect_scripted(cfg, 1, seed=7, actor=still)
    np.testing.assert_array_equal(np.asarray(seen, np.float32), own.obs)  # every visited state
    np.testing.assert_array_equal(own.obs[0], teacher.obs[0])  # the same start
    assert np.abs(own.actions).max() > 0.1  # the labels are the teacher's, not the zeros
    assert not np.allclose(own.obs[5], teacher.obs[5])  # but the zero actions were stepped
    with pytest.raises(ValueError, match="imitate_dagger_episodes"):
        load_config("hoi_smoke").replace(policy=POLICY, imitate_dagger_episodes=2)
    with pytest.raises(ValueError, match="imitate_dagger_episodes"):
        load_config("hoi_smoke").replace(policy=POLICY, imitate_episodes=1,
                                         imitate_dagger_episodes=-1)  # fmt: skip


def test_a_run_clones_the_teacher_first_and_records_it(tmp_path):
    cfg = load_config("hoi_smoke").replace(
        policy=POLICY, imitate_episodes=1, imitate_epochs=2, imitate_dagger_episodes=1,
        env={"kwargs": {"init_distance": [0.3, 0.45]}},
    )  # fmt: skip
    _, run_dir = run_hoi_training(cfg, tmp_path, progress_bar=False)
    info = json.loads((run_dir / "imitation.json").read_text())
    assert info["episodes"] == 1 and info["transitions"] > 0
    assert {"action_mse", "value_mse", "teacher_grasp_reached"} <= set(info)
    assert info["dagger"]["episodes"] == 1 and info["dagger"]["transitions"] > 0
    assert {"action_mse", "clone_grasp_reached"} <= set(info["dagger"])


def test_demonstrations_round_trip_and_a_bad_file_names_itself(tmp_path):
    rng = np.random.default_rng(0)
    demos = imitate.Demonstrations(rng.normal(size=(5, 3)).astype(np.float32),
                                   rng.normal(size=(5, 2)).astype(np.float32),
                                   rng.normal(size=5).astype(np.float32), 2, 1, 1)  # fmt: skip
    back = imitate.load_demonstrations(imitate.save_demonstrations(demos, tmp_path / "d.npz"))
    for name in ("obs", "actions", "returns"):
        np.testing.assert_array_equal(getattr(back, name), getattr(demos, name))
    assert (back.episodes, back.grasp_reached, back.grasp_success) == (2, 1, 1)
    assert [p.name for p in tmp_path.iterdir()] == ["d.npz"]  # no temporary left
    (tmp_path / "bad.npz").write_bytes(b"not an npz")
    with pytest.raises(ValueError, match=r"bad\.npz: not a teacher-episode file"):
        imitate.load_demonstrations(tmp_path / "bad.npz")
    np.savez(tmp_path / "short.npz", obs=np.zeros((3, 1)), actions=np.zeros((2, 1)),
             returns=np.zeros(3), counts=np.array([1, 0, 0]))  # fmt: skip
    with pytest.raises(ValueError, match=r"short\.npz: obs, actions and returns differ"):
        imitate.load_demonstrations(tmp_path / "short.npz")


def test_teacher_episodes_are_cached_in_chunks_and_read_back(tmp_path, monkeypatch):
    monkeypatch.setattr(imitate, "CHUNK_EPISODES", 1)
    near = {"kwargs": {"init_distance": [0.3, 0.45]}}
    cfg = load_config("hoi_smoke").replace(policy=POLICY, imitate_episodes=2, env=near)
    first = imitate.collect_scripted(cfg, 2, seed=3, cache_dir=tmp_path)
    assert sorted(p.name for p in tmp_path.iterdir()) == ["seed3_000000-000001.npz",
                                                          "seed3_000001-000002.npz"]  # fmt: skip

    def no_rollouts(*args, **kwargs):
        raise AssertionError("a cached chunk was rolled out again")

    monkeypatch.setattr(imitate, "_rollouts", no_rollouts)
    again = imitate.collect_scripted(cfg, 2, seed=3, cache_dir=tmp_path)
    np.testing.assert_array_equal(again.obs, first.obs)
    np.testing.assert_array_equal(again.actions, first.actions)
    assert again.episodes == 2 and again.grasp_reached == first.grasp_reached


def test_two_collection_workers_roll_out_the_same_episodes(tmp_path, monkeypatch):
    monkeypatch.setattr(imitate, "CHUNK_EPISODES", 1)
    near = {"kwargs": {"init_distance": [0.3, 0.45]}}
    cfg = load_config("hoi_smoke").replace(policy=POLICY, imitate_episodes=2, env=near)
    one = imitate.collect_scripted(cfg, 2, seed=5)
    two = imitate.collect_scripted(cfg, 2, seed=5, cache_dir=tmp_path, workers=2)
    for name in ("obs", "actions", "returns"):
        np.testing.assert_array_equal(getattr(two, name), getattr(one, name))
    assert (two.episodes, two.grasp_reached) == (2, one.grasp_reached)
    assert sorted(p.name for p in tmp_path.iterdir()) == ["seed5_000000-000001.npz",
                                                          "seed5_000001-000002.npz"]  # fmt: skip


def test_teacher_noise_steps_noisy_actions_and_records_clean_labels(tmp_path):
    near = {"kwargs": {"init_distance": [0.3, 0.45]}}
    cfg = load_config("hoi_smoke").replace(policy=POLICY, imitate_episodes=1, env=near)
    clean = imitate.collect_scripted(cfg, 1, seed=7)
    noisy_cfg = cfg.replace(imitate_noise=0.3)
    noisy = imitate.collect_scripted(noisy_cfg, 1, seed=7, cache_dir=tmp_path)
    np.testing.assert_array_equal(noisy.obs[0], clean.obs[0])  # the same start
    np.testing.assert_array_equal(noisy.actions[0], clean.actions[0])  # a clean first label
    assert not np.allclose(noisy.obs[5], clean.obs[5])  # noisy actions were stepped
    again = imitate.collect_scripted(noisy_cfg, 1, seed=7)
    np.testing.assert_array_equal(again.obs, noisy.obs)  # the noise is seeded per episode
    # each noisy state is labelled with the teacher's action there, not the stepped one
    from hoi_agents.hierarchical.hoi_env import make_hoi_env
    from hoi_agents.hierarchical.scripted_target import scripted_teacher

    extra = {"object_name": cfg.objects[0]} if cfg.objects else {}  # episode 0's object
    env = make_hoi_env(cfg, **extra)
    env.set_stage(1 if cfg.stages.two_stage else 2)
    obs, _ = env.reset(seed=7)
    teacher = scripted_teacher(env)
    lo, hi = env.action_space.low, env.action_space.high
    rng = np.random.default_rng([7, 0])
    n_z = env.body_prior.latent_dim + env.hand_prior.latent_dim
    for t in range(4):
        label = np.clip(teacher(obs), lo, hi)
        np.testing.assert_array_equal(label, noisy.actions[t])
        stepped = label.copy()  # noise on all but the latents
        stepped[n_z:] = np.clip(label[n_z:] + rng.normal(0.0, 0.3, len(label) - n_z),
                                lo[n_z:], hi[n_z:])  # fmt: skip
        obs = env.step(stepped)[0]
    env.close()
    assert [p.name for p in tmp_path.iterdir()] == ["seed7_noise0.3_000000-000001.npz"]
    for bad in (-0.1, float("inf"), float("nan")):
        with pytest.raises(ValueError, match="imitate_noise must be a finite standard dev"):
            cfg.replace(imitate_noise=bad)


def test_a_run_killed_in_its_imitation_phase_resumes_from_its_cache(tmp_path, monkeypatch):
    near = {"kwargs": {"init_distance": [0.3, 0.45]}}
    cfg = load_config("hoi_smoke").replace(policy=POLICY, imitate_episodes=1, imitate_epochs=2,
                                           env=near)  # fmt: skip
    from hoi_agents.hierarchical import trainer

    def killed(*args, **kwargs):
        raise KeyboardInterrupt

    monkeypatch.setattr(trainer, "learn", killed)  # killed after the imitation's rollouts
    with pytest.raises(KeyboardInterrupt):
        run_hoi_training(cfg, tmp_path, progress_bar=False)
    monkeypatch.undo()
    (run_dir,) = list(tmp_path.iterdir())
    assert not list_checkpoints(run_dir)
    cached = sorted((run_dir / IMITATION_CACHE).iterdir())
    assert len(cached) == 1
    stamp = cached[0].stat().st_mtime_ns
    resume_hoi_training(run_dir)
    assert list_checkpoints(run_dir) and (run_dir / "imitation.json").is_file()
    assert cached[0].stat().st_mtime_ns == stamp  # read back, not rolled out again


def test_imitation_config_errors(tmp_path):
    cfg = load_config("hoi_smoke").replace(imitate_episodes=2)  # a loaded policy's baselines
    assert cfg.replace(policy={"action_mode": "joint"}).imitate_episodes == 2  # swap settings
    with pytest.raises(ValueError, match="the scripted grasp needs"):
        run_hoi_training(cfg, tmp_path / "runs", progress_bar=False)
    assert not (tmp_path / "runs").exists()  # refused before anything was written
    with pytest.raises(ValueError, match="imitate_episodes >= 0"):
        load_config("hoi_smoke").replace(policy=POLICY, imitate_episodes=-1)
    with pytest.raises(ValueError, match="imitate_epochs >= 1"):
        load_config("hoi_smoke").replace(policy=POLICY, imitate_epochs=0)


def test_a_cloned_run_config_takes_the_baselines_joint_mode():
    from hoi_agents.hierarchical.latent_env import joint_mode

    cfg = load_config("hoi_smoke").replace(
        policy={**POLICY, "twist_joint_weights": {"right_elbow": 0.5}}, imitate_episodes=3
    )
    joint = cfg.replace(policy=joint_mode(cfg.policy))  # what the report's zero/random rows run
    assert joint.policy.action_mode == "joint" and joint.imitate_episodes == 3


def test_clone_preset_holds_legs_and_clones_the_scripted_grasp():
    from hoi_agents.hierarchical.scripted import check_scripted_config

    cfg = load_config("hoi_cpu_clone")
    p = cfg.policy
    check_scripted_config(p)
    assert not p.residual_actions and p.residual_mode == "hold" and cfg.imitate_episodes == 1200
    assert cfg.total_steps == 10240 and p.twist_clamp and p.wrist_target
    assert p.controller_reference and p.hold_limits and cfg.seed == 1
    assert (p.finger_blend_open, p.finger_blend_ramp_s) == ("preshape", 1.2)
    assert not cfg.stages.two_stage and cfg.stages.fixed_share == 0.25
    assert cfg.ppo.learning_rate == 1.0e-5
    assert {"left_knee", "right_ankle"} <= set(p.residual_joints)
    assert p.twist_joint_weights["spine1"] == 0.1 and p.twist_joint_weights["left_hip"] < 1e-5
    assert cfg.ppo.log_std_init == -2.3 and cfg.ppo.log_std_held == -3.0
    # The priors the shipped policy was trained with (the copies it carries).
    shipped = json.loads((PRETRAINED / "hoi_cpu" / "priors.json").read_text())
    for spec, entry in ((cfg.body_prior, shipped["body_prior"]),
                        (cfg.hand_prior, shipped["hand_prior"])):  # fmt: skip
        data = resolve_checkpoint(spec).read_bytes()
        assert hashlib.sha256(data).hexdigest() == entry["sha256"]
