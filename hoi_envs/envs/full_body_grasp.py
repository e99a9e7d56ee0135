"""``FullBodyGrasp-v0``: approach, grasp and carry an object along a target trajectory.

The manual is the class docstring: ``help(gym.make("hoi_envs:FullBodyGrasp-v0").unwrapped)``.
"""

from __future__ import annotations

import hashlib
import math
import os
import warnings
from collections.abc import Mapping
from dataclasses import dataclass
from typing import Any

import mujoco
import numpy as np
from gymnasium import spaces

from hoi_envs.envs.base import DEFAULT_PD_REFERENCE, POLICY_HZ, HumanoidEnv, humanoid_fallen
from hoi_envs.envs.frame import FrameProduct, StateFrame
from hoi_envs.envs.grasped_start import (
    GRASPED_MAX_TILT,
    GRASPED_MIN_CONTACTS,
    lowest_point,
    object_pose_in_hand,
    tilt,
)
from hoi_envs.envs.reach_start import (
    PRE_GRASP_RETREAT,
    ReachStart,
    bodies_penetrate,
    minimise_over_yaw,
)
from hoi_envs.envs.step_features import BodyRows, HandRows, joint_batches
from hoi_envs.grasp.cache import load_grasps
from hoi_envs.grasp.grips import grip_for
from hoi_envs.grasp.hand_sim import hand_grips
from hoi_envs.grasp.reference import GraspReference, load_references
from hoi_envs.metrics.grasp import SUPPORT_TOLERANCE
from hoi_envs.task.features import (
    BODY_DISC_FEATURES_SIZE,
    BODY_FEATURES_SIZE,
    CONTACT_BODIES,
    CONTACT_HAND_INDICES,
    CONTACT_TABLE_INDEX,
    HAND_DISC_FEATURES_SIZE,
    HAND_FEATURES_SIZE,
    HAND_FINGER_PARENTS,
    HAND_JOINT_INDICES,
    HOI_FEATURES_SIZE,
    HOI_FEATURES_STRUCTURE,
    N_BODY_JOINTS,
    N_CONTACT_BODIES,
    N_FINGERTIPS,
    N_HAND_JOINTS,
    N_HUMANOID_JOINTS,
    reference_in_world,
)
from hoi_envs.task.features.fused import heading_frame, rotation_angles
from hoi_envs.task.phase import phase_value
from hoi_envs.task.rewards import HOI_REWARD_KEYS, HOIRewardConfig
from hoi_envs.task.step_reward import hoi_step_reward
from hoi_envs.task.trajectories import TARGET_NOISE_M, Trajectory, add_noise, procedural_trajectory
from hoi_envs.util.options import dataclass_option
from hoi_envs.util.rendering import DEFAULT_RENDER_SIZE
from hoi_envs.util.rotations import axis_angle_to_matrix, matrix_to_quat, rot_z
from smplx_assets.contact import DEFAULT_CONTACT_MODEL
from smplx_assets.humanoid.body import neutral_body
from smplx_assets.humanoid.skeleton import HAND_JOINTS, HUMANOID_JOINTS, HUMANOID_PARENTS
from smplx_assets.objects.library import load_object
from smplx_assets.scene import TABLE_HALF_SIZE, TABLE_HEIGHT, SceneConfig

DEFAULT_OBJECT: str = "mug_procedural"
"""The default object: the procedural mug (its synthesised references hold above the table
on every MuJoCo release tried; the scanned ``mug``'s do not on all)."""
INIT_DISTANCE_RANGE: tuple[float, float] = (0.6, 1.5)
"""Root-to-object horizontal distance (m) at a standing start (ours)."""
OBJECT_POS_NOISE: float = 0.05
"""Uniform noise (m) on the object's x, y at reset; the table moves with it (paper 5.1)."""
OBJECT_YAW_NOISE: float = np.pi
"""Uniform noise (rad) on the object's yaw at reset with ``object_yaw="uniform"`` (any
turn; the reference rotates with the object because it lives in the object frame)."""
OBJECT_YAWS: tuple[str, ...] = ("reach", "uniform")
"""How the object is turned at reset (``object_yaw``): ``reach``, to the episode's
reference's reach yaw plus :data:`REACH_YAW_NOISE`; ``uniform``, by up to
:data:`OBJECT_YAW_NOISE` from its library pose (the reference's approach then comes from
any side, also the table's far side)."""
REACH_YAW_NOISE: float = np.pi / 6
"""Uniform noise (rad) on the object's yaw around the reference's reach yaw at reset
(``object_yaw="reach"``; paper 5.1 adds yaw noise without giving its size). Ours: within
30 deg of the best yaw the reach IK's error stays near its minimum on the library objects
(at most 0.05 m at 69 of the 70 yaws 0, 15 and 30 deg either side of the best of the 14
references of box, cylinder, sphere and procedural mug, measured); beyond it rises to up to
7-13 cm per reference."""
REACH_FACING_DEFAULT: float = 0.0
"""Default of ``reach_facing``: the reach yaw by the reach error alone."""
REFERENCE_NOISE: float = 0.01
"""Uniform noise (m) on the reference joint positions (paper appendix C; its value was lost
from our copy of the paper: 1 cm is our choice)."""
OBJECT_EDGE_OFFSET: float = 0.15
"""Distance (m) from the table's near edge to the object at reset."""
OBJECT_TABLE_GAP: float = 1e-4
"""Gap (m) between the object's lowest point and the table top at reset."""
DROP_MARGIN: float = 0.10
"""The object counts as dropped this far (m) below the table top, or on the floor."""
GRASP_STANCE_DISTANCE: float = 0.375
"""Root-to-object horizontal distance (m) of the grasp stance: standing there, unturned
(no noise), is where the reach yaw (``object_yaw="reach"``) and the reach errors
(``reference_reach``) are measured. Ours: the cpu preset's mean start, where the right arm
reaches the table with the trunk bent a little; from farther the IK cannot reach at all and
its error no longer tells reachable turns from unreachable ones."""
ROOT_STANDOFF: tuple[float, float] = (0.35, 0.95)
"""Root target at the grasp: horizontal distance (m) from the wrist and height (m)."""
TRAJECTORY_STARTS: tuple[str, ...] = ("lifted", "reached")
"""When the trajectory's targets begin to advance (``trajectory_start``): ``lifted``, once
the object is held off its support (the manipulation phase; ours, the paper's reading of
"first reach a grasp, then consecutively reach the targets"), or ``reached``, as soon as the
wrist reaches the first target (12 cm of the grasp, even with the object on the table)."""
WRIST_HISTORY: int = 4
"""Wrist positions kept for the jerk (third backward difference)."""

N_REFERENCE_POINTS: int = N_HAND_JOINTS + N_FINGERTIPS
"""Reference points of ``r_x``: the 16 hand joints, then the 5 fingertips (21)."""
_NONROOT_PARENTS = np.array(HUMANOID_PARENTS[1:])
_REACH_YAW_MEMO: dict[bytes, tuple[float, float]] = {}
"""Reach yaw and error per (reference points, grasp stance, IK bounds, body geometry): an env
built again in the same process reuses the search (about 0.2 s per reference)."""


def reference_rotations_obj(ref: GraspReference) -> np.ndarray:
    """(16, 3, 3) hand joint rotations in the object frame from the reference's pose."""
    rots = np.zeros((len(HAND_JOINTS), 3, 3))
    rots[0] = ref.wrist_rot_obj
    local = axis_angle_to_matrix(ref.hand_pose_aa[1:])
    for k, joint in enumerate(HAND_JOINTS[1:], start=1):
        parent = HUMANOID_JOINTS[HUMANOID_PARENTS[HUMANOID_JOINTS.index(joint)]]
        rots[k] = rots[HAND_JOINTS.index(parent)] @ local[k - 1]
    return rots


def wrist_table_clearance(ref: GraspReference, object_min_z: float) -> float:
    """Height (m) of the reference's wrist over the table top with the object on the table.

    The object rests on the table with its lowest point ``object_min_z`` (object frame)
    ``OBJECT_TABLE_GAP`` above the top and is only turned about the vertical, so the
    wrist's height over the top is ``wrist_z - object_min_z + OBJECT_TABLE_GAP``.
    """
    return float(ref.joint_pos_obj[0, 2] - object_min_z + OBJECT_TABLE_GAP)


def facing_cost(approach_axis: np.ndarray, yaw: float) -> float:
    """How far the reference's approach direction, the object turned ``yaw``, faces away.

    ``(1 - a . f) / 2`` in [0, 1], ``a`` the approach axis (the reference wrist's ``y`` axis,
    pointing from the grasp to the pre-grasp; object frame) turned by ``yaw`` about z and ``f``
    the horizontal direction from the object to the humanoid at reset (world ``+y``: the
    humanoid faces ``-y`` with the object in front of it). 0 when the hand comes in from the
    humanoid's side, 1 from the table's far side, 0.5 from straight above.
    """
    c, s = np.cos(yaw), np.sin(yaw)
    a = np.asarray(approach_axis, dtype=np.float64)
    return float((1.0 - (s * a[0] + c * a[1])) / 2.0)


@dataclass(slots=True)
class GraspSnapshot:
    """What one step of ``FullBodyGrasp-v0`` reads from the post-step state, computed once."""

    obs: np.ndarray
    """The observation (749)."""
    disc_obs: np.ndarray
    """Body (229) and hand (159) discriminator features."""
    position_sq_sum: float
    """``sum_j |x_bar_j - x_j|^2`` over the 16 hand joints and 5 fingertips."""
    pose_angles: np.ndarray
    """``(16,)`` angles of ``A_j^T A_bar_j`` (current vs reference hand pose)."""
    forces: np.ndarray
    """``(39,)`` net contact force magnitudes (a view of the plan's workspace: valid during
    the step only)."""
    contacts: np.ndarray
    root_pos: list[float]
    wrist_pos: list[float]
    targets: np.ndarray
    """``(2, 3)`` the step's root and wrist targets."""
    object_linvel: list[float]
    phase: float
    n_success: int
    fallen: bool
    dropped: bool


class FullBodyGraspEnv(HumanoidEnv):
    """The full humanoid, a table and an object to grasp and carry.

    ## Description
    The full humanoid (105 actuated hinges), a floating table (mocap box) and one object (paper
    section 3, 4.2, appendix A.3/A.4). The episode has two phases: walk to the table and reach a
    stable grasp given by a hand pose reference Ψ
    (:class:`~hoi_envs.grasp.reference.GraspReference`), then move the object along a target
    trajectory ξ of root and wrist targets 1/15 s apart. A target counts as reached when the wrist
    is within 12 cm of it; then the next one becomes active. Two-stage option (paper 5.1):
    ``stage=1`` fixes the object to the table (weld ``object_fix``), ``stage=2`` leaves it free.

    ## Action space
    ``Box(-1, 1, (105,))``: body residuals around ``pd_reference`` (the centre of the joint
    limits or the standing pose, as in ``BodyPrior-v0``) and finger residuals around the
    current finger pose (see :mod:`hoi_envs.envs.base`). The hierarchical
    policy acts in the priors' latent spaces and reaches this env through the agents layer.

    ## Observation space
    ``observation_structure`` (749 in all):

    | block | size | meaning |
    |---|---|---|
    | ``object_pos/rot/linvel/angvel`` | 15 | root-relative object pose, velocity (6D) |
    | ``goal_position`` | 48 | g_x: reference minus current hand joint positions (root frame) |
    | ``goal_rotation`` | 96 | g_theta: 6D rotation difference per hand joint |
    | ``target_contacts``, ``achieved_contacts`` | 32 | g_c |
    | ``goal_trajectory`` | 6 | g_xi: next root target - root, next wrist target - wrist |
    | ``contact_forces`` | 39 | net contact force magnitudes (37 bodies, object, table) |
    | ``wrist_table_distance`` | 1 | signed wrist-table box distance |
    | ``phase`` | 1 | eta in {0, 0.2, ..., 1} (six-state heuristic, appendix A.3) |
    | ``body`` | 319 | phi_b (with ``goal_trajectory``: the body prior's input) |
    | ``hand`` | 192 | phi_h (hand prior features) |

    ``info["disc_obs"]``: body (229) and hand (159) discriminator features concatenated
    (``info["disc_obs_body"]``, ``info["disc_obs_hand"]`` separately) for the style reward.

    ## Rewards
    The task reward r_T of appendix A.4 (:func:`hoi_envs.task.rewards.hoi_task_reward`, paper
    constants beta_x = 0.01, beta_theta = 0.1, beta_b = beta_h = 0.01, alpha_b = 1.25,
    alpha_h = 3.0, alpha_s = 0.008): ``reward_position``, ``reward_orientation``,
    ``reward_contact_mask``, ``reward_contact_force``, ``reward_contact_table``,
    ``reward_trajectory_root``, ``reward_trajectory_wrist``, ``reward_trajectory_success``,
    ``reward_object_velocity``, ``reward_jerk`` (:data:`~hoi_envs.task.rewards.HOI_REWARD_KEYS`);
    they sum exactly to the reward:

    * ``reward_position = w_x exp(-(1/21) sum_j |x_bar_j - x_j|^2 / beta_x)`` over the 16 hand
      joints and 5 fingertips (reference from the object frame, :func:`reference_in_world`),
    * ``reward_orientation = w_theta exp(-(1/16) sum_j angle(A_j^T A_bar_j) / beta_theta)``
      (global wrist, parent-relative fingers),
    * ``reward_contact_mask = w_c (c_bar.c + c_bar.(c AND c_prev)) / c_bar.c_bar``,
    * ``reward_contact_force = w_c clip(sum_j c_bar_j f_j / (k m g), 0, 1)``,
    * ``reward_contact_table = w_c any(c) (1 - clip(f_table / (m g), 0, 1))``,
    * ``reward_trajectory_root = w_xi alpha_b exp(-|t_b^i - t_b|^2 / beta_b)``,
    * ``reward_trajectory_wrist = w_xi alpha_h exp(-|(t_h^i - t_b^i) - (t_h - t_b)|^2 / beta_h)``,
    * ``reward_trajectory_success = w_xi alpha_s N_success``,
    * ``reward_object_velocity = -w_reg w_obj_vel |v_o|^2``, ``reward_jerk = -w_reg w_jerk
      |jerk_h|^2``.
     The style
    reward w_S r_S is added by the agents layer.

    ## Starting state
    ``init="standing"``: standing (arms lowered) at a root-to-object distance drawn
    uniformly from ``init_distance`` (default ``INIT_DISTANCE_RANGE``) in front of the
    table; ``init="tpose"``: the T-pose (paper's evaluation); ``init="qpos"``: a row of
    ``init_qpos`` (e.g. approach-phase frames of a reference clip). With ``reach_start=p``
    (a training curriculum, ours; standing starts only) a share ``p`` of the episodes begins
    with the spine and right arm posed by IK so that the hand sits a few centimetres back from
    the episode's grasp reference (:mod:`hoi_envs.envs.reach_start`; a pose that misses or
    penetrates the object falls back to the plain start; ``reach_retreat=(lo, hi)`` draws
    the pre-grasp's distance back from the grasp uniformly, so that the approach is practised
    from along its way);
    ``reached_start`` tells which. With ``grasp_start=p`` (ours, for stage 2; standing
    starts only) a share ``p`` begins with the object in the right hand: at the grasp
    stance with the object at the reference's reach yaw (no noise), the arm posed by
    the reach IK at the reference, the fingers at its hinge angles, the object moved into
    the hand and the table moved to meet the object's lowest point
    (:mod:`hoi_envs.envs.grasped_start`; ``grasped_start`` tells which; a rejected pose falls
    back to the plain start). Training noise
    (``noise=True``): object position (and the table with it) and yaw, the reference joint
    positions and the trajectory targets (uniform).

    The object's yaw (``object_yaw``): with ``"reach"`` (default) the object is turned so
    that the episode's reference faces the humanoid's right arm -- the yaw, per reference,
    at which the reach IK (:meth:`~hoi_envs.envs.reach_start.ReachStart.reach_error`) brings
    wrist and knuckles closest to it from the grasp stance (``GRASP_STANCE_DISTANCE``;
    :attr:`reference_yaws`, found at construction by
    :func:`~hoi_envs.envs.reach_start.minimise_over_yaw`) -- plus up to
    ``REACH_YAW_NOISE``. With ``reach_facing=w`` (ours) the yaw minimises the reach error plus
    ``w`` times :func:`facing_cost`, so that among the turns the arm reaches about as well,
    the one whose approach comes from the humanoid's side wins: on the cylinder the reach
    error alone picked turns with the approach from the far or the left side (every scripted
    approach knocked it over), while turns with the approach facing the humanoid reach within
    6-8 mm as well (measured at 30 deg spacing, its 4 references). The paper places object
    and table by its GRAB reference, where a person did reach the grasp; our synthesised
    references come from any side, and with any turn (``"uniform"``: up to
    ``OBJECT_YAW_NOISE`` = pi) the approach came from the table's far side or turned the hand
    beyond the arm's joint limits in about a third of the episodes.

    References whose wrist would start below the table top (:func:`wrist_table_clearance`,
    with the reference noise to spare) are dropped; if none is left the constructor raises
    ``ValueError``. With ``reference_reach=r`` (ours; synthesised references come from any
    side of the object, and many turn the hand in ways the right arm's joint limits do not
    allow from the standing start) only the references whose wrist and knuckles the reach
    IK brings within a mean ``r`` of the reference from the grasp stance are kept
    (``reference_reach_errors``; the best one when none is, with a warning).

    ## Episode end
    Terminates when the object drops (below the table top by ``DROP_MARGIN`` or on the floor;
    unless ``terminate_on_drop=False``, when ``info["object_dropped"]`` only reports it)
    or the humanoid falls (pelvis / head height rule of ``BodyPrior-v0``), or on physics
    divergence. Time limit from the registration: 300 steps (10 s). With the task reward's
    terms mostly positive, ending the episode at a drop makes touching a free object a risk
    that keeping the hand off it avoids (measured: a stage-2 policy learned to do so);
    ``terminate_on_drop=False`` (ours, for training) lets a drop cost what follows it
    instead -- the reference lies on the floor, out of reach, for the rest of the episode.

    ## Arguments
    | argument | default |
    |---|---|
    | ``object_name`` | ``DEFAULT_OBJECT`` = ``"mug_procedural"``: a library name or a mesh path |
    | ``object_scale`` | ``None`` (the library's scale, 1 for files): multiplier on the units |
    | ``grasp_references`` | synthesised + cached (:func:`load_grasps`); or a list / ``.npz`` |
    | ``trajectory`` | procedural (:func:`procedural_trajectory`); or a Trajectory / ``.npz`` |
    | ``stage`` | 2 |
    | ``init`` | ``"standing"``, ``"tpose"`` or ``"qpos"`` |
    | ``init_qpos`` | ``None``; ``(N, nq)`` rows for ``init="qpos"`` |
    | ``init_distance`` | ``INIT_DISTANCE_RANGE`` = (0.6, 1.5): root-to-object range (m) |
    | ``reach_start`` | 0.0: share of standing starts with the hand at a pre-grasp |
    | ``reach_retreat`` | (0.06, 0.06): range (m) of the pre-grasp's distance from the grasp |
    | ``grasp_start`` | 0.0: share of standing starts with the object in the hand |
    | ``reference_reach`` | None; a distance (m): keep only the references the arm reaches |
    | ``trajectory_start`` | ``"lifted"``: targets advance once the object is held; ``"reached"`` |
    | ``object_yaw`` | ``"reach"``: turned to the reference's reach yaw (+- 30 deg); ``"uniform"`` |
    | ``reach_facing`` | 0.0: weight (m) of the approach direction in the reach yaw |
    | ``terminate_on_drop`` | True: a drop of the object ends the episode |
    | ``noise`` | True |
    | ``reward_config`` | :class:`hoi_envs.task.rewards.HOIRewardConfig` or its fields |
    | ``pd_reference`` | ``"limits_centre"`` (paper) or ``"standing"`` (as the body prior's) |
    | ``render_mode``, ``width``, ``height`` | None, 640, 480 |
    | ``contact_model`` | ``DEFAULT_CONTACT_MODEL`` (:mod:`smplx_assets.contact`) |

    ``contact_model`` names the contact settings (cones, no-slip pass, hand and object contact
    parameters); ``"legacy"`` replays checkpoints trained before they were chosen by
    measurement. The grasp references are synthesised with the same settings.

    ## Version history
    * v0: initial version.
    * v0, revised before the HOI policy was trained (same id): ``pd_reference`` option;
      references whose wrist would start below the table are dropped at construction;
      ``info["wrist_target"]``; divergence on the velocity norm; ``init_distance`` option;
      ``reach_start`` and ``reach_retreat`` options; ``reference_reach`` option;
      ``trajectory_start`` option, whose default ``"lifted"`` holds the first target (the
      grasp) until the object is held off the table (before, the targets advanced -- up and
      away from a grasp not yet made, even with the object fixed in stage 1 -- once the wrist
      came within 12 cm of it).
    * v0, revised again (same id): ``object_yaw``, whose default ``"reach"`` turns the
      object to the episode's reference's reach yaw plus up to 30 deg (before: any turn,
      ``"uniform"``); ``terminate_on_drop`` option; the default ``object_name`` is
      ``"mug_procedural"`` (the scanned ``"mug"``'s synthesised references depend on the
      MuJoCo release: with 3.17 and 4.2 none of them starts with the wrist above the table).
    * v0, revised (same id): ``grasp_start`` option (off by default); the drop rule measures
      from the episode's table top (moved only by a grasped start).
    * v0, revised (same id): ``reach_facing`` option (0 by default: the reach yaw as before).
    """

    variant = "full"
    reward_keys = HOI_REWARD_KEYS
    uses_contact_forces = True

    def __init__(
        self,
        object_name: str = DEFAULT_OBJECT,
        object_scale: float | None = None,
        grasp_references: list[GraspReference] | str | os.PathLike | None = None,
        trajectory: Trajectory | str | os.PathLike | None = None,
        stage: int = 2,
        init: str = "standing",
        init_qpos: np.ndarray | None = None,
        init_distance: tuple[float, float] = INIT_DISTANCE_RANGE,
        reach_start: float = 0.0,
        reach_retreat: tuple[float, float] = (PRE_GRASP_RETREAT, PRE_GRASP_RETREAT),
        grasp_start: float = 0.0,
        reference_reach: float | None = None,
        trajectory_start: str = "lifted",
        object_yaw: str = "reach",
        reach_facing: float = REACH_FACING_DEFAULT,
        terminate_on_drop: bool = True,
        noise: bool = True,
        reward_config: HOIRewardConfig | Mapping[str, Any] | None = None,
        pd_reference: str = DEFAULT_PD_REFERENCE,
        render_mode: str | None = None,
        width: int = DEFAULT_RENDER_SIZE[0],
        height: int = DEFAULT_RENDER_SIZE[1],
        contact_model: str = DEFAULT_CONTACT_MODEL,
    ) -> None:
        if stage not in (1, 2):
            raise ValueError(f"stage must be 1 (object fixed) or 2 (free), got {stage!r}")
        if init not in ("standing", "tpose", "qpos"):
            raise ValueError(f"init must be 'standing', 'tpose' or 'qpos', got {init!r}")
        if init == "qpos" and init_qpos is None:
            raise ValueError("init='qpos' needs init_qpos (N, nq)")
        bounds = np.asarray(init_distance, dtype=float).ravel()
        lo, hi = (float(bounds[0]), float(bounds[-1])) if bounds.size == 2 else (0.0, -1.0)
        if not 0.0 < lo <= hi:
            raise ValueError(f"init_distance must be (lo, hi) metres with 0 < lo <= hi, got "
                             f"{tuple(init_distance)!r}")  # fmt: skip
        if not 0.0 <= float(reach_start) <= 1.0:
            raise ValueError(f"reach_start must be a probability in [0, 1], got {reach_start!r}")
        if reach_start and init != "standing":
            raise ValueError(f"reach_start needs init='standing', got init={init!r}")
        if not 0.0 <= float(grasp_start) <= 1.0:
            raise ValueError(f"grasp_start must be a probability in [0, 1], got {grasp_start!r}")
        if grasp_start and init != "standing":
            raise ValueError(f"grasp_start needs init='standing', got init={init!r}")
        if float(reach_start) + float(grasp_start) > 1.0:
            raise ValueError(f"reach_start + grasp_start are shares of the episodes and must sum "
                             f"to at most 1, got {reach_start!r} + {grasp_start!r}")  # fmt: skip
        retreat = np.asarray(reach_retreat, dtype=float).ravel()
        if retreat.size != 2 or not (np.all(np.isfinite(retreat))
                                     and 0.0 <= retreat[0] <= retreat[1]):  # fmt: skip
            raise ValueError(f"reach_retreat must be (lo, hi) metres with 0 <= lo <= hi, got "
                             f"{reach_retreat!r}")  # fmt: skip
        if trajectory_start not in TRAJECTORY_STARTS:
            raise ValueError(f"trajectory_start must be one of {TRAJECTORY_STARTS}, got "
                             f"{trajectory_start!r}")  # fmt: skip
        if object_yaw not in OBJECT_YAWS:
            raise ValueError(f"object_yaw must be one of {OBJECT_YAWS}, got {object_yaw!r}")
        if reference_reach is not None and not float(reference_reach) > 0.0:
            raise ValueError(f"reference_reach must be a distance > 0 m or None, got "
                             f"{reference_reach!r}")  # fmt: skip
        if not (np.isfinite(float(reach_facing)) and float(reach_facing) >= 0.0):
            raise ValueError(f"reach_facing must be a finite weight >= 0 (m), got "
                             f"{reach_facing!r}")  # fmt: skip
        obj = load_object(object_name, scale=object_scale)
        super().__init__(
            scene=SceneConfig(variant="full", object=obj, contact=contact_model),
            pd_reference=pd_reference,
            render_mode=render_mode,
            width=width,
            height=height,
            object_name=object_name,
            grasp_references=grasp_references,
            trajectory=trajectory,
            stage=stage,
            init=init,
            init_qpos=init_qpos,
            init_distance=(lo, hi),
            reach_start=float(reach_start),
            reach_retreat=(float(retreat[0]), float(retreat[1])),
            grasp_start=float(grasp_start),
            reference_reach=reference_reach,
            trajectory_start=trajectory_start,
            object_yaw=object_yaw,
            reach_facing=float(reach_facing),
            terminate_on_drop=terminate_on_drop,
            noise=noise,
            reward_config=reward_config,
        )
        self.object_asset = obj
        self.stage, self.init, self.noise = stage, init, bool(noise)
        self.init_distance = (lo, hi)
        self.reach_start = float(reach_start)
        self.reach_retreat = (float(retreat[0]), float(retreat[1]))
        self.trajectory_start = trajectory_start
        self.object_yaw = object_yaw
        self.reach_facing = float(reach_facing)
        self.terminate_on_drop = bool(terminate_on_drop)
        self.grasp_start = float(grasp_start)
        self.reached_start = False
        """Whether the current episode began at a reach start (:mod:`.reach_start`)."""
        self.grasped_start = False
        """Whether the current episode began with the object in the hand
        (:mod:`.grasped_start`)."""
        if isinstance(grasp_references, (str, os.PathLike)):
            grasp_references = load_references(grasp_references)
        if isinstance(trajectory, (str, os.PathLike)):
            trajectory = Trajectory.from_npz(trajectory)
        refs = (
            list(grasp_references)
            if grasp_references
            else load_grasps(obj, contact=self._scene.contact)
        )
        self.references = self._usable_references(refs, object_name)
        self._index_references()
        self.fixed_trajectory = trajectory
        self.reward_config = dataclass_option(HOIRewardConfig, reward_config, "reward_config")
        self.init_qpos_bank = None if init_qpos is None else self._validate_init_qpos(init_qpos)
        m = self.model
        self._obj_qadr = m.jnt_qposadr[m.joint("object_root").id]
        self._obj_vadr = m.jnt_dofadr[m.joint("object_root").id]
        self._table_mocap = m.body_mocapid[m.body("table").id]
        self._table_geom = m.geom("table_top").id
        self._fix_eq = m.equality("object_fix").id
        if len(self.joint_names) != N_HUMANOID_JOINTS:
            raise RuntimeError(f"the full model must have the {N_HUMANOID_JOINTS} joints")
        self._hand_idx = HAND_JOINT_INDICES
        self._wrist = self.joint_names.index("right_wrist")
        self.observation_structure = {**HOI_FEATURES_STRUCTURE, "body": BODY_FEATURES_SIZE,
                                      "hand": HAND_FEATURES_SIZE}  # fmt: skip
        n = sum(self.observation_structure.values())
        self.observation_space = spaces.Box(-np.inf, np.inf, shape=(n,), dtype=np.float64)
        self.disc_obs_dim = BODY_DISC_FEATURES_SIZE + HAND_DISC_FEATURES_SIZE
        self._standing = self.standing_qpos()
        self._table_half = m.geom_size[self._table_geom].copy()
        self._object_bottom = float(obj.bounds[0][2])
        self._weight = obj.mass * self.reward_config.gravity
        self._build_plan()
        needs_ik = (self.reach_start > 0.0 or self.grasp_start > 0.0 or object_yaw == "reach"
                    or reference_reach is not None)  # fmt: skip
        self._table_top = TABLE_HEIGHT
        if self.grasp_start > 0.0:
            # The hull's vertices bound the object from below in any orientation.
            self._object_points = np.asarray(obj.load_mesh().convex_hull.vertices, dtype=float)
            root = m.body_rootid[self._body_ids[0]]
            hand = [m.body(j).id for j in HAND_JOINTS]
            self._arm_bodies = np.setdiff1d(np.flatnonzero(m.body_rootid == root), hand)
        self._reach = self._reach_solver() if needs_ik else None
        self.reference_yaws: list[float] = [0.0] * len(self.references)
        """Per reference: the object's yaw (rad) at reset before the noise (the reach yaw
        with ``object_yaw="reach"``, else 0)."""
        self.reference_reach_errors: list[float] | None = None
        """Per reference of the object (before the ``reference_reach`` filter): the mean
        wrist/knuckle distance (m) the reach IK leaves from the grasp stance with the object
        at :attr:`reference_yaws`; None unless ``object_yaw="reach"`` or ``reference_reach``
        is set."""
        if object_yaw == "reach":
            found = [self._reach_yaw(i) for i in range(len(self.references))]
            self.reference_yaws = [y for y, _ in found]
            self.reference_reach_errors = [e for _, e in found]
        if reference_reach is not None:
            self._keep_reachable(float(reference_reach), object_name)
        # GraspReference.hand_qpos holds the hand's 48 hinges, wrist first, joints in
        # HAND_JOINTS order and axes x, y, z: the columns of this env's finger actuators.
        hand_hinges = [f"{j}_{a}" for j in HAND_JOINTS for a in "xyz"]
        self._ref_finger_cols = np.array(
            [hand_hinges.index(self.actuator_names[i]) for i in self.finger_actuators]
        )
        self._grips: tuple | None = None  # the synthesiser's grips, on first use
        self._set_reference(0, np.zeros((N_REFERENCE_POINTS, 3)))
        self._init_episode_state()

    def _build_plan(self) -> None:
        """The step's plan (:mod:`hoi_envs.envs.frame`).

        Batches: joints 1..36 parent-relative (the body's 21 first, the hand's 16 last: the
        wrist is both), the hand points in the wrist frame, the wrist in the table top's
        frame, then the heading-frame rows: the body's and those of ``phi_ho`` (object
        position, rotation columns and velocity, the position goals of the 16 hand joints and
        5 fingertips, the 2 trajectory goals).
        """
        f = self._frame = StateFrame(self.data, ("xpos", "xmat", "cvel", "subtree_com",
                                                 "site_xpos", "qvel", "cfrc_ext", "geom_xpos",
                                                 "geom_xmat"))  # fmt: skip
        ids = self._body_ids
        plan = self._plan = FrameProduct()
        local = joint_batches(plan, f, ids[1:], ids[_NONROOT_PARENTS])
        self._hand_batches = slice(local.start + HAND_JOINT_INDICES[0] - 1, local.stop)
        self._hand = HandRows(plan, f, ids[HAND_JOINT_INDICES], self._tip_sites,
                              self._hand_batches)  # fmt: skip
        t = self._table_geom
        self._table_row = plan.add(f.index("xpos", ids[[self._wrist]]),
                                   f.matrix("geom_xmat", t)).start  # fmt: skip
        body_local = slice(local.start, local.start + N_BODY_JOINTS - 1)
        self._body = BodyRows(plan, f, ids[:N_BODY_JOINTS], self._root_com, body_local)
        obj = self._object_body
        v0 = self._obj_vadr
        rows = np.concatenate((
            f.index("xpos", [obj]),
            f.matrix("xmat", obj, transpose=True)[:2],
            f.offsets["qvel"] + v0 + np.arange(6).reshape(2, 3),
            np.zeros((N_REFERENCE_POINTS, 3), np.intp),  # replaced by the position goals
            f.index("xpos", ids[[0, self._wrist]]),  # become the trajectory goals
        ))  # fmt: skip
        hoi = plan.add(rows, None)
        self._obj_row = hoi.start
        self._goal_pos = slice(hoi.start + 5, hoi.start + 5 + N_REFERENCE_POINTS)
        self._traj = slice(self._goal_pos.stop, hoi.stop)
        # The workspace's extra numbers: the pose differences A^T A_bar (16 x 3 x 3), the
        # target and achieved contacts, the contact forces, the wrist-table distance, the phase.
        nh = N_HAND_JOINTS
        plan.build(extra=9 * nh + 2 * nh + N_CONTACT_BODIES + 2)
        e, x = plan.extra_start, plan.extra
        self._diff = x[: 9 * nh].reshape(nh, 3, 3)
        self._tc_out, self._hit_out = x[9 * nh : 10 * nh], x[10 * nh : 11 * nh]
        self._forces_out = x[11 * nh : 11 * nh + N_CONTACT_BODIES]
        j = np.arange(nh)[:, None]
        diff6d = e + 9 * j + np.array([0, 3, 6, 1, 4, 7])  # first two columns of each A^T A_bar
        hoi_index = np.concatenate((
            plan.rows(slice(self._obj_row, self._goal_pos.start + N_HAND_JOINTS)).ravel(),
            diff6d.ravel(),
            e + 9 * nh + np.arange(2 * nh),
            plan.rows(self._traj).ravel(),
            e + 11 * nh + np.arange(N_CONTACT_BODIES + 2),
        ))  # fmt: skip
        if len(hoi_index) != HOI_FEATURES_SIZE:
            raise RuntimeError(f"hoi index of size {len(hoi_index)}")
        self._obs_index = np.concatenate((hoi_index, self._body.obs_index(),
                                          self._hand.obs_index(plan)))  # fmt: skip
        self._disc_index = np.concatenate((self._body.disc_index(plan),
                                           self._hand.disc_index(plan)))  # fmt: skip
        o = f.offsets
        self._obj_pos = slice(o["xpos"] + 3 * obj, o["xpos"] + 3 * obj + 3)
        self._obj_rot = slice(o["xmat"] + 9 * obj, o["xmat"] + 9 * obj + 9)
        self._obj_linvel = slice(o["qvel"] + v0, o["qvel"] + v0 + 3)
        self._head_z = o["xpos"] + 3 * int(self._head_id) + 2
        self._table_pos = slice(o["geom_xpos"] + 3 * t, o["geom_xpos"] + 3 * t + 3)
        bodies = self._contact_body_ids
        if not self._all_contact_bodies:
            missing = [n for n, i in zip(CONTACT_BODIES, bodies) if i < 0]
            raise RuntimeError(f"the full model lacks the contact bodies {missing}")
        self._force_index = f.index("cfrc_ext", bodies, [3, 4, 5])

    def _index_references(self) -> None:
        """The per-reference constants of :attr:`references` (object frame)."""
        self._ref_rot_obj = [reference_rotations_obj(r) for r in self.references]
        # A_bar of the reward's hand pose: the fingers' parent-relative rotations do not
        # depend on the object's pose; row 0 (the wrist, object frame) is turned per step.
        self._ref_pose_obj = []
        for rot in self._ref_rot_obj:
            pose = rot.copy()
            pose[1:] = rot[HAND_FINGER_PARENTS].swapaxes(1, 2) @ rot[1:]
            self._ref_pose_obj.append(pose)
        self._ref_points_obj = [np.concatenate((r.joint_pos_obj, r.fingertip_pos_obj))
                                for r in self.references]  # fmt: skip

    def _reach_solver(self) -> ReachStart:
        m = self.model
        root = m.body_rootid[self._body_ids[0]]
        return ReachStart(m, [self._object_body], np.flatnonzero(m.body_rootid == root),
                          self._commandable_qpos())  # fmt: skip

    def _keep_reachable(self, tolerance: float, name: str) -> None:
        """Keep the references the right arm reaches from the grasp stance (``reference_reach``).

        From the grasp stance (:meth:`stance_reach_error`), the object at the reference's yaw. A
        reference is kept when :meth:`ReachStart.reach_error` is at most ``tolerance``; when
        none is, the one with the smallest error is kept and a warning names the object.
        """
        errors = self.reference_reach_errors
        if errors is None:
            errors = [self.stance_reach_error(i, y) for i, y in enumerate(self.reference_yaws)]
            self.reference_reach_errors = errors
        keep = [i for i, e in enumerate(errors) if e <= tolerance]
        if not keep:
            keep = [int(np.argmin(errors))]
            warnings.warn(
                f"object {name!r}: none of its {len(errors)} grasp references is reachable "
                f"within reference_reach={tolerance} m (best {min(errors):.3f} m); training "
                f"on the best one. Synthesise references the right arm can reach, or pass "
                f"grasp_references.",
                stacklevel=3,
            )
        self.references = [self.references[i] for i in keep]
        self.reference_yaws = [self.reference_yaws[i] for i in keep]
        self._index_references()

    def _reach_yaw(self, index: int) -> tuple[float, float]:
        """Reach yaw (rad) and its reach error (m) of reference ``index`` (memoised)."""
        key = hashlib.sha1()
        for a in (self._ref_points_obj[index], self._stance_qpos(0.0), self._reach.lo,
                  self._reach.hi, self.model.body_pos, [self.reach_facing]):  # fmt: skip
            key.update(np.ascontiguousarray(a, dtype=float).tobytes())
        digest = key.digest()
        if digest not in _REACH_YAW_MEMO:
            axis = self._ref_rot_obj[index][0][:, 1]
            yaw, best = minimise_over_yaw(lambda y: self.stance_reach_error(index, y)
                                          + self.reach_facing * facing_cost(axis, y))  # fmt: skip
            # The reach error alone at that yaw (the objective's value without the facing term).
            error = best if self.reach_facing == 0.0 else self.stance_reach_error(index, yaw)
            _REACH_YAW_MEMO[digest] = (yaw, error)
        return _REACH_YAW_MEMO[digest]

    def _stance_qpos(self, yaw: float) -> np.ndarray:
        """``qpos`` of the grasp stance, the object turned ``yaw`` (rad).

        Standing :data:`GRASP_STANCE_DISTANCE` from the object, no noise.
        """
        q = self._standing.copy()
        self._place_object(q, np.array([q[0], q[1] - GRASP_STANCE_DISTANCE]), yaw)
        return q

    def stance_reach_error(self, index: int, yaw: float) -> float:
        """:meth:`ReachStart.reach_error` of reference ``index`` from the grasp stance.

        Args:
            index: Index into :attr:`references`.
            yaw: The object's yaw (rad) at the stance (:data:`GRASP_STANCE_DISTANCE` away).

        Returns:
            The mean wrist/knuckle distance (m) the reach IK leaves from the reference.

        Raises:
            RuntimeError: The env has no reach IK (:attr:`reach_solver` is None).
        """
        if self._reach is None:
            raise RuntimeError("stance_reach_error needs the reach IK: object_yaw='reach', "
                               "reference_reach, reach_start or grasp_start")  # fmt: skip
        q = self._stance_qpos(yaw)
        pos = q[self._obj_qadr : self._obj_qadr + 3]
        points = reference_in_world(self._ref_points_obj[index], pos, rot_z(yaw))
        return self._reach.reach_error(q, points)

    def _place_object(self, q: np.ndarray, obj_xy: np.ndarray, yaw: float) -> None:
        """Write the object's free joint into ``q``: on the table at ``obj_xy``, turned ``yaw``."""
        z = TABLE_HEIGHT - self._object_bottom + OBJECT_TABLE_GAP
        q[self._obj_qadr : self._obj_qadr + 3] = [obj_xy[0], obj_xy[1], z]
        q[self._obj_qadr + 3 : self._obj_qadr + 7] = [np.cos(yaw / 2), 0.0, 0.0, np.sin(yaw / 2)]

    def _place_table(self, obj_xy: np.ndarray) -> None:
        """Move the table (a mocap body) under an object at ``obj_xy``.

        Its top at ``TABLE_HEIGHT``, the object ``OBJECT_EDGE_OFFSET`` from its near edge.
        """
        hy = TABLE_HALF_SIZE[1]
        self.data.mocap_pos[self._table_mocap] = [obj_xy[0], obj_xy[1] - (hy - OBJECT_EDGE_OFFSET),
                                                  TABLE_HEIGHT - TABLE_HALF_SIZE[2]]  # fmt: skip

    def _usable_references(self, refs: list[GraspReference], name: str) -> list[GraspReference]:
        """References whose wrist starts above the table (with ``REFERENCE_NOISE`` to spare).

        Prefers those the synthesiser marks ``table_clear``. Raises ``ValueError`` naming the
        object and the best clearance when none is usable.
        """
        if not refs:
            raise ValueError(f"no grasp references for object {name!r}")
        margin = REFERENCE_NOISE if self.noise else 0.0
        bottom = float(self.object_asset.bounds[0][2])
        clear = [wrist_table_clearance(r, bottom) for r in refs]
        usable = [r for r, c in zip(refs, clear) if c > margin]
        if not usable:
            raise ValueError(
                f"no usable grasp reference for object {name!r}: each of the {len(refs)} puts "
                f"the wrist at most {max(clear):.4f} m above the table top at the start, the "
                f"reference noise needs > {margin} m; synthesise grasps from above the object "
                f"or pass grasp_references"
            )
        return [r for r in usable if getattr(r, "table_clear", True)] or usable

    # ------------------------------------------------------------------ episode state
    def _init_episode_state(self) -> None:
        self.trajectory: Trajectory | None = None
        self.target_index = 0
        self.n_success = 0
        self._prev_contacts = np.zeros(N_HAND_JOINTS, dtype=bool)
        self._wrist_hist: list[list[float]] = [[0.0, 0.0, 0.0]] * WRIST_HISTORY
        self._obj_init = np.zeros(3)
        self._step_targets = np.zeros((2, 3))  # the trajectory's, from the reset on
        self._step_targets.setflags(write=False)

    def _set_reference(self, index: int, noise: np.ndarray) -> None:
        """The episode's reference and the per-episode constants the steps read of it."""
        self.ref_index, self._ref_noise = index, noise
        self._ref_points = self._ref_points_obj[index] + noise
        self._ref_pose = self._ref_pose_obj[index].copy()  # row 0 is turned per step
        tc = self.references[index].target_contacts
        self._target_contacts = tc
        self._tc_out[:] = tc
        self._n_target = int(np.count_nonzero(tc))
        self._target_force_index = CONTACT_HAND_INDICES[tc]
        self.reference_finger_hinges = self.references[index].hand_qpos[self._ref_finger_cols]
        """``(45,)`` finger hinge angles (rad) of the episode's reference, in
        :attr:`finger_actuators` order."""

    @property
    def reference_preshape_hinges(self) -> np.ndarray:
        """``(45,)`` finger hinge angles (rad) of the episode's reference's pre-shape.

        The open-hand targets of the synthesiser's grip that made the reference
        (:func:`~hoi_envs.grasp.grips.grip_for` of its ``approach``: the tripod's opened
        pinch, or the power grip's open hand, also for references that name no grip), in
        :attr:`finger_actuators` order. The grips are built on first use (the tripod's pinch
        solve runs once per hand in a process).
        """
        if self._grips is None:
            body = self._scene.body or neutral_body()
            self._grips = hand_grips(body)
        grip = grip_for(self._grips, self.references[self.ref_index].approach)
        return grip.open_ctrl[self._ref_finger_cols]

    def object_pose(self) -> tuple[np.ndarray, np.ndarray]:
        """Object world position ``(3,)`` and rotation ``(3, 3)`` (copies).

        From the kinematics of the current state.
        """
        b = self._object_body
        return self.data.xpos[b].copy(), self.data.xmat[b].reshape(3, 3).copy()

    @property
    def object_start_position(self) -> np.ndarray:
        """The object's world position at the start of the episode (a copy).

        The phase heuristic and the ``"lifted"`` trajectory start measure from it.
        """
        return self._obj_init.copy()

    @property
    def reach_solver(self) -> ReachStart | None:
        """The reach IK of reach starts, grasped starts and the reach yaws (None without).

        Built when ``object_yaw="reach"``, ``reference_reach``, ``reach_start`` or
        ``grasp_start`` needs it.
        """
        return self._reach

    def reference_world(self) -> tuple[np.ndarray, np.ndarray]:
        """The episode's grasp reference in the world, at the object's current pose.

        Returns:
            ``(21, 3)`` positions of the 16 hand joints (wrist first, in ``HAND_JOINTS`` order)
            and the 5 fingertips, and the ``(16, 3, 3)`` joint rotations.
        """
        pos, rot = self.object_pose()
        local = self._ref_points_obj[self.ref_index] + self._ref_noise
        return reference_in_world(local, pos, rot), rot @ self._ref_rot_obj[self.ref_index]

    # ------------------------------------------------------------------ reset
    def _reset_task(self) -> None:
        rng = self.np_random
        self._init_episode_state()
        d, m = self.data, self.model
        if self.init == "qpos":
            q = self.init_qpos_bank[rng.integers(len(self.init_qpos_bank))].copy()
        elif self.init == "tpose":
            q = m.qpos0.copy()
        else:
            q = self._standing.copy()
        # Object on the table in front of the humanoid (which faces world -y).
        dist = rng.uniform(*self.init_distance)
        obj_xy = np.array([q[0], q[1] - dist])
        index = int(rng.integers(len(self.references)))
        yaw = self.reference_yaws[index]
        if self.noise:
            obj_xy += rng.uniform(-OBJECT_POS_NOISE, OBJECT_POS_NOISE, 2)
            turn = REACH_YAW_NOISE if self.object_yaw == "reach" else OBJECT_YAW_NOISE
            yaw += rng.uniform(-turn, turn)
        self._place_table(obj_xy)
        self._place_object(q, obj_xy, yaw)
        d.qpos[:] = q
        d.qvel[:] = 0.0
        d.ctrl[:] = self._clip_ctrl(q[self._act_qpos])
        # Stage 1: weld the object where it was placed (eq_data[3:10] = fixed world pose).
        m.eq_data[self._fix_eq][3:10] = q[self._obj_qadr : self._obj_qadr + 7]
        d.eq_active[self._fix_eq] = 1 if self.stage == 1 else 0
        mujoco.mj_kinematics(m, d)
        self._obj_init = q[self._obj_qadr : self._obj_qadr + 3].copy()
        if self.noise:
            noise = rng.uniform(-REFERENCE_NOISE, REFERENCE_NOISE, (N_REFERENCE_POINTS, 3))
        else:
            noise = np.zeros((N_REFERENCE_POINTS, 3))
        self._set_reference(index, noise)
        self.reached_start = self.grasped_start = False
        self._table_top = TABLE_HEIGHT
        if self.reach_start > 0.0 or self.grasp_start > 0.0:
            u = rng.uniform()
            if u < self.grasp_start:
                self._pose_grasped_start(q)
            elif u < self.grasp_start + self.reach_start:
                lo, hi = self.reach_retreat
                self._pose_reach_start(q, lo if lo == hi else float(rng.uniform(lo, hi)))
        self.trajectory = self._make_trajectory(rng)
        self._set_targets()
        self._wrist_hist = [d.xpos[self._body_ids[self._wrist]].tolist()] * WRIST_HISTORY

    def _commandable_qpos(self) -> tuple[np.ndarray, np.ndarray]:
        """``(lo, hi)`` per ``qpos`` entry: the hinge angles the actions can command.

        The PD reference plus or minus half the range, within the control range (finger
        targets are residuals around the current angle: their whole range).
        """
        lo = np.full(self.model.nq, -np.inf)
        hi = np.full(self.model.nq, np.inf)
        c_lo, c_hi = self._ctrl_lo, self._ctrl_hi
        a_lo = np.where(self._is_finger, c_lo, np.maximum(c_lo, self._pd_offset - self._half))
        a_hi = np.where(self._is_finger, c_hi, np.minimum(c_hi, self._pd_offset + self._half))
        lo[self._act_qpos], hi[self._act_qpos] = a_lo, a_hi
        return lo, hi

    def _pose_reach_start(self, q: np.ndarray, retreat: float) -> None:
        """Move spine and right arm to the reference's pre-grasp (kept if accepted)."""
        pos, rot = self.object_pose()
        points = reference_in_world(self._ref_points, pos, rot)
        reached = self._reach.pose(q, points, pos, retreat)
        if reached is None:
            return
        d, m = self.data, self.model
        d.qpos[:] = reached
        d.ctrl[:] = self._clip_ctrl(reached[self._act_qpos])
        mujoco.mj_kinematics(m, d)
        self.reached_start = True

    def _pose_grasped_start(self, q: np.ndarray) -> None:
        """Pose the hand at the reference and move the object into it (kept if accepted).

        :mod:`hoi_envs.envs.grasped_start`; on rejection ``data`` holds the plain start again.
        """
        d, m = self.data, self.model
        plain, table0 = q.copy(), d.mocap_pos[self._table_mocap].copy()
        q = self._stance_qpos(self.reference_yaws[self.ref_index])
        self._place_table(q[self._obj_qadr : self._obj_qadr + 2])
        d.qpos[:] = q
        mujoco.mj_kinematics(m, d)
        pos, rot = self.object_pose()
        reached = self._reach.pose(q, reference_in_world(self._ref_points_obj[self.ref_index],
                                   pos, rot), pos, 0.0, check_penetration=False)  # fmt: skip
        if reached is None:
            self._restore_start(plain, table0)
            return
        fingers = self._act_qpos[self.finger_actuators]
        reached[fingers] = self.reference_finger_hinges
        d.qpos[:] = reached
        mujoco.mj_kinematics(m, d)
        w = self._body_ids[self._wrist]
        ref = self.references[self.ref_index]
        obj_pos, obj_rot = object_pose_in_hand(d.xpos[w], d.xmat[w].reshape(3, 3), ref)
        a = self._obj_qadr
        d.qpos[a : a + 3], d.qpos[a + 3 : a + 7] = obj_pos, matrix_to_quat(obj_rot)
        top = lowest_point(self._object_points, obj_pos, obj_rot) - OBJECT_TABLE_GAP
        d.mocap_pos[self._table_mocap][2] = top - TABLE_HALF_SIZE[2]
        mujoco.mj_fwdPosition(m, d)
        touching = int(np.count_nonzero(self.hand_object_contacts()))
        if (touching < GRASPED_MIN_CONTACTS or tilt(obj_rot) > GRASPED_MAX_TILT
                or bodies_penetrate(m, d, self._arm_bodies, [self._object_body])):  # fmt: skip
            self._restore_start(plain, table0)
            return
        d.ctrl[:] = self._clip_ctrl(d.qpos[self._act_qpos])
        m.eq_data[self._fix_eq][3:10] = d.qpos[a : a + 7]
        self._obj_init = obj_pos.copy()
        self._table_top = top
        self.grasped_start = True

    def _restore_start(self, q: np.ndarray, table_pos: np.ndarray) -> None:
        """Put ``data`` back at the start ``q`` with the table at ``table_pos``."""
        self.data.qpos[:] = q
        self.data.mocap_pos[self._table_mocap] = table_pos
        mujoco.mj_kinematics(self.model, self.data)

    def _make_trajectory(self, rng: np.random.Generator) -> Trajectory:
        pos, rot = self.object_pose()
        wrist0 = (self._ref_points @ rot.T + pos)[0]  # reference_in_world(), the wrist
        if self.fixed_trajectory is not None:
            traj = self.fixed_trajectory
        else:
            back = np.array([self._obj_init[0], self._obj_init[1] + ROOT_STANDOFF[0],
                             ROOT_STANDOFF[1]])  # fmt: skip
            traj = procedural_trajectory(wrist0, back, TABLE_HEIGHT, rng)
        if self.noise:
            traj = add_noise(traj, TARGET_NOISE_M, rng)
        return traj

    # ------------------------------------------------------------------ per step
    def _after_step(self) -> None:
        wrist = self.data.xpos[self._body_ids[self._wrist]]
        # NOTE: plain lists (never edited in place): the jerk is plain-float arithmetic.
        self._wrist_hist = [*self._wrist_hist[1:], wrist.tolist()]
        traj = self.trajectory
        if self.target_index < len(traj) and (self.target_index or self.manipulating()):
            d = wrist - traj.wrist_targets[self.target_index]
            r = self.reward_config.target_reached_radius
            if float(d @ d) <= r * r:  # target_reached()
                self.n_success += 1
                self.target_index += 1
                self._set_targets()

    def manipulating(self) -> bool:
        """Whether the first target may count (``trajectory_start``).

        With ``"lifted"``: the object held off its support (lifted more than
        ``SUPPORT_TOLERANCE`` with the hand on it).
        """
        if self.trajectory_start == "reached":
            return True
        z = self.data.xpos[self._object_body, 2]
        if z - self._obj_init[2] <= SUPPORT_TOLERANCE:
            return False
        return bool(self.hand_object_contacts().any())

    @property
    def root_target(self) -> np.ndarray:
        """The active root target ``t_b`` of the trajectory (world, read-only)."""
        return self._step_targets[0]

    @property
    def wrist_target(self) -> np.ndarray:
        """The active wrist target ``t_h`` of the trajectory (world, read-only)."""
        return self._step_targets[1]

    def _targets(self) -> tuple[np.ndarray, np.ndarray]:
        i = min(self.target_index, len(self.trajectory) - 1)
        return self.trajectory.root_targets[i], self.trajectory.wrist_targets[i]

    def _set_targets(self) -> None:
        # NOTE: a new array per target (never written in place): snapshots keep theirs.
        self._step_targets = np.array(self._targets())
        self._step_targets.setflags(write=False)

    def _snapshot(self) -> GraspSnapshot:
        src = self._frame.array()
        plan, body, hand = self._plan, self._body, self._hand
        V = plan.gather(src)
        Vf = V.reshape(-1, 3)
        # World reference points (reference_in_world) and their offsets from the hand points.
        obj_pos, obj_rot = src[self._obj_pos], src[self._obj_rot].reshape(3, 3)
        ref_pos = self._ref_points @ obj_rot.T
        ref_pos += obj_pos
        d = np.subtract(ref_pos, Vf[hand.points], out=Vf[self._goal_pos])
        Vf[self._obj_row] -= src[body.root_pos]
        Vf[self._table_row] -= src[self._table_pos]
        np.subtract(self._step_targets, Vf[self._traj], out=Vf[self._traj])
        body.prepare(src, Vf)
        hand.prepare(src, Vf)
        r = body.root_rot
        M = plan.product(src, V, heading_frame(src.item(r), src.item(r + 3)))
        # Hand pose vs reference (hand_pose_rotations): A^T with the wrist's global rotation
        # (its gathered R^T rows) and the fingers' parent-relative ones (their products).
        hb = self._hand_batches
        a_t = np.concatenate((V[hb.start, None, :3], M[hb.start + 1 : hb.stop, :3]))
        np.matmul(obj_rot, self._ref_pose_obj[self.ref_index][0], out=self._ref_pose[0])
        diff = np.matmul(a_t, self._ref_pose, out=self._diff)
        contacts = self.hand_object_contacts()
        hit = self._target_contacts & contacts
        self._hit_out[:] = hit
        f = src.take(self._force_index, mode="wrap")
        f *= f
        forces = np.add(f[:, 0], f[:, 1], out=self._forces_out)  # |f|^2 as (x^2 + y^2) + z^2
        forces += f[:, 2]
        np.sqrt(forces, out=forces)
        wrist = src[hand.wrist_pos]
        q = np.abs(M.reshape(-1, 3)[self._table_row])  # the wrist in the table top's frame
        q -= self._table_half
        qx, qy, qz = q.tolist()  # wrist_table_distance(), in plain floats
        ox, oy, oz = max(qx, 0.0), max(qy, 0.0), max(qz, 0.0)
        x = plan.extra
        x[-2] = math.sqrt(ox * ox + oy * oy + oz * oz) + min(max(qx, qy, qz), 0.0)
        in_contact = np.count_nonzero(hit) > 0
        phase = phase_value(wrist, obj_pos, self._obj_init, in_contact, self.n_success)
        x[-1] = phase
        ws = plan.workspace
        obs = ws.take(self._obs_index, mode="wrap")
        disc = ws.take(self._disc_index, mode="wrap")
        root_pos = src[body.root_pos].tolist()
        return GraspSnapshot(
            obs=obs, disc_obs=disc, position_sq_sum=float((d * d).sum()),
            pose_angles=rotation_angles(diff), forces=forces, contacts=contacts,
            root_pos=root_pos, wrist_pos=wrist.tolist(), targets=self._step_targets,
            object_linvel=src[self._obj_linvel].tolist(), phase=phase, n_success=self.n_success,
            fallen=humanoid_fallen(root_pos[2], src[self._head_z], self._height),
            dropped=self._dropped(obj_pos[2]),
        )  # fmt: skip

    def _observation_of(self, snap: GraspSnapshot) -> np.ndarray:
        return snap.obs

    def _reward(self, snap: GraspSnapshot) -> tuple[float, dict[str, float]]:
        c, prev = snap.contacts, self._prev_contacts
        hit = self._target_contacts & c
        root_t, wrist_t = snap.targets.tolist()
        n_contacts = np.count_nonzero(c)
        return hoi_step_reward(
            position_sq_sum=snap.position_sq_sum, n_points=N_REFERENCE_POINTS,
            pose_angles=snap.pose_angles, n_target=self._n_target,
            n_hit=int(np.count_nonzero(hit)), n_hit_kept=int(np.count_nonzero(hit & prev)),
            target_force=float(snap.forces.take(self._target_force_index).sum()),
            table_force=float(snap.forces[CONTACT_TABLE_INDEX]), any_contact=n_contacts > 0,
            object_weight=self._weight, root_pos=snap.root_pos, wrist_pos=snap.wrist_pos,
            root_target=root_t, wrist_target=wrist_t, n_success=snap.n_success,
            object_linvel=snap.object_linvel, wrist_history=self._wrist_hist,
            dt=1.0 / POLICY_HZ, config=self.reward_config, object_fixed=self.stage == 1,
        )  # fmt: skip

    def _after_reward(self, snap: GraspSnapshot) -> None:
        self._prev_contacts = snap.contacts

    def _dropped(self, obj_z: float) -> bool:
        bottom = obj_z + self._object_bottom
        return bool(bottom < self._table_top - DROP_MARGIN or bottom < 0.02)

    def object_dropped(self) -> bool:
        """Whether the object fell below the table top (by ``DROP_MARGIN``) or to the floor."""
        return self._dropped(float(self.data.qpos[self._obj_qadr + 2]))

    def _terminated(self, snap: GraspSnapshot) -> bool:
        return snap.fallen or (snap.dropped and self.terminate_on_drop)

    def _step_info(self, snap: GraspSnapshot) -> dict[str, Any]:
        disc = snap.disc_obs
        return {"disc_obs_body": disc[:BODY_DISC_FEATURES_SIZE],
                "disc_obs_hand": disc[BODY_DISC_FEATURES_SIZE:], "phase": snap.phase,
                "n_success": snap.n_success, "target_index": self.target_index,
                "object_dropped": snap.dropped,
                "wrist_target": snap.targets[1].copy()}  # fmt: skip
