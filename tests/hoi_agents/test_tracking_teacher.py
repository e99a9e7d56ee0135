"""The motion tracker trains, and teaches a body prior through the kickstarting labels."""

from __future__ import annotations

import gymnasium as gym
import numpy as np
import pytest
from stable_baselines3.common.env_util import make_vec_env
from stable_baselines3.common.vec_env import DummyVecEnv

from hoi_agents.training.config_files import load_config
from hoi_agents.training.prior import load_prior
from hoi_agents.training.run import run_training
from hoi_agents.training.teacher import TrackerLabels, tracker_labels

STUDENT = "hoi_envs:BodyTracking-v0"


@pytest.fixture(scope="module")
def tracker_run(tmp_path_factory):
    _, run_dir = run_training(load_config("track_smoke"), out=tmp_path_factory.mktemp("trk"),
                              progress_bar=False)  # fmt: skip
    return run_dir


class _Constant:
    """A stand-in tracker acting ``a`` whatever it sees."""

    latent_dim, obs_dim, act_dim, source = 1, 481, 57, "constant"

    def __init__(self, a):
        self.a = np.asarray(a, np.float32)

    def __call__(self, obs, z):
        assert np.all(z[:, 0] == 1.0)
        return np.tile(self.a, (len(obs), 1))


def test_labels_command_what_the_tracker_commands():
    a = np.linspace(-1, 1, 57)
    env_t = gym.make(STUDENT).unwrapped
    env_s = gym.make(STUDENT, action_mode="prior").unwrapped
    _, info = env_s.reset(seed=4)
    env_t.reset(seed=4)
    label = tracker_labels(_Constant(a * 0.2), info["tracker_obs"][None],
                           info["tracker_offset"][None], env_s.residual_scale)[0]  # fmt: skip
    np.testing.assert_allclose(env_s.pd_targets(label), env_t.pd_targets(a * 0.2), atol=1e-6)
    # An offset past the prior's range is clipped to it.
    big = tracker_labels(_Constant(np.ones(57)), info["tracker_obs"][None],
                         np.full((1, 57), 0.9), 0.5)  # fmt: skip
    np.testing.assert_array_equal(big, 1.0)


def test_wrapper_labels_steps_and_resets(tracker_run):
    venv = make_vec_env(STUDENT, n_envs=2, seed=0, env_kwargs={"action_mode": "prior",
                        "max_episode_steps": 3}, vec_env_cls=DummyVecEnv)  # fmt: skip
    env = TrackerLabels(venv, tracker_run)
    try:
        assert env.tracker.obs_dim == 481 and env.tracker.latent_dim == 1
        env.reset()
        for info in venv.reset_infos:  # written into the base env's reset infos
            assert info["drive_action"].shape == (57,)
            assert np.all(np.abs(info["drive_action"]) <= 1)
        for _ in range(3):
            _, _, dones, infos = env.step(np.zeros((2, 57)))
            assert all(np.all(np.isfinite(i["drive_action"])) for i in infos)
        assert dones.all()  # the 3-step limit: the fresh episodes' reset infos are labelled
        for info in venv.reset_infos:
            obs = np.asarray(info["tracker_obs"], np.float32)[None]
            expected = tracker_labels(env.tracker, obs, info["tracker_offset"][None], 0.5)[0]
            # NOTE: close, not equal: the wrapper ran a batch of 2 rows, this a batch of 1.
            np.testing.assert_allclose(info["drive_action"], expected, rtol=1e-5, atol=1e-7)
    finally:
        env.close()


def test_teacher_needs_the_students_view(tracker_run):
    venv = make_vec_env("hoi_envs:BodyPrior-v0", n_envs=1, vec_env_cls=DummyVecEnv)
    with pytest.raises(ValueError, match="action_mode 'prior'"):
        TrackerLabels(venv, tracker_run)
    venv = make_vec_env(STUDENT, n_envs=1, env_kwargs={"action_mode": "prior"},
                        vec_env_cls=DummyVecEnv)  # fmt: skip
    with pytest.raises(ValueError, match="not a tracker of this env"):
        TrackerLabels(venv, load_prior("body"))


def test_student_run_fits_the_tracker(tracker_run, tmp_path):
    cfg = load_config("body_walk_cpu").replace(
        env={"n_envs": 2, "n_workers": 1, "vec_env": "dummy", "teacher": str(tracker_run)},
        ppo={"n_steps": 64, "batch_size": 64, "n_epochs": 2, "pi_net_arch": (16,),
             "vf_net_arch": (16,)},
        disc={"hidden": (16, 16, 16), "batch_size": 32, "minibatches": 2,
              "replay_capacity": 2048},
        total_steps=256, checkpoint_every=2,
    )  # fmt: skip
    model, run_dir = run_training(cfg, out=tmp_path, progress_bar=False)
    assert model.num_timesteps >= 256
    log = (next((run_dir / "logs").glob("seg-*")) / "progress.csv").read_text()
    assert "train/drive_bc_loss" in log
    prior = load_prior(run_dir)
    assert prior.obs_dim == 325 and prior.latent_dim == 16  # BodyPrior-v0's interface
    # Used in the body prior's own env; the tracking env is where it was trained.
    assert prior.env_id == "hoi_envs:BodyPrior-v0" and prior.train_env_id == STUDENT
    env = prior.make_env()
    obs, _ = env.reset(seed=0)
    assert prior(obs[None], np.ones((1, 16))).shape == (1, 57)


def test_tracker_report_beside_baselines(tracker_run):
    from hoi_agents.cli.report import report

    res = report(tracker_run, episodes=2, seed=5)
    assert res["kind"] == "tracker" and res["seed"] == 5 and len(set(res["clips"])) == 2
    for row in ("prior", "zero_action", "random_action"):
        r = res[row]
        shares = r["completion_share"] + r["fall_share"] + r["off_reference_share"]
        assert shares == pytest.approx(1.0)
        assert 0 < r["followed_s"] <= r["clip_s"] + 1e-9 and r["tracking_error_m"] >= 0
        assert "root_reach_share" in r and "foot_skating" in r
    with pytest.raises(ValueError, match="motion tracker"):
        report(tracker_run, episodes=1, env_overrides={"reset_noise": 0.0})


def test_report_cli_measures_a_tracker(tracker_run, tmp_path):
    import json

    from hoi_agents.cli.report import main

    out = tmp_path / "r.json"
    assert main([str(tracker_run), "--episodes", "1", "--out", str(out)]) == 0
    assert json.loads(out.read_text())["kind"] == "tracker"


def test_resume_with_another_fixed_sigma_sets_it(tracker_run, tmp_path):
    import math
    import shutil

    from hoi_agents.training.checkpoint import latest_checkpoint
    from hoi_agents.training.config_files import dump_config
    from hoi_agents.training.run import resume_training

    ckpt = latest_checkpoint(tracker_run)
    run = tmp_path / "fine-000"
    (run / "checkpoints").mkdir(parents=True)
    shutil.copy(ckpt, run / "checkpoints" / ckpt.name)
    cfg = load_config("track_smoke").replace(name="fine", ppo={"log_std_init": -3.0},
                                             total_steps=512)  # fmt: skip
    dump_config(cfg, run / "config.yaml")
    model = resume_training(run)
    assert model.num_timesteps >= 512
    np.testing.assert_allclose(model.policy.log_std.detach().numpy(), -3.0)
    assert math.isclose(load_prior(run).model.policy.log_std[0].item(), -3.0)
