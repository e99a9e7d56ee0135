"""The hold checks over many objects: which objects, their references, one report.

:func:`library_objects` picks the library objects the hold benchmark runs on (the
procedural primitives and named meshes, then the first ``n_random`` ``random_NNN``).
:func:`hold_objects` synthesises (or reads from the cache) each object's references for a
contact model (:func:`~hoi_envs.grasp.cache.load_grasps`) and runs the checks of
:mod:`hoi_envs.grasp.hold` on them; an object without references is kept, with the reason.
:func:`hold_report` is the JSON-ready summary of ``python -m hoi_envs.grasp hold`` and
``benchmarks/grasp_hold.py``.
"""

from __future__ import annotations

import re
from collections.abc import Callable, Sequence
from dataclasses import dataclass
from typing import Final

from hoi_envs.grasp.cache import load_grasps
from hoi_envs.grasp.hold import HoldProtocol, HoldResult, hold_checks, summarize
from hoi_envs.grasp.synthesis import GraspSynthesisError
from smplx_assets.contact import ContactModel, contact_model
from smplx_assets.humanoid.body import BodySpec
from smplx_assets.objects.library import ObjectAsset, list_objects, load_object
from smplx_assets.objects.mesh import ObjectError

__all__ = ["DEFAULT_N_RANDOM", "ObjectHold", "hold_objects", "hold_report", "library_objects"]

DEFAULT_N_RANDOM: Final[int] = 30
"""Random library meshes (``random_NNN``) in the hold benchmark by default."""

_RANDOM: Final[re.Pattern] = re.compile(r"random_\d{3}")


def library_objects(n_random: int = DEFAULT_N_RANDOM) -> list[str]:
    """Primitives and named library meshes, then the first ``n_random`` random meshes.

    Raises:
        ValueError: ``n_random`` is negative or more than the library has (names the count).
    """
    names = list_objects()
    random = [n for n in names if _RANDOM.fullmatch(n)]
    if not (isinstance(n_random, int) and 0 <= n_random <= len(random)):
        raise ValueError(
            f"number of random objects must be an integer in [0, {len(random)}], got {n_random!r}"
        )
    return [n for n in names if not _RANDOM.fullmatch(n)] + random[:n_random]


@dataclass(frozen=True)
class ObjectHold:
    """The hold checks of one object's references.

    Attributes:
        object_name: The object.
        results: One per reference (none when the object has no reference).
        error: Why the object has no reference (synthesis or loading failed), else None.
    """

    object_name: str
    results: tuple[HoldResult, ...]
    error: str | None = None


def hold_objects(
    objects: Sequence[str | ObjectAsset],
    contact: ContactModel | str | None = None,
    body: BodySpec | None = None,
    protocol: HoldProtocol | None = None,
    progress: Callable[[ObjectHold], None] | None = None,
) -> list[ObjectHold]:
    """The checks of every object's synthesised references for ``contact``, in order.

    An object whose references cannot be synthesised, or a library name that does not load,
    gives an :class:`ObjectHold` without results and with the error. ``progress`` is called
    with each object's outcome.

    Raises:
        ContactModelError: An unknown contact model name.
    """
    model = contact_model(contact)
    out = []
    for obj in objects:
        name = obj if isinstance(obj, str) else obj.name
        try:
            asset = load_object(obj) if isinstance(obj, str) else obj
            refs = load_grasps(asset, body=body, contact=model)
        except (GraspSynthesisError, ObjectError) as e:
            held = ObjectHold(name, (), f"{type(e).__name__}: {e}")
        else:
            held = ObjectHold(name, tuple(hold_checks(asset, refs, model, body, protocol)))
        out.append(held)
        if progress is not None:
            progress(held)
    return out


def hold_report(objects: Sequence[ObjectHold], contact: ContactModel | str | None = None) -> dict:
    """JSON-ready report of :func:`hold_objects`' outcome for one contact model.

    :func:`~hoi_envs.grasp.hold.summarize` over all references of all objects, and per object
    its reference count and error. Keys: ``contact``, ``n_objects``,
    ``objects_without_references`` (names), the keys of ``summarize`` (``n_references``,
    ``static_share``, ``carry_share``, ``shake_share``, ``median_penetration_mm``, ``rows``)
    and ``objects``.
    """
    summary = summarize([r for o in objects for r in o.results])
    return {
        "contact": contact_model(contact).name,
        "n_objects": len(objects),
        "objects_without_references": [o.object_name for o in objects if not o.results],
        **summary,
        "objects": [
            {"object": o.object_name, "n_references": len(o.results), "error": o.error}
            for o in objects
        ],
    }
