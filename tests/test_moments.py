"""stochastic.theta_moments: the adaptive Gauss-Kronrod quadrature and the scrambled Sobol method,
each against references computed here, independently of it (dense composite rules through
cross_levels, Gauss-Jacobi rules of high order, Monte Carlo)."""

import importlib.util
import math
import pathlib

import numpy as np
import pytest

from parachute_env.dynamics import THETA, initial_state
from parachute_env.simulate import cross_levels
from stochastic import BetaLaw, theta_moments
from stochastic import moments as moments_module

LARGE = (0.0, math.radians(60.0))
LARGE_LEVELS = [10.0, 20.0, 40.0, 60.0]
SMALL = (0.0, math.radians(10.0))
SMALL_LEVELS = [2.0, 10.0, 20.0, 40.0, 60.0]
DEG = math.pi / 180.0


def _theta(x, levels):
    return cross_levels(initial_state(np.asarray(x, float)), levels, None, None, fields=(THETA,)).x[..., 0]


def _moments(w, th):
    w = w / w.sum()
    mean = w @ th
    return mean, np.sqrt(w @ (th - mean) ** 2)


def _load_script(name):
    path = pathlib.Path(__file__).resolve().parents[1] / "scripts" / f"{name}.py"
    spec = importlib.util.spec_from_file_location(name, path)
    mod = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(mod)
    return mod


@pytest.fixture(scope="module")
def large_reference():
    """A composite Gauss-Legendre rule refined around the map's near-jumps (scripts/bench_moments.py,
    no code of theta_moments), 19,680 trajectories; it agrees with 2e5 Monte Carlo draws there."""
    mean, std, _ = _load_script("bench_moments").dense_reference(BetaLaw(2, 2, *LARGE), LARGE_LEVELS)
    return mean, std


def _deviation(r, ref):
    return max(np.abs(r.mean - ref[0]).max(), np.abs(r.std - ref[1]).max())


def test_kronrod_pair_is_exact_for_polynomials_of_degree_22_and_13():
    x, wk, wg = moments_module.GK_NODES, moments_module.GK_WEIGHTS, moments_module.G_WEIGHTS
    np.testing.assert_allclose(x[wg > 0], np.polynomial.legendre.leggauss(7)[0], atol=1e-15)
    for d in range(24):
        exact = (1 + (-1) ** d) / (d + 1)
        if d <= 22:
            assert abs(wk @ x**d - exact) < 1e-15, d
        if d <= 13:
            assert abs(wg @ x**d - exact) < 1e-15, d
    assert abs(wg @ x**14 - 2 / 15) > 1e-5  # the Gauss rule's degree is 13, not more


@pytest.mark.slow
def test_default_quadrature_resolves_the_large_perturbation_cheaply(large_reference):
    """theta0 in [0, 60 deg]: the map has near-jumps of ~20 deg over ~1e-5 deg. The old doubling
    scheme ran 33,208 trajectories to reach ~5e-3 deg; the default here must reach 1e-3 deg of the
    dense reference with at most 8,000, and its error estimate must cover its actual error."""
    r = theta_moments(LARGE_LEVELS, LARGE, 2, 2)
    dev = _deviation(r, large_reference)
    assert r.converged and r.rule == "adaptive-gauss-kronrod" and r.method == "quadrature"
    assert r.n_trajectories <= 8000 and r.n_nodes <= r.n_trajectories
    assert dev < 1e-3 * DEG
    assert dev <= r.error <= 1e-5  # tol's default
    np.testing.assert_array_equal(r.failed_fraction, 0.0)
    # A tighter tol goes on refining and gets closer, still under its own estimate.
    tight = theta_moments(LARGE_LEVELS, LARGE, 2, 2, tol=1e-6)
    assert _deviation(tight, large_reference) <= tight.error <= 1e-6
    assert tight.n_trajectories > r.n_trajectories


def test_adaptive_quadrature_runs_every_node_once_in_few_batches(monkeypatch):
    calls = []
    real = moments_module.cross_levels

    def recording(x0, *args, **kw):
        calls.append(np.array(x0[:, THETA]))
        return real(x0, *args, **kw)

    monkeypatch.setattr(moments_module, "cross_levels", recording)
    r = theta_moments(LARGE_LEVELS, LARGE, 2, 2, tol=1e-4)
    theta0 = np.concatenate(calls)
    assert theta0.size == r.n_trajectories == np.unique(theta0).size  # every trajectory counted, none twice
    assert len(calls) <= 20 and r.n_trajectories > 50 * len(calls)  # batched: rounds, not nodes
    assert r.converged and r.error <= 1e-4


def test_small_perturbation_is_one_kronrod_panel_at_machine_accuracy():
    law = BetaLaw(2, 2, *SMALL)
    # Independent reference: 50 Gauss-Legendre panels of 8 nodes with the beta density as a factor.
    u, wu = np.polynomial.legendre.leggauss(8)
    edges = np.linspace(*SMALL, 51)
    x = 0.5 * (edges[1:] + edges[:-1])[:, None] + 0.5 * np.diff(edges)[:, None] * u
    ref = _moments((0.5 * np.diff(edges)[:, None] * wu * law.pdf(x)).ravel(), _theta(x.ravel(), SMALL_LEVELS))
    r = theta_moments(SMALL_LEVELS, SMALL, 2, 2)
    assert r.converged and r.rule == "adaptive-gauss-kronrod"
    assert r.n_trajectories == r.n_nodes == 15
    assert _deviation(r, ref) < 1e-10 * DEG
    assert _deviation(r, ref) <= r.error <= 1e-5


def test_non_integer_exponents_take_the_gauss_jacobi_fast_path():
    # P0 ~ s^0.5 (1 - s)^1.5 is not smooth at the ends: Gauss-Jacobi carries it as the rule's weight.
    law = BetaLaw(0.5, 1.5, *SMALL)
    x, w = law.gauss_jacobi(64)
    ref = _moments(w, _theta(x, SMALL_LEVELS))
    r = theta_moments(SMALL_LEVELS, SMALL, 0.5, 1.5)
    assert r.converged and r.rule == "gauss-jacobi" and r.n_nodes == 16 and r.n_trajectories == 8 + 16
    assert _deviation(r, ref) < 1e-10 * DEG and _deviation(r, ref) <= r.error
    # Without it the adaptive rule still converges, but needs far more trajectories at the ends.
    slow = theta_moments(SMALL_LEVELS, SMALL, 0.5, 1.5, max_nodes=0, tol=1e-6)
    assert slow.rule == "adaptive-gauss-kronrod" and slow.n_trajectories > 5 * r.n_trajectories
    assert _deviation(slow, ref) <= slow.error <= 1e-6


@pytest.mark.slow
def test_sobol_matches_the_reference_within_its_error_and_beats_monte_carlo():
    law = BetaLaw(2, 2, *SMALL)
    x, w = law.gauss_jacobi(32)
    ref = _moments(w, _theta(x, SMALL_LEVELS))
    s = theta_moments(SMALL_LEVELS, SMALL, 2, 2, method="sobol", n_samples=4096, seed=3)
    assert s.rule == "scrambled-sobol" and s.n_trajectories == s.n_samples == 4096
    assert _deviation(s, ref) <= s.error
    assert np.all((s.mean_ci[:, 0] <= s.mean) & (s.mean <= s.mean_ci[:, 1]))
    mc = theta_moments(SMALL_LEVELS, SMALL, 2, 2, method="monte_carlo", n_samples=4096, seed=3)
    assert s.error < 0.05 * mc.error  # randomised QMC on a smooth map: far below n^-1/2
    # Seeding: an int, a SeedSequence and a Generator; equal seeds give equal draws.
    again = theta_moments(SMALL_LEVELS, SMALL, 2, 2, method="sobol", n_samples=4096,
                          seed=np.random.SeedSequence(3))
    np.testing.assert_array_equal(again.mean, s.mean)
    other = theta_moments(SMALL_LEVELS, SMALL, 2, 2, method="sobol", n_samples=4096,
                          seed=np.random.default_rng(4))
    assert np.all(other.mean != s.mean) and _deviation(other, ref) <= 3 * other.error


@pytest.mark.slow
def test_sobol_error_covers_the_large_perturbation(large_reference):
    s = theta_moments(LARGE_LEVELS, LARGE, 2, 2, method="sobol", n_samples=8192, seed=0)
    assert _deviation(s, large_reference) <= s.error < 0.05 * DEG


@pytest.mark.parametrize("kwargs,match", [
    ({"tol": 0.0}, "tol must be > 0"),
    ({"tol": np.nan}, "tol must be finite"),
    ({"max_points": 10}, "max_points must be an integer >= 15"),
    ({"max_nodes": -1}, "max_nodes must be an integer >= 0"),
    ({"max_nodes": 8.5}, "max_nodes must be an integer"),
    ({"method": "sobol", "n_samples": 1000}, "n_samples must be a power of 2 .* next one up is 1024"),
    ({"method": "sobol", "n_samples": 8}, "n_samples must be an integer >= 16"),
    ({"method": "sobol", "replicates": 3}, "replicates must be a power of 2"),
    ({"method": "sobol", "replicates": 1}, "replicates must be an integer >= 2"),
    ({"method": "sobol", "seed": -1}, "seed must be an integer >= 0"),
    ({"method": "monte_carlo", "seed": 1.5}, "seed must be an integer >= 0"),
    ({"method": "monte_carlo", "n_samples": 1}, "n_samples must be an integer >= 2"),
    ({"method": "qmc"}, "method must be one of"),
])
def test_bad_moment_arguments_are_named(kwargs, match):
    with pytest.raises(ValueError, match=match):
        theta_moments([10.0], SMALL, 2, 2, **kwargs)
