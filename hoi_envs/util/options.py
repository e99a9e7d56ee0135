"""Dataclass options of envs and trainers given as ``None``, an instance or a mapping of fields."""

from __future__ import annotations

import dataclasses
from collections.abc import Mapping
from typing import Any, TypeVar

__all__ = ["dataclass_option"]

_Options = TypeVar("_Options")


def dataclass_option(cls: type[_Options], value: Any, option: str) -> _Options:
    """The dataclass ``cls`` from ``None`` (its defaults), an instance or a mapping of fields.

    A mapping (e.g. from a YAML preset) overrides the named fields of the defaults.

    Args:
        cls: A dataclass type.
        value: ``None``, an instance of ``cls`` (returned as it is) or a mapping of fields.
        option: The option's name in error messages (e.g. ``"reward_config"``).

    Raises:
        ValueError: Unknown field names (the valid ones are listed) or another type.
    """
    if value is None:
        return cls()
    if isinstance(value, cls):
        return value
    if isinstance(value, Mapping):
        names = [f.name for f in dataclasses.fields(cls)]  # type: ignore[arg-type]
        unknown = sorted(set(value) - set(names))
        if unknown:
            raise ValueError(f"unknown {option} field(s) {unknown}; valid: {names}")
        return cls(**value)
    raise ValueError(f"{option} must be None, an instance of {cls.__name__} or a mapping of its "
                     f"fields, got {type(value).__name__}")  # fmt: skip
