"""The user's own SMPL-X model file: reading, validating, shaping.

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
"""

from __future__ import annotations

import zipfile
from collections.abc import Sequence
from pathlib import Path
from typing import Final

import numpy as np

from smplx_assets.humanoid.skeleton import SMPLX_JOINT_NAMES, SMPLX_PARENTS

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

_ROOT_MARKERS: Final[frozenset[int]] = frozenset({-1, 2**32 - 1})  # uint64 max casts to -1


class SMPLXModelError(ValueError):
    """A SMPL-X model file (or the betas for it) is missing, malformed or inconsistent."""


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


def validated_betas(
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
    b = validated_betas(betas, shapedirs.shape[2], num_betas, source)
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
