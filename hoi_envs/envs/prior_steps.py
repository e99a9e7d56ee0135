"""The per-step features of the two skill-prior envs, for one state or a batch of states.

:class:`HandPriorPlan` (``HandPrior-v0``) and :class:`BodyPriorPlan` (``BodyPrior-v0``) hold the
gather-and-rotate plan of a step (:mod:`hoi_envs.envs.frame`, :mod:`hoi_envs.envs.step_features`)
and compute the step's features from the flat state of a :class:`~hoi_envs.envs.frame.StateFrame`.
Every method takes one state ``src (L,)`` or, on a plan made by ``batched(n)``, ``n`` states
``src (n, L)`` (rows in the layout of a copying ``StateFrame``: its arrays concatenated) and
returns arrays with the same leading axis: the environments step with the first, the batched
core (:mod:`hoi_envs.batched`) with the second, from one definition.
"""

from __future__ import annotations

import copy
from dataclasses import dataclass

import numpy as np

from hoi_envs.envs.frame import FrameProduct, StateFrame
from hoi_envs.envs.step_features import BodyRows, HandRows, joint_batches
from hoi_envs.task.features import BODY_FEATURES_SIZE, BODY_NONROOT_PARENTS, N_BODY_JOINTS
from hoi_envs.task.features.fused import heading_frame
from hoi_envs.task.features.layout import HAND_FINGER_PARENTS
from hoi_envs.util.rotations import heading_matrix

__all__ = ["BodyPriorFeatures", "BodyPriorPlan", "HandPriorPlan"]


class HandPriorPlan:
    """``phi_h`` (192) and ``phi_h^D`` (159) of the detached hand.

    Args:
        frame: The state frame the indices refer to (fields :attr:`FIELDS`).
        bodies: MuJoCo body ids of the 16 ``HAND_JOINTS``.
        mount: Body id of the fixed mount (the wrist's parent; zero angular velocity).
        tip_sites: Site ids of the 5 fingertips.
    """

    FIELDS: tuple[str, ...] = ("xpos", "xmat", "cvel", "site_xpos")
    """The MjData arrays a step reads."""

    def __init__(
        self, frame: StateFrame, bodies: np.ndarray, mount: int, tip_sites: np.ndarray
    ) -> None:
        parents = np.concatenate(([mount], bodies[HAND_FINGER_PARENTS]))
        self._plan = FrameProduct()
        local = joint_batches(self._plan, frame, bodies, parents)
        self._hand = HandRows(self._plan, frame, bodies, tip_sites, local)
        self._plan.build()
        self._obs_index = self._hand.obs_index(self._plan)
        self._disc_index = self._hand.disc_index(self._plan)

    def batched(self, n: int) -> HandPriorPlan:
        """This plan for ``n`` states at once (see the module docstring)."""
        out = copy.copy(self)
        out._plan = self._plan.batched(n)
        return out

    def features(self, src: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """``(phi_h, phi_h^D)`` of ``src``: ``(..., 192)`` and ``(..., 159)`` (new arrays)."""
        plan = self._plan
        V = plan.gather(src)
        self._hand.prepare(src, V.reshape(*V.shape[:-3], -1, 3))
        plan.product(src, V, None)
        ws = plan.workspace
        return (ws.take(self._obs_index, axis=-1, mode="wrap"),
                ws.take(self._disc_index, axis=-1, mode="wrap"))  # fmt: skip


@dataclass(slots=True)
class BodyPriorFeatures:
    """What a ``BodyPrior-v0`` step reads from one state (or ``n``: a leading axis on each)."""

    obs: np.ndarray
    """``phi_b`` and the goal of the targets (325)."""
    disc_obs: np.ndarray
    """``phi_b^D`` (229)."""
    offsets: np.ndarray
    """``(2, 3)`` the root and wrist targets minus the root and wrist positions (world)."""
    wrist_linvel: np.ndarray
    """``(3,)`` world linear velocity of the right wrist."""
    H: np.ndarray
    """``(3, 3)`` the root's heading frame."""
    head_z: np.ndarray
    """Height of the head (a 0-d array for one state)."""

    @property
    def root_height(self) -> np.ndarray:
        """Height of the root (pelvis), from ``phi_b``."""
        return self.obs[..., BODY_FEATURES_SIZE - 4]


class BodyPriorPlan:
    """``phi_b`` (319), the goal (6) and ``phi_b^D`` (229) of the body on the floor.

    Args:
        frame: The state frame the indices refer to (fields :attr:`FIELDS`).
        bodies: MuJoCo body ids of the humanoid's joints (the first 22: ``BODY_JOINTS``).
        root_com: The body whose subtree COM ``cvel`` refers to (the root's root body).
        wrist: Index of the right wrist in ``bodies``.
        head: Body id of the head.
    """

    FIELDS: tuple[str, ...] = ("xpos", "xmat", "cvel", "subtree_com")
    """The MjData arrays a step reads."""

    def __init__(
        self, frame: StateFrame, bodies: np.ndarray, root_com: int, wrist: int, head: int
    ) -> None:
        # Joints 1..21 parent-relative, the body rows and the two goal rows (root and wrist
        # positions, turned into target offsets) in the heading frame.
        self._plan = plan = FrameProduct()
        local = joint_batches(plan, frame, bodies[1:N_BODY_JOINTS], bodies[BODY_NONROOT_PARENTS])
        self._body = BodyRows(plan, frame, bodies[:N_BODY_JOINTS], root_com, local)
        goal = frame.index("xpos", bodies[[0, wrist]])
        self._goal_pos = goal
        self._goal_rows = plan.add(goal, None)
        plan.build()
        self._obs_index = np.concatenate((self._body.obs_index(),
                                          plan.rows(self._goal_rows).ravel()))  # fmt: skip
        self._disc_index = self._body.disc_index(plan)
        self._wrist_linvel_row = self._body.linvel_row(wrist)
        self._head_z = frame.offsets["xpos"] + 3 * int(head) + 2
        r = self._body.root_rot
        self._root_rot = slice(r, r + 9)

    def batched(self, n: int) -> BodyPriorPlan:
        """This plan for ``n`` states at once (see the module docstring)."""
        out = copy.copy(self)
        out._plan = self._plan.batched(n)
        return out

    def heading(self, src: np.ndarray) -> np.ndarray:
        """The root's heading frame ``(..., 3, 3)`` (:func:`heading_matrix` of its rotation)."""
        if src.ndim == 1:  # == heading_matrix, bitwise, without its array overhead
            r = self._root_rot.start
            return heading_frame(src.item(r), src.item(r + 3))
        return heading_matrix(src[..., self._root_rot].reshape(*src.shape[:-1], 3, 3))

    def features(self, src: np.ndarray, targets: np.ndarray) -> BodyPriorFeatures:
        """The features of ``src`` with the root and wrist targets ``targets (..., 2, 3)``.

        The arrays are new (views of one fresh array per call and of the plan's workspace
        copies), so a caller may keep them past the next call.
        """
        plan = self._plan
        V = plan.gather(src)
        Vf = V.reshape(*V.shape[:-3], -1, 3)
        self._body.prepare(src, Vf)
        g = self._goal_rows
        np.subtract(targets, Vf[..., g, :], out=Vf[..., g, :])
        H = self.heading(src)
        plan.product(src, V, H)
        ws = plan.workspace
        return BodyPriorFeatures(
            ws.take(self._obs_index, axis=-1, mode="wrap"),
            ws.take(self._disc_index, axis=-1, mode="wrap"),
            Vf[..., g, :],
            Vf[..., self._wrist_linvel_row, :],
            H,
            src[..., self._head_z],
        )

    def root_rotation(self, src: np.ndarray) -> np.ndarray:
        """``(..., 9)`` the root's rotation matrix (row-major, as ``xmat``)."""
        return src[..., self._root_rot]

    def positions(self, src: np.ndarray) -> np.ndarray:
        """``(..., 2, 3)`` world positions of the root and the right wrist."""
        return src.take(self._goal_pos, axis=-1, mode="wrap")

    def goal(self, src: np.ndarray, targets: np.ndarray, H: np.ndarray) -> np.ndarray:
        """``(..., 6)`` the targets relative to the root and wrist of ``src`` in the frame ``H``."""
        g = np.matmul(targets - self.positions(src), H)
        return g.reshape(*g.shape[:-2], 6)
