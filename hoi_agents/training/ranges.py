"""Ranges of numeric config settings, checked when a config is built.

A value outside its range (NaN lies in none) fails with the dotted key, the value and the
range, so that a negative or NaN learning rate stops the run at config load, before a run
folder exists, instead of inside torch.
"""

from __future__ import annotations

import math
from collections.abc import Iterable, Mapping
from dataclasses import dataclass


def _end(x: float) -> str:
    return f"{x:g}"


@dataclass(frozen=True)
class Range:
    """The numbers a setting may take, from ``low`` to ``high``; NaN is never in it."""

    low: float = -math.inf
    """Lower end."""
    high: float = math.inf
    """Upper end."""
    low_open: bool = True
    """Whether ``low`` itself is excluded."""
    high_open: bool = True
    """Whether ``high`` itself is excluded."""

    def __contains__(self, value: object) -> bool:
        if isinstance(value, bool) or not isinstance(value, int | float):
            return False
        x = float(value)
        if math.isnan(x):
            return False
        above = x > self.low if self.low_open else x >= self.low
        below = x < self.high if self.high_open else x <= self.high
        return above and below

    def __str__(self) -> str:
        left, right = "(" if self.low_open else "[", ")" if self.high_open else "]"
        return f"{left}{_end(self.low)}, {_end(self.high)}{right}"


FINITE = Range()
"""Any finite number."""
POSITIVE = Range(0.0)
"""A finite number above 0 (learning rates, clips, norms)."""
NON_NEGATIVE = Range(0.0, low_open=False)
"""A finite number of at least 0 (loss weights)."""
UNIT = Range(0.0, 1.0, low_open=False, high_open=False)
"""A share or probability, 0 to 1."""


def check_ranges(
    group: str, config: object, ranges: Mapping[str, Range], optional: Iterable[str] = ()
) -> None:
    """Check the fields of ``config`` against ``ranges``.

    Args:
        group: Dotted prefix of the fields in the file (``"ppo"``), for the message.
        config: The config dataclass.
        ranges: Field name -> its range.
        optional: Fields that may also be ``None`` (off).

    Raises:
        ValueError: A field outside its range: the key, the value and the range.
    """
    allowed = set(optional)
    for name, valid in ranges.items():
        value = getattr(config, name)
        if value is None and name in allowed:
            continue
        if value not in valid:
            off = " or null (off)" if name in allowed else ""
            raise ValueError(f"{group}.{name} must be a number in {valid}{off}, got {value!r}")
