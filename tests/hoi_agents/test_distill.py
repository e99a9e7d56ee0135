"""Distilling BodyPrior-v0's external drive into a body prior."""

from __future__ import annotations

import json

import numpy as np
import pytest

from hoi_agents.cli.distill import main as distill_main
from hoi_agents.training.checkpoint import list_checkpoints
from hoi_agents.training.config_files import load_config
from hoi_agents.training.distill import collect_driven, distill_drive
from hoi_agents.training.prior import load_prior

STEPS = 20


@pytest.fixture(scope="module")
def body():
    return load_prior("body")


def test_labels_are_the_priors_actions_but_the_driven_rows(body):
    demos = collect_driven(body, 2, seed=5, max_episode_steps=STEPS)
    assert demos.inputs.shape == (2 * STEPS, body.obs_dim + body.latent_dim)
    assert demos.labels.shape == (2 * STEPS, body.act_dim) and demos.episodes == 2
    obs, z = demos.inputs[:, : body.obs_dim], demos.inputs[:, body.obs_dim :]
    own = body(obs, z)
    env = body.make_env()
    ext = env.unwrapped.external_actuators
    others = np.setdiff1d(np.arange(body.act_dim), ext)
    np.testing.assert_allclose(demos.labels[:, others], own[:, others], atol=1e-6)
    assert np.abs(demos.labels[:, ext] - own[:, ext]).mean() > 0.05
    assert np.all(np.abs(demos.labels) <= 1.0)
    # latents are unit vectors held for a while, not redrawn every step
    np.testing.assert_allclose(np.linalg.norm(z, axis=1), 1.0, rtol=1e-5)
    assert len(np.unique(z[:STEPS], axis=0)) < STEPS
    # seeded: the same call gives the same transitions
    again = collect_driven(body, 2, seed=5, max_episode_steps=STEPS)
    np.testing.assert_array_equal(again.inputs, demos.inputs)


def test_distilled_prior_commands_the_drive_closer_than_its_source(body, tmp_path):
    run, figures = distill_drive("body", tmp_path, episodes=3, epochs=10, seed=1,
                                 max_episode_steps=STEPS, rounds=0)  # fmt: skip
    assert run.name == f"{body.model.run_config['name']}_distilled-000" and run.parent == tmp_path
    assert figures["transitions"] == 3 * STEPS and figures["rounds"] == 0
    (fit,) = figures["history"]
    assert fit["acting"] == "drive" and fit["action_mse"] < fit["action_mse_first"]
    cfg = load_config(run / "config.yaml")
    assert cfg.env.kwargs["external_drive"] is None and cfg.kind == "body"
    (ckpt,) = list_checkpoints(run)
    new = load_prior(run)
    assert new.model.num_timesteps == body.model.num_timesteps
    assert new.env_kwargs["external_drive"] is None
    demos = collect_driven(body, 3, seed=1, max_episode_steps=STEPS)
    obs, z = demos.inputs[:, : body.obs_dim], demos.inputs[:, body.obs_dim :]
    before = np.mean((body(obs, z) - demos.labels) ** 2)
    after = np.mean((new(obs, z) - demos.labels) ** 2)
    assert after < 0.5 * before
    # a second distillation never overwrites the first
    run2, _ = distill_drive("body", tmp_path, episodes=1, epochs=1, max_episode_steps=5,
                            rounds=0)  # fmt: skip
    assert run2.name.endswith("-001") and ckpt.exists()


def test_dagger_labels_the_actors_own_states(body, tmp_path):
    clone = load_prior("body")
    # the actor acts with every hinge its own (no drive); labels are the prior's actions with
    # the reach's rows for the states the actor reaches
    demos = collect_driven(body, 1, seed=3, noise=0.0, max_episode_steps=STEPS, actor=clone)
    driven = collect_driven(body, 1, seed=3, noise=0.0, max_episode_steps=STEPS)
    assert not np.allclose(demos.inputs[1:], driven.inputs[1:])
    env = body.make_env(external_drive={"share": 0.0, "mode": "wrist_target"})
    obs, _ = env.reset(seed=3)
    z = demos.inputs[0, body.obs_dim :]
    np.testing.assert_allclose(demos.inputs[0, : body.obs_dim], obs, atol=1e-6)
    np.testing.assert_allclose(demos.labels[0],
                               env.unwrapped.driven_action(body(obs[None], z[None])[0]),
                               atol=1e-6)  # fmt: skip
    run, figures = distill_drive("body", tmp_path, episodes=1, epochs=2, max_episode_steps=10,
                                 rounds=1)  # fmt: skip
    assert [h["acting"] for h in figures["history"]] == ["drive", "round 1"]
    assert figures["transitions"] == 20
    with pytest.raises(ValueError, match="needs a wrist_target drive"):
        collect_driven(body, 1, 0, drive={"mode": "poses"}, actor=clone, max_episode_steps=2)
    with pytest.raises(ValueError, match="0 unless the drive is a wrist_target one"):
        distill_drive("body", tmp_path, drive={"mode": "poses"}, rounds=1)


def test_cli_writes_the_figures_and_rejects_bad_input(tmp_path, capsys):
    assert distill_main(["body", "--episodes", "0", "--out", str(tmp_path)]) == 2
    assert "--episodes and --epochs must be >= 1" in capsys.readouterr().err
    assert distill_main(["hand", "--episodes", "1", "--out", str(tmp_path)]) == 2
    assert "needs a body prior" in capsys.readouterr().err
    assert distill_main([str(tmp_path / "nothing"), "--out", str(tmp_path)]) == 2
    assert not list(tmp_path.glob("*distilled*"))
    argv = ["body", "--episodes", "1", "--epochs", "1", "--rounds", "0", "--out", str(tmp_path)]
    assert distill_main(argv) == 0
    (run,) = tmp_path.glob("*distilled*")
    figures = json.loads((run / "distill.json").read_text())
    assert figures["episodes_per_round"] == 1 and figures["transitions"] >= 1
    assert json.loads(capsys.readouterr().out)["run"] == str(run)
