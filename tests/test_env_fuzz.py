"""Property-based fuzzing of ParachuteGlide-v0: random and extreme actions and options."""

import math

import gymnasium as gym
import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

import parachute_env  # noqa: F401
from parachute_env.envs import REASONS
from parachute_env.wind import AltitudePeriodicWind, ShearWind, TimePeriodicWind

finite = st.floats(-1e6, 1e6, allow_nan=False, allow_infinity=False)
extreme = st.one_of(st.floats(-1.0, 1.0), st.sampled_from([-1e30, -1.0, 0.0, 1.0, 1e30]), finite)
winds = st.one_of(
    st.none(),
    st.builds(AltitudePeriodicWind, mean=st.floats(-3, 3), amplitude=st.floats(-1, 1), omega=st.floats(0, 5),
              phase=st.floats(-7, 7)),
    st.builds(TimePeriodicWind, mean=st.floats(-3, 3), amplitude=st.floats(-1, 1), omega=st.floats(0, 5)),
    st.builds(ShearWind, scale=st.floats(0, 0.5), x_gradient=st.floats(-0.05, 0.05), exponent=st.floats(0.2, 1.5)),
)


@settings(max_examples=40, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(seed=st.integers(0, 2**31 - 1), theta0=st.floats(-1.39, 1.39), wind=winds,
       target=st.tuples(st.floats(-300, 300), st.floats(-300, 300)),
       authority=st.floats(0.0, 2.0), actions=st.lists(st.tuples(extreme, extreme), min_size=1, max_size=30))
def test_any_episode_stays_in_the_space_and_ends_with_a_reason(seed, theta0, wind, target, authority, actions):
    env = gym.make("ParachuteGlide-v0", control_authority=authority)
    obs, info = env.reset(seed=seed, options={"theta0": theta0, "wind": wind, "target": target})
    assert env.observation_space.contains(obs)
    for k in range(400):
        a = np.asarray(actions[k % len(actions)], dtype=np.float32)
        obs, reward, term, trunc, info = env.step(a)
        assert env.observation_space.contains(obs), obs
        assert np.all(np.isfinite(obs)) and math.isfinite(reward)
        if term or trunc:
            break
    assert term or trunc, "every episode ends within max_episode_steps"
    assert info["termination_reason"] in REASONS
    assert np.all(np.isfinite(info["landing_point"])) and math.isfinite(info["miss_distance"])
    assert (info["termination_reason"] == "time_limit") == trunc


@pytest.mark.slow
@settings(max_examples=15, deadline=None)
@given(seed=st.integers(0, 2**31 - 1), actions=st.lists(st.tuples(extreme, extreme), min_size=4, max_size=4))
def test_vector_env_stays_in_the_space(seed, actions):
    envs = gym.make_vec("ParachuteGlide-v0", num_envs=4, vectorization_mode="vector_entry_point",
                        control_authority=0.5, wind_omega_range=(0.05, 2.5))
    obs, _ = envs.reset(seed=seed)
    a = np.asarray(actions, dtype=np.float32)
    for _ in range(200):
        obs, rew, term, trunc, info = envs.step(a)
        assert envs.observation_space.contains(obs) and np.all(np.isfinite(rew))


@settings(max_examples=25, deadline=None)
@given(seed=st.integers(0, 2**31 - 1), rate=st.floats(1.5, 10.0), pos=st.floats(60.0, 1000.0),
       mean=st.floats(-40.0, 40.0), authority=st.floats(0.0, 1.0), a0=st.floats(-1, 1), a1=st.floats(-1, 1))
def test_any_config_keeps_observations_in_the_space(seed, rate, pos, mean, authority, a0, a1):
    try:  # a config whose drawn starts are mostly refused is refused when built
        env = gym.make("ParachuteGlide-v0", rate_limit=rate, position_limit=pos, control_authority=authority,
                       max_episode_steps=250)
        obs, _ = env.reset(seed=seed, options={"wind": AltitudePeriodicWind(mean=mean), "target": (0.0, 0.0)})
    except ValueError as err:  # a start outside the space is refused, with the culprit named
        assert "position_limit" in str(err) or "rate_limit" in str(err) or "target" in str(err)
        return
    assert env.observation_space.contains(obs)
    for _ in range(250):
        obs, reward, term, trunc, info = env.step(np.array([a0, a1], np.float32))
        assert env.observation_space.contains(obs) and math.isfinite(reward)
        if term or trunc:
            break
    assert info["termination_reason"] in REASONS
