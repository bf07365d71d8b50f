"""Tests of the guidance baseline :mod:`agents.guidance` (and its deprecated old name, agents.heuristic)."""

import gymnasium as gym
import numpy as np
import pytest

import parachute_env  # noqa: F401  (registers ParachuteGlide-v0)
from agents.guidance import GuidanceController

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


def _behind_obs(bearing_deg: float, distance: float = 60.0, h: float = 40.0) -> np.ndarray:
    """Calm air, level canopy gliding along +x1 at the trim speed, target at ``bearing_deg`` from
    the glide and ``distance`` L away (beyond the reach V_h t_go, so the law glides straight at it)."""
    from parachute_env.params import GlideParams

    a0 = GlideParams().alpha0
    b = np.radians(bearing_deg)
    obs = np.zeros(14)
    obs[3] = 1.0  # cos psi
    obs[4], obs[6] = np.sin(a0), np.cos(a0)  # air velocity (u, w): glide along +x1 and down
    obs[9], obs[10] = -distance * np.cos(b), -distance * np.sin(b)  # payload - target
    obs[11] = h
    return obs


@pytest.mark.parametrize("bearing", [150.0, -120.0, 75.0, 45.0, -30.0])
def test_turn_around_term_is_a_larger_turn_gain_beyond_its_error(bearing):
    # omega = (k_chi + k_tgo/t_go) e + k_turn (e - clip(e, +-e1)): for |e| > e1 the law with k_turn
    # is the law without it and k_chi + k_turn (1 - e1/|e|); within +-e1 the term is zero. Here
    # rho >= 1, so the commanded glide direction is the bearing and e is the bearing itself.
    # Small gains (k_tgo = 0) keep the tilt and the moments off their limits, so the actions differ.
    obs = _behind_obs(bearing)
    e = abs(np.radians(bearing))
    k_turn, e1, k_chi = 0.005, 1.0, 0.002  # control authority 0.05: small turn rates
    with_term = GuidanceController(k_turn=k_turn, turn_error=e1, k_chi=k_chi, k_tgo=0.0)(obs)
    assert np.abs(with_term).max() < 0.99
    gain = k_chi + (k_turn * (1.0 - e1 / e) if e > e1 else 0.0)
    np.testing.assert_allclose(with_term, GuidanceController(k_chi=gain, k_tgo=0.0)(obs), atol=1e-6)
    if e <= e1:
        np.testing.assert_array_equal(with_term, GuidanceController(k_chi=k_chi, k_tgo=0.0)(obs))
    else:
        assert not np.allclose(with_term, GuidanceController(k_chi=k_chi, k_tgo=0.0)(obs), atol=1e-3)


def test_turn_around_term_is_mirror_symmetric():
    # a target mirrored across the glide (y -> -y) mirrors the roll command and keeps the pitch one
    ctrl = GuidanceController(k_turn=0.005, turn_error=1.0, k_tgo=0.0)
    a, b = ctrl(_behind_obs(140.0)), ctrl(_behind_obs(-140.0))
    assert 0.01 < abs(a[0]) < 0.99
    np.testing.assert_allclose(a, b * [-1, 1], atol=1e-6)
    assert abs(a[0]) > abs(GuidanceController(k_tgo=0.0)(_behind_obs(140.0))[0]) + 0.01  # the term acts


@pytest.mark.parametrize("gains, match", [({"k_turn": float("nan")}, "k_turn must be finite"),
                                          ({"turn_error": -0.5}, "turn_error must be >= 0"),
                                          ({"k_tgo": "5"}, "k_tgo must be a real number")])
def test_bad_guidance_gains_are_named(gains, match):
    with pytest.raises(ValueError, match=match):
        GuidanceController(**gains)


def test_turn_rate_gate_switches_the_term_off_while_the_canopy_swings():
    gains = dict(k_turn=0.005, turn_error=1.0, k_tgo=0.0)
    calm, swinging = _behind_obs(150.0), _behind_obs(150.0)
    swinging[7], swinging[8] = 0.06, -0.08  # |(p, q)| = 0.1
    gated = GuidanceController(**gains, turn_rate_gate=0.15)
    np.testing.assert_array_equal(gated(calm), GuidanceController(**gains)(calm))
    np.testing.assert_array_equal(GuidanceController(**gains, turn_rate_gate=0.05)(swinging),
                                  GuidanceController(**{**gains, "k_turn": 0.0})(swinging))
    assert not np.allclose(gated(calm), GuidanceController(**{**gains, "k_turn": 0.0})(calm), atol=1e-3)
    # ungated, the term acts on the swinging canopy too (so the second check could fail)
    assert not np.allclose(GuidanceController(**gains)(swinging), GuidanceController(**{**gains, "k_turn": 0.0})(swinging),
                           atol=1e-3)


def test_agents_heuristic_is_a_deprecated_alias_of_agents_guidance():
    import importlib
    import sys

    import agents.guidance

    sys.modules.pop("agents.heuristic", None)
    with pytest.deprecated_call(match="agents.guidance"):
        old = importlib.import_module("agents.heuristic")
    assert old.GuidanceController is agents.guidance.GuidanceController
    assert old.WindIdentifiedGuidance is agents.guidance.WindIdentifiedGuidance


def test_calibrated_controller_takes_n_episodes_and_the_old_name_with_a_warning():
    from agents.evaluation import calibrated_controller

    new = calibrated_controller(n_episodes=20, seed=0)
    with pytest.deprecated_call(match=r"episodes=\.\.\.\) is deprecated: use n_episodes"):
        old = calibrated_controller(episodes=20, seed=0)
    assert (new.gains.aim_x, new.gains.aim_y) == (old.gains.aim_x, old.gains.aim_y)
