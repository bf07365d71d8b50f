"""The field controller's parts (agents.estimation): the Kalman filter against its own theory on
synthetic tracks, the identified law's closed form, the Smith predictor against the env it
predicts, and the identified delay."""

import math

import gymnasium as gym
import numpy as np
import pytest

import parachute_env  # noqa: F401  (registers the envs)
from agents.estimation import EstimatingPredictorCorrector, WindKalman, identified_rows
from parachute_env.guidance import GuidanceController
from parachute_env.wind import ALTITUDE_PERIODIC, CALM


def _track(rng, n, steps, dt, b, sigma):
    """Positions of n parachutes gliding at a constant air velocity in the forecast plus a constant
    departure b (n, 2), measured with noise sigma; the air velocity and forecast as the filter reads them."""
    air = np.tile([0.3, -0.2], (n, 1))
    fwind = np.tile([1.0, 0.0], (n, 1))
    x = np.zeros((n, 2))
    meas = []
    for _ in range(steps + 1):
        meas.append(x + sigma * rng.standard_normal((n, 2)))
        x = x + dt * (air + fwind + b)
    return air, fwind, meas


def test_the_filter_errors_match_its_covariance_on_the_model_it_assumes():
    """Linear-Gaussian model, constant departure: the filter's posterior std is the true error std
    (its normalised squared error averages 1 over 2000 tracks, within sampling), and the departure
    converges as the regression slope's closed form says: std(b) ~ sigma sqrt(12 / N^3) / dt."""
    rng = np.random.default_rng(7)
    n, steps, dt, sigma = 2000, 60, 0.5, 0.5
    b = rng.normal(0.0, 0.3, (n, 2))
    air, fwind, meas = _track(rng, n, steps, dt, b, sigma)
    kf = WindKalman(n, dt, sigma, None, 0.0, 0.0)
    rows = np.arange(n)
    kf.start(rows, meas[0], air, fwind)
    for m in meas[1:]:
        kf.step(rows, m, air, fwind, None, np.zeros(n))
    err = kf.departure - b
    nees = np.mean(err[:, 0] ** 2 / kf.P[:, 2, 2])
    assert abs(nees - 1.0) < 0.1, nees
    # Least squares of a line through N + 1 equally spaced fixes (the prior on b is broad).
    slope_std = sigma * math.sqrt(12.0 / ((steps + 1) * ((steps + 1) ** 2 - 1))) / dt
    assert np.std(err[:, 0]) == pytest.approx(slope_std, rel=0.1)


def test_the_wind_measurement_along_the_forecast_pins_that_component_only():
    """With an exact along-wind measurement the along component of b is known at once; the cross
    component still converges only from the positions."""
    rng = np.random.default_rng(8)
    n, dt = 500, 0.5
    b = np.column_stack([np.full(n, 0.2), np.full(n, -0.25)])
    air, fwind, meas = _track(rng, n, 3, dt, b, 0.5)
    kf = WindKalman(n, dt, 0.5, 1e-6, 0.0, 0.0)
    rows = np.arange(n)
    kf.start(rows, meas[0], air, fwind)
    for m in meas[1:]:
        kf.step(rows, m, air, fwind, np.full(n, 1.2), np.zeros(n))  # the forecast 1 plus the departure 0.2
    np.testing.assert_allclose(kf.departure[:, 0], 0.2, atol=1e-3)
    assert np.std(kf.departure[:, 1] - b[:, 1]) > 0.05


def test_the_identified_law_blows_the_mean_wind_vector():
    """m_f d_f + b: a departure along the forecast adds to its mean, one across turns it by atan(b / m)."""
    wp = np.array([[1.0, 0.1, 0.2, 0.3, 0.5], [1.0, 0.1, 0.2, 0.3, 0.5], [0.0, 0.0, 0.0, 0.0, 0.0]])
    codes = np.array([ALTITUDE_PERIODIC, ALTITUDE_PERIODIC, CALM])
    d = 0.5
    dep = np.array([[0.2 * math.cos(d), 0.2 * math.sin(d)], [-0.4 * math.sin(d), 0.4 * math.cos(d)], [0.0, -0.3]])
    c, w = identified_rows(codes, wp, dep)
    np.testing.assert_allclose(w[0], [1.2, 0.1, 0.2, 0.3, 0.5], atol=1e-12)
    np.testing.assert_allclose(w[1, [0, -1]], [math.hypot(1.0, 0.4), d + math.atan(0.4)], atol=1e-12)
    np.testing.assert_allclose(w[1, 1:4], wp[1, 1:4])
    assert c[2] == ALTITUDE_PERIODIC and w[2, 1] == 0.0
    np.testing.assert_allclose(w[2, [0, -1]], [0.3, -math.pi / 2], atol=1e-12)


DELAY_1 = {"actuator": {"time_constant": 0.0, "delay": 0.5, "rate_limit": math.inf}}


def _vec(config, n=6):
    return gym.make_vec("ParachuteGlide-v0", num_envs=n, vectorization_mode="vector_entry_point", config=config)


def test_the_smith_predictor_predicts_the_state_its_command_meets():
    """A declared delay of one control step: the observation the controller steers on at step k is
    its model's prediction of the observation at step k + 1, which the env then shows (the exact
    model, its trim not identified; only the float32 rounding of the observations and the filtered
    position differ)."""
    envs = _vec(DELAY_1)
    ctl = EstimatingPredictorCorrector(envs.unwrapped.config, delays=(0,), trim_memory=None)  # the exact model
    obs, info = envs.reset(seed=list(range(60000, 60006)))
    ctl.on_reset(info)
    predicted = None
    for k in range(40):
        if predicted is not None:
            np.testing.assert_allclose(predicted[:, :9], obs[:, :9], atol=2e-5)
            np.testing.assert_allclose(predicted[:, 11:], obs[:, 11:], atol=2e-5)
        act = ctl(obs)
        predicted = ctl._guided.copy()
        obs, *_ = envs.step(act)


def _misses(controller, config, seeds):
    envs = _vec(config, len(seeds))
    obs, info = envs.reset(seed=list(seeds))
    if hasattr(controller, "on_reset"):
        controller.on_reset(info)
    miss = np.full(len(seeds), np.nan)
    for _ in range(400):
        obs, _, term, trunc, info = envs.step(controller(obs))
        end = (term | trunc) & np.isnan(miss)
        miss[end] = info["miss_distance"][end]
        if not np.isnan(miss).any():
            break
    return miss


def test_an_undeclared_delay_is_identified_and_flown_out():
    """The nominal task declares no delay; the env delays every command by one control step. The
    plain guidance law misses by L's; the controller picks the one-step candidate for every
    parachute and lands as it does without the delay (within 0.05 L)."""
    nominal = _vec(None).unwrapped.config
    seeds = range(60100, 60106)
    ctl = EstimatingPredictorCorrector(nominal, delays=(0, 1, 2))
    delayed = _misses(ctl, DELAY_1, seeds)
    assert (ctl._which == 1).all()
    clean = _misses(EstimatingPredictorCorrector(nominal, delays=(0, 1, 2)), None, seeds)
    assert np.median(delayed) <= np.median(clean) + 0.05
    assert np.median(_misses(GuidanceController(nominal), DELAY_1, seeds)) > 1.0


@pytest.mark.parametrize("kwargs, culprit", [({"bias_noise": -1.0}, "bias_noise"), ({"delay_memory": 1.0}, "delay_memory"),
                                             ({"delays": (0, 0)}, "delays"), ({"delays": (-1,)}, "delays"),
                                             ({"max_offset": 0.0}, "max_offset"), ({"filtered_inputs": 1}, "filtered_inputs")])
def test_bad_settings_are_refused_by_name(kwargs, culprit):
    with pytest.raises(ValueError, match=culprit):
        EstimatingPredictorCorrector(**kwargs)


def test_the_trim_is_identified_from_the_angle_of_attack():
    """The env's parachutes trim at alpha0 = 22.5 deg, the model's at 25 deg: 80 steps into the
    descent the identified alpha0 lies within 0.015 rad of the truth at the median (the deadband is
    0.01) and nearer it than the model's on average; with the model's own parachute every one stays
    within 0.015 of it."""
    nominal = _vec(None).unwrapped.config
    true = 0.9 * nominal["params"].alpha0
    for config, expected in (({"params_ranges": {"alpha0": (true, true)}}, true), (None, nominal["params"].alpha0)):
        envs = _vec(config, 8)
        ctl = EstimatingPredictorCorrector(nominal)
        obs, info = envs.reset(seed=list(range(60200, 60208)))
        ctl.on_reset(info)
        for _ in range(80):
            obs, *_ = envs.step(ctl(obs))
        err = np.abs(ctl.alpha0 - expected)
        if expected == nominal["params"].alpha0:
            assert np.all(err < 0.015), ctl.alpha0
        else:
            assert np.median(err) < 0.015, ctl.alpha0
            assert abs(ctl.alpha0.mean() - expected) < abs(ctl.alpha0.mean() - nominal["params"].alpha0), ctl.alpha0


class _ArrayGain(EstimatingPredictorCorrector):
    """The fixed observer weight handed back as one weight per parachute and column."""

    def _observer_gain(self, rows, innovation):
        return np.full_like(innovation, self.blend)


class _UnitGain(EstimatingPredictorCorrector):
    """An observer that takes every measurement as it comes (a weight of 1), through the method."""

    def _observer_gain(self, rows, innovation):
        return np.ones_like(innovation)


def test_the_observer_gain_is_the_one_the_estimates_take_and_filtered_inputs_read_them():
    """The observer's gain is one method: a weight per parachute and column equal to the fixed one
    gives the same commands bit for bit, and one of 1 those of ``blend=1`` (no observer: the
    measurements as they come) to round-off;
    ``filtered_inputs`` (the wind filter and the trim identification on the observer's estimates)
    changes the commands under observation noise."""
    noisy = {"sensor_noise": {"attitude": 0.01, "air_velocity": 0.01}}

    def commands(cls=EstimatingPredictorCorrector, **kw):
        envs = _vec(noisy)
        ctl = cls(_vec(None).unwrapped.config, **kw)
        obs, info = envs.reset(seed=list(range(60300, 60306)))
        ctl.on_reset(info)
        out = []
        for _ in range(30):
            out.append(np.asarray(ctl(obs), dtype=np.float64))
            obs, *_ = envs.step(out[-1])
        return np.array(out)

    fixed = commands()
    np.testing.assert_array_equal(commands(_ArrayGain), fixed)
    raw = commands(blend=1.0)
    assert np.abs(raw - fixed).max() > 1e-3
    np.testing.assert_allclose(commands(_UnitGain), raw, rtol=0, atol=1e-5)  # float32 commands
    assert np.abs(commands(filtered_inputs=True) - fixed).max() > 1e-6
