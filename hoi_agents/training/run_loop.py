"""The training loop every run shares: log segments, checkpoints, learning curves.

:func:`learn` trains a model of a run folder (a skill prior's :class:`AdversarialPPO`, or the
hand-object policy's PPO) until the config's ``total_steps``: one new log segment per
(re)start with the config it trains with, a checkpoint every ``checkpoint_every`` updates
and at the end, the learning curves redrawn at each.
"""

from __future__ import annotations

from collections.abc import Sequence
from pathlib import Path
from typing import TypeVar

from stable_baselines3.common.base_class import BaseAlgorithm
from stable_baselines3.common.callbacks import BaseCallback, CallbackList
from stable_baselines3.common.logger import configure

from hoi_agents.training.checkpoint import CheckpointCallback
from hoi_agents.training.config import RunConfig
from hoi_agents.training.config_files import AnyRunConfig, dump_config
from hoi_agents.training.curves import CURVES, plot_learning_curves
from hoi_agents.training.hoi_config import HOIRunConfig

Config = TypeVar("Config", RunConfig, HOIRunConfig)


def new_log_segment(run_dir: Path) -> Path:
    """Create and return ``run_dir/logs/seg-<KKK>`` with the first free ``KKK``."""
    logs = run_dir / "logs"
    logs.mkdir(parents=True, exist_ok=True)
    k = len(list(logs.glob("seg-*")))
    while (logs / f"seg-{k:03d}").exists():
        k += 1
    seg = logs / f"seg-{k:03d}"
    seg.mkdir()
    return seg


def apply_overrides(
    cfg: Config, total_steps: int | None = None, n_envs: int | None = None
) -> Config:
    """``cfg`` with the command line's ``--total-steps`` / ``--n-envs`` (None: as it is)."""
    if total_steps is not None:
        cfg = cfg.replace(total_steps=total_steps)
    if n_envs is not None:
        cfg = cfg.replace(env={"n_envs": n_envs})
    return cfg


def learn(
    model: BaseAlgorithm,
    cfg: AnyRunConfig,
    run_dir: Path,
    resumed: bool,
    progress_bar: bool,
    extra_callbacks: Sequence[BaseCallback] = (),
    curves: Sequence[tuple[str, tuple[str, ...]]] = CURVES,
) -> BaseAlgorithm:
    """Train ``model`` in ``run_dir`` until ``cfg.total_steps``; returns it.

    Args:
        model: A fresh model (``resumed`` False: counts from step 0) or a loaded one.
        cfg: The config it trains with (written into the new log segment).
        run_dir: The run folder.
        resumed: Continue ``model.num_timesteps`` (else start the count at 0).
        progress_bar: SB3's progress bar.
        extra_callbacks: Callbacks beside the checkpoints (the HOI stage schedule, logs).
        curves: Panels of ``learning_curves.png``.
    """
    seg = new_log_segment(run_dir)
    dump_config(cfg, seg / "config.yaml")
    model.set_logger(configure(str(seg), ["csv", "tensorboard"]))
    callback = CallbackList(
        [
            CheckpointCallback(
                run_dir,
                cfg.checkpoint_every,
                on_save=lambda _p: plot_learning_curves(run_dir, curves),
                # HOI runs keep no best checkpoint: their figures come from the report.
                best_metric=cfg.best_metric if isinstance(cfg, RunConfig) else None,
            ),
            *extra_callbacks,
        ]
    )
    remaining = cfg.total_steps - model.num_timesteps
    if remaining > 0:
        # NOTE: with reset_num_timesteps=False SB3 adds num_timesteps to the budget itself.
        model.learn(
            remaining,
            callback=callback,
            reset_num_timesteps=not resumed,
            progress_bar=progress_bar,
        )
    plot_learning_curves(run_dir, curves)
    return model
