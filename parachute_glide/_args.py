"""Argument helpers the subcommands share: deprecated flag spellings."""

from __future__ import annotations

import argparse
import warnings


class _DeprecatedAlias(argparse.Action):
    """Store like the flag it stands for, after a DeprecationWarning naming that flag."""

    def __init__(self, option_strings, dest, new: str, store_true: bool = False, **kwargs):
        self.new, self.store_true = new, store_true
        if store_true:
            kwargs["nargs"] = 0
        super().__init__(option_strings, dest, **kwargs)

    def __call__(self, parser, namespace, values, option_string=None):
        warnings.warn(f"{option_string} is deprecated and will be removed in the next release: use {self.new}",
                      DeprecationWarning, stacklevel=2)
        setattr(namespace, self.dest, True if self.store_true else values)


def add_alias(parser, old: str, new: str, *, dest: str, type=None, nargs=None) -> None:
    """Accept ``old`` for one release as the deprecated spelling of the flag ``new`` (stored in
    ``dest``; same ``type`` and ``nargs``), hidden from the help."""
    parser.add_argument(old, dest=dest, action=_DeprecatedAlias, new=new, type=type, nargs=nargs,
                        default=argparse.SUPPRESS, help=argparse.SUPPRESS)


def check_out_folders(parser, *paths) -> None:
    """An argparse error for an output file whose folder does not exist (before any compute)."""
    for path in paths:
        if path is not None and not path.parent.is_dir():
            parser.error(f"cannot write {path}: no folder {path.parent}")
