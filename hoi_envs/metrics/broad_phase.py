"""FCL broad phase of the interpenetration metrics: which hand pieces can touch the object.

FCL (python-fcl) answers collision and distance between solid convex geometry: the hand's
pieces (:mod:`hoi_envs.metrics.hand_shapes`) against the object's convex collision pieces.
:class:`FclBroadPhase` uses only those boolean / distance answers, never FCL's penetration
depth (unreliable between meshes): the signed-distance grid gives depth and volume
(:mod:`hoi_envs.metrics.interpenetration`).
"""

from __future__ import annotations

from collections.abc import Sequence
from typing import Final

import numpy as np
import trimesh

from hoi_envs.metrics._validation import check_non_negative
from hoi_envs.metrics.hand_shapes import ConvexPiece, HandShape, load_fcl
from hoi_envs.metrics.sdf import ObjectSDF

MIN_PIECE_THICKNESS: Final[float] = 1e-6
"""Smallest extent (m) of an object's convex collision piece along its thinnest axis. A
thinner piece is flat (no volume): FCL's convex solids need at least 4 vertices that are not
in one plane, and 1 um is far below any modelled object's detail."""


def _object_pieces(meshes: Sequence[trimesh.Trimesh], name: str) -> list[ConvexPiece]:
    """Solid convex pieces of an object (object frame), each checked for FCL.

    Raises:
        ValueError: If there is no piece, or a piece is not a mesh, has non-finite vertices,
            fewer than 4 distinct vertices or no volume; the message names the object and
            the piece index.
    """
    if len(meshes) == 0:
        raise ValueError(f"object {name!r} has no convex collision pieces; FCL needs at least one")
    pieces = []
    for i, mesh in enumerate(meshes):
        where = f"object {name!r}: convex collision piece {i}"
        if not isinstance(mesh, trimesh.Trimesh):
            raise ValueError(f"{where} is a {type(mesh).__name__}, not a trimesh.Trimesh")
        verts = np.asarray(mesh.vertices, dtype=np.float64).reshape(-1, 3)
        if not np.isfinite(verts).all():
            raise ValueError(f"{where} has non-finite vertices")
        unique = np.unique(verts, axis=0)
        need = "FCL needs a solid convex hull: at least 4 vertices not in one plane"
        if len(unique) < 4:
            raise ValueError(f"{where} has {len(unique)} distinct vertices; {need}")
        centred = unique - unique.mean(axis=0)
        thinnest = np.linalg.svd(centred, full_matrices=False)[2][-1]
        thickness = float(np.ptp(centred @ thinnest))
        if thickness < MIN_PIECE_THICKNESS:
            raise ValueError(
                f"{where} is flat: {thickness:.3g} m thick along its thinnest axis, below "
                f"{MIN_PIECE_THICKNESS:g} m (no volume); {need}"
            )
        pieces.append(ConvexPiece.from_trimesh(mesh))
    return pieces


def _distance_to_pieces(pieces: Sequence[ConvexPiece], points: np.ndarray) -> np.ndarray:
    """Euclidean distance of ``(M, 3)`` points outside every piece to the nearest piece."""
    out = np.full(len(points), np.inf)
    for piece in pieces:
        surface = trimesh.Trimesh(piece.vertices, piece.faces, process=False)
        _, dist, _ = trimesh.proximity.closest_point(surface, points)
        out = np.minimum(out, dist)
    return out


def grid_reach(object_sdf: ObjectSDF, convex_pieces: Sequence[ConvexPiece]) -> float:
    """Upper bound of how far from the convex pieces the SDF grid puts a point inside.

    The grid's value at a point is a convex combination of the values at the 8 nodes of its
    cell, so it is negative only in a cell with a negative node, i.e. within one cell
    diagonal of a node inside the object. The bound is therefore the largest distance from
    a negative node to the nearest piece (0 for nodes inside a piece; above 0 where the
    decomposition leaves part of the solid uncovered) plus the cell diagonal.

    Args:
        object_sdf: The object's grid (object frame).
        convex_pieces: The object's convex pieces (object frame).

    Returns:
        The reach (m).
    """
    nodes = object_sdf.origin + np.argwhere(object_sdf.values < 0.0) * object_sdf.spacing
    outside = np.ones(len(nodes), dtype=bool)
    for piece in convex_pieces:
        outside &= ~piece.contains(nodes)
    gap = float(_distance_to_pieces(convex_pieces, nodes[outside]).max()) if outside.any() else 0
    return gap + float(np.linalg.norm(object_sdf.spacing))


class FclBroadPhase:
    """Hand-object overlap test with python-fcl on *solid convex* geometry.

    A hand piece is kept (:meth:`within_margin`) when FCL finds it colliding with, or at most
    ``margin`` from, one of the object's convex pieces. Built with :meth:`for_sdf`, the margin
    is the grid's reach (:func:`grid_reach`), so a rejected piece holds no point where the
    SDF grid is negative (no voxel centre, no vertex inside the object): IV and ID are the
    same with and without this stage, which only saves the voxel work of pieces near, but
    not touching, the object. The object's pose is set with :meth:`set_object_pose`.

    NOTE: FCL's penetration depth between meshes (BVH-BVH) is unreliable (it
    overestimates several-fold) and its ``distance`` returns -1 for colliding pairs, so only
    collision and the distance between separated solids are used here, never a depth. Also,
    BVH (triangle soup) models only collide *surfaces*: a finger fully inside an object mesh
    would not collide. The object is therefore represented by convex solids (its convex hull
    by default, or the given convex decomposition).
    """

    def __init__(
        self,
        object_mesh: trimesh.Trimesh | None,
        convex_pieces: Sequence[trimesh.Trimesh] | None = None,
        *,
        margin: float = 0.0,
        name: str = "object",
    ) -> None:
        """Builds FCL convex objects of the object in its own frame.

        Args:
            object_mesh: Object mesh (object frame); its hull is used without pieces.
            convex_pieces: Optional convex decomposition of the object (object frame).
            margin: Distance (m) within which a hand piece counts as overlapping.
            name: Object name, for error messages.

        Raises:
            ValueError: If a piece is degenerate (:data:`MIN_PIECE_THICKNESS`; the message
                names the object and the piece index) or the margin is negative.
        """
        fcl = load_fcl()
        meshes = list(convex_pieces) if convex_pieces else []
        if not meshes and object_mesh is not None:
            meshes = [object_mesh]
        self.margin = check_non_negative(margin, "margin")
        self.name = name
        self.pieces = _object_pieces(meshes, name)
        self._objects = [p.fcl_object() for p in self.pieces]
        self._vertices = np.concatenate([p.vertices for p in self.pieces])
        self._starts = np.cumsum([0] + [len(p.vertices) for p in self.pieces[:-1]])
        self._lo = np.array([p.aabb()[0] for p in self.pieces])
        self._hi = np.array([p.aabb()[1] for p in self.pieces])
        self._collision = fcl.CollisionRequest()
        self._distance = fcl.DistanceRequest()

    @classmethod
    def for_sdf(
        cls,
        object_sdf: ObjectSDF,
        convex_pieces: Sequence[trimesh.Trimesh],
        *,
        name: str = "object",
    ) -> FclBroadPhase:
        """The broad phase whose margin is the grid's reach (:func:`grid_reach`).

        Args:
            object_sdf: The object's SDF grid, as used for IV / ID.
            convex_pieces: The object's convex collision pieces (object frame).
            name: Object name, for error messages.

        Raises:
            ValueError: If a piece is degenerate (the message names the object and piece).
        """
        broad = cls(None, convex_pieces, name=name)
        broad.margin = grid_reach(object_sdf, broad.pieces)
        return broad

    def set_object_pose(self, rotation: np.ndarray, translation: np.ndarray) -> None:
        """Places the object in the world."""
        fcl = load_fcl()
        rot, trans = np.asarray(rotation, float), np.asarray(translation, float)
        tf = fcl.Transform(rot, trans)
        for obj in self._objects:
            obj.setTransform(tf)
        world = self._vertices @ rot.T + trans
        self._lo = np.minimum.reduceat(world, self._starts)
        self._hi = np.maximum.reduceat(world, self._starts)

    def collides(self, shape: HandShape) -> bool:
        """Whether the solid ``shape`` overlaps any solid object piece (margin not applied)."""
        fcl = load_fcl()
        hand = shape.fcl_object()
        return any(
            fcl.collide(hand, obj, self._collision, fcl.CollisionResult()) > 0
            for obj in self._objects
        )

    def distance(self, shape: HandShape) -> float:
        """FCL distance (m) from the solid ``shape`` to the nearest object piece, 0 if touching."""
        fcl = load_fcl()
        hand = shape.fcl_object()
        d = min(
            fcl.distance(hand, obj, self._distance, fcl.DistanceResult()) for obj in self._objects
        )
        return max(0.0, float(d))

    def within_margin(self, shape: HandShape) -> bool:
        """Whether the solid ``shape`` collides with, or lies within ``margin`` of, a piece.

        Of several pieces, those whose world AABB is farther than ``margin`` from the shape's
        AABB are skipped without FCL; the first piece within the margin ends the test.
        """
        fcl = load_fcl()
        near: Sequence[int] = range(len(self._objects))
        if len(self._objects) > 1:
            box = shape.aabb()
            near = np.flatnonzero(
                np.all(self._lo <= box[1] + self.margin, axis=1)
                & np.all(self._hi >= box[0] - self.margin, axis=1)
            )
            if not len(near):
                return False
        hand = shape.fcl_object()
        # NOTE: FCL's distance is -1 for colliding pairs, so "<= margin" holds for them too.
        return any(
            fcl.distance(hand, self._objects[i], self._distance, fcl.DistanceResult())
            <= self.margin
            for i in near
        )
