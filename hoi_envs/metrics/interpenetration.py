"""Hand-object interpenetration volume (IV) and depth (ID), paper 5.2.2 / appendix C.1.

- **ID** is the maximum penetration depth of the hand's vertices (surface points): the
  largest ``-sdf(v)`` over vertices ``v`` inside the object, 0 without penetration.
- **IV** is the volume of the intersection of the solid hand and the solid object,
  estimated by counting voxels of pitch :data:`DEFAULT_VOXEL_PITCH` whose centres are
  inside both. Voxel centres lie on a world-aligned lattice ``(k + 1/2) * pitch``, so pieces
  of the hand share voxels and their overlaps are not counted twice.

Which library computes what: FCL (python-fcl) answers collision and distance between solid
convex geometry -- the hand's pieces and the object's convex collision pieces
(:class:`~hoi_envs.metrics.broad_phase.FclBroadPhase`) -- and so decides which hand pieces
are measured; the object's
signed-distance grid (:class:`~hoi_envs.metrics.sdf.ObjectSDF`) gives the depth ID and, voxel
by voxel, the volume IV. FCL's own penetration depth is never used (see
:class:`FclBroadPhase`).

Cost control, cheapest first (:func:`measured_pieces`): per hand piece an AABB test against
the object and a bounding-sphere test against the object's SDF; then, when given, the FCL
stage (:class:`FclBroadPhase`: the piece within the grid's reach of a convex object piece);
then hand containment on the piece's voxels (analytic for primitives and convex pieces) and
the object SDF evaluated coarse-to-fine (blocks of ``4^3`` voxels wholly inside / outside the
object are decided from one lookup; the blocks lie on a world-aligned lattice too, so a
voxel's answer does not depend on which other pieces are measured). The evaluation protocol
(:mod:`hoi_envs.metrics.protocol`) runs the FCL stage by default.

Protocol helpers pick the evaluated frames: :func:`approach_frames` (last five frames of
the approach) and :func:`manipulation_frames` (five evenly spaced frames), averaged with
:func:`mean_interpenetration`.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import asdict, dataclass
from typing import Final

import numpy as np
import trimesh
from scipy.spatial import cKDTree

from hoi_envs.metrics._validation import check_positive
from hoi_envs.metrics.broad_phase import FclBroadPhase
from hoi_envs.metrics.hand_shapes import HandShape, MeshShape, as_hand_shapes
from hoi_envs.metrics.sdf import ObjectSDF, validate_points

DEFAULT_VOXEL_PITCH: Final[float] = 0.002
"""Voxel edge (m) of the IV estimate: 2 mm, i.e. 8 mm^3 = 0.008 cm^3 per voxel, well below
the ~cm^3 volumes reported for hand-object penetration while keeping a finger (~1.6 cm
thick) at ~8 voxels across."""

EVAL_FRAMES: Final[int] = 5
"""Frames averaged per phase (paper: last five of the approach, five of manipulation)."""

_BLOCK: Final[int] = 4


@dataclass(frozen=True)
class Interpenetration:
    """Interpenetration of one frame (or a mean over frames).

    Attributes:
        volume: Intersection volume (m^3).
        depth: Maximum penetration depth of hand vertices (m), 0 if none penetrates.
    """

    volume: float
    depth: float

    def as_dict(self) -> dict[str, float]:
        """Returns the fields as a plain dict (for JSON)."""
        return asdict(self)


def _world_aabb(sdf: ObjectSDF, rotation: np.ndarray, translation: np.ndarray) -> np.ndarray:
    lo, hi = sdf.bounds
    corners = np.stack(np.meshgrid(*zip(lo, hi), indexing="ij"), axis=-1).reshape(-1, 3)
    world = corners @ rotation.T + translation
    return np.stack([world.min(axis=0), world.max(axis=0)])


def _inside_object(
    occ: np.ndarray,
    lo: np.ndarray,
    pitch: float,
    sdf: ObjectSDF,
    rot: np.ndarray,
    trans: np.ndarray,
) -> np.ndarray:
    """``occ & (voxel centre inside the object)`` on a block-padded lattice, coarse-to-fine.

    Args:
        occ: Boolean lattice whose shape is a multiple of the block size; voxel ``i`` has its
            centre at ``(lo + i + 1/2) * pitch``.
        lo: Integer index of the lattice's first voxel.
        pitch: Voxel edge (m).
        sdf: Object SDF.
        rot: ``(3, 3)`` object-to-world rotation.
        trans: ``(3,)`` object position.
    """
    b = _BLOCK
    nb = np.array(occ.shape) // b
    occ6 = occ.reshape(nb[0], b, nb[1], b, nb[2], b)
    blocks = np.argwhere(occ6.any(axis=(1, 3, 5)))
    out = np.zeros_like(occ)
    if not len(blocks):
        return out
    d = sdf.query_world((lo + blocks * b + 0.5 * b) * pitch, rot, trans)
    # A voxel centre is at most half a block diagonal from its block centre; the SDF is
    # 1-Lipschitz up to the grid's interpolation error (half a grid cell, generously).
    reach = 0.5 * np.sqrt(3.0) * (b - 1) * pitch + 0.5 * float(sdf.spacing.max())
    state = np.zeros(nb, dtype=np.int8)
    state[tuple(blocks.T)] = np.where(d < -reach, 1, np.where(d > reach, 0, -1))
    out.reshape(occ6.shape)[...] = occ6 & (state == 1)[:, None, :, None, :, None]
    unsure = np.argwhere((occ6 & (state == -1)[:, None, :, None, :, None]).reshape(occ.shape))
    if len(unsure):
        inside = sdf.query_world((lo + unsure + 0.5) * pitch, rot, trans) < 0.0
        out[tuple(unsure[inside].T)] = True
    return out


def _mesh_contains_voxels(shape: MeshShape, idx: np.ndarray, lo: np.ndarray, pitch: float):
    """Winding-number containment of voxels ``idx`` (lattice indices), block-accelerated.

    A block of voxels whose bounding sphere no triangle can reach (its centre is farther
    than half its diagonal plus the longest edge from every vertex of a subdivided copy of
    the mesh) is wholly inside or
    outside a closed mesh, so one winding number at its centre decides all its voxels.
    """
    b = _BLOCK
    # Vertices of a subdivided copy cover every triangle to within `max_edge`, so long,
    # thin triangles do not make every block "near".
    max_edge = 2.0 * pitch
    verts, _ = trimesh.remesh.subdivide_to_size(
        shape.mesh.vertices, shape.mesh.faces, max_edge=max_edge, max_iter=20
    )
    blk = idx // b
    keys, inverse = np.unique(blk @ np.array([1 << 40, 1 << 20, 1]), return_inverse=True)
    first = np.zeros(len(keys), dtype=np.int64)
    first[inverse[::-1]] = np.arange(len(idx))[::-1]
    centres = (lo + blk[first] * b + 0.5 * b) * pitch
    dist, _ = cKDTree(verts).query(centres)
    far = dist > 0.5 * np.sqrt(3.0) * b * pitch + max_edge
    result = np.zeros(len(idx), dtype=bool)
    if far.any():
        far_inside = np.zeros(len(keys), dtype=bool)
        far_inside[far] = shape.contains(centres[far])
        result = far_inside[inverse]
    near = ~far[inverse]
    if near.any():
        result[near] = shape.contains((lo + idx[near] + 0.5) * pitch)
    return result


def _pose(rotation: np.ndarray | None, translation: np.ndarray | None):
    rot = np.eye(3) if rotation is None else np.asarray(rotation, float)
    trans = np.zeros(3) if translation is None else np.asarray(translation, float)
    if rot.shape != (3, 3) or trans.shape != (3,):
        raise ValueError(
            f"object_rotation must be (3, 3) and object_translation (3,), got {rot.shape}, "
            f"{trans.shape}"
        )
    return rot, trans


def _measured(
    shapes: Sequence[HandShape],
    object_sdf: ObjectSDF,
    rot: np.ndarray,
    trans: np.ndarray,
    broad_phase: FclBroadPhase | None,
) -> list[int]:
    obj_box = _world_aabb(object_sdf, rot, trans)
    slack = 0.5 * float(object_sdf.spacing.max())
    kept, posed = [], False
    for i, shape in enumerate(shapes):
        box = shape.aabb()
        if np.any(box[0] > obj_box[1]) or np.any(box[1] < obj_box[0]):
            continue
        centre, radius = shape.bounding_sphere()
        centre_sdf = object_sdf.query_world(centre[None], rot, trans)[0]
        if centre_sdf > radius + slack:
            continue
        # A piece whose centre the grid puts inside the object holds a point the grid counts
        # as inside: it is measured without asking FCL.
        if broad_phase is not None and centre_sdf >= 0.0:
            if not posed:
                broad_phase.set_object_pose(rot, trans)
                posed = True
            if not broad_phase.within_margin(shape):
                continue
        kept.append(i)
    return kept


def measured_pieces(
    hand: object,
    object_sdf: ObjectSDF,
    *,
    object_rotation: np.ndarray | None = None,
    object_translation: np.ndarray | None = None,
    broad_phase: FclBroadPhase | None = None,
) -> list[int]:
    """Indices of the hand pieces that :func:`interpenetration` measures (voxels, depth).

    A piece is skipped when its AABB misses the object's, when its bounding sphere lies
    outside the object by the SDF, or, with ``broad_phase``, when FCL finds it farther than
    the broad phase's margin from every convex object piece.

    Args:
        hand: The posed hand, as for :func:`interpenetration`.
        object_sdf: The object's signed-distance grid (object frame).
        object_rotation: ``(3, 3)`` object-to-world rotation (default identity).
        object_translation: ``(3,)`` object position (default origin).
        broad_phase: Optional :class:`FclBroadPhase` of the same object; asked only about
            pieces whose centre the grid puts outside the object (the others are kept).

    Returns:
        Indices into :func:`~hoi_envs.metrics.hand_shapes.as_hand_shapes` of ``hand``.
    """
    rot, trans = _pose(object_rotation, object_translation)
    return _measured(as_hand_shapes(hand), object_sdf, rot, trans, broad_phase)


def interpenetration(
    hand: object,
    object_sdf: ObjectSDF,
    *,
    points: np.ndarray | None = None,
    pitch: float = DEFAULT_VOXEL_PITCH,
    object_rotation: np.ndarray | None = None,
    object_translation: np.ndarray | None = None,
    broad_phase: FclBroadPhase | None = None,
) -> Interpenetration:
    """Interpenetration volume and depth of a posed hand and an object for one frame.

    Args:
        hand: The posed solid hand in world coordinates: a ``trimesh.Trimesh`` (e.g. MANO,
            winding-number containment, slow: ~seconds per frame in deep contact), a shape
            from :mod:`hoi_envs.metrics.hand_shapes`, or a sequence of shapes / convex
            trimesh pieces (analytic containment, a few ms per frame).
        object_sdf: The object's signed-distance grid (object frame).
        points: ``(N, 3)`` hand vertices for the depth; default: each measured piece's
            ``surface_points()`` (mesh vertices for a mesh hand).
        pitch: Voxel edge (m) of the volume estimate.
        object_rotation: ``(3, 3)`` object-to-world rotation (default identity).
        object_translation: ``(3,)`` object position (default origin).
        broad_phase: Optional :class:`FclBroadPhase` of the same object (FCL decides which
            pieces are measured, :func:`measured_pieces`); its pose is set from
            ``object_rotation`` / ``object_translation`` once a piece reaches it. Built with
            :meth:`FclBroadPhase.for_sdf` of ``object_sdf`` it leaves the result unchanged.

    Returns:
        The :class:`Interpenetration` (m^3, m).

    Raises:
        ValueError: On an empty / malformed hand or points, or a non-positive pitch.
    """
    shapes = as_hand_shapes(hand)
    pitch = check_positive(pitch, "pitch")
    rot, trans = _pose(object_rotation, object_translation)
    obj_box = _world_aabb(object_sdf, rot, trans)
    active = []
    for i in _measured(shapes, object_sdf, rot, trans, broad_phase):
        box = shapes[i].aabb()
        i_lo = np.ceil(np.maximum(box[0], obj_box[0]) / pitch - 0.5).astype(np.int64)
        i_hi = np.floor(np.minimum(box[1], obj_box[1]) / pitch - 0.5).astype(np.int64)
        active.append((shapes[i], i_lo, i_hi))

    if points is None:
        depth_points = [s.surface_points() for s, _, _ in active]
    else:
        depth_points = [validate_points(points, "points")]
    depth = 0.0
    if depth_points:
        d = object_sdf.query_world(np.concatenate(depth_points), rot, trans)
        depth = max(0.0, float(-d.min()))

    active = [(s, a, b) for s, a, b in active if np.all(b >= a)]
    if not active:
        return Interpenetration(volume=0.0, depth=depth)
    # One boolean lattice over all pieces: union without sorting, shared voxels count once.
    # Its origin is a multiple of the block size, so blocks lie on a world-aligned lattice.
    lo = np.min([a for _, a, _ in active], axis=0) // _BLOCK * _BLOCK
    hi = np.max([b for _, _, b in active], axis=0)
    dims = -(-(hi - lo + 1) // _BLOCK) * _BLOCK
    occ = np.zeros(dims, dtype=bool)
    meshes = []
    for shape, a, b in active:
        sub = tuple(slice(a[k] - lo[k], b[k] - lo[k] + 1) for k in range(3))
        if isinstance(shape, MeshShape):
            meshes.append((shape, sub))
            continue
        axes = [(np.arange(a[k], b[k] + 1) + 0.5) * pitch for k in range(3)]
        centres = np.stack(np.meshgrid(*axes, indexing="ij"), axis=-1)
        occ[sub] |= shape.contains(centres.reshape(-1, 3)).reshape(centres.shape[:3])
    inside = _inside_object(occ, lo, pitch, object_sdf, rot, trans)
    for shape, sub in meshes:
        # NOTE: a MeshShape's winding number is O(voxels * faces): ask it only about voxels
        # already inside the object and not yet counted.
        cand = np.zeros_like(occ)
        cand[sub] = True
        idx = np.argwhere(_inside_object(cand, lo, pitch, object_sdf, rot, trans) & ~inside)
        if len(idx):
            inside[tuple(idx[_mesh_contains_voxels(shape, idx, lo, pitch)].T)] = True
    return Interpenetration(volume=float(inside.sum()) * pitch**3, depth=depth)


def approach_frames(n_frames: int, k: int = EVAL_FRAMES) -> np.ndarray:
    """Indices of the last ``k`` frames of an approach of ``n_frames`` (fewer if short).

    Raises:
        ValueError: If ``n_frames`` or ``k`` is below 1.
    """
    if int(n_frames) < 1 or int(k) < 1:
        raise ValueError(f"n_frames and k must be >= 1, got n_frames={n_frames}, k={k}")
    return np.arange(max(0, int(n_frames) - int(k)), int(n_frames))


def manipulation_frames(start: int, end: int, k: int = EVAL_FRAMES) -> np.ndarray:
    """``k`` evenly spaced frame indices of the manipulation phase ``[start, end)``.

    The first and last frames of the phase are included; a phase shorter than ``k``
    frames yields each of its frames once.

    Raises:
        ValueError: If the range is empty or ``k`` is below 1.
    """
    start, end, k = int(start), int(end), int(k)
    if end <= start or start < 0 or k < 1:
        raise ValueError(f"need 0 <= start < end and k >= 1, got start={start}, end={end}, k={k}")
    return np.unique(np.round(np.linspace(start, end - 1, k)).astype(np.int64))


def mean_interpenetration(results: Sequence[Interpenetration]) -> Interpenetration:
    """Mean volume and mean depth over the evaluated frames (the paper's averaging).

    Raises:
        ValueError: If ``results`` is empty.
    """
    if len(results) == 0:
        raise ValueError("results must hold at least one Interpenetration, got none")
    return Interpenetration(
        volume=float(np.mean([r.volume for r in results])),
        depth=float(np.mean([r.depth for r in results])),
    )
