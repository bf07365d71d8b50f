"""The sensor side of the uncertain world: what the wind columns hold (config["wind_columns"]),
a per-episode wind direction (config["wind_direction_range"]) and the told wind forecast
(config["wind_forecast_error"], info["wind_forecast"]), and the compiled sensor model's
reproducibility. Each key is off by default, and the default configs fly bit for bit as before."""

import copy
import dataclasses
import math
import pickle

import gymnasium as gym
import numpy as np
import pytest
from scipy import stats

import parachute_env  # noqa: F401  (registers the ids)
from parachute_env.dynamics import PSI, X1, Y1, Z1, initial_state
from parachute_env.envs.task import FORECAST_KEYS, INFO_KEYS, TRUTH_KEYS, GlideTask, forecast_of, make_config
from parachute_env.simulate import descend
from parachute_env.wind import AltitudePeriodicWind, ShearWind, TimePeriodicWind, forecast_wind, kernel_row

from _helpers import assert_flies_the_pins, fly_in_lockstep, vec_env as _vec

FULL_NOISE = {"attitude": (0.01, 0.02, 0.03), "air_velocity": 0.02, "rates": (0.005, 0.01), "position": (0.3, 0.5),
              "height": 0.2, "wind": (0.05, 0.01), "position_bias": 0.02, "ground_velocity": (0.04, 0.06)}
ERRORS = {"mean": 0.1, "amplitude": 0.05, "omega": 0.02, "phase": 0.3, "direction": 0.2}


def _rot(beta, x, y):
    c, s = math.cos(beta), math.sin(beta)
    return c * x - s * y, s * x + c * y


# --- 1. defaults unchanged -------------------------------------------------------------------------

def test_default_values_of_the_new_keys_are_bit_identical():
    """The pins of tests/_helpers.py (recorded before any of these keys existed)."""
    env = gym.make("ParachuteGlide-v0", config={"wind_columns": "true", "wind_direction_range": None,
                                                "wind_forecast_error": None})
    assert_flies_the_pins(env)
    assert np.array_equal(env.observation_space.low, gym.make("ParachuteGlide-v0").observation_space.low)


# --- 2. the wind columns ---------------------------------------------------------------------------

def _flight(config, n=48, steps=60, seed=0):
    """obs, true obs, true wind rows, told forecasts, over an uncontrolled flight (steps + 1, n, ...)."""
    env = _vec({**config, "info_truth": True}, n)
    obs, info = env.reset(seed=seed)
    out = [(obs.astype(np.float64), info["true_obs"].astype(np.float64))]
    wind, fc = info["true_wind"], info.get("wind_forecast")
    for _ in range(steps):
        obs, _, term, trunc, info = env.step(np.zeros((n, 2), np.float32))
        assert not (term | trunc).any()  # no autoreset inside the window
        assert env.single_observation_space.contains(obs[0])
        out.append((obs.astype(np.float64), info["true_obs"].astype(np.float64)))
    meas, truth = (np.array(a) for a in zip(*out))
    return meas, truth, wind, fc


def test_estimated_wind_without_noise_is_the_true_wind_along_the_forecast_direction():
    """Ground velocity minus air velocity is the wind vector: projected on the told direction chi_f
    it is V_w cos(chi - chi_f) to round-off; the shear column is the finite difference of
    successive estimates over the height change, and at reset the forecast's shear."""
    cfg = {"wind_columns": "estimated", "wind_direction_range": (-math.pi, math.pi),
           "wind_forecast_error": {"direction": 0.5}}
    meas, truth, wind, fc = _flight(cfg)
    cos = np.cos(wind[:, 5] - fc[:, 5])
    assert np.abs(wind[:, 5] - fc[:, 5]).max() > 0.3  # the directions do differ
    np.testing.assert_allclose(meas[:, :, 12], truth[:, :, 12] * cos, rtol=0, atol=2e-6)
    # every other column is the exact observation
    others = [c for c in range(14) if c not in (12, 13)]
    assert np.array_equal(meas[:, :, others], truth[:, :, others])
    # shear: the forecast's (here the truth's: only its direction is off) at reset, then differences
    np.testing.assert_allclose(meas[0, :, 13], truth[0, :, 13], rtol=0, atol=1e-7)
    est, h = truth[:, :, 12] * cos, truth[:, :, 11]
    fd = -np.diff(est, axis=0) / np.diff(h, axis=0)
    np.testing.assert_allclose(meas[1:, :, 13], fd, rtol=0, atol=5e-5)
    # ... which is the shear (times the projection) at the mid height, to O(dz^2)
    mid = 0.5 * (truth[1:, :, 13] + truth[:-1, :, 13]) * cos
    assert np.abs(meas[1:, :, 13] - mid).max() < 1e-4


def test_estimated_wind_noise_is_the_gnss_and_air_data_noise():
    """With GNSS velocity noise g (per axis), isotropic air-velocity noise a (u, v, w) and the
    estimate's own noise w, the estimate's error along any horizontal direction has std
    sqrt(g^2 + a^2 + w^2) (a rotation keeps an isotropic noise isotropic) and mean 0: within 5
    standard errors over 48 x 61 estimates; the estimate stays inside the space."""
    g, a, w = 0.05, 0.03, 0.02
    cfg = {"wind_columns": "estimated", "wind_direction_range": (0.0, 2 * math.pi),
           "sensor_noise": {"ground_velocity": g, "air_velocity": a, "wind": (w, 0.0)}}
    meas, truth, wind, fc = _flight(cfg, seed=3)
    assert np.array_equal(wind[:, 5], fc[:, 5])  # no forecast error: the told direction is the truth
    err = (meas[:, :, 12] - truth[:, :, 12]).ravel()
    sigma, m = math.sqrt(g * g + a * a + w * w), err.size
    assert abs(err.std() - sigma) < 5 * sigma / math.sqrt(2 * m)
    assert abs(err.mean()) < 5 * sigma / math.sqrt(m)
    assert stats.kstest(err / sigma, "norm").pvalue > 1e-3


def test_no_wind_columns():
    env = gym.make("ParachuteGlide-v0", config={"wind_columns": "none", "sensor_noise": {"wind": 0.5, "height": 0.1}})
    assert np.array_equal(env.observation_space.low[12:], [0, 0])
    assert np.array_equal(env.observation_space.high[12:], [0, 0])
    assert np.array_equal(env.observation_space.low[:12], gym.make("ParachuteGlide-v0").observation_space.low[:12])
    obs, _ = env.reset(seed=0)
    for _ in range(20):
        assert np.array_equal(obs[12:], [0.0, 0.0]) and env.observation_space.contains(obs)
        obs, *_ = env.step(np.zeros(2, np.float32))
    # the rest of the observation is that of the true columns' env
    plain = gym.make("ParachuteGlide-v0", config={"wind_columns": "true"})
    a, _ = plain.reset(seed=5)
    b, _ = gym.make("ParachuteGlide-v0", config={"wind_columns": "none"}).reset(seed=5)
    assert np.array_equal(a[:12], b[:12]) and a[12] != 0.0


# --- 3. the wind's direction ---------------------------------------------------------------------

def test_direction_draws_are_uniform():
    """KS test of 1000 sub-envs' drawn directions against U[lo, hi]; without a forecast error the
    told forecast is the episode's wind, its direction included."""
    lo, hi = -1.0, 2.5
    env = _vec({"wind_direction_range": (lo, hi), "info_truth": True}, 1000)
    _, info = env.reset(seed=50)
    chi = info["true_wind"][:, 5]
    assert lo <= chi.min() and chi.max() <= hi
    assert stats.kstest(chi, stats.uniform(loc=lo, scale=hi - lo).cdf).pvalue > 1e-3
    assert np.array_equal(info["wind_forecast"], info["true_wind"])
    assert np.array_equal(info["wind_forecast"][:, :5], np.tile(forecast_of(env.unwrapped.config)[:5], (1000, 1)))
    assert [w.direction for w in env.unwrapped.winds] == chi.tolist()


def test_a_rotated_problem_flies_the_rotated_trajectory():
    """Wind and start rotated together by beta about the vertical: positions and targets rotate,
    yaw grows by beta, everything else (attitude, air velocity, rates, height, the wind columns,
    true and estimated) is unchanged, step after step under the same actions."""
    beta = 1.1
    wind = AltitudePeriodicWind(amplitude=0.3, omega=0.3)
    cfg = make_config(wind_columns="estimated")
    tasks = [GlideTask(cfg, 1) for _ in range(2)]
    target = np.array([-20.0, 6.0])
    for task, b in zip(tasks, (0.0, beta)):
        task.reset(np.array([0]), [np.random.default_rng(0)],
                   [{"theta0": 0.1, "wind": dataclasses.replace(wind, direction=b), "target": _rot(b, *target)}])
        x, y = task.X[0, X1], task.X[0, Y1]
        task.X[0, X1], task.X[0, Y1] = _rot(b, x, y)
        task.X[0, PSI] += b
    a, r = tasks
    assert r.forecast[0, 5] == beta
    rng = np.random.default_rng(2)
    for _ in range(80):
        act = rng.uniform(-1, 1, (1, 2))
        oa, orr = a.step(act).obs[0], r.step(act).obs[0]
        np.testing.assert_allclose(_rot(beta, a.X[0, X1], a.X[0, Y1]), (r.X[0, X1], r.X[0, Y1]), rtol=0, atol=1e-9)
        np.testing.assert_allclose(r.X[0, PSI] - a.X[0, PSI], beta, rtol=0, atol=1e-11)
        same = [0, 1, 5, 6, 7, 8, 9, 10]  # theta, phi, z1, u, v, w, p, q
        np.testing.assert_allclose(r.X[0, same], a.X[0, same], rtol=0, atol=1e-9)
        np.testing.assert_allclose(orr[[0, 1, 4, 5, 6, 7, 8, 11, 12, 13]], oa[[0, 1, 4, 5, 6, 7, 8, 11, 12, 13]],
                                   rtol=0, atol=2e-5)
        np.testing.assert_allclose(_rot(beta, oa[9], oa[10]), orr[9:11], rtol=0, atol=1e-4)
        np.testing.assert_allclose([math.sin(math.atan2(oa[2], oa[3]) + beta),
                                    math.cos(math.atan2(oa[2], oa[3]) + beta)], orr[2:4], rtol=0, atol=1e-6)
    assert abs(oa[2]) > 0.01  # the parachute turned: the check saw more than a straight glide


def test_the_drift_point_rotates_with_the_wind():
    """The target disc's centre for a wind with direction chi is where the steady glide flown
    along that wind (drop yaw chi, the directed-wind kernel) lands, less its own run along the
    wind: the direction-0 centre rotated by chi."""
    chi = 2.0
    wind = AltitudePeriodicWind(amplitude=0.3, omega=0.4)
    cfg = make_config(wind=wind)
    task = GlideTask(cfg, 2)
    task.set_rows([0, 1], wind=[wind, dataclasses.replace(wind, direction=chi)])
    centers, ok, _ = task._drift_points(np.array([0, 1]))
    assert ok.all()
    x0 = initial_state(0.0, cfg["params"])
    x0[X1], x0[Y1] = _rot(chi, x0[X1], 0.0)
    x0[PSI] = chi
    r = descend(x0[None, :], cfg["params"], [dataclasses.replace(wind, direction=chi)], z_ground=cfg["z_ground"],
                dt=cfg["substep_dt"], backend="numba")
    run = (cfg["z_ground"] - initial_state(0.0, cfg["params"])[Z1]) * cfg["params"].glide_ratio
    expected = r.x_land[0, [X1, Y1]] - run * np.array([math.cos(chi), math.sin(chi)])
    np.testing.assert_allclose(centers[1], expected, rtol=0, atol=1e-8)
    assert np.hypot(*(centers[1] - centers[0])) > 10.0  # it did move


def test_targets_are_placed_in_the_rotated_disc():
    """Drawn targets lie in the disc of radius target_radius * R around the rotated drift point,
    and with target_reachable the guidance probe (which knows the wind's direction) moves them by its own
    error only, as for the wind along +x1 (a probe blind to the direction would miss by many L)."""
    cfg = {"wind_direction_range": (0.5, 5.5), "info_truth": True}
    env = _vec(cfg, 64)
    env.reset(seed=8)
    task = env.unwrapped._task
    centers, ok, _ = task._drift_points(np.arange(64))
    assert ok.all()
    radius = env.unwrapped.config["target_radius"] * task.reach
    assert (np.hypot(*(task.target - centers).T) <= radius + 1e-9).all()
    base, _, _ = GlideTask(make_config(), 1)._drift_points(np.array([0]))
    assert np.median(np.hypot(*(task.target - base[0]).T)) > radius  # not the unrotated disc
    moves = {}
    for direction in ((0.0, 0.0), (0.5, 5.5)):
        c = {"wind_direction_range": direction, "target_reachable": True}
        plain, probed = _vec({**c, "target_reachable": False}, 24), _vec(c, 24)
        plain.reset(seed=30)
        probed.reset(seed=30)
        moves[direction] = np.hypot(*(probed.unwrapped._task.target - plain.unwrapped._task.target).T)
    assert np.median(moves[(0.5, 5.5)]) < 1.0
    assert np.median(moves[(0.5, 5.5)]) < 3 * np.median(moves[(0.0, 0.0)]) + 0.2


# --- 4. the told forecast ------------------------------------------------------------------------

def test_forecast_errors_have_the_configured_law():
    """Forecast minus truth, per field over 1500 sub-envs: mean within 5 standard errors of 0,
    std within 5 standard errors of the configured one, KS against the normal law (p > 1e-3), the
    fields independent (|Spearman rho| < 0.12); the undrawn fields exact; the start draws (theta0,
    target, the wind) those of the config without the key."""
    base = {"wind_omega_range": (0.05, 0.6), "wind_amplitude_range": (0.0, 0.3), "wind_phase_range": (0.0, 6.0),
            "wind_direction_range": (0.0, 6.0), "info_truth": True}
    n = 1500
    env, plain = _vec({**base, "wind_forecast_error": ERRORS}, n), _vec(base, n)
    _, info = env.reset(seed=7)
    _, pinfo = plain.reset(seed=7)
    assert np.array_equal(info["true_wind"], pinfo["true_wind"])
    assert np.array_equal(info["true_state"], pinfo["true_state"])
    assert np.array_equal(env.unwrapped.targets, plain.unwrapped.targets)
    err = info["wind_forecast"] - info["true_wind"]
    assert np.array_equal(err[:, 0], np.zeros(n))  # the kind of wind is known
    cols = {"mean": 1, "amplitude": 2, "omega": 3, "phase": 4, "direction": 5}
    for field, col in cols.items():
        e, s = err[:, col], ERRORS[field]
        assert abs(e.mean()) < 5 * s / math.sqrt(n), field
        assert abs(e.std() - s) < 5 * s / math.sqrt(2 * n), field
        assert stats.kstest(e / s, "norm").pvalue > 1e-3, field
    rho = stats.spearmanr(err[:, 1:]).statistic
    assert np.abs(rho - np.eye(5)).max() < 0.12
    # a partial spec: the other fields are told exactly
    one = _vec({**base, "wind_forecast_error": {"omega": 0.05}}, 200)
    _, info = one.reset(seed=7)
    err = info["wind_forecast"] - info["true_wind"]
    assert np.array_equal(err[:, [0, 1, 2, 4, 5]], np.zeros((200, 5))) and err[:, 3].std() > 0.03


def test_forecast_is_in_every_info_and_constant_over_the_episode():
    env = gym.make("ParachuteGlide-v0", config={"wind_forecast_error": ERRORS, "info_truth": True})
    _, info = env.reset(seed=3)
    assert tuple(info) == INFO_KEYS + FORECAST_KEYS + TRUTH_KEYS
    told = info["wind_forecast"]
    assert told.dtype == np.float64 and told.shape == (6,)
    for _ in range(5):
        _, _, _, _, info = env.step(np.zeros(2, np.float32))
        assert np.array_equal(info["wind_forecast"], told)
    wind = forecast_wind(told)
    assert isinstance(wind, AltitudePeriodicWind) and np.array_equal(kernel_row(wind), told)
    _, info2 = env.reset()  # the next episode: its own draw
    assert not np.array_equal(info2["wind_forecast"], told)
    assert np.array_equal(info2["true_wind"], info["true_wind"])  # the wind itself is fixed
    assert tuple(gym.make("ParachuteGlide-v0").reset(seed=0)[1]) == INFO_KEYS


def test_shear_wind_forecast_fields():
    cfg = {"wind": ShearWind(scale=0.05), "wind_forecast_error": {"scale": 0.02, "x_gradient": 0.001, "direction": 0.1},
           "info_truth": True}
    _, info = _vec(cfg, 300).reset(seed=1)
    err = info["wind_forecast"] - info["true_wind"]
    assert np.array_equal(err[:, [0, 3, 4]], np.zeros((300, 3)))  # exponent, z_ground exact
    np.testing.assert_allclose(err[:, [1, 2, 5]].std(axis=0), [0.02, 0.001, 0.1], rtol=0.25)


def test_forecast_wind_round_trip():
    rng = np.random.default_rng(0)
    winds = [None, AltitudePeriodicWind(), TimePeriodicWind(mean=-0.3, amplitude=0.2, omega=1.5, phase=2.0,
                                                             direction=-0.7), ShearWind(direction=3.0)]
    for _ in range(20):
        cls = [AltitudePeriodicWind, TimePeriodicWind][rng.integers(2)]
        winds.append(cls(*rng.normal(size=5)))
    for w in winds:
        row = kernel_row(w)
        assert row.shape == (6,) and row.dtype == np.float64
        assert forecast_wind(row) == w
        assert np.array_equal(kernel_row(forecast_wind(row)), row)
    assert forecast_of({"wind": ShearWind()}).tolist() == kernel_row(ShearWind()).tolist()
    assert np.array_equal(forecast_of(), kernel_row(AltitudePeriodicWind()))
    # without error the told forecast is the config's wind
    w = TimePeriodicWind(direction=0.4)
    _, info = gym.make("ParachuteGlide-v0", config={"wind": w, "wind_forecast_error": {}}).reset(seed=0)
    assert np.array_equal(info["wind_forecast"], forecast_of({"wind": w}))
    for bad, match in (([1.0, 2.0], "6 real numbers"), ([7, 0, 0, 0, 0, 0], "code"),
                       ([1, 0, 0, math.nan, 0, 0], "finite"), ([3, 1, 0, -1, 60, 0], "exponent")):
        with pytest.raises(ValueError, match=match):
            forecast_wind(bad)
    with pytest.raises(ValueError, match="kernel row"):
        kernel_row(lambda x1, z1, t: (1.0, 0.0, 0.0, 0.0))
    with pytest.raises(ValueError, match="forecast_of"):
        forecast_of({"wind": lambda x1, z1, t: (1.0, 0.0, 0.0, 0.0)})


# --- 5. reproducibility -------------------------------------------------------------------------

FIELD = {"params_ranges": {"CT0": (0.63, 0.77), "k": (0.9, 1.1)}, "sensor_noise": FULL_NOISE,
         "wind_columns": "estimated", "wind_direction_range": (0.0, 2 * math.pi), "wind_forecast_error": ERRORS,
         "wind_omega_range": (0.05, 0.6), "info_truth": True}


@pytest.mark.parametrize("mode", ["NextStep", "SameStep"])
def test_vector_env_measures_as_the_single_envs_with_everything_on(mode):
    """Sub-env i of a vector env reset with seed s measures, tells its forecast and draws its wind
    as the single env reset with seed s + i, bit for bit, across autoresets and blocks of draws."""
    n = 3
    cfg = {**FIELD, "max_episode_steps": 50}

    def forecast(i, info, vinfo):  # (at a "SameStep" end, vinfo is the final info)
        assert np.array_equal(info["wind_forecast"], vinfo["wind_forecast"][i])

    def after(i, info, vinfo):
        forecast(i, info, vinfo)
        assert np.array_equal(info["true_obs"], vinfo["true_obs"][i])

    ends = fly_in_lockstep(cfg, n, mode, 40, 130, at_reset=forecast, at_step=forecast, after=after)
    assert ends >= 2 * n


def test_parallel_sensor_kernels_measure_as_the_serial_ones():
    """A batch measured and refilled by the parallel kernels (what a task of 2048 parachutes or
    more uses) and the same batch by the serial ones: the same bits, step after step."""
    from parachute_env.envs import _sensor_kernels as sk
    cfg = make_config({k: v for k, v in FIELD.items() if k != "info_truth"})
    tasks = [GlideTask(cfg, 160) for _ in range(2)]
    tasks[0]._measure_kernel = sk.measure_parallel
    assert tasks[1]._measure_kernel is sk.measure_serial
    for task in tasks:
        task.reset(np.arange(160), [np.random.default_rng(s) for s in range(160)], [None] * 160)
    assert np.array_equal(tasks[0].observe(), tasks[1].observe())
    rng = np.random.default_rng(0)
    for _ in range(40):
        a = rng.uniform(-1, 1, (160, 2))
        assert np.array_equal(tasks[0].step(a).obs, tasks[1].step(a).obs)
    # the refill kernels: the same draws from copies of the same generators
    t = tasks[0]
    rows = np.arange(0, 160, 3)
    out = []
    for kernel in (sk.refill_serial, sk.refill_parallel):
        gens = copy.deepcopy(t._noise_rngs)
        from numba.typed import List
        Z, cur, spent = np.zeros_like(t._Z), t._cur.copy(), np.ones(160, dtype=bool)
        kernel(List(gens), rows, Z, cur, spent, t._cs)
        out.append(Z)
        assert (cur[rows] == 0).all() and not spent[rows].any() and spent[1]
    assert np.array_equal(out[0], out[1]) and np.abs(out[0][rows]).max() > 0


def test_copies_replay_the_sensors():
    """copy_rows (a planner's rollouts), deepcopy and pickle carry the noise streams, blocks,
    biases and last wind estimates: the copies measure as the original would."""
    cfg = {k: v for k, v in FIELD.items() if k != "info_truth"}
    env = gym.make("ParachuteGlide-v0", config=cfg)
    env.reset(seed=2)
    for _ in range(21):  # into the second block of draws
        env.step(np.zeros(2, np.float32))
    src = env.unwrapped._task
    dup = GlideTask(env.unwrapped.config, 1)
    dup.copy_rows(src, np.array([0]))
    clones = [copy.deepcopy(env), pickle.loads(pickle.dumps(env))]
    a = np.array([0.3, -0.2], np.float32)
    for _ in range(20):
        ref = env.step(a)[0]
        assert np.array_equal(dup.step(a[None, :].astype(np.float64)).obs[0], ref)
        for c in clones:
            assert np.array_equal(c.step(a)[0], ref)


# --- 6. bad input ---------------------------------------------------------------------------------

@pytest.mark.parametrize("config, match", [
    ({"wind_columns": "estimate"}, r"wind_columns'\] must be one of"),
    ({"wind_columns": None}, r"wind_columns'\] must be one of"),
    ({"wind_direction_range": (1.0, 0.0)}, r"wind_direction_range'\] must have low <= high"),
    ({"wind_direction_range": (0.0, math.inf)}, r"wind_direction_range'\] must be finite"),
    ({"wind_direction_range": 0.5}, r"wind_direction_range'\] must be a pair"),
    ({"wind_direction_range": (0.0, 1.0), "wind": None}, r"wind_direction_range'\] turns a built-in wind"),
    ({"wind_forecast_error": {"speed": 0.1}}, r"unknown field 'speed'"),
    ({"wind_forecast_error": {"mean": -0.1}}, r"\['mean'\] must be >= 0"),
    ({"wind_forecast_error": {"phase": math.nan}}, r"\['phase'\] must be finite"),
    ({"wind_forecast_error": {"omega": "big"}}, r"\['omega'\] must be a real number"),
    ({"wind_forecast_error": 0.1}, r"wind_forecast_error'\] must be None or a dict"),
    ({"wind_forecast_error": {"mean": 0.1}, "wind": None}, r"perturbs the forecast of a built-in wind"),
    ({"wind_forecast_error": {"mean": 0.1}, "wind": ShearWind()}, r"unknown field 'mean' for a ShearWind"),
    ({"wind_forecast_error": {"exponent": 0.1}, "wind": ShearWind()}, r"unknown field 'exponent'"),
    ({"sensor_noise": {"ground_velocity": (0.1, 0.2, 0.3)}}, r"\['ground_velocity'\] must be a number or 2"),
    ({"sensor_noise": {"ground_velocity": -1.0}}, r"\['ground_velocity'\] must be finite and >= 0"),
])
@pytest.mark.parametrize("vector", [False, True])
def test_bad_input_is_refused_at_build(config, match, vector):
    with pytest.raises(ValueError, match=match):
        _vec(config, 2) if vector else gym.make("ParachuteGlide-v0", config=config)


def test_a_custom_wind_refuses_direction_and_forecast_error():
    custom = lambda x1, z1, t: (1.0 + 0.0 * x1, 0.0 * x1, 0.0 * x1, 0.0 * x1)  # noqa: E731
    for key, value in (("wind_direction_range", (0.0, 1.0)), ("wind_forecast_error", {"mean": 0.1})):
        with pytest.raises(ValueError, match=key):
            make_config(wind=custom, **{key: value})


def test_estimated_columns_in_a_custom_wind():
    """A custom wind (the numpy path) is estimated from its values, along +x1."""
    custom = lambda x1, z1, t: (0.7 + 0.0 * x1, 0.0 * x1, 0.0 * x1, 0.0 * x1)  # noqa: E731
    env = gym.make("ParachuteGlide-v0", config={"wind": custom, "wind_columns": "estimated", "info_truth": True})
    obs, info = env.reset(seed=0)
    for _ in range(5):
        obs, _, _, _, info = env.step(np.zeros(2, np.float32))
    assert obs[12] == pytest.approx(0.7, abs=1e-6) and obs[13] == pytest.approx(0.0, abs=1e-5)
    assert np.isnan(info["true_wind"]).all()


def test_gusts_enter_the_estimated_wind():
    """The ground velocity includes the gust at the payload (config["turbulence"]; along the mean
    wind, across it): without noise the estimate along the told direction is
    (V_w + g_u) cos(d) - g_v sin(d), d = chi - chi_f, step after step."""
    from parachute_env.turbulence import GustTable
    cfg = make_config(wind_columns="estimated", wind_forecast_error={"direction": 0.6},
                      turbulence={"sigma": (0.3, 0.3, 0.2), "length": (20.0, 20.0, 10.0)})
    task = GlideTask(cfg, 4)
    task.reset(np.arange(4), [np.random.default_rng(s) for s in range(4)], [None] * 4)
    d = task.wp[:, 4] - task.forecast[:, 5]
    assert np.abs(d).min() > 1e-3
    table = GustTable(task.G, task.gh)
    seen = []
    for _ in range(30):
        obs = task.step(np.zeros((4, 2))).obs
        g = np.array([table.at([t], rows=[i])[0][0, 0] for i, t in enumerate(task.T)])
        expected = (task._obs[:, 12] + g[:, 0]) * np.cos(d) - g[:, 1] * np.sin(d)
        np.testing.assert_allclose(obs[:, 12], expected, rtol=0, atol=3e-6)
        seen.append(np.abs(g[:, :2]).max())
    assert max(seen) > 0.05  # the gusts were there


def test_serial_and_parallel_kernels_are_cached_apart():
    """numba keys its cache on a function's qualified name: the serial and the parallel compilation
    of one loop must not share one (a process would load the other's code, and the single env
    would launch threads for its one parachute)."""
    from parachute_env.envs import _sensor_kernels as sk
    names = {k.py_func.__qualname__ for k in (sk.measure_serial, sk.measure_parallel, sk.refill_serial,
                                              sk.refill_parallel)}
    assert len(names) == 4
    assert not sk.measure_serial.targetoptions.get("parallel") and sk.measure_parallel.targetoptions["parallel"]
