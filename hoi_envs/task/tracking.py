"""Motion tracking: the reference features a tracker observes and its imitation reward.

Pure functions over numpy arrays. The reward has DeepMimic's form (Peng et al. 2018): a
weighted sum of ``exp(-k * squared error)`` terms for the pose, the joint velocities, a set
of key bodies and the root, so every term lies in [0, 1] and the total in [0, 1]. Our hinges
are three per joint, so the pose term sums the squared hinge errors where DeepMimic sums
the squared joint rotation angles (equal for small errors); the scales are DeepMimic's where
the quantity is the same (pose 2, velocity 0.1 per rad^2/s^2 summed over joints), ours
otherwise (stated per field of :class:`TrackingRewardConfig`).

Frames: ``H`` is a root heading frame (columns: the heading's axes in world coordinates);
a world vector ``v`` has the heading-frame coordinates ``v @ H``.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Final

import numpy as np

from smplx_assets.humanoid.skeleton import KEY_BODY_JOINTS

TRACK_HORIZON: Final[tuple[int, ...]] = (1, 5, 15)
"""Reference frames ahead (at 30 Hz: 1/30, 1/6 and 1/2 s) whose root, heading and key-body
pose the tracker observes (ours; PHC observes the next frame only, a walk's turn needs a
look ahead)."""
TRACK_KEY_BODIES: Final[tuple[str, ...]] = ("head", *KEY_BODY_JOINTS[:8])
"""Bodies whose positions the tracker observes and the reward's key-body term compares: the
head and the discriminator's key joints up to the ankles (elbows, wrists, knees, ankles; the
ankles stand for the feet). DeepMimic's end effectors are the hands and feet."""


@dataclass(frozen=True)
class TrackingRewardConfig:
    """Weights and scales of :func:`tracking_reward` (weights sum to 1)."""

    w_pose: float = 0.5
    """Pose term weight (DeepMimic 0.65, less here to give the root a term of its own)."""
    k_pose: float = 2.0
    """Pose scale on the summed squared hinge errors (rad^2; DeepMimic 2)."""
    w_vel: float = 0.05
    """Joint-velocity term weight (DeepMimic 0.1)."""
    k_vel: float = 0.02
    """Velocity scale on the summed squared hinge-velocity errors ((rad/s)^2; DeepMimic 0.1
    over 12 joints' angular velocities, here over 57 hinges of noisier finite differences)."""
    w_key: float = 0.2
    """Key-body term weight (DeepMimic's end-effector term 0.15)."""
    k_key: float = 20.0
    """Key-body scale on the summed squared errors of root-relative positions (m^2;
    DeepMimic 40 over 4 end effectors, here 9 bodies)."""
    w_root: float = 0.15
    """Root-position term weight (ours: a walk must travel with its reference)."""
    k_root: float = 10.0
    """Root-position scale (m^2): 0.3 m off scores exp(-0.9)."""
    w_root_vel: float = 0.1
    """Root-velocity term weight (DeepMimic's centre-of-mass term 0.1)."""
    k_root_vel: float = 2.0
    """Root-velocity scale ((m/s)^2; DeepMimic 10 on the centre of mass' velocity, whose
    reference here is a finite difference of the pelvis that sways)."""

    def __post_init__(self) -> None:
        weights = (self.w_pose, self.w_vel, self.w_key, self.w_root, self.w_root_vel)
        scales = (self.k_pose, self.k_vel, self.k_key, self.k_root, self.k_root_vel)
        if min(weights) < 0 or min(scales) <= 0:
            raise ValueError(f"tracking reward weights must be >= 0 and scales > 0, got "
                             f"weights {weights} and scales {scales}")  # fmt: skip


TRACKING_REWARD_KEYS: Final[tuple[str, ...]] = (
    "reward_pose",
    "reward_velocity",
    "reward_key_bodies",
    "reward_root",
    "reward_root_velocity",
)
"""The ``reward_<name>`` info keys of :func:`tracking_reward`'s terms (weighted)."""


def tracking_reward(
    hinge_err: np.ndarray,
    hinge_vel_err: np.ndarray,
    key_err: np.ndarray,
    root_err: np.ndarray,
    root_vel_err: np.ndarray,
    cfg: TrackingRewardConfig,
) -> tuple[float, dict[str, float]]:
    """The imitation reward of one step and its weighted terms.

    Args:
        hinge_err: ``(n,)`` hinge angles minus the reference's (rad).
        hinge_vel_err: ``(n,)`` hinge velocities minus the reference's (rad/s).
        key_err: ``(K, 3)`` key-body positions relative to the root (heading frame) minus the
            reference's, relative to its root (its heading frame).
        root_err: ``(3,)`` root position minus the reference's (world).
        root_vel_err: ``(3,)`` root linear velocity minus the reference's (world).
        cfg: Weights and scales.

    Returns:
        ``(total, terms)``; ``total == sum(terms.values())`` lies in [0, sum of weights].
    """
    terms = (
        cfg.w_pose * np.exp(-cfg.k_pose * float(np.dot(hinge_err, hinge_err))),
        cfg.w_vel * np.exp(-cfg.k_vel * float(np.dot(hinge_vel_err, hinge_vel_err))),
        cfg.w_key * np.exp(-cfg.k_key * float(np.sum(np.square(key_err)))),
        cfg.w_root * np.exp(-cfg.k_root * float(np.dot(root_err, root_err))),
        cfg.w_root_vel * np.exp(-cfg.k_root_vel * float(np.dot(root_vel_err, root_vel_err))),
    )
    out = {k: float(v) for k, v in zip(TRACKING_REWARD_KEYS, terms, strict=True)}
    return float(sum(out.values())), out


def relative_key_positions(key_pos: np.ndarray, root: np.ndarray, H: np.ndarray) -> np.ndarray:
    """``(..., K, 3)`` key-body positions relative to the root, in the heading frame ``H``.

    Args:
        key_pos: ``(..., K, 3)`` world positions.
        root: ``(..., 3)`` world root position.
        H: ``(..., 3, 3)`` heading frame.
    """
    return np.matmul(key_pos - root[..., None, :], H)


def tracking_features(
    root: np.ndarray,
    H: np.ndarray,
    hinges: np.ndarray,
    key_rel: np.ndarray,
    ref_root: np.ndarray,
    ref_forward: np.ndarray,
    ref_key_rel: np.ndarray,
    ref_hinges: np.ndarray,
    ref_root_vel: np.ndarray,
) -> np.ndarray:
    """The tracker's reference features of one state (``156`` with the defaults).

    Per horizon frame ``j`` (:data:`TRACK_HORIZON`): the reference root minus the root
    (heading frame, 3), the reference's forward direction in the heading frame (its ``x``
    and ``y``, 2) and the reference's key-body pose minus the current one (both relative to
    their own roots and headings, ``3K``); then for the next frame the reference hinges minus
    the current hinges (``n``) and the reference root velocity (heading frame, 3).

    Args:
        root: ``(3,)`` world root position.
        H: ``(3, 3)`` the root's heading frame.
        hinges: ``(n,)`` hinge angles.
        key_rel: ``(K, 3)`` :func:`relative_key_positions` of the current state.
        ref_root: ``(J, 3)`` reference root positions of the horizon frames (world).
        ref_forward: ``(J, 3)`` reference forward directions (world, horizontal, unit).
        ref_key_rel: ``(J, K, 3)`` reference key-body positions relative to their roots.
        ref_hinges: ``(n,)`` reference hinge angles of the next frame.
        ref_root_vel: ``(3,)`` reference root velocity of the next frame (world).
    """
    d_root = (ref_root - root) @ H
    fwd = (ref_forward @ H)[:, :2]
    d_key = (ref_key_rel - key_rel[None]).reshape(len(ref_root), -1)
    per_frame = np.concatenate((d_root, fwd, d_key), axis=1).ravel()
    return np.concatenate((per_frame, ref_hinges - hinges, ref_root_vel @ H))


def tracking_features_size(n_hinges: int, n_keys: int = len(TRACK_KEY_BODIES),
                           n_horizon: int = len(TRACK_HORIZON)) -> int:  # fmt: skip
    """Length of :func:`tracking_features`' output."""
    return n_horizon * (5 + 3 * n_keys) + n_hinges + 3
