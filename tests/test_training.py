"""Training smoke tests: the SB3 stack on the batched physics, saving and loading a policy."""

import numpy as np
import pytest

from agents.evaluation import evaluate
from agents.training import load_policy, save_policy, train


@pytest.mark.parametrize("algo,steps,hp", [
    ("ppo", 2048, {"n_steps": 64, "batch_size": 256, "n_epochs": 2}),
    ("sac", 400, {"learning_starts": 100, "batch_size": 64, "buffer_size": 5000}),
])
def test_train_save_load_evaluate(tmp_path, algo, steps, hp):
    model, vecnorm = train(algo, steps, n_envs=16, seed=0, hyperparams=hp, out_dir=tmp_path, eval_freq=1024,
                           eval_episodes=8)
    assert model.num_timesteps >= steps
    save_policy(model, vecnorm, tmp_path / "policy")
    policy = load_policy(tmp_path / "policy")
    a = policy(np.zeros((5, 14), np.float32))
    assert a.shape == (5, 2) and np.all(np.isfinite(a)) and np.all(np.abs(a) <= 1)
    ev = evaluate(policy, episodes=4, seed=123).summary()
    assert ev["episodes"] == 4 and 0.0 <= ev["failure_rate"] <= 1.0


def test_missing_or_unfit_policy_is_a_clear_error(tmp_path):
    with pytest.raises(FileNotFoundError, match="model.zip"):
        load_policy(tmp_path)
    with pytest.raises(ValueError, match="algo must be one of"):
        train("dqn", 10)


def test_policy_for_another_observation_space_is_refused(tmp_path):
    model, vecnorm = train("ppo", 256, n_envs=4, seed=1, config={"rate_limit": 3.0},
                           hyperparams={"n_steps": 64, "batch_size": 64, "n_epochs": 1})
    save_policy(model, vecnorm, tmp_path)
    with pytest.raises(ValueError, match="trained for observations"):
        load_policy(tmp_path)  # the default env's bounds (rate_limit 5) differ
    assert load_policy(tmp_path, config={"rate_limit": 3.0})(np.zeros((1, 14), np.float32)).shape == (1, 2)


def test_residual_policy_corrects_the_guidance(tmp_path):
    from agents.heuristic import GuidanceController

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
