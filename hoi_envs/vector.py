"""Vectorised environments that keep every core busy: several envs per worker process.

:func:`make_vec_env` is the one entry point::

    from hoi_envs.vector import make_vec_env

    venv = make_vec_env("hoi_envs:BodyPrior-v0", n_envs=16, n_workers=2, seed=0)

``n_workers`` workers each step ``n_envs / n_workers`` environments in turn
(:class:`MultiEnvSubprocVecEnv`): the first in this process, the others in worker
processes, so a step costs one round trip per extra worker instead of one per environment,
and with as many workers as free cores every core steps physics. Inside
a worker the environments run in an SB3 :class:`~stable_baselines3.common.vec_env.DummyVecEnv`,
so episode ends behave exactly as SB3's: the finished episode's last observation is in
``infos[i]["terminal_observation"]``, the env is reset at once and the reset's info goes to
``reset_infos``. Environments are built and seeded as SB3's ``make_vec_env`` does (env ``i``
gets ``seed + i``, a ``Monitor`` wrapper records episode returns), so the same seed gives
the same rollouts with any ``n_workers`` and ``vec_env_cls``.

Threads are not offered: ``mj_step`` releases the GIL but the feature and reward code of a
step (about a third of it) holds it, so threads cannot reach the scaling of processes.
"""

from __future__ import annotations

import multiprocessing as mp
from collections.abc import Callable, Sequence
from typing import Any

import gymnasium as gym
import numpy as np
from stable_baselines3.common.env_util import make_vec_env as sb3_make_vec_env
from stable_baselines3.common.vec_env import DummyVecEnv, SubprocVecEnv, VecEnv
from stable_baselines3.common.vec_env.base_vec_env import (
    CloudpickleWrapper,
    VecEnvIndices,
    VecEnvObs,
    VecEnvStepReturn,
)

VEC_ENV_CLASSES: tuple[str, ...] = ("auto", "dummy", "multi", "subproc")
"""``vec_env_cls`` choices of :func:`make_vec_env`:

* ``"auto"``: ``"dummy"`` for one worker (no inter-process cost), ``"multi"`` otherwise;
* ``"dummy"``: SB3's ``DummyVecEnv``, every env in this process;
* ``"multi"``: :class:`MultiEnvSubprocVecEnv`, ``n_workers`` processes with several envs each;
* ``"subproc"``: SB3's ``SubprocVecEnv``, one process per env (``n_workers`` must be 1 or
  ``n_envs``).
"""


def _handle(venv: DummyVecEnv, cmd: str, data: Any) -> Any:
    """Execute one worker command on the worker's envs and return the reply."""
    if cmd == "step":
        venv.step_async(data)
        obs, rewards, dones, infos = venv.step_wait()
        return obs, rewards, dones, infos, list(venv.reset_infos)
    if cmd == "reset":
        venv._seeds, venv._options = list(data[0]), list(data[1])
        obs = venv.reset()
        return obs, list(venv.reset_infos)
    if cmd == "get_spaces":
        return venv.observation_space, venv.action_space
    if cmd == "get_attr":
        return venv.get_attr(data[0], data[1])
    if cmd == "has_attr":
        return venv.has_attr(data)
    if cmd == "set_attr":
        return venv.set_attr(data[0], data[1], data[2])
    if cmd == "env_method":
        name, args, kwargs, indices = data
        return venv.env_method(name, *args, indices=indices, **kwargs)
    if cmd == "is_wrapped":
        return venv.env_is_wrapped(data[0], data[1])
    if cmd == "render":
        return [env.render() for env in venv.envs]
    if cmd == "close":
        return None
    raise NotImplementedError(f"worker command {cmd!r} is not implemented")


def _worker(remote: Any, parent_remote: Any, env_fns: CloudpickleWrapper) -> None:
    """Serve one worker's envs (a ``DummyVecEnv``) over ``remote`` until ``close``."""
    parent_remote.close()
    venv = DummyVecEnv(env_fns.var)
    try:
        while True:
            try:
                cmd, data = remote.recv()
            except (EOFError, KeyboardInterrupt):
                break
            remote.send(_handle(venv, cmd, data))
            if cmd == "close":
                break
    finally:
        venv.close()
        remote.close()


class _LocalWorker:
    """The in-process worker: the pipe interface of a remote, executed on ``send``."""

    def __init__(self, env_fns: list[Callable[[], gym.Env]]) -> None:
        self.venv = DummyVecEnv(env_fns)
        self._reply: Any = None

    def send(self, msg: tuple[str, Any]) -> None:
        self._reply = _handle(self.venv, *msg)
        if msg[0] == "close":
            self.venv.close()

    def recv(self) -> Any:
        reply, self._reply = self._reply, None
        return reply

    def close(self) -> None:
        """Nothing to close (the envs close with the ``close`` command)."""


def _split(n: int, parts: int) -> list[range]:
    """``range(n)`` in ``parts`` contiguous chunks whose sizes differ by at most one."""
    size, extra = divmod(n, parts)
    out, start = [], 0
    for k in range(parts):
        stop = start + size + (k < extra)
        out.append(range(start, stop))
        start = stop
    return out


class MultiEnvSubprocVecEnv(VecEnv):
    """A ``VecEnv`` of ``n_workers`` processes, each stepping several environments.

    Env ``i`` lives in the worker whose contiguous chunk holds ``i`` (chunks differ in size
    by at most one). With ``local_worker`` the first worker's envs run in this process: it
    steps them while the other workers step theirs, instead of waiting on the pipes, so
    ``n_workers`` processes in all keep ``n_workers`` cores busy. Every ``VecEnv`` method
    (``get_attr``, ``env_method``, seeds and options of ``reset`` ...) addresses envs by
    their global index, as in SB3's ``SubprocVecEnv``.

    Args:
        env_fns: One constructor per environment.
        n_workers: Worker processes (``1 <= n_workers <= len(env_fns)``).
        start_method: ``multiprocessing`` start method; ``"forkserver"`` where available,
            else ``"spawn"`` (as SB3).
        local_worker: Run the first worker in this process (default).

    Raises:
        ValueError: ``n_workers`` out of range.
    """

    def __init__(
        self,
        env_fns: list[Callable[[], gym.Env]],
        n_workers: int = 2,
        start_method: str | None = None,
        local_worker: bool = True,
    ) -> None:
        n_envs = len(env_fns)
        if not 1 <= n_workers <= n_envs:
            raise ValueError(f"n_workers must be in [1, n_envs={n_envs}], got {n_workers}")
        if start_method is None:
            methods = mp.get_all_start_methods()
            start_method = "forkserver" if "forkserver" in methods else "spawn"
        ctx = mp.get_context(start_method)
        self.waiting = False
        self.closed = False
        self.chunks = _split(n_envs, n_workers)
        self._where = [(w, i - c.start) for w, c in enumerate(self.chunks) for i in c]
        self.remotes: list[Any] = []
        self.processes = []
        for w, chunk in enumerate(self.chunks):
            fns = [env_fns[i] for i in chunk]
            if w == 0 and local_worker:
                self.remotes.append(_LocalWorker(fns))
                continue
            remote, work_remote = ctx.Pipe()
            args = (work_remote, remote, CloudpickleWrapper(fns))
            proc = ctx.Process(target=_worker, args=args, daemon=True)
            proc.start()
            self.processes.append(proc)
            work_remote.close()
            self.remotes.append(remote)
        # NOTE: the local worker (index 0) computes on send: message it last when stepping.
        self._order = [*range(1, n_workers), 0]
        self.remotes[0].send(("get_spaces", None))
        observation_space, action_space = self.remotes[0].recv()
        super().__init__(n_envs, observation_space, action_space)

    @property
    def n_workers(self) -> int:
        """Number of worker processes."""
        return len(self.chunks)

    # ------------------------------------------------------------------ stepping
    def step_async(self, actions: np.ndarray) -> None:
        """Send each worker its envs' actions (the local worker steps them now, last)."""
        actions = np.asarray(actions)
        for w in self._order:
            chunk = self.chunks[w]
            self.remotes[w].send(("step", actions[chunk.start : chunk.stop]))
        self.waiting = True

    def step_wait(self) -> VecEnvStepReturn:
        """Collect the workers' results, in env order."""
        results = [remote.recv() for remote in self.remotes]
        self.waiting = False
        obs = _concat_obs([r[0] for r in results])
        rewards = np.concatenate([r[1] for r in results])
        dones = np.concatenate([r[2] for r in results])
        infos = [info for r in results for info in r[3]]
        self.reset_infos = [info for r in results for info in r[4]]
        return obs, rewards, dones, infos

    def reset(self) -> VecEnvObs:
        """Reset every env (with the seeds and options set for this reset)."""
        for w in self._order:
            chunk = self.chunks[w]
            seeds = [self._seeds[i] for i in chunk]
            options = [self._options[i] for i in chunk]
            self.remotes[w].send(("reset", (seeds, options)))
        results = [remote.recv() for remote in self.remotes]
        self.reset_infos = [info for r in results for info in r[1]]
        self._reset_seeds()
        self._reset_options()
        return _concat_obs([r[0] for r in results])

    def close(self) -> None:
        """Stop the workers and close their envs."""
        if self.closed:
            return
        if self.waiting:
            for remote in self.remotes:
                remote.recv()
        for w in self._order:
            self.remotes[w].send(("close", None))
        for remote in self.remotes:
            try:
                remote.recv()
            except EOFError:
                pass
        for proc in self.processes:
            proc.join()
        for remote in self.remotes:
            remote.close()
        self.closed = True

    # ------------------------------------------------------------------ per-env access
    def _by_worker(self, indices: VecEnvIndices) -> list[tuple[int, list[int], list[int]]]:
        """``(worker, local indices, positions in the result)`` for the requested envs."""
        groups: dict[int, tuple[list[int], list[int]]] = {}
        for pos, i in enumerate(self._get_indices(indices)):
            w, local = self._where[i]
            groups.setdefault(w, ([], []))
            groups[w][0].append(local)
            groups[w][1].append(pos)
        return [(w, loc, pos) for w, (loc, pos) in groups.items()]

    def _gather(self, cmd: str, make: Callable[[list[int]], Any], indices: VecEnvIndices) -> list:
        groups = sorted(self._by_worker(indices), key=lambda g: g[0] == 0)
        for w, local, _ in groups:
            self.remotes[w].send((cmd, make(local)))
        out: list[Any] = [None] * sum(len(g[2]) for g in groups)
        for w, _, positions in groups:
            for pos, value in zip(positions, self.remotes[w].recv(), strict=True):
                out[pos] = value
        return out

    def get_attr(self, attr_name: str, indices: VecEnvIndices = None) -> list[Any]:
        """Attribute of each env (see ``VecEnv``)."""
        return self._gather("get_attr", lambda loc: (attr_name, loc), indices)

    def has_attr(self, attr_name: str) -> bool:
        """Whether every env has the attribute."""
        for w in self._order:
            self.remotes[w].send(("has_attr", attr_name))
        return all([remote.recv() for remote in self.remotes])

    def set_attr(self, attr_name: str, value: Any, indices: VecEnvIndices = None) -> None:
        """Set an attribute of each env (see ``VecEnv``)."""
        groups = sorted(self._by_worker(indices), key=lambda g: g[0] == 0)
        for w, local, _ in groups:
            self.remotes[w].send(("set_attr", (attr_name, value, local)))
        for w, _, _ in groups:
            self.remotes[w].recv()

    def env_method(
        self, method_name: str, *method_args, indices: VecEnvIndices = None, **method_kwargs
    ) -> list[Any]:
        """Call a method of each env (see ``VecEnv``)."""
        return self._gather(
            "env_method", lambda loc: (method_name, method_args, method_kwargs, loc), indices
        )

    def env_is_wrapped(
        self, wrapper_class: type[gym.Wrapper], indices: VecEnvIndices = None
    ) -> list[bool]:
        """Whether each env is wrapped with ``wrapper_class``."""
        return self._gather("is_wrapped", lambda loc: (wrapper_class, loc), indices)

    def get_images(self) -> Sequence[np.ndarray | None]:
        """``rgb_array`` frame of each env."""
        if self.render_mode != "rgb_array":
            return [None] * self.num_envs
        for w in self._order:
            self.remotes[w].send(("render", None))
        return [img for remote in self.remotes for img in remote.recv()]


def _concat_obs(parts: list[Any]) -> Any:
    """Concatenate per-worker observation batches (arrays, or dicts / tuples of arrays)."""
    first = parts[0]
    if isinstance(first, dict):
        return {k: np.concatenate([p[k] for p in parts]) for k in first}
    if isinstance(first, tuple):
        return tuple(np.concatenate([p[k] for p in parts]) for k in range(len(first)))
    return np.concatenate(parts)


def make_vec_env(
    env_id: str,
    n_envs: int,
    n_workers: int = 1,
    seed: int = 0,
    env_kwargs: dict | None = None,
    vec_env_cls: str = "auto",
) -> VecEnv:
    """``n_envs`` copies of ``env_id`` stepped by ``n_workers`` processes.

    Args:
        env_id: A registered id, e.g. ``"hoi_envs:BodyPrior-v0"``.
        n_envs: Number of environments (>= 1).
        n_workers: Worker processes (1: everything in this process); at most ``n_envs``.
            Use one per free core.
        seed: Env ``i`` is reset with ``seed + i`` on the first ``reset()``.
        env_kwargs: Keyword arguments of every env's constructor (``gym.make``).
        vec_env_cls: One of :data:`VEC_ENV_CLASSES`.

    Returns:
        An SB3 ``VecEnv`` (each env wrapped in ``Monitor``).

    Raises:
        ValueError: Bad ``n_envs``, ``n_workers`` or ``vec_env_cls``.
    """
    if n_envs < 1:
        raise ValueError(f"n_envs must be >= 1, got {n_envs}")
    if not 1 <= n_workers <= n_envs:
        raise ValueError(f"n_workers must be in [1, n_envs={n_envs}], got {n_workers}")
    if vec_env_cls not in VEC_ENV_CLASSES:
        raise ValueError(f"vec_env_cls must be one of {VEC_ENV_CLASSES}, got {vec_env_cls!r}")
    if vec_env_cls == "auto":
        vec_env_cls = "dummy" if n_workers == 1 else "multi"
    if vec_env_cls == "subproc" and n_workers not in (1, n_envs):
        raise ValueError(
            f"vec_env_cls='subproc' runs one process per env: n_workers must be 1 or "
            f"n_envs={n_envs}, got {n_workers} (use 'multi' for several envs per worker)"
        )
    if vec_env_cls == "dummy" and n_workers != 1:
        raise ValueError(f"vec_env_cls='dummy' runs in this process: n_workers must be 1, "
                         f"got {n_workers}")  # fmt: skip
    cls: type[VecEnv] = {"dummy": DummyVecEnv, "subproc": SubprocVecEnv,
                         "multi": MultiEnvSubprocVecEnv}[vec_env_cls]  # fmt: skip
    vec_kwargs = {"n_workers": n_workers} if cls is MultiEnvSubprocVecEnv else None
    return sb3_make_vec_env(env_id, n_envs=n_envs, seed=seed, env_kwargs=env_kwargs,
                            vec_env_cls=cls, vec_env_kwargs=vec_kwargs)  # fmt: skip


__all__ = ["VEC_ENV_CLASSES", "MultiEnvSubprocVecEnv", "make_vec_env"]
