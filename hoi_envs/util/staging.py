"""Output folders that appear whole: written in a hidden folder beside the target, then renamed.

A command that writes several files into one output folder (``python -m
hoi_agents.synthesize``) writes them into the temporary folder of :func:`staged_dir` and
renames it onto its final name (``os.replace``) once everything is written: a reader sees
no folder or a complete one, never a partial one.

Clean-up: the temporary folder is removed when the block ends without renaming it (an
error, ``KeyboardInterrupt``; :func:`sigterm_as_exit` turns ``SIGTERM`` into an exception
so that it counts too). A process killed outright (``SIGKILL``, a crash, a power cut)
leaves it behind; its name records the host and the process id,
``.<target name>.staging-<host>-<pid>-<random>``, and :func:`remove_stale` (run by every
:func:`staged_dir` before it stages) removes it on a later run: as soon as that process no
longer runs on this host, or once it is older than :data:`STALE_AFTER_S` (a folder of
another host, whose processes cannot be checked, or of a process id reused since).
"""

from __future__ import annotations

import contextlib
import os
import re
import shutil
import signal
import socket
import tempfile
import threading
import time
from collections.abc import Iterator
from pathlib import Path
from typing import Final

__all__ = ["STALE_AFTER_S", "remove_stale", "sigterm_as_exit", "staged_dir"]

STALE_AFTER_S: Final[float] = 2 * 24 * 3600.0
"""Age (s) after which a staging folder is removed even if its process may still run (2 days:
far longer than any synthesis; covers other hosts and reused process ids)."""

_MARK: Final[str] = ".staging-"
# mkdtemp's random part: 8 characters of [a-z0-9_].
_STAGING_NAME: Final = re.compile(r"^\..+\.staging-(?P<host>.+)-(?P<pid>\d+)-[a-z0-9_]{8}$")


def _host() -> str:
    return re.sub(r"[^A-Za-z0-9.-]", "_", socket.gethostname()) or "host"


def _running(pid: int) -> bool:
    """Whether process ``pid`` exists on this host (signal 0 checks without signalling)."""
    if pid <= 0:
        return False
    try:
        os.kill(pid, 0)
    except ProcessLookupError:
        return False
    except OSError:  # e.g. PermissionError: it exists, under another user
        return True
    return True


def remove_stale(folder: str | os.PathLike, *, now: float | None = None) -> list[Path]:
    """Remove the staging folders in ``folder`` left by processes that were killed.

    A staging folder (named as in the module docstring) is stale when its process no longer
    runs on this host, or when it is older than :data:`STALE_AFTER_S`. Other entries, and
    staging folders of live processes, are left alone.

    Args:
        folder: The folder holding the targets (it may not exist).
        now: Current time (s since the epoch; default ``time.time()``).

    Returns:
        The folders removed.
    """
    folder = Path(folder)
    now = time.time() if now is None else now
    host = _host()
    removed: list[Path] = []
    try:
        entries = list(folder.iterdir())
    except OSError:  # missing, or not a folder
        return removed
    for entry in entries:
        match = _STAGING_NAME.match(entry.name)
        if match is None or entry.is_symlink() or not entry.is_dir():
            continue
        try:
            age = now - entry.stat().st_mtime
        except OSError:  # removed meanwhile
            continue
        dead = match["host"] == host and not _running(int(match["pid"]))
        if dead or age > STALE_AFTER_S:
            shutil.rmtree(entry, ignore_errors=True)
            removed.append(entry)
    return removed


@contextlib.contextmanager
def staged_dir(target: str | os.PathLike) -> Iterator[Path]:
    """Yield a new hidden folder beside ``target``, removed at the end unless renamed away.

    Stale staging folders beside ``target`` are removed first (:func:`remove_stale`). The
    caller writes its files into the yielded folder and renames it onto the final name
    (``os.replace``, same file system) before the block ends; if the block ends otherwise,
    normally or by an exception, the folder and everything in it is removed.

    Args:
        target: The output folder (its parent is created if missing).

    Yields:
        The temporary folder (empty).
    """
    target = Path(target)
    target.parent.mkdir(parents=True, exist_ok=True)
    remove_stale(target.parent)
    prefix = f".{target.name}{_MARK}{_host()}-{os.getpid()}-"
    tmp = Path(tempfile.mkdtemp(prefix=prefix, dir=target.parent))
    try:
        yield tmp
    finally:
        if tmp.exists():
            shutil.rmtree(tmp, ignore_errors=True)


@contextlib.contextmanager
def sigterm_as_exit() -> Iterator[None]:
    """Within the block, ``SIGTERM`` raises ``SystemExit(143)`` so that clean-up code runs.

    Python's default for ``SIGTERM`` ends the process at once, skipping ``finally`` blocks
    and context managers. Outside the main thread (where signal handlers cannot be set)
    the block runs unchanged. The previous handler is restored afterwards.
    """
    if threading.current_thread() is not threading.main_thread():
        yield
        return

    def _exit(signum: int, _frame: object) -> None:
        raise SystemExit(128 + signum)

    previous = signal.signal(signal.SIGTERM, _exit)
    try:
        yield
    finally:
        signal.signal(signal.SIGTERM, previous)
