"""Smoke training of both priors on the real envs with the default motion library."""

from __future__ import annotations

import json

import pytest

from hoi_agents.cli.report import main as report_main
from hoi_agents.cli.train import run_training
from hoi_agents.training.config import load_config


@pytest.mark.parametrize("kind", ["hand", "body"])
def test_smoke_training_and_report(kind, tmp_path):
    cfg = load_config(f"{kind}_smoke")
    model, run_dir = run_training(cfg, out=tmp_path, progress_bar=False)
    assert model.num_timesteps >= cfg.total_steps
    assert list((run_dir / "checkpoints").glob("*.zip"))
    assert (run_dir / "learning_curves.png").exists()
    out = tmp_path / "report.json"
    assert report_main([str(run_dir), "--latents", "2", "--episodes", "2", "--out", str(out)]) == 0
    report = json.loads(out.read_text())
    assert set(report) >= {"prior", "zero_action", "random_action", "training"}
    prior, zero = report["prior"], report["zero_action"]
    assert prior["z_sensitivity_sigma"] > 0  # different z, different actions
    if kind == "hand":
        assert zero["fingertip_spread_cm"] > 0 and zero["spread_from"] == "16 starts"
        assert report["random_action"]["spread_from"] == "one start"
        assert prior["demo_pose_distance_cm"] >= 0 and "disc_demo_accuracy" in prior
    else:
        # Zero action from the same starts lasts as long as it lasts: same seeds, same envs.
        assert 1 <= zero["mean_episode_steps"] <= 300
        assert report["env_kwargs"]["init_qpos"] == "library"
    training = report["training"]
    assert training["samples_per_s"] > 0 and training["steps"] >= cfg.total_steps
    assert 0.99 < sum(training["time_split"].values()) < 1.01
