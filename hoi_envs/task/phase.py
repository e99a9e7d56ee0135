"""Task phase ``eta`` of the hand-object policy (appendix A.3).

Six discrete states, quantised to ``eta in {0.0, 0.2, 0.4, 0.6, 0.8, 1.0}`` in increasing
order. Four survive in our copy of the paper (wrist-object distance above 0.5 m, between
0.2 and 0.5 m, below 0.2 m; object lifted more than 3 cm); the other two are ours, placed
where the task's progression puts them (``d`` = wrist-object distance,
``dz = z_obj - z_obj_init``):

====  =====  =================================================================
eta   state  condition (the lowest row that holds wins)
====  =====  =================================================================
0.0   FAR    ``d > 0.5``
0.2   NEAR   ``0.2 < d <= 0.5``
0.4   CLOSE  ``d <= 0.2``
0.6   GRASP  ``d <= 0.2`` and in contact (ours: at least one target contact achieved)
0.8   LIFT   ``dz > 0.03``
1.0   MOVE   ``dz > 0.03`` and at least one trajectory target reached (ours)
====  =====  =================================================================

The highest state whose condition holds wins, so a lifted object is LIFT/MOVE whatever
the distance. "Lifted" is upward displacement only: an object knocked off the table is
not lifted. Boundaries: "above 0.5 m" is strict, so ``d = 0.5`` is NEAR and ``d = 0.2`` is
CLOSE; ``dz = 0.03`` is not lifted.
"""

from __future__ import annotations

from enum import IntEnum
from typing import Final

import numpy as np
from numpy.typing import ArrayLike, NDArray

from hoi_envs.util.rotations import check_shape

PHASE_FAR: Final[float] = 0.5
"""Wrist-object distance (m) above which the hand is far from the object."""
PHASE_NEAR: Final[float] = 0.2
"""Wrist-object distance (m) below which the hand is close to the object."""
LIFT_HEIGHT: Final[float] = 0.03
"""Upward object displacement (m) from its initial position that counts as lifted."""
PHASE_VALUES: Final[tuple[float, ...]] = (0.0, 0.2, 0.4, 0.6, 0.8, 1.0)
"""``eta`` of the six states, in order."""


class Phase(IntEnum):
    """The six task states; the value indexes :data:`PHASE_VALUES`."""

    FAR = 0
    NEAR = 1
    CLOSE = 2
    GRASP = 3
    LIFT = 4
    MOVE = 5


_VALUES = np.array(PHASE_VALUES)


def phase_index_of(
    wrist_pos: ArrayLike,
    obj_pos: ArrayLike,
    obj_init_pos: ArrayLike,
    in_contact: ArrayLike,
    n_targets_reached: ArrayLike,
) -> int | NDArray[np.int64]:
    """The :class:`Phase` of each state (see the module table).

    Args:
        wrist_pos: Wrist world position ``(..., 3)``.
        obj_pos: Object world position ``(..., 3)``.
        obj_init_pos: Object position at the episode start ``(..., 3)``.
        in_contact: Whether at least one target contact is achieved ``(...)``.
        n_targets_reached: Trajectory targets reached so far ``(...)``.

    Returns:
        Phase index, an int or ``(...)`` ints.
    """
    w = check_shape("wrist_pos", wrist_pos, (3,))
    o = check_shape("obj_pos", obj_pos, (3,))
    o0 = check_shape("obj_init_pos", obj_init_pos, (3,))
    diff = o - w
    d2 = (diff * diff).sum(-1)  # compare squared distances: no sqrt on the hot path
    lifted = (o[..., 2] - o0[..., 2]) > LIFT_HEIGHT
    near = d2 <= PHASE_NEAR * PHASE_NEAR
    contact = np.asarray(in_contact, dtype=bool)
    moved = np.asarray(n_targets_reached) >= 1
    idx = np.where(
        lifted,
        Phase.LIFT + moved,
        np.where(near, Phase.CLOSE + contact, (d2 <= PHASE_FAR * PHASE_FAR).astype(np.int64)),
    )
    return int(idx) if idx.ndim == 0 else idx.astype(np.int64)


def phase_value(
    wrist_pos: np.ndarray,
    obj_pos: np.ndarray,
    obj_init_pos: np.ndarray,
    in_contact: bool,
    n_targets_reached: int,
) -> float:
    """:func:`phase_of` of one state (``(3,)`` float arrays), in plain Python scalars.

    The environment's per-step path: the same table as :func:`phase_index_of` without
    array dispatch.
    """
    d = obj_pos - wrist_pos
    d2 = float(d @ d)
    if float(obj_pos[2]) - float(obj_init_pos[2]) > LIFT_HEIGHT:
        idx = Phase.LIFT + (n_targets_reached >= 1)
    elif d2 <= PHASE_NEAR * PHASE_NEAR:
        idx = Phase.CLOSE + bool(in_contact)
    else:
        idx = int(d2 <= PHASE_FAR * PHASE_FAR)
    return PHASE_VALUES[idx]


def phase_of(
    wrist_pos: ArrayLike,
    obj_pos: ArrayLike,
    obj_init_pos: ArrayLike,
    in_contact: ArrayLike,
    n_targets_reached: ArrayLike,
) -> float | NDArray[np.float64]:
    """Phase variable ``eta = PHASE_VALUES[phase_index_of(...)]``.

    Args:
        wrist_pos: Wrist world position ``(..., 3)``.
        obj_pos: Object world position ``(..., 3)``.
        obj_init_pos: Object position at the episode start ``(..., 3)``.
        in_contact: Whether at least one target contact is achieved ``(...)``.
        n_targets_reached: Trajectory targets reached so far ``(...)``.

    Returns:
        ``eta``, a float in :data:`PHASE_VALUES` or ``(...)`` floats.
    """
    idx = phase_index_of(wrist_pos, obj_pos, obj_init_pos, in_contact, n_targets_reached)
    return PHASE_VALUES[idx] if isinstance(idx, int) else _VALUES[idx]
