"""How :class:`hoi_envs.vector.MultiEnvSubprocVecEnv` and its worker processes talk.

* :class:`SharedStepArrays`: the fixed-size step results of all envs (observations,
  rewards, dones) in one shared memory block; each worker writes its own rows in place.
* :class:`Channel`: pickled messages over a pipe, each announced by a semaphore.

NOTE: why semaphores. Linux wakes a process blocked reading a pipe or socket as a
synchronous hand-over from the writer and tends to run it on the writer's core (measured
on 2 cores: a worker woken by a pipe message ran on the parent's core in 92-99 % of lock-step
steps, so a step of both took the time of the two in series). A semaphore wakes its waiter
without that hint, on an idle core (0 % on the same core, the two steps overlapping). So a
message is written to the pipe first and the semaphore released after it: the reader, waiting
on the semaphore, never waits on the pipe.
"""

from __future__ import annotations

import os
import pickle
import time
from collections.abc import Callable
from multiprocessing.shared_memory import SharedMemory
from multiprocessing.synchronize import Semaphore
from typing import Any

import numpy as np
from gymnasium import spaces
from stable_baselines3.common.vec_env.util import obs_space_info

_ALIGN = 64
"""Byte alignment of each array in the shared block (one cache line)."""


class SharedStepArrays:
    """Observations, rewards and dones of all envs in one shared memory block.

    Layout: one ``(n_envs, *shape)`` array per observation key (SB3's ``obs_space_info``
    keys: ``None`` for a ``Box``), then ``rewards`` (``float32``, as ``DummyVecEnv``) and
    ``dones`` (``bool``), each starting on a 64-byte boundary.

    Args:
        n_envs: Number of environments (rows).
        observation_space: One env's observation space.
        name: The block to attach to; ``None`` creates (and owns) a new one.
    """

    def __init__(self, n_envs: int, observation_space: spaces.Space, name: str | None = None):
        keys, shapes, dtypes = obs_space_info(observation_space)
        fields = [(("obs", k), (n_envs, *shapes[k]), np.dtype(dtypes[k])) for k in keys]
        fields += [(("rewards", None), (n_envs,), np.dtype(np.float32)),
                   (("dones", None), (n_envs,), np.dtype(bool))]  # fmt: skip
        offsets, size = [], 0
        for _, shape, dtype in fields:
            offsets.append(size)
            size += -(-int(np.prod(shape)) * dtype.itemsize // _ALIGN) * _ALIGN
        self.owner = name is None
        self.shm = SharedMemory(name=name, create=self.owner, size=max(size, 1))
        views = {
            field: np.ndarray(shape, dtype, buffer=self.shm.buf, offset=off)
            for (field, shape, dtype), off in zip(fields, offsets, strict=True)
        }
        self.rewards: np.ndarray = views.pop(("rewards", None))
        self.dones: np.ndarray = views.pop(("dones", None))
        self.obs: dict[Any, np.ndarray] = {k: views[("obs", k)] for k in keys}
        self.n_envs = n_envs
        self.observation_space = observation_space

    @property
    def name(self) -> str:
        """The block's name (to attach to it from another process)."""
        return self.shm.name

    def write(self, rows: range, obs: Any, rewards: np.ndarray, dones: np.ndarray) -> None:
        """Store a worker's step results (``DummyVecEnv`` output) in rows ``rows``."""
        if isinstance(obs, tuple):
            parts = dict(enumerate(obs))
        else:
            parts = obs if isinstance(obs, dict) else {None: obs}
        for key, array in self.obs.items():
            array[rows.start : rows.stop] = parts[key]
        self.rewards[rows.start : rows.stop] = rewards
        self.dones[rows.start : rows.stop] = dones

    def close(self) -> None:
        """Drop the views and detach; the creator also removes the block."""
        self.obs, self.rewards, self.dones = {}, np.empty(0), np.empty(0)
        self.shm.close()
        if self.owner:
            self.shm.unlink()


QUEUED_BYTES = 64 * 1024
"""Largest message written before its semaphore is released. A pipe holds ~200 kB (Linux's
default socket buffer) before a write blocks until the reader reads; a larger message
releases the semaphore first, so that its reader is reading while it is written."""

POLL_S = 1.0
"""Seconds between checks that the other end is alive while waiting for a message."""


class Channel:
    """One end of a parent-worker link: pickled messages over a pipe, announced by semaphores.

    Args:
        conn: This end of a ``multiprocessing.Pipe``.
        incoming: Released by the other end after each message it sends here.
        outgoing: Released here after each message sent to the other end.
        peer_alive: Whether the other end still runs (asked every :data:`POLL_S` of waiting).
        spin_s: Seconds to poll for a message before sleeping until it comes (0: sleep at
            once). A sleeping process is woken in tens of microseconds; polling spends
            the core meanwhile, yielding it to any other process that is ready to run.
    """

    def __init__(self, conn: Any, incoming: Semaphore, outgoing: Semaphore,
                 peer_alive: Callable[[], bool], spin_s: float = 0.0) -> None:  # fmt: skip
        self.conn = conn
        self.incoming = incoming
        self.outgoing = outgoing
        self.peer_alive = peer_alive
        self.spin_s = spin_s

    def send(self, obj: Any) -> None:
        """Send ``obj`` (pickled)."""
        data = pickle.dumps(obj, protocol=pickle.HIGHEST_PROTOCOL)
        if len(data) <= QUEUED_BYTES:
            self.conn.send_bytes(data)
            self.outgoing.release()
        else:
            self.outgoing.release()
            self.conn.send_bytes(data)

    def recv(self) -> Any:
        """The next message.

        Raises:
            EOFError: The other end stopped before sending one.
        """
        if self.spin_s > 0:
            deadline = time.perf_counter() + self.spin_s
            while not self.incoming.acquire(False):
                if time.perf_counter() > deadline:
                    break
                # NOTE: a busy machine (another process on one of two cores) runs the peer
                # on this core: yielding lets it run. Pure polling made 2 workers 0.37-0.61x
                # one there, yielding 0.68-0.92x (same runs); an idle core returns at once.
                os.sched_yield()
            else:
                return pickle.loads(self.conn.recv_bytes())
        while not self.incoming.acquire(timeout=POLL_S):
            if not self.peer_alive():
                raise EOFError("the other end of the channel is gone")
        return pickle.loads(self.conn.recv_bytes())

    def close(self) -> None:
        """Close this end of the pipe."""
        self.conn.close()
