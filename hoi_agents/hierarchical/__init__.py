"""The hand-object policy: a latent-action env over the frozen body and hand priors."""

from hoi_agents.hierarchical.latent_env import LatentEnvConfig, LatentGraspEnv

__all__ = ["LatentEnvConfig", "LatentGraspEnv"]
