"""Smoke training of both priors on the real envs with the default motion library."""

from __future__ import annotations

import json

import numpy as np
import pytest

from hoi_agents.cli.report import SPREAD_STARTS
from hoi_agents.cli.report import main as report_main
from hoi_agents.training.config_files import load_config
from hoi_agents.training.run import run_training

# Figures measured from the training logs and the clock, not from the rollouts.
_TIMING_KEYS = {"training"}


def _report(run_dir, out):
    argv = [str(run_dir), "--latents", "2", "--episodes", "2", "--no-grasp-test", "--out", str(out)]
    assert report_main(argv) == 0
    return json.loads(out.read_text())


@pytest.mark.slow
@pytest.mark.parametrize("kind", ["hand", "body"])
def test_smoke_training_and_report(kind, tmp_path):
    cfg = load_config(f"{kind}_smoke")
    model, run_dir = run_training(cfg, out=tmp_path, progress_bar=False)
    assert model.num_timesteps >= cfg.total_steps
    assert list((run_dir / "checkpoints").glob("*.zip"))
    assert (run_dir / "learning_curves.png").exists()
    report = _report(run_dir, tmp_path / "report.json")
    again = _report(run_dir, tmp_path / "again.json")
    # The rollouts are seeded: a second report reproduces every rollout figure exactly.
    assert {k: v for k, v in report.items() if k not in _TIMING_KEYS} == {
        k: v for k, v in again.items() if k not in _TIMING_KEYS
    }
    assert set(report) >= {"prior", "zero_action", "random_action", "training"}
    prior, zero = report["prior"], report["zero_action"]
    assert prior["z_sensitivity_sigma"] > 0  # different z, different actions
    if kind == "hand":
        assert report["latents"] == 2
        assert zero["fingertip_spread_cm"] > 0 and zero["spread_from"] == "16 starts"
        assert report["random_action"]["spread_from"] == "one start"
        # The spread is the mean over SPREAD_STARTS starts, each listed.
        for res in (prior, zero, report["random_action"]):
            per_start = res["fingertip_spread_cm_per_start"]
            assert len(per_start) == SPREAD_STARTS and len(set(per_start)) > 1
            assert res["fingertip_spread_cm"] == pytest.approx(np.mean(per_start))
        # Fingertips stay within a hand's reach of some demo pose (cm).
        assert 0.0 <= prior["demo_pose_distance_cm"] < 15.0 and "disc_demo_accuracy" in prior
    else:
        assert report["episodes"] == 2 and report["env_kwargs"]["init_qpos"] == "library"
        steps = report["episode_s"] * 30
        for res in (prior, zero, report["random_action"]):
            assert 1 <= res["mean_episode_steps"] <= steps
            if res["upright_share"] == 1.0:
                assert res["mean_episode_steps"] == steps
    training = report["training"]
    assert training["samples_per_s"] > 0 and training["steps"] >= cfg.total_steps
    # One progress row per PPO iteration.
    assert training["log_rows"] == model.num_timesteps // (cfg.ppo.n_steps * cfg.env.n_envs)
    assert set(training["time_split"]) >= {"rollout_s", "ppo_update_s", "disc_update_s"}
