"""Wind identification from the observations (agents.wind_id), against the true law the env flew."""

import math

import gymnasium as gym
import numpy as np
import pytest
from scipy.integrate import quad

import parachute_env  # noqa: F401
from agents.guidance import GuidanceController
from agents.wind_id import WindIdentifier
from agents.wrappers import ResidualGuidance, ResidualGuidanceVector
from parachute_env.wind import AltitudePeriodicWind, ShearWind


def _fly(wind, steps, seed=0, env_id="ParachuteGlideGusty-v0"):
    """Observations of one guided episode in ``wind`` (first ``steps`` + 1)."""
    env = gym.make(env_id)
    obs, _ = env.reset(seed=seed, options={"wind": wind})
    g = GuidanceController(env.unwrapped.config)
    seen = [obs]
    for _ in range(steps):
        obs, _, term, trunc, _ = env.step(g(obs))
        seen.append(obs)
        assert not (term or trunc)
    return env, np.array(seen)


@pytest.mark.parametrize("amplitude,omega,phase", [(0.3, 0.4817, 0.0), (0.12, 0.08, 2.5), (0.25, 0.6, 4.0)])
def test_identified_law_is_the_flown_one(amplitude, omega, phase):
    """After a few control intervals omega and A are the true ones, and the predicted mean wind
    ahead is the integral of the true law over the remaining height (quadrature, not the formula)."""
    wind = AltitudePeriodicWind(amplitude=amplitude, omega=omega, phase=phase)
    env, seen = _fly(wind, 12)
    ident = WindIdentifier(env.unwrapped.config)
    for obs in seen:
        feats = ident.update(obs[None])[0]
    zg = env.unwrapped.config["z_ground"]
    h = float(seen[-1][11])
    z = zg - h
    exact = quad(lambda zz: float(wind(0.0, zz, 0.0)[0]), z, zg)[0] / h
    assert feats[1] == pytest.approx(omega, rel=2e-3)
    assert feats[2] == pytest.approx(amplitude, rel=2e-3)
    assert feats[0] == pytest.approx(exact, abs=2e-3)


def test_first_observation_predicts_the_wind_felt_and_calm_air_is_zero():
    wind = AltitudePeriodicWind(amplitude=0.2, omega=0.3, phase=1.0)
    env, seen = _fly(wind, 1)
    ident = WindIdentifier(env.unwrapped.config)
    first = ident.update(seen[:1])[0]
    z = env.unwrapped.config["z_ground"] - float(seen[0][11])
    assert first[0] == pytest.approx(1.0 + 0.2 * math.sin(0.3 * z + 1.0), abs=1e-6) and first[1] == 0.0
    calm, seen = _fly(None, 5, env_id="ParachuteGlideCalm-v0")
    ident = WindIdentifier(calm.unwrapped.config)
    for obs in seen:
        assert np.array_equal(ident.update(obs[None])[0], np.zeros(3))


def test_an_observation_above_the_last_starts_the_episode_anew():
    """No reset signal is needed: a second episode in another wind is identified from scratch."""
    a = AltitudePeriodicWind(amplitude=0.3, omega=0.2, phase=0.0)
    b = AltitudePeriodicWind(amplitude=0.1, omega=0.55, phase=3.0)
    env, first = _fly(a, 6)
    _, second = _fly(b, 6, seed=1)
    ident = WindIdentifier(env.unwrapped.config)
    for obs in first:
        ident.update(obs[None])
    fresh = WindIdentifier(env.unwrapped.config)
    for obs in second:
        got, want = ident.update(obs[None]), fresh.update(obs[None])
    assert np.array_equal(got, want) and got[0, 1] == pytest.approx(0.55, rel=2e-3)


def test_other_wind_laws_are_refused():
    with pytest.raises(ValueError, match="AltitudePeriodicWind"):
        WindIdentifier({"wind": ShearWind()})


def test_wind_feature_wrappers_single_and_vector_agree_and_extend_the_space():
    cfg = {"reward": "landing"}
    single = ResidualGuidance(gym.make("ParachuteGlideGusty-v0", config=cfg), 1.0, "aim", wind_features=True)
    vec = ResidualGuidanceVector(gym.make_vec("ParachuteGlideGusty-v0", num_envs=3,
                                              vectorization_mode="vector_entry_point", config=cfg),
                                 1.0, "aim", wind_features=True)
    assert single.observation_space.shape == (17,) and vec.single_observation_space.shape == (17,)
    assert vec.observation_space.shape == (3, 17)
    vobs, _ = vec.reset(seed=10)
    sobs, _ = single.reset(seed=11)  # sub-env 1 replays the single env seeded 11
    rng = np.random.default_rng(0)
    for _ in range(8):
        assert single.observation_space.contains(sobs)
        np.testing.assert_array_equal(sobs, vobs[1])
        acts = rng.uniform(-1, 1, (3, 2)).astype(np.float32)
        vobs, *_ = vec.step(acts)
        sobs, *_ = single.step(acts[1])


def test_zero_residual_with_wind_features_flies_the_identified_guidance():
    """The wrapper's zero action is exactly the guidance reading the identifier's wind ahead."""
    env = gym.make("ParachuteGlideGusty-v0")
    wrapped = ResidualGuidance(gym.make("ParachuteGlideGusty-v0"), 1.0, "aim", wind_features=True)
    g, ident = GuidanceController(env.unwrapped.config), WindIdentifier(env.unwrapped.config)
    obs, _ = env.reset(seed=5)
    wrapped.reset(seed=5)
    done = False
    while not done:
        f = ident.update(obs[None])
        obs, _, term, trunc, info = env.step(g(ident.guidance_obs(obs[None], f))[0])
        _, _, wterm, wtrunc, winfo = wrapped.step(np.zeros(2, np.float32))
        assert (term, trunc) == (wterm, wtrunc)
        done = term or trunc
    assert info["termination_reason"] == winfo["termination_reason"] == "landed"
    np.testing.assert_array_equal(info["landing_point"], winfo["landing_point"])


@pytest.mark.slow
def test_wind_feature_policy_round_trip(tmp_path):
    from agents.training import load_policy, save_policy, train

    with pytest.raises(ValueError, match="residual"):
        train("ppo", 64, n_envs=4, wind_features=True)
    model, vecnorm = train("ppo", 256, n_envs=4, seed=3, env_id="ParachuteGlideGusty-v0", residual_scale=1.0,
                           residual_mode="aim", wind_features=True,
                           hyperparams={"n_steps": 64, "batch_size": 64, "n_epochs": 1})
    assert model.observation_space.shape == (17,)
    save_policy(model, vecnorm, tmp_path, residual_scale=1.0, residual_mode="aim", wind_features=True)
    policy = load_policy(tmp_path, env_id="ParachuteGlideGusty-v0")
    env = gym.make_vec("ParachuteGlideGusty-v0", num_envs=4, vectorization_mode="vector_entry_point")
    obs, _ = env.reset(seed=0)
    for _ in range(5):
        a = policy(obs)
        assert a.shape == (4, 2) and np.all(np.abs(a) <= 1)
        obs, *_ = env.step(a)
    # Without its wind_features entry the folder describes a 14-column policy: refused, not misread.
    (tmp_path / "residual.json").write_text('{"residual_scale": 1.0, "residual_mode": "aim"}')
    with pytest.raises(ValueError, match="trained for observations"):
        load_policy(tmp_path, env_id="ParachuteGlideGusty-v0")


def test_identified_law_as_kernel_parameters_is_the_flown_one():
    wind = AltitudePeriodicWind(amplitude=0.22, omega=0.35, phase=2.0)
    env, seen = _fly(wind, 6)
    ident = WindIdentifier(env.unwrapped.config)
    for obs in seen:
        ident.update(obs[None])
    z1 = env.unwrapped.config["z_ground"] - float(seen[-1][11])
    m, a, w, ph = ident.laws(np.array([z1]))[0]
    assert (m, a, w) == (1.0, pytest.approx(0.22, rel=2e-3), pytest.approx(0.35, rel=2e-3))
    # The phase is only defined modulo 2 pi; compare the law itself over the rest of the descent.
    zz = np.linspace(z1, 60.0, 50)
    np.testing.assert_allclose(m + a * np.sin(w * zz + ph), wind(0.0, zz, 0.0)[0], atol=2e-3)


@pytest.mark.slow
def test_identified_wind_planner_lands_on_gusty_targets():
    """Knowing the model but not the wind, planning in the law identified from its own observations
    lands as close as the yardstick that knows the wind (a few episodes, a small search)."""
    from agents.evaluation import evaluate
    from agents.planner import OraclePlanner as Planner

    cfg = gym.make("ParachuteGlideGusty-v0").unwrapped.config
    ev = evaluate(Planner(cfg, wind="identified", candidates=16, iterations=2), 6, 61000,
                  env_id="ParachuteGlideGusty-v0")
    base = evaluate(GuidanceController(cfg), 6, 61000, env_id="ParachuteGlideGusty-v0")
    assert ev.landed.all() and np.max(ev.miss) < 0.05 < np.median(base.miss)
    true = evaluate(Planner(cfg, candidates=16, iterations=2), 6, 61000, env_id="ParachuteGlideGusty-v0")
    assert np.median(ev.miss) <= np.median(true.miss) + 0.01
    with pytest.raises(ValueError, match="wind must be one of"):
        Planner(wind="oracle")


def test_same_step_final_observation_carries_the_identified_columns():
    """Under SAME_STEP autoreset an ended episode's last observation (info["final_obs"]) has the
    agent's 17 columns, identified from that episode: those of a fresh identifier fed the episode."""
    n = 2
    venv = gym.make_vec("ParachuteGlideGusty-v0", num_envs=n, vectorization_mode="vector_entry_point",
                        autoreset_mode=gym.vector.AutoresetMode.SAME_STEP)
    env = ResidualGuidanceVector(venv, 1.0, "aim", wind_features=True)
    obs, _ = env.reset(seed=4)
    raw = [[o[:14].copy()] for o in obs]
    checked = 0
    for _ in range(400):
        obs, _, term, trunc, info = env.step(np.zeros((n, 2), np.float32))
        for i in range(n):
            if term[i] or trunc[i]:
                last = info["final_obs"][i]
                assert last.shape == (17,)
                fresh = WindIdentifier(venv.unwrapped.config)
                for o in raw[i] + [last[:14]]:
                    want = fresh.update(np.asarray(o, np.float64)[None])[0]
                np.testing.assert_allclose(last[14:], want.astype(np.float32), rtol=1e-6, atol=1e-6)
                raw[i] = [obs[i][:14].copy()]
                checked += 1
            else:
                raw[i].append(obs[i][:14].copy())
        if checked >= 3:
            break
    assert checked >= 3


def test_a_wind_feature_policy_loads_as_its_training_stack_acts(tmp_path):
    """load_policy's stateful closure against the training stack itself: ResidualGuidanceVector
    (wind_features) + the saved normalisation + the model, on the same observations, across episode
    ends (NEXT_STEP autoreset), give the same env actions."""
    import json

    from agents.training import _load_model_safely, load_policy, save_policy, train

    # a wind-feature residual on the bare guidance, briefly trained
    model, vecnorm = train("ppo", 64, n_envs=4, seed=0, env_id="ParachuteGlideGusty-v0", residual_scale=1.0,
                           residual_mode="aim", wind_features=True, reward="landing",
                           hyperparams={"n_steps": 16, "batch_size": 64})
    folder = save_policy(model, vecnorm, tmp_path / "wf", residual_scale=1.0, residual_mode="aim", wind_features=True)
    policy = load_policy(folder, env_id="ParachuteGlideGusty-v0")
    record = json.loads((folder / "policy.json").read_text())
    model = _load_model_safely(folder / "model.zip", record)
    stats = record["normalization"]
    mean, var = np.array(stats["obs_mean"]), np.array(stats["obs_var"])
    n = 3
    venv = gym.make_vec("ParachuteGlideGusty-v0", num_envs=n, vectorization_mode="vector_entry_point",
                        config={"max_episode_steps": 40})
    wrapped = ResidualGuidanceVector(venv, 1.0, "aim", wind_features=True)
    seen, _ = wrapped.reset(seed=7)
    raw = venv.unwrapped._task.observe()
    ends = 0
    for _ in range(90):
        norm = np.clip((seen - mean) / np.sqrt(var + stats["epsilon"]), -stats["clip_obs"], stats["clip_obs"])
        a, _ = model.predict(norm.astype(np.float32), deterministic=True)
        from agents.wrappers import residual_action

        want = residual_action(wrapped.guidance, wrapped._obs, np.asarray(a), 1.0, "aim")
        np.testing.assert_allclose(policy(raw), want, rtol=0, atol=1e-6)
        seen, _, term, trunc, _ = wrapped.step(a)
        raw = venv.unwrapped._task.observe()
        ends += int((term | trunc).sum())
    assert ends >= n  # every parachute started a second episode (the 40-step limit)
