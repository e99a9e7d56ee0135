"""Hand clips from synthesised grasps: rest, the grip's pre-shape, closing, holding, opening.

The paper's hand prior learns from GRAB's hand motions, which are full of approaches and
closures around objects. Our open stand-in: for each grasp reference the synthesiser finds
(:func:`hoi_envs.grasp.cache.load_grasps`), one clip of the detached hand that

1. holds a relaxed rest pose (a blend of the ``open`` and ``relaxed`` synergies),
2. opens into the grip's pre-shape (:attr:`hoi_envs.grasp.grips.Grip.open_ctrl`),
3. closes to the reference's hinge angles in :data:`CLOSE_S` (0.5-1 s, the time a human
   hand takes to close on an object),
4. holds the grasp, and
5. opens back to the pre-shape or the rest pose,

with minimum-jerk transitions and the finger clips' tremor
(:mod:`hoi_envs.motion.hand_clips`). The wrist keeps the reference's angles relative to the
mount. Every phase duration is drawn per clip from the ranges below (seeded by the clip's
index), so the set covers many closing speeds.

A reference whose closed pose leaves the joint ranges by more than
:data:`RANGE_TOLERANCE_RAD` (MuJoCo's soft limits let a pressed finger pass its limit a
little), or interpenetrates its object by more than :data:`MAX_PENETRATION_M` with the hand
placed by the reference, is reported in :attr:`GraspClipSet.rejected` and gets no clip; an
object the synthesiser finds no grasp for is reported there too.

Every clip carries its provenance (object, scale, grip, approach, hand height) in
:attr:`GraspClipSet.provenance` and in its ``source`` string.
"""

from __future__ import annotations

import dataclasses
import functools
import re
from collections.abc import Callable, Sequence
from dataclasses import dataclass, field
from typing import Final

import mujoco
import numpy as np

from hoi_envs.motion.clip import DEFAULT_FPS, MotionClip
from hoi_envs.motion.hand_clips import (
    TREMOR_RAD,
    TREMOR_SMOOTH_FRAMES,
    _gaussian_smooth,
    _HandModel,
    keyframe_track,
    qpos_to_hand_clip,
)

__all__ = [
    "CLOSE_S",
    "GRASP_CLIP_SECONDS",
    "GRASP_HEIGHTS_M",
    "MAX_PENETRATION_M",
    "RANGE_TOLERANCE_RAD",
    "GraspClipSet",
    "clip_name",
    "closed_pose_penetration",
    "closing_clip",
    "generate_grasp_clips",
    "grasp_clip_qpos",
]

GRASP_CLIP_SECONDS: Final[float] = 4.0
"""Length of every grasp clip (s); the phases below fit in it, the last pose is held."""
REST_HOLD_S: Final[tuple[float, float]] = (0.1, 0.5)
"""Hold at the rest pose before the pre-shape (s)."""
PRESHAPE_S: Final[tuple[float, float]] = (0.3, 0.6)
"""Transition rest -> pre-shape (s)."""
PRESHAPE_HOLD_S: Final[tuple[float, float]] = (0.05, 0.3)
"""Hold at the pre-shape, the hand arriving at the object (s)."""
CLOSE_S: Final[tuple[float, float]] = (0.5, 1.0)
"""Closing, pre-shape -> the reference's hinges (s): a human grasp's closing time."""
CLOSED_HOLD_S: Final[tuple[float, float]] = (0.8, 1.5)
"""Hold of the grasp (s)."""
OPEN_S: Final[tuple[float, float]] = (0.4, 0.8)
"""Opening back to the pre-shape (half of the clips) or the rest pose (s)."""
REST_BLEND: Final[tuple[float, float]] = (0.3, 1.0)
"""Rest pose = ``open + w (relaxed - open)`` with ``w`` drawn from this range."""
KEY_JITTER_RAD: Final[float] = 0.02
"""Per-hinge jitter of the rest and pre-shape keyframes (rad); the closed pose is exact."""
RANGE_TOLERANCE_RAD: Final[float] = 0.02
"""A reference's hinges may pass a joint limit by this much (MuJoCo's soft limits let a
pressed finger overshoot); they are clipped to the range. Beyond it the reference is
rejected."""
MAX_PENETRATION_M: Final[float] = 0.005
"""Deepest allowed hand-object interpenetration of the closed pose (m)."""
BACKOFF_FRACTIONS: Final[tuple[float, ...]] = (0.9, 0.8, 0.7)
"""Fractions of the way from the pre-shape to the reference's hinges tried, in order, when
the reference's own grasp interpenetrates more than :data:`MAX_PENETRATION_M`: the synthesiser
squeezes its references past the contact angles, and the settled grasp of 1,058 references
of the training objects reached a median 10.7 mm (only 54 within 5 mm)."""
GRASP_HEIGHTS_M: Final[tuple[float, ...]] = (1.70, 1.55, 1.90)
"""Body heights (m) whose hands the clips are synthesised for: the neutral body first (every
object), the others on every sixth object (hand sizes about -9 % and +12 %)."""
OTHER_HEIGHT_EVERY: Final[int] = 6
"""Objects ``0, 6, 12, ...`` of the set also get the other hand sizes."""
SETTLE_S: Final[float] = 0.25
"""Settling time of the penetration check (s), the synthesiser's."""
GRASP_SEED: Final[int] = 31400
"""Base seed of the clips' timing (clip ``i`` uses ``GRASP_SEED + i``)."""


def clip_name(object_label: str, grip: str, height: float, k: int) -> str:
    """A clip name from its provenance: ``grasp_<object>_<grip>_h<cm>_<k>``.

    ``@`` and other characters outside ``[A-Za-z0-9._-]`` of the object label become ``-``.
    """
    safe = re.sub(r"[^A-Za-z0-9._-]", "-", object_label)
    return f"grasp_{safe}_{grip}_h{round(height * 100):d}_{k}"


def grasp_clip_qpos(
    rest: np.ndarray,
    preshape: np.ndarray,
    closed: np.ndarray,
    rng: np.random.Generator,
    lo: np.ndarray,
    hi: np.ndarray,
    seconds: float = GRASP_CLIP_SECONDS,
    fps: float = DEFAULT_FPS,
) -> tuple[np.ndarray, dict[str, float]]:
    """Hinge angles ``(T, 48)`` of one grasp clip, and when its phases start (s).

    Args:
        rest: ``(48,)`` rest pose (hinge order of the ``hand`` model's qpos).
        preshape: ``(48,)`` the grip's pre-shape.
        closed: ``(48,)`` the reference's closed pose.
        rng: Draws the phase durations, the jitter and the tremor.
        lo: ``(48,)`` lower joint limits (the result stays inside).
        hi: ``(48,)`` upper joint limits.
        seconds: Clip length (s).
        fps: Frame rate.

    Returns:
        ``(qpos, phases)``: ``phases`` has ``close_start``, ``close_end`` and ``open_start``.
    """
    n = round(seconds * fps) + 1
    times = np.arange(n) / fps

    def jitter(q: np.ndarray) -> np.ndarray:
        return np.clip(q + rng.normal(0.0, KEY_JITTER_RAD, q.shape), lo, hi)

    t = rng.uniform(*REST_HOLD_S)
    keys = [(0.0, t, jitter(rest))]
    t += rng.uniform(*PRESHAPE_S)
    hold = rng.uniform(*PRESHAPE_HOLD_S)
    keys.append((t, t + hold, jitter(preshape)))
    close_start = t + hold
    close_end = close_start + rng.uniform(*CLOSE_S)
    open_start = close_end + rng.uniform(*CLOSED_HOLD_S)
    keys.append((close_end, open_start, closed))
    final = jitter(preshape if rng.random() < 0.5 else rest)
    keys.append((open_start + rng.uniform(*OPEN_S), np.inf, final))
    q = keyframe_track(times, keys)
    tremor = _gaussian_smooth(rng.normal(size=q.shape), TREMOR_SMOOTH_FRAMES)
    q += tremor * (TREMOR_RAD / max(float(tremor.std()), 1e-12))
    phases = {"close_start": close_start, "close_end": close_end, "open_start": open_start}
    return np.clip(q, lo, hi), phases


def closed_pose_penetration(
    sim, ref, settle_s: float = SETTLE_S, hinges: np.ndarray | None = None
) -> float:
    """Deepest hand-object interpenetration (m, >= 0) of the grasp the reference makes.

    The hand is placed by ``ref`` with its PD targets at the reference hinges, the object
    pinned, and the fingers settle for ``settle_s``: a reference's hinges are squeeze targets
    (the synthesiser moves them past the contact angles so that the fingers press), so the
    depth of the settled grasp, not of the target pose itself, is what the hand does to the
    object.

    Args:
        sim: The object's synthesis model (:func:`hoi_envs.grasp.hand_sim.synthesis_model`).
        ref: One of its references.
        settle_s: Settling time (s).
        hinges: ``(48,)`` PD targets and starting hinges instead of ``ref.hand_qpos``
            (actuator order), with the wrist placed as the reference places it.
    """
    from hoi_envs.grasp.hand_sim import step_object_held
    from hoi_envs.grasp.verify import place_hand

    place_hand(sim, ref)
    if hinges is not None:
        sim.data.qpos[sim.act_qpos] = hinges
        sim.data.ctrl[:] = hinges
        mujoco.mj_forward(sim.model, sim.data)
    for _ in range(max(1, round(settle_s / sim.model.opt.timestep))):
        step_object_held(sim)
    mujoco.mj_forward(sim.model, sim.data)
    d = sim.data
    hand, obj = set(sim.hand_geoms.tolist()), set(sim.obj_geoms.tolist())
    depth = 0.0
    for c in d.contact[: d.ncon]:
        g1, g2 = int(c.geom1), int(c.geom2)
        if (g1 in hand and g2 in obj) or (g2 in hand and g1 in obj):
            depth = max(depth, -float(c.dist))
    return depth


@dataclass
class GraspClipSet:
    """Grasp clips and their bookkeeping.

    Attributes:
        clips: The clips, in generation order.
        provenance: Per clip name: ``object`` (label), ``grip``, ``approach``, ``height_m``,
            ``penetration_mm``, ``close_start_s``, ``close_end_s``, ``open_start_s``.
        rejected: One entry per reference or object without a clip: ``object``,
            ``height_m``, ``approach`` (None for an object without references) and
            ``reason``.
    """

    clips: list[MotionClip] = field(default_factory=list)
    provenance: dict[str, dict] = field(default_factory=dict)
    rejected: list[dict] = field(default_factory=list)


def _actuator_to_qpos(hand: _HandModel) -> np.ndarray:
    """Index array mapping actuator order (a reference's ``hand_qpos``) to the model's qpos."""
    m = hand.model
    trn = m.actuator_trnid[:, 0]
    return m.jnt_qposadr[trn].copy()


def generate_grasp_clips(
    objects: Sequence,
    heights: Sequence[float] = GRASP_HEIGHTS_M,
    other_every: int = OTHER_HEIGHT_EVERY,
    fps: float = DEFAULT_FPS,
    progress: Callable[[str], None] | None = None,
) -> GraspClipSet:
    """Grasp clips of ``objects`` (module docstring), deterministic.

    Args:
        objects: :class:`hoi_envs.grasp.object_sets.ObjectSpec` items; none may be held out.
        heights: Body heights (m): the first for every object, the rest for every
            ``other_every``-th.
        other_every: See ``heights``.
        fps: Frame rate.
        progress: Called with one line per object (None: silent).

    Raises:
        ValueError: An object of the held-out split is given (names it).
    """
    from hoi_envs.grasp.cache import load_grasps
    from hoi_envs.grasp.grips import grip_for
    from hoi_envs.grasp.hand_sim import synthesis_model
    from hoi_envs.grasp.synthesis import GraspSynthesisError
    from smplx_assets.humanoid.body import neutral_body
    from smplx_assets.objects.library import load_object
    from smplx_assets.objects.mesh import ObjectError

    held = [o.label for o in objects if o.held_out]
    if held:
        raise ValueError(f"grasp clips must not use the held-out split; got {held[:5]}")
    hand = _HandModel()
    to_qpos = _actuator_to_qpos(hand)
    lo = hand.model.jnt_range[:, 0]
    hi = hand.model.jnt_range[:, 1]
    relaxed = hand.pose(_synergy("relaxed"))
    out = GraspClipSet()
    for i, spec in enumerate(objects):
        for height in heights[:1] if i % other_every else heights:
            try:
                obj = load_object(spec.name, scale=spec.scale)
                refs = load_grasps(obj, body=neutral_body(height))
            except (GraspSynthesisError, ObjectError) as e:
                out.rejected.append({"object": spec.label, "height_m": height,
                                     "approach": None, "reason": str(e)})  # fmt: skip
                continue
            sim = synthesis_model(obj, neutral_body(height))
            kept = 0
            for k, ref in enumerate(refs):
                grip = grip_for(sim.grips, ref.approach)
                closed = np.zeros(hand.model.nq)
                closed[to_qpos] = ref.hand_qpos
                over = float(np.max(np.maximum(lo - closed, closed - hi)))
                reason, fraction, depth = None, 1.0, 0.0
                if over > RANGE_TOLERANCE_RAD:
                    reason = f"closed pose leaves a joint range by {over:.3f} rad"
                else:
                    hinges, fraction, depth = closing_pose(sim, ref, grip)
                    if depth > MAX_PENETRATION_M:
                        reason = (f"grasp interpenetrates the object by {depth * 1e3:.1f} mm "
                                  f"even at {fraction:.0%} of the closing")  # fmt: skip
                if reason is not None:
                    out.rejected.append({"object": spec.label, "height_m": height,
                                         "approach": ref.approach, "reason": reason})  # fmt: skip
                    continue
                q, phases = _clip_qpos(hand, to_qpos, ref, grip, relaxed, len(out.clips),
                                       closed_hinges=hinges)  # fmt: skip
                name = clip_name(spec.label, grip.name, height, k)
                source = (
                    f"grasp synthesis: object {spec.label}, grip {grip.name}, approach "
                    f"{ref.approach}, hand of a {height:.2f} m body "
                    "(hoi_envs.motion.grasp_clips)"
                )
                clip = _with_source(qpos_to_hand_clip(hand, q, name, fps), source)
                out.clips.append(clip)
                out.provenance[name] = {
                    "object": spec.label,
                    "grip": grip.name,
                    "approach": ref.approach,
                    "height_m": float(height),
                    "penetration_mm": depth * 1e3,
                    "closing_fraction": float(fraction),
                    **{f"{k2}_s": float(v) for k2, v in phases.items()},
                }
                kept += 1
            if progress is not None:
                progress(f"{spec.label} (hand of {height:.2f} m): {kept} of {len(refs)} clips")
    return out


def closing_pose(sim, ref, grip) -> tuple[np.ndarray, float, float]:
    """The closed pose of a reference's clip: ``(hinges (48,), fraction, depth m)``.

    The reference's hinges, or where their grasp interpenetrates the object by more than
    :data:`MAX_PENETRATION_M`, the most closed of :data:`BACKOFF_FRACTIONS` of the way from
    the grip's pre-shape to them whose grasp does not (the wrist at the reference's angles).
    ``fraction`` is the one used; a reference none of them fits returns the last fraction's
    depth (above the limit).
    """
    pre = grip.open_ctrl.copy()
    pre[:3] = ref.hand_qpos[:3]
    depth = closed_pose_penetration(sim, ref)
    if depth <= MAX_PENETRATION_M:
        return ref.hand_qpos.copy(), 1.0, depth
    hinges = ref.hand_qpos.copy()
    for f in BACKOFF_FRACTIONS:
        hinges = pre + f * (ref.hand_qpos - pre)
        depth = closed_pose_penetration(sim, ref, hinges=hinges)
        if depth <= MAX_PENETRATION_M:
            return hinges, f, depth
    return hinges, BACKOFF_FRACTIONS[-1], depth


def _clip_qpos(hand: _HandModel, to_qpos: np.ndarray, ref, grip, relaxed: np.ndarray,
               seed_offset: int, fps: float = DEFAULT_FPS,
               closed_hinges: np.ndarray | None = None) -> tuple[np.ndarray, dict]:  # fmt: skip
    """The hinge track of one reference's clip (the wrist at the reference's angles).

    It stays :data:`~hoi_envs.motion.hand_clips.LIMIT_MARGIN` inside the joint limits, as
    the finger clips do (the SMPL-X round trip is exact there).
    """
    lo, hi = hand.lo, hand.hi
    closed = np.zeros(hand.model.nq)
    closed[to_qpos] = ref.hand_qpos if closed_hinges is None else closed_hinges
    pre = np.zeros(hand.model.nq)
    pre[to_qpos] = grip.open_ctrl
    pre[to_qpos[:3]] = ref.hand_qpos[:3]
    rng = np.random.default_rng(GRASP_SEED + seed_offset)
    rest = rng.uniform(*REST_BLEND) * relaxed
    rest[to_qpos[:3]] = ref.hand_qpos[:3]
    return grasp_clip_qpos(rest, pre, np.clip(closed, lo, hi), rng, lo, hi, fps=fps)


@functools.cache
def _hand_model() -> _HandModel:
    """The ``hand`` model variant, built once per process."""
    return _HandModel()


def closing_clip(ref, grip, seed: int = 0) -> tuple[MotionClip, dict[str, float]]:
    """One clip of ``ref`` closing with ``grip``'s pre-shape, and its phase times (s).

    The same construction as the library's grasp clips, seeded by ``seed`` instead of the
    clip's place in the library (e.g. to infer a latent from a reference's own closing).
    """
    hand = _hand_model()
    relaxed = hand.pose(_synergy("relaxed"))
    q, phases = _clip_qpos(hand, _actuator_to_qpos(hand), ref, grip, relaxed, seed)
    return qpos_to_hand_clip(hand, q, f"closing_{ref.approach}", DEFAULT_FPS), phases


def _synergy(name: str) -> dict[str, float]:
    from hoi_envs.grasp.hand_poses import SYNERGY_POSES

    return dict(SYNERGY_POSES[name])


def _with_source(clip: MotionClip, source: str) -> MotionClip:
    return dataclasses.replace(clip, source=source)
