"""Run configuration of the hand-object policy (paper §4.2): stages, env, PPO, the run.

The shared field types live in :mod:`hoi_agents.training.config`;
:func:`~hoi_agents.training.config_files.load_config` returns an :class:`HOIRunConfig` for
``kind: hoi``.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any

from hoi_agents.training.config import EnvConfig, PPOConfig, RunConfig, from_mapping
from hoi_agents.training.ranges import FINITE, check_ranges

HOI_KIND = "hoi"


@dataclass(frozen=True)
class StageConfig:
    """Two-stage training (paper 5.1): stage 1 fixes the object to the table, stage 2 frees it.

    The switch to stage 2 happens at the first of: ``switch_steps`` env steps, or a stage-1
    grasp rate of at least ``switch_grasp_rate`` over the last ``window`` episodes (either
    disabled by 0). The paper gives neither; ours.
    """

    two_stage: bool = True
    """Train in two stages (False: stage 2 from the start, the single-stage ablation)."""
    switch_steps: int = 0
    """Env steps after which stage 2 starts (0: no step-based switch)."""
    switch_grasp_rate: float = 0.5
    """Stage-1 grasp rate that starts stage 2 (0: no success-based switch)."""
    window: int = 100
    """Episodes the grasp rate is measured over."""
    fixed_share: float = 0.0
    """Share of the training envs (the first ``round(fixed_share * n_envs)``) that keep the
    object fixed in stage 2 (ours; 0: every env frees it, the paper's). A policy trained with
    the object welded may lean on it and slam the hand into it; freed all at once it knocks
    the object off and falls (measured), and the grasp it had learned is no longer rewarded
    anywhere. Keeping some envs in stage 1 keeps that grasp rewarded while the others teach
    handling a free object."""

    def __post_init__(self) -> None:
        if self.switch_steps < 0 or not 0.0 <= self.switch_grasp_rate <= 1.0 or self.window < 1:
            raise ValueError(
                f"stages need switch_steps >= 0, 0 <= switch_grasp_rate <= 1, window >= 1, got "
                f"{self.switch_steps}/{self.switch_grasp_rate}/{self.window}"
            )
        if not 0.0 <= self.fixed_share < 1.0:
            raise ValueError(f"stages.fixed_share must be in [0, 1), got {self.fixed_share!r}")


@dataclass(frozen=True)
class HOIEnvConfig(EnvConfig):
    """:class:`EnvConfig` of the hand-object policy (``FullBodyGrasp-v0``)."""

    id: str = "hoi_envs:FullBodyGrasp-v0"
    """Gymnasium id."""


@dataclass(frozen=True)
class HOIPPOConfig(PPOConfig):
    """PPO of the hand-object policy.

    Paper 3.3/B.3: Adam lr 2e-5, gamma 0.99, 32 steps per env and update, a 3-layer MLP with
    a constant variance; the widths 1024-512 and the log sigma -1.6 are ours.
    """

    n_steps: int = 32
    """Rollout length per env (paper B.3: 32)."""
    learning_rate: float = 2e-5
    """Adam learning rate (paper 3.3: 2e-5)."""
    log_std_init: float = -1.6
    """Constant log sigma of the latent actions (ours: sigma 0.2 on [-1, 1] latents)."""
    log_std_held: float | None = None
    """Log sigma of the actions that step held PD targets (``policy.residual_mode: hold``:
    the residual hinges and the wrist twist); None: ``log_std_init``. Ours: their noise
    accumulates as a random walk of the arm's targets. Measured from grasped starts (box,
    arm held still, fingers at the reference): task reward 5.6-7.4 per step without noise,
    0.4-3.4 with sigma 0.2 on those actions, 4.4-6.8 with 0.05."""
    pi_net_arch: tuple[int, ...] = (1024, 512)
    """Actor hidden widths (paper: 3 layers; widths ours)."""
    vf_net_arch: tuple[int, ...] = (1024, 512)
    """Critic hidden widths."""

    def __post_init__(self) -> None:
        super().__post_init__()
        check_ranges("ppo", self, {"log_std_held": FINITE}, optional=("log_std_held",))


def _latent_env_config() -> Any:
    from hoi_agents.hierarchical.latent_env import LatentEnvConfig

    return LatentEnvConfig()


@dataclass(frozen=True)
class HOIRunConfig:
    """One training run of the hand-object policy over the frozen priors (paper 4.2)."""

    name: str = "hoi_paper"
    """Run name; run directories are ``<out>/<name>-<NNN>``."""
    kind: str = HOI_KIND
    """Always ``hoi``."""
    env: HOIEnvConfig = field(default_factory=HOIEnvConfig)
    """``FullBodyGrasp-v0`` and its kwargs (``object_name``, ``init``, ``noise``, ...)."""
    task_reward: dict[str, Any] = field(default_factory=dict)
    """Overrides of :class:`hoi_envs.task.rewards.HOIRewardConfig` fields (its defaults are
    the paper's)."""
    objects: tuple[str, ...] = ()
    """Objects to train on, assigned to the envs in turn (env ``k`` gets
    ``objects[k % len(objects)]``); empty: ``env.kwargs["object_name"]`` (the env's default)."""
    body_prior: str = "body"
    """Body prior: ``body`` (shipped) or a checkpoint / run folder."""
    hand_prior: str = "hand"
    """Hand prior: ``hand`` (shipped) or a checkpoint / run folder."""
    policy: Any = field(default_factory=_latent_env_config)
    """Action mode, low-level steps, target guidance, reward weights
    (:class:`hoi_agents.hierarchical.latent_env.LatentEnvConfig`)."""
    stages: StageConfig = field(default_factory=StageConfig)
    """Two-stage schedule."""
    ppo: HOIPPOConfig = field(default_factory=HOIPPOConfig)
    """PPO."""
    normalize_obs: bool = True
    """Running mean/std normalisation of the policy's observations (SB3 ``VecNormalize``),
    stored with every checkpoint."""
    obs_clip: float = 10.0
    """Clip of the normalised observations."""
    total_steps: int = 100_000_000
    """High-level steps to train (all envs together)."""
    checkpoint_every: int = 50
    """Write a checkpoint every this many PPO updates (0: only at the end)."""
    init_from: str = ""
    """A trained HOI policy (checkpoint zip, run folder or shipped folder) whose weights and
    observation normaliser initialise the new run's policy; its actions may be a leading part
    of the new ones (:mod:`hoi_agents.hierarchical.warm_start`). Empty: a fresh policy."""
    init_hold_still: bool = False
    """Start the policy holding still with the grasp closed (ours): after ``init_from`` (or
    on a fresh policy) the action head's rows of the held-target actions (residual hinges,
    wrist twist) start at zero and the finger blend's at +1 (fingers at the reference), all
    other rows as they are. Needs ``policy.residual_mode: hold`` and ``policy.finger_blend``.
    Measured from grasped starts (box): a policy's own latents with the arm held and the
    fingers at the reference scored 5.6-7.4 task reward per step against 1.7-2.4 for its
    learned residuals and blend; a leg started so learned to lift and carry."""
    imitate_episodes: int = 0
    """Episodes of the scripted grasp (:mod:`hoi_agents.hierarchical.scripted`) that a fresh
    run clones before PPO starts (:mod:`hoi_agents.hierarchical.imitate`; ours): the policy's
    mean action is fitted to the teacher's actions, its value to the teacher's returns, the
    observation normaliser to its observations. 0: no cloning. Needs ``policy`` with
    ``wrist_control``, ``finger_blend`` and ``residual_mode: hold`` (checked when the run
    starts: a loaded policy's baselines swap in other policy settings)."""
    imitate_epochs: int = 30
    """Passes over the teacher's transitions in the clone's fit."""
    imitate_noise: float = 0.0
    """Standard deviation of the Gaussian noise added to the teacher's actions while its
    episodes are rolled out, in action units (clipped to the bounds); the recorded labels are
    the teacher's clean actions (DART, Laskey et al. 2017; ours). A clone's small errors move
    it off the states a noise-free teacher visits, where it has no label; the noise shows the
    teacher recovering from such errors. The latents get none
    (:func:`~hoi_agents.hierarchical.imitate.collect_scripted`). Measured on the teacher of
    ``hoi_cpu_clone`` (box, mug, sphere, 10 seeds each): objects lifted 16 of 30 without
    noise, 16 at 0.05, 8 at 0.1, 0 at 0.2. Its clone at 0.05 (stage-1 grasp / grasp success
    over the four objects, validation seeds 20000-20019) scored 0.48 / 0.23 against 0.56 /
    0.24 without noise. 0: no noise."""
    imitate_dagger_episodes: int = 0
    """After the clone's fit, episodes in which the fitted policy acts and the scripted grasp
    labels every state it visits (DAgger, one round; ours); the fit is repeated on the
    teacher's and these transitions together. A clone drifts off the teacher's states and has
    no label there: in the states its own mistakes lead to, the round asks the teacher.
    0: no round."""
    seed: int = 0
    """Seed of SB3 and the envs."""
    device: str = "cpu"
    """Torch device."""

    def __post_init__(self) -> None:
        from hoi_agents.hierarchical.latent_env import LatentEnvConfig

        if self.kind != HOI_KIND:
            raise ValueError(f"kind must be {HOI_KIND!r}, got {self.kind!r}")
        if isinstance(self.policy, dict):
            object.__setattr__(self, "policy", from_mapping(LatentEnvConfig, self.policy, "policy",
                                                          "policy"))  # fmt: skip
        if not isinstance(self.policy, LatentEnvConfig):
            raise ValueError(f"policy must be a LatentEnvConfig mapping, got {self.policy!r}")
        if self.init_hold_still and not (self.policy.residual_mode == "hold"
                                         and self.policy.finger_blend):  # fmt: skip
            raise ValueError("init_hold_still needs policy.residual_mode 'hold' and "
                             "policy.finger_blend")  # fmt: skip
        if self.imitate_episodes < 0 or self.imitate_epochs < 1:
            raise ValueError(f"need imitate_episodes >= 0 and imitate_epochs >= 1, got "
                             f"{self.imitate_episodes}/{self.imitate_epochs}")  # fmt: skip
        if not 0.0 <= self.imitate_noise < float("inf"):
            raise ValueError(f"imitate_noise must be a finite standard deviation >= 0 (action "
                             f"units), got {self.imitate_noise}")  # fmt: skip
        if self.imitate_dagger_episodes < 0 or (self.imitate_dagger_episodes
                                                 and not self.imitate_episodes):  # fmt: skip
            raise ValueError(f"imitate_dagger_episodes must be >= 0 and needs imitate_episodes "
                             f"> 0, got {self.imitate_dagger_episodes}/"
                             f"{self.imitate_episodes}")  # fmt: skip
        if self.total_steps < 1 or self.checkpoint_every < 0 or self.obs_clip <= 0:
            raise ValueError(
                f"need total_steps >= 1, checkpoint_every >= 0, obs_clip > 0, got "
                f"{self.total_steps}/{self.checkpoint_every}/{self.obs_clip}"
            )

    replace = RunConfig.replace
