"""Fixtures of the agents' tests."""

from __future__ import annotations

from pathlib import Path

import pytest


@pytest.fixture(scope="session")
def body_prior_run(tmp_path_factory: pytest.TempPathFactory) -> Path:
    """A real (untrained) BodyPrior-v0 checkpoint directory, as training writes it."""
    from hoi_agents.training.checkpoint import new_run_dir, save_checkpoint
    from hoi_agents.training.config_files import dump_config, load_config
    from hoi_agents.training.run import build_env, build_model

    cfg = load_config("body_smoke").replace(rewards={"task_reward_only": True}, env={"n_envs": 1})
    run_dir = new_run_dir(tmp_path_factory.mktemp("runs"), cfg.name)
    dump_config(cfg, run_dir / "config.yaml")
    env = build_env(cfg)
    try:
        save_checkpoint(build_model(cfg, env, None), run_dir)
    finally:
        env.close()
    return run_dir


WRIST_TARGET_ARM = ("spine1", "spine2", "spine3", "right_collar", "right_shoulder",
                    "right_elbow", "right_wrist")  # fmt: skip
"""The held joints of the ``wrist_target`` test envs (the spine and the right arm)."""


@pytest.fixture(scope="module")
def wrist_target_env_for():
    """Make (and close after the module) a latent env with the kept wrist target, per object.

    Keyword arguments of the factory are further ``LatentEnvConfig`` fields.

    The spine and the right arm held and moved through the target, the finger blend, no
    per-hinge actions; the shipped priors; the standing start 0.3-0.45 m from the object.
    """
    import gymnasium as gym
    from hoi_priors import BODY_PRIOR

    from hoi_agents.hierarchical.latent_env import LatentEnvConfig, LatentGraspEnv
    from hoi_agents.training.prior import load_prior

    made = []

    def make(object_name: str, **extra: object) -> LatentGraspEnv:
        config = LatentEnvConfig(residual_joints=WRIST_TARGET_ARM, residual_mode="hold",
                                 residual_scale=0.1, residual_actions=False, finger_blend=True,
                                 wrist_control=True, wrist_target=True, **extra)  # fmt: skip
        env = LatentGraspEnv(gym.make("hoi_envs:FullBodyGrasp-v0", object_name=object_name,
                                      init_distance=(0.3, 0.45)),
                             load_prior(BODY_PRIOR), load_prior("hand"), config)  # fmt: skip
        made.append(env)
        return env

    yield make
    for env in made:
        env.close()
