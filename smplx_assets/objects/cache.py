"""The content-addressed object cache: keys, mesh files and atomic entries."""

from __future__ import annotations

import contextlib
import hashlib
import json
import os
import shutil
import tempfile
from collections.abc import Iterator
from pathlib import Path

import trimesh

PROCESSING_VERSION: int = 3
"""Bumped whenever the pipeline's output changes; part of every cache key (2: holes
closed, degenerate faces kept where dropping them opens the mesh, pieces clipped to the
hull; 3: meshes still open after repair weighed and decomposed as the solid of their
outline, simplified pieces a subset of their hull's vertices)."""


def content_hash(*parts: bytes | str | float | int | dict) -> str:
    """sha256 hex of the parts (bytes as is, everything else by its JSON/repr form)."""
    digest = hashlib.sha256()
    digest.update(f"hoi-objects-v{PROCESSING_VERSION}".encode())
    for part in parts:
        if isinstance(part, bytes):
            data = part
        elif isinstance(part, dict):
            data = json.dumps(part, sort_keys=True).encode()
        else:
            data = repr(part).encode()
        digest.update(len(data).to_bytes(8, "little"))
        digest.update(data)
    return digest.hexdigest()


def export_mesh(mesh: trimesh.Trimesh, path: Path) -> None:
    """Write a mesh as a plain OBJ (vertices and faces only)."""
    plain = trimesh.Trimesh(mesh.vertices, mesh.faces, process=False)
    text = trimesh.exchange.obj.export_obj(
        plain, include_normals=False, include_color=False, include_texture=False, digits=9
    )
    path.write_text(text)


class CacheEntry:
    """One content-addressed cache entry: a directory ``<cache>/<key>`` with ``meta.json``.

    Writers fill :meth:`writing`'s temporary directory, which is renamed into place only if
    the block finishes, so readers never see a half-written entry. If another process
    committed the same key first, its entry is kept and ours is discarded.
    """

    META = "meta.json"

    def __init__(self, cache_dir: os.PathLike | str, key: str) -> None:
        self.root = Path(cache_dir)
        self.key = key
        self.path = self.root / key

    def exists(self) -> bool:
        """Whether a complete entry is present."""
        return (self.path / self.META).is_file()

    def read_meta(self) -> dict:
        """The entry's metadata."""
        return json.loads((self.path / self.META).read_text())

    @contextlib.contextmanager
    def writing(self) -> Iterator[Path]:
        """Yield a temporary directory; on success it becomes the entry (atomic rename)."""
        self.root.mkdir(parents=True, exist_ok=True)
        tmp = Path(tempfile.mkdtemp(prefix=f".tmp-{self.key[:12]}-", dir=self.root))
        try:
            yield tmp
            if not (tmp / self.META).is_file():
                raise RuntimeError(f"cache entry {self.key} written without {self.META}")
            if self.path.exists() and not self.exists():
                shutil.rmtree(self.path, ignore_errors=True)  # debris, not an entry
            try:
                os.replace(tmp, self.path)
            except OSError:
                if not self.exists():  # not a lost race: a real failure
                    raise
        finally:
            if tmp.exists():
                shutil.rmtree(tmp, ignore_errors=True)
