"""A scripted grasp in the latent env's own action space: what reaching by wrist twist can do.

:class:`ScriptedGrasp` is a hand-written controller (ours, not the paper's) for a
:class:`~hoi_agents.hierarchical.latent_env.LatentGraspEnv` with ``wrist_control``,
``finger_blend`` and ``residual_mode="hold"``. It reads the episode's grasp reference from the
simulation (privileged: the reference's world pose, which a learned policy only sees through
its goal observations) and steers the wrist with the twist actions in three phases:

1. **approach** a pre-grasp :data:`PRE_GRASP_RETREAT` back from the reference along its
   approach direction (the direction the synthesiser's hand came in from, the wrist's ``y``
   axis: the palm faces ``-y``), the finger blend at -1 (the hand prior's fingers, or the
   grip's pre-shape with ``finger_blend_open="preshape"``); skipped when the episode starts
   with the wrist nearer than that to the reference, cut short when it stalls
   (:data:`STALL_DECISIONS`);
2. **align** to the reference wrist pose through a funnel: the target stays on the approach
   axis at the wrist's own distance along it until the wrist is within
   :data:`FUNNEL_LATERAL` of the axis and :data:`FUNNEL_ANGLE_DEG` of the reference
   orientation, and then moves in by :data:`FUNNEL_STEP` a decision; within
   :data:`CLOSE_DISTANCE` the finger blend goes to +1 (fingers to the reference grasp pose, at
   the env's ``finger_blend_ramp_s``) and stays there, and the wrist target stays where the
   reference was when the closing began (:data:`FREEZE_ON_CLOSE`);
3. **lift** (stage 2 only), :data:`SETTLE_DECISIONS` decisions after the stage-1 grasp
   condition first holds: the wrist target rises :data:`LIFT_HEIGHT` over :data:`LIFT_S`
   from where the closing held it, in the orientation it held.

The latents and the residual actions stay zero (the priors' zero skills; the held hinges move
by the twist alone). It is a diagnostic baseline for the report (``--scripted``): it separates
what the action space and the physics allow from what a trained policy has learned.
"""

from __future__ import annotations

from typing import Any, Final

import numpy as np
from scipy.spatial.transform import Rotation

from hoi_agents.hierarchical.grasp_status import obs_block, stage1_grasp
from hoi_agents.hierarchical.wrist_target import wrist_twist
from hoi_envs.envs.reach_start import PRE_GRASP_RETREAT

PRE_GRASP_TOLERANCE: Final[float] = 0.02
"""Distance (m) to the pre-grasp at which the approach turns to the reference."""
STALL_DECISIONS: Final[int] = 10
"""An approach that has not come :data:`STALL_PROGRESS` nearer the pre-grasp in this many
decisions turns to the reference (a pre-grasp the arm cannot reach, measured on the
procedural mug and the cylinder, must not end the script)."""
STALL_PROGRESS: Final[float] = 0.005
"""Progress (m) towards the pre-grasp that counts against a stall."""
CLOSE_DISTANCE: Final[float] = 0.02
"""Wrist-to-reference distance (m) below which the fingers start closing. Measured from the
standing start, free object, pre-shape, approach along the reference's approach direction,
the blend ramped (box, sphere, procedural mug, cylinder; seeds 10000-10013, 56 episodes):
ramp 0.4 s and closing within 3 cm: stage-1 grasp 16, lifted 10 (box 10 of 14); ramp 1.2 s
within 2 cm: 23 and 12 (box 10, sphere 2). With the 0.4 s ramp on seeds 10000-10005 (24
episodes): 6 lifts; with a horizontal pre-grasp 3; with the hand prior's fingers instead of
the pre-shape 0; the earlier script (horizontal pre-grasp, the prior's fingers, the blend
jumping to +1 at once) 0."""
FUNNEL_LATERAL: Final[float] = 0.02
"""Distance (m) from the approach axis within which the align phase moves in along it."""
FUNNEL_ANGLE_DEG: Final[float] = 10.0
"""Wrist orientation error (deg) within which the align phase moves in along the axis."""
FUNNEL_STEP: Final[float] = 0.01
"""How far (m) the align target lies ahead of the wrist along the approach axis once inside
the funnel. Measured with the freeze below, from the standing start, free object, seeds
10020-10049 (box, sphere, procedural mug; 90 episodes): the funnel lifted the box in 23 of 30
against 19 without it (the pre-shaped fingers coming down off the axis pushed and turned the
box), the sphere in 2 against 0, the mug in 1 against 0 (with a 1 cm / 5 deg funnel: box 15 of
20, seeds 10000-10019)."""
FREEZE_ON_CLOSE: Final[bool] = True
"""Whether the wrist target stops following the reference once the fingers start closing.
The reference lives in the object frame: a mug tipped by the closing thumb, or a sphere
rolled by it, turned the reference 60-150 deg within 0.5 s, and the wrist chasing it threw
the object off (procedural mug, 3 episodes traced; the stage-1 grasp on the mug, 20 seeds:
12 frozen, 6 following)."""
SETTLE_DECISIONS: Final[int] = 8
"""Decisions between the first stage-1 grasp and the start of the lift."""
LIFT_HEIGHT: Final[float] = 0.25
"""Height (m) the wrist target rises in stage 2."""
LIFT_S: Final[float] = 2.5
"""Duration (s) of the rise (10 cm/s, the speed of the scripted lift that carried the box from
grasped starts)."""


def pre_grasp_point(reference_wrist: np.ndarray, reference_rot: np.ndarray,
                    retreat: float = PRE_GRASP_RETREAT) -> np.ndarray:  # fmt: skip
    """The reference wrist moved ``retreat`` back along the reference's approach direction.

    The approach direction is the wrist's ``y`` axis (``reference_rot[:, 1]``, world): the
    synthesiser's hand came in along ``-y`` with the palm facing the object.
    """
    ref = np.asarray(reference_wrist, dtype=np.float64)
    return ref + retreat * np.asarray(reference_rot, dtype=np.float64)[:, 1]


def funnel_target(pos: np.ndarray, rot: np.ndarray, ref_pos: np.ndarray, ref_rot: np.ndarray,
                  lateral: float = FUNNEL_LATERAL, angle_deg: float = FUNNEL_ANGLE_DEG,
                  step: float = FUNNEL_STEP) -> np.ndarray:  # fmt: skip
    """The align phase's position target: a point on the reference's approach axis.

    The axis runs from the reference wrist along its ``y`` axis (the approach direction of
    :func:`pre_grasp_point`). The target sits at the wrist's own distance along it (never
    beyond the reference), ``step`` nearer the reference once the wrist is within
    ``lateral`` of the axis and ``angle_deg`` of the reference orientation.

    Args:
        pos: ``(3,)`` wrist position (world).
        rot: ``(3, 3)`` wrist rotation (world).
        ref_pos: ``(3,)`` reference wrist position (world).
        ref_rot: ``(3, 3)`` reference wrist rotation (world).
        lateral: Funnel radius (m).
        angle_deg: Funnel orientation tolerance (deg).
        step: Advance (m) inside the funnel.
    """
    axis = np.asarray(ref_rot, dtype=np.float64)[:, 1]
    e = np.asarray(pos, dtype=np.float64) - np.asarray(ref_pos, dtype=np.float64)
    along = float(e @ axis)
    off_axis = float(np.linalg.norm(e - along * axis))
    turn = Rotation.from_matrix(np.asarray(ref_rot) @ np.asarray(rot).T).magnitude()
    inside = off_axis < lateral and np.degrees(turn) < angle_deg
    keep = max(0.0, along - step) if inside else max(0.0, along)
    return np.asarray(ref_pos, dtype=np.float64) + keep * axis


def check_scripted_config(config: Any) -> None:
    """Raise ``ValueError`` unless ``config`` (a ``LatentEnvConfig``) can run the script.

    It needs ``action_mode: latent``, ``wrist_control``, ``finger_blend`` and
    ``residual_mode: hold``; the message names what is missing.
    """
    missing = [name for name, ok in (("action_mode: latent", config.action_mode == "latent"),
                                     ("wrist_control", config.wrist_control),
                                     ("finger_blend", config.finger_blend),
                                     ("residual_mode: hold", config.residual_mode == "hold"))
               if not ok]  # fmt: skip
    if missing:
        raise ValueError(
            f"the scripted grasp needs a latent env with wrist_control, "
            f"finger_blend and residual_mode 'hold'; missing: {', '.join(missing)}"
        )


class ScriptedGrasp:
    """Approach, close and (stage 2) lift by wrist twist; one instance per episode.

    Args:
        env: The latent env (``wrist_control``, ``finger_blend``, ``residual_mode="hold"``).

    Raises:
        ValueError: When the env lacks one of those switches (named in the message).
    """

    def __init__(self, env: Any) -> None:
        cfg = env.config
        check_scripted_config(cfg)
        self.env = env
        base = env.unwrapped
        self._base = base
        self._wrist = base.model.body("right_wrist").id
        n_z = env.body_prior.latent_dim + env.hand_prior.latent_dim
        self._blend = n_z + env.n_residual_actions
        self._decision_s = env.decision_s
        self.phase = "approach"
        self.grasped_at: int | None = None
        self._closing = False  # latched once the fingers start closing
        self._lift_from: np.ndarray | None = None
        self._k = 0
        self._best, self._best_k = np.inf, 0  # nearest approach to the pre-grasp, and when
        self._frozen: tuple[np.ndarray, np.ndarray] | None = None  # the target once closing

    @property
    def decisions(self) -> int:
        """Decisions (calls) made so far this episode."""
        return self._k

    @property
    def closing(self) -> bool:
        """Whether the fingers are closing (latched: the blend stays at +1 from then on)."""
        return self._closing

    def start_closing(self, hold: tuple[np.ndarray, np.ndarray] | None = None) -> None:
        """Latch the closing now, as the align phase does within :data:`CLOSE_DISTANCE`.

        An approach turns to align. With :data:`FREEZE_ON_CLOSE` the wrist target then
        stays at ``hold`` (world position ``(3,)`` and rotation ``(3, 3)``), by default where
        the reference is at the next decision.
        """
        if self.phase == "approach":
            self.phase = "align"
        self._closing = True
        if hold is not None:
            pos, rot = (np.array(x, dtype=np.float64) for x in hold)
            self._frozen = (pos, rot)

    def wrist_target(self) -> tuple[np.ndarray, np.ndarray, float]:
        """Wrist target position, rotation and the current distance to the reference.

        What the next decision steers to; it advances the phase as a decision does (the
        approach turns to align once at the pre-grasp or stalled).
        """
        d = self._base.data
        points, rots = self._base.reference_world()
        ref_pos, ref_rot = points[0], rots[0]
        dist = float(np.linalg.norm(ref_pos - d.xpos[self._wrist]))
        if self._k == 0 and dist < PRE_GRASP_RETREAT:  # e.g. a grasped start: no approach
            self.phase = "align"
        if self.phase == "approach":
            pre = pre_grasp_point(ref_pos, ref_rot)
            to_pre = float(np.linalg.norm(pre - d.xpos[self._wrist]))
            if to_pre < self._best - STALL_PROGRESS:
                self._best, self._best_k = to_pre, self._k
            stalled = self._k - self._best_k >= STALL_DECISIONS
            if to_pre > PRE_GRASP_TOLERANCE and not stalled:
                return pre, ref_rot, dist
            self.phase = "align"
        if self.phase == "lift":
            assert self._lift_from is not None and self.grasped_at is not None
            t = (self._k - self.grasped_at - SETTLE_DECISIONS) * self._decision_s
            rise = LIFT_HEIGHT * min(1.0, max(0.0, t / LIFT_S))
            rot = ref_rot if self._frozen is None else self._frozen[1]
            return self._lift_from + np.array([0.0, 0.0, rise]), rot, dist
        if self._closing and FREEZE_ON_CLOSE:
            if self._frozen is None:
                self._frozen = (ref_pos.copy(), ref_rot.copy())
            return self._frozen[0], self._frozen[1], dist
        wrist_rot = d.xmat[self._wrist].reshape(3, 3)
        return funnel_target(d.xpos[self._wrist], wrist_rot, ref_pos, ref_rot), ref_rot, dist

    def _update_phase(self, grasped: bool) -> None:
        if grasped and self.grasped_at is None:
            self.grasped_at = self._k
        if (self.phase != "lift" and self.grasped_at is not None and self.env.stage == 2
                and self._k - self.grasped_at >= SETTLE_DECISIONS):  # fmt: skip
            self.phase = "lift"
            # From where the wrist was held (the frozen target), not from where the reference
            # has gone since: a jump of the target there shook the mug out of the hand.
            held = self._base.reference_world()[0][0] if self._frozen is None else self._frozen[0]
            self._lift_from = held.copy()

    def __call__(self, obs: np.ndarray) -> np.ndarray:
        """The next action for the env's current state (``obs``: its raw observation)."""
        env, d = self.env, self._base.data
        s = env.structure
        grasped = stage1_grasp(obs_block(obs, s, "goal_position"),
                               obs_block(obs, s, "target_contacts"),
                               obs_block(obs, s, "achieved_contacts"))  # fmt: skip
        self._update_phase(grasped)
        target_pos, target_rot, dist = self.wrist_target()
        heading = env.heading()
        a = np.zeros(env.action_space.shape, dtype=np.float64)
        close = self.phase == "lift" or (self.phase == "align" and dist < CLOSE_DISTANCE)
        self._closing = self._closing or close
        a[self._blend] = 1.0 if self._closing else -1.0
        wrist_rot = d.xmat[self._wrist].reshape(3, 3)
        a[self._blend + 1 :] = wrist_twist(d.xpos[self._wrist], wrist_rot, target_pos, target_rot,
                                           heading, env.config.wrist_speed,
                                           env.config.wrist_turn_speed)  # fmt: skip
        self._k += 1
        return a.astype(np.float32)
