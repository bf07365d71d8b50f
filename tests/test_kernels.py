import numba as nb
import numpy as np
import pytest

from parachute_env import GlideParams, _kernels, _math
from parachute_env.dynamics import initial_state
from parachute_env.simulate import SERIAL_BELOW, Status, advance, descend, integrate
from parachute_env.wind import AltitudePeriodicWind, ShearWind, TimePeriodicWind


@nb.njit
def _compiled_sincos(x):
    s, c = np.empty_like(x), np.empty_like(x)
    for i in range(x.size):
        s[i], c[i] = _kernels.sincos(x[i])
    return s, c


@nb.njit
def _compiled_arctan(x):
    out = np.empty_like(x)
    for i in range(x.size):
        out[i] = _kernels.arctan(x[i])
    return out


def _ulps(got, want):
    return np.abs(got - want) / np.spacing(np.maximum(np.abs(want), np.finfo(float).tiny))


def _wide_arguments(rng, n=400_000):
    parts = [rng.uniform(-np.pi, np.pi, n), rng.uniform(-30.0, 30.0, n), rng.uniform(-300.0, 300.0, n),
             rng.uniform(-1e6, 1e6, n), np.exp(rng.uniform(-40.0, 5.0, n)) * rng.choice([-1.0, 1.0], n),
             np.pi / 4 * rng.integers(-400, 400, n) + rng.normal(0.0, 1e-9, n)]  # near the reduction seams
    return np.concatenate(parts)


def test_compiled_sincos_is_within_2_ulp_of_numpy():
    x = _wide_arguments(np.random.default_rng(1))
    s, c = _compiled_sincos(x)
    assert _ulps(s, np.sin(x)).max() <= 2.0
    assert _ulps(c, np.cos(x)).max() <= 2.0
    # Most values are correctly rounded (equal to glibc's, which numpy uses here).
    assert np.mean(s == np.sin(x)) > 0.8 and np.mean(c == np.cos(x)) > 0.8


def test_compiled_arctan_is_within_2_ulp_of_numpy():
    rng = np.random.default_rng(2)
    x = np.concatenate([rng.uniform(-3.0, 3.0, 1_000_000),
                        np.exp(rng.uniform(-700.0, 700.0, 500_000)) * rng.choice([-1.0, 1.0], 500_000),
                        np.array([0.66, np.nextafter(0.66, 1.0), _math._T3P8, np.nextafter(_math._T3P8, 9.0)])])
    assert _ulps(_compiled_arctan(x), np.arctan(x)).max() <= 2.0


def test_compiled_functions_special_values():
    x = np.array([0.0, np.inf, -np.inf, np.nan, 1e-300, -5e-324])
    s, c = _compiled_sincos(x)
    np.testing.assert_array_equal(s, [0.0, np.nan, np.nan, np.nan, 1e-300, -5e-324])
    np.testing.assert_array_equal(c, [1.0, np.nan, np.nan, np.nan, 1.0, 1.0])
    np.testing.assert_array_equal(_compiled_arctan(x), [0.0, np.pi / 2, -np.pi / 2, np.nan, 1e-300, -5e-324])


def test_python_path_is_numpy_exactly():
    x = np.random.default_rng(3).normal(0.0, 10.0, 1000)
    s, c = _math.sincos(x)
    np.testing.assert_array_equal(s, np.sin(x))
    np.testing.assert_array_equal(c, np.cos(x))
    np.testing.assert_array_equal(_math.arctan(x), np.arctan(x))
    z = x + 1e-30j  # complex step: numpy's complex ufuncs, so the derivative survives
    np.testing.assert_array_equal(_math.sincos(z)[0], np.sin(z))
    np.testing.assert_array_equal(_math.sincos(z)[1], np.cos(z))
    np.testing.assert_array_equal(_math.arctan(z), np.arctan(z))
    np.testing.assert_allclose(_math.sincos(z)[0].imag / 1e-30, np.cos(x), rtol=1e-15, atol=0)


@pytest.mark.parametrize("wind", [None, AltitudePeriodicWind(omega=0.4817), TimePeriodicWind(omega=0.3), ShearWind()])
def test_lane_blocks_match_the_numpy_backend(wind):
    # N not a multiple of the lane count, starts spread so that lanes of one block land at
    # different steps, and one lane per block failing early.
    params = GlideParams()
    n = 3 * _kernels.LANES + 5
    x0 = initial_state(np.deg2rad(np.linspace(-12.0, 12.0, n)), params)
    x0[:, 5] -= np.linspace(0.0, 20.0, n)
    x0[::_kernels.LANES, 8] = -3.0
    x0[::_kernels.LANES, 10] = 5.0
    a = descend(x0, params, wind, backend="numba")
    b = descend(x0, params, wind, backend="numpy")
    np.testing.assert_array_equal(a.status, b.status)
    assert np.all(a.status[::_kernels.LANES] == Status.SINGULAR)
    np.testing.assert_allclose(a.x_land, b.x_land, rtol=0, atol=1e-9)
    np.testing.assert_allclose(a.t_land, b.t_land, rtol=0, atol=1e-9)
    np.testing.assert_allclose(a.max_abs_theta, b.max_abs_theta, rtol=0, atol=1e-12)


def test_advance_keeps_per_trajectory_times_and_controls():
    params = GlideParams()
    n = SERIAL_BELOW + 3  # enough for the lane-block kernel (and a partial last block)
    rng = np.random.default_rng(4)
    x0 = initial_state(np.deg2rad(rng.uniform(-5, 5, n)), params)
    t0 = rng.uniform(0.0, 10.0, n)
    control = rng.normal(0.0, 0.01, (n, 2))
    wind = TimePeriodicWind(omega=0.7)
    out = [advance(x0, t0, params, wind, n_steps=200, control=control, backend=b) for b in ("numba", "numpy")]
    for u, v in zip(out[0], out[1]):
        np.testing.assert_allclose(u, v, rtol=0, atol=1e-12)
    assert np.all(out[0].status == Status.RUNNING)


def test_integrate_blocks_with_a_diverging_lane(params):
    n = SERIAL_BELOW + 2
    x0 = initial_state(np.deg2rad(np.linspace(1.0, 9.0, n)), params)
    x0[1, 8] = 150.0  # beyond the divergence limit after the first step
    with pytest.warns(RuntimeWarning, match="1 of"):
        _, a = integrate(x0, 20.0, params, None, record_every=7, backend="numba")
    with pytest.warns(RuntimeWarning, match="1 of"):
        _, b = integrate(x0, 20.0, params, None, record_every=7, backend="numpy")
    assert np.isnan(a[1:, 1]).all() and np.isfinite(a[0, 1]).all()
    np.testing.assert_allclose(a, b, rtol=0, atol=1e-12)


def test_hermite_slope_is_the_derivative_of_the_cubic():
    from parachute_env import _interp

    rng = np.random.default_rng(8)
    y0, m0, y1, m1 = rng.normal(size=4)
    tau = np.linspace(0.0, 1.0, 11)
    h = 1e-20  # complex step: exact to rounding
    cs = _interp.hermite(y0, m0, y1, m1, tau + 1j * h, 0.05).imag / h
    np.testing.assert_allclose(_interp.hermite_slope(y0, m0, y1, m1, tau, 0.05), cs, rtol=1e-12, atol=1e-14)
    # The cubic's end slopes are the step's end derivatives, times dt.
    assert _interp.hermite_slope(y0, m0, y1, m1, 0.0, 0.05) == pytest.approx(0.05 * m0)
    assert _interp.hermite_slope(y0, m0, y1, m1, 1.0, 0.05) == pytest.approx(0.05 * m1)
