"""Per-frame cost of the evaluation metrics (hoi_envs.metrics), printed as JSON.

Object: a procedural capsule (r 4 cm, 18 cm long) with 2,048 faces, watertight. Hand
surrogate: a palm box and 15 finger capsules wrapped around the object, penetrating it by
~2 mm, with 778 surface points (MANO's vertex count). The baseline (trimesh's exact
``signed_distance`` and ``contains`` on the same 778 points) is measured in the same run.

``protocol``: the evaluation protocol's IV / ID of one evaluated frame
(:meth:`~hoi_envs.metrics.protocol.MotionEvaluator.frame_interpenetration`: hand geoms posed
by MuJoCo, FCL stage, SDF depth and voxel volume) with and without the FCL stage
(``EvaluationConfig.fcl_broad_phase``), both evaluators measured in this run, for the box
(one convex piece) and the procedural mug (14 pieces): 20 poses each of the humanoid's right
hand (fingers curled at random) against the object at a random orientation, placed along a
random direction so that the closest hand point is *deep* (palm at the object's centre),
*contact* (0.5-4 mm inside), *near* (2-15 mm outside) or *far* (3-10 cm outside).
``ratio`` is with / without FCL; ``identical`` whether IV and ID agree exactly on every pose.
The default keeps the FCL stage on while the overall ratio stays <= 1.1.

``contact_ratio_candidates``: the protocol computes CR from one SDF lookup of the frame's
hand points; the alternative measured beside it poses the hand geoms, asks FCL for each
piece's distance to the object and looks up only the points of pieces within the contact
threshold plus the grid's reach. The protocol keeps the plain lookup (see the ratio).

Runs in about a minute on one core (the SDF grids of the two objects come from the cache
after the first run).
"""

from __future__ import annotations

import itertools
import json
import time

import mujoco
import numpy as np
import trimesh

from hoi_envs.metrics import (
    CONTACT_THRESHOLD,
    Box,
    Capsule,
    FclBroadPhase,
    ObjectSDF,
    contact_ratio,
    foot_skating,
    gaussian_smooth,
    ground_distance,
    interpenetration,
    posed_points,
    shapes_from_mujoco,
    smooth_axis_angle,
    targets_reached,
)
from hoi_envs.metrics.protocol import EvaluationConfig, MotionEvaluator
from smplx_assets.objects.library import load_object

OBJ_R = 0.04
N_HAND_POINTS = 778
PROTOCOL_OBJECTS = ("box", "mug_procedural")
POSES_PER_KIND = 20
FINGERS = ("thumb", "index", "middle", "ring", "pinky")


def _best_ms(fn, repeats: int = 20, per: int = 1) -> float:
    fn()
    best = float("inf")
    for _ in range(repeats):
        t = time.perf_counter()
        fn()
        best = min(best, time.perf_counter() - t)
    return 1e3 * best / per


def _hand(offset: np.ndarray) -> list:
    """Palm box + 5 fingers x 3 capsule segments around the object, shifted by offset."""
    finger_r, bury = 0.008, 0.002
    ring = OBJ_R + finger_r - bury
    shapes: list = [Box(np.array([OBJ_R + 0.01 - bury, 0.0, 0.0]) + offset, np.eye(3),
                        np.array([0.01, 0.04, 0.045]))]  # fmt: skip
    for z in (-0.03, -0.01, 0.01, 0.03, -0.05):
        angles = np.linspace(0.3, 2.4, 4) * (1 if z > -0.04 else -1)
        pts = np.stack([ring * np.cos(angles), ring * np.sin(angles), np.full(4, z)], axis=1)
        shapes += [Capsule.from_endpoints(a + offset, b + offset, finger_r)
                   for a, b in itertools.pairwise(pts)]  # fmt: skip
    return shapes


def _hand_points(shapes: list, rng: np.random.Generator) -> np.ndarray:
    pts = np.concatenate([s.surface_points(density=60_000) for s in shapes])
    return pts[rng.choice(len(pts), N_HAND_POINTS, replace=False)]


def _rotation(rng: np.random.Generator) -> np.ndarray:
    quat = rng.normal(size=4)
    rot = np.zeros(9)
    mujoco.mju_quat2Mat(rot, quat / np.linalg.norm(quat))
    return rot.reshape(3, 3)


def _curled_hand(ev: MotionEvaluator, amount: float) -> tuple[np.ndarray, np.ndarray]:
    """A standing state with the right fingers at ``amount`` of their range, and hand points."""
    m = ev.model
    q = m.qpos0.copy()
    for j in range(m.njnt):
        name = m.joint(j).name
        if name.startswith("right_") and any(f in name for f in FINGERS):
            lo, hi = m.jnt_range[j]
            q[m.jnt_qposadr[j]] = np.clip(amount * (hi if abs(hi) > abs(lo) else lo), lo, hi)
    d = mujoco.MjData(m)
    d.qpos[:] = q
    mujoco.mj_kinematics(m, d)
    return q, posed_points(m, d, ev.hand_samples)


def _placed(ev, pts, rot, direction, target) -> np.ndarray:
    """Object position along ``direction`` where the closest hand point's SDF is ``target``."""
    centre, lo, hi = 0.5 * (ev.obj.bounds[0] + ev.obj.bounds[1]), 0.0, 0.5
    for _ in range(40):
        s = 0.5 * (lo + hi)
        pos = pts.mean(axis=0) + s * direction - rot @ centre
        lo, hi = (s, hi) if ev.sdf.query_world(pts, rot, pos).min() < target else (lo, s)
    return pts.mean(axis=0) + hi * direction - rot @ centre


def _poses(ev: MotionEvaluator, seed: int = 0) -> dict[str, list[tuple]]:
    """``{kind: [(qpos, hand points, object rotation, object position)]}``."""
    rng = np.random.default_rng(seed)
    kinds: dict[str, list[tuple]] = {"deep": [], "contact": [], "near": [], "far": []}
    centre = 0.5 * (ev.obj.bounds[0] + ev.obj.bounds[1])
    for _ in range(POSES_PER_KIND):
        q, pts = _curled_hand(ev, rng.uniform(0.2, 1.0))
        rot = _rotation(rng)
        direction = rng.normal(size=3)
        direction /= np.linalg.norm(direction)
        deep = pts.mean(axis=0) + rng.normal(scale=0.01, size=3) - rot @ centre
        kinds["deep"].append((q, pts, rot, deep))
        for kind, lo, hi in (("contact", -0.004, -0.0005), ("near", 0.002, 0.015),
                             ("far", 0.03, 0.1)):  # fmt: skip
            pos = _placed(ev, pts, rot, direction, rng.uniform(lo, hi))
            kinds[kind].append((q, pts, rot, pos))
    return kinds


def _frames_ms(ev: MotionEvaluator, frames: list[tuple]) -> float:
    return _best_ms(lambda: [ev.frame_interpenetration(*f) for f in frames], 5, len(frames))


def _cr_candidates(ev: MotionEvaluator, q, pts, rot, pos) -> float:
    """CR of one frame from FCL candidates: SDF lookups only of pieces near the object."""
    m, d = ev.model, ev.data
    d.qpos[:] = q
    mujoco.mj_kinematics(m, d)
    broad = ev.broad_phase
    broad.set_object_pose(rot, pos)
    reach = CONTACT_THRESHOLD + broad.margin
    near = [g for g, s in zip(ev.hand_geoms, shapes_from_mujoco(m, d, ev.hand_geoms))
            if broad.distance(s) <= reach]  # fmt: skip
    mask = np.isin(ev.hand_samples.geom_of_point, near)
    hits = np.count_nonzero(ev.sdf.query_world(pts[mask], rot, pos) <= CONTACT_THRESHOLD)
    return hits / len(pts)


def _protocol_cost(name: str) -> dict:
    obj = load_object(name)
    with_fcl = MotionEvaluator(obj)
    without = MotionEvaluator(obj, config=EvaluationConfig(fcl_broad_phase=False))
    kinds = _poses(with_fcl)
    out: dict = {
        "pieces": len(obj.collision_meshes),
        "grid_reach_mm": 1e3 * with_fcl.broad_phase.margin,
    }
    total_with = total_without = 0.0
    identical = True
    for kind, frames in kinds.items():
        a = [with_fcl.frame_interpenetration(*f) for f in frames]
        b = [without.frame_interpenetration(*f) for f in frames]
        ms_with, ms_without = _frames_ms(with_fcl, frames), _frames_ms(without, frames)
        total_with, total_without = total_with + ms_with, total_without + ms_without
        identical &= a == b
        out[kind] = {
            "iv_cm3": 1e6 * float(np.mean([r.volume for r in a])),
            "id_mm": 1e3 * float(np.mean([r.depth for r in a])),
            "ms_per_frame_fcl": ms_with,
            "ms_per_frame_no_fcl": ms_without,
            "ratio": ms_with / ms_without,
            "identical": a == b,
        }
    out["ms_per_frame_fcl"] = total_with / len(kinds)
    out["ms_per_frame_no_fcl"] = total_without / len(kinds)
    out["ratio"] = total_with / total_without
    out["identical"] = identical

    frames = [f for fs in kinds.values() for f in fs]
    lookup = [float(np.mean(with_fcl.sdf.query_world(p, r, t) <= CONTACT_THRESHOLD))
              for _, p, r, t in frames]  # fmt: skip
    out["contact_ratio_candidates"] = {
        "sdf_lookup_ms_per_frame": _best_ms(
            lambda: [with_fcl.sdf.query_world(p, r, t) for _, p, r, t in frames], 5, len(frames)
        ),
        "fcl_candidates_ms_per_frame": _best_ms(
            lambda: [_cr_candidates(with_fcl, *f) for f in frames], 5, len(frames)
        ),
        "identical": lookup == [_cr_candidates(with_fcl, *f) for f in frames],
    }
    c = out["contact_ratio_candidates"]
    c["ratio"] = c["fcl_candidates_ms_per_frame"] / c["sdf_lookup_ms_per_frame"]
    return out


def main() -> None:
    rng = np.random.default_rng(0)
    mesh = trimesh.creation.capsule(height=0.1, radius=OBJ_R, count=[32, 32])
    t = time.perf_counter()
    sdf = ObjectSDF.from_mesh(mesh)  # 48^3
    build_s = time.perf_counter() - t

    grasp = _hand(np.zeros(3))
    away = _hand(np.array([0.0, 0.0, 0.4]))
    points = _hand_points(grasp, rng)
    pts10k = rng.uniform(mesh.bounds[0] - 0.02, mesh.bounds[1] + 0.02, (10_000, 3))
    broad = FclBroadPhase.for_sdf(sdf, [mesh])
    hand_mesh = trimesh.util.concatenate(
        [trimesh.creation.capsule(height=2 * s.half_length, radius=s.radius, count=[8, 8])
         .apply_transform(np.block([[s.rotation, s.center[:, None]], [np.zeros((1, 3)), 1]]))
         for s in grasp[1:]]
    )  # fmt: skip

    res = {"object_faces": len(mesh.faces), "hand_points": N_HAND_POINTS, "sdf_build_s": build_s}
    res["sdf_lookup_778_ms"] = _best_ms(lambda: sdf(points))
    res["sdf_lookup_10k_ms"] = _best_ms(lambda: sdf(pts10k))
    res["trimesh_signed_distance_778_ms"] = _best_ms(
        lambda: trimesh.proximity.signed_distance(mesh, points), repeats=3
    )
    res["trimesh_contains_778_ms"] = _best_ms(lambda: mesh.contains(points), repeats=3)
    res["speedup_vs_signed_distance"] = (
        res["trimesh_signed_distance_778_ms"] / res["sdf_lookup_778_ms"]
    )
    res["speedup_vs_contains"] = res["trimesh_contains_778_ms"] / res["sdf_lookup_778_ms"]
    exact = -trimesh.proximity.signed_distance(mesh, points)
    grid = sdf(points)
    res["sdf_max_abs_error_mm"] = 1e3 * float(np.abs(grid - exact).max())
    res["sdf_sign_agreement"] = float(np.mean(np.sign(grid) == np.sign(exact)))

    ip = interpenetration(grasp, sdf, points=points)
    res["iv_grasp_cm3"] = 1e6 * ip.volume
    res["id_grasp_mm"] = 1e3 * ip.depth
    res["interpenetration_primitives_contact_ms"] = _best_ms(
        lambda: interpenetration(grasp, sdf, points=points)
    )
    res["interpenetration_primitives_contact_fcl_ms"] = _best_ms(
        lambda: interpenetration(grasp, sdf, points=points, broad_phase=broad)
    )
    res["interpenetration_no_contact_fcl_ms"] = _best_ms(
        lambda: interpenetration(away, sdf, broad_phase=broad)
    )
    res["fcl_broad_phase_16_pieces_ms"] = _best_ms(lambda: [broad.within_margin(s) for s in grasp])
    t = time.perf_counter()
    ip_mesh = interpenetration(hand_mesh, sdf)
    res["interpenetration_mesh_hand_ms"] = 1e3 * (time.perf_counter() - t)
    res["mesh_hand_faces"] = len(hand_mesh.faces)
    res["iv_fingers_mesh_cm3"] = 1e6 * ip_mesh.volume
    res["iv_fingers_primitives_cm3"] = 1e6 * interpenetration(grasp[1:], sdf).volume
    res["contact_ratio"] = contact_ratio(points, sdf)
    res["contact_ratio_ms"] = _best_ms(lambda: contact_ratio(points, sdf))

    n_frames = 300
    body = rng.uniform(0.0, 1.7, (n_frames, 1000, 3))
    feet = body[:, :100]
    wrist = np.cumsum(rng.normal(0, 0.01, (n_frames, 3)), axis=0)
    targets = wrist[::10] + 0.05
    poses = rng.normal(0, 0.3, (n_frames, 55, 3))
    res["ground_distance_per_frame_ms"] = _best_ms(lambda: ground_distance(body), per=n_frames)
    res["foot_skating_per_frame_ms"] = _best_ms(lambda: foot_skating(feet, 30), per=n_frames)
    res["targets_reached_per_frame_ms"] = _best_ms(
        lambda: targets_reached(wrist, targets, 30), per=n_frames
    )
    res["gaussian_smooth_165d_per_frame_ms"] = _best_ms(
        lambda: gaussian_smooth(poses.reshape(n_frames, -1)), per=n_frames
    )
    res["smooth_axis_angle_55j_per_frame_ms"] = _best_ms(
        lambda: smooth_axis_angle(poses), per=n_frames
    )
    res["protocol"] = {name: _protocol_cost(name) for name in PROTOCOL_OBJECTS}
    print(json.dumps(_rounded(res), indent=2))


def _rounded(value):
    if isinstance(value, dict):
        return {k: _rounded(v) for k, v in value.items()}
    return round(value, 4) if isinstance(value, float) else value


if __name__ == "__main__":
    main()
