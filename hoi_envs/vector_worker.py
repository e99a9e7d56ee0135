"""The worker side of :class:`hoi_envs.vector.MultiEnvSubprocVecEnv`.

A worker steps its chunk of the environments in an SB3
:class:`~stable_baselines3.common.vec_env.DummyVecEnv` (so episode ends behave exactly as
SB3's) and hands back a step's results in two parts (:mod:`hoi_envs.vector_link`):

* the fixed-size arrays (observations, rewards, dones) written in place into the shared
  block of all envs' results (:class:`~hoi_envs.vector_link.SharedStepArrays`), in its own
  rows;
* the infos, pickled over its :class:`~hoi_envs.vector_link.Channel`, with the reset infos of
  the envs reset in the step only (the parent keeps the others).

The in-process worker (:class:`LocalWorker`) writes into the same arrays and returns its
infos without pickling.
"""

from __future__ import annotations

import multiprocessing as mp
import traceback
from collections.abc import Callable
from multiprocessing.synchronize import Semaphore
from typing import Any

import gymnasium as gym
import numpy as np
from stable_baselines3.common.vec_env import DummyVecEnv
from stable_baselines3.common.vec_env.base_vec_env import CloudpickleWrapper

from hoi_envs.vector_link import Channel, SharedStepArrays


class _ShallowCopiedInfos(list):
    """A ``DummyVecEnv``'s ``buf_infos`` whose deep copy copies each info dict, not its values.

    ``DummyVecEnv.step_wait`` returns ``deepcopy(buf_infos)`` so that later steps cannot
    change infos already returned. The envs of this project return a new info dict with new
    arrays at every step, so a copy of each dict (``DummyVecEnv`` adds keys to it) gives
    the same guarantee at a fraction of the cost (``tests/hoi_envs/test_vector.py`` compares
    the infos of a whole rollout with ``DummyVecEnv``'s).
    """

    def __deepcopy__(self, memo: dict) -> list[dict]:
        return [dict(info) for info in self]


def worker_vec_env(env_fns: list[Callable[[], gym.Env]]) -> DummyVecEnv:
    """A worker's ``DummyVecEnv`` over ``env_fns``, its infos copied per dict."""
    venv = DummyVecEnv(env_fns)
    venv.buf_infos = _ShallowCopiedInfos(venv.buf_infos)
    return venv


def step(venv: DummyVecEnv, arrays: SharedStepArrays, rows: range, actions: np.ndarray):
    """Step the worker's envs; arrays into ``arrays`` rows ``rows``, infos returned.

    Returns:
        ``(infos, resets)``: the step's infos and ``{local index: reset info}`` of the envs
        reset in this step.
    """
    venv.step_async(actions)
    obs, rewards, dones, infos = venv.step_wait()
    arrays.write(rows, obs, rewards, dones)
    return infos, {int(i): venv.reset_infos[i] for i in np.flatnonzero(dones)}


def handle(
    venv: DummyVecEnv, arrays: SharedStepArrays | None, rows: range, cmd: str, data: Any
) -> Any:
    """Execute one worker command on the worker's envs and return the reply."""
    if cmd == "step":
        return step(venv, arrays, rows, data)
    if cmd == "reset":
        venv._seeds, venv._options = list(data[0]), list(data[1])
        obs = venv.reset()
        arrays.write(rows, obs, np.zeros(len(rows)), np.zeros(len(rows), bool))
        return list(venv.reset_infos)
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


class WorkerError(RuntimeError):
    """A worker's command raised; the message carries the worker's traceback."""


class Failure:
    """The reply of a command that raised in a worker process: its traceback."""

    def __init__(self, traceback_text: str) -> None:
        self.traceback = traceback_text


def serve(conn: Any, parent_conn: Any, commands: Semaphore, replies: Semaphore,
          env_fns: CloudpickleWrapper, spin_s: float = 0.0) -> None:  # fmt: skip
    """Serve one worker's envs until ``close`` or the parent's end (a worker process's target).

    ``("attach", (block name, n_envs, rows))`` must come before the first ``reset`` or
    ``step``: the shared arrays of all ``n_envs`` envs and the rows of this worker's envs.
    A command that raises replies a :class:`Failure`.

    Args:
        conn: The worker's end of the pipe.
        parent_conn: The parent's end (closed here).
        commands: Released by the parent after each command.
        replies: Released here after each reply.
        env_fns: The constructors of the worker's envs.
        spin_s: Seconds to poll for the next command before sleeping (see ``Channel``).
    """
    parent_conn.close()
    parent = mp.parent_process()

    def parent_alive() -> bool:
        return parent is None or parent.is_alive()

    remote = Channel(conn, commands, replies, parent_alive, spin_s)
    venv = worker_vec_env(env_fns.var)
    arrays, rows = None, range(0)
    try:
        while True:
            try:
                cmd, data = remote.recv()
            except (EOFError, KeyboardInterrupt):
                break
            try:
                if cmd == "attach":
                    name, n_envs, rows = data
                    arrays = SharedStepArrays(n_envs, venv.observation_space, name=name)
                    reply = None
                else:
                    reply = handle(venv, arrays, rows, cmd, data)
            except Exception:  # sent to the parent, which raises it
                reply = Failure(traceback.format_exc())
            try:
                remote.send(reply)
            except Exception:  # e.g. an attribute that does not pickle
                remote.send(Failure(traceback.format_exc()))
            if cmd == "close":
                break
    finally:
        venv.close()
        if arrays is not None:
            arrays.close()
        remote.close()


class LocalWorker:
    """The in-process worker: the pipe interface of a remote, executed on ``send``."""

    def __init__(self, env_fns: list[Callable[[], gym.Env]]) -> None:
        self.venv = worker_vec_env(env_fns)
        self.arrays: SharedStepArrays | None = None
        self.rows = range(0)
        self._reply: Any = None

    def attach(self, arrays: SharedStepArrays, rows: range) -> None:
        """Write the steps' arrays into rows ``rows`` of ``arrays`` (this process's block)."""
        self.arrays, self.rows = arrays, rows

    def send(self, msg: tuple[str, Any]) -> None:
        """Execute the command now; its reply waits for :meth:`recv`."""
        cmd, data = msg
        self._reply = handle(self.venv, self.arrays, self.rows, cmd, data)
        if cmd == "close":
            self.venv.close()

    def recv(self) -> Any:
        """The last command's reply."""
        reply, self._reply = self._reply, None
        return reply

    def close(self) -> None:
        """Nothing to close (the envs close with the ``close`` command)."""
