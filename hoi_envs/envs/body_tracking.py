"""``BodyTracking-v0``: the body prior's humanoid tracking reference clips (a motion tracker).

The manual is the class docstring: ``help(gym.make("hoi_envs:BodyTracking-v0").unwrapped)``.
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from typing import Any, Final

import mujoco
import numpy as np
from gymnasium import spaces
from gymnasium.utils import EzPickle

from hoi_envs.envs.base import POLICY_HZ
from hoi_envs.envs.body_prior import BodyPriorEnv, BodyPriorSnapshot
from hoi_envs.envs.tracking_reference import ReferenceBank
from hoi_envs.task.features import BODY_FEATURES_SIZE
from hoi_envs.task.rewards import BODY_PRIOR_REWARD_KEYS
from hoi_envs.task.tracking import (
    TRACK_HORIZON,
    TRACK_KEY_BODIES,
    TRACKING_REWARD_KEYS,
    TrackingRewardConfig,
    relative_key_positions,
    tracking_features,
    tracking_features_size,
    tracking_reward,
)
from hoi_envs.util.options import dataclass_option
from hoi_envs.util.rendering import DEFAULT_RENDER_SIZE
from smplx_assets.contact import DEFAULT_CONTACT_MODEL

DEFAULT_TRACKING_CLIPS: Final[tuple[str, ...]] = ("walk", "body")
"""The reference clips by default: the motion library's goal-directed walks and the default
body clips (standing, reaching at table height, bending, stepping, turning, walking to a
table and reaching): what the body prior is asked to do."""
RESIDUAL_SCALE: Final[float] = 0.5
"""An action of 1 moves a hinge's PD target this share of its half range away from the
reference's next angle (ours: the reference is the feed-forward, the policy corrects
around it; the body prior's residual, around the standing pose, spans the whole range)."""
TERMINATION_DISTANCE_M: Final[float] = 0.5
"""An episode ends when the root and key bodies are this far (mean, m, world) from the
reference's (ours; PHC ends at 0.25 m once trained, 0.5 m is lenient for a CPU budget)."""
ACTION_MODES: Final[tuple[str, ...]] = ("tracker", "prior")
"""Who acts: the tracker (residuals around the reference, the full observation) or a body
prior learning from it (``BodyPrior-v0``'s actions, observation and task reward)."""
TRACKING_RESET_NOISE: Final[float] = 0.02
"""Uniform noise (rad) on the starting hinge angles of a reference frame (ours)."""


def tracking_clips(spec: Sequence[str]) -> list:
    """The body clips of ``spec``, in order, at the policy rate.

    Each entry is a library group (every body clip in it), a library clip name, or a clip
    ``.npz`` file (``python -m hoi_envs.motion import bvh|amass ... --out DIR`` writes them);
    clips at another frame rate are resampled to :data:`~hoi_envs.envs.base.POLICY_HZ`.

    Raises:
        ValueError: An entry that is none of these, or names a hand clip or group.
    """
    from hoi_envs.motion.clip import load_npz, resample
    from hoi_envs.motion.library import ALL_GROUPS, GROUP_CATEGORY, list_clips, load_clip

    out = []
    for name in spec:
        if name in ALL_GROUPS:
            if GROUP_CATEGORY[name] != "body":
                raise ValueError(f"clip group {name!r} holds {GROUP_CATEGORY[name]} clips; "
                                 "tracking needs body clips")  # fmt: skip
            out += [load_clip(n) for n in list_clips("body", (name,))]
            continue
        if str(name).endswith(".npz"):
            clip = load_npz(name)
        else:
            try:
                clip = load_clip(name)
            except KeyError as exc:
                groups = ", ".join(g for g in ALL_GROUPS if GROUP_CATEGORY[g] == "body")
                raise ValueError(f"clips: {name!r} is neither a body clip group ({groups}), "
                                 "a clip of the library nor a clip .npz file") from exc  # fmt: skip
        if clip.category != "body":
            raise ValueError(f"clips: {name!r} is a {clip.category} clip; tracking needs "
                             "body clips")  # fmt: skip
        out.append(clip)
    return [c if abs(c.fps - POLICY_HZ) < 1e-9 else resample(c, POLICY_HZ) for c in out]


@dataclass(slots=True)
class TrackingSnapshot:
    """What one ``BodyTracking-v0`` step reads from the post-step state."""

    body: BodyPriorSnapshot
    """The body prior's features of the state (``phi_b``, the goal, ``phi_b^D``)."""
    tracker_obs: np.ndarray
    """The tracker's observation: ``phi_b``, the goal and the reference features."""
    terms: tuple[np.ndarray, ...]
    """The reward's error arrays (hinges, hinge velocities, key bodies, root, root velocity)."""
    error_m: float
    """Mean distance (m, world) of the root and key bodies from the reference's."""

    @property
    def disc_obs(self) -> np.ndarray:
        """``phi_b^D`` of the state."""
        return self.body.disc_obs


class BodyTrackingEnv(BodyPriorEnv):
    """The body prior's humanoid following reference clips: a motion tracker (ours).

    ## Description
    The ``body`` humanoid of ``BodyPrior-v0`` imitates reference clips frame by frame, as in
    DeepMimic and PHC: an episode starts at a random frame of a random clip (reference state
    initialisation) and each policy step should bring the body to the clip's next frame. The
    reference is the controller's feed-forward: the PD targets are the reference's next
    hinge angles plus the policy's residual, so the policy learns the corrections that keep
    the body on its feet and on the reference's path. This is the first stage of the
    tracking-first route to a walking body prior: the trained tracker teaches the latent
    body prior the walks.

    ## Action space
    ``Box(-1, 1, (57,))``: PD target = reference's next hinge angles + ``residual_scale`` x
    half range x a, clipped to the joint limits.

    ## Observation space
    ``BodyPrior-v0``'s observation (``phi_b`` and the goal, 325; the goal's root and wrist
    targets are the reference's root and wrist where its root next comes to rest, at most
    5 s ahead: :func:`~hoi_envs.envs.tracking_reference.goal_frames`) followed by the
    reference features (156, :func:`hoi_envs.task.tracking.tracking_features`): per frame of
    :data:`~hoi_envs.task.tracking.TRACK_HORIZON` the reference root and forward direction
    and the key-body pose error, then the next frame's hinge errors and root velocity.

    ## Rewards
    DeepMimic's imitation reward (:func:`hoi_envs.task.tracking.tracking_reward`): pose,
    joint velocity, key bodies, root position and root velocity terms, each
    ``w exp(-k err^2)``, in [0, 1] in total; ``info`` has every term and ``tracking_error_m``.

    ## Starting state
    A random frame of the reference clips with its velocity (the last frame of a clip
    excluded), hinges perturbed uniformly by ``reset_noise``; the clip's own world position.
    ``reset(options={"frame": i})`` starts at frame ``i`` (e.g. a clip's first,
    ``reference.starts[k]``).

    ## A student's view (``action_mode="prior"``)
    The same episodes seen and driven as ``BodyPrior-v0`` sees and drives them, for a body
    prior that learns the reference motions from a trained tracker: the action is the body
    prior's (PD target = standing pose + half range x a), the observation ``phi_b`` and the
    goal (325; the targets where the reference next comes to rest), the reward the body
    prior's task reward towards those targets (``BodyPrior-v0``'s reward keys). Every step's
    and reset's ``info`` adds ``tracker_obs`` (the tracker's observation of the state, 481)
    and ``tracker_offset`` (57): the tracker's action ``a_t`` commands what the body prior's
    action ``tracker_offset + residual_scale * a_t`` commands (clipped to [-1, 1]), so a
    tracker's actions become the student's labels (the trainers' ``env.teacher``).

    ## Episode end
    Terminates when the humanoid falls (``BodyPrior-v0``'s rule), when the root and key
    bodies are more than ``termination_distance`` m (mean) from the reference's, or on
    physics divergence; truncated when the clip runs out and by the registration's time
    limit (300 steps, 10 s).

    ## Arguments
    | argument | default |
    |---|---|
    | ``clips`` | :data:`DEFAULT_TRACKING_CLIPS`: library groups, clip names, clip ``.npz`` files |
    | ``residual_scale`` | :data:`RESIDUAL_SCALE` |
    | ``termination_distance`` | :data:`TERMINATION_DISTANCE_M` (m) |
    | ``reward_config`` | :class:`~hoi_envs.task.tracking.TrackingRewardConfig` or its fields |
    | ``reset_noise`` | :data:`TRACKING_RESET_NOISE` (rad) |
    | ``action_mode`` | ``"tracker"`` or ``"prior"`` (a student's view, above) |
    | ``render_mode``, ``width``, ``height`` | None, 640, 480 |
    | ``contact_model`` | ``DEFAULT_CONTACT_MODEL`` |

    ## Version history
    * v0: initial version.
    """

    reward_keys = TRACKING_REWARD_KEYS

    def __init__(
        self,
        clips: Sequence[str] = DEFAULT_TRACKING_CLIPS,
        residual_scale: float = RESIDUAL_SCALE,
        termination_distance: float = TERMINATION_DISTANCE_M,
        reward_config: TrackingRewardConfig | Mapping[str, Any] | None = None,
        reset_noise: float = TRACKING_RESET_NOISE,
        action_mode: str = "tracker",
        render_mode: str | None = None,
        width: int = DEFAULT_RENDER_SIZE[0],
        height: int = DEFAULT_RENDER_SIZE[1],
        contact_model: str = DEFAULT_CONTACT_MODEL,
    ) -> None:
        if isinstance(clips, str):
            clips = (clips,)
        if not 0 < residual_scale <= 2:
            raise ValueError(f"residual_scale must lie in (0, 2], got {residual_scale}")
        if action_mode not in ACTION_MODES:
            raise ValueError(f"action_mode must be one of {ACTION_MODES}, got {action_mode!r}")
        if not termination_distance > 0:
            raise ValueError(f"termination_distance must be > 0 m, got {termination_distance}")
        super().__init__(reset_noise=reset_noise, pd_reference="standing",
                         render_mode=render_mode, width=width, height=height,
                         contact_model=contact_model)  # fmt: skip
        EzPickle.__init__(self, clips=tuple(clips), residual_scale=residual_scale,
                          termination_distance=termination_distance, reward_config=reward_config,
                          reset_noise=reset_noise, action_mode=action_mode,
                          render_mode=render_mode, width=width,
                          height=height, contact_model=contact_model)  # fmt: skip
        self.tracking_reward_config = dataclass_option(TrackingRewardConfig, reward_config,
                                                       "reward_config")  # fmt: skip
        m = self.model
        self.reference = ReferenceBank.build(m, tracking_clips(clips), self._act_qpos,
                                             TRACK_KEY_BODIES)  # fmt: skip
        """The reference frames (:class:`~hoi_envs.envs.tracking_reference.ReferenceBank`)."""
        self._residual = residual_scale * self._half
        self.residual_scale = float(residual_scale)
        self.termination_distance = float(termination_distance)
        self._act_dof = m.jnt_dofadr[m.actuator_trnid[:, 0]]
        self._key_ids = np.array([m.body(n).id for n in TRACK_KEY_BODIES])
        self._root_id = int(self._body_ids[0])
        self._starts = np.flatnonzero(np.arange(self.reference.n_frames) < self.reference.clip_end)
        self._horizon = np.array(TRACK_HORIZON)
        self._ref_index = 0
        self._reset_frame: int | None = None
        self.action_mode = action_mode
        self._student = action_mode == "prior"
        if self._student:
            self.reward_keys = BODY_PRIOR_REWARD_KEYS
        else:
            size = tracking_features_size(m.nu)
            self.observation_structure = {**self.observation_structure, "reference": size}
        n = sum(self.observation_structure.values())
        self.observation_space = spaces.Box(-np.inf, np.inf, shape=(n,), dtype=np.float64)

    # ------------------------------------------------------------------ reference
    @property
    def tracker_observation_shape(self) -> tuple[int, ...]:
        """Shape of the tracker's observation (a student's ``info["tracker_obs"]``)."""
        return (BODY_FEATURES_SIZE + 6 + tracking_features_size(self.model.nu),)

    @property
    def reference_index(self) -> int:
        """The reference frame the current state is compared with."""
        return self._ref_index

    @property
    def reference_clip(self) -> str:
        """The name of the clip being tracked."""
        k = int(np.searchsorted(self.reference.starts, self._ref_index, side="right")) - 1
        return self.reference.names[k]

    def set_reference_frame(self, index: int, noise: bool = False) -> None:
        """Put the humanoid at reference frame ``index`` (with its velocity) and track on.

        Args:
            index: A frame of :attr:`reference`, not the last of its clip.
            noise: Perturb the hinges by ``reset_noise`` as a reset does.

        Raises:
            ValueError: ``index`` is out of range or the last frame of its clip.
        """
        ref = self.reference
        self._check_start(index, "reference frame")
        q = ref.qpos[index].copy()
        if noise:
            u = self.np_random.uniform(-self.reset_noise, self.reset_noise, self.model.nu)
            q[self._act_qpos] = self._clip_ctrl(q[self._act_qpos] + u)
        self.data.qpos[:] = q
        self.data.qvel[:] = ref.qvel[index]
        self._ref_index = int(index)
        mujoco.mj_kinematics(self.model, self.data)
        self._set_reference_targets()

    def _check_start(self, index: int, what: str) -> None:
        """Raise a ValueError naming ``what`` unless ``index`` is a starting frame."""
        ref = self.reference
        if not 0 <= index < ref.n_frames or index >= ref.clip_end[index]:
            raise ValueError(f"{what} {index} is not a starting frame (0..{ref.n_frames - 1}, "
                             "not the last frame of a clip)")  # fmt: skip

    def _next_frame(self) -> int:
        """The reference frame after the current one (held at its clip's last frame)."""
        i = self._ref_index
        return min(i + 1, int(self.reference.clip_end[i]))

    def _set_reference_targets(self) -> None:
        ref = self.reference
        j = int(ref.goal[self._ref_index])
        self._set_targets(np.array((ref.root[j], ref.wrist[j])))

    # ------------------------------------------------------------------ hooks
    def reset(self, *, seed: int | None = None, options: dict[str, Any] | None = None):
        """Reset; ``options={"frame": i}`` starts at reference frame ``i`` instead of a random one.

        Raises:
            ValueError: ``i`` is not a starting frame (see :meth:`set_reference_frame`).
        """
        frame = None if options is None else options.get("frame")
        if frame is not None:
            frame = int(frame)
            self._check_start(frame, "options['frame'] =")
        self._reset_frame = frame
        return super().reset(seed=seed, options=options)

    def _reset_task(self) -> None:
        frame = self._reset_frame
        if frame is None:
            frame = self._starts[self.np_random.integers(len(self._starts))]
        self.set_reference_frame(int(frame), noise=True)

    def _pd_targets_into(
        self, a: np.ndarray, out: np.ndarray, qpos: np.ndarray | None = None
    ) -> np.ndarray:
        """PD targets: the reference's next angles plus the residual (a student's: the prior's)."""
        if self._student:
            return super()._pd_targets_into(a, out, qpos)
        np.multiply(self._residual, a, out=out)
        out += self.reference.hinges[self._next_frame()]
        return np.minimum(np.maximum(out, self._ctrl_lo, out=out), self._ctrl_hi, out=out)

    def _after_step(self) -> None:
        self._ref_index = self._next_frame()
        self._set_reference_targets()

    def _snapshot(self) -> TrackingSnapshot:
        body = super()._snapshot()
        ref, d, i = self.reference, self.data, self._ref_index
        root = d.xpos[self._root_id]
        hinges = d.qpos[self._act_qpos]
        key_pos = d.xpos[self._key_ids]
        key_rel = relative_key_positions(key_pos, root, body.H)
        js = ref.ahead(i, self._horizon)
        nxt = self._next_frame()
        feats = tracking_features(root, body.H, hinges, key_rel, ref.root[js], ref.forward[js],
                                  ref.key_rel[js], ref.hinges[nxt], ref.root_vel[nxt])  # fmt: skip
        tracker_obs = np.concatenate((body.obs, feats))
        world = np.vstack((key_pos - ref.key_pos[i], root - ref.root[i]))
        error_m = float(np.mean(np.linalg.norm(world, axis=1)))
        terms = (hinges - ref.hinges[i], d.qvel[self._act_dof] - ref.hinge_vel[i],
                 key_rel - ref.key_rel[i], root - ref.root[i],
                 d.qvel[:3] - ref.root_vel[i])  # fmt: skip
        return TrackingSnapshot(body, tracker_obs, terms, error_m)

    def _observation_of(self, snap: TrackingSnapshot) -> np.ndarray:
        return snap.body.obs if self._student else snap.tracker_obs

    def _reward(self, snap: TrackingSnapshot) -> tuple[float, dict[str, float]]:
        if self._student:
            return super()._reward(snap.body)
        return tracking_reward(*snap.terms, self.tracking_reward_config)

    def _terminated(self, snap: TrackingSnapshot) -> bool:
        return snap.body.fallen or snap.error_m > self.termination_distance

    def _step_info(self, snap: TrackingSnapshot) -> dict[str, Any]:
        info = super()._step_info(snap.body)
        info["tracking_error_m"] = snap.error_m
        info["reference_frame"] = self._ref_index
        if self._student:
            info["tracker_obs"] = snap.tracker_obs
            nxt = self.reference.hinges[self._next_frame()]
            info["tracker_offset"] = (nxt - self._pd_offset) / self._half
        return info

    def _after_reward(self, snap: TrackingSnapshot) -> None:
        """No target resampling: the targets follow the reference."""

    def step(self, action):
        """:meth:`BodyPriorEnv.step`; truncated when the reference clip has run out."""
        obs, reward, terminated, truncated, info = super().step(action)
        ref = self.reference
        if not terminated and self._ref_index >= ref.clip_end[self._ref_index]:
            truncated = True
        return obs, reward, terminated, truncated, info
