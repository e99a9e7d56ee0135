"""Measure what a trained skill prior learned: the figures the prior issue asks for.

Hand prior (``HandPrior-v0``):

* encoder alignment ``E[z . q(s, s')]`` of the trained policy on fresh latents, against an
  untrained policy (same config, fresh weights) scored by the same trained encoder;
* discriminator accuracy on agent transitions (``D < 0.5``) and demo transitions (``D > 0.5``);
* coverage: for each default finger synergy pose, the closest fingertip configuration the
  prior reaches over ``n_latents`` random latents (RMS over the 5 fingertips, cm).

Body prior (``BodyPrior-v0``):

* share of 10 s episodes in which the humanoid stays up;
* mean root-to-target (horizontal) and wrist-to-target distance at the start and at the end
  of every target window;
* mean style reward per episode, and the style-reward trend over training from the logs.

Both: end-to-end training samples/s and the time split between rollouts (simulation) and
network updates, from the run's logs.

Usage::

    python -m hoi_agents.report RUN_DIR [--latents 64] [--episodes 20] [--out FILE]
"""

from __future__ import annotations

import argparse
import csv
import json
import sys
from pathlib import Path
from typing import Any

import gymnasium as gym
import numpy as np
import torch as th

import hoi_envs  # noqa: F401  (registers the envs)
from hoi_agents.adversarial.latents import sample_latents
from hoi_agents.adversarial.style_rewards import style_reward
from hoi_agents.training.checkpoint import latest_checkpoint, load_checkpoint
from hoi_agents.training.prior import FrozenPrior
from hoi_envs.task.features import HAND_DISC_FEATURES_STRUCTURE
from hoi_envs.util.cli import make_parser

HAND_EPISODE_STEPS: int = 150
"""Steps (5 s) per latent in the hand report: one latent per episode, as ASE evaluates."""
BODY_EPISODE_STEPS: int = 300
"""Steps (10 s) per body episode: long enough for 2-4 target windows of 2-4 s each."""


def _fingertip_slice() -> slice:
    start = 0
    for name, size in HAND_DISC_FEATURES_STRUCTURE.items():
        if name == "fingertip_pos":
            return slice(start, start + size)
        start += size
    raise KeyError("fingertip_pos")  # pragma: no cover


def _scores(model, prev: np.ndarray, nxt: np.ndarray, z: np.ndarray, cond=None):
    """Discriminator probability and encoder alignment z . q for transitions."""
    disc = model.discriminator
    x = th.as_tensor(np.concatenate([prev, nxt], axis=1), dtype=th.float32)
    c = None if cond is None else th.as_tensor(cond, dtype=th.float32)
    with th.no_grad():
        logits, q = disc(x, c) if c is not None else disc(x)
    prob = th.sigmoid(logits.reshape(-1)).numpy()
    align = np.sum(q.numpy() * z, axis=1)
    return prob, align, logits.reshape(-1).numpy()


def _rollout(env, act, z: np.ndarray, steps: int, seed: int) -> dict[str, Any]:
    """Roll out one latent: (s, s') disc transitions, encoder conditions, infos, termination."""
    obs, info = env.reset(seed=seed)
    prev, nxt, cond, infos = [], [], [], []
    terminated = False
    for _ in range(steps):
        last = info["disc_obs"]
        obs, _, terminated, truncated, info = env.step(act(obs, z))
        prev.append(last)
        nxt.append(info["disc_obs"])
        cond.append(info.get("enc_cond", np.zeros(0)))
        infos.append(info)
        if terminated or truncated:
            break
    return {"prev": np.array(prev), "next": np.array(nxt), "cond": np.array(cond),
            "infos": infos, "terminated": bool(terminated)}  # fmt: skip


def _untrained_actor(run_dir: Path) -> FrozenPrior:
    """A fresh (untrained) policy of the same configuration, as ``(obs, z) -> action``."""
    from hoi_agents.cli.train import build_env, build_model
    from hoi_agents.training.config import config_from_dict

    cfg_path = run_dir / "config.yaml"
    import yaml

    cfg = config_from_dict(yaml.safe_load(cfg_path.read_text()), source=str(cfg_path))
    venv = build_env(cfg)
    model = build_model(cfg, venv, demo_source=None)
    return FrozenPrior(model)


def training_log_figures(run_dir: Path) -> dict[str, Any]:
    """samples/s, time split and reward trends from the run's progress.csv files."""
    rows: list[dict[str, str]] = []
    for path in sorted((run_dir / "logs").glob("seg-*/progress.csv")):
        with open(path, newline="", encoding="utf-8") as fh:
            rows += list(csv.DictReader(fh))

    def col(key: str) -> np.ndarray:
        return np.array([float(r[key]) for r in rows if r.get(key) not in (None, "")])

    out: dict[str, Any] = {"log_rows": len(rows)}
    if not rows:
        return out
    fps = col("time/fps")
    out["samples_per_s"] = float(fps[-1]) if fps.size else None
    parts = {k: col(f"time/{k}") for k in ("rollout_s", "ppo_update_s", "disc_update_s",
                                             "diversity_s", "relabel_s")}  # fmt: skip
    total = sum(float(v.sum()) for v in parts.values() if v.size)
    if total > 0:
        out["time_split"] = {k: float(v.sum()) / total for k, v in parts.items() if v.size}
    for key in ("reward/style", "reward/enc", "reward/task", "enc/alignment", "disc/agent_acc",
                "disc/demo_acc"):  # fmt: skip
        v = col(key)
        if v.size >= 2:
            k = max(1, v.size // 10)
            out[f"{key}_first10pct"] = float(v[:k].mean())
            out[f"{key}_last10pct"] = float(v[-k:].mean())
    return out


def hand_report(run_dir: Path, n_latents: int = 64, steps: int = HAND_EPISODE_STEPS,
                seed: int = 0) -> dict[str, Any]:  # fmt: skip
    """Alignment, discriminator accuracy and synergy coverage of a hand prior."""
    from hoi_envs.grasp.hand_poses import SYNERGY_POSES, synergy_matrix

    model = load_checkpoint(latest_checkpoint(run_dir))
    trained = FrozenPrior(model)
    untrained = _untrained_actor(run_dir)
    env = gym.make("hoi_envs:HandPrior-v0")
    rng = np.random.default_rng(seed)
    zs = sample_latents(n_latents, trained.latent_dim, rng)
    tips = _fingertip_slice()
    res: dict[str, Any] = {"kind": "hand", "latents": n_latents, "steps_per_latent": steps}
    for label, actor in (("trained", trained), ("untrained", untrained)):
        aligns, probs, reached = [], [], []
        for i, z in enumerate(zs):
            r = _rollout(env, actor, z, steps, seed + i)
            prob, align, _ = _scores(model, r["prev"], r["next"], np.tile(z, (len(r["prev"]), 1)))
            aligns.append(align)
            probs.append(prob)
            reached.append(r["next"][:, tips].reshape(-1, 5, 3))
        res[f"alignment_{label}"] = float(np.mean(np.concatenate(aligns)))
        res[f"disc_agent_accuracy_{label}"] = float(np.mean(np.concatenate(probs) < 0.5))
        if label == "trained":
            all_tips = np.concatenate(reached)
    # Demo accuracy on the demo source the run trained with.
    import yaml

    from hoi_agents.cli.train import make_demo_source
    from hoi_agents.training.config import config_from_dict

    cfg = config_from_dict(yaml.safe_load((run_dir / "config.yaml").read_text()))
    demo = make_demo_source(cfg)
    if demo is not None:
        x = demo.sample(4096, rng)
        half = x.shape[1] // 2
        prob, _, _ = _scores(
            model, x[:, :half], x[:, half:], np.zeros((len(x), trained.latent_dim))
        )
        res["disc_demo_accuracy"] = float(np.mean(prob > 0.5))
    # Coverage of each synergy pose's fingertip configuration.
    u = env.unwrapped
    targets = synergy_matrix(u.actuator_names)
    coverage = {}
    for name, pose in zip(SYNERGY_POSES, targets):
        u.reset(seed=0)
        q = u.data.qpos.copy()
        q[u._act_qpos] = np.clip(pose, u._ctrl_lo, u._ctrl_hi)
        u.set_state(q, np.zeros(u.model.nv))
        goal = u._disc_obs()[tips].reshape(5, 3)
        rms = np.sqrt(np.mean(np.sum((all_tips - goal) ** 2, axis=2), axis=1))
        coverage[name] = float(100.0 * rms.min())
    res["synergy_coverage_rms_cm"] = coverage
    res["synergy_coverage_max_cm"] = max(coverage.values())
    res.update(training_log_figures(run_dir))
    return res


def body_report(run_dir: Path, episodes: int = 20, steps: int = BODY_EPISODE_STEPS,
                seed: int = 0) -> dict[str, Any]:  # fmt: skip
    """Staying up, target distances per window and style reward of a body prior."""
    model = load_checkpoint(latest_checkpoint(run_dir))
    prior = FrozenPrior(model)
    env = gym.make("hoi_envs:BodyPrior-v0", max_episode_steps=steps)
    rng = np.random.default_rng(seed)
    up, style, root_start, root_end, wrist_start, wrist_end, lengths = [], [], [], [], [], [], []
    for ep in range(episodes):
        z = sample_latents(1, prior.latent_dim, rng)[0]
        r = _rollout(env, prior, z, steps, seed + ep)
        n = len(r["prev"])
        lengths.append(n)
        up.append(not r["terminated"] and n == steps)
        cond = r["cond"] if model.adversarial.disc.cond_dim else None
        _, _, logits = _scores(model, r["prev"], r["next"], np.tile(z, (n, 1)), cond)
        style.append(float(np.mean(style_reward(logits))))
        # Windows: consecutive steps with the same targets.
        infos = r["infos"]
        start = 0
        for t in range(1, n + 1):
            if t == n or not np.allclose(infos[t]["root_target"], infos[start]["root_target"]):
                c0, c1 = infos[start]["enc_cond"], infos[t - 1]["enc_cond"]
                root_start.append(np.linalg.norm(c0[:2]))
                root_end.append(np.linalg.norm(c1[:2]))
                wrist_start.append(np.linalg.norm(c0[3:]))
                wrist_end.append(np.linalg.norm(c1[3:]))
                start = t
    res = {
        "kind": "body",
        "episodes": episodes,
        "episode_s": steps / 30.0,
        "stay_up_share": float(np.mean(up)),
        "mean_episode_steps": float(np.mean(lengths)),
        "root_target_dist_start_m": float(np.mean(root_start)),
        "root_target_dist_end_m": float(np.mean(root_end)),
        "wrist_target_dist_start_m": float(np.mean(wrist_start)),
        "wrist_target_dist_end_m": float(np.mean(wrist_end)),
        "style_reward_mean": float(np.mean(style)),
    }
    res.update(training_log_figures(run_dir))
    return res


def build_parser() -> argparse.ArgumentParser:
    """The parser of ``python -m hoi_agents.report``."""
    p = make_parser("python -m hoi_agents.report", __doc__)
    p.add_argument("run_dir", type=Path, help="run directory of a hand or body prior")
    p.add_argument("--latents", type=int, default=64, help="hand prior: latents rolled out")
    p.add_argument("--episodes", type=int, default=20, help="body prior: episodes rolled out")
    p.add_argument("--out", type=Path, default=None, help="JSON file (default RUN_DIR/report.json)")
    return p


def main(argv: list[str] | None = None) -> int:
    """CLI entry point."""
    args = build_parser().parse_args(argv)
    import yaml

    cfg = yaml.safe_load((args.run_dir / "config.yaml").read_text())
    kind = cfg.get("kind")
    if kind == "hand":
        res = hand_report(args.run_dir, n_latents=args.latents)
    elif kind == "body":
        res = body_report(args.run_dir, episodes=args.episodes)
    else:
        print(f"error: {args.run_dir}/config.yaml has kind {kind!r}; expected hand or body",
              file=sys.stderr)  # fmt: skip
        return 2
    out = args.out or args.run_dir / "report.json"
    out.write_text(json.dumps(res, indent=2))
    print(json.dumps(res, indent=2))
    return 0


if __name__ == "__main__":
    sys.exit(main())
