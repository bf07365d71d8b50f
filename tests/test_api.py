"""The public surface: every name a package's ``__all__`` lists resolves; every result object is a
frozen dataclass whose ``to_dict()`` goes through ``json.dumps`` and back; the one randomness
convention (``seed``: an int, a SeedSequence or a Generator) and the deprecated old keywords."""

from __future__ import annotations

import dataclasses
import importlib
import json
import warnings

import numpy as np
import pytest

from parachute_env.dynamics import initial_state
from parachute_env.simulate import AdvanceResult, IntegrateResult, advance, cross_levels, descend, integrate

PACKAGES = [
    "parachute_env", "parachute_env.simulate", "parachute_env.results", "parachute_env.validate",
    "stochastic", "stochastic.landing", "stochastic.steered",
    "stochastic.sphere", "stochastic.sphere.model", "stochastic.sphere.statistics", "stochastic.sphere.figures",
    "stochastic.group", "stochastic.group.model", "stochastic.group.statistics", "stochastic.group.figures",
    "stochastic.footprint", "stochastic.footprint.inputs", "stochastic.footprint.ensemble",
    "stochastic.footprint.figures", "parachute_env.envs.config", "agents", "agents.guidance", "agents.wind_id",
    "agents.rollouts", "agents.planner", "agents.predictor", "agents.wrappers", "agents.policy_folder",
    "agents.training", "agents.evaluation", "agents.steering",
]


@pytest.mark.parametrize("name", PACKAGES)
def test_every_name_in_all_resolves(name):
    module = importlib.import_module(name)
    assert module.__all__, f"{name}.__all__ is empty"
    assert len(set(module.__all__)) == len(module.__all__), f"{name}.__all__ repeats a name"
    with warnings.catch_warnings():  # a deprecated name resolves too (with its warning, tested where it is)
        warnings.simplefilter("ignore", DeprecationWarning)
        missing = [n for n in module.__all__ if getattr(module, n, None) is None]
    assert missing == []


def test_stochastic_lists_what_the_issue_named():
    import stochastic

    for name in ("sphere", "landing", "LandingStatistics", "landing_statistics", "local_cluster", "group_drop",
                 "landing_footprint", "FootprintSummary"):
        assert name in stochastic.__all__
    assert stochastic.FootprintSummary is stochastic.LandingStatistics  # one statistics object


def test_old_import_paths_still_work():
    from stochastic.footprint import FootprintInputs, FootprintSummary, landing_footprint, plot_footprint  # noqa: F401
    from stochastic.group import LandingStatistics, group_drop, landing_statistics, plot_fig8a  # noqa: F401
    from stochastic.sphere import FIG2A_LAW, analyse_fig2, density, drag_change, fold_points  # noqa: F401

    import stochastic.footprint.ensemble as ensemble
    assert FootprintInputs.__module__ == "stochastic.footprint.inputs"
    assert ensemble._run_chunk.__module__ == "stochastic.footprint.ensemble"  # pickled by reference on Dask


def _round_trip(result):
    assert dataclasses.is_dataclass(result)
    with pytest.raises(dataclasses.FrozenInstanceError):
        setattr(result, dataclasses.fields(result)[0].name, None)
    d = result.to_dict()
    assert isinstance(d, dict) and d
    text = json.dumps(d)
    assert json.dumps(json.loads(text)) == text
    return d


def _results():
    from stochastic import footprint, group, landing, sphere
    from stochastic.density import theta_density
    from stochastic.moments import theta_moments

    x0 = initial_state(np.array([0.05, 0.1]))
    yield "integrate", integrate(x0, 1.0, dt=0.1)
    yield "advance", advance(x0, 0.0, n_steps=3)
    yield "descend", descend(x0)
    yield "cross_levels", cross_levels(x0, [5.0, 10.0])
    rng = np.random.default_rng(0)
    yield "landing_statistics", landing.landing_statistics(rng.normal(size=50), rng.normal(size=50))
    fp = footprint.landing_footprint(40, seed=0, chunk_size=20)
    yield "footprint", fp
    yield "footprint.summary", fp.summary
    yield "footprint.miss", fp.miss
    yield "closed_form", sphere.closed_form([0.1, 0.2], 1.0)
    yield "sphere.density", sphere.density([0.0, 1.0], n_points=11)
    yield "fold_points", sphere.fold_points([0.5, 1.0], n_grid=11)
    yield "drag_change_moments", sphere.drag_change_moments([0.5, 1.0], n_samples=100, seed=0, tol=1e-6)
    yield "ground_density_mc", group.ground_density_mc(30, seed=0)
    yield "initial_density", group.initial_density(n_y=5, n_z=5)
    yield "theta_density", theta_density([10.0], (0.0, 0.1), 2, 2, n_theta0=21, n_bins=8)
    yield "theta_moments", theta_moments([10.0], (0.0, 0.1), 2, 2)


def test_results_are_frozen_and_to_dict_round_trips_through_json():
    for name, result in _results():
        try:
            _round_trip(result)
        except AssertionError as exc:  # pragma: no cover (the message says which)
            raise AssertionError(f"{name}: {exc}") from exc


def test_landing_statistics_row_and_its_old_name():
    from stochastic.landing import landing_statistics

    rng = np.random.default_rng(1)
    st = landing_statistics(rng.normal(size=200), rng.normal(size=200), n_failed=3)
    row = st.to_dict()
    assert row == st.as_dict() and row["n_landed"] == st.n == 200 and row["n_failed"] == 3
    assert row["mean_x"] == st.mean[0] and row["cov_xy"] == st.cov[0, 1]
    assert row["ellipse2_semi_major"] == st.ellipses[1].semi_major and row["source"] == "samples"


def test_integrate_and_advance_return_named_results_that_unpack_as_before():
    x0 = initial_state(np.array([0.05, 0.1]))
    rec = integrate(x0, 1.0, dt=0.1, record_every=2)
    assert isinstance(rec, IntegrateResult)
    t, x = rec
    assert t is rec.times and x is rec.states and x.shape == (6, 2, 11) and not rec.diverged.any()
    step = advance(x0, 0.0, n_steps=4)
    assert isinstance(step, AdvanceResult)
    xs, ts, status, mat = step
    assert xs is step.states and ts is step.times and status is step.status and mat is step.max_abs_theta
    np.testing.assert_allclose(step.times, 0.2)
    with pytest.raises(TypeError):
        integrate(x0, 1.0, None, None, 0.1)  # dt is keyword-only
    with pytest.raises(TypeError):
        descend(x0, None, None, 60.0)  # so is z_ground


@pytest.mark.parametrize("kind", ["int", "seed_sequence", "generator"])
def test_seed_takes_an_int_a_seed_sequence_or_a_generator(kind):
    from stochastic import group, sphere

    def seed():
        return {"int": 7, "seed_sequence": np.random.SeedSequence(7), "generator": np.random.default_rng(7)}[kind]

    ref = sphere.monte_carlo_speeds([0.5], sphere.FIG2A_LAW, 100, seed=np.random.default_rng(7))
    np.testing.assert_array_equal(sphere.monte_carlo_speeds([0.5], sphere.FIG2A_LAW, 100, seed=seed()), ref)
    y_ref, z_ref = group.GroupDrop().sample(20, np.random.default_rng(7))
    y, z = group.GroupDrop().sample(20, seed=seed())
    np.testing.assert_array_equal(y, y_ref)
    np.testing.assert_array_equal(z, z_ref)


def test_footprint_seed_may_be_a_generator():
    from stochastic.footprint import landing_footprint

    a = landing_footprint(20, seed=np.random.default_rng(3), chunk_size=10)
    b = landing_footprint(20, seed=np.random.default_rng(3), chunk_size=10)
    np.testing.assert_array_equal(a.x, b.x)
    with pytest.raises(ValueError, match="seed must be an integer >= 0, a numpy.random.SeedSequence or a numpy"):
        landing_footprint(20, seed=1.5)


def test_old_keywords_warn_and_give_the_same_numbers():
    from stochastic import group, sphere
    from stochastic.moments import theta_moments

    new = group.ground_density_mc(40, seed=np.random.default_rng(5))
    with pytest.warns(DeprecationWarning) as caught:
        old = group.ground_density_mc(n=40, rng=np.random.default_rng(5))
    assert sorted(str(w.message) for w in caught) == [
        "ground_density_mc(n=...) is deprecated: use n_samples=...",
        "ground_density_mc(rng=...) is deprecated: use seed=..."]
    np.testing.assert_array_equal(old.x_land, new.x_land)
    with pytest.warns(DeprecationWarning, match=r"monte_carlo_speeds\(n=...\)"):
        v = sphere.monte_carlo_speeds([0.5], sphere.FIG2A_LAW, n=10, seed=1)
    np.testing.assert_array_equal(v, sphere.monte_carlo_speeds([0.5], sphere.FIG2A_LAW, 10, seed=1))
    with pytest.warns(DeprecationWarning, match="use times="):
        dc = sphere.drag_change([0.5], t_eval=[1.0])
    assert dc.xi_dot[0, 0] == sphere.drag_change([0.5], [1.0]).xi_dot[0, 0]
    with pytest.warns(DeprecationWarning, match="use levels="):
        m = theta_moments(z_levels=[10.0], theta0_range=(0.0, 0.1), a=2, b=2)
    assert m.mean[0] == theta_moments([10.0], (0.0, 0.1), 2, 2).mean[0]
    with pytest.raises(TypeError, match="got both rng= .deprecated. and seed="):
        group.ground_density_mc(10, rng=0, seed=0)
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        group.ground_density_mc(10, seed=0)  # the new names warn about nothing
