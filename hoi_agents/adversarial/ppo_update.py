"""SB3's PPO update with extra policy-loss terms per minibatch and a KL-adaptive learning rate.

SB3 has no seam for an additional loss term, so :func:`ppo_update` restates
``stable_baselines3.PPO.train`` (SB3 2.x) with two hooks: ``extra_loss(obs, distribution)``
is added to the loss of every minibatch (the ASE diversity and action-bounds terms), and an
optional KL-adaptive learning rate is applied after each epoch. With no extra term and a
fixed learning rate it performs exactly SB3's update (pinned by a test).
"""

from __future__ import annotations

from collections.abc import Callable

import numpy as np
import torch as th
import torch.nn.functional as nnf
from gymnasium import spaces
from stable_baselines3 import PPO
from stable_baselines3.common.distributions import Distribution
from stable_baselines3.common.utils import explained_variance, update_learning_rate

#: ``extra_loss(obs, distribution) -> (loss, stats)``: added to every minibatch's PPO loss.
ExtraLoss = Callable[[th.Tensor, Distribution], tuple[th.Tensor, dict[str, float]]]

#: Factor of the KL-adaptive learning rate (rl_games ``AdaptiveScheduler``: 1.5).
KL_LR_FACTOR = 1.5


def adapt_learning_rate(lr: float, kl: float, target: float, lr_min: float, lr_max: float) -> float:
    """``lr / 1.5`` when ``kl > 2·target``, ``lr · 1.5`` when ``kl < target / 2``; clipped."""
    if kl > 2.0 * target:
        lr = lr / KL_LR_FACTOR
    elif kl < 0.5 * target:
        lr = lr * KL_LR_FACTOR
    return float(min(max(lr, lr_min), lr_max))


def _evaluate(algo: PPO, obs: th.Tensor, actions: th.Tensor):
    """``policy.evaluate_actions`` that also returns the distribution (same operations)."""
    policy = algo.policy
    features = policy.extract_features(obs)
    if policy.share_features_extractor:
        latent_pi, latent_vf = policy.mlp_extractor(features)
    else:
        pi_features, vf_features = features
        latent_pi = policy.mlp_extractor.forward_actor(pi_features)
        latent_vf = policy.mlp_extractor.forward_critic(vf_features)
    distribution = policy._get_action_dist_from_latent(latent_pi)
    log_prob = distribution.log_prob(actions)
    values = policy.value_net(latent_vf)
    entropy = distribution.entropy()
    return values, log_prob, entropy, distribution


def ppo_update(
    algo: PPO,
    extra_loss: ExtraLoss | None = None,
    kl_adaptive: tuple[float, float, float] | None = None,
) -> None:
    """One PPO update of ``algo`` on its rollout buffer (``PPO.train`` with two hooks).

    Args:
        algo: The PPO model (its rollout buffer is full).
        extra_loss: Added to every minibatch's loss; its stats are averaged and logged
            under ``train/<key>``.
        kl_adaptive: ``(target, lr_min, lr_max)`` for a KL-adaptive learning rate held in
            ``algo.adaptive_lr`` (initialised from the schedule); None: SB3's schedule.
    """
    algo.policy.set_training_mode(True)
    if kl_adaptive is None:
        algo._update_learning_rate(algo.policy.optimizer)
    else:
        if getattr(algo, "adaptive_lr", None) is None:
            algo.adaptive_lr = float(algo.lr_schedule(algo._current_progress_remaining))
        update_learning_rate(algo.policy.optimizer, algo.adaptive_lr)
    clip_range = algo.clip_range(algo._current_progress_remaining)  # type: ignore[operator]
    if algo.clip_range_vf is not None:
        clip_range_vf = algo.clip_range_vf(algo._current_progress_remaining)  # type: ignore[operator]

    entropy_losses, pg_losses, value_losses, clip_fractions = [], [], [], []
    extra_stats: dict[str, list[float]] = {}
    epoch_kls: list[float] = []
    continue_training = True
    for _epoch in range(algo.n_epochs):
        approx_kl_divs = []
        for rollout_data in algo.rollout_buffer.get(algo.batch_size):
            actions = rollout_data.actions
            if isinstance(algo.action_space, spaces.Discrete):
                actions = rollout_data.actions.long().flatten()
            values, log_prob, entropy, distribution = _evaluate(
                algo, rollout_data.observations, actions
            )
            values = values.flatten()
            advantages = rollout_data.advantages
            if algo.normalize_advantage and len(advantages) > 1:
                advantages = (advantages - advantages.mean()) / (advantages.std() + 1e-8)
            ratio = th.exp(log_prob - rollout_data.old_log_prob)
            policy_loss_1 = advantages * ratio
            policy_loss_2 = advantages * th.clamp(ratio, 1 - clip_range, 1 + clip_range)
            policy_loss = -th.min(policy_loss_1, policy_loss_2).mean()
            pg_losses.append(policy_loss.item())
            clip_fractions.append(th.mean((th.abs(ratio - 1) > clip_range).float()).item())
            if algo.clip_range_vf is None:
                values_pred = values
            else:
                values_pred = rollout_data.old_values + th.clamp(
                    values - rollout_data.old_values, -clip_range_vf, clip_range_vf
                )
            value_loss = nnf.mse_loss(rollout_data.returns, values_pred)
            value_losses.append(value_loss.item())
            entropy_loss = -th.mean(-log_prob) if entropy is None else -th.mean(entropy)
            entropy_losses.append(entropy_loss.item())
            loss = policy_loss + algo.ent_coef * entropy_loss + algo.vf_coef * value_loss
            if extra_loss is not None:
                extra, stats = extra_loss(rollout_data.observations, distribution)
                loss = loss + extra
                for k, v in stats.items():
                    extra_stats.setdefault(k, []).append(v)
            with th.no_grad():
                log_ratio = log_prob - rollout_data.old_log_prob
                approx_kl_div = th.mean((th.exp(log_ratio) - 1) - log_ratio).cpu().numpy()
                approx_kl_divs.append(approx_kl_div)
            if algo.target_kl is not None and approx_kl_div > 1.5 * algo.target_kl:
                continue_training = False
                break
            algo.policy.optimizer.zero_grad()
            loss.backward()
            th.nn.utils.clip_grad_norm_(algo.policy.parameters(), algo.max_grad_norm)
            algo.policy.optimizer.step()
        algo._n_updates += 1
        if approx_kl_divs:
            epoch_kls.append(float(np.mean(approx_kl_divs)))
        if kl_adaptive is not None and approx_kl_divs:
            target, lr_min, lr_max = kl_adaptive
            algo.adaptive_lr = adapt_learning_rate(
                algo.adaptive_lr, epoch_kls[-1], target, lr_min, lr_max
            )
            update_learning_rate(algo.policy.optimizer, algo.adaptive_lr)
        if not continue_training:
            break

    explained_var = explained_variance(
        algo.rollout_buffer.values.flatten(), algo.rollout_buffer.returns.flatten()
    )
    log = algo.logger.record
    log("train/entropy_loss", np.mean(entropy_losses))
    log("train/policy_gradient_loss", np.mean(pg_losses))
    log("train/value_loss", np.mean(value_losses))
    log("train/approx_kl", np.mean(approx_kl_divs))
    log("train/approx_kl_update", float(np.mean(epoch_kls)) if epoch_kls else 0.0)
    log("train/clip_fraction", np.mean(clip_fractions))
    log("train/loss", loss.item())
    log("train/explained_variance", explained_var)
    log("train/learning_rate", algo.policy.optimizer.param_groups[0]["lr"])
    if hasattr(algo.policy, "log_std"):
        log("train/std", th.exp(algo.policy.log_std).mean().item())
    log("train/n_updates", algo._n_updates, exclude="tensorboard")
    log("train/clip_range", clip_range)
    if algo.clip_range_vf is not None:
        log("train/clip_range_vf", clip_range_vf)
    for k, v in extra_stats.items():
        log(f"train/{k}", float(np.mean(v)))
