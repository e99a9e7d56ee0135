"""Rollouts the reports share: the trained actor beside zero- and random-action baselines.

:func:`baseline_actors` gives the three actors of every report row, :func:`rollout` one
episode with a held latent (observations, discriminator transitions, encoder conditions,
infos), :func:`walking_clips_figures` the feet's figures of the motion library's walking
clips that a body's foot skating is set beside (:func:`vs_clips`).
"""

from __future__ import annotations

from collections.abc import Callable
from typing import Any

import numpy as np

from hoi_agents.training.prior import FrozenPrior
from hoi_envs.metrics.body_track import clip_track, walking_clip_names
from hoi_envs.metrics.locomotion import feet_summary, track_walking

CLIP_SKATING_FACTOR: float = 2.0
"""``skates_within_2x_clips``: FS at most this many times the walking clips' (ours)."""

#: ``(obs (B, obs_dim), z (B, dim)) -> actions (B, act_dim)``.
Actor = Callable[[np.ndarray, np.ndarray], np.ndarray]


def baseline_actors(prior: FrozenPrior, seed: int = 0) -> dict[str, Actor]:
    """The trained prior and the zero- and random-action baselines, by name."""
    rng = np.random.default_rng(seed)
    low, high = prior.action_low, prior.action_high

    def zero(obs: np.ndarray, z: np.ndarray) -> np.ndarray:
        return np.zeros((len(obs), prior.act_dim), np.float32)

    def random(obs: np.ndarray, z: np.ndarray) -> np.ndarray:
        return rng.uniform(low, high, size=(len(obs), prior.act_dim)).astype(np.float32)

    return {"prior": prior, "zero_action": zero, "random_action": random}


def rollout(env, act: Actor, z: np.ndarray, steps: int, seed: int,
            options: dict[str, Any] | None = None) -> dict[str, Any]:  # fmt: skip
    """One episode with a fixed latent: observations, disc transitions, conditions, infos.

    ``options`` go to the env's ``reset`` (e.g. the tracker's starting frame).
    """
    obs, info = env.reset(seed=seed, options=options)
    obs_l, prev, nxt, cond, infos = [], [], [], [], []
    terminated = False
    for _ in range(steps):
        last = info["disc_obs"]
        obs_l.append(obs)
        obs, _, terminated, truncated, info = env.step(act(obs[None], z[None])[0])
        prev.append(last)
        nxt.append(info["disc_obs"])
        cond.append(info.get("enc_cond", np.zeros(0)))
        infos.append(info)
        if terminated or truncated:
            break
    return {"obs": np.array(obs_l), "transitions": np.concatenate([prev, nxt], axis=1),
            "cond": np.array(cond), "infos": infos, "terminated": bool(terminated)}  # fmt: skip


def walking_clips_figures() -> dict[str, Any]:
    """The feet's walking figures of the library's walking clips, pooled (no targets)."""
    names = walking_clip_names()
    tracks = [track_walking(*clip_track(name)) for name in names]
    return {"clips": names, **(feet_summary(tracks) if tracks else {})}


def vs_clips(fs: float, clips_fs: float | None) -> dict[str, Any]:
    """A row's FS beside the walking clips' (the ratio None where the clips' FS is 0)."""
    within = None if clips_fs is None else fs <= CLIP_SKATING_FACTOR * clips_fs
    return {
        "foot_skating_walking_clips": clips_fs,
        "foot_skating_vs_clips": fs / clips_fs if clips_fs else None,
        "skates_within_2x_clips": within,
    }
