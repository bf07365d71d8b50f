"""parachute-glide stress-test: the matrix's JSON, its cells against agents.evaluation.evaluate,
the conditions' overrides, parallel cells equal to serial ones, the heatmap, bad input."""

import json
import math
import pathlib

import pytest

from parachute_glide import cli
from parachute_glide.commands import stress_test

ROOT = pathlib.Path(__file__).resolve().parents[1]
SEED = 5000


def _run(tmp_path, *extra, workers="1"):
    return stress_test.run(["--controller", "guidance", "--n-episodes", "8", "--seed", str(SEED),
                            "--conditions", "nominal", "delay_1", "--workers", workers, *extra])


@pytest.fixture(scope="module")
def serial(tmp_path_factory):
    tmp = tmp_path_factory.mktemp("stress")
    out = _run(tmp, "--json", str(tmp / "s.json"), "--plot", str(tmp / "s.png"))
    return out, tmp


def test_the_json_has_every_controller_by_every_condition(serial):
    out, tmp = serial
    assert json.loads((tmp / "s.json").read_text()) == out
    assert set(out) == {"env_id", "seed", "n_episodes", "conditions", "controllers"}
    assert (out["env_id"], out["seed"], out["n_episodes"]) == ("ParachuteGlide-v0", SEED, 8)
    assert out["conditions"] == {"nominal": {}, "delay_1": {"actuator": {"delay": 0.5}}}
    assert list(out["controllers"]) == ["guidance"]
    rec = out["controllers"]["guidance"]
    assert rec["privileged"] is False
    assert list(rec["cells"]) == ["nominal", "delay_1"]
    for cell in rec["cells"].values():
        assert set(cell) == {"median_miss", "cep90", "failure_rate"}


def test_cells_are_evaluate_on_the_nominal_and_the_overridden_task(serial):
    """The nominal cell is agents.evaluation.evaluate of the guidance on the plain task, the delay
    cell the same on the task with one control step (0.5) of actuation delay: the same numbers."""
    import gymnasium as gym

    from agents.evaluation import evaluate
    from agents.guidance import GuidanceController

    out, _ = serial
    cells = out["controllers"]["guidance"]["cells"]
    nominal = gym.make("ParachuteGlide-v0").unwrapped.config
    for cond, config in (("nominal", None), ("delay_1", {"actuator": {"delay": 0.5}})):
        s = evaluate(GuidanceController(nominal), 8, seed=SEED, config=config).to_dict()
        assert cells[cond] == {k: s[k] for k in ("median_miss", "cep90", "failure_rate")}


def test_a_named_controller_flies_the_guidance_gains_its_spec_gives():
    """``NAME:GAIN=VALUE`` is the named controller built with those guidance gains over its own:
    the cell is evaluate of GuidanceController(nominal, k_tgo=3), which lands elsewhere than the
    default law; the spec is the JSON's key, and a deployable one stays deployable."""
    import gymnasium as gym

    from agents.evaluation import evaluate
    from agents.guidance import GuidanceController

    out = stress_test.run(["--controller", "guidance", "--controller", "guidance:k_tgo=3,turn_rate_max=0.3",
                           "--n-episodes", "8", "--seed", str(SEED), "--conditions", "nominal", "--workers", "1"])
    assert list(out["controllers"]) == ["guidance", "guidance:k_tgo=3,turn_rate_max=0.3"]
    rec = out["controllers"]["guidance:k_tgo=3,turn_rate_max=0.3"]
    assert rec["privileged"] is False
    nominal = gym.make("ParachuteGlide-v0").unwrapped.config
    s = evaluate(GuidanceController(nominal, k_tgo=3.0, turn_rate_max=0.3), 8, seed=SEED).to_dict()
    assert rec["cells"]["nominal"] == {k: s[k] for k in ("median_miss", "cep90", "failure_rate")}
    assert rec["cells"]["nominal"]["median_miss"] != out["controllers"]["guidance"]["cells"]["nominal"]["median_miss"]


@pytest.mark.parametrize("spec", ["predictor_ekf:k_tgo=3.25", "predictor_estimating:k_tgo=3.25",
                                  "predictor_corrector:k_tgo=3.25", "guidance_identified:k_tgo=3.25",
                                  "oracle_predictor:k_tgo=3.25"])
def test_every_named_controller_takes_the_gains_of_its_spec(spec):
    def k_tgo(controller):  # the predictor-correctors keep their non-default gains (the oracle builds its law at bind)
        gains = getattr(controller, "gains", None)
        return gains.get("k_tgo", 5.0) if isinstance(gains, dict) else controller.guidance.gains.k_tgo

    assert k_tgo(stress_test._build(spec, "ParachuteGlide-v0", None, False)) == 3.25
    assert k_tgo(stress_test._build(spec.split(":")[0], "ParachuteGlide-v0", None, False)) == 5.0


def test_a_module_function_or_an_existing_path_is_still_a_policy_spec(tmp_path, monkeypatch):
    from parachute_glide.commands._controllers import parse_spec

    assert parse_spec("guidance:build") == ("guidance:build", {})
    folder = tmp_path / "guidance:k_tgo=3"
    folder.mkdir()
    monkeypatch.chdir(tmp_path)
    assert parse_spec("guidance:k_tgo=3") == ("guidance:k_tgo=3", {})


def test_one_step_of_delay_makes_the_guidance_worse(serial):
    cells = serial[0]["controllers"]["guidance"]["cells"]
    assert cells["delay_1"]["median_miss"] > 2.0 * cells["nominal"]["median_miss"]


def test_the_plot_is_a_png(serial):
    data = (serial[1] / "s.png").read_bytes()
    assert data[:8] == b"\x89PNG\r\n\x1a\n" and len(data) > 5000


def test_parallel_cells_equal_serial_ones(serial):
    assert _run(None, workers="2") == serial[0]


def test_the_conditions_overrides():
    """Each override from the nominal values (GlideParams(): alpha0 = 25 deg, C_Nalpha = 0.552, the
    paper's wind of mean 1 along +x1), not from the code's tables."""
    import gymnasium as gym

    from parachute_env.wind import AltitudePeriodicWind, TimePeriodicWind

    cfg = gym.make("ParachuteGlide-v0").unwrapped.config
    (lo, hi), = stress_test.condition_override("alpha0_+10pct", cfg)["params_ranges"].values()
    assert lo == hi == pytest.approx(math.radians(25.0) * 1.1, rel=1e-12)
    assert stress_test.condition_override("CNalpha_-20pct", cfg) == {"params_ranges": {"CNalpha": (0.552 * 0.8,) * 2}}
    noise = stress_test.condition_override("noise_3pct", cfg)["sensor_noise"]
    assert noise["position"] == pytest.approx(0.3) and noise["wind"] == pytest.approx((0.03, 0.0003))
    assert stress_test.condition_override("delay_2", cfg) == {"actuator": {"delay": 1.0}}
    assert stress_test.condition_override("wind_mean_-30pct", cfg)["wind"] == AltitudePeriodicWind(mean=0.7)
    assert stress_test.condition_override("crosswind", cfg)["wind"] == AltitudePeriodicWind(direction=math.pi / 2)
    assert stress_test.condition_override("time_periodic", cfg)["wind"] == TimePeriodicWind(1.0, 0.2, 0.3)
    assert set(stress_test.CONDITIONS) >= {"nominal", "delay_1", "noise_1pct", "alpha0_-10pct", "wind_mean_+30pct"}
    assert len(stress_test.CONDITIONS) == 1 + 16 + 3 + 2 + 1 + 1 + 2 + 1 + 1 == len(set(stress_test.CONDITIONS))
    calm = gym.make("ParachuteGlideCalm-v0").unwrapped.config
    with pytest.raises(stress_test.Refused, match="no mean"):
        stress_test.condition_override("wind_mean_+30pct", calm)


def test_a_condition_the_config_refuses_is_reported_refused():
    """A C_Nalpha below the stability boundary (0.353 for the nominal parachute) of a stable
    parachute: make_config's refusal, in the cell."""
    import gymnasium as gym

    cfg = gym.make("ParachuteGlide-v0").unwrapped.config
    stress_test.check_condition("ParachuteGlide-v0", stress_test.condition_override("CNalpha_-20pct", cfg))
    with pytest.raises(stress_test.Refused, match="stability"):
        stress_test.check_condition("ParachuteGlide-v0", {"params_ranges": {"CNalpha": (0.3, 0.3)}})


@pytest.mark.parametrize("args,message", [
    (["--controller", "guidanse"], "--controller guidanse: not one of guidance, guidance_calibrated"),
    (["--controller", "guidance", "--conditions", "nominal", "delay_3"],
     "unknown condition(s) ['delay_3']; known: nominal, CNalpha_-20pct"),
    (["--controller", str(ROOT / "agents/policies/runs/GustyPred-ppo-s100000"), "--env-id", "ParachuteGlideCalm-v0"],
     "trained on another task config: it differs in ['wind"),
    (["--controller", "guidance", "--n-episodes", "0"], "--n-episodes must be >= 1, got 0"),
    (["--controller", "guidance_calibrated", "--seed", "10"], "--seed 10 overlaps the calibration seeds 0-999"),
    (["--controller", "guidance", "--json", "/nonexistent/s.json"], "--json /nonexistent/s.json: cannot write there"),
    (["--controller", "guidance", "--plot", "/tmp/s.xyz"], "'.xyz' is not an image format"),
    (["--controller", "guidance", "--workers", "0"], "--workers must be >= 1"),
    ([], "give at least one --controller"),
    (["--controller", "predictor_ekf:k_tog=3"], "--controller predictor_ekf:k_tog=3: unknown guidance gain(s) ['k_tog']"),
    (["--controller", "guidance:k_tgo=fast"], "the gain k_tgo must be a number, got 'fast'"),
    (["--controller", "guidance:k_tgo=inf"], "guidance gain k_tgo must be finite, got inf"),
    (["--controller", "guidance:k_tgo"], "--controller guidance:k_tgo: not one of guidance"),
    (["--controller", "guidance:k_tgo=3,=4"], "'=4' is not GAIN=VALUE"),
    (["--controller", "guidance", "--controller", "guidance:k_tgo=5.0"], "flies the same controller as --controller guidance"),
    (["--controller", "guidance:k_tgo=3,k_tgo=4"], "the gain k_tgo is given twice"),
    (["--controller", "guidance_calibrated:k_tgo=3"], "guidance_calibrated takes no gains"),
])
def test_bad_input_is_a_named_error_before_any_compute(capsys, monkeypatch, args, message):
    def never(*a, **k):
        raise AssertionError("a cell ran")

    monkeypatch.setattr(stress_test, "run_cell", never)
    with pytest.raises(SystemExit):
        stress_test.run(["--n-episodes", "2", "--seed", str(SEED), *args])
    assert message in capsys.readouterr().err


def test_a_deployable_controller_binds_to_the_nominal_task():
    """A controller that takes its nominal task from the env it is bound to (the deployable
    predictor-corrector without a config, as a policy carries it) keeps the nominal wind in a cell
    whose wind mean is 1.3; the oracle binds to the cell's env."""
    import gymnasium as gym

    from agents.predictor import OraclePredictorCorrector, PredictorCorrector

    nominal = gym.make("ParachuteGlide-v0").unwrapped.config
    override = stress_test.condition_override("wind_mean_+30pct", nominal)
    envs = gym.make_vec("ParachuteGlide-v0", num_envs=3, vectorization_mode="vector_entry_point", config=override)
    plain = PredictorCorrector(wind="forecast").bind(envs)
    assert plain.config["wind"].mean == pytest.approx(1.3)  # (what binding to the env tells it)
    kept = stress_test.bind_nominal(PredictorCorrector(wind="forecast"), nominal).bind(envs)
    assert kept.config["wind"].mean == 1.0 and kept._n == 3
    oracle = stress_test.bind_nominal(OraclePredictorCorrector(), nominal).bind(envs)
    assert oracle.config["wind"].mean == pytest.approx(1.3)
    envs.close()


def test_refused_cells_say_why_in_the_json(tmp_path):
    """Calm air has no wind mean to scale (the condition's refusal, for every controller); the
    oracle predictor-corrector identifies no time-periodic wind (the controller's)."""
    out = stress_test.run(["--env-id", "ParachuteGlideCalm-v0", "--controller", "oracle_predictor", "--n-episodes",
                           "2", "--seed", str(SEED), "--conditions", "wind_mean_+30pct", "time_periodic",
                           "--workers", "1", "--json", str(tmp_path / "r.json")])
    assert json.loads((tmp_path / "r.json").read_text()) == out
    cells = out["controllers"]["oracle_predictor"]["cells"]
    assert "no mean to scale" in cells["wind_mean_+30pct"]["refused"]
    assert "identifies only altitude-periodic winds" in cells["time_periodic"]["refused"]
    assert out["controllers"]["oracle_predictor"]["privileged"] is True
    assert out["conditions"]["wind_mean_+30pct"] is None


def test_allow_config_mismatch_flies_a_policy_of_another_task(monkeypatch):
    def ran(*a, **k):
        raise RuntimeError("a cell ran")

    monkeypatch.setattr(stress_test, "run_cell", ran)
    with pytest.raises(RuntimeError, match="a cell ran"):
        stress_test.run(["--env-id", "ParachuteGlideCalm-v0", "--controller",
                         str(ROOT / "agents/policies/runs/GustyPred-ppo-s100000"), "--allow-config-mismatch",
                         "--n-episodes", "2", "--seed", str(SEED), "--conditions", "nominal", "--workers", "1"])


def test_the_command_is_registered():
    assert cli.command_module("stress-test") is stress_test
