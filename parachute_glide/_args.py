"""Argument helpers the subcommands share: deprecated flag spellings, the check of output files."""

from __future__ import annotations

import argparse
import os
import pathlib
import warnings

from parachute_env._outputs import writable_or_error


class _DeprecatedAlias(argparse.Action):
    """Store like the flag it stands for, after a DeprecationWarning naming that flag."""

    def __init__(self, option_strings, dest, new: str, store_true: bool = False, **kwargs):
        self.new, self.store_true = new, store_true
        if store_true:
            kwargs["nargs"] = 0
        super().__init__(option_strings, dest, **kwargs)

    def __call__(self, parser, namespace, values, option_string=None):
        # Shown whatever the warning filters (Python hides a DeprecationWarning raised outside __main__).
        with warnings.catch_warnings():
            warnings.simplefilter("always", DeprecationWarning)
            warnings.warn(f"{option_string} is deprecated and will be removed in the next release: use {self.new}",
                          DeprecationWarning, stacklevel=2)
        setattr(namespace, self.dest, True if self.store_true else values)


def add_alias(parser, old: str, new: str, *, dest: str, type=None, nargs=None) -> None:
    """Accept ``old`` for one release as the deprecated spelling of the flag ``new`` (stored in
    ``dest``; same ``type`` and ``nargs``), hidden from the help."""
    parser.add_argument(old, dest=dest, action=_DeprecatedAlias, new=new, type=type, nargs=nargs,
                        default=argparse.SUPPRESS, help=argparse.SUPPRESS)


def plot_path(path) -> pathlib.Path:
    """The file matplotlib's ``savefig(path)`` writes: ``path`` itself when its suffix names an image
    format matplotlib writes, ``path`` + ".png" when it has none; ValueError for another suffix."""
    from matplotlib.backend_bases import FigureCanvasBase

    path = pathlib.Path(path)
    formats = FigureCanvasBase.get_supported_filetypes()
    if not path.suffix:
        return path.with_name(path.name + ".png")
    if path.suffix[1:].lower() not in formats:
        raise ValueError(f"{path}: {path.suffix!r} is not an image format matplotlib writes "
                         f"(one of {', '.join(sorted(formats))})")
    return path


def check_outputs(parser, files: dict, *, plots=(), create_parent: bool = False) -> dict:
    """Check, before any computation, every output file of a command (``{flag: path or None}``;
    parachute_env._outputs.check_output): an argparse error naming the flag for one that cannot be
    written. The flags in ``plots`` are images (:func:`plot_path`). Returns ``{flag: the file to
    write}`` for the paths given (a plot's with its suffix)."""
    out = {}
    for flag, path in files.items():
        if path is None:
            continue
        target = pathlib.Path(path)
        if flag in plots:
            writable_or_error(parser, flag, target, create_parent=create_parent)  # not a folder, say
            try:
                target = plot_path(target)
            except ValueError as exc:
                parser.error(f"{flag} {exc}")
        writable_or_error(parser, flag, target, create_parent=create_parent)
        out[flag] = target
    seen = {}
    for flag, target in out.items():
        key = os.path.abspath(target)
        if key in seen:
            parser.error(f"{seen[key]} and {flag} name the same file {target}")
        seen[key] = flag
    return out


def write_outputs(json_path, data, others=()) -> None:
    """Write a command's outputs, every file whole (:class:`parachute_env._outputs.OutputSet`: all or
    none): each ``(path, write)`` of ``others`` whose path is given (``write(path)`` writes the file),
    then ``data`` as JSON to ``json_path`` if given, last."""
    import json

    from parachute_env._outputs import OutputSet

    with OutputSet() as outputs:
        for path, write in others:
            if path:
                write(outputs.path(path))
        if json_path:
            outputs.path(json_path, summary=True).write_text(json.dumps(data, indent=2))
        outputs.commit()
