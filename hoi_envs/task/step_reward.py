"""The task rewards of one state, on the environments' per-step path.

:func:`hoi_step_reward` equals :func:`hoi_envs.task.rewards.hoi_task_reward` and
:func:`body_prior_step_reward` :func:`~hoi_envs.task.rewards.body_prior_task_reward` (the
definition, with the formulas; tests compare the two at 1e-12) for one unbatched state,
with its inputs prepared by the environment's step snapshot: the hand-pose angles come
from the same ``A^T A_bar`` products as the rotation goal of the observation, the contact
counts and sums from the step's contact flags and forces, and the scalar terms are plain
Python arithmetic instead of zero-dimensional numpy calls.
Pure: no state is kept or changed.
"""

from __future__ import annotations

import math
from collections.abc import Sequence

import numpy as np

from hoi_envs.task.rewards import (
    BODY_PRIOR_REWARD_KEYS,
    HOI_REWARD_KEYS,
    BodyPriorRewardConfig,
    HOIRewardConfig,
)

__all__ = ["body_prior_step_reward", "hoi_step_reward"]


def body_prior_step_reward(
    root_offset: Sequence[float],
    wrist_offset: Sequence[float],
    wrist_linvel: Sequence[float],
    config: BodyPriorRewardConfig,
) -> tuple[float, dict[str, float]]:
    """:func:`~hoi_envs.task.rewards.body_prior_task_reward` of one state.

    Args:
        root_offset: ``root_target - root_pos`` (3 floats, world).
        wrist_offset: ``wrist_target - wrist_pos`` (3 floats, world).
        wrist_linvel: Wrist world linear velocity (3 floats).
        config: Constants and weights.
    """
    c = config
    x, y, z = root_offset  # NOTE: plain floats beat 0-d numpy calls
    d_root2 = x * x + y * y + (0.0 if c.root_xy_only else z * z)
    x, y, z = wrist_offset
    vx, vy, vz = wrist_linvel
    values = (
        c.alpha_b * math.exp(-d_root2 / c.beta_b),
        c.alpha_h * math.exp(-(x * x + y * y + z * z) / c.beta_h),
        -c.w_wrist_vel * (vx * vx + vy * vy + vz * vz),
    )
    return sum(values), dict(zip(BODY_PRIOR_REWARD_KEYS, values, strict=True))


def hoi_step_reward(
    *,
    position_sq_sum: float,
    n_points: int,
    pose_angles: np.ndarray,
    n_target: int,
    n_hit: int,
    n_hit_kept: int,
    target_force: float,
    table_force: float,
    any_contact: bool,
    object_weight: float,
    root_pos: Sequence[float],
    wrist_pos: Sequence[float],
    root_target: Sequence[float],
    wrist_target: Sequence[float],
    n_success: int,
    object_linvel: Sequence[float],
    wrist_history: Sequence[Sequence[float]],
    dt: float,
    config: HOIRewardConfig,
    object_fixed: bool = False,
) -> tuple[float, dict[str, float]]:
    """``(r_T, terms)`` of one state; see :func:`~hoi_envs.task.rewards.hoi_task_reward`.

    Args:
        position_sq_sum: ``sum_j |x_bar_j - x_j|^2`` over the ``r_x`` points.
        n_points: Number of ``r_x`` points (21).
        pose_angles: ``(16,)`` angles of ``A_j^T A_bar_j`` (hand pose vs reference, global
            wrist and parent-relative fingers).
        n_target: Number of target contacts ``c_bar.c_bar``.
        n_hit: Achieved target contacts ``c_bar.c``.
        n_hit_kept: Achieved target contacts also held at the last step
            ``c_bar.(c AND c^{t-1})``.
        target_force: Net contact force on the target-contact hand bodies ``sum c_bar_j f_j``
            (N).
        table_force: Net contact force magnitude on the table (N).
        any_contact: Whether any hand body touches the object.
        object_weight: ``m g`` (N).
        root_pos: Pelvis world position (3 floats).
        wrist_pos: Wrist world position (3 floats).
        root_target: Current root target (3 floats).
        wrist_target: Current wrist target (3 floats).
        n_success: Targets reached so far.
        object_linvel: Object world linear velocity (3 floats).
        wrist_history: The last 4 wrist positions (3 floats each), oldest first.
        dt: Policy time step (s).
        config: Constants and weights (its ``gravity`` is in ``object_weight``).
        object_fixed: Whether the object is fixed to the table (the ``"carried"``
            trajectory gate is open then).

    Returns:
        ``(total, terms)`` with ``total == sum(terms.values())``.
    """
    c = config
    r_x = math.exp(-position_sq_sum / n_points / c.beta_x)
    r_theta = math.exp(-float(np.add.reduce(pose_angles)) / len(pose_angles) / c.beta_theta)
    mask = (n_hit + n_hit_kept) / n_target if n_target > 0 else 0.0
    force = target_force / (c.contact_force_scale * object_weight)
    force = min(max(force, 0.0), 1.0)
    table = 1.0 - min(max(table_force / object_weight, 0.0), 1.0) if any_contact else 0.0
    (rx, ry, rz), (wx, wy, wz) = root_pos, wrist_pos
    (tx, ty, tz), (ux, uy, uz) = root_target, wrist_target
    x, y, z = tx - rx, ty - ry, tz - rz
    d_root2 = x * x + y * y + (0.0 if c.root_xy_only else z * z)
    x, y, z = (ux - tx) - (wx - rx), (uy - ty) - (wy - ry), (uz - tz) - (wz - rz)
    h0, h1, h2, h3 = wrist_history  # wrist_jerk(): (x3 - 3 x2 + 3 x1 - x0) / dt^3
    dt3 = dt**3
    jx, jy, jz = ((c3 - 3.0 * c2 + 3.0 * c1 - c0) / dt3 for c0, c1, c2, c3 in zip(h0, h1, h2, h3))
    vx, vy, vz = object_linvel
    w_xi = c.w_xi
    if c.trajectory_gate == "carried" and not object_fixed:
        w_xi *= table  # the share of the weight the hand carries
    values = (
        c.w_x * r_x,
        c.w_theta * r_theta,
        c.w_c * mask,
        c.w_c * force,
        c.w_c * table,
        w_xi * c.alpha_b * math.exp(-d_root2 / c.beta_b),
        w_xi * c.alpha_h * math.exp(-(x * x + y * y + z * z) / c.beta_h),
        w_xi * c.alpha_s * float(n_success),
        -c.w_reg * c.w_obj_vel * (vx * vx + vy * vy + vz * vz),
        -c.w_reg * c.w_jerk * (jx * jx + jy * jy + jz * jz),
    )
    return sum(values), dict(zip(HOI_REWARD_KEYS, values, strict=True))
