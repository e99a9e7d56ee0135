"""Grip types of the synthesiser: a pre-shape, closing targets and where the object goes.

Two kinds (:class:`Grip`):

* ``power`` — the palm against the object, the fingers and the thumb closing to a fist
  (:data:`~hoi_envs.grasp.hand_sim.OPEN_POSE` -> :data:`~hoi_envs.grasp.hand_sim.CLOSED_POSE`),
  the object centre aimed at points on the palm (:data:`PALM_AIM_FRACTIONS`).
* ``tripod`` — thumb opposition: the closing targets bring the thumb tip onto the index
  tip (the middle finger flexes as the index), the pre-shape opens them
  :data:`PINCH_APERTURE_M` apart about that meeting point, and the object centre is aimed at
  the meeting point (:data:`PINCH_DEPTHS_M`). Both pose sets are found by least squares on
  the hand's kinematics (:func:`pinch_targets`).

NOTE: the power grip alone yields no table-clear grasp of upright boxes and cylinders: in
this hand model the thumb's flexion (``thumb2``/``thumb3`` about ``+x``/``+z``) sweeps its
tip across the palm towards the little finger and back to the wrist, never towards the
fingertips, so the curled fingers push the object towards the wrist and it slides out over
the thenar (measured: 8-11 cm within 0.3 s with the object heavily damped and gravity off).
The tripod grip's thumb meets the fingers instead, so their forces oppose across the object.
"""

from __future__ import annotations

import hashlib
from collections.abc import Sequence
from dataclasses import dataclass
from typing import Final

import mujoco
import numpy as np
from scipy.optimize import minimize

from smplx_assets.humanoid.mjcf import actuator_names
from smplx_assets.humanoid.skeleton import FINGERTIPS

PALM_AIM_FRACTIONS: Final[tuple[float, ...]] = (0.5, 0.75, 1.0)
"""Where on the palm (fraction of the way from the wrist to the finger bases) the object
centre is aimed at by the power grip; one candidate per value (mid-palm power grasp ...
finger-base wrap)."""

PINCH_APERTURE_M: Final[float] = 0.12
"""Distance between the thumb tip and the index tip in the tripod pre-shape (m): room for
objects up to about 9 cm across between the pads (measured on a 6 cm box: 8.5 cm left the
open thumb on the object's front face during the approach, 10.4-12.3 cm did not)."""

PINCH_DEPTHS_M: Final[tuple[float, ...]] = (0.0, -0.01)
"""Where the tripod aims the object centre along the palm normal (m): at the thumb-index
meeting point, and 1 cm nearer the palm; one candidate per value."""

PINCH_FINGERS: Final[tuple[str, ...]] = ("index", "middle")
"""Fingers of the tripod: the index is solved for, the middle copies its flexion."""

PINCH_SEED: Final[int] = 0
PINCH_RESTARTS: Final[int] = 20
"""Random restarts (seeded) of the least-squares solve for the thumb-index meeting pose."""


@dataclass(frozen=True)
class Grip:
    """One grip type.

    Attributes:
        name: ``"power"`` or ``"tripod"`` (part of a reference's ``approach`` string).
        open_ctrl: (nu,) pre-shape targets (hand actuator order).
        closed_ctrl: (nu,) closing targets.
        aim_points: (k, 3) points in the hand-mount frame aimed at the object.
        on_surface: ``True``: an aim point goes to the object's surface plus the stand-off
            (palm points); ``False``: to the object centre shifted by ``offsets`` along the
            approach direction.
        offsets: (k,) per aim point: the stand-off or the shift (m).
        n_rolls: Wrist rolls tried per approach direction (evenly spaced).
    """

    name: str
    open_ctrl: np.ndarray
    closed_ctrl: np.ndarray
    aim_points: np.ndarray
    on_surface: bool
    offsets: tuple[float, ...]
    n_rolls: int


def grip_for(grips: Sequence[Grip], approach: str) -> Grip:
    """The grip named in a reference's ``approach`` (e.g. ``table_tripod_dir01_roll1_aim1``).

    References from elsewhere (imported GRAB grasps) name no grip: they get the first one,
    the power grip, whose pre-shape is the open hand.
    """
    for grip in grips:
        if f"_{grip.name}_" in f"_{approach}_":
            return grip
    return grips[0]


def _tip_positions(model: mujoco.MjModel, data: mujoco.MjData, ids: dict, q: np.ndarray):
    """Thumb and index tip positions in the wrist frame for actuator-order hinge angles ``q``."""
    data.qpos[:] = model.qpos0
    data.qpos[ids["act_qpos"]] = q
    mujoco.mj_kinematics(model, data)
    wp, wR = data.xpos[ids["wrist"]], data.xmat[ids["wrist"]].reshape(3, 3)
    return [wR.T @ (data.site_xpos[s] - wp) for s in ids["tips"]]


_PINCH_CACHE: dict[str, tuple[np.ndarray, np.ndarray, np.ndarray]] = {}


def _hand_key(model: mujoco.MjModel) -> str:
    """Hash of what the pinch solve depends on: the hand's kinematics and hinge ranges."""
    h = hashlib.sha256()
    for a in (model.body_pos, model.body_quat, model.site_pos, model.jnt_axis, model.jnt_range):
        h.update(np.ascontiguousarray(a).tobytes())
    h.update(np.ascontiguousarray(model.actuator_ctrlrange).tobytes())
    return h.hexdigest()


def pinch_targets(
    model: mujoco.MjModel, act_qpos: np.ndarray, wrist_body: int, tip_sites: np.ndarray
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Tripod closing and pre-shape targets and the thumb-index meeting point.

    Solved once per hand kinematics in a process (a few seconds), then reused.

    Closing: the thumb's 9 hinges and the index flexions minimise the thumb-index tip
    distance (plus ``1e-4 |q|^2`` to pick the least bent of the solutions), from
    :data:`PINCH_RESTARTS` seeded starts. Pre-shape: from there, the tips' midpoint stays at
    the meeting point while they open to :data:`PINCH_APERTURE_M`.

    Returns:
        ``(closed, open, meeting point)``: (nu,) targets (zero on the other hinges; the
        middle finger as the index) and (3,) the point in the wrist frame.
    """
    key = _hand_key(model)
    if key not in _PINCH_CACHE:
        _PINCH_CACHE[key] = _solve_pinch(model, act_qpos, wrist_body, tip_sites)
    closed, opened, point = _PINCH_CACHE[key]
    return closed.copy(), opened.copy(), point.copy()


def _solve_pinch(
    model: mujoco.MjModel, act_qpos: np.ndarray, wrist_body: int, tip_sites: np.ndarray
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """The least-squares solves of :func:`pinch_targets`."""
    names = actuator_names("hand")
    col = {n: i for i, n in enumerate(names)}
    var = [col[n] for n in names if n.startswith("right_thumb")]
    var += [col[f"right_index{k}_z"] for k in (1, 2, 3)]
    lo, hi = model.actuator_ctrlrange[var, 0], model.actuator_ctrlrange[var, 1]
    bounds = list(zip(lo, hi))
    data = mujoco.MjData(model)
    ids = {
        "act_qpos": act_qpos,
        "wrist": wrist_body,
        "tips": [
            tip_sites[FINGERTIPS.index("right_thumb_tip")],
            tip_sites[FINGERTIPS.index("right_index_tip")],
        ],
    }

    def tips(x: np.ndarray) -> list[np.ndarray]:
        q = np.zeros(model.nu)
        q[var] = x
        return _tip_positions(model, data, ids, q)

    def meet(x: np.ndarray) -> float:
        t, i = tips(x)
        return float(np.sum((t - i) ** 2) + 1e-4 * np.sum(x**2))

    rng = np.random.default_rng(PINCH_SEED)
    best = None
    for _ in range(PINCH_RESTARTS):
        r = minimize(meet, rng.uniform(lo, hi), bounds=bounds, method="L-BFGS-B")
        if best is None or r.fun < best.fun:
            best = r
    assert best is not None
    x_closed = best.x
    point = np.mean(tips(x_closed), axis=0)

    def aperture(x: np.ndarray) -> float:
        t, i = tips(x)
        mid_err = np.sum(((t + i) / 2 - point) ** 2)
        return float(
            mid_err
            + (np.linalg.norm(t - i) - PINCH_APERTURE_M) ** 2
            + 1e-3 * np.sum((x - x_closed) ** 2)
        )

    x_open = minimize(aperture, x_closed, bounds=bounds, method="L-BFGS-B").x
    closed, opened = np.zeros(model.nu), np.zeros(model.nu)
    closed[var], opened[var] = x_closed, x_open
    index = [col[f"right_index{k}_z"] for k in (1, 2, 3)]
    for finger in PINCH_FINGERS[1:]:
        other = [col[f"right_{finger}{k}_z"] for k in (1, 2, 3)]
        closed[other], opened[other] = closed[index], opened[index]
    return closed, opened, point
