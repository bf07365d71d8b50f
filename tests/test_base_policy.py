"""A residual on a frozen base policy (agents.wrappers ``base``, agents.training ``base_policy``),
and the SAC flags of scripts/train_agent.py."""

import importlib.util
import json
import pathlib
import shutil

import gymnasium as gym
import numpy as np
import pytest
import torch

import parachute_env  # noqa: F401
from agents.training import base_actor, load_policy, make_vec_env, save_policy, train
from agents.wrappers import ResidualGuidanceVector

ROOT = pathlib.Path(__file__).resolve().parents[1]
ROOT_POLICIES = ROOT / "agents" / "policies"

GUSTY = "ParachuteGlideGusty-v0"
#: A shipped aim residual with the identified wind (a DAgger student: 20 L per unit action).
STUDENT = ROOT_POLICIES / "pilots" / "GustyDAgger-s310000"


def load(name):
    spec = importlib.util.spec_from_file_location(name, ROOT / "scripts" / f"{name}.py")
    mod = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(mod)
    return mod


def _fly(policy, n, seed, steps=400):
    """Landing misses of ``n`` Gusty episodes from ``seed`` flown by a batched ``policy``."""
    venv = gym.make_vec(GUSTY, num_envs=n, vectorization_mode="vector_entry_point")
    obs, _ = venv.reset(seed=seed)
    miss = np.full(n, np.nan)
    for _ in range(steps):
        obs, _, terminated, truncated, info = venv.step(policy(obs))
        ended = (terminated | truncated) & np.isnan(miss)
        miss[ended] = info["miss_distance"][ended]
        if not np.isnan(miss).any():
            return miss
    raise AssertionError("episodes did not end")


def _fly_wrapper(wrapper, n, seed, action, steps=400):
    obs, _ = wrapper.reset(seed=seed)
    miss = np.full(n, np.nan)
    for _ in range(steps):
        obs, _, terminated, truncated, info = wrapper.step(np.tile(np.float32(action), (n, 1)))
        ended = (terminated | truncated) & np.isnan(miss)
        miss[ended] = info["miss_distance"][ended]
        if not np.isnan(miss).any():
            return miss, obs
    raise AssertionError("episodes did not end")


@pytest.mark.slow
def test_zero_correction_on_a_base_policy_flies_the_base_and_a_constant_one_moves_its_aim():
    actor, scale, wind = base_actor(STUDENT)
    assert (scale, wind) == (20.0, True)
    n, seed = 6, 61700
    base_miss = _fly(load_policy(STUDENT, env_id=GUSTY), n, seed)
    venv = gym.make_vec(GUSTY, num_envs=n, vectorization_mode="vector_entry_point")
    wrapper = ResidualGuidanceVector(venv, 1.0, "aim", wind_features=True, base=actor, base_scale=scale)
    assert wrapper.single_observation_space.shape == (14 + 3 + 2,)
    miss, obs = _fly_wrapper(wrapper, n, seed, [0.0, 0.0])
    np.testing.assert_array_equal(miss, base_miss)
    # The last two columns are the base's own action, in [-1, 1].
    np.testing.assert_allclose(obs[:, -2:], np.clip(actor(obs[:, :17]), -1, 1), atol=1e-6)
    moved, _ = _fly_wrapper(wrapper, n, seed, [1.0, 0.0])
    assert np.all(np.abs(moved - base_miss) > 0.05)  # a 1 L aim shift moves every landing


@pytest.mark.slow
def test_policy_on_a_base_round_trips_through_its_folder(tmp_path):
    """A policy trained on a base keeps a copy of it; loaded back it flies base + its own offset,
    checked with the action head set to a constant (so the policy's output is known exactly)."""
    import json

    model, vecnorm = train("ppo", 128, n_envs=2, seed=61710, env_id=GUSTY, residual_scale=0.5, residual_mode="aim",
                           wind_features=True, base_policy=STUDENT, reward="landing",
                           hyperparams={"n_steps": 64, "batch_size": 64, "n_epochs": 1})
    assert model.observation_space.shape == (19,)
    with torch.no_grad():
        model.policy.action_net.weight.zero_()
        model.policy.action_net.bias.copy_(torch.tensor([0.0, -0.6]))
    save_policy(model, vecnorm, tmp_path / "p", residual_scale=0.5, residual_mode="aim", wind_features=True,
                base_policy=STUDENT)
    folder = tmp_path / "p"
    assert json.loads((folder / "residual.json").read_text())["base"] == "base"
    assert (folder / "base" / "model.zip").read_bytes() == (STUDENT / "model.zip").read_bytes()
    n, seed = 4, 61720
    miss = _fly(load_policy(folder, env_id=GUSTY), n, seed)
    actor, scale, _ = base_actor(STUDENT)
    venv = gym.make_vec(GUSTY, num_envs=n, vectorization_mode="vector_entry_point")
    wrapper = ResidualGuidanceVector(venv, 0.5, "aim", wind_features=True, base=actor, base_scale=scale)
    np.testing.assert_allclose(miss, _fly_wrapper(wrapper, n, seed, [0.0, -0.6])[0], atol=1e-9)
    with pytest.raises(ValueError, match="one level only"):
        base_actor(folder)


def test_base_policy_misfits_are_clear_errors(tmp_path):
    actor, scale, _ = base_actor(STUDENT)
    venv = gym.make_vec(GUSTY, num_envs=2, vectorization_mode="vector_entry_point")
    with pytest.raises(ValueError, match="mode must be 'aim'"):
        ResidualGuidanceVector(venv, 1.0, "action", wind_features=True, base=actor, base_scale=scale)
    with pytest.raises(ValueError, match="base_scale must be > 0"):
        ResidualGuidanceVector(venv, 1.0, "aim", wind_features=True, base=actor, base_scale=0.0)
    with pytest.raises(ValueError, match="same wind_features"):
        make_vec_env(2, 0, env_id=GUSTY, residual_scale=1.0, residual_mode="aim", base_policy=STUDENT)
    with pytest.raises(ValueError, match="needs a residual policy"):
        make_vec_env(2, 0, env_id=GUSTY, base_policy=STUDENT)
    with pytest.raises(ValueError, match="not a policy folder"):
        base_actor(tmp_path)
    for name in ("model.zip", "policy.json"):
        (tmp_path / name).write_bytes((STUDENT / name).read_bytes())
    with pytest.raises(ValueError, match="must be an aim residual"):  # no residual.json: not a residual
        base_actor(tmp_path)
    (tmp_path / "residual.json").write_text('{"residual_scale": 20.0, "residual_mode": "action"}')
    with pytest.raises(ValueError, match="must be an aim residual"):
        base_actor(tmp_path)
    with pytest.raises(ValueError, match="width 17"):
        actor(np.zeros((3, 14)))
    moments = tmp_path / "moments"
    shutil.copytree(STUDENT, moments)
    spec = json.loads((moments / "residual.json").read_text())
    (moments / "residual.json").write_text(json.dumps({**spec, "wind_moments": 2}))
    with pytest.raises(ValueError, match="reads 2 wind moments"):
        base_actor(moments)


@pytest.mark.parametrize("algo,text,expected", [
    ("sac", "auto", "auto"), ("sac", "auto_0.001", "auto_0.001"), ("sac", "0.05", 0.05), ("ppo", "0.01", 0.01),
])
def test_ent_coef_flag_takes_what_the_algorithm_takes(algo, text, expected):
    assert load("train_agent")._ent_coef(algo, text) == expected


@pytest.mark.parametrize("args,message", [
    (["--algo", "ppo", "--ent-coef", "auto"], "a number for PPO, got 'auto'"),
    (["--algo", "sac", "--ent-coef", "auto_x"], "'auto' or 'auto_X', got 'auto_x'"),
    (["--algo", "sac", "--ent-coef", "auto_-1"], "must be > 0, got -1.0"),
    (["--algo", "sac", "--ent-coef", "nan"], "--ent-coef must be finite"),
    (["--algo", "ppo", "--n-step-returns", "4"], "SAC settings: give --algo sac"),
    (["--algo", "sac", "--n-step-returns", "0"], "--n-step-returns must be an integer >= 1"),
    (["--algo", "ppo", "--residual-scale", "1", "--base-policy", str(STUDENT)], "needs --residual-mode aim"),
    (["--residual-scale", "1", "--residual-mode", "aim", "--shaping", "hold"], "--reward landing"),
    (["--reward", "landing", "--shaping", "hold"], "--residual-mode aim, --residual-scale > 0"),
    (["--residual-scale", "1", "--residual-mode", "aim", "--reward", "landing", "--shaping-every", "4"],
     "--shaping-every needs --shaping"),
    (["--residual-scale", "1", "--residual-mode", "aim", "--reward", "landing", "--shaping", "hold",
      "--shaping-every", "0"], "--shaping-every must be an integer >= 1"),
])
def test_train_agent_refuses_bad_sac_and_base_flags(capsys, tmp_path, args, message):
    with pytest.raises(SystemExit):
        load("train_agent").main(["--steps", "64", "--out", str(tmp_path / "o"), *args])
    assert message in capsys.readouterr().err


@pytest.mark.slow
def test_single_env_wrapper_on_a_base_lands_where_the_vector_one_does():
    from agents.wrappers import ResidualGuidance

    actor, scale, _ = base_actor(STUDENT)
    seed, action = 61730, np.float32([0.3, -0.2])
    env = ResidualGuidance(gym.make(GUSTY), 1.0, "aim", wind_features=True, base=actor, base_scale=scale)
    obs, _ = env.reset(seed=seed)
    assert obs.shape == env.observation_space.shape == (19,)
    for _ in range(400):
        obs, _, terminated, truncated, info = env.step(action)
        if terminated or truncated:
            break
    venv = gym.make_vec(GUSTY, num_envs=1, vectorization_mode="vector_entry_point")
    wrapper = ResidualGuidanceVector(venv, 1.0, "aim", wind_features=True, base=actor, base_scale=scale)
    assert info["miss_distance"] == _fly_wrapper(wrapper, 1, seed, action)[0][0]


def test_sac_with_n_step_returns_saves_and_loads_to_the_same_actions(tmp_path):
    model, vecnorm = train("sac", 200, n_envs=4, seed=61740, residual_scale=1.0, residual_mode="aim",
                           reward="landing", hyperparams={"learning_starts": 100, "batch_size": 32,
                                                          "buffer_size": 1000, "n_steps": 4, "gamma": 0.995})
    save_policy(model, vecnorm, tmp_path / "p", residual_scale=1.0, residual_mode="aim")
    from agents.heuristic import GuidanceController
    from agents.wrappers import residual_action

    obs = np.random.default_rng(2).uniform(-1, 1, (16, 14)).astype(np.float32)
    obs[:, 11] = 30.0
    raw, _ = model.predict(vecnorm.normalize_obs(obs), deterministic=True)
    np.testing.assert_allclose(load_policy(tmp_path / "p")(obs),
                               residual_action(GuidanceController(), obs, raw, 1.0, "aim"), atol=1e-6)


def test_a_base_policy_folder_is_the_same_base_as_its_actor():
    """``base_policy=FOLDER`` (what a config file names) builds the wrapper ``base_actor`` does."""
    from agents.wrappers import ResidualGuidance

    env = ResidualGuidance(gym.make(GUSTY), 1.0, "aim", wind_features=True, base_policy=STUDENT)
    assert env.base_scale == 20.0 and env.observation_space.shape == (19,)
    obs, _ = env.reset(seed=61750)
    actor = base_actor(STUDENT)[0]
    np.testing.assert_array_equal(obs[-2:], np.clip(actor(obs[None, :17]), -1, 1)[0].astype(np.float32))
    with pytest.raises(ValueError, match="same wind_features"):
        ResidualGuidance(gym.make(GUSTY), 1.0, "aim", base_policy=STUDENT)
    with pytest.raises(ValueError, match="not both"):
        ResidualGuidance(gym.make(GUSTY), 1.0, "aim", wind_features=True, base=actor, base_scale=20.0,
                         base_policy=STUDENT)


def test_leaderboard_groups_runs_on_a_base_apart():
    runs = ROOT_POLICIES / "runs"
    groups = load("leaderboard").seed_runs(runs)
    base = groups[(GUSTY, "ppo+wind+base")]
    assert [p.name for p in base] == [f"GustyBase-ppo-s{s}" for s in range(100000, 105000, 1000)]
    # the runs on the oracle-DAgger student form a group of their own
    oracle = groups[(GUSTY, "ppo+wind+base+oracle")]
    assert [p.name for p in oracle] == [f"GustyOD-ppo-s{s}" for s in range(100000, 105000, 1000)]
    assert all(p.name.startswith("GustyWF-") for p in groups[(GUSTY, "ppo+wind")])


@pytest.mark.slow
def test_a_base_reads_no_wind_moments_and_a_policy_on_it_with_moments_loads_as_trained(tmp_path):
    """With wind_moments the agent sees the env's 14, the identifier's 3, the moments and the base's
    action; the base reads the first 17 only, so a zero correction flies the base exactly, as
    without moments; a policy trained so saves and loads with both and acts as its stack does."""
    from agents.wrappers import residual_action

    actor, scale, _ = base_actor(STUDENT)
    n, seed = 3, 61710
    base_miss = _fly(load_policy(STUDENT, env_id=GUSTY), n, seed)
    venv = gym.make_vec(GUSTY, num_envs=n, vectorization_mode="vector_entry_point")
    wrapper = ResidualGuidanceVector(venv, 1.0, "aim", wind_features=True, base_policy=STUDENT, wind_moments=2)
    assert wrapper.single_observation_space.shape == (14 + 3 + 2 + 2,)
    miss, obs = _fly_wrapper(wrapper, n, seed, [0.0, 0.0])
    np.testing.assert_array_equal(miss, base_miss)
    np.testing.assert_allclose(obs[:, -2:], np.clip(actor(obs[:, :17]), -1, 1), atol=1e-6)
    model, vecnorm = train("ppo", 128, n_envs=2, seed=3, env_id=GUSTY, residual_scale=1.0, residual_mode="aim",
                           wind_features=True, wind_moments=2, base_policy=STUDENT,
                           hyperparams={"n_steps": 64, "batch_size": 64, "n_epochs": 1})
    save_policy(model, vecnorm, tmp_path / "p", residual_scale=1.0, residual_mode="aim", wind_features=True,
                base_policy=STUDENT, wind_moments=2)
    policy = load_policy(tmp_path / "p", env_id=GUSTY)
    venv = gym.make_vec(GUSTY, num_envs=2, vectorization_mode="vector_entry_point")
    stack = ResidualGuidanceVector(venv, 1.0, "aim", wind_features=True, base_policy=STUDENT, wind_moments=2)
    seen, _ = stack.reset(seed=7)
    raw = venv.unwrapped._task.observe()
    for _ in range(5):
        a, _ = model.predict(vecnorm.normalize_obs(seen), deterministic=True)
        want = residual_action(stack.guidance, stack._obs, np.asarray(a), 1.0, "aim", scale * stack._base_action)
        np.testing.assert_allclose(policy(raw), want, rtol=0, atol=1e-6)
        seen, *_ = stack.step(a)
        raw = venv.unwrapped._task.observe()
