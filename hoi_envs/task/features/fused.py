"""The environments' per-step fast path: the feature functions fused for one state.

An environment step needs the policy and the discriminator features of one state, and
for ``FullBodyGrasp-v0`` the hand-object features and the reward inputs too. Computed one
function at a time (:mod:`~hoi_envs.task.features.prior`, :mod:`~hoi_envs.task.features.hoi`)
the heading frame is built five times and each block is its own few numpy calls with
shape checks; at one state per call the numpy call overhead (~1 us each) outweighs the
arithmetic. Here the blocks that share a frame are one matrix product:

* every vector expressed in the heading frame ``H`` (joint rotation columns, angular and
  linear velocities, root-relative positions, goals, object pose) is stacked into one
  ``(N, 3)`` array and rotated by one ``V @ H``;
* every parent-relative quantity (rotation and angular velocity of each joint in its
  parent's frame) is one batched ``P^T [R | w - w_p]`` over all joints.

Single, unbatched states only, no shape checks (the environment builds the inputs). The
results equal the reference functions within floating-point rounding (tests compare them
at 1e-12); the reference functions stay the definition and serve batched callers (demo
clips).
"""

from __future__ import annotations

import math

import numpy as np

from hoi_envs.task.features.layout import (
    BODY_FEATURES_SIZE,
    BODY_NONROOT_PARENTS,
    HAND_FINGER_PARENTS,
    HOI_FEATURES_SIZE,
    KEY_BODY_INDICES,
    N_BODY_JOINTS,
    N_CONTACT_BODIES,
    N_HAND_JOINTS,
)
from hoi_envs.util.rotations import FloatArray

__all__ = [
    "BodyStepFeatures",
    "HandStepFeatures",
    "body_step_features",
    "hand_local",
    "hand_step_features",
    "heading_frame",
    "hoi_step_features",
    "parent_relative",
    "rotation_angles",
]

_NB = N_BODY_JOINTS - 1  # 21 non-root body joints
_EPS = 1e-12  # as heading_matrix: heading undefined below this horizontal x-axis length


def heading_frame(root_rot: FloatArray) -> FloatArray:
    """``H = Rz(yaw)`` of one pelvis rotation ``(3, 3)``; as :func:`heading_matrix`."""
    x, y = float(root_rot[0, 0]), float(root_rot[1, 0])
    n = math.sqrt(x * x + y * y)
    if n < _EPS:
        c, s = 1.0, 0.0
    else:
        c, s = x / n, y / n
    return np.array(((c, -s, 0.0), (s, c, 0.0), (0.0, 0.0, 1.0)))


def parent_relative(
    rot: FloatArray, angvel: FloatArray, parent_rot: FloatArray, parent_angvel: FloatArray
) -> FloatArray:
    """``P^T [R | w - w_p]`` for ``N`` joints: ``(N, 3, 4)``.

    Columns 0-2 are the local rotation ``R_p^T R`` (its first two columns are the 6D
    rotation), column 3 the local angular velocity ``R_p^T (w - w_p)``.
    """
    b = np.empty((len(rot), 3, 4))
    b[:, :, :3] = rot
    b[:, :, 3] = angvel - parent_angvel
    # NOTE: matmul of contiguous stacks is ~2x faster than of a transposed view.
    return np.ascontiguousarray(parent_rot.swapaxes(1, 2)) @ b


def _rot6d_rows(local: FloatArray) -> FloatArray:
    """6D rotations ``(N, 6)`` of the ``(N, 3, >=2)`` local products."""
    return local[:, :, :2].swapaxes(1, 2).reshape(len(local), 6)


class BodyStepFeatures:
    """Body features of one state: ``obs`` (319), ``disc`` (229), heading frame ``H``.

    ``extra`` holds the caller's extra world vectors in the heading frame ``(K, 3)``.
    """

    __slots__ = ("H", "disc", "extra", "obs")

    def __init__(self, obs: FloatArray, disc: FloatArray, H: FloatArray, extra: FloatArray):
        self.obs, self.disc, self.H, self.extra = obs, disc, H, extra


# Rows of the stacked world vectors of body_step_features.
_THETA = slice(0, 2 * _NB)  # 2 rotation columns per joint
_OMEGA = slice(2 * _NB, 3 * _NB)
_X = slice(3 * _NB, 4 * _NB)
_XDOT = slice(4 * _NB, 5 * _NB)
_ROOT_V = 5 * _NB
_TILT = slice(_ROOT_V + 1, _ROOT_V + 3)
_KEY_ROWS = _X.start + KEY_BODY_INDICES - 1  # key joints are body joints: rows of the x block
if not np.all((KEY_BODY_INDICES >= 1) & (KEY_BODY_INDICES < N_BODY_JOINTS)):
    raise RuntimeError("the key joints must be non-root body joints")
_N_BODY_ROWS = _TILT.stop


def body_step_features(
    pos: FloatArray,
    rot: FloatArray,
    linvel: FloatArray,
    angvel: FloatArray,
    local: FloatArray | None = None,
    extra: FloatArray | None = None,
) -> BodyStepFeatures:
    """:func:`body_features` and :func:`body_disc_features` of one state, fused.

    Args:
        pos: ``(J, 3)`` joint world positions, ``J >= 22`` in ``HUMANOID_JOINTS`` order.
        rot: ``(J, 3, 3)`` world rotations.
        linvel: ``(J, 3)`` world linear velocities.
        angvel: ``(J, 3)`` world angular velocities.
        local: :func:`parent_relative` of joints 1..21 (rows 0..20) if already computed
            (the full body computes it for all 36 joints at once).
        extra: ``(K, 3)`` further world vectors to express in the heading frame in the same
            product (e.g. goals, :func:`trajectory_goal`).

    Returns:
        :class:`BodyStepFeatures`.
    """
    root = pos[0]
    H = heading_frame(rot[0])
    n_extra = 0 if extra is None else len(extra)
    v = np.empty((_N_BODY_ROWS + n_extra, 3))
    if n_extra:
        v[_N_BODY_ROWS:] = extra
    v[_THETA] = rot[1:N_BODY_JOINTS, :, :2].swapaxes(1, 2).reshape(2 * _NB, 3)
    v[_OMEGA] = angvel[1:N_BODY_JOINTS]
    np.subtract(pos[1:N_BODY_JOINTS], root, out=v[_X])
    v[_XDOT] = linvel[1:N_BODY_JOINTS]
    v[_ROOT_V] = linvel[0]
    v[_TILT] = rot[0, :, :2].T
    h = v @ H
    obs = np.empty(BODY_FEATURES_SIZE)
    n = 15 * _NB
    obs[:n] = h[: 5 * _NB].ravel()
    obs[n] = root[2]
    obs[n + 1 :] = h[_ROOT_V]
    if local is None:
        local = parent_relative(
            rot[1:N_BODY_JOINTS],
            angvel[1:N_BODY_JOINTS],
            rot[BODY_NONROOT_PARENTS],
            angvel[BODY_NONROOT_PARENTS],
        )
    disc = np.concatenate(
        (
            _rot6d_rows(local).ravel(),
            local[:, :, 3].ravel(),
            h[_KEY_ROWS].ravel(),
            root[2:3],
            h[_ROOT_V],
            h[_TILT].ravel(),
        )
    )
    return BodyStepFeatures(obs, disc, H, h[_N_BODY_ROWS:])


class HandStepFeatures:
    """Hand features of one state: ``obs`` (192), ``disc`` (159), ``local`` (16, 3, 4)."""

    __slots__ = ("disc", "local", "obs")

    def __init__(self, obs: FloatArray, disc: FloatArray, local: FloatArray) -> None:
        self.obs, self.disc, self.local = obs, disc, local


def hand_step_features(
    hand_pos: FloatArray,
    hand_rot: FloatArray,
    fingertip_pos: FloatArray,
    local: FloatArray,
) -> HandStepFeatures:
    """:func:`hand_features` and :func:`hand_disc_features` of one state, fused.

    Args:
        hand_pos: ``(16, 3)`` world positions of ``HAND_JOINTS``.
        hand_rot: ``(16, 3, 3)`` world rotations.
        fingertip_pos: ``(5, 3)`` fingertip world positions.
        local: ``(16, 3, 4)`` :func:`parent_relative` of the hand joints (the wrist
            relative to its parent frame: the mount or ``right_elbow``).

    Returns:
        :class:`HandStepFeatures`.
    """
    head = np.concatenate((_rot6d_rows(local).ravel(), local[:, :, 3].ravel()))
    pts = np.concatenate((hand_pos, fingertip_pos))
    x = (pts - hand_pos[0]) @ hand_rot[0]
    obs = np.concatenate((head, x[:N_HAND_JOINTS].ravel()))
    disc = np.concatenate((head, x[N_HAND_JOINTS:].ravel()))
    return HandStepFeatures(obs, disc, local)


def hand_local(
    hand_rot: FloatArray, hand_angvel: FloatArray, wrist_parent_rot: FloatArray,
    wrist_parent_angvel: FloatArray,
) -> FloatArray:  # fmt: skip
    """:func:`parent_relative` of the 16 hand joints (wrist relative to ``wrist_parent``)."""
    p_rot = np.empty((N_HAND_JOINTS, 3, 3))
    p_rot[0] = wrist_parent_rot
    p_rot[1:] = hand_rot[HAND_FINGER_PARENTS]
    p_w = np.empty((N_HAND_JOINTS, 3))
    p_w[0] = wrist_parent_angvel
    p_w[1:] = hand_angvel[HAND_FINGER_PARENTS]
    return parent_relative(hand_rot, hand_angvel, p_rot, p_w)


def rotation_angles(m: FloatArray) -> FloatArray:
    """Angles ``(N,)`` of rotation matrices ``(N, 3, 3)``; as :func:`geodesic_angle`."""
    a = m - m.swapaxes(1, 2)
    vee = np.sqrt(0.5 * (a * a).sum((1, 2)))
    return np.arctan2(vee, m[:, 0, 0] + m[:, 1, 1] + m[:, 2, 2] - 1.0)


def hoi_step_features(
    *,
    H: FloatArray,
    root_pos: FloatArray,
    obj_pos: FloatArray,
    obj_rot: FloatArray,
    obj_vel: FloatArray,
    hand_pos: FloatArray,
    ref_hand_pos: FloatArray,
    pose_diff: FloatArray,
    target_contacts: np.ndarray,
    contacts: np.ndarray,
    root_target: FloatArray,
    wrist_target: FloatArray,
    contact_forces: FloatArray,
    wrist_table: float,
    phase: float,
) -> FloatArray:
    """:func:`hoi_features` of one state, fused (238).

    Args:
        H: Heading frame of the pelvis (:func:`heading_frame`).
        root_pos: Pelvis world position ``(3,)``.
        obj_pos: Object world position ``(3,)``.
        obj_rot: Object world rotation ``(3, 3)``.
        obj_vel: Object world ``(linear, angular)`` velocity ``(6,)``.
        hand_pos: ``(16, 3)`` hand joint world positions.
        ref_hand_pos: ``(16, 3)`` reference hand joint world positions.
        pose_diff: ``(16, 3, 3)`` ``A^T A_bar`` of :func:`rotation_goal`.
        target_contacts: ``(16,)`` bool.
        contacts: ``(16,)`` bool.
        root_target: Next root target ``(3,)``.
        wrist_target: Next wrist target ``(3,)``.
        contact_forces: ``(39,)``.
        wrist_table: Wrist-table distance.
        phase: ``eta``.
    """
    nh = N_HAND_JOINTS
    v = np.empty((nh + 7, 3))
    v[0] = obj_pos - root_pos
    v[1:3] = obj_vel.reshape(2, 3)
    np.subtract(ref_hand_pos, hand_pos, out=v[3 : 3 + nh])
    v[3 + nh] = root_target - root_pos
    v[4 + nh] = wrist_target - hand_pos[0]
    v[5 + nh : 7 + nh] = obj_rot[:, :2].T
    h = v @ H
    out = np.empty(HOI_FEATURES_SIZE)
    out[0:3] = h[0]
    out[3:9] = h[5 + nh : 7 + nh].ravel()
    out[9 : 15 + 3 * nh] = h[1 : 3 + nh].ravel()
    i = 15 + 3 * nh
    out[i : i + 6 * nh] = _rot6d_rows(pose_diff).ravel()
    i += 6 * nh
    out[i : i + nh] = target_contacts
    out[i + nh : i + 2 * nh] = target_contacts & contacts
    i += 2 * nh
    out[i : i + 6] = h[3 + nh : 5 + nh].ravel()
    i += 6
    out[i : i + N_CONTACT_BODIES] = contact_forces
    out[-2] = wrist_table
    out[-1] = phase
    return out
