"""Every command line: help on every argument, one formatter, the prog users type."""

from __future__ import annotations

import argparse
import ast
import importlib
from pathlib import Path

import pytest

from hoi_agents.training.config_files import dump_config, load_config
from hoi_envs.util.cli import HelpFormatter

PARSERS = {
    "hoi_agents.cli.ablate": "python -m hoi_agents.ablate",
    "hoi_agents.cli.train": "python -m hoi_agents.train",
    "hoi_agents.cli.evaluate": "python -m hoi_agents.evaluate",
    "hoi_agents.cli.render": "python -m hoi_agents.render",
    "hoi_agents.cli.report": "python -m hoi_agents.report",
    "hoi_agents.cli.plots": "python -m hoi_agents.plots",
    "hoi_agents.cli.synthesize": "python -m hoi_agents.synthesize",
    "hoi_agents.hierarchical.export": "python -m hoi_agents.hierarchical.export",
    "hoi_agents.hierarchical.report": "python -m hoi_agents.hierarchical.report",
    "smplx_assets.__main__": "python -m smplx_assets",
}


def _parsers(parser: argparse.ArgumentParser):
    yield parser
    for action in parser._actions:  # NOTE: argparse has no public walk over sub-commands
        if isinstance(action, argparse._SubParsersAction):
            for sub in action.choices.values():
                yield from _parsers(sub)


@pytest.mark.parametrize("module", sorted(PARSERS))
def test_every_argument_has_help_and_the_shared_formatter(module):
    parser = importlib.import_module(module).build_parser()
    assert parser.prog == PARSERS[module]
    for p in _parsers(parser):
        assert p.formatter_class is HelpFormatter, p.prog
        for action in p._actions:
            if isinstance(action, argparse._HelpAction):
                continue
            assert action.help, f"{p.prog}: {action.dest} has no help"
        p.format_help()  # the help strings format (no stray % placeholders)


def test_help_keeps_the_usage_block_and_shows_defaults():
    from hoi_agents.cli.train import build_parser

    text = build_parser().format_help()
    assert "\n    python -m hoi_agents.train --resume RUN_DIR [--total-steps N]\n" in text
    assert "(default: runs)" in text and "(default: None)" not in text


@pytest.fixture
def hand_run(tmp_path: Path) -> Path:
    run = tmp_path / "hand_smoke-000"
    run.mkdir()
    dump_config(load_config("hand_smoke"), run / "config.yaml")
    return run


def test_train_resume_reads_the_kind_from_the_run(hand_run, capsys):
    from hoi_agents.cli.train import _parse

    assert _parse(["--resume", str(hand_run)]).kind == "hand"
    assert _parse(["hand", "--resume", str(hand_run)]).kind == "hand"
    with pytest.raises(SystemExit):
        _parse(["body", "--resume", str(hand_run)])
    assert "is a hand run, not body" in capsys.readouterr().err
    with pytest.raises(SystemExit):
        _parse(["--resume", str(hand_run.parent)])
    assert "no config.yaml" in capsys.readouterr().err
    with pytest.raises(SystemExit):
        _parse([])
    assert "kind (hand, body or hoi) is required" in capsys.readouterr().err


def test_the_learning_curves_live_below_the_command_lines():
    import hoi_agents.cli.plots as plots
    import hoi_agents.training.curves as curves

    assert plots.plot_learning_curves is curves.plot_learning_curves
    tree = ast.parse(Path(curves.__file__).read_text())
    imported = {n.module for n in ast.walk(tree) if isinstance(n, ast.ImportFrom)}
    assert not any(m.startswith("hoi_agents.cli") for m in imported if m)


def test_learning_curves_from_log_segments(tmp_path):
    from hoi_agents.training.curves import plot_learning_curves

    seg = tmp_path / "logs" / "seg-000"
    seg.mkdir(parents=True)
    (seg / "progress.csv").write_text(
        "time/total_timesteps,reward/task\n100,0.5\n200,0.7\n", encoding="utf-8"
    )
    out = plot_learning_curves(tmp_path)
    assert out == tmp_path / "learning_curves.png" and out.stat().st_size > 1000


def test_panels_without_logged_points_are_left_out():
    from hoi_agents.training.curves import CURVES, curves_with_data

    assert ("teacher-action loss", ("train/drive_bc_loss",)) in CURVES
    series = {"reward/task": [(1, 0.5)], "disc/demo_acc": [(1, 0.9)], "train/drive_bc_loss": []}
    kept = curves_with_data(CURVES, series)
    assert [title for title, _ in kept] == ["task reward", "discriminator accuracy"]
    assert curves_with_data(CURVES, {}) == list(CURVES)


def test_curves_of_a_hoi_run_are_the_hoi_curves(tmp_path, monkeypatch):
    import shutil

    from hoi_agents.cli import plots
    from hoi_agents.hierarchical.rollout import SHIPPED_POLICY
    from hoi_agents.hierarchical.trainer import HOI_CURVES

    assert plots.run_curves(tmp_path) is plots.CURVES  # no config: a prior run's curves
    shutil.copyfile(SHIPPED_POLICY / "config.yaml", tmp_path / "config.yaml")
    assert plots.run_curves(tmp_path) is HOI_CURVES
    seen = {}
    monkeypatch.setattr(plots, "plot_learning_curves",
                        lambda run_dir, curves: seen.setdefault("curves", curves))  # fmt: skip
    assert plots.main(["curves", str(tmp_path)]) == 0
    assert seen["curves"] is HOI_CURVES
