"""Reference states (qpos, qvel) from the motion library, for reference state initialisation.

AMP/ASE start episodes from random frames of the reference motions (reference state
initialisation, RSI) so that the policy sees the states the discriminator calls real from
the first update. :func:`reference_states` turns every frame of the default clips of a
category into the ``qpos`` of a given model and a ``qvel`` from finite differences of
consecutive frames (``mj_differentiatePos`` / dt: exact for the free joint's quaternion).
"""

from __future__ import annotations

import mujoco
import numpy as np

from hoi_envs.motion.clip import to_qpos
from hoi_envs.motion.library import load_clips


def clip_states(qpos: np.ndarray, model: mujoco.MjModel, fps: float) -> np.ndarray:
    """``(T, nv)`` velocities of a ``(T, nq)`` qpos sequence (forward differences; last = prev)."""
    qpos = np.asarray(qpos, dtype=np.float64)
    if qpos.ndim != 2 or qpos.shape[1] != model.nq or len(qpos) < 2:
        raise ValueError(f"qpos must have shape (T >= 2, {model.nq}), got {qpos.shape}")
    qvel = np.zeros((len(qpos), model.nv))
    for t in range(len(qpos) - 1):
        mujoco.mj_differentiatePos(model, qvel[t], 1.0 / fps, qpos[t], qpos[t + 1])
    qvel[-1] = qvel[-2]
    return qvel


def reference_states(
    model: mujoco.MjModel, category: str = "body"
) -> tuple[np.ndarray, np.ndarray]:
    """``(qpos (N, nq), qvel (N, nv))`` of every frame of the default clips of ``category``."""
    qs, vs = [], []
    for clip in load_clips(category):
        conv = to_qpos(clip, model)
        if len(conv.qpos) < 2:
            continue
        qs.append(conv.qpos)
        vs.append(clip_states(conv.qpos, model, clip.fps))
    if not qs:
        raise ValueError(f"no {category!r} clips with at least 2 frames in the motion library")
    return np.concatenate(qs), np.concatenate(vs)
