"""The information boundary: a deployable controller reads the observation, its nominal model and
its own memory, never the simulator's state (agents.predictor.PredictorCorrector, the guidance
family, a shipped policy without a predictor); an oracle reads the truth and says so."""

import dataclasses
import math
import warnings

import gymnasium as gym
import numpy as np
import pytest

import parachute_env  # noqa: F401
from agents.evaluation import calibrated_controller, evaluate, is_privileged
from agents.guidance import WindIdentifiedGuidance
from agents.policy_folder import SHIPPED_POLICIES
from agents.estimation import EstimatingPredictorCorrector
from agents.kalman import EKFPredictorCorrector
from agents.predictor import NEW_EPISODE_RISE, OraclePredictorCorrector, PredictorCorrector
from parachute_env.guidance import TURN_AROUND_GAINS, GuidanceController
from parachute_env.wind import kernel_spec

PAPER, GUSTY, FIELD = "ParachuteGlide-v0", "ParachuteGlideGusty-v0", "ParachuteGlideField-v0"
#: Hidden parameters and noisy sensors: the truth differs from what the observation and the nominal model say.
UNCERTAIN = {"params_ranges": {"CNalpha": (0.45, 0.65), "CT0": (0.6, 0.8)},
             "sensor_noise": {"attitude": 0.002, "air_velocity": 0.002, "rates": 0.002, "position": 0.01,
                              "height": 0.01, "wind": 0.002}}


class Withheld:
    """A vector env with its internal task state withheld: only ``reset``, ``step``, the spaces,
    the public ``config``, ``metadata`` and ``num_envs``; anything else raises AttributeError, and
    ``unwrapped`` is the proxy itself (so ``env.unwrapped._task`` fails too)."""

    PUBLIC = ("reset", "step", "observation_space", "action_space", "single_observation_space",
              "single_action_space", "metadata", "num_envs")

    def __init__(self, env):
        self.__dict__["_inner"] = env

    def __getattr__(self, name):
        if name in self.PUBLIC:
            return getattr(self.__dict__["_inner"], name)
        if name == "config":
            return self.__dict__["_inner"].unwrapped.config
        raise AttributeError(f"withheld: {name}")

    @property
    def unwrapped(self):
        return self


def _vec(env_id, n, config=None):
    return gym.make_vec(env_id, num_envs=n, vectorization_mode="vector_entry_point", config=config)


def _fly(controller, env, seed, steps):
    """Every step's actions of ``controller`` flying ``env`` (bound, handed the reset info, as
    agents.evaluation.evaluate does), with the vector env's autoresets."""
    if hasattr(controller, "bind"):
        controller.bind(env)
    obs, info = env.reset(seed=seed)
    if hasattr(controller, "on_reset"):
        controller.on_reset(info)
    actions = []
    for _ in range(steps):
        a = np.asarray(controller(obs), dtype=np.float32)
        actions.append(a)
        obs, *_ = env.step(a)
    return np.array(actions)


def _shipped_v0(config):
    import agents

    # Trained on the paper's task without hidden parameters or noise: flown on them all the same.
    return agents.load_policy(SHIPPED_POLICIES[PAPER], config=UNCERTAIN, allow_config_mismatch=True)


def _calibrated(config):
    # Calibrated on 8 episodes of seeds 0-7 (the calibration seeds), a deployable GuidanceController.
    return calibrated_controller(8, seed=0, config=config)


#: (name, env id, factory of a fresh deployable controller from the env's config)
DEPLOYABLE = [
    ("guidance", PAPER, lambda cfg: GuidanceController(cfg)),
    ("guidance_turn_around", PAPER, lambda cfg: GuidanceController(cfg, **TURN_AROUND_GAINS)),
    ("guidance_calibrated", PAPER, _calibrated),
    ("guidance_identified", GUSTY, lambda cfg: WindIdentifiedGuidance(cfg)),
    ("predictor_corrector", GUSTY, lambda cfg: PredictorCorrector(cfg, every=2)),
    ("predictor_corrector, forecast wind", PAPER, lambda cfg: PredictorCorrector(cfg, wind="forecast", every=3)),
    ("predictor_corrector, config from bind", GUSTY, lambda cfg: PredictorCorrector(every=4)),
    ("shipped policy", PAPER, _shipped_v0),
    ("guidance, field", FIELD, lambda cfg: GuidanceController(cfg)),
    ("predictor_corrector, field", FIELD, lambda cfg: PredictorCorrector(cfg, every=3)),
    ("predictor_estimating, field", FIELD, lambda cfg: EstimatingPredictorCorrector(cfg, every=3)),
    ("predictor_estimating, paper", PAPER, lambda cfg: EstimatingPredictorCorrector(cfg, every=4)),
    ("predictor_ekf, field", FIELD, lambda cfg: EKFPredictorCorrector(cfg, every=3)),
    ("predictor_ekf, paper", PAPER, lambda cfg: EKFPredictorCorrector(cfg, every=4)),
]


@pytest.mark.parametrize("name, env_id, make", DEPLOYABLE, ids=[d[0] for d in DEPLOYABLE])
def test_a_deployable_controller_flies_the_same_without_the_simulators_state(name, env_id, make):
    """Against an env whose task state is withheld and against the plain env, seeded alike (hidden
    parameters and sensor noise on, autoresets included: 150 steps outlast the first episodes),
    every action is the same bit for bit; the controller says it is no oracle."""
    n, seed, steps = 3, 71000, 150
    config = None if env_id == FIELD else UNCERTAIN  # (the Field preset has its own uncertain world)
    cfg = _vec(env_id, 1, config).unwrapped.config
    plain = _fly(make(cfg), _vec(env_id, n, config), seed, steps)
    withheld = _fly(make(cfg), Withheld(_vec(env_id, n, config)), seed, steps)
    np.testing.assert_array_equal(withheld, plain)
    assert np.abs(plain).max() > 0.05  # it steers
    assert not is_privileged(make(cfg))


def test_an_oracle_cannot_fly_the_withheld_env_and_says_so():
    """The proxy really withholds: the oracles bind to the task, which it does not show."""
    from agents.planner import OraclePlanner as Planner

    env = Withheld(_vec(PAPER, 2))
    for oracle in (OraclePredictorCorrector(), Planner(candidates=2, iterations=1, first_iterations=1)):
        assert is_privileged(oracle)
        with pytest.raises(TypeError, match="binds to a ParachuteGlide env"):
            oracle.bind(env)


def test_in_the_exact_model_the_deployable_rollout_is_the_oracles_up_to_the_observations_rounding():
    """On the paper's task (the nominal model and the forecast are the truth), the deployable
    predictor-corrector flying the forecast predicts at every step, autoresets included, the landing
    the oracle predicts from the true float64 state and clock, to the float32 rounding of the
    observation; its own clock is the env's."""
    n, seed = 3, 71100
    env_d, env_o = _vec(PAPER, n), _vec(PAPER, n)
    dep = PredictorCorrector(env_d.unwrapped.config, wind="forecast").bind(env_d)
    orc = OraclePredictorCorrector(wind="true").bind(env_o)
    obs_d, _ = env_d.reset(seed=seed)
    obs_o, _ = env_o.reset(seed=seed)
    worst, restarts, ended = 0.0, 0, np.zeros(n, dtype=bool)
    for _ in range(150):
        a_d, a_o = dep(obs_d), orc(obs_o)
        flying = ~ended  # (a landing's clock stops at the touchdown, within the step)
        np.testing.assert_allclose(dep._steps[flying] * 0.5, env_d.unwrapped._task.T[flying], atol=1e-9)
        worst = max(worst, float(np.abs(dep.error - orc.error).max()))
        obs_d, _, term, trunc, _ = env_d.step(a_d)
        obs_o, *_ = env_o.step(a_o)
        ended = term | trunc
        restarts += int(ended.sum())
    assert env_d.unwrapped.config["control_dt"] == 0.5
    assert restarts >= 1  # some parachute landed and started again within the 150 steps
    assert worst < 2e-4  # (3.5e-5 when recorded)
    assert dep.compute_per_decision()["rollouts"] == pytest.approx(1.0, abs=0.05)


def test_the_nominal_model_is_what_it_flies():
    """Its rollouts fly the nominal model it is given: the same observations with C_Nalpha 0.45
    in its GlideParams (the env flies 0.552) predict other landings and give other actions."""
    n, seed = 4, 71200
    cfg = _vec(PAPER, 1).unwrapped.config
    shifted = dataclasses.replace(cfg["params"], CNalpha=0.45)
    a = _fly(PredictorCorrector(cfg, wind="forecast"), _vec(PAPER, n), seed, 30)
    b = _fly(PredictorCorrector(cfg, params=shifted, wind="forecast"), _vec(PAPER, n), seed, 30)
    assert np.abs(a - b).max() > 1e-3
    envs = _vec(PAPER, n)
    obs, _ = envs.reset(seed=seed)
    errors = []
    for params in (None, shifted):
        npc = PredictorCorrector(cfg, params=params, wind="forecast")
        npc.update(obs)
        errors.append(npc.predict(np.zeros((n, 2)))[0])
    assert np.abs(errors[0] - errors[1]).max() > 0.01


def test_the_true_parameters_do_not_reach_its_prediction():
    """Bound to an env whose parachutes fly C_Nalpha 0.45 (params_ranges fixed there) while its
    nominal config says 0.552, the deployable controller predicts for the same observation exactly
    what it predicts bound to the nominal env; the oracle's prediction moves with the truth."""
    n, seed = 4, 71300
    nominal, hidden = _vec(PAPER, n), _vec(PAPER, n, {"params_ranges": {"CNalpha": (0.45, 0.45)}})
    obs, _ = nominal.reset(seed=seed)
    hidden.reset(seed=seed)
    preds = []
    for env in (nominal, hidden):
        for wind in ("forecast", "identified"):
            npc = PredictorCorrector(wind=wind).bind(env)
            npc.update(obs)
            preds.append(npc.predict(np.zeros((n, 2)))[0])
    np.testing.assert_array_equal(preds[0], preds[2])
    np.testing.assert_array_equal(preds[1], preds[3])
    oracles = [OraclePredictorCorrector(wind="true").bind(env) for env in (nominal, hidden)]
    for o in oracles:
        o.update(obs)
    truth = [o.predict(np.zeros((n, 2)))[0] for o in oracles]
    assert np.abs(truth[0] - truth[1]).max() > 0.01


def test_its_prediction_moves_with_the_observed_position_unlike_the_oracles():
    """A rollout starts where the observation says: 5 L more along x1 in the observation and 5 L
    more in the aim offset is the same flight translated (the wind depends on height alone), so the
    predicted landing error moves by exactly (5, 0); with the aim kept, it moves too. The oracle,
    which reads the true state, predicts the same to the last bit whatever the observation says."""
    n, seed = 4, 71400
    envs = _vec(PAPER, n)
    obs, _ = envs.reset(seed=seed)
    moved = obs.copy()
    moved[:, 9] += 5.0
    shift = np.tile([5.0, 0.0], (n, 1))

    def prediction(o, offsets, cls=PredictorCorrector, **kw):
        npc = cls(wind=kw.pop("wind", "forecast"), **kw).bind(envs)
        npc.update(o)
        return npc.predict(offsets)[0]

    base = prediction(obs, np.zeros((n, 2)))
    np.testing.assert_allclose(prediction(moved, shift), base + shift, atol=1e-6)
    assert np.abs(prediction(moved, np.zeros((n, 2))) - base).max() > 0.1
    np.testing.assert_array_equal(prediction(moved, np.zeros((n, 2)), OraclePredictorCorrector, wind="true"),
                                  prediction(obs, np.zeros((n, 2)), OraclePredictorCorrector, wind="true"))


def test_a_told_forecast_is_what_its_rollouts_fly():
    """on_reset(info) takes info["wind_forecast"] (the kernel row of the forecast): the config's own
    wind as a row predicts what the nominal forecast does; calm air, told for one parachute, moves
    that parachute's prediction alone. A row of the wrong length is refused by name."""
    n, seed = 3, 71500
    envs = _vec(PAPER, n)
    obs, info = envs.reset(seed=seed)
    code, wp = kernel_spec(envs.unwrapped.config["wind"])
    true_row = np.concatenate([[code], wp])
    calm_row = np.zeros(6)

    def prediction(forecast=None):
        npc = PredictorCorrector(wind="forecast").bind(envs)
        npc.on_reset(None if forecast is None else {"wind_forecast": forecast})
        npc.update(obs)
        return npc.predict(np.zeros((n, 2)))[0]

    nominal = prediction()
    np.testing.assert_array_equal(prediction(np.tile(true_row, (n, 1))), nominal)
    told = prediction(np.stack([true_row, calm_row, true_row]))
    np.testing.assert_array_equal(told[[0, 2]], nominal[[0, 2]])
    assert abs(told[1, 0] - nominal[1, 0]) > 1.0  # no wind to carry it along x1
    with pytest.raises(ValueError, match="wind_forecast"):
        PredictorCorrector().bind(envs).on_reset({"wind_forecast": np.zeros((n, 4))})


def test_a_climb_beyond_the_rise_is_a_new_episode_and_a_repeated_observation_no_step():
    """Without a reset signal the controller's clock restarts where the observed height jumps up by
    more than NEW_EPISODE_RISE, keeps its offset where it rises less, and does not move for an
    observation seen again (a partial reset's rows that go on)."""
    envs = _vec(PAPER, 2)
    obs, _ = envs.reset(seed=71600)
    npc = PredictorCorrector(wind="forecast").bind(envs)
    for _ in range(3):
        obs, *_ = envs.step(npc(obs))
    npc(obs)
    assert npc._steps.tolist() == [3, 3]
    npc(obs)  # seen again: no step
    assert npc._steps.tolist() == [3, 3]
    climbed = obs.copy()
    climbed[0, 11] += 2 * NEW_EPISODE_RISE
    climbed[1, 11] += 0.5 * NEW_EPISODE_RISE
    offset = npc.offset
    npc(climbed)
    assert npc._steps.tolist() == [0, 4]
    assert not np.array_equal(npc.offset[1], 0.0) and np.any(offset[1] != 0.0)


def test_height_noise_does_not_restart_a_flight():
    """A noisy barometer (0.9 L, the stress matrix's 3 %: successive readings rise by more than
    0.5 L at every few steps) is no new episode: without a reset signal the controllers' clocks
    count every step of the flight (a false restart would take the estimates afresh)."""
    cfg = {"sensor_noise": {"height": 0.9}}
    for make in (lambda c: PredictorCorrector(c, wind="forecast"), EstimatingPredictorCorrector):
        envs = _vec(PAPER, 4, cfg)
        npc = make(gym.make(PAPER).unwrapped.config)
        obs, _ = envs.reset(seed=71700)
        heights = [obs[:, 11].copy()]
        for k in range(40):
            obs, _, term, trunc, _ = envs.step(npc(obs))
            assert not (term | trunc).any()
            heights.append(obs[:, 11].copy())
        npc(obs)
        assert npc._steps.tolist() == [40] * 4
        assert (np.diff(heights, axis=0) > 0.5).any()  # the old threshold would have restarted them
    # The wind estimate a residual agent reads keeps its clock the same way.
    from agents.estimation import WindEstimate

    envs = _vec(PAPER, 4, cfg)
    est = WindEstimate(gym.make(PAPER).unwrapped.config, 4)
    obs, info = envs.reset(seed=71700)
    est.restart(info)
    for _ in range(40):
        est.observe(obs)
        obs, *_ = envs.step(np.zeros((4, 2)))
    est.observe(obs)
    assert est._steps.tolist() == [40] * 4


def test_the_old_spelling_of_the_oracle_warns_and_builds_it():
    for kw in ({"oracle": True}, {"wind": "true"}):
        with pytest.warns(DeprecationWarning, match="OraclePredictorCorrector"):
            npc = PredictorCorrector(**kw)
        assert isinstance(npc, OraclePredictorCorrector) and is_privileged(npc)
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        assert not is_privileged(PredictorCorrector())


@pytest.mark.parametrize("kw, match", [({"params": "CNalpha=0.45"}, "params must be a GlideParams"),
                                       ({"forecast": 3.0}, "wind must be None or a callable"),
                                       ({"wind": "true", "oracle": False, "gain": 0.5, "every": 1}, None)])
def test_bad_nominal_models_are_refused_by_name(kw, match):
    if match is None:  # wind="true" is the oracle's (deprecated spelling), not a deployable wind
        with pytest.warns(DeprecationWarning):
            assert isinstance(PredictorCorrector(**kw), OraclePredictorCorrector)
        return
    with pytest.raises(ValueError, match=match):
        PredictorCorrector(**kw)


def test_the_evaluator_flies_it_with_its_own_clock_and_labels_it_deployable():
    """Through agents.evaluation.evaluate on the paper's task: the deployable predictor-corrector in
    the exact nominal model lands the episodes far closer than the guidance it corrects."""
    n, seed = 6, 71700
    cfg = _vec(PAPER, 1).unwrapped.config
    ev = evaluate(PredictorCorrector(cfg, wind="forecast"), n, seed)
    plain = evaluate(GuidanceController(cfg), n, seed)
    assert ev.privileged is False and (ev.reason == "landed").all()
    assert np.median(ev.miss) < 0.02 < 0.2 < np.median(plain.miss)
    assert math.isfinite(ev.to_dict()["compute_per_decision_ms"])


def test_a_residual_on_the_deployable_predictor_is_deployable(tmp_path, zero_action_misses):
    """``predictor={"deployable": True}``: the residual wrappers and a saved policy correct the
    deployable predictor-corrector; a zero residual flies it exactly, the policy is no oracle and
    flies the withheld env as the plain one. Without the key the spec is the oracle's, as before."""
    from stable_baselines3 import PPO
    import torch

    import agents
    from agents.training import make_vec_env, save_policy
    from agents.wrappers import ResidualGuidanceVector, check_predictor

    spec = {"gain": 0.5, "every": 1, "deployable": True}
    assert check_predictor(spec)["deployable"] is True and "deployable" not in check_predictor({"gain": 0.5})
    with pytest.raises(ValueError, match="deployable must be true or false"):
        check_predictor({"deployable": "yes"})
    n, seed = 4, 71800
    cfg = _vec(GUSTY, 1).unwrapped.config
    ev = evaluate(PredictorCorrector(cfg), n, seed, env_id=GUSTY)
    venv = ResidualGuidanceVector(_vec(GUSTY, n), 1.0, "aim", wind_features=True, predictor=spec)
    assert isinstance(venv.predictor, PredictorCorrector)
    np.testing.assert_array_equal(zero_action_misses(venv, seed), ev.miss)

    env = make_vec_env(1, 0, env_id=GUSTY, training=False, residual_scale=1.0, residual_mode="aim",
                       wind_features=True, predictor=spec)
    model = PPO("MlpPolicy", env, seed=0, device="cpu", policy_kwargs={"net_arch": [8]})
    with torch.no_grad():
        model.policy.action_net.weight.zero_()
        model.policy.action_net.bias.zero_()
    folder = save_policy(model, env, tmp_path / "dep", 1.0, "aim", wind_features=True, predictor=spec,
                         train_args={"env_id": GUSTY, "env_config": None})
    policy = agents.load_policy(folder, env_id=GUSTY)
    assert not is_privileged(policy)
    np.testing.assert_array_equal(evaluate(policy, n, seed, env_id=GUSTY).miss, ev.miss)
    plain = _fly(agents.load_policy(folder, env_id=GUSTY), _vec(GUSTY, 2), seed, 30)
    withheld = _fly(agents.load_policy(folder, env_id=GUSTY), Withheld(_vec(GUSTY, 2)), seed, 30)
    np.testing.assert_array_equal(withheld, plain)


def test_through_the_training_stack_each_row_keeps_its_own_episodes():
    """Through make_vec_env (the SB3 adapter restarts an ended row by a partial reset, which shows
    the rows that go on their observation again): a zero residual on the deployable predictor still
    flies it exactly, each row's clock and corrections its own."""
    from agents.training import make_vec_env

    n, seed = 5, 71900
    venv = make_vec_env(n, seed, env_id=GUSTY, training=False, residual_scale=1.0, residual_mode="aim",
                        wind_features=True, predictor={"gain": 0.5, "every": 1, "deployable": True})
    venv.reset()
    miss = np.full(n, np.nan)
    for _ in range(400):
        _, _, dones, infos = venv.step(np.zeros((n, 2), np.float32))
        for i in np.flatnonzero(dones & np.isnan(miss)):
            miss[i] = infos[i]["miss_distance"]
        if not np.isnan(miss).any():
            break
    cfg = _vec(GUSTY, 1).unwrapped.config
    np.testing.assert_array_equal(miss, evaluate(PredictorCorrector(cfg), n, seed, env_id=GUSTY).miss)
