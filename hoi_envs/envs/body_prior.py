"""``BodyPrior-v0``: the full body (fingers held) for the goal-conditioned body prior.

The manual is the class docstring: ``help(gym.make("hoi_envs:BodyPrior-v0").unwrapped)``.
"""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass
from typing import Any

import mujoco
import numpy as np
from gymnasium import spaces

from hoi_envs.envs.base import (
    DEFAULT_PD_REFERENCE,
    FALL_HEAD_HEIGHT,
    FALL_PELVIS_HEIGHT,
    POLICY_HZ,
    STANDING_POSE,
    HumanoidEnv,
    humanoid_fallen,
)
from hoi_envs.envs.external_drive import (
    EXTERNAL_JOINTS,
    GRAVITY,
    SPINE_AXES,
    ExternalDrive,
    ScriptedPoses,
    track_targets,
)
from hoi_envs.envs.frame import StateFrame
from hoi_envs.envs.prior_steps import BodyPriorPlan
from hoi_envs.task.features import (
    BODY_DISC_FEATURES_SIZE,
    BODY_FEATURES_SIZE,
    BODY_FEATURES_STRUCTURE,
)
from hoi_envs.task.features.fused import heading_frame
from hoi_envs.task.rewards import (
    BODY_PRIOR_REWARD_KEYS,
    BodyPriorRewardConfig,
)
from hoi_envs.task.step_reward import body_prior_step_reward
from hoi_envs.util.options import dataclass_option
from hoi_envs.util.rendering import DEFAULT_RENDER_SIZE
from smplx_assets.contact import DEFAULT_CONTACT_MODEL
from smplx_assets.scene import SceneConfig

TARGET_ROOT_RANGE: tuple[float, float] = (0.0, 1.5)
"""Distance (m) of the root target from the root at sampling (ours: table approach scale)."""
TARGET_WRIST_BOX: tuple[tuple[float, float], tuple[float, float], tuple[float, float]] = (
    (-0.55, 0.15),  # lateral (heading x = the body's left), right hand side mostly
    (-0.75, -0.15),  # forward is -y in the heading frame (the humanoid faces -y)
    (0.6, 1.45),  # height above the ground
)
"""Box (heading frame, relative to the root on the ground) the wrist target is drawn from."""
TARGET_PERIOD_S: tuple[float, float] = (2.0, 4.0)
"""Targets are resampled after a random time in this range (s)."""
DEFAULT_RESET_NOISE: float = 0.05
"""Uniform noise (rad) on the starting hinge angles (ours)."""


def sample_targets(
    rng: np.random.Generator, root: np.ndarray, rot_xx: float, rot_yx: float
) -> tuple[np.ndarray, int]:
    """New root and wrist targets around a root, and the steps until the next sampling.

    The root target lies ``TARGET_ROOT_RANGE`` m from the root in a uniform direction at the
    root's height; the wrist target in ``TARGET_WRIST_BOX`` of the root's heading frame; the
    steps are uniform in ``TARGET_PERIOD_S`` at ``POLICY_HZ``. Draws from ``rng`` in a fixed
    order (distance, angle, the wrist box's x, y, z, the steps).

    Args:
        rng: The generator to draw from.
        root: ``(3,)`` world position of the root.
        rot_xx: ``R[0, 0]`` of the root's rotation.
        rot_yx: ``R[1, 0]`` of the root's rotation (with ``rot_xx`` its heading).

    Returns:
        ``((2, 3) targets (world), steps)``.
    """
    heading = heading_frame(float(rot_xx), float(rot_yx))  # == heading_matrix, bitwise
    dist = rng.uniform(*TARGET_ROOT_RANGE)
    ang = rng.uniform(-np.pi, np.pi)
    root_target = np.array([root[0] + dist * np.cos(ang), root[1] + dist * np.sin(ang),
                            root[2]])  # fmt: skip
    local = np.array([rng.uniform(*TARGET_WRIST_BOX[0]), rng.uniform(*TARGET_WRIST_BOX[1]), 0])
    wrist = heading @ local + np.array([root[0], root[1], 0.0])
    wrist[2] = rng.uniform(*TARGET_WRIST_BOX[2])
    lo, hi = TARGET_PERIOD_S
    steps = int(rng.integers(int(lo * POLICY_HZ), int(hi * POLICY_HZ) + 1))
    return np.array((root_target, wrist)), steps


__all__ = [
    "FALL_HEAD_HEIGHT",
    "FALL_PELVIS_HEIGHT",
    "STANDING_POSE",
    "BodyPriorEnv",
    "BodyPriorSnapshot",
    "ExternalDrive",
    "sample_targets",
]


@dataclass(slots=True)
class BodyPriorSnapshot:
    """What one step of ``BodyPrior-v0`` reads from the post-step state, computed once."""

    obs: np.ndarray
    """``phi_b`` and the goal (325)."""
    disc_obs: np.ndarray
    """``phi_b^D`` (229)."""
    targets: np.ndarray
    """``(2, 3)`` the step's root and wrist targets (world)."""
    offsets: list[list[float]]
    """The targets minus the root and wrist positions (world), as the reward reads them."""
    wrist_linvel: list[float]
    """World linear velocity of the right wrist."""
    H: np.ndarray
    """The root's heading frame."""
    fallen: bool

    @property
    def goal(self) -> np.ndarray:
        """``(6,)`` the step's targets relative to the root / wrist, heading frame."""
        return self.obs[BODY_FEATURES_SIZE:]


class BodyPriorEnv(HumanoidEnv):
    """The humanoid on a floor, conditioned on root and wrist targets.

    ## Description
    The humanoid on a floor, right wrist and fingers rigid (the ``body`` model variant, 57
    actuated hinges). The policy is conditioned on a target root position ``t_b`` and a target
    wrist position ``t_h`` (paper section 4.1), resampled during the episode; the task reward
    (appendix A.2) pulls towards them and the style/skill rewards come from the agents layer.

    ## Action space
    ``Box(-1, 1, (57,))``: residuals of the 57 body hinges; PD target = reference + half range
    x a, clipped to the joint limits. The reference is ``pd_reference``: ``"limits_centre"``
    (the paper's, section 3.1: the centre of the joint limits, a deep crouch) or
    ``"standing"`` (the standing pose, :data:`~hoi_envs.envs.base.STANDING_POSE`, so zero action
    holds the body upright under PD).

    ## Observation space
    ``phi_b`` (319, :func:`hoi_envs.task.features.body_features`) followed by the goal (6):

    | block | size | meaning |
    |---|---|---|
    | ``body_rot`` | 126 | 21 joints, 6D, heading frame |
    | ``body_angvel`` | 63 | |
    | ``body_pos`` | 63 | root-relative, heading frame |
    | ``body_linvel`` | 63 | |
    | ``root_height`` | 1 | |
    | ``root_linvel`` | 3 | heading frame |
    | ``goal_root`` | 3 | ``t_b - root`` in the heading frame |
    | ``goal_wrist`` | 3 | ``t_h - right wrist`` in the heading frame |

    ``info["disc_obs"]``: ``phi_b^D`` (229, :func:`hoi_envs.task.features.body_disc_features`);
    ``info["enc_cond"]``: the targets (6,) relative to the root in the heading frame, the body
    encoder's conditioning (``q_b(z | phi_b(s), phi_b(s'), t_b, t_h)``).

    ## Rewards
    ``reward = reward_root + reward_wrist + reward_wrist_velocity`` (keys
    :data:`~hoi_envs.task.rewards.BODY_PRIOR_REWARD_KEYS`) with
    ``reward_root = alpha_b exp(-|t_b - root|_xy^2 / beta_b)``,
    ``reward_wrist = alpha_h exp(-|t_h - wrist|^2 / beta_h)``,
    ``reward_wrist_velocity = -w |wrist velocity|^2``; beta_b = 0.2, beta_h = 0.005,
    alpha_b = 2.0, alpha_h = 3.0 (paper A.2), w = 0.05 (ours) — see
    :func:`hoi_envs.task.rewards.body_prior_task_reward`.

    ## Starting state
    A pose from ``init_qpos`` (reference state initialisation): ``"library"`` draws a random
    frame of the default body clips (:mod:`hoi_envs.motion`) with its velocity, an array gives
    the poses, ``None`` is the standing pose with the arms lowered; uniform noise ``reset_noise`` on
    the hinges. Targets: root target at ``TARGET_ROOT_RANGE`` m in a random direction, wrist
    target in front of the body in ``TARGET_WRIST_BOX`` (heading frame) — resampled every
    ``TARGET_PERIOD_S`` s (random within the range). Resampling happens after the step's reward
    and infos: ``reward``, ``info["root_target"]``, ``info["wrist_target"]`` and
    ``info["enc_cond"]`` use the targets the step's action pursued, the observation's goal
    blocks already show the new ones.

    ## External drive (option)
    ``external_drive`` (:class:`~hoi_envs.envs.external_drive.ExternalDrive` or a mapping of its
    fields; ours) drives the trunk and the right arm from outside in a share of the episodes, as
    the hand-object policy's wrist twist does: drawn at each reset with probability ``share``,
    the PD targets of the hinges of :data:`~hoi_envs.envs.external_drive.EXTERNAL_JOINTS`
    (spine1-3, right collar, shoulder, elbow: 18 hinges, :attr:`external_actuators`; the right
    wrist is rigid in this model) start at the episode's starting angles and follow a scripted
    sequence of poses (:class:`~hoi_envs.envs.external_drive.ScriptedPoses`: minimum-jerk moves
    of ``move_s`` s to uniform draws from the commandable ranges shrunk towards the standing
    pose by ``amplitude``, the spine's by ``spine_amplitude`` or per axis by
    ``spine_axis_amplitude``, each held ``hold_s`` s; a ``reach_share`` of the poses drawn
    around ``reach_pose`` instead, shrunk towards it by ``reach_spread``); the
    policy's actions for those hinges are ignored. With ``mode="wrist_target"`` the driven
    hinges instead reach for the episode's wrist target in closed loop each step
    (:func:`~hoi_envs.envs.external_drive.track_targets`: a damped least-squares step of the
    right wrist, the spine weighted ``track_spine_weight`` against the arm's 1, plus the PD
    error that holds the hinges against gravity), so the trunk leans with the reach as the body
    sways, as under the hand-object policy's wrist twist. A driven episode also draws a load in
    ``load_kg`` whose weight pulls the right hand down. :attr:`external_driven`,
    :attr:`external_targets` and :attr:`external_load_kg` tell the current episode's.
    Observation, ``disc_obs``, ``enc_cond`` and rewards are unchanged: the driven joints' state
    is already in ``phi_b`` (their rotations, positions and velocities), and the discriminator
    and encoder see the driven motion as any other (a driven trunk that looks unnatural costs
    style reward the legs cannot earn back; the policy still learns what keeps the body up under
    it). With ``share == 0`` (the default) the env draws no extra random numbers: episodes are
    bitwise those without the option.

    ## Episode end
    Terminates when the humanoid falls: the pelvis below ``FALL_PELVIS_HEIGHT`` or the head
    below ``FALL_HEAD_HEIGHT`` (fractions of the body height; a fallen or kneeling body
    crosses both, swaying does not), or on physics divergence. Time limit from the
    registration: 300 steps (10 s).

    ## Arguments
    | argument | default |
    |---|---|
    | ``init_qpos`` | ``None`` (standing), ``"library"`` or ``(N, nq)`` |
    | ``reset_noise`` | 0.05 rad |
    | ``reward_config`` | :class:`hoi_envs.task.rewards.BodyPriorRewardConfig` or its fields |
    | ``pd_reference`` | ``"limits_centre"`` (paper) or ``"standing"`` |
    | ``external_drive`` | ``None`` (off); :class:`ExternalDrive` or its fields (below) |
    | ``render_mode``, ``width``, ``height`` | None, 640, 480 |
    | ``contact_model`` | ``DEFAULT_CONTACT_MODEL`` (:mod:`smplx_assets.contact`) |

    ``external_drive`` fields (:class:`~hoi_envs.envs.external_drive.ExternalDrive`):

    | field | default | meaning |
    |---|---|---|
    | ``share`` | 0.0 | share of episodes driven (0: off) |
    | ``mode`` | ``"poses"`` | ``"poses"`` (scripted) or ``"wrist_target"`` (closed-loop reach) |
    | ``amplitude`` | 0.5 | right-arm poses: fraction of the way to a uniform range draw |
    | ``spine_amplitude`` | 0.2 | the same for the spine |
    | ``spine_axis_amplitude`` | None | the spine's per axis (x bend, y side bend, z twist) |
    | ``reach_share`` | 0.0 | share of the poses drawn around ``reach_pose`` (0: none) |
    | ``reach_pose`` | () | hinge name -> angle (rad) of the reach pose, e.g. a table reach |
    | ``reach_spread`` | 0.5 | reach poses: fraction of the way to a uniform range draw |
    | ``move_s`` | (0.5, 2.0) | range of a move's duration (s) |
    | ``hold_s`` | (0.0, 1.0) | range of a hold's duration (s) |
    | ``load_kg`` | (0.0, 0.0) | range of the load in the right hand per driven episode (kg) |
    | ``track_gain`` | 0.3 | reach: share of the wrist's error asked for per step |
    | ``track_spine_weight`` | 0.1 | reach: the spine hinges' weight (arm 1) |
    | ``track_damping`` | 0.05 | reach: least-squares damping (m) |
    | ``track_max_step`` | 0.2 | reach: largest target change per hinge and step (rad) |
    | ``report_actions`` | False | reach: ``info["drive_action"]`` every step (teacher labels) |

    See also :mod:`hoi_envs.envs.base` (PD control, contact forces, divergence).

    ``contact_model`` names the contact settings (cones, no-slip pass, hand and object contact
    parameters); ``"legacy"`` replays checkpoints trained before they were chosen by
    measurement.

    ## Version history
    * v0: initial version.
    * v0, revised before the priors were retrained (same id): ``pd_reference`` option;
      targets resampled after the step's reward (the step that ends a target window is
      rewarded against that window's targets); divergence on the velocity norm.
    * v0, ``external_drive`` option (same id; off by default, episodes unchanged): the trunk
      and right arm driven from outside in a share of the episodes, with a load in the hand;
      later per-axis spine amplitudes and reach-pose draws (defaults leave episodes unchanged),
      then ``mode="wrist_target"``, a closed-loop reach for the wrist target.
    """

    variant = "body"
    reward_keys = BODY_PRIOR_REWARD_KEYS

    def __init__(
        self,
        init_qpos: np.ndarray | str | None = None,
        reset_noise: float = DEFAULT_RESET_NOISE,
        reward_config: BodyPriorRewardConfig | Mapping[str, Any] | None = None,
        pd_reference: str = DEFAULT_PD_REFERENCE,
        external_drive: ExternalDrive | Mapping[str, Any] | None = None,
        render_mode: str | None = None,
        width: int = DEFAULT_RENDER_SIZE[0],
        height: int = DEFAULT_RENDER_SIZE[1],
        contact_model: str = DEFAULT_CONTACT_MODEL,
    ) -> None:
        super().__init__(
            scene=SceneConfig(variant="body", contact=contact_model),
            pd_reference=pd_reference,
            render_mode=render_mode,
            width=width,
            height=height,
            init_qpos=init_qpos,
            reset_noise=reset_noise,
            reward_config=reward_config,
            external_drive=external_drive,
        )
        self.init_qvel_bank: np.ndarray | None = None
        if isinstance(init_qpos, str):
            if init_qpos != "library":
                raise ValueError(
                    f"init_qpos must be an array, None or 'library', got {init_qpos!r}"
                )
            from hoi_envs.motion.states import reference_states

            self.init_qpos_bank, self.init_qvel_bank = reference_states(self.model, "body")
        elif init_qpos is not None:
            self.init_qpos_bank = self._validate_init_qpos(init_qpos)
        else:
            self.init_qpos_bank = self.standing_qpos()[None]
        if reset_noise < 0:
            raise ValueError(f"reset_noise must be >= 0, got {reset_noise}")
        self.reset_noise = float(reset_noise)
        self.reward_config = dataclass_option(BodyPriorRewardConfig, reward_config, "reward_config")
        self.observation_structure = {**BODY_FEATURES_STRUCTURE, "goal_root": 3, "goal_wrist": 3}
        n = sum(self.observation_structure.values())
        self.observation_space = spaces.Box(-np.inf, np.inf, shape=(n,), dtype=np.float64)
        self.disc_obs_dim = BODY_DISC_FEATURES_SIZE
        self._wrist = self.joint_names.index("right_wrist")
        self._set_targets(np.zeros((2, 3)))
        self._steps_to_resample = 0
        self._frame = StateFrame(self.data, BodyPriorPlan.FIELDS)
        self._step_plan = self.step_plan(self._frame)
        self._init_external_drive(external_drive)

    def step_plan(self, frame: StateFrame) -> BodyPriorPlan:
        """The step's features on ``frame`` (a frame of this model's data; batchable)."""
        return BodyPriorPlan(frame, self._body_ids, self._root_com, self._wrist, self._head_id)

    # ------------------------------------------------------------------ external drive
    def _init_external_drive(self, value: ExternalDrive | Mapping[str, Any] | None) -> None:
        self.external_drive = dataclass_option(ExternalDrive, value, "external_drive")
        """The external-drive settings (share 0: off)."""
        drive = self.external_drive
        ext = np.flatnonzero([n[:-2] in EXTERNAL_JOINTS for n in self.actuator_names])
        self._external_act = ext
        names = [self.actuator_names[i] for i in ext]
        spine_axes = dict(zip(SPINE_AXES, drive.spine_amplitudes(), strict=True))
        amplitude = np.array([spine_axes[n[-1]] if n.startswith("spine") else drive.amplitude
                              for n in names])  # fmt: skip
        lo, hi = self._ctrl_lo[ext], self._ctrl_hi[ext]
        reach = None
        if drive.reach_pose:
            reach = np.full(len(ext), np.nan)
            for name, angle in drive.reach_pose:
                if name not in names:
                    raise ValueError(f"external_drive reach_pose names {name!r}, not a driven "
                                     f"hinge of this model; driven: {names}")  # fmt: skip
                k = names.index(name)
                if not lo[k] <= angle <= hi[k]:
                    raise ValueError(f"external_drive reach_pose[{name!r}] = {angle} lies "
                                     f"outside its commandable range [{lo[k]:.3f}, "
                                     f"{hi[k]:.3f}] rad")  # fmt: skip
                reach[k] = angle
        self._script = ScriptedPoses(lo, hi, self.standing_hinges[ext], amplitude, drive,
                                     1.0 / POLICY_HZ, reach)  # fmt: skip
        self._hand_body = int(self.model.body("right_wrist").id)
        self._external_driven = False
        self._external_load = 0.0
        # The closed-loop reach ("wrist_target" mode): the hinges' dofs, weights and gains.
        m = self.model
        self._tracking = drive.mode == "wrist_target"
        self._track_dofs = m.jnt_dofadr[m.actuator_trnid[ext, 0]]
        self._track_qpos = self._act_qpos[ext]
        self._track_weights = np.array([drive.track_spine_weight if n.startswith("spine")
                                        else 1.0 for n in names])  # fmt: skip
        self._track_kp = m.actuator_gainprm[ext, 0].copy()  # position actuators: kp
        self._track_jac = np.zeros((3, m.nv))
        self._track_target: np.ndarray | None = None

    @property
    def external_actuators(self) -> np.ndarray:
        """Actuator indices of the hinges the external drive moves (a copy)."""
        return self._external_act.copy()

    @property
    def external_driven(self) -> bool:
        """Whether the current episode's trunk and right arm follow the script."""
        return self._external_driven

    @property
    def external_targets(self) -> np.ndarray | None:
        """The driven hinges' PD targets for the next step (a copy), None when not driven."""
        if not self._external_driven:
            return None
        if self._tracking:
            return None if self._track_target is None else self._track_target.copy()
        return self._script.target.copy()

    def driven_action(self, action: np.ndarray) -> np.ndarray | None:
        """``action`` with the driven hinges' rows replaced by the actions of the drive's targets.

        The rows are ``(target - reference) / half range`` of the PD targets the drive sets for
        the current state, clipped to [-1, 1] (a target the residual cannot command is clipped
        as the env would clip it): stepping the result in an undriven episode commands what the
        drive commands, so a policy can be fitted to the drive. None when the episode is not
        driven, except in ``wrist_target`` mode, whose targets are a function of the state
        alone: there every episode gets them (what the reach would command from here; labels
        for the states a fitted policy visits itself). The reach's targets are computed here as
        :meth:`step` computes them.
        """
        if not (self._external_driven or self._tracking):
            return None
        ext = self._external_act
        targets = self._track() if self._tracking else self._script.target
        out = np.array(action, dtype=np.float64)
        out[ext] = np.clip((targets - self._pd_offset[ext]) / self._pd_scale[ext], -1.0, 1.0)
        return out

    @property
    def external_script(self) -> ScriptedPoses:
        """The scripted poses of the driven hinges (``mode="poses"``; its draws and targets)."""
        return self._script

    @property
    def external_load_kg(self) -> float:
        """The load (kg) pulling the right hand down this episode (0 when none)."""
        return self._external_load

    def _reset_external_drive(self, start: np.ndarray) -> None:
        """Draw whether this episode is driven (no draws at share 0) and start its script."""
        drive = self.external_drive
        self._external_driven = False
        self._external_load = 0.0
        if drive.share == 0.0:
            return
        rng = self.np_random
        self._external_driven = bool(rng.random() < drive.share)
        self._track_target = None
        if self._external_driven:
            if not self._tracking:
                self._script.reset(start[self._external_act], rng)
            lo, hi = drive.load_kg
            self._external_load = float(rng.uniform(lo, hi)) if hi > 0 else 0.0
        # NOTE: mj_resetData clears xfrc_applied before every reset; the load stays all episode.
        self.data.xfrc_applied[self._hand_body, 2] = -GRAVITY * self._external_load

    def _pd_targets_into(
        self, a: np.ndarray, out: np.ndarray, qpos: np.ndarray | None = None
    ) -> np.ndarray:
        """The base PD targets, the driven hinges' replaced by the drive's in a driven episode."""
        out = super()._pd_targets_into(a, out, qpos)
        if self._external_driven:
            out[self._external_act] = self._track() if self._tracking else self._script.target
        return out

    def _track(self) -> np.ndarray:
        """The closed-loop reach's PD targets of the driven hinges for the current state."""
        m, d, drive = self.model, self.data, self.external_drive
        mujoco.mj_jacBody(m, d, self._track_jac, None, self._hand_body)
        dofs = self._track_dofs
        ext = self._external_act
        self._track_target = track_targets(
            d.qpos[self._track_qpos], self._track_jac[:, dofs],
            self._targets[1] - d.xpos[self._hand_body], self._track_weights,
            d.qfrc_bias[dofs] / self._track_kp, self._ctrl_lo[ext], self._ctrl_hi[ext],
            drive.track_gain, drive.track_damping, drive.track_max_step,
        )  # fmt: skip
        return self._track_target

    def drive_labels(self) -> np.ndarray:
        """``(nu,)`` the actions the closed-loop reach commands from the current state.

        The driven hinges' rows are :meth:`driven_action`'s, the others NaN (the reach does not
        command them). They use the targets the next action pursues (after a resampling).
        ``info["drive_action"]`` with ``external_drive.report_actions``.

        Raises:
            ValueError: The drive's mode is not ``"wrist_target"``.
        """
        if not self._tracking:
            raise ValueError(f"drive_labels needs external_drive mode 'wrist_target', got "
                             f"{self.external_drive.mode!r}")  # fmt: skip
        out = self.driven_action(np.full(self.model.nu, np.nan))
        assert out is not None
        return out

    def step(self, action):
        """:meth:`HumanoidEnv.step`; with ``report_actions`` the info adds ``drive_action``."""
        obs, reward, terminated, truncated, info = super().step(action)
        if self.external_drive.report_actions:
            # A diverged state has no reach to label (the episode ends here).
            nan = np.full(self.model.nu, np.nan)
            info["drive_action"] = nan if info["sim_unstable"] else self.drive_labels()
        return obs, reward, terminated, truncated, info

    def _get_reset_info(self) -> dict[str, Any]:
        info = super()._get_reset_info()
        if self.external_drive.report_actions:
            info["drive_action"] = self.drive_labels()
        return info

    # ------------------------------------------------------------------ targets
    def _sample_targets(self) -> None:
        root = self.data.xpos[self._body_ids[0]]
        r = self.data.xmat[self._body_ids[0]]
        targets, self._steps_to_resample = sample_targets(self.np_random, root, r[0], r[3])
        self._set_targets(targets)

    @property
    def root_target(self) -> np.ndarray:
        """The current root target ``t_b`` (world, read-only)."""
        return self._targets[0]

    @property
    def wrist_target(self) -> np.ndarray:
        """The current wrist target ``t_h`` (world, read-only)."""
        return self._targets[1]

    @property
    def steps_to_resample(self) -> int:
        """Steps until the targets are resampled (counted down after each step's reward)."""
        return self._steps_to_resample

    def set_targets(self, root_target: np.ndarray, wrist_target: np.ndarray) -> None:
        """Replace the current root and wrist targets (world, ``(3,)`` each).

        They hold until the next resampling (every ``TARGET_PERIOD_S``) or reset; the next
        step's observation, reward and infos use them.

        Raises:
            ValueError: A target is not a finite 3-vector.
        """
        targets = np.array((root_target, wrist_target), dtype=np.float64)
        if targets.shape != (2, 3) or not np.all(np.isfinite(targets)):
            raise ValueError(f"root_target and wrist_target must be finite 3-vectors, got "
                             f"{root_target!r} and {wrist_target!r}")  # fmt: skip
        self._set_targets(targets)

    def _set_targets(self, targets: np.ndarray) -> None:
        # NOTE: a new array per sampling (never written in place): a step's snapshot keeps
        # the targets its reward and infos use.
        targets.setflags(write=False)
        self._targets = targets

    # ------------------------------------------------------------------ hooks
    def _reset_task(self) -> None:
        i = self.np_random.integers(len(self.init_qpos_bank))
        q = self.init_qpos_bank[i].copy()
        noise = self.np_random.uniform(-self.reset_noise, self.reset_noise, self.model.nu)
        q[self._act_qpos] = self._clip_ctrl(q[self._act_qpos] + noise)
        # Reference state initialisation: start at the frame and move with its velocity; the
        # root's horizontal position is reset to the origin (targets are drawn around it).
        q[:2] = 0.0
        self.data.qpos[:] = q
        self.data.qvel[:] = 0.0 if self.init_qvel_bank is None else self.init_qvel_bank[i]
        mujoco.mj_kinematics(self.model, self.data)
        self._sample_targets()
        self._reset_external_drive(q[self._act_qpos])

    def _snapshot(self) -> BodyPriorSnapshot:
        src = self._frame.array()
        f = self._step_plan.features(src, self._targets)
        fallen = humanoid_fallen(f.root_height, f.head_z, self._height)
        return BodyPriorSnapshot(f.obs, f.disc_obs, self._targets, f.offsets.tolist(),
                                 f.wrist_linvel.tolist(), f.H, fallen)  # fmt: skip

    def _observation_of(self, snap: BodyPriorSnapshot) -> np.ndarray:
        if snap.targets is self._targets:
            return snap.obs
        obs = snap.obs.copy()  # resampled after the reward: the goal of the new targets
        obs[BODY_FEATURES_SIZE:] = self._step_plan.goal(self._frame.array(), self._targets, snap.H)
        return obs

    def _reward(self, snap: BodyPriorSnapshot) -> tuple[float, dict[str, float]]:
        root, wrist = snap.offsets
        return body_prior_step_reward(root, wrist, snap.wrist_linvel, self.reward_config)

    def _terminated(self, snap: BodyPriorSnapshot) -> bool:
        return snap.fallen

    def _step_info(self, snap: BodyPriorSnapshot) -> dict[str, Any]:
        t = snap.targets.copy()
        return {"enc_cond": snap.goal.copy(), "root_target": t[0], "wrist_target": t[1]}

    def _after_reward(self, snap: BodyPriorSnapshot) -> None:
        # NOTE: after the reward, so the step that ends a window is rewarded against the
        # targets its action pursued; the observation then shows the new targets.
        self._steps_to_resample -= 1
        if self._steps_to_resample <= 0:
            self._sample_targets()
        if self._external_driven and not self._tracking:
            self._script.advance(self.np_random)
