"""The skill priors train on the batched core when the run config selects it."""

from __future__ import annotations

import pytest

from hoi_agents.adversarial.amp_ppo import base_vec_env
from hoi_agents.training.config_files import load_config
from hoi_agents.training.run import build_env, run_training
from hoi_envs.batched import BatchedVecEnv


@pytest.mark.parametrize("kind", ["hand", "body"])
def test_smoke_preset_trains_on_the_batched_core(kind, tmp_path):
    cfg = load_config(f"{kind}_smoke").replace(env={"vec_env": "batched", "n_workers": 2})
    env = build_env(cfg)
    try:
        base = base_vec_env(env)
        assert isinstance(base, BatchedVecEnv) and base.worlds.nthread == 2
    finally:
        env.close()
    model, run_dir = run_training(cfg, out=tmp_path, progress_bar=False)
    assert model.num_timesteps >= cfg.total_steps  # 256 steps: 2 PPO updates of 64 x 2
    assert list((run_dir / "checkpoints").glob("*.zip"))
    assert (run_dir / "config.yaml").read_text().count("vec_env: batched") == 1


def test_config_names_the_vec_env_choices():
    cfg = load_config("hand_smoke")
    with pytest.raises(ValueError, match=r"env.vec_env must be one of .*'batched'.*'gpu'"):
        cfg.replace(env={"vec_env": "gpu"})
