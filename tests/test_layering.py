"""The layers talk through public names only: ``stochastic`` builds on parachute_env's public API,
never on a private module or name (those may change under it without notice)."""

from __future__ import annotations

import ast
import pathlib

import pytest

import stochastic

_ROOT = pathlib.Path(stochastic.__file__).resolve().parent


def _private_imports(path: pathlib.Path) -> list[str]:
    """Every ``parachute_env`` import in ``path`` that names a private module or name (a component
    or an imported name starting with an underscore), and every private attribute read off an
    imported parachute_env module, as 'line: text'."""
    tree = ast.parse(path.read_text(), str(path))
    found = []
    modules = set()  # local names bound to parachute_env modules
    for node in ast.walk(tree):
        if isinstance(node, ast.ImportFrom) and node.level == 0 and node.module \
                and node.module.split(".")[0] == "parachute_env":
            parts = node.module.split(".")
            if any(p.startswith("_") for p in parts):
                found.append(f"{node.lineno}: from {node.module} import ...")
            for alias in node.names:
                if alias.name.startswith("_"):
                    found.append(f"{node.lineno}: from {node.module} import {alias.name}")
                modules.add(alias.asname or alias.name)
        elif isinstance(node, ast.Import):
            for alias in node.names:
                parts = alias.name.split(".")
                if parts[0] == "parachute_env":
                    if any(p.startswith("_") for p in parts):
                        found.append(f"{node.lineno}: import {alias.name}")
                    modules.add(alias.asname or parts[0])
    for node in ast.walk(tree):
        if isinstance(node, ast.Attribute) and node.attr.startswith("_") and not node.attr.startswith("__"):
            base = node.value
            while isinstance(base, ast.Attribute):
                base = base.value
            if isinstance(base, ast.Name) and base.id == "parachute_env":
                found.append(f"{node.lineno}: {ast.unparse(node)}")
    return found


@pytest.mark.parametrize("path", sorted(_ROOT.rglob("*.py")), ids=lambda p: str(p.relative_to(_ROOT)))
def test_stochastic_imports_nothing_private_from_parachute_env(path):
    assert _private_imports(path) == []


def test_the_check_finds_private_imports(tmp_path):
    src = tmp_path / "m.py"
    src.write_text("from parachute_env.simulate import _cross_levels_numpy, descend\n"
                   "from parachute_env._validate import finite_real\n"
                   "from parachute_env import _interp\n"
                   "import parachute_env.envs._task as t\n"
                   "import parachute_env\n"
                   "parachute_env.dynamics._check_state\n"
                   "from parachute_env.simulate import cross_levels\n")
    assert [f.split(":")[0] for f in _private_imports(src)] == ["1", "2", "3", "4", "6"]


# --- layers and import circles ---------------------------------------------------------------------

#: The layers, lowest first: a package may import only packages to its left.
LAYERS = ("parachute_env", "stochastic", "agents", "parachute_glide")
_REPO = _ROOT.parent


def _module_name(root: pathlib.Path, path: pathlib.Path) -> str:
    parts = list(path.relative_to(root).with_suffix("").parts)
    if parts[-1] == "__init__":
        parts.pop()
    return ".".join(parts)


def _files(root: pathlib.Path, packages) -> dict[str, pathlib.Path]:
    files = {}
    for pkg in packages:
        if (root / pkg).is_dir():
            files.update({_module_name(root, p): p for p in sorted((root / pkg).rglob("*.py"))})
    return files


def _imported(node, mod: str, path: pathlib.Path, modules: set[str]) -> set[str]:
    """The modules (of ``modules``) that the import statement ``node`` in module ``mod`` imports."""
    if isinstance(node, ast.Import):
        names = [a.name for a in node.names]
    elif isinstance(node, ast.ImportFrom):
        if node.level:
            package = (mod if path.name == "__init__.py" else mod.rpartition(".")[0]).split(".")
            base = ".".join(package[:len(package) - (node.level - 1)] + ([node.module] if node.module else []))
        else:
            base = node.module or ""
        names = [f"{base}.{a.name}" if f"{base}.{a.name}" in modules else base for a in node.names]
    else:
        return set()
    out = set()
    for name in names:
        while name and name not in modules:
            name = name.rpartition(".")[0]
        if name and name != mod:
            out.add(name)
    return out


def import_graph(root: pathlib.Path, packages=LAYERS, *, functions_only: bool = False) -> dict[str, set[str]]:
    """The import graph of every module of ``packages`` under ``root``: module -> the modules of
    those packages it imports, by any import statement at any depth (a function's imports count),
    relative imports resolved; ``functions_only``: the imports inside functions alone. ``from a
    import b`` counts as importing the module ``a.b`` where that is a module, else ``a``; importing
    ``a.b`` does not count as importing its parent package ``a`` (whose ``__init__`` Python runs
    first: every package would be a circle with its submodules)."""
    files = _files(root, packages)
    modules = set(files)
    graph: dict[str, set[str]] = {}
    for mod, path in files.items():
        tree = ast.parse(path.read_text(), str(path))
        scopes = [f for f in ast.walk(tree) if isinstance(f, (ast.FunctionDef, ast.AsyncFunctionDef))] \
            if functions_only else [tree]
        out = graph.setdefault(mod, set())
        for scope in scopes:
            for node in ast.walk(scope):
                out |= _imported(node, mod, path, modules)
    return graph


def upward_imports(graph: dict[str, set[str]], layers=LAYERS) -> list[str]:
    """Every import of a package to the importer's right in ``layers``, as 'importer -> imported'."""
    rank = {p: i for i, p in enumerate(layers)}
    return sorted(f"{m} -> {t}" for m, ts in graph.items() for t in ts
                  if rank[t.split(".")[0]] > rank[m.split(".")[0]])


def cycles_within_packages(graph: dict[str, set[str]]) -> list[list[str]]:
    """The import circles among the modules of one top-level package (Tarjan's strongly connected
    components of more than one module), each sorted."""
    index, low, stack, on, found = {}, {}, [], set(), []

    def visit(v):
        index[v] = low[v] = len(index)
        stack.append(v)
        on.add(v)
        for w in sorted(graph.get(v, ())):
            if w.split(".")[0] != v.split(".")[0]:
                continue
            if w not in index:
                visit(w)
                low[v] = min(low[v], low[w])
            elif w in on:
                low[v] = min(low[v], index[w])
        if low[v] == index[v]:
            comp = []
            while True:
                w = stack.pop()
                on.discard(w)
                comp.append(w)
                if w == v:
                    break
            if len(comp) > 1:
                found.append(sorted(comp))

    for v in sorted(graph):
        if v not in index:
            visit(v)
    return sorted(found)


def test_no_package_imports_a_layer_to_its_right():
    graph = import_graph(_REPO)
    assert {m.split(".")[0] for m in graph} >= {"parachute_env", "stochastic", "agents"}
    assert upward_imports(graph) == []


def test_no_import_circle_inside_any_package():
    assert cycles_within_packages(import_graph(_REPO)) == []


def test_the_layer_checks_find_a_planted_cycle_and_an_upward_import(tmp_path):
    for pkg in ("parachute_env", "stochastic", "agents"):
        (tmp_path / pkg).mkdir()
        (tmp_path / pkg / "__init__.py").write_text("")
    (tmp_path / "parachute_env" / "core.py").write_text("import numpy\n")
    (tmp_path / "agents" / "a.py").write_text("from .b import thing\n")
    (tmp_path / "agents" / "b.py").write_text("def f():\n    from . import c\n")
    (tmp_path / "agents" / "c.py").write_text("def g():\n    import agents.a\n")
    (tmp_path / "stochastic" / "s.py").write_text("from parachute_env.core import x\n\n"
                                                   "def h():\n    from agents.a import y\n")
    (tmp_path / "agents" / "sub").mkdir()
    (tmp_path / "agents" / "sub" / "__init__.py").write_text("from . import d\n")
    (tmp_path / "agents" / "sub" / "d.py").write_text("from ..a import y\nfrom .. import c\n")
    graph = import_graph(tmp_path)
    assert cycles_within_packages(graph) == [["agents.a", "agents.b", "agents.c"]]
    assert upward_imports(graph) == ["stochastic.s -> agents.a"]
    assert graph["stochastic.s"] == {"parachute_env.core", "agents.a"}
    assert graph["agents.sub.d"] == {"agents.a", "agents.c"} and graph["agents.sub"] == {"agents.sub.d"}
    assert _deferred(tmp_path) == {("agents.b", "agents.c"), ("agents.c", "agents.a"), ("stochastic.s", "agents.a")}


#: The function-level imports of the packages' own modules that may stay: each defers a heavy
#: optional dependency (agents.training loads Stable-Baselines3 and torch) to where it is used.
DEFERRED = {("agents.steering", "agents.training"), ("agents.recipes", "agents.training"),
            # scipy.optimize, only when a config draws C_Nalpha (params_ranges)
            ("parachute_env.envs.config", "parachute_env.stability")}


def _deferred(root: pathlib.Path) -> set[tuple[str, str]]:
    return {(m, t) for m, ts in import_graph(root, functions_only=True).items() for t in ts}


def test_function_level_imports_only_defer_heavy_dependencies():
    """In the library packages. The CLI (parachute_glide, the top layer, imported by nothing) imports
    each command's libraries inside the command, so that ``--help`` loads neither torch nor numba's
    kernels; its own modules still form no circle (test above)."""
    assert {(m, t) for m, t in _deferred(_REPO) if not m.startswith("parachute_glide")} <= DEFERRED
