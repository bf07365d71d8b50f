"""agents.kalman.EKFPredictorCorrector: one extended Kalman filter over the state, the wind and the
model's parameters, judged against the simulator's truth (info_truth), which it never reads."""

import gymnasium as gym
import numpy as np
import pytest

import parachute_env  # noqa: F401
from agents.evaluation import evaluate, is_privileged
from agents.kalman import IDENTIFIED, EKFPredictorCorrector
from parachute_glide.commands.stress_test import bind_nominal

NOMINAL = gym.make("ParachuteGlide-v0").unwrapped.config
P = NOMINAL["params"]
#: Every episode flies a parachute whose trim is 10 % low and whose C_T0 is 20 % low; the
#: controller is told the nominal parachute.
MISMATCH = {"alpha0": (0.9 * P.alpha0,) * 2, "CT0": (0.8 * P.CT0,) * 2}


def test_it_identifies_a_trim_it_was_not_told_and_tracks_the_true_state():
    """Built from the nominal task (alpha0 25 deg), flying parachutes whose alpha0 is 22.5 deg (and
    C_T0 20 % low): after 40 control steps its identified alpha0 is within 1e-3 rad of the truth
    (it starts 0.044 rad off) and its estimated observation within 1e-3 of the true one."""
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
    alpha0 = controller.identified["alpha0"]
    np.testing.assert_allclose(info["true_params"][:, 4], 0.9 * P.alpha0)  # (the column of alpha0)
    assert np.abs(alpha0 - 0.9 * P.alpha0).max() < 1e-3
    assert abs(float(P.alpha0) - 0.9 * P.alpha0) > 0.04
    assert np.abs(controller._est[:, :12] - info["true_obs"][:, :12]).max() < 1e-3


def test_it_lands_a_mismatched_parachute_where_the_field_controller_misses():
    """Alpha0 10 % and C_T0 20 % off, noise-free: the filter identifies what the rollouts need and
    lands within 0.05 L at the median of 8 episodes (the field controller, whose trim estimate is a
    running mean and which identifies no C_T0, misses by 0.42 L on these episodes)."""
    s = evaluate(bind_nominal(EKFPredictorCorrector(NOMINAL), NOMINAL), 8, seed=71200,
                 config={"params_ranges": MISMATCH}).to_dict()
    assert s["median_miss"] < 0.05 and s["failure_rate"] == 0.0
    assert s["compute_per_decision_ms"] > 0.0


@pytest.mark.parametrize("kwargs, message", [
    ({"identify": ("alpha0", "nonsense")}, r"identify: \['nonsense'\] are not GlideParams fields"),
    ({"identify": ("alpha0", "alpha0")}, "identify names a field twice"),
    ({"q_b": -1.0}, "q_b"),
    ({"eps": 0.0}, "eps"),
    ({"gust_noise": "yes"}, "gust_noise must be a bool"),
])
def test_bad_settings_are_named(kwargs, message):
    with pytest.raises(ValueError, match=message):
        EKFPredictorCorrector(NOMINAL, **kwargs)
