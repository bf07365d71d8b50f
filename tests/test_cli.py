"""The parachute-glide command: its dispatcher, the help, the deprecated scripts and flags."""

import importlib
import json
import os
import pathlib
import runpy
import subprocess
import sys

import pytest

from parachute_glide import cli

ROOT = pathlib.Path(__file__).resolve().parents[1]

SUBCOMMANDS = ["reproduce", "evaluate", "train", "leaderboard", "stress-test", "neighbours", "footprint", "convert-policy", "recipes"]
#: The old scripts and the subcommand each now calls.
SHIMS = {"reproduce_paper": "reproduce", "evaluate_agent": "evaluate", "train_agent": "train",
         "leaderboard": "leaderboard", "neighbours": "neighbours", "landing_footprint": "footprint",
         "convert_policy": "convert-policy"}
RESEARCH_SCRIPTS = ["aim_oracle", "oracle_dagger", "distill_agent", "dispatch_policy", "smooth_base", "bench_labels",
                    "planner_budget", "guidance_gains"]


def _env():
    return {**os.environ, "PYTHONPATH": os.pathsep.join([str(ROOT), os.environ.get("PYTHONPATH", "")])}


def test_help_lists_every_subcommand_with_one_line(capsys):
    assert cli.main(["--help"]) == 0
    out = capsys.readouterr().out
    listed = [line.split()[0] for line in out.splitlines() if line.startswith("  ")]
    assert listed == SUBCOMMANDS == list(cli.COMMANDS)
    for name in SUBCOMMANDS:
        module = cli.command_module(name)
        assert callable(module.build_parser) and callable(module.main)
    assert cli.main([]) == 2 and "subcommands:" in capsys.readouterr().out


def test_an_unknown_subcommand_is_refused(capsys):
    assert cli.main(["evaluat"]) == 2
    assert "unknown subcommand 'evaluat'" in capsys.readouterr().err


def test_the_console_command_and_every_subcommand_help_load_no_torch():
    """One process (the console's boundary): `python -m parachute_glide --help`, then each
    subcommand's --help, none of which imports torch or Stable-Baselines3."""
    code = """
import contextlib, io, sys
from parachute_glide.cli import COMMANDS, main
for name in COMMANDS:
    with contextlib.redirect_stdout(io.StringIO()) as out:
        try:
            main([name, "--help"])
        except SystemExit as exc:
            assert exc.code == 0, (name, exc.code)
    assert "usage: parachute-glide " + name in out.getvalue(), name
print(sorted(m for m in ("torch", "stable_baselines3") if m in sys.modules))
"""
    done = subprocess.run([sys.executable, "-c", code], env=_env(), capture_output=True, text=True, cwd=ROOT)
    assert done.returncode == 0, done.stderr
    assert done.stdout.strip() == "[]"
    done = subprocess.run([sys.executable, "-m", "parachute_glide", "--help"], env=_env(), capture_output=True,
                          text=True, cwd=ROOT)
    assert done.returncode == 0 and "footprint" in done.stdout


def test_the_train_command_has_at_most_15_flags():
    parser = cli.command_module("train").build_parser()
    flags = [a for a in parser._actions if a.option_strings and a.help != "==SUPPRESS==" and a.dest != "help"]
    assert len(flags) <= 15, [a.option_strings for a in flags]


@pytest.mark.parametrize("script, subcommand", SHIMS.items())
def test_each_old_script_warns_and_delegates(script, subcommand, monkeypatch, capsys):
    seen = []
    monkeypatch.setattr(cli, "main", lambda argv: seen.append(argv) or 0)
    monkeypatch.setattr(sys, "argv", [f"scripts/{script}.py", "--x", "1"])
    path = ROOT / "scripts" / f"{script}.py"
    assert len(path.read_text().splitlines()) <= 3
    with pytest.warns(DeprecationWarning, match=f"use `parachute-glide {subcommand}`"):
        with pytest.raises(SystemExit) as exc:
            runpy.run_path(str(path), run_name="__main__")
    assert exc.value.code == 0 and seen == [[subcommand, "--x", "1"]]


def test_an_old_script_warns_on_stderr_across_the_process_boundary():
    done = subprocess.run([sys.executable, "scripts/train_agent.py", "--list"], env=_env(), capture_output=True,
                          text=True, cwd=ROOT)
    assert done.returncode == 0, done.stderr
    assert "DeprecationWarning: scripts/train_agent.py is deprecated" in done.stderr
    assert "gusty-pred" in done.stdout


def test_the_research_scripts_are_gone():
    assert not [s for s in RESEARCH_SCRIPTS if (ROOT / "scripts" / f"{s}.py").exists()]


@pytest.mark.parametrize("subcommand, old, new, value, dest", [
    ("footprint", "--samples", "--n-samples", "30", ("n_samples", 30)),
    ("evaluate", "--episodes", "--n-episodes", "7", ("n_episodes", 7)),
    ("leaderboard", "--episodes", "--n-episodes", "7", ("n_episodes", 7)),
    ("neighbours", "--episodes", "--n-episodes", "7", ("n_episodes", 7)),
    ("train", "--steps", "--total-timesteps", "512", ("total_timesteps", 512)),
    ("evaluate", "--policy", "--controller", "some/folder", ("controller", pathlib.Path("some/folder"))),
])
def test_deprecated_flags_warn_and_map(subcommand, old, new, value, dest):
    parser = cli.command_module(subcommand).build_parser()
    extra = ["--seed", "1"] if subcommand == "footprint" else []
    with pytest.warns(DeprecationWarning, match=f"{old} is deprecated .*: use {new}"):
        args = parser.parse_args([old, value, *extra])
    assert getattr(args, dest[0]) == dest[1]
    assert getattr(parser.parse_args([new, value, *extra]), dest[0]) == dest[1]
    assert f"[{old} " not in parser.format_usage() and f"[{new} " in parser.format_usage()


def test_evaluate_flies_a_deprecated_flag_as_the_new_one(tmp_path):
    with pytest.warns(DeprecationWarning, match="--episodes is deprecated"):
        out = cli.command_module("evaluate").run(["--episodes", "2", "--seed", "5000", "--calibration-episodes", "0",
                                                  "--no-planner", "--no-policy", "--no-predictor",
                                                  "--json", str(tmp_path / "e.json")])
    assert set(out) == {"uncontrolled", "guidance", "guidance_identified", "guidance_turn_around"}
    assert json.loads((tmp_path / "e.json").read_text()) == json.loads(json.dumps(out))


def test_a_bad_recipe_name_is_a_named_error_before_any_compute(monkeypatch, capsys, tmp_path):
    import agents.recipes

    monkeypatch.setattr(agents.recipes, "train_recipe", lambda *a, **k: pytest.fail("trained before refusing"))
    with pytest.raises(SystemExit) as exc:
        cli.main(["train", "--recipe", "gusty-prd", "--seed", "1", "--out", str(tmp_path / "p")])
    assert exc.value.code == 2
    err = capsys.readouterr().err
    assert "unknown recipe 'gusty-prd': the shipped recipes are v0, v0-wide, calm-turn, gusty-pred" in err
    assert not (tmp_path / "p").exists()


def test_recipes_lists_and_shows_the_shipped_recipes(capsys):
    import yaml

    assert cli.main(["recipes"]) == 0
    out = capsys.readouterr().out
    assert [line.split()[0] for line in out.splitlines()] == list(agents_recipes().RECIPES)
    assert cli.main(["recipes", "--show", "calm-turn"]) == 0
    shown = yaml.safe_load(capsys.readouterr().out)
    assert shown == agents_recipes().load_recipe("calm-turn").to_dict()


def agents_recipes():
    return importlib.import_module("agents.recipes")


def test_train_resolves_the_recipe_and_its_run_options(monkeypatch, tmp_path):
    """What `parachute-glide train` hands train_recipe: the recipe with --set, --total-timesteps and
    --n-envs applied, and the run options."""
    import agents.recipes

    seen = {}

    def captured(recipe, *, seed, out_dir, command, **options):
        seen.update(recipe=recipe, seed=seed, out_dir=out_dir, command=command, options=options)
        raise KeyboardInterrupt

    monkeypatch.setattr(agents.recipes, "train_recipe", captured)
    init = ROOT / "agents" / "policies" / "runs" / "v0Wide-ppo-s100000"
    with pytest.raises(KeyboardInterrupt):
        cli.main(["train", "--recipe", "v0-wide", "--seed", "4", "--out", str(tmp_path / "p"), "--total-timesteps",
                  "1000", "--n-envs", "8", "--set", "hyperparams.gamma=0.99", "--init-policy", str(init),
                  "--eval-freq", "0", "--no-progress"])
    r = seen["recipe"]
    assert (r.name, r.total_timesteps, r.n_envs, r.hyperparams["gamma"]) == ("v0-wide", 1000, 8, 0.99)
    assert seen["seed"] == 4 and seen["options"] == {"checkpoint_freq": 0, "tensorboard": None, "progress_bar": False,
                                                     "eval_freq": 0, "init_policy": init}
    assert seen["command"].startswith("parachute-glide train --recipe v0-wide")


def _recipes_raising(error: str) -> subprocess.CompletedProcess:
    """`parachute-glide recipes` run in a fresh interpreter (cli.main) with the command's main
    raising ``error`` (a Python expression)."""
    code = ("import sys\n"
            "from parachute_glide import cli\n"
            "mod = cli.command_module('recipes')\n"
            "def main(argv):\n"
            f"    raise {error}\n"
            "mod.main = main\n"
            "sys.exit(cli.main(['recipes']))\n")
    return subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=60,
                          env={**os.environ, "PYTHONPATH": str(ROOT)})


def test_a_reader_that_goes_away_is_not_a_traceback():
    """`parachute-glide recipes | grep -q NAME` (grep leaves at the first match): the writer's
    BrokenPipeError ends the command with 141, as a Unix tool ends on SIGPIPE, not a traceback."""
    r = _recipes_raising("BrokenPipeError(32, 'Broken pipe')")
    assert r.returncode == 141 and "Traceback" not in r.stderr, r.stderr


def test_a_deprecated_flag_warns_where_a_user_sees_it():
    """Outside pytest's catch-all: Python's default filters hide a DeprecationWarning raised outside
    __main__, so the alias must show it itself."""
    r = subprocess.run([sys.executable, "-m", "parachute_glide", "train", "--list", "--steps", "5"],
                       capture_output=True, text=True, timeout=120, env={**os.environ, "PYTHONPATH": str(ROOT)})
    assert r.returncode == 0 and "--steps is deprecated" in r.stderr and "--total-timesteps" in r.stderr, r.stderr


def test_a_missing_extra_is_named_not_a_traceback():
    """A core-only install (``pip install .``): a subcommand that needs an extra says which."""
    r = _recipes_raising("ModuleNotFoundError(\"No module named 'yaml'\", name='yaml')")
    assert r.returncode == 2 and "Traceback" not in r.stderr, r.stderr
    assert "pip install 'parachute-glide[rl]'" in r.stderr
