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
    if kind == "hand":
        assert -1.0 <= report["alignment_trained"] <= 1.0
        assert set(report["synergy_coverage_rms_cm"]) >= {"open", "power", "pinch"}
        assert 0.0 <= report["disc_demo_accuracy"] <= 1.0
    else:
        assert 0.0 <= report["stay_up_share"] <= 1.0
        assert report["root_target_dist_start_m"] >= 0.0
    assert report["samples_per_s"] > 0
    assert 0.99 < sum(report["time_split"].values()) < 1.01
