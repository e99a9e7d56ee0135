"""``n`` worlds of one MuJoCo model stepped together, and the switch between the backends.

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

:data:`BACKENDS` names the engines :func:`make_worlds` builds: this module's C thread pool and
MuJoCo Warp (:class:`~hoi_envs.batched.warp_worlds.WarpWorlds`) on a named Warp device. Both
offer the interface of :class:`Worlds`.
"""

from __future__ import annotations

import re
from typing import Protocol

import mujoco
import mujoco.batch
import numpy as np

__all__ = ["BACKENDS", "DEFAULT_BACKEND", "WARP_BACKEND", "MujocoBatchWorlds", "Worlds",
           "backend_device", "check_backend", "make_worlds", "state_row"]  # fmt: skip

WARP_BACKEND: str = "mujoco_warp"
"""The prefix of the MuJoCo Warp backends: ``"mujoco_warp:<Warp device>"``."""
BACKENDS: tuple[str, ...] = ("mujoco_batch", f"{WARP_BACKEND}:cuda", f"{WARP_BACKEND}:cpu")
"""Engines of :func:`make_worlds`.

* ``"mujoco_batch"``: MuJoCo C, :mod:`mujoco.batch` on CPU threads (:class:`MujocoBatchWorlds`);
* ``"mujoco_warp:cuda"``: MuJoCo Warp on Warp's default CUDA device (``"mujoco_warp:cuda:<k>"``
  names device ``k``);
* ``"mujoco_warp:cpu"``: MuJoCo Warp on Warp's CPU device (one thread; for tests and
  machines without a GPU).

The device is part of the name, not a separate argument, so that one string (a config field,
a command-line value) selects the engine completely, and a bare ``"mujoco_warp"`` that would
pick whichever device Warp finds is no valid name: a run asked for the GPU never steps on the
CPU unnoticed.
"""
DEFAULT_BACKEND: str = "mujoco_batch"
"""The backend :func:`make_worlds` callers get by default."""
_WARP_NAME = re.compile(rf"{WARP_BACKEND}:(cpu|cuda(?::\d+)?)")

_INTEGRATION = mujoco.mjtState.mjSTATE_INTEGRATION.value
_VEL = mujoco.mjtStage.mjSTAGE_VEL.value
_NONE = mujoco.mjtStage.mjSTAGE_NONE.value


class Worlds(Protocol):
    """What the batched core uses of its worlds (every backend's class offers it)."""

    model: mujoco.MjModel
    n: int
    frame_skip: int
    qpos: np.ndarray
    """``(n, nq)`` positions after the last step or load."""
    qvel: np.ndarray
    """``(n, nv)`` velocities after the last step or load."""
    ctrl: np.ndarray
    """``(n, nu)`` controls, written by the caller before :meth:`step`."""

    def step(self) -> None:
        """Every world ``frame_skip`` substeps with its ``ctrl``, then its kinematics."""

    def flat_state(self) -> np.ndarray:
        """``(n, L)`` the derived fields of every world, concatenated."""

    def new_warnings(self) -> np.ndarray:
        """``(n,)`` whether a world raised a warning since the last call or load."""

    def state_rows(self) -> np.ndarray:
        """``(n, nstate)`` every world's ``mjSTATE_INTEGRATION`` row."""

    def load(self, ids: np.ndarray, states: np.ndarray) -> None:
        """Start worlds ``ids`` (sorted) from ``mjSTATE_INTEGRATION`` rows ``states``."""

    def close(self) -> None:
        """Free the worlds."""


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


def backend_device(backend: str) -> str | None:
    """The Warp device a backend name selects; None for ``"mujoco_batch"``.

    ``"mujoco_warp:cpu"`` gives ``"cpu"``, ``"mujoco_warp:cuda:1"`` gives ``"cuda:1"``.

    Raises:
        ValueError: An unknown backend (:func:`check_backend`).
    """
    check_backend(backend)
    return None if backend == "mujoco_batch" else backend.partition(":")[2]


def check_backend(backend: str) -> None:
    """Nothing for a name of :data:`BACKENDS` (or ``"mujoco_warp:cuda:<k>"``).

    Only the name is checked: whether MuJoCo Warp is installed and the device present is
    checked when the worlds are built (:func:`make_worlds`).

    Raises:
        ValueError: An unknown backend, naming it and the valid ones.
    """
    if backend != "mujoco_batch" and not _WARP_NAME.fullmatch(str(backend)):
        raise ValueError(
            f"unknown batched backend {backend!r}; valid: {', '.join(map(repr, BACKENDS))} "
            f"(or '{WARP_BACKEND}:cuda:<k>' for CUDA device k)"
        )


def make_worlds(
    backend: str,
    model: mujoco.MjModel,
    n: int,
    nthread: int,
    fields: tuple[str, ...],
    frame_skip: int,
) -> Worlds:
    """The worlds of a named backend (:data:`BACKENDS`).

    ``nthread`` is the C thread pool's size; the MuJoCo Warp backends do not use it (Warp runs
    CPU kernels on one thread and CUDA kernels on the GPU) but check it alike.

    Raises:
        ValueError: An unknown backend (:func:`check_backend`), ``n`` or ``nthread`` below 1,
            an unknown field, or an absent Warp device.
        ModuleNotFoundError: A MuJoCo Warp backend without ``mujoco_warp``/``warp`` installed.
        NotImplementedError: A model MuJoCo Warp cannot step (naming the feature).
    """
    device = backend_device(backend)
    if device is None:
        return MujocoBatchWorlds(model, n, nthread, fields, frame_skip)
    if nthread < 1:
        raise ValueError(f"the batched core needs nthread >= 1, got {nthread}")
    from hoi_envs.batched.warp_worlds import WarpWorlds

    return WarpWorlds(model, n, device, fields, frame_skip)


def state_row(model: mujoco.MjModel, data: mujoco.MjData) -> np.ndarray:
    """``data``'s ``mjSTATE_INTEGRATION`` row (what :meth:`MujocoBatchWorlds.load` takes)."""
    out = np.empty(mujoco.mj_stateSize(model, _INTEGRATION))
    mujoco.mj_getState(model, data, out, _INTEGRATION)
    return out
