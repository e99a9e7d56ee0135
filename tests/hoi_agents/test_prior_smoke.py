"""Smoke training of both priors on the real envs with the default motion library."""

from __future__ import annotations

import json

import pytest

from hoi_agents.cli.report import main as report_main
from hoi_agents.cli.train import run_training
from hoi_agents.training.config import load_config
from hoi_envs.envs.body_prior import TARGET_ROOT_RANGE

# Figures measured from the training logs and the clock, not from the rollouts.
_TIMING_KEYS = {"samples_per_s", "time_split", "wall_s"}


def _report(run_dir, out):
    argv = [str(run_dir), "--latents", "2", "--episodes", "2", "--out", str(out)]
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
    if kind == "hand":
        assert report["latents"] == 2
        assert set(report["synergy_coverage_rms_cm"]) >= {"open", "power", "pinch"}
        assert report["synergy_coverage_max_cm"] == max(report["synergy_coverage_rms_cm"].values())
        # Fingertips move within a hand's reach of every synergy pose (cm).
        assert 0.0 < report["synergy_coverage_max_cm"] < 15.0
    else:
        assert report["episodes"] == 2
        steps = report["episode_s"] * 30
        assert report["mean_episode_steps"] <= steps
        if report["stay_up_share"] == 1.0:
            assert report["mean_episode_steps"] == steps
        # Root targets are drawn within TARGET_ROOT_RANGE of the root; one step moves little.
        assert report["root_target_dist_start_m"] <= TARGET_ROOT_RANGE[1] + 0.05
    assert report["samples_per_s"] > 0
    # One progress row per PPO iteration.
    assert report["log_rows"] == model.num_timesteps // (cfg.ppo.n_steps * cfg.env.n_envs)
    assert set(report["time_split"]) >= {"rollout_s", "ppo_update_s", "disc_update_s"}
