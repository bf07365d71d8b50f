import numpy as np
import pytest

from parachute_env import GlideParams
from parachute_env.dynamics import initial_state
from parachute_env.simulate import SERIAL_BELOW, Status, descend, integrate
from parachute_env.wind import AltitudePeriodicWind, ShearWind, TimePeriodicWind

BACKENDS = ["numba", "numpy"]
# Where the numpy backend alone takes > 10 s (hundreds of trajectories step by step in Python).
BACKENDS_NUMPY_SLOW = ["numba", pytest.param("numpy", marks=pytest.mark.slow)]


@pytest.mark.parametrize("backend", BACKENDS)
def test_steady_glide_lands_at_the_closed_form(params, backend):
    r = descend(initial_state(0.0, params), params, backend=backend)
    e = params.R1 / (1 + params.R1)
    assert r.ok.all()
    assert r.x_land[0, 3] == pytest.approx((60 - e) * np.tan(params.alpha0), abs=1e-10)
    assert r.t_land[0] == pytest.approx((60 - e) / np.cos(params.alpha0), abs=1e-10)
    assert r.x_land[0, 5] == 60.0


@pytest.mark.parametrize("backend", BACKENDS)
def test_descent_matches_an_independent_integrator(params, backend, reference_solution):
    wind = AltitudePeriodicWind(omega=0.4817)
    theta0 = np.deg2rad([2.0, 10.0])
    r = descend(initial_state(theta0, params), params, wind, dt=0.05, backend=backend)
    for k, th in enumerate(theta0):
        ev = lambda t, y: y[5] - 60.0
        ev.terminal = True
        sol = reference_solution(initial_state(th, params), 200.0, params, wind, events=ev)
        assert r.t_land[k] == pytest.approx(sol.t_events[0][0], abs=1e-6)
        np.testing.assert_allclose(r.x_land[k], sol.y_events[0][0], atol=2e-6)


def test_rk4_converges_at_fourth_order(params, reference_solution):
    x0 = initial_state(np.deg2rad(8.0), params)
    wind = AltitudePeriodicWind(omega=0.4817)
    ref = reference_solution(x0, 20.0, params, wind).sol(20.0)
    errs = [np.max(np.abs(integrate(x0, 20.0, params, wind, dt=dt).states[-1] - ref)) for dt in (0.2, 0.1, 0.05)]
    ratios = np.array(errs[:-1]) / np.array(errs[1:])
    assert np.all((ratios > 13) & (ratios < 19)), ratios


def test_planar_start_stays_planar_exactly(params):
    t, x = integrate(initial_state(np.deg2rad([5.0, 20.0]), params), 60.0, params,
                     AltitudePeriodicWind(omega=0.4817), record_every=10)
    assert np.all(x[..., [1, 2, 4, 7, 9]] == 0.0)
    assert np.ptp(x[..., 0]) > 0.1


@pytest.mark.parametrize("backend", BACKENDS)
def test_mirror_image_gives_the_mirrored_trajectory(params, backend):
    x0 = initial_state(0.1, params)
    x0[[1, 2, 4, 7, 9]] = [0.2, 0.1, 0.5, 0.05, -0.03]
    mirror = x0.copy()
    odd = [1, 2, 4, 7, 9]  # phi, psi, y1, v, p change sign under y -> -y
    mirror[odd] *= -1
    _, a = integrate(np.stack([x0, mirror]), 40.0, params, backend=backend)
    expect = a[:, 0].copy()
    expect[:, odd] *= -1
    np.testing.assert_allclose(a[:, 1], expect, atol=1e-12)
    assert np.max(np.abs(a[:, 0, 4])) > 0.4


@pytest.mark.parametrize("backend", BACKENDS)
def test_constant_wind_only_shifts_x1(params, backend):
    x0 = initial_state(np.deg2rad([3.0, 9.0]), params)
    t, calm = integrate(x0, 50.0, params, None, backend=backend)
    _, windy = integrate(x0, 50.0, params, AltitudePeriodicWind(mean=0.7, amplitude=0.0), backend=backend)
    others = [j for j in range(11) if j != 3]
    np.testing.assert_allclose(windy[..., others], calm[..., others], atol=1e-13)
    np.testing.assert_allclose(windy[..., 3] - calm[..., 3], np.broadcast_to(0.7 * t[:, None], calm[..., 3].shape),
                               atol=1e-11)


def test_custom_callable_wind_runs_on_numpy_and_matches_builtin(params):
    builtin = TimePeriodicWind(omega=0.3)
    custom = lambda x1, z1, t: builtin(x1, z1, t)  # noqa: E731
    x0 = initial_state(np.deg2rad([1.0, 7.0]), params)
    a = descend(x0, params, builtin)
    b = descend(x0, params, custom)
    np.testing.assert_allclose(b.x_land, a.x_land, atol=1e-12)
    with pytest.raises(ValueError, match="numba backend"):
        descend(x0, params, custom, backend="numba")


def test_shear_wind_landing_converges(params):
    # The shear's z-gradient is unbounded at the ground but integrable: halving dt still converges.
    # (A weaker law than the paper's 0.23 (1 + 0.03 x1) (60 - z1)^0.7: that one, whose x-gradient
    # makes the wind grow exponentially along the drift, tumbles the parachute; see the README.)
    x0 = initial_state(0.0, params)
    wind = ShearWind(scale=0.1, x_gradient=0.01)
    runs = [descend(x0, params, wind, dt=dt) for dt in (0.1, 0.05, 0.025, 0.0125)]
    assert all(r.ok[0] for r in runs)
    xs = np.array([r.x_land[0, 3] for r in runs])
    assert np.all(np.abs(np.diff(xs))[1:] < 1e-4)
    # The wind carries the glide downwind of the calm landing point.
    assert xs[-1] > descend(x0, params).x_land[0, 3] + 50


@pytest.mark.parametrize("backend", BACKENDS)
def test_failures_are_flagged_and_counted(params, backend):
    x0 = initial_state(np.deg2rad([2.0, 5.0, 8.0]), params)
    x0[1, [8, 10]] = [-3.0, 5.0]  # a violent pitch-up: theta runs into the Euler singularity
    r = descend(x0, params, backend=backend)
    assert list(r.status) == [Status.LANDED, Status.SINGULAR, Status.LANDED]
    assert r.n_failed == 1 and r.counts() == {"LANDED": 2, "DIVERGED": 0, "SINGULAR": 1, "TIMEOUT": 0}
    # The last state inside the limit is kept: one step (0.05) short of 89 deg.
    assert np.deg2rad(85.0) < abs(r.x_land[1, 0]) < np.deg2rad(89.0) and np.all(np.isfinite(r.x_land))
    # dt = 6 lies outside RK4's stability region for the fast longitudinal mode: it diverges.
    r = descend(x0[[0, 2]], params, dt=6.0, backend=backend)
    assert list(r.status) == [Status.DIVERGED, Status.DIVERGED] and not r.ok.any()
    assert np.all(np.isfinite(r.x_land)) and np.all(np.isfinite(r.t_land))


def test_timeout_is_a_failure(params):
    r = descend(initial_state(0.0, params), params, max_time=10.0)
    assert r.status[0] == Status.TIMEOUT and not r.ok[0]
    assert r.t_land[0] == pytest.approx(10.0)


def test_integrate_shapes_and_record_every(params):
    x0 = initial_state(np.zeros(3), params)
    rec = integrate(x0, 1.0, params, dt=0.1, record_every=3)
    assert rec.states.shape == (4, 3, 11) and rec.times.shape == (4,) and rec.diverged.shape == (3,)
    np.testing.assert_allclose(rec.times, [0.0, 0.3, 0.6, 0.9])
    t1, x1 = integrate(x0[0], 1.0, params, dt=0.1)  # unpacks as (times, states)
    assert x1.shape == (11, 11) and t1[-1] == pytest.approx(1.0)


def test_bad_input(params):
    x0 = initial_state(0.0, params)
    with pytest.raises(ValueError, match="dt must be > 0, got 0.0"):
        descend(x0, params, dt=0.0)
    with pytest.raises(ValueError, match="max_time must be finite, got nan"):
        descend(x0, params, max_time=np.nan)
    with pytest.raises(ValueError, match="above the ground"):
        descend(x0, params, z_ground=0.01)
    with pytest.raises(ValueError, match="x0 must be finite"):
        descend(np.full(11, np.nan), params)
    with pytest.raises(ValueError, match="record_every"):
        integrate(x0, 1.0, params, record_every=0)
    with pytest.raises(ValueError, match="backend"):
        integrate(x0, 1.0, params, backend="fortran")
    with pytest.raises(ValueError, match="wind must be None or a callable"):
        descend(x0, params, wind=3.0)


def test_integrate_warns_on_divergence(params):
    x0 = initial_state(np.deg2rad([5.0, 30.0]), params)
    with pytest.warns(RuntimeWarning, match="2 of 2 trajectories diverged"):
        rec = integrate(x0, 120.0, params, dt=6.0)
    x = rec.states
    assert np.isnan(x[-1]).all() and np.isfinite(x[0]).all() and rec.diverged.all()


@pytest.mark.parametrize("backend", BACKENDS_NUMPY_SLOW)
def test_one_wind_per_trajectory_equals_separate_runs(params, backend):
    winds = [None, AltitudePeriodicWind(omega=2.0), ShearWind(), TimePeriodicWind(omega=0.4817, phase=1.0)]
    x0 = initial_state(np.deg2rad([1.0, 4.0, 7.0, 9.0]), params)
    mixed = descend(x0, params, winds, backend=backend)
    for k, w in enumerate(winds):
        alone = descend(x0[k], params, w, backend=backend)
        np.testing.assert_allclose(mixed.x_land[k], alone.x_land[0], atol=1e-13)
    with pytest.raises(ValueError, match="one wind per trajectory"):
        descend(x0, params, winds[:3], backend=backend)
    # A batch large enough for the lane blocks, with wind kinds mixed inside each block (the
    # blocks' per-lane fallback); SIMD rounding differs from the serial kernel's by ~1e-12.
    many = descend(np.tile(x0, (17, 1)), params, winds * 17, backend=backend)
    assert many.x_land.shape[0] >= SERIAL_BELOW
    np.testing.assert_allclose(many.x_land, np.tile(mixed.x_land, (17, 1)), atol=1e-9)


@pytest.mark.parametrize("backend", BACKENDS)
def test_roll_limit_stops_the_trajectory(params, backend):
    x0 = initial_state(0.05, params)
    x0[9] = 0.3  # a roll rate: the lateral pendulum swings to |phi| ~ 0.3 / 0.178 rad
    free = descend(x0, params, backend=backend)
    stopped = descend(x0, params, phi_limit=0.5, backend=backend)
    assert free.ok[0] and stopped.status[0] == Status.SINGULAR
    assert 0.45 < abs(stopped.x_land[0, 1]) < 0.5


@pytest.mark.parametrize("backend", BACKENDS)
@pytest.mark.parametrize("n", [1, 3])
def test_inputs_are_not_modified(params, backend, n):
    x0 = initial_state(np.full(n, 0.1), params)
    keep = x0.copy()
    descend(x0, params, backend=backend)
    integrate(x0, 2.0, params, backend=backend)
    np.testing.assert_array_equal(x0, keep)


@pytest.mark.parametrize("backend", BACKENDS_NUMPY_SLOW)
def test_one_params_per_trajectory_equals_separate_runs(backend):
    ps = [GlideParams(CNalpha=c) for c in (0.4, 0.552, 0.8)] + [GlideParams.unstable(), GlideParams(k=1.3)]
    x0 = initial_state(np.deg2rad([3.0, 6.0, 9.0, 2.0, 5.0]))
    mixed = descend(x0, ps, AltitudePeriodicWind(omega=0.4817), backend=backend)
    for k, p in enumerate(ps):
        alone = descend(x0[k], p, AltitudePeriodicWind(omega=0.4817), backend=backend)
        np.testing.assert_allclose(mixed.x_land[k], alone.x_land[0], atol=1e-12)
    assert len({round(float(v), 6) for v in mixed.x_land[:, 3]}) == 5
    with pytest.raises(ValueError, match="one GlideParams per trajectory"):
        descend(x0, ps[:2], backend=backend)
    with pytest.raises(ValueError, match=r"params\[1\] must be a GlideParams"):
        descend(x0[:2], [ps[0], {"k": 1}], backend=backend)


def test_unstable_parachute_saturates_and_lands():
    # C_Nalpha = 0.152 lies below the boundary 0.353: small pitch oscillations grow (the stability
    # tests), but the nonlinear C_N(alpha) caps them: from 30 and 60 deg the swing settles at about
    # 73 deg and every start up to 85 deg lands in calm air.
    p = GlideParams.unstable()
    r = descend(initial_state(np.deg2rad([5.0, 30.0, 60.0, 85.0]), p), p, None, theta_limit=np.deg2rad(89.9))
    assert r.ok.all()
    amp = np.rad2deg(r.max_abs_theta)
    assert amp[0] > 5.0 * 5  # grown from 5 deg
    assert np.all((amp[1:3] > 70.0) & (amp[1:3] < 76.0))


@pytest.mark.parametrize("kwargs,message", [
    ({"dt": 1e-300}, r"max_time / dt = .* more than MAX_STEPS"),
    ({"max_time": 1e20}, r"max_time / dt = 1e\+20 / 0.05 = 2e\+21 steps"),
    ({"z_ground": 1e300}, r"z_ground = 1e\+300"),
])
def test_step_counts_beyond_reason_are_named_errors(kwargs, message):
    with pytest.raises(ValueError, match=message):
        descend(initial_state(0.1), **kwargs)
    if "z_ground" not in kwargs:
        with pytest.raises(ValueError, match="MAX_STEPS"):
            integrate(initial_state(0.1), kwargs.get("max_time", 1.0), dt=kwargs.get("dt", 0.05))


def test_advance_refuses_a_time_that_is_not_a_finite_real():
    from parachute_env.simulate import advance

    x = initial_state(np.array([0.1]))
    for t in (np.nan, np.inf, [np.nan]):
        with pytest.raises(ValueError, match="t must be finite"):
            advance(x, t)
    with pytest.raises(ValueError, match="t must be real"):
        advance(x, 1j)
    with pytest.raises(ValueError, match="n_steps must be <= MAX_STEPS"):
        advance(x, 0.0, n_steps=10**12)


@pytest.mark.parametrize("fields", [[5.7], [True], [np.nan]])
def test_cross_levels_refuses_fields_that_are_not_whole_indices(fields):
    from parachute_env.simulate import cross_levels

    with pytest.raises(ValueError, match=r"fields\[0\] must be an integer"):
        cross_levels(initial_state(0.1), [10.0], fields=fields)


def test_cross_levels_numba_and_numpy_backends_agree():
    """The density uses the compiled crossings, the flow and group maps the numpy ones: the same
    RK4 and the same cubic interpolation inside the step must give the same crossings, including
    trajectories that fail before the last level."""
    from parachute_env.params import GlideParams
    from parachute_env.simulate import cross_levels
    from parachute_env.wind import AltitudePeriodicWind

    theta0 = np.linspace(-1.2, 1.2, 70)  # >= 64 trajectories: the lane-block kernel
    p = GlideParams.unstable()
    x0 = initial_state(theta0, p)
    levels = [5.0, 20.0, 40.0, 59.0]
    wind = AltitudePeriodicWind(amplitude=0.3, omega=0.4817)
    a = cross_levels(x0, levels, p, wind, backend="numba", theta_limit=np.radians(80.0))
    b = cross_levels(x0, levels, p, wind, backend="numpy", theta_limit=np.radians(80.0))
    np.testing.assert_array_equal(a.reached, b.reached)
    np.testing.assert_array_equal(a.status, b.status)
    assert 0 < a.reached[:, -1].sum() < theta0.size  # some reach the last level, some fail first
    np.testing.assert_allclose(a.x, b.x, rtol=0, atol=1e-9)
    np.testing.assert_allclose(a.t, b.t, rtol=0, atol=1e-9)


def test_default_max_time_is_five_straight_glides_from_the_highest_start():
    from parachute_env.simulate import MAX_TIME_FACTOR, default_max_time

    p, slow = GlideParams(), GlideParams(alpha0=np.radians(40.0))
    assert default_max_time(0.0, 60.0, p) == MAX_TIME_FACTOR * 60.0 / np.cos(p.alpha0)
    assert default_max_time([3.0, 1.0, 2.0], 60.0) == 5.0 * 59.0 / np.cos(p.alpha0)  # the highest start
    assert default_max_time(1.0, 60.0, [p, slow]) == 5.0 * 59.0 / np.cos(slow.alpha0)  # the slowest descent
    with pytest.raises(ValueError, match="z_end must lie below the highest start"):
        default_max_time(61.0, 60.0)
    with pytest.raises(ValueError, match="z_start must be finite"):
        default_max_time([np.nan], 60.0)
    with pytest.raises(ValueError, match="params must be a GlideParams, got dict"):
        default_max_time(0.0, 60.0, {"alpha0": 0.4})


def test_descend_and_cross_levels_default_max_time_follows_the_one_rule(monkeypatch):
    """Both take their default max_time from default_max_time, from the highest start (descend:
    over its sequence of params), and a max_time below one straight glide times out."""
    from parachute_env import simulate

    calls = []
    rule = simulate.default_max_time

    def spy(z_start, z_end, params=None):
        calls.append((np.min(z_start), z_end, params))
        return rule(z_start, z_end, params)

    monkeypatch.setattr(simulate, "default_max_time", spy)
    x0 = initial_state(np.radians([0.0, 5.0]))
    both = [GlideParams(), GlideParams(CNalpha=0.6)]
    assert simulate.descend(x0, both).ok.all()
    assert simulate.cross_levels(x0, [30.0, 60.0]).ok.all()
    assert calls == [(x0[:, 5].min(), 60.0, both), (x0[:, 5].min(), 60.0, GlideParams())]
    short = rule(x0[:, 5], 60.0) / simulate.MAX_TIME_FACTOR * 0.95  # under one straight glide
    assert (simulate.descend(x0, max_time=short).status == Status.TIMEOUT).all()


def test_cross_levels_field_of_the_model_is_the_numpy_backend():
    from parachute_env.simulate import cross_levels, cross_levels_field, default_max_time, model_field

    p, wind = GlideParams.unstable(), AltitudePeriodicWind(amplitude=0.3, omega=0.4817)
    x0 = initial_state(np.linspace(-0.8, 0.8, 9), p)
    levels = [5.0, 30.0, 59.0]
    a = cross_levels(x0, levels, p, wind, backend="numpy", theta_limit=np.radians(80.0))
    b = cross_levels_field(model_field(p, wind), x0, levels, max_time=default_max_time(x0[:, 5], 59.0, p),
                           theta_limit=np.radians(80.0))
    for name in ("x", "t", "reached", "status", "max_abs_theta"):
        np.testing.assert_array_equal(getattr(a, name), getattr(b, name))
    assert b.fields == tuple(range(11))


def test_cross_levels_field_carries_augmented_and_complex_states():
    """Extra rows ride along (here the time itself, dc/dt = 1, which must read the crossing
    time); a complex-step start gives the derivative of the crossing along the level."""
    from parachute_env.simulate import cross_levels_field, model_field

    base = model_field()

    def with_clock(t, c):
        return np.concatenate([base(t, c[:11]), np.ones((1, c.shape[1]))])

    x0 = initial_state(np.radians([0.0, 8.0]))
    aug = np.concatenate([x0, np.zeros((2, 1))], axis=1)
    cr = cross_levels_field(with_clock, aug, [20.0, 40.0], max_time=200.0, fields=(0, 11))
    assert cr.ok.all()
    np.testing.assert_allclose(cr.x[..., 1], cr.t, rtol=0, atol=1e-9)  # the clock row, Hermite-interpolated
    h = 1e-20
    cc = cross_levels_field(base, initial_state(np.radians(8.0) + 1j * h), [40.0], max_time=200.0, fields=(0,))
    d = 1e-6
    fd = [cross_levels_field(base, initial_state(np.radians(8.0) + s * d), [40.0], max_time=200.0,
                             fields=(0,)).x[0, 0, 0] for s in (1, -1)]
    assert cc.x.imag[0, 0, 0] / h == pytest.approx((fd[0] - fd[1]) / (2 * d), rel=1e-5)


def test_cross_levels_field_refuses_bad_input_by_name():
    from parachute_env.simulate import cross_levels_field, model_field

    f, x0 = model_field(), initial_state(0.1)
    with pytest.raises(ValueError, match="field must be a callable"):
        cross_levels_field(None, x0, [10.0], max_time=100.0)
    with pytest.raises(ValueError, match=r"S >= 11 states, got \(10,\)"):
        cross_levels_field(f, x0[:10], [10.0], max_time=100.0)
    with pytest.raises(ValueError, match="x0 must be finite"):
        cross_levels_field(f, np.full(11, np.nan), [10.0], max_time=100.0)
    with pytest.raises(ValueError, match=r"fields must be state indices in \[0, 11\)"):
        cross_levels_field(f, x0, [10.0], max_time=100.0, fields=(11,))
    with pytest.raises(ValueError, match="every level must lie below the highest start"):
        cross_levels_field(f, x0, [-1.0], max_time=100.0)
    with pytest.raises(ValueError, match="max_time must be > 0"):
        cross_levels_field(f, x0, [10.0], max_time=-1.0)
    with pytest.raises(ValueError, match="params must be a GlideParams"):
        model_field(params=3)
    with pytest.raises(ValueError, match="wind must be None or a callable"):
        model_field(wind=3)
