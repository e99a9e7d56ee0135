"""Every command the README shows runs as written (or as its tiny variant, listed here).

``readme_commands`` reads the README's ``bash`` blocks (and the inline ``python -m``
commands of its prose); :data:`VARIANTS` gives, for each of them, what the test runs: the
same command with outputs under a temporary folder and the smallest budgets (``smoke``
preset, a few episodes, a one-second synthesis). A README command without an entry here
fails :func:`test_every_readme_command_has_a_variant`, so a new command cannot go untested.
The variants run in README order in one slow test, because later commands use the runs
the earlier ones write (``runs/hand_cpu-000`` is the smoke run ``hand_smoke-000`` here;
``make demo`` runs last, on the smoke HOI run).
``make`` targets run through the Makefile with ``-o .venv/.installed`` (the install step is
taken as done).
"""

from __future__ import annotations

import importlib.util
import os
import re
import subprocess
from pathlib import Path

import numpy as np
import pytest

REPO = Path(__file__).resolve().parents[1]
README = REPO / "README.md"
MAKE = "make --no-print-directory -o .venv/.installed"
PY = ".venv/bin/python"
SMOKE = "PRESET=smoke RUNS={T}/runs"
# NOTE: synthesis runs the smoke HOI run trained earlier in the chain (``--policy``), so the
# commands are tested without the shipped policy and in seconds.
SYNTH_FAST = "--seconds 1 --no-paper-metrics --no-progress-bar --policy {T}/runs/hoi_smoke-000"

# README command -> the command the test runs ({T}: the temporary folder). "" skips a
# command that cannot run inside a test (it starts a GUI or the test suite itself); the
# reason is given beside it and a dry run checks the Makefile recipe instead.
_SMPLX = "--smplx-model /path/SMPLX_NEUTRAL.npz"
VARIANTS: dict[str, str] = dict(
    [
        ("make demo", f"{MAKE} demo OUT={{T}}/out DEMO_ARGS='{SYNTH_FAST}'"),
        # The suite itself: check the recipe.
        ("make test", f"{MAKE} -n test | grep 'pytest -q -n 2 tests'"),
        # Four runs of the suite: check the recipe.
        ("make test-matrix", f"{MAKE} -n test-matrix | grep 'HOI_TEST_TORCH_THREADS'"),
        (
            f"{PY} -m smplx_assets write models/ --object mug",
            f"{PY} -m smplx_assets write {{T}}/models --object mug",
        ),
        # The viewer is a GUI: compile the scene it would open instead.
        (
            f"{PY} -m mujoco.viewer --mjcf models/scene_full.xml",
            f'{PY} -c "import mujoco; '
            "mujoco.MjModel.from_xml_path('{T}/models/scene_full.xml')\"",
        ),
        (f"{PY} -m smplx_assets info --variant full", f"{PY} -m smplx_assets info --variant full"),
        (f"{PY} -m smplx_assets objects list", f"{PY} -m smplx_assets objects list"),
        (f"{PY} -m smplx_assets objects info duck", f"{PY} -m smplx_assets objects info duck"),
        (
            f"python -m smplx_assets write models/ {_SMPLX} --betas 0.5 -1.0",
            f"{PY} -m smplx_assets write {{T}}/smplx_models "
            "--smplx-model {T}/SMPLX_NEUTRAL.npz --betas 0.5 -1.0",
        ),
        ("make train-hand", f"{MAKE} train-hand {SMOKE}"),
        ("make train-body", f"{MAKE} train-body {SMOKE}"),
        (
            f"{PY} -m hoi_agents.train hand --resume runs/hand_cpu-000",
            f"{PY} -m hoi_agents.train hand --resume {{T}}/runs/hand_smoke-000 --no-progress-bar",
        ),
        (
            "python -m hoi_agents.distill PRIOR --out runs",
            f"{PY} -m hoi_agents.distill {{T}}/runs/body_smoke-000 --out {{T}}/runs "
            "--episodes 1 --epochs 1 --rounds 1",
        ),
        (
            "make report RUN=runs/hand_cpu-000",
            f"{MAKE} report RUN={{T}}/runs/hand_smoke-000 "
            "REPORT_ARGS='--latents 2 --no-grasp-test --out {T}/hand_report.json'",
        ),
        (
            "make ablate-body",
            f"{MAKE} ablate-body PRESET=smoke OUT={{T}}/out "
            "ABLATE_ARGS='--steps 256 --episodes 1 --variants all_fixes'",
        ),
        # Same setup as above: all_fixes is kept, no_sigma_fix trained beside it.
        (
            f"{PY} -m hoi_agents.ablate body --variants all_fixes,no_sigma_fix --steps 100000 "
            "--out out/ablation_100k",
            f"{PY} -m hoi_agents.ablate body --variants all_fixes,no_sigma_fix --steps 256 "
            "--episodes 1 --preset smoke --out {T}/out/ablation",
        ),
        (
            "make evaluate POLICY=runs/body_cpu-000",
            f"{MAKE} evaluate POLICY={{T}}/runs/body_smoke-000 OUT={{T}}/out EPISODES=2",
        ),
        (
            'make evaluate MOTIONS="a.npz b.npz" OBJECT=mug',
            "cp {T}/out/eval/motions/episode_000.npz {T}/a.npz && "
            "cp {T}/out/eval/motions/episode_001.npz {T}/b.npz && "
            f'{MAKE} evaluate MOTIONS="{{T}}/a.npz {{T}}/b.npz" OBJECT=mug OUT={{T}}/out_motions',
        ),
        (
            f"{PY} -m hoi_agents.evaluate --motion a.npz --object mug --out out/eval {_SMPLX}",
            f"{PY} -m hoi_agents.evaluate --motion {{T}}/a.npz --object mug "
            "--out {T}/out_smplx --smplx-model {T}/SMPLX_NEUTRAL.npz",
        ),
        (
            "make render POLICY=runs/body_cpu-000",
            f"{MAKE} render POLICY={{T}}/runs/body_smoke-000 OUT={{T}}/out",
        ),
        (f"{PY} -m hoi_envs.motion list", f"{PY} -m hoi_envs.motion list"),
        # The grasp group synthesises grasps of 200 objects on first use: check the option.
        (
            "python -m hoi_envs.motion list --group grasp",
            f"{PY} -m hoi_envs.motion list --help | grep -- '--group'",
        ),
        # Needs a user's BVH file: check that the importer takes one.
        (
            "python -m hoi_envs.motion import bvh my_walk.bvh --out clips/",
            f"{PY} -m hoi_envs.motion import --help | grep -- bvh",
        ),
        (
            "python -m hoi_envs.motion list --group walk",
            f"{PY} -m hoi_envs.motion list --group walk",
        ),
        (
            "python -m hoi_agents.train body --config track_cpu",
            f"{PY} -m hoi_agents.train body --config track_smoke --out {{T}}/runs "
            "--no-progress-bar",
        ),
        (
            f"{PY} -m hoi_agents.report hand --grasp-objects mug random_990 box@1.25 "
            "path/to/cup.obj",
            f"{PY} -m hoi_agents.report hand --grasp-objects box@0.8 "
            "--out {T}/grasp_objects.json",
        ),
        (
            f"{PY} -m hoi_envs.grasp verify mug_procedural --json out/verify_mug.json",
            f"{PY} -m hoi_envs.grasp verify mug_procedural --json {{T}}/verify_mug.json",
        ),
        (
            f"{PY} -m hoi_envs.grasp hold mug_procedural --json out/hold_mug.json",
            f"{PY} -m hoi_envs.grasp hold mug_procedural --json {{T}}/hold_mug.json",
        ),
        ("make train-hoi", f"{MAKE} train-hoi {SMOKE}"),
        (
            "make ablate-hoi",
            f"{MAKE} ablate-hoi PRESET=smoke OUT={{T}}/out "
            "ABLATE_ARGS='--steps 32 --episodes 1 --objects sphere --variants full'",
        ),
        (
            f"{PY} -m hoi_agents.train hoi --resume runs/hoi_cpu_clone-000",
            f"{PY} -m hoi_agents.train hoi --resume {{T}}/runs/hoi_smoke-000 --no-progress-bar",
        ),
        (
            f"{PY} -m hoi_agents.synthesize --object cylinder --trajectory lift_arc --seed 3 "
            "--out out/cylinder",
            f"{PY} -m hoi_agents.synthesize --object cylinder --trajectory lift_arc --seed 3 "
            f"--out {{T}}/out/cylinder {SYNTH_FAST}",
        ),
        (
            f"{PY} -m hoi_agents.synthesize --object /path/to/mesh.obj --out out/mine",
            f"{PY} -m hoi_agents.synthesize --object {{T}}/mesh.obj --out {{T}}/out/mine "
            f"{SYNTH_FAST}",
        ),
        (
            f"{PY} -m hoi_agents.hierarchical.report runs/hoi_cpu_clone-000",
            f"{PY} -m hoi_agents.hierarchical.report {{T}}/runs/hoi_smoke-000 "
            "--objects box --episodes 1",
        ),
        (
            f"{PY} -m hoi_agents.hierarchical.export runs/hoi_cpu_clone-000 my_policy",
            f"{PY} -m hoi_agents.hierarchical.export {{T}}/runs/hoi_smoke-000 {{T}}/my_policy",
        ),
        # lint/format rewrite files and bench runs for minutes: check the recipes instead.
        ("make lint format", f"{MAKE} -n lint format | grep 'ruff format --check'"),
        ("make bench", f"{MAKE} -n bench | grep 'benchmarks/\\*.py'"),
    ]
)


RUN_LAST = ("make demo",)
"""Commands that need a run written by a later command (the smoke HOI run)."""


def _normalise(command: str) -> str:
    return " ".join(command.split())


def readme_commands(text: str) -> list[str]:
    """The shell commands of the README, in order, without comments and duplicates."""
    commands: list[str] = []
    blocks = re.findall(r"```bash\n(.*?)```", text, flags=re.S)
    for block in blocks:
        for line in block.replace("\\\n", " ").splitlines():
            line = re.split(r"\s#\s|^#", line, maxsplit=1)[0].strip()
            if line:
                commands.append(_normalise(line))
    prose = re.sub(r"```.*?```", "", text, flags=re.S)
    commands += [_normalise(c) for c in re.findall(r"`((?:\.venv/bin/)?python -m [^`]+)`", prose)]
    return list(dict.fromkeys(commands))


def python_blocks(text: str) -> list[str]:
    """The README's ``python`` code blocks."""
    return re.findall(r"```python\n(.*?)```", text, flags=re.S)


def test_every_readme_command_has_a_variant():
    commands = readme_commands(README.read_text(encoding="utf-8"))
    assert "make train-hand" in commands and len(commands) >= 20
    missing = [c for c in commands if c not in VARIANTS]
    stale = [c for c in VARIANTS if c not in commands]
    assert not missing, f"README commands without a test variant: {missing}"
    assert not stale, f"variants of commands no longer in the README: {stale}"


@pytest.mark.parametrize("index", range(len(python_blocks(README.read_text(encoding="utf-8")))))
def test_readme_python_blocks_run(index):
    code = python_blocks(README.read_text(encoding="utf-8"))[index]
    exec(compile(code, f"README python block {index}", "exec"), {})


def _synthetic_smplx_model(path: Path) -> None:
    spec = importlib.util.spec_from_file_location(
        "smplx_fixture", REPO / "tests" / "smplx_assets" / "test_smplx_import.py"
    )
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    arrays = module.synthetic_arrays()
    arrays.pop("posedirs", None)  # optional; the fixture's is shaped for the importer only
    np.savez(path, **arrays)


@pytest.mark.slow
def test_readme_commands_run(tmp_path):
    import trimesh

    _synthetic_smplx_model(tmp_path / "SMPLX_NEUTRAL.npz")
    # NOTE: a tall box (6 x 6 x 12 cm) gets no table-clear grasp yet; a flat one does.
    trimesh.creation.box((0.08, 0.06, 0.05)).export(tmp_path / "mesh.obj")
    env = dict(os.environ, PYTHONPATH=str(REPO), MPLBACKEND="Agg")
    commands = readme_commands(README.read_text(encoding="utf-8"))
    commands = [c for c in commands if c not in RUN_LAST] + [c for c in commands if c in RUN_LAST]
    for command in commands:
        variant = VARIANTS[command].replace("{T}", str(tmp_path))
        proc = subprocess.run(
            # NOTE: a plain grep reads all of make's output (grep -q would exit early and
            # make die of SIGPIPE, failing the pipeline).
            ["bash", "-c", f"set -o pipefail; {variant}"],
            cwd=REPO,
            env=env,
            capture_output=True,
            text=True,
            timeout=900,
        )
        assert proc.returncode == 0, (
            f"README command {command!r} (run as {variant!r}) failed:\n"
            f"{proc.stdout[-2000:]}\n{proc.stderr[-3000:]}"
        )
    assert (tmp_path / "out" / "demo").is_dir()
    assert (tmp_path / "out" / "eval" / "metrics.json").is_file()
    assert (tmp_path / "out_smplx" / "metrics.json").is_file()
    assert (tmp_path / "my_policy" / "checkpoint.zip").is_file()
