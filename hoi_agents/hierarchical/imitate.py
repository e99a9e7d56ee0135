"""Behaviour cloning of the scripted grasp: a starting point for the high-level policy.

With ``imitate_episodes > 0`` (:class:`~hoi_agents.training.hoi_config.HOIRunConfig`, ours,
not the paper's) a fresh run first rolls out :class:`~hoi_agents.hierarchical.scripted.
ScriptedGrasp` in the run's own env settings (objects cycled, the run's seed), then fits:

* the observation normaliser to the teacher's observations (when the run normalises them);
* the policy's mean action to the teacher's actions (mean squared error, the action
  space's bounds applied to the targets);
* the value net to the teacher episodes' discounted returns of the run's reward (so that
  PPO's first advantages do not come from an untrained critic and undo the clone).

With ``imitate_dagger_episodes > 0`` one DAgger round follows: the fitted policy acts for
that many episodes while the teacher labels every state it visits, and the fit is repeated on
both sets of transitions.

The teacher reads the grasp reference's world pose from the simulation; the policy sees it
only through its goal observations, and the teacher's phase (approach or align) is not in the
observation, so the clone is an average of the teacher where the phases overlap. PPO then
trains on from there. It exists because on the cpu budget the policy never found the
reach from the plain standing start by exploration (stage-1 grasp 0 from the standing start
after every leg), while the teacher reaches it in some episodes.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass
from typing import Any, Final

import numpy as np
import torch as th
from stable_baselines3 import PPO
from stable_baselines3.common.vec_env import VecEnv, VecNormalize

from hoi_agents.hierarchical.scripted_target import scripted_teacher

BC_BATCH_SIZE: Final[int] = 256
"""Minibatch size of the clone's fit (ours)."""
BC_LEARNING_RATE: Final[float] = 1e-3
"""Adam learning rate of the clone's fit (ours: a supervised fit, no PPO ratio to keep)."""


@dataclass
class Demonstrations:
    """Teacher transitions: raw observations, actions and discounted returns."""

    obs: np.ndarray
    actions: np.ndarray
    returns: np.ndarray
    episodes: int
    grasp_reached: int
    grasp_success: int


def discounted_returns(rewards: np.ndarray, gamma: float) -> np.ndarray:
    """``G_t = r_t + gamma G_{t+1}`` of one episode (no bootstrap after its last step)."""
    out = np.zeros(len(rewards), dtype=np.float64)
    g = 0.0
    for t in range(len(rewards) - 1, -1, -1):
        g = float(rewards[t]) + gamma * g
        out[t] = g
    return out


Actor = Callable[[np.ndarray], np.ndarray]
"""Raw observation -> action."""


def collect_scripted(cfg: Any, episodes: int, seed: int,
                     actor: Actor | None = None) -> Demonstrations:  # fmt: skip
    """Roll out the scripted grasp for ``episodes`` episodes in the run's env settings.

    Objects are cycled as over the run's envs; episode ``k`` resets with ``seed + k`` at the
    stage the run starts in (1 with ``stages.two_stage``, else 2). With an ``actor``
    (raw observation -> action) the actor's actions are stepped and the teacher, called on
    every state as if it acted, only labels them (DAgger); the returns are then the actor's.
    """
    from hoi_agents.hierarchical.trainer import make_hoi_env
    from hoi_agents.training.prior import load_prior

    priors = (load_prior(cfg.body_prior), load_prior(cfg.hand_prior))
    objects = list(cfg.objects) or [None]
    stage = 1 if cfg.stages.two_stage else 2
    obs_l, act_l, ret_l = [], [], []
    reached = success = 0
    envs: dict[Any, Any] = {}
    try:
        for k in range(episodes):
            name = objects[k % len(objects)]
            if name not in envs:
                extra = {"object_name": name} if name is not None else {}
                envs[name] = make_hoi_env(cfg, priors, **extra)
                envs[name].set_stage(stage)
            env = envs[name]
            obs, info = env.reset(seed=seed + k)
            teacher = scripted_teacher(env)
            lo, hi = env.action_space.low, env.action_space.high
            rewards = []
            while True:
                a = np.clip(teacher(obs), lo, hi)
                obs_l.append(obs)
                act_l.append(a)
                if actor is not None:
                    a = np.clip(actor(obs), lo, hi)
                obs, r, terminated, truncated, info = env.step(a)
                rewards.append(r)
                if terminated or truncated:
                    break
            ret_l.append(discounted_returns(np.asarray(rewards), cfg.ppo.gamma))
            reached += int(info["grasp_reached"])
            success += int(info["grasp_success"])
    finally:
        for env in envs.values():
            env.close()
    return Demonstrations(np.asarray(obs_l, dtype=np.float32), np.asarray(act_l, np.float32),
                          np.concatenate(ret_l).astype(np.float32), episodes, reached,
                          success)  # fmt: skip


def _normalise(venv: VecEnv, obs: np.ndarray) -> np.ndarray:
    return venv.normalize_obs(obs) if isinstance(venv, VecNormalize) else obs


def fit_clone(model: PPO, obs: np.ndarray, actions: np.ndarray, returns: np.ndarray,
              epochs: int, seed: int = 0) -> dict[str, float]:  # fmt: skip
    """Fit ``model``'s policy mean to ``actions`` and its value to ``returns`` (MSE).

    ``obs`` as the policy sees them (normalised). Only the actor (shared extractor, policy
    MLP, action head) and the critic (value MLP, value head) are trained, each with its own
    Adam; ``log_std`` is left as it is.

    Returns:
        ``{"action_mse_first", "action_mse", "value_mse_first", "value_mse"}``: the mean
        epoch losses of the first and the last epoch.
    """
    pol = model.policy
    dev = pol.device
    x = th.as_tensor(obs, dtype=th.float32, device=dev)
    y = th.as_tensor(actions, dtype=th.float32, device=dev)
    g = th.as_tensor(returns, dtype=th.float32, device=dev)
    actor = [*pol.mlp_extractor.policy_net.parameters(), *pol.action_net.parameters()]
    critic = [*pol.mlp_extractor.value_net.parameters(), *pol.value_net.parameters()]
    opt_a = th.optim.Adam(actor, lr=BC_LEARNING_RATE)
    opt_v = th.optim.Adam(critic, lr=BC_LEARNING_RATE)
    gen = th.Generator().manual_seed(seed)
    history: list[tuple[float, float]] = []
    pol.set_training_mode(True)
    for _ in range(epochs):
        perm = th.randperm(len(x), generator=gen)
        la = lv = 0.0
        for start in range(0, len(x), BC_BATCH_SIZE):
            idx = perm[start : start + BC_BATCH_SIZE]
            features = pol.extract_features(x[idx], pol.pi_features_extractor)
            mean = pol.action_net(pol.mlp_extractor.forward_actor(features))
            loss_a = th.mean((mean - y[idx]) ** 2)
            vf_features = pol.extract_features(x[idx], pol.vf_features_extractor)
            value = pol.value_net(pol.mlp_extractor.forward_critic(vf_features)).squeeze(-1)
            loss_v = th.mean((value - g[idx]) ** 2)
            opt_a.zero_grad()
            opt_v.zero_grad()
            (loss_a + loss_v).backward()
            opt_a.step()
            opt_v.step()
            n = len(idx) / len(x)
            la, lv = la + loss_a.item() * n, lv + loss_v.item() * n
        history.append((la, lv))
    pol.set_training_mode(False)
    return {"action_mse_first": history[0][0], "action_mse": history[-1][0],
            "value_mse_first": history[0][1], "value_mse": history[-1][1]}  # fmt: skip


def imitate_scripted(model: PPO, cfg: Any, venv: VecEnv) -> dict[str, Any]:
    """Clone the scripted grasp into a fresh run's ``model`` (module docstring).

    Returns:
        What was done: episodes, transitions, the teacher's grasp and success counts, and
        the fit's losses (:func:`fit_clone`).
    """
    demos = collect_scripted(cfg, cfg.imitate_episodes, cfg.seed + 1_000_000)
    if isinstance(venv, VecNormalize):
        venv.obs_rms.update(demos.obs.astype(np.float64))
        model.obs_rms = venv.obs_rms
    losses = fit_clone(model, _normalise(venv, demos.obs), demos.actions, demos.returns,
                       cfg.imitate_epochs, cfg.seed)  # fmt: skip
    out = {"episodes": demos.episodes, "transitions": len(demos.obs),
           "teacher_grasp_reached": demos.grasp_reached,
           "teacher_grasp_success": demos.grasp_success, **losses}  # fmt: skip
    if cfg.imitate_dagger_episodes:

        def actor(obs: np.ndarray) -> np.ndarray:
            action, _ = model.predict(_normalise(venv, obs[None]), deterministic=True)
            return action[0]

        own = collect_scripted(cfg, cfg.imitate_dagger_episodes, cfg.seed + 2_000_000, actor)
        obs = np.concatenate([demos.obs, own.obs])
        actions = np.concatenate([demos.actions, own.actions])
        returns = np.concatenate([demos.returns, own.returns])
        losses = fit_clone(model, _normalise(venv, obs), actions, returns, cfg.imitate_epochs,
                           cfg.seed + 1)  # fmt: skip
        out["dagger"] = {"episodes": own.episodes, "transitions": len(own.obs),
                         "clone_grasp_reached": own.grasp_reached,
                         "clone_grasp_success": own.grasp_success, **losses}  # fmt: skip
    return out
