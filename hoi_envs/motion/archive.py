"""Reading ``.npz`` motion files: every array at once, one clear error for a bad file.

Every motion loader of the toolkit (clip files, :mod:`hoi_envs.motion.clip`; SMPL-X
motions, :mod:`hoi_envs.motion.export`; the importers' GRAB / AMASS / SMPL-X model files)
opens its file through :func:`read_npz`. A file that is not a readable ``.npz`` raises
:class:`NpzFileError` naming the file and what is wrong with it: empty, a single ``.npy``
array, a BVH text file (with the command that imports it), some other non-zip content, a
truncated or corrupt archive, or an array of pickled Python objects.

An ``.npz`` is a zip archive (its first bytes are ``PK``); numpy's own error for anything
else is about pickles (``np.load`` tries to unpickle what is neither zip nor ``.npy``),
which says nothing useful about a motion file.
"""

from __future__ import annotations

import os
import pickle
import zipfile
import zlib
from pathlib import Path
from typing import Final

import numpy as np

__all__ = ["BVH_IMPORT_COMMAND", "NpzFileError", "read_npz"]

BVH_IMPORT_COMMAND: Final[str] = "python -m hoi_envs.motion import bvh"
"""The command that turns a BVH file into a clip ``.npz`` (followed by the file's path)."""

_ZIP_MAGIC: Final[tuple[bytes, ...]] = (b"PK\x03\x04", b"PK\x05\x06")
_NPY_MAGIC: Final[bytes] = b"\x93NUMPY"
_HEAD_BYTES: Final[int] = 64

# What numpy and zipfile raise on a damaged archive, when it is opened or a member is read.
_ARCHIVE_ERRORS: Final = (OSError, ValueError, EOFError, zipfile.BadZipFile, zlib.error)
# What unpickling an object array (``allow_pickle=True``) raises on damaged or foreign data.
_UNPICKLE_ERRORS: Final = (pickle.UnpicklingError, AttributeError, ImportError)


class NpzFileError(ValueError):
    """A file that is not a readable ``.npz`` archive (the message names it and why)."""


def _is_bvh(path: Path, head: bytes) -> bool:
    text = head.lstrip(b"\xef\xbb\xbf \t\r\n")
    return text[:9].upper() == b"HIERARCHY" or path.suffix.lower() == ".bvh"


def _not_an_archive(path: Path, head: bytes, bvh_next_step: str) -> str:
    """Why ``path`` (starting with ``head``, not a zip) is no ``.npz``, and what to do."""
    if not head:
        return "the file is empty (0 bytes)"
    if head.startswith(_NPY_MAGIC):
        return "it is a single .npy array, not an .npz archive of named arrays"
    if _is_bvh(path, head):
        return (
            f"it is a BVH motion capture file, not an .npz motion; import it with "
            f"`{BVH_IMPORT_COMMAND} {path}`{bvh_next_step}"
        )
    return f"it is not a zip archive (an .npz is one; this file starts with {head[:16]!r})"


def _corrupt(key: str | None, exc: BaseException) -> str:
    at = "" if key is None else f" at key {key!r}"
    return f"not a readable .npz file: the zip archive is truncated or corrupt{at} ({exc})"


def read_npz(
    path: str | os.PathLike,
    where: str | None = None,
    *,
    allow_pickle: bool = False,
    bvh_next_step: str = "",
) -> dict[str, np.ndarray]:
    """Every array of an ``.npz`` file, read eagerly (the file is closed afterwards).

    Args:
        path: The file.
        where: Prefix of the error messages (default: the path), e.g. ``"clip file X"``.
        allow_pickle: Allow object arrays. NOTE: unpickling can run arbitrary code; only
            load files you trust.
        bvh_next_step: Appended to the hint for a BVH file, after the import command
            (e.g. how to convert the imported clip to the format the caller reads).

    Returns:
        Key -> array.

    Raises:
        FileNotFoundError: The file does not exist or is a directory.
        NpzFileError: The file is not a readable ``.npz`` archive; the message names the
            file and what is wrong.
    """
    path = Path(path)
    where = where or str(path)
    if path.is_dir():
        raise FileNotFoundError(f"{where}: is a directory; expected an .npz file")
    try:
        with open(path, "rb") as fh:
            head = fh.read(_HEAD_BYTES)
    except FileNotFoundError:
        raise FileNotFoundError(f"{where}: no such file") from None
    except OSError as exc:
        raise NpzFileError(f"{where}: not a readable .npz file: {exc.strerror or exc}") from exc
    if not head.startswith(_ZIP_MAGIC):
        reason = _not_an_archive(path, head, bvh_next_step)
        raise NpzFileError(f"{where}: not a readable .npz file: {reason}")
    try:
        npz = np.load(path, allow_pickle=allow_pickle)
    except _ARCHIVE_ERRORS as exc:
        raise NpzFileError(f"{where}: {_corrupt(None, exc)}") from exc
    arrays: dict[str, np.ndarray] = {}
    with npz:
        for key in npz.files:
            try:
                arrays[key] = npz[key]
            except ValueError as exc:
                if "allow_pickle" in str(exc):
                    raise NpzFileError(
                        f"{where}: not a readable .npz file: key {key!r} holds pickled Python "
                        "objects, which this loader does not unpickle (a motion file holds "
                        "plain numeric and string arrays)"
                    ) from exc
                raise NpzFileError(f"{where}: {_corrupt(key, exc)}") from exc
            except _ARCHIVE_ERRORS as exc:
                raise NpzFileError(f"{where}: {_corrupt(key, exc)}") from exc
            except _UNPICKLE_ERRORS as exc:
                raise NpzFileError(
                    f"{where}: not a readable .npz file: the pickled objects of key {key!r} "
                    f"cannot be restored ({type(exc).__name__}: {exc})"
                ) from exc
    return arrays
