"""The test suite never writes into the user's cache (``~/.cache/hoi``)."""

from __future__ import annotations

import os
import subprocess
import sys
from pathlib import Path

import pytest

REPO = Path(__file__).resolve().parents[1]


@pytest.mark.slow
def test_suite_with_fresh_home_leaves_no_user_cache(tmp_path: Path) -> None:
    home = tmp_path / "home"
    home.mkdir()
    env = {
        k: v for k, v in os.environ.items() if k != "HOI_CACHE_DIR" and not k.startswith("PYTEST_")
    }
    env["HOME"] = str(home)
    # A module that fills the object, model and grasp caches.
    cmd = [sys.executable, "-m", "pytest", "-q", "-p", "no:cacheprovider",
           "--basetemp", str(tmp_path / "bt"), "tests/smplx_assets/test_scene_cli.py"]  # fmt: skip
    proc = subprocess.run(cmd, cwd=REPO, env=env, capture_output=True, text=True, timeout=600)
    assert proc.returncode == 0, proc.stdout[-3000:] + proc.stderr[-3000:]
    assert not (home / ".cache" / "hoi").exists()
    assert any((tmp_path / "bt" / "hoi_cache").iterdir())  # the run's caches went here
