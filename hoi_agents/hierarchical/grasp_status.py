"""Per-step grasp status of a FullBodyGrasp-v0 state from its named observation blocks.

Pure functions (numpy in, bool/float out) used for the stage switch, the training logs and
the per-object report:

* **stage-1 grasp**: the wrist within :data:`GRASP_REACH_M` of the reference wrist and at
  least :data:`GRASP_CONTACT_SHARE` of the reference's target contacts achieved;
* **held off the table** and **grasp success** are the evaluation metrics'
  :func:`~hoi_envs.metrics.grasp.held_off_table` and
  :func:`~hoi_envs.metrics.grasp.hold_frames` (one definition for the env, the rollouts
  and the evaluation protocol).
"""

from __future__ import annotations

from typing import Final

import numpy as np

GRASP_REACH_M: Final[float] = 0.05
"""Wrist-to-reference distance (m) of a stage-1 grasp (5 cm)."""
GRASP_CONTACT_SHARE: Final[float] = 0.5
"""Share of the reference's target contacts a stage-1 grasp needs (at least half)."""


def obs_block(obs: np.ndarray, structure: dict[str, int], name: str) -> np.ndarray:
    """The block ``name`` of ``obs`` (``(..., N)``) under an ``observation_structure``."""
    start = 0
    for key, size in structure.items():
        if key == name:
            return np.asarray(obs)[..., start : start + size]
        start += size
    raise KeyError(f"observation has no block {name!r}; blocks: {', '.join(structure)}")


def stage1_grasp(
    goal_position: np.ndarray,
    target_contacts: np.ndarray,
    achieved_contacts: np.ndarray,
    reach: float = GRASP_REACH_M,
    share: float = GRASP_CONTACT_SHARE,
) -> bool:
    """Whether the hand is at the reference and holds enough of its contacts.

    Args:
        goal_position: ``g_x`` (48,): reference minus current hand joint positions, wrist
            first (any frame: only its norm is used).
        target_contacts: ``(16,)`` reference contact mask.
        achieved_contacts: ``(16,)`` achieved target contacts (1 where a target is touched).
        reach: See :data:`GRASP_REACH_M`.
        share: See :data:`GRASP_CONTACT_SHARE`.
    """
    wrist_dist = float(np.linalg.norm(np.asarray(goal_position)[:3]))
    n_target = float(np.sum(np.asarray(target_contacts) > 0.5))
    n_hit = float(
        np.sum((np.asarray(achieved_contacts) > 0.5) & (np.asarray(target_contacts) > 0.5))
    )
    return bool(wrist_dist <= reach and n_target > 0 and n_hit >= share * n_target)
