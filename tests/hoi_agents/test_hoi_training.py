"""Smoke training of the hand-object policy: runs, checkpoints, resume, logs, CLI."""

from __future__ import annotations

import csv

import numpy as np
import pytest

from hoi_agents.cli.train import main as train_main
from hoi_agents.hierarchical.callbacks import read_stage
from hoi_agents.hierarchical.hoi_model import load_hoi_model
from hoi_agents.hierarchical.trainer import (
    is_hoi_run,
    load_hoi_run_config,
    resume_hoi_training,
    run_hoi_training,
)
from hoi_agents.training.checkpoint import list_checkpoints
from hoi_agents.training.config_files import load_config
from hoi_agents.training.hoi_config import HOIRunConfig

pytestmark = pytest.mark.xdist_group("hoi_training")


@pytest.fixture(scope="module")
def smoke_run(tmp_path_factory):
    cfg = load_config("hoi_smoke")
    model, run_dir = run_hoi_training(cfg, tmp_path_factory.mktemp("runs"), progress_bar=False)
    return model, run_dir


def _progress(run_dir):
    rows = []
    for path in sorted(run_dir.glob("logs/seg-*/progress.csv")):
        with open(path, newline="") as fh:
            rows += list(csv.DictReader(fh))
    return rows


def test_smoke_run_trains_checkpoints_and_logs(smoke_run):
    model, run_dir = smoke_run
    assert model.num_timesteps == 64
    assert [p.name for p in list_checkpoints(run_dir)] == [
        "ckpt_000000000032.zip", "ckpt_000000000064.zip"]  # fmt: skip
    assert (run_dir / "learning_curves.png").is_file() and is_hoi_run(run_dir)
    rows = _progress(run_dir)
    for key in ("task/total", "style/body", "style/hand", "task/position", "reward/total",
                "train/stage"):  # fmt: skip
        assert any(r.get(key) for r in rows), key
    # smoke: stage 2 after 32 steps, recorded with the run
    rec = read_stage(run_dir)
    assert rec["stage"] == 2 and rec["reason"] == "steps" and rec["switched_at_step"] == 32


def test_checkpoint_carries_the_observation_normaliser(smoke_run):
    model, run_dir = smoke_run
    loaded = load_hoi_model(list_checkpoints(run_dir)[-1])
    np.testing.assert_allclose(loaded.obs_rms.mean, model.obs_rms.mean)
    assert loaded.obs_rms.count == pytest.approx(model.obs_rms.count)
    assert not loaded.policy.log_std.requires_grad  # constant variance survives loading


def test_resume_continues_the_run(smoke_run):
    _, run_dir = smoke_run
    model = resume_hoi_training(run_dir, total_steps=96)
    assert model.num_timesteps == 96
    assert list_checkpoints(run_dir)[-1].name == "ckpt_000000000096.zip"
    assert len(list(run_dir.glob("logs/seg-*"))) == 2


def test_cli_trains_hoi(tmp_path, capsys):
    assert train_main(["hoi", "--config", "smoke", "--out", str(tmp_path), "--total-steps", "32",
                       "--no-progress-bar"]) == 0  # fmt: skip
    assert "hoi_smoke-000: 32 steps" in capsys.readouterr().out
    assert train_main(["hoi", "--config", "hand_smoke", "--out", str(tmp_path)]) == 2


def test_cli_init_from(smoke_run, tmp_path, capsys):
    _, run_dir = smoke_run
    out = tmp_path / "runs"
    assert train_main(["hoi", "--config", "smoke", "--out", str(out), "--total-steps", "16",
                       "--init-from", str(run_dir), "--no-progress-bar"]) == 0  # fmt: skip
    (new,) = out.iterdir()
    assert load_hoi_run_config(new).init_from == str(run_dir)
    # a missing source is refused before any run folder is made
    assert train_main(["hoi", "--config", "smoke", "--out", str(tmp_path / "none"),
                       "--init-from", str(tmp_path / "missing")]) == 2  # fmt: skip
    assert "does not exist" in capsys.readouterr().err and not (tmp_path / "none").exists()
    for argv in (["hand", "--init-from", str(run_dir)],
                 ["--resume", str(run_dir), "--init-from", str(run_dir)]):  # fmt: skip
        with pytest.raises(SystemExit):
            train_main(argv)


def test_hoi_presets_and_paper_constants():
    paper = load_config("hoi_paper")
    assert isinstance(paper, HOIRunConfig)
    assert paper.env.id == "hoi_envs:FullBodyGrasp-v0" and paper.env.n_envs == 2048  # B.3
    assert paper.ppo.n_steps == 32 and paper.ppo.learning_rate == 2e-5  # B.3, 3.3
    assert paper.ppo.gamma == 0.99 and paper.policy.llc_steps == 1  # 3.3: policies at 30 Hz
    assert paper.total_steps == 190_000 * 2048 * 32  # B.3: 190k epochs of 2048 envs x 32
    assert paper.stages.two_stage and paper.policy.target_guidance
    cpu = load_config("hoi_cpu")
    assert cpu.env.id == paper.env.id and cpu.policy.action_mode == "latent"


def test_bad_hoi_configs(tmp_path):
    bad = tmp_path / "bad.yaml"
    bad.write_text("kind: hoi\npolicy: {llc_steps: 0}\n")
    with pytest.raises(ValueError, match="llc_steps"):
        load_config(bad)
    bad.write_text("kind: hoi\nstages: {switch_step: 3}\n")
    with pytest.raises(ValueError, match=r"unknown key 'stages\.switch_step'"):
        load_config(bad)
    with pytest.raises(ValueError, match=r"no config\.yaml"):
        load_hoi_run_config(tmp_path)


def _saved_source(cfg, venv, path):
    """A fresh model of ``cfg`` whose every action row has mean 0.3 in its bias, saved."""
    import torch as th

    from hoi_agents.hierarchical.trainer import build_model

    source = build_model(cfg, venv)
    with th.no_grad():  # a head whose every row moves the mean
        source.policy.action_net.bias.fill_(0.3)
    source.save(path)
    return source


def test_init_from_zeroes_the_residual_rows_when_the_residual_mode_changes(tmp_path):
    import torch as th

    from hoi_agents.hierarchical.hoi_env import build_vec_env
    from hoi_agents.hierarchical.trainer import build_model
    from hoi_agents.hierarchical.warm_start import residual_rows

    cfg = load_config("hoi_smoke")
    policy = {"residual_joints": ("right_elbow",), "finger_blend": True}
    src_cfg = cfg.replace(policy=policy)
    venv = build_vec_env(src_cfg, n_envs=1)
    try:
        source = _saved_source(src_cfg, venv, tmp_path / "source.zip")
        hold = cfg.replace(policy={**policy, "residual_mode": "hold"},
                           init_from=str(tmp_path / "source.zip"))  # fmt: skip
        same = cfg.replace(policy=policy, init_from=str(tmp_path / "source.zip"))
        obs = th.as_tensor(np.random.default_rng(0).normal(size=(4, *venv.observation_space.shape)))
        means = []
        for run in (hold, same):
            model = build_model(run, venv)
            with th.no_grad():
                means.append(model.policy.get_distribution(obs.float()).distribution.mean.numpy())
        with th.no_grad():
            old = source.policy.get_distribution(obs.float()).distribution.mean.numpy()
    finally:
        venv.close()
    rows = residual_rows({"policy": {**policy}})
    assert (rows.start, rows.stop) == (-4, -1)  # the elbow's 3 hinges before the blend value
    np.testing.assert_array_equal(means[0][:, rows], 0.0)
    keep = np.ones(old.shape[1], bool)
    keep[rows] = False
    np.testing.assert_allclose(means[0][:, keep], old[:, keep], atol=1e-6)
    np.testing.assert_allclose(means[1], old, atol=1e-6)  # same mode: copied as it was
    assert residual_rows({"policy": {"residual_joints": ("a",)}}) == slice(-3, None)
    assert residual_rows({"policy": {}}) == slice(0, 0)


def test_init_from_copies_the_policy_and_extends_its_actions(smoke_run, tmp_path):
    import torch as th

    from hoi_agents.hierarchical.hoi_env import build_vec_env
    from hoi_agents.hierarchical.trainer import build_model
    from hoi_agents.hierarchical.warm_start import copy_policy_weights

    source, run_dir = smoke_run
    cfg = load_config("hoi_smoke")
    policy = {"residual_joints": ("right_elbow",), "finger_blend": True}
    extended = cfg.replace(policy=policy, init_from=str(run_dir))
    venv = build_vec_env(extended, n_envs=1)
    try:
        model = build_model(extended, venv)
        loaded = load_hoi_model(run_dir)  # the run's newest checkpoint
        n_old = loaded.action_space.shape[0]
        assert model.action_space.shape[0] == n_old + 4  # 3 elbow hinges + the blend value
        obs = np.random.default_rng(0).normal(size=(5, *model.observation_space.shape))
        with th.no_grad():
            mean = model.policy.get_distribution(th.as_tensor(obs).float()).distribution.mean
            old = loaded.policy.get_distribution(th.as_tensor(obs).float()).distribution.mean
        np.testing.assert_allclose(mean[:, :n_old].numpy(), old.numpy(), atol=1e-6)
        np.testing.assert_array_equal(mean[:, n_old:].numpy(), 0.0)
        std = model.policy.log_std.detach().numpy()
        np.testing.assert_allclose(std[:n_old], loaded.policy.log_std.detach().numpy())
        np.testing.assert_allclose(std[n_old:], extended.ppo.log_std_init)
        np.testing.assert_allclose(model.obs_rms.mean, loaded.obs_rms.mean)
        assert venv.obs_rms is model.obs_rms
        with pytest.raises(ValueError, match="actions may only be appended"):
            copy_policy_weights(model, loaded)
    finally:
        venv.close()
    with pytest.raises(ValueError, match="does not exist"):
        missing = extended.replace(init_from=str(tmp_path / "nothing"))
        venv = build_vec_env(missing, n_envs=1)
        try:
            build_model(missing, venv)
        finally:
            venv.close()


def test_multi_worker_vec_env_steps_as_the_in_process_one():
    from hoi_agents.hierarchical.hoi_env import build_vec_env
    from hoi_envs.vector import MultiEnvSubprocVecEnv

    cfg = load_config("hoi_smoke").replace(normalize_obs=False)
    multi_cfg = cfg.replace(env={**vars(cfg.env), "vec_env": "multi", "n_workers": 2})
    dummy, multi = build_vec_env(cfg.replace(env={**vars(cfg.env), "vec_env": "dummy"})), None
    try:
        multi = build_vec_env(multi_cfg)
        assert isinstance(multi, MultiEnvSubprocVecEnv) and multi.n_workers == 2
        np.testing.assert_array_equal(dummy.reset(), multi.reset())
        rng = np.random.default_rng(0)
        for _ in range(3):
            a = rng.uniform(-1, 1, (2, *dummy.action_space.shape)).astype(np.float32)
            (o1, r1, d1, _), (o2, r2, d2, _) = dummy.step(a), multi.step(a)
            np.testing.assert_array_equal(o1, o2)
            np.testing.assert_array_equal(r1, r2)
            np.testing.assert_array_equal(d1, d2)
    finally:
        dummy.close()
        if multi is not None:
            multi.close()
    with pytest.raises(ValueError, match="n_workers must be in"):
        build_vec_env(cfg.replace(env={**vars(cfg.env), "vec_env": "multi", "n_workers": 3}))


def test_residual_and_held_rows_without_residual_actions():
    from hoi_agents.hierarchical.warm_start import blend_row, held_rows, residual_rows

    run = {
        "policy": {
            "residual_joints": ("a", "b"),
            "residual_actions": False,
            "residual_mode": "hold",
            "finger_blend": True,
            "wrist_control": True,
        }
    }
    assert residual_rows(run) == slice(0, 0)
    assert held_rows(run, 12) == [6, 7, 8, 9, 10, 11]  # the twist only
    assert blend_row(run, 12) == 5


def test_residual_and_held_rows_with_blend_and_wrist_twist():
    from hoi_agents.hierarchical.warm_start import blend_row, held_rows, residual_rows

    full = {"residual_joints": ("a", "b"), "finger_blend": True, "wrist_control": True,
            "residual_mode": "hold"}  # fmt: skip
    # (z: 10, residuals: 6, blend: 1, twist: 6) = 23 actions
    assert residual_rows({"policy": full}) == slice(-13, -7)
    assert held_rows({"policy": full}, 23) == [*range(10, 16), *range(17, 23)]
    assert held_rows({"policy": {**full, "finger_blend": False}}, 22) == [*range(10, 22)]
    assert held_rows({"policy": {**full, "residual_mode": "prior", "wrist_control": False}},
                     17) == []  # fmt: skip
    assert blend_row({"policy": full}, 23) == 16
    assert blend_row({"policy": {**full, "wrist_control": False}}, 17) == 16
    assert blend_row({"policy": {**full, "finger_blend": False}}, 22) is None


def test_log_std_held_sets_only_the_held_rows(tmp_path):
    from hoi_agents.hierarchical.hoi_env import build_vec_env
    from hoi_agents.hierarchical.trainer import build_model
    from hoi_agents.hierarchical.warm_start import held_rows
    from hoi_agents.training.config import config_to_dict

    cfg = load_config("hoi_smoke").replace(
        policy={"residual_joints": ("right_elbow",), "residual_mode": "hold",
                "finger_blend": True, "wrist_control": True},
        ppo={"log_std_init": -1.6, "log_std_held": -3.0},
    )  # fmt: skip
    venv = build_vec_env(cfg, n_envs=1)
    try:
        model = build_model(cfg, venv)
        model.save(tmp_path / "source.zip")
        warm = build_model(cfg.replace(init_from=str(tmp_path / "source.zip"),
                                       ppo={"log_std_held": -2.5}), venv)  # fmt: skip
    finally:
        venv.close()
    n = model.action_space.shape[0]
    rows = held_rows(config_to_dict(cfg), n)
    assert len(rows) == 3 + 6
    log_std = model.policy.log_std.detach().numpy()
    np.testing.assert_allclose(log_std[rows], -3.0)
    np.testing.assert_allclose(np.delete(log_std, rows), -1.6)
    # After a warm start the run's own value wins over the copied one.
    np.testing.assert_allclose(warm.policy.log_std.detach().numpy()[rows], -2.5)


def test_init_hold_still_starts_holding_with_the_grasp_closed(tmp_path):
    import torch as th

    from hoi_agents.hierarchical.hoi_env import build_vec_env
    from hoi_agents.hierarchical.trainer import build_model

    policy = {"residual_joints": ("right_elbow",), "residual_mode": "hold", "finger_blend": True,
              "wrist_control": True}  # fmt: skip
    cfg = load_config("hoi_smoke").replace(policy=policy)
    venv = build_vec_env(cfg, n_envs=1)
    try:
        source = _saved_source(cfg, venv, tmp_path / "source.zip")
        still = build_model(cfg.replace(init_from=str(tmp_path / "source.zip"),
                                        init_hold_still=True), venv)  # fmt: skip
        obs = th.as_tensor(np.random.default_rng(0).normal(size=(4, *venv.observation_space.shape)))
        with th.no_grad():
            mean = still.policy.get_distribution(obs.float()).distribution.mean.numpy()
            old = source.policy.get_distribution(obs.float()).distribution.mean.numpy()
    finally:
        venv.close()
    n = mean.shape[1]
    held = [*range(n - 10, n - 7), *range(n - 6, n)]  # elbow hinges, then the twist
    np.testing.assert_array_equal(mean[:, held], 0.0)
    np.testing.assert_allclose(mean[:, n - 7], 1.0)  # the blend: fingers at the reference
    np.testing.assert_allclose(mean[:, : n - 10], old[:, : n - 10], atol=1e-6)  # latents kept
    with pytest.raises(ValueError, match="init_hold_still needs"):
        load_config("hoi_smoke").replace(init_hold_still=True)
