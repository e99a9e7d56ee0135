"""The simulation core shared by the three environments.

:class:`HumanoidEnv` owns the model, the data and the renderer (through Gymnasium's
``MujocoEnv``) and adds what every task needs: PD targets from residual actions, the
kinematic arrays the pure feature functions take (:class:`Kinematics`), net contact
forces per humanoid body + object + table (39 values), and robust stepping (clipped
actions, a clear error for non-finite ones, divergence ends the episode with
``info["sim_unstable"] = True``). Tasks override a small set of methods:
``_reset_task``, ``_observation``, ``_disc_obs``, ``_reward`` and ``_terminated``.

PD control (paper section 3.1): target = reference + residual. The body reference is set by
``pd_reference`` (:data:`PD_REFERENCES`): ``"limits_centre"`` (the paper's) is the centre of
the joint limits, ``"standing"`` the standing pose (:data:`STANDING_POSE`); the residual
spans the half range (``target = reference + half_range * a``, ``a`` in [-1, 1], clipped
to the limits). The finger reference is the current finger pose and the residual is
``FINGER_RESIDUAL_SCALE`` of the half range per policy step. Physics at 120 Hz, policy at
30 Hz: ``FRAME_SKIP = 4``.

Models are generated MJCF, written once per content hash to the cache
(``HOI_CACHE_DIR``/models, default ``~/.cache/hoi/models``) so that ``MujocoEnv`` can load
them from a file and a user can open exactly the model an env ran.
"""

from __future__ import annotations

import hashlib
import math
from dataclasses import dataclass
from pathlib import Path
from typing import Any, ClassVar

import mujoco
import numpy as np
from gymnasium import spaces
from gymnasium.envs.mujoco import MujocoEnv
from gymnasium.utils import EzPickle

from hoi_envs.task.features import CONTACT_BODIES, N_CONTACT_BODIES
from hoi_envs.util.io import cache_dir, write_text
from hoi_envs.util.rendering import DEFAULT_RENDER_SIZE
from smplx_assets.humanoid.body import DEFAULT_HEIGHT
from smplx_assets.humanoid.mjcf import PHYSICS_TIMESTEP, to_xml
from smplx_assets.humanoid.skeleton import FINGERTIPS, HAND_JOINTS, HUMANOID_JOINTS
from smplx_assets.scene import SceneConfig, scene_mjcf

POLICY_HZ: int = 30
"""Policy rate (Hz), as the paper (section 3.3)."""

FRAME_SKIP: int = round(1.0 / (POLICY_HZ * PHYSICS_TIMESTEP))
"""Physics steps per policy step: 120 Hz / 30 Hz = 4."""

FINGER_RESIDUAL_SCALE: float = 0.25
"""Finger residual per policy step as a fraction of the joint's half range (ours: the
paper sets the finger reference to the current pose and does not give the residual's
scale; a quarter of the half range lets a finger cross its range in ~8 steps = 0.27 s)."""

QVEL_LIMIT: float = 1e4
"""A step whose velocity norm ``|qvel|`` exceeds this counts as diverged (ends the episode)."""
_YZX = np.array([1, 2, 0])
_ZXY = np.array([2, 0, 1])

PD_REFERENCES: tuple[str, ...] = ("limits_centre", "standing")
"""Body PD references: ``"limits_centre"`` (the paper's: zero action is the centre of the
joint limits, a deep crouch for this skeleton) or ``"standing"`` (zero action holds
:data:`STANDING_POSE`; ASE centres its joints at the rest pose likewise)."""
DEFAULT_PD_REFERENCE: str = "limits_centre"
"""The paper's PD reference (section 3.1)."""

STANDING_POSE: dict[str, float] = {"left_shoulder_z": -1.25, "right_shoulder_z": 1.25}
"""Hinge angles (rad) of the standing pose, the default starting pose of the body envs:
the T-pose with the arms lowered; hinges not listed are 0."""

FALL_PELVIS_HEIGHT: float = 0.35
"""Fall rule: pelvis height below this fraction of the body height (0.6 m at 1.70 m)."""
FALL_HEAD_HEIGHT: float = 0.55
"""Fall rule: head height below this fraction of the body height (0.94 m at 1.70 m)."""


def humanoid_fallen(pelvis_z: Any, head_z: Any, height: float = DEFAULT_HEIGHT) -> Any:
    """The fall rule of both body envs.

    Fallen: the pelvis below ``FALL_PELVIS_HEIGHT`` or the head below ``FALL_HEAD_HEIGHT``
    (fractions of the body ``height``); a fallen or kneeling body crosses both, swaying
    does not. A bool for scalar heights, a bool array for arrays of them (one per state).
    """
    if np.ndim(pelvis_z) or np.ndim(head_z):
        return (np.less(pelvis_z, FALL_PELVIS_HEIGHT * height)
                | np.less(head_z, FALL_HEAD_HEIGHT * height))  # fmt: skip
    return bool(pelvis_z < FALL_PELVIS_HEIGHT * height or head_z < FALL_HEAD_HEIGHT * height)


def _as_slice(idx: np.ndarray) -> slice | np.ndarray:
    """``idx`` as a slice where it is a contiguous ascending range (a view, not a copy)."""
    if len(idx) and np.all(np.diff(idx) == 1):
        return slice(int(idx[0]), int(idx[-1]) + 1)
    return idx


def write_model_file(xml: str) -> Path:
    """Write an MJCF text once per content hash (atomically); returns its path."""
    digest = hashlib.sha256(xml.encode()).hexdigest()[:20]
    path = cache_dir("models") / f"{digest}.xml"
    if not path.exists():
        write_text(path, xml)
    return path


@dataclass
class Kinematics:
    """World-frame kinematics of the humanoid's bodies (joint frames).

    Attributes:
        pos: ``(J, 3)`` positions, ``J`` bodies in :attr:`HumanoidEnv.joint_names` order.
        rot: ``(J, 3, 3)`` rotation matrices.
        linvel: ``(J, 3)`` linear velocities of the joint origins.
        angvel: ``(J, 3)`` angular velocities.
    """

    pos: np.ndarray
    rot: np.ndarray
    linvel: np.ndarray
    angvel: np.ndarray


class HumanoidEnv(MujocoEnv, EzPickle):
    """Base of the three environments (not registered itself).

    Subclasses set :attr:`variant`, build a :class:`~smplx_assets.scene.SceneConfig` in
    :meth:`_scene_config`, and implement the task methods.
    """

    metadata: ClassVar[dict[str, Any]] = {
        "render_modes": ["human", "rgb_array", "depth_array", "rgbd_tuple"],
        "render_fps": POLICY_HZ,
    }
    variant: ClassVar[str] = "full"
    disc_obs_dim: int
    """Size of ``info["disc_obs"]`` (set by each task)."""

    def __init__(
        self,
        *,
        scene: SceneConfig,
        frame_skip: int = FRAME_SKIP,
        render_mode: str | None = None,
        width: int = DEFAULT_RENDER_SIZE[0],
        height: int = DEFAULT_RENDER_SIZE[1],
        camera_name: str | None = None,
        pd_reference: str | None = None,
        **ezpickle_kwargs: Any,
    ) -> None:
        if pd_reference is not None:  # a task argument: pickled with the others
            ezpickle_kwargs["pd_reference"] = pd_reference
        pd_reference = DEFAULT_PD_REFERENCE if pd_reference is None else pd_reference
        if pd_reference not in PD_REFERENCES:
            raise ValueError(
                f"pd_reference must be one of {', '.join(map(repr, PD_REFERENCES))}, "
                f"got {pd_reference!r}"
            )
        EzPickle.__init__(self, render_mode=render_mode, width=width, height=height,
                          **ezpickle_kwargs)  # fmt: skip
        self._scene = scene
        model_file = write_model_file(to_xml(scene_mjcf(scene)))
        MujocoEnv.__init__(
            self,
            str(model_file),
            frame_skip,
            observation_space=None,
            render_mode=render_mode,
            width=width,
            height=height,
            camera_name=camera_name,
            default_camera_config={"trackbodyid": 1, "distance": 3.5, "elevation": -15.0,
                                   "azimuth": 135.0, "lookat": np.array([0.0, 0.0, 0.9])},
        )  # fmt: skip
        m = self.model
        self._index_model()
        lo, hi = m.actuator_ctrlrange.T.copy()
        self._ctrl_lo, self._ctrl_hi = lo, hi
        self._centre = 0.5 * (lo + hi)
        self._half = 0.5 * (hi - lo)
        names = [mujoco.mj_id2name(m, mujoco.mjtObj.mjOBJ_ACTUATOR, i) for i in range(m.nu)]
        self.actuator_names = tuple(names)
        self._is_finger = np.array([n[:-2] in HAND_JOINTS[1:] for n in names])
        self._act_qpos = m.jnt_qposadr[m.actuator_trnid[:, 0]]
        self.standing_hinges = np.clip([STANDING_POSE.get(n, 0.0) for n in names], lo, hi)
        """Hinge angles of :data:`STANDING_POSE` in actuator order (clipped to the limits)."""
        self.pd_reference = pd_reference
        self._pd_offset = self._centre if pd_reference == "limits_centre" else self.standing_hinges
        self.action_space = spaces.Box(-1.0, 1.0, shape=(m.nu,), dtype=np.float32)
        fingers = np.flatnonzero(self._is_finger)
        self._finger_act = _as_slice(fingers) if len(fingers) else None
        self._finger_qpos = _as_slice(self._act_qpos[fingers])
        self._finger_step = FINGER_RESIDUAL_SCALE * self._half[fingers]
        # pd_targets as scale * a + base: the half range and the offset of the body hinges,
        # the finger step and the current angle of the fingers.
        self._pd_scale = self._half.copy()
        self._pd_scale[fingers] = self._finger_step
        body = np.flatnonzero(~self._is_finger)
        self._body_act = _as_slice(body)
        self._pd_body_offset = self._pd_offset[body]
        self._action_buf = np.empty(m.nu)
        # NOTE: data.warning.number is a view of MjData's counters: read it once.
        self._warning_counts = self.data.warning.number
        self._warnings_seen = self._warning_counts.tobytes()

    # ------------------------------------------------------------------ model indexing
    def _index_model(self) -> None:
        m = self.model
        present = [
            n for n in HUMANOID_JOINTS if mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_BODY, n) >= 0
        ]
        self.joint_names = tuple(present)
        self._body_ids = np.array([m.body(n).id for n in present])
        self._tip_sites = np.array([m.site(n).id for n in FINGERTIPS])
        contact_ids = []
        for name in CONTACT_BODIES:
            contact_ids.append(mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_BODY, name))
        self._contact_body_ids = np.array(contact_ids)
        self._all_contact_bodies = bool(np.all(self._contact_body_ids >= 0))
        obj = mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_BODY, "object")
        self._object_body = obj
        body = {n: i for n, i in zip(present, self._body_ids)}
        self._pelvis_id, self._head_id = body.get("pelvis", -1), body.get("head", -1)
        self._height = DEFAULT_HEIGHT
        roots = np.unique(m.body_rootid[self._body_ids])
        self._root_com = int(roots[0]) if len(roots) == 1 else m.body_rootid[self._body_ids]
        # Geom -> hand index (0..15) for hand-object contact detection, -1 elsewhere.
        self._geom_hand = np.full(m.ngeom, -1, dtype=int)
        for k, joint in enumerate(HAND_JOINTS):
            bid = mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_BODY, joint)
            if bid >= 0:
                self._geom_hand[m.geom_bodyid == bid] = k
        is_object = m.geom_bodyid == obj if obj >= 0 else np.zeros(m.ngeom, bool)
        # Geom pair (flat: ngeom * g1 + g2) -> the hand index of a hand-object pair (either
        # order); the other pairs point at a spare slot past the 16 hand bodies.
        none = len(HAND_JOINTS)
        pair = np.full((m.ngeom, m.ngeom), none, dtype=np.intp)
        hand = np.flatnonzero(self._geom_hand >= 0)
        obj_geoms = np.flatnonzero(is_object)
        pair[np.ix_(hand, obj_geoms)] = self._geom_hand[hand, None]
        pair[np.ix_(obj_geoms, hand)] = self._geom_hand[None, hand]
        self._hand_object_pair = pair.ravel()
        self._geom_pair_stride = np.array([m.ngeom, 1])
        # Geom pair (flat) -> whether it is the object against a support: a geom of neither
        # the humanoid nor the object (the floor, the table).
        humanoid = np.isin(m.body_rootid[m.geom_bodyid], m.body_rootid[self._body_ids])
        support = np.flatnonzero(~humanoid & ~is_object)
        on_support = np.zeros((m.ngeom, m.ngeom), dtype=bool)
        on_support[np.ix_(obj_geoms, support)] = on_support[np.ix_(support, obj_geoms)] = True
        self._object_support_pair = on_support.ravel()

    @property
    def actuator_qpos_index(self) -> np.ndarray:
        """``(nu,)`` ``qpos`` address of each actuator's hinge, in actuator order (a copy)."""
        return self._act_qpos.copy()

    @property
    def pd_offset(self) -> np.ndarray:
        """``(nu,)`` the reference of the body residuals (rad; a copy).

        The PD target of a zero action for each non-finger hinge: the centre of the limits or
        :attr:`standing_hinges` (``pd_reference``). Finger targets are residuals around the
        current finger angles and do not use it.
        """
        return self._pd_offset.copy()

    @property
    def half_range(self) -> np.ndarray:
        """``(nu,)`` half of each actuator's control range (rad; a copy).

        A body residual of 1 moves the PD target this far from :attr:`pd_offset`.
        """
        return self._half.copy()

    @property
    def body_height(self) -> float:
        """Body height (m) the fall rule scales with (:func:`humanoid_fallen`)."""
        return self._height

    def standing_qpos(self) -> np.ndarray:
        """``qpos`` of the standing pose: ``qpos0`` with :attr:`standing_hinges`."""
        q = self.model.qpos0.copy()
        q[self._act_qpos] = self.standing_hinges
        return q

    # ------------------------------------------------------------------ control
    def pd_targets(self, action: np.ndarray) -> np.ndarray:
        """PD targets from a residual action in [-1, 1] (see module docstring)."""
        return self._pd_targets_into(np.asarray(action, dtype=np.float64), np.empty(self.model.nu))

    def _pd_targets_into(
        self, a: np.ndarray, out: np.ndarray, qpos: np.ndarray | None = None
    ) -> np.ndarray:
        """:meth:`pd_targets` of ``a`` written into ``out`` (e.g. ``data.ctrl``).

        ``qpos`` (default: the current ``data.qpos``) gives the finger angles the finger
        residuals are added to; ``a``, ``out`` and ``qpos`` may carry a leading batch axis
        (``(n, nu)`` actions and targets with ``(n, nq)`` positions: one row per state).
        """
        np.multiply(self._pd_scale, a, out=out)
        f = self._finger_act
        if f is None:
            out += self._pd_offset
        else:
            q = self.data.qpos if qpos is None else qpos
            out[..., self._body_act] += self._pd_body_offset
            out[..., f] += q[..., self._finger_qpos]
        return np.minimum(np.maximum(out, self._ctrl_lo, out=out), self._ctrl_hi, out=out)

    @property
    def finger_actuators(self) -> np.ndarray:
        """Actuator indices of the finger hinges (empty for a model without a hand)."""
        return np.flatnonzero(self._is_finger)

    def finger_action_to(self, target: np.ndarray) -> np.ndarray:
        """Finger residuals that move the finger PD targets towards ``target`` this step.

        A finger's PD target is its current angle plus at most one finger step
        (``FINGER_RESIDUAL_SCALE`` of its half range): the residual is the step to ``target``
        in those units, clipped to [-1, 1] (exactly ``target`` once it lies within a step).

        Args:
            target: ``(n_fingers,)`` hinge angles (rad) in :attr:`finger_actuators` order.
        """
        q = self.data.qpos[self._finger_qpos]
        return np.clip((np.asarray(target, dtype=np.float64) - q) / self._finger_step, -1.0, 1.0)

    def _clip_ctrl(self, x: np.ndarray) -> np.ndarray:
        """``x`` clipped to the actuators' control ranges (a new array)."""
        return np.minimum(np.maximum(x, self._ctrl_lo), self._ctrl_hi)

    def _check_action(self, action: Any) -> np.ndarray:
        """The action clipped to [-1, 1] as float64 (a buffer reused by every step)."""
        a = action if isinstance(action, np.ndarray) else np.asarray(action, dtype=np.float64)
        if a.shape != (self.model.nu,):
            raise ValueError(f"action must have shape ({self.model.nu},), got {a.shape}")
        # NOTE: one reduction instead of isfinite().all() on the hot path; a sum of finite
        # values that overflows is checked element-wise below, so no finite action is refused.
        if not math.isfinite(np.add.reduce(a)) and not np.all(np.isfinite(a)):
            bad = np.flatnonzero(~np.isfinite(a))[:5].tolist()
            raise ValueError(f"action contains non-finite values at indices {bad}")
        # Clip and convert to float64 in one pass (a.clip's Python wrapper costs ~1 us).
        return np.minimum(np.maximum(a, -1.0, out=self._action_buf), 1.0, out=self._action_buf)

    def _step_mujoco_simulation(self, ctrl, n_frames) -> None:
        m, d = self.model, self.data
        d.ctrl[:] = ctrl
        mujoco.mj_step(m, d, nstep=n_frames)
        self._after_physics()

    def _after_physics(self) -> None:
        m, d = self.model, self.data
        if self.uses_contact_forces:
            mujoco.mj_rnePostConstraint(m, d)  # cfrc_ext of the last substep
        # Bring positions and velocities to the post-step state (no collision/constraints).
        mujoco.mj_kinematics(m, d)
        mujoco.mj_comPos(m, d)
        mujoco.mj_comVel(m, d)

    uses_contact_forces: ClassVar[bool] = False
    """Whether the task reads :meth:`contact_forces` (then each step computes ``cfrc_ext``)."""

    def _unstable(self) -> bool:
        # NOTE: iterating data.warning costs ~150 us per step and summing its counters ~2 us;
        # comparing their bytes with the last step's is ~0.5 us (counters only grow).
        d = self.data
        counts = self._warning_counts.tobytes()
        new = counts != self._warnings_seen
        self._warnings_seen = counts
        # NaN and inf fail every comparison, so "not (|qvel|^2 <= limit^2)" catches them too.
        v, q = d.qvel, d.qpos
        return new or not float(v @ v) <= QVEL_LIMIT * QVEL_LIMIT or not math.isfinite(q @ q)

    # ------------------------------------------------------------------ state extraction
    def kinematics(self) -> Kinematics:
        """World kinematics of the humanoid's bodies (:attr:`joint_names` order), current state."""
        return self._compute_kinematics()

    def _compute_kinematics(self) -> Kinematics:
        d = self.data
        ids = self._body_ids
        pos = d.xpos.take(ids, 0)
        rot = d.xmat.take(ids, 0).reshape(-1, 3, 3)
        cvel = d.cvel.take(ids, 0)
        # cvel is [angular, linear] about the subtree COM of each body's root body.
        angvel = cvel[:, :3]
        r = pos - d.subtree_com[self._root_com]
        # linvel = v + w x r (np.cross is slow for small arrays)
        linvel = cvel[:, 3:] + (angvel[:, _YZX] * r[:, _ZXY] - angvel[:, _ZXY] * r[:, _YZX])
        return Kinematics(pos, rot, linvel, angvel)

    def fingertip_positions(self) -> np.ndarray:
        """``(5, 3)`` world positions of the fingertip sites."""
        return self.data.site_xpos[self._tip_sites].copy()

    def contact_forces(self) -> np.ndarray:
        """Net contact force magnitudes (39,): 37 humanoid bodies, object, table (N).

        From ``cfrc_ext`` (the force part), i.e. the sum of all contact forces on each body
        at the last substep. Bodies absent from the model read 0.
        """
        ids = self._contact_body_ids
        if self._all_contact_bodies:
            f = self.data.cfrc_ext[ids, 3:]
            return np.sqrt((f * f).sum(1))
        out = np.zeros(N_CONTACT_BODIES)
        ok = ids >= 0
        f = self.data.cfrc_ext[ids[ok], 3:]
        out[ok] = np.sqrt((f * f).sum(1))
        return out

    def hand_object_contacts(self) -> np.ndarray:
        """``(16,)`` bool: which hand bodies touch the object (from the contact list)."""
        out = np.zeros(len(HAND_JOINTS) + 1, dtype=bool)  # + the spare slot of other pairs
        n = self.data.ncon
        if n and self._object_body >= 0:
            pairs = self.data.contact.geom[:n] @ self._geom_pair_stride
            out[self._hand_object_pair.take(pairs)] = True
        return out[:-1]

    def object_supported(self) -> bool:
        """Whether the object touches a support, from the contact list.

        A support is any geom of neither the humanoid nor the object (the table, the floor).
        False without an object.
        """
        n = self.data.ncon
        if not n or self._object_body < 0:
            return False
        pairs = self.data.contact.geom[:n] @ self._geom_pair_stride
        return bool(self._object_support_pair.take(pairs).any())

    def _validate_init_qpos(self, init_qpos: Any) -> np.ndarray:
        """``init_qpos`` as a finite ``(N, nq)`` array (one row allowed as ``(nq,)``).

        Raises:
            ValueError: Naming the shape given and the one expected.
        """
        q = np.asarray(init_qpos, dtype=np.float64)
        if q.ndim == 1:
            q = q[None]
        if q.ndim != 2 or q.shape[1] != self.model.nq or len(q) == 0 or not np.all(np.isfinite(q)):
            raise ValueError(f"init_qpos must be a finite (N, {self.model.nq}) array of qpos rows, "
                             f"got shape {np.shape(init_qpos)}")  # fmt: skip
        return q

    def fallen(self) -> bool:
        """The fall rule (:func:`humanoid_fallen`) on the current state (body variants)."""
        xpos = self.data.xpos
        return humanoid_fallen(xpos[self._pelvis_id, 2], xpos[self._head_id, 2], self._height)

    # ------------------------------------------------------------------ gym API
    def step(self, action):
        """Advance one policy step (``FRAME_SKIP`` physics steps).

        Order: physics; divergence check; kinematics; task bookkeeping (:meth:`_after_step`);
        the step's snapshot (:meth:`_snapshot`, every quantity of the post-step state computed
        once); reward, termination and infos from the snapshot; bookkeeping after the reward
        (:meth:`_after_reward`); the observation.
        """
        a = self._check_action(action)
        m, d = self.model, self.data
        self._pd_targets_into(a, d.ctrl)
        mujoco.mj_step(m, d, nstep=self.frame_skip)
        self._after_physics()
        if self._unstable():
            obs = np.zeros(self.observation_space.shape, dtype=np.float64)
            info = {"sim_unstable": True, "disc_obs": self._zero_disc_obs()}
            info.update(dict.fromkeys(self.reward_keys, 0.0))
            return obs, 0.0, True, False, info
        self._after_step()
        snap = self._snapshot()
        reward, terms = self._reward(snap)
        terminated = self._terminated(snap)
        info = {"sim_unstable": False, "disc_obs": snap.disc_obs, **terms}
        info.update(self._step_info(snap))
        self._after_reward(snap)
        obs = self._observation_of(snap)
        if self.render_mode == "human":
            self.render()
        return obs, float(reward), bool(terminated), False, info

    def reset_model(self):
        """Reset the task (called by ``MujocoEnv.reset`` after ``mj_resetData``)."""
        self._warnings_seen = np.zeros_like(self._warning_counts).tobytes()
        self._reset_task()
        # NOTE: the position and velocity stages (kinematics, contacts, COM velocities) are
        # all the observation reads; the acceleration stages of mj_forward (actuation, the
        # constraint solver) only fill acc-level arrays the next mj_step recomputes (its
        # warm start is unchanged), at ~2/3 of a reset's MuJoCo time.
        mujoco.mj_fwdPosition(self.model, self.data)
        mujoco.mj_fwdVelocity(self.model, self.data)
        self._reset_snapshot = self._snapshot()
        return self._observation_of(self._reset_snapshot)

    def _get_reset_info(self) -> dict[str, Any]:
        snap = self._reset_snapshot
        return {"disc_obs": snap.disc_obs, "sim_unstable": False, **self._step_info(snap)}

    def current_observation(self) -> np.ndarray:
        """The observation of the current state (e.g. after :meth:`set_state`)."""
        return self._observation()

    def _observation(self) -> np.ndarray:
        """The observation of the current state (e.g. after :meth:`set_state`)."""
        return self._observation_of(self._snapshot())

    def _disc_obs(self) -> np.ndarray:
        """The discriminator features of the current state (e.g. after :meth:`set_state`)."""
        return self._snapshot().disc_obs

    # ------------------------------------------------------------------ task hooks
    reward_keys: ClassVar[tuple[str, ...]] = ()
    """The ``reward_<name>`` info keys of the task (all present on every step)."""

    def _reset_task(self) -> None:
        raise NotImplementedError

    def _after_step(self) -> None:
        """Task bookkeeping after the physics step and before the snapshot (optional)."""

    def _snapshot(self) -> Any:
        """Everything of the current state the task reads, computed once.

        Read from :attr:`data` after the physics and kinematics; has a ``disc_obs`` attribute.
        """
        raise NotImplementedError

    def _observation_of(self, snap: Any) -> np.ndarray:
        raise NotImplementedError

    def _zero_disc_obs(self) -> np.ndarray:
        return np.zeros(self.disc_obs_dim)

    def _reward(self, snap: Any) -> tuple[float, dict[str, float]]:
        """``(reward, terms)`` of the snapshot; no side effects."""
        return 0.0, {}

    def _terminated(self, snap: Any) -> bool:
        return False

    def _step_info(self, snap: Any) -> dict[str, Any]:
        return {}

    def _after_reward(self, snap: Any) -> None:
        """Task bookkeeping after the reward and infos, before the observation (optional)."""
