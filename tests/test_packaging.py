"""The wheel's declarations in ``setup.cfg``, read by setuptools' own parser (no build).

* every file of the shipped data folders (pretrained policies, presets, ablation variants)
  lies in a discovered (namespace) package and matches that package's ``package_data``, so a
  wheel carries it without setuptools' "Package would be ignored" warning;
* the torch floor is no lower than the floor stable-baselines3 itself declares;
* the installed (tested) versions satisfy every requirement, and ``python_requires`` is no
  lower than what the installed dependencies need.
"""

from __future__ import annotations

import fnmatch
import importlib.metadata
import sys
from pathlib import Path

import pytest
from packaging.requirements import Requirement
from packaging.specifiers import SpecifierSet
from packaging.version import Version

setupcfg = pytest.importorskip("setuptools.config.setupcfg")

ROOT = Path(__file__).resolve().parents[1]
DATA_FOLDERS = ("hoi_agents/training/pretrained", "hoi_agents/training/presets")


@pytest.fixture(scope="module")
def options() -> dict:
    return setupcfg.read_configuration(ROOT / "setup.cfg")["options"]


def _requirements(options: dict) -> dict[str, Requirement]:
    reqs = [Requirement(line) for line in options["install_requires"]]
    return {importlib.metadata.metadata(r.name)["Name"].lower(): r for r in reqs}


def _floor(spec: SpecifierSet) -> Version | None:
    floors = [Version(s.version) for s in spec if s.operator in (">=", "==", "~=")]
    return max(floors, default=None)


def _is_shipped(path: Path, packages: set[str], package_data: dict[str, list[str]]) -> bool:
    package = ".".join(path.parent.relative_to(ROOT).parts)
    if package not in packages:
        return False
    patterns = package_data.get("", []) + package_data.get(package, [])
    return any(fnmatch.fnmatch(path.name, pattern) for pattern in patterns)


def test_every_shipped_data_file_is_declared(options):
    packages = set(options["packages"])
    files = [
        p
        for folder in DATA_FOLDERS
        for p in sorted((ROOT / folder).rglob("*"))
        if p.is_file() and "__pycache__" not in p.parts and p.suffix != ".pyc"
    ]
    assert any(p.name == "checkpoint.zip" for p in files)
    assert any(p.parent.name == "ablations" and p.suffix == ".yaml" for p in files)
    missing = [
        str(p.relative_to(ROOT))
        for p in files
        if p.suffix != ".py" and not _is_shipped(p, packages, options["package_data"])
    ]
    assert not missing, f"files outside their own package's package_data in setup.cfg: {missing}"


def test_packages_hold_no_bytecode_folders(options):
    assert not [p for p in options["packages"] if "__pycache__" in p]


def test_an_undeclared_file_is_caught(options):
    stray = ROOT / "hoi_agents/training/presets/notes.txt"
    assert not _is_shipped(stray, set(options["packages"]), options["package_data"])


def test_torch_floor_covers_stable_baselines3(options):
    sb3 = [Requirement(r) for r in importlib.metadata.requires("stable-baselines3") or []]
    sb3_torch = next(r for r in sb3 if r.name == "torch" and not r.marker)
    ours = _requirements(options)["torch"]
    assert _floor(ours.specifier) is not None
    assert _floor(ours.specifier) >= _floor(sb3_torch.specifier), (
        f"setup.cfg has {ours}, stable-baselines3 requires {sb3_torch}"
    )


def test_installed_versions_satisfy_the_requirements(options):
    unmet = {}
    for name, req in _requirements(options).items():
        version = importlib.metadata.version(name)
        if not req.specifier.contains(version, prereleases=True):
            unmet[str(req)] = version
    assert not unmet, f"installed versions outside setup.cfg's ranges: {unmet}"


def test_python_requires_covers_the_dependencies(options):
    ours = SpecifierSet(options["python_requires"])
    assert ours.contains(".".join(map(str, sys.version_info[:3])))
    needs = {}
    for name in _requirements(options):
        spec = importlib.metadata.metadata(name).get("Requires-Python")
        floor = _floor(SpecifierSet(spec)) if spec else None
        if floor is not None:
            needs[name] = floor
    assert _floor(ours) >= max(needs.values()), f"python_requires {ours}; dependencies: {needs}"
