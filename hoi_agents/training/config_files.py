"""Config files of every kind: presets, YAML in, YAML out.

:func:`load_config` reads a preset name or a YAML path and builds the config of the kind the
file names: :class:`~hoi_agents.training.hoi_config.HOIRunConfig` for ``kind: hoi``, else a
skill prior's :class:`~hoi_agents.training.config.RunConfig`. Every error is a ``ValueError``
that names the file and the line, key or value at fault: a YAML syntax error, an empty file,
an unknown key (``env.kwargs`` included), a value of the wrong type or out of range.
"""

from __future__ import annotations

from pathlib import Path
from typing import Any, TypeAlias

import yaml

from hoi_agents.training.config import RunConfig, config_to_dict, from_mapping
from hoi_agents.training.env_kwargs import check_env_kwargs
from hoi_agents.training.hoi_config import HOI_KIND, HOIRunConfig

PRESET_DIR = Path(__file__).with_name("presets")
PRESET_LEVELS = ("smoke", "cpu", "paper")
"""Preset levels: ``--config cpu`` for kind ``hand`` names the preset ``hand_cpu``."""

AnyRunConfig: TypeAlias = RunConfig | HOIRunConfig
"""The config of a skill prior's run or of a hand-object policy's run."""


def preset_names() -> list[str]:
    """Names of the shipped presets (``hand_smoke``, ``body_cpu``, …)."""
    return sorted(p.stem for p in PRESET_DIR.glob("*.yaml"))


def config_from_dict(data: dict[str, Any], source: str = "<dict>") -> AnyRunConfig:
    """Build a validated config from a (YAML) mapping; missing keys take defaults.

    ``kind: hoi`` builds an :class:`HOIRunConfig`, any other kind a :class:`RunConfig`.
    """
    if not isinstance(data, dict):
        raise ValueError(f"{source}: top level must be a mapping, got {type(data).__name__}")
    if data.get("kind") == HOI_KIND:
        return from_mapping(HOIRunConfig, data, "", source)
    return from_mapping(RunConfig, data, "", source)


def read_config_file(path: str | Path) -> dict[str, Any]:
    """The mapping a config file holds.

    Raises:
        ValueError: A YAML syntax error (with its line and column), an empty file, or a top
            level that is no mapping of config keys.
    """
    try:
        data = yaml.safe_load(Path(path).read_text(encoding="utf-8"))
    except yaml.YAMLError as exc:
        mark = getattr(exc, "problem_mark", None)
        where = f" at line {mark.line + 1}, column {mark.column + 1}" if mark else ""
        problem = getattr(exc, "problem", None) or str(exc)
        raise ValueError(f"{path}: YAML syntax error{where}: {problem}") from exc
    if data is None or data == {}:
        raise ValueError(
            f"{path}: the config file is empty; it must be a mapping of config keys (name, "
            f"kind, env, ppo, ...), e.g. a copy of a preset in {PRESET_DIR}"
        )
    if not isinstance(data, dict):
        raise ValueError(
            f"{path}: top level must be a mapping of config keys (name, kind, env, ppo, ...), "
            f"got {type(data).__name__} {data!r:.60}"
        )
    return data


def load_config(path_or_preset: str | Path) -> AnyRunConfig:
    """Load a YAML file or a preset name (``hand_smoke``, ``body_paper``, ``hoi_cpu``, …).

    Raises:
        ValueError: Unknown preset/file, bad YAML, an empty file, an unknown key (named with
            the file; ``env.kwargs`` are checked against the env's constructor), or a bad
            value.
    """
    path = Path(path_or_preset)
    if not path.is_file():
        preset = PRESET_DIR / f"{path_or_preset}.yaml"
        if not preset.is_file():
            raise ValueError(
                f"config {str(path_or_preset)!r} is neither a file nor a preset; "
                f"presets: {', '.join(preset_names())}"
            )
        path = preset
    cfg = config_from_dict(read_config_file(path), source=str(path))
    check_env_kwargs(cfg.env.id, cfg.env.kwargs, str(path))
    return cfg


def load_kind_config(kind: str, config: str | Path) -> AnyRunConfig:
    """The config a ``--config`` value names for ``kind``.

    ``config`` is a preset level (``cpu`` -> ``<kind>_cpu``), a preset name or a YAML path.

    Raises:
        ValueError: Unknown preset/file or bad content (from :func:`load_config`), or a
            config of another kind.
    """
    name = f"{kind}_{config}" if str(config) in PRESET_LEVELS else config
    cfg = load_config(name)
    if cfg.kind != kind:
        raise ValueError(f"config {str(name)!r} is for kind {cfg.kind!r}, not {kind!r}")
    return cfg


def dump_config(cfg: AnyRunConfig, path: str | Path) -> None:
    """Write ``cfg`` as YAML (round-trips through :func:`load_config`)."""
    with open(path, "w", encoding="utf-8") as fh:
        yaml.safe_dump(config_to_dict(cfg), fh, sort_keys=False)
