"""Output files that are checked before the computation and appear whole, as a set, or not at all
(used by every ``parachute-glide`` command that writes files).

:func:`check_output` is the one check of an output path, run on every file a command will write
(``--json``, ``--plot``, ``--markdown``, ``--out`` and each file derived from it) before anything is
computed: the target is not an existing folder (or, for a folder output, an existing file) nor any
other non-regular file (a device, a FIFO), it does not lie in a pseudo file system
(:data:`PSEUDO_ROOTS`), and a file can be created beside it (a temporary file is made and removed).

Each file of a run is written under a hidden temporary name beside its target
(:meth:`OutputSet.path`, unique to the process: ``.NAME.partial-HOST-PID-RANDOM.SUFFIX``);
:meth:`OutputSet.commit` then checks every target again, flushes each file to disk (``fsync``), and
renames them into place (``os.replace``), the summary files last, after deleting the previous
summary. So at every instant the outputs are the old set (summary present), a set without its
summary (recognisably incomplete), or the new set; nothing old is deleted before every new file is
complete. A run stopped by an exception deletes its temporary files; the temporary files of a
killed run (its process gone) are deleted by the next run that writes the same target on the same
host (:func:`clean_stale`). :func:`write_text` writes one file this way.
"""

from __future__ import annotations

import glob
import os
import pathlib
import re
import secrets
import socket
import stat
import tempfile

__all__ = ["PSEUDO_ROOTS", "OutputError", "check_output", "check_writable", "writable_or_error", "OutputSet",
           "write_text", "clean_stale"]

#: Folders of pseudo file systems: no output is written under them.
PSEUDO_ROOTS = ("/proc", "/sys", "/dev")


class OutputError(ValueError):
    """An output path that cannot be written (the message says why)."""


def _host() -> str:
    return re.sub(r"[^A-Za-z0-9]", "", socket.gethostname())[:16] or "host"


def _under_pseudo(path: pathlib.Path) -> str | None:
    resolved = path.resolve()
    for root in PSEUDO_ROOTS:
        if resolved == pathlib.Path(root) or pathlib.Path(root) in resolved.parents:
            return root
    return None


def check_output(target, *, folder: bool = False, create_parent: bool = True) -> pathlib.Path:
    """``target`` as a Path if a run may write it; else :class:`OutputError` saying why.

    A file target must not be an existing folder or other non-regular file; a ``folder`` target
    (a folder to write files in) must not be an existing file. Its folder (or, for a folder target,
    itself) is created if need be when ``create_parent`` (else it must exist), and must take a new
    file. Nothing under :data:`PSEUDO_ROOTS`."""
    target = pathlib.Path(target)
    root = _under_pseudo(target)
    if root is not None:
        raise OutputError(f"{target} lies under {root}, a pseudo file system")
    if target.exists() or target.is_symlink():
        mode = target.stat().st_mode if target.exists() else 0
        if folder and not stat.S_ISDIR(mode):
            raise OutputError(f"{target} exists and is not a folder")
        if not folder and stat.S_ISDIR(mode):
            raise OutputError(f"{target} is an existing folder, not a file")
        if not folder and not stat.S_ISREG(mode):
            raise OutputError(f"{target} exists and is not a regular file")
    where = target if folder else target.parent
    try:
        if create_parent:
            where.mkdir(parents=True, exist_ok=True)
        elif not where.is_dir():
            raise OutputError(f"no folder {where}")
        tempfile.TemporaryFile(dir=where).close()
    except OutputError:
        raise
    except OSError as exc:
        raise OutputError(f"cannot create a file in {where} ({exc.strerror or exc})") from None
    return target


def check_writable(target) -> pathlib.Path:
    """``target``'s folder, created if need be; :class:`OutputError` (a ValueError) if ``target``
    cannot be written (:func:`check_output`)."""
    return check_output(target).parent


def writable_or_error(parser, flag: str, target, *, folder: bool = False, create_parent: bool = True) -> None:
    """argparse error naming ``flag`` unless ``target`` (a file, or with ``folder`` a folder to write
    files in) can be written (:func:`check_output`): checked before the computation, not after it."""
    if target is None:
        return
    try:
        check_output(target, folder=folder, create_parent=create_parent)
    except OutputError as exc:
        parser.error(f"{flag} {target}: cannot write there ({exc})")


_STALE = re.compile(r"^\.(?P<name>.+)\.partial-(?P<host>[A-Za-z0-9]+)-(?P<pid>\d+)-[0-9a-f]+(?P<suffix>.*)$")


def _alive(pid: int) -> bool:
    try:
        os.kill(pid, 0)
    except ProcessLookupError:
        return False
    except PermissionError:
        return True
    return True


def clean_stale(target) -> list[pathlib.Path]:
    """Delete the temporary files of ``target`` left by killed runs: those of this host whose process
    is gone (a live run's are kept, and so are another host's, whose processes cannot be seen).
    Returns the paths deleted."""
    target = pathlib.Path(target)
    gone = []
    host = _host()
    try:
        entries = list(target.parent.glob(f".{glob.escape(target.name)}.partial-*"))
    except OSError:
        return gone
    for path in entries:
        m = _STALE.match(path.name)
        if m is None or m["name"] != target.name or m["host"] != host or _alive(int(m["pid"])):
            continue
        try:
            path.unlink()
            gone.append(path)
        except OSError:
            pass
    return gone


def _fsync_file(path: pathlib.Path) -> None:
    with open(path, "rb") as f:
        os.fsync(f.fileno())


def _fsync_folder(folder: pathlib.Path) -> None:
    try:
        fd = os.open(folder, os.O_RDONLY)
    except OSError:
        return
    try:
        os.fsync(fd)
    except OSError:
        pass  # some file systems refuse fsync on a folder
    finally:
        os.close(fd)


class OutputSet:
    """Temporary names for the files of one run, put in place together by :meth:`commit`.

    Use as a context manager: leaving it by an exception deletes the temporary files and leaves the
    targets as they were.
    """

    def __init__(self):
        self._files: list[tuple[pathlib.Path, pathlib.Path, bool]] = []
        self._token = f"{_host()}-{os.getpid()}-{secrets.token_hex(4)}"

    def path(self, target, *, summary: bool = False) -> pathlib.Path:
        """The temporary name to write ``target`` to (same folder, same suffix, so that writers that
        pick the format by suffix keep it). Summary files go in place last. Temporary files of
        ``target`` left by killed runs are deleted (:func:`clean_stale`)."""
        target = pathlib.Path(target)
        clean_stale(target)
        tmp = target.with_name(f".{target.name}.partial-{self._token}{target.suffix}")
        self._files.append((tmp, target, summary))
        return tmp

    def commit(self) -> None:
        """Check that every file was written and every target can still be replaced, flush the files
        to disk, then rename them into place (the old summary removed first, the new one last)."""
        for tmp, target, _ in self._files:
            if not tmp.is_file():
                raise FileNotFoundError(f"{target} was not written")
            check_output(target, create_parent=False)  # nothing is deleted if one would fail
        for tmp, _, _ in self._files:
            _fsync_file(tmp)
        for _, target, summary in self._files:
            if summary:
                target.unlink(missing_ok=True)
        for want_summary in (False, True):
            for tmp, target, summary in self._files:
                if summary == want_summary:
                    os.replace(tmp, target)
        for folder in {target.parent for _, target, _ in self._files}:
            _fsync_folder(folder)
        self._files.clear()

    def discard(self) -> None:
        for tmp, _, _ in self._files:
            tmp.unlink(missing_ok=True)
        self._files.clear()

    def __enter__(self):
        return self

    def __exit__(self, exc_type, exc, tb):
        if exc_type is not None:
            self.discard()
        return False


def write_text(target, text: str) -> pathlib.Path:
    """Write ``text`` to ``target`` whole (:class:`OutputSet`): a reader sees the old file or the new
    one, never a part."""
    target = pathlib.Path(target)
    with OutputSet() as outputs:
        outputs.path(target).write_text(text)
        outputs.commit()
    return target
