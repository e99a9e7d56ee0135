"""Agent discriminator transitions: per-rollout (s, s') collection and a FIFO replay buffer."""

from __future__ import annotations

from collections.abc import Sequence
from typing import Any

import numpy as np

#: Info key under which envs report discriminator features ``φ^D(s)`` (reset and step).
DISC_OBS_KEY = "disc_obs"


def info_vector(info: dict[str, Any], key: str, env_idx: int, where: str, needs: str) -> np.ndarray:
    """``info[key]`` as a flat float32 array; a :class:`KeyError` naming the env and ``needs``.

    Args:
        info: One env's step or reset info.
        key: The key to read.
        env_idx: The env's index (for the message).
        where: ``"step"`` or ``"reset"`` (for the message).
        needs: What the env must report, and why (the message's end).
    """
    if key not in info:
        raise KeyError(
            f"info[{key!r}] missing from env {env_idx}'s {where} info (keys: {sorted(info)}); "
            f"{needs}"
        )
    return np.asarray(info[key], dtype=np.float32).reshape(-1)


def _frame(info: dict[str, Any], key: str, env_idx: int, where: str) -> np.ndarray:
    needs = (f"the env must return its discriminator features φ^D(s) as a 1-D float array "
             f"under {key!r} from both reset() and step()")  # fmt: skip
    return info_vector(info, key, env_idx, where, needs)


class DiscObsCollector:
    """Build discriminator transitions per env step, aligned with SB3's rollout buffer.

    The env reports ``φ^D`` of the state it *arrived in*: ``info[disc_key]`` of a step is
    ``φ^D(s_{t+1})`` (on the last step of an episode: of the terminal state), and the reset
    info of an episode holds ``φ^D(s_0)``. The collector keeps the last ``history_len``
    frames per env and, for rollout step ``t`` and env ``i``, stores the transition
    ``[φ(s_{t-H+1}), …, φ(s_t), φ(s_{t+1})]`` at ``transitions[t, i]``, i.e. at the same
    ``(n_steps, n_envs)`` index as the action in ``RolloutBuffer``. On episode end the
    history restarts from the new episode's reset frame, so no transition spans two
    episodes; at an episode start the history is padded with copies of ``φ(s_0)`` (as ASE
    does for default resets).

    Args:
        n_envs: Number of envs.
        history_len: Frames before ``s'`` in a transition (1: ``(φ(s), φ(s'))``).
        disc_key: Info key of the features.
        cond_key: Info key of the encoder conditioning vector (None: no conditioning).
        cond_dim: Size of the conditioning vector.
    """

    def __init__(
        self,
        n_envs: int,
        history_len: int = 1,
        disc_key: str = DISC_OBS_KEY,
        cond_key: str | None = None,
        cond_dim: int = 0,
    ) -> None:
        if history_len < 1:
            raise ValueError(f"history_len must be >= 1, got {history_len}")
        self.n_envs = int(n_envs)
        self.history_len = int(history_len)
        self.disc_key = disc_key
        self.cond_key = cond_key if cond_dim else None
        self.cond_dim = int(cond_dim)
        self.feat_dim: int | None = None
        self._history: np.ndarray | None = None  # (n_envs, history_len, feat_dim)
        self.transitions = np.zeros((0, self.n_envs, 0), np.float32)
        self.cond = np.zeros((0, self.n_envs, self.cond_dim), np.float32)

    @property
    def started(self) -> bool:
        """Whether :meth:`start` has seen the reset frames."""
        return self._history is not None

    @property
    def transition_dim(self) -> int:
        """``(history_len + 1) * feat_dim`` (after :meth:`start`)."""
        if self.feat_dim is None:
            raise RuntimeError("DiscObsCollector.start() has not been called")
        return (self.history_len + 1) * self.feat_dim

    def start(self, reset_infos: Sequence[dict[str, Any]]) -> None:
        """Begin all episodes from the reset infos of a full ``VecEnv.reset()``."""
        frames = np.stack(
            [_frame(reset_infos[i], self.disc_key, i, "reset") for i in range(self.n_envs)]
        )
        self.feat_dim = frames.shape[1]
        self._history = np.repeat(frames[:, None, :], self.history_len, axis=1)

    def begin_rollout(self, n_steps: int) -> None:
        """Allocate storage for a rollout of ``n_steps`` steps per env."""
        if not self.started:
            raise RuntimeError("DiscObsCollector.start() must be called after the env reset")
        self.transitions = np.zeros((n_steps, self.n_envs, self.transition_dim), np.float32)
        self.cond = np.zeros((n_steps, self.n_envs, self.cond_dim), np.float32)

    def record(
        self,
        step: int,
        infos: Sequence[dict[str, Any]],
        dones: np.ndarray,
        reset_infos: Sequence[dict[str, Any]],
    ) -> None:
        """Store the transitions of rollout step ``step`` and advance the histories.

        Args:
            step: Rollout step index (row of the rollout buffer).
            infos: Step infos of all envs.
            dones: Episode-end flags (terminated or truncated) of all envs.
            reset_infos: Reset infos of the base VecEnv (read for envs that are done).
        """
        assert self._history is not None
        nxt = np.stack([_frame(infos[i], self.disc_key, i, "step") for i in range(self.n_envs)])
        if nxt.shape[1] != self.feat_dim:
            raise ValueError(
                f"info[{self.disc_key!r}] has {nxt.shape[1]} features, expected {self.feat_dim}"
            )
        self.transitions[step] = np.concatenate(
            [self._history.reshape(self.n_envs, -1), nxt], axis=1
        )
        if self.cond_key is not None:
            for i in range(self.n_envs):
                if self.cond_key not in infos[i]:
                    raise KeyError(
                        f"info[{self.cond_key!r}] (encoder conditioning, size {self.cond_dim}) "
                        f"missing from env {i}'s step info"
                    )
                self.cond[step, i] = np.asarray(infos[i][self.cond_key], np.float32).reshape(-1)
        self._history = np.concatenate([self._history[:, 1:], nxt[:, None]], axis=1)
        for i in np.flatnonzero(dones):
            first = _frame(reset_infos[i], self.disc_key, i, "reset")
            self._history[i] = first[None, :]


class TransitionReplay:
    """Fixed-capacity FIFO buffer of agent transitions with uniform sampling.

    Once full, each incoming transition replaces the oldest one with probability
    ``keep_prob`` (ASE ``amp_replay_keep_prob``; 1.0 keeps every new sample).

    Args:
        capacity: Maximum number of stored transitions.
        dim: Transition size.
        keep_prob: Probability of storing a new sample once the buffer is full.
    """

    def __init__(self, capacity: int, dim: int, keep_prob: float = 1.0) -> None:
        if capacity < 1:
            raise ValueError(f"replay capacity must be >= 1, got {capacity}")
        if not 0.0 < keep_prob <= 1.0:
            raise ValueError(f"keep_prob must be in (0, 1], got {keep_prob}")
        self.capacity = int(capacity)
        self.dim = int(dim)
        self.keep_prob = float(keep_prob)
        self._data = np.zeros((self.capacity, self.dim), np.float32)
        self._next = 0
        self._size = 0

    def __len__(self) -> int:
        return self._size

    def add(self, x: np.ndarray, rng: np.random.Generator | None = None) -> None:
        """Append ``x`` (``(n, dim)``), overwriting the oldest entries once full."""
        x = np.asarray(x, np.float32).reshape(-1, self.dim)
        if self._size == self.capacity and self.keep_prob < 1.0:
            rng = rng if rng is not None else np.random.default_rng()
            x = x[rng.random(x.shape[0]) < self.keep_prob]
        if x.shape[0] > self.capacity:
            x = x[-self.capacity :]
        n = x.shape[0]
        idx = (self._next + np.arange(n)) % self.capacity
        self._data[idx] = x
        self._next = int((self._next + n) % self.capacity)
        self._size = min(self.capacity, self._size + n)

    def sample(self, n: int, rng: np.random.Generator) -> np.ndarray:
        """Draw ``n`` stored transitions uniformly with replacement, ``(n, dim)``."""
        if self._size == 0:
            raise ValueError("cannot sample from an empty replay buffer")
        return self._data[rng.integers(0, self._size, size=n)].copy()

    def oldest_first(self) -> np.ndarray:
        """All stored transitions in insertion order (oldest first), ``(len, dim)``."""
        if self._size < self.capacity:
            return self._data[: self._size].copy()
        return np.concatenate([self._data[self._next :], self._data[: self._next]])
