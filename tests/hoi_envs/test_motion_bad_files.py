"""Bad motion files: one clear error naming the file and what is wrong, exit status 2."""

from __future__ import annotations

import numpy as np
import pytest
from bad_motion_files import BAD_KINDS, write_bad_file

from hoi_envs.motion.__main__ import main
from hoi_envs.motion.archive import NpzFileError, read_npz
from hoi_envs.motion.clip import ClipFormatError, load_npz, rest_clip, save_npz
from hoi_envs.motion.export import MotionFormatError, clip_record, load_smplx_npz, save_smplx_npz


@pytest.fixture(scope="module")
def real_clip(tmp_path_factory):
    return save_npz(rest_clip("still", 40), tmp_path_factory.mktemp("clip") / "still.npz")


@pytest.fixture(scope="module")
def real_motion(tmp_path_factory, real_clip):
    path = tmp_path_factory.mktemp("motion") / "still_smplx.npz"
    return save_smplx_npz(path, clip_record(load_npz(real_clip)))


@pytest.mark.parametrize("kind", sorted(BAD_KINDS))
def test_clip_loader_names_the_file_and_the_fault(tmp_path, real_clip, kind):
    path = write_bad_file(kind, tmp_path, real_clip)
    with pytest.raises(ClipFormatError) as err:
        load_npz(path)
    assert str(path) in str(err.value) and BAD_KINDS[kind] in str(err.value), err.value
    assert "pickled" not in str(err.value)


@pytest.mark.parametrize("kind", sorted(BAD_KINDS))
def test_smplx_loader_names_the_file_and_the_fault(tmp_path, real_motion, kind):
    path = write_bad_file(kind, tmp_path, real_motion)
    with pytest.raises(MotionFormatError) as err:
        load_smplx_npz(path)
    assert str(path) in str(err.value) and BAD_KINDS[kind] in str(err.value), err.value


@pytest.mark.parametrize("command", ["info", "export"])
@pytest.mark.parametrize("kind", sorted(BAD_KINDS))
def test_motion_cli_exits_2_with_one_line(tmp_path, real_clip, capsys, command, kind):
    path = write_bad_file(kind, tmp_path, real_clip)
    out = tmp_path / "out" / "smplx.npz"
    argv = [command, str(path)] + ([str(out)] if command == "export" else [])
    assert main(argv) == 2
    err = capsys.readouterr().err.strip()
    assert err.startswith("error: ") and "\n" not in err and "Traceback" not in err
    assert str(path) in err and BAD_KINDS[kind] in err, err
    assert not out.parent.exists()


def test_bvh_error_names_the_import_command(tmp_path, real_clip, real_motion):
    path = write_bad_file("bvh_text", tmp_path, real_clip)
    with pytest.raises(ClipFormatError, match=r"not an \.npz motion") as err:
        load_npz(path)
    assert f"python -m hoi_envs.motion import bvh {path}" in str(err.value)
    # A tool reading SMPL-X motions also says how to get one from the imported clip.
    with pytest.raises(MotionFormatError, match=r"python -m hoi_envs\.motion export"):
        load_smplx_npz(path)


def test_a_file_of_the_other_format_is_named_as_such(real_clip, real_motion):
    with pytest.raises(MotionFormatError, match=r"motion-library clip.*hoi_envs.motion export"):
        load_smplx_npz(real_clip)
    with pytest.raises(ClipFormatError, match="is an SMPL-X motion"):
        load_npz(real_motion)


def test_read_npz_other_faults(tmp_path):
    np.save(tmp_path / "one.npy", np.zeros(3))
    with pytest.raises(NpzFileError, match=r"single \.npy array"):
        read_npz(tmp_path / "one.npy")
    np.savez(tmp_path / "obj.npz", x=np.array([{"a": 1}], dtype=object))
    with pytest.raises(NpzFileError, match="key 'x' holds pickled Python objects"):
        read_npz(tmp_path / "obj.npz")
    assert read_npz(tmp_path / "obj.npz", allow_pickle=True)["x"][0] == {"a": 1}
    with pytest.raises(FileNotFoundError, match="no such file"):
        read_npz(tmp_path / "missing.npz")
    with pytest.raises(FileNotFoundError, match="is a directory"):
        read_npz(tmp_path)
