"""Latent skill vectors: sampling on the unit hypersphere and a VecEnv wrapper that feeds them.

ASE (Peng et al. 2022) conditions the low-level policy on a latent ``z`` drawn uniformly
from the unit hypersphere and holds it for a random number of steps (1..150) before
drawing a new one; the paper (§4.1) follows it. The wrapper appends ``z`` to every
observation so an unmodified SB3 ``MlpPolicy`` sees ``[obs, z]``.
"""

from __future__ import annotations

from typing import Any

import numpy as np
from gymnasium import spaces
from stable_baselines3.common.vec_env import VecEnv, VecEnvWrapper
from stable_baselines3.common.vec_env.base_vec_env import VecEnvObs, VecEnvStepReturn

#: Latent size of ASE's skill space (``latent_dim: 64`` in ASE's ``ase_humanoid.yaml``).
DEFAULT_LATENT_DIM = 64
#: Shortest latent holding time in policy steps (ASE ``latent_steps_min``).
DEFAULT_STEPS_MIN = 1
#: Longest latent holding time in policy steps (ASE ``latent_steps_max``).
DEFAULT_STEPS_MAX = 150


def sample_latents(n: int, dim: int, rng: np.random.Generator) -> np.ndarray:
    """Sample ``n`` latents uniformly on the unit hypersphere S^(dim-1).

    A standard Gaussian is rotation invariant, so normalising it gives the uniform
    distribution on the sphere.

    Args:
        n: Number of latents.
        dim: Latent dimension (>= 1).
        rng: Random generator.

    Returns:
        ``(n, dim)`` float32 array of unit-norm rows.
    """
    if dim < 1:
        raise ValueError(f"latent dim must be >= 1, got {dim}")
    z = rng.standard_normal((n, dim))
    norm = np.linalg.norm(z, axis=1, keepdims=True)
    # A zero draw has probability 0; guard anyway so the output is always unit norm.
    norm = np.where(norm < 1e-12, 1.0, norm)
    return (z / norm).astype(np.float32)


def normalize_latents(z: np.ndarray) -> np.ndarray:
    """Project latents (``(..., dim)``) onto the unit hypersphere (float32)."""
    z = np.asarray(z, dtype=np.float64)
    norm = np.linalg.norm(z, axis=-1, keepdims=True)
    return (z / np.maximum(norm, 1e-12)).astype(np.float32)


class LatentVecEnvWrapper(VecEnvWrapper):
    """Append a per-env latent skill ``z`` to the observation and resample it over time.

    Each env's latent is drawn at episode start and again after a holding time drawn
    uniformly from ``steps_min..steps_max`` (inclusive) policy steps.

    Observation: ``Box(obs_dim + dim)``, the env's flat Box observation followed by ``z``.
    The latent in the observation returned by ``step`` is the one the *next* action will
    be chosen with; :attr:`step_latents` is the one the *last* action was chosen with
    (use it for the encoder reward of the transition just taken).

    Terminal observations (``info["terminal_observation"]``) get the latent that was
    active during the final step appended, so SB3's timeout bootstrap evaluates
    ``V([s_T, z])`` with the right ``z``.

    Args:
        venv: Vectorised env with a flat ``Box`` observation space.
        dim: Latent dimension.
        steps_min: Shortest holding time (>= 1).
        steps_max: Longest holding time (>= steps_min).
        seed: Seed of the latent random generator (deterministic given the seed).
    """

    def __init__(
        self,
        venv: VecEnv,
        dim: int = DEFAULT_LATENT_DIM,
        steps_min: int = DEFAULT_STEPS_MIN,
        steps_max: int = DEFAULT_STEPS_MAX,
        seed: int | None = None,
    ) -> None:
        space = venv.observation_space
        if not isinstance(space, spaces.Box) or len(space.shape) != 1:
            raise TypeError(
                f"LatentVecEnvWrapper needs a flat Box observation space, got {space!r}"
            )
        if not 1 <= steps_min <= steps_max:
            raise ValueError(
                f"need 1 <= steps_min <= steps_max, got steps_min={steps_min}, "
                f"steps_max={steps_max}"
            )
        low = np.concatenate([space.low.astype(np.float32), -np.ones(dim, np.float32)])
        high = np.concatenate([space.high.astype(np.float32), np.ones(dim, np.float32)])
        super().__init__(venv, observation_space=spaces.Box(low, high, dtype=np.float32))
        self.dim = int(dim)
        self.steps_min = int(steps_min)
        self.steps_max = int(steps_max)
        self._rng = np.random.default_rng(seed)
        self._latents = np.zeros((self.num_envs, self.dim), np.float32)
        self._step_latents = np.zeros_like(self._latents)
        self._steps_left = np.zeros(self.num_envs, np.int64)

    @property
    def latents(self) -> np.ndarray:
        """Current latents, ``(n_envs, dim)`` (a copy): the ones the next action uses."""
        return self._latents.copy()

    @property
    def step_latents(self) -> np.ndarray:
        """Latents the last stepped action was chosen with, ``(n_envs, dim)`` (a copy)."""
        return self._step_latents.copy()

    @property
    def steps_left(self) -> np.ndarray:
        """Steps until each env's latent is resampled, ``(n_envs,)`` (a copy)."""
        return self._steps_left.copy()

    def seed(self, seed: int | None = None) -> Any:
        """Reseed the wrapped env and the latent generator."""
        self._rng = np.random.default_rng(seed)
        return self.venv.seed(seed)

    def _resample(self, env_idx: np.ndarray) -> None:
        if env_idx.size == 0:
            return
        self._latents[env_idx] = sample_latents(env_idx.size, self.dim, self._rng)
        self._steps_left[env_idx] = self._rng.integers(
            self.steps_min, self.steps_max + 1, size=env_idx.size
        )

    def _append(self, obs: np.ndarray) -> np.ndarray:
        return np.concatenate([np.asarray(obs, np.float32), self._latents], axis=-1)

    def reset(self) -> VecEnvObs:
        """Reset all envs and draw fresh latents for every env."""
        obs = self.venv.reset()
        # NOTE: VecEnvWrapper keeps its own empty `reset_infos`; forward the inner ones.
        self.reset_infos = list(self.venv.reset_infos)
        self._resample(np.arange(self.num_envs))
        return self._append(obs)

    def step_wait(self) -> VecEnvStepReturn:
        """Step, tag terminal observations with their latent, resample where due."""
        obs, rewards, dones, infos = self.venv.step_wait()
        self._step_latents = self._latents.copy()
        for i in np.flatnonzero(dones):
            term = infos[i].get("terminal_observation")
            if term is not None:
                infos[i]["terminal_observation"] = np.concatenate(
                    [np.asarray(term, np.float32), self._step_latents[i]]
                )
        self._steps_left -= 1
        self._resample(np.flatnonzero(dones | (self._steps_left <= 0)))
        self.reset_infos = list(self.venv.reset_infos)
        return self._append(obs), rewards, dones, infos
