"""Training faults and bad input: each is a clear error or a recovery, and leaves nothing behind.

Bad configs fail at load with the file and the key, value or line at fault, before a run
folder exists; the command line prints them as one line and exits with status 2. A run
killed before its first checkpoint resumes from its ``config.yaml``; a truncated newest
checkpoint is set aside and the one before it continues the run.
"""

from __future__ import annotations

import csv
import math
from pathlib import Path

import pytest
import toy_adversarial_env as toy
import yaml

from hoi_agents.cli.train import main
from hoi_agents.training.checkpoint import (
    CORRUPT_SUFFIX,
    checkpoint_timesteps,
    is_intact,
    list_checkpoints,
    new_run_dir,
    newest_intact_checkpoint,
)
from hoi_agents.training.config import config_to_dict
from hoi_agents.training.config_files import dump_config, load_config
from hoi_agents.training.run import resume_training, run_training

PER_UPDATE = 64 * 2  # toy_config: n_steps 64, 2 envs


def _toy_yaml(**changes) -> dict:
    data = config_to_dict(toy.toy_config())
    for key, value in changes.items():
        group, _, field = key.partition(".")
        if field:
            data[group][field] = value
        else:
            data[group] = value
    return data


def _write(path: Path, data) -> Path:
    path.write_text(yaml.safe_dump(data) if not isinstance(data, str) else data)
    return path


# --- bad input: errors at config load ---------------------------------------------------


def test_a_yaml_syntax_error_names_the_file_and_line(tmp_path):
    bad = _write(tmp_path / "bad.yaml", "kind: hand\nppo:\n  n_steps: 64\n  batch_size: 64: 3\n")
    with pytest.raises(ValueError, match=r"bad\.yaml: YAML syntax error at line 4, column \d+"):
        load_config(bad)


@pytest.mark.parametrize("text", ["", "# only a comment\n", "{}\n"])
def test_an_empty_config_file_is_an_error_naming_it(tmp_path, text):
    empty = _write(tmp_path / "empty.yaml", text)
    with pytest.raises(ValueError, match=r"empty\.yaml: the config file is empty"):
        load_config(empty)


@pytest.mark.parametrize("text", ["- kind: hand\n", "hand\n", "3\n"])
def test_a_config_file_that_is_no_mapping_is_an_error_naming_it(tmp_path, text):
    path = _write(tmp_path / "list.yaml", text)
    with pytest.raises(ValueError, match=r"list\.yaml: top level must be a mapping"):
        load_config(path)


@pytest.mark.parametrize(
    ("key", "value", "valid"),
    [
        ("ppo.learning_rate", -1e-3, "(0, inf)"),
        ("ppo.learning_rate", math.nan, "(0, inf)"),
        ("ppo.learning_rate", 0.0, "(0, inf)"),
        ("disc.learning_rate", -2e-5, "(0, inf)"),
        ("disc.enc_learning_rate", math.nan, "(0, inf)"),
        ("ppo.clip_range", -0.2, "(0, inf)"),
        ("ppo.gae_lambda", 1.5, "[0, 1]"),
        ("ppo.target_kl", -0.01, "(0, inf) or null (off)"),
        ("ppo.max_grad_norm", math.inf, "(0, inf)"),
        ("disc.grad_penalty", -5.0, "[0, inf)"),
        ("disc.replay_keep_prob", 0.0, "(0, 1]"),
    ],
)
def test_numeric_settings_out_of_range_name_file_key_value_and_range(tmp_path, key, value, valid):
    path = _write(tmp_path / "lr.yaml", _toy_yaml(**{key: value}))
    with pytest.raises(ValueError) as err:
        load_config(path)
    message = str(err.value)
    assert message.startswith(f"{path}: {key} must be a number in {valid}, got ")
    assert message.endswith(repr(value)), message


def test_a_hoi_config_checks_its_learning_rate_too(tmp_path):
    path = _write(tmp_path / "hoi.yaml", {"kind": "hoi", "ppo": {"learning_rate": -1.0}})
    with pytest.raises(ValueError, match=r"hoi\.yaml: ppo\.learning_rate must be a number in"):
        load_config(path)


def test_an_unknown_env_kwarg_names_file_key_and_the_valid_keys(tmp_path):
    path = _write(tmp_path / "kw.yaml", {"kind": "hand", "env": {"kwargs": {"reset_noize": 0.1}}})
    with pytest.raises(ValueError) as err:
        load_config(path)
    message = str(err.value)
    assert message.startswith(f"{path}: unknown key 'env.kwargs.reset_noize'")
    assert "valid keys of env.kwargs: reference_poses, reset_noise," in message
    hoi = _write(tmp_path / "hoi.yaml", {"kind": "hoi", "env": {"kwargs": {"objct": "mug"}}})
    with pytest.raises(
        ValueError, match=r"hoi\.yaml: unknown key 'env\.kwargs\.objct'.*object_name"
    ):
        load_config(hoi)


def test_env_kwargs_of_a_config_built_in_code_are_checked_before_the_run_folder(tmp_path):
    cfg = toy.toy_config(env={"kwargs": {"rewrd": "zero"}})
    with pytest.raises(ValueError, match=r"config 'toy': unknown key 'env\.kwargs\.rewrd'.*reward"):
        run_training(cfg, tmp_path / "runs", progress_bar=False)
    assert not (tmp_path / "runs").exists()


# --- the command line: one line, exit status 2, no run folder -----------------------------

BAD_FILES = {
    "yaml": ("kind: hand\nenv: {n_envs: 2\n", "YAML syntax error at line"),
    "empty": ("", "the config file is empty"),
    "negative_lr": ({"ppo": {"learning_rate": -3e-4}}, "ppo.learning_rate must be a number"),
    "nan_lr": ({"disc": {"learning_rate": float("nan")}}, "disc.learning_rate must be a number"),
    "env_kwarg": ({"env": {"kwargs": {"bogus": 1}}}, "unknown key 'env.kwargs.bogus'"),
}


@pytest.mark.parametrize("case", sorted(BAD_FILES))
def test_the_cli_prints_a_bad_config_as_one_line_and_exits_2(tmp_path, capsys, case):
    content, expected = BAD_FILES[case]
    if isinstance(content, dict):
        content = {"kind": "hand", **content}
    path = _write(tmp_path / "bad.yaml", content)
    out = tmp_path / "runs"
    assert main(["hand", "--config", str(path), "--out", str(out), "--no-progress-bar"]) == 2
    err = capsys.readouterr().err
    assert err.startswith(f"error: {path}") and expected in err
    assert err.count("\n") == 1 and "Traceback" not in err
    assert not out.exists()


def test_the_cli_refuses_a_resume_whose_config_went_bad_in_one_line(tmp_path, capsys):
    run_dir = new_run_dir(tmp_path, "toy")
    _write(run_dir / "config.yaml", "kind: hand\nppo: {learning_rate: .nan}\n")
    with pytest.raises(SystemExit) as exit_:
        main(["--resume", str(run_dir)])
    assert exit_.value.code == 2
    err = capsys.readouterr().err
    assert err.startswith("error: ") and "ppo.learning_rate must be a number" in err
    assert err.count("\n") == 1
    assert sorted(p.name for p in run_dir.iterdir()) == ["config.yaml"]


def test_the_cli_refuses_bad_overrides_in_one_line(tmp_path, capsys):
    path = tmp_path / "toy.yaml"
    dump_config(toy.toy_config(), path)
    out = tmp_path / "runs"
    assert main(["hand", "--config", str(path), "--out", str(out), "--n-envs", "0"]) == 2
    err = capsys.readouterr().err
    assert err.startswith("error: ") and "n_envs" in err and err.count("\n") == 1
    assert not out.exists()


# --- faults: killed runs and corrupt checkpoints -------------------------------------------


def _first_logged_step(run_dir: Path, segment: str) -> int:
    with open(run_dir / "logs" / segment / "progress.csv") as fh:
        return int(float(next(csv.DictReader(fh))["time/total_timesteps"]))


def test_a_run_killed_before_its_first_checkpoint_resumes_from_its_config(tmp_path, capsys):
    # What a kill before the first checkpoint leaves: the run folder with its config only.
    cfg = toy.toy_config(total_steps=2 * PER_UPDATE, checkpoint_every=1)
    run_dir = new_run_dir(tmp_path, cfg.name)
    dump_config(cfg, run_dir / "config.yaml")
    assert main(["--resume", str(run_dir), "--no-progress-bar"]) == 0
    assert f"to {2 * PER_UPDATE} steps" in capsys.readouterr().out
    assert [checkpoint_timesteps(p) for p in list_checkpoints(run_dir)] == [128, 256]
    assert _first_logged_step(run_dir, "seg-000") == PER_UPDATE  # trained from step 0
    assert sorted(p.name for p in tmp_path.iterdir()) == [run_dir.name]  # the same folder


def test_a_truncated_newest_checkpoint_falls_back_to_the_one_before(tmp_path):
    cfg = toy.toy_config(total_steps=3 * PER_UPDATE, checkpoint_every=1)
    _, run_dir = run_training(cfg, tmp_path, progress_bar=False)
    *_, previous, newest = list_checkpoints(run_dir)
    data = newest.read_bytes()
    newest.write_bytes(data[: len(data) // 2])  # a partial copy
    assert not is_intact(newest) and is_intact(previous)
    with pytest.warns(RuntimeWarning, match=rf"checkpoint {newest} is truncated or corrupt"):
        model = resume_training(run_dir, total_steps=4 * PER_UPDATE)
    assert model.num_timesteps == 4 * PER_UPDATE
    assert _first_logged_step(run_dir, "seg-001") == checkpoint_timesteps(previous) + PER_UPDATE
    aside = newest.with_name(newest.name + CORRUPT_SUFFIX)
    assert aside.read_bytes() == data[: len(data) // 2]  # kept for a look, out of the list
    # The step of the bad checkpoint is written afresh; every checkpoint now reads back.
    steps = [checkpoint_timesteps(p) for p in list_checkpoints(run_dir)]
    assert steps == [128, 256, 384, 512] and all(map(is_intact, list_checkpoints(run_dir)))
    ckpt_dir = run_dir / "checkpoints"
    assert sorted(p.name for p in ckpt_dir.iterdir() if p.name.startswith(".")) == []  # no temps


def test_with_no_readable_checkpoint_the_run_starts_again(tmp_path):
    cfg = toy.toy_config(total_steps=PER_UPDATE, checkpoint_every=1)
    run_dir = new_run_dir(tmp_path, cfg.name)
    dump_config(cfg, run_dir / "config.yaml")
    bad = run_dir / "checkpoints" / "ckpt_000000000128.zip"
    bad.parent.mkdir()
    bad.write_bytes(b"PK\x03\x04 not a zip")
    with pytest.warns(RuntimeWarning, match="ckpt_000000000128.zip is truncated or corrupt"):
        assert newest_intact_checkpoint(run_dir) is None
    assert not bad.exists() and bad.with_name(bad.name + CORRUPT_SUFFIX).is_file()
    model = resume_training(run_dir)
    assert model.num_timesteps == PER_UPDATE and is_intact(list_checkpoints(run_dir)[-1])


@pytest.mark.xdist_group("hoi_training")
def test_a_hoi_run_killed_before_its_first_checkpoint_resumes(tmp_path):
    from hoi_agents.hierarchical.trainer import resume_hoi_training

    cfg = load_config("hoi_smoke").replace(total_steps=32)  # one update of 2 envs x 16 steps
    run_dir = new_run_dir(tmp_path, cfg.name)
    dump_config(cfg, run_dir / "config.yaml")
    (run_dir / "checkpoints").mkdir()
    (run_dir / "checkpoints" / "ckpt_000000000016.zip").write_bytes(b"")  # killed mid-copy
    with pytest.warns(RuntimeWarning, match="ckpt_000000000016.zip is truncated or corrupt"):
        model = resume_hoi_training(run_dir)
    assert model.num_timesteps == 32
    assert [checkpoint_timesteps(p) for p in list_checkpoints(run_dir)] == [32]
