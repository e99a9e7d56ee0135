"""``HandPrior-v0``: the detached right hand for training the hand skill prior.

The manual is the class docstring: ``help(gym.make("hoi_envs:HandPrior-v0").unwrapped)``.
"""

from __future__ import annotations

from dataclasses import dataclass

import mujoco
import numpy as np
from gymnasium import spaces

from hoi_envs.envs.base import HumanoidEnv
from hoi_envs.envs.frame import StateFrame
from hoi_envs.envs.prior_steps import HandPriorPlan
from hoi_envs.grasp.hand_poses import SYNERGY_POSES, synergy_matrix
from hoi_envs.task.features import HAND_DISC_FEATURES_SIZE, HAND_FEATURES_STRUCTURE
from hoi_envs.util.rendering import DEFAULT_RENDER_SIZE
from smplx_assets.contact import DEFAULT_CONTACT_MODEL
from smplx_assets.scene import SceneConfig

DEFAULT_RESET_NOISE: float = 0.1
"""Uniform noise (rad) added to the reference hand pose at reset (ours)."""

START_POSE_SETS: tuple[str, ...] = ("synergy", "synergy+grasp")
"""Named sets of starting poses: the synergy poses, or those and the grasp clips' frames."""

GRASP_START_EVERY: int = 4
"""``"synergy+grasp"`` takes every this many frames of each grasp clip (30 Hz): 7.5 poses
per second of rest, pre-shape, closing, holding and opening."""


def start_poses(name: str, actuator_names: tuple[str, ...], model: mujoco.MjModel) -> np.ndarray:
    """The ``(N, 48)`` starting poses of a named set (:data:`START_POSE_SETS`).

    Raises:
        ValueError: An unknown name (lists the valid ones).
    """
    if name not in START_POSE_SETS:
        raise ValueError(f"reference_poses {name!r} is not one of {START_POSE_SETS} or an array")
    poses = synergy_matrix(actuator_names)
    if name == "synergy":
        return poses
    from hoi_envs.motion.library import GRASP_GROUP, grasp_clip_objects

    key = (name, actuator_names, tuple(o.label for o in grasp_clip_objects()))
    if key not in _START_POSES:
        from hoi_envs.motion.states import reference_states

        qpos, _ = reference_states(model, "hand", (GRASP_GROUP,))
        act_qpos = model.jnt_qposadr[model.actuator_trnid[:, 0]]
        grasp = qpos[::GRASP_START_EVERY][:, act_qpos]
        grasp.setflags(write=False)
        _START_POSES[key] = grasp
    return np.concatenate((poses, _START_POSES[key]))


_START_POSES: dict[tuple[str, tuple[str, ...], tuple[str, ...]], np.ndarray] = {}
"""Grasp-clip starting poses per set, actuator layout and grasp-group objects, converted
once per process (about 1 s; every env of a vectorised run would otherwise convert the same
clips again)."""


@dataclass(slots=True)
class HandPriorSnapshot:
    """What one step of ``HandPrior-v0`` reads from the post-step state, computed once."""

    obs: np.ndarray
    """``phi_h`` (192)."""
    disc_obs: np.ndarray
    """``phi_h^D`` (159)."""


class HandPriorEnv(HumanoidEnv):
    """The detached right hand, wrist fixed in space.

    ## Description
    The right hand detached from the body, its wrist fixed in space, wrist rotation and
    fingers actuated, finger self-collision on (paper section 4.1, appendix B.1). There is no
    task reward: the style and skill rewards come from the agents layer (AMP discriminator and
    ASE encoder on ``info["disc_obs"]``).

    ## Action space
    ``Box(-1, 1, (48,))``: residuals of the 48 hand hinges (right wrist + 15 fingers, x 3, in
    actuator order). Wrist: target = centre of limits + half range x a; fingers: target =
    current angle + ``FINGER_RESIDUAL_SCALE`` x half range x a (paper section 3.1).

    ## Observation space
    ``phi_h`` (192), see :func:`hoi_envs.task.features.hand_features`:

    | block | size |
    |---|---|
    | ``hand_local_rot`` | 96 (16 x 6D, parent-relative; the wrist relative to the fixed mount) |
    | ``hand_local_angvel`` | 48 (16 x 3) |
    | ``hand_joint_pos`` | 48 (16 x 3, wrist frame) |

    ``info["disc_obs"]`` is ``phi_h^D`` (159): the same with the 5 fingertip positions instead of
    the 16 joints.

    ## Rewards
    ``reward = 0`` (``info`` carries no task terms).

    ## Starting state
    A reference hand pose (hinge angles, 48) drawn from ``reference_poses`` (default
    :data:`hoi_envs.grasp.hand_poses.SYNERGY_POSES`) plus uniform noise of ``reset_noise`` rad,
    clipped to the joint limits; zero velocity.

    ``reference_poses`` names a set (:data:`START_POSE_SETS`): ``"synergy"``, the synergy
    poses, or ``"synergy+grasp"``, those and every 4th frame of the motion library's grasp
    clips (rest, pre-shape, closing, holding, opening around synthesised grasps).

    ## Episode end
    Never terminates by itself (time limit from the registration: 300 steps = 10 s), except on
    physics divergence (``info["sim_unstable"]``).

    ## Arguments
    | argument | default | meaning |
    |---|---|---|
    | ``reference_poses`` | ``"synergy"`` | ``(N, 48)`` hinge angles to start from, or a set |
    | ``reset_noise`` | 0.1 | uniform noise (rad) on the starting pose |
    | ``render_mode``, ``width``, ``height`` | None, 640, 480 | rendering |
    | ``contact_model`` | ``DEFAULT_CONTACT_MODEL`` | by name (:mod:`smplx_assets.contact`) |

    See also :mod:`hoi_envs.envs.base` (PD control, divergence).

    ``contact_model`` names the contact settings (cones, no-slip pass, hand and object contact
    parameters); ``"legacy"`` replays checkpoints trained before they were chosen by
    measurement.

    ## Version history
    * v0: initial version.
    * v0, revised (same id, same dynamics and features): divergence on the velocity norm.
    """

    variant = "hand"

    def __init__(
        self,
        reference_poses: np.ndarray | str | None = None,
        reset_noise: float = DEFAULT_RESET_NOISE,
        render_mode: str | None = None,
        width: int = DEFAULT_RENDER_SIZE[0],
        height: int = DEFAULT_RENDER_SIZE[1],
        contact_model: str = DEFAULT_CONTACT_MODEL,
    ) -> None:
        scene = SceneConfig(
            variant="hand", floor=False, hand_self_collision=True, contact=contact_model
        )
        super().__init__(
            scene=scene,
            render_mode=render_mode,
            width=width,
            height=height,
            reference_poses=reference_poses,
            reset_noise=reset_noise,
        )
        if reference_poses is None or isinstance(reference_poses, str):
            poses = start_poses(reference_poses or "synergy", self.actuator_names, self.model)
        else:
            poses = np.asarray(reference_poses, dtype=np.float64)
        if poses.ndim != 2 or poses.shape[1] != self.model.nu or not np.all(np.isfinite(poses)):
            raise ValueError(
                f"reference_poses must be a finite (N, {self.model.nu}) array of hinge angles, "
                f"got shape {poses.shape}"
            )
        if reset_noise < 0:
            raise ValueError(f"reset_noise must be >= 0, got {reset_noise}")
        self.reference_poses = np.clip(poses, self._ctrl_lo, self._ctrl_hi)
        self.reset_noise = float(reset_noise)
        self.observation_structure = dict(HAND_FEATURES_STRUCTURE)
        n = sum(self.observation_structure.values())
        self.observation_space = spaces.Box(-np.inf, np.inf, shape=(n,), dtype=np.float64)
        self.disc_obs_dim = HAND_DISC_FEATURES_SIZE
        # NOTE: data.xmat is all zeros until the first kinematics pass: compute it first.
        mujoco.mj_kinematics(self.model, self.data)
        self._mount_rot = self.data.xmat[self.model.body("hand_mount").id].reshape(3, 3).copy()
        if not np.allclose(self._mount_rot @ self._mount_rot.T, np.eye(3), atol=1e-9):
            raise RuntimeError("hand mount rotation is not a rotation matrix")
        self._frame = StateFrame(self.data, HandPriorPlan.FIELDS)
        self._step_plan = self.step_plan(self._frame)

    def step_plan(self, frame: StateFrame) -> HandPriorPlan:
        """The step's features on ``frame`` (a frame of this model's data; batchable).

        16 parent-relative joints (the wrist's parent: the fixed mount, whose angular
        velocity is zero), then the joints and fingertips in the wrist frame.
        """
        mount = self.model.body("hand_mount").id
        return HandPriorPlan(frame, self._body_ids, mount, self._tip_sites)

    def _reset_task(self) -> None:
        i = self.np_random.integers(len(self.reference_poses))
        pose = self.reference_poses[i] + self.np_random.uniform(
            -self.reset_noise, self.reset_noise, self.model.nu
        )
        pose = self._clip_ctrl(pose)
        self.data.qpos[self._act_qpos] = pose
        self.data.qvel[:] = 0.0
        self.data.ctrl[:] = pose

    def _snapshot(self) -> HandPriorSnapshot:
        return HandPriorSnapshot(*self._step_plan.features(self._frame.array()))

    def _observation_of(self, snap: HandPriorSnapshot) -> np.ndarray:
        return snap.obs


__all__ = ["SYNERGY_POSES", "HandPriorEnv", "HandPriorSnapshot"]
