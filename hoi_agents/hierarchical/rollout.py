"""Rolling out a trained hand-object policy (or a baseline) and what one rollout measured.

:class:`HOIPolicy` loads a policy folder (a run folder or the shipped
``hoi_agents/training/pretrained/hoi_cpu``): the PPO checkpoint with its observation
normaliser, the run config, and the frozen priors it was trained on (paths in the config are
resolved relative to the folder first, so a shipped policy carries its own priors).
:func:`rollout` runs one episode and records every 30 Hz simulation frame;
:class:`Rollout` holds the states and the task figures (stage-1 grasp, grasp success, TTR).
"""

from __future__ import annotations

import time
from collections.abc import Callable, Mapping
from dataclasses import dataclass, field
from pathlib import Path
from types import MappingProxyType
from typing import Any, Final

import numpy as np

from hoi_agents.hierarchical.hoi_env import make_hoi_env
from hoi_agents.hierarchical.hoi_model import load_hoi_model
from hoi_agents.hierarchical.latent_env import LatentEnvConfig, LatentGraspEnv
from hoi_agents.hierarchical.trainer import load_hoi_run_config
from hoi_agents.training.pretrained import PRETRAINED_DIR
from hoi_agents.training.prior import load_prior
from hoi_envs.envs.full_body_grasp import DEFAULT_OBJECT
from hoi_envs.metrics.grasp import (
    CARRY_HEIGHT,
    carried_seconds,
    held_grasp_success,
    longest_run,
)
from hoi_envs.metrics.trajectory import TargetsReached, targets_reached
from hoi_envs.motion.export import MotionRecord

SHIPPED_POLICY: Final[Path] = PRETRAINED_DIR / "hoi_cpu"
"""Folder of the shipped ``cpu`` hand-object policy."""
REFERENCES_SUBDIR: Final[str] = "references"
"""Subfolder of a policy folder with the grasp references of its library objects."""
EVAL_ENV_KWARGS: Final[Mapping[str, Any]] = MappingProxyType(
    {"reach_start": 0.0, "grasp_start": 0.0, "terminate_on_drop": True}
)
"""``FullBodyGrasp-v0`` kwargs of every env :meth:`HOIPolicy.make_env` builds unless overridden:
the plain standing start (training's reach-start and grasped-start curricula off), and a drop
of the object ends the episode (as the metrics read it) even where training let it go on."""

Policy = Callable[[np.ndarray], np.ndarray]
"""``obs -> action`` of a :class:`LatentGraspEnv`."""


def reference_file(folder: str | Path, object_name: str) -> Path | None:
    """Where a policy folder keeps the grasp references of a library object it was trained on.

    ``<folder>/references/<name>.npz``; None for a mesh path (a user's mesh is not the
    library object of the same stem, and its references come from the cache). Synthesised
    references depend on the MuJoCo release (the same synthesis gave other references on
    MuJoCo 3.17 and 4.2, measured), so a shipped policy carries the ones it was trained and
    evaluated on.
    """
    path = Path(object_name)
    if path.suffix or path.name != object_name:
        return None
    return Path(folder) / REFERENCES_SUBDIR / f"{object_name}.npz"


def resolve_prior_spec(spec: str, folder: Path) -> str:
    """A prior spec of a config, relative to the policy ``folder`` when that path exists."""
    local = folder / spec
    return str(local) if spec not in ("body", "hand") and local.exists() else spec


class HOIPolicy:
    """A trained hand-object policy folder, ready to act.

    Args:
        folder: Run folder (newest checkpoint) or shipped policy folder (``checkpoint.zip``).

    Raises:
        ValueError: Not a HOI policy folder (no ``config.yaml`` of kind ``hoi``).
        FileNotFoundError: No checkpoint in it.
    """

    def __init__(self, folder: str | Path = SHIPPED_POLICY) -> None:
        self.folder = Path(folder)
        if not self.folder.is_dir():
            raise ValueError(f"policy {self.folder} is not a folder (a HOI run or policy folder)")
        self.config = load_hoi_run_config(self.folder)
        self.model = load_hoi_model(self.folder)
        cfg = self.config
        self.priors = (load_prior(resolve_prior_spec(cfg.body_prior, self.folder)),
                       load_prior(resolve_prior_spec(cfg.hand_prior, self.folder)))  # fmt: skip
        rms = getattr(self.model, "obs_rms", None)
        self._mean = None if rms is None else np.asarray(rms.mean)
        self._std = None if rms is None else np.sqrt(np.asarray(rms.var) + 1e-8)

    def make_env(self, policy_config: LatentEnvConfig | None = None,
                 **overrides: Any) -> LatentGraspEnv:  # fmt: skip
        """The latent env the policy was trained in, started as the task starts.

        Training's ``reach_start`` / ``grasp_start`` curricula are off here and a drop ends the
        episode (:data:`EVAL_ENV_KWARGS`: every episode from the plain standing start) unless
        ``overrides`` set them. An object whose references the folder carries
        (:func:`reference_file`, written by the export) gets those, not this machine's
        synthesis, unless ``overrides`` pass ``grasp_references``.

        Args:
            policy_config: Another action mode / reward mixing (e.g. joint mode for baselines).
            **overrides: ``FullBodyGrasp-v0`` kwargs replacing the run's.
        """
        cfg = self.config if policy_config is None else self.config.replace(policy=policy_config)
        kwargs = {**EVAL_ENV_KWARGS, **overrides}
        name = kwargs.get("object_name", cfg.env.kwargs.get("object_name", DEFAULT_OBJECT))
        # NOTE: a rescaled object is another object: the references carried for the
        # library object do not fit it.
        scaled = kwargs.get("object_scale") is not None
        carried = None if scaled else reference_file(self.folder, str(name))
        if "grasp_references" not in kwargs and carried is not None and carried.is_file():
            kwargs["grasp_references"] = str(carried)
        return make_hoi_env(cfg, self.priors, **kwargs)

    def __call__(self, obs: np.ndarray) -> np.ndarray:
        """Deterministic action for one observation (normalised as in training)."""
        x = np.asarray(obs, dtype=np.float64)
        if self._mean is not None:
            # NOTE: the same transform as SB3's VecNormalize.normalize_obs (epsilon 1e-8).
            x = np.clip((x - self._mean) / self._std, -self.config.obs_clip, self.config.obs_clip)
        action, _ = self.model.predict(x.astype(np.float32), deterministic=True)
        return action


def zero_policy(env: LatentGraspEnv) -> Policy:
    """The zero action of ``env`` (in joint mode: hold the PD reference pose)."""
    zero = np.zeros(env.action_space.shape, dtype=np.float32)
    return lambda _obs: zero


def random_policy(env: LatentGraspEnv, seed: int) -> Policy:
    """Uniform random actions of ``env``'s action space (seeded)."""
    rng = np.random.default_rng(seed)
    lo, hi = env.action_space.low, env.action_space.high
    return lambda _obs: rng.uniform(lo, hi).astype(np.float32)


@dataclass
class Rollout:
    """One episode, recorded at the simulation's policy rate.

    Attributes:
        qpos: ``(T, nq)`` states, the reset state first.
        phase: ``(T,)`` task phase eta.
        wrist: ``(T, 3)`` right-wrist positions.
        target_index: ``(T,)`` active trajectory target.
        object_z: ``(T,)`` object heights (world z of its centre).
        hand_contact: ``(T,)`` whether any hand body touches the object.
        on_support: ``(T,)`` whether the object touches the table or the floor.
        wrist_targets: ``(n, 3)`` the episode's wrist targets.
        table_pos: ``(3,)`` table body position.
        fps: Frame rate (Hz).
        grasp_reached: The stage-1 grasp (hand at the reference, half its contacts) happened.
        grasp_frame: First frame of the stage-1 grasp (-1: never).
        grasp_success: The object was held off the table for the hold time (the env's
            per-frame count; :meth:`held_grasp_success` decides the same from the track).
        terminated: The episode ended by the env's rules (fall, drop, divergence).
        policy_steps: High-level decisions taken.
        wall_s: Wall time of the rollout (s).
        frames: Rendered RGB frames (when a frame hook rendered them).
        stage1: ``(policy_steps,)`` whether the stage-1 grasp condition held after each
            decision.
        decision_s: Duration (s) of one decision (``llc_steps`` frames).
    """

    qpos: np.ndarray
    phase: np.ndarray
    wrist: np.ndarray
    target_index: np.ndarray
    object_z: np.ndarray
    hand_contact: np.ndarray
    on_support: np.ndarray
    wrist_targets: np.ndarray
    table_pos: np.ndarray
    fps: float
    grasp_reached: bool
    grasp_frame: int
    grasp_success: bool
    terminated: bool
    policy_steps: int
    wall_s: float
    frames: list[np.ndarray] = field(default_factory=list)
    stage1: np.ndarray = field(default_factory=lambda: np.zeros(0, dtype=bool))
    decision_s: float = 0.0

    @property
    def n_frames(self) -> int:
        """Recorded frames."""
        return len(self.qpos)

    def target_frames(self) -> np.ndarray:
        """``(n,)`` frame each trajectory target became active (-1: never)."""
        out = np.full(len(self.wrist_targets), -1, dtype=np.int64)
        for k in range(len(out)):
            hit = np.flatnonzero(self.target_index >= k)
            if hit.size:
                out[k] = int(hit[0])
        return out

    def carry_seconds(self, height: float = CARRY_HEIGHT) -> float:
        """Longest stretch (s) in which the object was ``height`` above its start, in hand.

        The start is the object's height in the first frame (the reset state);
        :func:`~hoi_envs.metrics.grasp.carried_seconds`.
        """
        return carried_seconds(self.object_z, self.hand_contact, self.fps, height)

    def held_grasp_success(self) -> bool:
        """Grasp success decided from the recorded track.

        :func:`~hoi_envs.metrics.grasp.held_grasp_success`; equals :attr:`grasp_success`,
        the env's own per-frame count of the same rule.
        """
        return held_grasp_success(
            self.object_z, self.hand_contact, self.fps, on_support=self.on_support
        )

    def stage1_hold_seconds(self) -> float:
        """Longest stretch (s) of consecutive decisions after which the stage-1 grasp held.

        Tells a hand that stays at the reference with its contacts from one that sweeps
        through the condition (``grasp_reached`` counts both).
        """
        return longest_run(self.stage1) * self.decision_s

    def max_rise(self) -> float:
        """Highest rise (m) of the object above its start (hand contact or not)."""
        return float(np.max(self.object_z - self.object_z[0]))

    def manipulation_targets(self) -> tuple[np.ndarray, np.ndarray]:
        """The targets the TTR counts and their activation frames (-1: never activated).

        Every target after the grasp target (target 0, the hand's grasp pose) that the
        trajectory gives, activated in the env's order (a target becomes active once the
        previous one is reached).
        """
        return self.wrist_targets[1:], self.target_frames()[1:]

    def targets_reached(self) -> TargetsReached | None:
        """Trajectory targets reached of :meth:`manipulation_targets` (None: none given).

        :func:`~hoi_envs.metrics.trajectory.targets_reached` on the recorded wrist track.
        """
        targets, starts = self.manipulation_targets()
        if not len(targets):
            return None
        return targets_reached(self.wrist, targets, self.fps, start_frames=starts)

    def ttr(self) -> float:
        """TTR (paper C.1): manipulation targets reached over those given (NaN: none given)."""
        res = self.targets_reached()
        return float("nan") if res is None else res.ttr

    def motion_record(self, model: Any, object_name: str | None = None) -> MotionRecord:
        """The episode as a :class:`~hoi_envs.motion.export.MotionRecord` for the evaluation.

        Carries what the protocol needs to give the figures of :meth:`summary`: the phase,
        the :meth:`manipulation_targets` with their activation frames (-1: never) and the
        simulated hand-object contacts (from which the grasp success is decided).

        Args:
            model: The env's compiled model (the states' model).
            object_name: Object name stored in the record.
        """
        from hoi_envs.motion.export import record_from_qpos
        from smplx_assets.humanoid.body import neutral_body

        targets, starts = self.manipulation_targets()
        return record_from_qpos(
            self.qpos, model, neutral_body().smplx_pelvis, self.fps, object_name=object_name,
            phase=self.phase, wrist_targets=targets if len(targets) else None,
            wrist_target_frames=starts if len(targets) else None, table_pos=self.table_pos,
            hand_contact=self.hand_contact, on_support=self.on_support,
        )  # fmt: skip

    def summary(self) -> dict[str, Any]:
        """The rollout's task figures (JSON-ready)."""
        res = self.targets_reached()
        return {"frames": self.n_frames, "seconds": self.n_frames / self.fps,
                "policy_steps": self.policy_steps, "stage1_grasp": self.grasp_reached,
                "stage1_grasp_frame": self.grasp_frame,
                "stage1_hold_s": self.stage1_hold_seconds(), "grasp_success": self.grasp_success,
                "ttr": None if res is None else res.ttr,
                "targets_reached": 0 if res is None else res.n_success,
                "targets": 0 if res is None else res.n_targets,
                "carry_s": self.carry_seconds(), "max_rise_m": self.max_rise(),
                "terminated": self.terminated, "wall_s": self.wall_s}  # fmt: skip


def rollout(
    env: LatentGraspEnv,
    policy: Policy,
    seed: int,
    *,
    max_frames: int | None = None,
    on_frame: Callable[[LatentGraspEnv], Any] | None = None,
    after_reset: Callable[[LatentGraspEnv, np.random.Generator], np.ndarray | None] | None = None,
    progress: Callable[[int], Any] | None = None,
) -> Rollout:
    """Run one episode of ``policy`` in ``env`` from ``env.reset(seed=seed)``.

    Args:
        env: The latent env.
        policy: ``obs -> action``.
        seed: Reset seed.
        max_frames: Stop after this many recorded frames (default: the env's time limit).
        on_frame: Called after every simulation frame; a returned array (an RGB frame) is kept.
        after_reset: Called once after the reset with a generator seeded from ``seed``; may
            change the episode (e.g. its trajectory) and return a new observation.
        progress: Called with the number of new frames after every decision.
    """
    base = env.unwrapped
    qpos, phase, wrist, target, frames = [], [], [], [], []
    object_z, contact, support = [], [], []
    wrist_id = base.model.body("right_wrist").id
    object_id = base.model.body("object").id

    def record(info: dict[str, Any]) -> None:
        qpos.append(base.data.qpos.copy())
        phase.append(float(info.get("phase", 0.0)))
        wrist.append(base.data.xpos[wrist_id].copy())
        target.append(int(info.get("target_index", 0)))
        object_z.append(float(base.data.xpos[object_id, 2]))
        contact.append(bool(base.hand_object_contacts().any()))
        support.append(base.object_supported())
        if on_frame is not None:
            frame = on_frame(env)
            if frame is not None:
                frames.append(frame)

    t0 = time.perf_counter()
    env.substep_hook = record
    try:
        obs, info = env.reset(seed=seed)
        if after_reset is not None:
            new_obs = after_reset(env, np.random.default_rng([seed, 1]))
            obs = obs if new_obs is None else new_obs
        grasp_frame = 0 if info["stage1_grasp"] else -1
        steps, terminated = 0, False
        stage1: list[bool] = []
        while True:
            before = len(qpos)
            obs, _r, terminated, truncated, info = env.step(policy(obs))
            steps += 1
            stage1.append(bool(info["stage1_grasp"]))
            if grasp_frame < 0 and info["stage1_grasp"]:
                grasp_frame = len(qpos) - 1
            if progress is not None:
                progress(len(qpos) - before)
            if terminated or truncated or (max_frames is not None and len(qpos) >= max_frames):
                break
    finally:
        env.substep_hook = None
    fps = float(base.metadata.get("render_fps", 30))
    mocap = base.model.body("table").mocapid[0]
    table = base.data.mocap_pos[mocap].copy() if mocap >= 0 else base.model.body("table").pos
    return Rollout(
        qpos=np.array(qpos), phase=np.array(phase), wrist=np.array(wrist),
        target_index=np.array(target), object_z=np.array(object_z),
        hand_contact=np.array(contact, dtype=bool), on_support=np.array(support, dtype=bool),
        wrist_targets=np.asarray(base.trajectory.wrist_targets),
        table_pos=np.asarray(table, dtype=float), fps=fps,
        grasp_reached=bool(info["grasp_reached"]), grasp_frame=grasp_frame,
        grasp_success=bool(info["grasp_success"]), terminated=bool(terminated),
        policy_steps=steps, wall_s=time.perf_counter() - t0, frames=frames,
        stage1=np.array(stage1, dtype=bool), decision_s=env.config.llc_steps / fps,
    )  # fmt: skip
