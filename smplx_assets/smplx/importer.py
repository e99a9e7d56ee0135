"""Humanoid body from the user's own SMPL-X model file (paper appendix B.1).

Licence rule. SMPL-X, MANO and GRAB are licensed for non-commercial research and forbid
redistribution. This module only *reads* a model file that the user downloaded themselves
(``SMPLX_NEUTRAL.npz`` from https://smpl-x.is.tue.mpg.de); never commit such a file, nor
anything derived from it (a :class:`~.BodySpec` built here, an MJCF written
from one, cached arrays). Tests generate synthetic model files with the right keys and shapes.

File format. Only ``.npz`` is read (the SMPL-X download ships ``.npz`` files next to the
``.pkl`` ones; a ``.pkl`` can be converted with ``numpy.savez`` of its arrays). Required keys,
with ``V`` vertices (10,475 in the real model; any ``V`` is accepted consistently):
``v_template`` (V, 3), ``f`` (F, 3) integer, ``shapedirs`` (V, 3, N) (N = 300 or 400 in the
real files: shape then expression components), ``J_regressor`` (55, V) dense or a pickled
``scipy.sparse`` matrix, ``weights`` (V, 55), ``kintree_table`` (2, 55) (the root's parent
may be stored as 4294967295). Optional ``posedirs`` (V, 3, P) is validated and returned by
:func:`load_smplx_arrays` for linear blend skinning; other keys are ignored.

Procedure (:func:`body_from_smplx`):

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

import zipfile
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

N_SMPLX_JOINTS: Final[int] = len(SMPLX_JOINT_NAMES)

REQUIRED_KEYS: Final[tuple[str, ...]] = (
    "v_template",
    "f",
    "shapedirs",
    "J_regressor",
    "weights",
    "kintree_table",
)
"""Keys an SMPL-X ``.npz`` model file must contain."""

OPTIONAL_KEYS: Final[tuple[str, ...]] = ("posedirs",)
"""Keys validated and returned when present."""

DEFAULT_NUM_BETAS: Final[int] = 10
"""Shape components used when neither ``betas`` nor ``num_betas`` says (SMPL-X default)."""

MIN_JOINT_VERTICES: Final[int] = 4
"""Fewest vertices a kept joint must own for a convex hull."""

MIN_CYLINDER_FRACTION: Final[float] = 0.1
"""Shortest capsule cylinder as a fraction of the segment's extent along its axis (keeps
``fromto`` non-degenerate for segments wider than they are long)."""

_ROOT_MARKERS: Final[frozenset[int]] = frozenset({-1, 2**32 - 1})  # uint64 max casts to -1

_HORIZONTAL: Final[frozenset[str]] = frozenset({"pelvis", "spine1", "spine2", "spine3"})
_FOOT_BOXES: Final[frozenset[str]] = frozenset(
    {"left_ankle", "right_ankle", "left_foot", "right_foot"}
)
_HAND_BOXES: Final[frozenset[str]] = frozenset({"left_wrist", "right_wrist"})
_SPHERES: Final[frozenset[str]] = frozenset({"head"})


class SMPLXModelError(ValueError):
    """A SMPL-X model file (or the betas for it) is missing, malformed or inconsistent."""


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


# ----------------------------------------------------------------------------- loading


def _read_key(path: Path, npz: np.lib.npyio.NpzFile, key: str) -> np.ndarray:
    """One array of the archive; object arrays (a pickled sparse matrix) made dense."""
    try:
        arr = npz[key]
    except (OSError, EOFError, zipfile.BadZipFile) as exc:
        raise SMPLXModelError(f"{path}: key {key!r} could not be read: {exc}") from exc
    except ValueError:
        # NOTE: object arrays need pickle, which can run code: only load files you trust
        # (the user's own SMPL-X download). Only the key that needs it is unpickled.
        try:
            with np.load(path, allow_pickle=True) as npz_pickled:
                arr = npz_pickled[key]
        except Exception as exc:  # any unpickling failure means a bad file
            raise SMPLXModelError(f"{path}: key {key!r} could not be read: {exc}") from exc
    if arr.dtype == object:
        obj = arr.item() if arr.shape == () else None
        if obj is None or not hasattr(obj, "toarray"):
            raise SMPLXModelError(
                f"{path}: key {key!r} holds Python objects of shape {arr.shape}; "
                "expected a numeric array or a scipy.sparse matrix"
            )
        arr = np.asarray(obj.toarray())
    return arr


def _numeric(
    path: Path, key: str, arr: np.ndarray, shape: Sequence[int | None], note: str
) -> np.ndarray:
    """Check dtype, shape (``None`` = any size >= 1) and finiteness; return float64."""
    if not (np.issubdtype(arr.dtype, np.integer) or np.issubdtype(arr.dtype, np.floating)):
        raise SMPLXModelError(f"{path}: key {key!r} has dtype {arr.dtype}; expected numbers")
    ok = arr.ndim == len(shape) and all(
        (s is None and d >= 1) or d == s for d, s in zip(arr.shape, shape)
    )
    if not ok:
        want = "(" + ", ".join("N" if s is None else str(s) for s in shape) + ")"
        raise SMPLXModelError(f"{path}: key {key!r} has shape {arr.shape}; expected {want}{note}")
    out = np.asarray(arr, dtype=np.float64)
    bad = ~np.isfinite(out)
    if bad.any():
        first = tuple(int(i) for i in np.argwhere(bad)[0])
        raise SMPLXModelError(
            f"{path}: key {key!r} has {int(bad.sum())} non-finite values "
            f"(first at index {first}: {out[first]}); all values must be finite"
        )
    return out


def load_smplx_arrays(path: str | Path) -> dict[str, np.ndarray]:
    """Load and validate the arrays of an SMPL-X ``.npz`` model file.

    Args:
        path: The user's own SMPL-X model file, e.g. ``models/smplx/SMPLX_NEUTRAL.npz``.

    Returns:
        ``v_template`` (V, 3), ``shapedirs`` (V, 3, N), ``J_regressor`` (55, V) dense,
        ``weights`` (V, 55) and, if present, ``posedirs`` (V, 3, P), all float64;
        ``f`` (F, 3) int64 with indices in [0, V); ``kintree_table`` (2, 55) int64 with the
        root's parent as -1.

    Raises:
        SMPLXModelError: If the file is missing, not an ``.npz`` archive, lacks a required
            key, or an array has the wrong shape or dtype, non-finite values, face indices
            out of range, or a kinematic tree other than SMPL-X's.
    """
    path = Path(path)
    if not path.exists():
        raise SMPLXModelError(
            f"SMPL-X model file {path} does not exist; pass the path of your own "
            "SMPLX_NEUTRAL.npz (download from https://smpl-x.is.tue.mpg.de)"
        )
    if path.is_dir():
        raise SMPLXModelError(
            f"SMPL-X model file {path} is a directory; pass the file itself, "
            f"e.g. {path / 'SMPLX_NEUTRAL.npz'}"
        )
    if path.suffix.lower() != ".npz":
        hint = (
            " The SMPL-X download ships .npz files next to the .pkl ones; use those, or "
            "convert the .pkl with numpy.savez(out, **arrays)."
            if path.suffix.lower() == ".pkl"
            else ""
        )
        raise SMPLXModelError(
            f"SMPL-X model file {path}: only .npz model files are supported, got "
            f"{path.suffix or 'no suffix'!r}.{hint}"
        )
    try:
        npz = np.load(path, allow_pickle=False)
    except (OSError, ValueError, EOFError, zipfile.BadZipFile) as exc:
        raise SMPLXModelError(f"{path} is not a valid .npz archive: {exc}") from exc
    if not isinstance(npz, np.lib.npyio.NpzFile):
        raise SMPLXModelError(
            f"{path} holds a single .npy array, not an .npz archive with keys {REQUIRED_KEYS}"
        )
    with npz:
        missing = [k for k in REQUIRED_KEYS if k not in npz.files]
        if missing:
            raise SMPLXModelError(
                f"{path}: missing required key(s) {missing}; an SMPL-X model file needs "
                f"{list(REQUIRED_KEYS)} (found {sorted(npz.files)})"
            )
        present = [k for k in (*REQUIRED_KEYS, *OPTIONAL_KEYS) if k in npz.files]
        raw = {k: _read_key(path, npz, k) for k in present}

    real = " (V, 3) with V = 10475 vertices in the real SMPL-X model"
    v_template = _numeric(path, "v_template", raw["v_template"], (None, 3), real)
    V = v_template.shape[0]
    if V < MIN_JOINT_VERTICES:
        raise SMPLXModelError(
            f"{path}: key 'v_template' has {V} vertices; expected at least "
            f"{MIN_JOINT_VERTICES}{real}"
        )
    note = f", V = {V} vertices as in v_template"
    out = {
        "v_template": v_template,
        "shapedirs": _numeric(path, "shapedirs", raw["shapedirs"], (V, 3, None), note),
        "J_regressor": _numeric(path, "J_regressor", raw["J_regressor"], (N_SMPLX_JOINTS, V), note),
        "weights": _numeric(path, "weights", raw["weights"], (V, N_SMPLX_JOINTS), note),
    }
    if "posedirs" in raw:
        out["posedirs"] = _numeric(path, "posedirs", raw["posedirs"], (V, 3, None), note)
    out["f"] = _faces(path, raw["f"], V)
    out["kintree_table"] = _kintree(path, raw["kintree_table"])
    return out


def _faces(path: Path, f: np.ndarray, n_vertices: int) -> np.ndarray:
    if not np.issubdtype(f.dtype, np.integer):
        raise SMPLXModelError(f"{path}: key 'f' has dtype {f.dtype}; expected integers")
    if f.ndim != 2 or f.shape[1] != 3 or f.shape[0] < 1:
        raise SMPLXModelError(f"{path}: key 'f' has shape {f.shape}; expected (F, 3) triangles")
    f = f.astype(np.int64)
    if f.min() < 0 or f.max() >= n_vertices:
        raise SMPLXModelError(
            f"{path}: key 'f' has vertex indices in [{f.min()}, {f.max()}]; "
            f"expected [0, {n_vertices - 1}] for V = {n_vertices} vertices"
        )
    return f


def _kintree(path: Path, kt: np.ndarray) -> np.ndarray:
    if not np.issubdtype(kt.dtype, np.integer):
        raise SMPLXModelError(
            f"{path}: key 'kintree_table' has dtype {kt.dtype}; expected integers"
        )
    if kt.shape != (2, N_SMPLX_JOINTS):
        raise SMPLXModelError(
            f"{path}: key 'kintree_table' has shape {kt.shape}; expected (2, {N_SMPLX_JOINTS})"
        )
    table = kt.astype(np.int64)  # uint64 max wraps to -1
    parents = table[0]
    if int(parents[0]) in _ROOT_MARKERS:
        parents[0] = -1
    expected = np.asarray(SMPLX_PARENTS, dtype=np.int64)
    wrong = np.flatnonzero(parents != expected)
    if wrong.size:
        details = ", ".join(
            f"{SMPLX_JOINT_NAMES[i]}: {int(parents[i])} (SMPL-X: {int(expected[i])})"
            for i in wrong[:5]
        )
        raise SMPLXModelError(
            f"{path}: key 'kintree_table' row 0 (parents) differs from SMPL-X's 55-joint tree "
            f"at {wrong.size} joint(s): {details}; is this an SMPL-X (not SMPL/SMPL-H) model?"
        )
    return table


# ----------------------------------------------------------------------------- shaping


def _betas(
    betas: Sequence[float] | np.ndarray | None,
    num_components: int,
    num_betas: int | None,
    source: str,
) -> np.ndarray:
    """Validated betas padded with zeros to ``num_betas`` values."""
    try:
        b = np.zeros(0) if betas is None else np.asarray(betas, dtype=np.float64)
    except (TypeError, ValueError) as exc:
        raise SMPLXModelError(f"{source}: betas must be numbers, got {betas!r}") from exc
    if b.ndim == 2 and b.shape[0] == 1:
        b = b[0]  # the smplx package's (1, num_betas)
    if b.ndim != 1:
        raise SMPLXModelError(
            f"{source}: betas must be a 1-D sequence, got shape {np.shape(betas)}"
        )
    if b.size > num_components:
        raise SMPLXModelError(
            f"{source}: betas has {b.size} values but key 'shapedirs' has only "
            f"{num_components} components; pass at most {num_components}"
        )
    if num_betas is None:
        num_betas = b.size or min(DEFAULT_NUM_BETAS, num_components)
    valid_int = isinstance(num_betas, (int, np.integer)) and not isinstance(num_betas, bool)
    if not valid_int or not 1 <= num_betas <= num_components:
        raise SMPLXModelError(
            f"{source}: num_betas must be an integer in [1, {num_components}] (the components "
            f"in key 'shapedirs'), got {num_betas!r}"
        )
    if b.size > num_betas:
        raise SMPLXModelError(
            f"{source}: betas has {b.size} values but num_betas = {num_betas}; pass at most "
            "num_betas values"
        )
    if not np.all(np.isfinite(b)):
        raise SMPLXModelError(f"{source}: betas must be finite, got {b.tolist()}")
    return np.concatenate([b, np.zeros(int(num_betas) - b.size)])


def shaped_vertices(
    arrays: dict[str, np.ndarray],
    betas: Sequence[float] | np.ndarray | None = None,
    *,
    num_betas: int | None = None,
    source: str = "SMPL-X arrays",
) -> np.ndarray:
    """Rest-pose vertices ``v_template + shapedirs[:, :, :num_betas] @ betas`` (V, 3).

    Args:
        arrays: Output of :func:`load_smplx_arrays`.
        betas: Shape coefficients (default zeros); at most ``num_betas`` values.
        num_betas: Shape components used (default: ``len(betas)``, or 10 without betas,
            capped at the available components); must be in [1, N].
        source: Name for error messages (the model file).

    Returns:
        The shaped vertices in SMPL-X model coordinates.

    Raises:
        SMPLXModelError: If the betas are non-finite or too many.
    """
    shapedirs = arrays["shapedirs"]
    b = _betas(betas, shapedirs.shape[2], num_betas, source)
    return arrays["v_template"] + shapedirs[:, :, : b.size] @ b


def smplx_joints(
    arrays: dict[str, np.ndarray],
    betas: Sequence[float] | np.ndarray | None = None,
    *,
    num_betas: int | None = None,
    source: str = "SMPL-X arrays",
) -> np.ndarray:
    """The 55 rest joints ``J_regressor @ shaped_vertices`` (55, 3), model coordinates.

    Args:
        arrays: Output of :func:`load_smplx_arrays`.
        betas: Shape coefficients (see :func:`shaped_vertices`).
        num_betas: Shape components used (see :func:`shaped_vertices`).
        source: Name for error messages (the model file).

    Returns:
        Joint positions in SMPL-X order.

    Raises:
        SMPLXModelError: If the betas are non-finite or too many.
    """
    verts = shaped_vertices(arrays, betas, num_betas=num_betas, source=source)
    return arrays["J_regressor"] @ verts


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
    b = _betas(betas, arrays["shapedirs"].shape[2], num_betas, source)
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
