"""Gusts and actuators in the compiled kernels: gust tables (parachute_env.turbulence.GustTable),
descend / advance with gusts, the env's config["turbulence"] and config["actuator"].

Judged against closed forms and symmetries: a constant gust is a uniform wind (Galilean
invariance), a time-varying gust is a time-periodic wind, a vertical gust only moves the
trajectory by W_z t, a cross gust is the wind rotated by 90 degrees; the actuator's lag and rate
limit against their exact solutions; a transport delay against the undelayed flight of the
shifted command sequence."""

import math

import gymnasium as gym
import numpy as np
import pytest

import parachute_env  # noqa: F401  (registers the ids)
from parachute_env import _kernels
from parachute_env.dynamics import initial_state
from parachute_env.simulate import advance, descend
from parachute_env.turbulence import Dryden, GustTable
from parachute_env.wind import AltitudePeriodicWind, TimePeriodicWind, WindBatch

TURB = {"sigma": (0.15, 0.15, 0.08), "length": (40.0, 40.0, 15.0)}


def _const_table(n, value, duration=120.0, spacing=0.5):
    K = int(math.ceil(duration / spacing)) + 1
    return GustTable(np.broadcast_to(np.asarray(value, float), (n, K, 3)).copy(), spacing)


# --- tables --------------------------------------------------------------------------------------

def test_gust_table_rows_are_realise_bit_for_bit():
    d = Dryden(sigma=(0.1, 0.2, 0.05), length=(30.0, 20.0, 7.0))
    seeds = np.random.SeedSequence(11).spawn(5)
    table = d.gust_table(60.0, seeds, spacing=0.5)
    grid = 0.5 * np.arange(table.values.shape[1])  # exact binary fractions: the same steps as the table's
    assert table.duration >= 60.0
    for k in range(5):
        assert np.array_equal(table.values[k], d.realise(grid, np.random.SeedSequence(11).spawn(5)[k]))


def test_gust_table_variance_matches_the_closed_form():
    d = Dryden(sigma=(0.1, 0.2, 0.05), length=(3.0, 2.0, 1.0))
    v = d.gust_table(4000.0, range(20), spacing=0.5).values.reshape(-1, 3)
    # ~160 000 samples, correlated over a few scale lengths: ~1 % sampling error on the variance.
    np.testing.assert_allclose(v.var(axis=0), np.square(d.sigma), rtol=0.05)


def test_hermite_reproduces_a_quadratic_and_its_derivative():
    t = 0.5 * np.arange(41)
    q = np.stack([0.3 * t**2 - t, -0.1 * t**2 + 2.0, 0.05 * t**2], axis=-1)[None]
    table = GustTable(q, 0.5)
    tt = np.linspace(0.6, 19.4, 97)  # interior intervals: central differences are exact for quadratics
    g, dg = table.at(tt)
    exact = np.stack([0.3 * tt**2 - tt, -0.1 * tt**2 + 2.0, 0.05 * tt**2], axis=-1)
    dexact = np.stack([0.6 * tt - 1.0, -0.2 * tt, 0.1 * tt], axis=-1)
    np.testing.assert_allclose(g[0], exact, atol=1e-12)
    np.testing.assert_allclose(dg[0], dexact, atol=1e-12)
    # beyond the nodes the end values are held
    g, dg = table.at([-1.0, 25.0])
    assert np.array_equal(g[0, 0], q[0, 0]) and np.array_equal(g[0, 1], q[0, -1]) and not dg.any()


def test_kernel_interpolation_is_the_tables():
    table = Dryden(**TURB).gust_table(30.0, range(3))
    c = np.empty(_kernels._NGC)
    for t in (0.0, 0.3, 7.77, 29.9, 40.0, -1.0):
        g, dg = table.at([t])
        for i in range(3):
            _kernels.gust_interval.py_func(table.values, table.slopes, i, table.spacing, t, c)
            got = _kernels.gust_at.py_func(c, t)
            np.testing.assert_allclose(got[:3], g[i, 0], atol=1e-14)
            np.testing.assert_allclose(got[3:], dg[i, 0], atol=1e-12)


@pytest.mark.parametrize("bad, message", [
    (lambda: GustTable(np.zeros((2, 1, 3)), 0.5), "K >= 2"),
    (lambda: GustTable(np.zeros((2, 4, 2)), 0.5), "shape"),
    (lambda: GustTable(np.full((1, 4, 3), np.nan), 0.5), "finite"),
    (lambda: GustTable(np.zeros((1, 4, 3)), 0.0), "spacing"),
    (lambda: Dryden().gust_table(-1.0, [0]), "duration"),
    (lambda: Dryden().gust_table(10.0, []), "seeds"),
    (lambda: descend(initial_state(np.zeros(3)), gusts=_const_table(2, 0.0)), "one row per trajectory"),
    (lambda: descend(initial_state(np.zeros(2)), gusts=np.zeros((2, 4, 3))), "GustTable"),
    (lambda: descend(initial_state(np.zeros(2)), wind=lambda x, z, t: (1.0, 0.0, 0.0, 0.0),
                     gusts=_const_table(2, 0.0)), "compiled kernels"),
])
def test_bad_gusts_are_named(bad, message):
    with pytest.raises(ValueError, match=message):
        bad()


# --- the physics of gusts ------------------------------------------------------------------------

X0 = initial_state(np.radians([0.0, 4.0, 9.0]))


@pytest.mark.parametrize("n", [3, 40])  # serial and lane-block kernels
def test_zero_gusts_are_no_gusts_bit_for_bit(n):
    x0 = initial_state(np.radians(np.linspace(0.0, 10.0, n)))
    for wind in (None, AltitudePeriodicWind(), AltitudePeriodicWind(direction=0.7)):
        a = descend(x0, None, wind)
        b = descend(x0, None, wind, gusts=_const_table(n, 0.0, duration=200.0))
        assert np.array_equal(a.x_land, b.x_land) and np.array_equal(a.t_land, b.t_land)


@pytest.mark.parametrize("n", [3, 40])
def test_a_constant_along_wind_gust_is_a_uniform_wind(n):
    """Galilean invariance: calm air plus a constant gust c along chi flies as the uniform wind c."""
    x0 = initial_state(np.radians(np.linspace(0.0, 10.0, n)))
    for chi in (0.0, 1.1):
        gust = descend(x0, None, AltitudePeriodicWind(mean=0.0, amplitude=0.0, direction=chi),
                       gusts=_const_table(n, (0.6, 0.0, 0.0), duration=200.0))
        wind = descend(x0, None, AltitudePeriodicWind(mean=0.6, amplitude=0.0, direction=chi))
        np.testing.assert_allclose(gust.x_land, wind.x_land, atol=1e-10)


def test_a_constant_cross_gust_is_the_wind_turned_left():
    gust = descend(X0, None, AltitudePeriodicWind(mean=0.0, amplitude=0.0, direction=0.4),
                   gusts=_const_table(3, (0.0, 0.5, 0.0), duration=200.0))
    wind = descend(X0, None, AltitudePeriodicWind(mean=0.5, amplitude=0.0, direction=0.4 + math.pi / 2))
    np.testing.assert_allclose(gust.x_land, wind.x_land, atol=1e-10)


def test_a_constant_vertical_gust_moves_the_trajectory_by_wz_t():
    """Uniform air motion has no inertial effect: the air-relative motion is the calm one, the
    ground path is shifted by W_z t along z1 (positive down)."""
    n_steps = 400
    calm = advance(X0, 0.0, None, None, dt=0.05, n_steps=n_steps, z_ground=1e6)
    up = advance(X0, 0.0, None, None, dt=0.05, n_steps=n_steps, z_ground=1e6,
                 gusts=_const_table(3, (0.0, 0.0, -0.2), duration=30.0))
    shift = calm.states.copy()
    shift[:, 5] += -0.2 * calm.times
    np.testing.assert_allclose(up.states, shift, atol=1e-9)


def test_a_time_varying_gust_is_a_time_periodic_wind():
    """The gust's time derivative enters as the wind's material derivative: a gust table sampled
    from a uniform time-periodic wind flies that wind (to the interpolation's O(h^4))."""
    wind = TimePeriodicWind(mean=0.8, amplitude=0.3, omega=0.15, phase=0.2)  # away from the 0.48 mode
    h = 0.05
    t = h * np.arange(int(200 / h) + 1)
    values = np.zeros((3, t.size, 3))
    values[:, :, 0] = 0.3 * np.sin(0.15 * t + 0.2)
    gusts = descend(X0, None, AltitudePeriodicWind(mean=0.8, amplitude=0.0), gusts=GustTable(values, h))
    exact = descend(X0, None, wind)
    np.testing.assert_allclose(gusts.x_land, exact.x_land, atol=1e-6)
    # ... and without the derivative term the result would be visibly off (the test can fail):
    assert np.abs(descend(X0, None, AltitudePeriodicWind(mean=0.8, amplitude=0.0)).x_land - exact.x_land).max() > 1e-2


def test_rotating_the_problem_rotates_the_gusty_trajectory():
    table = Dryden(**TURB).gust_table(120.0, range(3))
    beta = 0.9
    a = descend(X0, None, AltitudePeriodicWind(direction=0.3), gusts=table)
    x0r = X0.copy()
    x0r[:, 2] += beta
    c, s = math.cos(beta), math.sin(beta)
    x0r[:, 3], x0r[:, 4] = c * X0[:, 3] - s * X0[:, 4], s * X0[:, 3] + c * X0[:, 4]
    b = descend(x0r, None, AltitudePeriodicWind(direction=0.3 + beta), gusts=table)
    rot = np.stack([c * a.x_land[:, 3] - s * a.x_land[:, 4], s * a.x_land[:, 3] + c * a.x_land[:, 4]], -1)
    np.testing.assert_allclose(b.x_land[:, 3:5], rot, atol=1e-8)


def test_serial_and_lane_kernels_fly_the_same_gusts():
    x0 = initial_state(np.radians(np.linspace(0.0, 10.0, 40)))
    table = Dryden(**TURB).gust_table(200.0, range(40))
    wind = WindBatch.altitude_periodic(direction=np.linspace(0, 1, 40))
    lanes = descend(x0, None, wind, gusts=table)
    serial = [descend(x0[i:i + 1], None, WindBatch.altitude_periodic(direction=np.linspace(0, 1, 40)[i:i + 1]),
                      gusts=table.rows([i])) for i in (0, 17, 39)]
    for i, d in zip((0, 17, 39), serial):
        assert np.array_equal(d.x_land[0], lanes.x_land[i])


# --- the env's turbulence --------------------------------------------------------------------------

def _episode(env, seed, actions):
    obs, info = env.reset(seed=seed)
    out = [obs]
    for a in actions:
        obs, r, term, trunc, info = env.step(a)
        out.append(obs)
        if term or trunc:
            break
    return np.array(out), info


ACTIONS = np.random.default_rng(3).uniform(-1, 1, (60, 2)).astype(np.float32)


def test_turbulence_keeps_the_start_draws_and_changes_the_flight():
    calm = gym.make("ParachuteGlide-v0")
    turb = gym.make("ParachuteGlide-v0", config={"turbulence": TURB})
    a, _ = _episode(calm, 5, ACTIONS[:20])
    b, _ = _episode(turb, 5, ACTIONS[:20])
    assert np.array_equal(a[0], b[0])  # the same start
    assert np.abs(a[-1] - b[-1]).max() > 1e-3
    c, _ = _episode(turb, 6, ACTIONS[:20])
    d, _ = _episode(turb, 5, ACTIONS[:20])
    assert np.array_equal(b, d) and not np.array_equal(b[1:, 4:9], c[1:, 4:9])


def test_turbulent_env_is_descend_with_the_episodes_table():
    """The single env with zero actions flies descend's arithmetic on the episode's gust table."""
    env = gym.make("ParachuteGlide-v0", config={"turbulence": TURB, "control_authority": 0.0})
    env.reset(seed=21)
    task = env.unwrapped._task
    x0, G, M = task.X.copy(), task.G.copy(), task.M.copy()
    term = trunc = False
    while not (term or trunc):
        _, _, term, trunc, info = env.step(np.zeros(2, np.float32))
    table = GustTable(G, task.gh)
    assert np.array_equal(table.slopes, M)
    d = descend(x0, task.params, AltitudePeriodicWind(), gusts=table, dt=task.cfg["substep_dt"])
    np.testing.assert_array_equal(d.x_land[0, 3:5], info["landing_point"])


def test_single_and_vector_env_fly_the_same_gusts():
    cfg = {"turbulence": TURB, "actuator": {"time_constant": 0.4, "delay": 0.15, "rate_limit": 3.0}}
    vec = gym.make_vec("ParachuteGlide-v0", num_envs=40, vectorization_mode="vector_entry_point", config=cfg)
    obs_v, _ = vec.reset(seed=list(range(100, 140)))
    single = gym.make("ParachuteGlide-v0", config=cfg)
    rows = (0, 13, 39)
    seen = {i: [single.reset(seed=100 + i)[0]] for i in rows}
    assert all(np.array_equal(seen[i][0], obs_v[i]) for i in rows)
    hist = []
    for k in range(25):
        acts = np.tile(ACTIONS[k], (40, 1))
        obs_v, *_ = vec.step(acts)
        hist.append(obs_v[list(rows)])
    for j, i in enumerate(rows):
        single.reset(seed=100 + i)
        for k in range(25):
            o, *_ = single.step(ACTIONS[k])
            assert np.array_equal(o, hist[k][j]), (i, k)


# --- actuators ----------------------------------------------------------------------------------

def test_actuate_is_the_exact_lag_and_ramp():
    dt, tau = 0.05, 0.3
    m, c = 0.0, 1.0
    act = _kernels.actuate.py_func
    for k in range(1, 6):
        n0, _, mean, _ = act(m, 0.0, c, 0.0, tau, math.inf, dt)
        assert n0 == pytest.approx(1.0 - math.exp(-k * dt / tau), abs=1e-14)
        # the mean over the substep: the integral of 1 - e^(-t/tau) over it, divided by dt
        lo, hi = (k - 1) * dt, k * dt
        exact = (dt - tau * (math.exp(-lo / tau) - math.exp(-hi / tau))) / dt
        assert mean == pytest.approx(exact, abs=1e-14)
        m = n0
    # the rate limit: a ramp at 2 per unit time, the mid-point its mean
    n0, n1, a0, a1 = act(0.0, 0.0, 1.0, -1.0, 0.0, 2.0, dt)
    assert (n0, n1, a0, a1) == pytest.approx((0.1, -0.1, 0.05, -0.05))
    # tau = 0 and no limit: the command at once
    assert act(0.3, 0.0, 0.7, 0.0, 0.0, math.inf, dt)[::2] == (0.7, 0.7)


def test_an_ideal_actuator_config_is_no_actuator_bit_for_bit():
    plain, _ = _episode(gym.make("ParachuteGlide-v0"), 9, ACTIONS[:30])
    ideal, _ = _episode(gym.make("ParachuteGlide-v0", config={"actuator": {"time_constant": 0.0, "delay": 0.0}}),
                        9, ACTIONS[:30])
    assert np.array_equal(plain, ideal)


@pytest.mark.parametrize("n", [1, 40])  # serial and lane-block kernels
def test_a_delay_of_one_control_step_flies_the_commands_one_step_late(n):
    """Delay = control_dt: commands a_0, a_1, ... fly as the undelayed env's 0, a_0, a_1, ...
    (the same observations after every step; the effort is charged on the commands given)."""
    kw = dict(vectorization_mode="vector_entry_point", num_envs=n)
    late = gym.make_vec("ParachuteGlide-v0", config={"actuator": {"delay": 0.5}}, **kw)
    now = gym.make_vec("ParachuteGlide-v0", **kw)
    seeds = list(range(7, 7 + n))
    late.reset(seed=seeds)
    now.reset(seed=seeds)
    given = np.zeros((n, 2), np.float32)
    for k in range(20):
        a, *_ = late.step(np.tile(ACTIONS[k], (n, 1)))
        b, *_ = now.step(given)
        np.testing.assert_array_equal(a, b)
        given = np.tile(ACTIONS[k], (n, 1))
    expected = 0.5 * float(np.sum(np.square(ACTIONS[:20].astype(np.float64))))
    np.testing.assert_allclose(late.unwrapped._task.effort, expected, rtol=1e-12)


def test_a_delay_of_three_substeps_switches_the_command_inside_the_interval():
    cfg = {"actuator": {"delay": 0.15}}
    env = gym.make("ParachuteGlide-v0", config=cfg)
    env.reset(seed=4)
    task = env.unwrapped._task
    x, t = task.X.copy(), task.T.copy()
    auth = task.cfg["control_authority"]
    prev = np.zeros((1, 2))
    for k in range(12):
        env.step(ACTIONS[k])
        cmd = np.clip(ACTIONS[k].astype(np.float64), -1, 1)[None] * auth
        s1 = advance(x, t, task.params, AltitudePeriodicWind(), dt=0.05, n_steps=3, control=prev)
        s2 = advance(s1.states, s1.times, task.params, AltitudePeriodicWind(), dt=0.05, n_steps=7, control=cmd)
        np.testing.assert_array_equal(s2.states, task.X)
        x, t, prev = s2.states, s2.times, cmd


def test_the_rate_limit_ramps_the_output():
    env = gym.make("ParachuteGlide-v0", config={"actuator": {"rate_limit": 0.5}})
    env.reset(seed=2)
    task = env.unwrapped._task
    auth = task.cfg["control_authority"]
    env.step(np.array([1.0, -0.1], np.float32))
    # 10 substeps of 0.05 at 0.5 action units per unit time: 0.25 of the way, or the command
    np.testing.assert_allclose(task._m[0], [0.25 * auth, -0.1 * auth], atol=1e-15)


def test_a_lag_tends_to_no_lag():
    plain, _ = _episode(gym.make("ParachuteGlide-v0"), 3, ACTIONS[:20])
    diffs = []
    for tau in (0.1, 0.01, 0.001):
        lag, _ = _episode(gym.make("ParachuteGlide-v0", config={"actuator": {"time_constant": tau}}), 3, ACTIONS[:20])
        diffs.append(np.abs(lag - plain).max())
    # the lag's effect is O(tau)
    assert diffs[1] < diffs[0] / 3 and diffs[2] < diffs[1] / 3 and diffs[0] > 1e-4


@pytest.mark.parametrize("actuator, message", [
    ({"delay": 0.07}, "whole number of substeps"),
    ({"delay": 500.0}, "shorter than the episode"),
    ({"time_constant": -1.0}, "time_constant"),
    ({"rate_limit": 0.0}, "rate_limit"),
    ({"rate_limit": float("nan")}, "rate_limit"),
    ({"lag": 0.1}, "unknown keys"),
    ("fast", "must be None or a dict"),
])
def test_bad_actuators_are_named_at_build(actuator, message):
    with pytest.raises(ValueError, match=message):
        gym.make("ParachuteGlide-v0", config={"actuator": actuator})


@pytest.mark.parametrize("turbulence, message", [
    ({"sigma": (0.1, -0.1, 0.1), "length": (1, 1, 1)}, r"sigma\[1\]"),
    ({"sigma": (0.1, 0.1, 0.1), "length": (1, 0, 1)}, r"length\[1\]"),
    ({"sigma": (0.1, 0.1, 0.1), "length": (1, 1, float("inf"))}, r"length\[2\]"),
    ({"sigma": (0.1, 0.1), "length": (1, 1, 1)}, "sigma must be three"),
    ({"sigma": (0.1, 0.1, 0.1)}, "needs 'length'"),
    ({"sigma": (0.1, 0.1, 0.1), "length": (1, 1, 1), "scale": 2}, "unknown keys"),
    ({"sigma": (0.1, 0.1, 0.1), "length": (1, 1, 1), "spacing": 0}, "spacing"),
])
def test_bad_turbulence_is_named_at_build(turbulence, message):
    with pytest.raises(ValueError, match=message):
        gym.make("ParachuteGlide-v0", config={"turbulence": turbulence})


# --- the guidance law in a wind from any direction ----------------------------------------------

def test_the_guidance_law_is_rotation_covariant():
    """A problem turned by beta about the vertical (psi, the offset and the wind direction) gets
    the same body-axis commands as the unturned one."""
    from parachute_env.guidance import GuidanceController

    obs = np.random.default_rng(2).uniform(-0.3, 0.3, (50, 14))
    psi = np.random.default_rng(3).uniform(-3, 3, 50)
    obs[:, 2], obs[:, 3] = np.sin(psi), np.cos(psi)
    obs[:, 4] += 0.4
    obs[:, 6] += 0.9
    obs[:, 9:11] *= 100.0
    obs[:, 11] = 40.0
    obs[:, 12] = 1.0
    ctrl = GuidanceController()
    base = ctrl(obs)
    beta = 1.3
    turned = obs.copy()
    turned[:, 2], turned[:, 3] = np.sin(psi + beta), np.cos(psi + beta)
    c, s = math.cos(beta), math.sin(beta)
    turned[:, 9], turned[:, 10] = c * obs[:, 9] - s * obs[:, 10], s * obs[:, 9] + c * obs[:, 10]
    ctrl.set_wind_direction(beta)
    np.testing.assert_allclose(ctrl(turned), base, atol=2e-4)  # float32 actions
    # ... and told per parachute through a reset info
    ctrl2 = GuidanceController()
    ctrl2.on_reset({"wind_forecast": np.tile([1.0, 1.0, 0.1, 0.1, 0.0, beta], (50, 1))})
    np.testing.assert_array_equal(ctrl2(turned), ctrl(turned))
    assert np.abs(GuidanceController()(turned) - base).max() > 0.05  # the direction matters


# --- the two oracle yardsticks ------------------------------------------------------------------

def test_the_clairvoyant_planner_sees_the_gusts_and_the_informed_one_does_not():
    from agents.planner import OraclePlanner as Planner

    kw = dict(candidates=4, iterations=1, first_iterations=1, first_candidates=4)
    # Without turbulence or a told forecast the informed planner is the planner itself.
    env = gym.make_vec("ParachuteGlide-v0", num_envs=3, vectorization_mode="vector_entry_point")
    obs, _ = env.reset(seed=11)
    a = Planner(**kw).bind(env)(obs)
    b = Planner(wind="forecast", **kw).bind(env)(obs)
    np.testing.assert_array_equal(a, b)
    # With turbulence the clairvoyant rollouts replay the episode's gust tables, the informed not.
    env = gym.make_vec("ParachuteGlide-v0", num_envs=3, vectorization_mode="vector_entry_point",
                       config={"turbulence": TURB})
    obs, _ = env.reset(seed=11)
    clair, informed = Planner(**kw).bind(env), Planner(wind="forecast", **kw).bind(env)
    clair(obs), informed(obs)
    task = env.unwrapped._task
    (sim_c,), (sim_i,) = clair._sims.values(), informed._sims.values()
    assert sim_c._turb and np.array_equal(sim_c.G[:1], task.G[:1])
    assert not sim_i._turb and sim_i.G.shape[1] == 0
