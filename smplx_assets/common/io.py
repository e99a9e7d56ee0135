"""Atomic file writes and the on-disk cache folders.

Every file the toolkit writes (clips, references, checkpoints, videos, figures, cache
entries) goes through :func:`atomic_path` or one of the helpers built on it: the data is
written to a temporary file in the target's folder, flushed to disk (``fsync``), then
renamed over the target with ``os.replace``. A reader, or a run resumed after ``SIGKILL``,
sees either the previous file or the complete new one, never a partial file; a failed
write leaves the target untouched and no temporary file behind.

Caches live under one root, :func:`cache_dir`: ``$HOI_CACHE_DIR`` if set, else
``~/.cache/hoi``, one subfolder per cache (``models``, ``objects``, ``grasps``, ``motion``,
``sdf``).
"""

from __future__ import annotations

import contextlib
import json
import math
import os
import tempfile
from collections.abc import Iterator
from pathlib import Path
from typing import IO, Any

import numpy as np

__all__ = [
    "CACHE_ENV_VAR",
    "atomic_open",
    "atomic_path",
    "cache_dir",
    "json_safe",
    "write_bytes",
    "write_json",
    "write_npz",
    "write_text",
]

CACHE_ENV_VAR = "HOI_CACHE_DIR"
"""Environment variable that moves the root of every cache."""

_DEFAULT_CACHE_ROOT = Path("~") / ".cache" / "hoi"


def cache_dir(sub: str = "") -> Path:
    """The folder of one cache: ``$HOI_CACHE_DIR/<sub>``, default ``~/.cache/hoi/<sub>``.

    Args:
        sub: Subfolder (``"models"``, ``"objects"``, ``"grasps"``, ``"motion"``, ``"sdf"``,
            or a nested ``"motion/user"``); empty for the root itself.

    Returns:
        The path (``~`` expanded); it is not created.
    """
    root = os.environ.get(CACHE_ENV_VAR) or str(_DEFAULT_CACHE_ROOT)
    path = Path(root).expanduser()
    return path / sub if sub else path


def _fsync_dir(folder: Path) -> None:
    # NOTE: makes the rename itself durable; not every platform lets a folder be opened.
    try:
        fd = os.open(folder, os.O_RDONLY)
    except OSError:
        return
    try:
        os.fsync(fd)
    except OSError:
        pass
    finally:
        os.close(fd)


@contextlib.contextmanager
def atomic_path(path: str | os.PathLike) -> Iterator[Path]:
    """Yield a temporary path beside ``path``; on success it replaces ``path``.

    For writers that take a file name (``np.savez``, ``cv2.imwrite``, ``savefig``,
    ``ffmpeg``): the temporary name ends with the target's suffix, so writers that pick
    the format from the extension behave as for the target. The target's folder is
    created if missing. If the block raises, the temporary file is removed and the target
    is left as it was.

    Args:
        path: The file to write.

    Yields:
        The temporary path to write to (the file exists and is empty).
    """
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    fd, name = tempfile.mkstemp(
        dir=path.parent, prefix=f".{path.name}.", suffix=f".tmp{path.suffix}"
    )
    os.close(fd)
    tmp = Path(name)
    try:
        yield tmp
        with open(tmp, "rb+") as fh:
            os.fsync(fh.fileno())
        os.replace(tmp, path)
    finally:
        tmp.unlink(missing_ok=True)
    _fsync_dir(path.parent)


@contextlib.contextmanager
def atomic_open(path: str | os.PathLike, mode: str = "wb", **kwargs: Any) -> Iterator[IO]:
    """Open a temporary file beside ``path`` for writing; on success it replaces ``path``.

    Args:
        path: The file to write.
        mode: ``"wb"`` or ``"w"`` (text).
        **kwargs: Passed to ``open`` (``encoding``, ``newline``).

    Yields:
        The open file.

    Raises:
        ValueError: ``mode`` is not a write mode.
    """
    if mode not in ("w", "wb"):
        raise ValueError(f"atomic_open writes a new file: mode must be 'w' or 'wb', got {mode!r}")
    with atomic_path(path) as tmp, open(tmp, mode, **kwargs) as fh:
        yield fh
        fh.flush()


def write_bytes(path: str | os.PathLike, data: bytes) -> Path:
    """Write ``data`` to ``path`` atomically; returns the path."""
    with atomic_open(path, "wb") as fh:
        fh.write(data)
    return Path(path)


def write_text(path: str | os.PathLike, text: str, encoding: str = "utf-8") -> Path:
    """Write ``text`` to ``path`` atomically; returns the path."""
    with atomic_open(path, "w", encoding=encoding) as fh:
        fh.write(text)
    return Path(path)


def json_safe(value: Any) -> Any:
    """NaN/inf -> None, numpy values and paths -> Python, recursively (JSON has no NaN)."""
    if isinstance(value, dict):
        return {str(k): json_safe(v) for k, v in value.items()}
    if isinstance(value, list | tuple):
        return [json_safe(v) for v in value]
    if isinstance(value, np.ndarray):
        return json_safe(value.tolist())
    if isinstance(value, Path):
        return str(value)
    if isinstance(value, np.generic):
        value = value.item()
    if isinstance(value, float) and not math.isfinite(value):
        return None
    return value


def write_json(path: str | os.PathLike, data: Any, **kwargs: Any) -> Path:
    """Write ``data`` as JSON atomically (``kwargs`` pass to ``json.dump``); returns the path."""
    with atomic_open(path, "w", encoding="utf-8") as fh:
        json.dump(data, fh, **kwargs)
    return Path(path)


def write_npz(path: str | os.PathLike, compressed: bool = False, **arrays: Any) -> Path:
    """Write arrays to an ``.npz`` atomically (``np.savez`` / ``np.savez_compressed``).

    Args:
        path: The file; written under exactly this name (no ``.npz`` is appended).
        compressed: Use ``np.savez_compressed``.
        **arrays: The arrays, by key.

    Returns:
        The path.
    """
    save = np.savez_compressed if compressed else np.savez
    with atomic_open(path, "wb") as fh:
        save(fh, **arrays)
    return Path(path)
