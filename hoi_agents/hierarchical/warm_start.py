"""Warm starts: a new HOI policy initialised from a trained one whose actions it extends.

A run with ``init_from`` (:class:`~hoi_agents.training.hoi_config.HOIRunConfig`) copies the
weights, the constant log sigma and the observation normaliser of an earlier HOI policy
into its fresh PPO model. The observation space must be the same; the action space may
grow at its end (e.g. more residual joints appended, or ``finger_blend``): the action
head's rows of the extra actions start at zero (mean action 0) and their log sigma at the
new run's ``log_std_init``, every other parameter is copied exactly. The optimiser state
starts fresh (a new run, new learning-rate schedule). Where the residual joints' actions
change meaning (``policy.residual_mode`` of the source and of the run differ), their rows
start at zero too: with ``"hold"`` a zero mean action holds the pose, while the source's
outputs, learned as offsets from the prior's action, would move the held targets every
decision (:func:`residual_rows`).
"""

from __future__ import annotations

import copy
from pathlib import Path

import torch as th
from stable_baselines3 import PPO
from stable_baselines3.common.vec_env import VecEnv, VecNormalize

from hoi_agents.hierarchical.hoi_model import load_hoi_model

#: Parameters whose first dimension is the action size (grown at its end).
ACTION_ROWS = ("action_net.weight", "action_net.bias", "log_std")


def copy_policy_weights(source: PPO, target: PPO) -> list[str]:
    """Copy ``source``'s policy parameters into ``target`` (module docstring).

    Returns:
        The names of the parameters that were extended (action rows added).

    Raises:
        ValueError: The observation spaces differ, ``target`` has fewer actions, or a
            parameter's shape differs other than in the action rows.
    """
    s_obs, t_obs = source.observation_space.shape, target.observation_space.shape
    if s_obs != t_obs:
        raise ValueError(f"init_from: observation shape {s_obs} differs from the run's {t_obs}")
    n_old, n_new = source.action_space.shape[0], target.action_space.shape[0]
    if n_new < n_old:
        raise ValueError(f"init_from: the source policy has {n_old} actions, the run only "
                         f"{n_new} (actions may only be appended)")  # fmt: skip
    src = source.policy.state_dict()
    dst = target.policy.state_dict()
    if set(src) != set(dst):
        raise ValueError(f"init_from: parameter names differ: {sorted(set(src) ^ set(dst))}")
    extended = []
    with th.no_grad():
        for name, value in src.items():
            out = dst[name]
            if value.shape == out.shape:
                out.copy_(value)
            elif name in ACTION_ROWS and value.shape[1:] == out.shape[1:]:
                if name != "log_std":
                    out.zero_()
                out[:n_old] = value
                extended.append(name)
            else:
                raise ValueError(f"init_from: parameter {name} has shape {tuple(value.shape)}, "
                                 f"the run's {tuple(out.shape)}")  # fmt: skip
    return extended  # state_dict() tensors share the parameters' storage: copied in place


def _tail(policy: dict) -> int:
    """Actions after the residuals: the finger blend and the wrist twist (if on)."""
    return int(bool(policy.get("finger_blend", False))) + 6 * int(
        bool(policy.get("wrist_control", False))
    )


def residual_rows(run_config: dict) -> slice:
    """The residual joints' rows of a latent HOI policy's action (``run_config``: config dict).

    The latent action is ``(z_b, z_h, residuals, blend, twist)``: three hinges per residual
    joint (none with ``residual_actions: false``), then the finger blend and the six
    wrist-twist values (each if on).
    """
    policy = run_config.get("policy", {})
    n_res = 3 * len(policy.get("residual_joints", ()))
    if not policy.get("residual_actions", True):
        n_res = 0
    if not n_res:
        return slice(0, 0)
    tail = _tail(policy)
    return slice(-tail - n_res, -tail if tail else None)


def blend_row(run_config: dict, n_actions: int) -> int | None:
    """Row of the finger blend in a latent HOI policy's action (None without ``finger_blend``).

    It follows the residuals, before the six wrist-twist values (if on).
    """
    policy = run_config.get("policy", {})
    if not policy.get("finger_blend", False):
        return None
    return n_actions - 1 - 6 * int(bool(policy.get("wrist_control", False)))


def held_rows(run_config: dict, n_actions: int) -> list[int]:
    """Rows of the actions that step held PD targets (``residual_mode: hold``), else none.

    The residual hinges' steps and the wrist twist: their exploration noise accumulates, as a
    random walk of the targets, over an episode.
    """
    policy = run_config.get("policy", {})
    if policy.get("residual_mode", "prior") != "hold":
        return []
    rows = list(range(n_actions))[residual_rows(run_config)]
    if policy.get("wrist_control", False):
        rows += list(range(n_actions - 6, n_actions))
    return rows


def zero_action_rows(model: PPO, rows: slice | list[int]) -> None:
    """Set the action head's ``rows`` (weights and bias) to zero: mean action 0 there."""
    net = model.policy.action_net
    with th.no_grad():
        net.weight[rows] = 0.0
        net.bias[rows] = 0.0


def warm_start(target: PPO, source_path: str | Path, venv: VecEnv) -> list[str]:
    """Initialise ``target`` (and ``venv``'s normaliser) from the HOI policy at ``source_path``.

    Args:
        target: The fresh model of the new run.
        source_path: HOI checkpoint zip, run folder (newest checkpoint) or shipped folder.
        venv: The new run's env; a ``VecNormalize`` gets the source's statistics.

    Returns:
        The names of the extended parameters.

    Raises:
        ValueError: ``source_path`` does not exist or its policy does not fit (above).
    """
    path = Path(source_path)
    if not path.exists():
        raise ValueError(f"init_from: {path} does not exist (a HOI checkpoint or run folder)")
    source = load_hoi_model(path)
    extended = copy_policy_weights(source, target)
    src_cfg = getattr(source, "run_config", None) or {}
    dst_cfg = getattr(target, "run_config", None) or {}
    mode = [c.get("policy", {}).get("residual_mode", "prior") for c in (src_cfg, dst_cfg)]
    if mode[0] != mode[1]:
        zero_action_rows(target, residual_rows(dst_cfg))
        extended.append("action_net (residual rows zeroed: residual_mode changed)")
    rms = getattr(source, "obs_rms", None)
    if isinstance(venv, VecNormalize) and rms is not None:
        venv.obs_rms = copy.deepcopy(rms)
        target.obs_rms = venv.obs_rms
    return extended
