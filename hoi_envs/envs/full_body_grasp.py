"""``FullBodyGrasp-v0``: approach, grasp and carry an object along a target trajectory.

## Description
The full humanoid (105 actuated hinges), a floating table (mocap box) and one object
(paper section 3, 4.2, appendix A.3/A.4). The episode has two phases: walk to the table
and reach a stable grasp given by a hand pose reference Ψ (:class:`GraspReference`), then
move the object along a target trajectory ξ of root and wrist targets 1/15 s apart. A
target counts as reached when the wrist is within 12 cm of it; then the next one becomes
active. Two-stage option (paper 5.1): ``stage=1`` fixes the object to the table (weld
``object_fix``), ``stage=2`` leaves it free.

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
| ``body`` | 319 | phi_b (body prior features; with ``goal_trajectory`` the body prior's input) |
| ``hand`` | 192 | phi_h (hand prior features) |

``info["disc_obs"]``: body (229) and hand (159) discriminator features concatenated
(``info["disc_obs_body"]``, ``info["disc_obs_hand"]`` separately) for the style reward.

## Rewards
The task reward r_T of appendix A.4 (:func:`hoi_envs.task.rewards.hoi_task_reward`, paper
constants beta_x = 0.01, beta_theta = 0.1, beta_b = beta_h = 0.01, alpha_b = 1.25,
alpha_h = 3.0, alpha_s = 0.008): ``reward_position``, ``reward_orientation``,
``reward_contact_mask``, ``reward_contact_force``, ``reward_contact_table``,
``reward_trajectory_root``, ``reward_trajectory_wrist``, ``reward_trajectory_success``,
``reward_object_velocity``, ``reward_jerk``; they sum exactly to the reward. The style
reward w_S r_S is added by the agents layer.

## Starting state
``init="standing"``: standing (arms lowered) at a distance drawn from
``INIT_DISTANCE_RANGE`` in front of the table; ``init="tpose"``: the T-pose (paper's
evaluation); ``init="qpos"``: a row of ``init_qpos`` (e.g. approach-phase frames of a
reference clip). Training noise (``noise=True``): object position (and the table with it)
and yaw, the reference joint positions and the trajectory targets (uniform).

## Episode end
Terminates when the object drops (below the table top by ``DROP_MARGIN`` or on the floor)
or the humanoid falls (pelvis / head height rule of ``BodyPrior-v0``), or on physics
divergence. Time limit from the registration: 300 steps (10 s).

## Arguments
| argument | default |
|---|---|
| ``object_name`` | ``"mug"`` |
| ``grasp_references`` | synthesised + cached (:func:`load_grasps`); or a list / ``.npz`` |
| ``trajectory`` | procedural (:func:`procedural_trajectory`); or a Trajectory / ``.npz`` |
| ``stage`` | 2 |
| ``init`` | ``"standing"`` |
| ``noise`` | True |
| ``reward_config`` | :class:`hoi_envs.task.rewards.HOIRewardConfig` |
| ``pd_reference`` | ``"limits_centre"`` (paper) or ``"standing"`` (as the body prior's) |

## Version history
* v0: initial version.
"""

from __future__ import annotations

import os
from typing import Any

import mujoco
import numpy as np
from gymnasium import spaces

from hoi_envs.envs.base import DEFAULT_PD_REFERENCE, POLICY_HZ, HumanoidEnv, humanoid_fallen
from hoi_envs.grasp.cache import load_grasps
from hoi_envs.grasp.reference import GraspReference, load_references, usable_references
from hoi_envs.task.features import (
    BODY_DISC_FEATURES_SIZE,
    BODY_FEATURES_SIZE,
    CONTACT_HAND_INDICES,
    CONTACT_TABLE_INDEX,
    HAND_DISC_FEATURES_SIZE,
    HAND_FEATURES_SIZE,
    HOI_FEATURES_STRUCTURE,
    body_disc_features,
    body_features,
    hand_disc_features,
    hand_features,
    hoi_features,
    wrist_table_distance,
)
from hoi_envs.task.phase import phase_of
from hoi_envs.task.rewards import HOIRewardConfig, hoi_task_reward, target_reached
from hoi_envs.task.trajectories import TARGET_NOISE_M, Trajectory, add_noise, procedural_trajectory
from hoi_envs.util.rendering import DEFAULT_RENDER_SIZE
from hoi_envs.util.rotations import axis_angle_to_matrix
from smplx_assets.humanoid.body import DEFAULT_HEIGHT
from smplx_assets.humanoid.skeleton import HAND_JOINTS, HUMANOID_JOINTS, HUMANOID_PARENTS
from smplx_assets.objects.library import load_object
from smplx_assets.scene import TABLE_HALF_SIZE, TABLE_HEIGHT, SceneConfig

INIT_DISTANCE_RANGE: tuple[float, float] = (0.6, 1.5)
"""Root-to-object horizontal distance (m) at a standing start (ours)."""
OBJECT_POS_NOISE: float = 0.05
"""Uniform noise (m) on the object's x, y at reset; the table moves with it (paper 5.1)."""
OBJECT_YAW_NOISE: float = np.pi
"""Uniform noise (rad) on the object's yaw at reset (paper 5.1; the reference rotates with
the object because it lives in the object frame)."""
REFERENCE_NOISE: float = 0.01
"""Uniform noise (m) on the reference joint positions (paper appendix C; its value was lost
from our copy of the paper: 1 cm is our choice)."""
OBJECT_EDGE_OFFSET: float = 0.15
"""Distance (m) from the table's near edge to the object at reset."""
DROP_MARGIN: float = 0.10
"""The object counts as dropped this far (m) below the table top, or on the floor."""
ROOT_STANDOFF: tuple[float, float] = (0.35, 0.95)
"""Root target at the grasp: horizontal distance (m) from the wrist and height (m)."""


def _reference_rotations_obj(ref: GraspReference) -> np.ndarray:
    """(16, 3, 3) hand joint rotations in the object frame from the reference's pose."""
    rots = np.zeros((len(HAND_JOINTS), 3, 3))
    rots[0] = ref.wrist_rot_obj
    local = axis_angle_to_matrix(ref.hand_pose_aa[1:])
    for k, joint in enumerate(HAND_JOINTS[1:], start=1):
        parent = HUMANOID_JOINTS[HUMANOID_PARENTS[HUMANOID_JOINTS.index(joint)]]
        rots[k] = rots[HAND_JOINTS.index(parent)] @ local[k - 1]
    return rots


class FullBodyGraspEnv(HumanoidEnv):
    """Full-body grasping and carrying (see the module docstring for the full manual)."""

    variant = "full"

    def __init__(
        self,
        object_name: str = "mug",
        grasp_references: list[GraspReference] | str | os.PathLike | None = None,
        trajectory: Trajectory | str | os.PathLike | None = None,
        stage: int = 2,
        init: str = "standing",
        init_qpos: np.ndarray | None = None,
        noise: bool = True,
        reward_config: HOIRewardConfig | None = None,
        pd_reference: str = DEFAULT_PD_REFERENCE,
        render_mode: str | None = None,
        width: int = DEFAULT_RENDER_SIZE[0],
        height: int = DEFAULT_RENDER_SIZE[1],
    ) -> None:
        if stage not in (1, 2):
            raise ValueError(f"stage must be 1 (object fixed) or 2 (free), got {stage!r}")
        if init not in ("standing", "tpose", "qpos"):
            raise ValueError(f"init must be 'standing', 'tpose' or 'qpos', got {init!r}")
        if init == "qpos" and init_qpos is None:
            raise ValueError("init='qpos' needs init_qpos (N, nq)")
        obj = load_object(object_name)
        super().__init__(
            scene=SceneConfig(variant="full", object=obj),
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
            noise=noise,
            reward_config=reward_config,
        )
        self.object_asset = obj
        if isinstance(grasp_references, (str, os.PathLike)):
            grasp_references = load_references(grasp_references)
        if isinstance(trajectory, (str, os.PathLike)):
            trajectory = Trajectory.from_npz(trajectory)
        refs = list(grasp_references) if grasp_references else load_grasps(obj)
        # Only references whose wrist starts above the table (table-clear ones preferred);
        # none: NoUsableReferenceError (a ValueError) here rather than a failing reset.
        self.references = usable_references(refs, float(obj.bounds[0][2]), name=str(object_name),
                                            noise=REFERENCE_NOISE if noise else 0.0)  # fmt: skip
        self._ref_rot_obj = [_reference_rotations_obj(r) for r in self.references]
        self.fixed_trajectory = trajectory
        self.stage, self.init, self.noise = stage, init, bool(noise)
        self.reward_config = reward_config or HOIRewardConfig()
        self.init_qpos_bank = None
        if init_qpos is not None:
            q = np.atleast_2d(np.asarray(init_qpos, dtype=np.float64))
            if q.shape[1] != self.model.nq or not np.all(np.isfinite(q)):
                raise ValueError(f"init_qpos must be a finite (N, {self.model.nq}) array, "
                                 f"got shape {q.shape}")  # fmt: skip
            self.init_qpos_bank = q
        m = self.model
        self._obj_qadr = m.jnt_qposadr[m.joint("object_root").id]
        self._obj_vadr = m.jnt_dofadr[m.joint("object_root").id]
        self._table_mocap = m.body_mocapid[m.body("table").id]
        self._table_geom = m.geom("table_top").id
        self._fix_eq = m.equality("object_fix").id
        self._hand_idx = np.array([self.joint_names.index(j) for j in HAND_JOINTS])
        self._elbow = self.joint_names.index("right_elbow")
        self._wrist = self.joint_names.index("right_wrist")
        self._head = self.joint_names.index("head")
        self.observation_structure = {**HOI_FEATURES_STRUCTURE, "body": BODY_FEATURES_SIZE,
                                      "hand": HAND_FEATURES_SIZE}  # fmt: skip
        n = sum(self.observation_structure.values())
        self.observation_space = spaces.Box(-np.inf, np.inf, shape=(n,), dtype=np.float64)
        self.disc_obs_dim = BODY_DISC_FEATURES_SIZE + HAND_DISC_FEATURES_SIZE
        self._standing = self.standing_qpos()
        self._init_episode_state()

    # ------------------------------------------------------------------ episode state
    def _init_episode_state(self) -> None:
        self.ref_index = 0
        self._ref_noise = np.zeros((21, 3))
        self.trajectory: Trajectory | None = None
        self.target_index = 0
        self.n_success = 0
        self._prev_contacts = np.zeros(len(HAND_JOINTS), dtype=bool)
        self._wrist_hist = np.zeros((4, 3))
        self._obj_init = np.zeros(3)
        self._state_cache_version = -1
        self._disc_cache: tuple[int, tuple[np.ndarray, np.ndarray]] | None = None

    def _object_pose(self) -> tuple[np.ndarray, np.ndarray]:
        """Object world position and rotation (from the kinematics of the current state)."""
        b = self._object_body
        return self.data.xpos[b].copy(), self.data.xmat[b].reshape(3, 3).copy()

    def _reference_world(self) -> tuple[np.ndarray, np.ndarray]:
        """(21, 3) reference joint + fingertip positions and (16, 3, 3) rotations, world."""
        ref = self.references[self.ref_index]
        pos, rot = self._object_pose()
        local = np.concatenate([ref.joint_pos_obj, ref.fingertip_pos_obj]) + self._ref_noise
        return local @ rot.T + pos, rot @ self._ref_rot_obj[self.ref_index]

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
        dist = rng.uniform(*INIT_DISTANCE_RANGE)
        obj_xy = np.array([q[0], q[1] - dist])
        yaw = 0.0
        if self.noise:
            obj_xy += rng.uniform(-OBJECT_POS_NOISE, OBJECT_POS_NOISE, 2)
            yaw = rng.uniform(-OBJECT_YAW_NOISE, OBJECT_YAW_NOISE)
        hy = TABLE_HALF_SIZE[1]
        table_pos = np.array([obj_xy[0], obj_xy[1] - (hy - OBJECT_EDGE_OFFSET),
                              TABLE_HEIGHT - TABLE_HALF_SIZE[2]])  # fmt: skip
        d.mocap_pos[self._table_mocap] = table_pos
        z = TABLE_HEIGHT - float(self.object_asset.bounds[0][2]) + 1e-4
        q[self._obj_qadr : self._obj_qadr + 3] = [obj_xy[0], obj_xy[1], z]
        q[self._obj_qadr + 3 : self._obj_qadr + 7] = [np.cos(yaw / 2), 0.0, 0.0, np.sin(yaw / 2)]
        d.qpos[:] = q
        d.qvel[:] = 0.0
        d.ctrl[:] = np.clip(q[self._act_qpos], self._ctrl_lo, self._ctrl_hi)
        # Stage 1: weld the object where it was placed (eq_data[3:10] = fixed world pose).
        m.eq_data[self._fix_eq][3:10] = q[self._obj_qadr : self._obj_qadr + 7]
        d.eq_active[self._fix_eq] = 1 if self.stage == 1 else 0
        mujoco.mj_kinematics(m, d)
        self._obj_init = q[self._obj_qadr : self._obj_qadr + 3].copy()
        self.ref_index = int(rng.integers(len(self.references)))
        if self.noise:
            self._ref_noise = rng.uniform(-REFERENCE_NOISE, REFERENCE_NOISE, (21, 3))
        self.trajectory = self._make_trajectory(rng)
        self._wrist_hist[:] = d.xpos[self._body_ids[self._wrist]]

    def _make_trajectory(self, rng: np.random.Generator) -> Trajectory:
        ref_pos, _ = self._reference_world()
        wrist0 = ref_pos[0]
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
        k = self.kinematics()
        wrist = k.pos[self._wrist]
        self._wrist_hist = np.roll(self._wrist_hist, -1, axis=0)
        self._wrist_hist[-1] = wrist
        traj = self.trajectory
        if self.target_index < len(traj) and target_reached(
            wrist, traj.wrist_targets[self.target_index], self.reward_config.target_reached_radius
        ):
            self.n_success += 1
            self.target_index += 1

    def _targets(self) -> tuple[np.ndarray, np.ndarray]:
        i = min(self.target_index, len(self.trajectory) - 1)
        return self.trajectory.root_targets[i], self.trajectory.wrist_targets[i]

    def _state(self) -> dict[str, Any]:
        """Everything features and rewards of this step need, computed once per step."""
        if self._state_cache_version == self._state_version:
            return self._cache
        k = self.kinematics()
        obj_pos, obj_rot = self._object_pose()
        v = self.data.qvel[self._obj_vadr : self._obj_vadr + 6]
        ref_pos, ref_rot = self._reference_world()
        forces = self.contact_forces()
        contacts = self.hand_object_contacts()
        target_contacts = self.references[self.ref_index].target_contacts.astype(bool)
        root_t, wrist_t = self._targets()
        wrist = k.pos[self._wrist]
        table = self.data.geom_xpos[self._table_geom]
        table_rot = self.data.geom_xmat[self._table_geom].reshape(3, 3)
        state = {
            "kin": k, "obj_pos": obj_pos, "obj_rot": obj_rot, "obj_linvel": v[:3].copy(),
            "obj_angvel": v[3:].copy(), "ref_pos": ref_pos, "ref_rot": ref_rot,
            "forces": forces, "contacts": contacts, "target_contacts": target_contacts,
            "root_target": root_t, "wrist_target": wrist_t,
            "wrist_table": wrist_table_distance(wrist, table, table_rot,
                                                self.model.geom_size[self._table_geom]),
            "phase": phase_of(wrist, obj_pos, self._obj_init,
                              bool(np.any(contacts & target_contacts)), self.n_success),
        }  # fmt: skip
        self._cache, self._state_cache_version = state, self._state_version
        return state

    def _observation(self) -> np.ndarray:
        s = self._state()
        k = s["kin"]
        hand = self._hand_idx
        hoi = hoi_features(
            root_pos=k.pos[0], root_rot=k.rot[0], obj_pos=s["obj_pos"], obj_rot=s["obj_rot"],
            obj_linvel=s["obj_linvel"], obj_angvel=s["obj_angvel"], hand_pos=k.pos[hand],
            hand_rot=k.rot[hand], ref_hand_pos=s["ref_pos"][:16], ref_hand_rot=s["ref_rot"],
            target_contacts=s["target_contacts"], contacts=s["contacts"],
            root_target=s["root_target"], wrist_target=s["wrist_target"],
            contact_forces=s["forces"], wrist_table=s["wrist_table"], phase=s["phase"],
        )  # fmt: skip
        body = body_features(k.pos[:22], k.rot[:22], k.linvel[:22], k.angvel[:22])
        hand_f = hand_features(k.pos[hand], k.rot[hand], k.angvel[hand], k.rot[self._elbow],
                               k.angvel[self._elbow])  # fmt: skip
        return np.concatenate([hoi, body, hand_f])

    def _disc_parts(self) -> tuple[np.ndarray, np.ndarray]:
        if self._disc_cache is not None and self._disc_cache[0] == self._state_version:
            return self._disc_cache[1]
        k = self.kinematics()
        hand = self._hand_idx
        body = body_disc_features(k.pos[:22], k.rot[:22], k.linvel[:22], k.angvel[:22])
        hand_d = hand_disc_features(k.pos[hand], k.rot[hand], k.angvel[hand],
                                    self.fingertip_positions(), k.rot[self._elbow],
                                    k.angvel[self._elbow])  # fmt: skip
        self._disc_cache = (self._state_version, (body, hand_d))
        return body, hand_d

    def _disc_obs(self) -> np.ndarray:
        return np.concatenate(self._disc_parts())

    def _reward(self) -> tuple[float, dict[str, float]]:
        s = self._state()
        k = s["kin"]
        hand = self._hand_idx
        joint_pos = np.concatenate([k.pos[hand], self.fingertip_positions()])
        total, terms = hoi_task_reward(
            joint_pos=joint_pos, ref_joint_pos=s["ref_pos"], hand_rot=k.rot[hand],
            ref_hand_rot=s["ref_rot"], target_contacts=s["target_contacts"],
            contacts=s["contacts"], prev_contacts=self._prev_contacts,
            hand_forces=s["forces"][CONTACT_HAND_INDICES],
            table_force=s["forces"][CONTACT_TABLE_INDEX], object_mass=self.object_asset.mass,
            root_pos=k.pos[0], wrist_pos=k.pos[self._wrist], root_target=s["root_target"],
            wrist_target=s["wrist_target"], n_success=self.n_success,
            object_linvel=s["obj_linvel"], wrist_history=self._wrist_hist, dt=1.0 / POLICY_HZ,
            config=self.reward_config,
        )  # fmt: skip
        self._prev_contacts = s["contacts"].copy()
        return total, terms

    def _reward_keys(self) -> tuple[str, ...]:
        return ("reward_position", "reward_orientation", "reward_contact_mask",
                "reward_contact_force", "reward_contact_table", "reward_trajectory_root",
                "reward_trajectory_wrist", "reward_trajectory_success",
                "reward_object_velocity", "reward_jerk")  # fmt: skip

    def object_dropped(self) -> bool:
        """Whether the object fell below the table top (by ``DROP_MARGIN``) or to the floor."""
        z = self.data.qpos[self._obj_qadr + 2]
        bottom = z + float(self.object_asset.bounds[0][2])
        return bool(bottom < TABLE_HEIGHT - DROP_MARGIN or bottom < 0.02)

    def _terminated(self) -> bool:
        d = self.data
        fallen = humanoid_fallen(
            d.xpos[self._body_ids[0]][2], d.xpos[self._body_ids[self._head]][2], DEFAULT_HEIGHT
        )
        return fallen or self.object_dropped()

    def _step_info(self) -> dict[str, Any]:
        body, hand = self._disc_parts()
        s = self._state()
        return {"disc_obs_body": body, "disc_obs_hand": hand, "phase": float(s["phase"]),
                "n_success": self.n_success, "target_index": self.target_index,
                "object_dropped": self.object_dropped()}  # fmt: skip
