"""The falling sphere of paper Sec. III (Figs. 2, 3), judged by numbers from outside the code under test:
the paper's closed forms, SciPy's DOP853 with event location, finite differences, conservation of
J * d xi'/d xi'_0, elementary integrals of the closed form, and seeded Monte Carlo."""

import io
import math

import numpy as np
import pytest
from scipy.integrate import solve_ivp

from stochastic import sphere as S
from stochastic.beta import BetaLaw

E_Q = math.exp(S.Z_Q)  # cosh t + v0 sinh t = exp(z_q) at the switch (a = 1)
T_Q_MAX = math.acosh(E_Q)  # the slowest trajectory (v0 = 0) switches last


def paper_speed(v0, t):
    return np.tanh(t + np.arctanh(v0))


def paper_J(v0, t):
    return np.cosh(t + np.arctanh(v0)) ** 2 / np.cosh(np.arctanh(v0)) ** 2


# ------------------------------------------------------------------ closed form and RK4 (Eq. 20)
def test_closed_form_is_the_papers_formula_and_broadcasts():
    v0 = np.linspace(0.0, 0.95, 7)[:, None]
    t = np.array([0.0, 0.3, 1.0, 2.5])
    cf = S.closed_form(v0, t)
    assert cf.xi_dot.shape == cf.J.shape == (7, 4)
    np.testing.assert_allclose(cf.xi_dot, paper_speed(v0, t), rtol=1e-14, atol=1e-15)
    np.testing.assert_allclose(cf.J, paper_J(v0, t), rtol=1e-13)
    np.testing.assert_allclose(cf.xi, np.log(np.cosh(t + np.arctanh(v0)) / np.cosh(np.arctanh(v0))),
                               rtol=1e-13, atol=1e-15)
    # late times: the speed tends to the limit speed without overflow in the stable form
    assert np.allclose(S.closed_form(0.3, 800.0).xi_dot, 1.0)


def test_augmented_rk4_matches_closed_form():
    v0 = np.linspace(0.0, 0.999, 40)
    t = np.array([0.0, 0.25, 1.0, 2.0, 3.0])
    sol = S.integrate_augmented(v0, t, dt=1e-3)
    np.testing.assert_allclose(sol.xi_dot, paper_speed(v0, t[:, None]), rtol=0, atol=1e-10)
    np.testing.assert_allclose(sol.J, paper_J(v0, t[:, None]), rtol=1e-10)
    np.testing.assert_allclose(sol.xi, np.log(np.cosh(t[:, None] + np.arctanh(v0)) / np.cosh(np.arctanh(v0))),
                               rtol=0, atol=1e-10)


def test_augmented_rk4_matches_dop853_for_other_drag_factor():
    # a = 1.5 and a start above the limit speed 1/a (decelerating): no closed form is used here
    a, v0, t = 1.5, np.array([0.1, 0.9]), np.array([0.7, 2.0])
    sol = S.integrate_augmented(v0, t, a=a, dt=1e-3)
    for j, v in enumerate(v0):
        ref = solve_ivp(lambda _, y: [y[1], 1 - (a * y[1]) ** 2, 2 * a * a * y[1] * y[2]], (0, t[-1]),
                        [0.0, v, 1.0], method="DOP853", rtol=1e-13, atol=1e-13, t_eval=t)
        np.testing.assert_allclose(sol.xi[:, j], ref.y[0], atol=1e-10)
        np.testing.assert_allclose(sol.xi_dot[:, j], ref.y[1], atol=1e-10)
        np.testing.assert_allclose(sol.J[:, j], ref.y[2], rtol=1e-10)


def test_rk4_is_fourth_order():
    v0 = np.linspace(0.0, 0.9, 10)
    exact = paper_J(v0, 2.0)
    errs = [np.max(np.abs(S.integrate_augmented(v0, [2.0], dt=dt).J[0] / exact - 1)) for dt in (0.1, 0.05, 0.025)]
    orders = np.log2(np.array(errs[:-1]) / np.array(errs[1:]))
    assert np.all((orders > 3.8) & (orders < 4.2)), orders


# ------------------------------------------------------------------ Liouville vs exact 1-D density
def test_liouville_J_is_the_inverse_of_the_one_dimensional_derivative():
    # analytically: d/dv0 tanh(t + atanh v0) = sech^2(t + c) / (1 - v0^2) = cosh^2 c / cosh^2(t + c) = 1/J;
    # checked here by central differences of the paper's formula (not of the code)
    v0 = np.linspace(0.05, 0.9, 12)
    h = 1e-6
    for t in (0.5, 1.0, 2.0):
        fd = (paper_speed(v0 + h, t) - paper_speed(v0 - h, t)) / (2 * h)
        np.testing.assert_allclose(fd * paper_J(v0, t), 1.0, rtol=1e-7)
        np.testing.assert_allclose(S.closed_form(v0, t).dxidot_dv0, fd, rtol=1e-7)
    # the augmented RK4 conserves J * delta = 1 (d(J delta)/dt = J delta (2 xi' - 2 xi') = 0)
    sol = S.integrate_augmented(np.linspace(0, 1, 21), [0.5, 1, 2, 4], dt=1e-2)
    np.testing.assert_allclose(sol.J * sol.dxidot_dv0, 1.0, rtol=1e-9)


@pytest.mark.parametrize("law", [S.FIG2A_LAW, S.FIG2B_LAW], ids=["fig2a", "fig2b"])
@pytest.mark.parametrize("integrator", ["closed_form", "rk4"])
def test_liouville_and_exact_densities_coincide(law, integrator):
    t = [0.0, 0.5, 1.0, 2.0]
    liou = S.density(t, law, method="liouville", integrator=integrator, n_points=501, dt=1e-2)
    exact = S.density(t, law, method="exact", integrator=integrator, n_points=501, dt=1e-2)
    assert np.all(np.isfinite(liou.density)) and np.all(np.isfinite(exact.density))
    np.testing.assert_allclose(liou.density, exact.density, rtol=1e-9, atol=1e-12)
    # P0 J already integrates to one: Eq. 19's normalisation only removes quadrature error
    np.testing.assert_allclose(liou.raw_mass, 1.0, atol=1e-4)


def test_fig2a_density_matches_inverse_map_density():
    # outside number: v0 = (v - T)/(1 - v T), T = tanh t, so P(v) = 2 (1 - T^2) / (1 - v T)^2 on the image
    for t in (0.5, 1.0, 2.0):
        d = S.density(t, S.FIG2A_LAW, n_points=2001)
        T = math.tanh(t)
        v = d.xi_dot[0]
        np.testing.assert_allclose(d.density[0], 2 * (1 - T * T) / (1 - v * T) ** 2, rtol=1e-6)


def test_fig2b_endpoint_has_no_nan_and_vanishing_density():
    d = S.density([0.0, 1.0, 3.0], S.FIG2B_LAW, n_points=201, integrator="rk4", dt=1e-2)
    assert np.all(np.isfinite(d.density)) and np.all(np.isfinite(d.xi_dot))
    np.testing.assert_allclose(d.xi_dot[:, -1], 1.0, atol=1e-12)
    np.testing.assert_allclose(d.density[:, -1], 0.0, atol=1e-12)
    # t = 0: the normalised beta law 30 s^2 (1 - s)^2 itself
    np.testing.assert_allclose(d.density[0], 30 * d.v0**2 * (1 - d.v0) ** 2, rtol=1e-3, atol=1e-12)


@pytest.mark.parametrize("panel", ["a", "b"])
def test_both_densities_agree_with_monte_carlo(panel):
    res = S.analyse_fig2(panel, (0.5, 1.0, 2.0), n_samples=1_000_000, bins=100, seed=12345)
    assert np.all(res.tv_liouville_mc < 0.01), res.tv_liouville_mc
    assert np.all(res.tv_exact_mc < 0.01), res.tv_exact_mc
    # the distance is sampling noise, not bias: KS ~ 1/sqrt(n)
    assert np.all(res.ks_exact_mc < 3e-3), res.ks_exact_mc
    assert np.all(res.tv_exact_mc < 1.5 * res.tv_noise)
    # the paper: "the speed of maximum probability moves towards unity"
    assert np.all(np.diff(res.mode_speed) > 0) and res.mode_speed[-1] > 0.98


# ------------------------------------------------------------------ Fig. 3: drag change
def _dop853_drag_change(v0, t_eval, z_q=S.Z_Q):
    """Independent reference: DOP853, terminal event at xi = z_q, restart with a = 2."""
    def f(a):
        return lambda _, y: [y[1], 1 - (a * y[1]) ** 2]
    def ev(_, y):
        return y[0] - z_q

    ev.terminal, ev.direction = True, 1
    s1 = solve_ivp(f(1.0), (0, t_eval[-1] + 10), [0.0, v0], method="DOP853", rtol=1e-13, atol=1e-13,
                   events=ev, dense_output=True)
    t_q = s1.t_events[0][0]
    s2 = solve_ivp(f(2.0), (t_q, t_eval[-1] + 1), s1.y_events[0][0], method="DOP853", rtol=1e-13, atol=1e-13,
                   dense_output=True)
    return t_q, np.where(t_eval < t_q, s1.sol(np.minimum(t_eval, t_q))[1], s2.sol(np.maximum(t_eval, t_q))[1])


def test_drag_change_closed_form_and_rk4_match_dop853():
    v0 = np.array([0.0, 0.3, 0.7, 1.0])
    t = np.linspace(0.0, 3.0, 31)
    cf = S.drag_change(v0, t)
    rk = S.drag_change_rk4(v0, t, dt=2e-3)
    np.testing.assert_allclose(cf.t_q, S.switch_time(v0))
    for j, v in enumerate(v0):
        t_q, ref = _dop853_drag_change(v, t)
        assert abs(cf.t_q[j] - t_q) < 1e-10 and abs(rk.t_q[j] - t_q) < 1e-10
        np.testing.assert_allclose(cf.xi_dot[:, j], ref, atol=1e-10)
        np.testing.assert_allclose(rk.xi_dot[:, j], ref, atol=1e-10)
    np.testing.assert_allclose(S.drag_change(v0, cf.t_q).xi.diagonal(), S.Z_Q, atol=1e-14)
    assert abs(S.switch_time(1.0) - S.Z_Q) < 1e-15 and abs(S.switch_time(0.0) - T_Q_MAX) < 1e-14


def test_drag_change_derivative_matches_finite_differences():
    v0 = np.linspace(0.02, 0.98, 25)
    h = 1e-6
    for t in (0.4, 0.9, 1.1, 2.0):
        dc = S.drag_change(v0, [t])
        fd = (S.drag_change(v0 + h, [t]).xi_dot - S.drag_change(v0 - h, [t]).xi_dot)[0] / (2 * h)
        away = np.abs(S.switch_time(v0) - t) > 1e-3  # the derivative jumps at the trajectory switching at t
        np.testing.assert_allclose(dc.dxidot_dv0[0, away], fd[away], rtol=1e-5, atol=1e-9)


def test_fig3_map_folds_only_while_trajectories_switch():
    rep = S.fold_points([0.1, 0.3, 0.6, 0.7, 1.0, 1.2, 1.3, 2.0, 4.0])
    # before the first switch (v0 = 1 reaches z_q at t = z_q): increasing, one-to-one
    assert rep.monotone[:3].all() and (rep.direction[:3] == 1).all()
    # while switches happen (z_q < t < t_q(0)): a corner at the trajectory switching exactly now
    for k in (3, 4, 5):
        t = rep.t[k]
        assert not rep.monotone[k]
        v_star = (E_Q - math.cosh(t)) / math.sinh(t)
        np.testing.assert_allclose(rep.folds[k], [v_star], atol=1e-12)
        # independently of the derivative: on a dense grid xi' rises then falls, so values repeat
        g = np.linspace(0, 1, 2001)
        v = S.drag_change(g, [t]).xi_dot[0]
        assert 0 < np.argmax(v) < g.size - 1 and abs(g[np.argmax(v)] - v_star) < 1e-3
    # after every trajectory has switched the map is one-to-one again, in reverse order
    assert rep.monotone[6:].all() and (rep.direction[6:] == -1).all()
    assert list(S.is_monotone([0.5, 1.0, 1.5])) == [True, False, True]


def test_moments_quadrature_closed_forms_and_monte_carlo():
    t = np.array([0.0, 0.5, 0.9, 1.1, 1.5, 2.5])
    # 12 interval checks at once: 99.9 % each keeps the family-wise false alarm rate near 1 %
    mom = S.drag_change_moments(t, n_samples=200_000, seed=np.random.default_rng(2024), confidence=0.999)
    assert mom.converged.all() and np.all(mom.mean_err < 1e-11) and np.all(mom.std_err < 1e-11)
    # t = 0: uniform on [0, 1]
    assert abs(mom.mean[0] - 0.5) < 1e-14 and abs(mom.std[0] - 1 / math.sqrt(12)) < 1e-14
    # t = 0.5 < z_q: xi' = 1/T + (T - 1/T)/(1 + T v0) integrates in closed form
    T = math.tanh(0.5)
    m = 1 / T - (1 - T * T) * math.log(1 + T) / T**2
    m2 = 1 / T**2 + 2 / T * (T - 1 / T) * math.log(1 + T) / T + (T - 1 / T) ** 2 / (1 + T)
    assert abs(mom.mean[1] - m) < 1e-13 and abs(mom.std[1] - math.sqrt(m2 - m * m)) < 1e-9
    assert np.all((mom.mc_mean_ci[:, 0] <= mom.mean) & (mom.mean <= mom.mc_mean_ci[:, 1]))
    assert np.all((mom.mc_std_ci[:, 0] <= mom.std) & (mom.std <= mom.mc_std_ci[:, 1]))


def test_moments_tend_to_limit_speed_and_zero_spread():
    t = np.array([2.0, 3.0, 4.0, 6.0, 8.0])
    mom = S.drag_change_moments(t, n_samples=1000, seed=0)
    assert np.all(np.diff(mom.std) < 0) and np.all(np.diff(mom.mean) < 0)
    assert abs(mom.mean[-1] - 0.5) < 1e-10 and 0 <= mom.std[-1] < 1e-10


# ------------------------------------------------------------------ bad input
@pytest.mark.parametrize("call, name", [
    (lambda: S.closed_form(1.0, 1.0), "v0"),
    (lambda: S.closed_form(-0.1, 1.0), "v0"),
    (lambda: S.closed_form(np.nan, 1.0), "v0"),
    (lambda: S.closed_form(0.5, -1.0), "times"),
    (lambda: S.closed_form(0.5, np.inf), "times"),
    (lambda: S.closed_form(0.5, 1.0, a=0.0), "a"),
    (lambda: S.closed_form(0.5, 1.0, a=-1.0), "a"),
    (lambda: S.integrate_augmented([0.2], [1.0], dt=0.0), "dt"),
    (lambda: S.integrate_augmented([0.2], [2.0, 1.0]), "times"),
    (lambda: S.integrate_augmented([-0.2], [1.0]), "v0"),
    (lambda: S.integrate_augmented([0.2], [1.0], a=np.nan), "a"),
    (lambda: S.density(-1.0, S.FIG2A_LAW), "times"),
    (lambda: S.density(1.0, BetaLaw(0, 0, -0.5, 0.5)), "law"),
    (lambda: S.density(1.0, S.FIG2A_LAW, method="mc"), "method"),
    (lambda: S.density(1.0, S.FIG2A_LAW, n_points=2), "n_points"),
    (lambda: S.drag_change([0.5], [1.0], z_q=-1.0), "z_q"),
    (lambda: S.drag_change([0.5], [1.0], a_after=0.0), "a_after"),
    (lambda: S.drag_change([np.inf], [1.0]), "v0"),
    (lambda: S.drag_change([0.5], [-1.0]), "times"),
    (lambda: S.drag_change_moments([1.0], v0_range=(1.0, 0.0)), "v0_range"),
    (lambda: S.drag_change_moments([1.0], confidence=1.5), "confidence"),
    (lambda: S.drag_change_moments([1.0], seed="seed"), "seed"),
    (lambda: S.monte_carlo_speeds([1.0], S.FIG2A_LAW, 10, seed=-1), "seed"),
    (lambda: S.monte_carlo_speeds([1.0], S.FIG2A_LAW, 0, seed=0), "n_samples"),
    (lambda: S.analyse_fig2("c"), "panel"),
])
def test_bad_input_raises_value_error_naming_argument(call, name):
    with pytest.raises(ValueError, match=rf"^{name}\b"):
        call()


# ------------------------------------------------------------------ figures
def test_plot_helpers_return_labelled_figures():
    pytest.importorskip("matplotlib")
    from matplotlib.figure import Figure

    fig, res = S.plot_fig2("b", (0.5, 1.0), n_samples=20_000, n_points=201)
    assert isinstance(fig, Figure) and fig.axes[0].get_title().startswith("Fig. 2b")
    assert "V" in fig.axes[0].get_xlabel() and res.tv_exact_mc.shape == (2,)
    fig3a, res3a = S.plot_fig3a()
    assert fig3a.get_suptitle().startswith("Fig. 3a") and "V/g" in fig3a.axes[0].get_xlabel()
    assert abs(res3a.t_q_min - S.Z_Q) < 1e-12 and res3a.rk4_max_abs_err < 1e-9
    fig3b, mom = S.plot_fig3b(np.linspace(0, 3, 13), n_samples=5_000)
    assert fig3b.axes[0].get_title().startswith("Fig. 3b") and mom.mean.shape == (13,)
    for f in (fig, fig3a, fig3b):
        f.savefig(io.BytesIO(), format="png", dpi=50)
