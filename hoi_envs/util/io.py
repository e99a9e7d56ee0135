"""Atomic file writes and the on-disk cache folders: :mod:`smplx_assets.common.io`.

The one implementation sits in the bottom layer (the asset pipeline writes its object cache
with it); the environments and agents import it under this name.
"""

from smplx_assets.common.io import (
    CACHE_ENV_VAR,
    atomic_open,
    atomic_path,
    cache_dir,
    json_safe,
    write_bytes,
    write_json,
    write_npz,
    write_text,
)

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
