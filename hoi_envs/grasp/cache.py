"""The per-object cache of synthesised grasp references.

:func:`load_grasps` returns an object's references, simulating them
(:func:`~hoi_envs.grasp.synthesis.synthesize_grasps`) on the first call only; the file is
``<cache_dir>/<object name>-<key>.npz`` with the key from :func:`cache_key`.
"""

from __future__ import annotations

import dataclasses
import hashlib
import json
import os
from pathlib import Path

import numpy as np

from hoi_envs.grasp.reference import GraspReference, load_references, save_references
from hoi_envs.grasp.synthesis import (
    GRASP_HOLD_S,
    SYNTHESIZER_VERSION,
    check_arguments,
    resolve_object,
    synthesize_grasps,
)
from hoi_envs.util.io import cache_dir as io_cache_dir
from smplx_assets.contact import ContactModel, contact_model
from smplx_assets.humanoid.body import BodySpec, neutral_body
from smplx_assets.objects.library import ObjectAsset

__all__ = ["cache_key", "load_grasps"]


def _body_key(body: BodySpec) -> str:
    h = hashlib.sha256()
    h.update(np.ascontiguousarray(body.joint_positions, dtype=float).tobytes())
    h.update(repr(sorted((k, repr(v)) for k, v in body.geoms.items())).encode())
    h.update(repr(sorted((k, np.asarray(v).tolist()) for k, v in body.fingertips.items())).encode())
    return h.hexdigest()[:16]


def cache_key(
    obj: ObjectAsset,
    body: BodySpec,
    n_keep: int,
    n_directions: int,
    seed: int,
    hold_s: float,
    contact: ContactModel | str | None = None,
) -> str:
    """Cache key: object content hash, body, synthesiser version, contact model, parameters."""
    params = {
        "contact": dataclasses.asdict(contact_model(contact)),
        "object": obj.content_hash,
        "body": _body_key(body),
        "version": SYNTHESIZER_VERSION,
        "n_keep": int(n_keep),
        "n_directions": int(n_directions),
        "seed": int(seed),
        "hold_s": float(hold_s),
    }
    return hashlib.sha256(json.dumps(params, sort_keys=True).encode()).hexdigest()[:24]


def load_grasps(
    obj: ObjectAsset | str,
    *,
    n_keep: int = 4,
    n_directions: int = 12,
    seed: int = 0,
    body: BodySpec | None = None,
    hold_s: float = GRASP_HOLD_S,
    cache: bool = True,
    cache_dir: os.PathLike | str | None = None,
    contact: ContactModel | str | None = None,
) -> list[GraspReference]:
    """Grasp references of an object, synthesised on the first call and cached.

    The cache file is ``<cache_dir>/<object name>-<key>.npz`` with the key from
    :func:`cache_key` (object content hash, body, :data:`SYNTHESIZER_VERSION` and the
    parameters), written atomically. ``cache_dir`` defaults to ``cache_dir("grasps")``
    (:func:`hoi_envs.util.io.cache_dir`).

    Args:
        obj: The object, or its library name.
        n_keep: See :func:`synthesize_grasps`.
        n_directions: See :func:`synthesize_grasps`.
        seed: See :func:`synthesize_grasps`.
        body: See :func:`synthesize_grasps`.
        hold_s: See :func:`synthesize_grasps`.
        cache: Read and write the cache (``False``: always simulate, write nothing).
        cache_dir: Cache directory.
        contact: Contact model of the simulation (default
            :data:`~smplx_assets.contact.DEFAULT_CONTACT_MODEL`).

    Raises:
        GraspSynthesisError: No candidate held the object (failures are not cached).
        ValueError: A cache file exists but is malformed (the message names it).
    """
    check_arguments(n_keep, n_directions, hold_s)
    asset = resolve_object(obj)
    body = body or neutral_body()
    kwargs = {"n_keep": n_keep, "n_directions": n_directions, "seed": seed, "body": body,
              "contact": contact}  # fmt: skip
    if not cache:
        return synthesize_grasps(asset, hold_s=hold_s, **kwargs)
    root = Path(cache_dir) if cache_dir is not None else io_cache_dir("grasps")
    key = cache_key(asset, body, n_keep, n_directions, seed, hold_s, contact)
    path = root / f"{asset.name}-{key}.npz"
    if path.exists():
        return load_references(path)
    refs = synthesize_grasps(asset, hold_s=hold_s, **kwargs)
    save_references(path, refs)
    return refs
