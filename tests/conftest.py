"""Shared fixtures: a seeded rng, a fixed torch thread count, and a temporary cache root.

Torch runs single-threaded in every test unless ``HOI_TEST_TORCH_THREADS`` names another
count (``make test-matrix`` runs the suite with 1 and 2 threads, and with and without a
forced ``OPENBLAS_CORETYPE``, to show that no test depends on one BLAS or threading path).

Every test runs with ``HOI_CACHE_DIR`` pointing at a folder under pytest's temporary
directory, so the suite never reads or writes the user's ``~/.cache/hoi``. The folder is
shared by the whole run (all xdist workers): the caches are content-addressed and written
atomically, so workers may fill them concurrently, and rebuilding the motion library,
objects and grasps once per test would multiply the suite's time. A test that needs an
empty cache sets its own ``HOI_CACHE_DIR`` with ``monkeypatch``.

The motion library's grasp group is built over one small object (``HOI_GRASP_CLIP_OBJECTS``,
inherited by the commands the tests start): its default set synthesises grasps of 200
objects, and every env of a hand prior trained on it (the shipped one) starts from its clips.
Likewise the walk group holds 4 walks (``HOI_WALK_CLIPS``; ``BodyTracking-v0`` tracks them).
"""

from __future__ import annotations

import os
from collections.abc import Iterator
from pathlib import Path

import numpy as np
import pytest

from hoi_envs.util.io import CACHE_ENV_VAR

os.environ.setdefault("MUJOCO_GL", "egl")
os.environ.setdefault("HOI_GRASP_CLIP_OBJECTS", "sphere@0.8")
os.environ.setdefault("PYOPENGL_PLATFORM", "egl")
os.environ.setdefault("HOI_WALK_CLIPS", "4")


@pytest.fixture(scope="session", autouse=True)
def _temporary_cache_root(
    request: pytest.FixtureRequest, tmp_path_factory: pytest.TempPathFactory
) -> Iterator[Path]:
    base = tmp_path_factory.getbasetemp()
    # NOTE: under xdist each worker has its own basetemp (``popen-gwN``) below one shared
    # run folder; the cache goes there so the workers share it. ``workerinput`` marks a
    # worker (an environment variable would leak into pytest runs the tests start).
    worker = hasattr(request.config, "workerinput")
    root = (base.parent if worker else base) / "hoi_cache"
    root.mkdir(parents=True, exist_ok=True)
    previous = os.environ.get(CACHE_ENV_VAR)
    os.environ[CACHE_ENV_VAR] = str(root)
    yield root
    if previous is None:
        os.environ.pop(CACHE_ENV_VAR, None)
    else:
        os.environ[CACHE_ENV_VAR] = previous


@pytest.fixture
def rng() -> np.random.Generator:
    return np.random.default_rng(0)


TORCH_THREADS_ENV_VAR = "HOI_TEST_TORCH_THREADS"


def _test_torch_threads() -> int:
    raw = os.environ.get(TORCH_THREADS_ENV_VAR, "1")
    if not raw.isdigit() or int(raw) < 1:
        raise pytest.UsageError(f"{TORCH_THREADS_ENV_VAR}={raw!r}: expected a positive integer")
    return int(raw)


@pytest.fixture(autouse=True)
def _fixed_torch_threads():
    try:
        import torch
    except ImportError:  # pragma: no cover
        yield
        return
    n = torch.get_num_threads()
    torch.set_num_threads(_test_torch_threads())
    yield
    torch.set_num_threads(n)
