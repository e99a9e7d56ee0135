"""Reference states (qpos, qvel) from the motion library, for reference state initialisation.

AMP/ASE start episodes from random frames of the reference motions (reference state
initialisation, RSI) so that the policy sees the states the discriminator calls real from
the first update. :func:`reference_states` turns every frame of the default clips of a
category into the ``qpos`` of a given model and a ``qvel`` from the same finite differences
the playback uses (:func:`~hoi_envs.motion.playback.finite_difference_qvel`).
"""

from __future__ import annotations

import mujoco
import numpy as np

from hoi_envs.motion.clip import to_qpos
from hoi_envs.motion.library import load_clips
from hoi_envs.motion.playback import finite_difference_qvel


def reference_states(
    model: mujoco.MjModel, category: str = "body", groups: tuple[str, ...] | None = None
) -> tuple[np.ndarray, np.ndarray]:
    """``(qpos (N, nq), qvel (N, nv))`` of every frame of the clips of ``category``.

    Args:
        model: The model whose ``qpos`` the frames are converted to.
        category: ``"body"`` or ``"hand"``.
        groups: Library groups (default: the default groups).
    """
    qs, vs = [], []
    for clip in load_clips(category, groups):
        conv = to_qpos(clip, model)
        if len(conv.qpos) < 2:
            continue
        qs.append(conv.qpos)
        vs.append(finite_difference_qvel(model, conv.qpos, 1.0 / clip.fps))
    if not qs:
        raise ValueError(f"no {category!r} clips with at least 2 frames in the motion library")
    return np.concatenate(qs), np.concatenate(vs)
