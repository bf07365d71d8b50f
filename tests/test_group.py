"""The group drop (paper Sec. VI, Figs. 8a-c): closed forms, symmetries and Monte Carlo as the judges."""

import io
import math

import numpy as np
import pytest

from parachute_env.dynamics import initial_state
from parachute_env.simulate import Status, descend
from stochastic.beta import BetaLaw
from stochastic.group import (
    GROUP_WIND,
    PAPER_SHEAR,
    GroupDrop,
    gaussian_cep,
    ground_density_exact,
    ground_density_mc,
    group_drop,
    initial_density,
    landing_jacobian,
    landing_statistics,
    plot_fig8a,
    plot_fig8b,
    plot_fig8c,
)
from stochastic.group.statistics import _branch_density

TAN_A0 = math.tan(math.radians(25.0))
N_MC = 100_000


@pytest.fixture(scope="module")
def result():
    return group_drop(seed=np.random.default_rng(20240611), n_samples=N_MC)


def _starts(drop, n, seed):
    y0, z0 = drop.sample(n, np.random.default_rng(seed))
    return y0, z0, drop.start_states(y0, z0)


@pytest.mark.parametrize("drop_point", ["payload", "mass_centre"])
def test_calm_landing_is_the_steady_glide_closed_form(drop_point):
    drop = GroupDrop(drop_point=drop_point)
    y0, z0, x0 = _starts(drop, 300, 1)
    d = descend(x0, drop.params, None, z_ground=drop.z_ground, dt=drop.dt)
    assert d.n_failed == 0
    offset = drop.params.e if drop_point == "mass_centre" else 0.0
    # x1f = x1(0) + (z1f - z1_payload(0)) tan(alpha0), written out here, not taken from the module.
    expected = 0.5 * y0 + (60.0 - (z0 + offset)) * TAN_A0
    np.testing.assert_allclose(d.x_land[:, 3], expected, rtol=0, atol=1e-9)
    # y1 stays y1(0): dy1/dt is exactly 0; only the crossing's Hermite weights round (1 ulp).
    np.testing.assert_allclose(d.x_land[:, 4], y0, rtol=0, atol=1e-13)
    np.testing.assert_allclose(drop.calm_landing(y0, z0)[0], expected, rtol=0, atol=1e-12)


@pytest.mark.parametrize("wind", [GROUP_WIND, PAPER_SHEAR])
def test_y_stays_y0_in_the_shear_wind(wind):
    drop = GroupDrop()
    y0, _, x0 = _starts(drop, 300, 2)
    d = descend(x0, drop.params, wind, z_ground=drop.z_ground, dt=drop.dt)
    assert d.n_failed == 0
    np.testing.assert_allclose(d.x_land[:, 4], y0, rtol=0, atol=1e-13)


def test_paper_shear_read_literally():
    # From z1 = 0 (the paper's other figures) the literal tailwind pitches the glide into the Euler limit.
    d = descend(initial_state(0.0), None, PAPER_SHEAR)
    assert d.status[0] == Status.SINGULAR
    # From the default drop altitude everything lands, but no parachute lands short of the calm footprint:
    # the paper's "shorter x1f" needs the wind against the glide (GROUP_WIND).
    drop = GroupDrop()
    y0, z0, x0 = _starts(drop, 300, 3)
    calm_x = drop.calm_landing(y0, z0)[0]
    tail = descend(x0, drop.params, PAPER_SHEAR, z_ground=drop.z_ground, dt=drop.dt)
    head = descend(x0, drop.params, GROUP_WIND, z_ground=drop.z_ground, dt=drop.dt)
    assert tail.n_failed == head.n_failed == 0
    assert np.all(tail.x_land[:, 3] > calm_x.max()) and np.all(head.x_land[:, 3] < calm_x.min())


def test_jacobian_is_triangular_and_matches_central_differences():
    drop = GroupDrop()
    y0 = np.array([-3.0, -0.7, 1.9, 4.1])
    z0 = np.array([36.2, 43.3, 39.1, 41.7])
    jac = landing_jacobian(y0, z0, drop, GROUP_WIND)
    assert jac.n_failed == 0
    # Planar motion: y1f = y1(0), so the second row is (1, 0) and det J = -d x1f / d z1(0).
    np.testing.assert_allclose(jac.jacobian[:, 1, 0], 1.0, rtol=0, atol=1e-12)
    np.testing.assert_allclose(jac.jacobian[:, 1, 1], 0.0, rtol=0, atol=1e-12)
    np.testing.assert_allclose(jac.det, -jac.jacobian[:, 0, 1], rtol=1e-12)
    # Central differences through the compiled descent (another implementation of the crossing).
    h = 1e-4

    def xf(y, z):
        return descend(drop.start_states(y, z), drop.params, GROUP_WIND, dt=drop.dt).x_land[:, 3]

    fd_y = (xf(y0 + h, z0) - xf(y0 - h, z0)) / (2 * h)
    fd_z = (xf(y0, z0 + h) - xf(y0, z0 - h)) / (2 * h)
    np.testing.assert_allclose(jac.jacobian[:, 0, 0], fd_y, rtol=1e-5, atol=1e-7)
    np.testing.assert_allclose(jac.jacobian[:, 0, 1], fd_z, rtol=1e-5, atol=1e-7)
    np.testing.assert_allclose(jac.x_land, xf(y0, z0), rtol=0, atol=1e-10)
    # Calm air: J = [[0.5, -tan(alpha0)], [1, 0]].
    calm = landing_jacobian(y0, z0, drop, None).jacobian
    np.testing.assert_allclose(calm[:, 0, 0], 0.5, atol=1e-9)
    np.testing.assert_allclose(calm[:, 0, 1], -TAN_A0, atol=1e-9)


def test_calm_ground_density_is_the_affine_image_of_p0():
    # The paper: in calm air the ground density "has the same functional distribution" as P0. With
    # x1f = 0.5 y1(0) + (60 - z1(0)) tan(alpha0) it is P0(y1f, 60 - (x1f - 0.5 y1f) / tan(alpha0)) / tan(alpha0).
    drop = GroupDrop()
    ex = ground_density_exact(drop, None, n_y=3, n_z=21)
    assert not ex.folded and ex.n_failed == 0
    np.testing.assert_allclose(ex.det, TAN_A0, rtol=1e-10)
    rng = np.random.default_rng(4)
    y = rng.uniform(-4.9, 4.9, 400)
    x = 0.5 * y + (60.0 - rng.uniform(35.1, 44.9, 400)) * TAN_A0
    z = 60.0 - (x - 0.5 * y) / TAN_A0
    py, pz = BetaLaw(2, 2, -5, 5).pdf(y), BetaLaw(2, 2, 35, 45).pdf(z)
    np.testing.assert_allclose(ex.pdf(x, y), py * pz / TAN_A0, rtol=1e-9, atol=1e-14)
    assert ex.pdf(np.array([0.0]), np.array([0.0]))[0] == 0.0  # off the support


def test_branch_density_sums_the_branches_of_a_fold():
    # z ~ U(0, 1), X = (z - 0.3)^2: two branches for X < 0.09 (density 1/sqrt(x)), one above (1/(2 sqrt(x))).
    z = np.linspace(0.0, 1.0, 401)
    x = np.concatenate([np.linspace(0.002, 0.085, 40), np.linspace(0.1, 0.48, 40)])
    dens, _ = _branch_density(x, z, (z - 0.3) ** 2, 2 * (z - 0.3), lambda v: np.ones_like(v))
    expected = np.where(x < 0.09, 1.0, 0.5) / np.sqrt(x)
    np.testing.assert_allclose(dens, expected, rtol=2e-3)


@pytest.mark.slow
def test_exact_density_agrees_with_monte_carlo(result):
    # For an exact histogram the expected total variation of n draws is the noise floor
    # sum_k sqrt(p_k (1 - p_k) / (2 pi n)) (about 0.014 and 0.018 here), with a spread of
    # sqrt((1 - 2/pi) / (4 n)) = 0.001: 1.25 x the floor is over 4 of those spreads.
    for case in (result.calm, result.windy):
        assert case.n_failed == 0
        assert abs(case.p_exact.sum() - 1.0) < 2e-3 and abs(case.mc.outside) < 1e-12
        assert case.tv < 0.03
        assert case.tv < 1.25 * case.tv_floor, (case.label, case.tv, case.tv_floor)
        assert case.exact.y_deviation < 1e-12 and case.mc.y_deviation < 1e-12
        se = np.sqrt(np.diag(case.stats.cov) / N_MC)
        assert np.all(np.abs(case.exact_mean - case.stats.mean) < 4 * se)
        np.testing.assert_allclose(np.diag(case.exact_cov), np.diag(case.stats.cov), rtol=4 * math.sqrt(2 / N_MC) * 2)
    # Calm air moments in closed form: var(x1f) = 0.25 var(y) + tan^2(alpha0) var(z), var = 100 * 9 / (36 * 7).
    var = 100.0 * 9.0 / (36.0 * 7.0)
    assert result.calm.exact_mean[0] == pytest.approx(0.5 * 0.0 + 20.0 * TAN_A0, rel=1e-9)
    assert result.calm.exact_cov[0, 0] == pytest.approx((0.25 + TAN_A0 ** 2) * var, rel=1e-3)
    assert result.calm.exact_cov[0, 1] == pytest.approx(0.5 * var, rel=1e-3)
    # The paper's claims for Fig. 8c under the default reading: spreading along x1f, landings shorter.
    assert result.spreading > 1.3 and result.p_short > 0.99
    assert result.n_failed == 0


def test_monte_carlo_counts_failures():
    drop = GroupDrop(mean_z=20.0, half_width_z=5.0)  # the literal tailwind from higher up: many SINGULAR
    mc = ground_density_mc(400, drop, PAPER_SHEAR, seed=np.random.default_rng(5))
    assert mc.n_failed > 0 and mc.n_failed == mc.counts()["SINGULAR"] + mc.counts()["DIVERGED"] + mc.counts()["TIMEOUT"]
    assert mc.probability.sum() == pytest.approx((mc.n - mc.n_failed) / mc.n)


def test_landing_statistics_of_an_isotropic_gaussian():
    sigma = 2.0
    rng = np.random.default_rng(6)
    x, y = 3.0 + sigma * rng.standard_normal(200_000), -1.0 + sigma * rng.standard_normal(200_000)
    st = landing_statistics(x, y)
    np.testing.assert_allclose(st.mean, [3.0, -1.0], atol=0.02)
    np.testing.assert_allclose(st.cov, sigma ** 2 * np.eye(2), atol=0.04)
    # CEP_p of an isotropic Gaussian: sigma sqrt(-2 ln(1 - p)) (Rayleigh distance).
    assert st.cep50 == pytest.approx(sigma * math.sqrt(2 * math.log(2)), rel=0.01)
    assert st.cep90 == pytest.approx(sigma * math.sqrt(2 * math.log(10)), rel=0.01)
    assert st.cep50_gauss == pytest.approx(sigma * math.sqrt(2 * math.log(2)), rel=0.01)
    for e, expected in zip(st.ellipses, (0.3935, 0.8647, 0.9889)):
        assert e.coverage == pytest.approx(expected, abs=0.004)
        assert e.coverage_gauss == pytest.approx(expected, abs=1e-4)
    assert gaussian_cep(np.diag([4.0, 4.0]), 0.5) == pytest.approx(2 * math.sqrt(2 * math.log(2)), rel=1e-12)


def test_landing_statistics_of_a_rotated_gaussian():
    rng = np.random.default_rng(7)
    a, s1, s2 = 0.5, 3.0, 1.0
    rot = np.array([[math.cos(a), -math.sin(a)], [math.sin(a), math.cos(a)]])
    pts = (rot @ (np.array([[s1], [s2]]) * rng.standard_normal((2, 200_000)))).T
    st = landing_statistics(pts[:, 0], pts[:, 1])
    e1 = st.ellipses[0]
    assert e1.semi_major == pytest.approx(s1, rel=0.01) and e1.semi_minor == pytest.approx(s2, rel=0.01)
    assert e1.angle == pytest.approx(a, abs=0.01)
    assert st.ellipses[2].semi_major == pytest.approx(3 * e1.semi_major)
    # The Gaussian CEP against the empirical distance quantiles of the same Gaussian sample.
    assert st.cep50_gauss == pytest.approx(st.cep50, rel=0.01)
    assert st.cep90_gauss == pytest.approx(st.cep90, rel=0.01)


def test_initial_density_is_the_product_of_the_beta_laws():
    drop = GroupDrop(half_width_y=3.0, mean_z=30.0, half_width_z=2.0)
    dens = initial_density(drop, 41, 31)
    integral = np.trapezoid(np.trapezoid(dens.density, dens.z, axis=1), dens.y)
    assert integral == pytest.approx(1.0, rel=1e-3)
    np.testing.assert_allclose(dens.x, 0.5 * dens.y)
    assert dens.density.max() == pytest.approx((30 / 16 / 6.0) * (30 / 16 / 4.0), rel=1e-9)  # P_Y(0) P_Z(30)


@pytest.mark.slow
def test_plots_carry_the_paper_figure_numbers(result):
    for fig, number in ((plot_fig8a(result.drop), "8a"), (plot_fig8b(result), "8b"), (plot_fig8c(result), "8c")):
        ax = fig.axes[0]
        assert f"Fig. {number}" in ax.get_title()
        assert "[L]" in ax.get_xlabel() and "[L]" in ax.get_ylabel()
        fig.savefig(io.BytesIO(), format="png", dpi=40)


@pytest.mark.parametrize("kwargs, name", [
    ({"half_width_y": 0.0}, "half_width_y"),
    ({"half_width_z": -1.0}, "half_width_z"),
    ({"a_y": -1.0}, "a_y"),
    ({"a_z": float("nan")}, "a_z"),
    ({"mean_z": 56.0}, "mean_z"),
    ({"mean_y": float("inf")}, "mean_y"),
    ({"drop_point": "canopy"}, "drop_point"),
    ({"dt": 0.0}, "dt"),
    ({"x_per_y": "0.5"}, "x_per_y"),
    ({"params": None}, "params"),
])
def test_bad_drop_raises_naming_the_argument(kwargs, name):
    with pytest.raises(ValueError, match=name):
        GroupDrop(**kwargs)


def test_bad_arguments_raise_naming_the_argument():
    rng = np.random.default_rng(0)
    with pytest.raises(ValueError, match="n_samples must"):
        ground_density_mc(0, seed=rng)
    with pytest.raises(ValueError, match="seed must be an integer >= 0, a numpy.random.SeedSequence"):
        ground_density_mc(10, seed=1.5)
    with pytest.raises(TypeError, match="seed"):
        ground_density_mc(10, 42)  # the old positional generator: seed is a keyword now
    with pytest.raises(ValueError, match="drop must be a GroupDrop, got int; the seed is the keyword seed="):
        ground_density_mc(10, 42, seed=0)
    with pytest.raises(ValueError, match="wind"):
        ground_density_mc(10, seed=rng, wind="shear")
    with pytest.raises(ValueError, match="drop"):
        ground_density_exact(drop={"mean_z": 40})
    with pytest.raises(ValueError, match="n_z"):
        ground_density_exact(n_z=2)
    with pytest.raises(ValueError, match="z0"):
        landing_jacobian(0.0, 61.0)
    with pytest.raises(ValueError, match="y0"):
        landing_jacobian(float("nan"), 40.0)
    with pytest.raises(ValueError, match="y must"):
        landing_statistics([1.0, 2.0, 3.0], [1.0, 2.0])
    with pytest.raises(ValueError, match="x must"):
        landing_statistics([1.0, np.nan, 3.0], [1.0, 2.0, 3.0])
    with pytest.raises(ValueError, match="x must"):
        landing_statistics([1.0, 2.0], [1.0, 2.0])
    with pytest.raises(ValueError, match="p must"):
        gaussian_cep(np.eye(2), 1.5)
    with pytest.raises(ValueError, match="seed must be an integer >= 0"):
        group_drop(seed=None)
    with pytest.raises(TypeError, match="seed"):
        group_drop()
