"""What a motion tracker learned (``BodyTracking-v0``), beside zero- and random-action baselines.

``python -m hoi_agents.report TRACKER`` measures a tracker run with :func:`tracker_report`:
one episode per reference clip drawn (without repeats, by the seed) from the env's clips,
from the clip's first frame to its end or 10 s, for the trained tracker and, on the same
clips, for zero action (the reference's pose as the PD target, nothing corrected) and
uniformly random residuals:

* ``completion_share``: clips followed to their end (or for 10 s) without a termination (a
  fall, or the body 0.5 m off the reference); ``followed_s``, the mean time followed;
* ``fall_share`` and ``off_reference_share``: how the others ended;
* ``mean_episode_s`` and ``tracking_error_m`` (the mean over steps of the root's and key
  bodies' mean distance from the reference's);
* the body report's walking figures (:mod:`hoi_envs.metrics.locomotion`) with the targets
  the env gives (the reference's next place of rest): ``root_reach_share`` over the windows
  whose target starts 0.6-1.5 m away, ``foot_skating`` beside the library's walking clips,
  ``steps_per_metre``.
"""

from __future__ import annotations

from typing import Any

import numpy as np

from hoi_agents.report_rollouts import baseline_actors, rollout, walking_clips_figures
from hoi_agents.training.prior import FrozenPrior
from hoi_envs.envs.base import POLICY_HZ
from hoi_envs.metrics.body_track import BodyTrackRecorder
from hoi_envs.metrics.locomotion import track_walking, walking_summary

TRACKER_EPISODE_STEPS: int = 300
"""Longest episode (10 s) of the tracker report."""
TRACKER_ENV_ID: str = "hoi_envs:BodyTracking-v0"
"""The env a tracker is trained in."""


def is_tracker(prior: FrozenPrior) -> bool:
    """Whether the model is a motion tracker (trained in ``BodyTracking-v0``, tracker mode)."""
    return (prior.train_env_id == TRACKER_ENV_ID
            and prior.train_env_kwargs.get("action_mode", "tracker") == "tracker")  # fmt: skip


def tracker_report(prior: FrozenPrior, episodes: int = 20, seed: int = 0) -> dict[str, Any]:
    """The tracker figures (module docstring) for the tracker and both baselines.

    ``episodes`` clips (all when fewer) are drawn by ``seed``; episode ``i`` of every actor
    starts at the first frame of clip ``i`` with ``reset(seed=seed + i)``. The tracker's
    latent (an input it ignores) is the unit vector.
    """
    env = BodyTrackRecorder(prior.make_env(max_episode_steps=TRACKER_EPISODE_STEPS))
    ref = env.unwrapped.reference
    picks = np.random.default_rng(seed).permutation(len(ref.names))[:episodes]
    episodes = len(picks)
    z = np.zeros(prior.latent_dim, np.float32)
    z[0] = 1.0
    clips = walking_clips_figures()
    out: dict[str, Any] = {"kind": "tracker", "episodes": episodes, "seed": seed,
                           "clips": [ref.names[k] for k in picks],
                           "episode_s": TRACKER_EPISODE_STEPS / POLICY_HZ,
                           "env_kwargs": dict(prior.env_kwargs),
                           "walking_clips": clips}  # fmt: skip
    for name, act in baseline_actors(prior, seed).items():
        runs, walks, ends = [], [], []
        for i, k in enumerate(picks):
            run = rollout(env, act, z, TRACKER_EPISODE_STEPS, seed + i,
                          {"frame": int(ref.starts[k])})  # fmt: skip
            runs.append(run)
            walks.append(track_walking(env.track(), POLICY_HZ, env.targets,
                                       last_window_cut=not run["terminated"]))  # fmt: skip
            ends.append("fall" if run["terminated"] and env.unwrapped.fallen()
                        else "off" if run["terminated"] else "done")  # fmt: skip
        errors = np.concatenate([[i["tracking_error_m"] for i in r["infos"]
                                  if "tracking_error_m" in i] for r in runs])  # fmt: skip
        res: dict[str, Any] = {
            "completion_share": ends.count("done") / episodes,
            "fall_share": ends.count("fall") / episodes,
            "off_reference_share": ends.count("off") / episodes,
            "followed_s": float(np.mean([len(r["infos"]) for r in runs])) / POLICY_HZ,
            "clip_s": float(np.mean([min(ref.clip_end[ref.starts[k]] - ref.starts[k],
                                         TRACKER_EPISODE_STEPS) for k in picks])) / POLICY_HZ,
            "tracking_error_m": float(errors.mean()) if errors.size else None,
            **walking_summary(walks),
        }
        fs = clips.get("foot_skating")
        res["foot_skating_vs_clips"] = res["foot_skating"] / fs if fs else None
        out[name] = res
    env.close()
    return out
