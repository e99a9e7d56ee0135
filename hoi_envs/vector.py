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

A step's observations, rewards and dones come back through shared memory, its infos pickled
(:mod:`hoi_envs.vector_worker`); messages are announced by semaphores rather than by the
pipe itself, so that Linux runs each worker on its own core (:mod:`hoi_envs.vector_link`).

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
from stable_baselines3.common.vec_env.util import dict_to_obs

from hoi_envs.vector_link import Channel, SharedStepArrays
from hoi_envs.vector_worker import Failure, LocalWorker, WorkerError, serve

SPIN_S: float = 1e-3
"""Default polling time of :class:`MultiEnvSubprocVecEnv` before a wait sleeps. Sleeping and
being woken costs tens of microseconds per message on each side (more on a busy machine);
polling for up to 1 ms catches a lock-step reply or the next step's command awake. Measured
with 8 envs on a busy 2-core machine, in the same runs: 2 workers / 1 (HandPrior-v0) 1.39
and 1.12 at 1 ms, 1.27 and 1.03 at 0.3 ms, 1.35 and 1.07 at 3 ms; BodyPrior-v0 1.53 and
1.38 at 1 ms, 1.39 and 1.15 without polling."""

VEC_ENV_CLASSES: tuple[str, ...] = ("auto", "dummy", "multi", "subproc")
"""``vec_env_cls`` choices of :func:`make_vec_env`:

* ``"auto"``: ``"dummy"`` for one worker (no inter-process cost), ``"multi"`` otherwise;
* ``"dummy"``: SB3's ``DummyVecEnv``, every env in this process;
* ``"multi"``: :class:`MultiEnvSubprocVecEnv`, ``n_workers`` processes with several envs each;
* ``"subproc"``: SB3's ``SubprocVecEnv``, one process per env (``n_workers`` must be 1 or
  ``n_envs``).

The batched core (every env a world of one model stepped on a thread pool) is
:func:`hoi_envs.batched.make_batched_vec_env`.
"""


def default_start_method() -> str:
    """``"forkserver"`` where available, else ``"spawn"`` (as SB3's ``SubprocVecEnv``).

    Worker processes start from a clean interpreter either way: no copy of the parent's
    torch threads, GL contexts or open simulations.
    """
    return "forkserver" if "forkserver" in mp.get_all_start_methods() else "spawn"


def split_contiguous(n: int, parts: int) -> list[range]:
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
    their global index, as in SB3's ``SubprocVecEnv``. A command that raises in a worker
    process raises :class:`~hoi_envs.vector_worker.WorkerError` here, with the worker's
    traceback; one that raises in this process raises as such.

    Args:
        env_fns: One constructor per environment.
        n_workers: Worker processes (``1 <= n_workers <= len(env_fns)``).
        start_method: ``multiprocessing`` start method; default :func:`default_start_method`
            (``"forkserver"`` where available, else ``"spawn"``).
        local_worker: Run the first worker in this process (default).
        spin_s: Seconds each end polls for a message (this process for a step's results,
            a worker for its next command) before sleeping until it comes (default
            :data:`SPIN_S`; 0 sleeps at once).

    Raises:
        ValueError: ``n_workers`` out of range.
    """

    def __init__(
        self,
        env_fns: list[Callable[[], gym.Env]],
        n_workers: int = 2,
        start_method: str | None = None,
        local_worker: bool = True,
        spin_s: float = SPIN_S,
    ) -> None:
        n_envs = len(env_fns)
        if not 1 <= n_workers <= n_envs:
            raise ValueError(f"n_workers must be in [1, n_envs={n_envs}], got {n_workers}")
        ctx = mp.get_context(start_method or default_start_method())
        self.waiting = False
        self.closed = False
        self.chunks = split_contiguous(n_envs, n_workers)
        self._where = [(w, i - c.start) for w, c in enumerate(self.chunks) for i in c]
        self.remotes: list[Any] = []
        self.processes = []
        for w, chunk in enumerate(self.chunks):
            fns = [env_fns[i] for i in chunk]
            if w == 0 and local_worker:
                self.remotes.append(LocalWorker(fns))
                continue
            conn, work_conn = ctx.Pipe()
            commands, replies = ctx.Semaphore(0), ctx.Semaphore(0)
            args = (work_conn, conn, commands, replies, CloudpickleWrapper(fns), spin_s)
            proc = ctx.Process(target=serve, args=args, daemon=True)
            proc.start()
            self.processes.append(proc)
            work_conn.close()
            self.remotes.append(Channel(conn, replies, commands, proc.is_alive, spin_s))
        self._local = self.remotes[0] if local_worker else None
        # NOTE: the local worker (index 0) computes on send: message it last when stepping.
        self._order = [*range(1, n_workers), 0]
        self._remote_order = [w for w in self._order if self.remotes[w] is not self._local]
        self.remotes[0].send(("get_spaces", None))
        observation_space, action_space = self._recv(0)
        super().__init__(n_envs, observation_space, action_space)
        self.arrays = SharedStepArrays(n_envs, observation_space)
        for w in self._remote_order:
            self.remotes[w].send(("attach", (self.arrays.name, n_envs, self.chunks[w])))
        for w in self._remote_order:
            self._recv(w)
        if self._local is not None:
            self._local.attach(self.arrays, self.chunks[0])

    @property
    def n_workers(self) -> int:
        """Number of worker processes."""
        return len(self.chunks)

    def _recv(self, w: int) -> Any:
        """Worker ``w``'s reply; raises :class:`WorkerError` where its command raised."""
        reply = self.remotes[w].recv()
        if isinstance(reply, Failure):
            chunk = self.chunks[w]
            raise WorkerError(
                f"worker {w} (envs {chunk.start}..{chunk.stop - 1}) raised:\n{reply.traceback}"
            )
        return reply

    def _obs(self) -> VecEnvObs:
        """A copy of all envs' observations from the shared arrays."""
        return dict_to_obs(
            self.observation_space, {k: a.copy() for k, a in self.arrays.obs.items()}
        )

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
        infos: list[dict] = []
        for w, chunk in enumerate(self.chunks):
            worker_infos, resets = self._recv(w)
            infos.extend(worker_infos)
            for i, info in resets.items():
                self.reset_infos[chunk.start + i] = info
        self.waiting = False
        return self._obs(), self.arrays.rewards.copy(), self.arrays.dones.copy(), infos

    def reset(self) -> VecEnvObs:
        """Reset every env (with the seeds and options set for this reset)."""
        for w in self._order:
            chunk = self.chunks[w]
            seeds = [self._seeds[i] for i in chunk]
            options = [self._options[i] for i in chunk]
            self.remotes[w].send(("reset", (seeds, options)))
        self.reset_infos = [info for w in range(self.n_workers) for info in self._recv(w)]
        self._reset_seeds()
        self._reset_options()
        return self._obs()

    def close(self) -> None:
        """Stop the workers, close their envs and free the shared arrays."""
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
        self.arrays.close()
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
            for pos, value in zip(positions, self._recv(w), strict=True):
                out[pos] = value
        return out

    def get_attr(self, attr_name: str, indices: VecEnvIndices = None) -> list[Any]:
        """Attribute of each env (see ``VecEnv``)."""
        return self._gather("get_attr", lambda loc: (attr_name, loc), indices)

    def has_attr(self, attr_name: str) -> bool:
        """Whether every env has the attribute."""
        for w in self._order:
            self.remotes[w].send(("has_attr", attr_name))
        return all([self._recv(w) for w in range(self.n_workers)])

    def set_attr(self, attr_name: str, value: Any, indices: VecEnvIndices = None) -> None:
        """Set an attribute of each env (see ``VecEnv``)."""
        groups = sorted(self._by_worker(indices), key=lambda g: g[0] == 0)
        for w, local, _ in groups:
            self.remotes[w].send(("set_attr", (attr_name, value, local)))
        for w, _, _ in groups:
            self._recv(w)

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
        return [img for w in range(self.n_workers) for img in self._recv(w)]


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
    cls, vec_kwargs = vec_env_class(vec_env_cls, n_envs, n_workers)
    return sb3_make_vec_env(env_id, n_envs=n_envs, seed=seed, env_kwargs=env_kwargs,
                            vec_env_cls=cls, vec_env_kwargs=vec_kwargs)  # fmt: skip


def vec_env_class(
    vec_env_cls: str, n_envs: int, n_workers: int
) -> tuple[type[VecEnv], dict[str, Any] | None]:
    """The ``VecEnv`` class of a :data:`VEC_ENV_CLASSES` choice and its extra kwargs.

    ``cls(env_fns, **(kwargs or {}))`` steps ``n_envs`` thunks as :func:`make_vec_env` does.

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
    return cls, ({"n_workers": n_workers} if cls is MultiEnvSubprocVecEnv else None)


__all__ = ["SPIN_S", "VEC_ENV_CLASSES", "MultiEnvSubprocVecEnv", "default_start_method",
           "make_vec_env", "split_contiguous", "vec_env_class"]  # fmt: skip
