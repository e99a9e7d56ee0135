import csv
import hashlib
import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pytest
import toy_adversarial_env as toy

from hoi_agents.cli.train import main
from hoi_agents.training.checkpoint import (
    atomic_save,
    latest_checkpoint,
    list_checkpoints,
    load_checkpoint,
    new_run_dir,
    read_best,
)
from hoi_agents.training.config_files import dump_config
from hoi_agents.training.prior import load_prior, resolve_checkpoint
from hoi_agents.training.run import resume_training, run_training

TOY_DIR = Path(toy.__file__).parent


def test_new_run_dir_never_reuses(tmp_path):
    a, b = new_run_dir(tmp_path, "x"), new_run_dir(tmp_path, "x")
    assert a.name == "x-000" and b.name == "x-001"


def test_smoke_training_end_to_end(tmp_path):
    cfg = toy.toy_config(total_steps=512)
    t0 = time.perf_counter()
    model, run_dir = run_training(cfg, tmp_path, progress_bar=False)
    rate = model.num_timesteps / (time.perf_counter() - t0)
    print(f"toy smoke: {rate:.0f} samples/s")
    assert model.num_timesteps == 512
    assert (run_dir / "config.yaml").is_file() and (run_dir / "learning_curves.png").is_file()
    ckpts = list_checkpoints(run_dir)
    assert len(ckpts) >= 2 and ckpts[-1].name == "ckpt_000000000512.zip"
    assert not list((run_dir / "checkpoints").glob(".*tmp"))
    assert list((run_dir / "logs" / "seg-000").glob("events.out.tfevents*"))
    with open(run_dir / "logs" / "seg-000" / "progress.csv") as fh:
        rows = list(csv.DictReader(fh))
    assert rows[-1]["disc/agent_acc"] != "" and rows[-1]["reward/style"] != ""
    # a second run never overwrites the first
    _, run2 = run_training(cfg.replace(total_steps=128), tmp_path, progress_bar=False)
    assert run2 != run_dir and list_checkpoints(run_dir) == ckpts

    prior = load_prior(run_dir)
    obs, z = np.random.default_rng(0).normal(size=(5, 4)), np.eye(8)[:5]
    actions = prior(obs, z)
    assert actions.shape == (5, 2)
    # NOTE: one row and a batch of five take different CPU matrix kernels (the BLAS blocks
    # by batch size), so float32 results agree to rounding, not bit for bit (seen: 1.9e-9).
    np.testing.assert_allclose(prior(obs[0], z[0]), actions[0], rtol=1e-6, atol=1e-7)
    # latents are normalised
    np.testing.assert_allclose(prior(obs, 3 * z), actions, rtol=1e-6, atol=1e-7)
    expected, _ = model.predict(np.concatenate([obs, z], 1).astype(np.float32), deterministic=True)
    np.testing.assert_allclose(actions, expected, rtol=1e-5, atol=1e-7)  # float32 nets


def test_atomic_save_replaces(tmp_path):
    cfg = toy.toy_config(total_steps=128, checkpoint_every=0)
    model, _ = run_training(cfg, tmp_path, progress_bar=False)
    target = tmp_path / "ck.zip"
    target.write_bytes(b"old")
    atomic_save(model, target)
    assert load_checkpoint(target).num_timesteps == 128
    assert sorted(p.name for p in tmp_path.iterdir() if p.is_file()) == ["ck.zip"]


def test_cli_rejects_wrong_kind(tmp_path, capsys):
    path = tmp_path / "c.yaml"
    dump_config(toy.toy_config(), path)
    assert main(["body", "--config", str(path), "--out", str(tmp_path)]) == 2
    assert "kind" in capsys.readouterr().err


def _sha(p: Path) -> str:
    return hashlib.sha256(p.read_bytes()).hexdigest()


def test_resume_after_kill(tmp_path):
    cfg = toy.toy_config(name="killme", total_steps=10**7, checkpoint_every=1)
    cfg_path = tmp_path / "cfg.yaml"
    dump_config(cfg, cfg_path)
    env = dict(
        os.environ, PYTHONPATH=os.pathsep.join([str(TOY_DIR), os.environ.get("PYTHONPATH", "")])
    )
    cmd = [sys.executable, "-m", "hoi_agents.cli.train", "hand", "--config", str(cfg_path),
           "--out", str(tmp_path / "runs"), "--no-progress-bar"]  # fmt: skip
    proc = subprocess.Popen(cmd, env=env, stdout=subprocess.DEVNULL, stderr=subprocess.PIPE)
    run_dir = tmp_path / "runs" / "killme-000"
    deadline = time.monotonic() + 90
    try:
        while not list_checkpoints(run_dir):
            assert proc.poll() is None, proc.stderr.read().decode()[-2000:]
            assert time.monotonic() < deadline, "no checkpoint within 90 s"
            time.sleep(0.05)
    finally:
        proc.send_signal(signal.SIGKILL)
        proc.wait()
    before = {p: _sha(p) for p in list_checkpoints(run_dir)}
    latest = latest_checkpoint(run_dir)
    t_ckpt = load_checkpoint(latest).num_timesteps
    per_update = cfg.ppo.n_steps * cfg.env.n_envs
    model = resume_training(run_dir, total_steps=t_ckpt + 2 * per_update)
    assert model.num_timesteps == t_ckpt + 2 * per_update
    with open(run_dir / "logs" / "seg-001" / "progress.csv") as fh:
        first = next(csv.DictReader(fh))
    assert int(float(first["time/total_timesteps"])) == t_ckpt + per_update
    assert {p: _sha(p) for p in before} == before  # earlier checkpoints untouched
    assert latest_checkpoint(run_dir).name == f"ckpt_{t_ckpt + 2 * per_update:012d}.zip"


def test_keep_best_checkpoint(tmp_path):
    cfg = toy.toy_config(total_steps=64 * 2 * 4, checkpoint_every=1, best_metric="enc/alignment")
    _, run_dir = run_training(cfg, tmp_path, progress_bar=False)
    best = read_best(run_dir)
    assert best["metric"] == "enc/alignment"
    with open(run_dir / "logs" / "seg-000" / "progress.csv") as fh:
        rows = list(csv.DictReader(fh))
    # Each checkpoint's window is the update just before it (checkpoint_every=1); the logs
    # hold the same updates (SB3 dumps an update's values after the next rollout).
    logged = [float(r["enc/alignment"]) for r in rows if r.get("enc/alignment")]
    assert best["value"] == pytest.approx(max(logged), abs=1e-6)
    ckpt = run_dir / "checkpoints" / best["checkpoint"]
    assert (run_dir / "checkpoints" / "best.zip").read_bytes() == ckpt.read_bytes()
    assert resolve_checkpoint(run_dir).name == "best.zip"  # load_prior prefers the best
    # Off by default: no best.zip.
    _, plain = run_training(cfg.replace(best_metric=None), tmp_path, progress_bar=False)
    assert read_best(plain) is None and resolve_checkpoint(plain) == latest_checkpoint(plain)


def test_keep_best_by_episode_length(tmp_path):
    cfg = toy.toy_config(
        total_steps=64 * 2 * 4, checkpoint_every=2, best_metric="rollout/ep_len_mean"
    )
    _, run_dir = run_training(cfg, tmp_path, progress_bar=False)
    assert read_best(run_dir)["value"] == pytest.approx(20.0)  # toy episodes last 20 steps


def test_a_resumed_run_records_its_own_config(tmp_path):
    # A run seeded with another run's checkpoint (a fine-tune) trains with and records the
    # config in its run folder, not the one stored in the checkpoint it starts from.
    cfg = toy.toy_config(name="source", total_steps=128, checkpoint_every=1)
    source, source_dir = run_training(cfg, tmp_path, progress_bar=False)
    seeded = tmp_path / "seeded-000"
    (seeded / "checkpoints").mkdir(parents=True)
    ckpt = latest_checkpoint(source_dir)
    (seeded / "checkpoints" / ckpt.name).write_bytes(ckpt.read_bytes())
    changed = cfg.replace(name="seeded", total_steps=256, diversity={"weight": 0.25},
                          ppo={"n_epochs": 3, "learning_rate": 7e-5})  # fmt: skip
    dump_config(changed, seeded / "config.yaml")
    model = resume_training(seeded)
    assert model.num_timesteps == 256
    # The fine-tune's settings, not the checkpoint's, are the ones it trains with.
    assert model.adversarial.diversity.weight == 0.25 != cfg.diversity.weight
    assert model.n_epochs == 3 and model.learning_rate == 7e-5
    assert model.policy.optimizer.param_groups[0]["lr"] == pytest.approx(7e-5)
    stored = load_checkpoint(latest_checkpoint(seeded))
    assert stored.run_config["name"] == "seeded" and stored.run_config["total_steps"] == 256
    assert stored.adversarial.diversity.weight == 0.25
    assert source.run_config["name"] == "source"
