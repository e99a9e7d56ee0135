"""The synthesize CLI on a tiny run, its outputs, and bad inputs that must write nothing."""

from __future__ import annotations

import json
import shutil

import numpy as np
import pytest

from hoi_agents.cli.synthesize import main, trajectory_of_kind
from hoi_agents.hierarchical.report import build_report, report_markdown
from hoi_agents.hierarchical.rollout import SHIPPED_POLICY, HOIPolicy, rollout, zero_policy
from hoi_agents.hierarchical.trainer import run_hoi_training
from hoi_agents.training.config_files import load_config
from hoi_envs.motion.export import load_smplx_npz
from hoi_envs.task.trajectories import Trajectory
from hoi_envs.util.contact_sheet import KEEP_PER_TILE, contact_sheet

pytestmark = pytest.mark.xdist_group("hoi_synthesize")

TINY = ["--seconds", "0.3", "--width", "64", "--height", "48", "--no-progress-bar"]


@pytest.fixture(scope="module")
def policy(tmp_path_factory):
    _, run_dir = run_hoi_training(load_config("hoi_smoke"), tmp_path_factory.mktemp("runs"),
                                  progress_bar=False)  # fmt: skip
    return run_dir


def test_synthesize_writes_video_motion_sheet_and_metrics(policy, tmp_path, capsys):
    out = tmp_path / "demo"
    assert main(["--object", "sphere", "--policy", str(policy), "--out", str(out), *TINY]) == 0
    printed = capsys.readouterr().out
    assert "stage-1 grasp" in printed and "approach" in printed
    assert {p.name for p in out.iterdir()} == {"synthesis.mp4", "motion.npz",
                                               "contact_sheet.png", "metrics.json"}  # fmt: skip
    metrics = json.loads((out / "metrics.json").read_text())
    frames = metrics["rollout"]["frames"]
    assert 2 <= frames <= 10 and metrics["object"] == "sphere" and metrics["seed"] == 0
    assert metrics["start"] == "standing" and metrics["rollout"]["carry_s"] == 0.0
    assert set(metrics["paper_metrics"]["approach"]) >= {"gd", "fs", "iv", "id", "cr"}
    record = load_smplx_npz(out / "motion.npz")
    assert record.n_frames == frames and record.has_object and record.object_name == "sphere"
    assert (out / "synthesis.mp4").stat().st_size > 0
    # a second run never overwrites the first
    assert main(["--object", "sphere", "--policy", str(policy), "--out", str(out), "--no-video",
                 "--no-paper-metrics", *TINY]) == 0  # fmt: skip
    assert (out / "synth-000" / "motion.npz").is_file() and (out / "synthesis.mp4").is_file()


def test_rollout_is_deterministic_for_a_seed(policy):
    pol = HOIPolicy(policy)
    env = pol.make_env(object_name="sphere")
    try:
        a = rollout(env, pol, 5, max_frames=6)
        b = rollout(env, pol, 5, max_frames=6)
        np.testing.assert_array_equal(a.qpos, b.qpos)
        z = rollout(env, zero_policy(env), 5, max_frames=6)
        assert not np.array_equal(a.qpos[-1], z.qpos[-1])
    finally:
        env.close()


def test_trajectory_kind_replaces_the_episode_trajectory(policy):
    pol = HOIPolicy(policy)
    env = pol.make_env(object_name="sphere")
    try:
        env.reset(seed=0)
        old = env.unwrapped.trajectory
        trajectory_of_kind("lift_arc")(env, np.random.default_rng(0))
        new = env.unwrapped.trajectory
        assert new.kind.startswith("lift_arc")
        np.testing.assert_allclose(new.wrist_targets[0], old.wrist_targets[0], atol=0.01)
    finally:
        env.close()


def test_contact_sheet_tiles_frames():
    frames = [np.full((48, 64, 3), k, np.uint8) for k in range(30)]
    sheet = contact_sheet(frames, 30.0, grid=(2, 3))
    assert sheet.shape == (48, 96, 3)


@pytest.mark.parametrize(
    ("args", "message"),
    [
        (["--object", "no/such/mesh.obj"], "--object"),
        (["--object", "sphere", "--trajectory", "spiral"], "neither a procedural kind"),
        (["--object", "sphere", "--policy", "no/such/policy"], "--policy"),
    ],
)
def test_bad_inputs_write_nothing(policy, tmp_path, capsys, args, message):
    out = tmp_path / "out"
    if "--policy" not in args:
        args = [*args, "--policy", str(policy)]
    assert main([*args, "--out", str(out), *TINY]) == 2
    assert message in capsys.readouterr().err
    assert not out.exists() and list(tmp_path.iterdir()) == []


def test_unreadable_mesh_and_malformed_trajectory_write_nothing(policy, tmp_path, capsys):
    mesh = tmp_path / "broken.obj"
    mesh.write_text("this is not a mesh\n")
    traj = tmp_path / "traj.npz"
    np.savez(traj, wrist_targets=np.zeros((3, 2)))
    out = tmp_path / "out"
    assert main(["--object", str(mesh), "--policy", str(policy), "--out", str(out), *TINY]) == 2
    assert "broken.obj" in capsys.readouterr().err
    assert main(["--object", "sphere", "--trajectory", str(traj), "--policy", str(policy),
                 "--out", str(out), *TINY]) == 2  # fmt: skip
    assert "traj.npz" in capsys.readouterr().err and not out.exists()


def test_trajectory_file_is_used(policy, tmp_path):
    pol = HOIPolicy(policy)
    targets = np.tile([0.1, -0.8, 0.95], (4, 1))
    path = tmp_path / "t.npz"
    Trajectory(targets - [0, -0.4, 0], targets).to_npz(path)
    out = tmp_path / "o"
    assert main(["--object", "sphere", "--trajectory", str(path), "--policy", str(pol.folder),
                 "--out", str(out), "--no-video", "--no-paper-metrics", *TINY]) == 0  # fmt: skip
    # the TTR's targets: the trajectory's targets after the grasp target (target 0)
    assert json.loads((out / "metrics.json").read_text())["rollout"]["targets"] == 3


def test_report_has_policy_and_baselines(policy):
    report = build_report(policy, objects=["sphere"], episodes=1)
    row = report["per_object"]["sphere"]
    assert set(row) == {"policy", "zero", "random", "zero_policy_actions",
                        "random_policy_actions"}  # fmt: skip
    for r in row.values():
        assert 0.0 <= r["stage1_grasp_rate"] <= 1.0 and r["samples_per_s"] > 0
        assert "grasped_carry_s" not in r
    assert "| sphere | zero |" in report_markdown(report)
    assert "grasped" not in report_markdown(report) and not report["grasped_start"]


def test_report_from_grasped_starts(policy):
    from hoi_agents.hierarchical.report import GRASPED_KEYS

    report = build_report(policy, objects=["sphere"], episodes=1, grasped_start=True)
    assert report["grasped_start"]
    for r in (*report["per_object"]["sphere"].values(), *report["overall"].values()):
        assert set(GRASPED_KEYS) <= set(r)
        assert r["grasped_start_rate"] in (0.0, 1.0)
        if r["grasped_start_rate"]:
            assert 0.0 <= r["grasped_success_rate"] <= 1.0 and r["grasped_carry_s"] >= 0.0
            assert r["grasped_carry_rate"] in (0.0, 1.0)
        else:  # started standing: no grasped figures
            assert r["grasped_carry_s"] is None
    md = report_markdown(report)
    assert "grasped: carry (s)" in md and md.count("| sphere |") == 5


def test_export_makes_a_self_contained_policy_folder(policy, tmp_path):
    from hoi_agents.hierarchical.export import export_policy

    dest = tmp_path / "hoi_policy"
    info = export_policy(policy, dest)
    assert {p.name for p in dest.iterdir()} >= {"checkpoint.zip", "config.yaml", "priors",
                                                "priors.json", "stages.json"}  # fmt: skip
    assert len(info["body_prior"]["sha256"]) == 64
    pol = HOIPolicy(dest)
    assert pol.config.body_prior == "priors/body.zip"
    assert info["references"] == ["references/sphere.npz"]
    env = pol.make_env(object_name="sphere")
    try:
        assert rollout(env, pol, 0, max_frames=3).n_frames >= 3
    finally:
        env.close()
    # The folder's references, not this machine's synthesis, are what a loaded policy uses.
    from hoi_agents.hierarchical.rollout import reference_file
    from hoi_envs.grasp.reference import load_references, save_references

    assert reference_file(dest, "meshes/sphere.obj") is None  # a user's mesh, not the library's
    carried = load_references(reference_file(dest, "sphere"))
    save_references(reference_file(dest, "sphere"), carried[:1])
    env = pol.make_env(object_name="sphere")
    try:
        assert len(env.unwrapped.references) == 1
        assert np.array_equal(env.unwrapped.references[0].hand_qpos, carried[0].hand_qpos)
    finally:
        env.close()
    with pytest.raises(FileExistsError):
        export_policy(policy, dest)


def test_export_drops_the_warm_start_source_from_the_config(policy, tmp_path):
    import yaml

    from hoi_agents.hierarchical.export import export_policy

    run = tmp_path / "warm"
    shutil.copytree(policy, run)
    cfg = yaml.safe_load((run / "config.yaml").read_text())
    cfg["init_from"] = str(policy)
    (run / "config.yaml").write_text(yaml.safe_dump(cfg))
    info = export_policy(run, tmp_path / "shipped")
    assert info["init_from"].endswith(policy.name)
    assert HOIPolicy(tmp_path / "shipped").config.init_from == ""


def test_synthesize_from_a_grasped_start(policy, tmp_path, capsys):
    # A policy folder that carries box references whose reach stance keeps the box upright
    # enough for a grasped start (those of the shipped policy).
    carried = tmp_path / "policy"
    shutil.copytree(policy, carried)
    (carried / "references").mkdir(exist_ok=True)
    shutil.copy(SHIPPED_POLICY / "references" / "box.npz", carried / "references" / "box.npz")
    out = tmp_path / "held"
    assert main(["--object", "box", "--policy", str(carried), "--out", str(out), "--grasp-start",
                 "--no-video", "--no-paper-metrics", *TINY]) == 0  # fmt: skip
    metrics = json.loads((out / "metrics.json").read_text())
    assert metrics["start"] == "grasped" and "grasped start" in capsys.readouterr().out
    record = load_smplx_npz(out / "motion.npz")
    assert record.has_object


def test_report_scripted_row_needs_the_wrist_twist(policy):
    # The smoke policy has no wrist_control: refused before any rollout, the switch named.
    with pytest.raises(ValueError, match="missing: wrist_control"):
        build_report(policy, objects=["sphere"], episodes=1, scripted=True)


def test_out_naming_a_file_is_refused_before_anything_runs(tmp_path, capsys, monkeypatch):
    import hoi_agents.hierarchical.rollout as rollout_module
    import smplx_assets.objects.library as objects

    def must_not_run(*args, **kwargs):
        raise AssertionError("the synthesis started despite a bad --out")

    monkeypatch.setattr(objects, "load_object", must_not_run)
    monkeypatch.setattr(rollout_module, "HOIPolicy", must_not_run)
    existing = tmp_path / "result.mp4"
    existing.write_bytes(b"keep me")
    assert main(["--object", "sphere", "--out", str(existing), *TINY]) == 2
    err = capsys.readouterr().err
    assert f"--out {existing} is an existing file" in err
    assert main(["--object", "sphere", "--out", str(existing / "sub" / "dir"), *TINY]) == 2
    assert f"{existing} is a file, not a folder" in capsys.readouterr().err
    assert existing.read_bytes() == b"keep me" and list(tmp_path.iterdir()) == [existing]


def test_synthesis_streams_its_video_and_cleans_stale_staging(policy, tmp_path, monkeypatch):
    import subprocess
    import sys

    import cv2

    import hoi_agents.cli.synthesize as synth
    import hoi_agents.hierarchical.rollout as rollout_module
    import hoi_envs.util.rendering as rendering
    from hoi_envs.util.staging import _host

    dead = subprocess.Popen([sys.executable, "-c", "pass"])
    dead.wait()
    stale = tmp_path / f".demo.staging-{_host()}-{dead.pid}-abcd_123"
    stale.mkdir()
    (stale / "synthesis.mp4").write_bytes(b"half a video")

    rendered, runs, held = [], [], []
    render_frame, rollout = rendering.render_frame, rollout_module.rollout

    def counting_render(*args, **kwargs):
        rendered.append(1)
        return render_frame(*args, **kwargs)

    class CheckedWriter(rendering.VideoWriter):
        def append(self, frame):
            assert len(rendered) == self.frames + 1  # each frame is encoded as it is rendered
            super().append(frame)

    class CheckedSheet(synth.ContactSheet):
        def add(self, frame):
            super().add(frame)
            held.append(self.held)

    monkeypatch.setattr(rendering, "render_frame", counting_render)
    monkeypatch.setattr(rendering, "VideoWriter", CheckedWriter)
    monkeypatch.setattr(synth, "ContactSheet", CheckedSheet)

    def recorded_rollout(*args, **kwargs):
        runs.append(rollout(*args, **kwargs))
        return runs[-1]

    monkeypatch.setattr(rollout_module, "rollout", recorded_rollout)
    out = tmp_path / "demo"
    argv = ["--object", "sphere", "--policy", str(policy), "--out", str(out),
            "--no-paper-metrics", *TINY]  # fmt: skip
    assert main(argv) == 0
    frames = json.loads((out / "metrics.json").read_text())["rollout"]["frames"]
    assert len(rendered) == frames and runs[0].frames == []  # the rollout kept no frames
    assert 0 < max(held) <= KEEP_PER_TILE * 12 + 1  # the sheet's bound, whatever the length
    cap = cv2.VideoCapture(str(out / "synthesis.mp4"))
    decoded = 0
    while cap.read()[0]:
        decoded += 1
    assert decoded == frames and cap.get(cv2.CAP_PROP_FRAME_WIDTH) == 64
    assert [p.name for p in tmp_path.iterdir()] == ["demo"]  # stale staging folder removed


def test_the_size_error_suggests_a_scale_synthesize_accepts(policy, tmp_path, capsys):
    import re
    import shlex

    import trimesh

    path = tmp_path / "box_mm.stl"
    trimesh.creation.box(extents=(80.0, 60.0, 50.0)).export(path)  # millimetres
    out = tmp_path / "mm"
    args = ["--object", str(path), "--policy", str(policy), "--no-video", "--no-paper-metrics"]
    assert main([*args, "--out", str(out), *TINY]) == 2
    err = capsys.readouterr().err
    found = re.search(r"'([^']*)' to 'python -m smplx_assets objects info' or 'python -m "
                      r"hoi_agents.synthesize'", err)  # fmt: skip
    assert found, err
    assert main([*args, *shlex.split(found.group(1)), "--out", str(out), *TINY]) == 0
    metrics = json.loads((out / "metrics.json").read_text())
    assert metrics["rollout"]["frames"] > 1
