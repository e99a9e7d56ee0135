"""The packages' imports form no circle, and no package imports one above it.

The layers, bottom first: ``smplx_assets`` (the humanoid and its assets), ``hoi_envs`` (the
environments), ``hoi_agents`` (training and evaluation). The imports are read with ``ast``
from every ``.py`` file of the three packages, at module level and inside functions alike
(deferred imports load the same code, only later), ``TYPE_CHECKING`` blocks included.

How an import maps to a file:

* ``import a.b`` and ``from a.b import name`` depend on the file of module ``a.b``: ``a/b.py``,
  or ``a/b/__init__.py`` for a package (so the lazy ``__getattr__`` re-exports of a package's
  ``__init__.py`` count as imports of that file, and what they import as its imports);
* ``from a import b`` with a submodule ``a.b`` depends on ``a/b.py`` (or ``a/b/__init__.py``);
* relative imports resolve against the importing file's package.

The parent packages Python runs first (``a/__init__.py`` for ``import a.b``) are not counted:
a submodule may import a sibling while its package's ``__init__.py`` is still running, so
they close no loop that fails. Modules loaded by name (``importlib.import_module``) are not
seen.
"""

from __future__ import annotations

import ast
from collections.abc import Iterable, Mapping
from pathlib import Path

import pytest

REPO = Path(__file__).resolve().parents[1]
#: The packages, bottom layer first.
LAYERS = ("smplx_assets", "hoi_envs", "hoi_agents")


def module_files(root: Path, packages: Iterable[str]) -> dict[str, Path]:
    """Dotted module name -> file, for every ``.py`` file of ``packages`` under ``root``."""
    modules: dict[str, Path] = {}
    for package in packages:
        for path in sorted((root / package).rglob("*.py")):
            parts = list(path.relative_to(root).with_suffix("").parts)
            if parts[-1] == "__init__":
                parts.pop()
            modules[".".join(parts)] = path
    return modules


def _base(module: str, is_package: bool, node: ast.ImportFrom) -> str:
    if not node.level:
        return node.module or ""
    package = module if is_package else module.rpartition(".")[0]
    for _ in range(node.level - 1):
        package = package.rpartition(".")[0]
    return f"{package}.{node.module}" if node.module else package


def imported_modules(path: Path, module: str, modules: Iterable[str]) -> set[str]:
    """The dotted names of the modules ``path`` (module ``module``) imports, anywhere in it.

    ``from a import b`` names ``a.b`` when that is one of ``modules`` (a submodule), else
    ``a``; names outside ``modules`` (third-party) are kept as written.
    """
    known = set(modules)
    tree = ast.parse(path.read_text(encoding="utf-8"), filename=str(path))
    is_package = path.name == "__init__.py"
    names: set[str] = set()
    for node in ast.walk(tree):
        if isinstance(node, ast.Import):
            names.update(alias.name for alias in node.names)
        elif isinstance(node, ast.ImportFrom):
            base = _base(module, is_package, node)
            for alias in node.names:
                sub = f"{base}.{alias.name}"
                names.add(sub if sub in known else base)
    return names


def import_graph(modules: Mapping[str, Path]) -> dict[Path, dict[Path, str]]:
    """File -> {file of the tree it imports: the dotted name it was imported as}."""
    graph: dict[Path, dict[Path, str]] = {}
    for module, path in modules.items():
        names = imported_modules(path, module, modules)
        graph[path] = {modules[n]: n for n in sorted(names) if n in modules and modules[n] != path}
    return graph


def cycles(graph: Mapping[Path, Mapping[Path, str]]) -> list[list[Path]]:
    """The strongly connected components of more than one file (Tarjan), each sorted."""
    index: dict[Path, int] = {}
    low: dict[Path, int] = {}
    stack: list[Path] = []
    on_stack: set[Path] = set()
    found: list[list[Path]] = []

    def visit(node: Path) -> None:
        index[node] = low[node] = len(index)
        stack.append(node)
        on_stack.add(node)
        for succ in graph.get(node, {}):
            if succ not in index:
                visit(succ)
                low[node] = min(low[node], low[succ])
            elif succ in on_stack:
                low[node] = min(low[node], index[succ])
        if low[node] == index[node]:
            component = []
            while True:
                top = stack.pop()
                on_stack.discard(top)
                component.append(top)
                if top == node:
                    break
            if len(component) > 1:
                found.append(sorted(component))

    for node in sorted(graph):
        if node not in index:
            visit(node)
    return found


def _describe(component: list[Path], graph: Mapping[Path, Mapping[Path, str]]) -> str:
    members = set(component)
    ties = [
        f"  {a.relative_to(REPO)} -> {b.relative_to(REPO)} ({name})"
        for a in component
        for b, name in sorted(graph[a].items())
        if b in members
    ]
    files = ", ".join(str(p.relative_to(REPO)) for p in component)
    return f"import circle of {len(component)} files: {files}\n" + "\n".join(ties)


@pytest.fixture(scope="module")
def graph() -> dict[Path, dict[Path, str]]:
    return import_graph(module_files(REPO, LAYERS))


def test_the_walker_resolves_relative_submodule_and_deferred_imports(tmp_path):
    pkg = tmp_path / "pkg"
    (pkg / "sub").mkdir(parents=True)
    (pkg / "__init__.py").write_text("def __getattr__(name):\n    from pkg import b\n")
    (pkg / "a.py").write_text("from . import b\nfrom .sub import c as _c\n")
    (pkg / "b.py").write_text("def f():\n    from pkg.sub.c import g\n")
    (pkg / "sub" / "__init__.py").write_text("")
    (pkg / "sub" / "c.py").write_text("from .. import a\nfrom pkg import f\n")
    g = import_graph(module_files(tmp_path, ["pkg"]))
    rel = {a.relative_to(tmp_path).as_posix(): {b.relative_to(tmp_path).as_posix() for b in t}
           for a, t in g.items()}  # fmt: skip
    assert rel["pkg/__init__.py"] == {"pkg/b.py"}
    assert rel["pkg/a.py"] == {"pkg/b.py", "pkg/sub/c.py"}
    assert rel["pkg/b.py"] == {"pkg/sub/c.py"}
    assert rel["pkg/sub/c.py"] == {"pkg/a.py", "pkg/__init__.py"}  # `f` is no module
    assert [[p.name for p in c] for c in cycles(g)] == [["__init__.py", "a.py", "b.py", "c.py"]]


def test_no_import_circle(graph):
    found = cycles(graph)
    assert not found, "\n".join(_describe(c, graph) for c in found)


@pytest.mark.parametrize("layer", range(len(LAYERS) - 1))
def test_no_layer_imports_one_above_it(layer):
    package, above = LAYERS[layer], LAYERS[layer + 1 :]
    modules = module_files(REPO, [package])
    bad = sorted(
        f"{path.relative_to(REPO)} imports {name}"
        for module, path in modules.items()
        for name in imported_modules(path, module, modules)
        if name.split(".")[0] in above
    )
    assert not bad, f"{package} may import only the layers below it:\n" + "\n".join(bad)


def test_python_fcl_is_imported_only_where_fcl_geometry_is_built():
    """No module of ours imports python-fcl at module level; only building FCL geometry does
    (``hand_shapes.load_fcl``). NOTE: trimesh imports it on its own when it is installed."""
    import ast

    top_level = []
    for path in module_files(REPO, LAYERS).values():
        tree = ast.parse(path.read_text(encoding="utf-8"))
        for node in tree.body:
            names = []
            if isinstance(node, ast.Import):
                names = [a.name for a in node.names]
            elif isinstance(node, ast.ImportFrom) and node.module:
                names = [node.module]
            if any(n == "fcl" or n.startswith("fcl.") for n in names):
                top_level.append(str(path))
    assert not top_level, f"module-level python-fcl imports: {top_level}"
