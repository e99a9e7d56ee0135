"""Run configuration of the skill-prior trainer: frozen dataclasses built from mappings.

The dataclass defaults are the paper's values (Braun et al. 2024, §3 and appendix B.3) and,
where the paper is silent, ASE's (``ase_humanoid.yaml``, Peng et al. 2022); every field
docstring names its source. Presets in ``hoi_agents/training/presets/`` list only their
overrides of these defaults, with the reason for each group; reading and writing config files
(of every kind) is :mod:`hoi_agents.training.config_files`.
"""

from __future__ import annotations

import dataclasses
import types
import typing
from dataclasses import dataclass, field
from typing import Any

from hoi_agents.training.ranges import FINITE, NON_NEGATIVE, POSITIVE, UNIT, Range, check_ranges

KINDS = ("hand", "body")
"""The skill priors: the hand prior and the body prior."""
VEC_ENVS = ("dummy", "subproc", "multi", "auto", "batched")
#: Ranges of :class:`PPOConfig`'s numeric fields (``target_kl`` may also be None).
PPO_RANGES = {
    "learning_rate": POSITIVE,
    "gamma": Range(0.0, 1.0, high_open=False),
    "gae_lambda": UNIT,
    "clip_range": POSITIVE,
    "ent_coef": NON_NEGATIVE,
    "vf_coef": NON_NEGATIVE,
    "max_grad_norm": POSITIVE,
    "log_std_init": FINITE,
    "target_kl": POSITIVE,
}
#: Ranges of :class:`DiscConfig`'s numeric fields.
DISC_RANGES = {
    "learning_rate": POSITIVE,
    "enc_learning_rate": POSITIVE,
    "grad_penalty": NON_NEGATIVE,
    "logit_reg": NON_NEGATIVE,
    "weight_decay": NON_NEGATIVE,
    "enc_weight_decay": NON_NEGATIVE,
    "disc_coef": NON_NEGATIVE,
    "enc_coef": NON_NEGATIVE,
    "replay_keep_prob": Range(0.0, 1.0, high_open=False),
    "norm_clip": POSITIVE,
    "max_grad_norm": POSITIVE,
}


@dataclass(frozen=True)
class EnvConfig:
    """Which environment to train in and how to vectorise it."""

    id: str = "hoi_envs:HandPrior-v0"
    """Gymnasium id; the ``module:Env-id`` form imports the module that registers it."""
    kwargs: dict[str, Any] = field(default_factory=dict)
    """Keyword arguments forwarded to ``gymnasium.make``."""
    n_envs: int = 8192
    """Parallel envs (paper B.3: 8192 for the priors)."""
    vec_env: str = "auto"
    """``dummy`` (all envs in this process), ``subproc`` (one process per env), ``multi``
    (``n_workers`` processes, several envs each), ``auto`` (``dummy`` for one worker, else
    ``multi``) or ``batched`` (every env a world of one batched core stepped on ``n_workers``
    threads; the skill-prior envs only, :mod:`hoi_envs.batched`)."""
    n_workers: int = 1
    """Processes stepping the envs (``n_envs`` split evenly over them), i.e. the cores the run
    may use: with more than one, the discriminator update also runs beside the PPO update."""

    backend: str = "mujoco_batch"
    """Physics engine of ``vec_env: batched`` (:data:`hoi_envs.batched.BACKENDS`):
    ``mujoco_batch`` (MuJoCo C on ``n_workers`` threads), ``mujoco_warp:cuda`` or
    ``mujoco_warp:cpu`` (MuJoCo Warp on that device; ``pip install 'hoi[warp]'``)."""
    teacher: str | None = None
    """A trained motion tracker (checkpoint, run directory or shipped folder) whose actions
    label every step (``info["drive_action"]``) of a ``BodyTracking-v0`` env in
    ``action_mode: prior``, for the kickstarting term ``policy.drive_bc_coef``
    (:mod:`hoi_agents.training.teacher`); None: no teacher."""

    def __post_init__(self) -> None:
        if self.n_envs < 1 or self.n_workers < 1:
            raise ValueError(
                f"env.n_envs and env.n_workers must be >= 1, got {self.n_envs}/{self.n_workers}"
            )
        if self.vec_env not in VEC_ENVS:
            raise ValueError(f"env.vec_env must be one of {VEC_ENVS}, got {self.vec_env!r}")
        from hoi_envs.batched.worlds import DEFAULT_BACKEND, check_backend

        check_backend(self.backend)
        if self.backend != DEFAULT_BACKEND and self.vec_env != "batched":
            raise ValueError(f"env.backend {self.backend!r} steps the batched core: it needs "
                             f"env.vec_env: batched, got {self.vec_env!r}")  # fmt: skip


@dataclass(frozen=True)
class PPOConfig:
    """PPO hyper-parameters (SB3 names)."""

    n_steps: int = 32
    """Rollout length per env (paper B.3: 32)."""
    batch_size: int = 16384
    """Minibatch size (ASE ``minibatch_size``: 16384 at 8192 envs)."""
    n_epochs: int = 6
    """Epochs per update (ASE ``mini_epochs``: 6)."""
    learning_rate: float = 2e-5
    """Adam learning rate of the policy (paper §3: 2e-5)."""
    gamma: float = 0.99
    """Discount factor (paper §3: 0.99)."""
    gae_lambda: float = 0.95
    """GAE λ (ASE ``tau``: 0.95)."""
    clip_range: float = 0.2
    """PPO ratio clip (ASE ``e_clip``: 0.2)."""
    ent_coef: float = 0.0
    """Entropy bonus (ASE ``entropy_coef``: 0)."""
    vf_coef: float = 0.5
    """Value-loss weight (SB3 default; ASE uses ``critic_coef`` 5 in its own loss scale)."""
    max_grad_norm: float = 1.0
    """Gradient-norm clip (ASE ``grad_norm``: 1.0)."""
    log_std_init: float = -2.9
    """Log σ of the Gaussian policy (ASE ``sigma_init``: −2.9, σ = 0.055)."""
    fixed_log_std: bool = True
    """Keep σ constant (paper §3: "Gaussian output model with a constant variance")."""
    pi_net_arch: tuple[int, ...] = (1024, 1024, 512)
    """Actor hidden widths (paper §3: 4-layer MLP; ASE widths 1024, 1024, 512 + output)."""
    vf_net_arch: tuple[int, ...] = (1024, 1024, 512)
    """Critic hidden widths (ASE: as the actor)."""
    target_kl: float | None = None
    """SB3 early-stopping KL (None: off; ASE does not stop early)."""

    def __post_init__(self) -> None:
        if self.n_steps < 1 or self.batch_size < 1 or self.n_epochs < 1:
            raise ValueError(
                f"ppo.n_steps/batch_size/n_epochs must be >= 1, got "
                f"{self.n_steps}/{self.batch_size}/{self.n_epochs}"
            )
        check_ranges("ppo", self, PPO_RANGES, optional=("target_kl",))


@dataclass(frozen=True)
class LatentConfig:
    """Latent skill space (ASE)."""

    dim: int = 64
    """Latent size (ASE ``latent_dim``: 64)."""
    steps_min: int = 1
    """Shortest latent holding time in steps (ASE ``latent_steps_min``: 1)."""
    steps_max: int = 150
    """Longest latent holding time in steps (ASE ``latent_steps_max``: 150)."""

    def __post_init__(self) -> None:
        if self.dim < 1 or not 1 <= self.steps_min <= self.steps_max:
            raise ValueError(
                f"latent needs dim >= 1 and 1 <= steps_min <= steps_max, got dim={self.dim}, "
                f"steps_min={self.steps_min}, steps_max={self.steps_max}"
            )


@dataclass(frozen=True)
class DiscConfig:
    """Discriminator + encoder (shared trunk) and their training."""

    hidden: tuple[int, ...] = (1024, 1024, 512)
    """Shared trunk widths (paper §3: 3 shared layers; ASE ``disc.units``)."""
    history_len: int = 1
    """Frames before s' in a transition (1: paper's (φ(s), φ(s')))."""
    learning_rate: float = 2e-5
    """Adam learning rate of the discriminator (paper §3: 2e-5 for every network)."""
    enc_learning_rate: float = 2e-5
    """Adam learning rate of the encoder, its own optimiser (paper §3: 2e-5)."""
    mask_demo_constant: bool = True
    """Drop transition features that never change in the demo data from the discriminator
    and encoder input. Neither the paper nor ASE does this; with demos that move every
    feature it masks nothing. Features the demos never vary (hinges a clip never moves) let
    the discriminator tell agent from demo by any drift of them alone."""
    grad_penalty: float = 5.0
    """Gradient-penalty weight on demo samples (ASE ``disc_grad_penalty``: 5)."""
    logit_reg: float = 0.01
    """Weight of ||W_logit||² (ASE ``disc_logit_reg``: 0.01)."""
    weight_decay: float = 1e-4
    """Weight of Σ||W||² over trunk + logit layer (ASE ``disc_weight_decay``: 1e-4)."""
    enc_weight_decay: float = 0.0
    """Weight of ||W_enc||² on the encoder head (ASE ``enc_weight_decay``: 0)."""
    disc_coef: float = 5.0
    """Discriminator-loss multiplier (ASE ``disc_coef``: 5)."""
    enc_coef: float = 5.0
    """Encoder-loss multiplier (ASE ``enc_coef``: 5)."""
    batch_size: int = 4096
    """Agent (and demo) samples per discriminator minibatch (ASE ``amp_minibatch_size``)."""
    minibatches: int = 8
    """Discriminator/encoder gradient steps per PPO update. The paper is silent; ASE takes
    one per PPO minibatch. Separate steps keep SB3's PPO loop free of discriminator code;
    8 is the value the project's earlier presets used."""
    replay_capacity: int = 200_000
    """Agent replay size (ASE ``amp_replay_buffer_size``: 200000)."""
    replay_keep_prob: float = 0.01
    """Store probability once the replay is full (ASE ``amp_replay_keep_prob``: 0.01)."""
    norm_clip: float = 5.0
    """Clip of the normalised discriminator inputs (ASE clamps normalised obs at 5)."""
    max_grad_norm: float = 1.0
    """Gradient-norm clip of the discriminator step (ASE ``grad_norm``: 1.0)."""
    cond_dim: int = 0
    """Encoder conditioning size (body: t_b, t_h = 6; hand: 0)."""
    obs_key: str = "disc_obs"
    """Info key of φ^D(s) in reset and step infos."""
    cond_key: str = "enc_cond"
    """Info key of the encoder conditioning vector (used when cond_dim > 0)."""

    def __post_init__(self) -> None:
        if self.history_len < 1 or self.batch_size < 2 or self.minibatches < 0:
            raise ValueError(
                f"disc needs history_len >= 1, batch_size >= 2, minibatches >= 0, got "
                f"{self.history_len}/{self.batch_size}/{self.minibatches}"
            )
        if self.replay_capacity < 1:
            raise ValueError(f"disc.replay_capacity must be >= 1, got {self.replay_capacity}")
        check_ranges("disc", self, DISC_RANGES)


@dataclass(frozen=True)
class RewardConfig:
    """Reward mixing: ``total = task·w_task + style·w_style + enc·w_enc``."""

    task: float = 0.0
    """Task-reward weight (ASE ``task_reward_w``: 0; the body prior adds its A.2 reward)."""
    style: float = 0.5
    """Style (discriminator) weight (ASE ``disc_reward_w``: 0.5)."""
    enc: float = 0.5
    """Encoder weight (ASE ``enc_reward_w``: 0.5)."""
    style_scale: float = 2.0
    """Style-reward scale (ASE ``disc_reward_scale``: 2)."""
    enc_scale: float = 1.0
    """Encoder-reward scale (ASE ``enc_reward_scale``: 1)."""
    task_reward_only: bool = False
    """Debug switch: plain PPO on the env reward (no discriminator, encoder, diversity)."""


@dataclass(frozen=True)
class DiversityConfig:
    """ASE diversity loss on the policy."""

    weight: float = 0.01
    """Loss weight in every PPO minibatch (ASE ``amp_diversity_bonus``: 0.01; 0 disables)."""
    target: float = 1.0
    """Target ratio of action distance to latent distance (ASE ``amp_diversity_tar``: 1)."""


@dataclass(frozen=True)
class PolicyConfig:
    """What the adversarial trainer adds to SB3's actor-critic: input handling, extra losses."""

    normalize_obs: bool = True
    """Running mean/std normalisation of the env observation (not of ``z``), stored in the
    policy and applied by the frozen prior (ASE ``normalize_input``: true)."""
    obs_clip: float = 5.0
    """Clip of the normalised observation (ASE clamps normalised inputs at 5)."""
    latent_scale: float = 1.0
    """Factor on ``z`` at the policy input (1: the paper's plain concatenation). Unit ``z``
    of size d has per-component std d^-½ beside unit-variance observations."""
    latent_embed: tuple[int, ...] = ()
    """Hidden widths of a learned ``z`` embedding (ReLU layers, then a tanh layer of the
    last width) concatenated with the observation (empty: no embedding, the paper's
    MLP; ASE embeds ``z`` with 512, 256 -> 64 tanh)."""
    action_head_gain: float = 0.01
    """Orthogonal-init gain of the action-mean layer (SB3's 0.01; the paper is silent, ASE
    keeps torch's default init, about gain 0.6). At 0.01 the initial means hardly depend on
    ``z`` (0.05 σ at ``latent_scale`` 4 on the hand), and the diversity gradient, which is
    proportional to that dependence, starts near zero."""
    bounds_coef: float = 10.0
    """Weight of the action-bounds loss ``Σ relu(|μ| − 1)²`` (ASE ``bounds_loss_coef``: 10)."""
    kl_adaptive_target: float | None = None
    """KL-adaptive learning rate (None: fixed, the paper's): after each epoch, lr / 1.5
    when the epoch's approx KL > 2x this target, lr x 1.5 when < target / 2."""
    lr_min: float = 1e-6
    """Lower bound of the adaptive learning rate."""
    lr_max: float = 1e-3
    """Upper bound of the adaptive learning rate."""
    drive_bc_coef: float = 0.0
    """Weight of a teacher-action term in every minibatch's loss (ours; 0: off, the paper's
    objective): ``coef x mean over rows of the sum over labelled entries of (mu - label)^2``,
    the labels a controller in the env reports for the states the policy visits (kickstarting,
    :mod:`hoi_agents.adversarial.action_labels`). The body presets that use it label the
    spine and right arm with ``BodyPrior-v0``'s closed-loop wrist reach, which PPO's reward
    alone did not discover."""
    drive_bc_key: str = "drive_action"
    """Info key of the teacher's labels (``BodyPrior-v0``: ``drive_action``)."""

    def __post_init__(self) -> None:
        if (
            self.latent_scale <= 0
            or self.obs_clip <= 0
            or self.bounds_coef < 0
            or self.action_head_gain <= 0
        ):
            raise ValueError(
                f"policy needs latent_scale, obs_clip, action_head_gain > 0 and bounds_coef "
                f">= 0, got {self.latent_scale}/{self.obs_clip}/{self.action_head_gain}/"
                f"{self.bounds_coef}"
            )
        if self.kl_adaptive_target is not None and self.kl_adaptive_target <= 0:
            raise ValueError(
                f"policy.kl_adaptive_target must be > 0 or null, got {self.kl_adaptive_target}"
            )
        if not self.drive_bc_coef >= 0:
            raise ValueError(f"policy.drive_bc_coef must be >= 0, got {self.drive_bc_coef}")
        if not 0 < self.lr_min <= self.lr_max:
            raise ValueError(f"need 0 < lr_min <= lr_max, got {self.lr_min}/{self.lr_max}")


@dataclass(frozen=True)
class AdversarialConfig:
    """Everything :class:`~hoi_agents.adversarial.amp_ppo.AdversarialPPO` adds on top of PPO."""

    latent: LatentConfig = field(default_factory=LatentConfig)
    """Latent skill space."""
    disc: DiscConfig = field(default_factory=DiscConfig)
    """Discriminator and encoder."""
    rewards: RewardConfig = field(default_factory=RewardConfig)
    """Reward weights."""
    diversity: DiversityConfig = field(default_factory=DiversityConfig)
    """Diversity loss."""
    policy: PolicyConfig = field(default_factory=PolicyConfig)
    """Policy input handling and extra policy losses."""


@dataclass(frozen=True)
class RunConfig(AdversarialConfig):
    """One training run: the algorithm's :class:`AdversarialConfig` plus env, PPO and run."""

    name: str = "hand_cpu"
    """Run name; run directories are ``<out>/<name>-<NNN>``."""
    kind: str = "hand"
    """Prior kind, ``hand`` or ``body`` (passed to the demo-source factory)."""
    env: EnvConfig = field(default_factory=EnvConfig)
    """Environment."""
    ppo: PPOConfig = field(default_factory=PPOConfig)
    """PPO."""
    total_steps: int = 40_000 * 8192 * 32
    """Env steps to train, all envs together (paper B.3: 40k epochs of 8192 x 32)."""
    checkpoint_every: int = 50
    """Write a checkpoint every this many PPO updates (0: only at the end; ASE
    ``save_frequency``: 50)."""
    best_metric: str | None = None
    """Logger key whose mean over the updates since the last checkpoint is compared at
    every checkpoint; the best checkpoint is kept as ``checkpoints/best.zip`` (None: off).
    ``rollout/ep_len_mean`` and ``rollout/ep_rew_mean`` are read from the episode buffer."""
    seed: int = 0
    """Seed of SB3, the envs and the latent sampler."""
    demo_source_factory: str = "hoi_envs.motion:demo_source"
    """Dotted path of ``factory(kind, history_len) -> DemoSource``."""
    device: str = "cpu"
    """Torch device."""

    def __post_init__(self) -> None:
        if self.kind not in KINDS:
            raise ValueError(f"kind must be one of {KINDS}, got {self.kind!r}")
        if self.total_steps < 1 or self.checkpoint_every < 0:
            raise ValueError(
                f"need total_steps >= 1 and checkpoint_every >= 0, got "
                f"{self.total_steps}/{self.checkpoint_every}"
            )

    @property
    def adversarial(self) -> AdversarialConfig:
        """The algorithm-side part of this config."""
        return AdversarialConfig(
            **{f.name: getattr(self, f.name) for f in dataclasses.fields(AdversarialConfig)}
        )

    def replace(self, **changes: Any) -> RunConfig:
        """Copy with top-level fields replaced; nested ones as ``{"env": {"n_envs": 2}}``."""
        updates: dict[str, Any] = {}
        for key, value in changes.items():
            current = getattr(self, key)
            if dataclasses.is_dataclass(current) and isinstance(value, dict):
                value = dataclasses.replace(current, **value)
            updates[key] = value
        return dataclasses.replace(self, **updates)


#: Values of fields added since the first checkpoints were written, for configs pickled
#: without them, where the new default would change what the stored networks mean.
_LEGACY_VALUES: dict[str, dict[str, Any]] = {"disc": {"mask_demo_constant": False}}


def upgrade_adversarial(cfg: Any) -> AdversarialConfig:
    """An :class:`AdversarialConfig` from a (possibly older, unpickled) config object.

    Fields the stored object lacks take :data:`_LEGACY_VALUES` or else the defaults; fields
    it has that no longer exist are dropped.
    """
    if cfg is None:
        return AdversarialConfig()
    groups: dict[str, Any] = {}
    for group in dataclasses.fields(AdversarialConfig):
        cls = typing.get_type_hints(AdversarialConfig)[group.name]
        old = getattr(cfg, "__dict__", {}).get(group.name)
        if old is None:
            groups[group.name] = cls()
            continue
        stored = vars(old)
        values = {
            f.name: stored[f.name]
            if f.name in stored
            else _LEGACY_VALUES.get(group.name, {}).get(f.name, getattr(cls(), f.name))
            for f in dataclasses.fields(cls)
        }
        groups[group.name] = cls(**values)
    return AdversarialConfig(**groups)


def _convert(tp: Any, value: Any, where: str, source: str) -> Any:
    origin = typing.get_origin(tp)
    if dataclasses.is_dataclass(tp):
        if not isinstance(value, dict):
            raise ValueError(f"{source}: '{where}' must be a mapping, got {value!r}")
        return from_mapping(tp, value, where, source)
    if origin in (typing.Union, types.UnionType):
        args = typing.get_args(tp)
        if value is None and type(None) in args:
            return None
        return _convert(next(a for a in args if a is not type(None)), value, where, source)
    if origin is tuple:
        if not isinstance(value, list | tuple):
            raise ValueError(f"{source}: '{where}' must be a list, got {value!r}")
        (elem,) = typing.get_args(tp)[:1]
        return tuple(_convert(elem, v, where, source) for v in value)
    if origin is dict:
        if not isinstance(value, dict):
            raise ValueError(f"{source}: '{where}' must be a mapping, got {value!r}")
        return dict(value)
    if tp is bool:
        if not isinstance(value, bool):
            raise ValueError(f"{source}: '{where}' must be true/false, got {value!r}")
        return value
    if tp is int:
        if isinstance(value, bool) or not isinstance(value, int):
            raise ValueError(f"{source}: '{where}' must be an integer, got {value!r}")
        return value
    if tp is float:
        if isinstance(value, bool) or not isinstance(value, int | float | str):
            raise ValueError(f"{source}: '{where}' must be a number, got {value!r}")
        try:
            return float(value)  # YAML 1.1 reads "2e-5" as a string
        except ValueError as exc:
            raise ValueError(f"{source}: '{where}' must be a number, got {value!r}") from exc
    if tp is str:
        if not isinstance(value, str):
            raise ValueError(f"{source}: '{where}' must be a string, got {value!r}")
        return value
    return value


def from_mapping(cls: type, data: dict[str, Any], prefix: str, source: str) -> Any:
    """Build the config dataclass ``cls`` from a mapping, converting nested fields.

    Args:
        cls: A (frozen) config dataclass.
        data: Its fields by name; missing ones take the defaults.
        prefix: Dotted path of ``data`` in the file, for error messages (``""``: top level).
        source: The file (or ``<dict>``) named in error messages.

    Raises:
        ValueError: An unknown key (with the valid ones) or a value of the wrong type.
    """
    hints = typing.get_type_hints(cls)
    names = [f.name for f in dataclasses.fields(cls)]
    for key in data:
        if key not in names:
            where = f"{prefix}.{key}" if prefix else key
            raise ValueError(
                f"{source}: unknown key '{where}'; valid keys{' of ' + prefix if prefix else ''}: "
                f"{', '.join(names)}"
            )
    kwargs = {
        k: _convert(hints[k], v, f"{prefix}.{k}" if prefix else k, source) for k, v in data.items()
    }
    try:
        return cls(**kwargs)
    except ValueError as exc:
        raise ValueError(f"{source}: {exc}") from exc


def config_to_dict(cfg: Any) -> dict[str, Any]:
    """Plain-python (YAML-safe) dict of a config dataclass; tuples become lists."""

    def plain(v: Any) -> Any:
        if isinstance(v, tuple | list):
            return [plain(x) for x in v]
        if isinstance(v, dict):
            return {k: plain(x) for k, x in v.items()}
        return v

    return plain(dataclasses.asdict(cfg))
