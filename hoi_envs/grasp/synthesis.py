"""Physics grasp-reference synthesis: hand pose references Ψ for any library object.

The paper takes its hand-object pose references Ψ = (θ̄_h, t̄_h, T̄_o) from GRAB (section 3,
appendix B.2). Without GRAB, :func:`synthesize_grasps` finds references for any object by
simulation, and :func:`load_grasps` caches them per object.

Procedure (one MuJoCo model: the detached ``hand`` variant with finger self-collision, its
``hand_mount`` turned into a mocap body, the object upright on a free joint):

1. **Candidates.** Approach directions ``d`` (unit vectors from the object centre to the
   palm): straight from above, then rings at :data:`RING_ELEVATIONS_DEG` with a seeded
   azimuth offset. Each direction is tried with each grip of
   :mod:`hoi_envs.grasp.grips` (``power``: palm against the object, fist closing;
   ``tripod``: thumb opposing the index and middle fingers), with the grip's number of
   wrist rolls about ``d`` and one candidate per aim point of the grip. The palm normal
   (canonical ``-y``) points at the object centre. Candidates whose forearm would go
   through the table (an elbow point :data:`ELBOW_REACH_M` up the forearm lower than
   :data:`ELBOW_CLEARANCE_M` above the table top) are dropped.
2. **Approach.** The hand, in the grip's pre-shape, starts :data:`APPROACH_START_M` out
   from its aim (power: a palm point at :data:`STANDOFF_M` from the surface found with
   ``mj_ray`` on the collision geoms; tripod: the thumb-index meeting point at the object
   centre) and moves in at :data:`APPROACH_SPEED` until the palm or a proximal phalanx
   touches the object or the aim is reached. Gravity is off and the object is pinned. A
   virtual table plane at the object's lowest point collides with the hand only; a hand
   that cannot clear it is raised.
3. **Close.** GraspIt-style auto-grasp under PD (:func:`close_fingers`): the targets ramp
   to the grip's closing targets over :data:`CLOSE_S`; a joint stops when its segment or a
   distal one touches, its target then :data:`SQUEEZE_RAD` beyond; :data:`SETTLE_S` to
   settle.
4. **Hold with the closing targets.** The object released, the table removed, gravity on,
   nothing else changed, for ``hold_s`` (the paper's 0.5 s success window,
   :data:`GRASP_HOLD_S`): the object must stay within :data:`MAX_SLIP_M` of its pose relative
   to the wrist. The reference hinges are the settled ones moved
   :data:`REFERENCE_SQUEEZE_FRACTION` of the way to the closing targets.
5. **Replay test.** As a user of Ψ would: fresh simulation state, the object upright at its
   initial pose with the hand placed by Ψ, velocities zero, PD targets = the reference pose,
   gravity on, no table, ``hold_s`` again (also with the object 1 mm lower,
   :data:`REPLAY_OFFSETS_M`), then a shake (:data:`SHAKE_AMPLITUDE_M`, :data:`SHAKE_ANGLE_RAD`,
   :data:`SHAKE_FREQ_HZ`, :data:`SHAKE_S`) applied as the inertial load of a shaken mount
   (:func:`~hoi_envs.grasp.hand_sim.shake_gravity`: a moved mocap mount drags nothing by
   friction). Ψ (hinges, wrist pose and hand-object contacts in the object frame) is read at
   the start of this replay.
6. **Formed on the free object.** Each holding grasp is checked as ``FullBodyGrasp-v0``
   needs it (:func:`~hoi_envs.grasp.verify.close_lift`): the object free on a table, the hand
   approaching in the grip's pre-shape, the fingers ramped to Ψ, then a 10 cm lift. Closing
   on the pinned object says nothing about this: with the object free, the first touching
   finger pushes it away, and of the holding grasps of the sphere, the procedural mug and
   the cylinder only 4 of 9, 1 of 21 and 6 of 11 close and lift (12 directions, seed 0).
7. **Keep.** The grasps formed in step 6 (all holding grasps when none is), with at least
   two contact bodies, one of them the thumb or the palm, are ranked: those whose wrist
   starts :data:`START_CLEARANCE_M` above the object's lowest point first, then by
   :func:`grasp_score`; the first ``n_keep`` distinct ones are returned.

Two tiers: the search above keeps the hand above the table (``table_clear``). Only if no
candidate of it holds is it repeated without the virtual table, over the whole sphere of
directions (:data:`LOWER_RING_ELEVATIONS_DEG`, plus straight from below). NOTE: why the
power grip alone fails on upright boxes and cylinders is in :mod:`hoi_envs.grasp.grips`;
with the tripod they get side grasps (measured at 10 deg elevation; top approaches still
hold none). The flat library ``box`` (5 cm tall) gets no table-clear grasp and falls back
to table-free references. Everything is deterministic for a seed.
"""

from __future__ import annotations

import math
from typing import Final

import numpy as np

from hoi_envs.grasp.candidate import Outcome, run_candidate
from hoi_envs.grasp.hand_sim import THUMB_BODIES, GraspSim, synthesis_model
from hoi_envs.grasp.reference import GraspReference
from hoi_envs.grasp.verify import close_lift
from hoi_envs.util.rotations import matrix_to_axis_angle
from smplx_assets.contact import ContactModel
from smplx_assets.humanoid.body import BodySpec, neutral_body
from smplx_assets.humanoid.pose import PoseConverter
from smplx_assets.objects.library import ObjectAsset, load_object

__all__ = [
    "GRASP_HOLD_S",
    "SYNTHESIZER_VERSION",
    "GraspSynthesisError",
    "approach_directions",
    "grasp_score",
    "synthesize_grasps",
]

SYNTHESIZER_VERSION: Final[int] = 4
"""Bump when the procedure changes: it is part of the cache key (2: references whose wrist
starts above the support kept first; 3: the tripod grip with thumb opposition, pre-shaped
hands, squeezed reference hinges; 4: the shake as an inertial load, references that close
on the free object kept before the others). The contact model the references are
synthesised under is part of the cache key too (:func:`~hoi_envs.grasp.cache.cache_key`)."""

START_CLEARANCE_M: Final[float] = 0.02
"""References whose wrist lies at least this far above the object's lowest point are kept
before the others (then by score): an episode starts from a reference only when its wrist
is above the table top by more than the reference noise (1 cm; ``FullBodyGrasp-v0`` checks
it with ``wrist_table_clearance``)."""

GRASP_HOLD_S: Final[float] = 0.5
"""Grasp success window (s): the object is held for 0.5 s without dropping (paper section
4.1 and appendix C)."""

RING_ELEVATIONS_DEG: Final[tuple[float, ...]] = (10.0, 45.0)
"""Elevations (deg above the horizontal) of the rings of approach directions after the
straight-from-above one (table-clear search)."""

LOWER_RING_ELEVATIONS_DEG: Final[tuple[float, ...]] = (-45.0, 0.0, 45.0)
"""Rings of the fallback search without a table (after straight from above and below)."""

DEDUP_POS_M: Final[float] = 0.015
DEDUP_ANGLE_RAD: Final[float] = math.radians(20.0)
"""Two kept grasps must differ by more than this in wrist position or rotation."""


class GraspSynthesisError(RuntimeError):
    """No candidate grasp held the object."""


def approach_directions(n: int, seed: int, *, lower: bool = False) -> list[np.ndarray]:
    """``n`` unit approach directions (object centre -> palm).

    The first is straight from above (then straight from below when ``lower``); the others
    are spread over the rings at :data:`RING_ELEVATIONS_DEG` (or
    :data:`LOWER_RING_ELEVATIONS_DEG` when ``lower``), evenly in azimuth with a seeded
    offset per ring.
    """
    if n < 1:
        raise ValueError(f"n_directions must be >= 1, got {n}")
    rng = np.random.default_rng(seed)
    dirs = [np.array([0.0, 0.0, 1.0])]
    if lower and n > 1:
        dirs.append(np.array([0.0, 0.0, -1.0]))
    rings = LOWER_RING_ELEVATIONS_DEG if lower else RING_ELEVATIONS_DEG
    rest = n - len(dirs)
    for r, elev in enumerate(rings):
        count = rest // len(rings) + (1 if r < rest % len(rings) else 0)
        offset = rng.uniform(0.0, 2.0 * math.pi)
        e = math.radians(elev)
        for k in range(count):
            az = offset + 2.0 * math.pi * k / count
            dirs.append(
                np.array([math.cos(e) * math.cos(az), math.cos(e) * math.sin(az), math.sin(e)])
            )
    return dirs


def grasp_score(contacts: np.ndarray, slip: float) -> float:
    """Score of a holding grasp: more contact bodies, palm and thumb contact, less slip.

    ``score = n_contact_bodies + 2 [palm] + 1 [any thumb segment] - 100 slip_m``
    (1 cm of slip costs as much as one contact body).
    """
    c = np.asarray(contacts, dtype=bool)
    thumb = c[THUMB_BODIES].any()
    return float(c.sum() + 2.0 * c[0] + 1.0 * thumb - 100.0 * slip)


def resolve_object(obj: ObjectAsset | str) -> ObjectAsset:
    """The asset itself, or the library object of that name."""
    if isinstance(obj, ObjectAsset):
        return obj
    if isinstance(obj, str):
        return load_object(obj)
    raise TypeError(f"obj must be an ObjectAsset or an object name, got {type(obj).__name__}")


def _distinct(a: Outcome, kept: list[Outcome]) -> bool:
    for b in kept:
        dp = np.linalg.norm(a.wrist_pos_obj - b.wrist_pos_obj)
        cos = (np.trace(a.wrist_rot_obj.T @ b.wrist_rot_obj) - 1.0) / 2.0
        ang = math.acos(max(-1.0, min(1.0, cos)))
        if dp < DEDUP_POS_M and ang < DEDUP_ANGLE_RAD:
            return False
    return True


def _search(
    sim: GraspSim, n_directions: int, seed: int, hold_s: float, table: bool
) -> tuple[list[tuple[float, str, Outcome]], dict[str, int]]:
    """Run every candidate of one search tier; (score, approach, outcome) and failures."""
    results: list[tuple[float, str, Outcome]] = []
    failures: dict[str, int] = {}
    tier = "table" if table else "free"
    for i, d_app in enumerate(approach_directions(n_directions, seed, lower=not table)):
        for grip in sim.grips:
            for r in range(grip.n_rolls):
                roll = 2.0 * math.pi * r / grip.n_rolls
                for a in range(len(grip.aim_points)):
                    out = run_candidate(sim, d_app, roll, grip, a, hold_s, table)
                    if isinstance(out, str):
                        failures[out] = failures.get(out, 0) + 1
                    else:
                        name = f"{tier}_{grip.name}_dir{i:02d}_roll{r}_aim{a}"
                        results.append((grasp_score(out.contacts, out.slip), name, out))
    return results, failures


def _simulate(
    obj: ObjectAsset,
    body: BodySpec,
    n_keep: int,
    n_directions: int,
    seed: int,
    hold_s: float,
    contact: ContactModel | str | None = None,
) -> tuple[list[GraspReference], dict[str, int]]:
    """Both search tiers (the table-free one only if the first found nothing).

    Returns:
        The kept references and the failure counts by reason (over all tried candidates).
    """
    sim = synthesis_model(obj, body, contact)
    conv = PoseConverter(sim.model, body.smplx_pelvis)
    failures: dict[str, int] = {}
    results: list[tuple[float, str, Outcome]] = []
    for table in (True, False):
        results, fails = _search(sim, n_directions, seed, hold_s, table)
        for k, v in fails.items():
            failures[k] = failures.get(k, 0) + v
        if results:
            break
    bottom = float(obj.bounds[0][2])
    refs = [_reference(obj, sim, conv, score, approach, out) for score, approach, out in results]
    formed = [close_lift(sim, ref).held for ref in refs]
    if any(formed):
        keep = [k for k, ok in enumerate(formed) if ok]
    else:
        keep = list(range(len(refs)))

    def rank(k: int) -> tuple[bool, float, str]:
        score, approach, out = results[k]
        low = out.wrist_pos_obj[2] - bottom < START_CLEARANCE_M
        return (low, -score, approach)

    kept: list[int] = []
    for k in sorted(keep, key=rank):
        if len(kept) == n_keep:
            break
        if _distinct(results[k][2], [results[c][2] for c in kept]):
            kept.append(k)
    if refs:
        failures["not formed on the free object"] = len(refs) - sum(formed)
    return [refs[k] for k in kept], failures


def _reference(
    obj: ObjectAsset, sim: GraspSim, conv: PoseConverter, score: float, approach: str,
    out: Outcome,
) -> GraspReference:  # fmt: skip
    """The :class:`GraspReference` of a holding candidate."""
    qpos = sim.model.qpos0.copy()
    qpos[sim.act_qpos] = out.hand_qpos
    fingers = conv.to_smplx(qpos)["right_hand_pose"]
    aa = np.vstack([matrix_to_axis_angle(out.wrist_rot_obj)[None], fingers])
    return GraspReference(
        object_name=obj.name,
        hand_qpos=out.hand_qpos,
        hand_pose_aa=aa,
        wrist_pos_obj=out.wrist_pos_obj,
        wrist_rot_obj=out.wrist_rot_obj,
        joint_pos_obj=out.joint_pos_obj,
        fingertip_pos_obj=out.fingertip_pos_obj,
        target_contacts=out.contacts,
        object_pose=np.array([0.0, 0.0, 0.0, 1.0, 0.0, 0.0, 0.0]),
        score=score,
        approach=approach,
        table_clear=approach.startswith("table"),
    )


def check_arguments(n_keep: int, n_directions: int, hold_s: float) -> None:
    """Raise ``ValueError`` naming the first bad synthesis argument."""
    if not isinstance(n_keep, int) or n_keep < 1:
        raise ValueError(f"n_keep must be an integer >= 1, got {n_keep!r}")
    if not isinstance(n_directions, int) or n_directions < 1:
        raise ValueError(f"n_directions must be an integer >= 1, got {n_directions!r}")
    if not (math.isfinite(hold_s) and hold_s > 0):
        raise ValueError(f"hold_s must be a finite number > 0 (s), got {hold_s!r}")


def synthesize_grasps(
    obj: ObjectAsset | str,
    *,
    n_keep: int = 4,
    n_directions: int = 12,
    seed: int = 0,
    body: BodySpec | None = None,
    hold_s: float = GRASP_HOLD_S,
    contact: ContactModel | str | None = None,
) -> list[GraspReference]:
    """Synthesise grasp references by simulation (module docstring), best first.

    Args:
        obj: The object, or its library name.
        n_keep: How many distinct holding grasps to return at most.
        n_directions: Approach directions per search tier (each with every grip's rolls
            and aim points).
        seed: Seed of the approach-direction azimuths.
        body: Body shape (default the neutral body).
        hold_s: Hold-test duration (s); the paper's grasp success window by default.
        contact: Contact model of the simulation (default
            :data:`~smplx_assets.contact.DEFAULT_CONTACT_MODEL`).

    Returns:
        Up to ``n_keep`` references, best score first. References with ``table_clear``
        keep the hand above the object's lowest point (reachable with the object on a
        table); only when no such grasp holds are table-free ones returned.

    Raises:
        GraspSynthesisError: No candidate held the object (names the object and how many
            candidates were tried, by failure reason).
        ValueError: On a bad argument.
    """
    check_arguments(n_keep, n_directions, hold_s)
    asset = resolve_object(obj)
    body = body or neutral_body()
    refs, failures = _simulate(asset, body, n_keep, n_directions, seed, hold_s, contact)
    if not refs:
        tried = sum(failures.values())
        raise GraspSynthesisError(
            f"no holding grasp found for object {asset.name!r}: {tried} candidates tried "
            f"({', '.join(f'{v} {k}' for k, v in sorted(failures.items()))})"
        )
    return refs
