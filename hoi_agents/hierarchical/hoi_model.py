"""The hand-object policy's PPO model: its fixed log sigma, its observation normaliser, loading.

Used by the trainer (fresh models, resumed runs), by warm starts (the source policy) and by
the rollouts of a trained policy.
"""

from __future__ import annotations

from pathlib import Path

from stable_baselines3 import PPO
from stable_baselines3.common.vec_env import VecEnv, VecNormalize

from hoi_agents.training.checkpoint import latest_checkpoint


def freeze_log_std(model: PPO, fixed: bool) -> None:
    """Keep the policy's log sigma at its value (``fixed``): no gradient reaches it."""
    if fixed and hasattr(model.policy, "log_std"):
        model.policy.log_std.requires_grad_(False)  # Adam skips params whose grad stays None


def attach_normalizer(model: PPO, venv: VecEnv) -> None:
    """Share the observation statistics between env and model (saved with the model).

    NOTE: SB3 pickles every model attribute it does not exclude into the checkpoint zip, so
    ``model.obs_rms`` travels with the policy; a loaded model hands it back to a new env.
    """
    if isinstance(venv, VecNormalize):
        if getattr(model, "obs_rms", None) is not None:
            venv.obs_rms = model.obs_rms
        model.obs_rms = venv.obs_rms
    else:
        model.obs_rms = None


def load_hoi_model(path: str | Path, venv: VecEnv | None = None, device: str = "cpu") -> PPO:
    """A HOI checkpoint (zip, run folder: newest checkpoint, or shipped folder)."""
    path = Path(path)
    if path.is_dir():
        shipped = path / "checkpoint.zip"
        path = shipped if shipped.is_file() else latest_checkpoint(path)
    model = PPO.load(path, env=venv, device=device)
    cfg = getattr(model, "run_config", None) or {}
    freeze_log_std(model, bool(cfg.get("ppo", {}).get("fixed_log_std", True)))
    if venv is not None:
        attach_normalizer(model, venv)
    return model
