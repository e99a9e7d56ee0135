"""Task reward terms of the body prior (appendix A.2) and the hand-object policy (A.4).

Pure functions: numpy in, a float out (or an array for batched inputs, reducing over the
trailing joint / coordinate axes). The equations were lost from our copy of the paper;
the forms below are our reading of its text and constants, each stated where it is used:

* Distance rewards are ``alpha * exp(-|d|^2 / beta)``: the paper's betas (0.2, 0.005,
  0.01 "m") only give sensible scales as squared distances (0.2 m^2 ~ 45 cm,
  0.005 m^2 ~ 7 cm, 0.01 m^2 = 10 cm for ``exp(-1)``).
* The orientation reward is ``exp(-mean_j angle_j / beta_theta)``, linear in the geodesic
  angle, because ``beta_theta = 0.1`` is given in rad (a squared reading would be rad^2).
* "j = 1 indicates the wrist joint" is read as: the mean runs over all joints from the
  wrist (j = 1) to J, the wrist included with equal weight.

:func:`hoi_task_reward` and :func:`body_prior_task_reward` return ``(total, terms)`` with
every term under a ``reward_<name>`` key, costs negative, and ``total == sum(terms)``.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Final

import numpy as np
from numpy.typing import ArrayLike

from hoi_envs.task.features import N_HAND_JOINTS, hand_pose_rotations
from hoi_envs.util.rotations import FloatArray, check_shape, geodesic_angle

# Paper constants (appendix A.2, A.4, C.1).
BETA_B: Final[float] = 0.2
"""Body prior root-distance scale (m^2)."""
BETA_H: Final[float] = 0.005
"""Body prior wrist-distance scale (m^2)."""
ALPHA_B: Final[float] = 2.0
"""Body prior root-reward weight."""
ALPHA_H: Final[float] = 3.0
"""Body prior wrist-reward weight."""
BETA_X: Final[float] = 0.01
"""HOI joint-position scale (paper: 0.01 m; used on squared distances, m^2)."""
BETA_THETA: Final[float] = 0.1
"""HOI joint-orientation scale (rad)."""
BETA_B_T: Final[float] = 0.01
"""HOI trajectory root-distance scale (m^2)."""
BETA_H_T: Final[float] = 0.01
"""HOI trajectory wrist-distance scale (m^2)."""
ALPHA_B_T: Final[float] = 1.25
"""HOI trajectory root-reward weight."""
ALPHA_H_T: Final[float] = 3.0
"""HOI trajectory wrist-reward weight."""
ALPHA_S: Final[float] = 0.008
"""HOI reward per reached trajectory target (times ``N_success``)."""
TARGET_REACHED_RADIUS: Final[float] = 0.12
"""A trajectory target is reached when the wrist is within 12 cm (appendix C.1)."""

# Our choices where the paper gives no value.
W_WRIST_VEL: Final[float] = 0.05
"""Body prior wrist-speed cost (per (m/s)^2): -0.05 at 1 m/s, -0.45 at 3 m/s."""
W_OBJ_VEL: Final[float] = 0.1
"""HOI object-speed cost (per (m/s)^2): -0.025 at a 0.5 m/s carry, -0.9 if flung at 3 m/s."""
W_JERK: Final[float] = 1e-5
"""HOI wrist-jerk cost (per (m/s^3)^2): -0.007 for 1 mm position noise at 30 Hz
(27 m/s^3), -0.1 at 100 m/s^3."""
CONTACT_FORCE_SCALE: Final[float] = 1.0
"""``k`` of the contact-force reward: it saturates when the target-contact bodies carry
``k`` times the object's weight in summed force magnitude (held static, the hand's forces
on the object sum to ``m g``, so their magnitudes sum to at least ``m g``)."""
GRAVITY: Final[float] = 9.81
"""Gravitational acceleration (m/s^2)."""
TRAJECTORY_GATES: Final[tuple[str, ...]] = ("none", "carried")
"""``HOIRewardConfig.trajectory_gate`` choices: ``"none"`` pays the trajectory terms as the
paper states them; ``"carried"`` (ours) scales them, while the object is free, by the share of
its weight the hand carries (the value of :func:`table_contact_reward`: 0 while the table
carries it or the hand does not touch it, 1 once it is off the table in the hand), so that
following the targets without the object pays nothing."""


BODY_PRIOR_REWARD_KEYS: Final[tuple[str, ...]] = (
    "reward_root",
    "reward_wrist",
    "reward_wrist_velocity",
)
"""Terms of :func:`body_prior_task_reward`, in order (the ``BodyPrior-v0`` info keys)."""
HOI_REWARD_KEYS: Final[tuple[str, ...]] = (
    "reward_position",
    "reward_orientation",
    "reward_contact_mask",
    "reward_contact_force",
    "reward_contact_table",
    "reward_trajectory_root",
    "reward_trajectory_wrist",
    "reward_trajectory_success",
    "reward_object_velocity",
    "reward_jerk",
)
"""Terms of :func:`hoi_task_reward`, in order (the ``FullBodyGrasp-v0`` info keys)."""


@dataclass(frozen=True)
class BodyPriorRewardConfig:
    """Body-prior task reward (appendix A.2): goal reward plus wrist-speed cost."""

    beta_b: float = BETA_B
    """Root-distance scale ``beta_b`` (m^2); paper 0.2."""
    beta_h: float = BETA_H
    """Wrist-distance scale ``beta_h`` (m^2); paper 0.005."""
    alpha_b: float = ALPHA_B
    """Root-reward weight ``alpha_b``; paper 2.0."""
    alpha_h: float = ALPHA_H
    """Wrist-reward weight ``alpha_h``; paper 3.0."""
    w_wrist_vel: float = W_WRIST_VEL
    """Wrist linear-velocity cost weight (ours; the paper gives none)."""
    root_xy_only: bool = True
    """Root distance on the ground plane only: the root target is a walking target
    (ours; the paper says "3D target root position")."""


@dataclass(frozen=True)
class HOIRewardConfig:
    """Hand-object task reward ``r_T`` (appendix A.4), a linear combination of its terms.

    ::

        r_T = w_x r_x + w_theta r_theta + w_c (r_c,mask + r_c,force + r_c,tab) + w_xi r_xi
              + w_reg r_reg
    """

    beta_x: float = BETA_X
    """Joint-position scale ``beta_x``; paper 0.01 (m), used on squared distances."""
    beta_theta: float = BETA_THETA
    """Joint-orientation scale ``beta_theta`` (rad); paper 0.1."""
    beta_b: float = BETA_B_T
    """Trajectory root-distance scale (m^2); paper 0.01."""
    beta_h: float = BETA_H_T
    """Trajectory wrist-distance scale (m^2); paper 0.01."""
    alpha_b: float = ALPHA_B_T
    """Trajectory root-reward weight; paper 1.25."""
    alpha_h: float = ALPHA_H_T
    """Trajectory wrist-reward weight; paper 3.0."""
    alpha_s: float = ALPHA_S
    """Reward per reached target, times ``N_success``; paper 0.008."""
    target_reached_radius: float = TARGET_REACHED_RADIUS
    """Wrist-target radius (m) at which a target counts as reached; paper 0.12."""
    w_x: float = 1.0
    """Weight of the position reward (ours; the paper gives none)."""
    w_theta: float = 1.0
    """Weight of the orientation reward (ours)."""
    w_c: float = 1.0
    """Weight of the three contact rewards (ours)."""
    w_xi: float = 1.0
    """Weight of the trajectory reward (ours)."""
    w_reg: float = 1.0
    """Weight of the regularisation reward (ours)."""
    w_obj_vel: float = W_OBJ_VEL
    """Object linear-velocity cost inside ``r_reg`` (ours)."""
    w_jerk: float = W_JERK
    """Wrist-jerk cost inside ``r_reg`` (ours)."""
    contact_force_scale: float = CONTACT_FORCE_SCALE
    """``k`` of the contact-force reward (ours)."""
    gravity: float = GRAVITY
    """Gravity (m/s^2) for the object's weight ``m g``."""
    root_xy_only: bool = False
    """Root trajectory distance on the ground plane only (ours: 3D, as A.4.2 says)."""
    trajectory_gate: str = "none"
    """``"none"`` (the paper's form) or ``"carried"``: the trajectory terms (root, wrist and
    targets reached) times :func:`table_contact_reward`'s value, the share of the object's
    weight the hand carries, while the object is free (ours; with the object fixed to the
    table they are paid in full). Measured on the cpu budget: with the
    ungated terms a policy learned to follow the targets with its wrist and leave the object
    on the table (targets reached 0.43 against 0.17 for zero action, object never lifted)."""

    def __post_init__(self) -> None:
        if self.trajectory_gate not in TRAJECTORY_GATES:
            raise ValueError(f"trajectory_gate must be one of {TRAJECTORY_GATES}, got "
                             f"{self.trajectory_gate!r}")  # fmt: skip


def _out(x: FloatArray) -> float | FloatArray:
    return float(x) if not isinstance(x, np.ndarray) or x.ndim == 0 else x


def _sq_dist(a: ArrayLike, b: ArrayLike, name_a: str, name_b: str, xy_only: bool) -> FloatArray:
    d = check_shape(name_a, a, (3,)) - check_shape(name_b, b, (3,))
    if xy_only:
        d = d[..., :2]
    return (d * d).sum(-1)


def target_reached(
    wrist: ArrayLike, target: ArrayLike, radius: float = TARGET_REACHED_RADIUS
) -> bool | np.ndarray:
    """Whether the wrist is within ``radius`` of the target: ``|t_h - t_h^i| <= radius``.

    Args:
        wrist: Wrist world position ``(..., 3)``.
        target: Wrist target ``(..., 3)``.
        radius: Radius in m (paper: 0.12).

    Returns:
        A bool, or a bool array ``(...)`` for batches.
    """
    r = _sq_dist(wrist, target, "wrist", "target", False) <= radius * radius
    return bool(r) if np.ndim(r) == 0 else r


def exp_distance_reward(
    pos: ArrayLike, target: ArrayLike, alpha: float, beta: float, xy_only: bool = False
) -> float | FloatArray:
    """``alpha * exp(-|target - pos|^2 / beta)`` (optionally on x, y only).

    Args:
        pos: Current position ``(..., 3)``.
        target: Target position ``(..., 3)``.
        alpha: Weight.
        beta: Squared-distance scale in m^2.
        xy_only: Ignore the vertical coordinate.

    Returns:
        The reward, a float or ``(...)``.
    """
    return _out(alpha * np.exp(-_sq_dist(target, pos, "target", "pos", xy_only) / beta))


def wrist_jerk(wrist_history: ArrayLike, dt: float) -> FloatArray:
    """Wrist jerk by the third backward difference: ``(x3 - 3 x2 + 3 x1 - x0) / dt^3``.

    Args:
        wrist_history: The last 4 wrist positions ``(..., 4, 3)``, oldest first, ``dt``
            apart (the policy step, 1/30 s).
        dt: Time between samples in s.

    Returns:
        Jerk ``(..., 3)`` in m/s^3.
    """
    x = check_shape("wrist_history", wrist_history, (4, 3))
    if not dt > 0.0:
        raise ValueError(f"dt must be > 0, got {dt}")
    return (x[..., 3, :] - 3.0 * x[..., 2, :] + 3.0 * x[..., 1, :] - x[..., 0, :]) / dt**3


def position_reward(
    joint_pos: ArrayLike, ref_joint_pos: ArrayLike, beta_x: float = BETA_X
) -> float | FloatArray:
    """``r_x = exp(-(1/J) sum_{j=1..J} |x_bar_j - x_j|^2 / beta_x)`` (A.4.1); j = 1 is the wrist.

    The paper compares object-relative positions; distances are rotation- and
    translation-invariant, so world positions give the same value (targets from
    :func:`hoi_envs.task.features.reference_in_world`).

    Args:
        joint_pos: Current positions ``(..., J, 3)``: wrist, fingers, fingertips.
        ref_joint_pos: Target positions ``(..., J, 3)``.
        beta_x: Squared-distance scale in m^2 (paper 0.01).

    Returns:
        ``r_x`` in ``(0, 1]``.
    """
    x = np.asarray(joint_pos, dtype=np.float64)
    x_bar = np.asarray(ref_joint_pos, dtype=np.float64)
    if x.ndim < 2 or x.shape[-1] != 3 or x.shape[-2:] != x_bar.shape[-2:]:
        raise ValueError(
            f"joint_pos and ref_joint_pos must both have shape (..., J, 3), "
            f"got {x.shape} and {x_bar.shape}"
        )
    d = x_bar - x
    return _out(np.exp(-(d * d).sum(-1).mean(-1) / beta_x))


def orientation_reward(
    joint_rot: ArrayLike, ref_joint_rot: ArrayLike, beta_theta: float = BETA_THETA
) -> float | FloatArray:
    """``r_theta = exp(-(1/J) sum_j angle(q_bar_j ∘ q_j^-1) / beta_theta)`` (A.4.1).

    ``angle`` is the geodesic angle (:func:`hoi_envs.util.rotations.geodesic_angle`), equal to
    that of the quaternion difference and independent of the sign of ``q``.

    Args:
        joint_rot: Current rotations ``(..., J, 3, 3)``.
        ref_joint_rot: Target rotations ``(..., J, 3, 3)``.
        beta_theta: Angle scale in rad (paper 0.1).

    Returns:
        ``r_theta`` in ``(0, 1]``.
    """
    R = np.asarray(joint_rot, dtype=np.float64)
    R_bar = np.asarray(ref_joint_rot, dtype=np.float64)
    if R.ndim < 3 or R.shape[-2:] != (3, 3) or R.shape[-3:] != R_bar.shape[-3:]:
        raise ValueError(
            f"joint_rot and ref_joint_rot must both have shape (..., J, 3, 3), "
            f"got {R.shape} and {R_bar.shape}"
        )
    return _out(np.exp(-geodesic_angle(R, R_bar).mean(-1) / beta_theta))


def _contacts(name: str, c: ArrayLike) -> np.ndarray:
    """Validated boolean contacts ``(..., 16)`` from bool or 0/1 input."""
    c = np.asarray(c)
    if c.dtype != np.bool_:
        c = check_shape(name, c, (N_HAND_JOINTS,)) > 0.5
    elif c.shape[-1:] != (N_HAND_JOINTS,):
        check_shape(name, c, (N_HAND_JOINTS,))
    return c


def _mask(c_bar: np.ndarray, c: np.ndarray, c_prev: np.ndarray) -> FloatArray:
    n = c_bar.sum(-1)
    hit = c_bar & c
    num = (hit.sum(-1) + (hit & c_prev).sum(-1)).astype(np.float64)
    return np.divide(num, n, out=np.zeros_like(num), where=n > 0)


def _force(f: FloatArray, c_bar: np.ndarray, weight: FloatArray) -> FloatArray:
    return np.minimum(np.maximum((f * c_bar).sum(-1) / weight, 0.0), 1.0)


def _table(c: np.ndarray, table_force: FloatArray, weight: FloatArray) -> FloatArray:
    relief = 1.0 - np.minimum(np.maximum(table_force / weight, 0.0), 1.0)
    return relief * c.any(-1)


def contact_mask_reward(
    target_contacts: ArrayLike, contacts: ArrayLike, prev_contacts: ArrayLike
) -> float | FloatArray:
    """``r_c,mask = c_bar·c / c_bar·c_bar + c_bar·(c AND c_prev) / c_bar·c_bar`` (A.4.1).

    The second term rewards target contacts held since the previous step. In ``[0, 2]``;
    0 when there are no target contacts.

    Args:
        target_contacts: ``c_bar (..., 16)`` (bool or 0/1).
        contacts: Current hand contacts ``c (..., 16)``.
        prev_contacts: Hand contacts of the previous step ``c^{t-1} (..., 16)``.

    Returns:
        ``r_c,mask``.
    """
    c_bar = _contacts("target_contacts", target_contacts)
    c = _contacts("contacts", contacts)
    c_prev = _contacts("prev_contacts", prev_contacts)
    return _out(_mask(c_bar, c, c_prev))


def contact_force_reward(
    hand_forces: ArrayLike,
    target_contacts: ArrayLike,
    object_mass: ArrayLike,
    k: float = CONTACT_FORCE_SCALE,
    gravity: float = GRAVITY,
) -> float | FloatArray:
    """``r_c,force = clip(sum_j c_bar_j f_j / (k m g), 0, 1)`` (our form of A.4.1).

    Args:
        hand_forces: Net contact force magnitudes ``(..., 16)`` (N) on the hand bodies.
        target_contacts: ``c_bar (..., 16)``; only target-contact bodies count.
        object_mass: Object mass ``m`` in kg, ``(...)``.
        k: Multiple of the object's weight at which the reward saturates.
        gravity: ``g`` in m/s^2.

    Returns:
        ``r_c,force`` in ``[0, 1]``.
    """
    f = check_shape("hand_forces", hand_forces, (N_HAND_JOINTS,))
    c_bar = _contacts("target_contacts", target_contacts)
    return _out(_force(f, c_bar, k * np.asarray(object_mass, dtype=np.float64) * gravity))


def table_contact_reward(
    contacts: ArrayLike, table_force: ArrayLike, object_mass: ArrayLike, gravity: float = GRAVITY
) -> float | FloatArray:
    """``r_c,tab = any(c) * (1 - clip(f_tab / (m g), 0, 1))`` (our form of A.4.1).

    The table carries the object's full weight until the hand takes it, so this rewards
    taking the weight off the table (1 once lifted) while the hand touches the object, and
    is 0 without hand contact or when the object is pushed into the table. With
    human-table collisions disabled, ``f_tab`` is the object's force on the table.

    Args:
        contacts: Current hand contacts ``c (..., 16)``.
        table_force: Net contact force magnitude on the table ``(...)`` in N.
        object_mass: Object mass in kg ``(...)``.
        gravity: ``g`` in m/s^2.

    Returns:
        ``r_c,tab`` in ``[0, 1]``.
    """
    c = _contacts("contacts", contacts)
    weight = np.asarray(object_mass, dtype=np.float64) * gravity
    return _out(_table(c, np.asarray(table_force, dtype=np.float64), weight))


def body_prior_task_reward(
    *,
    root_pos: ArrayLike,
    wrist_pos: ArrayLike,
    root_target: ArrayLike,
    wrist_target: ArrayLike,
    wrist_linvel: ArrayLike,
    config: BodyPriorRewardConfig | None = None,
) -> tuple[float | FloatArray, dict[str, float | FloatArray]]:
    """Body-prior task reward ``r_xi^b + r_reg^b`` (appendix A.2).

    ``r_xi^b = alpha_b exp(-|t_b^i - t_b|^2 / beta_b) + alpha_h exp(-|t_h^i - t_h|^2 / beta_h)``
    (root distance in x, y when ``config.root_xy_only``; world positions) and
    ``r_reg^b = -w_wrist_vel |t_dot_h|^2``.

    Args:
        root_pos: Pelvis world position ``t_b (..., 3)``.
        wrist_pos: Right wrist world position ``t_h (..., 3)``.
        root_target: Root target ``t_b^i (..., 3)``.
        wrist_target: Wrist target ``t_h^i (..., 3)``.
        wrist_linvel: Wrist world linear velocity ``(..., 3)``.
        config: Constants; :class:`BodyPriorRewardConfig` defaults if ``None``.

    Returns:
        ``(total, terms)`` with terms ``reward_root``, ``reward_wrist``,
        ``reward_wrist_velocity`` (negative), summing to ``total``.
    """
    config = BodyPriorRewardConfig() if config is None else config
    v = check_shape("wrist_linvel", wrist_linvel, (3,))
    values = (
        exp_distance_reward(
            root_pos, root_target, config.alpha_b, config.beta_b, config.root_xy_only
        ),
        exp_distance_reward(wrist_pos, wrist_target, config.alpha_h, config.beta_h),
        _out(-config.w_wrist_vel * (v * v).sum(-1)),
    )
    return sum(values), dict(zip(BODY_PRIOR_REWARD_KEYS, values, strict=True))


def hoi_task_reward(
    *,
    joint_pos: ArrayLike,
    ref_joint_pos: ArrayLike,
    hand_rot: ArrayLike,
    ref_hand_rot: ArrayLike,
    target_contacts: ArrayLike,
    contacts: ArrayLike,
    prev_contacts: ArrayLike,
    hand_forces: ArrayLike,
    table_force: ArrayLike,
    object_mass: ArrayLike,
    root_pos: ArrayLike,
    wrist_pos: ArrayLike,
    root_target: ArrayLike,
    wrist_target: ArrayLike,
    n_success: ArrayLike,
    object_linvel: ArrayLike,
    wrist_history: ArrayLike,
    dt: float,
    config: HOIRewardConfig | None = None,
    object_fixed: ArrayLike = False,
) -> tuple[float | FloatArray, dict[str, float | FloatArray]]:
    """Hand-object task reward ``r_T`` (appendix A.4), as a total and its terms.

    * ``reward_position = w_x r_x`` (:func:`position_reward`),
    * ``reward_orientation = w_theta r_theta`` (:func:`orientation_reward` on
      :func:`~hoi_envs.task.features.hand_pose_rotations`: global wrist, local fingers),
    * ``reward_contact_mask``, ``reward_contact_force``, ``reward_contact_table`` =
      ``w_c`` times :func:`contact_mask_reward`, :func:`contact_force_reward`,
      :func:`table_contact_reward`,
    * ``reward_trajectory_root = w_xi alpha_b exp(-|t_b^i - t_b|^2 / beta_b)``,
    * ``reward_trajectory_wrist = w_xi alpha_h exp(-|(t_h^i - t_b^i) - (t_h - t_b)|^2 / beta_h)``
      (root-relative wrist, A.4.2; the target is relative to its own root target),
    * ``reward_trajectory_success = w_xi alpha_s N_success``,
    * ``reward_object_velocity = -w_reg w_obj_vel |t_dot_o|^2``,
    * ``reward_jerk = -w_reg w_jerk |jerk_h|^2`` (:func:`wrist_jerk`).

    With ``config.trajectory_gate == "carried"`` the three trajectory terms are multiplied by
    :func:`table_contact_reward`'s value (the share of the object's weight the hand carries)
    unless ``object_fixed``.

    Args:
        joint_pos: Current positions ``(..., J, 3)`` of the joints in ``r_x`` (wrist first;
            the 16 hand joints, optionally followed by the 5 fingertips).
        ref_joint_pos: Their reference positions in the world ``(..., J, 3)``.
        hand_rot: Current world rotations of the 16 hand joints ``(..., 16, 3, 3)``.
        ref_hand_rot: Reference world rotations ``(..., 16, 3, 3)``.
        target_contacts: ``c_bar (..., 16)``.
        contacts: Current hand contacts ``(..., 16)``.
        prev_contacts: Previous-step hand contacts ``(..., 16)``.
        hand_forces: Net contact force magnitudes on the hand bodies ``(..., 16)``.
        table_force: Net contact force magnitude on the table ``(...)``.
        object_mass: Object mass in kg ``(...)``.
        root_pos: Pelvis world position ``(..., 3)``.
        wrist_pos: Wrist world position ``(..., 3)``.
        root_target: Current root target ``(..., 3)``.
        wrist_target: Current wrist target ``(..., 3)``.
        n_success: Number of targets reached so far ``(...)``.
        object_linvel: Object world linear velocity ``(..., 3)``.
        wrist_history: Last 4 wrist positions ``(..., 4, 3)``, oldest first.
        dt: Policy time step in s.
        config: Constants and weights; :class:`HOIRewardConfig` defaults if ``None``.
        object_fixed: Whether the object is fixed to the table (stage 1) ``(...)``: the
            ``"carried"`` gate is open then.

    Returns:
        ``(total, terms)`` with ``total == sum(terms.values())``.
    """
    c = HOIRewardConfig() if config is None else config
    root_pos = check_shape("root_pos", root_pos, (3,))
    root_target = check_shape("root_target", root_target, (3,))
    rel_target = check_shape("wrist_target", wrist_target, (3,)) - root_target
    rel_wrist = check_shape("wrist_pos", wrist_pos, (3,)) - root_pos
    v_o = check_shape("object_linvel", object_linvel, (3,))
    jerk = wrist_jerk(wrist_history, dt)
    c_bar = _contacts("target_contacts", target_contacts)
    c_now = _contacts("contacts", contacts)
    c_prev = _contacts("prev_contacts", prev_contacts)
    f = check_shape("hand_forces", hand_forces, (N_HAND_JOINTS,))
    weight = np.asarray(object_mass, dtype=np.float64) * c.gravity
    orient = orientation_reward(
        hand_pose_rotations(hand_rot), hand_pose_rotations(ref_hand_rot), c.beta_theta
    )
    d_root = root_target - root_pos
    if c.root_xy_only:
        d_root = d_root[..., :2]
    d_wrist = rel_target - rel_wrist
    table = _table(c_now, np.asarray(table_force, dtype=np.float64), weight)
    w_xi = c.w_xi
    if c.trajectory_gate == "carried":
        w_xi = w_xi * np.where(np.asarray(object_fixed, dtype=bool), 1.0, table)
    values = (
        c.w_x * position_reward(joint_pos, ref_joint_pos, c.beta_x),
        c.w_theta * orient,
        _out(c.w_c * _mask(c_bar, c_now, c_prev)),
        _out(c.w_c * _force(f, c_bar, c.contact_force_scale * weight)),
        _out(c.w_c * table),
        _out(w_xi * c.alpha_b * np.exp(-(d_root * d_root).sum(-1) / c.beta_b)),
        _out(w_xi * c.alpha_h * np.exp(-(d_wrist * d_wrist).sum(-1) / c.beta_h)),
        _out(w_xi * c.alpha_s * np.asarray(n_success, dtype=np.float64)),
        _out(-c.w_reg * c.w_obj_vel * (v_o * v_o).sum(-1)),
        _out(-c.w_reg * c.w_jerk * (jerk * jerk).sum(-1)),
    )
    return sum(values), dict(zip(HOI_REWARD_KEYS, values, strict=True))
