"""Action repeat (agents.wrappers.ActionRepeat) in training and in a loaded policy."""

from __future__ import annotations

import json

import gymnasium as gym
import numpy as np
import pytest

import parachute_env  # noqa: F401  (registers the ids)
from agents.evaluation import evaluate
from agents.training import landing_config, load_policy, make_vec_env
from agents.wrappers import ActionRepeat, ResidualGuidance, ResidualGuidanceVector

SEED = 62300


def test_one_held_step_is_the_sum_of_the_control_steps_it_holds():
    """k env steps with the same action, stepped by hand on a twin env, give the held step's
    observation and reward sum; an episode ending inside the hold ends the step there."""
    k = 3
    held = ActionRepeat(ResidualGuidance(gym.make("ParachuteGlide-v0", config=landing_config(0.01)), scale=1.0), k)
    twin = ResidualGuidance(gym.make("ParachuteGlide-v0", config=landing_config(0.01)), scale=1.0)
    obs, _ = held.reset(seed=SEED)
    obs2, _ = twin.reset(seed=SEED)
    np.testing.assert_array_equal(obs, obs2)
    a = np.array([0.3, -0.2], np.float32)
    agent_steps = env_steps = 0
    while True:
        obs, r, term, trunc, _ = held.step(a)
        agent_steps += 1
        total, n = 0.0, 0
        for _ in range(k):
            obs2, r2, term2, trunc2, _ = twin.step(a)
            total, n = total + r2, n + 1
            if term2 or trunc2:
                break
        env_steps += n
        np.testing.assert_array_equal(obs, obs2)
        assert r == pytest.approx(total, rel=1e-12, abs=1e-15) and (term, trunc) == (term2, trunc2)
        if term or trunc:
            break
    assert agent_steps == -(-env_steps // k) and n <= k  # the last hold may be cut short
    assert r < -0.01 * n  # the landing reward (minus the miss) arrives with the last held step
    with pytest.raises(ValueError, match="repeat must be an integer >= 1"):
        ActionRepeat(gym.make("ParachuteGlide-v0"), 0)


def test_the_training_stack_holds_and_a_saved_policy_holds_the_same_way(tmp_path):
    """The SB3 stack with action_repeat runs DummyVecEnv of held single envs (their first
    observations are the native vector env's, seed + i); a policy trained so records its repeat,
    and the loaded policy holds each action that many control steps from each episode's first."""
    from stable_baselines3 import PPO

    from agents.training import save_policy

    held = make_vec_env(3, SEED, action_repeat=4, training=False)
    native = make_vec_env(3, SEED, training=False)
    np.testing.assert_allclose(held.reset(), native.reset(), rtol=1e-6)
    model = PPO("MlpPolicy", held, n_steps=16, batch_size=16, n_epochs=1, seed=0, device="cpu")
    model.learn(32)
    save_policy(model, held, tmp_path / "p", action_repeat=4)
    assert json.loads((tmp_path / "p" / "policy.json").read_text())["action_repeat"] == 4
    policy = load_policy(tmp_path / "p")
    envs = gym.make_vec("ParachuteGlide-v0", num_envs=2, vectorization_mode="vector_entry_point")
    obs, _ = envs.reset(seed=SEED)
    acts = []
    for _ in range(9):
        a = policy(obs)
        acts.append(a)
        obs, *_ = envs.step(a)
    acts = np.array(acts)
    for start in (0, 4):
        assert (acts[start:start + 4] == acts[start]).all()
    assert not np.array_equal(acts[3], acts[4]) and not np.array_equal(acts[7], acts[8])
    # A fresh episode starts a fresh hold: the first call after a reset decides anew.
    obs, _ = envs.reset(seed=SEED)
    np.testing.assert_array_equal(policy(obs), acts[0])
    # As a base it is refused: a base acts on every step.
    with pytest.raises(ValueError, match="holds its actions 4 control steps"):
        from agents.training import base_actor

        (tmp_path / "p" / "residual.json").write_text(json.dumps({"residual_scale": 1.0, "residual_mode": "aim"}))
        base_actor(tmp_path / "p")


@pytest.mark.slow
def test_train_agent_sac_with_action_repeat_evaluates(tmp_path):
    import importlib.util
    import pathlib

    root = pathlib.Path(__file__).resolve().parents[1]
    spec = importlib.util.spec_from_file_location("train_agent_ar", root / "scripts" / "train_agent.py")
    cli = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(cli)
    out = tmp_path / "sac"
    cli.main(["--algo", "sac", "--env-id", "ParachuteGlideCalm-v0", "--steps", "200", "--n-envs", "4",
              "--learning-starts", "100", "--eval-freq", "0", "--no-progress", "--out", str(out),
              "--residual-scale", "1.0", "--residual-mode", "aim", "--reward", "landing",
              "--reward-effort-cost", "0.001", "--action-repeat", "4"])
    assert json.loads((out / "policy.json").read_text())["action_repeat"] == 4
    ev = evaluate(load_policy(out, env_id="ParachuteGlideCalm-v0"), 4, SEED, env_id="ParachuteGlideCalm-v0")
    assert (ev.reason == "landed").all() and np.median(ev.miss) < 3.0


def test_residual_cost_charges_the_agents_squared_action_and_nothing_else():
    """With residual_cost c every step's reward is the same env's reward minus c |a|^2 (single and
    vector env), the flight is unchanged, and a negative or NaN cost is refused by name."""
    c, a = 0.01, np.array([0.6, -0.8], np.float32)  # |a|^2 = 1
    kw = dict(config=landing_config(0.001))
    plain = ResidualGuidance(gym.make("ParachuteGlide-v0", **kw), scale=1.0)
    charged = ResidualGuidance(gym.make("ParachuteGlide-v0", **kw), scale=1.0, residual_cost=c)
    o1, _ = plain.reset(seed=SEED)
    o2, _ = charged.reset(seed=SEED)
    for _ in range(5):
        o1, r1, *_ = plain.step(a)
        o2, r2, *_ = charged.step(a)
        np.testing.assert_array_equal(o1, o2)
        assert r2 == pytest.approx(r1 - c, abs=1e-6)  # the env reward is float32
    kwv = dict(num_envs=2, vectorization_mode="vector_entry_point", **kw)
    vp = ResidualGuidanceVector(gym.make_vec("ParachuteGlide-v0", **kwv), scale=1.0)
    vc = ResidualGuidanceVector(gym.make_vec("ParachuteGlide-v0", **kwv), scale=1.0, residual_cost=c)
    vp.reset(seed=SEED), vc.reset(seed=SEED)
    acts = np.array([[0.0, 0.0], [1.0, 1.0]], np.float32)
    _, rp, *_ = vp.step(acts)
    _, rc, *_ = vc.step(acts)
    np.testing.assert_allclose(rc, rp - c * np.array([0.0, 2.0]), atol=1e-6)
    for bad in (-1.0, float("nan")):
        with pytest.raises(ValueError, match="residual_cost must be"):
            ResidualGuidance(gym.make("ParachuteGlide-v0"), scale=1.0, residual_cost=bad)
    with pytest.raises(ValueError, match="residual_cost needs a residual policy"):
        make_vec_env(2, SEED, residual_cost=0.1)


def test_residual_cost_spares_the_restart_step_of_next_step_autoreset():
    """Under NEXT_STEP autoreset the step after an episode's end restarts it, ignores the action and
    rewards 0: the charge is not applied there, only on steps that fly the action."""
    c = 0.5
    venv = ResidualGuidanceVector(gym.make_vec("ParachuteGlide-v0", num_envs=2, vectorization_mode="vector_entry_point",
                                               config=landing_config(0.0)), scale=1.0, residual_cost=c)
    venv.reset(seed=SEED)
    ones = np.ones((2, 2), np.float32)
    ended = np.zeros(2, dtype=bool)
    for _ in range(400):
        _, r, term, trunc, _ = venv.step(ones)
        if ended.any():
            assert (r[ended] == 0.0).all()  # the restart step
            assert (r[~ended] <= -2 * c + 1e-9).all()
            break
        assert (r <= -2 * c + 1e-9).all()
        ended = term | trunc
    else:
        raise AssertionError("no episode ended in 400 steps")
