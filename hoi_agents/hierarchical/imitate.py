"""Behaviour cloning of the scripted grasp: a starting point for the high-level policy.

With ``imitate_episodes > 0`` (:class:`~hoi_agents.training.hoi_config.HOIRunConfig`, ours,
not the paper's) a fresh run first rolls out the scripted grasp of its action space
(:func:`~hoi_agents.hierarchical.scripted_target.scripted_teacher`: ``TargetGrasp`` with
``wrist_target``, else ``ScriptedGrasp``) in the run's own env settings (objects cycled, the
run's seed), then fits:

* the observation normaliser to the teacher's observations (when the run normalises them);
* the policy's mean action to the teacher's actions (mean squared error, the action
  space's bounds applied to the targets);
* the value net to the teacher episodes' discounted returns of the run's reward (so that
  PPO's first advantages do not come from an untrained critic and undo the clone).

With ``imitate_dagger_episodes > 0`` one DAgger round follows: the fitted policy acts for
that many episodes while the teacher labels every state it visits, and the fit is repeated on
both sets of transitions. The episodes are kept in the run folder as they are rolled out
(:func:`collect_scripted`), so a run killed in this phase resumes from them.

The teacher reads the grasp reference's world pose from the simulation; the policy sees it
only through its goal observations. ``ScriptedGrasp`` also keeps a phase and a frozen wrist
target that are not in the observation, so its clone is an average of it where those
differ; ``TargetGrasp`` decides from the state alone (what it holds is the env's wrist
target, in the observation). PPO then trains on from there. It exists because on the cpu
budget the policy never found the reach from the plain standing start by exploration
(stage-1 grasp 0 from the standing start after every leg), while the teacher reaches it in
some episodes.

With ``imitate_noise`` the teacher's episodes are rolled out with noisy actions and labelled
with its clean ones (DART), so the clone sees how the teacher recovers from small errors.

Measured on the cpu preset (1200 teacher episodes; stage-1 grasp / grasp success from the
standing start over the four objects, validation seeds 20000-20019): without noise 0.56 /
0.24, with noise 0.05 0.48 / 0.23. One DAgger round of 600 episodes (seeds 20000-20009)
lowered both: without noise from 0.625 / 0.225 to 0.525 / 0.225, with noise from 0.525 / 0.275
to 0.425 / 0.15. So the preset uses neither. Before ``TargetGrasp`` had margins on its blend
thresholds, every state a clone visited read as "closing" to it, and the
DAgger round lowered grasp success from 0.33 to 0.075.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path
from typing import Any, Final

import numpy as np
import torch as th
from stable_baselines3 import PPO
from stable_baselines3.common.vec_env import VecEnv, VecNormalize

from hoi_agents.hierarchical.hoi_env import load_priors, make_hoi_env
from hoi_agents.hierarchical.scripted_target import scripted_teacher
from hoi_envs.util.io import atomic_path

BC_BATCH_SIZE: Final[int] = 256
"""Minibatch size of the clone's fit (ours)."""
BC_LEARNING_RATE: Final[float] = 1e-3
"""Adam learning rate of the clone's fit (ours: a supervised fit, no PPO ratio to keep)."""
CHUNK_EPISODES: Final[int] = 50
"""Teacher episodes per file of the imitation cache (:func:`collect_scripted`; ours: about
a minute of rollouts on one core)."""


@dataclass
class Demonstrations:
    """Teacher transitions: raw observations, actions and discounted returns."""

    obs: np.ndarray
    actions: np.ndarray
    returns: np.ndarray
    episodes: int
    grasp_reached: int
    grasp_success: int


def discounted_returns(rewards: np.ndarray, gamma: float) -> np.ndarray:
    """``G_t = r_t + gamma G_{t+1}`` of one episode (no bootstrap after its last step)."""
    out = np.zeros(len(rewards), dtype=np.float64)
    g = 0.0
    for t in range(len(rewards) - 1, -1, -1):
        g = float(rewards[t]) + gamma * g
        out[t] = g
    return out


Actor = Callable[[np.ndarray], np.ndarray]
"""Raw observation -> action."""


def _rollouts(cfg: Any, ks: range, seed: int, actor: Actor | None, noise: float,
              envs: dict[Any, Any], priors: tuple[Any, Any]) -> Demonstrations:  # fmt: skip
    """Episodes ``ks`` of :func:`collect_scripted` (``envs``: per object, made on first use).

    With ``noise > 0`` (and no ``actor``), episode ``k`` steps the teacher's action plus
    Gaussian noise drawn from a generator seeded by ``(seed, k)`` on every action but the
    latents, and records the clean one. The latents are left out because the teacher's are
    zero, which the env's projection onto the unit spheres keeps at zero, while any noise
    there projects to a unit latent in a random direction: a different skill at every
    decision, not a small error.
    """
    objects = list(cfg.objects) or [None]
    stage = 1 if cfg.stages.two_stage else 2
    obs_l, act_l, ret_l = [], [], []
    reached = success = 0
    for k in ks:
        name = objects[k % len(objects)]
        if name not in envs:
            extra = {"object_name": name} if name is not None else {}
            envs[name] = make_hoi_env(cfg, priors, **extra)
            envs[name].set_stage(stage)
        env = envs[name]
        obs, info = env.reset(seed=seed + k)
        teacher = scripted_teacher(env)
        lo, hi = env.action_space.low, env.action_space.high
        rng = np.random.default_rng([seed, k])
        n_z = env.body_prior.latent_dim + env.hand_prior.latent_dim
        rewards = []
        while True:
            a = np.clip(teacher(obs), lo, hi)
            obs_l.append(obs)
            act_l.append(a)
            if actor is not None:
                a = np.clip(actor(obs), lo, hi)
            elif noise > 0:
                a = a.copy()
                a[n_z:] = np.clip(a[n_z:] + rng.normal(0.0, noise, len(a) - n_z), lo[n_z:],
                                  hi[n_z:])  # fmt: skip
            obs, r, terminated, truncated, info = env.step(a)
            rewards.append(r)
            if terminated or truncated:
                break
        ret_l.append(discounted_returns(np.asarray(rewards), cfg.ppo.gamma))
        reached += int(info["grasp_reached"])
        success += int(info["grasp_success"])
    return Demonstrations(np.asarray(obs_l, dtype=np.float32), np.asarray(act_l, np.float32),
                          np.concatenate(ret_l).astype(np.float32), len(ks), reached,
                          success)  # fmt: skip


def save_demonstrations(demos: Demonstrations, path: str | Path) -> Path:
    """Write ``demos`` to ``path`` (``.npz``) atomically; returns the path."""
    path = Path(path)
    counts = np.array([demos.episodes, demos.grasp_reached, demos.grasp_success])
    with atomic_path(path) as tmp:
        np.savez(tmp, obs=demos.obs, actions=demos.actions, returns=demos.returns, counts=counts)
    return path


def load_demonstrations(path: str | Path) -> Demonstrations:
    """Read a file of :func:`save_demonstrations`.

    Raises:
        ValueError: The file is not one (names the file and what is missing or wrong).
    """
    try:
        with np.load(path) as data:
            obs, actions, returns = data["obs"], data["actions"], data["returns"]
            episodes, reached, success = (int(x) for x in data["counts"])
    except (OSError, KeyError, ValueError) as err:
        raise ValueError(f"{path}: not a teacher-episode file of the imitation cache "
                         f"({err})") from err  # fmt: skip
    if not (len(obs) == len(actions) == len(returns)):
        raise ValueError(f"{path}: obs, actions and returns differ in length "
                         f"({len(obs)}, {len(actions)}, {len(returns)})")  # fmt: skip
    return Demonstrations(obs, actions, returns, episodes, reached, success)


def _concat(parts: list[Demonstrations]) -> Demonstrations:
    return Demonstrations(np.concatenate([p.obs for p in parts]),
                          np.concatenate([p.actions for p in parts]),
                          np.concatenate([p.returns for p in parts]),
                          sum(p.episodes for p in parts), sum(p.grasp_reached for p in parts),
                          sum(p.grasp_success for p in parts))  # fmt: skip


def _chunk_path(cache_dir: str | Path, seed: int, noise: float, ks: range) -> Path:
    """The cache file of episodes ``ks`` (the noise level in its name when there is one)."""
    tag = f"seed{seed}" + (f"_noise{noise:g}" if noise > 0 else "")
    return Path(cache_dir) / f"{tag}_{ks.start:06d}-{ks.stop:06d}.npz"


def _chunk(cfg: Any, ks: range, seed: int, actor: Actor | None, noise: float,
           envs: dict[Any, Any], priors: tuple[Any, Any],
           path: Path | None) -> Demonstrations:  # fmt: skip
    """Episodes ``ks`` (:func:`_rollouts`), saved to ``path`` when there is one."""
    part = _rollouts(cfg, ks, seed, actor, noise, envs, priors)
    if path is not None:
        save_demonstrations(part, path)
    return part


_WORKER: dict[str, Any] = {}
"""A collection worker process's priors and envs (:func:`_worker_chunk`)."""


def _worker_chunk(cfg: Any, ks: range, seed: int, noise: float,
                  path: Path | None) -> Demonstrations:  # fmt: skip
    """:func:`_chunk` in a worker process of :func:`collect_scripted` (no actor).

    The process loads the priors once and keeps its envs for its later chunks.
    """
    if "priors" not in _WORKER:
        th.set_num_threads(1)
        _WORKER["priors"] = load_priors(cfg)
        _WORKER["envs"] = {}
    return _chunk(cfg, ks, seed, None, noise, _WORKER["envs"], _WORKER["priors"], path)


def collect_scripted(cfg: Any, episodes: int, seed: int, actor: Actor | None = None,
                     cache_dir: str | Path | None = None,
                     workers: int = 1) -> Demonstrations:  # fmt: skip
    """Roll out the scripted grasp for ``episodes`` episodes in the run's env settings.

    Objects are cycled as over the run's envs; episode ``k`` resets with ``seed + k`` at the
    stage the run starts in (1 with ``stages.two_stage``, else 2). The teacher is
    :func:`~hoi_agents.hierarchical.scripted_target.scripted_teacher` of the env's action
    space. With ``cfg.imitate_noise`` the stepped action is the teacher's plus Gaussian noise
    and the recorded label the teacher's own (DART: the teacher is shown the states a
    slightly wrong policy reaches, and how it recovers from them). With an ``actor`` (raw
    observation -> action) the actor's actions are stepped and the teacher, called on every
    state as if it acted, only labels them (DAgger); the returns are then the actor's.

    With a ``cache_dir`` every :data:`CHUNK_EPISODES` episodes are written there
    (:func:`save_demonstrations`, named by ``seed``, the noise level and the episode range)
    as soon as they are done, and chunks already there are read instead of rolled out again:
    a run killed in its imitation phase loses at most one chunk per worker. The cache belongs
    to one run folder, whose config does not change; a DAgger chunk is the actor's, which a
    restarted run refits from the same teacher episodes and seed.

    ``workers > 1`` rolls the teacher's chunks out in that many processes (each loads the
    priors once); every episode depends on its seed alone, so the result is the same as with
    one. An ``actor`` runs in this process.
    """
    noise = cfg.imitate_noise if actor is None else 0.0
    chunks = [range(start, min(start + CHUNK_EPISODES, episodes))
              for start in range(0, episodes, CHUNK_EPISODES)]  # fmt: skip
    paths = [None if cache_dir is None else _chunk_path(cache_dir, seed, noise, ks)
             for ks in chunks]  # fmt: skip
    parts: dict[int, Demonstrations] = {i: load_demonstrations(path)
                                        for i, path in enumerate(paths)
                                        if path is not None and path.is_file()}  # fmt: skip
    todo = [i for i in range(len(chunks)) if i not in parts]
    if todo and actor is None and workers > 1:
        import multiprocessing as mp

        from hoi_envs.vector import default_start_method

        with mp.get_context(default_start_method()).Pool(min(workers, len(todo))) as pool:
            jobs = {i: pool.apply_async(_worker_chunk, (cfg, chunks[i], seed, noise, paths[i]))
                    for i in todo}  # fmt: skip
            parts.update({i: job.get() for i, job in jobs.items()})
    elif todo:
        priors = load_priors(cfg)
        envs: dict[Any, Any] = {}
        try:
            for i in todo:
                parts[i] = _chunk(cfg, chunks[i], seed, actor, noise, envs, priors, paths[i])
        finally:
            for env in envs.values():
                env.close()
    return _concat([parts[i] for i in range(len(chunks))])


def _normalise(venv: VecEnv, obs: np.ndarray) -> np.ndarray:
    return venv.normalize_obs(obs) if isinstance(venv, VecNormalize) else obs


def fit_clone(model: PPO, obs: np.ndarray, actions: np.ndarray, returns: np.ndarray | None,
              epochs: int, seed: int = 0) -> dict[str, float]:  # fmt: skip
    """Fit ``model``'s policy mean to ``actions`` and its value to ``returns`` (MSE).

    ``obs`` as the policy sees them (normalised). Only the actor (shared extractor, policy
    MLP, action head) and the critic (value MLP, value head) are trained, each with its own
    Adam; ``log_std`` is left as it is. ``returns=None`` fits the actor alone and leaves the
    critic as it is (targets equal to the critic's own values would not: Adam scales the
    near-zero gradients of a near-zero loss up to full steps, and the critic drifts).

    Returns:
        ``{"action_mse_first", "action_mse", "value_mse_first", "value_mse"}``: the mean
        epoch losses of the first and the last epoch (no value keys without ``returns``).
    """
    pol = model.policy
    dev = pol.device
    x = th.as_tensor(obs, dtype=th.float32, device=dev)
    y = th.as_tensor(actions, dtype=th.float32, device=dev)
    g = None if returns is None else th.as_tensor(returns, dtype=th.float32, device=dev)
    actor = [*pol.mlp_extractor.policy_net.parameters(), *pol.action_net.parameters()]
    critic = [*pol.mlp_extractor.value_net.parameters(), *pol.value_net.parameters()]
    opt_a = th.optim.Adam(actor, lr=BC_LEARNING_RATE)
    opt_v = th.optim.Adam(critic, lr=BC_LEARNING_RATE)
    gen = th.Generator().manual_seed(seed)
    history: list[tuple[float, float]] = []
    pol.set_training_mode(True)
    for _ in range(epochs):
        perm = th.randperm(len(x), generator=gen)
        la = lv = 0.0
        for start in range(0, len(x), BC_BATCH_SIZE):
            idx = perm[start : start + BC_BATCH_SIZE]
            features = pol.extract_features(x[idx], pol.pi_features_extractor)
            mean = pol.action_net(pol.mlp_extractor.forward_actor(features))
            loss = loss_a = th.mean((mean - y[idx]) ** 2)
            opt_a.zero_grad()
            if g is not None:
                vf_features = pol.extract_features(x[idx], pol.vf_features_extractor)
                value = pol.value_net(pol.mlp_extractor.forward_critic(vf_features)).squeeze(-1)
                loss_v = th.mean((value - g[idx]) ** 2)
                loss = loss_a + loss_v
                opt_v.zero_grad()
            loss.backward()
            opt_a.step()
            n = len(idx) / len(x)
            la += loss_a.item() * n
            if g is not None:
                opt_v.step()
                lv += loss_v.item() * n
        history.append((la, lv))
    pol.set_training_mode(False)
    out = {"action_mse_first": history[0][0], "action_mse": history[-1][0]}
    if g is not None:
        out.update(value_mse_first=history[0][1], value_mse=history[-1][1])
    return out


def imitate_scripted(model: PPO, cfg: Any, venv: VecEnv,
                     cache_dir: str | Path | None = None) -> dict[str, Any]:  # fmt: skip
    """Clone the scripted grasp into a fresh run's ``model`` (module docstring).

    ``cache_dir``: where the teacher (and DAgger) episodes are kept (:func:`collect_scripted`).

    Returns:
        What was done: episodes, transitions, the teacher's grasp and success counts, and
        the fit's losses (:func:`fit_clone`).
    """
    demos = collect_scripted(cfg, cfg.imitate_episodes, cfg.seed + 1_000_000,
                             cache_dir=cache_dir, workers=cfg.env.n_workers)  # fmt: skip
    if isinstance(venv, VecNormalize):
        venv.obs_rms.update(demos.obs.astype(np.float64))
        model.obs_rms = venv.obs_rms
    losses = fit_clone(model, _normalise(venv, demos.obs), demos.actions, demos.returns,
                       cfg.imitate_epochs, cfg.seed)  # fmt: skip
    out = {"episodes": demos.episodes, "transitions": len(demos.obs),
           "teacher_grasp_reached": demos.grasp_reached,
           "teacher_grasp_success": demos.grasp_success, **losses}  # fmt: skip
    if cfg.imitate_dagger_episodes:

        def actor(obs: np.ndarray) -> np.ndarray:
            action, _ = model.predict(_normalise(venv, obs[None]), deterministic=True)
            return action[0]

        own = collect_scripted(cfg, cfg.imitate_dagger_episodes, cfg.seed + 2_000_000, actor,
                               cache_dir)  # fmt: skip
        obs = np.concatenate([demos.obs, own.obs])
        actions = np.concatenate([demos.actions, own.actions])
        returns = np.concatenate([demos.returns, own.returns])
        losses = fit_clone(model, _normalise(venv, obs), actions, returns, cfg.imitate_epochs,
                           cfg.seed + 1)  # fmt: skip
        out["dagger"] = {"episodes": own.episodes, "transitions": len(own.obs),
                         "clone_grasp_reached": own.grasp_reached,
                         "clone_grasp_success": own.grasp_success, **losses}  # fmt: skip
    return out
