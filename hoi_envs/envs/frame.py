"""The step's gather-and-rotate plan: MuJoCo arrays read once, frames applied in one product.

An environment step reads a few hundred numbers of the post-step state (body positions,
rotations, velocities, fingertips, the object) and expresses most of them in some frame:
the heading frame ``H`` of the pelvis, each joint's parent, the wrist. One numpy call
per quantity costs ~1 us, more than its arithmetic, so a step does instead:

1. :class:`StateFrame`: one flat float64 view of the MjData arrays it reads (zero-copy where
   MuJoCo keeps them in one block, as MuJoCo 3 does; else one concatenated copy), and flat
   indices into it for every number the step needs;
2. :class:`FrameProduct`: one ``take`` gathers every vector into ``V (B, ROWS, 3)`` and
   every frame into ``P (B, 3, 3)``, and one batched product ``M = V @ P`` expresses row
   ``v`` of batch ``b`` in frame ``b`` (``v @ P = (P^T v)^T``: the coordinates of ``v`` along
   the columns of ``P``).

A joint's parent-relative rotation and angular velocity are one batch: rows ``R^T`` (the
columns of ``R``), ``w`` and ``w_parent`` times ``P = R_parent`` give the columns of
``R_parent^T R`` (the first two are its 6D rotation) and ``R_parent^T w``,
``R_parent^T w_parent``.
"""

from __future__ import annotations

import copy
import ctypes

import mujoco
import numpy as np

__all__ = ["ROWS", "FrameProduct", "StateFrame"]

ROWS: int = 5
"""Vectors per batch of the product: a joint's 3 rotation columns, ``w`` and ``w_parent``."""

_MAX_SPAN = 1 << 26
"""Largest address span (bytes) a zero-copy view may cover (MjData keeps these in one block)."""


class StateFrame:
    """One flat float64 array over the MjData arrays ``names`` of the current state.

    :meth:`array` is a read-only zero-copy view of MjData's memory when the arrays lie in one
    block (it keeps ``data`` alive), else a concatenated copy (``copy=True`` forces that
    path); flat indices from :meth:`index` are valid for both.
    """

    def __init__(self, data: mujoco.MjData, names: tuple[str, ...], copy: bool = False) -> None:
        self._data = data
        self._names = names
        arrays = [getattr(data, n) for n in names]
        for n, a in zip(names, arrays):
            if not isinstance(a, np.ndarray) or a.dtype != np.float64 or not a.flags.c_contiguous:
                raise ValueError(f"MjData.{n} is not a contiguous float64 array")
        self._cols = {n: (a.shape[1] if a.ndim == 2 else 1) for n, a in zip(names, arrays)}
        addr = [a.ctypes.data for a in arrays]
        base = min(addr)
        span = max(p + a.nbytes for p, a in zip(addr, arrays)) - base
        self._view = None
        if not copy and span <= _MAX_SPAN and all((p - base) % 8 == 0 for p in addr):
            view = np.ctypeslib.as_array((ctypes.c_double * (span // 8)).from_address(base))
            view.flags.writeable = False
            self._view = view
            self.offsets = {n: (p - base) // 8 for n, p in zip(names, addr)}
        else:
            sizes = np.cumsum([0] + [a.size for a in arrays])
            self.offsets = {n: int(s) for n, s in zip(names, sizes)}

    def __reduce__(self):
        # NOTE: the view points into this MjData's memory: a copy (copy, deepcopy, pickle)
        # rebuilds it on the copied data instead of copying the view.
        return (StateFrame, (self._data, self._names, self._view is None))

    @property
    def data(self) -> mujoco.MjData:
        """The MjData whose arrays :meth:`array` reads."""
        return self._data

    @property
    def zero_copy(self) -> bool:
        """Whether :meth:`array` is a view of MjData's memory (no copy per step)."""
        return self._view is not None

    def array(self) -> np.ndarray:
        """The flat array of the current state (do not keep it past the step: it changes)."""
        if self._view is not None:
            return self._view
        return np.concatenate([getattr(self._data, n).ravel() for n in self._names])

    def index(self, name: str, rows, cols=None) -> np.ndarray:
        """Flat indices of ``MjData.name[rows][..., cols]``: shape ``(*rows.shape, len(cols))``.

        ``cols`` defaults to every column; rows and cols are arrays of ints.
        """
        ncol = self._cols[name]
        c = np.arange(ncol) if cols is None else np.asarray(cols)
        return self.offsets[name] + np.asarray(rows)[..., None] * ncol + c

    def matrix(self, name: str, row: int, transpose: bool = False) -> np.ndarray:
        """``(3, 3)`` flat indices of the rotation matrix ``MjData.name[row]`` (``xmat``-like)."""
        idx = self.index(name, [row])[0].reshape(3, 3)
        return idx.T if transpose else idx


class FrameProduct:
    """The index tables of one batched product ``M = V @ P`` (see the module docstring).

    Blocks are added in order; each takes whole batches of :data:`ROWS` vectors that share one
    frame (``None``: the heading frame, set per step by :meth:`product`; heading blocks must be
    added one after another). :meth:`add` returns the block's rows in ``V.reshape(-1, 3)`` and
    ``M.reshape(-1, 3)``; :meth:`joint` adds a parent-relative joint batch (joint batches must
    be added one after another too).

    :meth:`product` writes into one flat workspace, reused every step: ``M`` first, then the
    local angular velocities of the joint batches (``(n_joints, 3)``), then ``extra`` numbers
    the caller fills (:meth:`build`). Outputs are ``workspace.take(index)`` with index tables
    built once (:meth:`rows`, :meth:`rot6d`, :meth:`angvel`): one call per output vector.
    """

    def __init__(self) -> None:
        self._v: list[np.ndarray] = []
        self._p: list[np.ndarray] = []
        self._heading: list[int] = []
        self._joints: list[int] = []

    @property
    def n_batches(self) -> int:
        """Batches so far."""
        return len(self._v)

    def add(self, vectors: np.ndarray, frame: np.ndarray | None) -> slice:
        """A block of ``(K, 3)`` flat vector indices expressed in ``frame``.

        ``frame``: ``(3, 3)`` flat indices of a rotation matrix, or ``None`` for the heading
        frame.
        """
        vectors = np.asarray(vectors).reshape(-1, 3)
        k = len(vectors)
        nb = -(-k // ROWS)
        start = self.n_batches * ROWS
        padded = np.zeros((nb * ROWS, 3), dtype=np.intp)
        padded[:k] = vectors
        for b in range(nb):
            if frame is None:
                if self._heading and self._heading[-1] != self.n_batches - 1:
                    raise ValueError("heading blocks must be added one after another")
                self._heading.append(self.n_batches)
            self._v.append(padded[b * ROWS : (b + 1) * ROWS])
            self._p.append(np.zeros((3, 3), np.intp) if frame is None else np.asarray(frame))
        return slice(start, start + k)

    def joint(self, rot_t: np.ndarray, angvel: np.ndarray, parent_angvel: np.ndarray,
              parent_rot: np.ndarray) -> int:  # fmt: skip
        """A parent-relative joint batch; returns its batch index.

        Args:
            rot_t: ``(3, 3)`` flat indices of ``R^T`` (rows: the columns of ``R``).
            angvel: ``(3,)`` flat indices of ``w``.
            parent_angvel: ``(3,)`` flat indices of ``w_parent``.
            parent_rot: ``(3, 3)`` flat indices of ``R_parent``.

        The batch's product rows are the columns of ``R_parent^T R`` (rows 0-2), then
        ``R_parent^T w`` and ``R_parent^T w_parent``; their difference, the local angular
        velocity, is in the workspace (:meth:`angvel`).
        """
        if self._joints and self._joints[-1] != self.n_batches - 1:
            raise ValueError("joint batches must be added one after another")
        self._joints.append(self.n_batches)
        self.add(np.concatenate((rot_t, [angvel], [parent_angvel])), parent_rot)
        return self.n_batches - 1

    def build(self, extra: int = 0) -> None:
        """Freeze the tables and allocate the workspace with ``extra`` caller numbers."""
        self.v_index = np.array(self._v, dtype=np.intp)
        self.p_index = np.array(self._p, dtype=np.intp)
        h, j = self._heading, self._joints
        self.heading = slice(h[0], h[-1] + 1) if h else slice(0, 0)
        self._joint_batches = slice(j[0], j[-1] + 1) if j else slice(0, 0)
        self._ang_start = self.n_batches * ROWS * 3
        self.extra_start = self._ang_start + 3 * len(j)
        """Workspace offset of the caller's numbers."""
        self._extra = extra
        self._allocate(())

    def _allocate(self, lead: tuple[int, ...]) -> None:
        """A workspace ``(*lead, size)``: one per state of a batch of ``lead`` states."""
        nm, e = self._ang_start, self.extra_start
        self.workspace = np.zeros((*lead, e + self._extra))
        """The flat workspace (its contents change every :meth:`product`)."""
        # NOTE: views that split the last axis only, so they stay views with a batch axis.
        self._M = self.workspace[..., :nm].reshape(*lead, self.n_batches, ROWS, 3)
        self._ang = self.workspace[..., nm:e].reshape(*lead, -1, 3)
        self.extra = self.workspace[..., e:]
        """The caller's part of the workspace."""

    def batched(self, n: int) -> FrameProduct:
        """This built plan for ``n`` states at once: the same tables, a ``(n, size)`` workspace.

        Its :meth:`gather` and :meth:`product` take flat states ``src (n, L)`` (one row per
        state, in the layout of the :class:`StateFrame` the plan was built on) and give every
        array with a leading axis of ``n``; the output index tables apply along the last axis
        (``workspace.take(index, axis=-1)``).
        """
        if not hasattr(self, "v_index"):
            raise ValueError("batched() needs a built plan: call build() first")
        if n < 1:
            raise ValueError(f"a batched plan needs n >= 1 states, got {n}")
        out = copy.copy(self)
        out._allocate((n,))
        return out

    def gather(self, src: np.ndarray) -> np.ndarray:
        """``V (..., B, ROWS, 3)``: every vector of the plan (a fresh array; callers may edit rows).

        ``src`` is one flat state ``(L,)`` or a batch ``(n, L)`` (:meth:`batched`).
        """
        return src.take(self.v_index, axis=-1, mode="wrap")  # NOTE: "wrap" is ~2x faster

    def product(self, src: np.ndarray, V: np.ndarray, H: np.ndarray | None) -> np.ndarray:
        """``M = V @ P`` with the plan's frames and the heading frame ``H`` ``(..., 3, 3)``.

        Written into the workspace with the joints' local angular velocities; returns ``M``
        (a view of the workspace, valid until the next call). With a batched plan every
        argument has the leading batch axis.
        """
        P = src.take(self.p_index, axis=-1, mode="wrap")
        if H is not None:
            P[..., self.heading, :, :] = H[..., None, :, :]
        M = self._M
        np.matmul(V, P, out=M)
        j = self._joint_batches
        np.subtract(M[..., j, 3, :], M[..., j, 4, :], out=self._ang)
        return M

    # ------------------------------------------------------------------ output indices
    @staticmethod
    def rows(rows: np.ndarray | slice) -> np.ndarray:
        """Workspace indices ``(K, 3)`` of the product rows ``rows`` (of ``M.reshape(-1, 3)``)."""
        if isinstance(rows, slice):
            rows = np.arange(rows.start, rows.stop)
        return 3 * np.asarray(rows)[:, None] + np.arange(3)

    @staticmethod
    def rot6d(batches: slice) -> np.ndarray:
        """Workspace indices ``(N, 6)`` of the 6D local rotations of joint batches.

        The first two columns of ``R_parent^T R``: product rows 0 and 1 of each batch.
        """
        rows = ROWS * np.arange(batches.start, batches.stop)[:, None] + np.array([0, 1])
        return (3 * rows[..., None] + np.arange(3)).reshape(-1, 6)

    def angvel(self, batches: slice) -> np.ndarray:
        """Workspace indices ``(N, 3)`` of the local angular velocities of joint batches."""
        j0 = self._joint_batches.start
        if batches.start < j0 or batches.stop > self._joint_batches.stop:
            raise ValueError(f"batches {batches} are not joint batches")
        b = np.arange(batches.start, batches.stop) - j0
        return self._ang_start + 3 * b[:, None] + np.arange(3)
