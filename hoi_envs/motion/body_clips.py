"""Procedural body clips: standing, reaching, bending, stepping, turning, walking to a table.

Each clip is a :class:`MotionPlan` -- the pelvis pose over time, upper-body hinge angles,
foot placements and an optional right-wrist reach target -- turned into ``qpos`` by
:func:`synthesize`: per frame, the upper body is set, the right arm (and spine) reach by IK,
the legs put the feet on their placements by IK (planted feet do not move: no skating by
construction), and finally every frame is shifted vertically so that its lowest point
touches the ground (:meth:`~hoi_envs.motion.rig.BodyRig.ground`). All angles stay inside
the joint limits. The clip stores the result as SMPL-X local rotations.

Locomotion (:func:`gait`): alternating steps on a fixed rhythm; each foot lands where the
standing stance would put it under the pelvis path at the middle of its next stance phase,
swings on a minimum-jerk path with a ``sin^2`` lift, and stays planted otherwise. The
pelvis sways towards the stance foot and is lowered while walking so that the legs reach.
Signs follow :mod:`smplx_assets.humanoid.actuation` (spine ``+x`` bends forward; right shoulder
``+y`` flexes the lowered arm forward, left ``-y``; elbows flex ``+y`` right, ``-y`` left).
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Final

import numpy as np

from hoi_envs.motion.clip import DEFAULT_FPS, MotionClip
from hoi_envs.motion.hand_clips import keyframe_track, min_jerk
from hoi_envs.motion.rig import BodyRig, PointTask, body_joint_rot, heading_vectors

BODY_SEED: Final[int] = 7100
"""Base seed of the procedural body clips."""
WALK_DROP: Final[float] = 0.07
"""Pelvis lowering (m) while walking, so that the stance leg reaches the ground."""
IDLE_DROP: Final[float] = 0.012
"""Pelvis lowering (m) while standing (knees slightly unlocked)."""
STANCE_SHARE: Final[float] = 0.6
"""Share of the gait cycle a foot is in stance (swing 0.4: 0.1 double support per step)."""
SWAY: Final[float] = 0.025
"""Lateral pelvis sway (m) towards the stance foot while stepping."""
REACH_HINGES: Final[tuple[str, ...]] = tuple(
    f"{j}_{a}"
    for j in ("right_shoulder", "right_elbow", "spine1", "spine2", "spine3")
    for a in "xyz"
)
"""Hinges the reach IK moves."""
REACH_POSTURE: Final[dict[str, float]] = {
    **{f"spine{k}_{a}": w for k in (1, 2, 3) for a, w in (("x", 0.02), ("y", 0.05), ("z", 0.1))},
    "right_shoulder_x": 0.01,
    "right_elbow_x": 0.01,
    "right_elbow_z": 0.02,
    "right_shoulder_y": 0.002,
    "right_shoulder_z": 0.002,
    "right_elbow_y": 0.002,
}
"""Posture weights of the reach IK: the arm moves first, the spine joins for far targets."""
REACH_BOX: Final[tuple[tuple[float, float], ...]] = ((-0.38, 0.02), (0.35, 0.62), (0.82, 1.02))
"""Wrist targets relative to the pelvis on the ground, heading frame: lateral (left +),
forward, height (m). Objects on a 0.75 m table in front, on the right-hand side."""


@dataclass
class MotionPlan:
    """What a procedural clip does, per frame (``T`` frames at ``fps``).

    Attributes:
        times: ``(T,)`` seconds.
        pelvis: ``(T, 3)`` pelvis world position (height before grounding).
        yaw: ``(T,)`` heading; ``pitch``/``roll``: ``(T,)`` pelvis lean (rad).
        hinges: Hinge name -> ``(T,)`` angles of the upper body (others: standing pose).
        feet: Side -> (``(T, 3)`` ankle positions, ``(T,)`` foot yaw).
        reach: Optional ``(T, 3)`` right-wrist world target.
        reach_weight: ``(T,)`` in [0, 1]: blend from the unreached wrist to ``reach``.
    """

    times: np.ndarray
    pelvis: np.ndarray
    yaw: np.ndarray
    pitch: np.ndarray
    roll: np.ndarray
    hinges: dict[str, np.ndarray] = field(default_factory=dict)
    feet: dict[str, tuple[np.ndarray, np.ndarray]] = field(default_factory=dict)
    reach: np.ndarray | None = None
    reach_weight: np.ndarray | None = None


def synthesize(rig: BodyRig, plan: MotionPlan) -> np.ndarray:
    """``qpos (T, nq)`` of a plan (see the module docstring)."""
    n = plan.times.shape[0]
    out = np.empty((n, rig.model.nq))
    q_reach = None
    for t in range(n):
        q = rig.pose({k: v[t] for k, v in plan.hinges.items()}, rig.standing)
        rig.set_root(q, plan.pelvis[t], plan.yaw[t], plan.pitch[t], plan.roll[t])
        if plan.reach is not None and plan.reach_weight[t] > 0:
            rig.forward(q)
            wrist = rig.data.xpos[rig.model.body("right_wrist").id]
            w = plan.reach_weight[t]
            target = (1.0 - w) * wrist + w * plan.reach[t]
            start = q if q_reach is None else _warm_start(rig, q, q_reach)
            q, _ = rig.solve_ik(
                start,
                [PointTask("right_wrist", np.zeros(3), target)],
                REACH_HINGES,
                REACH_POSTURE,
                rest=q,
            )
            q_reach = q
        else:
            q_reach = None
        feet = {s: (p[t], y[t]) for s, (p, y) in plan.feet.items()}
        out[t] = rig.solve_legs(q, feet)
    return rig.ground(out)


def _warm_start(rig: BodyRig, q: np.ndarray, previous: np.ndarray) -> np.ndarray:
    """``q`` with the reach hinges of the previous frame's solution."""
    adr = [rig.hinge_adr[h] for h in REACH_HINGES]
    out = q.copy()
    out[adr] = previous[adr]
    return out


# ------------------------------------------------------------------ plan building
def frame_times(seconds: float, fps: float) -> np.ndarray:
    """``(T,)`` frame times (s) of a clip of ``seconds`` at ``fps``, both ends included."""
    return np.arange(round(seconds * fps) + 1) / fps


def _envelope(times: np.ndarray, t0: float, t1: float, ramp: float) -> np.ndarray:
    """Smooth 0 -> 1 -> 0 between ``t0`` and ``t1`` with min-jerk ramps."""
    return min_jerk((times - t0) / ramp) * (1.0 - min_jerk((times - (t1 - ramp)) / ramp))


def _slow_noise(rng: np.random.Generator, times: np.ndarray, period: float, amp: float):
    """Smooth random signal: min-jerk between random keys every ~``period`` s."""
    keys, t = [], -rng.uniform(0, period)
    while t < times[-1] + period:
        keys.append((t, t, np.array([rng.uniform(-amp, amp)])))
        t += rng.uniform(0.6, 1.4) * period
    return keyframe_track(times, keys)[:, 0]


def standing_plan(
    rig: BodyRig,
    rng: np.random.Generator,
    times: np.ndarray,
    xy: np.ndarray | None = None,
    yaw: float = 0.0,
) -> MotionPlan:
    """Idle standing with sway, breathing, looking around and relaxed arms."""
    n = times.shape[0]
    xy = np.zeros(2) if xy is None else np.asarray(xy, float)
    fwd, left = heading_vectors(yaw)
    shift = np.outer(_slow_noise(rng, times, 2.5, 0.02), left) + np.outer(
        _slow_noise(rng, times, 3.0, 0.012), fwd
    )
    pelvis = np.column_stack([xy + shift, np.full(n, rig.standing[2] - IDLE_DROP)])
    breath = 0.02 * np.sin(2 * np.pi * times / rng.uniform(3.5, 5.0) + rng.uniform(0, 6.3))
    arm_l, arm_r = rng.uniform(1.1, 1.35), rng.uniform(1.1, 1.35)
    hinges = {
        "spine2_x": breath + _slow_noise(rng, times, 3.0, 0.05),
        "spine3_y": _slow_noise(rng, times, 3.0, 0.08),
        "neck_y": _slow_noise(rng, times, 2.0, 0.5),
        "neck_x": _slow_noise(rng, times, 2.5, 0.15),
        "head_x": _slow_noise(rng, times, 2.5, 0.1),
        "left_shoulder_z": -arm_l + _slow_noise(rng, times, 2.0, 0.06),
        "right_shoulder_z": arm_r + _slow_noise(rng, times, 2.0, 0.06),
        "left_shoulder_y": _slow_noise(rng, times, 2.0, 0.15),
        "right_shoulder_y": _slow_noise(rng, times, 2.0, 0.15),
        "left_elbow_y": -0.15 + _slow_noise(rng, times, 2.0, 0.12),
        "right_elbow_y": 0.15 + _slow_noise(rng, times, 2.0, 0.12),
    }
    feet = rig.standing_feet(xy, yaw, spread=rng.uniform(-0.01, 0.03))
    return MotionPlan(
        times,
        pelvis,
        np.full(n, yaw),
        _slow_noise(rng, times, 3.0, 0.03),
        _slow_noise(rng, times, 2.5, 0.03),
        hinges,
        {s: (np.tile(p, (n, 1)), np.full(n, y)) for s, (p, y) in feet.items()},
    )


def gait(
    rig: BodyRig,
    times: np.ndarray,
    path_xy: np.ndarray,
    path_yaw: np.ndarray,
    t_start: float,
    t_end: float,
    cycle: float,
    lift: float,
) -> tuple[dict[str, tuple[np.ndarray, np.ndarray]], np.ndarray, np.ndarray]:
    """Foot trajectories of alternating steps along a pelvis path (right foot first).

    Args:
        rig: The rig (stance geometry).
        times: ``(T,)`` seconds.
        path_xy: ``(T, 2)`` pelvis ground path.
        path_yaw: ``(T,)`` heading along it.
        t_start: First lift-off (s); steps start while ``t < t_end``.
        t_end: Last lift-off time bound (s); the path should be at rest by then.
        cycle: Gait cycle (s), two steps.
        lift: Swing-foot lift (m).

    Returns:
        ``(feet, sway, phase)``: foot trajectories, lateral pelvis sway (m, left +) and the
        gait phase in radians (0 when the right foot lands), NaN outside the gait.
    """
    n = times.shape[0]

    def at(t: float) -> tuple[np.ndarray, float]:
        x = np.interp(t, times, path_xy[:, 0])
        y = np.interp(t, times, path_xy[:, 1])
        return np.array([x, y]), float(np.interp(t, times, path_yaw))

    feet = {}
    start = rig.standing_feet(*at(times[0]))
    swing = (1.0 - STANCE_SHARE) * cycle
    for side, offset in (("right", 0.0), ("left", 0.5)):
        pos = np.tile(start[side][0], (n, 1))
        yaw = np.full(n, start[side][1])
        p0, y0 = start[side]
        t_lift = t_start + offset * cycle
        while t_lift < t_end:
            t_land = t_lift + swing
            mid = min(t_land + 0.5 * STANCE_SHARE * cycle, times[-1])
            p1, y1 = rig.standing_feet(*at(mid))[side]
            tau = np.clip((times - t_lift) / swing, 0.0, 1.0)
            s = min_jerk(tau)[:, None]
            sel = times >= t_lift
            pos[sel] = p0 + s[sel] * (p1 - p0)
            pos[sel, 2] += lift * np.sin(np.pi * tau[sel]) ** 2
            yaw[sel] = y0 + s[sel, 0] * (y1 - y0)
            p0, y0 = p1, y1
            t_lift += cycle
        feet[side] = (pos, yaw)
    phase = 2 * np.pi * (times - t_start - swing) / cycle
    active = (times >= t_start) & (times <= t_end + cycle)
    env = _envelope(times, t_start, t_end + swing, 0.3 * cycle)
    sway = SWAY * env * np.cos(phase + np.pi * (1.0 - STANCE_SHARE))
    return feet, sway, np.where(active, phase, np.nan)


def _walk_hinges(phase: np.ndarray, amp: float) -> dict[str, np.ndarray]:
    swing = np.nan_to_num(np.cos(phase))
    on = (~np.isnan(phase)).astype(float)
    return {
        "left_shoulder_y": -amp * swing,
        "right_shoulder_y": -amp * swing,
        "left_elbow_y": -0.25 - 0.1 * on * (1 + swing),
        "right_elbow_y": 0.25 + 0.1 * on * (1 - swing),
        "spine3_y": 0.06 * swing,
    }


def locomotion_plan(
    rig: BodyRig,
    rng: np.random.Generator,
    times: np.ndarray,
    path_xy: np.ndarray,
    path_yaw: np.ndarray,
    t_start: float,
    t_end: float,
    cycle: float,
    lift: float,
    drop: float,
) -> MotionPlan:
    """Stepping along a pelvis path, with arm swing, sway and a lowered pelvis."""
    base = standing_plan(rig, rng, times, path_xy[0], float(path_yaw[0]))
    feet, sway, phase = gait(rig, times, path_xy, path_yaw, t_start, t_end, cycle, lift)
    on = _envelope(times, t_start - 0.3, t_end + cycle, 0.4)
    left = np.column_stack([np.cos(path_yaw), np.sin(path_yaw)])
    bob = 0.01 * np.nan_to_num(np.cos(2 * phase)) * on
    z = rig.standing[2] - IDLE_DROP - (drop - IDLE_DROP) * on + bob
    pelvis = np.column_stack([path_xy + sway[:, None] * left, z])
    hinges = dict(base.hinges)
    for k, v in _walk_hinges(phase, rng.uniform(0.2, 0.4)).items():
        hinges[k] = (1.0 - on) * base.hinges.get(k, 0.0) + on * v
    return MotionPlan(
        times, pelvis, path_yaw, base.pitch + 0.06 * on, base.roll * (1 - on), hinges, feet
    )


def walk_path(
    times: np.ndarray, t0: float, t1: float, distance: float, yaw0: float, turn: float = 0.0
) -> tuple[np.ndarray, np.ndarray]:
    """Pelvis path: from rest, ``distance`` m along the heading, min-jerk in distance.

    The walk runs from ``t0`` to ``t1`` (s), starting at heading ``yaw0`` and turning by
    ``turn`` rad on the way. Returns ``(path_xy (T, 2), yaw (T,))``.
    """
    s = distance * min_jerk((times - t0) / (t1 - t0))
    yaw = yaw0 + turn * min_jerk((times - t0) / (t1 - t0))
    ds = np.diff(s, prepend=0.0)
    fwd = np.column_stack([np.sin(yaw), -np.cos(yaw)])
    return np.cumsum(ds[:, None] * fwd, axis=0), yaw


def add_reach(
    plan: MotionPlan,
    rng: np.random.Generator,
    t0: float,
    t_hold: float,
    hold: float,
    back: float,
    target_rel: np.ndarray | None = None,
) -> None:
    """Add a right-wrist reach to ``plan`` (in place), with a forward lean for far targets.

    Args:
        plan: The plan (its pelvis pose at ``t0`` defines the heading frame).
        rng: Draws the target when ``target_rel`` is not given.
        t0: Start of the reach (s).
        t_hold: Time the target is reached (s).
        hold: Hold time at the target (s).
        back: Time to return (s).
        target_rel: Target ``(lateral, forward, height)`` relative to the pelvis on the
            ground (default drawn from :data:`REACH_BOX`).
    """
    if target_rel is None:
        target_rel = np.array([rng.uniform(*r) for r in REACH_BOX])
    k = np.searchsorted(plan.times, t0)
    fwd, left = heading_vectors(float(plan.yaw[k]))
    xy = plan.pelvis[k, :2] + target_rel[0] * left + target_rel[1] * fwd
    target = np.array([xy[0], xy[1], target_rel[2]])
    w = min_jerk((plan.times - t0) / (t_hold - t0))
    w = w * (1.0 - min_jerk((plan.times - (t_hold + hold)) / back))
    lean = 0.5 * max(target_rel[1] - 0.45, 0.0) + 0.3 * max(0.9 - target_rel[2], 0.0)
    plan.pitch = plan.pitch + lean * w
    plan.pelvis = plan.pelvis.copy()
    plan.pelvis[:, :2] -= np.outer(w * 0.15 * lean, fwd)  # hips back when leaning
    plan.reach = np.tile(target, (plan.times.shape[0], 1))
    plan.reach_weight = w


def bend_plan(rig: BodyRig, rng: np.random.Generator, times: np.ndarray) -> MotionPlan:
    """Bend forward at the spine and hips, hold, come back up (arms hang)."""
    plan = standing_plan(rig, rng, times)
    t0 = rng.uniform(0.5, 1.5)
    down, hold = rng.uniform(1.0, 1.6), rng.uniform(0.8, 1.8)
    w = min_jerk((times - t0) / down) * (1 - min_jerk((times - t0 - down - hold) / down))
    spine, hip = rng.uniform(0.15, 0.35), rng.uniform(0.2, 0.5)
    for k in (1, 2, 3):
        plan.hinges[f"spine{k}_x"] = plan.hinges.get(f"spine{k}_x", 0.0) + spine * w
    plan.pitch = plan.pitch + hip * w
    fwd, _ = heading_vectors(0.0)
    plan.pelvis[:, :2] -= np.outer(w * 0.25 * hip, fwd)
    hang = 0.8 * (3 * spine + hip)
    plan.hinges["right_shoulder_y"] = plan.hinges["right_shoulder_y"] + hang * w
    plan.hinges["left_shoulder_y"] = plan.hinges["left_shoulder_y"] - hang * w
    plan.hinges["neck_x"] = plan.hinges["neck_x"] - 0.4 * spine * w
    return plan


# ------------------------------------------------------------------------ library
def plan_clip(rig: BodyRig, plan: MotionPlan, name: str, what: str, fps: float) -> MotionClip:
    """The body clip ``name`` of ``plan`` (synthesised), its source naming ``what`` it does."""
    qpos = synthesize(rig, plan)
    return MotionClip(
        name=name,
        fps=fps,
        root_pos=qpos[:, :3],
        root_rot=qpos[:, 3:7],
        joint_rot=body_joint_rot(rig, qpos),
        category="body",
        source=f"procedural: {what} (hoi_envs.motion.body_clips)",
    )


def generate_body_clips(fps: float = DEFAULT_FPS) -> list[MotionClip]:
    """The default procedural body clips (deterministic)."""
    rig = BodyRig()
    clips: list[MotionClip] = []
    seed = iter(range(BODY_SEED, BODY_SEED + 1000))

    def rng() -> np.random.Generator:
        return np.random.default_rng(next(seed))

    for i in range(4):
        r = rng()
        clips.append(
            plan_clip(
                rig,
                standing_plan(rig, r, frame_times(8.0, fps)),
                f"body_idle_{i:02d}",
                "standing idle with sway",
                fps,
            )
        )
    for i in range(8):
        r = rng()
        times = frame_times(6.0, fps)
        plan = standing_plan(rig, r, times)
        t0 = r.uniform(0.5, 1.2)
        t1 = t0 + r.uniform(0.9, 1.5)
        add_reach(plan, r, t0, t1, r.uniform(0.6, 1.4), r.uniform(0.9, 1.4))
        clips.append(plan_clip(rig, plan, f"body_reach_{i:02d}", "reach at table height", fps))
    for i in range(3):
        plan = bend_plan(rig, rng(), frame_times(6.0, fps))
        clips.append(plan_clip(rig, plan, f"body_bend_{i:02d}", "bend forward", fps))
    for i in range(3):
        r = rng()
        times = frame_times(6.0, fps)
        n = times.shape[0]
        plan = locomotion_plan(
            rig,
            r,
            times,
            np.zeros((n, 2)),
            np.zeros(n),
            0.8,
            4.6,
            r.uniform(0.9, 1.2),
            r.uniform(0.05, 0.09),
            0.03,
        )
        clips.append(plan_clip(rig, plan, f"body_step_{i:02d}", "stepping in place", fps))
    for i, turn in enumerate((np.pi / 2, -np.pi / 2, np.pi, -3 * np.pi / 4)):
        r = rng()
        times = frame_times(6.0, fps)
        n = times.shape[0]
        yaw = turn * min_jerk((times - 0.8) / 3.6)
        plan = locomotion_plan(
            rig,
            r,
            times,
            np.zeros((n, 2)),
            yaw,
            0.6,
            4.4,
            r.uniform(0.9, 1.1),
            r.uniform(0.05, 0.08),
            0.03,
        )
        clips.append(plan_clip(rig, plan, f"body_turn_{i:02d}", "turning on the spot", fps))
    for i in range(3):
        r = rng()
        dist = r.uniform(2.5, 3.5)
        times = frame_times(dist / 0.6 + 2.5, fps)
        path, yaw = walk_path(times, 0.5, times[-1] - 1.0, dist, 0.0, r.uniform(-0.6, 0.6))
        plan = locomotion_plan(
            rig,
            r,
            times,
            path,
            yaw,
            0.5,
            times[-1] - 1.0,
            r.uniform(0.95, 1.1),
            r.uniform(0.06, 0.09),
            WALK_DROP,
        )
        clips.append(plan_clip(rig, plan, f"body_walk_{i:02d}", "walking", fps))
    for i in range(4):
        r = rng()
        dist = r.uniform(1.2, 2.2)
        walk_end = 0.5 + dist / 0.55
        times = frame_times(walk_end + 4.0, fps)
        path, yaw = walk_path(times, 0.5, walk_end, dist, 0.0, r.uniform(-0.3, 0.3))
        plan = locomotion_plan(
            rig,
            r,
            times,
            path,
            yaw,
            0.5,
            walk_end + 0.3,
            r.uniform(0.95, 1.1),
            r.uniform(0.06, 0.08),
            WALK_DROP,
        )
        t0 = walk_end + 0.9
        add_reach(plan, r, t0, t0 + r.uniform(0.9, 1.3), r.uniform(0.6, 1.0), 1.0)
        name = f"body_walk_reach_{i:02d}"
        clips.append(plan_clip(rig, plan, name, "walk to a table and reach", fps))
    return clips
