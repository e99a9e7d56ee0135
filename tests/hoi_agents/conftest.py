"""Fixtures of the agents' tests."""

from __future__ import annotations

from pathlib import Path

import pytest


@pytest.fixture(scope="session")
def body_prior_run(tmp_path_factory: pytest.TempPathFactory) -> Path:
    """A real (untrained) BodyPrior-v0 checkpoint directory, as training writes it."""
    from hoi_agents.cli.train import build_env, build_model
    from hoi_agents.training.checkpoint import new_run_dir, save_checkpoint
    from hoi_agents.training.config import dump_config, load_config

    cfg = load_config("body_smoke").replace(rewards={"task_reward_only": True}, env={"n_envs": 1})
    run_dir = new_run_dir(tmp_path_factory.mktemp("runs"), cfg.name)
    dump_config(cfg, run_dir / "config.yaml")
    env = build_env(cfg)
    try:
        save_checkpoint(build_model(cfg, env, None), run_dir)
    finally:
        env.close()
    return run_dir
