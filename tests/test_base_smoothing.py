"""A base policy's proposals averaged along each descent (agents.wrappers.SmoothedBase, base_smoothing)."""

import importlib.util
import json
import pathlib

import gymnasium as gym
import numpy as np
import pytest
import torch

import parachute_env  # noqa: F401
from agents.evaluation import evaluate
from agents.training import base_actor, load_policy, make_vec_env, policy_base_smoothing, save_policy
from agents.wind_id import H, WindIdentifier
from agents.wrappers import ResidualGuidance, ResidualGuidanceVector, SmoothedBase, identified, residual_action
from parachute_env.guidance import GuidanceController

ROOT = pathlib.Path(__file__).resolve().parents[1]
GUSTY = "ParachuteGlideGusty-v0"
STUDENT = ROOT / "agents" / "policies" / "pilots" / "GustyOracleDAgger-s3000000"


def _rows(h):
    x = np.zeros((len(h), 17))
    x[:, H] = h
    return x


def _proposal(rows):
    """A base whose proposal is a known function of the height."""
    h = rows[:, H]
    return np.stack([0.5 * np.sin(h), 0.3 * np.cos(2.0 * h)], axis=1)


def test_the_average_is_the_recurrence_from_the_second_observation_and_restarts_with_an_episode():
    alpha = 0.8
    s = SmoothedBase(_proposal, alpha)
    heights = [60.0, 59.0, 58.0, 57.5, 57.5, 56.0, 61.0, 60.0, 59.0]
    expect = None
    for t, h in enumerate(heights):
        got = s(_rows([h]))[0]
        raw = _proposal(_rows([h]))[0]
        if t in (0, 1, 6, 7):  # an episode's first two observations (61.0 starts a new one)
            expect = raw
        elif heights[t] == heights[t - 1]:  # a repeat at the same height changes nothing
            pass
        else:
            expect = alpha * expect + (1.0 - alpha) * raw
        np.testing.assert_allclose(got, expect, rtol=0, atol=1e-15)
    np.testing.assert_array_equal(SmoothedBase(_proposal, 0.0)(_rows([50.0, 49.0])), _proposal(_rows([50.0, 49.0])))


def test_rows_are_averaged_each_on_its_own_and_proposals_are_clipped():
    s = SmoothedBase(lambda rows: np.full((rows.shape[0], 2), 3.0) * rows[:, [H, H]] / 60.0, 0.5)
    s(_rows([60.0, 30.0]))
    s(_rows([59.0, 29.0]))
    out = s(_rows([58.0, 31.0]))  # row 1 climbed: a new episode, its raw (clipped) proposal
    np.testing.assert_allclose(out[0], 1.0)  # 3 h / 60 > 1 at every height: clipped to 1
    np.testing.assert_allclose(out[1], np.clip(3.0 * 31.0 / 60.0, -1, 1))


@pytest.mark.parametrize("alpha", [1.0, -0.1, float("nan")])
def test_a_smoothing_weight_outside_zero_one_is_refused_by_name(alpha):
    with pytest.raises(ValueError, match="base_smoothing"):
        SmoothedBase(_proposal, alpha)


def test_smoothing_needs_a_base():
    with pytest.raises(ValueError, match="base_smoothing smooths a base policy's proposals"):
        ResidualGuidance(gym.make(GUSTY), 1.0, "aim", wind_features=True, base_smoothing=0.9)
    with pytest.raises(ValueError, match="base_smoothing smooths a base policy's proposals: give base_policy"):
        make_vec_env(2, 0, env_id=GUSTY, residual_scale=1.0, residual_mode="aim", wind_features=True,
                     base_smoothing=0.9)


def test_the_sb3_adapter_shows_the_same_smoothed_base_columns_as_the_wrapper():
    """The training path (NativeVecEnvAdapter's partial resets, the last observation in
    ``terminal_observation``) against the bare vector wrapper (NEXT_STEP): each row's observations,
    base columns included, episode by episode."""
    from agents.vec_adapter import NativeVecEnvAdapter

    def wrap():
        return ResidualGuidanceVector(gym.make_vec(GUSTY, num_envs=3, vectorization_mode="vector_entry_point"), 1.0,
                                      "aim", wind_features=True, base=_proposal, base_scale=1.0, base_smoothing=0.7)

    adapter, bare = NativeVecEnvAdapter(wrap()), wrap()
    adapter.seed(62540)
    o, (ob, _) = adapter.reset(), bare.reset(seed=62540)
    a_runs, b_runs = [[] for _ in range(3)], [[] for _ in range(3)]
    a_cur, b_cur, restart = [[x] for x in o], [[x] for x in ob], np.zeros(3, bool)
    for _ in range(600):
        o, _, done, infos = adapter.step(np.zeros((3, 2), np.float32))
        ob, _, term, trunc, _ = bare.step(np.zeros((3, 2), np.float32))
        for i in range(3):
            if done[i]:
                a_runs[i].append(np.array(a_cur[i] + [infos[i]["terminal_observation"]]))
                a_cur[i] = [o[i]]
            else:
                a_cur[i].append(o[i])
            if restart[i]:
                b_cur[i] = [ob[i]]
            elif term[i] or trunc[i]:
                b_runs[i].append(np.array(b_cur[i] + [ob[i]]))
            else:
                b_cur[i].append(ob[i])
        restart = term | trunc
        if all(len(r) >= 2 for r in a_runs + b_runs):
            break
    for i in range(3):
        for a, b in zip(a_runs[i][:2], b_runs[i][:2]):
            np.testing.assert_array_equal(a, b)


def test_a_non_finite_proposal_is_refused_not_averaged_in():
    s = SmoothedBase(lambda rows: np.full((rows.shape[0], 2), np.nan), 0.5)
    with pytest.raises(ValueError, match="non-finite action"):
        s(_rows([60.0]))


def _zero_residual(folder, smoothing):
    """A residual on the student whose own correction is exactly zero, saved with ``smoothing``."""
    from stable_baselines3 import PPO

    env = make_vec_env(1, 0, env_id=GUSTY, training=False, residual_scale=1.0, residual_mode="aim",
                       wind_features=True, base_policy=STUDENT, base_smoothing=smoothing)
    model = PPO("MlpPolicy", env, seed=0, device="cpu", policy_kwargs={"net_arch": [8]})
    with torch.no_grad():
        model.policy.action_net.weight.zero_()
        model.policy.action_net.bias.zero_()
    return save_policy(model, env, folder, 1.0, "aim", wind_features=True, base_policy=STUDENT,
                       base_smoothing=smoothing, train_args={"env_id": GUSTY, "env_config": None})


def _fly(policy, n, seed):
    """Landing misses of Gusty episodes seed .. seed + n - 1 under a batched ``policy``."""
    return evaluate(policy, n, seed, env_id=GUSTY).miss


def test_a_saved_smoothing_policy_loads_and_flies_its_smoothed_base(tmp_path, zero_action_misses):
    folder = _zero_residual(tmp_path / "p", 0.9)
    assert json.loads((folder / "residual.json").read_text())["base_smoothing"] == 0.9
    assert policy_base_smoothing(folder) == 0.9
    config = gym.make(GUSTY).unwrapped.config
    actor, scale, _ = base_actor(STUDENT)
    ident, smooth, guidance = WindIdentifier(config), SmoothedBase(actor, 0.9), GuidanceController(config)

    def by_hand(obs):
        seen, guided = identified(ident, obs)
        return residual_action(guidance, guided, np.zeros((len(obs), 2)), 1.0, "aim", scale * smooth(seen))

    n, seed = 12, 62510
    loaded = _fly(load_policy(folder, env_id=GUSTY), n, seed)
    np.testing.assert_array_equal(loaded, _fly(by_hand, n, seed))
    plain = _fly(load_policy(_zero_residual(tmp_path / "q", 0.0), env_id=GUSTY), n, seed)
    assert not np.array_equal(loaded, plain)  # the smoothing changes the flight
    # the training wrapper flies the same base: zero corrections land where the loaded policy lands
    venv = make_vec_env(n, 0, env_id=GUSTY, training=False, residual_scale=1.0, residual_mode="aim",
                        wind_features=True, base_policy=STUDENT, base_smoothing=0.9).venv.venv.venv
    np.testing.assert_array_equal(zero_action_misses(venv, seed), loaded)


def test_train_agent_refuses_smoothing_without_a_base_or_out_of_range(tmp_path, capsys):
    spec = importlib.util.spec_from_file_location("train_agent", ROOT / "scripts" / "train_agent.py")
    mod = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(mod)
    base = ["--env-id", GUSTY, "--steps", "64", "--residual-scale", "1.0", "--residual-mode", "aim",
            "--wind-features", "--out", str(tmp_path / "o")]
    with pytest.raises(SystemExit):
        mod.main(base + ["--base-smoothing", "0.9"])
    assert "--base-smoothing smooths a base policy's proposals: give --base-policy" in capsys.readouterr().err
    with pytest.raises(SystemExit):
        mod.main(base + ["--base-policy", str(STUDENT), "--base-smoothing", "1.0"])
    assert "--base-smoothing must be in [0, 1) (the weight of the past proposals), got 1.0" in capsys.readouterr().err


def test_the_smoothed_base_columns_agree_under_same_step_and_next_step_autoreset():
    """Each row's observations, base columns included, episode by episode: SAME_STEP (the last
    observation in ``final_obs``, the next episode's first in the same step; the rows that go on
    are seen twice at one height) against NEXT_STEP (a restart step between episodes)."""
    def episodes(mode):
        venv = ResidualGuidanceVector(
            gym.make_vec(GUSTY, num_envs=3, vectorization_mode="vector_entry_point", autoreset_mode=mode),
            1.0, "aim", wind_features=True, base=_proposal, base_scale=1.0, base_smoothing=0.7)
        obs, _ = venv.reset(seed=62520)
        runs, current, restart = [[] for _ in range(3)], [[o] for o in obs], np.zeros(3, bool)
        for _ in range(600):
            obs, _, term, trunc, info = venv.step(np.zeros((3, 2), np.float32))
            for i in range(3):
                if restart[i]:  # NEXT_STEP: this step's observation starts the next episode
                    current[i] = [obs[i]]
                elif term[i] or trunc[i]:
                    current[i].append(info["final_obs"][i] if "final_obs" in info and info["_final_obs"][i] else obs[i])
                    runs[i].append(np.array(current[i]))
                    current[i] = [obs[i]] if mode == gym.vector.AutoresetMode.SAME_STEP else []
                else:
                    current[i].append(obs[i])
            restart = (term | trunc) & (mode == gym.vector.AutoresetMode.NEXT_STEP)
            if all(len(r) >= 2 for r in runs):
                return [r[:2] for r in runs]
        raise AssertionError("two episodes per row did not end")

    same, nxt = episodes(gym.vector.AutoresetMode.SAME_STEP), episodes(gym.vector.AutoresetMode.NEXT_STEP)
    for i in range(3):
        for a, b in zip(same[i], nxt[i]):
            np.testing.assert_array_equal(a, b)
        assert np.ptp(same[i][1][:, -1]) > 0.0  # the base columns move along the episode


def test_smooth_base_at_alpha_zero_flies_the_policy_as_it_is(tmp_path, capsys):
    spec = importlib.util.spec_from_file_location("smooth_base", ROOT / "scripts" / "smooth_base.py")
    mod = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(mod)
    out = mod.main(["--policy", str(STUDENT), "--episodes", "6", "--seed", "62530", "--alpha", "0", "0.9"])
    own = evaluate(load_policy(STUDENT, env_id=GUSTY), 6, 62530, env_id=GUSTY).to_dict()
    assert out["0.0"]["median_miss"] == own["median_miss"] and out["0.0"]["cep90"] == own["cep90"]
    assert out["0.9"]["median_miss"] != own["median_miss"]
    with pytest.raises(SystemExit):
        mod.main(["--policy", str(STUDENT), "--episodes", "2", "--alpha", "1.5"])
    assert "--alpha: base_smoothing must be in [0, 1) (the weight of the past proposals), got 1.5" in \
        capsys.readouterr().err
    with pytest.raises(SystemExit):
        mod.main(["--policy", str(STUDENT), "--episodes", "2", "--env-config", '{"wind_amplitude_range": [0.0, 0.1]}'])
    assert "trained for another task" in capsys.readouterr().err


def test_save_policy_refuses_a_smoothing_it_could_not_load(tmp_path):
    from stable_baselines3 import PPO

    env = make_vec_env(1, 0, env_id=GUSTY, training=False, residual_scale=1.0, residual_mode="aim", wind_features=True)
    model = PPO("MlpPolicy", env, seed=0, device="cpu", policy_kwargs={"net_arch": [8]})
    with pytest.raises(ValueError, match="base_smoothing smooths a base policy's proposals"):
        save_policy(model, env, tmp_path / "a", 1.0, "aim", wind_features=True, base_smoothing=0.5)
    with pytest.raises(ValueError, match="base_smoothing must be in \\[0, 1\\) \\(the weight of the past proposals\\), "
                                         "got 1.0"):
        save_policy(model, env, tmp_path / "b", 1.0, "aim", wind_features=True, base_policy=STUDENT,
                    base_smoothing=1.0)
    assert not (tmp_path / "a").exists() and not (tmp_path / "b").exists()


def test_fine_tuning_and_the_leaderboard_keep_smoothings_apart(tmp_path):
    from agents.training import train

    folder = _zero_residual(tmp_path / "runs" / "a", 0.9)
    with pytest.raises(ValueError, match="init_policy .* smoothed with 0.9, this run 0.0"):
        train("ppo", 64, n_envs=2, seed=0, env_id=GUSTY, residual_scale=1.0, residual_mode="aim", wind_features=True,
              base_policy=STUDENT, init_policy=folder, hyperparams={"policy_kwargs": {"net_arch": [8]}})
    _zero_residual(tmp_path / "runs" / "b", 0.95)
    spec = importlib.util.spec_from_file_location("leaderboard", ROOT / "scripts" / "leaderboard.py")
    mod = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(mod)
    groups = mod.seed_runs(tmp_path / "runs")
    assert sorted(a for _, a in groups) == ["ppo+smoothed0.9", "ppo+smoothed0.95"]
