"""Bad motion files, written by the tests themselves: what a user may hand a motion loader.

Each kind comes with a phrase the loader's error must contain (besides the file's path).
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

BVH_TEXT = """HIERARCHY
ROOT Hips
{
  OFFSET 0.0 0.0 0.0
  CHANNELS 6 Xposition Yposition Zposition Zrotation Xrotation Yrotation
  End Site
  {
    OFFSET 0.0 10.0 0.0
  }
}
MOTION
Frames: 2
Frame Time: 0.0333333
0 90 0 0 0 0
0 91 0 0 0 0
"""

BAD_KINDS: dict[str, str] = {
    "empty": "empty (0 bytes)",
    "truncated": "truncated or corrupt",
    "corrupt_member": "truncated or corrupt",
    "random_bytes": "not a zip archive",
    "bvh_text": "python -m hoi_envs.motion import bvh",
    "missing_keys": "missing key",
}
"""Kind of bad file -> a phrase its error message contains."""


def write_bad_file(kind: str, folder: Path, real: Path) -> Path:
    """Write a bad file of ``kind`` (:data:`BAD_KINDS`) into ``folder``.

    Args:
        kind: What is wrong with the file.
        folder: Where to write it.
        real: A valid file of the loader's format (cut for ``truncated``, damaged for
            ``corrupt_member``).

    Returns:
        The file.
    """
    data = real.read_bytes()
    if kind == "empty":
        path = folder / "empty.npz"
        path.write_bytes(b"")
    elif kind == "truncated":
        path = folder / "truncated.npz"
        path.write_bytes(data[: len(data) // 2])
    elif kind == "corrupt_member":
        # Zip directory intact, a member's bytes flipped: the damage shows only on reading.
        path = folder / "corrupt.npz"
        damaged = bytearray(data)
        middle = len(damaged) // 3
        damaged[middle : middle + 64] = bytes(b ^ 0xFF for b in damaged[middle : middle + 64])
        path.write_bytes(bytes(damaged))
    elif kind == "random_bytes":
        path = folder / "random.npz"
        path.write_bytes(np.random.default_rng(0).integers(0, 256, 512, np.uint8).tobytes())
    elif kind == "bvh_text":
        path = folder / "walk.bvh"
        path.write_text(BVH_TEXT)
    elif kind == "missing_keys":
        path = folder / "keys.npz"
        np.savez(path, something_else=np.zeros(3))
    else:
        raise ValueError(f"unknown bad-file kind {kind!r}; valid: {sorted(BAD_KINDS)}")
    return path
