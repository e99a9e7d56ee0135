"""Shared pieces of the importers: the error type, checked array access, output files.

Every importer reads a user's own (licensed) data file and raises
:class:`ImportFormatError` naming the file and the key on anything malformed: a missing
key, a wrong shape, non-finite values, zero frames, an unknown joint. Outputs go to a
user directory (``cache_dir("motion/user")`` of :mod:`hoi_envs.util.io`), never into the
shipped library; files are written atomically and never overwrite an existing file
(:func:`unique_path`).
"""

from __future__ import annotations

import os
from collections.abc import Mapping
from pathlib import Path
from typing import Any

import numpy as np

from hoi_envs.motion.archive import NpzFileError, read_npz
from hoi_envs.motion.clip import ClipFormatError

__all__ = [
    "ImportFormatError",
    "get_array",
    "load_archive",
    "unique_path",
]


class ImportFormatError(ClipFormatError):
    """A user data file (GRAB, AMASS, BVH) that does not follow its format.

    A :class:`~hoi_envs.motion.clip.ClipFormatError` (hence a ``ValueError``); the message
    names the file and the key or line.
    """


def load_archive(path: str | os.PathLike, *, allow_pickle: bool) -> dict[str, Any]:
    """All arrays of an ``.npz`` file (read eagerly, the file closed afterwards).

    Args:
        path: The file.
        allow_pickle: Allow object arrays. NOTE: unpickling can run arbitrary code; only
            load files you trust (GRAB ships its nested dicts pickled).

    Raises:
        FileNotFoundError: The file does not exist or is a directory.
        ImportFormatError: The file is not a readable ``.npz`` archive (the message says
            why: :func:`~hoi_envs.motion.archive.read_npz`).
    """
    try:
        return read_npz(path, allow_pickle=allow_pickle)
    except NpzFileError as exc:
        raise ImportFormatError(str(exc)) from exc


def get_array(
    where: str,
    mapping: Mapping[str, Any],
    key: str,
    trailing: tuple[int, ...] | None = None,
    *,
    frames: int | None = None,
) -> np.ndarray:
    """``mapping[key]`` as a finite float64 array ``(T, *trailing)``, checked.

    Args:
        where: Prefix of error messages (file and enclosing key).
        mapping: Dict or archive holding the key.
        key: The key.
        trailing: Required trailing shape (``None``: a scalar is expected).
        frames: Required number of frames ``T`` (``None``: any ``T >= 1``).

    Raises:
        ImportFormatError: Missing key, non-numeric value, wrong shape, zero frames, a
            frame count other than ``frames`` or non-finite values.
    """
    if key not in mapping:
        raise ImportFormatError(f"{where}: missing key {key!r} (has {sorted(mapping)})")
    try:
        arr = np.asarray(mapping[key], dtype=np.float64)
    except (TypeError, ValueError) as exc:
        raise ImportFormatError(f"{where}: key {key!r} is not numeric ({exc})") from exc
    if trailing is None:
        if arr.size != 1:
            raise ImportFormatError(f"{where}: key {key!r} must be a scalar, got {arr.shape}")
        arr = arr.reshape(())
    else:
        if arr.ndim != 1 + len(trailing) or arr.shape[1:] != trailing:
            want = ", ".join(["T", *map(str, trailing)])
            raise ImportFormatError(
                f"{where}: key {key!r} must have shape ({want}), got {arr.shape}"
            )
        if arr.shape[0] == 0:
            raise ImportFormatError(f"{where}: key {key!r} has zero frames")
        if frames is not None and arr.shape[0] != frames:
            raise ImportFormatError(
                f"{where}: key {key!r} has {arr.shape[0]} frames, expected {frames}"
            )
    if not np.all(np.isfinite(arr)):
        first = np.argwhere(~np.isfinite(np.atleast_1d(arr)))[0].tolist()
        raise ImportFormatError(
            f"{where}: key {key!r} contains non-finite values (first at {first})"
        )
    return arr


def unique_path(directory: str | os.PathLike, stem: str, suffix: str = ".npz") -> Path:
    """``directory/stem+suffix``, or with ``-1``, ``-2`` ... appended if that exists.

    NOTE: the caller writes atomically (temp file + rename); two concurrent imports of
    the same name may still pick the same free name (the later rename wins).
    """
    directory = Path(directory)
    path = directory / f"{stem}{suffix}"
    k = 0
    while path.exists():
        k += 1
        path = directory / f"{stem}-{k}{suffix}"
    return path
