"""Issue 34: outputs checked before the computation and written whole, CLI mistakes refused by name
before the computation, memory and run-time requests above the documented bounds
(parachute_env.simulate: MAX_STEPS, MAX_ARRAY_BYTES, MAX_TRAJECTORIES) refused by name, and no
temporary name shared by concurrent runs."""

import json
import math
import os
import pathlib
import subprocess
import sys

import numpy as np
import pytest

from parachute_env import _outputs

ROOT = pathlib.Path(__file__).resolve().parents[1]
FOOTPRINT = ["--n-samples", "20", "--seed", "1", "--chunk-size", "10", "--no-progress"]
#: evaluate on two episodes, the cheap controllers only
QUICK_EVAL = ["--n-episodes", "2", "--seed", "5000", "--calibration-episodes", "0", "--no-planner", "--no-policy",
              "--no-predictor"]


def command(name):
    import importlib

    return importlib.import_module(f"parachute_glide.commands.{name}")


def _no_compute(*_a, **_k):
    pytest.fail("computed before refusing")


def _error(capsys) -> str:
    return capsys.readouterr().err


def _dead_pid() -> int:
    """The id of a process that has ended."""
    proc = subprocess.Popen([sys.executable, "-c", "pass"])
    proc.wait()
    return proc.pid


# --- item 3: every output checked before the computation ---------------------------------------------

def test_footprint_refuses_an_npz_that_is_a_folder_before_computing_and_keeps_the_old_csv(tmp_path, monkeypatch,
                                                                                          capsys):
    (tmp_path / "run.npz").mkdir()
    (tmp_path / "run.csv").write_text("old summary")
    mod = command("footprint")
    monkeypatch.setattr(mod, "landing_footprint", _no_compute)
    with pytest.raises(SystemExit) as exc:
        mod.run([*FOOTPRINT, "--out", str(tmp_path / "run")])
    assert exc.value.code == 2
    assert f"--out {tmp_path / 'run.npz'}: cannot write there" in _error(capsys)
    assert (tmp_path / "run.csv").read_text() == "old summary"


def test_footprint_compare_plot_is_checked_too(tmp_path, monkeypatch, capsys):
    (tmp_path / "run.compare.png").mkdir()
    mod = command("footprint")
    monkeypatch.setattr(mod, "landing_footprint", _no_compute)
    with pytest.raises(SystemExit):
        mod.run([*FOOTPRINT, "--controller", "guidance", "--compare", "--out", str(tmp_path / "run")])
    assert "run.compare.png is an existing folder" in _error(capsys)


@pytest.mark.parametrize("flag", ["--json", "--plot"])
def test_evaluate_refuses_a_proc_path_before_computing(flag, monkeypatch, capsys):
    import agents.evaluation

    monkeypatch.setattr(agents.evaluation, "evaluate", _no_compute)
    with pytest.raises(SystemExit):
        command("evaluate").run([*QUICK_EVAL, flag, "/proc/x.png" if flag == "--plot" else "/proc/x.json"])
    assert f"{flag} /proc/x." in (err := _error(capsys)) and "pseudo file system" in err


def test_evaluate_refuses_a_plot_that_is_an_existing_folder(tmp_path, monkeypatch, capsys):
    import agents.evaluation

    monkeypatch.setattr(agents.evaluation, "evaluate", _no_compute)
    with pytest.raises(SystemExit):
        command("evaluate").run([*QUICK_EVAL, "--plot", str(tmp_path)])
    # (matplotlib would have written TMP.png beside the folder: a path without a suffix gets .png)
    assert f"--plot {tmp_path}: cannot write there ({tmp_path} is an existing folder" in _error(capsys)


def test_evaluate_refuses_an_unknown_plot_format_before_computing(tmp_path, monkeypatch, capsys):
    import agents.evaluation

    monkeypatch.setattr(agents.evaluation, "evaluate", _no_compute)
    with pytest.raises(SystemExit):
        command("evaluate").run([*QUICK_EVAL, "--plot", str(tmp_path / "scatter.v2")])
    assert "--plot" in (err := _error(capsys)) and "'.v2' is not an image format" in err


@pytest.mark.parametrize("flag", ["--json", "--markdown"])
def test_leaderboard_and_neighbours_refuse_a_proc_path_before_computing(flag, monkeypatch, capsys):
    monkeypatch.setattr(command("evaluate"), "run", _no_compute)
    import agents.evaluation

    monkeypatch.setattr(agents.evaluation, "calibrated_controller", _no_compute)
    for name in ("leaderboard", "neighbours"):
        with pytest.raises(SystemExit):
            command(name).run(["--env-ids", "ParachuteGlide-v0", "--n-episodes", "2", flag, f"/proc/{name}.out"])
        assert f"{flag} /proc/{name}.out: cannot write there" in _error(capsys)


def test_two_flags_naming_one_file_are_refused(tmp_path, monkeypatch, capsys):
    import agents.evaluation

    monkeypatch.setattr(agents.evaluation, "evaluate", _no_compute)
    with pytest.raises(SystemExit):
        command("evaluate").run([*QUICK_EVAL, "--json", str(tmp_path / "a.png"), "--plot", str(tmp_path / "a.png")])
    assert "--json and --plot name the same file" in _error(capsys)


def test_reproduce_checks_every_file_it_will_write_before_computing(tmp_path, monkeypatch, capsys):
    (tmp_path / "fig8c.png").mkdir()  # the last figure of the run
    mod = command("reproduce")
    monkeypatch.setattr(mod, "model_results", _no_compute)
    with pytest.raises(SystemExit):
        mod.run(["--out", str(tmp_path), "--quick"])
    assert "fig8c.png is an existing folder" in _error(capsys)


@pytest.mark.parametrize("path,why", [("/proc/self/x.json", "pseudo file system"),
                                      ("/dev/null", "pseudo file system")])
def test_check_output_refuses_pseudo_file_systems(path, why):
    with pytest.raises(_outputs.OutputError, match=why):
        _outputs.check_output(path)


def test_check_output_refuses_non_regular_files(tmp_path):
    fifo = tmp_path / "pipe"
    os.mkfifo(fifo)
    with pytest.raises(_outputs.OutputError, match="not a regular file"):
        _outputs.check_output(fifo)
    with pytest.raises(_outputs.OutputError, match="existing folder"):
        _outputs.check_output(tmp_path)
    (tmp_path / "f").write_text("")
    with pytest.raises(_outputs.OutputError, match="not a folder"):
        _outputs.check_output(tmp_path / "f", folder=True)
    with pytest.raises(_outputs.OutputError, match="no folder"):
        _outputs.check_output(tmp_path / "missing" / "x.json", create_parent=False)


# --- item 3: written whole -----------------------------------------------------------------------------

def test_commit_deletes_nothing_when_a_target_cannot_be_replaced(tmp_path):
    """A target that became a folder after the early check: the old summary stays, no temporary file."""
    (tmp_path / "run.csv").write_text("old summary")
    with pytest.raises(_outputs.OutputError):
        with _outputs.OutputSet() as outputs:
            outputs.path(tmp_path / "run.npz").write_bytes(b"new data")
            outputs.path(tmp_path / "run.csv", summary=True).write_text("new summary")
            (tmp_path / "run.npz").mkdir()
            outputs.commit()
    assert (tmp_path / "run.csv").read_text() == "old summary"
    assert sorted(p.name for p in tmp_path.iterdir()) == ["run.csv", "run.npz"]


def test_commit_flushes_every_file_to_disk_before_renaming(tmp_path, monkeypatch):
    synced, renamed = [], []
    real_fsync, real_replace = os.fsync, os.replace

    def fsync(fd):
        synced.append(os.readlink(f"/proc/self/fd/{fd}"))
        real_fsync(fd)

    def replace(src, dst):
        assert str(src) in synced  # flushed before it is put in place
        renamed.append(str(dst))
        real_replace(src, dst)

    monkeypatch.setattr(os, "fsync", fsync)
    monkeypatch.setattr(os, "replace", replace)
    with _outputs.OutputSet() as outputs:
        outputs.path(tmp_path / "a.npz").write_bytes(b"a")
        outputs.path(tmp_path / "a.csv", summary=True).write_text("b")
        outputs.commit()
    assert renamed == [str(tmp_path / "a.npz"), str(tmp_path / "a.csv")]
    assert str(tmp_path) in synced  # and the folder, so that the renames are on disk too


def test_stale_partials_of_killed_runs_are_cleaned_and_live_ones_kept(tmp_path):
    host = _outputs._host()
    dead = tmp_path / f".run.csv.partial-{host}-{_dead_pid()}-0badcafe.csv"
    live = tmp_path / f".run.csv.partial-{host}-{os.getppid()}-0badcafe.csv"  # the pytest runner's parent
    other_host = tmp_path / f".run.csv.partial-elsewhere{host}-{_dead_pid()}-0badcafe.csv"
    other_file = tmp_path / f".run.npz.partial-{host}-{_dead_pid()}-0badcafe.npz"
    for p in (dead, live, other_host, other_file):
        p.write_text("partial")
    _outputs.write_text(tmp_path / "run.csv", "new")
    left = sorted(p.name for p in tmp_path.iterdir())
    assert left == sorted([live.name, other_host.name, other_file.name, "run.csv"])


def test_footprint_run_cleans_the_partials_a_killed_run_left(tmp_path):
    host = _outputs._host()
    stale = [tmp_path / f".run.{ext}.partial-{host}-{_dead_pid()}-12345678.{ext}" for ext in ("npz", "png", "csv")]
    for p in stale:
        p.write_text("killed midway")
    command("footprint").run([*FOOTPRINT, "--out", str(tmp_path / "run")])
    assert sorted(p.name for p in tmp_path.iterdir()) == ["run.csv", "run.npz", "run.png"]


_KILLED_MID_COMMIT = """
import os, signal, sys
real = os.replace
def replace(src, dst):
    real(src, dst)
    os.kill(os.getpid(), signal.SIGKILL)  # killed after the first rename
os.replace = replace
from parachute_glide.commands import footprint
footprint.run(sys.argv[1:])
"""


def test_a_writer_killed_mid_commit_leaves_no_summary_and_the_next_run_cleans_up(tmp_path):
    """SIGKILLed between two renames: the old summary is gone (the set is recognisably incomplete),
    no old file is half-written, and the next run removes the dead run's temporary files."""
    out = str(tmp_path / "run")
    command("footprint").run([*FOOTPRINT, "--out", out])
    old = {p.name: p.read_bytes() for p in tmp_path.iterdir()}
    env = {**os.environ, "PYTHONPATH": str(ROOT)}
    proc = subprocess.run([sys.executable, "-c", _KILLED_MID_COMMIT, *FOOTPRINT, "--seed", "2", "--out", out],
                          env=env, capture_output=True, timeout=300)
    assert proc.returncode == -9, proc.stderr.decode()
    names = sorted(p.name for p in tmp_path.iterdir())
    assert "run.csv" not in names and "run.npz" in names  # the new landings, no summary yet
    assert (tmp_path / "run.png").read_bytes() == old["run.png"]  # not yet replaced: the old one, whole
    assert len([n for n in names if ".partial-" in n]) == 2  # the dead run's png and csv
    fp = command("footprint").run([*FOOTPRINT, "--seed", "2", "--out", out])
    assert sorted(p.name for p in tmp_path.iterdir()) == ["run.csv", "run.npz", "run.png"]
    with np.load(tmp_path / "run.npz") as saved:
        np.testing.assert_array_equal(saved["x"], fp.x)


def test_evaluate_writes_its_files_as_a_set_json_last(tmp_path, monkeypatch):
    """Stopped while drawing the plot, the run leaves the previous --json as it was (it was written
    first, in place, before)."""
    (tmp_path / "eval.json").write_text('{"old": true}')
    mod = command("evaluate")

    def interrupted(*_a, **_k):
        raise KeyboardInterrupt

    monkeypatch.setattr(mod, "plot", interrupted)
    with pytest.raises(KeyboardInterrupt):
        mod.run([*QUICK_EVAL, "--json", str(tmp_path / "eval.json"), "--plot", str(tmp_path / "eval.png")])
    assert sorted(p.name for p in tmp_path.iterdir()) == ["eval.json"]
    assert json.loads((tmp_path / "eval.json").read_text()) == {"old": True}


# --- item 5: CLI mistakes are named errors before the computation ----------------------------------------

@pytest.mark.parametrize("args,flag", [
    (["--extent", "1", "0", "0", "1"], "--extent"),
    (["--extent", "nan", "1", "0", "1"], "--extent"),
    (["--phase", "1e7"], "--phase"),
    (["--phase-uniform", "0", "1e7"], "--phase-uniform"),
    (["--dt", "1e-300"], "--dt"),
    (["--max-time", "1e20"], "--max-time"),
    (["--z-ground", "1e300"], "--z-ground"),
    (["--scheduler", "local:abc"], "--scheduler"),
    (["--scheduler", "local:0"], "--scheduler"),
    (["--bins", "100000", "--streaming"], "--bins"),
    (["--n-samples", "1000000000"], "--n-samples"),
])
def test_footprint_flags_are_refused_by_name_before_computing(args, flag, tmp_path, monkeypatch, capsys):
    mod = command("footprint")
    monkeypatch.setattr(mod, "landing_footprint", _no_compute)
    base = dict(zip(FOOTPRINT[::2], FOOTPRINT[1::2]))
    base.pop(args[0], None)
    argv = [*sum(([k, v] for k, v in base.items() if k != "--no-progress"), []), "--no-progress", *args,
            "--out", str(tmp_path / "run")]
    with pytest.raises(SystemExit) as exc:
        mod.run(argv)
    err = _error(capsys)
    assert exc.value.code == 2 and flag in err.split("error:")[1] and "Traceback" not in err


def test_footprint_bins_message_gives_the_size_asked_for(tmp_path, capsys):
    with pytest.raises(SystemExit):
        command("footprint").parse([*FOOTPRINT, "--bins", "100000", "--streaming", "--out", str(tmp_path / "r")])
    gib = 100_000**2 * 8 / 2**30  # an int64 histogram
    assert f"({gib:.3g} GiB), more than MAX_ARRAY_BYTES = 4 GiB" in _error(capsys)


def test_evaluate_controller_and_no_policy_contradict(tmp_path, monkeypatch, capsys):
    import agents.evaluation

    monkeypatch.setattr(agents.evaluation, "evaluate", _no_compute)
    with pytest.raises(SystemExit):
        command("evaluate").run([*QUICK_EVAL, "--controller", str(tmp_path)])
    assert "--no-policy contradict each other" in _error(capsys)


def test_leaderboard_refuses_runs_that_are_not_there(tmp_path, monkeypatch, capsys):
    monkeypatch.setattr(command("evaluate"), "run", _no_compute)
    mod = command("leaderboard")
    with pytest.raises(SystemExit):
        mod.run(["--env-ids", "ParachuteGlide-v0", "--runs", "/nonexistent"])
    assert "--runs /nonexistent: no such folder" in _error(capsys)
    with pytest.raises(SystemExit):
        mod.run(["--env-ids", "ParachuteGlide-v0", "--runs", str(tmp_path)])
    assert "no training runs there" in _error(capsys)


def test_reproduce_quick_keeps_explicit_sizes_and_checks_them(tmp_path, monkeypatch, capsys):
    mod = command("reproduce")
    seen = {}
    monkeypatch.setattr(mod, "_run", lambda args, out, outputs: seen.update(vars(args)))
    with pytest.raises(SystemExit):
        mod.run(["--quick", "--n-omega", "0", "--out", str(tmp_path)])
    assert "--n-omega must be an integer >= 2, got 0" in _error(capsys)
    mod.run(["--quick", "--n-omega", "5", "--out", str(tmp_path)])
    assert seen["n_omega"] == 5 and seen["mc"] == 20_000  # the flag given, --quick's for the rest
    mod.run(["--out", str(tmp_path)])
    assert seen["n_omega"] == 50 and seen["mc"] == 1_000_000


def test_train_refuses_an_out_in_the_shipped_policies(monkeypatch, capsys):
    import agents.recipes

    monkeypatch.setattr(agents.recipes, "train_recipe", _no_compute)
    shipped = ROOT / "agents" / "policies" / "ppo-largetilt"
    for out in (shipped, ROOT / "agents" / "policies" / "new-one"):
        with pytest.raises(SystemExit):
            command("train").run(["--recipe", "v0", "--out", str(out)])
        assert "is the shipped policy folder" in _error(capsys)
    assert (shipped / "model.zip").is_file()


# --- bounds: memory and run time refused by name before allocating -----------------------------------------

def test_landing_footprint_refuses_a_histogram_over_the_bound_before_flying(monkeypatch):
    from stochastic.footprint import ensemble, landing_footprint

    monkeypatch.setattr(ensemble, "_run_chunk", _no_compute)
    with pytest.raises(ValueError, match=r"^bins asks for an array of shape \(1000000, 1000000\) \(7.28 TiB\)"):
        landing_footprint(10, seed=0, bins=10**6)
    with pytest.raises(ValueError, match=r"^n_samples asks .*stream them"):
        landing_footprint(10**9, seed=0)
    # streamed, a billion drops need no per-drop array: that is what streaming is for
    with pytest.raises(pytest.fail.Exception):
        landing_footprint(10**9, seed=0, streaming=True, extent=((0, 1), (0, 1)))


def test_integrate_refuses_a_record_over_the_bound_before_allocating():
    from parachute_env.dynamics import initial_state
    from parachute_env.simulate import integrate

    records = 10**7 / 0.05 + 1  # t_end / dt steps, each recorded
    with pytest.raises(ValueError, match=rf"^record_every asks for .*\({records * 11 * 8 / 2**30:.3g} GiB\)"):
        integrate(initial_state(0.0), 1e7, record_every=1)


def test_the_bound_is_read_when_a_call_checks(monkeypatch):
    from parachute_env import simulate
    from parachute_env.dynamics import initial_state

    monkeypatch.setattr(simulate, "MAX_ARRAY_BYTES", 1000)
    with pytest.raises(ValueError, match="more than MAX_ARRAY_BYTES = 1000 bytes"):
        simulate.integrate(initial_state(0.0), 1.0)  # 21 records x 11 x 8 = 1848 bytes
    monkeypatch.setattr(simulate, "MAX_ARRAY_BYTES", 1848)
    assert simulate.integrate(initial_state(0.0), 1.0).states.shape == (21, 11)


def test_theta_moments_is_bounded_whatever_tol(monkeypatch):
    from stochastic import moments, theta_moments

    monkeypatch.setattr(moments, "_theta_at", _no_compute)
    with pytest.raises(ValueError, match=r"^max_points must be <= MAX_TRAJECTORIES = 1e\+07"):
        theta_moments([10.0, 20.0], (0.0, 0.17), 2, 2, max_points=10**9, tol=1e-300)
    with pytest.raises(ValueError, match=r"^n_samples asks for an array"):
        theta_moments([10.0, 20.0], (0.0, 0.17), 2, 2, method="monte_carlo", n_samples=10**9)


def test_density_and_group_monte_carlos_are_bounded(monkeypatch):
    from stochastic import density, theta_density
    from stochastic.group import model

    monkeypatch.setattr(density, "cross_levels", _no_compute)
    with pytest.raises(ValueError, match=r"^n_samples asks for an array of shape \(10000000000, 13\)"):
        theta_density([10.0, 20.0], (0.0, 0.17), 2, 2, method="monte_carlo", n_samples=10**10)
    with pytest.raises(ValueError, match=r"^n_samples asks for an array of shape \(10000000000, 11\)"):
        model.GroupDrop().sample(10**10, 0)


def test_footprint_inputs_refuse_an_endless_descent_or_a_huge_phase_when_built():
    from stochastic.footprint import Fixed, FootprintInputs

    with pytest.raises(ValueError, match=r"FootprintInputs.max_time / dt = 331.013 / 1e-300"):
        FootprintInputs(dt=1e-300)
    with pytest.raises(ValueError, match="FootprintInputs.max_time / dt = 1e\\+20 / 0.05"):
        FootprintInputs(max_time=1e20)
    with pytest.raises(ValueError, match="wind_phase must stay within"):
        FootprintInputs(wind_phase=Fixed(1e7))
    assert FootprintInputs(wind_phase=Fixed(1e6)).wind_phase.value == 1e6  # the bound itself flies


# --- item 6: no temporary name two concurrent runs share --------------------------------------------------

_WRITER = """
import json, sys
from parachute_glide.commands.convert_policy import write_record
for k in range(300):
    write_record(sys.argv[1], {"writer": sys.argv[2], "k": k})
"""


def test_two_processes_writing_one_policy_json_never_collide(tmp_path):
    """convert-policy wrote policy.json through the fixed name .policy.json.partial: two runs on one
    folder renamed each other's file away. Each writer now has a name of its own."""
    env = {**os.environ, "PYTHONPATH": str(ROOT)}
    procs = [subprocess.Popen([sys.executable, "-c", _WRITER, str(tmp_path), name], env=env, stderr=subprocess.PIPE)
             for name in "ab"]
    errors = [p.communicate(timeout=120)[1].decode() for p in procs]
    assert [p.returncode for p in procs] == [0, 0], errors
    record = json.loads((tmp_path / "policy.json").read_text())
    assert record["writer"] in "ab" and record["k"] == 299
    assert sorted(p.name for p in tmp_path.iterdir()) == ["policy.json"]


# --- the Guarantees page names the tests that hold each promise ---------------------------------------------

def test_every_guarantee_names_tests_that_exist():
    import re

    text = (ROOT / "docs" / "guarantees.md").read_text()
    bullets = [b for b in re.split(r"\n\* ", text)[1:]]
    assert len(bullets) >= 10
    for bullet in bullets:
        promise = bullet.split("**")[1]
        named, current = [], None
        for file, func in re.findall(r"`(tests/[\w/]+\.py)?::(\w+)`", bullet):
            current = file or current
            assert current is not None, f"{promise}: ::{func} names no file"
            named.append((current, func))
        assert named, f"the guarantee {promise!r} names no test"
        for file, func in named:
            source = (ROOT / file).read_text()
            assert re.search(rf"^(async )?def {func}\(", source, re.M), f"{promise}: {file}::{func} does not exist"
