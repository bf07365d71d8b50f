"""The parachute's probability results: each method against Monte Carlo, closed forms, bad input."""

import json
import math

import numpy as np
import pytest
from scipy import stats

from parachute_env import GlideParams
from parachute_env.dynamics import THETA, initial_state
from parachute_env.simulate import cross_levels
from parachute_env.stability import full_eigenvalues
from parachute_env.wind import AltitudePeriodicWind
from stochastic import (BetaLaw, liouville_map, tangent_map, theta_density, theta_moments, total_variation,
                        wind_sweep)

SMALL = (0.0, math.radians(10.0))
LEVELS = np.array([2.0, 10.0, 20.0, 40.0, 60.0])


@pytest.fixture(scope="module")
def calm_mc():
    """Monte Carlo histograms of theta at the levels from stratified draws of theta0: draw i is the
    beta law's quantile at (i + U_i) / n, U_i uniform, so every draw follows the law and each
    1/n-quantile of it holds one draw (the histograms' noise is far below that of n independent
    draws: 2e4 of these sit ~5e-4 in TV from the exact method, 3e5 independent ones ~4e-3)."""
    n = 20_000
    u = (np.arange(n) + np.random.default_rng(1).random(n)) / n
    th0 = BetaLaw(2, 2, *SMALL).dist.ppf(u)
    cr = cross_levels(initial_state(th0), LEVELS, None, None, fields=(THETA,))
    assert cr.n_failed == 0
    return theta_density(LEVELS, SMALL, 2, 2, method="monte_carlo", rollouts=(th0, cr.x[..., 0]), n_bins=40)


@pytest.mark.slow
def test_exact_density_matches_monte_carlo(calm_mc):
    exact = theta_density(LEVELS, SMALL, 2, 2, method="exact", edges=calm_mc.edges)
    # The paper's Liouville density is > 0.1 away in TV on these bins (the next test).
    for k in range(LEVELS.size):
        assert total_variation(exact.mass[k], calm_mc.mass[k]) < 0.01, LEVELS[k]
        assert exact.mass[k].sum() == pytest.approx(1.0, abs=1e-4)  # bins span the Monte Carlo range
    assert exact.folded.any() and not exact.folded.all()  # turning points of the damped oscillation


@pytest.mark.slow
def test_papers_liouville_method_is_not_the_density_of_theta(calm_mc):
    li = theta_density(LEVELS, SMALL, 2, 2, method="liouville", edges=calm_mc.edges, n_theta0=201)
    tv = [total_variation(li.mass[k], calm_mc.mass[k]) for k in range(LEVELS.size)]
    assert max(tv) > 0.1  # the full-state J is not 1 / |d theta / d theta0|


def test_liouville_jacobian_of_the_steady_glide_is_the_trace_exponential():
    # At the trim state div F = trace A = sum of the eigenvalues, so J(t) = exp(-t sum lambda),
    # reached at z1 after t = (z1 - e) / cos(alpha0).
    p = GlideParams()
    lm = liouville_map([0.0], LEVELS[:3], p)
    t = (LEVELS[:3] - p.e) / math.cos(p.alpha0)
    # (RK4's own error on exp(1.1 t) at dt = 0.05: ~1e-6 relative by z1 = 20.)
    np.testing.assert_allclose(lm.jac[0], np.exp(-t * full_eigenvalues(p).real.sum()), rtol=1e-5)


@pytest.mark.slow
def test_tangent_equation_matches_finite_differences():
    th0 = np.deg2rad([1.0, 5.0, 9.0])
    wind = AltitudePeriodicWind(omega=0.4817)
    tm = tangent_map(th0, LEVELS, None, wind)
    h = 1e-6
    fd = (tangent_map(th0 + h, LEVELS, None, wind).theta - tangent_map(th0 - h, LEVELS, None, wind).theta) / (2 * h)
    np.testing.assert_allclose(tm.jac, fd, rtol=1e-5, atol=1e-7)  # the central difference's own error
    assert np.all(np.abs(tm.jac) > 1e-3)


def test_density_from_recorded_rollouts():
    # Rollouts recorded by another integrator path (the compiled level-crossing kernel) feed the
    # exact estimator; it must match the analyser's own tangent-based result.
    th0 = np.linspace(*SMALL, 801)
    cr = cross_levels(initial_state(th0), LEVELS, None, None, fields=(THETA,))
    own = theta_density(LEVELS, SMALL, 1, 3, method="exact")
    fed = theta_density(LEVELS, SMALL, 1, 3, method="exact", rollouts=(th0, cr.x[..., 0]), edges=own.edges)
    for k in range(LEVELS.size):
        assert total_variation(own.mass[k], fed.mass[k]) < 2e-3


@pytest.mark.slow
def test_importance_weighted_rollouts_match_direct_sampling():
    rng = np.random.default_rng(3)
    th0 = rng.uniform(*SMALL, 200_000)
    cr = cross_levels(initial_state(th0), LEVELS[:2], None, None, fields=(THETA,))
    pdf = lambda x: np.full_like(x, 1 / SMALL[1])  # noqa: E731
    weighted = theta_density(LEVELS[:2], SMALL, 2, 2, method="monte_carlo", rollouts=(th0, cr.x[..., 0]),
                             rollout_pdf=pdf, n_bins=30)
    direct = theta_density(LEVELS[:2], SMALL, 2, 2, method="monte_carlo", n_samples=200_000, seed=4,
                           edges=weighted.edges)
    for k in range(2):
        assert total_variation(weighted.mass[k], direct.mass[k]) < 0.015


@pytest.mark.slow
@pytest.mark.parametrize("params,rng_deg", [(GlideParams(), 10.0), (GlideParams(), 60.0),
                                            (GlideParams.unstable(), 10.0)])
def test_quadrature_moments_inside_the_monte_carlo_interval(params, rng_deg):
    levels = np.array([5.0, 20.0, 40.0, 60.0])
    r = (0.0, math.radians(rng_deg))
    q = theta_moments(levels, r, 2, 2, params)
    m = theta_moments(levels, r, 2, 2, params, method="monte_carlo", n_samples=40_000, seed=2)
    # 8 checks at once: Bonferroni, each at 1 - 0.01 / 8 (the reported intervals stay at 95 %).
    z = stats.norm.ppf(1 - 0.01 / 16)
    half_m = (m.mean_ci[:, 1] - m.mean_ci[:, 0]) / 2 / 1.959964 * z
    half_s = (m.std_ci[:, 1] - m.std_ci[:, 0]) / 2 / 1.959964 * z
    assert np.all(np.abs(q.mean - m.mean) < half_m + q.error)
    assert np.all(np.abs(q.std - m.std) < half_s + q.error)
    assert q.n_failed.sum() == 0 and m.n_failed.sum() == 0


def test_small_perturbation_quadrature_converges_fast():
    q = theta_moments(LEVELS, SMALL, 2, 2)
    assert q.converged and q.rule == "adaptive-gauss-kronrod" and q.n_trajectories == q.n_nodes == 15


def test_failed_trajectories_are_counted_not_averaged():
    # The unstable parachute's growing oscillation against a 30 deg attitude envelope: the larger
    # theta0 leave it before z1 = 50, the smallest do not.
    r, lim, p, lv = SMALL, math.radians(30.0), GlideParams.unstable(), [10.0, 50.0]
    q = theta_moments(lv, r, 2, 2, p, theta_limit=lim)
    m = theta_moments(lv, r, 2, 2, p, method="monte_carlo", n_samples=5000, theta_limit=lim)
    assert np.all(np.isfinite(q.mean)) and np.all(np.isfinite(m.mean)) and np.all(np.isfinite(m.std))
    assert 0 < m.n_failed.max() < 5000 and q.n_failed.max() > 0 and q.converged
    # The probability of leaving the envelope before each level: the quadrature's against the
    # Monte Carlo fraction (binomial, 4 sigma), and the survivors' moments inside the 99.9 % intervals.
    frac = m.n_failed / 5000
    np.testing.assert_array_equal(m.failed_fraction, frac)
    assert q.failed_fraction[0] == 0.0 and 0.05 < q.failed_fraction[1] < 0.95
    assert np.all(np.abs(q.failed_fraction - frac) <= 4 * np.sqrt(np.maximum(frac * (1 - frac), 1e-4) / 5000))
    z = stats.norm.ppf(0.9995) / stats.norm.ppf(0.975)
    for est, ci in ((q.mean, m.mean_ci), (q.std, m.std_ci)):
        mid, half = ci.mean(axis=1), (ci[:, 1] - ci[:, 0]) / 2
        assert np.all(np.abs(est - mid) <= z * half + q.error)
    # The survivors' moments: recompute by hand from the Monte Carlo draws that stayed inside.
    law = BetaLaw(2, 2, *r)
    th0 = law.sample(5000, np.random.default_rng(0))
    th = cross_levels(initial_state(th0, p), lv, p, None, fields=(THETA,), theta_limit=lim).x[..., 0]
    np.testing.assert_allclose(m.mean, np.nanmean(th, axis=0), rtol=1e-12)
    np.testing.assert_array_equal(m.n_failed, np.isnan(th).sum(axis=0))


def test_wind_sweep_resonance_sits_at_the_forcing_frequency():
    sweep = wind_sweep(np.linspace(0.3, 0.8, 11), SMALL)
    np.testing.assert_allclose(sweep.characteristic, [0.1942, 0.4817], atol=5e-5)
    # The steady glide's rate cos(alpha0), perturbed by a few per cent near resonance.
    assert np.all(np.abs(sweep.descent_rate - math.cos(GlideParams().alpha0)) < 0.06)
    peak = sweep.omega[np.argmax(sweep.response_mean)]
    # Resonance when Omega_z * dz1/dt ~ 0.4817, i.e. Omega_z ~ 0.53, not at Omega_z = 0.4817.
    assert 0.45 <= peak <= 0.6


def test_beta_law():
    law = BetaLaw(1, 3, 0.0, 2.0)
    x, w = law.gauss_jacobi(6)
    np.testing.assert_allclose(w @ x, law.mean, rtol=1e-13)
    np.testing.assert_allclose(w @ (x - law.mean) ** 2, law.std**2, rtol=1e-12)
    s = law.sample(200_000, np.random.default_rng(0))
    assert abs(s.mean() - law.mean) < 4 * law.std / np.sqrt(s.size)


@pytest.mark.parametrize("kwargs,match", [
    ({"a": -1.0}, "a must be > -1"),
    ({"b": -2.0}, "b must be > -1"),
    ({"theta0_range": (0.2, 0.1)}, "theta0_range must be increasing"),
    ({"theta0_range": (0.1, 0.1)}, "theta0_range must be increasing"),
    ({"theta0_range": (0.0, np.nan)}, "theta0_range must hold two finite numbers"),
    ({"levels": [0.01]}, "must lie below the start"),
    # Eq. 22 starts at z1 = e cos(theta0): highest at theta0 = 0, inside an interval around 0, so a
    # level between e cos(0.2) = 0.0891 and e = 0.0909 lies above some starts.
    ({"levels": [0.09, 10.0], "theta0_range": (-0.2, 0.2)}, "must lie below the start"),
    ({"levels": [10.0, 70.0]}, "must not lie below the ground"),
    ({"levels": [10.0, 5.0]}, "strictly increasing"),
    ({"levels": [np.inf]}, "finite"),
    ({"method": "kde"}, "method must be one of"),
])
def test_bad_input_names_the_argument(kwargs, match):
    args = {"levels": [10.0], "theta0_range": SMALL, "a": 2, "b": 2}
    args.update(kwargs)
    with pytest.raises(ValueError, match=match):
        theta_density(**args)
    if "method" not in kwargs:
        with pytest.raises(ValueError, match=match):
            theta_moments(**args)


@pytest.mark.parametrize("bad,message", [
    ([0.1, 0.05, 0.2], "must be strictly increasing"),
    ([0.0, np.nan, 0.2], "must be finite"),
    ([0.1], "must be a 1-D array of at least 2 real numbers"),
    ([True, False], "must be a 1-D array of at least 2 real numbers"),
])
def test_theta_density_refuses_bad_edges(bad, message):
    with pytest.raises(ValueError, match=r"edges\[1\] " + message):
        theta_density([20.0, 40.0], SMALL, 2, 2, method="monte_carlo", n_samples=1000,
                      edges=[np.linspace(-0.05, 0.2, 5), bad])


def test_theta_moments_small_budgets_report_what_ran():
    """Budgets too small to converge end unconverged, with the error estimate of the rule they return
    (the doubling scheme raised UnboundLocalError at max_nodes=8, max_points=64, and once returned a
    composite rule with the error of the last Gauss-Jacobi one), every trajectory counted."""
    r = theta_moments([10.0, 30.0], (0.0, math.radians(60)), 2, 2, max_nodes=8, max_points=64)
    # One Kronrod panel (15), one bisection (30); a second (60) would pass 64.
    assert not r.converged and r.n_nodes == 30 and r.n_trajectories == 15 + 30
    assert 1e-5 < r.error < math.inf
    # The fast path (non-integer a) runs 8 + 16 Gauss-Jacobi nodes that do not agree, then the
    # adaptive rule gets what is left of the budget: one panel.
    r = theta_moments([10.0, 30.0], (0.0, math.radians(60)), 0.5, 2, max_points=64)
    assert not r.converged and r.rule == "adaptive-gauss-kronrod" and r.n_nodes == 15
    assert r.n_trajectories == 8 + 16 + 15 and r.error > 1e-5
    ok = theta_moments([10.0, 30.0], (0.0, math.radians(10)), 2, 2)
    assert ok.converged and ok.n_trajectories == ok.n_nodes == 15


def test_reproduce_turbulence_flags_are_checked_before_computing(tmp_path, capsys):
    from parachute_glide.commands import reproduce

    for argv, culprit in ((["--mc-turbulence", "2"], "--mc-turbulence must be an integer >= 3"),
                          (["--turbulence-height", "500"], "height must lie in"),
                          (["--turbulence-height", "-1"], "--turbulence-height must be > 0")):
        with pytest.raises(SystemExit):
            reproduce.run(argv + ["--quick", "--out", str(tmp_path / "out")])
        assert culprit in capsys.readouterr().err
    assert not (tmp_path / "out" / "report.md").exists()


def test_reproduce_turbulence_section_states_the_numbers():
    from parachute_glide.commands.reproduce import turbulence_report
    from stochastic.footprint import turbulence_spread

    res = turbulence_spread(60, seed=2)
    text = "\n".join(turbulence_report(json.loads(json.dumps(res.to_dict()))))
    light = res.row("light")
    assert f"{light.cep90:.3f}" in text and "CEP90 / theta0 alone" in text
    assert f"{light.cep90 / res.row('none').cep90:.0f}" in text
