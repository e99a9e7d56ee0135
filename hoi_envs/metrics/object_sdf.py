"""The signed-distance grid of an object, built once per object content and cached."""

from __future__ import annotations

from pathlib import Path
from typing import Final

import numpy as np
import trimesh

from hoi_envs.metrics.sdf import DEFAULT_RESOLUTION, ObjectSDF
from hoi_envs.util.io import cache_dir as io_cache_dir
from smplx_assets.objects.library import ObjectAsset

SDF_FORMAT: Final[int] = 1
"""Version of the cached SDF files (part of their name)."""


def _sdf_function(obj: ObjectAsset):
    """Signed distance (negative inside) of the object's solid.

    The solid is the mesh if watertight, else the union of the convex collision pieces
    (the minimum over the pieces' signed distances).
    """
    mesh = obj.load_mesh()
    solids = [mesh] if mesh.is_watertight else obj.load_collision_meshes()

    def sdf(points: np.ndarray) -> np.ndarray:
        # NOTE: trimesh's signed_distance is positive inside; ours is negative inside.
        return np.min([-trimesh.proximity.signed_distance(s, points) for s in solids], axis=0)

    return sdf


def object_sdf(
    obj: ObjectAsset, resolution: int = DEFAULT_RESOLUTION, cache_dir: str | Path | None = None
) -> ObjectSDF:
    """The object's SDF grid, built once per object content and resolution, then cached.

    Args:
        obj: Processed object.
        resolution: Grid nodes per axis.
        cache_dir: Cache directory (default ``cache_dir("sdf")`` of :mod:`hoi_envs.util.io`).

    Returns:
        The grid, in the object frame.
    """
    root = Path(cache_dir) if cache_dir is not None else io_cache_dir("sdf")
    path = root / f"{obj.content_hash[:32]}_r{int(resolution)}_v{SDF_FORMAT}.npz"
    if path.exists():
        return ObjectSDF.from_npz(path)
    sdf = ObjectSDF.from_function(_sdf_function(obj), obj.bounds, int(resolution))
    sdf.to_npz(path)
    return sdf
