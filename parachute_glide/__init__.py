"""The ``parachute-glide`` command line: one console command with a subcommand per tool.

    parachute-glide --help
    parachute-glide evaluate --env-id ParachuteGlideGusty-v0 --n-episodes 200
    python -m parachute_glide reproduce --quick --out results

Each subcommand is a module of :mod:`parachute_glide.commands` with ``build_parser()`` and
``main(argv=None) -> int``; the layer above ``agents`` (nothing below imports it).
"""

__all__ = ["main"]


def main(argv=None) -> int:
    """The console entry point (see :func:`parachute_glide.cli.main`)."""
    from parachute_glide.cli import main as _main

    return _main(argv)
