"""A policy of specialists (agents.dispatch): each parachute flown by the member of its wind's slice."""

import importlib.util
import json
import pathlib

import gymnasium as gym
import numpy as np
import pytest
import torch

import parachute_env  # noqa: F401
from agents.dispatch import is_dispatch, save_dispatch
from agents.training import base_actor, config_mismatch, load_policy, make_vec_env, save_policy, train

ROOT = pathlib.Path(__file__).resolve().parents[1]
GUSTY = "ParachuteGlideGusty-v0"
EDGES = [0.0, 0.1, 0.2, 0.3]


def _member(folder, lo, hi, bias, seed=0, field="wind_amplitude_range"):
    """An untrained aim residual on the identified wind, recorded as trained on the Gusty task with
    ``field`` narrowed to [lo, hi]; its action is about ``bias`` on both axes (its last layer's
    bias), so members are told apart by where they aim."""
    from stable_baselines3 import PPO

    cfg = {field: [lo, hi]}
    env = make_vec_env(1, 0, cfg, env_id=GUSTY, training=False, residual_scale=1.0, residual_mode="aim",
                       wind_features=True)
    model = PPO("MlpPolicy", env, seed=seed, device="cpu", policy_kwargs={"net_arch": [8]})
    with torch.no_grad():
        model.policy.action_net.bias.fill_(bias)
    return save_policy(model, env, folder, 1.0, "aim", wind_features=True,
                       train_args={"env_id": GUSTY, "env_config": cfg})


@pytest.fixture(scope="module")
def members(tmp_path_factory):
    root = tmp_path_factory.mktemp("members")
    return [_member(root / f"m{k}", EDGES[k], EDGES[k + 1], bias=-0.6 + 0.6 * k) for k in range(3)]


def test_each_parachute_is_flown_by_the_member_of_its_true_amplitude(members, tmp_path):
    out = save_dispatch(tmp_path / "d", members, EDGES, env_id=GUSTY)
    assert is_dispatch(out) and config_mismatch(out, GUSTY) == []
    composite = load_policy(out, env_id=GUSTY)
    alone = [load_policy(m, env_id=GUSTY) for m in members]
    n = 48
    venv = gym.make_vec(GUSTY, num_envs=n, vectorization_mode="vector_entry_point")
    obs, _ = venv.reset(seed=61900)
    true_a = np.array([w.amplitude for w in venv.unwrapped._task.winds])
    slice_of = np.searchsorted(EDGES[1:-1], true_a, side="right")
    assert set(slice_of) == {0, 1, 2}  # every member flies some
    for step in range(6):
        action = composite(obs)
        own = np.stack([m(obs) for m in alone])  # each member's action on every row
        if step >= 1:  # from the second observation on the identifier knows the amplitude
            np.testing.assert_array_equal(action, own[slice_of, np.arange(n)])
        obs, *_ = venv.step(action)
    # the members aim apart: on most rows (not where the guidance saturates both riser commands)
    # another member's action would have been another action
    assert (np.abs(own[0] - own[2]).max(axis=1) > 1e-4).mean() > 0.5


def test_a_dispatch_refuses_members_of_another_slice_or_task_and_bad_edges(members, tmp_path):
    with pytest.raises(ValueError, match="member 1 .* was trained on wind_amplitude_range \\[0.2, 0.3\\], which does "
                                         "not hold its slice \\[0.1, 0.2\\]"):
        save_dispatch(tmp_path / "d", [members[0], members[2], members[1]], EDGES, env_id=GUSTY)
    calm = _member(tmp_path / "calm", 0.0, 0.1, 0.0, field="wind_omega_range")
    with pytest.raises(ValueError, match="member 0 .* it differs in \\['wind_omega_range'\\]"):
        save_dispatch(tmp_path / "d", [calm, members[1], members[2]], EDGES, env_id=GUSTY)
    with pytest.raises(ValueError, match="increase strictly"):
        save_dispatch(tmp_path / "d", members, [0.0, 0.2, 0.1, 0.3], env_id=GUSTY)
    with pytest.raises(ValueError, match="4 edges bound 3 slices, got 2"):
        save_dispatch(tmp_path / "d", members[:2], EDGES, env_id=GUSTY)
    with pytest.raises(ValueError, match="outer edges .* must be the task's wind_amplitude_range"):
        save_dispatch(tmp_path / "d", members, [0.0, 0.1, 0.2, 0.4], env_id=GUSTY)
    with pytest.raises(ValueError, match="edges\\[1\\] must be finite"):
        save_dispatch(tmp_path / "d", members, [0.0, float("nan"), 0.2, 0.3], env_id=GUSTY)
    with pytest.raises(ValueError, match="draws no wind_amplitude_range"):
        save_dispatch(tmp_path / "d", members, EDGES, env_id="ParachuteGlide-v0")
    with pytest.raises(ValueError, match="field must be one of"):
        save_dispatch(tmp_path / "d", members, EDGES, env_id=GUSTY, field="phase")
    assert not (tmp_path / "d").exists()  # nothing written by a refusal


def test_a_dispatch_is_flown_not_trained_on(members, tmp_path):
    out = save_dispatch(tmp_path / "d", members, EDGES, env_id=GUSTY)
    with pytest.raises(ValueError, match="is a dispatch of specialists .* name one of its members"):
        base_actor(out)
    with pytest.raises(ValueError, match="init_policy .* is a dispatch of specialists"):
        train("ppo", 64, n_envs=2, seed=0, env_id=GUSTY, residual_scale=1.0, residual_mode="aim", wind_features=True,
              init_policy=out)
    with pytest.raises(ValueError, match="is a dispatch itself"):
        save_dispatch(tmp_path / "e", [out, members[1], members[2]], EDGES, env_id=GUSTY)
    # saved again over itself: the folder is replaced whole
    save_dispatch(out, members, EDGES, env_id=GUSTY)
    spec = json.loads((out / "dispatch.json").read_text())
    assert spec == {"field": "amplitude", "edges": EDGES, "members": ["member0", "member1", "member2"]}


def test_evaluate_agent_flies_a_dispatch_folder_and_refuses_it_on_another_task(members, tmp_path, capsys):
    spec = importlib.util.spec_from_file_location("evaluate_agent", ROOT / "scripts" / "evaluate_agent.py")
    mod = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(mod)
    out = save_dispatch(tmp_path / "d", members, EDGES, env_id=GUSTY)
    report = tmp_path / "r.json"
    mod.main(["--env-id", GUSTY, "--episodes", "4", "--seed", "61901", "--no-planner", "--calibration-episodes", "0",
              "--policy", str(out), "--json", str(report)])
    assert np.isfinite(json.loads(report.read_text())["policy"]["median_miss"])
    with pytest.raises(SystemExit):
        mod.main(["--env-id", GUSTY, "--episodes", "4", "--seed", "61901", "--no-planner", "--calibration-episodes",
                  "0", "--policy", str(out), "--env-config", '{"wind_amplitude_range": [0.0, 0.1]}'])
    assert "wind_amplitude_range" in capsys.readouterr().err


def test_a_dispatch_folder_names_its_own_members_only(members, tmp_path):
    out = save_dispatch(tmp_path / "d", members, EDGES, env_id=GUSTY)
    spec = json.loads((out / "dispatch.json").read_text())
    spec["members"][1] = str(members[1].resolve())  # a folder outside: the dispatch would not stand alone
    (out / "dispatch.json").write_text(json.dumps(spec))
    with pytest.raises(ValueError, match="members must be the folder's own member0, member1"):
        load_policy(out, env_id=GUSTY)
    legacy = tmp_path / "legacy"
    legacy.mkdir()
    (legacy / "model.zip").write_bytes((members[0] / "model.zip").read_bytes())
    with pytest.raises(ValueError, match="not a policy folder in the safe format"):
        save_dispatch(tmp_path / "e", [legacy, members[1], members[2]], EDGES, env_id=GUSTY)


def test_a_member_trained_on_a_wider_range_may_fly_a_slice_of_it(members, tmp_path):
    wide = _member(tmp_path / "wide", 0.1, 0.3, 0.4)
    out = save_dispatch(tmp_path / "d", [members[0], wide, wide], EDGES, env_id=GUSTY)
    assert config_mismatch(out, GUSTY) == []
    whole = _member(tmp_path / "whole", 0.0, 0.3, 0.4)  # trained on the task's own range
    save_dispatch(tmp_path / "e", [members[0], whole, whole], EDGES, env_id=GUSTY)


def test_the_leaderboard_flies_a_slice_with_its_runs_and_refuses_runs_of_another(members, tmp_path):
    spec = importlib.util.spec_from_file_location("leaderboard", ROOT / "scripts" / "leaderboard.py")
    mod = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(mod)
    runs = tmp_path / "runs"
    runs.mkdir()
    for k in (0, 1):  # two "seeds" of the weak slice
        (runs / f"m{k}").symlink_to(members[0], target_is_directory=True)
    slice_cfg = '{"wind_amplitude_range": [0.0, 0.1]}'
    out = mod.main(["--env-ids", GUSTY, "--episodes", "3", "--seed", "61902", "--no-planner", "--calibration-episodes",
                    "0", "--runs", str(runs), "--env-config", slice_cfg])
    assert "policy" not in out[GUSTY]["controllers"]  # the shipped policy was trained on the whole task
    assert [len(g["runs"]) for g in out[GUSTY]["seeds"].values()] == [2]
    with pytest.raises(SystemExit):  # the same runs on the whole task: refused, not averaged in
        mod.main(["--env-ids", GUSTY, "--episodes", "3", "--seed", "61902", "--no-planner", "--calibration-episodes",
                  "0", "--runs", str(runs)])
