"""Output files that appear whole, as a set, or not at all (used by the scripts).

Each file of a run is written under a hidden temporary name beside its target
(:meth:`OutputSet.path`); :meth:`OutputSet.commit` then renames them into place, the summary files
last, after deleting the previous summary first. So at every instant the outputs are the old set
(summary present), a set without its summary (recognisably incomplete), or the new set; an
interrupted run deletes its temporary files (a killed one leaves only hidden ``.*.partial-*`` files).
"""

from __future__ import annotations

import os
import pathlib
import secrets
import tempfile


def check_writable(target) -> pathlib.Path:
    """``target``'s folder, created if need be; OSError with the reason if a file cannot be made there."""
    folder = pathlib.Path(target).parent
    folder.mkdir(parents=True, exist_ok=True)
    tempfile.TemporaryFile(dir=folder).close()
    return folder


def writable_or_error(parser, flag: str, target, *, folder: bool = False) -> None:
    """argparse error naming ``flag`` unless ``target`` (a file, or with ``folder`` a folder to write
    files in) can be written: checked before the computation, not after it."""
    if target is None:
        return
    target = pathlib.Path(target)
    try:
        if target.exists() and (target.is_dir() != folder):
            raise OSError(f"{target} is {'not ' if folder else ''}a folder")
        check_writable(target / "file" if folder else target)
    except OSError as exc:
        parser.error(f"{flag} {target}: cannot write there ({exc})")


class OutputSet:
    """Temporary names for the files of one run, put in place together by :meth:`commit`.

    Use as a context manager: leaving it by an exception deletes the temporary files and leaves the
    targets as they were.
    """

    def __init__(self):
        self._files: list[tuple[pathlib.Path, pathlib.Path, bool]] = []
        self._token = f"{os.getpid()}-{secrets.token_hex(4)}"

    def path(self, target, *, summary: bool = False) -> pathlib.Path:
        """The temporary name to write ``target`` to (same folder, same suffix, so that writers that
        pick the format by suffix keep it). Summary files go in place last."""
        target = pathlib.Path(target)
        tmp = target.with_name(f".{target.name}.partial-{self._token}{target.suffix}")
        self._files.append((tmp, target, summary))
        return tmp

    def commit(self) -> None:
        for tmp, target, summary in self._files:
            if not tmp.is_file():
                raise FileNotFoundError(f"{target} was not written")
        for _, target, summary in self._files:
            if summary:
                target.unlink(missing_ok=True)
        for want_summary in (False, True):
            for tmp, target, summary in self._files:
                if summary == want_summary:
                    os.replace(tmp, target)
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
