"""The parachute-glide subcommands (parachute_glide.commands, run in-process through their
``run(argv)``, which returns what the command computed) and the developer scripts: thin, but their
output is what users read."""

import importlib
import importlib.util
import json
import pathlib
import sys

import numpy as np
import pytest

ROOT = pathlib.Path(__file__).resolve().parents[1]

COMMANDS = {"reproduce_paper": "reproduce", "evaluate_agent": "evaluate", "train_agent": "train",
            "leaderboard": "leaderboard", "neighbours": "neighbours", "landing_footprint": "footprint",
            "convert_policy": "convert_policy"}


class _Command:
    """A subcommand's module, with ``main`` returning what it computed (its ``run``); patch the
    module itself (``command(name)``), not this."""

    def __init__(self, module):
        self._module = module

    def __getattr__(self, name):
        return getattr(self._module, "run" if name == "main" else name)


def command(name):
    return importlib.import_module(f"parachute_glide.commands.{name}")


def load(name):
    """A subcommand by its old script's name (``main`` is its ``run``), or a developer script."""
    if name in COMMANDS:
        return _Command(command(COMMANDS[name]))
    spec = importlib.util.spec_from_file_location(name, ROOT / "scripts" / f"{name}.py")
    mod = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(mod)
    return mod


TINY_RECIPE = """name: tiny
description: a few hundred steps of PPO for the tests
env_id: ParachuteGlide-v0
algo: ppo
total_timesteps: 256
n_envs: 4
reward: {kind: landing, effort_cost: 0.001}
residual: {scale: 0.5, mode: aim}
hyperparams: {n_steps: 64, batch_size: 64, n_epochs: 1}
eval_freq: 0
"""


@pytest.fixture
def tiny(tmp_path):
    """The path of a tiny recipe file (256 steps on 4 parachutes)."""
    path = tmp_path / "tiny.yml"
    path.write_text(TINY_RECIPE)
    return str(path)


@pytest.mark.slow
def test_reproduce_paper_quick_run_writes_every_output(tmp_path):
    res = load("reproduce_paper").main(["--out", str(tmp_path), "--quick"])
    saved = json.loads((tmp_path / "results.json").read_text())
    model = saved["model"]
    assert model["stability_boundary_CNalpha"]["measured"] == pytest.approx(0.352, abs=1e-3)
    assert model["characteristic_frequencies"]["measured"] == [0.1942, 0.4817]
    report = (tmp_path / "report.md").read_text()
    assert "| stability boundary" in report and "Verdict" in report
    for name in ("fig4a", "fig4b", "fig4c", "fig5a", "fig5b", "fig6a", "fig6b", "fig7a", "fig7b", "fig7c"):
        assert (tmp_path / f"{name}.png").stat().st_size > 5000, name
    # Even on the quick samples the exact method sits at Monte Carlo noise and the paper's does not.
    rows = saved["densities"]["fig4b"]["table"]
    assert max(r["tv"] for r in rows if r["method"] == "exact") < 0.05
    assert max(r["tv"] for r in rows if r["method"] == "liouville") > 0.1
    assert res["settings"]["quick"] is True


def test_bench_runs_and_backends_agree(tmp_path):
    out = load("bench").main(["--only", "descend", "--n", "40", "--ivp-n", "2", "--memory-n", "0",
                              "--json", str(tmp_path / "b.json")])
    assert out["numpy_max_diff"] < 1e-8
    assert out["rk4_landing_error"] < 1e-4 and out["ivp_landing_error"] < 1e-3
    assert json.loads((tmp_path / "b.json").read_text())["n"] == 40


def test_bench_moments_runs_and_ranks_the_methods(tmp_path):
    out = load("bench_moments").main(["--range-deg", "10", "--levels", "10", "40", "--ref-panels", "40",
                                      "--mc-samples", "2000", "--sobol-max-log2", "11",
                                      "--json", str(tmp_path / "m.json")])
    rows = {r["method"].split(" (")[0]: r for r in out["methods"]}
    assert rows["adaptive"]["trajectories"] == 15 and rows["adaptive"]["deviation_deg"] < 1e-9
    assert rows["doubling"]["trajectories"] == 8 + 16 and rows["doubling"]["deviation_deg"] < 1e-9
    assert rows["sobol"]["trajectories"] in (1024, 2048) and rows["sobol"]["deviation_deg"] < 0.01
    assert out["reference"]["mc_max_abs_z"] < 4
    assert json.loads((tmp_path / "m.json").read_text())["methods"][0]["trajectories"] == 15


def test_bench_env_part_runs():
    out = load("bench").main(["--only", "env", "--env-steps", "300", "--vec-n", "64", "--vec-steps", "20"])["env"]
    assert out["glide_step_us"] > 0 and out["cartpole_step_us"] > 0 and out["vec_env_steps_per_s"] > 0


@pytest.mark.slow
def test_evaluate_agent_baseline_beats_uncontrolled(tmp_path):
    out = load("evaluate_agent").main(["--n-episodes", "16", "--seed", "5000", "--json", str(tmp_path / "e.json"),
                                       "--calibration-episodes", "64",
                                       "--plot", str(tmp_path / "e.png"), "--curve", str(tmp_path / "c.png")])
    assert (tmp_path / "c.png").stat().st_size > 5000
    saved = json.loads((tmp_path / "e.json").read_text())
    assert set(saved) == {"uncontrolled", "guidance", "guidance_identified", "predictor_corrector",
                          "predictor_estimating", "predictor_ekf", "oracle_predictor",
                          "guidance_turn_around", "guidance_calibrated", "planner", "planner_wind_id", "policy"}
    assert saved == json.loads(json.dumps(out))
    # The planner flies the exact model: its plan is the flight, so it lands on the target.
    assert saved["planner"]["cep90"] < 1e-3 and saved["planner"]["failure_rate"] == 0.0
    assert saved["planner"]["compute_per_decision_ms"] > saved["guidance"]["compute_per_decision_ms"]
    for name in ("guidance", "guidance_identified", "guidance_turn_around", "guidance_calibrated",
                 "predictor_estimating", "predictor_ekf", "planner", "planner_wind_id", "policy"):
        for key in ("median_miss", "mean_miss", "cep50", "cep90", "failure_rate", "control_effort"):
            assert key in saved[name]
        # Both steer: at most half the uncontrolled parachute's median miss, and no more failures.
        assert saved[name]["median_miss"] < 0.5 * saved["uncontrolled"]["median_miss"]
        assert saved[name]["failure_rate"] <= saved["uncontrolled"]["failure_rate"]
    assert (tmp_path / "e.png").stat().st_size > 5000


@pytest.mark.parametrize("args,message", [
    (["--env-id", "ParachuteGlide-v9"], "unknown --env-id 'ParachuteGlide-v9'"),
    (["--planner-candidates", "0"], "candidates must be"),
    (["--planner-iterations", "0"], "iterations must be"),
    (["--predictor-gain", "nan"], "gain must be finite"),
    (["--predictor-every", "0"], "every must be"),
    (["--no-predictor", "--predictor-gain", "0.5"], "leave out --no-predictor"),
    (["--no-predictor", "--predictor-wind", "forecast"], "leave out --no-predictor"),
    (["--env-config", '{"wind": null}'], "trained on another task config: it differs in ['wind']"),
    (["--env-id", "ParachuteGlideCalm-v0", "--controller", str(ROOT / "agents/policies/runs/GustyPred-ppo-s100000")],
     "it differs in ['wind"),
    (["--n-episodes", "0"], "--n-episodes must be >= 1"),
    (["--json", "/nonexistent/e.json"], "--json /nonexistent/e.json: cannot write there (no folder /nonexistent)"),
])
def test_evaluate_agent_refuses_bad_input_before_computing(capsys, args, message):
    with pytest.raises(SystemExit):
        load("evaluate_agent").main(["--n-episodes", "2", "--seed", "5000", *args])
    assert message in capsys.readouterr().err


def test_evaluate_agent_names_a_missing_policy(tmp_path, capsys):
    with pytest.raises(SystemExit):
        load("evaluate_agent").main(["--n-episodes", "2", "--controller", str(tmp_path)])
    err = capsys.readouterr().err
    assert "--controller" in err and "model.zip" in err


def test_evaluate_refuses_a_policy_folder_of_another_task_by_name(capsys):
    """agents.load_policy checks a folder's task as it checks a zoo run's: the v0 policy is not
    flown on the unstable parachute unless asked (--allow-config-mismatch)."""
    import agents
    from agents.policy_folder import SHIPPED_POLICIES

    with pytest.raises(ValueError, match="trained on another task"):
        agents.load_policy(SHIPPED_POLICIES["ParachuteGlide-v0"], env_id="ParachuteGlideUnstable-v0")
    assert callable(agents.load_policy(SHIPPED_POLICIES["ParachuteGlide-v0"], env_id="ParachuteGlideUnstable-v0",
                                       allow_config_mismatch=True))


def test_evaluate_agent_refuses_calibration_seeds(capsys):
    with pytest.raises(SystemExit):
        load("evaluate_agent").main(["--n-episodes", "2", "--seed", "10", "--no-policy"])
    assert "overlaps the calibration seeds 0-999" in capsys.readouterr().err


@pytest.mark.parametrize("args,message", [
    (["--recipe", "nope"], "unknown recipe 'nope'"),
    ([], "give --recipe NAME"),
    (["--recipe", "v0-wide"], "fine-tunes the v0 recipe's run at the same seed"),
    (["--recipe", "v0", "--set", "hyperparams.gamma=1.5"], "hyperparams.gamma must be at most 1"),
    (["--recipe", "v0", "--set", "residual.scael=1"], "unknown key(s) ['scael'] in residual"),
    (["--recipe", "v0", "--set", "gamma"], "--set takes KEY=VALUE"),
    (["--recipe", "v0", "--total-timesteps", "0"], "total_timesteps must be at least 1, got 0"),
    (["--recipe", "v0", "--checkpoint-freq", "-1"], "--checkpoint-freq must be >= 0"),
    (["--recipe", "v0", "--init-policy", "/nonexistent"], "no model.zip there"),
])
def test_train_refuses_bad_input_before_computing(capsys, monkeypatch, tmp_path, args, message):
    import agents.training

    monkeypatch.setattr(agents.training, "train", lambda *a, **k: pytest.fail("trained before refusing"))
    with pytest.raises(SystemExit):
        load("train_agent").main([*args, "--out", str(tmp_path / "o")])
    assert message in capsys.readouterr().err


@pytest.mark.parametrize("given,start", [(["--set", "hyperparams.learning_rate=1.0e-3"], 1e-3), ([], 3e-4)])
def test_train_linear_learning_rate(tmp_path, monkeypatch, tiny, given, start):
    # lr_schedule linear hands SB3 a schedule of its progress_remaining (1 at the start, 0 at the
    # end): the given rate (SB3's 3e-4 without one) falling linearly to 0.
    import agents.training

    seen = {}

    def captured(*args, hyperparams=None, **kwargs):
        seen.update(hyperparams)
        raise KeyboardInterrupt

    monkeypatch.setattr(agents.training, "train", captured)
    with pytest.raises(KeyboardInterrupt):
        load("train_agent").main(["--recipe", tiny, "--set", "lr_schedule=linear", "--out", str(tmp_path / "o"),
                                  *given])
    lr = seen["learning_rate"]
    assert lr(1.0) == pytest.approx(start) and lr(0.25) == pytest.approx(start / 4) and lr(0.0) == 0.0


@pytest.mark.slow
def test_a_policy_trained_on_a_schedule_loads_safely(tmp_path, tiny):
    # SB3 keeps a schedule as a pickled object in the model's data: the safe loader must not need it
    from agents.training import load_policy

    load("train_agent").main(["--recipe", tiny, "--set", "lr_schedule=linear", "--no-progress", "--out", str(tmp_path / "p")])
    assert load_policy(tmp_path / "p")(np.zeros((3, 14), np.float32)).shape == (3, 2)


@pytest.mark.slow
def test_bench_training_runs():
    out = load("bench_training").main(["--n-envs", "8", "--steps", "512"])
    assert set(out) == {"native adapter", "DummyVecEnv"}
    assert all(v["training_steps_per_s"] > 0 and v["rollout_steps_per_s"] > 0 for v in out.values())


@pytest.mark.slow
def test_train_records_its_recipe_and_command(tmp_path, tiny):
    import shlex

    args = ["--recipe", tiny, "--seed", "7", "--no-progress", "--out", str(tmp_path / "p")]
    load("train_agent").main(args)
    record = json.loads((tmp_path / "p" / "train_args.json").read_text())
    assert shlex.split(record["command"])[:2] == ["parachute-glide", "train"]
    assert shlex.split(record["command"])[2:] == args and float(record["wall_time_s"]) >= 0
    assert record["recipe"] == "tiny" and record["seed"] == 7 and record["total_timesteps"] == 256
    assert record["recipe_fields"]["hyperparams"] == {"n_steps": 64, "batch_size": 64, "n_epochs": 1}
    import torch

    assert record["torch_threads"] == torch.get_num_threads()
    assert json.loads((tmp_path / "p" / "residual.json").read_text()) == {"residual_scale": 0.5, "residual_mode": "aim"}
    from agents.training import load_policy, policy_task

    assert policy_task(tmp_path / "p") == ("ParachuteGlide-v0", {})
    assert load_policy(tmp_path / "p")(np.zeros((3, 14), np.float32)).shape == (3, 2)


def test_evaluate_agent_by_wind_omega():
    out = load("evaluate_agent").main(["--n-episodes", "8", "--seed", "5000", "--calibration-episodes", "0",
                                       "--no-policy", "--no-planner", "--env-config", '{"wind_omega_range": [0.05, 0.6]}',
                                       "--by-wind-omega", "0.05", "0.3", "0.6", "--by-wind-amplitude", "0", "0.05",
                                       "0.1", "0.2"])
    assert set(out) == {"uncontrolled", "guidance", "guidance_identified", "predictor_corrector",
                        "predictor_estimating", "predictor_ekf", "oracle_predictor", "guidance_turn_around"}
    assert out["oracle_predictor"]["privileged"] and not out["predictor_corrector"]["privileged"]
    # Identifying the wind pays where the wind changes over the descent (omega * 60 L >> 1).
    assert out["guidance_identified"]["median_miss"] < out["guidance"]["median_miss"]
    for name in out:
        rows = out[name]["by_wind_omega"]
        assert len(rows) == 2 and sum(r["episodes"] for r in rows) == 8
        # the config keeps the paper's amplitude 0.1: every episode in the bin [0.1, 0.2)
        assert [r["episodes"] for r in out[name]["by_wind_amplitude"]] == [0, 0, 8]


def test_evaluate_agent_by_target_distance():
    """The targets of ParachuteGlide-v0 lie within 0.5 R of the drift point (none in the outer bin);
    the bins hold every episode, and the uncontrolled parachute, which glides R beyond the drift
    point, misses each target by between R minus and R plus its distance."""
    mod = load("evaluate_agent")
    out = mod.main(["--n-episodes", "8", "--seed", "5000", "--calibration-episodes", "0", "--no-policy", "--no-planner",
                    "--by-target-distance", "0", "0.25", "0.5", "1.0"])
    for name in out:
        rows = out[name]["by_target_distance"]
        assert [r["episodes"] for r in rows][2] == 0 and sum(r["episodes"] for r in rows) == 8
    d = mod.target_polar("ParachuteGlide-v0", None, 8, 5000)[0]
    assert d.max() <= 0.5 and d.min() >= 0.0
    from agents.evaluation import evaluate, zero_policy

    ev = evaluate(zero_policy, 8, 5000)
    assert np.all(ev.miss / ev.reach > 1.0 - d - 0.05) and np.all(ev.miss / ev.reach < 1.0 + d + 0.05)


def test_evaluate_agent_by_target_bearing():
    """The uncontrolled parachute glides about R along +x1 beyond the drift point, so it misses a
    target at distance d R and bearing b from there by R sqrt(1 + d^2 - 2 d cos b) (law of
    cosines); the bearing bins, alone and per distance bin, hold every episode once."""
    mod = load("evaluate_agent")
    out = mod.main(["--n-episodes", "12", "--seed", "5100", "--calibration-episodes", "0", "--no-policy", "--no-planner",
                    "--by-target-distance", "0", "0.25", "0.5", "--by-target-bearing", "0", "90", "180"])
    d, b = mod.target_polar("ParachuteGlide-v0", None, 12, 5100)
    assert np.all((b >= 0) & (b <= 180)) and b.min() < 90 < b.max()
    from agents.evaluation import evaluate, zero_policy

    ev = evaluate(zero_policy, 12, 5100)
    np.testing.assert_allclose(ev.miss / ev.reach, np.sqrt(1 + d * d - 2 * d * np.cos(np.radians(b))), atol=0.05)
    for name in out:
        rows = out[name]["by_target_bearing"]
        assert [r["episodes"] for r in rows] == [int((b < 90).sum()), int((b >= 90).sum())]
        cross = out[name]["by_target_bearing_distance"]
        assert sum(r["episodes"] for c in cross for r in c["by_target_distance"]) == 12
    behind = b >= 90
    assert out["uncontrolled"]["by_target_bearing"][1]["median_miss"] == pytest.approx(np.median(ev.miss[behind]))
    # The radial offset of a landing R ahead along +x1 of the drift point, on a target d R at b:
    # (R e_x - target) . u = R (cos b - d).
    radial = out["uncontrolled"]["by_target_bearing"][1]["radial_offset_mean"] / ev.reach
    assert radial == pytest.approx(np.mean(np.cos(np.radians(b[behind])) - d[behind]), abs=0.05)
    with pytest.raises(SystemExit):
        mod.main(["--n-episodes", "2", "--no-policy", "--no-planner", "--by-target-bearing", "0", "200"])
    # Bins are half-open but for 180 deg, the closed end of the range; bearings past the last edge
    # fall in no bin.
    ev3 = evaluate(zero_policy, 3, 5100)
    bearing3 = np.array([180.0, 120.0, 30.0])
    rows = {"x": {}}
    mod.by_target({"x": ev3}, rows, d[:3], bearing3, np.zeros((3, 2)), None, [0, 45, 90])
    assert [r["episodes"] for r in rows["x"]["by_target_bearing"]] == [1, 0]
    mod.by_target({"x": ev3}, rows, d[:3], bearing3, np.zeros((3, 2)), None, [0, 90, 180])
    assert [r["episodes"] for r in rows["x"]["by_target_bearing"]] == [1, 2]


def test_leaderboard_aggregates_training_seeds(tmp_path):
    """Every run folder of a task is evaluated on the same episodes (repeated --runs folders pooled),
    and the IQM of their median misses is the mean of the middle half (here: of three identical
    copies, the run itself)."""
    import shutil

    from agents.training import DEFAULT_POLICY

    runs, more = tmp_path / "runs", tmp_path / "more"  # two folders pooled: two runs and one
    for k in range(3):
        shutil.copytree(DEFAULT_POLICY, (runs if k < 2 else more) / f"v0Wide-ppo-s{k}")
    out = load("leaderboard").main(["--env-ids", "ParachuteGlide-v0", "--n-episodes", "4", "--seed", "5000",
                                    "--calibration-episodes", "8", "--no-planner", "--runs", str(runs),
                                    "--runs", str(more), "--runs", str(runs),  # a folder twice: once
                                    "--markdown", str(tmp_path / "board.md"), "--json", str(tmp_path / "b.json")])
    entry = out["ParachuteGlide-v0"]
    agg = entry["seeds"]["v0-wide"]  # the runs of the v0-wide recipe
    assert len(agg["runs"]) == 3 and list(entry["seeds"]) == ["v0-wide"]
    m = agg["median_miss_iqm_ci"]
    assert m[0] == pytest.approx(entry["controllers"]["policy"]["median_miss"]) and m[1] == m[2] == pytest.approx(m[0])
    text = (tmp_path / "board.md").read_text()
    assert "recipe v0-wide, IQM of 3 training seeds" in text and "planner" not in text
    assert "guidance baseline" in text and "heuristic" not in text


def test_neighbours_flies_the_task_and_its_neighbours(tmp_path):
    """The task row's calibrated baseline is evaluate_agent's (same calibration seeds, same
    episodes); moved into reach, the wide targets are reached by the planner; "holds" is the
    comparison it names."""
    out = load("neighbours").main(["--env-ids", "ParachuteGlide-v0", "--n-episodes", "4", "--seed", "5000",
                                   "--calibration-episodes", "8", "--markdown", str(tmp_path / "n.md")])
    ref = load("evaluate_agent").main(["--env-id", "ParachuteGlide-v0", "--n-episodes", "4", "--seed", "5000",
                                       "--calibration-episodes", "8", "--no-planner", "--no-policy"])
    cells = out["ParachuteGlide-v0"]
    assert cells["task"]["guidance_calibrated"]["median_miss"] == pytest.approx(ref["guidance_calibrated"]["median_miss"])
    assert cells["task"]["guidance"]["cep90"] == pytest.approx(ref["guidance"]["cep90"])
    assert cells["wide targets"]["planner"]["within_half_L"] == 1.0
    for name in ("task", "wide targets", "near the centre"):
        p, c = cells[name]["policy"], cells[name]["guidance_calibrated"]
        assert cells[name]["holds"] == (p["median_miss"] < c["median_miss"] and p["cep90"] < c["cep90"])
    assert (tmp_path / "n.md").read_text().count("| ParachuteGlide-v0 |") == 3


def test_neighbours_aggregates_training_seeds(tmp_path):
    """Three copies of the shipped policy: their IQM on every neighbour is that policy's own miss. A
    run trained on the task's own target disc flies the neighbours too (they move the draw on purpose)."""
    import shutil

    from agents.training import DEFAULT_POLICY

    for k in range(3):
        shutil.copytree(DEFAULT_POLICY, tmp_path / "runs" / f"v0Wide-ppo-s{k}")
    own = tmp_path / "runs" / "v0-own-disc"  # a run on the task's own target disc
    shutil.copytree(DEFAULT_POLICY, own)
    record = json.loads((own / "train_args.json").read_text())
    (own / "train_args.json").write_text(json.dumps({**record, "env_config": None}))
    out = load("neighbours").main(["--env-ids", "ParachuteGlide-v0", "--n-episodes", "4", "--seed", "5000",
                                   "--calibration-episodes", "8", "--no-planner", "--runs", str(tmp_path / "runs"),
                                   "--policy", f"ParachuteGlide-v0={DEFAULT_POLICY}"])
    for name in ("task", "wide targets", "near the centre"):
        cell = out["ParachuteGlide-v0"][name]
        m = cell["seeds"]["v0-wide"]["median_miss_iqm_ci"]
        assert m[0] == pytest.approx(cell["policy"]["median_miss"]) and m[1] == m[2] == pytest.approx(m[0])
        assert len(cell["seeds"]["v0-own-disc"]["runs"]) == 1


@pytest.mark.parametrize("args, message", [
    (["--policy", "Nope-v0=x"], "--policy takes ID=DIR"),
    (["--policy", "ParachuteGlide-v0=/nonexistent"], "holds no model.zip"),
    (["--policy", f"ParachuteGlideCalm-v0={ROOT / 'agents/policies/runs/GustyPred-ppo-s100000'}"],
     "was trained for another task than ParachuteGlideCalm-v0 (it differs in ['wind"),
    (["--env-ids", "Nope-v0"], "unknown env ids"),
    (["--seed", "10"], "overlaps the calibration seeds"),
    (["--n-episodes", "0"], "--n-episodes must be >= 1"),
])
def test_neighbours_refuses_bad_input(capsys, args, message):
    with pytest.raises(SystemExit):
        load("neighbours").main(args)
    assert message in capsys.readouterr().err


def test_leaderboard_update_reruns_only_the_tasks_named(tmp_path, capsys):
    """--update FILE --env-ids ID recomputes ID's block and keeps the file's other blocks as they
    were, in its order; a file of another episode count, or not a board, is refused before any
    compute."""
    common = ["--n-episodes", "4", "--seed", "5000", "--calibration-episodes", "8", "--no-planner", "--runs",
              str(tmp_path / "runs")]
    (tmp_path / "runs" / "a").mkdir(parents=True)  # a run of another task: no seed rows here
    (tmp_path / "runs" / "a" / "model.zip").write_bytes(b"")
    (tmp_path / "runs" / "a" / "train_args.json").write_text(json.dumps({"env_id": "ParachuteGlide-v0"}))
    kept = {"controllers": {"guidance": {"episodes": 4, "median_miss": -1.0}}, "seeds": {}}
    board = tmp_path / "board.json"
    board.write_text(json.dumps({"ParachuteGlide-v0": kept, "ParachuteGlideCalm-v0": {
        "controllers": {"guidance": {"episodes": 4, "median_miss": -2.0}}, "seeds": {}}}))
    out = load("leaderboard").main(["--env-ids", "ParachuteGlideCalm-v0", *common, "--update", str(board)])
    merged = json.loads(board.read_text())
    assert list(merged) == ["ParachuteGlide-v0", "ParachuteGlideCalm-v0"] and list(out) == list(merged)
    assert merged["ParachuteGlide-v0"] == kept
    calm = merged["ParachuteGlideCalm-v0"]["controllers"]
    assert calm["guidance"]["median_miss"] >= 0.0 and calm["guidance"]["episodes"] == 4
    assert {"guidance_calibrated", "predictor_ekf", "policy"} <= set(calm)
    with pytest.raises(SystemExit):  # the board's controllers flew 4 episodes
        load("leaderboard").main(["--env-ids", "ParachuteGlideCalm-v0", *common, "--n-episodes", "5",
                                  "--update", str(board)])
    assert "flew [4] episodes" in capsys.readouterr().err
    board.write_text(json.dumps({"ParachuteGlide-v0": [1, 2]}))
    with pytest.raises(SystemExit):
        load("leaderboard").main(["--env-ids", "ParachuteGlideCalm-v0", *common, "--update", str(board)])
    assert "not a board" in capsys.readouterr().err


def test_leaderboard_groups_runs_by_recipe(tmp_path):
    """A run's group is the recipe its train_args.json names, else its folder's family (the shipped
    runs: FAMILY-ALGO-sSEED), else the folder's name."""
    for name, record in (("a", {"recipe": "calm-turn"}), ("CalmTurn-ppo-s1", {}), ("v0Wide-sac-s2", {}),
                         ("mine", {})):
        (tmp_path / name).mkdir()
        (tmp_path / name / "model.zip").write_bytes(b"")
        (tmp_path / name / "train_args.json").write_text(json.dumps({"env_id": "ParachuteGlideCalm-v0", **record}))
    groups = load("leaderboard").seed_runs(tmp_path)
    assert {k: [p.name for p in v] for k, v in groups.items()} == {
        ("ParachuteGlideCalm-v0", "calm-turn"): ["CalmTurn-ppo-s1", "a"],
        ("ParachuteGlideCalm-v0", "v0-wide"): ["v0Wide-sac-s2"], ("ParachuteGlideCalm-v0", "mine"): ["mine"]}


def test_leaderboard_default_runs_are_the_shipped_recipes_five_seeds():
    board = load("leaderboard")
    groups = board.seed_runs(board.RUNS, set(board.RUN_FAMILIES.values()))
    assert {k: len(v) for k, v in groups.items()} == {
        ("ParachuteGlide-v0", "v0-wide"): 5, ("ParachuteGlideCalm-v0", "calm-turn"): 5,
        ("ParachuteGlideGusty-v0", "gusty-pred"): 5, ("ParachuteGlideLargeTilt-v0", "largetilt"): 5,
        ("ParachuteGlideUnstable-v0", "unstable-wide"): 5, ("ParachuteGlideField-v0", "field-ekf-residual"): 5}


# --- outputs appear whole or not at all -------------------------------------------------------------

_FOOTPRINT = ["--n-samples", "200", "--seed", "1", "--chunk-size", "100", "--no-progress"]


def _snapshot(folder):
    return {p.name: p.read_bytes() for p in sorted(pathlib.Path(folder).iterdir())}


def test_footprint_stems_differing_after_a_dot_do_not_share_files(tmp_path):
    fa = load("landing_footprint").main([*_FOOTPRINT, "--out", str(tmp_path / "run.a")])
    load("landing_footprint").main([*_FOOTPRINT, "--seed", "2", "--out", str(tmp_path / "run.b")])
    assert sorted(p.name for p in tmp_path.iterdir()) == ["run.a.csv", "run.a.npz", "run.a.png",
                                                          "run.b.csv", "run.b.npz", "run.b.png"]
    with np.load(tmp_path / "run.a.npz") as saved:
        np.testing.assert_array_equal(saved["x"], fa.x)


@pytest.mark.parametrize("fail_in", ["plot_footprint", "write_csv"])
def test_interrupted_footprint_leaves_the_previous_outputs(tmp_path, monkeypatch, fail_in):
    load("landing_footprint").main([*_FOOTPRINT, "--out", str(tmp_path / "run")])
    before = _snapshot(tmp_path)
    mod = command("footprint")
    real = getattr(mod, fail_in)

    def interrupted(*args, **kwargs):
        if fail_in == "write_csv":
            real(*args, **kwargs)  # the summary is written, then the run is stopped
        raise KeyboardInterrupt

    monkeypatch.setattr(mod, fail_in, interrupted)
    with pytest.raises(KeyboardInterrupt):
        mod.run([*_FOOTPRINT, "--seed", "9", "--out", str(tmp_path / "run")])
    assert _snapshot(tmp_path) == before  # the old set, whole; no temporary file left


def test_unwritable_out_is_refused_before_the_computation(tmp_path, monkeypatch, capsys):
    blocker = tmp_path / "a-file"
    blocker.write_text("")
    mod = command("footprint")
    monkeypatch.setattr(mod, "landing_footprint", lambda *a, **k: pytest.fail("computed before refusing"))
    with pytest.raises(SystemExit):
        mod.run([*_FOOTPRINT, "--out", str(blocker / "run")])
    assert f"--out {blocker / 'run.npz'}: cannot write there" in capsys.readouterr().err
    rep = command("reproduce")
    monkeypatch.setattr(rep, "model_results", lambda: pytest.fail("computed before refusing"))
    with pytest.raises(SystemExit):
        rep.run(["--out", str(blocker), "--quick"])
    assert f"--out {blocker}: cannot write there" in capsys.readouterr().err


@pytest.mark.slow
def test_interrupted_reproduce_paper_leaves_the_previous_outputs(tmp_path, monkeypatch):
    old = {"fig2a.png": b"old figure", "results.json": b"{}", "report.md": b"old report"}
    for name, data in old.items():
        (tmp_path / name).write_bytes(data)
    mod = command("reproduce")

    def interrupted(*_a, **_k):  # after Figs. 2 and 3 were drawn
        raise KeyboardInterrupt

    monkeypatch.setattr(mod, "theta_curves", interrupted)
    with pytest.raises(KeyboardInterrupt):
        mod.run(["--out", str(tmp_path), "--quick"])
    assert _snapshot(tmp_path) == old


def test_train_agent_refuses_an_out_folder_it_would_clobber(tmp_path, capsys):
    (tmp_path / "notes.txt").write_text("mine")
    mod = load("train_agent")
    with pytest.raises(SystemExit):
        mod.main(["--recipe", "v0", "--out", str(tmp_path)])
    assert "--out: policy folder" in capsys.readouterr().err and (tmp_path / "notes.txt").read_text() == "mine"


@pytest.mark.parametrize("args,message", [
    (["--n-samples", "0"], "--n-samples must be an integer >= 1, got 0"),
    (["--dt", "-1"], "--dt must be > 0, got -1.0"),
    (["--z-ground", "nan"], "--z-ground must be finite, got nan"),
    (["--theta0-deg", "0", "95"], "theta0 must have its support inside (-pi/2, pi/2)"),
])
def test_footprint_cli_value_errors_are_argparse_messages(args, message, capsys):
    base = {"--n-samples": "10", "--seed": "1"}
    for flag, value in zip(args[::2], args[1::2]):
        base.pop(flag, None)
    argv = [*sum(([k, v] for k, v in base.items()), []), *args]
    with pytest.raises(SystemExit) as exc:
        load("landing_footprint").parse(argv)
    assert exc.value.code == 2 and message in capsys.readouterr().err


def test_footprint_needs_a_sample_count(capsys):
    with pytest.raises(SystemExit):
        command("footprint").parse(["--seed", "1"])
    assert "the following arguments are required: --n-samples" in capsys.readouterr().err


@pytest.mark.parametrize("script,args,message", [
    ("train_agent", ["--recipe", "v0", "--n-envs", "0"], "n_envs must be at least 1, got 0"),
    ("train_agent", ["--recipe", "v0", "--set", "residual.scale=.nan"], "residual.scale must be finite"),
    ("train_agent", ["--recipe", "v0", "--set", "hyperparams.batch_size=0"], "hyperparams.batch_size must be > 0, got 0"),
    ("reproduce_paper", ["--mc", "1"], "--mc must be an integer >= 2, got 1"),
    ("reproduce_paper", ["--large-deg", "95"], "--large-deg must be below 89 deg"),
    ("reproduce_paper", ["--group-half-width", "-1"], "--group-half-width must be >= 0"),
])
def test_cli_value_errors_are_argparse_messages(capsys, tmp_path, script, args, message):
    with pytest.raises(SystemExit):
        load(script).main([*args, "--out", str(tmp_path / "o")])
    assert message in capsys.readouterr().err


@pytest.mark.slow
def test_a_checkpoint_is_the_policy_one_update_before_its_steps(tmp_path, capsys):
    # SB3 saves the checkpoint "at N steps" at the step where its count reaches N, before the update
    # on that rollout; with N at a rollout's end, written as a policy folder, it holds the weights
    # of the same command run for one rollout less and the observation statistics of the run to N.
    import io
    import zipfile

    import gymnasium as gym
    import torch

    from agents.training import load_policy

    tiny = tmp_path / "tiny.yml"
    tiny.write_text(TINY_RECIPE)
    flags = ["--recipe", str(tiny), "--seed", "3", "--no-progress"]
    train = load("train_agent")
    train.main(["--total-timesteps", "512", "--checkpoint-freq", "512", "--out", str(tmp_path / "run"), *flags])
    train.main(["--total-timesteps", "256", "--out", str(tmp_path / "short"), *flags])
    convert = load("convert_policy")
    convert.main(["--checkpoint", str(tmp_path / "run"), "512", "--out", str(tmp_path / "ck")])
    assert not (tmp_path / "ck" / "vecnormalize.pkl").exists()  # in the safe format
    assert json.loads((tmp_path / "ck" / "residual.json").read_text())["residual_scale"] == 0.5

    def weights(name):
        with zipfile.ZipFile(tmp_path / name / "model.zip") as z:
            return torch.load(io.BytesIO(z.read("policy.pth")), map_location="cpu")

    ck, short, run = weights("ck"), weights("short"), weights("run")
    assert all(torch.equal(ck[k], short[k]) for k in ck)
    assert not all(torch.equal(ck[k], run[k]) for k in ck)
    stats = lambda name: json.loads((tmp_path / name / "policy.json").read_text())["normalization"]  # noqa: E731
    assert stats("ck") == stats("run") != stats("short")
    obs, _ = gym.make_vec("ParachuteGlide-v0", num_envs=16, vectorization_mode="vector_entry_point").reset(seed=8)
    assert load_policy(tmp_path / "ck")(obs).shape == (16, 2)
    with pytest.raises(SystemExit):
        convert.main(["--checkpoint", str(tmp_path / "run"), "500", "--out", str(tmp_path / "none")])
    assert "holds 0 checkpoints at 500 steps" in capsys.readouterr().err


@pytest.mark.slow
def test_checkpoint_conversion_keeps_the_run_and_refuses_an_out_inside_it(tmp_path, capsys):
    tiny = tmp_path / "tiny.yml"
    tiny.write_text(TINY_RECIPE)
    flags = ["--recipe", str(tiny), "--no-progress"]
    load("train_agent").main(["--checkpoint-freq", "256", "--out", str(tmp_path / "run"), *flags])
    before = sorted(p.relative_to(tmp_path) for p in (tmp_path / "run").rglob("*"))
    convert = load("convert_policy")
    for out in (tmp_path / "run", tmp_path / "run" / "ck", tmp_path):
        with pytest.raises(SystemExit):
            convert.main(["--checkpoint", str(tmp_path / "run"), "256", "--out", str(out)])
        assert "must lie apart from RUN" in capsys.readouterr().err
    assert sorted(p.relative_to(tmp_path) for p in (tmp_path / "run").rglob("*")) == before
    load("train_agent").main(["--set", "algo=sac", "--set", "hyperparams={}", "--out", str(tmp_path / "sac"),
                              *flags])
    with pytest.raises(SystemExit):
        convert.main(["--checkpoint", str(tmp_path / "run"), "256", "--out", str(tmp_path / "ck"),
                      "--like", str(tmp_path / "sac")])
    assert "was trained with other ['algo'" in capsys.readouterr().err
    with pytest.raises(SystemExit):
        convert.main([str(tmp_path / "run"), "--out", str(tmp_path / "ck")])
    assert "--out and --like go with --checkpoint" in capsys.readouterr().err
