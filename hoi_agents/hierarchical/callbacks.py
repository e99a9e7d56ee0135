"""SB3 callbacks of the hand-object policy: the two-stage schedule and the reward/grasp logs.

:class:`StageSchedule` starts every env in stage 1 (object fixed to the table) and switches
them to stage 2 (free object; a ``fixed_share`` of them may stay fixed) at the first of a
step budget or a stage-1 grasp rate
(:class:`~hoi_agents.training.hoi_config.StageConfig`); the switch is written to
``<run>/stages.json`` (step, reason, grasp rate) so a resumed run continues in its stage and
the run records when it happened.

:class:`HOILogger` logs, per rollout, the mean of every reward term the latent env reports
(``task/<term>`` for the env's task terms, ``task/total``, ``style/body``, ``style/hand``,
``style/total``, ``reward/total``) and the episode outcomes (``grasp/reached_rate``,
``grasp/success_rate`` over the episodes that ended in the rollout).
"""

from __future__ import annotations

import json
import os
from collections import deque
from pathlib import Path
from typing import Any

import numpy as np
from stable_baselines3.common.callbacks import BaseCallback

from hoi_agents.training.hoi_config import StageConfig

STAGES_FILE = "stages.json"


def read_stage(run_dir: str | Path) -> dict[str, Any]:
    """The recorded stage of a run (``{"stage": 1}`` when nothing was recorded)."""
    path = Path(run_dir) / STAGES_FILE
    if not path.is_file():
        return {"stage": 1}
    try:
        data = json.loads(path.read_text())
    except json.JSONDecodeError as exc:
        raise ValueError(f"{path}: not valid JSON ({exc})") from exc
    if data.get("stage") not in (1, 2):
        raise ValueError(f"{path}: 'stage' must be 1 or 2, got {data.get('stage')!r}")
    return data


def _write_json(path: Path, data: dict[str, Any]) -> None:
    tmp = path.with_name(f".{path.name}.{os.getpid()}.tmp")
    tmp.write_text(json.dumps(data, indent=2))
    os.replace(tmp, path)


def grasp_rate(outcomes: deque[bool] | list[bool]) -> float:
    """Share of ``True`` in ``outcomes`` (NaN when empty)."""
    return float(np.mean(outcomes)) if len(outcomes) else float("nan")


class StageSchedule(BaseCallback):
    """Two-stage schedule over the envs of a run (module docstring).

    Args:
        config: When to switch.
        run_dir: Run folder (``stages.json`` is read at start and written at the switch);
            None: nothing is recorded.
    """

    def __init__(self, config: StageConfig, run_dir: str | Path | None = None) -> None:
        super().__init__(verbose=0)
        self.config = config
        self.run_dir = Path(run_dir) if run_dir is not None else None
        self.stage = 1 if config.two_stage else 2
        self.recent: deque[bool] = deque(maxlen=config.window)
        self.switch: dict[str, Any] | None = None

    def _on_training_start(self) -> None:
        if self.config.two_stage and self.run_dir is not None:
            recorded = read_stage(self.run_dir)
            self.stage = int(recorded["stage"])
            self.switch = recorded if self.stage == 2 else None
        self._apply_stage()

    def _apply_stage(self) -> None:
        """Set every env's stage (in stage 2 the first ``fixed_share`` of them stay at 1)."""
        env = self.training_env
        fixed = round(self.config.fixed_share * env.num_envs) if self.stage == 2 else 0
        if not fixed:
            env.env_method("set_stage", self.stage)
            return
        env.env_method("set_stage", 1, indices=list(range(fixed)))
        if fixed < env.num_envs:
            env.env_method("set_stage", 2, indices=list(range(fixed, env.num_envs)))

    def _reason(self) -> str | None:
        cfg = self.config
        if cfg.switch_steps and self.num_timesteps >= cfg.switch_steps:
            return "steps"
        if (cfg.switch_grasp_rate and len(self.recent) >= cfg.window
                and grasp_rate(self.recent) >= cfg.switch_grasp_rate):  # fmt: skip
            return "grasp_rate"
        return None

    def _on_step(self) -> bool:
        for info, done in zip(self.locals["infos"], self.locals["dones"]):
            if done:
                self.recent.append(bool(info.get("grasp_reached", False)))
        if self.stage == 1:
            reason = self._reason()
            if reason is not None:
                self.stage = 2
                rate = grasp_rate(self.recent)
                self.switch = {"stage": 2, "switched_at_step": int(self.num_timesteps),
                               "reason": reason, "grasp_rate": None if np.isnan(rate) else rate,
                               "episodes": len(self.recent)}  # fmt: skip
                self._apply_stage()
                if self.run_dir is not None:
                    _write_json(self.run_dir / STAGES_FILE, self.switch)
        self.logger.record("train/stage", self.stage)
        return True


class HOILogger(BaseCallback):
    """Means of the latent env's reward terms and episode outcomes per rollout."""

    def __init__(self) -> None:
        super().__init__(verbose=0)
        self._sums: dict[str, float] = {}
        self._n = 0
        self._episodes: list[tuple[bool, bool]] = []

    def _on_rollout_start(self) -> None:
        self._sums, self._n, self._episodes = {}, 0, []

    def _on_step(self) -> bool:
        for info, done in zip(self.locals["infos"], self.locals["dones"]):
            self._n += 1
            for key, value in info.items():
                if key.startswith("reward_"):
                    self._sums[key] = self._sums.get(key, 0.0) + float(value)
            if done:
                self._episodes.append((bool(info.get("grasp_reached", False)),
                                       bool(info.get("grasp_success", False))))  # fmt: skip
        return True

    def _on_rollout_end(self) -> None:
        if not self._n:
            return
        mean = {k: v / self._n for k, v in self._sums.items()}
        for key, value in mean.items():
            name = key[len("reward_") :]
            if name in ("task", "style"):
                self.logger.record(f"{name}/total", value)
            elif name.startswith("style_"):
                self.logger.record(f"style/{name[len('style_') :]}", value)
            else:
                self.logger.record(f"task/{name}", value)
        rewards = self.locals.get("rollout_buffer")
        if rewards is not None:
            self.logger.record("reward/total", float(np.mean(rewards.rewards)))
        if self._episodes:
            reached, success = zip(*self._episodes)
            self.logger.record("grasp/reached_rate", float(np.mean(reached)))
            self.logger.record("grasp/success_rate", float(np.mean(success)))
            self.logger.record("grasp/episodes", len(self._episodes))
