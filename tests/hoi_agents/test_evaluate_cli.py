import json

import numpy as np
import pytest
from bad_motion_files import BAD_KINDS, write_bad_file

from hoi_agents.cli.evaluate import main, output_dir
from hoi_envs.motion.export import load_smplx_npz, record_from_qpos, save_smplx_npz
from smplx_assets.humanoid.body import neutral_body
from smplx_assets.objects.library import load_object
from smplx_assets.scene import SceneConfig, build_scene

N = 10


def _motion(path, lift=0.0):
    body = neutral_body()
    m = build_scene(SceneConfig(variant="full", body=body, object=load_object("box")))
    q = np.tile(m.qpos0, (N, 1))
    q[:, 2] += lift
    return save_smplx_npz(path, record_from_qpos(q, m, body.smplx_pelvis, 30.0, object_name="box"))


def _args(out, *src):
    return [*src, "--object", "box", "--out", str(out), "--sdf-resolution", "16"]


def test_motion_files_end_to_end_and_no_overwrite(tmp_path, capsys):
    a, b = _motion(tmp_path / "a.npz"), _motion(tmp_path / "b.npz", lift=0.03)
    out = tmp_path / "eval"
    assert main(_args(out, "--motion", str(a), str(b))) == 0
    doc = json.loads((out / "metrics.json").read_text())
    assert doc["split"] == "test" and doc["object"] == "box"
    row = doc["table"]["rows"]["Ours"]
    per = doc["results"]["Ours"]["per_motion"]
    assert [p["name"] for p in per] == [str(a), str(b)]
    assert per[1]["approach"]["gd"] == pytest.approx(per[0]["approach"]["gd"] + 0.03, abs=1e-6)
    assert row["approach"]["gd"] == pytest.approx(
        100 * np.mean([p["approach"]["gd"] for p in per]))  # cm  # fmt: skip
    assert row["manipulation"]["ttr"] is None  # JSON null, not NaN
    md = (out / "metrics.md").read_text()
    assert md.splitlines()[2].startswith("| Ours |") and "Appr. GD [cm]" in md
    assert (out / "metrics.png").stat().st_size > 1000
    assert "wrote" in capsys.readouterr().out
    before = (out / "metrics.json").read_bytes()
    assert main(_args(out, "--motion", str(a))) == 0  # second run: new subfolder
    assert (out / "metrics.json").read_bytes() == before
    second = out / "eval-000" / "metrics.json"
    assert json.loads(second.read_text())["results"]["Ours"]["per_motion"][0]["name"] == str(a)


def test_reference_clips_gt_row_with_and_without_smoothing(tmp_path):
    clips = tmp_path / "clips"
    clips.mkdir()
    _motion(clips / "c0.npz")
    out = tmp_path / "ev"
    assert main([*_args(out, "--reference-clips", str(clips)), "--with-and-without-smoothing"]) == 0
    doc = json.loads((out / "metrics.json").read_text())
    assert list(doc["table"]["rows"]) == ["GT w/o smoothing", "GT"]
    assert doc["results"]["GT"]["smooth_sigma"] == 2.0
    md = (out / "metrics.md").read_text()
    assert "| GT w/o smoothing |" in md and "| GT |" in md


def test_bad_inputs_exit_2(tmp_path, capsys):
    assert main(_args(tmp_path / "o", "--motion", str(tmp_path / "missing.npz"))) == 2
    assert "does not exist" in capsys.readouterr().err
    bad = tmp_path / "bad.npz"
    np.savez(bad, transl=np.zeros((3, 3)))
    assert main(_args(tmp_path / "o2", "--motion", str(bad))) == 2
    assert "missing key" in capsys.readouterr().err


def test_failed_run_leaves_no_output_folder(tmp_path, capsys):
    bad = tmp_path / "bad.npz"
    bad.write_bytes(b"not an npz")
    out = tmp_path / "eval"
    assert main(_args(out, "--motion", str(bad))) == 2
    assert "bad.npz" in capsys.readouterr().err
    assert not out.exists()
    # The next (good) run therefore lands in the folder itself, not in eval-000.
    assert main([*_args(out, "--motion", str(_motion(tmp_path / "a.npz"))), "--split", "val"]) == 0
    assert json.loads((out / "metrics.json").read_text())["split"] == "val"
    assert not (out / "eval-000").exists()


def test_directories_given_as_files_are_named(tmp_path, capsys):
    folder = tmp_path / "folder"
    folder.mkdir()
    motion = str(_motion(tmp_path / "a.npz"))
    with pytest.raises(SystemExit) as exc:
        main([*_args(tmp_path / "o", "--motion", motion), "--smplx-model", str(folder)])
    assert exc.value.code == 2
    assert f"--smplx-model {folder} is a directory" in capsys.readouterr().err
    assert main(["--motion", motion, "--object", str(folder), "--out", str(tmp_path / "o")]) == 2
    assert str(folder) in capsys.readouterr().err
    assert main(_args(tmp_path / "o", "--motion", str(folder))) == 2
    assert f"no .npz motion files in {folder}" in capsys.readouterr().err
    assert not (tmp_path / "o").exists()


def test_unreadable_mesh_is_named(tmp_path, capsys):
    mesh = tmp_path / "garbage.stl"
    mesh.write_bytes(bytes(range(256)) * 4)
    motion = str(_motion(tmp_path / "a.npz"))
    argv = ["--motion", motion, "--object", str(mesh), "--out", str(tmp_path / "o")]
    assert main(argv) == 2
    assert "garbage.stl" in capsys.readouterr().err
    assert not (tmp_path / "o").exists()


def test_output_dir_never_reused(tmp_path):
    first = output_dir(tmp_path / "e")
    assert first == tmp_path / "e"
    assert output_dir(tmp_path / "e").name == "eval-000"
    assert output_dir(tmp_path / "e").name == "eval-001"


def test_policy_rollout_deterministic(tmp_path, body_prior_run):
    args = ["--policy", str(body_prior_run), "--episodes", "2", "--episode-steps", "8",
            "--seed", "3"]  # fmt: skip
    assert main(_args(tmp_path / "p1", *args)) == 0
    assert main(_args(tmp_path / "p2", *args)) == 0
    d1 = json.loads((tmp_path / "p1" / "metrics.json").read_text())
    d2 = json.loads((tmp_path / "p2" / "metrics.json").read_text())
    assert d1["results"] == d2["results"] and d1["source"]["returns"] == d2["source"]["returns"]
    rec = load_smplx_npz(tmp_path / "p1" / "motions" / "episode_000.npz")
    assert rec.n_frames == 9 and rec.object_name == "box" and rec.wrist_targets is not None
    assert not rec.right_hand_pose.any()  # the body prior has no finger joints
    other = load_smplx_npz(tmp_path / "p1" / "motions" / "episode_001.npz")
    assert not np.allclose(other.body_pose, rec.body_pose)  # another seed and latent


@pytest.fixture(scope="module")
def real_motion(tmp_path_factory):
    return _motion(tmp_path_factory.mktemp("real") / "real.npz")


@pytest.mark.parametrize("kind", sorted(BAD_KINDS))
def test_bad_motion_files_exit_2_naming_the_file(tmp_path, capsys, real_motion, kind):
    bad = write_bad_file(kind, tmp_path, real_motion)
    out = tmp_path / "eval"
    assert main(_args(out, "--motion", str(real_motion), str(bad))) == 2
    err = capsys.readouterr().err.strip()
    assert err.startswith("error: ") and "\n" not in err and "Traceback" not in err
    assert str(bad) in err and BAD_KINDS[kind] in err, err
    assert not out.exists()
