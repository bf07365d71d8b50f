"""The constant-aim oracle and the fit of its correction (agents.oracle, scripts/aim_oracle.py)."""

import importlib.util
import pathlib

import gymnasium as gym
import numpy as np
import pytest

import parachute_env  # noqa: F401
from agents.evaluation import evaluate
from agents.heuristic import WindIdentifiedGuidance
from agents.oracle import (PARAM_NAMES, AimedLaw, RegressedAim, _SwitchedAim, aim_samples, airborne_steps,
                           constant_aim_oracle, fit_aim_regressor, from_here_aims, wind_moments)
from agents.wind_id import wind_ahead

ROOT = pathlib.Path(__file__).resolve().parents[1]
STUDENT = ROOT / "agents" / "policies" / "pilots" / "GustyDAgger-s310000"


def test_a_zero_aim_flies_the_law_itself():
    cfg = gym.make("ParachuteGlideGusty-v0").unwrapped.config
    a = evaluate(WindIdentifiedGuidance(cfg), 8, 61123, env_id="ParachuteGlideGusty-v0")
    b = evaluate(AimedLaw(cfg, np.zeros((8, 2))), 8, 61123, env_id="ParachuteGlideGusty-v0")
    np.testing.assert_array_equal(a.miss, b.miss)


def test_the_fixed_point_lands_the_paper_task_on_its_targets():
    # In the paper's wind the law's landing point moves with its aim point almost as a translation,
    # so a few fixed-point steps put the landing on the target: far below the law's own miss.
    out = constant_aim_oracle("ParachuteGlide-v0", 16, 61321, iterations=5, law="default")
    law, best = out["history"][0]["iterate"], out["history"][-1]["best"]
    assert law["median_miss"] > 0.1
    assert best["median_miss"] < 0.01 and best["failure_rate"] == 0.0
    # the kept aim reproduces the kept miss: the episodes are deterministic once drawn
    cfg = gym.make("ParachuteGlide-v0").unwrapped.config
    again = evaluate(AimedLaw(cfg, out["aim"], "default"), 16, 61321, env_id="ParachuteGlide-v0")
    np.testing.assert_allclose(again.miss, out["miss"], atol=1e-9)


def test_regressed_aim_applies_an_aim_as_the_oracle_does():
    # A "fit" that returns each episode's oracle aim (rows come in episode order) must land where
    # the oracle landed: the two paths move the aim point the same way.
    out = constant_aim_oracle("ParachuteGlideGusty-v0", 6, 61777, iterations=3)
    cfg = gym.make("ParachuteGlideGusty-v0").unwrapped.config
    flown = evaluate(RegressedAim(cfg, lambda rows: out["aim"], moments=2), 6, 61777, env_id="ParachuteGlideGusty-v0")
    np.testing.assert_allclose(flown.miss, out["miss"], atol=1e-9)


def test_wind_moments_against_quadrature_and_closed_forms():
    from numpy.polynomial import legendre
    from scipy.integrate import quad

    rng = np.random.default_rng(5)
    n = 50
    obs = np.zeros((n, 14))
    obs[:, 11] = rng.uniform(0.5, 60.0, n)  # height left
    obs[:, 12] = 1.0 + rng.uniform(-0.3, 0.3, n)  # wind felt now, mean 1
    obs[:, 13] = rng.uniform(-0.15, 0.15, n)  # shear
    omega = rng.uniform(0.05, 0.6, n)
    m = wind_moments(obs, omega, 1.0, 3)
    # moment 0: the height times the mean deviation ahead, the wind_id module's sinc form
    want = obs[:, 11] * (wind_ahead(1.0, obs[:, 12] - 1.0, obs[:, 13], obs[:, 11], omega) - 1.0)
    np.testing.assert_allclose(m[:, 0], want, rtol=1e-9, atol=1e-12)
    # moments 1 and 2 against adaptive quadrature of the law itself
    for i in range(5):
        h, s, c, om = obs[i, 11], obs[i, 12] - 1.0, obs[i, 13], omega[i]
        for j in (1, 2):
            p = legendre.Legendre.basis(j)
            ref, _ = quad(lambda y: (s * np.cos(om * y) + c / om * np.sin(om * y)) * p(2 * y / h - 1), 0.0, h, limit=200)
            assert m[i, j] == pytest.approx(ref, rel=1e-8, abs=1e-10)
    # a nearly uniform shear: s(y) = s + c y, whose P1 moment is c h^2 / 6
    tiny = wind_moments(obs, np.full(n, 1e-5), 1.0, 2)
    np.testing.assert_allclose(tiny[:, 1], obs[:, 13] * obs[:, 11] ** 2 / 6.0, rtol=1e-6, atol=1e-9)
    # the fastest identified wind over the whole drop: still the closed form
    fast = np.zeros((1, 14))
    fast[0, 11:14] = 60.0, 1.2, 0.1
    np.testing.assert_allclose(wind_moments(fast, np.array([4.0]), 1.0, 1)[:, 0],
                               60.0 * (wind_ahead(1.0, 0.2, 0.1, 60.0, 4.0) - 1.0), rtol=1e-9, atol=1e-12)
    assert wind_moments(obs, omega, 1.0, 0).shape == (n, 0)


def test_samples_carry_their_episodes_oracle_aim():
    kw = dict(iterations=3, law="wind_id")
    s = aim_samples("ParachuteGlideGusty-v0", 8, 64000, per_episode=4, tolerance=10.0, moments=2,
                    rng=np.random.default_rng(0), **kw)
    oracle = constant_aim_oracle("ParachuteGlideGusty-v0", 8, 64000, **kw)
    assert s["x"].shape[1] == 14 + 3 + 2 and (s["x"][:, 11] > 0).all()
    for e in np.unique(s["episode"]):
        rows = s["episode"] == e
        assert rows.sum() == 4
        np.testing.assert_array_equal(s["y"][rows], np.repeat(oracle["aim"][e - 64000][None], 4, 0).astype(np.float32))


def test_samples_carry_what_their_episode_drew():
    # each sample's parameters are what a single env drew at the reset with its episode's seed
    s = aim_samples("ParachuteGlideGusty-v0", 6, 64100, iterations=2, per_episode=3, tolerance=10.0,
                    rng=np.random.default_rng(0))
    assert s["params"].shape == (len(s["x"]), len(PARAM_NAMES)) and (s["step"] >= 0).all()
    env = gym.make("ParachuteGlideGusty-v0")
    for e in np.unique(s["episode"]):
        obs, _ = env.reset(seed=int(e))
        task = env.unwrapped._task
        w = task.winds[0]
        want = [obs[0], *task.target[0], w.omega, w.amplitude, np.sin(w.phase), np.cos(w.phase)]
        np.testing.assert_allclose(s["params"][s["episode"] == e], np.repeat(np.float32(want)[None], 3, 0), rtol=1e-6)
    # each sample's state is its episode's at the call ``step`` of a separate flight of the oracle's aim,
    # whose first call observes the theta0 of ``params``
    oracle = constant_aim_oracle("ParachuteGlideGusty-v0", 6, 64100, iterations=2)
    cfg = gym.make("ParachuteGlideGusty-v0").unwrapped.config
    law = AimedLaw(cfg, oracle["aim"], record=True)
    evaluate(law, 6, 64100, env_id="ParachuteGlideGusty-v0")
    rec = np.stack(law.records, axis=1)
    np.testing.assert_array_equal(s["x"], rec[s["episode"] - 64100, s["step"]])
    np.testing.assert_array_equal(rec[s["episode"] - 64100, 0, 0], s["params"][:, 0])


def test_airborne_steps_stop_where_the_episode_ends():
    # heights per policy call: the descent, the landing (h <= 0), then the autoreset's next drop
    assert airborne_steps([5.0, 4.0, 3.0, -0.1, 59.9, 59.5]).tolist() == [0, 1, 2]
    assert airborne_steps([5.0, 4.0, 3.0, 59.9, 59.5]).tolist() == [0, 1, 2]  # reset seen without a ground call
    assert airborne_steps([5.0, 4.0, 3.0]).tolist() == [0, 1, 2]


def test_bad_input_is_named():
    cfg = gym.make("ParachuteGlideGusty-v0").unwrapped.config
    with pytest.raises(ValueError, match="aim must be"):
        AimedLaw(cfg, np.zeros(3))
    with pytest.raises(ValueError, match="one row per aim"):
        AimedLaw(cfg, np.zeros((3, 2)))(np.zeros((2, 14)))
    with pytest.raises(ValueError, match="y shape"):
        fit_aim_regressor(np.zeros((5, 3)), np.zeros((4, 2)))
    with pytest.raises(ValueError, match="batch_size"):
        fit_aim_regressor(np.zeros((5, 3)), np.zeros((5, 2)), batch_size=0)
    with pytest.raises(ValueError, match="unknown env id"):
        constant_aim_oracle("ParachuteGlideWindy-v0", 4, 61000)
    with pytest.raises(ValueError, match="moments"):
        wind_moments(np.zeros((2, 14)), np.zeros(2), 1.0, -1)
    with pytest.raises(ValueError, match="tolerance"):
        aim_samples("ParachuteGlideGusty-v0", 2, 61000, tolerance=-1.0, rng=np.random.default_rng(0))
    zero = lambda seen: np.zeros((len(seen), 2))  # noqa: E731
    with pytest.raises(ValueError, match=r"steps\[1\] = 100000 is not an airborne call of episode 61001"):
        from_here_aims(zero, 20.0, "ParachuteGlideGusty-v0", 2, 61000, per_episode=1, steps=np.array([[0], [100000]]))
    with pytest.raises(ValueError, match="give rng"):
        from_here_aims(zero, 20.0, "ParachuteGlideGusty-v0", 2, 61000)
    from agents.oracle import oracle_dagger

    with pytest.raises(ValueError, match="tolerance must be a number"):
        oracle_dagger(STUDENT, "/tmp/never-written", tolerance="tight", seed=0)
    with pytest.raises(ValueError, match="tolerance must be >= 0"):
        oracle_dagger(STUDENT, "/tmp/never-written", tolerance=float("nan"), seed=0)


def test_the_regressor_fits_a_smooth_map():
    rng = np.random.default_rng(1)
    x = rng.uniform(-1, 1, (4000, 3))
    y = np.stack([np.sin(2 * x[:, 0]) + x[:, 1], x[:, 2] ** 2], axis=1)
    f = fit_aim_regressor(x, y, steps=600, width=64, seed=0)
    assert np.median(np.hypot(*(f(x) - y).T)) < 0.05
    with pytest.raises(ValueError, match="no samples"):
        fit_aim_regressor(np.zeros((0, 3)), np.zeros((0, 2)))


def _script():
    spec = importlib.util.spec_from_file_location("aim_oracle", ROOT / "scripts" / "aim_oracle.py")
    mod = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(mod)
    return mod


@pytest.mark.parametrize("args, message", [
    (["--fit-episodes", "100", "--chunk", "100"], "at least two chunks"),
    (["--fit-episodes", "250", "--chunk", "100"], "a multiple of --chunk"),
    (["--fit-episodes", "200", "--chunk", "100", "--fit-seed", "49801"], "overlaps the evaluation episodes"),
    (["--fit-episodes", "200", "--chunk", "100", "--fit-seed", "50199"], "overlaps the evaluation episodes"),
    (["--fit-episodes", "200", "--chunk", "100", "--fit-seed", "60000", "--fit-chunks", "2"], "no held-out chunk"),
    (["--fit-inputs", "params"], "needs a fit"),
    (["--fit-chunks", "1"], "needs a fit"),
    (["--seed", "-1"], "--seed"),
    (["--env-id", "ParachuteGlideWindy-v0"], "ParachuteGlideWindy-v0"),
    (["--episodes", "0"], "--episodes"),
])
def test_script_refuses_bad_input(capsys, args, message):
    with pytest.raises(SystemExit):
        _script().main(args)
    assert message in capsys.readouterr().err


def test_script_reports_the_oracle_and_a_fit(tmp_path):
    # the fit's episodes right after the evaluation's: adjacent, not overlapping
    out = _script().main(["--episodes", "8", "--seed", "61000", "--fit-seed", "61008", "--iterations", "3",
                          "--fit-episodes", "40", "--chunk", "20",
                          "--fit-steps", "20", "--width", "16", "--json", str(tmp_path / "o.json")])
    assert len(out["oracle"]) == 3 and out["fit"]["samples"] > 0
    assert (tmp_path / "o.json").stat().st_size > 100


def test_script_fits_saved_samples_again(tmp_path, capsys):
    script = _script()
    f = tmp_path / "s.npz"
    args = ["--episodes", "4", "--seed", "61000", "--fit-seed", "61004", "--iterations", "2", "--fit-episodes", "24",
            "--chunk", "12", "--fit-steps", "20", "--width", "16"]
    first = script.main(args + ["--save-samples", str(f)])
    short = ["--episodes", "4", "--seed", "61000", "--iterations", "2", "--fit-steps", "20", "--width", "16"]
    again = script.main(short + ["--load-samples", str(f)])
    # the same samples and the same seeded fit: the same errors and flight, to the bit
    assert again["fit"] == {**first["fit"], "fit_s": again["fit"]["fit_s"]}
    bound = script.main(short + ["--load-samples", str(f), "--fit-inputs", "params"])
    assert bound["fit"]["inputs"] == "params" and "flown" not in bound["fit"]
    assert bound["fit"]["samples"] == first["fit"]["samples"]
    capsys.readouterr()
    for extra, message in ((["--iterations", "3"], "--iterations 3 differs"),
                           (["--iterations", "8"], "--iterations 8 differs"),  # the default, typed out
                           (["--seed", "61010", "--episodes", "20"], "overlap the evaluation episodes"),
                           (["--save-samples", str(tmp_path / "t.npz")], "would write the samples it read")):
        with pytest.raises(SystemExit):
            script.main(["--load-samples", str(f), "--fit-steps", "20", "--width", "16"] + extra)
        assert message in capsys.readouterr().err
    with pytest.raises(SystemExit):
        script.main(["--load-samples", str(tmp_path / "none.npz")])
    assert "no such file" in capsys.readouterr().err



def test_from_here_aims_from_the_first_call_are_the_constant_aim_oracle():
    # an actor that proposes no correction, labelled at the first call: the same fixed point from zero
    zero = lambda seen: np.zeros((len(seen), 2))  # noqa: E731
    lab = from_here_aims(zero, 20.0, "ParachuteGlideGusty-v0", 6, 61500, per_episode=1, iterations=3,
                         steps=np.zeros((6, 1), dtype=int))
    oracle = constant_aim_oracle("ParachuteGlideGusty-v0", 6, 61500, iterations=3)
    np.testing.assert_array_equal(lab["y"], oracle["aim"])
    np.testing.assert_array_equal(lab["miss"], oracle["miss"])
    assert lab["flight"]["median_miss"] == oracle["history"][0]["iterate"]["median_miss"]


def test_from_here_labels_land_from_the_students_own_state():
    from agents.training import base_actor

    actor, scale, _ = base_actor(STUDENT)
    rng = np.random.default_rng(3)
    lab = from_here_aims(actor, scale, "ParachuteGlideGusty-v0", 8, 61600, per_episode=2, iterations=4, rng=rng)
    assert lab["x"].shape == (16, 17) and lab["step"].min() >= 0
    cfg = gym.make("ParachuteGlideGusty-v0").unwrapped.config
    # the state labelled is the one the student reached: its own flight's record at that call
    own = _SwitchedAim(actor, scale)
    evaluate(AimedLaw(cfg, own), 8, 61600, env_id="ParachuteGlideGusty-v0")
    seen = np.stack(own.seen, axis=1)
    np.testing.assert_array_equal(lab["x"], seen[lab["episode"] - 61600, lab["step"]])
    # flown again, the student up to the call and the label after it, each lands where it was recorded
    for slot in range(2):
        rows = slice(8 * slot, 8 * slot + 8)
        ev = evaluate(AimedLaw(cfg, _SwitchedAim(actor, scale, lab["step"][rows], lab["y"][rows])), 8, 61600,
                      env_id="ParachuteGlideGusty-v0")
        np.testing.assert_allclose(np.where(ev.landed, ev.miss, np.inf), lab["miss"][rows])
    # and most land closer than the student did from there on its own
    assert np.median(lab["miss"]) < lab["flight"]["median_miss"]


def test_from_here_flights_replay_the_students_proposals():
    # The fixed-point flights replay the student's recorded proposals up to each switch instead of
    # calling it again: the labels are those of flights that call the student at every step.
    from agents.training import base_actor

    actor, scale, _ = base_actor(STUDENT)
    calls = []

    def counted(seen):
        calls.append(len(seen))
        return actor(seen)

    kw = dict(per_episode=2, iterations=3, steps=np.array([[5, 40], [0, 80], [60, 2], [30, 30]]))
    lab = from_here_aims(counted, scale, "ParachuteGlideGusty-v0", 4, 61700, **kw)
    own_calls = len(calls)
    cfg = gym.make("ParachuteGlideGusty-v0").unwrapped.config
    own = _SwitchedAim(actor, scale)
    evaluate(AimedLaw(cfg, own), 4, 61700, env_id="ParachuteGlideGusty-v0")
    assert own_calls == len(own.proposals)  # the student flew once, in its own flight

    ref = from_here_aims(actor, scale, "ParachuteGlideGusty-v0", 4, 61700, replay=False, **kw)  # asked every call
    for key in ("x", "y", "miss", "step"):
        np.testing.assert_array_equal(lab[key], ref[key])


def test_oracle_dagger_writes_a_student_per_iteration(tmp_path, capsys):
    import json

    from agents.training import load_policy

    spec = importlib.util.spec_from_file_location("oracle_dagger", ROOT / "scripts" / "oracle_dagger.py")
    mod = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(mod)
    out = tmp_path / "s"
    history = mod.main(["--start", str(STUDENT), "--out", str(out), "--episodes", "8", "--iterations", "2",
                        "--per-episode", "1", "--fit-steps", "5", "--seed", "61700"])
    assert [h["iteration"] for h in history] == [0, 1] and history[1]["samples"] >= history[0]["samples"]
    record = json.loads((out / "train_args.json").read_text())
    assert record["teacher"] == "from_here_oracle" and "oracle_dagger.py" in record["command"]
    assert (tmp_path / "s-it0" / "model.zip").is_file() and (tmp_path / "s-it1" / "model.zip").is_file()
    act = load_policy(out, env_id="ParachuteGlideGusty-v0")(np.zeros((3, 14)) + 0.1)
    assert act.shape == (3, 2) and np.isfinite(act).all()
    capsys.readouterr()
    for args, message in ((["--start", str(ROOT / "agents" / "policies" / "ppo")], "wind_features"),
                          (["--start", str(STUDENT), "--episodes", "0"], "--episodes")):
        with pytest.raises(SystemExit):
            mod.main(args + ["--out", str(tmp_path / "t")])
        assert message in capsys.readouterr().err


def test_oracle_dagger_resumes_with_the_same_labels_and_students(tmp_path, monkeypatch):
    import shutil

    from agents.oracle import oracle_dagger
    from agents.training import load_policy

    kw = dict(episodes=6, iterations=2, per_episode=1, fit_steps=5, seed=61800, log=lambda row: None)
    data = tmp_path / "data"
    whole = oracle_dagger(STUDENT, tmp_path / "a", data_dir=data, **kw)
    # interrupted after iteration 0: its labels and student are read back, iteration 1 runs anew
    (data / "iteration1.npz").unlink()
    shutil.rmtree(data / "student1")
    resumed = oracle_dagger(STUDENT, tmp_path / "b", data_dir=data, **kw)
    for a, b in zip(whole, resumed):
        assert {k: v for k, v in a.items() if k != "wall_s"} == {k: v for k, v in b.items() if k != "wall_s"}
    obs = np.random.default_rng(0).uniform(-0.2, 0.2, (5, 14)) + np.r_[np.zeros(11), 30.0, 1.0, 0.0]
    act = [load_policy(tmp_path / d, env_id="ParachuteGlideGusty-v0")(obs) for d in ("a", "b")]
    np.testing.assert_array_equal(act[0], act[1])
    # with every iteration kept nothing is flown again; other settings do not read those files
    import agents.oracle as oracle_mod

    calls = []
    real = oracle_mod.from_here_aims
    monkeypatch.setattr(oracle_mod, "from_here_aims", lambda *a, **k: calls.append(1) or real(*a, **k))
    oracle_dagger(STUDENT, tmp_path / "c", data_dir=data, **kw)
    assert calls == []
    oracle_dagger(STUDENT, tmp_path / "d", data_dir=data, **{**kw, "tolerance": 0.5})
    assert len(calls) == 2


def test_oracle_dagger_refuses_a_start_without_the_identified_wind(tmp_path):
    from agents.oracle import oracle_dagger

    with pytest.raises(ValueError, match="must read the identified wind"):
        oracle_dagger(ROOT / "agents" / "policies" / "ppo", tmp_path / "out", episodes=2, seed=0)
