"""The uncertain world of issue 31, items 4 and 6: hidden parameters (config["params_ranges"]),
sensors (config["sensor_noise"]) and the analysis-only truth in info (config["info_truth"]).
Each is off by default, and the default configs fly bit for bit as before."""

import math

import gymnasium as gym
import numpy as np
import pytest
from scipy import stats

import parachute_env  # noqa: F401  (registers the ids)
from parachute_env.dynamics import THETA
from parachute_env.envs.glide import INFO_KEYS
from parachute_env.envs.task import TRUTH_KEYS
from parachute_env.params import FIELDS, GlideParams

RANGES = {"CNalpha": (0.53, 0.65), "CT0": (0.63, 0.77), "CTalpha": (-0.12, -0.08),
          "alpha0": (math.radians(23.0), math.radians(27.0)), "i": (0.9, 1.1), "k": (0.9, 1.1)}
NOISE = {"attitude": (0.01, 0.02, 0.03), "air_velocity": 0.02, "rates": (0.005, 0.01), "position": (0.3, 0.5),
         "height": 0.2, "wind": (0.05, 0.01)}
# obs column -> its configured std (column 2, 3: sin/cos psi, checked through psi)
COLUMN_STD = {0: 0.01, 1: 0.02, 4: 0.02, 5: 0.02, 6: 0.02, 7: 0.005, 8: 0.01, 9: 0.3, 10: 0.5, 11: 0.2,
              12: 0.05, 13: 0.01}


from _helpers import assert_flies_the_pins, fly_in_lockstep, vec_env as _vec


# --- 1. default configs unchanged ---------------------------------------------------------------

# The pins (PINNED_OBS, PINNED_REWARDS, PINNED_DISTANCE) are in tests/_helpers.py.


@pytest.mark.parametrize("config", [None, {"params_ranges": None, "sensor_noise": None, "info_truth": False},
                                    {"sensor_noise": {}}, {"params_ranges": {}}])
def test_default_config_bit_identical(config):
    assert_flies_the_pins(gym.make("ParachuteGlide-v0", config=config))


def test_new_draws_leave_the_start_draws_unchanged():
    """The parameter draws come after every other draw, the noise from a child stream: theta0, the
    target and the wind of each start are those of the config without them, episode after episode."""
    plain = _vec({"wind_omega_range": (0.05, 0.6)}, 16)
    field = _vec({"wind_omega_range": (0.05, 0.6), "params_ranges": RANGES, "sensor_noise": NOISE}, 16)
    for env in (plain, field):
        env.reset(seed=3)
    for _ in range(3):
        a, b = plain.unwrapped._task, field.unwrapped._task
        assert np.array_equal(a.target, b.target)
        assert np.array_equal(a.X[:, THETA], b.X[:, THETA])
        assert np.array_equal(a.wp, b.wp)
        for env in (plain, field):
            env.reset()


# --- 2. hidden parameters -------------------------------------------------------------------------

def test_parameter_draws_are_uniform():
    """KS test of each drawn field against U[low, high] over 1500 episodes (1500 sub-envs, each its
    own seed): p above 1e-3 (a correct law fails one field in 1000; the seeds are fixed, so the
    test is deterministic); the fields are drawn independently (|Spearman rho| < 0.12, 4.6 standard
    errors of 1/sqrt(1500))."""
    n = 1500
    env = _vec({"params_ranges": RANGES, "info_truth": True}, n)
    _, info = env.reset(seed=100)
    P = info["true_params"]
    assert P.shape == (n, len(FIELDS))
    cols = {}
    for field, (lo, hi) in RANGES.items():
        x = P[:, FIELDS.index(field)]
        cols[field] = x
        assert lo <= x.min() and x.max() <= hi
        assert stats.kstest(x, stats.uniform(loc=lo, scale=hi - lo).cdf).pvalue > 1e-3, field
    rho = stats.spearmanr(np.array(list(cols.values())).T).statistic
    assert np.abs(rho - np.eye(len(cols))).max() < 0.12
    nominal = GlideParams()
    for field in ("R1", "R2"):  # undrawn fields stay nominal
        assert np.all(P[:, FIELDS.index(field)] == getattr(nominal, field))
    assert env.unwrapped.config["params"] == nominal  # what a deployable controller is given


def test_hidden_parameters_change_the_trajectory_not_the_first_observation():
    ranges = {k: v for k, v in RANGES.items() if k != "alpha0"}  # alpha0 sets the drop's trim
    plain = gym.make("ParachuteGlide-v0")
    hidden = gym.make("ParachuteGlide-v0", config={"params_ranges": ranges})
    o1, _ = plain.reset(seed=5)
    o2, _ = hidden.reset(seed=5)
    assert np.array_equal(o1, o2)  # nothing in the observation reveals the draw
    assert not np.array_equal(hidden.unwrapped._task.P[0], plain.unwrapped._task.P[0])
    for _ in range(30):
        o1, *_ = plain.step(np.zeros(2, np.float32))
        o2, *_ = hidden.step(np.zeros(2, np.float32))
    assert np.abs(o1 - o2).max() > 1e-3


def test_drawn_alpha0_is_the_drops_trim():
    env = gym.make("ParachuteGlide-v0", config={"params_ranges": {"alpha0": (0.35, 0.45)}, "info_truth": True})
    obs, info = env.reset(seed=1)
    alpha0 = info["true_params"][FIELDS.index("alpha0")]
    theta0 = info["true_state"][THETA]
    # the air velocity (sin alpha0, 0, cos alpha0) in earth axes, seen in body axes (u, w)
    assert obs[4] == pytest.approx(math.sin(alpha0 - theta0), abs=1e-6)
    assert obs[6] == pytest.approx(math.cos(alpha0 - theta0), abs=1e-6)


# --- 3. sensors -------------------------------------------------------------------------------------

def _noise_samples(config, n=64, steps=100, seed=0):
    """Measured minus true observation over n sub-envs and steps (uncontrolled flight), shape
    (steps + 1, n, 14), and the true observations."""
    env = _vec({**config, "info_truth": True}, n)
    obs, info = env.reset(seed=seed)
    diffs, truths = [obs - info["true_obs"]], [info["true_obs"]]
    for _ in range(steps):
        obs, _, _, _, info = env.step(np.zeros((n, 2), np.float32))
        diffs.append(obs.astype(np.float64) - info["true_obs"])
        truths.append(info["true_obs"])
        assert env.single_observation_space.contains(obs[0])
    return np.array(diffs), np.array(truths), env, obs


def test_noise_has_the_configured_std_and_zero_mean():
    """Over 64 x 101 = 6464 measurements per column: the sample std within 5 standard errors
    (sigma / sqrt(2 m)) of the configured one, the mean within 5 standard errors (sigma / sqrt(m))
    of zero; psi's noise (through sin and cos) likewise; the measurements stay in the space."""
    d, truth, env, obs = _noise_samples({"sensor_noise": NOISE})
    flat = d.reshape(-1, 14)
    m = flat.shape[0]
    for col, sigma in COLUMN_STD.items():
        assert abs(flat[:, col].std() - sigma) < 5 * sigma / math.sqrt(2 * m), col
        assert abs(flat[:, col].mean()) < 5 * sigma / math.sqrt(m), col
    meas = (d + truth).reshape(-1, 14)
    t = truth.reshape(-1, 14)
    dpsi = np.angle(np.exp(1j * (np.arctan2(meas[:, 2], meas[:, 3]) - np.arctan2(t[:, 2], t[:, 3]))))
    assert abs(dpsi.std() - 0.03) < 5 * 0.03 / math.sqrt(2 * m)
    assert np.allclose(meas[:, 2] ** 2 + meas[:, 3] ** 2, 1.0, atol=1e-6)
    # independent columns
    corr = np.corrcoef(flat[:, list(COLUMN_STD)].T)
    assert np.abs(corr - np.eye(len(COLUMN_STD))).max() < 5 / math.sqrt(m)


def test_measurements_are_clipped_to_the_space():
    env = gym.make("ParachuteGlide-v0", config={"sensor_noise": {"attitude": 5.0, "wind": 100.0}})
    obs, _ = env.reset(seed=0)
    space = env.observation_space
    for _ in range(20):
        assert space.contains(obs)
        obs, _, terminated, truncated, _ = env.step(np.zeros(2, np.float32))
        if terminated or truncated:
            break
    assert np.any(np.abs(obs[12:]) == 20.0)  # the wind columns' bound


def test_position_bias_is_a_random_walk():
    """Only a bias of s per step: the position error is 0 at reset, and its variance after n steps
    is n s^2 (2 x 400 walks: within 5 standard errors, sqrt(2 / 800) relative), growing linearly."""
    s, n_env = 0.02, 400
    d, *_ = _noise_samples({"sensor_noise": {"position_bias": s}}, n=n_env, steps=60, seed=11)
    assert np.array_equal(d[0], np.zeros((n_env, 14)))
    assert np.abs(d[:, :, [0, 1, 2, 3, 4, 5, 6, 7, 8, 11, 12, 13]]).max() == 0.0  # nothing else is noisy
    bias = d[:, :, 9:11]  # (steps + 1, n, 2)
    tol = 5 * math.sqrt(2 / (2 * n_env))
    steps = np.arange(1, 61)
    var = (bias[1:] ** 2).mean(axis=(1, 2))  # zero-mean walk
    for k in (10, 30, 60):
        assert abs(var[k - 1] / (k * s ** 2) - 1) < tol, k
    slope = np.polyfit(steps, var, 1)[0]
    assert abs(slope / s ** 2 - 1) < tol
    incr = np.diff(bias, axis=0).ravel()  # white increments of std s
    assert abs(incr.std() / s - 1) < 5 / math.sqrt(2 * incr.size) + 1e-3


@pytest.mark.parametrize("mode", ["NextStep", "SameStep"])
def test_vector_env_measures_as_the_single_envs(mode):
    """Sub-env i of a vector env reset with seed s flies, measures and draws its hidden parameters
    as the single env reset with seed s + i, step for step, across autoresets."""
    config = {"params_ranges": RANGES, "sensor_noise": {**NOISE, "position_bias": 0.02}, "info_truth": True}
    n = 3

    def at_reset(i, info, vinfo):
        assert np.array_equal(info["true_params"], vinfo["true_params"][i])

    def at_step(i, info, src):
        assert np.array_equal(info["true_state"], src["true_state"][i])

    ends = fly_in_lockstep(config, n, mode, 20, 320, at_reset=at_reset, at_step=at_step)
    assert ends >= n  # every sub-env went through an autoreset


def test_noise_is_seeded():
    config = {"sensor_noise": NOISE, "params_ranges": RANGES}
    a, b = (gym.make("ParachuteGlide-v0", config=config) for _ in range(2))
    runs = []
    for env in (a, b):
        obs, _ = env.reset(seed=9)
        path = [obs]
        for _ in range(5):
            path.append(env.step(np.zeros(2, np.float32))[0])
        obs2, _ = env.reset()  # the next episode measures with the next child stream
        runs.append((np.array(path), obs2))
    assert np.array_equal(runs[0][0], runs[1][0]) and np.array_equal(runs[0][1], runs[1][1])
    obs, _ = a.reset(seed=10)
    assert not np.array_equal(obs, runs[0][0][0])


# --- 4. info_truth ----------------------------------------------------------------------------------

def test_info_truth_gives_the_true_values():
    env = gym.make("ParachuteGlide-v0", config={"params_ranges": RANGES, "sensor_noise": NOISE, "info_truth": True})
    obs, info = env.reset(seed=4)
    task = env.unwrapped._task
    assert tuple(info) == INFO_KEYS + TRUTH_KEYS
    for _ in range(3):
        assert np.array_equal(info["true_params"], task.P[0])
        assert np.array_equal(info["true_state"], task.X[0])
        assert info["true_params"].dtype == np.float64 and info["true_state"].shape == (11,)
        assert info["true_obs"].dtype == np.float32 and info["true_obs"].shape == (14,)
        assert not np.array_equal(info["true_obs"], obs)  # the truth is not what was measured
        assert not np.array_equal(info["true_params"], GlideParams().as_array())
        obs, _, _, _, info = env.step(np.zeros(2, np.float32))
        assert tuple(info) == INFO_KEYS + TRUTH_KEYS
    # off by default: no truth in the info, the same draws
    plain = gym.make("ParachuteGlide-v0", config={"params_ranges": RANGES, "sensor_noise": NOISE})
    obs2, info2 = plain.reset(seed=4)
    assert tuple(info2) == INFO_KEYS
    obs1, _ = env.reset(seed=4)
    assert np.array_equal(plain.unwrapped._task.P, env.unwrapped._task.P) and np.array_equal(obs1, obs2)


def test_numeric_info_keeps_the_truth():
    env = gym.make("ParachuteGlide-v0", config={"info_truth": True}, numeric_info=True)
    _, info = env.reset(seed=0)
    assert info["true_state"].shape == (11,) and "termination_code" in info


# --- 5. bad input -----------------------------------------------------------------------------------

@pytest.mark.parametrize("config, match", [
    ({"params_ranges": {"Cd": (0.1, 0.2)}}, "unknown field 'Cd'"),
    ({"params_ranges": {"CT0": (0.8, 0.6)}}, r"\['CT0'\] must have low <= high"),
    ({"params_ranges": {"CT0": (0.6, math.inf)}}, r"\['CT0'\] must be finite"),
    ({"params_ranges": {"CT0": (0.6, math.nan)}}, r"\['CT0'\] must be finite"),
    ({"params_ranges": {"CT0": 0.6}}, r"\['CT0'\] must be a pair"),
    ({"params_ranges": {"alpha0": (0.0, 0.4)}}, r"\['alpha0'\].*validity.*alpha0"),
    ({"params_ranges": {"alpha0": (-0.1, 0.4)}}, r"\['alpha0'\].*validity"),
    ({"params_ranges": {"i": (0.0, 1.0)}}, r"\['i'\].*validity"),
    ({"params_ranges": {"CNalpha": (0.3, 0.6)}}, r"\['CNalpha'\].*stability boundary"),
    ({"params_ranges": {"CNalpha": (0.45, 0.6), "CT0": (0.5, 0.9)}}, r"stability boundary"),
    ({"params_ranges": [("CT0", (0.6, 0.8))]}, "params_ranges'\\] must be None or a dict"),
    ({"sensor_noise": {"gps": 1.0}}, "unknown group 'gps'"),
    ({"sensor_noise": {"position": (0.1, 0.2, 0.3)}}, r"\['position'\] must be a number or 2 numbers"),
    ({"sensor_noise": {"height": (0.1, 0.2)}}, r"\['height'\] must be a number or 1 numbers"),
    ({"sensor_noise": {"rates": [[0.1, 0.2]]}}, r"\['rates'\] must be a number or 2 numbers"),
    ({"sensor_noise": {"attitude": -0.1}}, r"\['attitude'\] must be finite and >= 0"),
    ({"sensor_noise": {"wind": math.nan}}, r"\['wind'\] must be finite and >= 0"),
    ({"sensor_noise": {"position_bias": math.inf}}, r"\['position_bias'\] must be finite and >= 0"),
    ({"sensor_noise": {"position": "big"}}, r"\['position'\] must be a number"),
    ({"sensor_noise": 0.1}, r"sensor_noise'\] must be None or a dict"),
    ({"info_truth": 1}, r"info_truth'\] must be True or False"),
])
@pytest.mark.parametrize("vector", [False, True])
def test_bad_input_is_refused_at_build(config, match, vector):
    with pytest.raises(ValueError, match=match):
        _vec(config, 2) if vector else gym.make("ParachuteGlide-v0", config=config)


def test_an_unstable_preset_may_draw_below_the_boundary():
    env = gym.make("ParachuteGlideUnstable-v0", config={"params_ranges": {"CNalpha": (0.1, 0.3)}, "info_truth": True})
    _, info = env.reset(seed=0)
    assert 0.1 <= info["true_params"][FIELDS.index("CNalpha")] <= 0.3


# --- 6. the task's other users ------------------------------------------------------------------------

def test_copy_rows_replays_the_sensors():
    from parachute_env.envs.task import GlideTask
    env = gym.make("ParachuteGlide-v0", config={"params_ranges": RANGES, "sensor_noise": {**NOISE, "position_bias": 0.05}})
    env.reset(seed=2)
    for _ in range(3):
        env.step(np.zeros(2, np.float32))
    src = env.unwrapped._task
    copy = GlideTask(env.unwrapped.config, 1)
    copy.copy_rows(src, np.array([0]))
    assert np.array_equal(copy.observe(), src.observe())
    a = np.array([[0.3, -0.2]])
    assert np.array_equal(copy.step(a).obs, src.step(a).obs)
    fresh = GlideTask(env.unwrapped.config, 1)
    with pytest.raises(RuntimeError, match="never reset"):
        fresh.step(a)


def test_task_differences_of_the_new_keys():
    from parachute_env.envs.config import make_config, task_differences
    base = make_config()
    assert task_differences(base, make_config(info_truth=True)) == []
    assert task_differences(make_config(sensor_noise={"height": 0.1}), make_config(sensor_noise={"height": 0.1})) == []
    assert task_differences(base, make_config(sensor_noise={"height": 0.1})) == ["sensor_noise"]
    assert task_differences(base, make_config(params_ranges={"CT0": (0.6, 0.8)})) == ["params_ranges"]
