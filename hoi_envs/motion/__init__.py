"""Reference motions: the clip format, playback through the env features, the default library.

* :mod:`~hoi_envs.motion.clip` -- :class:`MotionClip`, ``.npz`` storage, resampling,
  windows, conversion to ``qpos``;
* :mod:`~hoi_envs.motion.archive` -- :func:`read_npz`, the one reader of every motion
  ``.npz`` (a bad file raises one error naming it and what is wrong);
* :mod:`~hoi_envs.motion.playback` -- features of a clip from the environments' own code;
* :mod:`~hoi_envs.motion.library` -- the open default library (finger clips, procedural
  body clips, DeepMimic retargets), generated at first use and cached on disk;
* :mod:`~hoi_envs.motion.demo` -- :func:`demo_source`, the discriminator's demo sampler;
* :mod:`~hoi_envs.motion.states` -- reference states (qpos, qvel) for reference state
  initialisation;
* :mod:`~hoi_envs.motion.importers` -- the user's own GRAB, AMASS (SMPL-X) and BVH files.

Command line: ``python -m hoi_envs.motion list | info CLIP | render CLIP OUT.mp4 | stats |
import grab|amass|bvh PATH``.
"""

from __future__ import annotations

import importlib
from typing import Any

_EXPORTS = {
    "NpzFileError": "archive",
    "read_npz": "archive",
    "ClipFormatError": "clip",
    "MotionClip": "clip",
    "load_npz": "clip",
    "resample": "clip",
    "save_npz": "clip",
    "to_qpos": "clip",
    "window": "clip",
    "MotionDemoSource": "demo",
    "demo_source": "demo",
    "library_stats": "library",
    "list_clips": "library",
    "load_clip": "library",
    "clip_disc_features": "playback",
}

__all__ = sorted(_EXPORTS)


def __getattr__(name: str) -> Any:
    # NOTE: lazy so that ``python -m hoi_envs.motion render`` can select the headless GL
    # backend (MUJOCO_GL) before anything imports mujoco.
    if name in _EXPORTS:
        return getattr(importlib.import_module(f"{__name__}.{_EXPORTS[name]}"), name)
    raise AttributeError(f"module {__name__!r} has no attribute {name!r}")
