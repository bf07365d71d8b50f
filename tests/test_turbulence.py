"""Dryden turbulence: closed forms against quadrature, realisations against the closed forms within
sampling error (standard errors from Bartlett's formula for a correlated Gaussian sequence, evaluated
with the closed-form autocorrelation), reproducibility, the low-altitude model, bad input."""

import math

import numpy as np
import pytest
from scipy import integrate

from parachute_env.turbulence import FOOT_M, Dryden, low_altitude_parameters

N_SE = 4.0  # every statistical check: |estimate - closed form| < 4 standard errors
D = Dryden(sigma=(0.12, 0.2, 0.3), length=(8.0, 12.0, 5.0))


@pytest.mark.parametrize("k", [0, 1, 2])
def test_psd_integrates_to_the_variance_and_is_the_cosine_transform_of_the_autocorrelation(k):
    phi = lambda om: float(D.psd(om)[k])  # noqa: E731
    total, err = integrate.quad(phi, 0.0, np.inf, limit=400)
    assert total == pytest.approx(D.sigma[k] ** 2, rel=1e-8)
    for xi in (0.5, 3.0, 10.0, 25.0):
        # QAWF: integral_0^inf Phi(Omega) cos(Omega xi) dOmega, the one-sided convention's R(xi).
        r, _ = integrate.quad(phi, 0.0, np.inf, weight="cos", wvar=xi, limlst=200)
        assert r == pytest.approx(float(D.autocorrelation(xi)[k]), rel=1e-6, abs=1e-10)


def test_closed_forms_against_the_handbook_printed_forms():
    # Lateral spectrum at L Omega = 1: sigma^2 (L / pi) 4 / 4 = sigma^2 L / pi; longitudinal: sigma^2 L / pi too.
    Om = np.array([1.0 / D.length[0], 1.0 / D.length[1], 1.0 / D.length[2]])
    phi = np.array([D.psd(Om[k])[k] for k in range(3)])
    np.testing.assert_allclose(phi, np.square(D.sigma) * np.array(D.length) / math.pi, rtol=1e-14)
    # R_v vanishes at xi = 2 L_v and is negative beyond; R_u never does.
    r = D.autocorrelation(np.array([2 * D.length[1], 3 * D.length[1]]))
    assert abs(r[0, 1]) < 1e-18 and r[1, 1] < 0.0 and (r[:, 0] > 0).all()


def _bartlett_se(d: Dryden, h: float, n: int, lags, k: int, other: Dryden | None = None) -> np.ndarray:
    """Standard error of the lag-tau sample autocovariance mean(g_i g_{i+tau}) of a Gaussian sequence
    with the closed-form autocorrelation at spacing h (Bartlett): (1/n) sum_m R(m)^2 + R(m+tau) R(m-tau).
    With ``other``: the lag-0 cross-covariance of two independent sequences, (1/n) sum_m R_a(m) R_b(m)."""
    m = np.arange(-int(60 * max(d.length) / h), int(60 * max(d.length) / h) + 1)
    R = lambda lag: d.autocorrelation(lag * h)[..., k]  # noqa: E731
    if other is not None:
        return np.sqrt(np.sum(R(m) * other.autocorrelation(m * h)[..., k]) / n)
    return np.array([np.sqrt(np.sum(R(m) ** 2 + R(m + t) * R(m - t)) / (n - t)) for t in lags])


def test_long_realisation_matches_variance_and_autocorrelation_within_sampling_error():
    h, n = 0.5, 200_000
    g = D.realise(np.arange(n) * h, seed=20261224)
    lags = np.array([0, 1, 4, 10, 20, 40])
    for k in range(3):
        est = np.array([np.mean(g[: n - t, k] * g[t:, k]) for t in lags])
        exact = D.autocorrelation(lags * h)[:, k]
        se = _bartlett_se(D, h, n, lags, k)
        assert (np.abs(est - exact) < N_SE * se).all(), (k, (est - exact) / se)
        # The checks have teeth: the standard errors are a few per cent of sigma^2 at most, and the
        # other family's form (exponential for v, w; Dryden-lateral for u) is many of them away.
        assert se[0] < 0.05 * D.sigma[k] ** 2
        L = D.length[k]
        wrong = D.sigma[k] ** 2 * (np.exp(-lags * h / L) if k else (1 - lags * h / (2 * L)) * np.exp(-lags * h / L))
        assert (np.abs(est - wrong) > N_SE * se).any()


def test_non_uniform_grid_is_exact():
    # Alternating spacings 0.3 and 4.0: the sample products at each spacing estimate R there.
    d = Dryden(sigma=(1.0, 1.0, 1.0), length=(2.0, 3.0, 1.5))
    n = 120_000
    steps = np.where(np.arange(n - 1) % 2 == 0, 0.3, 4.0)
    xi = np.concatenate([[0.0], np.cumsum(steps)])
    g = d.realise(xi, seed=5)
    for k in range(3):
        assert np.mean(g[:, k] ** 2) == pytest.approx(1.0, abs=0.03)
        for start, sep in ((0, 0.3), (1, 4.0)):
            prod = g[start:-1:2, k] * g[start + 1::2, k]
            # The pairs are (nearly) independent across ~4 L gaps: the plain standard error,
            # inflated by 2 for the residual correlation, is conservative.
            se = 2.0 * prod.std() / math.sqrt(prod.size)
            assert abs(prod.mean() - d.autocorrelation(sep)[k]) < N_SE * se, (k, sep)
    # Repeated points are allowed (zero spacing: the same value).
    g2 = d.realise([0.0, 1.0, 1.0, 2.0], seed=1)
    np.testing.assert_array_equal(g2[1], g2[2])


def test_reproducible_per_seed_and_independent_across_seeds():
    h, n = 0.5, 100_000
    xi = np.arange(n) * h
    a, a2, b = D.realise(xi, seed=11), D.realise(xi, seed=11), D.realise(xi, seed=12)
    np.testing.assert_array_equal(a, a2)
    np.testing.assert_array_equal(D.realise(xi, np.random.SeedSequence(11)), a)
    assert not np.array_equal(a, b)
    for k in range(3):
        se = _bartlett_se(D, h, n, None, k, other=D)
        assert abs(np.mean(a[:, k] * b[:, k])) < N_SE * se
    # The components are independent of each other too.
    for i, j in ((0, 1), (1, 2), (0, 2)):
        se = np.sqrt(np.sum(D.autocorrelation(np.arange(-2000, 2001) * h)[:, i]
                            * D.autocorrelation(np.arange(-2000, 2001) * h)[:, j]) / n)
        assert abs(np.mean(a[:, i] * a[:, j])) < N_SE * se


def test_zero_intensity_gives_zero_gusts():
    g = Dryden(sigma=(0.0, 0.1, 0.0), length=(1.0, 1.0, 1.0)).realise(np.linspace(0, 10, 50), seed=0)
    assert (g[:, 0] == 0).all() and (g[:, 2] == 0).all() and (g[:, 1] != 0).any()


def test_low_altitude_model_in_feet_against_project_units():
    # 100 m = 20 L at L = 5 m: 328.08 ft.
    h_ft = 100.0 / FOOT_M
    base = 0.177 + 0.000823 * h_ft
    w20_mps = 15.0 * 1852.0 / 3600.0  # light: 15 kt
    sigma, length = low_altitude_parameters(20.0, w20_mps / 10.0)
    sw_mps = 0.1 * w20_mps
    np.testing.assert_allclose(sigma * 10.0, [sw_mps / base**0.4, sw_mps / base**0.4, sw_mps], rtol=1e-12)
    np.testing.assert_allclose(length * 5.0, np.array([1 / base**1.2, 1 / base**1.2, 1.0]) * h_ft * FOOT_M,
                               rtol=1e-12)
    d = Dryden.low_altitude(20.0, w20_mps / 10.0)
    assert d.sigma == tuple(sigma.tolist()) and d.length == tuple(length.tolist())
    # Another length scale changes the feet, hence the ratios.
    s2, l2 = low_altitude_parameters(20.0, 1.0, length_scale_m=2.0)
    assert l2[0] != pytest.approx(length[0]) and l2[2] == 20.0
    # Vectorised over heights.
    s3, l3 = low_altitude_parameters(np.array([5.0, 20.0]), 1.0)
    assert s3.shape == l3.shape == (2, 3)


@pytest.mark.parametrize("kwargs, match", [
    ({"sigma": (0.1, -0.1, 0.1)}, r"sigma\[1\] \(v\) must be >= 0"),
    ({"sigma": (0.1, 0.1, float("nan"))}, r"sigma\[2\] \(w\) must be finite"),
    ({"length": (0.0, 1.0, 1.0)}, r"length\[0\] \(u\) must be > 0"),
    ({"length": (1.0, float("inf"), 1.0)}, r"length\[1\] \(v\) must be finite"),
    ({"sigma": (0.1, 0.1)}, r"sigma must be three real numbers"),
    ({"length": [[1.0, 1.0, 1.0]]}, r"length must be three real numbers"),
    ({"sigma": ("a", "b", "c")}, r"sigma must be three real numbers"),
])
def test_bad_parameters_are_named(kwargs, match):
    with pytest.raises(ValueError, match=match):
        Dryden(**kwargs)


@pytest.mark.parametrize("call, match", [
    (lambda d: d.realise([0.0, 2.0, 1.0], 0), r"non-decreasing, got distance\[2\]"),
    (lambda d: d.realise(np.zeros((3, 2)), 0), r"1-D array"),
    (lambda d: d.realise([], 0), r"non-empty"),
    (lambda d: d.realise([0.0, np.nan], 0), r"finite"),
    (lambda d: d.realise([0.0, 1.0], -1), r"seed must be an integer >= 0"),
    (lambda d: d.realise([0.0, 1.0], 1.5), r"seed must be an integer >= 0"),
    (lambda d: d.psd([np.inf]), r"psd: Omega must be finite"),
    (lambda d: d.autocorrelation("x"), r"must be real numbers"),
    (lambda d: low_altitude_parameters(0.1, 1.0), r"height must lie in \[10, 1000\] ft"),
    (lambda d: low_altitude_parameters(5.0, -1.0), r"w20 must be >= 0"),
    (lambda d: Dryden.low_altitude([5.0, 6.0], 1.0), r"height must be one number"),
])
def test_bad_calls_are_named(call, match):
    with pytest.raises(ValueError, match=match):
        call(D)


def test_realise_many_is_realise_per_seed_bit_for_bit():
    xi = np.concatenate([[0.0], np.cumsum(np.random.default_rng(3).uniform(0.1, 2.0, 400))])
    seeds = np.random.SeedSequence(77).spawn(5)
    many = D.realise_many(xi, seeds)
    assert many.shape == (5, xi.size, 3)
    for k, s in enumerate(np.random.SeedSequence(77).spawn(5)):
        np.testing.assert_array_equal(many[k], D.realise(xi, s))
    # A sub-batch gives the same rows (a trajectory's gusts depend on its own seed only).
    np.testing.assert_array_equal(D.realise_many(xi, np.random.SeedSequence(77).spawn(5)[3:]), many[3:])
    with pytest.raises(ValueError, match="seeds must hold at least one seed"):
        D.realise_many(xi, [])
    with pytest.raises(ValueError, match=r"seeds\[1\] must be an integer >= 0"):
        D.realise_many(xi, [1, -2])
    with pytest.raises(ValueError, match=r"realise_many: distance must be non-decreasing"):
        D.realise_many([1.0, 0.0], [1])


@pytest.mark.parametrize("K", [2, 3, 4, 9, 200])
def test_node_slopes_are_exact_on_quadratics(K):
    """The tables' node slopes (node spacing times dg/dt at each node, what the kernels interpolate
    with) are second-order differences: exact on a quadratic in the node index, on a line for K = 2."""
    from parachute_env.turbulence import node_slopes

    rng = np.random.default_rng(K)
    k = np.arange(K, dtype=float)
    a, b, c = rng.standard_normal((3, 4, 1, 3))
    if K == 2:
        a = 0.0 * a
    values = a * k[None, :, None] ** 2 + b * k[None, :, None] + c
    np.testing.assert_allclose(node_slopes(values), 2.0 * a * k[None, :, None] + b, rtol=0,
                               atol=1e-14 * K * np.abs(values).max())
