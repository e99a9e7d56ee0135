"""Ablation variants of the skill priors and the hand-object policy: named preset overrides.

One file per kind (:data:`ABLATION_KINDS`), ``presets/ablations/<kind>.yaml``, holds a
``variants`` list; each entry has

* ``name``: lower-case identifier (``no_sigma_fix``), also the suffix of the run name;
* ``description``: one line saying what differs from the preset;
* ``overrides``: a mapping in the nested form :meth:`RunConfig.replace` (or
  :class:`~hoi_agents.training.hoi_config.HOIRunConfig`'s) takes
  (``{"ppo": {"log_std_init": -2.0}}``).

A variant's config is the preset with its overrides merged in: a mapping merges key by key
into the preset's mapping (``env: {kwargs: {pd_reference: limits_centre}}`` keeps the
preset's other env kwargs), any other value replaces the preset's. ``name`` and
``total_steps`` are the runner's (one budget for every variant), and ``kind`` is the file's,
so overrides may not set them. The folder is below the preset folder but is not a preset:
:func:`~hoi_agents.training.config_files.preset_names` lists ``presets/*.yaml`` only.
"""

from __future__ import annotations

import re
from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import yaml

from hoi_agents.training.config import KINDS, RunConfig, config_to_dict
from hoi_agents.training.config_files import PRESET_DIR, config_from_dict
from hoi_agents.training.hoi_config import HOI_KIND, HOIRunConfig

ABLATION_DIR = PRESET_DIR / "ablations"
"""Folder of the variant files, ``<kind>.yaml``."""
ABLATION_KINDS = (*KINDS, HOI_KIND)
"""Kinds with ablation variants: the skill priors and the hand-object policy."""
RESERVED_KEYS = ("name", "kind", "total_steps")
"""Top-level config keys a variant may not override (the runner and the file set them)."""
_NAME_RE = re.compile(r"^[a-z][a-z0-9_]*$")
_ENTRY_KEYS = ("name", "description", "overrides")


@dataclass(frozen=True)
class Variant:
    """One ablation variant: a name, a one-line description and its preset overrides."""

    name: str
    """Lower-case identifier, the suffix of the variant's run name."""
    description: str
    """What differs from the preset, in one line."""
    overrides: dict[str, Any]
    """Nested config overrides (:meth:`RunConfig.replace` form), merged into the preset."""
    source: str
    """The file the variant was read from (for messages)."""

    @property
    def where(self) -> str:
        """``"<file>: variant '<name>'"``, the prefix of every error about this variant."""
        return f"{self.source}: variant {self.name!r}"


def variants_path(kind: str) -> Path:
    """The variant file of a kind.

    Raises:
        ValueError: ``kind`` is not one of :data:`ABLATION_KINDS`.
    """
    if kind not in ABLATION_KINDS:
        raise ValueError(f"ablations exist for the kinds {', '.join(ABLATION_KINDS)}, not {kind!r}")
    return ABLATION_DIR / f"{kind}.yaml"


def default_config(kind: str) -> RunConfig | HOIRunConfig:
    """The config of ``kind`` with every field at its default (the paper's values)."""
    return HOIRunConfig() if kind == HOI_KIND else RunConfig(kind=kind)


def merge_overrides(base: dict[str, Any], overrides: dict[str, Any]) -> dict[str, Any]:
    """``base`` with ``overrides`` merged in: mappings key by key (recursively), else replaced.

    Neither argument is modified.
    """
    merged = dict(base)
    for key, value in overrides.items():
        if isinstance(value, dict) and isinstance(merged.get(key), dict):
            merged[key] = merge_overrides(merged[key], value)
        else:
            merged[key] = value
    return merged


def variant_config(
    base: RunConfig | HOIRunConfig, variant: Variant, total_steps: int
) -> RunConfig | HOIRunConfig:
    """The config of ``variant`` on ``base``: name ``<base.name>_<variant>``, ``total_steps``.

    Raises:
        ValueError: An override is unknown or invalid; the message names the variant's file,
            the variant and the key.
    """
    data = merge_overrides(config_to_dict(base), variant.overrides)
    data.update(name=f"{base.name}_{variant.name}", total_steps=total_steps)
    return config_from_dict(data, source=variant.where)


def _entry(raw: Any, index: int, source: str, kind: str) -> Variant:
    where = f"{source}: variants[{index}]"
    if not isinstance(raw, dict):
        raise ValueError(f"{where} must be a mapping with {', '.join(_ENTRY_KEYS)}, got {raw!r}")
    if sorted(raw) != sorted(_ENTRY_KEYS):
        keys = ", ".join(map(str, raw))
        raise ValueError(f"{where} has keys {keys}; expected exactly {', '.join(_ENTRY_KEYS)}")
    name, description, overrides = raw["name"], raw["description"], raw["overrides"]
    if not isinstance(name, str) or not _NAME_RE.match(name):
        raise ValueError(f"{where}: name {name!r} must be a lower-case identifier (a-z, 0-9, _)")
    if not isinstance(description, str) or not description.strip() or "\n" in description:
        raise ValueError(f"{where} ({name}): description must be one non-empty line")
    if overrides is None:
        overrides = {}
    if not isinstance(overrides, dict):
        raise ValueError(f"{where} ({name}): overrides must be a mapping, got {overrides!r}")
    reserved = [k for k in RESERVED_KEYS if k in overrides]
    if reserved:
        raise ValueError(
            f"{source}: variant {name!r} overrides {', '.join(reserved)}; the runner sets "
            f"{', '.join(RESERVED_KEYS)}"
        )
    variant = Variant(name, description.strip(), overrides, source)
    # Every override must be valid against the config before any training starts.
    variant_config(default_config(kind), variant, total_steps=1)
    return variant


def load_variants(kind: str, path: str | Path | None = None) -> list[Variant]:
    """The variants of ``kind`` in file order, each validated against the config.

    Args:
        kind: ``"hand"``, ``"body"`` or ``"hoi"``.
        path: Variant file (default :func:`variants_path` of ``kind``).

    Raises:
        ValueError: Unknown kind, a malformed file or entry, a duplicate name, a reserved
            key, or an unknown/invalid override (named with the file and the variant).
    """
    path = variants_path(kind) if path is None else Path(path)
    source = str(path)
    if not path.is_file():
        raise ValueError(f"no ablation variants for {kind!r}: {source} does not exist")
    with open(path, encoding="utf-8") as fh:
        data = yaml.safe_load(fh)
    if not isinstance(data, dict) or sorted(data) != ["variants"]:
        raise ValueError(f"{source}: the top level must be a mapping with one key, 'variants'")
    entries = data["variants"]
    if not isinstance(entries, list) or not entries:
        raise ValueError(f"{source}: 'variants' must be a non-empty list")
    variants = [_entry(raw, i, source, kind) for i, raw in enumerate(entries)]
    names = [v.name for v in variants]
    dupes = sorted({n for n in names if names.count(n) > 1})
    if dupes:
        raise ValueError(f"{source}: duplicate variant names {', '.join(dupes)}")
    return variants


def select_variants(variants: Sequence[Variant], names: Sequence[str] | None) -> list[Variant]:
    """The variants named (in the given order), or all of them for ``None``.

    Raises:
        ValueError: A name is not a variant (the valid names are listed).
    """
    if names is None:
        return list(variants)
    by_name = {v.name: v for v in variants}
    unknown = [n for n in names if n not in by_name]
    if unknown:
        source = variants[0].source if variants else "?"
        raise ValueError(
            f"unknown variant {', '.join(map(repr, unknown))} (in {source}); "
            f"variants: {', '.join(by_name)}"
        )
    return [by_name[n] for n in dict.fromkeys(names)]
