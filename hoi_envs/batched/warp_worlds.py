"""``n`` worlds of one MuJoCo model stepped together by MuJoCo Warp on one Warp device.

:class:`WarpWorlds` offers the interface of :class:`~hoi_envs.batched.worlds.MujocoBatchWorlds`
with the worlds' state on a Warp device (``"cpu"`` or a CUDA device): one ``mujoco_warp.Data``
holds all ``n`` worlds, and a step is ``frame_skip`` calls of ``mujoco_warp.step`` followed by
the kinematics the core reads (``kinematics``, ``com_pos``, ``com_vel``: the numbers of
``mj_kinematics``, ``mj_comPos`` and ``mj_comVel``), recorded once as a Warp graph and replayed.

MuJoCo Warp computes in float32. ``qpos``, ``qvel`` and :meth:`~WarpWorlds.flat_state` are
float64 host copies refreshed by every :meth:`~WarpWorlds.step` and :meth:`~WarpWorlds.load`
(``qpos`` and ``qvel`` are read-only: a world's state is set with :meth:`~WarpWorlds.load`);
``ctrl`` is a float64 host array the caller writes and :meth:`~WarpWorlds.step` sends.

``warp`` and ``mujoco_warp`` are imported when a :class:`WarpWorlds` is built
(:func:`import_warp`): this module loads without them.
"""

from __future__ import annotations

import re
from collections.abc import Callable
from types import ModuleType
from typing import Any

import mujoco
import numpy as np

from hoi_envs.util.rotations import quat_to_matrix

__all__ = ["INSTALL_HINT", "ORIENTATION_FIELDS", "WARNING_FLAGS", "WarpWorlds",
           "default_capacity", "import_warp", "warp_device"]  # fmt: skip

INSTALL_HINT = "pip install mujoco-warp  (or: pip install 'hoi[warp]')"
"""How to install the packages the Warp backend needs (``mujoco-warp`` pulls ``warp-lang``)."""

WARNING_FLAGS: tuple[str, ...] = ("NEFC", "NJMAX_NNZ", "BROADPHASE", "NARROWPHASE", "CCD",
                                  "EPA_HORIZON", "BADQACC")  # fmt: skip
"""``mujoco_warp.OverflowType`` flags that count as a world's MuJoCo warning.

They are the counterparts of MuJoCo C's ``mjWARN_CNSTRFULL``, ``mjWARN_CONTACTFULL`` and
``mjWARN_BADQACC``: constraint rows or contacts that did not fit (and were dropped) and a
non-finite acceleration. ``ITERATIONS`` and ``LS_ITERATIONS`` (the solver stopped at its
iteration limit) are not warnings in MuJoCo C and are left out. Contact overflows are counted
over all worlds together, so they mark every world.
"""

ORIENTATION_FIELDS: dict[str, str] = {
    "xmat": "xquat",
    "ximat": "xiquat",
    "geom_xmat": "geom_xquat",
    "site_xmat": "site_xquat",
}
"""``MjData`` rotation-matrix fields MuJoCo Warp does not store, and the quaternion fields
:meth:`WarpWorlds.flat_state` computes them from (as ``mj_kinematics`` does: ``mju_quat2Mat``
of the normalised quaternion)."""

_INTEGRATION = mujoco.mjtState.mjSTATE_INTEGRATION.value
_DEVICE = re.compile(r"cpu|cuda(:\d+)?")


def import_warp() -> tuple[ModuleType, ModuleType]:
    """``(warp, mujoco_warp)``, imported.

    Raises:
        ModuleNotFoundError: Either package is not importable (naming it and
            :data:`INSTALL_HINT`).
    """
    try:
        import mujoco_warp  # first: a missing mujoco-warp is named as such
        import warp
    except ImportError as err:
        raise ModuleNotFoundError(
            f"the mujoco_warp backend needs the packages mujoco-warp and warp-lang; "
            f"{err.name or 'one of them'} is not importable ({err}); install: {INSTALL_HINT}",
            name=err.name,
        ) from err
    return warp, mujoco_warp


def warp_device(wp: ModuleType, name: str) -> Any:
    """The Warp device called ``name`` (``"cpu"``, ``"cuda"`` or ``"cuda:<k>"``).

    Raises:
        ValueError: A malformed name, or a device this machine's Warp does not see (naming
            the device and the devices Warp sees).
    """
    if not _DEVICE.fullmatch(name):
        raise ValueError(f"Warp device names are 'cpu', 'cuda' or 'cuda:<k>'; got {name!r}")
    seen = [str(d) for d in wp.get_devices()]
    # NOTE: "cuda" is Warp's default CUDA device; asking Warp for it without a CUDA device
    # prints CUDA errors before raising, so presence is checked on the list first.
    present = name in seen or (name == "cuda" and any(s.startswith("cuda") for s in seen))
    if not present:
        raise ValueError(f"Warp device {name!r} is absent on this machine; Warp sees: "
                         f"{', '.join(seen) or 'no device'}")  # fmt: skip
    return wp.get_device(name)


def _contact_rows(model: mujoco.MjModel) -> int:
    """The most constraint rows one contact of ``model`` takes."""
    condim = int(model.geom_condim.max(initial=1))
    if model.npair:
        condim = max(condim, int(model.pair_dim.max()))
    if model.opt.cone == mujoco.mjtCone.mjCONE_ELLIPTIC or condim == 1:
        return condim
    return 2 * (condim - 1)


def _equality_rows(model: mujoco.MjModel) -> int:
    """Constraint rows of all of ``model``'s equality constraints."""
    eq = mujoco.mjtEq
    rows = {eq.mjEQ_CONNECT.value: 3, eq.mjEQ_WELD.value: 6}
    total = 0
    for k, kind in enumerate(model.eq_type):
        if kind == eq.mjEQ_FLEX:
            total += int(model.flex_edgenum[model.eq_obj1id[k]])
        else:
            total += rows.get(int(kind), 1)
    return total


def default_capacity(model: mujoco.MjModel) -> tuple[int, int]:
    """``(nconmax, njmax)``: contacts per world on average and constraint rows per world.

    Two contacts per geom (a body part on the floor and one neighbour), and rows for all of
    them at the widest contact of the model plus every joint and tendon limit, friction loss
    and equality row: worlds with all their parts in contact still fit. MuJoCo Warp allocates
    these sizes up front; MuJoCo C grows its arena as needed.
    """
    nconmax = max(16, 2 * model.ngeom)
    njmax = (
        nconmax * _contact_rows(model)
        + int(model.jnt_limited.sum())
        + int(model.tendon_limited.sum())
        + int(np.count_nonzero(model.dof_frictionloss))
        + int(np.count_nonzero(model.tendon_frictionloss))
        + _equality_rows(model)
    )
    return nconmax, njmax


class _Mirror:
    """A host copy of a device array of ``n`` rows, with a ``(n, -1)`` numpy view of it."""

    def __init__(self, wp: ModuleType, array: Any) -> None:
        self.device_array = array
        if array.device.is_cpu:
            self.host = array
        else:
            self.host = wp.empty(array.shape, dtype=array.dtype, device="cpu", pinned=True)
        self.view: np.ndarray = self.host.numpy().reshape(array.shape[0], -1)
        self._wp = wp

    def pull(self) -> np.ndarray:
        """The device array's values in :attr:`view`."""
        if self.host is not self.device_array:
            # NOTE: a copy into pinned memory is asynchronous: wait for it before reading.
            self._wp.copy(self.host, self.device_array)
            self._wp.synchronize_device(self.device_array.device)
        return self.view

    def push(self) -> None:
        """:attr:`view`'s values into the device array."""
        if self.host is not self.device_array:
            self._wp.copy(self.device_array, self.host)


class WarpWorlds:
    """``n`` worlds of ``model`` on MuJoCo Warp (see the module docstring).

    Args:
        model: The model every world runs (copied to the device).
        n: Number of worlds (>= 1).
        device: The Warp device: ``"cpu"``, ``"cuda"`` or ``"cuda:<k>"``.
        fields: The derived ``MjData`` arrays :meth:`flat_state` concatenates, in order.
        frame_skip: Substeps per :meth:`step`.
        nconmax: Contacts per world on average (None: :func:`default_capacity`).
        njmax: Constraint rows per world (None: :func:`default_capacity`).

    Raises:
        ModuleNotFoundError: ``mujoco_warp`` or ``warp`` is not installed (:func:`import_warp`).
        ValueError: ``n`` below 1, an absent device (:func:`warp_device`) or a field MuJoCo
            Warp does not hold in the layout of ``MjData``.
        NotImplementedError: The model uses a feature MuJoCo Warp does not implement (its
            message names the feature).
    """

    def __init__(
        self,
        model: mujoco.MjModel,
        n: int,
        device: str,
        fields: tuple[str, ...],
        frame_skip: int,
        nconmax: int | None = None,
        njmax: int | None = None,
    ) -> None:
        if n < 1:
            raise ValueError(f"the batched core needs n >= 1 worlds, got {n}")
        wp, mjw = import_warp()
        self._wp, self._mjw = wp, mjw
        self._device = warp_device(wp, device)
        self.model = model
        self.n = n
        self.frame_skip = int(frame_skip)
        default_con, default_j = default_capacity(model)
        nconmax = default_con if nconmax is None else nconmax
        njmax = default_j if njmax is None else njmax
        with wp.ScopedDevice(self._device):
            try:
                self._m = mjw.put_model(model)
            except NotImplementedError as err:
                raise NotImplementedError(
                    f"MuJoCo Warp {mjw.__version__} cannot step this model: {err}"
                ) from err
            # NOTE: warn_overflow only selects the overflows kernels print; every overflow is
            # still recorded in Data.overflow, which new_warnings() reads.
            self._m.opt.warn_overflow = 0
            self._d = mjw.make_data(model, nworld=n, nconmax=nconmax, njmax=njmax)
            self._state_dev = wp.zeros((n, mujoco.mj_stateSize(model, _INTEGRATION)),
                                       dtype=float)  # fmt: skip
            self._reset_dev = wp.zeros(n, dtype=bool)
        d, probe = self._d, mujoco.MjData(model)
        self._fields = [self._mirror(d, name, probe) for name in fields]
        self._flat = np.empty((n, sum(np.size(getattr(probe, f)) for f in fields)))
        self._qpos_m, self._qvel_m = _Mirror(wp, d.qpos), _Mirror(wp, d.qvel)
        self._ctrl_m, self._overflow_m = _Mirror(wp, d.ctrl), _Mirror(wp, d.overflow)
        self._state_m, self._reset_m = _Mirror(wp, self._state_dev), _Mirror(wp, self._reset_dev)
        self._qpos, self._qvel = np.zeros((n, model.nq)), np.zeros((n, model.nv))
        self.qpos: np.ndarray = self._qpos.view()
        """``(n, nq)`` the worlds' positions after the last step or load (read-only)."""
        self.qvel: np.ndarray = self._qvel.view()
        """``(n, nv)`` the worlds' velocities after the last step or load (read-only)."""
        self.qpos.flags.writeable = self.qvel.flags.writeable = False
        self.ctrl: np.ndarray = np.zeros((n, model.nu))
        """``(n, nu)`` the worlds' controls (written before :meth:`step`, which sends them)."""
        flags = [getattr(mjw.OverflowType, f).value for f in WARNING_FLAGS]
        self._warning_mask = int(np.bitwise_or.reduce(flags))
        self._warnings_seen = np.zeros(n, dtype=np.int64)
        self._step_graph = self._capture(self._advance)
        self._kin_graph = self._capture(self._kinematics)
        with wp.ScopedDevice(self._device):
            mjw.reset_data(self._m, d)
        self._launch(self._kin_graph)
        self._pull_state()

    def _mirror(self, d: Any, name: str, probe: mujoco.MjData) -> tuple[_Mirror, bool]:
        """The mirror of field ``name`` and whether it holds quaternions.

        A rotation matrix field (:data:`ORIENTATION_FIELDS`) is mirrored by its quaternion
        field. The mirror is checked to hold ``probe.<name>``'s numbers.
        """
        quat = name in ORIENTATION_FIELDS
        source = ORIENTATION_FIELDS.get(name, name)
        array = getattr(d, source, None)
        size = np.size(getattr(probe, name, ()))
        ok = (size > 0 and hasattr(array, "numpy") and array.ndim >= 2
              and array.shape[0] == self.n)  # fmt: skip
        mirror = _Mirror(self._wp, array) if ok else None
        width = size // 9 * 4 if quat else size
        if mirror is None or mirror.view.shape[1] != width:
            raise ValueError(f"MuJoCo Warp's Data holds no field {name!r} in the layout of "
                             f"MjData.{name} (a derived per-world array)")  # fmt: skip
        return mirror, quat

    @property
    def device(self) -> str:
        """The Warp device stepping the worlds (``"cpu"``, ``"cuda:0"``, ...)."""
        return str(self._device)

    # ------------------------------------------------------------------ device work
    def _kinematics(self) -> None:
        m, d, mjw = self._m, self._d, self._mjw
        mjw.kinematics(m, d)
        mjw.com_pos(m, d)
        mjw.com_vel(m, d)

    def _advance(self) -> None:
        for _ in range(self.frame_skip):
            self._mjw.step(self._m, self._d)
        self._kinematics()

    def _capture(self, fn: Callable[[], None]) -> Any:
        """``fn``'s launches recorded as a Warp graph; ``fn`` runs once first.

        Recording runs nothing (on CPU as on CUDA), and compiling a kernel is no launch to
        record: the first run compiles them (and advances the worlds, reset afterwards).
        """
        wp = self._wp
        with wp.ScopedDevice(self._device):
            fn()
            with wp.ScopedCapture() as capture:
                fn()
        return capture.graph

    def _launch(self, graph: Any) -> None:
        wp = self._wp
        with wp.ScopedDevice(self._device):
            wp.capture_launch(graph)

    def _pull_state(self) -> None:
        np.copyto(self._qpos, self._qpos_m.pull())
        np.copyto(self._qvel, self._qvel_m.pull())

    # ------------------------------------------------------------------ the core's interface
    def step(self) -> None:
        """Every world ``frame_skip`` substeps with its ``ctrl``, then its kinematics."""
        np.copyto(self._ctrl_m.view, self.ctrl, casting="same_kind")
        self._ctrl_m.push()
        self._launch(self._step_graph)
        self._pull_state()

    def flat_state(self) -> np.ndarray:
        """``(n, L)`` the derived fields of every world, concatenated (reused every call)."""
        parts = [
            quat_to_matrix(m.pull().reshape(self.n, -1, 4)).reshape(self.n, -1) if quat
            else m.pull()
            for m, quat in self._fields
        ]  # fmt: skip
        return np.concatenate(parts, axis=1, out=self._flat)

    def new_warnings(self) -> np.ndarray:
        """``(n,)`` whether a world raised a warning since the last call or load.

        Warnings are the overflow flags of :data:`WARNING_FLAGS`.
        """
        flags = self._overflow_m.pull()[:, 0] & self._warning_mask
        new = flags != self._warnings_seen
        self._warnings_seen[:] = flags
        return new

    def state_rows(self) -> np.ndarray:
        """``(n, nstate)`` a copy of every world's ``mjSTATE_INTEGRATION`` row (float64)."""
        wp = self._wp
        with wp.ScopedDevice(self._device):
            self._mjw.get_state(self._m, self._d, self._state_dev, _INTEGRATION)
        return self._state_m.pull().astype(np.float64)

    def load(self, ids: np.ndarray, states: np.ndarray) -> None:
        """Start worlds ``ids`` from ``mjSTATE_INTEGRATION`` rows ``states`` (rounded to float32).

        As ``mj_resetData`` then ``mj_setState``: overflow flags and every other field start
        afresh; then the kinematics at the new state.
        """
        ids = np.asarray(ids, dtype=np.int64)
        reset = self._reset_m.view[:, 0]
        reset[:] = False
        reset[ids] = True
        self._reset_m.push()
        self._state_m.view[ids] = states
        self._state_m.push()
        wp, mjw, m, d = self._wp, self._mjw, self._m, self._d
        with wp.ScopedDevice(self._device):
            mjw.reset_data(m, d, reset=self._reset_dev)
            mjw.set_state(m, d, self._state_dev, _INTEGRATION, active=self._reset_dev)
        self._launch(self._kin_graph)
        self._pull_state()
        self.ctrl[ids] = self._ctrl_m.pull()[ids]
        self._warnings_seen[ids] = self._overflow_m.pull()[ids, 0] & self._warning_mask

    def close(self) -> None:
        """Free the worlds."""
        self._step_graph = self._kin_graph = None
        self._fields = []
        self._m = self._d = None
