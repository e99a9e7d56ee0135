"""The keyword arguments a Gymnasium env id takes, to check a config's ``env.kwargs``.

``env.kwargs`` go to ``gymnasium.make(env.id, **kwargs)``: ``make``'s own keywords, the rest
to the env's constructor. Checking them against the constructor's signature when the config
is loaded turns a misspelt key into an error that names it, before a run folder exists,
instead of a ``TypeError`` from inside the vectorised env.
"""

from __future__ import annotations

import importlib
import inspect
from collections.abc import Mapping
from typing import Any

import gymnasium as gym
from gymnasium.envs.registration import load_env_creator

MAKE_KWARGS = ("max_episode_steps", "disable_env_checker")
"""Keywords ``gymnasium.make`` takes itself (not passed to the constructor)."""


def env_kwarg_names(env_id: str) -> tuple[str, ...] | None:
    """The keyword arguments ``gymnasium.make(env_id, ...)`` accepts.

    Args:
        env_id: A registered id, or ``module:Id`` (the module is imported to register it).

    Returns:
        The constructor's keyword parameters, then :data:`MAKE_KWARGS`; None when any name
        is accepted (the constructor takes ``**kwargs``) or the id is not resolved here
        (its module does not import or registers no such id: ``gymnasium.make`` says why).
    """
    module, _, name = env_id.rpartition(":")
    try:
        if module:
            importlib.import_module(module)
        spec = gym.registry.get(name)
        if spec is None:
            return None
        entry = spec.entry_point
        creator = load_env_creator(entry) if isinstance(entry, str) else entry
        params = inspect.signature(creator).parameters.values()
    except (ImportError, AttributeError, TypeError, ValueError):
        return None
    if any(p.kind is inspect.Parameter.VAR_KEYWORD for p in params):
        return None
    keyword = (inspect.Parameter.POSITIONAL_OR_KEYWORD, inspect.Parameter.KEYWORD_ONLY)
    names = [p.name for p in params if p.kind in keyword]
    return (*names, *(k for k in MAKE_KWARGS if k not in names))


def check_env_kwargs(env_id: str, kwargs: Mapping[str, Any], source: str) -> None:
    """Raise if ``kwargs`` has a key ``gymnasium.make(env_id, ...)`` does not take.

    Args:
        env_id: The config's ``env.id``.
        kwargs: The config's ``env.kwargs``.
        source: The config file, for the message.

    Raises:
        ValueError: An unknown key: the file, the key and the valid keys.
    """
    names = env_kwarg_names(env_id)
    if names is None:
        return
    unknown = [key for key in kwargs if key not in names]
    if unknown:
        raise ValueError(
            f"{source}: unknown key 'env.kwargs.{unknown[0]}' for {env_id}; valid keys of "
            f"env.kwargs: {', '.join(names)}"
        )
