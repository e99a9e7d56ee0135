"""Atomic writes and the cache root."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest

from hoi_envs.util import io


def test_cache_dir_honours_the_environment(tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    monkeypatch.setenv("HOI_CACHE_DIR", str(tmp_path / "c"))
    assert io.cache_dir() == tmp_path / "c"
    assert io.cache_dir("grasps") == tmp_path / "c" / "grasps"
    assert io.cache_dir("motion/user") == tmp_path / "c" / "motion" / "user"
    assert not (tmp_path / "c").exists()  # a path, not created


def test_cache_dir_default_is_under_home(tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    monkeypatch.delenv("HOI_CACHE_DIR", raising=False)
    monkeypatch.setenv("HOME", str(tmp_path))
    assert io.cache_dir("sdf") == tmp_path / ".cache" / "hoi" / "sdf"


def test_cache_dir_empty_variable_means_default(
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    monkeypatch.setenv("HOI_CACHE_DIR", "")
    monkeypatch.setenv("HOME", str(tmp_path))
    assert io.cache_dir() == tmp_path / ".cache" / "hoi"


def test_round_trips(tmp_path: Path) -> None:
    assert io.write_bytes(tmp_path / "a" / "b.bin", b"\x00\x01").read_bytes() == b"\x00\x01"
    assert io.write_text(tmp_path / "t.txt", "héllo").read_text(encoding="utf-8") == "héllo"
    data = {"x": [1, 2], "y": "z"}
    assert json.loads(io.write_json(tmp_path / "d.json", data, indent=1).read_text()) == data
    for compressed in (False, True):
        path = io.write_npz(tmp_path / f"a{compressed}.npz", compressed=compressed, v=np.arange(4))
        with np.load(path) as f:
            np.testing.assert_array_equal(f["v"], np.arange(4))


def test_npz_written_under_exactly_the_given_name(tmp_path: Path) -> None:
    io.write_npz(tmp_path / "clip.data", v=np.zeros(2))
    assert sorted(p.name for p in tmp_path.iterdir()) == ["clip.data"]


def test_failed_write_keeps_the_old_file_and_leaves_no_temp(tmp_path: Path) -> None:
    target = io.write_text(tmp_path / "f.txt", "old")
    with pytest.raises(RuntimeError, match="boom"), io.atomic_open(target, "w") as fh:
        fh.write("half of the new")
        raise RuntimeError("boom")
    assert target.read_text() == "old"
    assert [p.name for p in tmp_path.iterdir()] == ["f.txt"]


def test_atomic_path_keeps_the_suffix_and_replaces(tmp_path: Path) -> None:
    target = tmp_path / "sub" / "fig.png"
    with io.atomic_path(target) as tmp:
        assert tmp.parent == target.parent and tmp.suffix == ".png" and tmp != target
        assert not target.exists()  # nothing visible until the block ends
        tmp.write_bytes(b"png")
    assert target.read_bytes() == b"png"
    assert [p.name for p in target.parent.iterdir()] == ["fig.png"]


def test_atomic_open_refuses_read_and_append_modes(tmp_path: Path) -> None:
    for mode in ("r", "a", "rb+"):
        with pytest.raises(ValueError, match="mode"), io.atomic_open(tmp_path / "x", mode):
            pass


def test_json_safe_makes_numpy_nan_and_paths_json_values():
    import json
    from pathlib import Path

    from hoi_envs.util.io import json_safe

    value = {"a": np.float32(1.5), 2: [np.nan, np.inf, np.arange(2)], "p": Path("x/y"),
             "t": (np.int64(3), None)}  # fmt: skip
    got = json_safe(value)
    assert got == {"a": 1.5, "2": [None, None, [0, 1]], "p": "x/y", "t": [3, None]}
    json.dumps(got, allow_nan=False)
