"""Wrist twist commands as joint steps: damped least squares over the arm's and spine's hinges.

The ``wrist_control`` actions of :class:`~hoi_agents.hierarchical.latent_env.LatentGraspEnv`
(ours, not the paper's) ask for a twist of the right wrist (a linear and an angular velocity in
the humanoid's heading frame); :func:`twist_step` turns it into the hinge step that realises
it over one decision, to first order, from the wrist's Jacobian over the residual hinges:
``dq = J^T (J J^T + lambda^2 I)^-1 dx`` (damped least squares, which stays bounded near the
arm's singular stretched pose). The paper's body prior moves the wrist to the target it is
given; a body prior that balances but does not reach (the cpu one) leaves that to the policy,
and a twist is a 6-value command where the same motion through the hinges' own residuals is a
coordinated 21-value one.
"""

from __future__ import annotations

from typing import Final

import mujoco
import numpy as np

WRIST_SPEED: Final[float] = 0.3
"""Wrist speed (m/s) per unit action (ours: a 10 cm lift in a third of a second at full
action; exploration noise of 0.2 moves the wrist by about 4 mm per 2-step decision)."""
WRIST_TURN_SPEED: Final[float] = 1.0
"""Wrist turn rate (rad/s) per unit action (ours: a quarter turn in 1.6 s)."""
DLS_DAMPING: Final[float] = 0.01
"""``lambda`` of the damped least squares (m and rad alike; ours, the value with which a
scripted lift of 10 cm/s carried the box 2.7-3.6 s off the table from grasped starts)."""
CLAMP_ITERATIONS: Final[int] = 4
"""Re-solves of :func:`twist_step` with the hinges whose targets the step would push past
their bounds taken out (the joint-limit clamping of damped least squares). Without them a
hinge at its bound keeps its share of the step, which the bound then drops, and the wrist
stalls: the scripted approach to the sphere stopped 4-6.5 cm short of the reference with the
right collar's twist or the wrist at its bound (4 episodes traced)."""


def hinge_dofs(model: mujoco.MjModel, actuators: np.ndarray) -> np.ndarray:
    """The dof index of each hinge actuator (``actuators``: actuator ids)."""
    joints = model.actuator_trnid[np.asarray(actuators, dtype=np.int64), 0]
    return np.asarray(model.jnt_dofadr[joints], dtype=np.int64)


def wrist_jacobian(model: mujoco.MjModel, data: mujoco.MjData, body: int,
                   dofs: np.ndarray) -> np.ndarray:  # fmt: skip
    """``(6, len(dofs))``: the body's linear (rows 0-2) and angular (3-5) world Jacobian."""
    jacp = np.zeros((3, model.nv))
    jacr = np.zeros((3, model.nv))
    mujoco.mj_jacBody(model, data, jacp, jacr, body)
    return np.concatenate((jacp[:, dofs], jacr[:, dofs]))


def dls_step(jacobian: np.ndarray, dx: np.ndarray, damping: float = DLS_DAMPING,
             weights: np.ndarray | None = None) -> np.ndarray:  # fmt: skip
    """``W J^T (J W J^T + damping^2 I)^-1 dx``: the joint step towards the task step ``dx``.

    ``weights`` (``W``'s diagonal, default all 1) make a hinge cheaper (> 1) or dearer
    (< 1) to move: the step minimises ``sum dq_i^2 / w_i`` (weighted minimum norm).
    """
    J = np.asarray(jacobian, dtype=np.float64)
    JW = J if weights is None else J * np.asarray(weights, dtype=np.float64)
    A = JW @ J.T + damping * damping * np.eye(J.shape[0])
    return JW.T @ np.linalg.solve(A, np.asarray(dx, dtype=np.float64))


def twist_step(
    jacobian: np.ndarray,
    heading: np.ndarray,
    command: np.ndarray,
    dt: float,
    half_range: np.ndarray,
    cap: float,
    speed: float = WRIST_SPEED,
    turn_speed: float = WRIST_TURN_SPEED,
    damping: float = DLS_DAMPING,
    weights: np.ndarray | None = None,
    position: np.ndarray | None = None,
    bounds: tuple[np.ndarray, np.ndarray] | None = None,
) -> np.ndarray:
    """The hinge step (in half-range units) that moves the wrist by one decision's twist.

    Args:
        jacobian: ``(6, n)`` world Jacobian of the wrist over the hinges
            (:func:`wrist_jacobian`).
        heading: ``(3, 3)`` heading frame (yaw of the pelvis) the command is given in.
        command: ``(6,)`` actions in [-1, 1]: linear (times ``speed``), then angular (times
            ``turn_speed``) velocity.
        dt: Duration of the decision (s).
        half_range: ``(n,)`` half ranges of the hinges (rad): the unit of the returned step.
        cap: Largest step of any hinge (half-range units); a larger step is scaled down as a
            whole, keeping its direction.
        speed: m/s per unit linear command.
        turn_speed: rad/s per unit angular command.
        damping: ``lambda`` of :func:`dls_step`.
        weights: ``(n,)`` hinge weights of :func:`dls_step` (default all 1).
        position: ``(n,)`` the hinges' current targets in half-range units, within
            ``bounds``. When given, a hinge the step would push past its bound is taken out and
            the step solved again without it (up to :data:`CLAMP_ITERATIONS` times), so the
            other hinges make up its share; None (default) solves once.
        bounds: ``(lo, hi)``, each ``(n,)`` or a scalar: the bounds of ``position`` (default
            -1 and 1).

    Returns:
        ``(n,)`` step of the hinges' PD targets, in half-range units.
    """
    c = np.clip(np.asarray(command, dtype=np.float64), -1.0, 1.0)
    dx = np.concatenate((heading @ (speed * c[:3]), heading @ (turn_speed * c[3:]))) * dt
    half = np.asarray(half_range, dtype=np.float64)
    w = np.ones(half.shape) if weights is None else np.array(weights, dtype=np.float64)
    step = dls_step(jacobian, dx, damping, w) / half
    if position is not None:
        q = np.asarray(position, dtype=np.float64)
        lo, hi = (-1.0, 1.0) if bounds is None else bounds
        for _ in range(CLAMP_ITERATIONS):
            up, down = (q + step > hi) & (step > 0.0), (q + step < lo) & (step < 0.0)
            blocked = (w > 0.0) & (up | down)
            if not blocked.any():
                break
            w[blocked] = 0.0
            step = dls_step(jacobian, dx, damping, w) / half
    peak = float(np.max(np.abs(step))) if step.size else 0.0
    return step * (cap / peak) if peak > cap else step
