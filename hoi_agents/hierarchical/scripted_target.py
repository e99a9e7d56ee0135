"""A scripted grasp that decides from the current state alone, through the env's wrist target.

:class:`TargetGrasp` is the counterpart of :class:`~hoi_agents.hierarchical.scripted.
ScriptedGrasp` (ours, not the paper's) for a latent env with ``wrist_target``: its six wrist
actions move the target pose the env keeps, and every decision is a function of the
simulation state, the kept target and the finger blend's weight, the last two in the
observation's ``controller`` block. Nothing is remembered between calls, so the same instance
(or a fresh one) labels any state the same way: a policy cloned from it sees what it decides
from, and DAgger labels the states a clone visits with what the teacher would do there.

What it does at each decision, ``d`` the wrist's distance to the grasp reference:

* **open** (blend weight at most :data:`BLEND_OPEN` and ``d`` >= :data:`~hoi_agents.
  hierarchical.scripted.CLOSE_DISTANCE`): finger blend -1, the target moved (at the full
  action rate at most) onto :func:`approach_target`, in the reference's orientation;
* **closing** (blend weight above :data:`BLEND_OPEN`, or ``d`` below the closing distance):
  finger blend +1; while the weight is still at most :data:`BLEND_OPEN` the target moves onto
  the reference wrist pose, and from then on it is held where it is (zero wrist action),
  which holds the wrist where the closing began however the fingers push the object (a
  reference that tips or rolls with the object is not followed);
* **lift**: once the blend weight is :data:`BLEND_CLOSED` and the stage-1 grasp condition
  holds, the target rises at :data:`LIFT_SPEED` while it leads the wrist by less than
  :data:`LIFT_LEAD`, the stage-1 grasp condition still holds and the object has risen less
  than :data:`~hoi_agents.hierarchical.scripted.LIFT_HEIGHT`. It lifts in both stages: the
  stage is not in the observation, and a teacher that differed by it would teach the
  average; on a fixed object the lead keeps the pull bounded.
"""

from __future__ import annotations

from typing import Any, Final

import numpy as np

from hoi_agents.hierarchical.grasp_status import obs_block, stage1_grasp
from hoi_agents.hierarchical.scripted import (
    CLOSE_DISTANCE,
    FUNNEL_ANGLE_DEG,
    FUNNEL_LATERAL,
    FUNNEL_STEP,
    LIFT_HEIGHT,
    LIFT_S,
    ScriptedGrasp,
    check_scripted_config,
    funnel_target,
)
from hoi_agents.hierarchical.wrist_target import move_target_action
from hoi_envs.envs.reach_start import PRE_GRASP_RETREAT

APPROACH_BLEND_M: Final[float] = 0.03
"""Distance (m) off the approach axis, beyond :data:`~hoi_agents.hierarchical.scripted.
FUNNEL_LATERAL`, over which :func:`approach_target` blends from the funnel to the pre-grasp
(ours: a continuous stand-in for the scripted grasp's approach phase, which aimed at the
pre-grasp until it got there or stalled). Keeping the wrist's own distance along the axis
while it came round to it let that distance grow to 27 cm on the box, which the funnel's
2.5 cm/s then did not close within the episode (seed 10000, traced)."""
LIFT_SPEED: Final[float] = LIFT_HEIGHT / LIFT_S
"""Rise rate (m/s) of the target in the lift (the scripted grasp's 10 cm/s)."""
LIFT_LEAD: Final[float] = 0.06
"""Largest height (m) the rising target may lead the wrist (ours; the steering's lag at
:data:`LIFT_SPEED` is 4 cm)."""
SNAP_ON_CLOSE: Final[bool] = True
"""Whether the target moves onto the reference wrist pose at the first closing decision: the
wrist then presses the last 1-2 cm into the grip as the fingers close. Measured (standing
start, free object, seeds 10000-10009): box lifted in 8 of 10 with it, 3 without; procedural
mug 5 and 5; sphere 5 of 10 with it. Going on lifting while any target contact was touched
once the object was 1 cm up, instead of stopping when the stage-1 grasp condition fails:
mug 2 of 10 (the lift went on while the mug tipped out of the hand), box unchanged."""
BLEND_OPEN: Final[float] = 0.1
"""Largest blend weight at which the hand still counts as open: the approach goes on (ours).
A margin above 0, because a policy's blend action is never exactly -1: with the latch at 0,
every state a clone visited had a slightly positive weight that the teacher read as
"closing" (snap onto the reference, close), so DAgger's labels taught closing everywhere, and
Gaussian noise of 0.02 on the teacher's own actions stopped it reaching any grasp (box and
mug, 6 seeds each). With 0.1 (about two ramp steps) the noise-free teacher's figures are
unchanged (box, mug, sphere, seeds 10000-10009: lifted 8, 5, 3) and with noise 0.05 it lifts
7, 5, 4."""
BLEND_CLOSED: Final[float] = 0.9
"""Blend weight from which the fingers count as at the grasp and the lift may start (ours:
a margin below 1 for the same reason as :data:`BLEND_OPEN`: a policy's +1 is never exact)."""


def approach_target(pos: np.ndarray, rot: np.ndarray, ref_pos: np.ndarray, ref_rot: np.ndarray,
                    retreat: float = PRE_GRASP_RETREAT, lateral: float = FUNNEL_LATERAL,
                    blend: float = APPROACH_BLEND_M, angle_deg: float = FUNNEL_ANGLE_DEG,
                    step: float = FUNNEL_STEP) -> np.ndarray:  # fmt: skip
    """The open phase's position goal: a point on the reference's approach axis.

    Within ``lateral`` of the axis, :func:`~hoi_agents.hierarchical.scripted.funnel_target`
    (the wrist's own distance along the axis, a ``step`` nearer once inside the funnel);
    ``blend`` further off, the pre-grasp (``retreat`` out along the axis); in between, the
    distance along the axis blended linearly from the one to the other. A wrist away from the
    axis goes to the pre-grasp, as the scripted grasp's approach phase does, and one on the
    axis comes in along it.

    Args:
        pos: ``(3,)`` wrist position (world).
        rot: ``(3, 3)`` wrist rotation (world).
        ref_pos: ``(3,)`` reference wrist position (world).
        ref_rot: ``(3, 3)`` reference wrist rotation (world).
        retreat: The pre-grasp's distance (m) from the reference along the axis.
        lateral: Funnel radius (m), where the blend towards the pre-grasp starts.
        blend: Width (m) of the blend.
        angle_deg: Funnel orientation tolerance (deg).
        step: Advance (m) inside the funnel.
    """
    axis = np.asarray(ref_rot, dtype=np.float64)[:, 1]
    ref = np.asarray(ref_pos, dtype=np.float64)
    e = np.asarray(pos, dtype=np.float64) - ref
    off_axis = float(np.linalg.norm(e - float(e @ axis) * axis))
    far = float(np.clip((off_axis - lateral) / blend, 0.0, 1.0))
    funnel_point = funnel_target(pos, rot, ref_pos, ref_rot, lateral, angle_deg, step)
    funnel = float((funnel_point - ref) @ axis)
    return ref + ((1.0 - far) * funnel + far * retreat) * axis


def check_target_config(config: Any) -> None:
    """Raise ``ValueError`` unless ``config`` (a ``LatentEnvConfig``) can run the target grasp."""
    check_scripted_config(config)
    if not config.wrist_target:
        raise ValueError("the target grasp needs a latent env with wrist_target")


class TargetGrasp:
    """Approach, close and lift through the env's kept wrist target; no state of its own.

    Args:
        env: The latent env (``wrist_control``, ``wrist_target``, ``finger_blend``,
            ``residual_mode="hold"``).

    Raises:
        ValueError: When the env lacks one of those switches (named in the message).
    """

    def __init__(self, env: Any) -> None:
        check_target_config(env.config)
        self.env = env
        n_z = env.body_prior.latent_dim + env.hand_prior.latent_dim
        self._blend = n_z + env.n_residual_actions

    def __call__(self, obs: np.ndarray) -> np.ndarray:
        """The action for the env's current state (``obs``: its raw observation)."""
        env = self.env
        cfg = env.config
        step_m, step_rad = cfg.wrist_speed * env.decision_s, cfg.wrist_turn_speed * env.decision_s
        pos, rot = env.wrist_pose()
        target_pos, target_rot = env.wrist_target
        points, rots = env.unwrapped.reference_world()
        ref_pos, ref_rot = points[0], rots[0]
        heading = env.heading()
        a = np.zeros(env.action_space.shape, dtype=np.float64)
        w = env.blend_weight
        closing = w > BLEND_OPEN or float(np.linalg.norm(ref_pos - pos)) < CLOSE_DISTANCE
        a[self._blend] = 1.0 if closing else -1.0
        if not closing or (w <= BLEND_OPEN and SNAP_ON_CLOSE):
            goal = approach_target(pos, rot, ref_pos, ref_rot) if not closing else ref_pos
            a[self._blend + 1 :] = move_target_action(target_pos, target_rot, goal, ref_rot,
                                                      heading, step_m, step_rad)  # fmt: skip
        elif w >= BLEND_CLOSED and self._lifting(obs, pos, target_pos):
            rise = np.array([0.0, 0.0, LIFT_SPEED * env.decision_s])
            a[self._blend + 1 : self._blend + 4] = np.clip(heading.T @ rise / step_m, -1, 1)
        return a.astype(np.float32)

    def _lifting(self, obs: np.ndarray, pos: np.ndarray, target_pos: np.ndarray) -> bool:
        s = self.env.structure
        grasped = stage1_grasp(obs_block(obs, s, "goal_position"),
                               obs_block(obs, s, "target_contacts"),
                               obs_block(obs, s, "achieved_contacts"))  # fmt: skip
        lead = float(target_pos[2] - pos[2])
        return grasped and lead < LIFT_LEAD and self.env.object_rise() < LIFT_HEIGHT


def scripted_teacher(env: Any) -> Any:
    """The scripted grasp for ``env``'s action space (one instance per episode).

    :class:`TargetGrasp` with ``wrist_target``, else
    :class:`~hoi_agents.hierarchical.scripted.ScriptedGrasp`.
    """
    return TargetGrasp(env) if env.config.wrist_target else ScriptedGrasp(env)
