"""Where the compiled kernels are cached: in a folder named after a digest of everything they compile.

numba validates a cached function against the file that defines it only. The kernels inline the
physics of other modules (dynamics, winds, elementary functions), so an edit there would leave the
cache serving the old equations. Here every cached kernel gets a locator of its own
(:class:`SourcesLocator`, ahead of numba's) whose folder and source stamp are a digest of the code
*this process has loaded*: the source text, the bytecode and constants of every module the kernels
compile, and what each of those modules' names is bound to (an imported function or ufunc counts). A process
that imported the package before an edit therefore writes under the old digest, never the new one;
a process started after the edit looks up a new folder and compiles afresh.

The folder lives under the first writable of ``NUMBA_CACHE_DIR``, the package's ``__pycache__`` and
the user-wide cache folder (the order numba uses). When none is writable, or
``NUMBA_CACHE_LOCATOR_CLASSES`` replaces numba's locators, the kernels are not cached (a
``RuntimeWarning`` says so) and compile in every process.

Several processes may share a folder (pytest-xdist workers, a process pool, Dask workers): numba
writes each file under a temporary name and renames it into place, but it adds an entry to a cache
index by reading the index, choosing a data file name and writing both, so two processes saving
different compilations of one kernel at once could both take the same data file and leave the index
pointing at the other's code. In the package's folders that read-modify-write, and every read of an
entry, holds a lock on the folder's ``.lock`` file (``fcntl.flock``; exclusive to save, shared to
load; without ``fcntl``, as on Windows, numba's own writes alone). An entry that cannot be read
(a truncated data file, a garbage index) is compiled afresh and rewritten, with a ``RuntimeWarning``.
"""

from __future__ import annotations

import contextlib
import hashlib
import os
import pathlib
import sys
import tempfile
import types
import warnings

import numba
import numpy as np
from numba.core import caching, config

_PACKAGE = pathlib.Path(__file__).resolve().parent
#: Resolved path of a kernel module -> cache folder of its kernels.
_FOLDERS: dict[str, str] = {}
#: Resolved path of a kernel module -> digest of what its kernels compile (the source stamp).
_DIGESTS: dict[str, str] = {}
_warned = False

try:
    import fcntl
except ImportError:  # pragma: no cover (not POSIX)
    fcntl = None


def _fold(h, obj) -> None:
    """Feed ``obj`` (a code object, or a constant a code object or module holds) into hash ``h``,
    the same way in every process (no object ids, no set order)."""
    if isinstance(obj, types.CodeType):
        h.update(b"code")
        h.update(obj.co_code)
        for part in (obj.co_name, obj.co_names, obj.co_varnames, obj.co_freevars, obj.co_cellvars,
                     obj.co_argcount, obj.co_kwonlyargcount, obj.co_flags):
            h.update(repr(part).encode())
        for const in obj.co_consts:
            _fold(h, const)
    elif isinstance(obj, (tuple, list)):
        h.update(b"(")
        for item in obj:
            _fold(h, item)
        h.update(b")")
    elif isinstance(obj, (set, frozenset)):
        h.update(repr(sorted(repr(item) for item in obj)).encode())
    elif isinstance(obj, np.ndarray):
        h.update(repr((obj.dtype.str, obj.shape)).encode())
        h.update(np.ascontiguousarray(obj).tobytes())
    else:
        h.update(repr(obj).encode())


def _binding(value) -> str:
    """What a module-level name is bound to, as the same text in every process: the kind of object
    and its module and qualified name (a numba dispatcher by the function it compiles). Never a
    ``repr``, which may hold an object's address."""
    if isinstance(value, types.ModuleType):
        return f"module {value.__name__}"
    target = getattr(value, "py_func", value)  # a numba dispatcher compiles its py_func
    module = getattr(target, "__module__", None)
    name = getattr(target, "__qualname__", None) or getattr(target, "__name__", None)
    return f"{type(value).__module__}.{type(value).__qualname__} {module}.{name}"


def _fold_source(h, filename) -> None:
    """The text of a module's source file, where it has one (every edit of it counts, whatever it
    changes: an import, a binding, a comment)."""
    try:
        data = pathlib.Path(filename).read_bytes() if filename and str(filename).endswith(".py") else b""
    except OSError:
        data = b""
    h.update(b"source")
    h.update(hashlib.sha256(data).digest())


def _fold_module(h, module) -> None:
    """Everything numba can compile or freeze from a module: the text of its source file, the
    functions it defines (their bytecode and defaults), its plain constants, and what every other
    name it holds is bound to (an imported function, ufunc, dispatcher, class or module: so that
    rebinding an imported name, ``from numpy import tanh as arctan``, changes the digest)."""
    h.update(module.__name__.encode())
    _fold_source(h, getattr(module, "__file__", None))
    for name, value in sorted(vars(module).items()):
        if name.startswith("__"):
            continue
        h.update(name.encode())
        if isinstance(value, types.FunctionType):
            h.update(_binding(value).encode())
            _fold(h, value.__code__)
            _fold(h, value.__defaults__)
        elif isinstance(value, (bool, int, float, complex, str, bytes, tuple, frozenset, np.ndarray)):
            _fold(h, value)
        else:
            h.update(_binding(value).encode())
            py_func = getattr(value, "py_func", None)
            if isinstance(py_func, types.FunctionType):
                _fold(h, py_func.__code__)


def digest(module_code: types.CodeType, *modules, base: str = "") -> str:
    """Digest of a kernel module being executed (its module code object, which holds every function
    it defines, and its source file) and of the fully imported modules its kernels compile, on top
    of ``base`` and of the numpy, numba and Python versions."""
    h = hashlib.sha256(base.encode())
    h.update(repr((np.__version__, numba.__version__, sys.version_info[:3])).encode())
    _fold(h, module_code)
    _fold_source(h, module_code.co_filename)
    for module in modules:
        _fold_module(h, module)
    return h.hexdigest()


def _writable(folder: pathlib.Path) -> bool:
    try:
        folder.mkdir(parents=True, exist_ok=True)
        tempfile.TemporaryFile(dir=folder).close()
    except OSError:
        return False
    return True


def _candidates() -> list[pathlib.Path]:
    roots = []
    if config.CACHE_DIR:
        roots.append(pathlib.Path(config.CACHE_DIR) / "parachute_env")
    roots.append(_PACKAGE / "__pycache__")
    from numba.misc.appdirs import AppDirs

    roots.append(pathlib.Path(AppDirs(appname="numba", appauthor=False).user_cache_dir) / "parachute_env")
    return roots


def enable(module_file: str, source_digest: str) -> bool:
    """Whether the kernels of ``module_file`` can be cached; if so, they will be, in a folder of
    ``source_digest`` under the first writable cache root. Call before defining them."""
    global _warned
    if config.CACHE_LOCATOR_CLASSES:
        reason = "NUMBA_CACHE_LOCATOR_CLASSES replaces the locator that keys the cache on the sources"
    else:
        tried = []
        for root in _candidates():
            folder = root / f"kernels-{source_digest[:24]}"
            if _writable(folder):
                key = str(pathlib.Path(module_file).resolve())
                _FOLDERS[key] = str(folder)
                _DIGESTS[key] = source_digest
                return True
            tried.append(str(root))
        reason = "no writable cache folder (tried " + ", ".join(tried) + ")"
    if not _warned:
        _warned = True
        warnings.warn(f"parachute_env: the numba kernels are not cached, {reason}; they compile in every "
                      "process", RuntimeWarning, stacklevel=3)
    return False


class SourcesLocator(caching._CacheLocator):
    """numba cache locator for the package's kernel modules: the folder and stamp :func:`enable`
    chose; other functions fall through to numba's own locators."""

    def __init__(self, py_func, key):
        self._lineno = py_func.__code__.co_firstlineno
        self._key = key

    def get_cache_path(self):
        return _FOLDERS[self._key]

    def get_source_stamp(self):
        return _DIGESTS[self._key]

    def get_disambiguator(self):
        return str(self._lineno)

    @classmethod
    def from_function(cls, py_func, py_file):
        try:
            key = str(pathlib.Path(py_file).resolve())
        except (OSError, RuntimeError):
            return None
        if key not in _FOLDERS:
            return None
        return cls(py_func, key)


if SourcesLocator not in caching.CacheImpl._locator_classes:
    caching.CacheImpl._locator_classes.insert(0, SourcesLocator)


@contextlib.contextmanager
def _folder_lock(folder: str, exclusive: bool):
    """Hold the lock of cache folder ``folder`` if it is one of the package's, else nothing."""
    if fcntl is None or folder not in _FOLDERS.values():
        yield
        return
    try:
        f = open(os.path.join(folder, ".lock"), "a+b")
    except OSError:  # the folder went away or became read-only: numba's own handling, unlocked
        yield
        return
    with f:
        fcntl.flock(f.fileno(), fcntl.LOCK_EX if exclusive else fcntl.LOCK_SH)
        try:
            yield
        finally:
            fcntl.flock(f.fileno(), fcntl.LOCK_UN)


def _locked(method, exclusive: bool):
    def wrapper(self, *args, **kwargs):
        with _folder_lock(self._cache_path, exclusive):
            return method(self, *args, **kwargs)

    wrapper.__wrapped__ = method
    wrapper._parachute_env_locked = True
    return wrapper


def _corrupt(self, what: str, exc: Exception) -> None:
    warnings.warn(f"parachute_env: the numba cache {what} is corrupt ({type(exc).__name__}: {exc}); the kernel "
                  "is compiled afresh and the entry rewritten", RuntimeWarning, stacklevel=4)


def _tolerant_index(method):
    """``_load_index`` that reads an unreadable index of the package's folders (truncated, garbage)
    as an empty one, with a warning: the kernel is then compiled and the index written anew."""
    def wrapper(self):
        try:
            return method(self)
        except Exception as exc:  # noqa: BLE001 (pickle raises many kinds on garbage)
            if self._cache_path not in _FOLDERS.values():
                raise
            _corrupt(self, f"index {self._index_path}", exc)
            return {}

    wrapper.__wrapped__ = method
    return wrapper


def _tolerant_load(method):
    """``load`` that treats an unreadable data file of the package's folders as a miss, with a
    warning: numba then compiles the kernel and overwrites the entry."""
    def wrapper(self, key):
        try:
            return method(self, key)
        except Exception as exc:  # noqa: BLE001
            if self._cache_path not in _FOLDERS.values():
                raise
            _corrupt(self, f"entry in {self._cache_path}", exc)
            return None

    wrapper.__wrapped__ = method
    return wrapper


if not getattr(caching.IndexDataCacheFile.save, "_parachute_env_locked", False):
    caching.IndexDataCacheFile._load_index = _tolerant_index(caching.IndexDataCacheFile._load_index)
    caching.IndexDataCacheFile.save = _locked(caching.IndexDataCacheFile.save, exclusive=True)
    caching.IndexDataCacheFile.load = _locked(_tolerant_load(caching.IndexDataCacheFile.load), exclusive=False)
