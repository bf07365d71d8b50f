"""The oracle predictor-corrector guidance (agents.predictor.OraclePredictorCorrector) and the residual
that corrects it (predictor=); the deployable one: tests/test_deployable.py."""

import json

import gymnasium as gym
import numpy as np
import pytest
import torch

import parachute_env  # noqa: F401
from agents.evaluation import evaluate
from agents.predictor import OraclePredictorCorrector
from agents.training import load_policy, make_vec_env, policy_predictor, save_policy
from agents.wrappers import ResidualGuidance, ResidualGuidanceVector, check_predictor
from parachute_env.guidance import GuidanceController

GUSTY = "ParachuteGlideGusty-v0"
PAPER = "ParachuteGlide-v0"
SPEC = {"gain": 0.5, "every": 1, "max_offset": 20.0, "agent_in_rollouts": True, "agent_fade": 0.0}


def _vec(n, seed, env_id=GUSTY, **kw):
    envs = gym.make_vec(env_id, num_envs=n, vectorization_mode="vector_entry_point", **kw)
    obs, _ = envs.reset(seed=seed)
    return envs, obs


def test_a_prediction_in_the_true_wind_is_the_flight_it_predicts():
    """From the start of each episode, the rollout of the plain guidance (offset 0) lands where the
    env lands the same guidance flown for real: the rollout is the env's own integrator."""
    n, seed = 10, 63000
    envs, _ = _vec(n, seed)
    npc = OraclePredictorCorrector(wind="true").bind(envs)
    err, landed = npc.predict(np.zeros((n, 2)))
    ev = evaluate(GuidanceController(envs.unwrapped.config), n, seed, env_id=GUSTY)
    assert landed.all() and (ev.reason == "landed").all()
    np.testing.assert_allclose(err, ev.offset, atol=1e-9)
    assert np.median(np.hypot(*err.T)) > 0.3  # the plain guidance misses: the prediction has work to do


def test_in_the_exact_model_the_fixed_point_is_the_target():
    """Rolled out in the true wind, every correction moves the aim toward the plan that lands on the
    target: the misses end far below the plain guidance's."""
    n, seed = 30, 63100
    plain = evaluate(GuidanceController(gym.make(GUSTY).unwrapped.config), n, seed, env_id=GUSTY)
    ev = evaluate(OraclePredictorCorrector(wind="true"), n, seed, env_id=GUSTY)
    assert (ev.reason == "landed").all()
    assert np.median(ev.miss) < 1e-3 < np.median(plain.miss)


def test_the_first_correction_is_minus_gain_times_the_predicted_error_and_episodes_restart():
    n, seed, gain = 6, 63200, 0.3
    envs, obs = _vec(n, seed)
    npc = OraclePredictorCorrector(gain=gain, every=3).bind(envs)
    offsets = []
    for _ in range(5):
        npc.update(obs)
        offsets.append(npc.offset)
        obs, *_ = envs.step(npc.act(npc._guided))
    # Identified wind: no correction on the first observation (omega unknown), one on the second,
    # then one every 3 control steps.
    np.testing.assert_array_equal(offsets[0], 0.0)
    assert np.all(np.abs(npc.error) > 0)
    np.testing.assert_allclose(offsets[1], -gain * _first_error(seed, n, gain), atol=1e-12)
    np.testing.assert_array_equal(offsets[2], offsets[1])
    np.testing.assert_array_equal(offsets[3], offsets[1])
    assert not np.array_equal(offsets[4], offsets[1])
    envs.reset(seed=seed)  # the clock goes back: every parachute starts without an offset
    npc.update(envs.unwrapped._task.observe())
    np.testing.assert_array_equal(npc.offset, 0.0)


def _first_error(seed, n, gain):
    """The error a fresh controller predicts at its first decision (the second observation)."""
    envs, obs = _vec(n, seed)
    npc = OraclePredictorCorrector(gain=gain, every=3).bind(envs)
    npc.update(obs)
    obs, *_ = envs.step(npc.act(npc._guided))
    npc.update(obs)
    return npc.error


def test_a_zero_residual_flies_the_predictor_corrector_in_both_wrappers(zero_action_misses):
    n, seed = 8, 63300
    ev = evaluate(OraclePredictorCorrector(), n, seed, env_id=GUSTY)
    venv = ResidualGuidanceVector(_vec(n, seed)[0], 1.0, "aim", wind_features=True, predictor=SPEC)
    assert venv.single_observation_space.shape == (14 + 3 + 4,)
    np.testing.assert_array_equal(zero_action_misses(venv, seed), ev.miss)
    single = ResidualGuidance(gym.make(GUSTY), 1.0, "aim", wind_features=True, predictor=SPEC)
    obs, _ = single.reset(seed=seed + 2)
    for _ in range(400):
        obs, _, term, trunc, info = single.step(np.zeros(2, np.float32))
        if term or trunc:
            break
    assert info["miss_distance"] == ev.miss[2]
    assert obs.shape == (21,)


def test_the_agent_sees_the_offset_and_the_predicted_error():
    n, seed = 4, 63400
    venv = ResidualGuidanceVector(_vec(n, seed)[0], 1.0, "aim", wind_features=True, predictor=SPEC)
    obs, _ = venv.reset(seed=seed)
    for _ in range(3):
        obs, *_ = venv.step(np.zeros((n, 2), np.float32))
    np.testing.assert_allclose(obs[:, 17:19], venv.predictor.offset, rtol=1e-6)
    np.testing.assert_allclose(obs[:, 19:21], venv.predictor.error, rtol=1e-6)
    assert np.all(obs[:, 19:21] != 0.0)


@pytest.mark.parametrize("kw, match", [({"gain": float("nan")}, "gain must be finite"), ({"gain": 2.0}, "gain must lie"),
                                       ({"gain": 0.0}, "gain"), ({"every": 0}, "every"),
                                       ({"max_offset": -1.0}, "max_offset"), ({"wind": "felt"}, "wind must be one of"),
                                       ({"aim_x": 1.0}, "aim_x")])
def test_bad_settings_are_refused_by_name(kw, match):
    with pytest.raises(ValueError, match=match):
        OraclePredictorCorrector(**kw)


def test_bad_predictor_specs_and_set_ups_are_refused():
    with pytest.raises(ValueError, match="unknown keys"):
        check_predictor({"gain": 0.5, "gian": 1})
    with pytest.raises(ValueError, match="every"):
        check_predictor({"every": 0})
    with pytest.raises(ValueError, match="wind_features=True"):
        ResidualGuidanceVector(_vec(2, 0)[0], 1.0, "aim", predictor=SPEC)
    with pytest.raises(RuntimeError, match="bind"):
        OraclePredictorCorrector().update(np.zeros((1, 14)))
    with pytest.raises(ValueError, match="AltitudePeriodicWind"):  # a wind it cannot identify
        from parachute_env.wind import TimePeriodicWind

        OraclePredictorCorrector().bind(_vec(1, 0, "ParachuteGlide-v0", config={"wind": TimePeriodicWind()})[0])


def _zero_residual(folder):
    from stable_baselines3 import PPO

    env = make_vec_env(1, 0, env_id=GUSTY, training=False, residual_scale=1.0, residual_mode="aim",
                       wind_features=True, predictor=SPEC)
    model = PPO("MlpPolicy", env, seed=0, device="cpu", policy_kwargs={"net_arch": [8]})
    with torch.no_grad():
        model.policy.action_net.weight.zero_()
        model.policy.action_net.bias.zero_()
    return save_policy(model, env, folder, 1.0, "aim", wind_features=True, predictor=SPEC,
                       train_args={"env_id": GUSTY, "env_config": None})


def test_a_saved_predictor_policy_loads_binds_and_flies_the_predictor(tmp_path):
    folder = _zero_residual(tmp_path / "runs" / "a")
    assert json.loads((folder / "residual.json").read_text())["predictor"] == SPEC
    assert policy_predictor(folder) == SPEC
    n, seed = 8, 63500
    policy = load_policy(folder, env_id=GUSTY)
    assert hasattr(policy, "bind")
    np.testing.assert_array_equal(evaluate(policy, n, seed, env_id=GUSTY).miss,
                                  evaluate(OraclePredictorCorrector(), n, seed, env_id=GUSTY).miss)
    with pytest.raises(RuntimeError, match="bind"):  # unbound, it cannot roll out
        load_policy(folder, env_id=GUSTY)(np.zeros((1, 14), np.float32))


def test_the_predictor_takes_back_a_constant_correction_flown_on_top():
    """With the extra correction in its rollouts (what an agent's residual is, agent_in_rollouts),
    the fixed point is the plan that lands *with* the extra: a constant extra of half an L still
    lands on the target in the exact model (the paper's wind), the offset having moved by minus that extra; left out
    of the rollouts, the same extra lands off the target."""
    n, seed, extra = 20, 63600, np.array([0.4, -0.3])

    class WithExtra(OraclePredictorCorrector):
        def __init__(self, inside, **kw):
            super().__init__(**kw)
            self.inside = inside

        def __call__(self, obs):
            act = self.act(self.update(obs), np.tile(extra, (self._task.n, 1)))
            if not self.inside:
                self.hold(None)  # the next rollout without the extra
            return act

    plain, inside, outside = OraclePredictorCorrector(wind="true"), WithExtra(True, wind="true"), WithExtra(False, wind="true")
    ev0, ev1, ev2 = (evaluate(c, n, seed, env_id=PAPER) for c in (plain, inside, outside))
    assert np.median(ev0.miss) < 1e-3 and np.median(ev1.miss) < 1e-3
    assert np.median(ev2.miss) > 0.2
    np.testing.assert_allclose(np.median(inside.offset - plain.offset, axis=0), -extra, atol=0.05)


def test_the_agent_fades_over_the_last_heights_and_the_predictor_holds_what_was_flown():
    from agents.wrappers import predictor_share

    envs, obs = _vec(3, 63700)
    npc = OraclePredictorCorrector().bind(envs)
    guided = np.zeros((3, 14))
    guided[:, 11] = [30.0, 10.0, 0.0]  # heights
    spec = check_predictor({"agent_fade": 20.0})
    a = predictor_share(npc, spec, guided, np.array([[0.8, -2.0]] * 3), 0.5)
    np.testing.assert_allclose(a, [[0.8, -1.0], [0.4, -0.5], [0.0, 0.0]])  # clipped, then times min(1, h / 20)
    # held unfaded, with the fade: the rollout fades it along its own heights
    np.testing.assert_allclose(npc._extra, 0.5 * np.array([[0.8, -1.0]] * 3))
    assert npc._fade == 20.0
    predictor_share(npc, {**spec, "agent_in_rollouts": False}, guided, a, 0.5)
    np.testing.assert_array_equal(npc._extra, 0.0)
    with pytest.raises(ValueError, match="agent_fade"):
        check_predictor({"agent_fade": -1.0})


def test_the_training_stack_flies_the_predictor_corrector_exactly():
    """Through make_vec_env (the SB3 adapter restarts ended rows by a partial reset, which shows the
    rows that go on their observation again): a zero action still flies the predictor-corrector,
    every row corrected once per control step."""
    n, seed = 24, 63800
    venv = make_vec_env(n, seed, env_id=GUSTY, training=False, residual_scale=1.0, residual_mode="aim",
                        wind_features=True, predictor=SPEC)
    venv.reset()
    miss, starts = np.full(n, np.nan), n
    for _ in range(400):
        _, _, dones, infos = venv.step(np.zeros((n, 2), np.float32))
        starts += int(dones.sum())  # each restarts at once, seen in the same step
        for i in np.flatnonzero(dones & np.isnan(miss)):
            miss[i] = infos[i]["miss_distance"]
        if not np.isnan(miss).any():
            break
    np.testing.assert_array_equal(miss, evaluate(OraclePredictorCorrector(), n, seed, env_id=GUSTY).miss)
    npc = venv.venv.venv.venv.predictor
    assert npc.decisions == npc.rollouts + starts  # one rollout per row and step but each episode's first


def test_a_second_reset_starts_the_episode_anew():
    env = ResidualGuidance(gym.make(GUSTY), 1.0, "aim", wind_features=True, predictor=SPEC)
    env.reset(seed=1)
    obs, _ = env.reset(seed=2)
    fresh, _ = ResidualGuidance(gym.make(GUSTY), 1.0, "aim", wind_features=True, predictor=SPEC).reset(seed=2)
    np.testing.assert_array_equal(obs, fresh)
    np.testing.assert_array_equal(obs[17:], 0.0)


def test_a_faded_correction_is_taken_back_along_the_rollouts_fade():
    """The exact model (the paper's wind): a constant correction of half an L, faded over the last
    40 L, still lands on the target: the rollouts fade it as the flight does."""
    n, seed, extra = 20, 63900, np.array([0.4, -0.3])

    class Faded(OraclePredictorCorrector):
        def __call__(self, obs):
            return self.act(self.update(obs), np.tile(extra, (self._task.n, 1)), fade=40.0)

    ev = evaluate(Faded(wind="true"), n, seed, env_id=PAPER)
    assert np.median(ev.miss) < 1e-3 and np.quantile(ev.miss, 0.9) < 0.01


def test_a_predictor_policy_rebinds_to_another_config(tmp_path):
    from agents.planner import OraclePlanner as Planner

    folder = _zero_residual(tmp_path / "p")
    policy = load_policy(folder, env_id=GUSTY)
    evaluate(policy, 2, 64000, env_id=GUSTY)
    narrow = {"wind_omega_range": [0.05, 0.3]}
    assert evaluate(policy, 2, 64000, narrow, env_id=GUSTY).miss.shape == (2,)  # bound anew, to that config
    planner = Planner(candidates=2, iterations=1, first_iterations=1)
    for cfg in (None, narrow):  # so is a planner given no config
        assert evaluate(planner, 2, 64000, cfg, env_id=GUSTY).miss.shape == (2,)
    with pytest.raises(ValueError, match="max_offset must be at most"):
        check_predictor({"max_offset": 100.0})
    with pytest.raises(ValueError, match="unknown guidance gain"):
        OraclePredictorCorrector(k_trun=1.0)
