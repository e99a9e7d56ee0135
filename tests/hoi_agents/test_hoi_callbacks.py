"""Two-stage schedule and HOI logs (SB3 callbacks) on a fake model."""

from __future__ import annotations

import json

import pytest
from stable_baselines3.common.logger import configure

from hoi_agents.hierarchical.callbacks import STAGES_FILE, HOILogger, StageSchedule, read_stage
from hoi_agents.training.hoi_config import StageConfig


class FakeVecEnv:
    num_envs = 2

    def __init__(self):
        self.stages = []

    def env_method(self, name, *args, indices=None):
        assert name == "set_stage"
        self.stages.append(args[0] if indices is None else (args[0], indices))


class FakeModel:
    def __init__(self):
        self.num_timesteps = 0
        self.env = FakeVecEnv()
        self.logger = configure(None, [])

    def get_env(self):
        return self.env


def run(cb, model, episodes, steps_per_call=2):
    cb.init_callback(model)
    cb.on_training_start({}, {})
    for reached in episodes:
        model.num_timesteps += steps_per_call
        cb.update_locals({"infos": [{"grasp_reached": reached}, {}], "dones": [True, False]})
        cb.on_step()


def test_switch_by_steps_is_recorded(tmp_path):
    model = FakeModel()
    cb = StageSchedule(StageConfig(switch_steps=10, switch_grasp_rate=0.0), tmp_path)
    run(cb, model, [False] * 4)
    assert cb.stage == 1 and model.env.stages == [1]
    cb.update_locals({"infos": [{}, {}], "dones": [False, False]})
    model.num_timesteps = 10
    cb.on_step()
    assert cb.stage == 2 and model.env.stages == [1, 2]
    rec = json.loads((tmp_path / STAGES_FILE).read_text())
    assert rec["stage"] == 2 and rec["switched_at_step"] == 10 and rec["reason"] == "steps"
    cb.on_step()  # the schedule switches once
    assert model.env.stages == [1, 2]


def test_switch_by_grasp_rate_over_the_window(tmp_path):
    model = FakeModel()
    cb = StageSchedule(StageConfig(switch_grasp_rate=0.5, window=4), tmp_path)
    run(cb, model, [True, False, False])  # window not full yet
    assert cb.stage == 1
    cb.update_locals({"infos": [{"grasp_reached": False}, {}], "dones": [True, False]})
    cb.on_step()  # 1/4 < 0.5
    assert cb.stage == 1
    for reached in (True, True):
        cb.update_locals({"infos": [{"grasp_reached": reached}, {}], "dones": [True, False]})
        cb.on_step()
    assert cb.stage == 2  # last four: F F T T = 0.5
    rec = read_stage(tmp_path)
    assert rec["reason"] == "grasp_rate" and rec["grasp_rate"] == pytest.approx(0.5)


def test_resume_continues_in_the_recorded_stage(tmp_path):
    (tmp_path / STAGES_FILE).write_text(json.dumps({"stage": 2, "switched_at_step": 5}))
    model = FakeModel()
    cb = StageSchedule(StageConfig(switch_steps=1000), tmp_path)
    run(cb, model, [])
    assert cb.stage == 2 and model.env.stages == [2]


def test_single_stage_starts_free(tmp_path):
    model = FakeModel()
    cb = StageSchedule(StageConfig(two_stage=False), tmp_path)
    run(cb, model, [True] * 3)
    assert cb.stage == 2 and model.env.stages == [2] and not (tmp_path / STAGES_FILE).exists()


def test_bad_stage_file(tmp_path):
    (tmp_path / STAGES_FILE).write_text("{")
    with pytest.raises(ValueError, match="not valid JSON"):
        read_stage(tmp_path)
    (tmp_path / STAGES_FILE).write_text(json.dumps({"stage": 3}))
    with pytest.raises(ValueError, match="'stage' must be 1 or 2"):
        read_stage(tmp_path)
    with pytest.raises(ValueError, match="switch_grasp_rate"):
        StageConfig(switch_grasp_rate=1.5)


def test_logger_means_per_rollout():
    model = FakeModel()
    cb = HOILogger()
    cb.init_callback(model)
    cb.on_rollout_start()
    infos = [{"reward_task": 1.0, "reward_style": 2.0, "reward_style_body": 3.0,
              "reward_position": 0.5, "grasp_reached": True, "grasp_success": False},
             {"reward_task": 3.0, "reward_style": 0.0, "reward_style_body": 1.0,
              "reward_position": 0.0}]  # fmt: skip
    cb.update_locals({"infos": infos, "dones": [True, False]})
    cb.on_step()
    cb.on_rollout_end()
    values = model.logger.name_to_value
    assert values["task/total"] == 2.0 and values["style/total"] == 1.0
    assert values["style/body"] == 2.0 and values["task/position"] == 0.25
    assert values["grasp/reached_rate"] == 1.0 and values["grasp/success_rate"] == 0.0
    assert values["grasp/episodes"] == 1


def test_fixed_share_keeps_the_first_envs_fixed_in_stage_two(tmp_path):
    model = FakeModel()
    model.env.num_envs = 8
    cb = StageSchedule(StageConfig(switch_steps=4, switch_grasp_rate=0.0, fixed_share=0.25),
                       tmp_path)  # fmt: skip
    run(cb, model, [False] * 2)
    assert cb.stage == 2
    assert model.env.stages == [1, (1, [0, 1]), (2, [2, 3, 4, 5, 6, 7])]
    resumed = FakeModel()
    resumed.env.num_envs = 8
    run(StageSchedule(StageConfig(fixed_share=0.25), tmp_path), resumed, [])
    assert resumed.env.stages == [(1, [0, 1]), (2, [2, 3, 4, 5, 6, 7])]
    assert StageConfig().fixed_share == 0.0
    for bad in (-0.1, 1.0):
        with pytest.raises(ValueError, match="fixed_share"):
            StageConfig(fixed_share=bad)
