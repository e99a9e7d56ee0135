"""Solid hand shapes with cheap point containment: the hand side of the IV metric.

Interpenetration volume needs "is this voxel inside the hand?". For a general hand mesh
that is a winding-number / ray test over all faces; for a hand made of convex parts it is
a handful of dot products. The simulated humanoid's hand *is* such a union (MuJoCo
capsules, boxes, spheres, convex meshes), so :func:`shapes_from_mujoco` turns its geoms
into shapes whose containment is analytic. A posed MANO-like mesh is supported as
:class:`MeshShape` (generalised winding number, slower).

Every shape is given in world coordinates and offers ``contains(points)``, ``aabb()``,
``bounding_sphere()``, ``surface_points()`` (the "vertices" of the depth metric) and
``fcl_object()`` (a *solid* FCL geometry for the broad phase).
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass
from typing import TYPE_CHECKING, Final

import mujoco
import numpy as np
import trimesh

from hoi_envs.metrics import surface
from hoi_envs.metrics.surface import DEFAULT_DENSITY_PER_M2

if TYPE_CHECKING:
    import fcl


def load_fcl():  # the python-fcl module
    """The ``fcl`` module (python-fcl), imported on first use: only FCL geometry needs it."""
    import fcl

    return fcl


_WINDING_CHUNK: Final[int] = 256
_EYE: Final[np.ndarray] = np.eye(3)


def _n_samples(area: float, density: float) -> int:
    return max(surface.MIN_POINTS_PER_GEOM, round(area * density))


def _box_aabb(center: np.ndarray, rotation: np.ndarray, half: np.ndarray) -> np.ndarray:
    ext = np.abs(rotation) @ half
    return np.stack([center - ext, center + ext])


@dataclass(frozen=True)
class Sphere:
    """A solid sphere."""

    center: np.ndarray
    radius: float

    def contains(self, points: np.ndarray) -> np.ndarray:
        """Mask of points inside (or on) the sphere."""
        return np.sum((points - self.center) ** 2, axis=-1) <= self.radius**2

    def aabb(self) -> np.ndarray:
        """``(2, 3)`` world bounds."""
        return np.stack([self.center - self.radius, self.center + self.radius])

    def bounding_sphere(self) -> tuple[np.ndarray, float]:
        """Centre and radius of a sphere enclosing the shape."""
        return np.asarray(self.center, float), float(self.radius)

    def surface_points(self, density: float = DEFAULT_DENSITY_PER_M2, seed: int = 0):
        """Area-uniform world surface samples (deterministic for a seed)."""
        n = _n_samples(surface.primitive_area("sphere", [self.radius]), density)
        return self.center + surface.sample_sphere(self.radius, n, np.random.default_rng(seed))

    def fcl_object(self) -> fcl.CollisionObject:
        """Solid FCL object at the shape's pose."""
        fcl = load_fcl()
        return fcl.CollisionObject(fcl.Sphere(self.radius), fcl.Transform(_EYE, self.center))


@dataclass(frozen=True)
class Capsule:
    """A solid capsule along the local z axis (MuJoCo's convention).

    Attributes:
        center: ``(3,)`` world centre.
        rotation: ``(3, 3)`` local-to-world rotation (column 2 is the axis).
        radius: Radius (m).
        half_length: Half length of the cylindrical part (m).
    """

    center: np.ndarray
    rotation: np.ndarray
    radius: float
    half_length: float

    @classmethod
    def from_endpoints(cls, p0: np.ndarray, p1: np.ndarray, radius: float) -> Capsule:
        """Capsule around the segment ``p0``-``p1``."""
        p0, p1 = np.asarray(p0, float), np.asarray(p1, float)
        axis = p1 - p0
        length = float(np.linalg.norm(axis))
        z = axis / length if length > 0 else np.array([0.0, 0.0, 1.0])
        helper = np.array([1.0, 0.0, 0.0]) if abs(z[0]) < 0.9 else np.array([0.0, 1.0, 0.0])
        x = np.cross(helper, z)
        x /= np.linalg.norm(x)
        rot = np.stack([x, np.cross(z, x), z], axis=1)
        return cls(0.5 * (p0 + p1), rot, float(radius), 0.5 * length)

    def contains(self, points: np.ndarray) -> np.ndarray:
        """Mask of points within ``radius`` of the axis segment."""
        axis = self.rotation[:, 2]
        rel = points - self.center
        s = np.clip(rel @ axis, -self.half_length, self.half_length)
        return np.sum((rel - s[:, None] * axis) ** 2, axis=-1) <= self.radius**2

    def aabb(self) -> np.ndarray:
        """``(2, 3)`` world bounds."""
        ext = np.abs(self.rotation[:, 2]) * self.half_length + self.radius
        return np.stack([self.center - ext, self.center + ext])

    def bounding_sphere(self) -> tuple[np.ndarray, float]:
        """Centre and radius of a sphere enclosing the shape."""
        return np.asarray(self.center, float), self.radius + self.half_length

    def surface_points(self, density: float = DEFAULT_DENSITY_PER_M2, seed: int = 0):
        """Area-uniform world surface samples (deterministic for a seed)."""
        area = surface.primitive_area("capsule", [self.radius, self.half_length])
        local = surface.sample_capsule(
            self.radius, self.half_length, _n_samples(area, density), np.random.default_rng(seed)
        )
        return self.center + local @ self.rotation.T

    def fcl_object(self) -> fcl.CollisionObject:
        """Solid FCL object at the shape's pose (FCL capsules also lie along local z)."""
        fcl = load_fcl()
        geom = fcl.Capsule(self.radius, 2.0 * self.half_length)
        return fcl.CollisionObject(geom, fcl.Transform(self.rotation, self.center))


@dataclass(frozen=True)
class Box:
    """A solid oriented box.

    Attributes:
        center: ``(3,)`` world centre.
        rotation: ``(3, 3)`` local-to-world rotation.
        half_extents: ``(3,)`` half sizes (MuJoCo's box ``size``).
    """

    center: np.ndarray
    rotation: np.ndarray
    half_extents: np.ndarray

    def contains(self, points: np.ndarray) -> np.ndarray:
        """Mask of points inside (or on) the box."""
        local = (points - self.center) @ self.rotation
        return np.all(np.abs(local) <= self.half_extents, axis=-1)

    def aabb(self) -> np.ndarray:
        """``(2, 3)`` world bounds."""
        return _box_aabb(self.center, self.rotation, np.asarray(self.half_extents, float))

    def bounding_sphere(self) -> tuple[np.ndarray, float]:
        """Centre and radius of a sphere enclosing the shape."""
        return np.asarray(self.center, float), float(np.linalg.norm(self.half_extents))

    def surface_points(self, density: float = DEFAULT_DENSITY_PER_M2, seed: int = 0):
        """Area-uniform world surface samples (deterministic for a seed)."""
        n = _n_samples(surface.primitive_area("box", self.half_extents), density)
        local = surface.sample_box(self.half_extents, n, np.random.default_rng(seed))
        return self.center + local @ self.rotation.T

    def fcl_object(self) -> fcl.CollisionObject:
        """Solid FCL object at the shape's pose (FCL boxes take full side lengths)."""
        fcl = load_fcl()
        geom = fcl.Box(*(2.0 * np.asarray(self.half_extents, float)))
        return fcl.CollisionObject(geom, fcl.Transform(self.rotation, self.center))


@dataclass(frozen=True)
class ConvexPiece:
    """A solid convex polyhedron as half-spaces ``n_k . x <= d_k`` (world frame).

    Build it with :meth:`from_trimesh`; the mesh's convex hull is used.
    """

    normals: np.ndarray
    offsets: np.ndarray
    vertices: np.ndarray
    faces: np.ndarray

    @classmethod
    def from_trimesh(
        cls,
        mesh: trimesh.Trimesh,
        rotation: np.ndarray | None = None,
        translation: np.ndarray | None = None,
    ) -> ConvexPiece:
        """Convex hull of ``mesh`` (optionally posed by ``rotation``, ``translation``)."""
        hull = mesh.convex_hull
        verts = np.asarray(hull.vertices, float)
        if rotation is not None:
            verts = verts @ np.asarray(rotation, float).T
        if translation is not None:
            verts = verts + np.asarray(translation, float)
        faces = np.asarray(hull.faces)
        tri = verts[faces]
        n = np.cross(tri[:, 1] - tri[:, 0], tri[:, 2] - tri[:, 0])
        n /= np.linalg.norm(n, axis=1, keepdims=True)
        d = np.einsum("ij,ij->i", n, tri[:, 0])
        # Coplanar triangles give duplicate planes; keep one of each.
        _, keep = np.unique(np.round(np.c_[n, d], 9), axis=0, return_index=True)
        return cls(n[keep], d[keep], verts, faces)

    def contains(self, points: np.ndarray) -> np.ndarray:
        """Mask of points inside (or on, within 1e-12 m) every half-space."""
        return np.all(points @ self.normals.T <= self.offsets + 1e-12, axis=-1)

    def aabb(self) -> np.ndarray:
        """``(2, 3)`` world bounds."""
        return np.stack([self.vertices.min(axis=0), self.vertices.max(axis=0)])

    def bounding_sphere(self) -> tuple[np.ndarray, float]:
        """Centre and radius of a sphere enclosing the shape."""
        c = self.vertices.mean(axis=0)
        return c, float(np.linalg.norm(self.vertices - c, axis=1).max())

    def surface_points(self, density: float = DEFAULT_DENSITY_PER_M2, seed: int = 0):
        """The hull vertices plus area-uniform surface samples."""
        tri = self.vertices[self.faces]
        area = 0.5 * np.linalg.norm(np.cross(tri[:, 1] - tri[:, 0], tri[:, 2] - tri[:, 0]), axis=1)
        n = _n_samples(float(area.sum()), density)
        extra = surface.sample_triangles(self.vertices, self.faces, n, np.random.default_rng(seed))
        return np.concatenate([self.vertices, extra])

    def fcl_object(self) -> fcl.CollisionObject:
        """Solid FCL convex object (vertices are already in the world)."""
        fcl = load_fcl()
        faces = np.hstack([np.full((len(self.faces), 1), 3), self.faces]).ravel()
        geom = fcl.Convex(self.vertices, len(self.faces), faces)
        return fcl.CollisionObject(geom, fcl.Transform())


@dataclass(frozen=True)
class MeshShape:
    """A posed, possibly open hand mesh (e.g. MANO) with winding-number containment.

    NOTE: MANO is open at the wrist, so ray-parity tests (``trimesh.contains``) are not
    reliable; the generalised winding number (Jacobson et al. 2013) degrades gracefully on
    open meshes: a point is inside when the winding number exceeds 0.5. It costs
    ``O(points * faces)``, which is why :func:`interpenetration` only asks it about voxels
    already known to be inside the object.
    """

    mesh: trimesh.Trimesh

    def contains(self, points: np.ndarray) -> np.ndarray:
        """Mask of points whose generalised winding number exceeds 0.5."""
        return winding_number(self.mesh.vertices, self.mesh.faces, points) > 0.5

    def aabb(self) -> np.ndarray:
        """``(2, 3)`` world bounds."""
        return np.asarray(self.mesh.bounds, float)

    def bounding_sphere(self) -> tuple[np.ndarray, float]:
        """Centre and radius of a sphere enclosing the shape."""
        v = np.asarray(self.mesh.vertices, float)
        c = v.mean(axis=0)
        return c, float(np.linalg.norm(v - c, axis=1).max())

    def surface_points(self, density: float = DEFAULT_DENSITY_PER_M2, seed: int = 0):
        """The mesh vertices (the paper's "MANO vertices"); density and seed are unused."""
        del density, seed
        return np.asarray(self.mesh.vertices, float)

    def fcl_object(self) -> fcl.CollisionObject:
        """Solid FCL object of the mesh's convex hull (a conservative broad phase)."""
        return ConvexPiece.from_trimesh(self.mesh).fcl_object()


HandShape = Sphere | Capsule | Box | ConvexPiece | MeshShape


def winding_number(vertices: np.ndarray, faces: np.ndarray, points: np.ndarray) -> np.ndarray:
    """Generalised winding number of ``points`` w.r.t. an outward-oriented triangle mesh.

    Uses the Van Oosterom-Strackee solid angle of every triangle, in chunks of points.

    Returns:
        ``(M,)`` winding numbers: ~1 inside a closed mesh, ~0 outside.
    """
    tri = np.asarray(vertices, float)[np.asarray(faces)]
    pts = np.asarray(points, float).reshape(-1, 3)
    out = np.empty(len(pts))
    for s in range(0, len(pts), _WINDING_CHUNK):
        rel = tri[None] - pts[s : s + _WINDING_CHUNK, None, None]  # (m, F, 3, 3)
        a, b, c = rel[..., 0, :], rel[..., 1, :], rel[..., 2, :]
        la, lb, lc = (np.linalg.norm(x, axis=-1) for x in (a, b, c))
        num = np.einsum("mfi,mfi->mf", a, np.cross(b, c))
        den = (
            la * lb * lc
            + np.einsum("mfi,mfi->mf", a, b) * lc
            + np.einsum("mfi,mfi->mf", a, c) * lb
            + np.einsum("mfi,mfi->mf", b, c) * la
        )
        out[s : s + _WINDING_CHUNK] = np.arctan2(num, den).sum(axis=1) / (2.0 * np.pi)
    return out


def as_hand_shapes(hand: object) -> list[HandShape]:
    """Normalises a hand given as a mesh, a shape, or a sequence of shapes / convex meshes.

    A ``trimesh.Trimesh`` becomes a :class:`MeshShape`; a trimesh inside a sequence is taken
    as a convex piece (:class:`ConvexPiece`, its hull).

    Raises:
        ValueError: If ``hand`` is empty or holds something else.
    """
    if isinstance(hand, trimesh.Trimesh):
        return [MeshShape(hand)]
    if isinstance(hand, Sphere | Capsule | Box | ConvexPiece | MeshShape):
        return [hand]
    if not isinstance(hand, Sequence) or len(hand) == 0:
        raise ValueError(
            "hand must be a trimesh.Trimesh, a shape or a non-empty sequence of shapes / "
            f"convex trimesh pieces, got {type(hand).__name__}"
        )
    shapes: list[HandShape] = []
    for i, piece in enumerate(hand):
        if isinstance(piece, trimesh.Trimesh):
            shapes.append(ConvexPiece.from_trimesh(piece))
        elif isinstance(piece, Sphere | Capsule | Box | ConvexPiece | MeshShape):
            shapes.append(piece)
        else:
            raise ValueError(f"hand[{i}] is a {type(piece).__name__}, not a shape or trimesh")
    return shapes


def shapes_from_mujoco(
    model: mujoco.MjModel, data: mujoco.MjData, geom_ids: Sequence[int]
) -> list[HandShape]:
    """World-posed solid shapes of MuJoCo geoms (sphere, capsule, box, mesh).

    Mesh geoms become the convex hull of their vertices, which is also what MuJoCo
    collides. Cylinders and ellipsoids are approximated by their convex hull mesh too.

    Raises:
        ValueError: For geom types without a solid (plane, height field).
    """
    shapes: list[HandShape] = []
    for g in (int(x) for x in geom_ids):
        kind = int(model.geom_type[g])
        pos = data.geom_xpos[g].copy()
        rot = data.geom_xmat[g].reshape(3, 3).copy()
        size = model.geom_size[g]
        if kind == mujoco.mjtGeom.mjGEOM_SPHERE:
            shapes.append(Sphere(pos, float(size[0])))
        elif kind == mujoco.mjtGeom.mjGEOM_CAPSULE:
            shapes.append(Capsule(pos, rot, float(size[0]), float(size[1])))
        elif kind == mujoco.mjtGeom.mjGEOM_BOX:
            shapes.append(Box(pos, rot, size.copy()))
        elif kind == mujoco.mjtGeom.mjGEOM_MESH:
            verts, faces = surface._mesh_arrays(model, int(model.geom_dataid[g]))
            piece = trimesh.Trimesh(verts, faces, process=False)
            shapes.append(ConvexPiece.from_trimesh(piece, rot, pos))
        elif kind == mujoco.mjtGeom.mjGEOM_CYLINDER:
            cyl = trimesh.creation.cylinder(float(size[0]), 2.0 * float(size[1]), sections=24)
            shapes.append(ConvexPiece.from_trimesh(cyl, rot, pos))
        elif kind == mujoco.mjtGeom.mjGEOM_ELLIPSOID:
            ell = trimesh.creation.icosphere(2).apply_scale(size)
            shapes.append(ConvexPiece.from_trimesh(ell, rot, pos))
        else:
            raise ValueError(f"geom {g} has type {kind}, which has no solid hand shape")
    return shapes
