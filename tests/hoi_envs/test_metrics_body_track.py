"""Body tracks read from MuJoCo: the recorder's states and targets, clips on the body model."""

from __future__ import annotations

import gymnasium as gym
import numpy as np
import pytest

import hoi_envs  # noqa: F401  (registers the envs)
from hoi_envs.metrics import body_track as bt
from hoi_envs.metrics.ground import lowest_heights
from hoi_envs.metrics.locomotion import track_walking


def test_feet_are_the_protocols_foot_bodies():
    from hoi_envs.metrics.protocol import FOOT_BODIES

    assert sorted(bt.LEFT_FOOT_BODIES + bt.RIGHT_FOOT_BODIES) == sorted(FOOT_BODIES)


def test_recorder_records_the_start_and_every_step():
    env = bt.BodyTrackRecorder(gym.make("hoi_envs:BodyPrior-v0", max_episode_steps=5))
    with pytest.raises(ValueError, match="reset the env first"):
        env.track()
    env.reset(seed=0)
    data = env.unwrapped.data
    infos = [env.step(np.zeros(env.action_space.shape))[-1] for _ in range(5)]
    track = env.track()
    assert track.root.shape == (6, 3) and track.root_rot.shape == (6, 3, 3)
    np.testing.assert_array_equal(track.root[-1], data.xpos[env.unwrapped.model.body("pelvis").id])
    np.testing.assert_array_equal(env.targets, [i["root_target"] for i in infos])
    # The standing start: both feet on the floor (their lowest points within 2 cm of it).
    for foot in track.feet:
        assert foot.shape[0] == 6 and abs(lowest_heights(foot)[0]) < 0.02
    with pytest.raises(ValueError, match="rows must have shape"):
        env.reader.track(np.zeros((2, 5)))
    env.close()


def test_walking_clips_step_on_the_body_model():
    names = bt.walking_clip_names()
    assert names and all(bt.WALKING_CLIP_TAG in n for n in names)
    track, fps = bt.clip_track(names[0])
    walk = track_walking(track, fps)
    assert walk.travel_m > 1.0 and walk.lift_offs >= 4
