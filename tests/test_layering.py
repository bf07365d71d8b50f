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
