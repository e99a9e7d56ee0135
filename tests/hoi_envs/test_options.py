"""Dataclass options from None, an instance or a mapping of fields."""

from __future__ import annotations

import pytest

from hoi_envs.task.rewards import BodyPriorRewardConfig, HOIRewardConfig
from hoi_envs.util.options import dataclass_option


def test_defaults_instances_and_mappings():
    assert dataclass_option(BodyPriorRewardConfig, None, "reward_config") == BodyPriorRewardConfig()
    cfg = HOIRewardConfig(w_jerk=1e-7)
    assert dataclass_option(HOIRewardConfig, cfg, "reward_config") is cfg
    got = dataclass_option(BodyPriorRewardConfig, {"beta_h": 0.05}, "reward_config")
    assert got.beta_h == 0.05 and got.beta_b == BodyPriorRewardConfig().beta_b


def test_errors_name_the_option_and_the_valid_fields():
    with pytest.raises(ValueError, match=r"unknown reward_config field\(s\) \['beta'\]; valid: "):
        dataclass_option(BodyPriorRewardConfig, {"beta": 1.0}, "reward_config")
    with pytest.raises(ValueError, match="reward_config must be None, an instance of "
                                         "BodyPriorRewardConfig or a mapping"):  # fmt: skip
        dataclass_option(BodyPriorRewardConfig, 3.0, "reward_config")
