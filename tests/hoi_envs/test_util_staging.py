"""Staging folders: removed on errors and interrupts; those of killed processes on the next run."""

from __future__ import annotations

import os
import signal
import subprocess
import sys
import textwrap
import time

import pytest

from hoi_envs.util import staging


def _dead_pid() -> int:
    proc = subprocess.Popen([sys.executable, "-c", "pass"])
    proc.wait()
    return proc.pid


def _staging(folder, name, host, pid, age_s=0.0):
    path = folder / f".{name}.staging-{host}-{pid}-abcd_123"
    path.mkdir()
    (path / "motion.npz").write_bytes(b"partial")
    stamp = time.time() - age_s
    os.utime(path, (stamp, stamp))
    return path


def test_renamed_folder_is_the_output(tmp_path):
    target = tmp_path / "out" / "demo"
    with staging.staged_dir(target) as tmp:
        assert tmp.parent == target.parent and tmp.name.startswith(".demo.staging-")
        (tmp / "a.txt").write_text("x")
        os.replace(tmp, target)
    assert [p.name for p in target.parent.iterdir()] == ["demo"]
    assert (target / "a.txt").read_text() == "x"


@pytest.mark.parametrize("error", [RuntimeError, KeyboardInterrupt])
def test_error_or_interrupt_removes_the_folder(tmp_path, error):
    with pytest.raises(error), staging.staged_dir(tmp_path / "demo") as tmp:
        (tmp / "a.txt").write_text("x")
        raise error
    assert list(tmp_path.iterdir()) == []


def test_stale_folders_go_live_ones_stay(tmp_path):
    host = staging._host()
    dead = _staging(tmp_path, "demo", host, _dead_pid())
    live = _staging(tmp_path, "demo", host, os.getpid())
    old_elsewhere = _staging(tmp_path, "other", "elsewhere-7", 12, age_s=staging.STALE_AFTER_S + 60)
    new_elsewhere = _staging(tmp_path, "other2", "elsewhere-7", 12)
    unrelated = tmp_path / ".demo.cache"
    unrelated.mkdir()
    removed = staging.remove_stale(tmp_path)
    assert sorted(removed) == sorted([dead, old_elsewhere])
    assert {p.name for p in tmp_path.iterdir()} == {live.name, new_elsewhere.name, unrelated.name}


def test_folder_of_a_killed_process_is_removed_by_the_next_run(tmp_path):
    target = tmp_path / "demo"
    script = textwrap.dedent(f"""
        import os, signal
        from hoi_envs.util.staging import staged_dir

        with staged_dir({str(target)!r}) as tmp:
            (tmp / "motion.npz").write_bytes(b"partial")
            os.kill(os.getpid(), signal.SIGKILL)
    """)
    proc = subprocess.run([sys.executable, "-c", script], check=False, timeout=60)
    assert proc.returncode == -signal.SIGKILL
    (left,) = tmp_path.iterdir()  # SIGKILL skips every clean-up
    assert left.name.startswith(".demo.staging-")
    with staging.staged_dir(target) as tmp:
        assert not left.exists() and list(tmp_path.iterdir()) == [tmp]
    assert list(tmp_path.iterdir()) == []


def test_sigterm_runs_the_clean_up(tmp_path):
    target = tmp_path / "demo"
    script = textwrap.dedent(f"""
        import os, signal, time
        from hoi_envs.util.staging import sigterm_as_exit, staged_dir

        with sigterm_as_exit(), staged_dir({str(target)!r}) as tmp:
            (tmp / "motion.npz").write_bytes(b"partial")
            os.kill(os.getpid(), signal.SIGTERM)
            time.sleep(30)
    """)
    proc = subprocess.run([sys.executable, "-c", script], check=False, timeout=60)
    assert proc.returncode == 128 + signal.SIGTERM
    assert list(tmp_path.iterdir()) == []
