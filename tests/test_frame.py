"""The forecast frame of a residual agent (agents.wrappers.forecast_frame, frame="forecast"): the
agent sees its heading and position, and aims, in the axes of the wind direction it was told."""

import json

import gymnasium as gym
import numpy as np
import pytest

import parachute_env  # noqa: F401
from agents.training import load_policy, residual_controller, save_policy, train
from agents.wrappers import ResidualGuidanceVector, check_frame, earth_aim, forecast_frame

FIELD = "ParachuteGlideField-v0"


def _vec(env_id, n, frame, scale=3.0):
    return ResidualGuidanceVector(gym.make_vec(env_id, num_envs=n, vectorization_mode="vector_entry_point"),
                                  scale=scale, mode="aim", frame=frame)


def _rel(a, b):
    # The estimated shear (column 13, the change of successive wind estimates over the height
    # change) magnifies the round-off of the float32 actions: left out.
    return float(np.max(np.abs(np.asarray(a, np.float64) - b)[..., :13] / (1.0 + np.abs(b[..., :13]))))


def test_the_frame_turns_heading_and_position_by_the_told_direction():
    rng = np.random.default_rng(7)
    obs = rng.normal(size=(50, 14))
    psi = rng.uniform(-np.pi, np.pi, 50)
    obs[:, 2], obs[:, 3] = np.sin(psi), np.cos(psi)
    d = rng.uniform(-np.pi, np.pi, 50)
    f = forecast_frame(obs, d)
    # heading psi - d, the position turned by -d: its length kept, its bearing less d
    np.testing.assert_allclose(np.angle(np.exp(1j * (np.arctan2(f[:, 2], f[:, 3]) - (psi - d)))), 0.0, atol=1e-12)
    np.testing.assert_allclose(np.hypot(f[:, 9], f[:, 10]), np.hypot(obs[:, 9], obs[:, 10]), rtol=1e-12)
    bearing = np.arctan2(f[:, 10], f[:, 9]) - (np.arctan2(obs[:, 10], obs[:, 9]) - d)
    np.testing.assert_allclose(np.angle(np.exp(1j * bearing)), 0.0, atol=1e-12)
    others = [k for k in range(14) if k not in (2, 3, 9, 10)]
    assert np.array_equal(f[:, others], obs[:, others])
    # an aim given in the told axes, turned back, is the earth's; direction 0 changes nothing
    a = rng.uniform(-1, 1, (50, 2))
    np.testing.assert_allclose(earth_aim(forecast_frame(np.c_[np.zeros((50, 9)), a, np.zeros((50, 3))], d)[:, 9:11], d),
                               a, atol=1e-12)
    assert np.array_equal(forecast_frame(obs.astype(np.float32), 0.0), obs.astype(np.float32))
    with pytest.raises(ValueError, match="frame must be one of"):
        check_frame("body")


def test_without_a_told_direction_the_frames_are_the_same_bit_for_bit():
    seqs = {}
    for frame in ("earth", "forecast"):
        env = _vec("ParachuteGlide-v0", 6, frame)
        obs, _ = env.reset(seed=11)
        rng = np.random.default_rng(3)
        seq = [obs]
        for _ in range(200):
            obs, *_ = env.step(rng.uniform(-1, 1, (6, 2)).astype(np.float32))
            seq.append(obs)
        seqs[frame] = np.array(seq)
    assert np.array_equal(seqs["earth"], seqs["forecast"])


def test_on_the_field_task_the_agent_sees_and_aims_in_the_told_axes():
    """Flying a in the told axes is flying R(d) a in the earth's (to round-off), and the agent's
    observation is the env's turned by the told direction of its own episode, across restarts."""
    n, steps = 8, 400  # more than one episode per parachute: restarts take their own forecasts
    told = _vec(FIELD, n, "forecast")
    earth = _vec(FIELD, n, "earth")
    a = np.tile(np.array([[0.7, -0.4]], np.float32), (n, 1))
    o_told, info = told.reset(seed=21)
    o_earth, _ = earth.reset(seed=21)
    direction = info["wind_forecast"][:, -1].copy()
    worst_obs = worst_act = 0.0
    restarts = 0
    for _ in range(steps):
        np.testing.assert_allclose(told.guidance.wind_direction, direction)
        worst_obs = max(worst_obs, _rel(o_told, forecast_frame(o_earth, direction)))
        flown = earth_aim(a, direction).astype(np.float32)
        o_told, _, te, tr, info_t = told.step(a)
        o_earth, _, _, _, info_e = earth.step(flown)
        worst_act = max(worst_act, _rel(o_told, forecast_frame(o_earth, told.guidance.wind_direction)))
        if "_wind_forecast" in info_t and np.any(info_t["_wind_forecast"]):
            rows = np.asarray(info_t["_wind_forecast"], bool)
            direction[rows] = info_t["wind_forecast"][rows, -1]
            restarts += rows.sum()
    assert restarts > n  # the check ran across restarts
    assert worst_obs < 1e-4 and worst_act < 1e-4  # float32 observations and actions (a wrong turn: order 1)


def test_a_forecast_frame_policy_flies_as_it_trained(tmp_path):
    hp = {"n_steps": 64, "batch_size": 64, "n_epochs": 1}
    model, vecnorm = train("ppo", 256, n_envs=4, seed=3, env_id=FIELD, residual_scale=5.0, residual_mode="aim",
                           reward="landing", hyperparams=hp, frame="forecast")
    save_policy(model, vecnorm, tmp_path / "p", residual_scale=5.0, residual_mode="aim", frame="forecast")
    spec = json.loads((tmp_path / "p" / "residual.json").read_text())
    assert spec == {"residual_scale": 5.0, "residual_mode": "aim", "frame": "forecast"}
    flown = load_policy(tmp_path / "p", env_id=FIELD)
    env = _vec(FIELD, 4, "forecast", scale=5.0)
    seen, info = env.reset(seed=5)
    raw_env = env.env
    obs = raw_env.reset(seed=5)[0]
    flown.on_reset(info)
    for _ in range(30):
        raw, _ = model.predict(vecnorm.normalize_obs(seen), deterministic=True)
        mine = flown(obs)
        seen, *_ = env.step(raw)
        obs = env._obs
        # the flown controller's action made the same env step as the wrapper's
        assert np.allclose(seen, forecast_frame(obs, env.guidance.wind_direction), atol=1e-4)
        assert mine.shape == (4, 2)
    # the wrapper and the flown controller give one action for one observation
    act = residual_controller(lambda x: np.full((len(x), 2), 0.5, np.float32), lambda x: x,
                              raw_env.unwrapped.config, scale=5.0, mode="aim", frame="forecast")
    act.on_reset(info)
    wrapper = _vec(FIELD, 4, "forecast", scale=5.0)
    wrapper.reset(seed=5)
    from agents.wrappers import residual_action
    o = wrapper._obs
    expected = residual_action(wrapper.guidance, o, np.zeros((4, 2)), 5.0, "aim",
                               earth_aim(np.full((4, 2), 0.5), wrapper.guidance.wind_direction) * 5.0)
    np.testing.assert_allclose(act(o), expected, atol=1e-6)
    with pytest.raises(ValueError, match="frame"):
        save_policy(model, vecnorm, tmp_path / "q", frame="forecast")  # a bare policy has no aim to turn
    (tmp_path / "p" / "residual.json").write_text(json.dumps({**spec, "frame": "body"}))
    with pytest.raises(ValueError, match="frame must be one of"):
        load_policy(tmp_path / "p", env_id=FIELD)


def test_the_wind_estimate_finds_the_forecast_error():
    """The filtered departure is about nothing where the forecast is the truth (the paper's task),
    and follows the true departure of the mean wind vector from the told one on the Field task."""
    from agents.estimation import WindEstimate

    env = gym.make_vec("ParachuteGlide-v0", num_envs=16, vectorization_mode="vector_entry_point")
    obs, info = env.reset(seed=3)
    est = WindEstimate(env.config, 16)
    est.restart(info)
    for _ in range(50):
        b = est.observe(obs)
        obs, *_ = env.step(np.zeros((16, 2), np.float32))
    assert np.abs(b).max() < 0.02
    n = 128
    env = gym.make_vec(FIELD, num_envs=n, vectorization_mode="vector_entry_point", config={"info_truth": True})
    obs, info = env.reset(seed=7)
    est = WindEstimate(env.config, n)
    est.restart(info)
    for _ in range(60):
        b = est.observe(obs)
        obs, _, _, _, last = env.step(np.zeros((n, 2), np.float32))
    true, told = np.asarray(last["true_wind"]), np.asarray(info["wind_forecast"])
    vec = lambda row: row[:, 1:2] * np.c_[np.cos(row[:, -1]), np.sin(row[:, -1])]  # noqa: E731
    departure = vec(true) - vec(told)
    for k in range(2):
        assert np.corrcoef(departure[:, k], b[:, k])[0, 1] > 0.7
    assert np.sqrt(np.mean((b - departure) ** 2)) < 0.8 * np.sqrt(np.mean(departure ** 2))


def test_a_policy_reading_the_wind_estimate_sees_what_it_trained_on(tmp_path):
    hp = {"n_steps": 64, "batch_size": 64, "n_epochs": 1}
    model, vecnorm = train("ppo", 256, n_envs=4, seed=3, env_id=FIELD, residual_scale=5.0, residual_mode="aim",
                           reward="landing", hyperparams=hp, frame="forecast", wind_estimate=True)
    save_policy(model, vecnorm, tmp_path / "p", residual_scale=5.0, residual_mode="aim", frame="forecast",
                wind_estimate=True)
    spec = json.loads((tmp_path / "p" / "residual.json").read_text())
    assert spec == {"residual_scale": 5.0, "residual_mode": "aim", "frame": "forecast", "wind_estimate": True}
    assert model.observation_space.shape == (16,)
    env = ResidualGuidanceVector(gym.make_vec(FIELD, num_envs=4, vectorization_mode="vector_entry_point"),
                                 scale=5.0, mode="aim", frame="forecast", wind_estimate=True)
    seen_by = []
    flown = residual_controller(lambda x: (seen_by.append(np.array(x)), np.zeros((len(x), 2), np.float32))[1],
                                lambda x: x, env.unwrapped.config if hasattr(env, "unwrapped") else env.env.config,
                                scale=5.0, mode="aim", frame="forecast", wind_estimate=True)
    seen, info = env.reset(seed=9)
    flown.on_reset(info)
    restarts, ended = 0, np.zeros(4, bool)
    for _ in range(300):  # across restarts (NEXT_STEP: the step after an end restarts, its info the forecast)
        flown(env._obs)
        np.testing.assert_allclose(seen_by[-1], seen, rtol=1e-6, atol=1e-6)
        seen, _, te, tr, info = env.step(np.zeros((4, 2), np.float32))
        if ended.any():
            flown.on_reset(info, rows=ended)
            restarts += 1
        ended = np.asarray(te | tr)
    assert restarts >= 2 and np.abs(seen[:, 14:]).max() > 0  # the columns carry the estimate
    with pytest.raises(ValueError, match="wind_estimate"):
        save_policy(model, vecnorm, tmp_path / "q", wind_estimate=True)


@pytest.mark.parametrize("recipe", ["field-residual", "field-ekf-residual"])
def test_the_field_recipes_agents_fly_loaded_as_in_training(recipe):
    """The observation pipeline a loaded policy flies (agents.training.residual_controller) is the
    training wrapper's (ResidualGuidanceVector) for the Field residual recipes' set-ups (the field
    controller's predictor or the joint filter's, the told wind's axes, the wind estimate): the
    same agent observations and, under the same agent actions, the same flights, across restarts."""
    from agents.recipes import load_recipe

    res = load_recipe(recipe).residual
    kw = {"scale": res.scale, "mode": res.mode, "predictor": res.predictor, "frame": res.frame,
          "wind_estimate": res.wind_estimate}
    n = 4
    wrapped = ResidualGuidanceVector(gym.make_vec(FIELD, num_envs=n, vectorization_mode="vector_entry_point"), **kw)
    raw = gym.make_vec(FIELD, num_envs=n, vectorization_mode="vector_entry_point")
    agent = np.array([[0.4, -0.3], [-0.2, 0.1], [0.0, 0.5], [0.3, 0.3]], np.float32)  # a fixed residual
    seen_by = []
    flown = residual_controller(lambda x: (seen_by.append(np.array(x)), agent)[1], lambda x: x, raw.config,
                                **kw).bind(raw)  # (as agents.evaluation.evaluate binds it: the nominal task)
    seen, info_w = wrapped.reset(seed=11)
    obs, info = raw.reset(seed=11)
    flown.on_reset(info)
    restarts, ended = 0, np.zeros(n, bool)
    for _ in range(260):
        actions = flown(obs)
        np.testing.assert_allclose(seen_by[-1], seen, rtol=1e-6, atol=1e-6)
        seen, _, te_w, _, info_w = wrapped.step(agent)
        obs, _, te, tr, info = raw.step(actions)
        np.testing.assert_array_equal(te, te_w)  # the same flights
        np.testing.assert_allclose(info["distance"], info_w["distance"], rtol=0, atol=1e-6)
        if ended.any():
            flown.on_reset(info, rows=ended)
            restarts += 1
        ended = np.asarray(te | tr)
    assert restarts >= 2
    assert np.abs(seen[:, 14:]).max() > 0 and np.abs(agent).max() > 0  # the estimate and the residual act


def test_the_shipped_field_policy_flown_unbound_takes_its_own_task():
    """A loaded policy with a deployable predictor flown in a loop of one's own (never bound to an
    env) rolls out the task it was loaded for, not the default one: the same actions as bound."""
    import agents

    envs = gym.make_vec(FIELD, num_envs=3, vectorization_mode="vector_entry_point")
    bound, unbound = (agents.load_policy(FIELD, env_id=FIELD) for _ in range(2))
    bound.bind(envs)
    obs, info = envs.reset(seed=5)
    for p in (bound, unbound):
        p.on_reset(info)
    for _ in range(40):
        a = bound(obs)
        np.testing.assert_array_equal(unbound(obs), a)
        obs, *_ = envs.step(a)
