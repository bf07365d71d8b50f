"""The command-line scripts: thin, but their output is what users read."""

import importlib.util
import json
import pathlib

import pytest

ROOT = pathlib.Path(__file__).resolve().parents[1]


def load(name):
    spec = importlib.util.spec_from_file_location(name, ROOT / "scripts" / f"{name}.py")
    mod = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(mod)
    return mod


def test_reproduce_paper_writes_the_papers_numbers(tmp_path):
    res = load("reproduce_paper").main(["--out", str(tmp_path)])
    saved = json.loads((tmp_path / "results.json").read_text())
    assert saved == json.loads(json.dumps(res))
    assert saved["stability_boundary_CNalpha"]["measured"] == pytest.approx(0.352, abs=1e-3)
    assert saved["characteristic_frequencies"]["measured"] == [0.1942, 0.4817]
    assert "| stability boundary" in (tmp_path / "report.md").read_text()


def test_bench_runs_and_backends_agree(tmp_path):
    out = load("bench").main(["--only", "descend", "--n", "40", "--ivp-n", "2", "--memory-n", "0",
                              "--json", str(tmp_path / "b.json")])
    assert out["numpy_max_diff"] < 1e-8
    assert out["rk4_landing_error"] < 1e-4 and out["ivp_landing_error"] < 1e-3
    assert json.loads((tmp_path / "b.json").read_text())["n"] == 40


def test_bench_env_part_runs():
    out = load("bench").main(["--only", "env", "--env-steps", "300", "--vec-n", "64", "--vec-steps", "20"])["env"]
    assert out["glide_step_us"] > 0 and out["cartpole_step_us"] > 0 and out["vec_env_steps_per_s"] > 0
