"""Potential-based reward shaping of the residual wrappers (``shaping="hold"``, agents.wrappers.HoldPotential)."""

from __future__ import annotations

import gymnasium as gym
import numpy as np
import pytest

import parachute_env  # noqa: F401  (registers the ids)
from agents.training import landing_config, make_vec_env
from agents.vec_adapter import NativeVecEnvAdapter
from agents.wrappers import ResidualGuidance, ResidualGuidanceVector

SEED = 62400
EFFORT = 0.001


def _episode(env, actions):
    """Rewards and last info of one episode of a single env flown by ``actions(step)``."""
    rewards, k = [], 0
    while True:
        _, r, term, trunc, info = env.step(actions(k))
        rewards.append(r)
        k += 1
        if term or trunc:
            return np.array(rewards), info


def test_the_potential_of_a_held_aim_is_the_landing_it_flies_to():
    """A zero correction of the plain guidance holds the aim offset 0 all the way down, so the
    potential found after the first step is minus the episode's actual miss, to rounding: the first
    shaped reward is the env's plus that, and every later one is the env's (the potential does not
    move; the last step gives it back). The return is the env's."""
    kw = dict(config=landing_config(EFFORT))
    for env_id in ("ParachuteGlide-v0", "ParachuteGlideGusty-v0"):
        plain = ResidualGuidance(gym.make(env_id, **kw), scale=1.0)
        shaped = ResidualGuidance(gym.make(env_id, **kw), scale=1.0, shaping="hold")
        plain.reset(seed=SEED)
        shaped.reset(seed=SEED)
        zero = np.zeros(2, np.float32)
        rp, info = _episode(plain, lambda k: zero)
        rs, info_s = _episode(shaped, lambda k: zero)
        assert info["termination_reason"] == info_s["termination_reason"] == "landed"
        miss = float(info["miss_distance"])
        assert rs[0] == pytest.approx(rp[0] - miss, abs=1e-6)
        np.testing.assert_allclose(rs[1:-1], rp[1:-1], atol=1e-6)
        # the last step: the env's -miss, and the potential -miss given back
        assert rs[-1] == pytest.approx(rp[-1] + miss, abs=1e-6)
        assert rs.sum() == pytest.approx(rp.sum(), abs=1e-5)


@pytest.mark.parametrize("every", [1, 3])
def test_shaping_keeps_every_episodes_return_across_autoresets(every):
    """Vector env, NEXT_STEP autoreset, random corrections on the identified wind: summed over each
    episode (the restart steps included), the shaped rewards are the env's return, for any
    shaping_every; the flights are the same as without shaping, and the shaped steps do differ."""
    kw = dict(num_envs=3, vectorization_mode="vector_entry_point", config=landing_config(EFFORT))
    plain = ResidualGuidanceVector(gym.make_vec("ParachuteGlideGusty-v0", **kw), 1.0, wind_features=True)
    shaped = ResidualGuidanceVector(gym.make_vec("ParachuteGlideGusty-v0", **kw), 1.0, wind_features=True,
                                    shaping="hold", shaping_every=every)
    o1, _ = plain.reset(seed=SEED)
    o2, _ = shaped.reset(seed=SEED)
    rng = np.random.default_rng(SEED)
    ret_p, ret_s = np.zeros(3), np.zeros(3)
    closed_p, closed_s, differ = [], [], False
    restarting = np.zeros(3, dtype=bool)
    for _ in range(330):
        a = rng.uniform(-1.0, 1.0, (3, 2)).astype(np.float32)
        o1, r1, t1, u1, _ = plain.step(a)
        o2, r2, t2, u2, _ = shaped.step(a)
        np.testing.assert_array_equal(o1, o2)
        np.testing.assert_array_equal(t1 | u1, t2 | u2)
        assert (r2[restarting] == 0.0).all()
        differ |= bool(np.any(np.abs(r1 - r2) > 1e-3))
        ret_p += r1
        ret_s += r2
        ended = t1 | u1
        for i in np.flatnonzero(ended):
            closed_p.append(ret_p[i])
            closed_s.append(ret_s[i])
            ret_p[i] = ret_s[i] = 0.0
        restarting = ended
    assert len(closed_p) >= 3 and differ
    np.testing.assert_allclose(closed_s, closed_p, atol=1e-4)


def test_shaping_keeps_the_returns_under_same_step_autoreset_and_action_repeat():
    """SAME_STEP autoreset (no restart steps: an ended row starts its next episode in the same
    step, its potential from 0) and ActionRepeat over the single-env wrapper (a held step's reward
    is the sum of its control steps'): summed over each episode the shaped rewards are the env's."""
    from agents.wrappers import ActionRepeat

    kw = dict(num_envs=2, vectorization_mode="vector_entry_point", config=landing_config(EFFORT),
              autoreset_mode=gym.vector.AutoresetMode.SAME_STEP)
    plain = ResidualGuidanceVector(gym.make_vec("ParachuteGlideCalm-v0", **kw), 1.0)
    shaped = ResidualGuidanceVector(gym.make_vec("ParachuteGlideCalm-v0", **kw), 1.0, shaping="hold",
                                    shaping_every=2)
    plain.reset(seed=SEED)
    shaped.reset(seed=SEED)
    rng = np.random.default_rng(SEED + 2)
    ret_p, ret_s, closed = np.zeros(2), np.zeros(2), 0
    for _ in range(300):
        a = rng.uniform(-1.0, 1.0, (2, 2)).astype(np.float32)
        _, r1, t1, u1, _ = plain.step(a)
        _, r2, t2, u2, _ = shaped.step(a)
        ret_p += r1
        ret_s += r2
        for i in np.flatnonzero(t1 | u1):
            assert ret_s[i] == pytest.approx(ret_p[i], abs=1e-4)
            ret_p[i] = ret_s[i] = 0.0
            closed += 1
    assert closed >= 2
    held_p = ActionRepeat(ResidualGuidance(gym.make("ParachuteGlideCalm-v0", config=landing_config(EFFORT)), 1.0), 3)
    held_s = ActionRepeat(ResidualGuidance(gym.make("ParachuteGlideCalm-v0", config=landing_config(EFFORT)), 1.0,
                                           shaping="hold"), 3)
    held_p.reset(seed=SEED)
    held_s.reset(seed=SEED)
    a = np.array([0.4, -0.3], np.float32)
    rp, _ = _episode(held_p, lambda k: a)
    rs, _ = _episode(held_s, lambda k: a)
    assert len(rp) == len(rs) and rs.sum() == pytest.approx(rp.sum(), abs=1e-5)
    assert np.abs(rs[:-1] - rp[:-1]).max() > 1e-3  # the shaping did act


def test_shaping_through_the_sb3_adapter_keeps_the_returns():
    """The SB3 stack restarts ended parachutes at once (reset with a mask): their potential starts
    from 0 again, so the shaped returns that VecMonitor would log are the env's."""
    cfg = landing_config(EFFORT)
    kw = dict(num_envs=2, vectorization_mode="vector_entry_point", config=cfg)
    plain = NativeVecEnvAdapter(ResidualGuidanceVector(gym.make_vec("ParachuteGlideCalm-v0", **kw), 1.0))
    shaped = NativeVecEnvAdapter(ResidualGuidanceVector(gym.make_vec("ParachuteGlideCalm-v0", **kw), 1.0,
                                                        shaping="hold", shaping_every=2))
    plain.seed(SEED)
    shaped.seed(SEED)
    plain.reset(), shaped.reset()
    rng = np.random.default_rng(SEED + 1)
    ret_p, ret_s, closed, differ = np.zeros(2), np.zeros(2), 0, False
    for _ in range(300):
        a = rng.uniform(-1.0, 1.0, (2, 2)).astype(np.float32)
        plain.step_async(a), shaped.step_async(a)
        _, r1, d1, _ = plain.step_wait()
        _, r2, d2, _ = shaped.step_wait()
        np.testing.assert_array_equal(d1, d2)
        differ |= bool(np.any(np.abs(r1 - r2) > 1e-3))
        ret_p += r1
        ret_s += r2
        for i in np.flatnonzero(d1):
            assert ret_s[i] == pytest.approx(ret_p[i], abs=1e-4)
            ret_p[i] = ret_s[i] = 0.0
            closed += 1
    assert closed >= 2 and differ


def test_shaping_misfits_are_clear_errors():
    landing = landing_config(EFFORT)
    with pytest.raises(ValueError, match="shaping must be one of"):
        ResidualGuidance(gym.make("ParachuteGlide-v0", config=landing), scale=1.0, shaping="dense")
    with pytest.raises(ValueError, match="residual mode must be 'aim'"):
        ResidualGuidance(gym.make("ParachuteGlide-v0", config=landing), scale=0.5, mode="action", shaping="hold")
    with pytest.raises(ValueError, match="config reward 'landing'"):
        ResidualGuidance(gym.make("ParachuteGlide-v0"), scale=1.0, shaping="hold")
    for bad in (0, 1.5):
        with pytest.raises(ValueError, match="shaping_every"):
            ResidualGuidance(gym.make("ParachuteGlide-v0", config=landing), scale=1.0, shaping="hold",
                             shaping_every=bad)
    with pytest.raises(ValueError, match="needs an aim residual"):
        make_vec_env(2, SEED, residual_scale=1.0, residual_mode="aim", reward="env", shaping="hold")
    with pytest.raises(ValueError, match="shaping_every 4 needs a shaping"):
        make_vec_env(2, SEED, residual_scale=1.0, residual_mode="aim", reward="landing", shaping_every=4)
    with pytest.raises(ValueError, match="miss_scale 0"):
        ResidualGuidance(gym.make("ParachuteGlide-v0", config={**landing, "miss_scale": 0.05}), scale=1.0,
                         shaping="hold")
    with pytest.raises(ValueError, match="wind_moments needs wind_features"):
        make_vec_env(2, SEED, residual_scale=1.0, residual_mode="aim", wind_moments=3)
