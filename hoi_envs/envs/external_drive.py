"""Scripted motion of the trunk and right arm, driven from outside the body prior.

The hand-object policy moves the spine and the right arm of the body prior's humanoid from
outside (its wrist-twist controller steps those hinges' PD targets). :class:`ExternalDrive`
configures the same situation in ``BodyPrior-v0``: in a share of its episodes the PD targets
of :data:`EXTERNAL_JOINTS` follow a scripted sequence of reach poses
(:class:`ScriptedPoses`) whatever the policy's action, and optionally a load pulls the right
hand down. The script is pure numpy over the env's random generator; the env owns the seam
(its PD targets, :meth:`hoi_envs.envs.body_prior.BodyPriorEnv._pd_targets_into`).

Each segment of the script moves the targets from where they are to a new pose with a
minimum-jerk profile (:func:`min_jerk`) over a random move time, then holds them for a
random hold time, then moves to the next pose. A pose is a uniform draw from the hinges'
commandable ranges shrunk towards the standing pose by ``amplitude`` (the right arm's) or
``spine_amplitude`` (per spine axis with ``spine_axis_amplitude``); with ``reach_share`` a
share of the poses is instead drawn around a reach pose (``reach_pose``, shrunk towards it by
``reach_spread``), e.g. the pose of a hand-object reach to a table.

With ``mode="wrist_target"`` the driven hinges instead reach for the env's own wrist target
in closed loop, as the hand-object policy's wrist twist does: every policy step their PD
targets are the current angles plus a damped least-squares step of the right wrist towards
the target (:func:`track_targets`), the spine's hinges weighted down, plus the PD error
that holds the arm against gravity. The trunk then leans towards the target as the body
sways, which the scripted poses (open loop) do not reproduce.
"""

from __future__ import annotations

import math
from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np

EXTERNAL_JOINTS: tuple[str, ...] = (
    "spine1",
    "spine2",
    "spine3",
    "right_collar",
    "right_shoulder",
    "right_elbow",
    "right_wrist",
)
"""Joints whose hinges an external controller drives: the hinges the hand-object policy's
wrist twist moves (spine and right arm). The ``body`` model's right wrist is rigid (no
hinges), so there the drive covers the other six joints' 18 hinges."""

DEFAULT_EXTERNAL_AMPLITUDE: float = 0.5
"""Right-arm pose draws shrunk halfway towards the standing pose (ours): reaches over half
of each arm hinge's range, e.g. right_shoulder_y up to 1.2 rad. Measured on
the shipped cpu body prior, 20 library starts, spine still: upright in 1 of 20 ten-second
episodes (zero action 5 of 20; 16 and 6 of 20 undriven)."""
DEFAULT_EXTERNAL_SPINE_AMPLITUDE: float = 0.2
"""Spine pose draws shrunk to a fifth of the way (ours): forward bends of up to 0.18 rad per
spine joint (0.54 rad for the trunk), twists of up to 0.08 rad. Measured: the scripted
grasp of the ``hoi_cpu_clone`` preset (spine weight 0.1 in its wrist twist, legs held) bent
each spine joint forwards by at most 0.18 rad and twisted spine1 by up to 0.30 rad (12
standing starts); at 0.5 here (trunk bends up to 1.35 rad) the shipped prior and zero action
both stayed upright in 0 of 10 episodes with the arm driven too."""
SPINE_AXES: tuple[str, ...] = ("x", "y", "z")
"""The spine hinges' axes in the order of ``spine_axis_amplitude``: ``x`` bends the trunk
forwards (positive) and backwards, ``y`` sideways, ``z`` twists it about the vertical."""
DEFAULT_REACH_SPREAD: float = 0.5
"""Reach-pose draws shrunk halfway towards the reach pose (ours): a uniform range draw of
spread ``s`` has the standard deviation ``s * range / sqrt(12)``; at 0.5 that is 0.13 rad on
the right collar's ``z`` hinge (range 0.9 rad), the spread the scripted hand-object reach's
poses at the stage-1 grasp had about their mean there (0.15 rad; 34 grasps of 4 objects)."""
DEFAULT_EXTERNAL_MOVE_S: tuple[float, float] = (0.5, 2.0)
"""Range (s) of the time a move from one pose to the next takes (ours: the scripted reach's
0.5-2 s approach to the grasp)."""
DEFAULT_EXTERNAL_HOLD_S: tuple[float, float] = (0.0, 1.0)
"""Range (s) of the time a pose is held before the next move (ours: a grasp's closing and a
pause)."""
DRIVE_MODES: tuple[str, ...] = ("poses", "wrist_target")
"""What the driven hinges follow: scripted poses, or a closed-loop reach for the wrist target."""
DEFAULT_TRACK_GAIN: float = 0.3
"""Share of the wrist's distance to its target the reach asks for per policy step (ours; the
step is also clipped by ``track_max_step``). Measured with the shipped cpu body prior on the
legs, spine weight 0.1, 20 ten-second episodes from library starts (upright / wrist-target
distance reduced per window): gain 0.2 -> 65 % / 51 %, 0.3 -> 75 % / 58 %, 0.5 -> 50 % /
61 %, 1.0 -> 25 % / 55 %: a gentler reach unsettles the legs less."""
DEFAULT_TRACK_SPINE_WEIGHT: float = 0.1
"""Weight of the spine's hinges in the reach's least squares against the arm's 1 (ours: the
hand-object policy's wrist twist weighs the spine 0.1). Measured as above at gain 0.3: 0 (the
arm alone) -> upright 80 %, reduced 46 %; 0.1 -> 75 % / 58 %; 0.2 -> 40 % / 53 %."""
DEFAULT_TRACK_DAMPING: float = 0.05
"""Damping (m) of the reach's least squares: steps stay bounded near singular arm poses."""
DEFAULT_TRACK_MAX_STEP: float = 0.2
"""Largest change (rad) of one hinge's target per policy step in the reach (ours)."""
GRAVITY: float = 9.81
"""Gravity (m/s^2) of the load's weight (the scene's gravity)."""


def min_jerk(u: np.ndarray | float) -> np.ndarray | float:
    """The minimum-jerk profile ``10 u^3 - 15 u^4 + 6 u^5`` of the progress ``u`` in [0, 1].

    Zero velocity and acceleration at both ends; ``u`` outside [0, 1] is clipped.
    """
    u = np.clip(u, 0.0, 1.0)
    return u * u * u * (10.0 + u * (-15.0 + 6.0 * u))


def track_targets(
    q: np.ndarray,
    jac: np.ndarray,
    error: np.ndarray,
    weights: np.ndarray,
    hold: np.ndarray,
    lo: np.ndarray,
    hi: np.ndarray,
    gain: float = DEFAULT_TRACK_GAIN,
    damping: float = DEFAULT_TRACK_DAMPING,
    max_step: float = DEFAULT_TRACK_MAX_STEP,
) -> np.ndarray:
    """PD targets of a weighted damped least-squares step of a point towards its target.

    ``step = W Jw^T (Jw Jw^T + damping^2 I)^-1 (gain * error)`` with ``Jw = J W`` and ``W`` the
    diagonal of ``weights`` (a weight 0 keeps that hinge out of the step), clipped to
    ``+-max_step`` per hinge; the targets are ``clip(q + step + hold, lo, hi)``.

    Args:
        q: ``(n,)`` the hinges' angles (rad).
        jac: ``(3, n)`` the point's positional Jacobian over those hinges.
        error: ``(3,)`` target minus point (m).
        weights: ``(n,)`` per-hinge weights (>= 0).
        hold: ``(n,)`` the PD error that holds the hinges still (e.g. gravity torque / kp).
        lo: ``(n,)`` lower ends of the commandable ranges.
        hi: ``(n,)`` upper ends.
        gain: Share of the error asked for in one step.
        damping: Damping (m) of the least squares.
        max_step: Largest step (rad) per hinge.

    Returns:
        ``(n,)`` the hinges' PD targets (a new array).
    """
    jw = jac * weights
    solve = np.linalg.solve(jw @ jw.T + damping * damping * np.eye(jac.shape[0]), gain * error)
    step = np.clip(weights * (jw.T @ solve), -max_step, max_step)
    return np.clip(q + step + hold, lo, hi)


def external_hinge_names() -> tuple[str, ...]:
    """Names of the hinges :data:`EXTERNAL_JOINTS` may have (``<joint>_<axis>``, axes x, y, z).

    A model may lack some (the ``body`` model's right wrist is rigid); the env checks those.
    """
    return tuple(f"{joint}_{axis}" for joint in EXTERNAL_JOINTS for axis in SPINE_AXES)


def _check_unit(name: str, value: Any) -> float:
    """``value`` as a float in [0, 1]; a :class:`ValueError` naming the option otherwise."""
    try:
        out = float(value)
    except (TypeError, ValueError):
        message = f"external_drive {name} must be a number in [0, 1], got {value!r}"
        raise ValueError(message) from None
    if not 0.0 <= out <= 1.0:
        raise ValueError(f"external_drive {name} must lie in [0, 1], got {value!r}")
    return out


def _check_reach_pose(value: Any) -> tuple[tuple[str, float], ...]:
    """``reach_pose`` (a mapping or pairs of hinge name and angle) as sorted (name, rad) pairs."""
    try:
        pairs = dict(value.items() if isinstance(value, Mapping) else value)
    except (TypeError, ValueError):
        raise ValueError(f"external_drive reach_pose must map hinge names to angles (rad), got "
                         f"{value!r}") from None  # fmt: skip
    valid = external_hinge_names()
    unknown = sorted(str(k) for k in pairs if k not in valid)
    if unknown:
        raise ValueError(f"external_drive reach_pose names unknown hinge(s) {unknown}; valid: "
                         f"{list(valid)}")  # fmt: skip
    out = []
    for name, angle in sorted(pairs.items()):
        try:
            rad = float(angle)
        except (TypeError, ValueError):
            rad = math.nan
        if not math.isfinite(rad):
            raise ValueError(f"external_drive reach_pose[{name!r}] must be a finite angle (rad), "
                             f"got {angle!r}")  # fmt: skip
        out.append((name, rad))
    return tuple(out)


def _check_range(name: str, value: Any, lo: float, hi: float = math.inf) -> tuple[float, float]:
    """``value`` as an ordered ``(a, b)`` pair of finite numbers with ``lo <= a <= b <= hi``."""
    try:
        a, b = (float(v) for v in value)
    except (TypeError, ValueError):
        raise ValueError(f"{name} must be a (min, max) pair of numbers, got {value!r}") from None
    if not (math.isfinite(a) and math.isfinite(b) and lo <= a <= b <= hi):
        raise ValueError(f"{name} must be a (min, max) pair with {lo} <= min <= max"
                         f"{'' if hi == math.inf else f' <= {hi}'}, got {value!r}")  # fmt: skip
    return a, b


@dataclass(frozen=True)
class ExternalDrive:
    """How ``BodyPrior-v0`` drives its trunk and right arm from outside (ours).

    Attributes are validated on construction (a :class:`ValueError` names the bad value and
    the valid range).
    """

    share: float = 0.0
    """Share of episodes (drawn per reset) whose :data:`EXTERNAL_JOINTS` follow the script;
    0 leaves every episode as without the option (no extra random draws)."""
    mode: str = "poses"
    """:data:`DRIVE_MODES`: ``"poses"`` follows the scripted poses (the options below up to
    ``hold_s``); ``"wrist_target"`` reaches for the env's wrist target in closed loop (the
    ``track_*`` options)."""
    track_gain: float = DEFAULT_TRACK_GAIN
    """``"wrist_target"``: share of the wrist's error asked for per step (> 0)."""
    track_spine_weight: float = DEFAULT_TRACK_SPINE_WEIGHT
    """``"wrist_target"``: the spine hinges' weight against the arm's 1, in [0, 1]."""
    track_damping: float = DEFAULT_TRACK_DAMPING
    """``"wrist_target"``: damping (m) of the least squares (> 0)."""
    track_max_step: float = DEFAULT_TRACK_MAX_STEP
    """``"wrist_target"``: largest target change (rad) per hinge and step (> 0)."""
    amplitude: float = DEFAULT_EXTERNAL_AMPLITUDE
    """How far the right arm's pose draws reach from the standing pose towards a uniform draw
    from the commandable range, in [0, 1] (0: held at the standing pose)."""
    spine_amplitude: float = DEFAULT_EXTERNAL_SPINE_AMPLITUDE
    """The same for the spine's hinges, in [0, 1]."""
    spine_axis_amplitude: tuple[float, float, float] | None = None
    """Per spine axis (:data:`SPINE_AXES`: forward bend, side bend, twist) the same, each in
    [0, 1], for every spine joint; None: ``spine_amplitude`` on all three. The scripted
    hand-object reach twists the spine far more than it bends it (spine1 up to 0.3 rad about
    ``z``, at most 0.18 rad forwards)."""
    reach_share: float = 0.0
    """Share of the pose draws (one per move) drawn around ``reach_pose`` instead, in [0, 1];
    0 draws no extra random numbers (episodes bitwise as without the option)."""
    reach_pose: Mapping[str, float] | tuple[tuple[str, float], ...] = ()
    """The reach pose: angles (rad, inside the hinges' commandable ranges) of some of the
    driven hinges by name (``right_collar_z``, ...: :func:`external_hinge_names`); stored as
    sorted ``(name, angle)`` pairs. A reach draw moves the named hinges to
    ``reach + reach_spread * (u - reach)`` for a uniform draw ``u`` from the range, and draws
    the others as any pose. Needed when ``reach_share`` > 0."""
    reach_spread: float = DEFAULT_REACH_SPREAD
    """How far reach draws reach from ``reach_pose`` towards a uniform range draw, in [0, 1]
    (0: exactly the reach pose)."""
    move_s: tuple[float, float] = DEFAULT_EXTERNAL_MOVE_S
    """Range (s) of each move's duration (> 0)."""
    hold_s: tuple[float, float] = DEFAULT_EXTERNAL_HOLD_S
    """Range (s) of each hold's duration (>= 0)."""
    load_kg: tuple[float, float] = (0.0, 0.0)
    """Range (kg) of the load drawn per driven episode: its weight pulls the right hand down
    (a force at the hand's centre of mass; its inertia is not modelled)."""
    report_actions: bool = False
    """``"wrist_target"`` only: every step's and reset's info carries ``drive_action``, the
    actions the reach would command from the state reached (driven rows; NaN in the others),
    in every episode, driven or not. They are teacher labels for a policy that learns the
    reach itself (:attr:`hoi_agents.training.config.PolicyConfig.drive_bc_coef`); with
    ``share`` 0 the episodes are those without the option."""

    def spine_amplitudes(self) -> tuple[float, float, float]:
        """The spine's amplitude per axis (:data:`SPINE_AXES`)."""
        axes = self.spine_axis_amplitude
        return tuple(axes) if axes is not None else (self.spine_amplitude,) * 3  # type: ignore[return-value]

    def __post_init__(self) -> None:
        share = float(self.share)
        if not 0.0 <= share <= 1.0:
            raise ValueError(f"external_drive share must lie in [0, 1], got {self.share!r}")
        for name in ("amplitude", "spine_amplitude", "reach_share", "reach_spread"):
            object.__setattr__(self, name, _check_unit(name, getattr(self, name)))
        axes = self.spine_axis_amplitude
        if axes is not None:
            try:
                values = tuple(axes)
            except TypeError:
                values = ()
            if len(values) != len(SPINE_AXES):
                raise ValueError(f"external_drive spine_axis_amplitude must be None or "
                                 f"{len(SPINE_AXES)} numbers (x, y, z) in [0, 1], got "
                                 f"{axes!r}")  # fmt: skip
            checked = [_check_unit(f"spine_axis_amplitude[{i}]", v) for i, v in enumerate(values)]
            object.__setattr__(self, "spine_axis_amplitude", tuple(checked))
        object.__setattr__(self, "reach_pose", _check_reach_pose(self.reach_pose))
        if self.reach_share > 0.0 and not self.reach_pose:
            raise ValueError(f"external_drive reach_share {self.reach_share} needs a reach_pose "
                             f"(hinge names and angles); got none")  # fmt: skip
        move = _check_range("external_drive move_s", self.move_s, 0.0)
        if move[0] <= 0.0:
            raise ValueError(f"external_drive move_s must be > 0 s, got {self.move_s!r}")
        if self.mode not in DRIVE_MODES:
            raise ValueError(f"external_drive mode must be one of {list(DRIVE_MODES)}, got "
                             f"{self.mode!r}")  # fmt: skip
        object.__setattr__(self, "track_spine_weight",
                           _check_unit("track_spine_weight", self.track_spine_weight))  # fmt: skip
        for name in ("track_gain", "track_damping", "track_max_step"):
            value = getattr(self, name)
            try:
                ok = math.isfinite(float(value)) and float(value) > 0.0
            except (TypeError, ValueError):
                ok = False
            if not ok:
                raise ValueError(f"external_drive {name} must be a number > 0, got {value!r}")
            object.__setattr__(self, name, float(value))
        if not isinstance(self.report_actions, bool):
            raise ValueError(f"external_drive report_actions must be true/false, got "
                             f"{self.report_actions!r}")  # fmt: skip
        if self.report_actions and self.mode != "wrist_target":
            raise ValueError(f"external_drive report_actions needs mode 'wrist_target' (the "
                             f"closed-loop reach whose actions it reports), got mode "
                             f"{self.mode!r}")  # fmt: skip
        object.__setattr__(self, "share", share)
        object.__setattr__(self, "move_s", move)
        object.__setattr__(self, "hold_s", _check_range("external_drive hold_s", self.hold_s, 0.0))
        object.__setattr__(self, "load_kg",
                           _check_range("external_drive load_kg", self.load_kg, 0.0))  # fmt: skip


class ScriptedPoses:
    """The PD targets of the driven hinges over one episode: moves and holds between poses.

    Args:
        lo: ``(n,)`` lower ends of the hinges' commandable ranges (rad).
        hi: ``(n,)`` upper ends.
        rest: ``(n,)`` the standing pose the draws are shrunk towards (inside the ranges).
        amplitude: ``(n,)`` per hinge, how far draws reach from ``rest`` (in [0, 1]).
        drive: The move and hold times, the reach share and spread.
        dt: Duration (s) of one policy step.
        reach: ``(n,)`` the reach pose, NaN for the hinges it leaves to the ordinary draws
            (inside the ranges); None: no reach pose (``drive.reach_share`` must be 0).
    """

    def __init__(self, lo: Sequence[float], hi: Sequence[float], rest: Sequence[float],
                 amplitude: Sequence[float], drive: ExternalDrive, dt: float,
                 reach: Sequence[float] | None = None) -> None:  # fmt: skip
        self.lo, self.hi = np.asarray(lo, np.float64), np.asarray(hi, np.float64)
        rest, self.amplitude = np.asarray(rest, np.float64), np.asarray(amplitude, np.float64)
        shapes = {a.shape for a in (self.lo, self.hi, rest, self.amplitude)}
        if len(shapes) != 1 or not np.all(self.lo <= self.hi):
            raise ValueError(f"lo, hi, rest and amplitude must be equal-shaped with lo <= hi, "
                             f"got shapes {self.lo.shape}, {self.hi.shape}, {rest.shape}, "
                             f"{self.amplitude.shape}")  # fmt: skip
        self.rest = np.clip(rest, self.lo, self.hi)
        if not np.all((self.amplitude >= 0) & (self.amplitude <= 1)):
            raise ValueError(f"amplitude must lie in [0, 1], got {self.amplitude}")
        if not dt > 0:
            raise ValueError(f"dt must be > 0 s, got {dt}")
        self.drive, self.dt = drive, float(dt)
        self.reach = None if reach is None else np.asarray(reach, np.float64)
        if self.reach is not None:
            named = ~np.isnan(self.reach)
            if self.reach.shape != self.lo.shape or not np.all(
                (self.reach[named] >= self.lo[named]) & (self.reach[named] <= self.hi[named])
            ):
                raise ValueError(f"reach must be shaped as lo {self.lo.shape} and inside the "
                                 f"ranges where not NaN, got {self.reach}")  # fmt: skip
        elif drive.reach_share > 0.0:
            raise ValueError(f"reach_share {drive.reach_share} needs a reach pose, got None")
        self.target = self.rest.copy()
        self._from = self._to = self.target
        self._move = self._hold = self._k = 0

    def sample_pose(self, rng: np.random.Generator) -> np.ndarray:
        """A pose: a uniform draw from the ranges shrunk towards :attr:`rest` by the amplitude.

        With probability ``drive.reach_share`` the hinges :attr:`reach` names are instead
        shrunk towards the reach pose by ``drive.reach_spread`` (one extra draw per pose, none
        at share 0).
        """
        u = rng.uniform(self.lo, self.hi)
        pose = self.rest + self.amplitude * (u - self.rest)
        share = self.drive.reach_share
        if share > 0.0 and rng.random() < share:
            named = ~np.isnan(self.reach)
            reach = self.reach[named]
            pose[named] = reach + self.drive.reach_spread * (u[named] - reach)
        return pose

    def _steps(self, rng: np.random.Generator, bounds: tuple[float, float]) -> int:
        return round(rng.uniform(*bounds) / self.dt)

    def reset(self, start: np.ndarray, rng: np.random.Generator) -> np.ndarray:
        """Start at ``start`` (clipped to the ranges) and plan the first move; the target."""
        self.target = np.clip(np.asarray(start, np.float64), self.lo, self.hi)
        self._next_segment(rng)
        return self.target

    def _next_segment(self, rng: np.random.Generator) -> None:
        self._from, self._to = self.target, self.sample_pose(rng)
        self._move = max(1, self._steps(rng, self.drive.move_s))
        self._hold = self._steps(rng, self.drive.hold_s)
        self._k = 0

    def advance(self, rng: np.random.Generator) -> np.ndarray:
        """The targets one policy step later (a new array); plans the next move when due."""
        if self._k >= self._move + self._hold:
            self._next_segment(rng)
        self._k += 1
        s = min_jerk(self._k / self._move)
        self.target = self._from + s * (self._to - self._from)
        return self.target
