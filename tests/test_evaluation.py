import numpy as np
import gymnasium as gym
import parachute_env  # noqa: F401  (registers the ids)
import pytest

from agents.evaluation import evaluate, zero_policy
from parachute_env import GlideParams
from parachute_env.dynamics import initial_state
from parachute_env.simulate import descend
from parachute_env.wind import AltitudePeriodicWind


def test_uncontrolled_evaluation_lands_where_descend_says():
    ev = evaluate(zero_policy, n_episodes=12, seed=5)
    s = ev.summary()
    assert s["episodes"] == 12 and s["failure_rate"] == 0.0 and s["control_effort"] == 0.0
    assert np.all(ev.landed)
    # The uncontrolled glide lands R = 60 tan(alpha0) beyond the wind-drift point, and the targets
    # lie within R/2 of it: every miss lies in [R/2, 3R/2].
    R = 60 * GlideParams().glide_ratio
    assert np.all((ev.miss > R / 2 - 1) & (ev.miss < 1.5 * R + 1))
    assert abs(s["reach_radius"] - R) < 1e-12
    # theta0 = 0 with a known target: the landing point is the steady glide's in the default wind.
    ev0 = evaluate(zero_policy, n_episodes=1, seed=0, config={"theta0_range": (0.0, 1e-12)})
    x = descend(initial_state(0.0), None, AltitudePeriodicWind()).x_land[0, [3, 4]]
    np.testing.assert_allclose(ev0.offset[0] + ev0.target[0], x, atol=1e-8)
    assert abs(np.hypot(*ev0.offset[0]) - ev0.miss[0]) < 1e-9


def test_statistics_against_a_closed_form():
    # A policy-independent check of the CEP definition: quantiles of the misses about the target.
    ev = evaluate(zero_policy, n_episodes=30, seed=9)
    s = ev.summary()
    assert s["cep50"] == np.quantile(ev.miss, 0.5) and s["cep90"] == np.quantile(ev.miss, 0.9)
    assert s["median_miss"] == s["cep50"] and s["cep50_fraction_of_reach"] == s["cep50"] / s["reach_radius"]


def test_offset_statistics_of_the_uncontrolled_glide():
    # Targets are uniform in a disc of radius R/2 about the drift point and the uncontrolled glide
    # lands R along +x1 beyond it, so the landing offset has mean (R, 0) and, per axis, the disc's
    # standard deviation R/4 (uniform disc of radius a: a/2), up to the small theta0 scatter.
    n = 400
    s = evaluate(zero_policy, n_episodes=n, seed=11).summary()
    R = s["reach_radius"]
    se = R / 4 / np.sqrt(n)
    assert abs(s["offset_mean"][0] - R) < 4 * se + 0.2 and abs(s["offset_mean"][1]) < 4 * se + 0.2
    np.testing.assert_allclose(s["offset_std"], [R / 4, R / 4], rtol=0.12)


def test_by_wind_bins_cover_the_drawn_winds():
    import pytest

    cfg = {"wind_omega_range": (0.1, 0.3)}
    ev = evaluate(zero_policy, n_episodes=40, seed=2, config=cfg)
    omegas = np.array([w.omega for w in ev.winds])
    assert np.all((omegas >= 0.1) & (omegas < 0.3)) and np.unique(omegas).size == 40  # one draw per episode
    rows = ev.by_wind("omega", [0.0, 0.1, 0.2, 0.3, 1.0])
    assert [r["episodes"] for r in rows][0] == 0 and rows[-1]["episodes"] == 0
    assert sum(r["episodes"] for r in rows) == 40
    low = omegas < 0.2
    assert rows[1]["median_miss"] == np.median(ev.miss[low]) and rows[1]["failure_rate"] == 0.0
    with pytest.raises(ValueError, match="no field 'omega'"):
        evaluate(zero_policy, n_episodes=2, seed=0, config={"wind": None}).by_wind("omega", [0, 1])


def test_cep_of_circular_gaussian_landings():
    # Landings with independent N(0, s^2) offsets per axis: the miss is Rayleigh, with
    # CEP50 = s sqrt(2 ln 2) and CEP90 = s sqrt(2 ln 10). 20000 draws: quantile errors ~0.01 s.
    from agents.evaluation import Evaluation

    s, n = 0.3, 20_000
    off = np.random.default_rng(3).normal(0.0, s, (n, 2))
    ev = Evaluation(miss=np.hypot(*off.T), offset=off, reason=np.full(n, "landed", dtype=object),
                    effort=np.zeros(n), reach=28.0, target=np.zeros((n, 2)))
    out = ev.summary()
    assert abs(out["cep50"] - s * np.sqrt(2 * np.log(2))) < 0.01
    assert abs(out["cep90"] - s * np.sqrt(2 * np.log(10))) < 0.015
    np.testing.assert_allclose(out["offset_std"], [s, s], rtol=0.03)
    assert np.all(np.abs(out["offset_mean"]) < 4 * s / np.sqrt(n))


def test_gusty_evaluation_flies_the_episodes_a_single_env_draws():
    # evaluate() reads each sub-env's first episode only and draws the later ones without the
    # reachable-target probe: the episodes it reports are those a single env draws with seed + i.
    import gymnasium as gym

    from parachute_env.guidance import GuidanceController

    env_id, n, seed = "ParachuteGlideGusty-v0", 6, 61800
    cfg = gym.make(env_id).unwrapped.config
    from parachute_env.envs.task import GlideTask

    probes = []
    original = GlideTask._reachable_targets

    def counted(self, idx):
        probes.append(len(idx))
        return original(self, idx)

    GlideTask._reachable_targets = counted
    try:
        ev = evaluate(GuidanceController(cfg), n, seed, env_id=env_id)
    finally:
        GlideTask._reachable_targets = original
    assert probes == [n]  # the first reset's, and no autoreset's
    for i in range(n):
        env = gym.make(env_id)
        obs, _ = env.reset(seed=seed + i)
        law = GuidanceController(cfg)
        np.testing.assert_array_equal(env.unwrapped._task.target[0], ev.target[i])
        done = False
        while not done:
            obs, _, term, trunc, info = env.step(law(obs[None])[0])
            done = term or trunc
        assert info["termination_reason"] == ev.reason[i] and info["miss_distance"] == ev.miss[i]


def test_starts_without_the_probe_are_the_draws_of_a_task_without_it():
    import gymnasium as gym

    kw = dict(num_envs=5, vectorization_mode="vector_entry_point")
    probed = gym.make_vec("ParachuteGlideGusty-v0", **kw)
    probed.reset(seed=61900)
    moved = probed.unwrapped._task.target.copy()
    probed.unwrapped._task.probe_targets = False
    probed.reset(seed=61900)
    drawn = gym.make_vec("ParachuteGlideGusty-v0", config={"target_reachable": False}, **kw)
    drawn.reset(seed=61900)
    np.testing.assert_array_equal(probed.unwrapped._task.target, drawn.unwrapped._task.target)
    assert np.all(np.hypot(*(moved - drawn.unwrapped._task.target).T) > 1e-6)  # the probe moves every target


def test_evaluate_takes_controller_and_n_episodes_and_the_old_names_with_a_warning():
    new = evaluate(controller=zero_policy, n_episodes=3, seed=4)
    with pytest.deprecated_call(match=r"evaluate\(policy=\.\.\.\) is deprecated: use controller"):
        old = evaluate(policy=zero_policy, n_episodes=3, seed=4)
    np.testing.assert_array_equal(new.miss, old.miss)
    with pytest.deprecated_call(match=r"evaluate\(episodes=\.\.\.\) is deprecated: use n_episodes"):
        old = evaluate(zero_policy, episodes=3, seed=4)
    np.testing.assert_array_equal(new.miss, old.miss)
    with pytest.raises(TypeError, match="give n_episodes= only"):
        evaluate(zero_policy, episodes=3, n_episodes=3)


def test_oracles_say_so_in_every_result():
    """A controller that reads the simulator's truth is an oracle: the planner, the oracle
    predictor-corrector and the Gusty policy (which carries one) say so, and so does every
    evaluation of them; the guidance baseline, the deployable predictor-corrector and a plain
    policy read only observations (and a nominal model)."""
    from agents.evaluation import evaluate, is_privileged
    from agents.guidance import GuidanceController
    from agents.planner import OraclePlanner as Planner
    from agents.policy_folder import SHIPPED_POLICIES
    from agents.predictor import OraclePredictorCorrector, PredictorCorrector
    from agents.training import load_policy

    assert Planner.privileged and OraclePredictorCorrector.privileged and not PredictorCorrector.privileged
    assert is_privileged(load_policy(SHIPPED_POLICIES["ParachuteGlideGusty-v0"], env_id="ParachuteGlideGusty-v0"))
    assert not is_privileged(load_policy(SHIPPED_POLICIES["ParachuteGlide-v0"]))
    cfg = gym.make("ParachuteGlide-v0").unwrapped.config
    assert not is_privileged(GuidanceController(cfg))
    assert evaluate(OraclePredictorCorrector(), 2, seed=61000).to_dict()["privileged"] is True
    assert evaluate(PredictorCorrector(), 2, seed=61000).to_dict()["privileged"] is False
    assert evaluate(GuidanceController(cfg), 2, seed=61000).to_dict()["privileged"] is False


def test_the_scorer_reads_the_public_view_of_the_vector_env():
    envs = gym.make_vec("ParachuteGlide-v0", num_envs=3, vectorization_mode="vector_entry_point")
    envs.reset(seed=61000)
    base = envs.unwrapped
    targets = base.targets
    targets[:] = 0.0  # a copy: the scorer cannot move a target
    assert np.all(base.targets != 0.0) and len(base.winds) == 3
    base.probe_targets = False
    assert base.probe_targets is False


def test_the_planners_old_name_is_the_oracle_with_a_deprecation_warning():
    import agents.planner as planner

    with pytest.warns(DeprecationWarning, match="OraclePlanner"):
        old = planner.Planner
    assert old is planner.OraclePlanner
    with pytest.raises(AttributeError, match="no attribute 'Planer'"):
        planner.Planer  # noqa: B018
    with pytest.warns(DeprecationWarning, match="OraclePlanner"):
        exec("from agents.planner import *", {})
