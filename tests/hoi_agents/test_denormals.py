"""Denormal floats are flushed once an AdversarialPPO exists (the CPU slowdown trap)."""

from __future__ import annotations

import torch as th

from hoi_agents.training.config_files import load_config
from hoi_agents.training.run import build_env, build_model


def test_model_setup_flushes_denormals():
    th.set_flush_denormal(False)
    tiny = th.tensor([1e-40], dtype=th.float32)
    assert float(tiny * 1.0) != 0.0  # a denormal survives by default
    cfg = load_config("hand_smoke")
    env = build_env(cfg)
    try:
        build_model(cfg, env, demo_source=None)
    finally:
        env.close()
    assert float(tiny * 1.0) == 0.0
