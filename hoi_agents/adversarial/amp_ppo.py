"""PPO with adversarial skill priors (AMP discriminator + ASE encoder) on Stable-Baselines3.

:class:`AdversarialPPO` keeps SB3's rollout collection and PPO update and adds, per
iteration:

1. *Recording* (inside ``collect_rollouts``): a thin callback tap copies each step's raw
   env reward, the discriminator transition built by :class:`DiscObsCollector` and the
   latent the action was chosen with.
2. *Relabelling* (right after ``super().collect_rollouts``): style and encoder rewards for
   the whole ``(n_steps, n_envs)`` batch, mixed with the task reward, written back into
   the rollout buffer; SB3's timeout bootstrap is carried over unchanged; returns and
   advantages are recomputed. Only then does the user's ``on_rollout_end`` run.
3. *Training*: the PPO update with the ASE diversity and action-bounds terms inside every
   minibatch's loss (:func:`~hoi_agents.adversarial.ppo_update.ppo_update`), then the
   policy's observation statistics; the discriminator and encoder steps (each with its own
   Adam) run in a second thread meanwhile (``concurrent_updates``), on the second core. The
   two updates share no parameters and the diversity term's latents are drawn before the
   discriminator's samples, so the random stream and the results are those of running them
   one after the other.
"""

from __future__ import annotations

import time
from collections import deque
from collections.abc import Callable
from concurrent.futures import ThreadPoolExecutor
from typing import Any

import numpy as np
import torch as th
from gymnasium import spaces
from stable_baselines3 import PPO
from stable_baselines3.common.buffers import RolloutBuffer
from stable_baselines3.common.callbacks import BaseCallback
from stable_baselines3.common.vec_env import VecEnv, VecEnvWrapper, unwrap_vec_wrapper

from hoi_agents.adversarial.action_labels import (
    ActionLabelCollector,
    IndexedRolloutBuffer,
    label_loss,
)
from hoi_agents.adversarial.demo import DemoSource
from hoi_agents.adversarial.discriminator import (
    DiscriminatorEncoder,
    demo_constant_mask,
    discriminator_loss,
    encoder_loss,
)
from hoi_agents.adversarial.latents import LatentVecEnvWrapper, sample_latents
from hoi_agents.adversarial.policy_inputs import LatentPolicyInput
from hoi_agents.adversarial.policy_losses import bounds_loss, diversity_bonus
from hoi_agents.adversarial.ppo_update import ppo_update
from hoi_agents.adversarial.replay import DiscObsCollector, TransitionReplay
from hoi_agents.adversarial.style_rewards import encoder_reward, mix_rewards, style_reward
from hoi_agents.training.config import AdversarialConfig, upgrade_adversarial

#: Rows per discriminator forward pass when relabelling (bounds memory at paper scale).
_EVAL_CHUNK = 65536
#: Orthogonal-init gain SB3 gives the action-mean layer.
SB3_ACTION_GAIN = 0.01
#: Demo transitions sampled to find the features constant in the demo data.
_MASK_SAMPLES = 20_000


def base_vec_env(env: VecEnv) -> VecEnv:
    """The innermost VecEnv under any ``VecEnvWrapper`` layers."""
    while isinstance(env, VecEnvWrapper):
        env = env.venv
    return env


class _RolloutTap(BaseCallback):
    """Forward to the user's callback while recording each step; withhold ``on_rollout_end``.

    NOTE: SB3 calls ``on_step`` *before* it adds ``γ·V(terminal_obs)`` to ``rewards`` in
    place, so ``locals["rewards"]`` seen here is the raw env reward. ``on_rollout_end`` runs
    after GAE; we only grab ``values``/``dones`` there and let the model call the user's
    ``on_rollout_end`` once the relabelled advantages are in the buffer.
    """

    def __init__(self, inner: BaseCallback, record: Callable[[dict[str, Any]], None]) -> None:
        super().__init__(verbose=0)
        self.inner = inner
        self._record = record
        self.final_locals: dict[str, Any] = {}

    def update_child_locals(self, locals_: dict[str, Any]) -> None:
        self.inner.update_locals(locals_)

    def _on_rollout_start(self) -> None:
        self.inner.on_rollout_start()

    def _on_step(self) -> bool:
        self._record(self.locals)
        return self.inner.on_step()

    def _on_rollout_end(self) -> None:
        self.final_locals = {"values": self.locals["values"], "dones": self.locals["dones"]}


class AdversarialPPO(PPO):
    """PPO whose rewards are relabelled with AMP style and ASE encoder rewards.

    The env must be wrapped (outermost or below other VecEnvWrappers) in
    :class:`~hoi_agents.adversarial.latents.LatentVecEnvWrapper` and report ``info["disc_obs"]``
    (``φ^D`` of the state reached) from ``step`` and ``reset``.

    Args:
        policy: SB3 policy (``"MlpPolicy"``).
        env: Vectorised, latent-wrapped env.
        adversarial: Latent, discriminator, reward and diversity settings.
        demo_source: Sampler of demo transitions (needed unless ``task_reward_only``).
        disc_obs_dim: Size of ``φ^D(s)``; inferred from the env (attribute ``disc_obs_dim``
            or one reset) or the demo source when None.
        fixed_log_std: Keep the policy's log σ constant (paper: constant variance).
        run_config: Resolved run config (plain dict) stored with checkpoints.
        concurrent_updates: Run the discriminator and encoder update in a second thread
            while the PPO update runs (torch releases the GIL in its kernels, so each takes
            a core). The results equal the sequential order's bit for bit (a test pins it).
            Without ``target_kl=None`` (a PPO update that may stop early) the updates run
            one after the other.
        **kwargs: Passed to :class:`stable_baselines3.PPO`. Unless ``policy_kwargs`` names
            a ``features_extractor_class``, the policy input is
            :class:`~hoi_agents.adversarial.policy_inputs.LatentPolicyInput` set up from
            ``adversarial.policy``.
    """

    def __init__(
        self,
        policy: str | type,
        env: VecEnv | str | None,
        adversarial: AdversarialConfig | None = None,
        demo_source: DemoSource | None = None,
        disc_obs_dim: int | None = None,
        fixed_log_std: bool = False,
        run_config: dict[str, Any] | None = None,
        concurrent_updates: bool = True,
        **kwargs: Any,
    ) -> None:
        # NOTE: set before super().__init__, which calls _setup_model().
        self.adversarial = adversarial if adversarial is not None else AdversarialConfig()
        self.demo_source = demo_source
        self.disc_obs_dim = disc_obs_dim
        self.fixed_log_std = fixed_log_std
        self.run_config = run_config
        self.concurrent_updates = concurrent_updates
        self.disc_input_mask: np.ndarray | None = None
        self.adaptive_lr: float | None = None
        pcfg = self.adversarial.policy
        policy_kwargs = dict(kwargs.pop("policy_kwargs", None) or {})
        policy_kwargs.setdefault("features_extractor_class", LatentPolicyInput)
        if policy_kwargs["features_extractor_class"] is LatentPolicyInput:
            policy_kwargs.setdefault(
                "features_extractor_kwargs",
                {
                    "latent_dim": self.adversarial.latent.dim,
                    "normalize_obs": pcfg.normalize_obs,
                    "obs_clip": pcfg.obs_clip,
                    "latent_scale": pcfg.latent_scale,
                    "latent_embed": tuple(pcfg.latent_embed),
                },
            )
        super().__init__(policy, env, policy_kwargs=policy_kwargs, **kwargs)

    # ------------------------------------------------------------------ setup / save
    def _setup_model(self) -> None:
        # NOTE: weight decay and logit regularisation drive some discriminator weights into
        # denormal floats, which made its CPU update ~30x slower after ~1M steps (measured:
        # 159 ms vs 5 ms per batch). Flushing denormals to zero costs nothing in accuracy.
        th.set_flush_denormal(True)
        # Checkpoints pickle the config: fill fields added since with their defaults.
        self.adversarial = upgrade_adversarial(self.adversarial)
        for name in ("disc_input_mask", "adaptive_lr"):
            if not hasattr(self, name):
                setattr(self, name, None)
        dict_obs = isinstance(self.observation_space, spaces.Dict)
        if self.rollout_buffer_class in (None, RolloutBuffer) and not dict_obs:
            # Same samples as SB3's; the teacher-action term needs the minibatch rows.
            self.rollout_buffer_class = IndexedRolloutBuffer
        super()._setup_model()
        cfg = self.adversarial
        gain = cfg.policy.action_head_gain
        if gain != SB3_ACTION_GAIN and hasattr(self.policy, "action_net"):
            # Fresh weights only matter for a new model: a load overwrites them.
            with th.no_grad():
                th.nn.init.orthogonal_(self.policy.action_net.weight, gain=gain)
                self.policy.action_net.bias.zero_()
        if self.fixed_log_std and hasattr(self.policy, "log_std"):
            # Adam skips parameters whose grad stays None.
            self.policy.log_std.requires_grad_(False)
        if not hasattr(self, "_adv_rng") or self._adv_rng is None:
            self._adv_rng = np.random.default_rng(self.seed)
        if self.disc_obs_dim is None:
            self.disc_obs_dim = self._infer_disc_obs_dim()
        transition_dim = (cfg.disc.history_len + 1) * int(self.disc_obs_dim)
        if self.disc_input_mask is None and cfg.disc.mask_demo_constant and self.demo_source:
            demo = np.asarray(self.demo_source.sample(_MASK_SAMPLES, self._adv_rng))
            if demo.shape[1] == transition_dim:
                self.disc_input_mask = demo_constant_mask(demo)
        self.discriminator = DiscriminatorEncoder(
            transition_dim,
            cfg.latent.dim,
            hidden=cfg.disc.hidden,
            cond_dim=cfg.disc.cond_dim,
            norm_clip=cfg.disc.norm_clip,
            input_mask=None if self.disc_input_mask is None else th.as_tensor(self.disc_input_mask),
        ).to(self.device)
        disc = self.discriminator
        self.disc_optimizer = th.optim.Adam(
            [*disc.trunk.parameters(), *disc.disc_head.parameters()], lr=cfg.disc.learning_rate
        )
        self.enc_optimizer = th.optim.Adam(
            [*disc.trunk.parameters(), *disc.enc_head.parameters()],
            lr=cfg.disc.enc_learning_rate,
        )
        self._agent_replay = TransitionReplay(
            cfg.disc.replay_capacity, transition_dim, cfg.disc.replay_keep_prob
        )
        self._collector = DiscObsCollector(
            self.n_envs, cfg.disc.history_len, cfg.disc.obs_key, cfg.disc.cond_key,
            cfg.disc.cond_dim,
        )  # fmt: skip
        self._labels: ActionLabelCollector | None = None
        if cfg.policy.drive_bc_coef > 0:
            self._labels = ActionLabelCollector(self.n_envs, cfg.policy.drive_bc_key)
        self._flat_labels: th.Tensor | None = None
        self._latent_env: LatentVecEnvWrapper | None = None
        self._rollout: dict[str, np.ndarray] | None = None
        self._alt_latents: deque[np.ndarray] | None = None
        self._update_pool: ThreadPoolExecutor | None = None

    def _infer_disc_obs_dim(self) -> int:
        history = self.adversarial.disc.history_len
        if self.env is not None:
            try:
                return int(self.env.get_attr("disc_obs_dim")[0])
            except AttributeError:
                pass
        if self.demo_source is not None:
            width = np.asarray(self.demo_source.sample(1, self._adv_rng)).shape[-1]
            if width % (history + 1):
                raise ValueError(
                    f"demo transitions have {width} values, not a multiple of "
                    f"history_len + 1 = {history + 1}"
                )
            return width // (history + 1)
        if self.env is not None:
            self.env.reset()
            info = base_vec_env(self.env).reset_infos[0]
            key = self.adversarial.disc.obs_key
            if key in info:
                return int(np.asarray(info[key]).size)
        raise ValueError(
            "cannot determine the discriminator feature size: pass disc_obs_dim=..., give "
            "the env a `disc_obs_dim` attribute, return info['disc_obs'] from reset(), or "
            "pass a demo_source"
        )

    @property
    def last_rollout(self) -> dict[str, np.ndarray] | None:
        """The discriminator's view of the last collected rollout (None before the first).

        ``transitions``, ``cond`` and ``latents``, one row per step and env (time-major, as
        the rollout buffer's rows): the inputs of the style and encoder rewards.
        """
        return self._rollout

    @property
    def agent_replay(self) -> TransitionReplay:
        """The replay of past policy transitions mixed into the discriminator's batches."""
        return self._agent_replay

    @property
    def adversarial_rng(self) -> np.random.Generator:
        """The generator of the adversarial draws: demo samples, replay, alternate latents."""
        return self._adv_rng

    def _excluded_save_params(self) -> list[str]:
        # NOTE: torch objects must be excluded from pickling and listed in
        # _get_torch_save_params, or load() cannot put them back on the right device.
        return [
            *super()._excluded_save_params(),
            "discriminator",
            "disc_optimizer",
            "enc_optimizer",
            "demo_source",
            "_agent_replay",
            "_collector",
            "_labels",
            "_flat_labels",
            "_latent_env",
            "_rollout",
            "_alt_latents",
            "_update_pool",
            "time_totals",
        ]

    def _get_torch_save_params(self) -> tuple[list[str], list[str]]:
        state_dicts, other = super()._get_torch_save_params()
        return [*state_dicts, "discriminator", "disc_optimizer", "enc_optimizer"], other

    def set_parameters(
        self, load_path_or_dict: Any, exact_match: bool = True, device: Any = "auto"
    ):
        """SB3's ``set_parameters``; checkpoints from before the encoder's own optimiser load.

        NOTE: such checkpoints have one optimiser over the whole discriminator; the encoder
        optimiser then starts fresh.
        """
        if isinstance(load_path_or_dict, dict) and "enc_optimizer" not in load_path_or_dict:
            exact_match = False
            load_path_or_dict = {
                k: v for k, v in load_path_or_dict.items() if k != "disc_optimizer"
            }
        return super().set_parameters(load_path_or_dict, exact_match, device)

    def _setup_learn(
        self,
        total_timesteps: int,
        callback: Any = None,
        reset_num_timesteps: bool = True,
        tb_log_name: str = "run",
        progress_bar: bool = False,
    ) -> tuple[int, BaseCallback]:
        labels = self._labels
        if not self._collector.started or (labels is not None and not labels.started):
            # The collectors need φ^D(s_0) (and the labels) from the reset infos: force SB3
            # to reset.
            self._last_obs = None  # type: ignore[assignment]
        will_reset = reset_num_timesteps or self._last_obs is None
        result = super()._setup_learn(
            total_timesteps, callback, reset_num_timesteps, tb_log_name, progress_bar
        )
        if will_reset:
            self._collector.start(base_vec_env(self.env).reset_infos)
            if labels is not None:
                labels.start(base_vec_env(self.env).reset_infos)
        self._latent_env = unwrap_vec_wrapper(self.env, LatentVecEnvWrapper)
        if self._latent_env is None:
            raise TypeError("AdversarialPPO needs the env wrapped in LatentVecEnvWrapper")
        if self._latent_env.dim != self.adversarial.latent.dim:
            raise ValueError(
                f"LatentVecEnvWrapper.dim={self._latent_env.dim} but the config's latent.dim="
                f"{self.adversarial.latent.dim}"
            )
        return result

    # ------------------------------------------------------------------ rollouts
    def collect_rollouts(
        self,
        env: VecEnv,
        callback: BaseCallback,
        rollout_buffer: RolloutBuffer,
        n_rollout_steps: int,
    ) -> bool:
        """Collect with SB3, then relabel rewards and recompute returns/advantages.

        NOTE: SB3 computes GAE inside ``collect_rollouts`` *before* ``on_rollout_end``, so a
        callback cannot relabel rewards; this override is the narrowest seam that can.
        """
        assert self._latent_env is not None
        n_envs, dim = env.num_envs, self.adversarial.latent.dim
        self._collector.begin_rollout(n_rollout_steps)
        labels = self._labels
        if labels is not None:
            labels.begin_rollout(n_rollout_steps)
        task = np.zeros((n_rollout_steps, n_envs), np.float32)
        latents = np.zeros((n_rollout_steps, n_envs, dim), np.float32)
        base = base_vec_env(env)
        latent_env = self._latent_env

        def record(loc: dict[str, Any]) -> None:
            t = loc["n_steps"]
            task[t] = loc["rewards"]  # copy: SB3 adds γ·V(terminal) to `rewards` in place
            self._collector.record(t, loc["infos"], loc["dones"], base.reset_infos)
            if labels is not None:
                labels.record(t, loc["infos"], loc["dones"], base.reset_infos)
            latents[t] = latent_env.step_latents

        tap = _RolloutTap(callback, record)
        tap.init_callback(self)
        t0 = time.perf_counter()
        if not super().collect_rollouts(env, tap, rollout_buffer, n_rollout_steps):
            return False
        t1 = time.perf_counter()
        if labels is not None:
            self._flat_labels = th.as_tensor(labels.flat(), device=self.device)
        self._relabel(rollout_buffer, task, latents, **tap.final_locals)
        self._time("rollout_s", t1 - t0)
        self._time("relabel_s", time.perf_counter() - t1)
        callback.on_rollout_end()
        return True

    def _relabel(
        self,
        buffer: RolloutBuffer,
        task: np.ndarray,
        latents: np.ndarray,
        values: th.Tensor,
        dones: np.ndarray,
    ) -> None:
        rcfg = self.adversarial.rewards
        n_steps, n_envs = task.shape
        # What SB3 added on top of the env reward: γ·V(s_T) at truncated steps, else 0.
        bootstrap = buffer.rewards - task
        transitions = self._collector.transitions.reshape(n_steps * n_envs, -1)
        cond = self._collector.cond.reshape(n_steps * n_envs, -1)
        z = latents.reshape(n_steps * n_envs, -1)
        self._rollout = {"transitions": transitions, "cond": cond, "latents": z}
        self.logger.record("reward/task", float(task.mean()))
        self.logger.record("reward/bootstrap", float(bootstrap.mean()))
        if rcfg.task_reward_only:
            # Debug switch: SB3's rewards and GAE stand as computed.
            self.logger.record("reward/total", float(task.mean()))
            return
        logits, q = self._evaluate_discriminator(transitions, cond)
        style = style_reward(logits, rcfg.style_scale).reshape(n_steps, n_envs)
        enc = encoder_reward(z, q, rcfg.enc_scale).reshape(n_steps, n_envs)
        total = mix_rewards(task, style, enc, rcfg.task, rcfg.style, rcfg.enc)
        # NOTE: V is fitted to returns of the *mixed* reward, so its bootstrap term is kept
        # as is (not weighted by w_task as relabelling the whole `rewards` array would do).
        buffer.rewards[:] = total + bootstrap
        buffer.compute_returns_and_advantage(last_values=values, dones=dones)
        self.logger.record("reward/style", float(style.mean()))
        self.logger.record("reward/enc", float(enc.mean()))
        self.logger.record("reward/total", float(total.mean()))

    @th.no_grad()
    def _evaluate_discriminator(
        self, transitions: np.ndarray, cond: np.ndarray
    ) -> tuple[np.ndarray, np.ndarray]:
        self.discriminator.eval()
        logits, qs = [], []
        for start in range(0, transitions.shape[0], _EVAL_CHUNK):
            x = th.as_tensor(transitions[start : start + _EVAL_CHUNK], device=self.device)
            c = self._cond_tensor(cond[start : start + _EVAL_CHUNK])
            logits.append(self.discriminator.disc_logits(x).cpu().numpy())
            qs.append(self.discriminator.encode(x, c).cpu().numpy())
        return np.concatenate(logits), np.concatenate(qs)

    def _cond_tensor(self, cond: np.ndarray) -> th.Tensor | None:
        if not self.adversarial.disc.cond_dim:
            return None
        return th.as_tensor(cond, device=self.device)

    def _time(self, part: str, seconds: float) -> None:
        """Log one part's wall time and add it to :attr:`time_totals` (seconds per part)."""
        self.logger.record(f"time/{part}", seconds)
        if not hasattr(self, "time_totals"):
            self.time_totals: dict[str, float] = {}
        self.time_totals[part] = self.time_totals.get(part, 0.0) + seconds

    # ------------------------------------------------------------------ training
    def train(self) -> None:
        """PPO update (diversity and bounds terms inside), observation statistics, discriminator.

        Wall times of each part are logged (``time/ppo_update_s``, ``time/disc_update_s``,
        both parts together ``time/update_s``; the rollout's own in ``time/rollout_s``) so
        the split between simulation and network updates can be read off the run. With
        concurrent updates the two parts overlap and ``update_s`` is less than their sum.
        """
        t0 = time.perf_counter()
        pcfg = self.adversarial.policy
        kl = None
        if pcfg.kl_adaptive_target is not None:
            kl = (pcfg.kl_adaptive_target, pcfg.lr_min, pcfg.lr_max)
        train_disc = self._trains_discriminator()
        disc_job = None
        if train_disc and self.concurrent_updates and self.target_kl is None:
            # The PPO update's random draws come first in the sequential order: draw them
            # all now, then the discriminator thread may use the generator.
            self._alt_latents = deque(self._draw_alt_latents())
            if self._update_pool is None:
                self._update_pool = ThreadPoolExecutor(1, thread_name_prefix="disc-update")
            disc_job = self._update_pool.submit(self._timed_disc_update)
        try:
            ppo_update(self, self._policy_extra_loss, kl)
        except BaseException:
            if disc_job is not None:
                disc_job.exception()  # waits: no thread is left updating the model
            raise
        finally:
            self._alt_latents = None
        extractor = self.policy.features_extractor
        if isinstance(extractor, LatentPolicyInput):
            # NOTE: after the update, so the rollout and the update that use these
            # statistics see the same ones (old log-probs stay consistent).
            extractor.update_obs_stats(th.as_tensor(self.rollout_buffer.observations))
        self._time("ppo_update_s", time.perf_counter() - t0)
        if train_disc:
            job = disc_job.result() if disc_job is not None else self._timed_disc_update()
            stats, seconds = job
            for key, value in stats.items():
                self.logger.record(key, value)
            self._time("disc_update_s", seconds)
        self._time("update_s", time.perf_counter() - t0)

    def _trains_discriminator(self) -> bool:
        """Whether :meth:`train` steps the discriminator and encoder this iteration."""
        return (
            not self.adversarial.rewards.task_reward_only
            and self._rollout is not None
            and self.adversarial.disc.minibatches > 0
        )

    def _draw_alt_latents(self) -> list[np.ndarray]:
        """The diversity term's alternate latents of every minibatch of the coming update.

        Drawn in the order :func:`ppo_update` consumes them (epochs, then minibatches of
        ``batch_size`` rows, the last one short), so they equal the draws it would make.
        """
        if self.adversarial.diversity.weight <= 0 or self.adversarial.rewards.task_reward_only:
            return []
        rows = self.rollout_buffer.buffer_size * self.rollout_buffer.n_envs
        sizes = [min(self.batch_size, rows - start) for start in range(0, rows, self.batch_size)]
        dim = self.adversarial.latent.dim
        return [sample_latents(n, dim, self._adv_rng) for _ in range(self.n_epochs) for n in sizes]

    def _timed_disc_update(self) -> tuple[dict[str, float], float]:
        """:meth:`_train_discriminator` and its wall time in seconds."""
        # NOTE: flush-to-zero is a flag of the CPU thread that computes: set it here too.
        th.set_flush_denormal(True)
        t0 = time.perf_counter()
        stats = self._train_discriminator()
        return stats, time.perf_counter() - t0

    def _policy_extra_loss(self, obs: th.Tensor, dist: Any) -> tuple[th.Tensor, dict[str, float]]:
        """ASE diversity, action-bounds and teacher-action terms of one PPO minibatch."""
        pcfg, dcfg = self.adversarial.policy, self.adversarial.diversity
        mu = dist.distribution.mean
        loss = th.zeros((), device=mu.device)
        stats: dict[str, float] = {}
        if pcfg.bounds_coef > 0:
            b = bounds_loss(mu)
            loss = loss + pcfg.bounds_coef * b
            stats["bounds_loss"] = float(b.detach())
        if pcfg.drive_bc_coef > 0:
            rows = getattr(self.rollout_buffer, "last_indices", None)
            if self._flat_labels is None or rows is None:
                raise RuntimeError(
                    "policy.drive_bc_coef > 0 needs the rollout's teacher labels and the "
                    "minibatch rows (an IndexedRolloutBuffer filled by collect_rollouts)"
                )
            bc = label_loss(mu, self._flat_labels[th.as_tensor(rows)])
            loss = loss + pcfg.drive_bc_coef * bc
            stats["drive_bc_loss"] = float(bc.detach())
        if dcfg.weight > 0 and not self.adversarial.rewards.task_reward_only:
            dim = self.adversarial.latent.dim
            if self._alt_latents is None:
                bonus = diversity_bonus(self.policy, obs, mu, dim, self._adv_rng)
            elif self._alt_latents:
                bonus = diversity_bonus(
                    self.policy, obs, mu, dim, alt_latents=self._alt_latents.popleft()
                )
            else:
                raise RuntimeError(
                    "the PPO update ran more minibatches than the alternate latents drawn "
                    "for it (rollout buffer or batch size changed during the update)"
                )
            div = (dcfg.target - bonus).square().mean()
            loss = loss + dcfg.weight * div
            stats["diversity_loss"] = float(div.detach())
            stats["diversity_bonus"] = float(bonus.detach().mean())
        return loss, stats

    def _sample_demo(self, n: int) -> th.Tensor:
        if self.demo_source is None:
            raise RuntimeError(
                "AdversarialPPO needs a demo_source to train the discriminator (pass "
                "demo_source=... to the constructor or to load(), or set "
                "rewards.task_reward_only=True)"
            )
        x = np.asarray(self.demo_source.sample(n, self._adv_rng), dtype=np.float32)
        expected = (n, self.discriminator.transition_dim)
        if x.shape != expected:
            raise ValueError(
                f"demo source returned shape {x.shape}, expected {expected} "
                f"((history_len + 1) * disc_obs_dim per row)"
            )
        return th.as_tensor(x, device=self.device)

    def _train_discriminator(self) -> dict[str, float]:
        """Discriminator and encoder steps on the last rollout; returns the values to log."""
        dcfg = self.adversarial.disc
        assert dcfg.minibatches > 0
        assert self._rollout is not None
        disc, rng = self.discriminator, self._adv_rng
        agent_np = self._rollout["transitions"]
        agent_all = th.as_tensor(agent_np, device=self.device)
        z_all = th.as_tensor(self._rollout["latents"], device=self.device)
        cond_all = th.as_tensor(self._rollout["cond"], device=self.device)
        n_agent = agent_all.shape[0]
        disc.train()
        disc.update_input_stats(th.cat([agent_all, self._sample_demo(n_agent)]))
        if disc.cond_norm is not None:
            disc.cond_norm.update(cond_all)
        sums: dict[str, float] = {}
        b = dcfg.batch_size
        for _ in range(dcfg.minibatches):
            # ASE: half of the agent batch from the replay of earlier policies.
            n_replay = b // 2 if len(self._agent_replay) >= b // 2 else 0
            idx = th.as_tensor(rng.integers(0, n_agent, size=b - n_replay), device=self.device)
            agent = agent_all[idx]
            if n_replay:
                replay = self._agent_replay.sample(n_replay, rng)
                agent = th.cat([agent, th.as_tensor(replay, device=self.device)])
            loss_d, stats = discriminator_loss(
                disc, agent, self._sample_demo(b), dcfg.grad_penalty, dcfg.logit_reg,
                dcfg.weight_decay,
            )  # fmt: skip
            self.disc_optimizer.zero_grad()
            (dcfg.disc_coef * loss_d).backward()
            th.nn.utils.clip_grad_norm_(disc.parameters(), dcfg.max_grad_norm)
            self.disc_optimizer.step()
            # The encoder has its own Adam (its moments are not dominated by the
            # discriminator's gradients) and steps on the trunk after the discriminator.
            q = disc.encode(agent_all[idx], cond_all[idx] if dcfg.cond_dim else None)
            loss_e = encoder_loss(q, z_all[idx])
            loss_e = loss_e + dcfg.enc_weight_decay * disc.enc_head.weight.square().sum()
            self.enc_optimizer.zero_grad()
            (dcfg.enc_coef * loss_e).backward()
            th.nn.utils.clip_grad_norm_(disc.parameters(), dcfg.max_grad_norm)
            self.enc_optimizer.step()
            stats["enc_loss"] = float(loss_e.detach())
            stats["enc_alignment"] = float((q.detach() * z_all[idx]).sum(-1).mean())
            for k, v in stats.items():
                sums[k] = sums.get(k, 0.0) + v
        self._agent_replay.add(agent_np, rng)
        n = dcfg.minibatches
        keys = ("loss", "bce", "grad_penalty", "logit_reg", "agent_acc", "demo_acc",
                "agent_logit", "demo_logit")  # fmt: skip
        out = {f"disc/{k}": sums[k] / n for k in keys}
        out["disc/replay_size"] = len(self._agent_replay)
        out["enc/loss"] = sums["enc_loss"] / n
        out["enc/alignment"] = sums["enc_alignment"] / n
        return out
