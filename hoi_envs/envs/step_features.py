"""The body and hand features of one step, from the gather-and-rotate plan of :mod:`.frame`.

:class:`BodyRows` and :class:`HandRows` add their vectors to a
:class:`~hoi_envs.envs.frame.FrameProduct` at construction; per step, :meth:`BodyRows.prepare`
finishes the gathered vectors (root-relative positions, linear velocities) before the
product, and the features are one ``take`` of the product's workspace with the index tables
``obs_index`` / ``disc_index`` (built once). The results equal
:func:`~hoi_envs.task.features.body_features`,
:func:`~hoi_envs.task.features.body_disc_features`,
:func:`~hoi_envs.task.features.hand_features` and
:func:`~hoi_envs.task.features.hand_disc_features` within floating-point rounding (the test
suite compares them at 1e-10 along seeded rollouts); those stay the definitions and serve
batched callers (demo clips).
"""

from __future__ import annotations

import numpy as np

from hoi_envs.envs.frame import FrameProduct, StateFrame
from hoi_envs.task.features.layout import (
    BODY_DISC_FEATURES_SIZE,
    HAND_DISC_FEATURES_SIZE,
    HAND_FEATURES_SIZE,
    KEY_BODY_INDICES,
    N_BODY_JOINTS,
    N_HAND_JOINTS,
)

__all__ = ["BodyRows", "HandRows", "joint_batches"]

_NB = N_BODY_JOINTS - 1  # 21 non-root body joints
_COL01 = np.array([[0, 3, 6], [1, 4, 7]])  # xmat entries of the first two columns
_CROSS_W = [1, 2, 0, 2, 0, 1]  # w x r = w[_CROSS_W[:3]] r[_CROSS_R[:3]] - (the other half)
_CROSS_R = [2, 0, 1, 1, 2, 0]


def joint_batches(
    prod: FrameProduct, frame: StateFrame, bodies: np.ndarray, parents: np.ndarray
) -> slice:
    """Parent-relative batches of MuJoCo bodies ``bodies`` (parents ``parents``): batch slice."""
    first = prod.n_batches
    for b, p in zip(bodies, parents):
        prod.joint(frame.matrix("xmat", b, transpose=True), frame.index("cvel", [b], [0, 1, 2])[0],
                   frame.index("cvel", [p], [0, 1, 2])[0], frame.matrix("xmat", p))  # fmt: skip
    return slice(first, prod.n_batches)


class BodyRows:
    """The body rows of a step: ``phi_b`` (319) and ``phi_b^D`` (229).

    Heading-frame rows (from ``start``): the two rotation columns of joints 1..21 (42), their
    angular velocities (21), root-relative positions (21), the linear velocities of joints
    1..21 and of the root (22), the root's two rotation columns (the tilt, 2) and its position
    (1; the heading frame turns about ``z`` only, so its height stays exact): :attr:`N_ROWS`.
    The parent-relative batches of joints 1..21 are ``local`` (added by the caller).
    """

    N_ROWS = 5 * _NB + 4
    _V0 = 5 * _NB  # the root's linear velocity, after those of joints 1..21
    _TILT = 5 * _NB + 1
    _P0 = 5 * _NB + 3
    _KEY = 3 * _NB + KEY_BODY_INDICES - 1  # key joints: rows of the position block

    def __init__(
        self, prod: FrameProduct, frame: StateFrame, bodies: np.ndarray, root_com: int,
        local: slice,
    ) -> None:  # fmt: skip
        """Add the heading-frame rows of the 22 MuJoCo ``bodies`` (``BODY_JOINTS`` order)."""
        nonroot, root = bodies[1:N_BODY_JOINTS], bodies[0]
        lin = np.append(nonroot, root)
        rows = np.concatenate((
            (frame.offsets["xmat"] + 9 * nonroot[:, None, None] + _COL01).reshape(-1, 3),
            frame.index("cvel", nonroot, [0, 1, 2]),
            frame.index("xpos", nonroot),
            frame.index("cvel", lin, [3, 4, 5]),
            frame.offsets["xmat"] + 9 * root + _COL01,
            frame.index("xpos", [root]),
        ))  # fmt: skip
        self.start = prod.add(rows, None).start
        self.local = local
        s = self.start
        self._x = slice(s + 3 * _NB, s + 4 * _NB)
        self._lin = slice(s + 4 * _NB, s + 5 * _NB + 1)
        self._cross_w = frame.index("cvel", lin, _CROSS_W)
        self._cross_r = frame.index("xpos", lin, _CROSS_R)
        self._cross_c = frame.index("subtree_com", [root_com], _CROSS_R)  # (1, 6)
        xp = frame.offsets["xpos"] + 3 * int(root)
        self.root_pos = slice(xp, xp + 3)
        """Flat slice of the root's world position."""
        self.root_rot = frame.offsets["xmat"] + 9 * int(root)
        """Flat index of the root's rotation matrix (9 entries)."""

    def linvel_row(self, joint: int) -> int:
        """Row of ``V.reshape(-1, 3)`` holding a body joint's world linear velocity.

        Valid after :meth:`prepare`.
        """
        return self._lin.start + (joint - 1 if joint else _NB)

    def prepare(self, src: np.ndarray, Vf: np.ndarray) -> None:
        """Finish the gathered rows ``Vf`` (``V`` as ``(..., rows, 3)``) before the product.

        Positions become root-relative; the linear velocity rows (``cvel``'s linear part,
        about the root's subtree COM) become the joints' own: ``v + w x (p - c)``. ``src`` is
        one flat state ``(L,)`` or a batch ``(n, L)`` (``Vf`` then ``(n, rows, 3)``).
        """
        Vf[..., self._x, :] -= src[..., None, self.root_pos]
        w = src.take(self._cross_w, axis=-1, mode="wrap")  # NOTE: valid indices; "wrap" is faster
        r = src.take(self._cross_r, axis=-1, mode="wrap")
        r -= src.take(self._cross_c, axis=-1, mode="wrap")
        w *= r
        np.subtract(w[..., :3], w[..., 3:], out=r[..., :3])
        Vf[..., self._lin, :] += r[..., :3]

    def obs_index(self) -> np.ndarray:
        """Workspace indices of ``phi_b`` (319)."""
        s, rows = self.start, FrameProduct.rows
        return np.concatenate((rows(slice(s, s + 5 * _NB)).ravel(), self._tail_index()[:4]))

    def disc_index(self, prod: FrameProduct) -> np.ndarray:
        """Workspace indices of ``phi_b^D`` (229)."""
        idx = np.concatenate((
            prod.rot6d(self.local).ravel(),
            prod.angvel(self.local).ravel(),
            FrameProduct.rows(self.start + self._KEY).ravel(),
            self._tail_index(),
        ))  # fmt: skip
        if len(idx) != BODY_DISC_FEATURES_SIZE:
            raise RuntimeError(f"body disc index of size {len(idx)}")
        return idx

    def _tail_index(self) -> np.ndarray:
        """Workspace indices of the root height, the root velocity and the tilt (10)."""
        s, rows = self.start, FrameProduct.rows
        return np.concatenate(([3 * (s + self._P0) + 2], rows([s + self._V0]).ravel(),
                               rows([s + self._TILT, s + self._TILT + 1]).ravel()))  # fmt: skip


class HandRows:
    """The hand rows of a step: ``phi_h`` (192) and ``phi_h^D`` (159).

    ``local`` are the 16 parent-relative batches of ``HAND_JOINTS`` (added by the caller);
    this adds the 16 joint positions and 5 fingertips, wrist frame.
    """

    def __init__(self, prod: FrameProduct, frame: StateFrame, bodies: np.ndarray,
                 tip_sites: np.ndarray, local: slice) -> None:  # fmt: skip
        """Add the wrist-frame points of the 16 MuJoCo ``bodies`` and the fingertip sites."""
        wrist = int(bodies[0])
        pts = np.concatenate((frame.index("xpos", bodies), frame.index("site_xpos", tip_sites)))
        self.points = prod.add(pts, frame.matrix("xmat", wrist))
        """Rows of the joints and fingertips (world positions in ``V`` until :meth:`prepare`)."""
        self.local = local
        xp = frame.offsets["xpos"] + 3 * wrist
        self.wrist_pos = slice(xp, xp + 3)
        """Flat slice of the wrist's world position."""

    def prepare(self, src: np.ndarray, Vf: np.ndarray) -> None:
        """Positions relative to the wrist, before the product (``src (L,)`` or ``(n, L)``)."""
        Vf[..., self.points, :] -= src[..., None, self.wrist_pos]

    def obs_index(self, prod: FrameProduct) -> np.ndarray:
        """Workspace indices of ``phi_h`` (192)."""
        p = self.points.start
        idx = np.concatenate((self._head(prod), FrameProduct.rows(slice(p, p + N_HAND_JOINTS))
                              .ravel()))  # fmt: skip
        if len(idx) != HAND_FEATURES_SIZE:
            raise RuntimeError(f"hand obs index of size {len(idx)}")
        return idx

    def disc_index(self, prod: FrameProduct) -> np.ndarray:
        """Workspace indices of ``phi_h^D`` (159)."""
        p = self.points
        tips = FrameProduct.rows(slice(p.start + N_HAND_JOINTS, p.stop)).ravel()
        idx = np.concatenate((self._head(prod), tips))
        if len(idx) != HAND_DISC_FEATURES_SIZE:
            raise RuntimeError(f"hand disc index of size {len(idx)}")
        return idx

    def _head(self, prod: FrameProduct) -> np.ndarray:
        """The 6D local rotations and local angular velocities of the 16 joints."""
        return np.concatenate((prod.rot6d(self.local).ravel(), prod.angvel(self.local).ravel()))
