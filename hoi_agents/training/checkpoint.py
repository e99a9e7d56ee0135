"""Run directories and atomic checkpoints (resuming: :mod:`.run`; frozen priors: :mod:`.prior`).

Layout of a run::

    runs/<name>-<NNN>/            new runs never reuse a directory
        config.yaml               resolved config at creation
        checkpoints/ckpt_<num_timesteps>.zip
        logs/seg-<KKK>/           one segment per (re)start: progress.csv, tensorboard events
        learning_curves.png
"""

from __future__ import annotations

import itertools
import json
import os
import re
import warnings
import zipfile
import zlib
from collections.abc import Callable
from pathlib import Path
from typing import Any

import numpy as np
from stable_baselines3.common.callbacks import BaseCallback

from hoi_agents.adversarial.amp_ppo import AdversarialPPO
from hoi_envs.util.io import atomic_open, write_bytes, write_json

CHECKPOINT_SUBDIR = "checkpoints"
#: Kept-best checkpoint of a run (see :class:`CheckpointCallback`).
BEST_CHECKPOINT = "best.zip"
#: Metric, value and steps of the kept-best checkpoint.
BEST_INFO = "best.json"
#: Best-checkpoint metrics read from the episode buffer: logger key -> Monitor field.
_EPISODE_KEYS = {"rollout/ep_len_mean": "l", "rollout/ep_rew_mean": "r"}
_CKPT_RE = re.compile(r"^ckpt_(\d+)\.zip$")
#: Member of every SB3 save zip (the model's attributes as JSON).
SB3_DATA_MEMBER = "data"
#: Suffix of a checkpoint set aside as unreadable (out of :func:`list_checkpoints`).
CORRUPT_SUFFIX = ".corrupt"


def new_run_dir(root: str | Path, name: str) -> Path:
    """Create and return ``root/<name>-<NNN>`` with the first free ``NNN`` (never reused)."""
    root = Path(root)
    root.mkdir(parents=True, exist_ok=True)
    for i in itertools.count():
        candidate = root / f"{name}-{i:03d}"
        try:
            candidate.mkdir()
        except FileExistsError:
            continue
        return candidate
    raise AssertionError("unreachable")


def atomic_save(model: AdversarialPPO, path: str | Path) -> Path:
    """Save ``model`` to ``path`` atomically (temp file in the same dir, fsync, os.replace).

    A reader (or a resume after ``SIGKILL``) sees either the previous file or the complete
    new one, never a partial zip.
    """
    with atomic_open(path, "wb") as fh:
        model.save(fh)
    return Path(path)


def checkpoint_path(run_dir: str | Path, num_timesteps: int) -> Path:
    """Path of the checkpoint written at ``num_timesteps``."""
    return Path(run_dir) / CHECKPOINT_SUBDIR / f"ckpt_{num_timesteps:012d}.zip"


def checkpoint_timesteps(path: str | Path) -> int:
    """``num_timesteps`` a periodic checkpoint was written at, read from its file name.

    Raises:
        ValueError: ``path`` is not named ``ckpt_<num_timesteps>.zip``.
    """
    m = _CKPT_RE.match(Path(path).name)
    if m is None:
        raise ValueError(f"{path} is not a periodic checkpoint (ckpt_<num_timesteps>.zip)")
    return int(m.group(1))


def list_checkpoints(run_dir: str | Path) -> list[Path]:
    """Checkpoints of a run, oldest (fewest timesteps) first."""
    ckpt_dir = Path(run_dir) / CHECKPOINT_SUBDIR
    if not ckpt_dir.is_dir():
        return []
    found = [(int(m.group(1)), p) for p in ckpt_dir.iterdir() if (m := _CKPT_RE.match(p.name))]
    return [p for _, p in sorted(found)]


def latest_checkpoint(run_dir: str | Path) -> Path:
    """Newest checkpoint of a run.

    Raises:
        FileNotFoundError: If the run has none.
    """
    ckpts = list_checkpoints(run_dir)
    if not ckpts:
        raise FileNotFoundError(f"no checkpoints under {Path(run_dir) / CHECKPOINT_SUBDIR}")
    return ckpts[-1]


def is_intact(path: str | Path) -> bool:
    """Whether a checkpoint zip reads back whole: SB3's ``data`` member, every member's CRC.

    NOTE: SB3 stores the members uncompressed, and each ``.pth`` member is a zip of its own:
    a truncated checkpoint can still open as the torch archive inside it, which has no
    ``data`` member.
    """
    try:
        with zipfile.ZipFile(path) as zf:
            return SB3_DATA_MEMBER in zf.namelist() and zf.testzip() is None
    except (OSError, EOFError, zipfile.BadZipFile, zlib.error):
        return False


def newest_intact_checkpoint(run_dir: str | Path) -> Path | None:
    """The newest checkpoint of a run that reads back whole (:func:`is_intact`), or None.

    Each newer one that does not (truncated or corrupt, e.g. copied in part) is renamed to
    ``<name>.corrupt`` beside it, with a warning naming it: it leaves the checkpoint list, so
    the run continues from the one before and writes the checkpoint of that step afresh
    (:func:`save_checkpoint` skips existing names).
    """
    for path in reversed(list_checkpoints(run_dir)):
        if is_intact(path):
            return path
        aside = path.with_name(path.name + CORRUPT_SUFFIX)
        os.replace(path, aside)
        warnings.warn(
            f"checkpoint {path} is truncated or corrupt (not a complete zip): moved to "
            f"{aside.name}, continuing from the checkpoint before it",
            RuntimeWarning,
            stacklevel=2,
        )
    return None


def save_checkpoint(model: AdversarialPPO, run_dir: str | Path) -> Path | None:
    """Write ``ckpt_<num_timesteps>.zip``; returns None (and writes nothing) if it exists."""
    path = checkpoint_path(run_dir, model.num_timesteps)
    if path.exists():
        return None
    return atomic_save(model, path)


def read_best(run_dir: str | Path) -> dict[str, Any] | None:
    """``{"metric", "value", "num_timesteps"}`` of a run's kept-best checkpoint, or None."""
    path = Path(run_dir) / CHECKPOINT_SUBDIR / BEST_INFO
    return json.loads(path.read_text()) if path.is_file() else None


class CheckpointCallback(BaseCallback):
    """Checkpoint every ``every_updates`` PPO updates and at the end; keep the best one.

    With ``best_metric``, the mean of that logger key over the updates since the previous
    checkpoint is compared at each checkpoint, and the checkpoint with the highest mean is
    copied to ``checkpoints/best.zip`` (``best.json`` beside it names metric, value and
    steps; a resumed run continues from the recorded best).

    NOTE: SB3 has no hook after ``train()``; the next ``on_rollout_start`` is the first
    point where the update is complete (its logger values are not yet dumped there), so
    periodic checkpoints are written and metrics read there.

    Args:
        run_dir: Run directory.
        every_updates: Period in PPO updates (0: only at the end).
        on_save: Called with the checkpoint path after each write (e.g. plotting).
        best_metric: Logger key to keep the best checkpoint by (None: off);
            ``rollout/ep_len_mean`` / ``rollout/ep_rew_mean`` come from the episode buffer.
    """

    def __init__(
        self,
        run_dir: str | Path,
        every_updates: int,
        on_save: Callable[[Path], Any] | None = None,
        best_metric: str | None = None,
    ) -> None:
        super().__init__(verbose=0)
        self.run_dir = Path(run_dir)
        self.every_updates = int(every_updates)
        self.on_save = on_save
        self.best_metric = best_metric
        self.updates_done = -1
        self.saved: list[Path] = []
        self._window: list[float] = []
        best = read_best(run_dir)
        self.best_value = float(best["value"]) if best and best["metric"] == best_metric else None

    def _metric(self) -> float | None:
        key = self.best_metric
        if key in _EPISODE_KEYS:
            buf = self.model.ep_info_buffer
            return float(np.mean([ep[_EPISODE_KEYS[key]] for ep in buf])) if buf else None
        value = self.model.logger.name_to_value.get(key)
        return None if value is None else float(value)

    def _save(self) -> None:
        path = save_checkpoint(self.model, self.run_dir)  # type: ignore[arg-type]
        if path is None:
            return
        self.saved.append(path)
        if self.best_metric and self._window:
            value = float(np.mean(self._window))
            self._window = []
            if self.best_value is None or value > self.best_value:
                self.best_value = value
                ckpt_dir = self.run_dir / CHECKPOINT_SUBDIR
                write_bytes(ckpt_dir / BEST_CHECKPOINT, path.read_bytes())
                info = {
                    "metric": self.best_metric,
                    "value": value,
                    "num_timesteps": int(self.model.num_timesteps),
                    "checkpoint": path.name,
                }
                write_json(ckpt_dir / BEST_INFO, info, indent=2)
        if self.on_save is not None:
            self.on_save(path)

    def _on_rollout_start(self) -> None:
        self.updates_done += 1
        if self.best_metric and self.updates_done:
            value = self._metric()
            if value is not None and np.isfinite(value):
                self._window.append(value)
        if self.every_updates and self.updates_done and self.updates_done % self.every_updates == 0:
            self._save()

    def _on_step(self) -> bool:
        return True

    def _on_training_end(self) -> None:
        self._save()


def load_checkpoint(
    path: str | Path,
    env: Any = None,
    demo_source: Any = None,
    device: str = "cpu",
    **settings: Any,
) -> AdversarialPPO:
    """Load a checkpoint (policy, discriminator, optimisers, normalisers, config).

    ``settings`` replace stored model attributes before the model is set up (SB3's ``load``
    keyword arguments), e.g. ``adversarial=`` or ``learning_rate=`` for a continued run.
    """
    return AdversarialPPO.load(path, env=env, device=device, demo_source=demo_source, **settings)
