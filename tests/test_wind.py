import numpy as np
import pytest

from parachute_env.dynamics import evaluate_wind
from parachute_env.wind import AltitudePeriodicWind, ShearWind, TimePeriodicWind


def test_paper_defaults():
    z = np.array([0.0, 10.0, 35.0])
    V = AltitudePeriodicWind()(np.zeros(3), z, 0.0)[0]
    np.testing.assert_allclose(V, 1 + 0.1 * np.sin(0.1 * z), rtol=1e-15)
    V = ShearWind()(np.array([0.0, 10.0]), np.array([20.0, 50.0]), 0.0)[0]
    np.testing.assert_allclose(V, 0.23 * (1 + 0.03 * np.array([0.0, 10.0])) * (60 - np.array([20.0, 50.0])) ** 0.7)


@pytest.mark.parametrize("wind", [AltitudePeriodicWind(omega=0.4817, phase=0.3), TimePeriodicWind(omega=2.0),
                                  ShearWind()])
def test_partial_derivatives_match_finite_differences(wind):
    rng = np.random.default_rng(2)
    x1, z1, t = rng.uniform(-5, 30, 20), rng.uniform(1, 55, 20), 3.7
    V, dx, dz, dt = wind(x1, z1, t)
    h = 1e-6
    np.testing.assert_allclose(dx, (wind(x1 + h, z1, t)[0] - wind(x1 - h, z1, t)[0]) / (2 * h), atol=1e-7)
    np.testing.assert_allclose(dz, (wind(x1, z1 + h, t)[0] - wind(x1, z1 - h, t)[0]) / (2 * h), atol=1e-7)
    np.testing.assert_allclose(dt, (wind(x1, z1, t + h)[0] - wind(x1, z1, t - h)[0]) / (2 * h), atol=1e-7)


def test_shear_is_zero_at_and_below_ground_and_finite_above():
    w = ShearWind()
    out = w(np.array([0.0, 3.0, 3.0]), np.array([60.0, 61.0, 60.0 - 1e-12]), 0.0)
    assert all(np.all(np.isfinite(o)) for o in out)
    assert np.all(np.array(out)[:, :2] == 0.0)
    assert out[2][2] < -1e2  # gradient grows like (60 - z1)^-0.3 near the ground


def test_outputs_broadcast_like_x1():
    for w in (AltitudePeriodicWind(), TimePeriodicWind(), ShearWind()):
        out = w(np.zeros((3, 4)), np.full((3, 4), 5.0), 1.0)
        assert all(o.shape == (3, 4) for o in out)


@pytest.mark.parametrize("cls,kw,name", [
    (AltitudePeriodicWind, {"omega": np.nan}, "omega must be finite"),
    (TimePeriodicWind, {"mean": np.inf}, "mean must be finite"),
    (ShearWind, {"exponent": 0.0}, "exponent must be > 0"),
    (ShearWind, {"scale": "x"}, "scale must be a real number"),
])
def test_bad_parameters(cls, kw, name):
    with pytest.raises(ValueError, match=name):
        cls(**kw)


def test_custom_wind_returning_nan_is_caught():
    def bad(x1, z1, t):
        return np.full_like(x1, np.nan), 0.0, 0.0, 0.0
    with pytest.raises(ValueError, match="non-finite V_w"):
        evaluate_wind(bad, np.zeros(3), np.zeros(3), 0.0)
    with pytest.raises(ValueError, match="must return"):
        evaluate_wind(lambda x1, z1, t: 1.0, np.zeros(3), np.zeros(3), 0.0)
    # A wrong shape or dtype is named, not a numpy broadcasting error or a silent cast.
    with pytest.raises(ValueError, match=r"dV_w/dz1 of shape \(2,\), which does not broadcast to the positions' shape \(3,\)"):
        evaluate_wind(lambda x1, z1, t: (x1, 0.0, np.zeros(2), 0.0), np.zeros(3), np.zeros(3), 0.0)
    with pytest.raises(ValueError, match="V_w of dtype complex128, not real numbers"):
        evaluate_wind(lambda x1, z1, t: (x1 + 1j, 0.0, 0.0, 0.0), np.zeros(3), np.zeros(3), 0.0)
    with pytest.raises(ValueError, match="dV_w/dt of dtype <U1"):
        evaluate_wind(lambda x1, z1, t: (x1, 0.0, 0.0, "a"), np.zeros(3), np.zeros(3), 0.0)


@pytest.mark.parametrize("cls", [AltitudePeriodicWind, TimePeriodicWind])
def test_phase_beyond_the_compiled_sine_range_is_refused(cls):
    from parachute_env.wind import MAX_PHASE

    assert MAX_PHASE == 1e6
    for phase in (1e20, -2e6):
        with pytest.raises(ValueError, match=r"\|phase\| must be <= MAX_PHASE"):
            cls(phase=phase)
    assert cls(phase=-1e6).phase == -1e6  # the bound itself is allowed
