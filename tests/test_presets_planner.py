"""Task presets, the landing reward, the residual wrappers and the planner."""

import math

import gymnasium as gym
import numpy as np
import pytest

import parachute_env
from agents.evaluation import evaluate
from agents.planner import OraclePlanner as Planner
from agents.wrappers import ResidualGuidance, ResidualGuidanceVector
from parachute_env import GlideParams
from parachute_env.envs import DEFAULT_CONFIG
from parachute_env.envs.config import _same
from parachute_env.envs.presets import PRESETS
from parachute_env.guidance import GuidanceController


@pytest.mark.parametrize("env_id", parachute_env.ENV_IDS)
def test_each_preset_is_the_default_config_with_its_documented_changes(env_id):
    cfg = gym.make(env_id).unwrapped.config
    changed = {k for k in DEFAULT_CONFIG if not _same(cfg[k], DEFAULT_CONFIG[k])}
    assert changed == set(PRESETS[env_id])
    venv = gym.make_vec(env_id, num_envs=3, vectorization_mode="vector_entry_point")
    from parachute_env.envs.config import task_differences

    assert venv.unwrapped.config.keys() == cfg.keys() and task_differences(venv.unwrapped.config, cfg) == []


def test_preset_values_and_user_overrides():
    assert gym.make("ParachuteGlideCalm-v0").unwrapped.config["wind"] is None
    assert gym.make("ParachuteGlideUnstable-v0").unwrapped.config["params"] == GlideParams(CNalpha=0.152)
    assert gym.make("ParachuteGlideLargeTilt-v0").unwrapped.config["theta0_range"][1] == pytest.approx(math.radians(60))
    lo, hi = gym.make("ParachuteGlideGusty-v0").unwrapped.config["wind_omega_range"]
    assert lo < 0.4817 / 0.91 < hi  # spans the resonance the descending parachute feels
    # config= updates the preset, it does not replace it.
    cfg = gym.make("ParachuteGlideCalm-v0", config={"target_radius": 0.3}).unwrapped.config
    assert cfg["wind"] is None and cfg["target_radius"] == 0.3
    from parachute_env.envs import ParachuteGlideEnv

    with pytest.raises(ValueError, match="unknown preset 'Nope'"):
        ParachuteGlideEnv(preset="Nope")


def test_landing_reward_returns_minus_the_miss_and_the_effort():
    c = 0.01
    env = gym.make("ParachuteGlideCalm-v0", config={"reward": "landing", "effort_cost": c, "failure_penalty": 10.0})
    env.reset(seed=4)
    total, terminated, truncated = 0.0, False, False
    while not (terminated or truncated):
        _, r, terminated, truncated, info = env.step(np.array([0.4, -2.0], np.float32))
        total += r
    assert info["termination_reason"] == "landed"
    # The env integrates |a|^2 dt with dt = control_dt = 0.5: effort / 0.5 is the sum of |a|^2.
    assert total == pytest.approx(-info["miss_distance"] - c * info["control_effort"] / 0.5, rel=1e-9)
    with pytest.raises(ValueError, match=r"config\['reward'\] must be one of"):
        gym.make("ParachuteGlide-v0", config={"reward": "miss"})


def test_residual_wrappers_fly_the_guidance_at_zero_and_agree_single_and_vector():
    env = ResidualGuidance(gym.make("ParachuteGlideGusty-v0"), scale=1.0)
    plain = gym.make("ParachuteGlideGusty-v0")
    guidance = GuidanceController(plain.unwrapped.config)
    obs_w, _ = env.reset(seed=11)
    obs_p, _ = plain.reset(seed=11)
    for _ in range(20):
        obs_w, *_ = env.step(np.zeros(2, np.float32))
        obs_p, *_ = plain.step(guidance(obs_p))
        np.testing.assert_array_equal(obs_w, obs_p)
    # A constant aim offset is a moved target: the vector wrapper equals the single one, env by env.
    a = np.array([0.3, -0.6], np.float32)
    venv = ResidualGuidanceVector(gym.make_vec("ParachuteGlideGusty-v0", num_envs=2,
                                               vectorization_mode="vector_entry_point"), scale=2.0)
    vobs, _ = venv.reset(seed=20)
    singles = [ResidualGuidance(gym.make("ParachuteGlideGusty-v0"), scale=2.0) for _ in range(2)]
    sobs = [e.reset(seed=20 + i)[0] for i, e in enumerate(singles)]
    for _ in range(15):
        vobs, *_ = venv.step(np.tile(a, (2, 1)))
        sobs = [e.step(a)[0] for e in singles]
        np.testing.assert_allclose(vobs, np.array(sobs), rtol=0, atol=1e-5)
    # The autoreset mode is an attribute of the wrapper too (torchrl's GymWrapper reads it there).
    assert venv.autoreset_mode == gym.vector.AutoresetMode.NEXT_STEP
    same = ResidualGuidanceVector(gym.make_vec("ParachuteGlide-v0", num_envs=2, vectorization_mode="vector_entry_point",
                                               autoreset_mode=gym.vector.AutoresetMode.SAME_STEP))
    assert same.autoreset_mode == gym.vector.AutoresetMode.SAME_STEP
    with pytest.raises(ValueError, match="residual mode must be one of"):
        ResidualGuidance(gym.make("ParachuteGlide-v0"), mode="moments")
    with pytest.raises(ValueError, match="scale must be > 0"):
        ResidualGuidance(gym.make("ParachuteGlide-v0"), scale=0.0)


def test_planner_lands_where_it_planned():
    """The model is deterministic once an episode has started, and the planner's rollouts run
    the env's own kernel: the plan is the flight, so it lands on the target to round-off."""
    planner = Planner(candidates=8, iterations=2, first_iterations=3, replan_every=8)
    ev = evaluate(planner, 6, 5000)
    assert (ev.reason == "landed").all()
    assert ev.miss.max() < 1e-3
    # Against the baseline on the same episodes (0.2 to 0.6 L in this wind).
    base = evaluate(GuidanceController(), 6, 5000)
    assert np.median(base.miss) > 100 * np.median(ev.miss)
    per = planner.compute_per_decision()
    assert per["rollouts"] > 8 and per["rk4_steps"] == pytest.approx(10 * per["control_steps"])


@pytest.mark.slow
def test_gusty_targets_are_reachable():
    """Near the 0.4817 resonance part of the usual target disc cannot be reached; the Gusty
    preset's targets can (checked by the planner on seeds apart from those it was tuned on)."""
    ev = evaluate(Planner(candidates=16, iterations=2), 16, 61000, env_id="ParachuteGlideGusty-v0")
    assert (ev.reason == "landed").all()
    assert np.mean(ev.miss < 0.5) == 1.0
    # The same draws without target_reachable: some targets are out of reach of everyone.
    ev = evaluate(Planner(candidates=16, iterations=2),
                  16, 61000, config={"target_reachable": False}, env_id="ParachuteGlideGusty-v0")
    assert np.mean(ev.miss > 2.0) > 0.05


def test_planner_refuses_bad_budgets_and_unbound_use():
    for kwargs, message in [({"candidates": 1}, "candidates must be an integer >= 2"),
                            ({"iterations": 0}, "iterations must be an integer >= 1"),
                            ({"sigma": float("nan")}, "sigma must be finite, got nan"),
                            ({"elite": 2.0}, "elite must be a fraction"),
                            ({"replan_every": 0.5}, "replan_every must be an integer")]:
        with pytest.raises(ValueError, match=message):
            Planner(**kwargs)
    with pytest.raises(RuntimeError, match="bind the planner"):
        Planner()(np.zeros((1, 14)))
    with pytest.raises(ValueError, match=r"differs from the env's in \['wind'\]"):
        Planner(gym.make("ParachuteGlide-v0").unwrapped.config).bind(gym.make("ParachuteGlideCalm-v0"))
    with pytest.raises(TypeError, match="binds to a ParachuteGlide env"):
        Planner().bind(gym.make("CartPole-v1"))


#: The presets without a shipped policy (the Turbulent task's: the Field policy is its neighbour).
UNSHIPPED = ("ParachuteGlideTurbulent-v0",)


def test_the_presets_without_a_shipped_policy_are_named():
    from agents.training import SHIPPED_POLICIES

    assert sorted(set(parachute_env.ENV_IDS) - set(SHIPPED_POLICIES)) == sorted(UNSHIPPED)


@pytest.mark.parametrize("env_id", [e for e in parachute_env.ENV_IDS if e not in UNSHIPPED])
def test_every_task_ships_a_policy_trained_on_it(env_id):
    from agents.training import SHIPPED_POLICIES, config_mismatch, load_policy

    folder = SHIPPED_POLICIES[env_id]
    assert (folder / "model.zip").is_file() and not (folder / "vecnormalize.pkl").exists()
    assert config_mismatch(folder, env_id) == []
    env = gym.make(env_id)
    obs, _ = env.reset(seed=3)
    policy = load_policy(folder, env_id=env_id)
    if hasattr(policy, "bind"):  # a policy on the predictor-corrector rolls out from the env's state
        policy.bind(env)
    assert policy(obs[None]).shape == (1, 2)
