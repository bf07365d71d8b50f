"""Training smoke tests: the SB3 stack on the batched physics, saving and loading a policy."""

import pathlib

import numpy as np
import pytest

from agents.evaluation import evaluate
from agents.training import load_policy, save_policy, train


@pytest.mark.slow
@pytest.mark.parametrize("algo,steps,hp", [
    ("ppo", 2048, {"n_steps": 64, "batch_size": 256, "n_epochs": 2}),
    ("sac", 400, {"learning_starts": 100, "batch_size": 64, "buffer_size": 5000}),
])
def test_train_save_load_evaluate(tmp_path, algo, steps, hp):
    model, vecnorm = train(algo, steps, n_envs=16, seed=0, hyperparams=hp, out_dir=tmp_path, eval_freq=1024,
                           n_eval_episodes=8)
    assert model.num_timesteps >= steps
    save_policy(model, vecnorm, tmp_path / "policy")
    policy = load_policy(tmp_path / "policy")
    a = policy(np.zeros((5, 14), np.float32))
    assert a.shape == (5, 2) and np.all(np.isfinite(a)) and np.all(np.abs(a) <= 1)
    ev = evaluate(policy, n_episodes=4, seed=123).summary()
    assert ev["episodes"] == 4 and 0.0 <= ev["failure_rate"] <= 1.0


def test_missing_or_unfit_policy_is_a_clear_error(tmp_path):
    with pytest.raises(FileNotFoundError, match="model.zip"):
        load_policy(tmp_path)
    with pytest.raises(ValueError, match="algo must be one of"):
        train("dqn", 10)


@pytest.mark.slow
def test_policy_for_another_observation_space_is_refused(tmp_path):
    model, vecnorm = train("ppo", 256, n_envs=4, seed=1, config={"rate_limit": 3.0},
                           hyperparams={"n_steps": 64, "batch_size": 64, "n_epochs": 1})
    save_policy(model, vecnorm, tmp_path)
    with pytest.raises(ValueError, match="trained for observations"):
        load_policy(tmp_path)  # the default env's bounds (rate_limit 5) differ
    assert load_policy(tmp_path, config={"rate_limit": 3.0})(np.zeros((1, 14), np.float32)).shape == (1, 2)


@pytest.mark.slow
def test_residual_policy_corrects_the_guidance(tmp_path):
    from agents.guidance import GuidanceController

    model, vecnorm = train("ppo", 256, n_envs=4, seed=2, residual_scale=0.3,
                           hyperparams={"n_steps": 64, "batch_size": 64, "n_epochs": 1})
    save_policy(model, vecnorm, tmp_path, residual_scale=0.3)
    assert (tmp_path / "residual.json").is_file()
    policy = load_policy(tmp_path)
    obs = np.random.default_rng(0).uniform(-1, 1, (50, 14)).astype(np.float32)
    obs[:, 11] = 30.0  # airborne
    a = policy(obs)
    base = GuidanceController()(obs)
    assert np.all(np.abs(a) <= 1) and np.all(np.abs(a - base) <= 0.3 + 1e-6)


def test_aim_residual_moves_the_landing_point_by_its_offset():
    """An aim-mode residual that holds a constant output (0.5, 0) at scale 1 L asks the guidance to
    land 0.5 L further down +x1: the landings must move by that much along x1 and not across."""
    from agents.guidance import GuidanceController
    from agents.training import residual_action

    guidance = GuidanceController()
    base = evaluate(guidance, n_episodes=48, seed=300)
    shifted = evaluate(lambda o: residual_action(guidance, o, np.tile([0.5, 0.0], (len(o), 1)), 1.0, "aim"),
                       n_episodes=48, seed=300)
    assert base.landed.all() and shifted.landed.all()
    dx, dy = (shifted.offset - base.offset).mean(axis=0)
    assert abs(dx - 0.5) < 0.1 and abs(dy) < 0.1
    zero = residual_action(guidance, np.zeros((3, 14)) + 0.1, np.zeros((3, 2)), 1.0, "aim")
    np.testing.assert_array_equal(zero, guidance(np.zeros((3, 14)) + 0.1))
    with pytest.raises(ValueError, match="residual mode"):
        residual_action(guidance, np.zeros((1, 14)), np.zeros((1, 2)), 1.0, "moments")


def _episode_returns(env, action, n):
    """Sum of rewards of each sub-env's first episode, and that episode's end info."""
    env.reset()
    total, ends = np.zeros(n), [None] * n
    for _ in range(500):
        _, rew, done, infos = env.step(np.tile(action, (n, 1)).astype(np.float32))
        live = np.array([e is None for e in ends])
        total[live] += rew[live]
        for i in np.flatnonzero(done & live):
            assert "miss_distance" in infos[i]
            ends[i] = infos[i]
        if all(e is not None for e in ends):
            return total, ends
    raise AssertionError("episodes did not end")


def test_landing_reward_is_minus_the_miss_and_the_env_counted_effort():
    from agents.training import make_vec_env

    n, c, action = 6, 0.01, np.array([0.3, -1.7])  # the env clips -1.7 to -1, and so must the cost
    env = make_vec_env(n, 7, reward="landing", reward_effort_cost=c, training=False)
    total, ends = _episode_returns(env, action, n)
    for tot, info in zip(total, ends):
        assert info["termination_reason"] == "landed"
        # The env integrates |a|^2 over time (control_dt = 0.5 per step): effort / 0.5 is sum |a|^2.
        expected = -info["miss_distance"] - c * info["control_effort"] / 0.5
        assert tot == pytest.approx(expected, rel=1e-5)
    # An end other than a landing costs the failure penalty on top.
    env = make_vec_env(n, 7, config={"phi_limit": 0.05}, reward="landing", training=False)
    total, ends = _episode_returns(env, np.array([1.0, 0.0]), n)
    for tot, info in zip(total, ends):
        assert info["termination_reason"] == "attitude_failure"
        assert tot == pytest.approx(-info["miss_distance"] - 10.0, rel=1e-5)
    # A time limit is a failure too (a truncation, as Gymnasium means it).
    env = make_vec_env(n, 7, config={"max_episode_steps": 5}, reward="landing", training=False)
    total, ends = _episode_returns(env, np.zeros(2), n)
    for tot, info in zip(total, ends):
        assert info["termination_reason"] == "time_limit" and info["TimeLimit.truncated"] is True
        assert tot == pytest.approx(-info["miss_distance"] - 10.0, rel=1e-5)
    with pytest.raises(ValueError, match="reward must be one of"):
        make_vec_env(2, 0, reward="progress")
    with pytest.raises(ValueError, match="reward_effort_cost"):
        make_vec_env(2, 0, reward="landing", reward_effort_cost=-1.0)


@pytest.mark.slow
def test_aim_residual_policy_round_trip(tmp_path):
    import json

    from agents.guidance import GuidanceController
    from agents.training import residual_action

    model, vecnorm = train("ppo", 256, n_envs=4, seed=3, residual_scale=0.8, residual_mode="aim", reward="landing",
                           hyperparams={"n_steps": 64, "batch_size": 64, "n_epochs": 1})
    save_policy(model, vecnorm, tmp_path, residual_scale=0.8, residual_mode="aim")
    assert json.loads((tmp_path / "residual.json").read_text()) == {"residual_scale": 0.8, "residual_mode": "aim"}
    obs = np.random.default_rng(1).uniform(-1, 1, (20, 14)).astype(np.float32)
    obs[:, 11] = 30.0
    raw, _ = model.predict(vecnorm.normalize_obs(obs), deterministic=True)
    np.testing.assert_allclose(load_policy(tmp_path)(obs), residual_action(GuidanceController(), obs, raw, 0.8, "aim"),
                               atol=1e-6)
    (tmp_path / "residual.json").write_text(json.dumps({"residual_scale": 0.8, "residual_mode": "moments"}))
    with pytest.raises(ValueError, match="residual_mode must be one of"):
        load_policy(tmp_path)


def test_residual_over_landing_reward_charges_the_env_action():
    """In the training stack the effort cost falls on what the env flies (guidance + residual),
    so a zero agent output is charged the guidance's own |action|^2, step by step."""
    from agents.guidance import GuidanceController
    from agents.training import make_vec_env

    n, c = 4, 0.5
    env = make_vec_env(n, 3, reward="landing", reward_effort_cost=c, residual_scale=1.0, residual_mode="aim",
                       training=False)
    obs = env.reset()
    guidance = GuidanceController()
    for _ in range(5):
        raw = env.get_original_obs()
        g = np.clip(guidance(raw).astype(np.float64), -1, 1)
        obs, rew, done, _ = env.step(np.zeros((n, 2), np.float32))
        assert not done.any()
        np.testing.assert_allclose(rew, -c * np.sum(g ** 2, axis=1), rtol=1e-5)
        assert np.sum(g ** 2) > 0  # the guidance does steer: the check is not 0 == 0


# --- policy folders: written whole, loaded without unpickling ------------------------------------

_TINY = {"n_steps": 64, "batch_size": 64, "n_epochs": 1}


@pytest.fixture(scope="module")
def tiny_policies():
    """Two small PPO policies with their (training) VecNormalize."""
    return [train("ppo", 128, n_envs=2, seed=s, hyperparams=_TINY) for s in (11, 12)]


def test_training_without_a_log_folder_writes_none(tmp_path, monkeypatch):
    """Without SB3_LOGDIR, SB3's default logger would make an empty SB3-<date> folder per run in
    the temp dir."""
    import tempfile

    logs = tmp_path / "tmp"
    logs.mkdir()
    monkeypatch.delenv("SB3_LOGDIR", raising=False)
    monkeypatch.setattr(tempfile, "tempdir", str(logs))
    model, _ = train("ppo", 64, n_envs=2, seed=13, hyperparams=_TINY)
    assert model.num_timesteps >= 64
    assert not list(logs.glob("SB3-*"))


def _obs(n=64, seed=0):
    obs = np.random.default_rng(seed).uniform(-2, 2, (n, 14)).astype(np.float32)
    obs[:, 11] = 30.0
    return obs


def _raw_actions(model, vecnorm, obs):
    """What the in-memory model does: SB3's own normalisation and predict, clipped to the box."""
    a, _ = model.predict(vecnorm.normalize_obs(obs), deterministic=True)
    return np.asarray(a, np.float32)


@pytest.mark.slow
def test_resave_into_a_folder_leaves_nothing_of_the_older_policy(tmp_path, tiny_policies):
    (m1, v1), (m2, v2) = tiny_policies
    logs = tmp_path / "logs"
    logs.mkdir()
    np.savez(logs / "evaluations.npz", timesteps=np.arange(3))
    folder = tmp_path / "policy"
    save_policy(m1, v1, folder, residual_scale=0.5, residual_mode="aim", logs=logs, train_args={"seed": 11})
    assert {p.name for p in folder.iterdir()} == {"model.zip", "policy.json", "residual.json", "evaluations.npz",
                                                   "train_args.json"}
    assert not logs.exists() or not any(logs.iterdir())
    save_policy(m2, v2, folder)  # a plain policy, retrained into the same folder
    assert {p.name for p in folder.iterdir()} == {"model.zip", "policy.json", "residual.json"}  # bare: scale 0
    obs = _obs()
    np.testing.assert_array_equal(load_policy(folder)(obs), _raw_actions(m2, v2, obs))
    assert not np.array_equal(_raw_actions(m1, v1, obs), _raw_actions(m2, v2, obs))  # the check can fail
    assert sorted(p.name for p in tmp_path.iterdir()) == ["logs", "policy"]  # no staging folder left


@pytest.mark.slow
def test_interrupted_save_keeps_the_old_policy_whole(tmp_path, tiny_policies, monkeypatch):
    (m1, v1), (m2, v2) = tiny_policies
    save_policy(m1, v1, tmp_path / "policy", residual_scale=0.5)
    before = {p.name: p.read_bytes() for p in (tmp_path / "policy").iterdir()}

    import agents.training as training

    def interrupted(path, *_a, **_k):
        pathlib.Path(path).write_text("half a zip")
        raise KeyboardInterrupt

    monkeypatch.setattr(training, "policy_record", lambda *a: {"format": 1, "algo": "ppo"})
    monkeypatch.setattr(m2, "save", interrupted)
    with pytest.raises(KeyboardInterrupt):
        save_policy(m2, v2, tmp_path / "policy")
    assert {p.name: p.read_bytes() for p in (tmp_path / "policy").iterdir()} == before
    assert [p.name for p in tmp_path.iterdir()] == ["policy"]


@pytest.mark.slow
def test_save_refuses_a_folder_that_is_not_a_policy_folder(tmp_path, tiny_policies):
    (m1, v1), _ = tiny_policies
    (tmp_path / "notes.txt").write_text("mine")
    with pytest.raises(ValueError, match=r"notes.txt"):
        save_policy(m1, v1, tmp_path)
    assert (tmp_path / "notes.txt").read_text() == "mine"


@pytest.mark.slow
def test_loading_a_saved_policy_unpickles_nothing(tmp_path, tiny_policies, monkeypatch):
    import pickle

    import cloudpickle

    (m1, v1), _ = tiny_policies
    save_policy(m1, v1, tmp_path)

    def refuse(*_a, **_k):
        raise AssertionError("unpickled")

    for module, name in ((pickle, "load"), (pickle, "loads"), (cloudpickle, "load"), (cloudpickle, "loads")):
        monkeypatch.setattr(module, name, refuse)
    obs = _obs()
    np.testing.assert_array_equal(load_policy(tmp_path)(obs), _raw_actions(m1, v1, obs))


@pytest.mark.slow
def test_legacy_pickle_folder_is_trusted_only_and_converts_to_identical_actions(tmp_path, tiny_policies):
    import importlib.util

    (m1, v1), _ = tiny_policies
    m1.save(tmp_path / "model.zip")
    v1.save(str(tmp_path / "vecnormalize.pkl"))  # the older format
    with pytest.raises(ValueError, match="vecnormalize.pkl, a pickle"):
        load_policy(tmp_path)
    # Without its wrapper record (a run of another library copied in) it is refused even when trusted.
    with pytest.raises(ValueError, match="has no residual.json"):
        load_policy(tmp_path, trusted=True)
    (tmp_path / "residual.json").write_text('{"residual_scale": 0}')  # it flies the env bare
    obs = _obs()
    trusted = load_policy(tmp_path, trusted=True)(obs)
    np.testing.assert_array_equal(trusted, _raw_actions(m1, v1, obs))

    from parachute_glide.commands import convert_policy as convert

    assert convert.run([str(tmp_path)]) == {str(tmp_path): "converted"}
    assert sorted(p.name for p in tmp_path.iterdir()) == ["model.zip", "policy.json", "residual.json"]
    np.testing.assert_array_equal(load_policy(tmp_path)(obs), trusted)
    assert convert.run([str(tmp_path)]) == {str(tmp_path): "already converted"}


def _trained_on(folder: pathlib.Path, env_id: str, env_config: dict | None) -> pathlib.Path:
    import json

    folder.mkdir()
    (folder / "train_args.json").write_text(json.dumps({"env_id": env_id, "env_config": env_config}))
    return folder


def test_a_policy_trained_on_wider_targets_fits_the_tasks_narrower_ones(tmp_path):
    """config_mismatch leaves out the target draw only where the trained disc is at least as wide as
    the evaluated one (whatever the density or the move into reach), never the other way round."""
    from agents.training import config_mismatch

    wide = _trained_on(tmp_path / "wide", "ParachuteGlide-v0", {"target_radius": 0.9, "target_density": "radius"})
    assert config_mismatch(wide, "ParachuteGlide-v0") == []  # the preset's 0.5 R, uniform over the area
    assert config_mismatch(wide, "ParachuteGlide-v0", {"target_radius": 0.9, "target_reachable": True}) == []
    assert config_mismatch(wide, "ParachuteGlide-v0", {"target_radius": 0.95}) == ["target_density", "target_radius"]
    # The task keys still count: a wide policy of the paper's wind is not one of calm air.
    assert config_mismatch(wide, "ParachuteGlideCalm-v0") == ["wind"]
    plain = _trained_on(tmp_path / "plain", "ParachuteGlide-v0", None)
    assert config_mismatch(plain, "ParachuteGlide-v0", {"target_radius": 0.9, "target_reachable": True}) == [
        "target_radius", "target_reachable"]
    assert config_mismatch(plain, "ParachuteGlide-v0", {"target_reachable": True}) == []


def test_residual_on_other_guidance_gains_flies_that_law_at_zero_action():
    # A zero action flies the guidance it corrects, with the gains given: episode for episode the
    # landings of GuidanceController(config, **gains) itself.
    import gymnasium as gym

    from agents.guidance import GuidanceController
    from agents.wrappers import ResidualGuidanceVector
    from parachute_env.guidance import TURN_AROUND_GAINS

    n, seed, cfg = 12, 321, {"target_radius": 0.9}  # wide targets: some behind the glide, where the laws differ
    venv = ResidualGuidanceVector(gym.make_vec("ParachuteGlideCalm-v0", num_envs=n, vectorization_mode="vector_entry_point",
                                               config=cfg), 1.0, "aim", guidance_gains=TURN_AROUND_GAINS)
    obs, _ = venv.reset(seed=seed)
    miss, done = np.full(n, np.nan), np.zeros(n, bool)
    while not done.all():
        obs, _, term, trunc, info = venv.step(np.zeros((n, 2), np.float32))
        new = (term | trunc) & ~done
        miss[new] = info["miss_distance"][new]
        done |= new
    law = evaluate(GuidanceController({"wind": None}, **TURN_AROUND_GAINS), n, seed, cfg, env_id="ParachuteGlideCalm-v0")
    np.testing.assert_allclose(miss, law.miss, rtol=0, atol=1e-9)
    default = evaluate(GuidanceController({"wind": None}), n, seed, cfg, env_id="ParachuteGlideCalm-v0")
    assert not np.allclose(miss, default.miss)
    for bad, match in (({"k_trun": 0.2}, r"unknown guidance gain\(s\) \['k_trun'\]"),
                       ({"aim_x": 1.0}, r"\['aim_x'\] is the aim point"), ({1: 0.2}, "keys must be GuidanceGains field names"),
                       ([0.2, 1.0], "must be a dict"), ({"k_turn": True}, "k_turn must be a real number"),
                       ({"k_turn": float("inf")}, "k_turn must be finite")):
        with pytest.raises(ValueError, match=match):
            ResidualGuidanceVector(gym.make_vec("ParachuteGlideCalm-v0", num_envs=2, vectorization_mode="vector_entry_point"),
                                   1.0, "aim", guidance_gains=bad)


@pytest.mark.slow
def test_guidance_gains_round_trip(tmp_path):
    import json

    from agents.guidance import GuidanceController
    from agents.training import residual_action
    from parachute_env.guidance import TURN_AROUND_GAINS

    gains = dict(TURN_AROUND_GAINS)
    hp = {"n_steps": 64, "batch_size": 64, "n_epochs": 1}
    model, vecnorm = train("ppo", 256, n_envs=4, seed=3, env_id="ParachuteGlideCalm-v0", residual_scale=0.8,
                           residual_mode="aim", reward="landing", hyperparams=hp, guidance_gains=gains)
    save_policy(model, vecnorm, tmp_path / "p", residual_scale=0.8, residual_mode="aim", guidance_gains=gains)
    spec = json.loads((tmp_path / "p" / "residual.json").read_text())
    # turn_error 1.0 is its default: the record keeps what differs from the default law
    assert spec == {"residual_scale": 0.8, "residual_mode": "aim", "guidance_gains": {"k_turn": 0.2}}
    obs = np.random.default_rng(2).uniform(-1, 1, (20, 14)).astype(np.float32)
    obs[:, 9:11] *= 40.0  # targets all round, many behind the glide: where the two laws differ
    obs[:, 11] = 50.0
    raw, _ = model.predict(vecnorm.normalize_obs(obs), deterministic=True)
    turn = residual_action(GuidanceController({"wind": None}, **gains), obs, raw, 0.8, "aim")
    np.testing.assert_allclose(load_policy(tmp_path / "p", env_id="ParachuteGlideCalm-v0")(obs), turn, atol=1e-6)
    assert not np.allclose(turn, residual_action(GuidanceController({"wind": None}), obs, raw, 0.8, "aim"), atol=1e-4)
    # Fine-tuning it on the default law is refused, naming the gains.
    with pytest.raises(ValueError, match="corrects the guidance with gains"):
        train("ppo", 64, n_envs=4, seed=3, env_id="ParachuteGlideCalm-v0", residual_scale=0.8, residual_mode="aim",
              reward="landing", hyperparams=hp, init_policy=tmp_path / "p")


def test_a_policy_trained_on_a_shaped_landing_penalty_flies_its_task(tmp_path):
    """The env config recorded by train_agent.py holds what --env-config gave, e.g. miss_scale, whose
    reward mode --reward landing set elsewhere: policy_task leaves the reward keys out, so the policy
    is one of its task (no mismatch) and its config can be built; a task key still counts."""
    from agents.training import config_mismatch, policy_task

    folder = _trained_on(tmp_path / "log", "ParachuteGlideGusty-v0", {"miss_scale": 0.05, "effort_cost": 0.001})
    assert policy_task(folder) == ("ParachuteGlideGusty-v0", {})
    assert config_mismatch(folder, "ParachuteGlideGusty-v0") == []
    other = _trained_on(tmp_path / "lowa", "ParachuteGlideGusty-v0", {"miss_scale": 0.05,
                                                                      "wind_amplitude_range": [0.0, 0.1]})
    assert config_mismatch(other, "ParachuteGlideGusty-v0") == ["wind_amplitude_range"]


def test_a_policy_folder_asking_for_a_removed_research_device_is_refused(tmp_path):
    """Folders written before this release may ask for a frozen base policy, base smoothing, wind
    moments or action repeat: load_policy (and fine-tuning from one) says it was a research device."""
    import json
    import shutil

    from agents.training import DEFAULT_POLICY, load_policy, train

    for key, value, file in (("base", "base", "residual.json"), ("base_smoothing", 0.5, "residual.json"),
                             ("wind_moments", 3, "residual.json"), ("action_repeat", 4, "policy.json")):
        folder = tmp_path / key
        shutil.copytree(DEFAULT_POLICY, folder)
        record = json.loads((folder / file).read_text())
        (folder / file).write_text(json.dumps({**record, key: value}))
        with pytest.raises(ValueError, match=rf"\({key}: .*a research device removed in this release"):
            load_policy(folder)
    with pytest.raises(ValueError, match="research device removed"):
        train("ppo", 64, n_envs=4, seed=0, residual_scale=1.0, residual_mode="aim", reward="landing",
              hyperparams={"n_steps": 16, "batch_size": 64}, init_policy=tmp_path / "base")
    load_policy(DEFAULT_POLICY)  # the shipped one flies


def test_train_takes_n_eval_episodes_and_the_old_name_with_a_warning(tmp_path):
    from agents.training import train

    hp = {"n_steps": 16, "batch_size": 64}
    train("ppo", 64, n_envs=4, seed=0, hyperparams=hp, eval_freq=32, n_eval_episodes=2, out_dir=tmp_path / "a")
    with pytest.deprecated_call(match="eval_episodes"):
        train("ppo", 64, n_envs=4, seed=0, hyperparams=hp, eval_freq=32, eval_episodes=2, out_dir=tmp_path / "b")
    with pytest.raises(TypeError, match="give n_eval_episodes= only"):
        train("ppo", 64, n_envs=4, seed=0, hyperparams=hp, eval_episodes=2, n_eval_episodes=2)
