"""The numba cache never serves kernels compiled from other sources than the ones loaded.

Each test edits a private copy of the package and runs it in subprocesses, so the package under
test is never touched. An edit of dynamics.py (inlined into the kernels, not the file that defines
them) must reach the compiled backend exactly as it reaches the numpy one.
"""

from __future__ import annotations

import json
import os
import pathlib
import shutil
import subprocess
import sys

import numpy as np
import pytest

import parachute_env

_PROBE = """
import json, os, sys, warnings
import numpy as np
with warnings.catch_warnings(record=True) as caught:
    warnings.simplefilter("always")
    from parachute_env import _kernels as K, simulate
    from parachute_env.dynamics import initial_state
if len(sys.argv) > 1:  # imported: wait until the caller has edited the sources
    print("imported", flush=True)
    sys.stdin.readline()
x = initial_state(np.array([0.3, -0.2]))
compiled = simulate.advance(x, 0.0, n_steps=40, backend="numba").states
reference = simulate.advance(x, 0.0, n_steps=40, backend="numpy").states
import parachute_env
assert parachute_env.__file__.startswith(os.environ["PYTHONPATH"]), parachute_env.__file__  # the copy
print(json.dumps({"compiled": compiled.tolist(), "numpy": reference.tolist(),
                  "hits": sum(K.advance_serial.stats.cache_hits.values()),
                  "warnings": [str(w.message) for w in caught if issubclass(w.category, RuntimeWarning)]}))
"""


@pytest.fixture
def package_copy(tmp_path):
    root = tmp_path / "src"
    shutil.copytree(pathlib.Path(parachute_env.__file__).parent, root / "parachute_env",
                    ignore=shutil.ignore_patterns("__pycache__"))
    return root


def _env(root, **extra):
    env = {k: v for k, v in os.environ.items() if not k.startswith("NUMBA_")}
    env["PYTHONPATH"] = str(root)
    # Python's own .pyc check (whole-second mtime and size) would miss a same-size edit made
    # within the second: keep it out of the way, the test is about numba's cache.
    env["PYTHONDONTWRITEBYTECODE"] = "1"
    env.update(extra)
    return env


def _probe(root, env):
    out = subprocess.run([sys.executable, "-c", _PROBE], env=env, cwd=root, capture_output=True, text=True, timeout=300)
    assert out.returncode == 0, out.stderr
    r = json.loads(out.stdout.splitlines()[-1])
    return np.array(r["compiled"]), np.array(r["numpy"]), r["hits"], r["warnings"]


def _edit_dynamics(root, old, new):
    f = root / "parachute_env" / "dynamics.py"
    text = f.read_text()
    assert text.count(old) == 1
    f.write_text(text.replace(old, new))


@pytest.mark.slow
def test_edit_of_inlined_physics_reaches_cached_kernel(package_copy, tmp_path):
    env = _env(package_copy, NUMBA_CACHE_DIR=str(tmp_path / "cache"))
    c0, n0, _, _ = _probe(package_copy, env)
    np.testing.assert_allclose(c0, n0, rtol=0, atol=1e-12)
    c0b, _, hits, _ = _probe(package_copy, env)
    assert hits == 1  # the second process loads the kernel from the cache
    np.testing.assert_array_equal(c0b, c0)

    # Same file size, new physics: the axial-force factor 0.5/k becomes 0.6/k.
    _edit_dynamics(package_copy, "inv2k = 0.5 / k", "inv2k = 0.6 / k")
    c1, n1, hits, _ = _probe(package_copy, env)
    assert np.abs(n1 - n0).max() > 1e-3  # the edit changes the trajectory
    np.testing.assert_allclose(c1, n1, rtol=0, atol=1e-12)
    assert hits == 0
    c1b, _, hits, _ = _probe(package_copy, env)
    assert hits == 1
    np.testing.assert_array_equal(c1b, c1)


@pytest.mark.slow
def test_rebinding_an_imported_name_reaches_cached_kernel(package_copy, tmp_path):
    """An edit that changes no function the module defines, only what an imported name is bound
    to, must reach the compiled backend too (the digest folds the source text and every binding)."""
    env = _env(package_copy, NUMBA_CACHE_DIR=str(tmp_path / "cache"))
    c0, n0, _, _ = _probe(package_copy, env)
    np.testing.assert_allclose(c0, n0, rtol=0, atol=1e-12)
    _edit_dynamics(package_copy, "from ._math import arctan, sincos",
                   "from ._math import sincos\nfrom numpy import tanh as arctan")
    c1, n1, hits, _ = _probe(package_copy, env)
    assert np.abs(n1 - n0).max() > 1e-5  # the edit changes the trajectory (stale: c1 would be c0)
    assert hits == 0
    np.testing.assert_allclose(c1, n1, rtol=0, atol=1e-12)


@pytest.mark.slow
def test_a_corrupt_cache_entry_is_recompiled_with_a_warning(package_copy, tmp_path):
    cache = tmp_path / "cache"
    env = _env(package_copy, NUMBA_CACHE_DIR=str(cache))

    def probe():  # the kernel compiles after the probe's import: its warnings go to stderr
        out = subprocess.run([sys.executable, "-W", "always::RuntimeWarning", "-c", _PROBE], env=env, cwd=package_copy,
                             capture_output=True, text=True, timeout=300)
        assert out.returncode == 0, out.stderr
        r = json.loads(out.stdout.splitlines()[-1])
        return np.array(r["compiled"]), r["hits"], out.stderr

    c0, _, _ = probe()
    data = sorted(cache.rglob("*advance_serial*.nbc"))
    index = sorted(cache.rglob("*advance_serial*.nbi"))
    assert data and index
    for f in data:  # truncated data files
        f.write_bytes(f.read_bytes()[:40])
    compiled, hits, err = probe()
    assert hits == 0 and "is corrupt" in err, err
    np.testing.assert_array_equal(compiled, c0)
    for f in index:  # a garbage index
        f.write_bytes(b"\x80\x05garbage" * 7)
    compiled, hits, err = probe()
    assert hits == 0 and "index" in err and "is corrupt" in err, err
    np.testing.assert_array_equal(compiled, c0)
    compiled, hits, err = probe()  # rewritten whole: served again
    assert hits == 1 and "is corrupt" not in err
    np.testing.assert_array_equal(compiled, c0)


def test_the_digest_folds_what_imported_names_are_bound_to(tmp_path):
    """Rebinding an imported name, or editing a module's source text, changes the digest; the same
    module digests the same in every process (no object addresses)."""
    import types

    from parachute_env import _numba_cache

    code = compile("x = 1", "<kernel>", "exec")
    src = tmp_path / "m.py"
    src.write_text("from numpy import arctan\n")
    m = types.ModuleType("m")
    m.__file__ = str(src)
    m.arctan, m.helper = np.arctan, object()
    d0 = _numba_cache.digest(code, m)
    assert _numba_cache.digest(code, m) == d0
    m.arctan = np.tanh
    d1 = _numba_cache.digest(code, m)
    assert d1 != d0
    src.write_text("from numpy import tanh as arctan\n")
    assert _numba_cache.digest(code, m) != d1
    m.helper = object()  # another instance of the same kind: its address must not count
    assert _numba_cache.digest(code, m) == _numba_cache.digest(code, m)


@pytest.mark.slow
def test_process_imported_before_an_edit_does_not_poison_the_cache(package_copy, tmp_path):
    env = _env(package_copy, NUMBA_CACHE_DIR=str(tmp_path / "cache"))
    old = subprocess.Popen([sys.executable, "-c", _PROBE, "wait"], env=env, cwd=package_copy, stdin=subprocess.PIPE,
                           stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    assert old.stdout.readline().strip() == "imported"
    _edit_dynamics(package_copy, "inv2k = 0.5 / k", "inv2k = 0.6 / k")
    out, err = old.communicate("go\n", timeout=300)  # compiles the sources it imported, after the edit
    assert old.returncode == 0, err
    r = json.loads(out.splitlines()[-1])
    np.testing.assert_allclose(r["compiled"], r["numpy"], rtol=0, atol=1e-12)

    compiled, reference, hits, _ = _probe(package_copy, env)
    assert np.abs(reference - np.array(r["numpy"])).max() > 1e-3
    np.testing.assert_allclose(compiled, reference, rtol=0, atol=1e-12)
    assert hits == 0


@pytest.mark.slow
def test_no_writable_cache_folder_warns_and_runs(package_copy, tmp_path):
    blocker = tmp_path / "not-a-folder"
    blocker.write_text("")
    # Every cache root is unusable: the package's __pycache__ is a file, the others lie under one.
    (package_copy / "parachute_env" / "__pycache__").write_text("")
    env = _env(package_copy, NUMBA_CACHE_DIR=str(blocker / "numba"), XDG_CACHE_HOME=str(blocker / "home"))
    compiled, reference, hits, warned = _probe(package_copy, env)
    np.testing.assert_allclose(compiled, reference, rtol=0, atol=1e-12)
    assert hits == 0
    assert len(warned) == 1 and "not cached" in warned[0] and "no writable cache folder" in warned[0]


@pytest.mark.parametrize("kernel_module", ["_kernels", "envs/_task_kernels"])
def test_the_digest_covers_every_package_module_the_kernels_import(kernel_module):
    """Kernels freeze what they read from other modules (the physics, the status codes): every
    package module a kernel module imports must be folded into the digest, COMPILED_MODULES of
    parachute_env._kernels (the env kernels build on its digest)."""
    import ast
    import importlib

    from parachute_env import _kernels

    path = pathlib.Path(parachute_env.__file__).parent / f"{kernel_module}.py"
    package = "parachute_env" + ("" if "/" not in kernel_module else "." + kernel_module.split("/")[0])
    imported = set()
    for node in ast.walk(ast.parse(path.read_text())):
        if isinstance(node, ast.ImportFrom) and node.level > 0:
            base = importlib.util.resolve_name("." * node.level + (node.module or ""), package)
            if node.module:  # from .X import names, from ..X import names
                imported.add(base)
            else:  # from . import X, Y
                imported.update(f"{base}.{a.name}" for a in node.names)
    covered = {m.__name__ for m in _kernels.COMPILED_MODULES} | {"parachute_env._kernels", "parachute_env._numba_cache"}
    assert "parachute_env._status" in imported  # the status codes: plain ints the kernels freeze
    assert imported - covered == set()


def test_cache_entries_are_saved_and_read_under_the_folder_lock(tmp_path, monkeypatch):
    """Processes sharing a cache folder (pytest-xdist workers, process pools) read and extend its
    index one at a time: a save waits while another holder has the folder's lock."""
    import threading

    from numba.core import caching

    fcntl = pytest.importorskip("fcntl")

    from parachute_env import _numba_cache

    folder = str(tmp_path / "kernels")
    os.makedirs(folder)
    monkeypatch.setitem(_numba_cache._FOLDERS, "probe-module", folder)
    cache_file = caching.IndexDataCacheFile(folder, "probe", "stamp")
    done = threading.Event()

    def save():
        cache_file.save("key", ("compiled", 1))
        done.set()

    with open(os.path.join(folder, ".lock"), "a+b") as held:  # another process's lock, as flock sees it
        fcntl.flock(held.fileno(), fcntl.LOCK_EX)
        writer = threading.Thread(target=save)
        writer.start()
        assert not done.wait(0.5)  # blocked on the lock
        fcntl.flock(held.fileno(), fcntl.LOCK_UN)
    writer.join(10)
    assert done.is_set() and cache_file.load("key") == ("compiled", 1)
    # Folders that are not the package's are left to numba alone.
    other = tmp_path / "other"
    other.mkdir()
    caching.IndexDataCacheFile(str(other), "probe", "stamp").save("key", 1)
    assert not (other / ".lock").exists()
