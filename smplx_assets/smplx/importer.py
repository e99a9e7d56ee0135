"""Humanoid body from the user's own SMPL-X model file (paper appendix B.1).

The model file is read by :mod:`smplx_assets.smplx.model_file` (its licence rule and
format). Procedure (:func:`body_from_smplx`):

1. ``verts = v_template + shapedirs[:, :, :num_betas] @ betas`` and
   ``joints = J_regressor @ verts`` (55, 3), SMPL-X's own rest (T-pose) frame: x left, y up,
   z forward -- the canonical frame of :mod:`smplx_assets.humanoid.body`.
2. The pelvis joint in model coordinates is kept as ``BodySpec.smplx_pelvis``; then the
   frame is shifted along y so that the lowest vertex is at y = 0 (the ground).
3. Every vertex goes to the joint with its largest skinning weight; jaw and eyes go to the
   head, left-hand finger joints to the left wrist (those joints are not simulated).
4. Per kept joint, the convex hull of its vertices in that joint's frame gives the hull
   volume (``meta["hull_volume_<joint>"]``) and one fitted primitive whose volume equals
   the hull volume, so the masses (volume x density, as the MJCF computes them) equal the
   paper's hull-volume masses:

   * limbs and finger segments: a capsule along the bone (joint -> child; distal finger
     segments continue the direction of their parent bone), through the hull's centroid,
     spanning the vertices' extent along the bone. The bone rather than a PCA axis: the two
     agree for SMPL-X limbs in the T-pose, and the bone is well defined for segments whose
     vertex cloud is not elongated (collars, neck). The radius starts as the median distance
     of the hull vertices from the axis, which sets the cylinder length
     ``span - 2 r``; the radius is then rescaled with that length fixed so that the capsule
     volume equals the hull volume.
   * pelvis and spine1-3: the same capsule fit with the axis along x (horizontal).
   * head: a sphere at the hull centroid with the hull's volume.
   * ankles and feet: boxes aligned with the canonical axes (MJCF boxes carry no rotation;
     the paper keeps mesh-like geometry for the feet). The footprint (x, z) is the vertices'
     bounding box, the sole is at their lowest point, so the body stands on the ground, and
     the height is set so that the box volume equals the hull volume.
   * wrists (right palm; the rigid left hand with its fingers): the bounding box, shrunk
     uniformly about its centre to the hull volume.

5. Fingertip sites: the vertex of each distal finger segment farthest along the finger
   direction.
"""

from __future__ import annotations

from collections.abc import Sequence
from pathlib import Path
from typing import Final

import numpy as np
from scipy.spatial import ConvexHull, QhullError

from smplx_assets.humanoid.body import BODY_DENSITY, BodySpec, GeomSpec
from smplx_assets.humanoid.skeleton import (
    FINGERTIP_PARENTS,
    HUMANOID_JOINTS,
    RIGHT_HAND_FINGER_JOINTS,
    SMPLX_INDEX,
    SMPLX_JOINT_NAMES,
    SMPLX_PARENTS,
    children_of,
)
from smplx_assets.smplx.model_file import (
    MIN_JOINT_VERTICES,
    N_SMPLX_JOINTS,
    SMPLXModelError,
    load_smplx_arrays,
    shaped_vertices,
    validated_betas,
)

MIN_CYLINDER_FRACTION: Final[float] = 0.1
"""Shortest capsule cylinder as a fraction of the segment's extent along its axis (keeps
``fromto`` non-degenerate for segments wider than they are long)."""

_HORIZONTAL: Final[frozenset[str]] = frozenset({"pelvis", "spine1", "spine2", "spine3"})
_FOOT_BOXES: Final[frozenset[str]] = frozenset(
    {"left_ankle", "right_ankle", "left_foot", "right_foot"}
)
_HAND_BOXES: Final[frozenset[str]] = frozenset({"left_wrist", "right_wrist"})
_SPHERES: Final[frozenset[str]] = frozenset({"head"})


def _owner_table() -> np.ndarray:
    """Index into :data:`HUMANOID_JOINTS` of the body owning each SMPL-X joint's vertices."""
    owner = np.empty(N_SMPLX_JOINTS, dtype=np.int64)
    for i, name in enumerate(SMPLX_JOINT_NAMES):
        if name in HUMANOID_JOINTS:
            owner[i] = HUMANOID_JOINTS.index(name)
        elif name.startswith("left_") and SMPLX_PARENTS[i] >= SMPLX_INDEX["left_wrist"]:
            owner[i] = HUMANOID_JOINTS.index("left_wrist")  # left-hand fingers
        else:
            owner[i] = HUMANOID_JOINTS.index("head")  # jaw, eyes
    return owner


_OWNER: Final[np.ndarray] = _owner_table()
_KEPT: Final[np.ndarray] = np.array([SMPLX_INDEX[n] for n in HUMANOID_JOINTS])


# ----------------------------------------------------------------------------- fitting


class _Hull:
    """Convex hull of one joint's vertices (joint frame): volume, centroid, vertices."""

    def __init__(self, points: np.ndarray, joint: str, source: str) -> None:
        if len(points) < MIN_JOINT_VERTICES:
            raise SMPLXModelError(
                f"{source}: joint {joint!r} owns {len(points)} vertices by largest skinning "
                f"weight (key 'weights'); a convex hull needs at least {MIN_JOINT_VERTICES}"
            )
        try:
            hull = ConvexHull(points)
        except QhullError as exc:
            raise SMPLXModelError(
                f"{source}: the vertices of joint {joint!r} (largest weight in key 'weights') "
                f"are degenerate (coplanar?); no convex hull: {str(exc).splitlines()[0]}"
            ) from exc
        self.points = points
        self.vertices = points[hull.vertices]
        self.volume = float(hull.volume)
        # Volume centroid from tetrahedra (facet, interior point).
        c0 = self.vertices.mean(axis=0)
        tri = points[hull.simplices]  # (T, 3, 3)
        vol = np.abs(
            np.einsum("ij,ij->i", tri[:, 0] - c0, np.cross(tri[:, 1] - c0, tri[:, 2] - c0))
        )
        self.centroid = ((tri.sum(axis=1) + c0) / 4.0 * vol[:, None]).sum(axis=0) / vol.sum()


def _capsule_radius(volume: float, length: float) -> float:
    """Radius ``r`` with ``pi r^2 length + 4/3 pi r^3 = volume`` (unique positive root)."""
    roots = np.roots([4.0 / 3.0 * np.pi, np.pi * length, 0.0, -volume])
    real = roots[(np.abs(roots.imag) < 1e-9 * max(1.0, np.abs(roots).max())) & (roots.real > 0)]
    return float(real.real.max())


def _fit_capsule(hull: _Hull, axis: np.ndarray) -> GeomSpec:
    """Capsule along unit ``axis`` through the hull centroid with the hull's volume."""
    d = axis / np.linalg.norm(axis)
    t = hull.points @ d
    t_lo, t_hi = float(t.min()), float(t.max())
    span = t_hi - t_lo
    c_perp = hull.centroid - (hull.centroid @ d) * d
    rel = hull.vertices - c_perp
    r0 = float(np.median(np.linalg.norm(rel - np.outer(rel @ d, d), axis=1)))
    length = max(span - 2.0 * r0, MIN_CYLINDER_FRACTION * span)
    radius = _capsule_radius(hull.volume, length)
    mid = 0.5 * (t_lo + t_hi)
    a = c_perp + (mid - 0.5 * length) * d
    b = c_perp + (mid + 0.5 * length) * d
    return GeomSpec("capsule", radius=radius, fromto=(*a.tolist(), *b.tolist()))


def _fit_foot_box(hull: _Hull) -> GeomSpec:
    """Axis-aligned box: bounding footprint, sole at the lowest vertex, hull volume."""
    lo, hi = hull.points.min(axis=0), hull.points.max(axis=0)
    hx, hz = 0.5 * (hi[0] - lo[0]), 0.5 * (hi[2] - lo[2])
    height = min(hull.volume / (4.0 * hx * hz), float(hi[1] - lo[1]))
    pos = (0.5 * (lo[0] + hi[0]), float(lo[1]) + 0.5 * height, 0.5 * (lo[2] + hi[2]))
    return GeomSpec("box", pos=tuple(float(v) for v in pos), half_size=(hx, 0.5 * height, hz))


def _fit_hand_box(hull: _Hull) -> GeomSpec:
    """Bounding box shrunk uniformly about its centre to the hull volume."""
    lo, hi = hull.points.min(axis=0), hull.points.max(axis=0)
    half = 0.5 * (hi - lo)
    half = half * (hull.volume / (8.0 * np.prod(half))) ** (1.0 / 3.0)
    return GeomSpec("box", pos=tuple((0.5 * (lo + hi)).tolist()), half_size=tuple(half.tolist()))


def _fit_sphere(hull: _Hull) -> GeomSpec:
    radius = (3.0 * hull.volume / (4.0 * np.pi)) ** (1.0 / 3.0)
    return GeomSpec("sphere", radius=float(radius), pos=tuple(hull.centroid.tolist()))


def _bone_axis(joint: str, positions: dict[str, np.ndarray], source: str) -> np.ndarray:
    """Direction of a limb: to its only child, or continuing the parent bone if a leaf."""
    kids = children_of(joint)
    if kids:
        start, end, child = positions[joint], positions[kids[0]], kids[0]
    else:  # distal finger segment: continue the middle phalanx's direction
        parent = RIGHT_HAND_FINGER_JOINTS[RIGHT_HAND_FINGER_JOINTS.index(joint) - 1]
        start, end, child = positions[parent], positions[joint], parent
    bone = end - start
    if not np.linalg.norm(bone) > 1e-6:
        raise SMPLXModelError(
            f"{source}: joints {joint!r} and {child!r} coincide (key 'J_regressor'); "
            "cannot orient the segment"
        )
    return bone / np.linalg.norm(bone)


def _check_geoms(geoms: dict[str, tuple[GeomSpec, ...]], source: str) -> None:
    for joint, gs in geoms.items():
        for g in gs:
            sizes = [g.radius] if g.type != "box" else list(g.half_size)
            coords = list(g.fromto) + list(g.pos)
            if not (np.all(np.isfinite(sizes + coords)) and min(sizes) > 0):
                raise SMPLXModelError(
                    f"{source}: fitted {g.type} of joint {joint!r} is degenerate "
                    f"(sizes {sizes}); check keys 'v_template', 'shapedirs' and the betas"
                )


def body_from_smplx(
    model_path: str | Path,
    betas: Sequence[float] | np.ndarray | None = None,
    *,
    density: float = BODY_DENSITY,
    num_betas: int | None = None,
) -> BodySpec:
    """Build the humanoid's body from the user's own SMPL-X model file.

    See the module docstring for the procedure and the fitted primitives. The result is
    derived from licensed data: use it locally, never commit or redistribute it.

    Args:
        model_path: ``SMPLX_NEUTRAL.npz`` (or another SMPL-X ``.npz`` model file).
        betas: Shape coefficients (default zeros: the template shape).
        density: Segment density (kg/m^3); masses are geom volume x density.
        num_betas: Shape components used (default ``len(betas)``, or 10 without betas).

    Returns:
        A body with the same 37-joint skeleton as :func:`smplx_assets.humanoid.body.neutral_body`.
        ``meta`` holds ``hull_volume_<joint>`` (m^3, equal to that joint's geom volume by
        construction), ``num_vertices_<joint>`` (vertices assigned to it),
        ``hull_volume_total``, ``height`` (m), ``ground_offset`` (the y shift applied, m),
        ``num_betas`` and ``num_vertices``.

    Raises:
        SMPLXModelError: On a bad model file (see :func:`load_smplx_arrays`), bad betas,
            a non-positive density, or segments whose geometry cannot be fitted.
    """
    path = Path(model_path)
    if not (np.isfinite(density) and density > 0):
        raise SMPLXModelError(f"{path}: density must be positive and finite, got {density!r}")
    arrays = load_smplx_arrays(path)
    source = str(path)
    b = validated_betas(betas, arrays["shapedirs"].shape[2], num_betas, source)
    verts = shaped_vertices(arrays, b, source=source)
    joints = arrays["J_regressor"] @ verts
    smplx_pelvis = joints[0].copy()
    ground = float(verts[:, 1].min())
    shift = np.array([0.0, ground, 0.0])
    verts, joints = verts - shift, joints - shift

    owner = _OWNER[np.argmax(arrays["weights"], axis=1)]
    kept = joints[_KEPT]
    positions = dict(zip(HUMANOID_JOINTS, kept))
    geoms: dict[str, tuple[GeomSpec, ...]] = {}
    meta: dict[str, float] = {}
    fingertips: dict[str, np.ndarray] = {}
    tip_of = {parent: tip for tip, parent in FINGERTIP_PARENTS.items()}
    for k, joint in enumerate(HUMANOID_JOINTS):
        local = verts[owner == k] - positions[joint]
        hull = _Hull(local, joint, source)
        meta[f"hull_volume_{joint}"] = hull.volume
        meta[f"num_vertices_{joint}"] = float(len(local))
        if joint in _HORIZONTAL:
            g = _fit_capsule(hull, np.array([1.0, 0.0, 0.0]))
        elif joint in _FOOT_BOXES:
            g = _fit_foot_box(hull)
        elif joint in _HAND_BOXES:
            g = _fit_hand_box(hull)
        elif joint in _SPHERES:
            g = _fit_sphere(hull)
        else:
            axis = _bone_axis(joint, positions, source)
            g = _fit_capsule(hull, axis)
            if joint in tip_of:
                fingertips[tip_of[joint]] = local[np.argmax(local @ axis)] + positions[joint]
        geoms[joint] = (g,)
    _check_geoms(geoms, source)
    meta.update(
        hull_volume_total=float(sum(meta[f"hull_volume_{n}"] for n in HUMANOID_JOINTS)),
        height=float(verts[:, 1].max()),
        ground_offset=-ground,
        num_betas=float(b.size),
        num_vertices=float(len(verts)),
    )
    return BodySpec(
        joint_positions=kept,
        geoms=geoms,
        fingertips=fingertips,
        smplx_pelvis=smplx_pelvis,
        density=float(density),
        source=f"SMPL-X model {path.name} ({int(meta['num_betas'])} betas)",
        meta=meta,
    )
