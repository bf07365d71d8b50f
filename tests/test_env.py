import time
import warnings

import gymnasium as gym
import numpy as np
import pytest
from gymnasium.utils.env_checker import check_env as gym_check_env

import parachute_env
from parachute_env import GlideParams
from parachute_env.dynamics import initial_state
from parachute_env.envs import ParachuteGlideEnv, ParachuteGlideVectorEnv
from parachute_env.simulate import descend
from parachute_env.wind import AltitudePeriodicWind, ShearWind

ALL_IDS = [env_id for env_id in gym.registry if env_id in parachute_env.ENV_IDS]


def run_episode(env, policy, seed=None, options=None):
    obs, info = env.reset(seed=seed, options=options)
    total, n = 0.0, 0
    while True:
        obs, r, term, trunc, info = env.step(policy(obs))
        total += r
        n += 1
        assert env.observation_space.contains(obs)
        if term or trunc:
            return total, n, info


def zero(obs):
    return np.zeros(2, np.float32)


def test_registered_ids():
    assert ALL_IDS == list(parachute_env.ENV_IDS)
    assert parachute_env.ENV_IDS[0] == "ParachuteGlide-v0" and len(parachute_env.ENV_IDS) == 7
    parachute_env.register_envs()  # idempotent
    for env_id in ALL_IDS:
        # The spec states the limit (gym.make adds a TimeLimit); the env's own default is the same.
        assert gym.spec(env_id).max_episode_steps == 400
        env = gym.make(env_id)
        assert env.spec.max_episode_steps == 400 and env.unwrapped.config["max_episode_steps"] == 400
        assert gym.wrappers.TimeAwareObservation(env).observation_space.shape == (15,)


# The Gusty task's checks take > 10 s: slow.
@pytest.mark.parametrize("env_id", [pytest.param(i, marks=pytest.mark.slow) if i == "ParachuteGlideGusty-v0" else i
                                    for i in ALL_IDS])
def test_gymnasium_and_sb3_checkers_pass_without_warnings(env_id):
    from stable_baselines3.common.env_checker import check_env as sb3_check_env

    with warnings.catch_warnings():
        warnings.simplefilter("error")
        env = gym.make(env_id)
        gym_check_env(env.unwrapped)
        sb3_check_env(ParachuteGlideEnv(), warn=True)
        env = gym.make(env_id, render_mode="rgb_array")
        gym_check_env(env.unwrapped, skip_render_check=False)


def test_make_without_import_string():
    env = gym.make("parachute_env:ParachuteGlide-v0")
    assert isinstance(env.unwrapped, ParachuteGlideEnv)


def test_uncontrolled_episode_lands_where_descend_says():
    env = gym.make("ParachuteGlide-v0")
    theta0 = np.deg2rad(6.0)
    _, n, info = run_episode(env, zero, seed=3, options={"theta0": theta0, "wind": None})
    ref = descend(initial_state(theta0, GlideParams()), GlideParams(), None)
    assert info["termination_reason"] == "landed"
    np.testing.assert_allclose(info["landing_point"], ref.x_land[0, [3, 4]], atol=1e-10)
    assert info["flight_time"] == pytest.approx(ref.t_land[0], abs=1e-10)
    assert 100 <= n <= 200
    # In the paper's wind too (the kernel takes each wind the same way).
    wind = AltitudePeriodicWind(omega=0.4817)
    _, _, info = run_episode(env, zero, seed=3, options={"theta0": theta0, "wind": wind})
    np.testing.assert_allclose(info["landing_point"], descend(initial_state(theta0), None, wind).landing_point[0],
                               atol=1e-10)


def test_trim_glide_episode_against_the_closed_form():
    # theta0 = 0 in calm air is the steady glide: air speed 1 at alpha0 from the vertical, from the
    # start height e (Eq. 22) to z1 = 60. It lands (60 - e) tan(alpha0) along +x1 after (60 - e) / cos(alpha0).
    env = gym.make("ParachuteGlide-v0")
    _, _, info = run_episode(env, zero, seed=0, options={"theta0": 0.0, "wind": None})
    p = GlideParams()
    drop = 60.0 - p.e
    assert info["termination_reason"] == "landed"
    np.testing.assert_allclose(info["landing_point"], [drop * np.tan(p.alpha0), 0.0], atol=1e-9)
    assert info["flight_time"] == pytest.approx(drop / np.cos(p.alpha0), abs=1e-9)


def test_return_tracks_the_miss():
    env = gym.make("ParachuteGlide-v0", effort_cost=0.0)
    R = 60.0 * np.tan(GlideParams().alpha0)
    for seed in range(3):
        obs, info = env.reset(seed=seed)
        d0 = info["distance"]
        total, _, end = run_episode(env, zero, seed=seed)
        assert total == pytest.approx((d0 - 2 * end["miss_distance"]) / R, abs=1e-6)


def test_seeded_resets_are_reproducible():
    env = gym.make("ParachuteGlide-v0", wind_omega_range=(0.1, 2.0), wind_phase_range=(0.0, 6.28))
    a = [env.reset(seed=11)[0] for _ in range(2)]
    np.testing.assert_array_equal(a[0], a[1])
    assert not np.array_equal(env.reset(seed=12)[0], a[0])


def test_theta0_follows_the_beta_law():
    env = ParachuteGlideEnv(theta0_range=(0.0, 0.2), beta_a=1.0, beta_b=3.0)
    env.reset(seed=0)
    th = np.array([env.reset()[0][0] for _ in range(3000)])
    s = th / 0.2  # Beta(2, 4): mean 1/3, variance 2 * 4 / (36 * 7)
    assert abs(s.mean() - 1 / 3) < 4 * np.sqrt(8 / 252 / 3000)
    assert abs(s.var() - 8 / 252) < 0.004


def test_targets_fill_the_disc_around_the_wind_drift():
    # Closed form of the drift point for the default wind 1 + 0.1 sin(0.1 z1), gliding down at the
    # steady rate cos(alpha0): x_drift = int V_w dz1 / cos(alpha0) from z1(0) = e to 60.
    p = GlideParams()
    drift = ((60 - p.e) + (np.cos(0.1 * p.e) - np.cos(6.0))) / np.cos(p.alpha0)
    R = 60.0 * np.tan(p.alpha0)
    env = ParachuteGlideEnv()
    env.reset(seed=0)
    targets = []
    for _ in range(400):
        env.reset()
        targets.append(env._task.target[0].copy())
    targets = np.array(targets)
    r = np.hypot(targets[:, 0] - drift, targets[:, 1])
    assert r.max() < R / 2 + 0.5 and r.max() > 0.45 * R
    # Uniform in a disc of radius R/2: E[r^2] = (R/2)^2 / 2.
    assert np.mean(r**2) == pytest.approx((R / 2) ** 2 / 2, rel=0.15)
    # The uncontrolled parachute glides R beyond the drift point: it misses every target.
    _, _, end = run_episode(env, zero)
    assert end["miss_distance"] > R / 2 - 1


def test_target_density_radius_spreads_the_distance_from_the_drift_point_uniformly():
    """target_density="radius": the distance from the drift point is U[0, r R] (Kolmogorov-Smirnov
    against the closed-form CDF), where the default draw's is sqrt(U) r R; same drift point."""
    from scipy import stats

    p = GlideParams()
    drift = ((60 - p.e) + (np.cos(0.1 * p.e) - np.cos(6.0))) / np.cos(p.alpha0)
    R = 60.0 * np.tan(p.alpha0)
    n = 2000
    dist = {}
    for density in ("area", "radius"):
        env = gym.make_vec("ParachuteGlide-v0", num_envs=n, vectorization_mode="vector_entry_point",
                           config={"target_radius": 0.9, "target_density": density})
        env.reset(seed=7)
        t = env.unwrapped._task.target
        dist[density] = np.hypot(t[:, 0] - drift, t[:, 1]) / (0.9 * R)
    assert stats.kstest(dist["radius"], "uniform").pvalue > 1e-3
    assert stats.kstest(dist["area"] ** 2, "uniform").pvalue > 1e-3
    assert stats.kstest(dist["radius"] ** 2, "uniform").pvalue < 1e-6  # the two laws differ
    with pytest.raises(ValueError, match="target_density"):
        gym.make("ParachuteGlide-v0", config={"target_density": "volume"})


def test_bad_actions_and_options():
    env = gym.make("ParachuteGlide-v0")
    env.reset(seed=0)
    with pytest.raises(ValueError, match="action must be finite"):
        env.step(np.array([np.nan, 0.0], np.float32))
    with pytest.raises(ValueError, match="action must have shape"):
        env.step(np.zeros(3, np.float32))
    with pytest.raises(ValueError, match="unknown reset options"):
        env.reset(options={"theta": 0.1})
    with pytest.raises(ValueError, match="theta0"):
        env.reset(options={"theta0": 2.0})
    with pytest.raises(ValueError, match=r"options\['theta0'\] \(radians\) must be finite, got nan"):
        env.reset(options={"theta0": np.nan})
    with pytest.raises(ValueError, match=r"options\['theta0'\] \(radians\) must be a real number"):
        env.reset(options={"theta0": True})
    with pytest.raises(ValueError, match="target"):
        env.reset(options={"target": (np.nan, 0.0)})
    with pytest.raises(ValueError, match="unknown config key 'gravity'"):
        gym.make("ParachuteGlide-v0", config={"gravity": 9.8})
    with pytest.raises(ValueError, match="config must be a dict"):
        ParachuteGlideEnv(config=[("z_ground", 50.0)])
    with pytest.raises(ValueError, match="control_dt"):
        gym.make("ParachuteGlide-v0", control_dt=0.12)
    with pytest.raises(ValueError, match="wind_omega_range"):
        gym.make("ParachuteGlide-v0", wind=None, wind_omega_range=(0.1, 1.0))


def test_out_of_range_actions_are_clipped():
    env = gym.make("ParachuteGlide-v0")
    env.reset(seed=5)
    a = env.step(np.array([7.0, -3.0], np.float32))[0]
    env.reset(seed=5)
    b = env.step(np.array([1.0, -1.0], np.float32))[0]
    np.testing.assert_array_equal(a, b)


def test_custom_wind_option_runs_on_the_numpy_path():
    env = gym.make("ParachuteGlide-v0")
    shear = ShearWind(scale=0.1, x_gradient=0.01)  # mild enough to land (the default law ends in a failure)
    _, _, a = run_episode(env, zero, seed=1, options={"theta0": 0.05, "wind": shear, "target": (60.0, 0.0)})
    _, _, b = run_episode(env, zero, seed=1, options={"theta0": 0.05, "wind": lambda x, z, t: shear(x, z, t),
                                                      "target": (60.0, 0.0)})
    assert a["termination_reason"] == b["termination_reason"] == "landed"
    np.testing.assert_allclose(a["landing_point"], b["landing_point"], atol=1e-10)
    assert a["flight_time"] == pytest.approx(b["flight_time"], abs=1e-10)


def test_attitude_failure_ends_the_episode_inside_the_space():
    env = gym.make("ParachuteGlide-v0", control_authority=1.0)
    _, _, info = run_episode(env, lambda obs: np.array([1.0, 1.0], np.float32), seed=0)
    assert info["termination_reason"] in ("attitude_failure", "diverged")


@pytest.mark.slow
def test_rgb_array_rendering_and_record_video(tmp_path):
    pytest.importorskip("matplotlib")
    pytest.importorskip("moviepy")
    from gymnasium.wrappers import RecordVideo

    env = RecordVideo(gym.make("ParachuteGlide-v0", render_mode="rgb_array"), str(tmp_path / "videos"),
                      episode_trigger=lambda k: True, video_length=15, disable_logger=True)
    env.reset(seed=0)
    for _ in range(15):
        env.step(np.zeros(2, np.float32))
    env.close()
    videos = list((tmp_path / "videos").glob("*.mp4"))
    assert videos and videos[0].stat().st_size > 1000


def test_rgb_array_frame():
    pytest.importorskip("matplotlib")
    env = gym.make("ParachuteGlide-v0", render_mode="rgb_array")
    env.reset(seed=0)
    env.step(np.zeros(2, np.float32))
    frame = env.render()
    assert frame.dtype == np.uint8 and frame.ndim == 3 and frame.shape[2] == 3
    assert frame.std() > 10  # something is drawn


# --- vector env ----------------------------------------------------------------------------------

def test_make_vec_returns_the_native_vector_env():
    envs = gym.make_vec("ParachuteGlide-v0", num_envs=3, vectorization_mode="vector_entry_point")
    assert isinstance(envs.unwrapped, ParachuteGlideVectorEnv)
    assert envs.metadata["autoreset_mode"] == gym.vector.AutoresetMode.NEXT_STEP
    obs, _ = envs.reset(seed=0)
    assert obs.shape == (3, 14) and envs.observation_space.contains(obs)


# 70: the batched lane-block kernel (n >= 64) rather than the serial one (> 10 s: slow)
@pytest.mark.parametrize("n", [4, pytest.param(70, marks=pytest.mark.slow)])
def test_vector_env_reproduces_the_single_env_step_for_step(n):
    seed = 100
    tol_obs, tol_rew = (0.0, 0.0) if n < 64 else (1e-5, 1e-12)
    cfg = {"wind_omega_range": (0.1, 2.0), "wind_amplitude_range": (0.0, 0.2)}
    envs = ParachuteGlideVectorEnv(num_envs=n, max_episode_steps=150, config=cfg)
    singles = [gym.make("ParachuteGlide-v0", config={**cfg, "max_episode_steps": 150}) for _ in range(n)]
    rng = np.random.default_rng(0)
    vobs, _ = envs.reset(seed=seed)
    sobs = [e.reset(seed=seed + i)[0] for i, e in enumerate(singles)]
    np.testing.assert_array_equal(vobs, np.array(sobs))
    done = [False] * n
    episodes = 0
    for _ in range(450):
        actions = rng.uniform(-1.2, 1.2, size=(n, 2)).astype(np.float32)
        vobs, vrew, vterm, vtrunc, vinfo = envs.step(actions)
        for i, e in enumerate(singles):
            if done[i]:  # NEXT_STEP autoreset: this step restarts env i
                o, _ = e.reset()
                r, te, tr = 0.0, False, False
                done[i] = False
            else:
                o, r, te, tr, info = e.step(actions[i])
                done[i] = te or tr
                if done[i]:
                    episodes += 1
                    assert vinfo["_termination_reason"][i]
                    assert vinfo["termination_reason"][i] == info["termination_reason"]
                    np.testing.assert_allclose(vinfo["landing_point"][i], info["landing_point"], rtol=0,
                                               atol=1e3 * tol_rew)
            # The serial kernel is the single env's own: bit for bit. The lane-block kernel compiles the
            # same source into SIMD code, whose fused multiply-adds may round the last bit otherwise.
            np.testing.assert_allclose(vobs[i], o, rtol=0, atol=tol_obs)
            assert vrew[i] == pytest.approx(r, abs=tol_rew, rel=0) and vterm[i] == te and vtrunc[i] == tr
    assert episodes >= 6


def test_vector_env_truncates():
    envs = ParachuteGlideVectorEnv(num_envs=2, max_episode_steps=5)
    envs.reset(seed=0)
    for _ in range(4):
        assert not envs.step(np.zeros((2, 2)))[3].any()
    _, _, term, trunc, info = envs.step(np.zeros((2, 2)))
    assert trunc.all() and not term.any()
    assert list(info["termination_reason"]) == ["time_limit", "time_limit"]
    obs, rew, term, trunc, _ = envs.step(np.zeros((2, 2)))
    assert np.all(rew == 0) and not (term | trunc).any() and np.all(obs[:, 11] > 59)


def test_vector_env_bad_input():
    envs = ParachuteGlideVectorEnv(num_envs=2)
    with pytest.raises(RuntimeError):
        envs.step(np.zeros((2, 2)))
    envs.reset(seed=0)
    with pytest.raises(ValueError, match="actions must have shape"):
        envs.step(np.zeros((3, 2)))
    with pytest.raises(ValueError, match="actions must be finite"):
        envs.step(np.array([[0.0, np.inf], [0.0, 0.0]]))
    with pytest.raises(ValueError, match="num_envs"):
        ParachuteGlideVectorEnv(num_envs=0)


def test_single_env_truncates_with_a_reason():
    # A ground far below: the descent outlasts the step limit.
    env = gym.make("ParachuteGlide-v0", config={"z_ground": 1e3, "position_limit": 1e4, "max_episode_steps": 30})
    _, n, info = run_episode(env, zero, seed=0)
    assert n == 30 and info["termination_reason"] == "time_limit"
    assert set(info) >= {"landing_point", "miss_distance", "flight_time", "max_abs_theta", "control_effort"}


def test_reset_refuses_starts_outside_the_space():
    env = gym.make("ParachuteGlide-v0")
    with pytest.raises(ValueError, match=r"options\['target'\]"):
        env.reset(options={"target": (1e4, 0.0)})
    with pytest.raises(ValueError, match="rate_limit"):
        gym.make("ParachuteGlide-v0", rate_limit=0.5).reset(seed=0)
    with pytest.raises(ValueError, match="position_limit"):
        gym.make("ParachuteGlide-v0", position_limit=5.0).reset(seed=0)
    # The paper's shear law: the steady glide tumbles, so there is no reachable region.
    with pytest.raises(ValueError, match="does not land"):
        gym.make("ParachuteGlide-v0", wind=ShearWind()).reset(seed=0)


@pytest.mark.parametrize("config, match", [({"wind": ShearWind()}, "no valid start.*does not land"),
                                           ({"target_radius": 1000.0}, "64 of 64 trial starts.*position_limit")])
@pytest.mark.parametrize("vector", [False, True])
def test_a_config_with_no_valid_start_is_refused_when_the_env_is_built(config, match, vector):
    """Not at the first autoreset inside step(): the vector env used to build with these configs,
    take a first reset naming its targets, and raise at the step where an episode ended."""
    with pytest.raises(ValueError, match=match):
        if vector:
            gym.make_vec("ParachuteGlide-v0", num_envs=3, vectorization_mode="vector_entry_point", config=config)
        else:
            gym.make("ParachuteGlide-v0", config=config)


def test_strong_wind_keeps_observations_in_the_space():
    env = gym.make("ParachuteGlide-v0")
    obs, _ = env.reset(seed=0, options={"wind": AltitudePeriodicWind(mean=300.0), "target": (0.0, 0.0)})
    for _ in range(10):
        obs, _, term, trunc, info = env.step(np.zeros(2, np.float32))
        assert env.observation_space.contains(obs)
        if term or trunc:
            break
    assert info["termination_reason"] == "out_of_bounds"


def test_vector_env_with_a_custom_wind_on_a_reset_mask():
    n = 5
    wind = lambda x1, z1, t: AltitudePeriodicWind(omega=0.3)(x1, z1, t)  # noqa: E731
    envs = ParachuteGlideVectorEnv(num_envs=n)
    single = gym.make("ParachuteGlide-v0")
    envs.reset(seed=7)
    mask = np.array([False, True, False, True, False])
    obs, _ = envs.reset(options={"wind": wind, "theta0": 0.05, "target": (50.0, 3.0), "reset_mask": mask})
    ref, _ = single.reset(options={"wind": wind, "theta0": 0.05, "target": (50.0, 3.0)})
    np.testing.assert_array_equal(obs[1], ref)
    a = np.full((n, 2), 0.3, np.float32)
    for _ in range(20):
        obs, *_ = envs.step(a)
        ref, *_ = single.step(a[1])
    np.testing.assert_allclose(obs[1], ref, rtol=0, atol=1e-6)
    assert envs.observation_space.contains(obs)


def test_render_before_reset_is_an_error():
    pytest.importorskip("matplotlib")
    env = ParachuteGlideEnv(render_mode="rgb_array")
    with pytest.raises(RuntimeError, match="before reset"):
        env.render()


# --- constructor keywords, info keys, time limits, success -----------------------------------------

@pytest.mark.parametrize("cls", [ParachuteGlideEnv, ParachuteGlideVectorEnv])
def test_unknown_keyword_is_the_type_error_python_raises(cls):
    # What Python says for a function without **kwargs; clients (torchrl) retry without the keyword on it.
    def plain(render_mode=None):
        pass

    with pytest.raises(TypeError) as python:
        plain(frameskip=4)
    with pytest.raises(TypeError, match="unexpected keyword argument 'frameskip'") as err:
        cls(frameskip=4)
    assert str(python.value).split("()")[1] in str(err.value) and "control_authority" in str(err.value)
    with pytest.raises(TypeError, match="unexpected keyword argument 'frameskip'"):
        gym.make("ParachuteGlideGusty-v0", frameskip=4)


def _check_info(info, env):
    from parachute_env.envs.glide import INFO_KEYS

    assert tuple(info) == INFO_KEYS
    for key in ("distance", "miss_distance", "flight_time", "max_abs_theta", "control_effort"):
        assert type(info[key]) is np.float64 and np.isfinite(info[key]), key
    assert type(info["is_success"]) is np.bool_ and isinstance(info["termination_reason"], str)
    task = env.unwrapped._task
    np.testing.assert_array_equal(info["landing_point"], task.X[0, [3, 4]])
    assert info["miss_distance"] == pytest.approx(np.hypot(*(task.X[0, [3, 4]] - task.target[0])), rel=1e-14)
    assert info["flight_time"] == task.T[0]


def test_every_info_carries_the_same_keys_as_numpy_scalars():
    env = gym.make("ParachuteGlide-v0")
    obs, info = env.reset(seed=4)
    _check_info(info, env)
    assert info["termination_reason"] == "" and info["flight_time"] == 0.0 and not info["is_success"]
    for k in range(1, 401):
        obs, _, term, trunc, info = env.step(np.full(2, 0.2, np.float32))
        _check_info(info, env)
        if term or trunc:
            break
        assert info["flight_time"] == pytest.approx(0.5 * k, abs=1e-9)  # control_dt 0.5 per step
        assert info["termination_reason"] == "" and not info["is_success"]
    assert info["termination_reason"] == "landed"


def test_is_success_is_a_landing_within_the_radius():
    from parachute_env.envs.glide import SUCCESS_RADIUS

    assert SUCCESS_RADIUS == 0.5
    env = gym.make("ParachuteGlide-v0")
    # theta0 = 0 in calm air: the steady glide lands at x1 = (60 - e) tan(alpha0), y1 = 0 (closed form).
    p = GlideParams()
    x_land = (60.0 - p.e) * np.tan(p.alpha0)
    for dy, success in [(0.0, True), (0.49, True), (0.51, False), (5.0, False)]:
        _, _, info = run_episode(env, zero, options={"theta0": 0.0, "wind": None, "target": (x_land, dy)})
        assert info["termination_reason"] == "landed" and info["miss_distance"] == pytest.approx(dy, abs=1e-8)
        assert info["is_success"] == success
    # A failure is never a success, however close.
    env = gym.make("ParachuteGlide-v0", control_authority=1.0)
    _, _, info = run_episode(env, lambda o: np.ones(2, np.float32), seed=0)
    assert info["termination_reason"] != "landed" and not info["is_success"]


@pytest.mark.parametrize("env_id", ALL_IDS)
def test_an_outer_time_limit_truncates_with_a_reason(env_id):
    env = gym.make(env_id, max_episode_steps=7)
    assert env.spec.max_episode_steps == 7
    _, n, info = run_episode(env, zero, seed=1)
    assert n == 7 and info["termination_reason"] == "time_limit"
    # A TimeLimit wrapped by hand, and one that outlasts the config's limit (the smaller one wins).
    env = gym.wrappers.TimeLimit(ParachuteGlideEnv(preset=None if env_id == "ParachuteGlide-v0" else env_id), 9)
    _, n, info = run_episode(env, zero, seed=1)
    assert n == 9 and info["termination_reason"] == "time_limit"
    env = gym.make(env_id, max_episode_steps=50, config={"max_episode_steps": 3})
    _, n, info = run_episode(env, zero, seed=1)
    assert n == 3 and info["termination_reason"] == "time_limit"
    # A user's own TimeLimit around gym.make's (400): the tighter one, outermost, wins (issue 33).
    env = gym.wrappers.TimeLimit(gym.make(env_id), 50)
    _, n, info = run_episode(env, zero, seed=1)
    assert n == 50 and info["termination_reason"] == "time_limit" and not info["is_success"]
    env = gym.wrappers.TimeLimit(gym.wrappers.TimeLimit(gym.make(env_id, max_episode_steps=11), 300), 200)
    _, n, info = run_episode(env, zero, seed=1)
    assert n == 11 and info["termination_reason"] == "time_limit"


def test_landing_reward_charges_an_outer_time_limit_like_its_own():
    cfg = {"reward": "landing", "failure_penalty": 10.0}
    a = gym.make("ParachuteGlide-v0", max_episode_steps=6, config=cfg)
    b = ParachuteGlideEnv(config={**cfg, "max_episode_steps": 6})
    ra, _, ia = run_episode(a, zero, seed=2)
    rb, _, ib = run_episode(b, zero, seed=2)
    assert ra == rb and ia["termination_reason"] == ib["termination_reason"] == "time_limit"
    assert ra == pytest.approx(-ia["miss_distance"] - 10.0 - 0.0, abs=1e-12)


def test_miss_scale_makes_the_touchdown_penalty_logarithmic_and_nothing_else():
    """miss_scale s: the same flights, every step's reward the same but the touchdown's, which is
    s ln(1 + miss / s) instead of the miss (closed form); a truncation is still charged linearly;
    the key shapes only the reward (a policy may fly a config that differs in it) and is refused
    by name when it is not a finite number >= 0 or the reward is not the landing one."""
    from parachute_env.envs.task import make_config, task_differences

    s = 0.05
    for steps, reason in ((None, "landed"), (6, "time_limit")):
        kw = {} if steps is None else {"max_episode_steps": steps}
        lin = gym.make("ParachuteGlideGusty-v0", config={"reward": "landing", "failure_penalty": 10.0}, **kw)
        log = gym.make("ParachuteGlideGusty-v0", config={"reward": "landing", "failure_penalty": 10.0,
                                                          "miss_scale": s}, **kw)
        lin.reset(seed=3)
        log.reset(seed=3)
        while True:
            o1, r1, t1, u1, i1 = lin.step(np.array([0.3, -0.2], np.float32))
            o2, r2, t2, u2, i2 = log.step(np.array([0.3, -0.2], np.float32))
            np.testing.assert_array_equal(o1, o2)
            if t1 or u1:
                break
            assert r1 == r2
        assert (t2 or u2) and i1["termination_reason"] == i2["termination_reason"] == reason
        d = float(i1["miss_distance"])
        if reason == "landed":
            assert d > s and r1 - r2 == pytest.approx(s * np.log1p(d / s) - d, abs=1e-9)
        else:
            assert r2 == r1 == pytest.approx(-d - 10.0 - 0.01 * (0.3**2 + 0.2**2), abs=1e-6)  # effort_cost 0.01
    a = make_config({"reward": "landing"})
    assert task_differences(a, make_config({"reward": "landing", "miss_scale": s})) == []
    for bad in (float("nan"), -0.1):
        with pytest.raises(ValueError, match="miss_scale"):
            gym.make("ParachuteGlide-v0", config={"reward": "landing", "miss_scale": bad})
    with pytest.raises(ValueError, match="give config\\['reward'\\] 'landing'"):
        gym.make("ParachuteGlide-v0", config={"miss_scale": s})


def test_help_without_importing_the_envs_module():
    import subprocess
    import sys

    code = "import parachute_env, pydoc; print(pydoc.render_doc(parachute_env.envs.ParachuteGlideEnv)[:200])"
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=120)
    assert out.returncode == 0, out.stderr
    assert "ParachuteGlideEnv" in out.stdout


# --- vector env: autoreset modes against Gymnasium's SyncVectorEnv over single envs ----------------

def _same_info(a, b, n):
    """Two Gymnasium vector info dicts hold the same entries (dtypes aside: SyncVectorEnv stores
    numpy bools in object arrays)."""
    assert set(a) == set(b), set(a) ^ set(b)
    for key in a:
        if key == "final_obs":
            for i in range(n):
                assert (a[key][i] is None) == (b[key][i] is None)
                if a[key][i] is not None:
                    np.testing.assert_array_equal(a[key][i], b[key][i])
        elif key == "final_info":
            _same_info(a[key], b[key], n)
        elif key.startswith("_") or a[key].dtype == object or b[key].dtype == object:
            assert list(a[key]) == list(b[key]), key
        else:
            np.testing.assert_array_equal(a[key], b[key], err_msg=key)


@pytest.mark.parametrize("mode", list(gym.vector.AutoresetMode))
def test_vector_env_autoreset_modes_match_sync_vector_env(mode):
    n, seed, cfg = 4, 21, {"max_episode_steps": 25, "wind_omega_range": (0.1, 0.5)}
    envs = ParachuteGlideVectorEnv(num_envs=n, config=cfg, autoreset_mode=mode)
    assert envs.autoreset_mode == mode and envs.metadata["autoreset_mode"] == mode
    assert ParachuteGlideVectorEnv.metadata["autoreset_mode"] == gym.vector.AutoresetMode.NEXT_STEP
    ref = gym.vector.SyncVectorEnv([lambda: ParachuteGlideEnv(config=cfg) for _ in range(n)], autoreset_mode=mode)
    a, ia = envs.reset(seed=seed)
    b, ib = ref.reset(seed=seed)
    np.testing.assert_array_equal(a, b)
    _same_info(ia, ib, n)
    rng = np.random.default_rng(3)
    ends = finals = 0
    for _ in range(120):
        act = rng.uniform(-1, 1, (n, 2)).astype(np.float32)
        out, want = envs.step(act), ref.step(act)
        for x, y in zip(out[:4], want[:4]):
            np.testing.assert_array_equal(x, y)
        _same_info(out[4], want[4], n)
        done = out[2] | out[3]
        ends += int(done.sum())
        if mode == gym.vector.AutoresetMode.DISABLED and done.any():
            with pytest.raises(RuntimeError, match="DISABLED"):
                envs.step(act)
            a, ia = envs.reset(options={"reset_mask": done})
            b, ib = ref.reset(options={"reset_mask": done})
            np.testing.assert_array_equal(a, b)
            _same_info(ia, ib, n)
        finals += int(out[4].get("_final_obs", np.zeros(n, bool)).sum())
    assert ends >= 3 * n
    assert finals == (ends if mode == gym.vector.AutoresetMode.SAME_STEP else 0)


def test_vector_env_autoreset_mode_through_make_vec_and_bad_values():
    envs = gym.make_vec("ParachuteGlide-v0", num_envs=2, vectorization_mode="vector_entry_point",
                        autoreset_mode=gym.vector.AutoresetMode.SAME_STEP)
    assert envs.metadata["autoreset_mode"] == gym.vector.AutoresetMode.SAME_STEP
    assert envs.unwrapped.max_episode_steps == 400
    with pytest.raises(ValueError, match="autoreset_mode must be one of"):
        ParachuteGlideVectorEnv(num_envs=2, autoreset_mode="sometimes")


def test_vector_env_refuses_to_step_after_a_failed_reset():
    envs = ParachuteGlideVectorEnv(num_envs=3)
    envs.reset(seed=0)
    envs.step(np.zeros((3, 2)))
    with pytest.raises(ValueError, match="does not land"):
        envs.reset(options={"wind": ShearWind()})
    with pytest.raises(RuntimeError, match=r"failed \(ValueError: .*does not land"):
        envs.step(np.zeros((3, 2)))
    # A partial reset cannot leave the broken sub-envs behind; a full one repairs everything.
    with pytest.raises(ValueError, match="failed reset"):
        envs.reset(options={"reset_mask": np.array([True, False, False])})
    obs, _ = envs.reset(seed=0)
    ref, _ = ParachuteGlideVectorEnv(num_envs=3).reset(seed=0)
    np.testing.assert_array_equal(obs, ref)
    envs.step(np.zeros((3, 2)))
    # The single env too.
    env = gym.make("ParachuteGlide-v0")
    env.reset(seed=0)
    with pytest.raises(ValueError, match="does not land"):
        env.reset(options={"wind": ShearWind()})
    with pytest.raises(RuntimeError, match=r"reset\(\) that failed \(ValueError"):
        env.step(np.zeros(2, np.float32))
    env.reset(seed=0)
    env.step(np.zeros(2, np.float32))


def test_first_vector_reset_must_start_every_sub_env():
    envs = ParachuteGlideVectorEnv(num_envs=3)
    with pytest.raises(ValueError, match=r"leaves out sub-envs \[0, 2\], which were never started"):
        envs.reset(seed=0, options={"reset_mask": np.array([False, True, False])})
    with pytest.raises(RuntimeError, match="before reset"):
        envs.step(np.zeros((3, 2)))
    with pytest.raises(ValueError, match="at least one"):
        envs.reset(options={"reset_mask": np.zeros(3, bool)})
    envs.reset(seed=0)
    obs, _ = envs.reset(options={"reset_mask": np.array([False, True, False])})  # partial: fine once started
    assert envs.observation_space.contains(obs)


# --- pickling and fork safety --------------------------------------------------------------------

def test_pickle_and_deepcopy_after_rendering():
    import copy
    import pickle

    pytest.importorskip("matplotlib")
    env = gym.make("ParachuteGlide-v0", render_mode="rgb_array")
    env.reset(seed=0)
    env.step(np.full(2, 0.3, np.float32))
    frame = env.render()
    clones = [pickle.loads(pickle.dumps(env)), copy.deepcopy(env)]
    want = env.step(np.full(2, -0.4, np.float32))
    for clone in clones:
        got = clone.step(np.full(2, -0.4, np.float32))
        np.testing.assert_array_equal(got[0], want[0])
        assert got[1] == want[1] and got[4]["distance"] == want[4]["distance"]
        assert clone.render().shape == frame.shape  # the renderer is rebuilt on demand


FORK_CHILD = """
import multiprocessing as mp, numpy as np, parachute_env
from parachute_env.envs import ParachuteGlideVectorEnv

def rewards():
    env = ParachuteGlideVectorEnv(num_envs=80)  # >= 64: the parallel kernel
    env.reset(seed=5)
    return env.step(np.full((80, 2), 0.5))[1]

def child(q):
    q.put(rewards())

if __name__ == "__main__":
    parent = rewards()  # the parent runs the parallel kernel first
    ctx = mp.get_context("fork")
    q = ctx.Queue()
    p = ctx.Process(target=child, args=(q,))
    p.start()
    p.join(120)  # 80 rewards fit the queue's pipe: the child exits without waiting for a reader
    assert p.exitcode == 0, p.exitcode
    got = q.get(timeout=10)
    np.testing.assert_array_equal(got, parent)
    print("ok", len(got))
"""


def test_forked_child_runs_the_parallel_kernel_after_its_parent(tmp_path):
    import os
    import subprocess
    import sys

    script = tmp_path / "fork_child.py"
    script.write_text(FORK_CHILD)
    env = {k: v for k, v in os.environ.items() if k != "NUMBA_THREADING_LAYER"}
    out = subprocess.run([sys.executable, str(script)], capture_output=True, text=True, timeout=300, env=env)
    assert out.returncode == 0 and out.stdout.startswith("ok 80"), out.stdout + out.stderr


# --- starts the rules refuse are drawn again ------------------------------------------------------

def _count_draws(task):
    """Count the task's draw rounds (calls[0]) and the starts they refused (calls[1])."""
    calls = [0, 0]
    start = task._start

    def counted(*args):
        refused, cause = start(*args)
        calls[0] += 1
        calls[1] += int(refused.sum())
        return refused, cause

    task._start = counted
    return calls


def test_refused_targets_are_drawn_again_from_the_conditioned_law():
    # Calm air: the drift point is the drop point, so targets are uniform in a disc of radius
    # a = 0.9 R about it; position_limit h = 20 < a refuses the four segments outside the square
    # |x|, |y| <= h. A start is accepted with probability p = 1 - 4 (a^2 acos(h/a) - h sqrt(a^2 - h^2)) / (pi a^2)
    # (a < h sqrt 2: the segments do not overlap), so a reset takes 1/p draws on average.
    a, h, m = 0.9 * 60 * np.tan(GlideParams().alpha0), 20.0, 600
    p = 1 - 4 * (a**2 * np.arccos(h / a) - h * np.sqrt(a**2 - h**2)) / (np.pi * a**2)
    env = ParachuteGlideEnv(config={"wind": None, "target_radius": 0.9, "position_limit": h})
    env.reset(seed=0)
    calls = _count_draws(env._task)
    targets = []
    for _ in range(m):
        env.reset()
        targets.append(env._task.target[0] - env._task.X[0, [3, 4]])
    assert np.abs(targets).max() <= h
    se = np.sqrt((1 - p) / p**2 / m)  # geometric number of draws
    assert abs(calls[0] / m - 1 / p) < 4 * se and calls[0] > m
    # A position_limit that refuses every draw is an error when the env is built, naming it.
    with pytest.raises(ValueError, match=r"64 of 64 trial starts .*config\['position_limit'\]"):
        gym.make("ParachuteGlide-v0", position_limit=5.0).reset(seed=0)


def test_autoreset_never_raises_on_a_wind_the_steady_glide_does_not_land_in():
    # Strong gusts near the 0.4817 resonance: about 2 % of the drawn winds tumble the steady glide.
    cfg = {"wind_amplitude_range": (0.0, 0.8), "wind_omega_range": (0.3, 0.6), "max_episode_steps": 3}
    envs = ParachuteGlideVectorEnv(num_envs=64, config=cfg)
    envs.reset(seed=0)
    calls = _count_draws(envs._task)
    restarts = 0
    for _ in range(40):
        obs, _, term, trunc, _ = envs.step(np.zeros((64, 2)))
        restarts += int((envs._prev_done).sum())
        assert envs.observation_space.contains(obs)
    assert restarts >= 600 and calls[1] > 0  # some draws were refused and drawn again
    # The same seed in the single env: the same start after the same redraws.
    single = ParachuteGlideEnv(config=cfg)
    for i in (0, 17, 63):
        np.testing.assert_array_equal(ParachuteGlideVectorEnv(num_envs=64, config=cfg).reset(seed=5)[0][i],
                                      single.reset(seed=5 + i)[0])


def test_complex_actions_bool_seeds_and_unbounded_limits_are_named():
    env = gym.make("ParachuteGlide-v0").unwrapped
    env.reset(seed=0)
    with pytest.raises(ValueError, match="action must be real numbers, got dtype complex128"):
        env.step(np.array([0.1 + 1e-3j, 0.0]))
    for seed in (True, 1.5, -1):
        with pytest.raises(ValueError, match=r"seed must be None or an integer >= 0"):
            env.reset(seed=seed)
    venv = gym.make_vec("ParachuteGlide-v0", num_envs=2, vectorization_mode="vector_entry_point")
    with pytest.raises(ValueError, match=r"reset\(seed=\.\.\.\) must be None or an integer >= 0, got True"):
        venv.reset(seed=[0, True])
    venv.reset(seed=np.int64(3))  # numpy integers are seeds
    with pytest.raises(ValueError, match="actions must be real numbers"):
        venv.step(np.zeros((2, 2), complex))
    with pytest.raises(ValueError, match="within float32 range"):
        gym.make("ParachuteGlide-v0", config={"position_limit": 1e39})


def test_human_rendering_without_a_display_draws_nothing_and_costs_nothing():
    pytest.importorskip("matplotlib")
    import matplotlib

    if matplotlib.get_backend().lower() != "agg":
        pytest.skip("a display: human rendering draws")
    env = gym.make("ParachuteGlide-v0", render_mode="human")
    env.reset(seed=0)
    start = time.perf_counter()
    for _ in range(20):
        env.step(np.zeros(2, np.float32))
    assert (time.perf_counter() - start) / 20 < 0.02  # drawing a frame takes ~0.2 s
    assert env.unwrapped._renderer is None
