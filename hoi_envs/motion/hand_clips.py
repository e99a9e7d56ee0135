"""Procedural finger clips from the grasp-synergy poses (open, no licensed data).

Each clip is a chain of keyframe poses drawn from :data:`hoi_envs.grasp.hand_poses.SYNERGY_POSES`
(a pure synergy or a blend of two, with a little per-hinge jitter), joined by minimum-jerk
transitions and separated by holds, plus a slow wrist motion and a small physiological
tremor. Everything is generated as hinge angles of the ``hand`` model variant, clipped into
the joint limits, and converted to SMPL-X local axis-angle rotations with
:class:`~smplx_assets.humanoid.pose.PoseConverter` (exact inside the limits).
"""

from __future__ import annotations

import itertools
from typing import Final

import mujoco
import numpy as np

from hoi_envs.grasp.hand_poses import SYNERGY_POSES
from hoi_envs.motion.clip import DEFAULT_FPS, MotionClip, rest_clip
from smplx_assets.humanoid.body import neutral_body
from smplx_assets.humanoid.mjcf import build_humanoid
from smplx_assets.humanoid.pose import PoseConverter
from smplx_assets.humanoid.skeleton import HAND_JOINTS, SMPLX_RIGHT_HAND_POSE_JOINTS

N_HAND_CLIPS: Final[int] = 40
"""Number of finger clips in the default library."""
HAND_CLIP_SECONDS: Final[float] = 4.0
"""Length of each finger clip (s)."""
HAND_SEED: Final[int] = 20240
"""Base seed of the finger clips (clip ``i`` uses ``HAND_SEED + i``)."""
HOLD_S: Final[tuple[float, float]] = (0.2, 0.8)
"""Hold time at a keyframe pose (s)."""
TRANSITION_S: Final[tuple[float, float]] = (0.4, 1.2)
"""Duration of a minimum-jerk transition between two poses (s)."""
BLEND_PROB: Final[float] = 0.3
"""Probability that a keyframe blends two synergies instead of using one."""
KEYFRAME_JITTER: Final[float] = 0.04
"""Standard deviation (rad) of the per-hinge jitter added to each keyframe."""
WRIST_RANGE_FRACTION: Final[float] = 0.35
"""Wrist keyframes are drawn within this fraction of the wrist's joint range about 0."""
WRIST_PERIOD_S: Final[tuple[float, float]] = (1.0, 2.0)
"""Time between wrist keyframes (s)."""
TREMOR_RAD: Final[float] = 0.004
"""RMS amplitude (rad) of the tremor on every hinge."""
TREMOR_SMOOTH_FRAMES: Final[float] = 1.5
"""Gaussian smoothing (frames) of the tremor noise: keeps it below ~6 Hz at 30 Hz."""
LIMIT_MARGIN: Final[float] = 1e-6
"""Generated hinge angles stay this far (rad) inside the joint limits."""


def min_jerk(tau: np.ndarray) -> np.ndarray:
    """Minimum-jerk profile ``10 t^3 - 15 t^4 + 6 t^5`` on ``[0, 1]`` (clipped outside)."""
    t = np.clip(tau, 0.0, 1.0)
    return t**3 * (10.0 - 15.0 * t + 6.0 * t * t)


def keyframe_track(times: np.ndarray, keys: list[tuple[float, float, np.ndarray]]) -> np.ndarray:
    """Piecewise trajectory from ``(start, end, pose)`` keys: hold, then min-jerk to the next.

    Args:
        times: ``(T,)`` sample times (s).
        keys: Sorted ``(t_arrive, t_leave, pose)``: the pose is reached at ``t_arrive`` and
            held until ``t_leave``, then blended to the next key's pose by ``t_arrive``.

    Returns:
        ``(T, D)`` poses.
    """
    out = np.empty((times.shape[0], keys[0][2].shape[0]))
    out[:] = keys[0][2]
    for (_, leave, p0), (arrive, _, p1) in itertools.pairwise(keys):
        s = min_jerk((times - leave) / max(arrive - leave, 1e-9))
        sel = times >= leave
        out[sel] = p0 + s[sel, None] * (p1 - p0)
    return out


def _gaussian_smooth(x: np.ndarray, sigma: float) -> np.ndarray:
    radius = int(np.ceil(3 * sigma))
    k = np.exp(-0.5 * (np.arange(-radius, radius + 1) / sigma) ** 2)
    k /= k.sum()
    pad = np.pad(x, ((radius, radius), (0, 0)), mode="reflect")
    return np.stack([np.convolve(pad[:, j], k, mode="valid") for j in range(x.shape[1])], 1)


class _HandModel:
    """The ``hand`` variant and its hinge layout (qpos = the 48 hinges)."""

    def __init__(self) -> None:
        self.model = build_humanoid(variant="hand")
        m = self.model
        self.names = [mujoco.mj_id2name(m, mujoco.mjtObj.mjOBJ_JOINT, j) for j in range(m.njnt)]
        self.adr = {n: int(m.jnt_qposadr[j]) for j, n in enumerate(self.names)}
        self.lo = m.jnt_range[:, 0] + LIMIT_MARGIN
        self.hi = m.jnt_range[:, 1] - LIMIT_MARGIN
        self.converter = PoseConverter(m, neutral_body().smplx_pelvis)
        self.synergies = np.array([self.pose(p) for p in SYNERGY_POSES.values()])
        self.wrist = np.array([self.adr[f"right_wrist_{a}"] for a in "xyz"])
        self.fingers = np.setdiff1d(np.arange(m.nq), self.wrist)

    def pose(self, hinges: dict[str, float]) -> np.ndarray:
        q = np.zeros(self.model.nq)
        for name, value in hinges.items():
            q[self.adr[name]] = value
        return q


def _keyframe_pose(hand: _HandModel, rng: np.random.Generator) -> np.ndarray:
    syn = hand.synergies
    pose = syn[rng.integers(len(syn))]
    if rng.random() < BLEND_PROB:
        w = rng.uniform(0.2, 0.8)
        pose = (1.0 - w) * pose + w * syn[rng.integers(len(syn))]
    pose = pose + rng.normal(0.0, KEYFRAME_JITTER, pose.shape)
    return np.clip(pose, hand.lo, hand.hi)


def hand_clip_qpos(
    hand: _HandModel, rng: np.random.Generator, seconds: float, fps: float
) -> np.ndarray:
    """Hinge angles ``(T, 48)`` of one finger clip (see the module docstring)."""
    n = round(seconds * fps) + 1
    times = np.arange(n) / fps
    keys: list[tuple[float, float, np.ndarray]] = []
    t = -rng.uniform(0.0, HOLD_S[1])  # start inside a hold or a transition
    while t < seconds + TRANSITION_S[1]:
        hold = rng.uniform(*HOLD_S)
        keys.append((t, t + hold, _keyframe_pose(hand, rng)))
        t += hold + rng.uniform(*TRANSITION_S)
    q = keyframe_track(times, keys)
    # Wrist: slow min-jerk motion between keyframes inside a fraction of its range.
    w_lo, w_hi = hand.lo[hand.wrist], hand.hi[hand.wrist]
    wkeys, t = [], -rng.uniform(*WRIST_PERIOD_S)
    while t < seconds + WRIST_PERIOD_S[1]:
        target = rng.uniform(WRIST_RANGE_FRACTION * w_lo, WRIST_RANGE_FRACTION * w_hi)
        wkeys.append((t, t, target))
        t += rng.uniform(*WRIST_PERIOD_S)
    q[:, hand.wrist] = keyframe_track(times, wkeys)
    tremor = _gaussian_smooth(rng.normal(size=q.shape), TREMOR_SMOOTH_FRAMES)
    tremor *= TREMOR_RAD / max(float(tremor.std()), 1e-12)
    return np.clip(q + tremor, hand.lo, hand.hi)


def qpos_to_hand_clip(hand: _HandModel, qpos: np.ndarray, name: str, fps: float) -> MotionClip:
    """A ``hand`` category clip from hinge angles of the hand variant."""
    smplx = hand.converter.to_smplx(qpos)
    joint_rot = {"right_wrist": smplx["body_pose"][:, -1]}
    for k, j in enumerate(SMPLX_RIGHT_HAND_POSE_JOINTS):
        joint_rot[j] = smplx["right_hand_pose"][:, k]
    assert set(joint_rot) == set(HAND_JOINTS)
    return rest_clip(
        name,
        qpos.shape[0],
        fps,
        joint_rot=joint_rot,
        category="hand",
        source="procedural: synergy-pose transitions (hoi_envs.motion.hand_clips)",
    )


def hand_clip_names(n: int = N_HAND_CLIPS) -> list[str]:
    """Names of the finger clips."""
    return [f"hand_synergy_{i:02d}" for i in range(n)]


def generate_hand_clips(
    n: int = N_HAND_CLIPS, seconds: float = HAND_CLIP_SECONDS, fps: float = DEFAULT_FPS
) -> list[MotionClip]:
    """The default finger clips (deterministic)."""
    hand = _HandModel()
    clips = []
    for i, name in enumerate(hand_clip_names(n)):
        q = hand_clip_qpos(hand, np.random.default_rng(HAND_SEED + i), seconds, fps)
        clips.append(qpos_to_hand_clip(hand, q, name, fps))
    return clips
