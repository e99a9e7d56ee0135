"""Toy env + demo source for the hoi_agents tests (importable by subprocesses via PYTHONPATH).

A 2-D point mass: state (x, y, vx, vy), action = force in [-1, 1]^2. ``info["disc_obs"]``
is the state reached (reset and step), ``info["enc_cond"]`` a per-episode 2-D target; with
``labels=True`` ``info["drive_action"]`` is a teacher's action for the state reached: force
``-x`` (clipped) on the first axis, none (NaN) on the second.
"""

from __future__ import annotations

from typing import ClassVar

import gymnasium as gym
import numpy as np
from gymnasium import spaces

from hoi_agents.adversarial.demo import ArrayDemoSource
from hoi_agents.training.config import RunConfig
from hoi_agents.training.config_files import load_config

ENV_ID = "ToyPoint-v0"
MODULE_ENV_ID = f"toy_adversarial_env:{ENV_ID}"
DEMO_FACTORY = "toy_adversarial_env:demo_source"
DT = 0.1


class ToyPointEnv(gym.Env):
    """2-D point mass with discriminator features in its infos."""

    metadata: ClassVar[dict] = {"render_modes": ["rgb_array"]}
    disc_obs_dim = 4

    def __init__(
        self,
        reward: str = "neg_dist",
        terminate_radius: float | None = None,
        render_mode: str | None = None,
        labels: bool = False,
    ):
        self.render_mode = render_mode
        self.labels = labels
        self.reward_kind = reward
        self.terminate_radius = terminate_radius
        self.observation_space = spaces.Box(-np.inf, np.inf, (4,), np.float32)
        self.action_space = spaces.Box(-1.0, 1.0, (2,), np.float32)
        self.state = np.zeros(4)
        self.target = np.zeros(2)

    def step_info(self) -> dict:
        info = {"disc_obs": self.state.astype(np.float32), "enc_cond": self.target.copy()}
        if self.labels:
            info["drive_action"] = teacher_action(self.state)
        return info

    def reset(self, *, seed=None, options=None):
        super().reset(seed=seed)
        self.state = np.concatenate([self.np_random.uniform(-0.5, 0.5, 2), np.zeros(2)])
        self.target = self.np_random.uniform(-1, 1, 2).astype(np.float32)
        return self.state.astype(np.float32), self.step_info()

    def step(self, action):
        a = np.clip(np.asarray(action, np.float64), -1, 1)
        vel = 0.9 * self.state[2:] + DT * a
        pos = self.state[:2] + DT * vel
        self.state = np.concatenate([pos, vel])
        dist = float(np.linalg.norm(pos))
        reward = {"neg_dist": -dist, "zero": 0.0, "one": 1.0}[self.reward_kind]
        terminated = self.terminate_radius is not None and dist > self.terminate_radius
        return self.state.astype(np.float32), reward, terminated, False, self.step_info()


def teacher_action(state: np.ndarray) -> np.ndarray:
    """The toy teacher's action for ``state``: ``clip(-x, -1, 1)``, NaN on the second axis."""
    return np.array([np.clip(-state[0], -1.0, 1.0), np.nan], np.float32)


if ENV_ID not in gym.registry:
    gym.register(ENV_ID, entry_point=ToyPointEnv, max_episode_steps=20)


def demo_frames(n: int = 200) -> np.ndarray:
    """States of a point circling at radius 0.5 (the 'motion capture')."""
    theta = np.linspace(0, 4 * np.pi, n)
    pos = 0.5 * np.stack([np.cos(theta), np.sin(theta)], 1)
    vel = np.gradient(pos, DT, axis=0)
    return np.concatenate([pos, vel], 1).astype(np.float32)


def demo_source(kind: str, history_len: int) -> ArrayDemoSource:
    """Demo transitions of ``history_len + 1`` consecutive circle frames."""
    frames = demo_frames()
    h = history_len + 1
    windows = np.stack([frames[i : len(frames) - h + 1 + i] for i in range(h)], 1)
    return ArrayDemoSource(windows.reshape(windows.shape[0], -1))


def toy_config(**changes) -> RunConfig:
    """hand_smoke pointed at the toy env and demo source."""
    cfg = load_config("hand_smoke").replace(
        name="toy",
        env={"id": MODULE_ENV_ID, "kwargs": {}, "n_envs": 2},
        demo_source_factory=DEMO_FACTORY,
    )
    return cfg.replace(**changes) if changes else cfg
