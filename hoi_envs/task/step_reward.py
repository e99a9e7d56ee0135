"""The task rewards of one state, on the environments' per-step path.

:func:`hoi_step_reward` equals :func:`hoi_envs.task.rewards.hoi_task_reward` and
:func:`body_prior_step_reward` :func:`~hoi_envs.task.rewards.body_prior_task_reward` (the
definition, with the formulas; tests compare the two at 1e-12) for one unbatched state,
with its inputs prepared by the environment's step snapshot: the hand-pose angles come
from the same ``A^T A_bar`` products as the rotation goal of the observation, and the
scalar terms are plain Python arithmetic instead of zero-dimensional numpy calls.
Pure: no state is kept or changed.
"""

from __future__ import annotations

import math

import numpy as np

from hoi_envs.task.rewards import (
    BODY_PRIOR_REWARD_KEYS,
    HOI_REWARD_KEYS,
    BodyPriorRewardConfig,
    HOIRewardConfig,
)

__all__ = ["body_prior_step_reward", "hoi_step_reward"]

_JERK_STENCIL = np.array([-1.0, 3.0, -3.0, 1.0])
"""Third backward difference, oldest sample first."""


def body_prior_step_reward(
    root_pos: np.ndarray,
    wrist_pos: np.ndarray,
    root_target: np.ndarray,
    wrist_target: np.ndarray,
    wrist_linvel: np.ndarray,
    config: BodyPriorRewardConfig,
) -> tuple[float, dict[str, float]]:
    """:func:`~hoi_envs.task.rewards.body_prior_task_reward` of one state (``(3,)`` arrays)."""
    c = config
    x, y, z = (root_target - root_pos).tolist()  # NOTE: plain floats beat 0-d numpy calls
    d_root2 = x * x + y * y + (0.0 if c.root_xy_only else z * z)
    x, y, z = (wrist_target - wrist_pos).tolist()
    vx, vy, vz = wrist_linvel.tolist()
    values = (
        c.alpha_b * math.exp(-d_root2 / c.beta_b),
        c.alpha_h * math.exp(-(x * x + y * y + z * z) / c.beta_h),
        -c.w_wrist_vel * (vx * vx + vy * vy + vz * vz),
    )
    return sum(values), dict(zip(BODY_PRIOR_REWARD_KEYS, values, strict=True))


def hoi_step_reward(
    *,
    joint_pos: np.ndarray,
    ref_joint_pos: np.ndarray,
    pose_angles: np.ndarray,
    target_contacts: np.ndarray,
    contacts: np.ndarray,
    prev_contacts: np.ndarray,
    hand_forces: np.ndarray,
    table_force: float,
    object_weight: float,
    root_pos: np.ndarray,
    wrist_pos: np.ndarray,
    root_target: np.ndarray,
    wrist_target: np.ndarray,
    n_success: int,
    object_linvel: np.ndarray,
    wrist_history: np.ndarray,
    dt: float,
    config: HOIRewardConfig,
) -> tuple[float, dict[str, float]]:
    """``(r_T, terms)`` of one state; see :func:`~hoi_envs.task.rewards.hoi_task_reward`.

    Args:
        joint_pos: ``(J, 3)`` current positions of the ``r_x`` joints.
        ref_joint_pos: ``(J, 3)`` their reference world positions.
        pose_angles: ``(16,)`` angles of ``A_j^T A_bar_j`` (hand pose vs reference, global
            wrist and parent-relative fingers).
        target_contacts: ``(16,)`` bool ``c_bar``.
        contacts: ``(16,)`` bool ``c``.
        prev_contacts: ``(16,)`` bool ``c^{t-1}``.
        hand_forces: ``(16,)`` net contact force magnitudes on the hand bodies (N).
        table_force: Net contact force magnitude on the table (N).
        object_weight: ``m g`` (N).
        root_pos: ``(3,)`` pelvis world position.
        wrist_pos: ``(3,)`` wrist world position.
        root_target: ``(3,)`` current root target.
        wrist_target: ``(3,)`` current wrist target.
        n_success: Targets reached so far.
        object_linvel: ``(3,)`` object world linear velocity.
        wrist_history: ``(4, 3)`` the last wrist positions, oldest first.
        dt: Policy time step (s).
        config: Constants and weights (its ``gravity`` is in ``object_weight``).

    Returns:
        ``(total, terms)`` with ``total == sum(terms.values())``.
    """
    c = config
    d = ref_joint_pos - joint_pos
    r_x = math.exp(-float((d * d).sum()) / len(d) / c.beta_x)
    r_theta = math.exp(-float(pose_angles.sum()) / len(pose_angles) / c.beta_theta)
    n_target = int(np.count_nonzero(target_contacts))
    hit = target_contacts & contacts
    if n_target > 0:
        mask = (np.count_nonzero(hit) + np.count_nonzero(hit & prev_contacts)) / n_target
    else:
        mask = 0.0
    force = float(hand_forces[target_contacts].sum()) / (c.contact_force_scale * object_weight)
    force = min(max(force, 0.0), 1.0)
    table = 1.0 - min(max(table_force / object_weight, 0.0), 1.0) if contacts.any() else 0.0
    x, y, z = (root_target - root_pos).tolist()
    d_root2 = x * x + y * y + (0.0 if c.root_xy_only else z * z)
    d_wrist = (wrist_target - root_target) - (wrist_pos - root_pos)
    jx, jy, jz = (_JERK_STENCIL @ wrist_history / dt**3).tolist()  # wrist_jerk()
    vx, vy, vz = object_linvel.tolist()
    values = (
        c.w_x * r_x,
        c.w_theta * r_theta,
        c.w_c * mask,
        c.w_c * force,
        c.w_c * table,
        c.w_xi * c.alpha_b * math.exp(-d_root2 / c.beta_b),
        c.w_xi * c.alpha_h * math.exp(-float(d_wrist @ d_wrist) / c.beta_h),
        c.w_xi * c.alpha_s * float(n_success),
        -c.w_reg * c.w_obj_vel * (vx * vx + vy * vy + vz * vz),
        -c.w_reg * c.w_jerk * (jx * jx + jy * jy + jz * jz),
    )
    return sum(values), dict(zip(HOI_REWARD_KEYS, values, strict=True))
