"""Surface points of MuJoCo geoms: the "vertices" the metrics are computed on.

The paper evaluates metrics on SMPL-X / MANO vertices. Without the SMPL-X model we use
points sampled uniformly (by area) on the humanoid's collision geoms instead. Sampling is
done once per model in each geom's local frame (:func:`sample_geom_surface_points`) and the
samples are posed every frame from ``data.geom_xpos`` / ``data.geom_xmat``
(:func:`posed_points`). The per-primitive samplers are pure numpy and reused for the
analytic hand shapes of :mod:`hoi_envs.metrics.hand_shapes`.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass
from typing import Final

import mujoco
import numpy as np

from hoi_envs.metrics._validation import check_positive, points_by_frame

DEFAULT_DENSITY_PER_M2: Final[float] = 20_000.0
"""Surface points per m^2. MANO has 778 vertices on ~0.04 m^2 of hand surface, i.e. about
20k per m^2; sampling collision geoms at the same density keeps contact ratios comparable."""

MIN_POINTS_PER_GEOM: Final[int] = 8
"""Lower bound of samples per geom, so that tiny finger segments are never empty."""

_SUPPORTED: Final[dict[int, str]] = {
    int(mujoco.mjtGeom.mjGEOM_SPHERE): "sphere",
    int(mujoco.mjtGeom.mjGEOM_CAPSULE): "capsule",
    int(mujoco.mjtGeom.mjGEOM_ELLIPSOID): "ellipsoid",
    int(mujoco.mjtGeom.mjGEOM_CYLINDER): "cylinder",
    int(mujoco.mjtGeom.mjGEOM_BOX): "box",
    int(mujoco.mjtGeom.mjGEOM_MESH): "mesh",
}


def _unit_vectors(n: int, rng: np.random.Generator) -> np.ndarray:
    v = rng.normal(size=(n, 3))
    return v / np.linalg.norm(v, axis=1, keepdims=True)


def sample_sphere(radius: float, n: int, rng: np.random.Generator) -> np.ndarray:
    """``n`` uniform points on a sphere of ``radius`` centred at the origin."""
    return radius * _unit_vectors(n, rng)


def sample_capsule(radius: float, half_length: float, n: int, rng: np.random.Generator):
    """``n`` uniform points on a capsule along local z (MuJoCo's size = r, half-length)."""
    side = 4.0 * np.pi * radius * half_length
    caps = 4.0 * np.pi * radius**2
    on_side = rng.random(n) < side / (side + caps)
    out = sample_sphere(radius, n, rng)
    out[:, 2] += np.where(out[:, 2] >= 0.0, half_length, -half_length)
    m = int(on_side.sum())
    phi = rng.uniform(0.0, 2.0 * np.pi, m)
    out[on_side] = np.stack(
        [radius * np.cos(phi), radius * np.sin(phi), rng.uniform(-half_length, half_length, m)],
        axis=1,
    )
    return out


def sample_cylinder(radius: float, half_length: float, n: int, rng: np.random.Generator):
    """``n`` uniform points on a closed cylinder along local z."""
    side = 4.0 * np.pi * radius * half_length
    caps = 2.0 * np.pi * radius**2
    on_side = rng.random(n) < side / (side + caps)
    phi = rng.uniform(0.0, 2.0 * np.pi, n)
    rho = np.where(on_side, radius, radius * np.sqrt(rng.random(n)))
    z = np.where(on_side, rng.uniform(-half_length, half_length, n), 0.0)
    z = np.where(on_side, z, np.where(rng.random(n) < 0.5, -half_length, half_length))
    return np.stack([rho * np.cos(phi), rho * np.sin(phi), z], axis=1)


def sample_box(half_extents: np.ndarray, n: int, rng: np.random.Generator) -> np.ndarray:
    """``n`` uniform points on the surface of a box with ``half_extents`` (3,)."""
    h = np.asarray(half_extents, dtype=np.float64)
    areas = np.array([h[1] * h[2], h[0] * h[2], h[0] * h[1]])  # faces normal to x, y, z
    axis = rng.choice(3, size=n, p=areas / areas.sum())
    out = rng.uniform(-1.0, 1.0, size=(n, 3)) * h
    sign = np.where(rng.random(n) < 0.5, -1.0, 1.0)
    out[np.arange(n), axis] = sign * h[axis]
    return out


def sample_ellipsoid(radii: np.ndarray, n: int, rng: np.random.Generator) -> np.ndarray:
    """``n`` uniform points on an ellipsoid by rejection on the sphere's area element."""
    r = np.asarray(radii, dtype=np.float64)
    out = np.empty((0, 3))
    while len(out) < n:
        u = _unit_vectors(2 * n, rng)
        # Area element of the map u -> r*u relative to the unit sphere, up to r.prod().
        w = np.linalg.norm(u / r, axis=1)
        keep = rng.random(2 * n) * (1.0 / r.min()) < w
        out = np.concatenate([out, u[keep] * r])
    return out[:n]


def sample_triangles(
    vertices: np.ndarray, faces: np.ndarray, n: int, rng: np.random.Generator
) -> np.ndarray:
    """``n`` area-uniform points on a triangle mesh."""
    tri = np.asarray(vertices, dtype=np.float64)[np.asarray(faces)]
    areas = 0.5 * np.linalg.norm(np.cross(tri[:, 1] - tri[:, 0], tri[:, 2] - tri[:, 0]), axis=1)
    idx = rng.choice(len(tri), size=n, p=areas / areas.sum())
    a, b = rng.random(n), rng.random(n)
    flip = a + b > 1.0
    a, b = np.where(flip, 1.0 - a, a), np.where(flip, 1.0 - b, b)
    t = tri[idx]
    return t[:, 0] + a[:, None] * (t[:, 1] - t[:, 0]) + b[:, None] * (t[:, 2] - t[:, 0])


def primitive_area(kind: str, size: np.ndarray) -> float:
    """Surface area (m^2) of a primitive given MuJoCo's ``geom_size`` convention."""
    s = np.asarray(size, dtype=np.float64)
    if kind == "sphere":
        return 4.0 * np.pi * s[0] ** 2
    if kind == "capsule":
        return 4.0 * np.pi * s[0] ** 2 + 4.0 * np.pi * s[0] * s[1]
    if kind == "cylinder":
        return 2.0 * np.pi * s[0] ** 2 + 4.0 * np.pi * s[0] * s[1]
    if kind == "box":
        return 8.0 * (s[0] * s[1] + s[1] * s[2] + s[0] * s[2])
    if kind == "ellipsoid":  # Knud Thomsen's approximation, error < 1.1 %.
        p = 1.6075
        a, b, c = s[:3] ** p
        return 4.0 * np.pi * ((a * b + a * c + b * c) / 3.0) ** (1.0 / p)
    raise ValueError(f"kind must be one of sphere/capsule/cylinder/box/ellipsoid, got {kind!r}")


def body_geoms(model: mujoco.MjModel, bodies: Sequence[str]) -> np.ndarray:
    """Ids of the non-plane geoms of the named bodies.

    Raises:
        ValueError: The model lacks some of the bodies (names them).
    """
    ids = [mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_BODY, b) for b in bodies]
    missing = [b for b, i in zip(bodies, ids, strict=True) if i < 0]
    if missing:
        raise ValueError(f"the model has no bodies {missing} (of {tuple(bodies)})")
    return np.flatnonzero(np.isin(model.geom_bodyid, ids) & (model.geom_type != 0))


@dataclass(frozen=True)
class GeomSurfaceSamples:
    """Surface samples of a set of geoms, in each geom's local frame.

    Attributes:
        geom_ids: ``(M,)`` sampled geom ids, in model order.
        geom_of_point: ``(N,)`` geom id of every sample.
        points_local: ``(N, 3)`` sample positions in their geom's frame.
    """

    geom_ids: np.ndarray
    geom_of_point: np.ndarray
    points_local: np.ndarray


def _mesh_arrays(model: mujoco.MjModel, mesh_id: int) -> tuple[np.ndarray, np.ndarray]:
    va, vn = model.mesh_vertadr[mesh_id], model.mesh_vertnum[mesh_id]
    fa, fn = model.mesh_faceadr[mesh_id], model.mesh_facenum[mesh_id]
    # NOTE: mesh_face indices are relative to the mesh's own first vertex, and MuJoCo
    # stores mesh_vert already in the geom frame (it re-centres meshes and moves geom_pos).
    return model.mesh_vert[va : va + vn].astype(np.float64), model.mesh_face[fa : fa + fn]


def sample_geom_surface_points(
    model: mujoco.MjModel,
    body_ids: Sequence[int] | None = None,
    geom_ids: Sequence[int] | None = None,
    density_per_m2: float = DEFAULT_DENSITY_PER_M2,
    seed: int = 0,
    min_points_per_geom: int = MIN_POINTS_PER_GEOM,
) -> GeomSurfaceSamples:
    """Samples points uniformly by area on geoms of a MuJoCo model, in geom-local frames.

    Geoms are selected by ``geom_ids``, or else by the bodies in ``body_ids`` (their geoms
    of a supported type), or else all geoms of supported types. Supported: sphere, capsule,
    ellipsoid, cylinder, box and mesh; planes, height fields and SDF geoms are skipped when
    selected by body and rejected when named in ``geom_ids``.

    Args:
        model: Compiled model.
        body_ids: Bodies whose geoms to sample.
        geom_ids: Geoms to sample (takes precedence over ``body_ids``).
        density_per_m2: Samples per m^2 of surface (default 20k, MANO's density).
        seed: Seed of the sampler; the same seed gives the same points.
        min_points_per_geom: Lower bound of samples per geom.

    Returns:
        The samples; pose them with :func:`posed_points`.

    Raises:
        ValueError: On unknown ids, an unsupported geom in ``geom_ids``, an empty selection
            or a non-positive density.
    """
    density_per_m2 = check_positive(density_per_m2, "density_per_m2")
    if geom_ids is not None:
        ids = [int(g) for g in geom_ids]
        bad = [g for g in ids if not 0 <= g < model.ngeom]
        if bad:
            raise ValueError(f"geom_ids {bad} out of range [0, {model.ngeom})")
        unsupported = [g for g in ids if int(model.geom_type[g]) not in _SUPPORTED]
        if unsupported:
            raise ValueError(
                f"geom_ids {unsupported} have unsupported types "
                f"{[int(model.geom_type[g]) for g in unsupported]}; supported: "
                f"{sorted(_SUPPORTED.values())}"
            )
    else:
        selected = np.arange(model.ngeom)
        if body_ids is not None:
            bodies = [int(b) for b in body_ids]
            bad = [b for b in bodies if not 0 <= b < model.nbody]
            if bad:
                raise ValueError(f"body_ids {bad} out of range [0, {model.nbody})")
            selected = selected[np.isin(model.geom_bodyid, bodies)]
        ids = [int(g) for g in selected if int(model.geom_type[g]) in _SUPPORTED]
    if not ids:
        raise ValueError("no geoms of a supported type selected; check body_ids / geom_ids")

    rng = np.random.default_rng(seed)
    chunks, owners = [], []
    for g in ids:
        kind = _SUPPORTED[int(model.geom_type[g])]
        size = model.geom_size[g]
        if kind == "mesh":
            verts, faces = _mesh_arrays(model, int(model.geom_dataid[g]))
            tri = verts[faces]
            area = (
                0.5
                * np.linalg.norm(
                    np.cross(tri[:, 1] - tri[:, 0], tri[:, 2] - tri[:, 0]), axis=1
                ).sum()
            )
        else:
            area = primitive_area(kind, size)
        n = max(int(min_points_per_geom), round(area * density_per_m2))
        if kind == "sphere":
            pts = sample_sphere(size[0], n, rng)
        elif kind == "capsule":
            pts = sample_capsule(size[0], size[1], n, rng)
        elif kind == "cylinder":
            pts = sample_cylinder(size[0], size[1], n, rng)
        elif kind == "box":
            pts = sample_box(size, n, rng)
        elif kind == "ellipsoid":
            pts = sample_ellipsoid(size, n, rng)
        else:
            pts = sample_triangles(verts, faces, n, rng)
        chunks.append(pts)
        owners.append(np.full(n, g, dtype=np.int64))
    return GeomSurfaceSamples(
        geom_ids=np.asarray(ids, dtype=np.int64),
        geom_of_point=np.concatenate(owners),
        points_local=np.concatenate(chunks),
    )


def posed_points(
    model: mujoco.MjModel, data: mujoco.MjData, samples: GeomSurfaceSamples
) -> np.ndarray:
    """World positions ``(N, 3)`` of the samples for the current ``data`` (after forward).

    NOTE: ``geom_xpos`` / ``geom_xmat`` are only current after ``mj_forward`` /
    ``mj_kinematics`` (or a step); setting ``qpos`` alone does not update them.
    """
    if samples.geom_of_point.size and samples.geom_of_point.max() >= model.ngeom:
        raise ValueError(
            f"samples reference geom {samples.geom_of_point.max()} but model has {model.ngeom}"
        )
    g = samples.geom_of_point
    rot = data.geom_xmat[g].reshape(-1, 3, 3)
    return data.geom_xpos[g] + np.einsum("nij,nj->ni", rot, samples.points_local)


def lowest_points(points: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Lowest point (min world z) of every frame.

    Args:
        points: ``(N, 3)`` or ``(T, N, 3)`` world points.

    Returns:
        ``(lowest, index)``: ``(T, 3)`` lowest points and their ``(T,)`` indices (``T = 1``
        for a single frame).
    """
    pts = points_by_frame(points, "points")
    idx = pts[..., 2].argmin(axis=1)
    return pts[np.arange(len(pts)), idx], idx
