"""Named object sets: the fixed held-out split and the training objects of grasp skills.

Learned grasping is only worth something on objects it never saw, so one split of the
library is fixed here and kept out of every training set the toolkit builds (the hand
prior's grasp clips, the hand-object policy's objects): :data:`HELD_OUT_OBJECTS`, the last
20 ``random_NNN`` meshes. Evaluations report it separately.

An :class:`ObjectSpec` is a library name and a scale (None: the library's default scale), so
the procedural primitives can appear at several sizes. :func:`training_objects` lists the
default training set: the primitives at :data:`PRIMITIVE_SCALES`, the named pybullet meshes
and the first ``n_random`` random meshes (never one of the held-out split).
"""

from __future__ import annotations

import re
from dataclasses import dataclass
from typing import Final

__all__ = [
    "DEFAULT_N_RANDOM_TRAIN",
    "HELD_OUT_OBJECTS",
    "PRIMITIVE_SCALES",
    "ObjectSpec",
    "held_out_objects",
    "parse_object_spec",
    "training_objects",
]

HELD_OUT_OBJECTS: Final[tuple[str, ...]] = tuple(f"random_{i:03d}" for i in range(980, 1000))
"""The held-out split: ``random_980`` ... ``random_999``. No training, tuning or checkpoint
selection of the toolkit uses them."""

PRIMITIVE_SCALES: Final[tuple[float, ...]] = (0.8, 1.0, 1.25)
"""Scales of the procedural primitives in the training set (box 8x6x5 cm at 1.0: 6.4-10 cm
at these), spanning the sizes of the household meshes."""

DEFAULT_N_RANDOM_TRAIN: Final[int] = 180
"""Random meshes (``random_000`` ...) in the default training set: with the primitives at
three scales and the named meshes, 200 objects."""

_RANDOM: Final[re.Pattern] = re.compile(r"random_(\d{3})")


@dataclass(frozen=True, order=True)
class ObjectSpec:
    """A library object at a scale.

    Attributes:
        name: Library name (``"box"``, ``"random_012"``).
        scale: Multiplier on the object's units, or None for the library's default.
    """

    name: str
    scale: float | None = None

    @property
    def label(self) -> str:
        """``name`` or ``name@scale`` (the form :func:`parse_object_spec` reads)."""
        return self.name if self.scale is None else f"{self.name}@{self.scale:g}"

    @property
    def held_out(self) -> bool:
        """Whether the object belongs to :data:`HELD_OUT_OBJECTS`."""
        return self.name in HELD_OUT_OBJECTS


def parse_object_spec(text: str) -> ObjectSpec:
    """``"box"`` or ``"box@1.25"`` as an :class:`ObjectSpec`.

    Raises:
        ValueError: The scale is not a finite number > 0 (names the text).
    """
    name, sep, scale = text.partition("@")
    if not sep:
        return ObjectSpec(name)
    try:
        value = float(scale)
    except ValueError:
        value = float("nan")
    if not (value > 0 and value < float("inf")):
        raise ValueError(f"object spec {text!r}: the scale after '@' must be a number > 0")
    return ObjectSpec(name, value)


def held_out_objects() -> list[ObjectSpec]:
    """The held-out split as object specs (default scales)."""
    return [ObjectSpec(n) for n in HELD_OUT_OBJECTS]


def training_objects(names: list[str], n_random: int = DEFAULT_N_RANDOM_TRAIN) -> list[ObjectSpec]:
    """The default training objects among the library's ``names``.

    Args:
        names: The library's object names (:func:`smplx_assets.objects.library.list_objects`).
        n_random: How many random meshes, from ``random_000`` up, skipping the held-out ones.

    Returns:
        Primitives first (each at every scale of :data:`PRIMITIVE_SCALES`; names without a
        ``random_`` prefix that the caller marks as primitives are those in ``names`` before
        the random meshes), then named meshes, then random meshes.

    Raises:
        ValueError: ``n_random`` is negative or more than the non-held-out random meshes.
    """
    from smplx_assets.objects.sources import PRIMITIVES

    random = [n for n in names if _RANDOM.fullmatch(n) and n not in HELD_OUT_OBJECTS]
    if not (isinstance(n_random, int) and 0 <= n_random <= len(random)):
        raise ValueError(
            f"number of random training objects must be an integer in [0, {len(random)}], "
            f"got {n_random!r}"
        )
    out = [ObjectSpec(n, s) for n in names if n in PRIMITIVES for s in PRIMITIVE_SCALES]
    out += [ObjectSpec(n) for n in names if n not in PRIMITIVES and not _RANDOM.fullmatch(n)]
    return out + [ObjectSpec(n) for n in random[:n_random]]
