"""The open default motion library: generated at first use, cached on disk.

Groups of clips, generated in this order (the hand prior waits for the first):

* ``hand`` -- finger clips from the synergy poses (:mod:`hoi_envs.motion.hand_clips`);
* ``body`` -- procedural standing, reaching, bending, stepping, turning and
  walk-to-table clips (:mod:`hoi_envs.motion.body_clips`);
* ``deepmimic`` -- the DeepMimic clips shipped with ``pybullet_data`` (zlib licence),
  retargeted to our skeleton (:mod:`hoi_envs.motion.deepmimic`); category ``body``;
* ``grasp`` -- hand clips closing on synthesised grasps of the training objects
  (:mod:`hoi_envs.motion.grasp_clips`, :func:`hoi_envs.grasp.object_sets.training_objects`);
  category ``hand``. Building it synthesises grasps for a few hundred objects (about
  5 s each, once: they are cached), so it is not one of the default groups: it is listed
  and loaded when asked for by name (``list_clips(groups=("grasp",))``, ``load_clip`` of a
  ``grasp_`` name, ``python -m hoi_envs.motion list --group grasp``). Its index also lists
  the references that got no clip, with the reason.
* ``walk`` -- goal-directed walks: turns on the spot, curved walks to targets 0.4-1.8 m away
  in any direction, stops, sometimes a reach at the end (:mod:`hoi_envs.motion.walk_clips`),
  and the DeepMimic walking and turning cycles of ``pybullet_data``'s ``walker`` folder
  (zlib licence, retargeted: :data:`~hoi_envs.motion.deepmimic.WALKER_CLIPS`); category
  ``body``. The reference motions of the motion tracker (``BodyTracking-v0``);
  about 25 s to build, so, like ``grasp``, built and listed only when asked for by name
  (clips named ``walk_...``).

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
"""The default clip groups, in generation order."""

GRASP_GROUP: Final[str] = "grasp"
"""The grasp-clip group: built and listed only when asked for (module docstring)."""

WALK_GROUP: Final[str] = "walk"
"""The goal-directed walks: built and listed only when asked for (module docstring)."""

ALL_GROUPS: Final[tuple[str, ...]] = (*GROUPS, GRASP_GROUP, WALK_GROUP)
"""Every clip group."""

GROUP_CATEGORY: Final[dict[str, str]] = {
    "hand": "hand",
    "body": "body",
    "deepmimic": "body",
    GRASP_GROUP: "hand",
    WALK_GROUP: "body",
}
"""Category (``"hand"``/``"body"``) of every group's clips."""

_GRASP_SOURCES: Final = (
    "hoi_envs/motion/grasp_clips.py",
    "hoi_envs/motion/hand_clips.py",
    "hoi_envs/grasp/object_sets.py",
    "hoi_envs/grasp/synthesis.py",
    "hoi_envs/grasp/hand_sim.py",
    "hoi_envs/grasp/grips.py",
    "hoi_envs/grasp/candidate.py",
    "hoi_envs/grasp/cache.py",
    "hoi_envs/grasp/verify.py",
    "smplx_assets/contact.py",
)
"""Further sources the grasp group depends on (its index file name carries their hash)."""

_WALK_SOURCES: Final = ("hoi_envs/motion/walk_clips.py", "hoi_envs/motion/deepmimic.py")
"""Further sources the walk group depends on (its index file name carries their hash)."""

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


GRASP_OBJECTS_ENV_VAR: Final[str] = "HOI_GRASP_CLIP_OBJECTS"
"""Environment variable naming the grasp group's objects instead of the default training set:
comma-separated ``NAME`` or ``NAME@SCALE`` (e.g. ``box,mug@0.8``); the group's index file
name carries the set, so each set is built and cached on its own. The test suite sets it to
one small object."""


def grasp_clip_objects() -> list:
    """The grasp group's objects (the variable's, else the default training set).

    :data:`GRASP_OBJECTS_ENV_VAR` when set, else
    :func:`~hoi_envs.grasp.object_sets.training_objects` of the library.

    Raises:
        ValueError: The variable names an empty set or a bad scale (names the variable).
    """
    import os

    from hoi_envs.grasp.object_sets import parse_object_spec, training_objects

    raw = os.environ.get(GRASP_OBJECTS_ENV_VAR)
    if raw is None:
        from smplx_assets.objects.library import list_objects

        return training_objects(list_objects())
    labels = [x.strip() for x in raw.split(",") if x.strip()]
    if not labels:
        raise ValueError(f"{GRASP_OBJECTS_ENV_VAR}={raw!r} names no object")
    try:
        return [parse_object_spec(x) for x in labels]
    except ValueError as e:
        raise ValueError(f"{GRASP_OBJECTS_ENV_VAR}: {e}") from e


WALK_CLIPS_ENV_VAR: Final[str] = "HOI_WALK_CLIPS"
"""Environment variable: how many goal-directed walks the ``walk`` group holds instead of
:data:`~hoi_envs.motion.walk_clips.N_WALK_CLIPS` (a prefix of the same clips: clip ``i`` has
its own seed); the group's index file name carries the count. The test suite sets a few."""


def walk_clip_count() -> int:
    """Clips of the ``walk`` group (:data:`WALK_CLIPS_ENV_VAR`, else the default count).

    Raises:
        ValueError: The variable is not a positive integer (names the variable).
    """
    import os

    from hoi_envs.motion.walk_clips import N_WALK_CLIPS

    raw = os.environ.get(WALK_CLIPS_ENV_VAR)
    if raw is None:
        return N_WALK_CLIPS
    try:
        n = int(raw)
    except ValueError:
        n = 0
    if n < 1:
        raise ValueError(f"{WALK_CLIPS_ENV_VAR}={raw!r}: need a positive whole number of clips")
    return n


def _generate(group: str) -> tuple[list[MotionClip], dict[str, dict[str, float]], dict]:
    """Clips of a group, their quality figures (name -> figures) and extra index entries."""
    if group == GRASP_GROUP:
        from hoi_envs.motion.grasp_clips import generate_grasp_clips
        from hoi_envs.motion.quality import hand_clip_quality

        made = generate_grasp_clips(grasp_clip_objects(), progress=_progress)
        depth = {n: p["penetration_mm"] for n, p in made.provenance.items()}
        quality = {c.name: {**hand_clip_quality(c), "penetration_mm": depth[c.name]}
                   for c in made.clips}  # fmt: skip
        return made.clips, quality, {"provenance": made.provenance, "rejected": made.rejected}
    clips, quality = _generate_default(group)
    return clips, quality, {}


def _progress(line: str) -> None:
    import sys

    print(f"grasp clips: {line}", file=sys.stderr, flush=True)


def _generate_default(group: str) -> tuple[list[MotionClip], dict[str, dict[str, float]]]:
    """Clips of a default group and their quality figures (name -> figures)."""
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
    if group == WALK_GROUP:
        from hoi_envs.motion.deepmimic import generate_walker_clips
        from hoi_envs.motion.walk_clips import generate_walk_clips

        clips = generate_walk_clips(walk_clip_count())
        quality = {c.name: body_clip_quality(c) for c in clips}
        for c, n in generate_walker_clips():
            clips.append(c)
            quality[c.name] = {**body_clip_quality(c), "retarget_clipped": float(n)}
        return clips, quality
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


def _index_path(group: str) -> Path:
    """The group's index file (the grasp and walk groups' carry a hash of their sources and set)."""
    if group not in (GRASP_GROUP, WALK_GROUP):
        return library_dir() / f"index_{group}.json"
    h = hashlib.sha256()
    for rel in _GRASP_SOURCES if group == GRASP_GROUP else _WALK_SOURCES:
        path = _REPO / rel
        h.update(rel.encode())
        h.update(path.read_bytes() if path.exists() else b"")
    if group == GRASP_GROUP:
        h.update(",".join(o.label for o in grasp_clip_objects()).encode())
    else:
        h.update(str(walk_clip_count()).encode())
    return library_dir() / f"index_{group}_{h.hexdigest()[:12]}.json"


def group_key(group: str) -> str:
    """A key of the group's content: its index file's name (built from its sources and set)."""
    return _index_path(group).stem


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
    path = _index_path(group)
    index = None
    if path.exists():
        index = json.loads(path.read_text())
        if not all((folder / f"{c}.npz").exists() for c in index["clips"]):
            index = None
    if index is None:
        folder.mkdir(parents=True, exist_ok=True)
        t0 = time.perf_counter()
        clips, quality, extra = _generate(group)
        for clip in clips:
            save_npz(clip, folder / f"{clip.name}.npz")
            # NOTE: the stored clip, not the generated one: storing rounds some values, and
            # a clip must be the same in the process that built the group as in the others.
            _CLIPS[clip.name] = load_npz(folder / f"{clip.name}.npz")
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
            **extra,
        }
        _write_json(path, index)
        # NOTE: the stored index, not the built one: the file lists the clips sorted by name,
        # and every process must see a group's clips in one order (reference-state starts
        # index into it).
        index = json.loads(path.read_text())
    _INDEX[group] = index
    return index


def _groups_of(category: str | None, groups: tuple[str, ...] | None = None) -> tuple[str, ...]:
    if groups is None:
        groups = GROUPS
    bad = [g for g in groups if g not in ALL_GROUPS]
    if bad:
        raise ValueError(f"clip group {bad[0]!r} is not one of {ALL_GROUPS}")
    if category is None:
        return tuple(groups)
    if category not in CATEGORIES:
        raise ValueError(f"category must be one of {CATEGORIES} or None, got {category!r}")
    return tuple(g for g in groups if GROUP_CATEGORY[g] == category)


def list_clips(category: str | None = None, groups: tuple[str, ...] | None = None) -> list[str]:
    """Names of the library's clips.

    Args:
        category: ``"hand"``, ``"body"`` or None (all).
        groups: Groups to list (default :data:`GROUPS`; :data:`GRASP_GROUP` is built on the
            first call that names it).

    Raises:
        ValueError: An unknown category or group.
    """
    return [name for g in _groups_of(category, groups) for name in _group_index(g)["clips"]]


def _groups_for(name: str) -> tuple[str, ...]:
    """Groups that may hold a clip of this name.

    ``grasp_...`` and ``walk_...`` clips are in their groups, built only when asked for.
    """
    if name.startswith("grasp_"):
        return (GRASP_GROUP,)
    if name.startswith("walk_"):
        return (WALK_GROUP,)
    return GROUPS


def load_clip(name: str) -> MotionClip:
    """A default clip by name (cached in memory after the first load).

    Raises:
        KeyError: If there is no such clip, listing a few valid names.
    """
    if name in _CLIPS:
        return _CLIPS[name]
    for g in _groups_for(name):
        if name in _group_index(g)["clips"]:
            clip = load_npz(library_dir() / f"{name}.npz")
            _CLIPS[name] = clip
            return clip
    names = list_clips()
    raise KeyError(
        f"no clip {name!r} in the default library ({len(names)} clips, e.g. "
        f"{names[:3]}); see `python -m hoi_envs.motion list`"
    )


def load_clips(category: str, groups: tuple[str, ...] | None = None) -> list[MotionClip]:
    """All clips of a category (of the default groups, or of ``groups``)."""
    return [load_clip(n) for n in list_clips(category, groups)]


def grasp_clip_rejections() -> list[dict]:
    """The grasp group's references that got no clip, with the reason (builds the group)."""
    return list(_group_index(GRASP_GROUP).get("rejected", []))


def clip_info(name: str) -> dict[str, Any]:
    """Index entry of a clip: frames, seconds, fps, source and quality figures."""
    for g in _groups_for(name):
        entry = _group_index(g)["clips"].get(name)
        if entry is not None:
            extra = _group_index(g).get("provenance", {}).get(name)
            info = {"name": name, "group": g, "category": GROUP_CATEGORY[g], **entry}
            return info if extra is None else {**info, "provenance": extra}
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
