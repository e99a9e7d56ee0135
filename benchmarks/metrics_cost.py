"""Per-frame cost of the evaluation metrics (hoi_envs.metrics), printed as JSON.

Object: a procedural capsule (r 4 cm, 18 cm long) with 2,048 faces, watertight. Hand
surrogate: a palm box and 15 finger capsules wrapped around the object, penetrating it by
~2 mm, with 778 surface points (MANO's vertex count). The baseline (trimesh's exact
``signed_distance`` and ``contains`` on the same 778 points) is measured in the same run.
Runs in well under a minute on one core.
"""

from __future__ import annotations

import itertools
import json
import time

import numpy as np
import trimesh

from hoi_envs.metrics import (
    Box,
    Capsule,
    FclBroadPhase,
    ObjectSDF,
    contact_ratio,
    foot_skating,
    gaussian_smooth,
    ground_distance,
    interpenetration,
    smooth_axis_angle,
    targets_reached,
)

OBJ_R = 0.04
N_HAND_POINTS = 778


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
    broad = FclBroadPhase(mesh)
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
    res["fcl_broad_phase_16_pieces_ms"] = _best_ms(lambda: [broad.collides(s) for s in grasp])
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
    print(json.dumps({k: round(v, 4) if isinstance(v, float) else v for k, v in res.items()},
                     indent=2))  # fmt: skip


if __name__ == "__main__":
    main()
