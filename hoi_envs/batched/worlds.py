"""``n`` worlds of one MuJoCo model stepped together on a C thread pool.

:class:`MujocoBatchWorlds` keeps one ``MjData`` per world inside a :class:`mujoco.batch.Batch`
(``persistent=True``) and steps all of them with one call on ``nthread`` threads (the caller's
and ``nthread - 1`` more); MuJoCo's batch is bit-identical to a loop of ``mj_step`` over one
``MjData`` per world. A step runs ``frame_skip`` substeps and then the position and velocity
stages at the new state (``mjSTAGE_VEL``), which give the kinematics an environment reads
after its step (the same numbers as ``mj_kinematics``, ``mj_comPos`` and ``mj_comVel``), and
which the next step continues from instead of recomputing them.

State arrays (``qpos``, ``qvel``, ``ctrl``) are live ``(n, ...)`` views of the worlds' state
rows (``mjSTATE_INTEGRATION``); :meth:`~MujocoBatchWorlds.flat_state` concatenates the
derived arrays a task reads into ``(n, L)`` rows, the layout of a copying
:class:`~hoi_envs.envs.frame.StateFrame`.

:data:`BACKENDS` names the engines :func:`make_worlds` builds.
"""

from __future__ import annotations

import mujoco
import mujoco.batch
import numpy as np

__all__ = ["BACKENDS", "DEFAULT_BACKEND", "MujocoBatchWorlds", "check_backend", "make_worlds",
           "state_row"]  # fmt: skip

BACKENDS: tuple[str, ...] = ("mujoco_batch",)
"""Engines of :func:`make_worlds`: ``"mujoco_batch"`` (:mod:`mujoco.batch`, CPU threads)."""
DEFAULT_BACKEND: str = "mujoco_batch"
"""The backend :func:`make_worlds` callers get by default."""

_INTEGRATION = mujoco.mjtState.mjSTATE_INTEGRATION.value
_VEL = mujoco.mjtStage.mjSTAGE_VEL.value
_NONE = mujoco.mjtStage.mjSTAGE_NONE.value


class MujocoBatchWorlds:
    """``n`` persistent worlds of ``model`` on :class:`mujoco.batch.Batch`.

    Args:
        model: The model every world runs (the batch keeps a copy).
        n: Number of worlds (>= 1).
        nthread: Threads stepping them (>= 1; the caller's thread is one of them).
        fields: The derived ``MjData`` arrays :meth:`flat_state` concatenates, in order.
        frame_skip: Substeps per :meth:`step`.

    Raises:
        ValueError: ``n`` or ``nthread`` below 1, or an unknown field.
    """

    def __init__(
        self,
        model: mujoco.MjModel,
        n: int,
        nthread: int,
        fields: tuple[str, ...],
        frame_skip: int,
    ) -> None:
        if n < 1:
            raise ValueError(f"the batched core needs n >= 1 worlds, got {n}")
        if nthread < 1:
            raise ValueError(f"the batched core needs nthread >= 1, got {nthread}")
        self.model = model
        self.n = n
        self.frame_skip = int(frame_skip)
        self._batch = batch = mujoco.batch.Batch(model, n, nthread=nthread, persistent=True)
        if batch.nstate != mujoco.mj_stateSize(model, _INTEGRATION):
            raise RuntimeError("mujoco.batch state rows are not mjSTATE_INTEGRATION rows")
        self.qpos: np.ndarray = batch.bind("qpos")
        """``(n, nq)`` live view of the worlds' positions."""
        self.qvel: np.ndarray = batch.bind("qvel")
        """``(n, nv)`` live view of the worlds' velocities."""
        self.ctrl: np.ndarray = batch.bind("ctrl")
        """``(n, nu)`` live view of the worlds' controls (written before :meth:`step`)."""
        self._fields = [batch.bind(f).reshape(n, -1) for f in fields]
        self._flat = np.empty((n, sum(f.shape[1] for f in self._fields)))
        # NOTE: (lastinfo, number) per warning: the counters only grow until a reset.
        self._warnings = batch.warning[..., 1]
        self._warnings_seen = self._warnings.copy()

    @property
    def nthread(self) -> int:
        """Threads stepping the worlds."""
        return self._batch.nthread

    def step(self) -> None:
        """Every world ``frame_skip`` substeps with its ``ctrl``, then its kinematics."""
        self._batch.step(nstep=self.frame_skip, stage=_VEL)

    def flat_state(self) -> np.ndarray:
        """``(n, L)`` the derived fields of every world, concatenated (reused every call)."""
        return np.concatenate(self._fields, axis=1, out=self._flat)

    def new_warnings(self) -> np.ndarray:
        """``(n,)`` whether a world raised a MuJoCo warning since the last call or load."""
        counts = self._warnings
        new = (counts != self._warnings_seen).any(axis=1)
        self._warnings_seen[:] = counts
        return new

    def state_rows(self) -> np.ndarray:
        """``(n, nstate)`` a copy of every world's ``mjSTATE_INTEGRATION`` row."""
        return self._batch.state.copy()

    def load(self, ids: np.ndarray, states: np.ndarray) -> None:
        """Start worlds ``ids`` (sorted) from ``mjSTATE_INTEGRATION`` rows ``states``.

        As ``mj_resetData`` then ``mj_setState``: warning counters and every other field
        start afresh; then the position and velocity stages at the new state (as an
        environment's reset runs them).
        """
        ids = np.asarray(ids, dtype=np.int32)
        b = self._batch
        b.reset(ids, stage=_NONE)
        self._warnings_seen[ids] = self._warnings[ids]
        b.state[ids] = states
        b.forward(ids, stage=_VEL)

    def close(self) -> None:
        """Free the worlds."""
        self._batch = None
        self._fields = []


def check_backend(backend: str) -> None:
    """Nothing for a name of :data:`BACKENDS`.

    Raises:
        ValueError: An unknown backend, naming it and the valid ones.
    """
    if backend not in BACKENDS:
        raise ValueError(
            f"unknown batched backend {backend!r}; valid: {', '.join(map(repr, BACKENDS))}"
        )


def make_worlds(
    backend: str,
    model: mujoco.MjModel,
    n: int,
    nthread: int,
    fields: tuple[str, ...],
    frame_skip: int,
) -> MujocoBatchWorlds:
    """The worlds of a named backend (:data:`BACKENDS`).

    Raises:
        ValueError: An unknown backend (:func:`check_backend`).
    """
    check_backend(backend)
    return MujocoBatchWorlds(model, n, nthread, fields, frame_skip)


def state_row(model: mujoco.MjModel, data: mujoco.MjData) -> np.ndarray:
    """``data``'s ``mjSTATE_INTEGRATION`` row (what :meth:`MujocoBatchWorlds.load` takes)."""
    out = np.empty(mujoco.mj_stateSize(model, _INTEGRATION))
    mujoco.mj_getState(model, data, out, _INTEGRATION)
    return out
