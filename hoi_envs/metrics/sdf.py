"""A precomputed signed-distance grid of a rigid object with fast trilinear lookup.

Exact signed distance to a triangle mesh (trimesh ``signed_distance`` / ``contains``) costs
tens of microseconds per point; interpenetration and contact metrics query thousands of
points per frame. :class:`ObjectSDF` samples the exact signed distance once on a regular
grid over the object's bounds plus a margin (object frame) and then answers any number of
queries by trilinear interpolation, ~1 ms per 10k points. Convention: **negative inside**.
"""

from __future__ import annotations

from collections.abc import Callable
from pathlib import Path
from typing import Final

import numpy as np
import trimesh

from hoi_envs.metrics._validation import as_array, check_last_dim, check_positive
from hoi_envs.util.io import write_npz

DEFAULT_RESOLUTION: Final[int] = 48
"""Grid samples per axis. 48^3 gives ~0.1 mm error for a 10 cm object."""

DEFAULT_MARGIN: Final[float] = 0.02
"""Margin (m) added around the object bounds; it must exceed the contact threshold
(5 mm) so that every point the metrics care about falls inside the grid."""

_BUILD_CHUNK: Final[int] = 4096


class ObjectSDF:
    """Signed-distance grid of an object in its own frame, negative inside.

    Attributes:
        values: ``(nx, ny, nz)`` signed distances (m) at the grid nodes.
        origin: ``(3,)`` position of node ``(0, 0, 0)``.
        spacing: ``(3,)`` node spacing per axis (m).
        bounds: ``(2, 3)`` bounds of the object itself (without the margin).
    """

    def __init__(
        self,
        values: np.ndarray,
        origin: np.ndarray,
        spacing: np.ndarray,
        bounds: np.ndarray | None = None,
    ) -> None:
        """Wraps an already sampled grid (see :meth:`from_mesh` to build one).

        Raises:
            ValueError: If ``values`` is not 3-D with at least 2 nodes per axis, or the
                origin / spacing are not positive 3-vectors.
        """
        values = np.ascontiguousarray(values, dtype=np.float64)
        if values.ndim != 3 or min(values.shape) < 2:
            raise ValueError(f"values must be (nx, ny, nz) with each >= 2, got {values.shape}")
        origin = np.asarray(origin, dtype=np.float64).reshape(-1)
        spacing = np.asarray(spacing, dtype=np.float64).reshape(-1)
        if origin.shape != (3,) or spacing.shape != (3,) or np.any(spacing <= 0):
            raise ValueError(
                f"origin and spacing must be 3-vectors, spacing > 0; got {origin}, {spacing}"
            )
        self.values = values
        self.origin = origin
        self.spacing = spacing
        self.shape = np.array(values.shape)
        self.grid_max = origin + spacing * (self.shape - 1)
        self.bounds = (
            np.stack([origin, self.grid_max]) if bounds is None else np.asarray(bounds, float)
        )
        self._flat = values.reshape(-1)
        self._strides = np.array([values.shape[1] * values.shape[2], values.shape[2], 1])

    @classmethod
    def from_function(
        cls,
        sdf: Callable[[np.ndarray], np.ndarray],
        bounds: np.ndarray,
        resolution: int = DEFAULT_RESOLUTION,
        margin: float = DEFAULT_MARGIN,
    ) -> ObjectSDF:
        """Samples any signed-distance function (negative inside) on a grid.

        Args:
            sdf: Maps ``(M, 3)`` points to ``(M,)`` signed distances.
            bounds: ``(2, 3)`` object bounds (min, max).
            resolution: Nodes per axis.
            margin: Margin added around the bounds (m).

        Returns:
            The grid.
        """
        bounds = as_array(bounds, "bounds", shape="(2, 3)", ndims=(2,))
        if bounds.shape != (2, 3) or np.any(bounds[1] < bounds[0]):
            raise ValueError(f"bounds must be (2, 3) with min <= max, got {bounds.tolist()}")
        if int(resolution) < 2:
            raise ValueError(f"resolution must be >= 2, got {resolution}")
        margin = check_positive(margin, "margin")
        lo, hi = bounds[0] - margin, bounds[1] + margin
        axes = [np.linspace(lo[i], hi[i], int(resolution)) for i in range(3)]
        nodes = np.stack(np.meshgrid(*axes, indexing="ij"), axis=-1).reshape(-1, 3)
        vals = np.concatenate(
            [
                np.asarray(sdf(nodes[i : i + _BUILD_CHUNK]), dtype=np.float64)
                for i in range(0, len(nodes), _BUILD_CHUNK)
            ]
        )
        spacing = (hi - lo) / (int(resolution) - 1)
        return cls(vals.reshape((int(resolution),) * 3), lo, spacing, bounds)

    @classmethod
    def from_mesh(
        cls,
        mesh: trimesh.Trimesh,
        resolution: int = DEFAULT_RESOLUTION,
        margin: float = DEFAULT_MARGIN,
    ) -> ObjectSDF:
        """Builds the grid from a watertight mesh with trimesh's exact signed distance.

        A 48^3 grid of a 2k-face mesh takes several seconds; build it once per object and
        cache it with :meth:`to_npz`.

        Args:
            mesh: Watertight object mesh in the object frame.
            resolution: Nodes per axis.
            margin: Margin around the mesh bounds (m).

        Returns:
            The grid.

        Raises:
            ValueError: If the mesh is not watertight (the sign would be meaningless).
        """
        if not isinstance(mesh, trimesh.Trimesh) or len(mesh.faces) == 0:
            raise ValueError(f"mesh must be a non-empty trimesh.Trimesh, got {type(mesh)}")
        if not mesh.is_watertight:
            raise ValueError("mesh must be watertight for a signed distance (inside/outside)")

        # NOTE: trimesh's signed_distance is positive *inside*; we store negative inside.
        def sdf(points: np.ndarray) -> np.ndarray:
            return -trimesh.proximity.signed_distance(mesh, points)

        return cls.from_function(sdf, mesh.bounds, resolution, margin)

    def to_npz(self, path: str | Path) -> None:
        """Saves the grid (values, origin, spacing, bounds) to a ``.npz`` file, atomically."""
        write_npz(
            path,
            compressed=True,
            values=self.values,
            origin=self.origin,
            spacing=self.spacing,
            bounds=self.bounds,
        )

    @classmethod
    def from_npz(cls, path: str | Path) -> ObjectSDF:
        """Loads a grid saved by :meth:`to_npz`."""
        with np.load(path) as f:
            return cls(f["values"], f["origin"], f["spacing"], f["bounds"])

    def __call__(self, points: np.ndarray) -> np.ndarray:
        """Signed distance (m, negative inside) at ``points`` by trilinear interpolation.

        Points outside the grid get the value at the nearest grid point plus their distance
        to the grid box: positive, since the grid's margin lies outside the object.

        Args:
            points: ``(..., 3)`` points in the object frame.

        Returns:
            ``(...)`` signed distances.
        """
        pts = np.asarray(points, dtype=np.float64)
        if pts.shape[-1:] != (3,):
            raise ValueError(f"points must have shape (..., 3), got {pts.shape}")
        flat = pts.reshape(-1, 3)
        clamped = np.clip(flat, self.origin, self.grid_max)
        u = (clamped - self.origin) / self.spacing
        i0 = np.minimum(u.astype(np.int64), self.shape - 2)
        f = u - i0
        base = i0 @ self._strides
        sx, sy, sz = self._strides
        v = self._flat
        fx, fy, fz = f[:, 0], f[:, 1], f[:, 2]
        c00 = v[base] * (1 - fx) + v[base + sx] * fx
        c01 = v[base + sz] * (1 - fx) + v[base + sx + sz] * fx
        c10 = v[base + sy] * (1 - fx) + v[base + sx + sy] * fx
        c11 = v[base + sy + sz] * (1 - fx) + v[base + sx + sy + sz] * fx
        out = (c00 * (1 - fy) + c10 * fy) * (1 - fz) + (c01 * (1 - fy) + c11 * fy) * fz
        outside = np.linalg.norm(flat - clamped, axis=1)
        return (out + outside).reshape(pts.shape[:-1])

    def query_world(
        self, points: np.ndarray, rotation: np.ndarray, translation: np.ndarray
    ) -> np.ndarray:
        """Signed distance of world points for an object at pose ``(rotation, translation)``.

        Args:
            points: ``(..., 3)`` world points.
            rotation: ``(3, 3)`` object-to-world rotation.
            translation: ``(3,)`` object origin in the world.

        Returns:
            ``(...)`` signed distances.
        """
        pts = np.asarray(points, dtype=np.float64)
        local = (pts - np.asarray(translation, float)) @ np.asarray(rotation, float)
        return self(local)

    def contains(self, points: np.ndarray) -> np.ndarray:
        """Boolean mask of points inside the object (``sdf < 0``)."""
        return self(points) < 0.0


def validate_points(points: np.ndarray, name: str = "points") -> np.ndarray:
    """Returns ``points`` as a non-empty ``(N, 3)`` float array or raises ValueError."""
    arr = as_array(points, name, shape="(N, 3)", ndims=(2,))
    check_last_dim(arr, name, 3, shape="(N, 3)")
    return arr
