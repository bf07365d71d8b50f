"""The ``parachute-glide`` dispatcher: ``parachute-glide SUBCOMMAND [ARGS]``.

The subcommand's module is imported only when it runs (or asked for ``--help``), so that
``parachute-glide --help`` and the help of a subcommand that does not train imports no torch.
"""

from __future__ import annotations

import importlib
import sys
import warnings

#: subcommand -> (module under parachute_glide.commands, one line of help)
COMMANDS = {
    "reproduce": ("reproduce", "reproduce the paper's figures and tables (stochastic analysis) into a folder"),
    "evaluate": ("evaluate", "landing-miss statistics of every controller on the same seeded episodes of one task"),
    "train": ("train", "train a policy from a recipe (parachute-glide recipes lists them)"),
    "leaderboard": ("leaderboard", "every task x controller, with the seed spread of the shipped recipes' runs"),
    "stress-test": ("stress_test", "a stress matrix: controllers by conditions (model mismatch, noise, delay, winds)"),
    "neighbours": ("neighbours", "every controller on each task and on its neighbouring configs"),
    "footprint": ("footprint", "the landing footprint of many drops, open- or closed-loop, in-process or on Dask"),
    "convert-policy": ("convert_policy", "rewrite old policy folders or checkpoints in the safe format"),
    "recipes": ("recipes", "list the shipped training recipes"),
}


def command_module(name: str):
    """The module of subcommand ``name`` (KeyError for an unknown one)."""
    return importlib.import_module(f"parachute_glide.commands.{COMMANDS[name][0]}")


def usage() -> str:
    width = max(map(len, COMMANDS))
    lines = ["usage: parachute-glide [-h] [--version] SUBCOMMAND [ARGS ...]", "",
             "The gliding-parachute model, its stochastic analysis and its steering benchmark.", "",
             "subcommands:"]
    lines += [f"  {name:<{width}}  {text}" for name, (_, text) in COMMANDS.items()]
    lines += ["", "parachute-glide SUBCOMMAND --help describes one."]
    return "\n".join(lines) + "\n"


#: The optional dependencies a subcommand may need, and the extra that installs each.
EXTRAS = {"torch": "rl", "stable_baselines3": "rl", "yaml": "rl", "tqdm": "rl", "rich": "rl",
          "matplotlib": "plot", "dask": "dask", "distributed": "dask"}


def main(argv=None) -> int:
    """Run ``parachute-glide`` with ``argv`` (default: the process's arguments); the exit status."""
    argv = list(sys.argv[1:] if argv is None else argv)
    if not argv or argv[0] in ("-h", "--help"):
        sys.stdout.write(usage())
        return 0 if argv else 2
    if argv[0] == "--version":
        from importlib.metadata import PackageNotFoundError, version

        try:
            print(f"parachute-glide {version('parachute-glide')}")
        except PackageNotFoundError:
            print("parachute-glide (not installed)")
        return 0
    name, rest = argv[0], argv[1:]
    if name not in COMMANDS:
        sys.stderr.write(usage())
        sys.stderr.write(f"parachute-glide: error: unknown subcommand {name!r} (choose from {', '.join(COMMANDS)})\n")
        return 2
    try:
        return int(command_module(name).main(rest) or 0)
    except ModuleNotFoundError as err:
        extra = EXTRAS.get((err.name or "").split(".")[0])
        if extra is None:
            raise
        sys.stderr.write(f"parachute-glide {name}: needs {err.name}, which the {extra!r} extra installs: "
                         f"pip install 'parachute-glide[{extra}]'\n")
        return 2
    except BrokenPipeError:  # the reader went away (`parachute-glide recipes | head -1`): as a Unix tool does
        import os

        os.dup2(os.open(os.devnull, os.O_WRONLY), sys.stdout.fileno())  # no second error at exit's flush
        return 141  # 128 + SIGPIPE


def deprecated_script(script: str, subcommand: str, argv=None) -> int:
    """What an old ``scripts/SCRIPT.py`` does for one release: warn (DeprecationWarning, shown on
    stderr) and run ``parachute-glide SUBCOMMAND`` with its arguments."""
    message = (f"scripts/{script}.py is deprecated and will be removed in the next release: "
               f"use `parachute-glide {subcommand}`")
    with warnings.catch_warnings():
        warnings.simplefilter("always", DeprecationWarning)
        warnings.warn(message, DeprecationWarning, stacklevel=2)
    return main([subcommand, *(sys.argv[1:] if argv is None else argv)])

