"""Tests of the classical guidance baseline :mod:`agents.heuristic`."""

import gymnasium as gym
import numpy as np
import pytest

import parachute_env  # noqa: F401  (registers ParachuteGlide-v0)
from agents.heuristic import GuidanceController

N_SEEDS = 20


def _first_episodes(policy, seed: int, n: int = N_SEEDS):
    """Miss distance, termination reason and every action of the first episode of n sub-envs."""
    envs = gym.make_vec("ParachuteGlide-v0", num_envs=n, vectorization_mode="vector_entry_point")
    obs, _ = envs.reset(seed=seed)
    done = np.zeros(n, bool)
    miss = np.full(n, np.nan)
    reason = np.empty(n, dtype=object)
    actions = []
    while not done.all():
        act = policy(obs)
        actions.append(act[~done])
        obs, _, term, trunc, info = envs.step(act)
        new = (term | trunc) & ~done  # every info carries the keys: the end values are at the episode's end
        miss[new] = info["miss_distance"][new]
        reason[new] = info["termination_reason"][new]
        done |= new
    envs.close()
    return miss, reason, np.concatenate(actions)


def test_beats_uncontrolled_parachute():
    # The targets lie within 14 L of the wind-drift point and the uncontrolled glide runs ~28 L past
    # it, so zero action always misses by 14-42 L; the guidance must at least halve the median.
    zero_miss, zero_reason, _ = _first_episodes(lambda o: np.zeros((len(o), 2), np.float32), seed=500)
    miss, reason, actions = _first_episodes(GuidanceController(), seed=500)
    assert np.median(zero_miss) > 14.0
    assert np.median(miss) < 0.5 * np.median(zero_miss)
    assert np.mean(reason != "landed") <= np.mean(zero_reason != "landed")
    assert np.all(np.isfinite(actions)) and np.all(np.abs(actions) <= 1.0)
    assert actions.dtype == np.float32


def test_actions_bounded_on_random_observations():
    env = gym.make("ParachuteGlide-v0")
    env.observation_space.seed(0)
    obs = np.stack([env.observation_space.sample() for _ in range(2000)])
    ctrl = GuidanceController()
    act = ctrl(obs)
    assert act.shape == (2000, 2) and act.dtype == np.float32
    assert np.all(np.isfinite(act)) and np.all(np.abs(act) <= 1.0)
    # Degenerate corners: zero height, zero velocity, obs exactly at the bounds.
    corners = np.stack([np.zeros(14, np.float32), env.observation_space.low, env.observation_space.high])
    act = ctrl(corners)
    assert np.all(np.isfinite(act)) and np.all(np.abs(act) <= 1.0)


def test_batch_and_single_calls_agree():
    env = gym.make("ParachuteGlide-v0")
    env.observation_space.seed(1)
    obs = np.stack([env.observation_space.sample() for _ in range(50)])
    real, _ = env.reset(seed=3)
    obs = np.vstack([obs, real[None]])
    ctrl = GuidanceController()
    batch = ctrl(obs)
    single = np.stack([ctrl(o) for o in obs])
    assert ctrl(obs[0]).shape == (2,)
    np.testing.assert_array_equal(batch, single)


def test_steady_glide_needs_no_moment():
    # In the trim glide (axis vertical, air velocity at alpha0) with the target straight along the
    # glide at exactly the reach left, the plan is already met: no turn, no tilt, no moment.
    env = gym.make("ParachuteGlide-v0", wind=None)
    obs, _ = env.reset(seed=0, options={"theta0": 0.0, "wind": None})
    a0 = parachute_env.GlideParams().alpha0
    h = obs[11]
    obs = obs.copy()
    obs[9] = -h * np.tan(a0)  # payload - target: the target lies h tan(alpha0) ahead along +x1
    obs[10] = 0.0
    np.testing.assert_allclose(GuidanceController()(obs), 0.0, atol=1e-3)


def test_rejects_bad_shapes():
    with pytest.raises(ValueError):
        GuidanceController()(np.zeros(13))


def test_calibration_removes_the_mean_landing_bias():
    """The calibrated aim point, fitted on seeds 0-199, cancels the baseline's landing bias on
    other seeds (Monte Carlo: 200 held-out episodes, offsets' standard error about 0.01 L)."""
    from agents.evaluation import calibrated_controller, evaluate

    base = evaluate(GuidanceController(), 200, 7000)
    calibrated = calibrated_controller(200, seed=0)
    assert calibrated.gains.aim_x > 0.15  # it lands short along the wind
    tuned = evaluate(calibrated, 200, 7000)
    assert base.offset[:, 0].mean() < -0.15
    assert abs(tuned.offset[:, 0].mean()) < 0.05 and abs(tuned.offset[:, 1].mean()) < 0.08
    assert np.median(tuned.miss) < np.median(base.miss)


def test_config_is_validated_like_the_env():
    import pytest

    with pytest.raises(ValueError, match="unknown config key 'control_autority'"):
        GuidanceController({"control_autority": 0.1})
    # Half the authority: the same moment needs twice the action (until it saturates).
    # The trim glide toward a target at the reach left, with a small roll rate to damp.
    env = gym.make("ParachuteGlide-v0", wind=None)
    obs, _ = env.reset(seed=0, options={"theta0": 0.0, "wind": None})
    obs = obs.astype(np.float64)
    obs[9], obs[10], obs[7] = -obs[11] * np.tan(parachute_env.GlideParams().alpha0), 0.0, 0.01
    full, half = GuidanceController()(obs), GuidanceController({"control_authority": 0.025})(obs)
    assert np.all(np.abs(full) < 0.5) and np.abs(full).max() > 0.01  # unsaturated, and not 0 == 0
    np.testing.assert_allclose(half, 2 * full, rtol=1e-6)
