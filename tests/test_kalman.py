"""agents.kalman.EKFPredictorCorrector: one extended Kalman filter over the state, the wind and the
model's parameters, judged against the simulator's truth (info_truth), which it never reads."""

import gymnasium as gym
import numpy as np
import pytest

import parachute_env  # noqa: F401
from agents.estimation import EstimatingPredictorCorrector
from agents.evaluation import evaluate, is_privileged
from agents.kalman import IDENTIFIED, EKFPredictorCorrector
from parachute_env.params import FIELDS
from parachute_glide.commands.stress_test import bind_nominal, condition_override

NOMINAL = gym.make("ParachuteGlide-v0").unwrapped.config
P = NOMINAL["params"]
#: Every episode flies a parachute whose trim is 10 % low and whose C_T0 is 20 % low; the
#: controller is told the nominal parachute.
MISMATCH = {"alpha0": (0.9 * P.alpha0,) * 2, "CT0": (0.8 * P.CT0,) * 2}


def test_it_identifies_a_trim_it_was_not_told():
    """Built from the nominal task (alpha0 25 deg), flying parachutes whose alpha0 is 22.5 deg (and
    C_T0 20 % low), noise-free: after 40 control steps its identified alpha0 is within 1e-3 rad of
    the truth the env flies (info_truth), which it started 0.044 rad from."""
    env = gym.make_vec("ParachuteGlide-v0", num_envs=4, vectorization_mode="vector_entry_point",
                       config={"params_ranges": MISMATCH, "info_truth": True})
    controller = EKFPredictorCorrector(NOMINAL)
    assert not is_privileged(controller) and controller.identify == IDENTIFIED
    obs, info = env.reset(seed=71100)
    controller.on_reset(info)
    for _ in range(40):
        obs, _, terminated, truncated, info = env.step(controller(obs))
        assert not (terminated | truncated).any()
    controller(obs)
    true_alpha0 = info["true_params"][:, FIELDS.index("alpha0")]
    assert np.abs(controller.identified["alpha0"] - true_alpha0).max() < 1e-3


def test_under_noise_its_estimate_is_closer_to_the_truth_than_the_measurements():
    """With the stress matrix's 1 % sensor noise (undeclared: the filter assumes its floors), over
    control steps 20-59 of 8 parachutes its estimated attitude, air velocity, position and height
    lie closer to the true observation than the measurements do: RMS error at most half the
    measurements' in every column (a filter that passed the measurements through would score 1)."""
    noise = condition_override("noise_1pct", NOMINAL)["sensor_noise"]
    env = gym.make_vec("ParachuteGlide-v0", num_envs=8, vectorization_mode="vector_entry_point",
                       config={"params_ranges": MISMATCH, "info_truth": True, "sensor_noise": noise})
    controller = EKFPredictorCorrector(NOMINAL)
    obs, info = env.reset(seed=71100)
    controller.on_reset(info)
    cols = [0, 1, 4, 5, 6, 9, 10, 11]  # theta, phi, u, v, w, dx, dy, height
    est_err, meas_err = [], []
    for t in range(60):
        action = controller(obs)
        if t >= 20:
            est_err.append(controller._est[:, cols] - info["true_obs"][:, cols])
            meas_err.append(obs[:, cols] - info["true_obs"][:, cols])
        obs, _, terminated, truncated, info = env.step(action)
        assert not (terminated | truncated).any()
    rms = lambda e: np.sqrt(np.mean(np.concatenate(e) ** 2, axis=0))  # noqa: E731
    assert np.all(rms(est_err) < 0.5 * rms(meas_err)), rms(est_err) / rms(meas_err)


def test_it_lands_a_mismatched_parachute_where_the_field_controller_misses():
    """Alpha0 10 % and C_T0 20 % off, noise-free, 8 episodes: the filter identifies what the
    rollouts need and lands within 0.05 L at the median; the field controller, whose trim estimate
    is a running mean and which identifies no C_T0, misses by more than 0.2 L on the same episodes."""
    s = evaluate(bind_nominal(EKFPredictorCorrector(NOMINAL), NOMINAL), 8, seed=71200,
                 config={"params_ranges": MISMATCH}).to_dict()
    assert s["median_miss"] < 0.05 and s["failure_rate"] == 0.0
    assert s["compute_per_decision_ms"] > 0.0
    field = evaluate(bind_nominal(EstimatingPredictorCorrector(NOMINAL), NOMINAL), 8, seed=71200,
                     config={"params_ranges": MISMATCH}).to_dict()
    assert field["median_miss"] > 0.2


@pytest.mark.parametrize("kwargs, message", [
    ({"identify": ("alpha0", "nonsense")}, r"identify: \['nonsense'\] are not GlideParams fields"),
    ({"identify": ("alpha0", "alpha0")}, "identify names a field twice"),
    ({"q_b": -1.0}, "q_b"),
    ({"eps": 0.0}, "eps"),
    ({"gust_noise": "yes"}, "gust_noise must be a bool"),
    ({"blend": 0.5}, r"\['blend'\]: settings of the field controller's separate estimators"),
])
def test_bad_settings_are_named(kwargs, message):
    with pytest.raises(ValueError, match=message):
        EKFPredictorCorrector(NOMINAL, **kwargs)


def test_a_zero_residual_on_it_flies_it_in_the_vector_wrapper(zero_action_misses):
    """A residual wrapper whose predictor spec names the joint filter (``ekf``) flies, under zero
    agent actions, the very landings of EKFPredictorCorrector with the same settings on the same
    Field episodes; the spec names a bad ``ekf`` value and one without ``estimating``."""
    from agents.wrappers import ResidualGuidanceVector, check_predictor

    n, seed, field = 4, 71500, "ParachuteGlideField-v0"
    spec = {"gain": 0.5, "every": 5, "max_offset": 50.0, "deployable": True, "estimating": True, "ekf": True}
    venv = ResidualGuidanceVector(gym.make_vec(field, num_envs=n, vectorization_mode="vector_entry_point"), 5.0,
                                  "aim", predictor=spec, frame="forecast", wind_estimate=True)
    assert type(venv.predictor) is EKFPredictorCorrector and venv.predictor.every == 5
    cfg = gym.make(field).unwrapped.config
    ev = evaluate(EKFPredictorCorrector(cfg, every=5), n, seed, env_id=field)
    np.testing.assert_array_equal(zero_action_misses(venv, seed), ev.miss)
    assert check_predictor(spec)["ekf"] is True and "ekf" not in check_predictor({**spec, "ekf": False})
    with pytest.raises(ValueError, match="ekf must be true or false"):
        check_predictor({**spec, "ekf": "yes"})
    with pytest.raises(ValueError, match="give estimating true"):
        check_predictor({**spec, "estimating": False})


def test_a_diverged_filter_restarts_and_is_counted(monkeypatch):
    """On the Gusty task (each episode's wind drawn from declared laws, never told) a filter can
    lose the parachute: without the box some identified parameter leaves it (DIVERGED times its
    nominal magnitude), and only the parameters held where the model is defined restart it; with
    it, after every decision every estimate is finite and inside the box, and each restart is
    counted."""
    import agents.kalman as kalman

    gusty = "ParachuteGlideGusty-v0"
    cfg = gym.make(gusty).unwrapped.config
    nominal = np.array([getattr(cfg["params"], f) for f in IDENTIFIED])

    def fly(check):
        env = gym.make_vec(gusty, num_envs=16, vectorization_mode="vector_entry_point")
        controller = EKFPredictorCorrector(cfg)
        obs, info = env.reset(seed=71616)
        controller.on_reset(info)
        done, worst = np.zeros(16, bool), 0.0
        for _ in range(400):
            actions = controller(obs)
            value = np.column_stack([controller.identified[f] for f in IDENTIFIED])[~done]
            if check:
                assert np.isfinite(controller._z[~done]).all()
            worst = max(worst, float(np.nanmax(np.abs(value - nominal) / np.abs(nominal))))
            obs, _, terminated, truncated, _ = env.step(actions)
            done |= terminated | truncated
            if done.all():
                break
        return controller.filter_restarts, worst

    box = kalman.DIVERGED
    restarts, worst = fly(True)
    assert restarts > 0 and worst <= box
    monkeypatch.setattr(kalman, "DIVERGED", np.inf)  # the box off: only a held parameter restarts
    held, worst = fly(False)
    assert worst > box and 0 < held < restarts


def test_winds_drawn_and_not_told_walk_the_departure_at_their_declared_rate():
    """The wind's departure walks at Q_B per time unit where the nominal task declares nothing
    (the paper's task), and on the Gusty task, whose episodes draw A sin(omega z1 + phase) with
    A up to 0.3 and omega up to 0.6 against a nominal 0.1 sin(0.1 z1), also at (0.3^2 + 0.1^2) x 0.6."""
    from agents.kalman import Q_B

    dt = NOMINAL["control_dt"]
    assert EKFPredictorCorrector(NOMINAL)._q[11, 11] == pytest.approx(Q_B * dt, rel=1e-12)
    gusty = gym.make("ParachuteGlideGusty-v0").unwrapped.config
    q = EKFPredictorCorrector(gusty)._q
    assert q[11, 11] == q[12, 12] == pytest.approx((Q_B + (0.3 ** 2 + 0.1 ** 2) * 0.6) * dt, rel=1e-12)


def test_a_parameter_whose_nominal_value_is_zero_is_judged_on_its_prior():
    """Told C_Talpha = 0 and that it lies in [-0.2, 0.2], flying the paper's parachute (-0.1)
    noise-free: its estimate moves toward -0.1 and the filter never counts it as diverged (on the
    scale of its nominal value, 0, every move would be)."""
    from parachute_env.params import GlideParams

    cfg = {"params": GlideParams(CTalpha=0.0), "params_ranges": {"CTalpha": (-0.2, 0.2)}}
    env = gym.make_vec("ParachuteGlide-v0", num_envs=2, vectorization_mode="vector_entry_point",
                       config={"params_ranges": {"CTalpha": (-0.1, -0.1)}})
    controller = EKFPredictorCorrector(gym.make("ParachuteGlide-v0", config=cfg).unwrapped.config)
    obs, info = env.reset(seed=71700)
    controller.on_reset(info)
    for _ in range(60):
        obs, *_ = env.step(controller(obs))
    controller(obs)
    assert controller.filter_restarts == 0
    assert np.all(controller.identified["CTalpha"] < -0.01)
