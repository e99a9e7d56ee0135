"""The hand-object policy's environment: FullBodyGrasp-v0 driven through the frozen priors.

:class:`LatentGraspEnv` carries the manual; :class:`LatentEnvConfig` its switches.
"""

from __future__ import annotations

import dataclasses
from collections.abc import Callable
from dataclasses import dataclass
from typing import Any, Final

import gymnasium as gym
import numpy as np
from gymnasium import spaces

from hoi_agents.adversarial.latents import normalize_latents
from hoi_agents.hierarchical.grasp_status import obs_block, stage1_grasp
from hoi_agents.hierarchical.priors import Prior
from hoi_agents.hierarchical.wrist_control import (
    WRIST_SPEED,
    WRIST_TURN_SPEED,
    hinge_dofs,
    twist_step,
    wrist_jacobian,
)
from hoi_agents.hierarchical.wrist_target import (
    advance_target,
    leash_target,
    target_error,
    wrist_twist,
)
from hoi_envs.grasp.hand_sim import CLOSED_POSE
from hoi_envs.metrics.grasp import held_off_table, hold_frames
from hoi_envs.task.features.fused import heading_frame
from smplx_assets.humanoid.skeleton import HAND_JOINTS

ACTION_MODES: Final[tuple[str, ...]] = ("latent", "joint")
RESIDUAL_MODES: Final[tuple[str, ...]] = ("prior", "hold")
FINGER_BLEND_OPEN: Final[tuple[str, ...]] = ("prior", "preshape")
"""What the finger blend's open end can be (``LatentEnvConfig.finger_blend_open``)."""
"""How the residual joints' actions act (``residual_mode``): ``prior``, added to the prior's
action; ``hold``, moving the joints' own PD targets from where they are."""
FINGER_BLEND_SQUEEZE: Final[float] = 0.0
"""How far (rad per hinge) the finger blend's target lies beyond the reference grasp pose,
towards the closed hand (:data:`hoi_envs.grasp.hand_sim.CLOSED_POSE`); ours. A hand placed a
centimetre or two off the reference misses the surface at the reference angles, and
squeezing on closes the fingers until they touch, as the grasp synthesis' closing does (hand
placed at the reference by IK, body held, fingers driven to the target: stage-1 grasp in 8
of 17 episodes at 0.3 rad, 6 of 17 at 0, on the cylinder, sphere and procedural mug), but
the paper's orientation reward compares the finger rotations with the reference's: at
0.3 rad it fell from 0.22 to 0.02 per step in training, so the default keeps the
reference pose itself."""
BODY_GOAL_SIZE: Final[int] = 6
"""Size of the body prior's goal (root and wrist target offsets)."""
CONTROLLER_BLOCK: Final[str] = "controller"
"""Name of the observation block ``wrist_target`` appends: the finger blend's weight, then the
wrist target's position error (m) and rotation error (rotation vector), heading frame."""
CONTROLLER_SIZE: Final[int] = 7
"""Size of the :data:`CONTROLLER_BLOCK` (without ``controller_reference``)."""
CONTROLLER_REFERENCE_SIZE: Final[int] = 9
"""Values ``controller_reference`` adds to the :data:`CONTROLLER_BLOCK`: the grasp reference's
wrist pose minus the target's (position, rotation vector), then the reference's approach
axis, all in the heading frame."""


@dataclass(frozen=True)
class LatentEnvConfig:
    """How the high-level policy acts and is rewarded (all fields are ablation switches)."""

    action_mode: str = "latent"
    """``latent``: act in the priors' latent spaces; ``joint``: act on the 105 PD residuals
    directly (no priors: the paper-style baseline)."""
    llc_steps: int = 1
    """Simulation policy steps (30 Hz) per high-level action (paper: policies at 30 Hz, i.e. 1;
    ASE's hierarchical controller holds a latent for several low-level steps)."""
    target_guidance: bool = True
    """Feed the trajectory's next root/wrist targets to the body prior (paper 4.2)."""
    task_weight: float = 1.0
    """w_T (the paper's value is not in our copy of it; ours: the task dominates)."""
    style_weight: float = 0.2
    """w_S (ours: a fifth of the task weight, so the priors' style regularises without
    outweighing the grasp)."""
    style_body_weight: float = 0.5
    """Share of the body discriminator in r_S (ours: the mean of both)."""
    style_hand_weight: float = 0.5
    """Share of the hand discriminator in r_S."""
    residual_joints: tuple[str, ...] = ()
    """SMPL-X joints (any but the fingers: body-prior joints or the hand prior's
    ``right_wrist``) whose hinges also take a residual from the high-level policy, added to
    the prior's action (latent mode only; ours, not the paper's: empty = pure latent
    actions). A way to reach with a body prior that balances but does not follow its wrist
    target, and to turn the hand of a hand prior that does not know where the object is."""
    residual_scale: float = 0.3
    """Residual = ``residual_scale`` x action, in the prior's action units (half a joint's
    range per unit); with ``residual_mode="hold"`` the step of the PD target per decision."""
    residual_mode: str = "prior"
    """``prior``: the residual is added to the prior's action for those hinges. ``hold``
    (ours): the policy owns those hinges; their PD targets start at the reset pose and move
    by ``residual_scale`` x action per decision (clipped to the commandable range), the
    priors' outputs for them are ignored, so zero action holds the pose. Measured on the
    shipped cpu policy from grasped starts (``grasp_start``): with residuals added to the
    prior's action even zero latents and zero residuals move the arm off the start pose
    within one decision and the hand loses the object (0 of 16 starts held it 2 decisions);
    with the spine and right arm held where they start, the same latents kept it in the hand
    for 2-6 s, until the body fell (box, sphere, procedural mug)."""
    residual_actions: bool = True
    """One action per residual hinge (the default). ``False`` (ours; needs
    ``residual_mode="hold"``): the residual joints take no actions of their own, their PD
    targets stay where the episode starts them and move only by the wrist twist (with
    ``wrist_control``). Measured: with per-hinge actions in ``hold`` mode PPO gave those rows
    mean actions of 0.03-0.08 within 130k-270k steps (a per-hinge gradient that grows with
    1 / sigma^2 at their small noise), a steady drift of the held targets, and a policy cloned
    from the scripted grasp that reached the grasp from 6 of 16 standing starts fell in all
    16 at 3.0-3.9 s after 266k steps of that training."""
    finger_blend: bool = False
    """Append one action value ``b`` in [-1, 1] that blends the hand prior's finger actions
    with the ones that move the fingers to the episode's reference grasp pose (optionally
    squeezed further, ``finger_blend_squeeze``):
    ``(1 - w) a_prior + w a_ref``, ``w = (b + 1) / 2`` (latent mode only; ours, not the
    paper's, whose GRAB-trained hand prior holds grasp closures in its latent space: a hand
    prior trained without objects cannot close the hand around one from its latent; with the
    blend the policy decides when and how far the fingers close, the priors still move
    everything else)."""
    finger_blend_squeeze: float = FINGER_BLEND_SQUEEZE
    """The blend target: the reference pose moved this far (rad, per hinge, at most) towards
    the closed hand."""
    finger_blend_ramp_s: float = 0.0
    """With ``finger_blend``, the time (s) the blend weight ``w`` takes at least from 0 to 1:
    each decision it moves towards the action's weight by at most the decision's duration
    over this (0: it follows the action at once). It starts every episode at 0, or at 1 from
    a grasped start (the fingers already at the reference). Ours: a blend that jumps to the
    reference closes every finger at its PD speed, and the first to touch pushes a free
    object away; ramped, the fingers close together, as the synthesiser's check on the free
    object does (:func:`hoi_envs.grasp.verify.close_lift`, 0.4 s there with a rigid mount; the
    arm gives way here). The ramp lives in the env, not in the policy, so that a policy
    (and the scripted grasp it is cloned from) decides only when to close, a step in its
    action rather than a timed ramp it cannot observe."""
    finger_blend_open: str = "prior"
    """What the blend's ``b = -1`` end drives the fingers to: ``"prior"``, the hand prior's
    finger actions, or ``"preshape"``, the pre-shape of the grip that made the episode's
    reference (``FullBodyGrasp-v0.reference_preshape_hinges``; ours). With the pre-shape the
    hand opens as the synthesiser's hand did before closing on the object, and a blend ramp
    closes it as the synthesiser's check on the free object does: the scripted grasp
    (``hoi_agents.hierarchical.scripted``) from the standing start lifted the free object in
    7 of 24 episodes (box 5, sphere 2 of 6; seeds 10000-10005) with the pre-shape and in 1
    with the prior's fingers (measured)."""
    wrist_control: bool = False
    """Append six action values, a twist of the right wrist in the humanoid's heading frame
    (linear velocity ``wrist_speed`` and angular velocity ``wrist_turn_speed`` per unit), that
    move the residual hinges' held PD targets by the damped-least-squares step realising it
    over the decision (:mod:`hoi_agents.hierarchical.wrist_control`; at most
    ``residual_scale`` per hinge), on top of the residuals' own steps. Needs
    ``residual_mode="hold"`` (ours, not the paper's: lifting an object is one command here,
    "up", where the residuals need a coordinated step of 21 hinges; with it a scripted lift
    at 10 cm/s carried the box 2.7-3.6 s and the cylinder 1.4-1.6 s off the table from
    grasped starts, zero latents, fingers at the reference)."""
    twist_joint_weights: dict[str, float] = dataclasses.field(default_factory=dict)
    """Weights of residual joints in the twist's damped least squares (``joint: weight``, the
    others 1): a joint of weight ``w`` is ``1 / w`` times as dear to move per radian
    (:func:`~hoi_agents.hierarchical.wrist_control.dls_step`). Ours: with all weights 1 the
    twist bends the trunk most (the spine moves the whole arm), and a scripted reach from the
    standing start fell within 2-5 s in most episodes; with the spine at 0.01 the box episodes
    ran their full 10 s (4 of 4)."""
    wrist_speed: float = WRIST_SPEED
    """Wrist speed (m/s) per unit of the linear twist actions."""
    wrist_turn_speed: float = WRIST_TURN_SPEED
    """Wrist turn rate (rad/s) per unit of the angular twist actions."""
    wrist_target: bool = False
    """With ``wrist_control``, the six twist values move a wrist target pose the env keeps
    (world frame; by ``wrist_speed x decision`` m and ``wrist_turn_speed x decision`` rad per
    unit and decision, held at most :data:`~hoi_agents.hierarchical.wrist_target.
    TARGET_LEASH_M` / ``TARGET_LEASH_RAD`` ahead of the wrist), and the env steers the wrist
    towards it by the twist :func:`~hoi_agents.hierarchical.wrist_target.wrist_twist`; the
    target starts at the wrist's pose at reset. The observation gains a ``controller`` block
    (7 values, :data:`CONTROLLER_BLOCK`): the finger blend's current weight (0 without
    ``finger_blend``) and the target's error from the wrist (position, rotation vector; heading
    frame). Ours: a zero action then holds the wrist where it was put, and what a controller
    holds is in the observation, so a policy cloned from one that decides from what it sees
    (:class:`~hoi_agents.hierarchical.scripted_target.TargetGrasp`) can do what it does."""
    twist_clamp: bool = True
    """With ``wrist_control``, take the hinges whose held targets sit at a bound out of the
    twist's least squares (:data:`~hoi_agents.hierarchical.wrist_control.CLAMP_ITERATIONS`),
    so the other hinges make up their share (false: solve once, the policies trained before
    this option)."""
    controller_reference: bool = False
    """With ``wrist_target``, the :data:`CONTROLLER_BLOCK` also holds the grasp reference's
    wrist pose minus the target's and the reference's approach axis (the wrist's ``y`` axis
    at the reference: from the grasp towards the pre-grasp), heading frame
    (:data:`CONTROLLER_REFERENCE_SIZE` values; ours). The scripted grasp's wrist actions are
    the clipped error of the target from a goal defined in the reference's frame, which the
    observation otherwise gives only through the hand joints' offsets from the reference and
    the target's error from the wrist; false (default): the policies trained before this
    option."""
    hold_limits: bool = True
    """With ``residual_mode="hold"``, bound the held PD targets by the joints' control range
    (the angles a PD target can reach) as well as by the actions' [-1, 1]; false: [-1, 1] only,
    the policies trained before this option. Ours: around a standing PD reference [-1, 1]
    overshoots one side of many ranges (the elbow's flexion hinge may go only 0.04 of its
    half range below the standing angle, the spine's forward bend 0.62), and a held target
    past the range was clipped away where the PD actuator reads it while the twist went on
    counting on it: steering a wrist orientation 60-105 deg away, the elbow's target wound up
    to -0.96 while the elbow stayed at -0.04, the wrist overshot the target by 10 cm and
    knocked the cylinder over (traced)."""

    def __post_init__(self) -> None:
        object.__setattr__(self, "residual_joints", tuple(self.residual_joints))
        if self.action_mode not in ACTION_MODES:
            raise ValueError(f"action_mode must be one of {ACTION_MODES}, got {self.action_mode!r}")
        if len(set(self.residual_joints)) != len(self.residual_joints):
            raise ValueError(f"residual_joints repeat a joint: {self.residual_joints}")
        if self.residual_joints and self.action_mode != "latent":
            raise ValueError("residual_joints need action_mode 'latent'")
        if self.finger_blend and self.action_mode != "latent":
            raise ValueError("finger_blend needs action_mode 'latent'")
        if self.finger_blend_open not in FINGER_BLEND_OPEN:
            raise ValueError(f"finger_blend_open must be one of {FINGER_BLEND_OPEN}, got "
                             f"{self.finger_blend_open!r}")  # fmt: skip
        if not (np.isfinite(self.finger_blend_ramp_s) and self.finger_blend_ramp_s >= 0.0):
            raise ValueError(f"finger_blend_ramp_s must be a finite number >= 0 (s), got "
                             f"{self.finger_blend_ramp_s!r}")  # fmt: skip
        if not 0.0 <= self.finger_blend_squeeze <= np.pi:
            raise ValueError(f"finger_blend_squeeze must lie in [0, pi] rad, got "
                             f"{self.finger_blend_squeeze}")  # fmt: skip
        if self.residual_mode not in RESIDUAL_MODES:
            raise ValueError(f"residual_mode must be one of {RESIDUAL_MODES}, got "
                             f"{self.residual_mode!r}")  # fmt: skip
        if not self.residual_actions and self.residual_mode != "hold":
            raise ValueError("residual_actions false needs residual_mode 'hold' (the joints' "
                             "targets are held, moved by the wrist twist only)")  # fmt: skip
        if self.wrist_control and (self.residual_mode != "hold" or not self.residual_joints):
            raise ValueError("wrist_control needs residual_mode 'hold' and residual_joints "
                             "(the hinges it moves)")  # fmt: skip
        if self.wrist_target and not self.wrist_control:
            raise ValueError("wrist_target needs wrist_control (its six actions move the target)")
        if self.controller_reference and not self.wrist_target:
            raise ValueError("controller_reference needs wrist_target (it extends its "
                             "observation block)")  # fmt: skip
        object.__setattr__(self, "twist_joint_weights", dict(self.twist_joint_weights))
        bad = {j: w for j, w in self.twist_joint_weights.items()
               if j not in self.residual_joints or not (np.isfinite(w) and w > 0)}  # fmt: skip
        if bad:
            raise ValueError(f"twist_joint_weights {bad}: each key must be one of the "
                             f"residual_joints {self.residual_joints} and each weight a finite "
                             f"number > 0")  # fmt: skip
        for name in ("wrist_speed", "wrist_turn_speed"):
            if not (np.isfinite(getattr(self, name)) and getattr(self, name) > 0):
                raise ValueError(f"{name} must be a finite number > 0, got {getattr(self, name)}")
        if not 0.0 < self.residual_scale <= 1.0:
            raise ValueError(f"residual_scale must lie in (0, 1], got {self.residual_scale}")
        if self.llc_steps < 1:
            raise ValueError(f"llc_steps must be >= 1, got {self.llc_steps}")
        for name in ("task_weight", "style_weight", "style_body_weight", "style_hand_weight"):
            if not np.isfinite(getattr(self, name)) or getattr(self, name) < 0:
                raise ValueError(f"{name} must be a finite number >= 0, got {getattr(self, name)}")


def joint_mode(config: LatentEnvConfig) -> LatentEnvConfig:
    """``config`` acting on the 105 PD residuals directly (no priors).

    The latent-only additions (``residual_joints``, ``finger_blend``, ``wrist_control``,
    ``wrist_target``, ``controller_reference``, ``twist_joint_weights``) are dropped; decision
    rate, guidance and reward weights are kept.
    """
    return dataclasses.replace(config, action_mode="joint", residual_joints=(),
                               twist_joint_weights={}, residual_actions=True,
                               finger_blend=False, finger_blend_open="prior",
                               wrist_control=False, wrist_target=False,
                               controller_reference=False)  # fmt: skip


def _actuator_index(names: tuple[str, ...], wanted: tuple[str, ...], who: str) -> np.ndarray:
    pos = {n: i for i, n in enumerate(names)}
    missing = [n for n in wanted if n not in pos]
    if missing:
        raise ValueError(f"FullBodyGrasp-v0 has no actuators {missing[:5]} of the {who} prior")
    return np.array([pos[n] for n in wanted])


def pd_offset(env: Any) -> np.ndarray:
    """The reference a body/wrist action is a residual around, in ``env``'s actuator order.

    ``target = offset + half_range * a`` (clipped to the limits) for every non-finger hinge;
    the offset is the centre of the limits (the paper's reference) or the env's standing
    hinges (``pd_reference="standing"``).
    """
    lo, hi = env.model.actuator_ctrlrange.T
    if getattr(env, "pd_reference", "limits_centre") == "limits_centre":
        return 0.5 * (lo + hi)
    return np.asarray(env.standing_hinges, dtype=np.float64)


def _prior_env(prior: Prior) -> Any:
    """The prior's env (unwrapped), built with the kwargs that change what an action means."""
    kwargs = {k: v for k, v in prior.env_kwargs.items() if k == "pd_reference"}
    return gym.make(prior.env_id, **kwargs).unwrapped


class LatentGraspEnv(gym.Wrapper):
    """``FullBodyGrasp-v0`` acted on through the frozen priors.

    A wrapper of ``FullBodyGrasp-v0`` (paper section 4.2). An action is a pair
    of unnormalised latents ``(z_b, z_h)``; each is projected onto its prior's unit sphere and
    decoded by the frozen body and hand priors into PD residuals for ``llc_steps`` simulation
    policy steps (ASE's low-level-controller steps; the latents stay fixed, the priors run
    closed-loop on each new state). The body prior drives the 57 body hinges and the hand prior
    the right wrist and the 45 finger hinges: together the 105 actuators, each exactly once
    (matched by actuator name and checked at construction).

    Each prior receives exactly the observation it was trained on, sliced from the named blocks
    of ``FullBodyGrasp-v0`` (``observation_structure``), which the env computes with the same
    feature functions as the prior envs (:mod:`hoi_envs.task.features`):

    * body prior: ``body`` (φ_b, 319) followed by ``goal_trajectory`` (6: next root and wrist
      target relative to the root, the body prior's goal ``t_b``, ``t_h``) — *target guidance*:
      with ``target_guidance=False`` the goal is zeros (targets at the current root and wrist);
    * hand prior: ``hand`` (φ_h, 192).

    Reward (paper Eq. 7): ``r = w_T r_T + w_S r_S`` with ``r_T`` the env's task reward (appendix
    A.4) and ``r_S = w_b r_S^b + w_h r_S^h`` the AMP style rewards of the frozen body and hand
    discriminators on the transitions of this step, each averaged over the ``llc_steps``
    simulation steps. ``info`` carries ``reward_task``, ``reward_style``, ``reward_style_body``,
    ``reward_style_hand`` (so that ``reward = w_T reward_task + w_S reward_style`` exactly) and
    the env's task terms ``reward_<term>`` (averaged likewise), plus the grasp status of
    :mod:`hoi_agents.hierarchical.grasp_status` (``stage1_grasp``, ``grasp_reached``) and of
    :mod:`hoi_envs.metrics.grasp` (``held_frames``: consecutive simulation frames held off
    the table; ``grasp_success``: 0.5 s of them).

    With ``residual_joints`` (ours) the action goes on with one value per hinge of those
    joints, added (times ``residual_scale``, clipped to [-1, 1]) to the prior's action for
    them (none with ``residual_actions=False``); with ``finger_blend`` (ours) the finger blend
    value follows, and with ``wrist_control`` (ours) six twist values end it (config). With
    ``wrist_target`` (ours) those six move a wrist target the env keeps and steers the wrist
    to, and the observation is the env's followed by the :data:`CONTROLLER_BLOCK` (the
    :attr:`structure` names it; the priors still get exactly their own blocks).

    ``action_mode="joint"`` is the ablation without priors: the action is the env's own 105 PD
    residuals (same reward, same decision rate), the baseline that shows what the priors buy.

    Args:
        env: A ``FullBodyGrasp-v0`` env (as from ``gym.make``, time limit included).
        body_prior: Frozen body prior (trained on ``BodyPrior-v0``).
        hand_prior: Frozen hand prior (trained on ``HandPrior-v0``).
        config: Action mode, low-level steps, guidance and reward weights.

    Raises:
        ValueError: The priors' observation or action sizes do not match the env's blocks,
            or the two priors do not cover the env's actuators exactly once.
    """

    def __init__(
        self,
        env: gym.Env,
        body_prior: Prior,
        hand_prior: Prior,
        config: LatentEnvConfig | None = None,
    ) -> None:
        super().__init__(env)
        self.config = config or LatentEnvConfig()
        self.body_prior, self.hand_prior = body_prior, hand_prior
        base = env.unwrapped
        self._base = base
        self.structure = dict(base.observation_structure)
        for block in ("body", "hand", "goal_trajectory", "goal_position", "target_contacts",
                      "achieved_contacts"):  # fmt: skip
            if block not in self.structure:
                raise ValueError(f"env observation has no {block!r} block: {list(self.structure)}")
        n_body = self.structure["body"] + BODY_GOAL_SIZE
        if body_prior.obs_dim != n_body:
            raise ValueError(f"body prior expects obs of size {body_prior.obs_dim}, the env's "
                             f"body + goal blocks give {n_body}")  # fmt: skip
        if hand_prior.obs_dim != self.structure["hand"]:
            raise ValueError(f"hand prior expects obs of size {hand_prior.obs_dim}, the env's "
                             f"hand block has {self.structure['hand']}")  # fmt: skip
        names = tuple(base.actuator_names)
        lo, hi = base.model.actuator_ctrlrange.T
        self._lo, self._hi, self._half = lo, hi, 0.5 * (hi - lo)
        self._env_offset = pd_offset(base)
        self._is_finger = np.array([n[:-2] in HAND_JOINTS[1:] for n in names])
        self._prior_offset = np.zeros(len(names))
        index = {}
        for who, prior in (("body", body_prior), ("hand", hand_prior)):
            prior_env = _prior_env(prior)
            try:
                idx = _actuator_index(names, tuple(prior_env.actuator_names), who)
                plo, phi = prior_env.model.actuator_ctrlrange.T
                if not (np.allclose(plo, lo[idx]) and np.allclose(phi, hi[idx])):
                    raise ValueError(f"the {who} prior's joint ranges differ from the env's")
                self._prior_offset[idx] = pd_offset(prior_env)
            finally:
                prior_env.close()
            index[who] = idx
        self.body_index, self.hand_index = index["body"], index["hand"]
        covered = np.sort(np.concatenate([self.body_index, self.hand_index]))
        if not np.array_equal(covered, np.arange(len(names))):
            raise ValueError("body and hand priors must drive every env actuator exactly once")
        self.residual_index = self._residual_index(names)
        self._held = np.zeros(len(self.residual_index))
        """``residual_mode="hold"``: the residual hinges' PD targets (env action units)."""
        self._held_bounds = self._hold_bounds()
        """``(lo, hi)``: the bounds of the held targets (``hold_limits``), env action units."""
        self._blend_w = 0.0
        """The finger blend's weight of the last decision (``finger_blend_ramp_s``)."""
        self.finger_index = np.flatnonzero(self._is_finger)
        self._closed = np.array([CLOSED_POSE[names[i][:-2]]["xyz".index(names[i][-1])]
                                 for i in self.finger_index])  # fmt: skip
        if self.config.finger_blend and not hasattr(base, "reference_finger_hinges"):
            raise ValueError("finger_blend needs an env with a grasp reference "
                             "(reference_finger_hinges)")  # fmt: skip
        self._blend_target = self.finger_blend_target() if self.config.finger_blend else None
        """:meth:`finger_blend_target` of the current episode (renewed at every reset)."""
        self._preshape = self._preshape_target() if self.config.finger_blend else None
        """The blend's open end with ``finger_blend_open="preshape"`` (renewed at every reset)."""
        self._wrist_body = base.model.body("right_wrist").id
        self._pelvis_body = base.model.body("pelvis").id
        if self.config.wrist_control:
            self._twist_dofs = hinge_dofs(base.model, self.residual_index)
            w = self.config.twist_joint_weights
            self._twist_weights = np.array([w.get(names[i][:-2], 1.0)
                                            for i in self.residual_index])  # fmt: skip
        self.n_residual_actions = len(self.residual_index) if self.config.residual_actions else 0
        """Actions of the residual hinges (0 with ``residual_actions=False``)."""
        if self.config.action_mode == "latent":
            n = (body_prior.latent_dim + hand_prior.latent_dim + self.n_residual_actions
                 + int(self.config.finger_blend) + 6 * int(self.config.wrist_control))  # fmt: skip
            self.action_space = spaces.Box(-1.0, 1.0, shape=(n,), dtype=np.float32)
        else:
            self.action_space = base.action_space
        self._hold = hold_frames(base.metadata.get("render_fps", 30))
        self._target: tuple[np.ndarray, np.ndarray] | None = None
        """``wrist_target``: the kept wrist target (world position, rotation matrix)."""
        if self.config.wrist_target:
            n_block = CONTROLLER_SIZE + CONTROLLER_REFERENCE_SIZE * self.config.controller_reference
            self.structure[CONTROLLER_BLOCK] = n_block
            n_obs = int(base.observation_space.shape[0]) + n_block
            self.observation_space = spaces.Box(-np.inf, np.inf, shape=(n_obs,),
                                                dtype=base.observation_space.dtype)  # fmt: skip
        self._obs: np.ndarray | None = None
        self._hist_body: list[np.ndarray] = []
        self._hist_hand: list[np.ndarray] = []
        self._episode: dict[str, Any] = {}
        self.substep_hook: Callable[[dict[str, Any]], None] | None = None
        """Called with the info of every simulation step (e.g. to record a rollout at 30 Hz)."""

    def _hold_bounds(self) -> tuple[np.ndarray, np.ndarray]:
        """Bounds of the residual hinges' held targets in env action units (``hold_limits``)."""
        idx = self.residual_index
        ones = np.ones(len(idx))
        if not self.config.hold_limits:
            return -ones, ones
        off, half = self._env_offset[idx], self._half[idx]
        lo = np.clip((self._lo[idx] - off) / half, -1.0, 1.0)
        hi = np.clip((self._hi[idx] - off) / half, -1.0, 1.0)
        return lo, hi

    def _residual_index(self, names: tuple[str, ...]) -> np.ndarray:
        """Env actuator indices of the residual joints' hinges (no finger joints)."""
        idx = [i for j in self.config.residual_joints for i, n in enumerate(names)
               if n[:-2] == j]  # fmt: skip
        joints = {n[:-2] for n, f in zip(names, self._is_finger, strict=True) if not f}
        bad = [j for j in self.config.residual_joints if j not in joints]
        if bad:
            raise ValueError(f"residual_joints {bad} are not non-finger joints of the env; "
                             f"valid: {sorted(joints)}")  # fmt: skip
        return np.array(idx, dtype=np.int64)

    # ------------------------------------------------------------------ decoding
    def prior_observations(self, obs: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """The body prior's and the hand prior's observations in an env observation."""
        goal = obs_block(obs, self.structure, "goal_trajectory")
        if not self.config.target_guidance:
            goal = np.zeros_like(goal)
        body = np.concatenate([obs_block(obs, self.structure, "body"), goal], axis=-1)
        return body, obs_block(obs, self.structure, "hand")

    def split_latents(self, action: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """``(z_b, z_h)`` of an action, projected onto the unit spheres."""
        a = np.asarray(action, dtype=np.float32)
        nb, nh = self.body_prior.latent_dim, self.hand_prior.latent_dim
        return normalize_latents(a[..., :nb]), normalize_latents(a[..., nb : nb + nh])

    def to_env_actions(self, prior_actions: np.ndarray) -> np.ndarray:
        """Prior actions (105, env actuator order) as the env's residuals: same PD targets.

        A body or wrist action is a residual around its prior env's PD reference; it is
        converted to the env's reference (identity when both use the same). Finger actions
        are residuals around the current finger pose in every env and pass through.
        """
        a = np.asarray(prior_actions, dtype=np.float64)
        target = np.clip(self._prior_offset + self._half * a, self._lo, self._hi)
        converted = np.clip((target - self._env_offset) / self._half, -1.0, 1.0)
        return np.where(self._is_finger, np.clip(a, -1.0, 1.0), converted)

    def _action_parts(self, action: np.ndarray) -> tuple[Any, ...]:
        """``(z_b, z_h, scaled residuals, blend weight, twist)`` of a latent action.

        Fixed over the action's llc steps; the blend weight is None without ``finger_blend``,
        the twist (6 values in [-1, 1]) None without ``wrist_control``.
        """
        z_b, z_h = self.split_latents(action)
        a = np.asarray(action, dtype=np.float64)
        n_z = self.body_prior.latent_dim + self.hand_prior.latent_dim
        n_res = self.n_residual_actions
        if n_res:
            res = self.config.residual_scale * np.clip(a[n_z : n_z + n_res], -1.0, 1.0)
        else:  # no per-hinge actions (or no residual joints): the held targets stay
            res = np.zeros(len(self.residual_index))
        w = twist = None
        k = n_z + n_res
        if self.config.finger_blend:
            w = 0.5 * (float(np.clip(a[k], -1.0, 1.0)) + 1.0)
            k += 1
        if self.config.wrist_control:
            twist = np.clip(a[k : k + 6], -1.0, 1.0)
        return z_b, z_h, res, w, twist

    def _ramp_blend(self, parts: tuple[Any, ...]) -> tuple[Any, ...]:
        """``parts`` with the blend weight moved from the last one by at most one ramp step."""
        ramp = self.config.finger_blend_ramp_s
        w = parts[3]
        if ramp > 0.0:
            step = self.decision_s / ramp
            w = self._blend_w + float(np.clip(w - self._blend_w, -step, step))
        self._blend_w = w
        return (*parts[:3], w, parts[4])

    def _decode_parts(self, obs: np.ndarray, parts: tuple[Any, ...]) -> np.ndarray:
        z_b, z_h, res, w, _twist = parts
        body_obs, hand_obs = self.prior_observations(obs)
        low = np.zeros(len(self._half))
        low[self.body_index] = self.body_prior(body_obs, z_b)
        low[self.hand_index] = self.hand_prior(hand_obs, z_h)
        hold = self.config.residual_mode == "hold"
        if len(self.residual_index) and not hold:
            low[self.residual_index] += res
        if w is not None:
            f = self.finger_index
            to_ref = self._base.finger_action_to(self._blend_target)
            if self.config.finger_blend_open == "preshape":
                low[f] = self._base.finger_action_to(self._preshape)
            low[f] = (1.0 - w) * low[f] + w * to_ref
        out = self.to_env_actions(low)
        if hold and len(self.residual_index):
            out[self.residual_index] = self._held
        return out

    def _start_held_targets(self) -> None:
        """``residual_mode="hold"``: the residual hinges' PD targets at the current pose."""
        b = self._base
        idx = self.residual_index
        q = b.data.qpos[b.actuator_qpos_index[idx]]
        self._held = np.clip((q - self._env_offset[idx]) / self._half[idx], *self._held_bounds)

    def _move_held_targets(self, res: np.ndarray, twist: np.ndarray | None = None) -> None:
        """``residual_mode="hold"``: one decision's step of the held PD targets.

        With a ``twist`` (``wrist_control``) its hinge step (:meth:`twist_step`) is added.
        """
        position = self._held + res if self.config.twist_clamp else None
        step = res if twist is None else res + self.twist_step(twist, position)
        self._held = np.clip(self._held + step, *self._held_bounds)

    @property
    def held_targets(self) -> np.ndarray:
        """``residual_mode="hold"``: the residual hinges' held PD targets (a copy).

        In env action units (``(target - reference) / half range``), in
        :attr:`residual_index` order; set at reset to the pose and moved by each decision.
        """
        return self._held.copy()

    def set_held_targets(self, targets: np.ndarray) -> None:
        """Replace the held PD targets (env action units), clipped to :attr:`held_bounds`.

        Raises:
            ValueError: ``targets`` is not one finite value per residual hinge.
        """
        t = np.asarray(targets, dtype=np.float64)
        if t.shape != self._held.shape or not np.all(np.isfinite(t)):
            raise ValueError(f"held targets must be {self._held.shape[0]} finite values, got "
                             f"shape {t.shape}")  # fmt: skip
        self._held = np.clip(t, *self._held_bounds)

    @property
    def held_bounds(self) -> tuple[np.ndarray, np.ndarray]:
        """``(lo, hi)`` bounds of the held targets in env action units (copies).

        With ``hold_limits`` the control range in those units (within [-1, 1]), else -1 and 1.
        """
        return self._held_bounds[0].copy(), self._held_bounds[1].copy()

    @property
    def twist_weights(self) -> np.ndarray:
        """``wrist_control``: the residual hinges' weights in the twist's solve (a copy).

        ``twist_joint_weights`` per joint, 1 for the joints it does not name.

        Raises:
            RuntimeError: The config has no ``wrist_control``.
        """
        if not self.config.wrist_control:
            raise RuntimeError("twist_weights needs the wrist_control config switch")
        return self._twist_weights.copy()

    @property
    def decision_s(self) -> float:
        """Duration (s) of one decision: ``llc_steps`` env steps at the env's rate."""
        return self.config.llc_steps / float(self._base.metadata.get("render_fps", 30))

    def heading(self) -> np.ndarray:
        """``(3, 3)`` heading frame of the pelvis: the twist actions' frame (``wrist_control``)."""
        R = self._base.data.xmat[self._pelvis_body]
        return heading_frame(float(R[0]), float(R[3]))

    def twist_step(self, twist: np.ndarray, position: np.ndarray | None = None) -> np.ndarray:
        """Step of the residual hinges' PD targets (env action units) for a wrist twist.

        :func:`~hoi_agents.hierarchical.wrist_control.twist_step` at the current state: the
        wrist's Jacobian over the residual hinges, the pelvis heading, the decision's
        duration (``llc_steps`` policy steps), at most ``residual_scale`` per hinge; with
        ``position`` (the held targets the step starts from) hinges at their bounds are
        taken out of the solve (``twist_clamp``; the bounds of ``hold_limits``).
        """
        b, cfg = self._base, self.config
        J = wrist_jacobian(b.model, b.data, self._wrist_body, self._twist_dofs)
        return twist_step(J, self.heading(), twist, self.decision_s,
                          self._half[self.residual_index], cfg.residual_scale, cfg.wrist_speed,
                          cfg.wrist_turn_speed, weights=self._twist_weights,
                          position=position, bounds=self._held_bounds)  # fmt: skip

    def wrist_pose(self) -> tuple[np.ndarray, np.ndarray]:
        """The right wrist's world position ``(3,)`` and rotation ``(3, 3)`` (copies)."""
        d = self._base.data
        return d.xpos[self._wrist_body].copy(), d.xmat[self._wrist_body].reshape(3, 3).copy()

    @property
    def wrist_target(self) -> tuple[np.ndarray, np.ndarray]:
        """``wrist_target``: the kept target's world position and rotation (copies).

        Settable with a ``(position (3,), rotation (3, 3))`` pair: the next decision moves
        the target from there.
        """
        if self._target is None:
            raise RuntimeError("wrist_target needs the config switch and a reset() first")
        return self._target[0].copy(), self._target[1].copy()

    @wrist_target.setter
    def wrist_target(self, target: tuple[np.ndarray, np.ndarray]) -> None:
        if self._target is None:
            raise RuntimeError("wrist_target needs the config switch and a reset() first")
        pos, rot = (np.array(x, dtype=np.float64) for x in target)
        if pos.shape != (3,) or rot.shape != (3, 3):
            raise ValueError(f"wrist_target must be a (3,) position and a (3, 3) rotation, "
                             f"got shapes {pos.shape} and {rot.shape}")  # fmt: skip
        self._target = (pos, rot)

    @property
    def blend_weight(self) -> float:
        """The finger blend's current (ramped) weight in [0, 1]: 0 open, 1 at the grasp.

        Settable: the ramp (``finger_blend_ramp_s``) moves on from the value set.
        """
        return float(self._blend_w)

    @blend_weight.setter
    def blend_weight(self, weight: float) -> None:
        w = float(weight)
        if not 0.0 <= w <= 1.0:
            raise ValueError(f"blend_weight must lie in [0, 1], got {weight!r}")
        self._blend_w = w

    def _steer_to_target(self, action: np.ndarray) -> np.ndarray:
        """``wrist_target``: move the kept target by ``action``; the twist that steers to it."""
        cfg = self.config
        assert self._target is not None
        heading = self.heading()
        pos, rot = self.wrist_pose()
        moved = advance_target(*self._target, action, heading, cfg.wrist_speed * self.decision_s,
                               cfg.wrist_turn_speed * self.decision_s)  # fmt: skip
        self._target = leash_target(*moved, pos, rot)
        return wrist_twist(pos, rot, *self._target, heading, cfg.wrist_speed,
                           cfg.wrist_turn_speed)  # fmt: skip

    def _with_controller(self, obs: np.ndarray) -> np.ndarray:
        """``obs`` with the :data:`CONTROLLER_BLOCK` appended (``wrist_target``), else itself."""
        if not self.config.wrist_target:
            return obs
        assert self._target is not None
        heading = self.heading()
        parts = [[self._blend_w], target_error(*self._target, *self.wrist_pose(), heading)]
        if self.config.controller_reference:
            points, rots = self._base.reference_world()
            parts += [target_error(points[0], rots[0], *self._target, heading),
                      heading.T @ rots[0][:, 1]]  # fmt: skip
        return np.concatenate((obs, np.concatenate(parts).astype(obs.dtype)))

    def finger_blend_target(self) -> np.ndarray:
        """``(45,)`` finger hinge angles the blend drives towards (``finger_blend_squeeze``).

        The episode's reference pose, each hinge moved towards the closed hand by at most
        ``finger_blend_squeeze`` rad.
        """
        ref = self._base.reference_finger_hinges
        sq = self.config.finger_blend_squeeze
        return ref + np.clip(self._closed - ref, -sq, sq)

    def _preshape_target(self) -> np.ndarray | None:
        """The episode's pre-shape hinges with ``finger_blend_open="preshape"``, else None."""
        if self.config.finger_blend_open != "preshape":
            return None
        return np.asarray(self._base.reference_preshape_hinges, dtype=np.float64)

    def decode(self, obs: np.ndarray, action: np.ndarray) -> np.ndarray:
        """The env action (105 residuals) the priors produce for a latent action at ``obs``.

        The blend weight is the action's own (``finger_blend_ramp_s`` acts in :meth:`step`).
        """
        return self._decode_parts(obs, self._action_parts(action))

    # ------------------------------------------------------------------ rewards
    def _style(self, info: dict[str, Any]) -> tuple[float, float]:
        """Style rewards of the transition into the state ``info`` describes."""
        if info.get("sim_unstable", False) or "disc_obs_body" not in info:
            return 0.0, 0.0
        out = []
        for prior, hist, key in ((self.body_prior, self._hist_body, "disc_obs_body"),
                                 (self.hand_prior, self._hist_hand, "disc_obs_hand")):  # fmt: skip
            hist.append(np.asarray(info[key], dtype=np.float32))
            del hist[: -(prior.history_len + 1)]
            frames = [hist[0]] * (prior.history_len + 1 - len(hist)) + hist
            out.append(float(prior.style_reward(np.concatenate(frames)[None])[0]))
        return out[0], out[1]

    def _reset_history(self, info: dict[str, Any]) -> None:
        self._hist_body = [np.asarray(info["disc_obs_body"], dtype=np.float32)]
        self._hist_hand = [np.asarray(info["disc_obs_hand"], dtype=np.float32)]

    # ------------------------------------------------------------------ status
    def _object_z(self) -> float:
        return float(self._base.data.joint("object_root").qpos[2])

    def object_rise(self) -> float:
        """Height (m) of the object's centre above where the episode started it."""
        return self._object_z() - float(self._episode["object_z0"])

    def _count_held_frame(self) -> None:
        """Advance the hold count by the current simulation frame.

        NOTE: called on every simulation frame (the reset state and each of the
        ``llc_steps`` frames of a decision), so the hold time is measured in frames at the
        render rate, as :func:`~hoi_envs.metrics.grasp.held_grasp_success` measures it on a
        recorded track.
        """
        ep = self._episode
        touching = bool(np.any(self._base.hand_object_contacts()))
        supported = self._base.object_supported()
        held = held_off_table(self._object_z(), ep["object_z0"], touching, supported)
        ep["held_frames"] = ep["held_frames"] + 1 if held else 0
        ep["grasp_success"] = ep["grasp_success"] or ep["held_frames"] >= self._hold

    def _grasp_status(self, obs: np.ndarray) -> dict[str, Any]:
        ep = self._episode
        s = self.structure
        at_ref = stage1_grasp(obs_block(obs, s, "goal_position"),
                              obs_block(obs, s, "target_contacts"),
                              obs_block(obs, s, "achieved_contacts"))  # fmt: skip
        ep["grasp_reached"] = ep["grasp_reached"] or at_ref
        return {"stage1_grasp": at_ref, "grasp_reached": ep["grasp_reached"],
                "held_frames": ep["held_frames"], "grasp_success": ep["grasp_success"]}  # fmt: skip

    # ------------------------------------------------------------------ gym API
    @property
    def stage(self) -> int:
        """Training stage of the env (1: object fixed to the table, 2: free); applies at reset."""
        return int(self._base.stage)

    def set_stage(self, stage: int) -> None:
        """Switch the training stage from the next reset on."""
        if stage not in (1, 2):
            raise ValueError(f"stage must be 1 (object fixed) or 2 (free), got {stage!r}")
        self._base.stage = int(stage)

    def reset(self, *, seed: int | None = None, options: dict[str, Any] | None = None):
        """Reset the env; the info carries the grasp status of the first state."""
        obs, info = self.env.reset(seed=seed, options=options)
        if self.config.wrist_target:
            self._target = self.wrist_pose()
        if self.substep_hook is not None:
            self.substep_hook(info)
        self._reset_history(info)
        if self.config.finger_blend:  # the episode's reference is fixed until the next reset
            self._blend_target = self.finger_blend_target()
            self._preshape = self._preshape_target()
        if self.config.residual_mode == "hold":
            self._start_held_targets()
        self._blend_w = 1.0 if getattr(self._base, "grasped_start", False) else 0.0
        obs = self._with_controller(obs)
        self._obs = obs
        self._episode = {"object_z0": self._object_z(), "held_frames": 0,
                         "grasp_reached": False, "grasp_success": False}  # fmt: skip
        self._count_held_frame()
        return obs, {**info, **self._grasp_status(obs)}

    def step(self, action: np.ndarray):
        """Decode ``action`` and run ``llc_steps`` env steps (class docstring)."""
        if self._obs is None:
            raise RuntimeError("call reset() before step()")
        a = np.asarray(action, dtype=np.float64)
        if a.shape != self.action_space.shape or not np.all(np.isfinite(a)):
            raise ValueError(f"action must be a finite array of shape {self.action_space.shape}, "
                             f"got shape {a.shape}")  # fmt: skip
        cfg = self.config
        task = style_b = style_h = 0.0
        terms: dict[str, float] = {}
        n = 0
        terminated = truncated = False
        info: dict[str, Any] = {}
        obs = self._obs
        latent = cfg.action_mode == "latent"
        parts = self._action_parts(a) if latent else None
        if latent and cfg.finger_blend:
            parts = self._ramp_blend(parts)
        if latent and cfg.wrist_target:
            parts = (*parts[:4], self._steer_to_target(parts[4]))
        if latent and cfg.residual_mode == "hold":
            self._move_held_targets(parts[2], parts[4])
        joint = None if latent else np.clip(a, -1.0, 1.0)
        for _ in range(cfg.llc_steps):
            low = self._decode_parts(obs, parts) if latent else joint
            obs, r, terminated, truncated, info = self.env.step(low)
            self._count_held_frame()
            sb, sh = self._style(info)
            if self.substep_hook is not None:
                self.substep_hook(info)
            task, style_b, style_h, n = task + float(r), style_b + sb, style_h + sh, n + 1
            for key, value in info.items():
                if key.startswith("reward_"):
                    terms[key] = terms.get(key, 0.0) + float(value)
            if terminated or truncated:
                break
        obs = self._with_controller(obs)
        self._obs = obs
        task, style_b, style_h = task / n, style_b / n, style_h / n
        style = cfg.style_body_weight * style_b + cfg.style_hand_weight * style_h
        reward = cfg.task_weight * task + cfg.style_weight * style
        out = {**info, **{k: v / n for k, v in terms.items()}}
        out.update(reward_task=task, reward_style=style, reward_style_body=style_b,
                   reward_style_hand=style_h, llc_steps_done=n)  # fmt: skip
        out.update(self._grasp_status(obs))
        return obs, float(reward), bool(terminated), bool(truncated), out
