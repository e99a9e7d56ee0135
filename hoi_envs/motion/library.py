"""The open default motion library: generated at first use, cached on disk.

Groups of clips, generated in this order (the hand prior waits for the first):

* ``hand`` -- finger clips from the synergy poses (:mod:`hoi_envs.motion.hand_clips`);
* ``body`` -- procedural standing, reaching, bending, stepping, turning and
  walk-to-table clips (:mod:`hoi_envs.motion.body_clips`);
* ``deepmimic`` -- the DeepMimic clips shipped with ``pybullet_data`` (zlib licence),
  retargeted to our skeleton (:mod:`hoi_envs.motion.deepmimic`); category ``body``.

Nothing is downloaded. Clips are written once to ``HOI_CACHE_DIR/motion/<key>/`` (default
``~/.cache/hoi/motion``), one ``.npz`` per clip plus an ``index_<group>.json`` (clip names,
lengths, quality figures) written last and atomically, so a half-written group is
regenerated. ``<key>`` combines :data:`LIBRARY_VERSION` with a hash of the generator
sources, so a changed generator never serves stale clips.
"""

from __future__ import annotations

import hashlib
import json
import time
from collections.abc import Callable
from pathlib import Path
from typing import Any, Final

from hoi_envs.motion.clip import CATEGORIES, MotionClip, load_npz, save_npz
from hoi_envs.util.io import cache_dir, write_json

LIBRARY_VERSION: Final[int] = 1
"""Version of the default library; bump when the generators change on purpose."""

GROUPS: Final[tuple[str, ...]] = ("hand", "body", "deepmimic")
"""Clip groups in generation order."""

GROUP_CATEGORY: Final[dict[str, str]] = {"hand": "hand", "body": "body", "deepmimic": "body"}
"""Category (``"hand"``/``"body"``) of every group's clips."""

_GENERATOR_SOURCES: Final = (
    "hoi_envs/motion/clip.py",
    "hoi_envs/motion/hand_clips.py",
    "hoi_envs/motion/body_clips.py",
    "hoi_envs/motion/rig.py",
    "hoi_envs/motion/deepmimic.py",
    "hoi_envs/motion/quality.py",
    "hoi_envs/grasp/hand_poses.py",
    "hoi_envs/metrics/ground.py",
    "smplx_assets/humanoid/body.py",
    "smplx_assets/humanoid/actuation.py",
    "smplx_assets/humanoid/mjcf.py",
    "smplx_assets/humanoid/pose.py",
)
"""Sources (repository-relative) the default clips depend on; part of the cache key."""
_REPO: Final = Path(__file__).resolve().parents[2]

_CLIPS: dict[str, MotionClip] = {}
_INDEX: dict[str, dict[str, Any]] = {}


def _generate(group: str) -> tuple[list[MotionClip], dict[str, dict[str, float]]]:
    """Clips of a group and their quality figures (name -> figures)."""
    if group == "hand":
        from hoi_envs.motion.hand_clips import generate_hand_clips
        from hoi_envs.motion.quality import hand_clip_quality

        clips = generate_hand_clips()
        return clips, {c.name: hand_clip_quality(c) for c in clips}
    from hoi_envs.motion.quality import body_clip_quality

    if group == "body":
        from hoi_envs.motion.body_clips import generate_body_clips

        clips = generate_body_clips()
        return clips, {c.name: body_clip_quality(c) for c in clips}
    from hoi_envs.motion.deepmimic import generate_deepmimic_clips

    pairs = generate_deepmimic_clips()
    return [c for c, _ in pairs], {
        c.name: {**body_clip_quality(c), "retarget_clipped": float(n)} for c, n in pairs
    }


def library_key() -> str:
    """Cache key: :data:`LIBRARY_VERSION` + hash of :data:`_GENERATOR_SOURCES`."""
    h = hashlib.sha256(str(LIBRARY_VERSION).encode())
    for rel in _GENERATOR_SOURCES:
        path = _REPO / rel
        h.update(rel.encode())
        h.update(path.read_bytes() if path.exists() else b"")
    return f"v{LIBRARY_VERSION}-{h.hexdigest()[:12]}"


def library_dir() -> Path:
    """Directory of the cached default library."""
    return cache_dir("motion") / library_key()


def _write_json(path: Path, data: dict[str, Any]) -> None:
    write_json(path, data, indent=1, sort_keys=True)


def _group_index(group: str) -> dict[str, Any]:
    """The index of a group, generating and caching the group first if needed."""
    if group in _INDEX:
        return _INDEX[group]
    folder = library_dir()
    path = folder / f"index_{group}.json"
    index = None
    if path.exists():
        index = json.loads(path.read_text())
        if not all((folder / f"{c}.npz").exists() for c in index["clips"]):
            index = None
    if index is None:
        folder.mkdir(parents=True, exist_ok=True)
        t0 = time.perf_counter()
        clips, quality = _generate(group)
        for clip in clips:
            save_npz(clip, folder / f"{clip.name}.npz")
            _CLIPS[clip.name] = clip
        index = {
            "group": group,
            "category": GROUP_CATEGORY[group],
            "clips": {
                c.name: {
                    "frames": c.n_frames,
                    "seconds": c.duration,
                    "fps": c.fps,
                    "source": c.source,
                    "quality": quality[c.name],
                }
                for c in clips
            },
            "build_seconds": time.perf_counter() - t0,
        }
        _write_json(path, index)
    _INDEX[group] = index
    return index


def _groups_of(category: str | None) -> tuple[str, ...]:
    if category is None:
        return GROUPS
    if category not in CATEGORIES:
        raise ValueError(f"category must be one of {CATEGORIES} or None, got {category!r}")
    return tuple(g for g in GROUPS if GROUP_CATEGORY[g] == category)


def list_clips(category: str | None = None) -> list[str]:
    """Names of the default clips (of one category, ``"hand"`` or ``"body"``, or all)."""
    return [name for g in _groups_of(category) for name in _group_index(g)["clips"]]


def load_clip(name: str) -> MotionClip:
    """A default clip by name (cached in memory after the first load).

    Raises:
        KeyError: If there is no such clip, listing a few valid names.
    """
    if name in _CLIPS:
        return _CLIPS[name]
    for g in GROUPS:
        if name in _group_index(g)["clips"]:
            clip = load_npz(library_dir() / f"{name}.npz")
            _CLIPS[name] = clip
            return clip
    names = list_clips()
    raise KeyError(
        f"no clip {name!r} in the default library ({len(names)} clips, e.g. "
        f"{names[:3]}); see `python -m hoi_envs.motion list`"
    )


def load_clips(category: str) -> list[MotionClip]:
    """All default clips of a category."""
    return [load_clip(n) for n in list_clips(category)]


def clip_info(name: str) -> dict[str, Any]:
    """Index entry of a clip: frames, seconds, fps, source and quality figures."""
    for g in GROUPS:
        entry = _group_index(g)["clips"].get(name)
        if entry is not None:
            return {"name": name, "group": g, "category": GROUP_CATEGORY[g], **entry}
    raise KeyError(f"no clip {name!r} in the default library")


def _summary(values: list[dict[str, float]], agg: dict[str, Callable]) -> dict[str, float]:
    return {k: float(f([v[k] for v in values])) for k, f in agg.items() if values}


def library_stats() -> dict[str, Any]:
    """Clip counts and seconds per category and group, and the quality figures.

    Returns:
        ``{"version", "key", "categories": {cat: {"clips", "seconds"}}, "groups": {group:
        {"clips", "seconds", "quality": worst-case figures over the group's clips}},
        "clips": {name: quality figures}}``.
    """
    out: dict[str, Any] = {
        "version": LIBRARY_VERSION,
        "key": library_key(),
        "categories": {c: {"clips": 0, "seconds": 0.0} for c in CATEGORIES},
        "groups": {},
        "clips": {},
    }
    for g in GROUPS:
        index = _group_index(g)
        clips = index["clips"]
        cat = out["categories"][index["category"]]
        seconds = sum(c["seconds"] for c in clips.values())
        cat["clips"] += len(clips)
        cat["seconds"] += seconds
        quality = [c["quality"] for c in clips.values()]
        worst = {k: max for k in (quality[0] if quality else {})}
        out["groups"][g] = {
            "clips": len(clips),
            "seconds": seconds,
            "quality_worst": _summary(quality, worst),
            "build_seconds": index["build_seconds"],
        }
        out["clips"].update({n: c["quality"] for n, c in clips.items()})
    return out
