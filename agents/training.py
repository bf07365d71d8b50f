"""Stable-Baselines3 training on the batched physics of ParachuteGlide-v0.

:func:`make_vec_env` stacks ``VecNormalize(VecMonitor(NativeVecEnvAdapter(native vector env)))``,
so every parallel parachute of a rollout is stepped in one compiled call. :func:`train` runs PPO or
SAC with periodic evaluation and checkpoints; :func:`save_policy` / :func:`load_policy` keep the
model and its observation-normalisation statistics together, and refuse a policy that does not fit
the env.
"""

from __future__ import annotations

import pathlib
from typing import Any, Callable

import gymnasium as gym
import numpy as np

import parachute_env  # noqa: F401  (registers ParachuteGlide-v0)

from .vec_adapter import NativeVecEnvAdapter

__all__ = ["make_vec_env", "train", "save_policy", "load_policy", "ALGOS", "DEFAULT_POLICY"]

ALGOS = ("ppo", "sac")
MODEL_FILE, NORM_FILE = "model.zip", "vecnormalize.pkl"
#: The policy scripts/evaluate_agent.py uses by default (its train_args.json says how it was trained).
DEFAULT_POLICY = pathlib.Path(__file__).resolve().parent / "policies" / "ppo"


def _residual_wrapper():
    from stable_baselines3.common.vec_env import VecEnvWrapper

    from .heuristic import GuidanceController

    class ResidualGuidance(VecEnvWrapper):
        """Actions = clip(guidance(obs) + scale * policy action, -1, 1): the agent learns a correction
        of the guidance baseline (a zero policy flies the baseline exactly)."""

        def __init__(self, venv, scale: float):
            super().__init__(venv)
            self.scale = float(scale)
            self.guidance = GuidanceController()
            self._obs = None

        def reset(self):
            self._obs = self.venv.reset()
            return self._obs

        def step_async(self, actions):
            base = self.guidance(self._obs)
            self.venv.step_async(np.clip(base + self.scale * np.asarray(actions), -1.0, 1.0))

        def step_wait(self):
            obs, rew, done, infos = self.venv.step_wait()
            self._obs = obs
            return obs, rew, done, infos

    return ResidualGuidance


def make_vec_env(n_envs: int, seed: int, config: dict | None = None, *, training: bool = True,
                 norm_reward: bool = True, residual_scale: float = 0.0):
    """The SB3 training stack over ``n_envs`` batched parachutes, seeded (sub-env i: seed + i).
    ``residual_scale`` > 0 makes the agent's action a correction added to the guidance baseline."""
    from stable_baselines3.common.vec_env import VecMonitor, VecNormalize

    if int(n_envs) != n_envs or n_envs < 1:
        raise ValueError(f"n_envs must be an integer >= 1, got {n_envs!r}")
    venv = gym.make_vec("ParachuteGlide-v0", num_envs=int(n_envs), vectorization_mode="vector_entry_point",
                        config=config)
    env = NativeVecEnvAdapter(venv)
    env.seed(int(seed))
    if residual_scale:
        env = _residual_wrapper()(env, residual_scale)
    return VecNormalize(VecMonitor(env), norm_obs=True, norm_reward=norm_reward and training, training=training,
                        gamma=0.99)


def train(algo: str = "ppo", total_timesteps: int = 200_000, *, n_envs: int = 64, seed: int = 0,
          config: dict | None = None, hyperparams: dict[str, Any] | None = None, out_dir=None,
          eval_freq: int = 0, eval_episodes: int = 64, checkpoint_freq: int = 0, tensorboard: str | None = None,
          progress_bar: bool = False, verbose: int = 0, residual_scale: float = 0.0):
    """Train a PPO or SAC policy; returns (model, training VecNormalize).

    ``eval_freq`` and ``checkpoint_freq`` count environment steps (0: off); evaluations use seeds
    from ``seed + 10**6`` on, apart from the training ones, and write to ``out_dir``.
    """
    from stable_baselines3 import PPO, SAC
    from stable_baselines3.common.callbacks import CheckpointCallback, EvalCallback

    if algo not in ALGOS:
        raise ValueError(f"algo must be one of {ALGOS}, got {algo!r}")
    if int(total_timesteps) != total_timesteps or total_timesteps < 1:
        raise ValueError(f"total_timesteps must be an integer >= 1, got {total_timesteps!r}")
    env = make_vec_env(n_envs, seed, config, residual_scale=residual_scale)
    cls = PPO if algo == "ppo" else SAC
    kwargs = dict(hyperparams or {})
    model = cls("MlpPolicy", env, seed=seed, device="cpu", tensorboard_log=tensorboard, verbose=verbose, **kwargs)
    callbacks = []
    out = pathlib.Path(out_dir) if out_dir is not None else None
    if eval_freq:
        eval_env = make_vec_env(min(int(eval_episodes), 256), seed + 10**6, config, training=False,
                                residual_scale=residual_scale)
        callbacks.append(EvalCallback(eval_env, n_eval_episodes=int(eval_episodes),
                                      eval_freq=max(1, int(eval_freq) // int(n_envs)),
                                      best_model_save_path=str(out) if out else None,
                                      log_path=str(out) if out else None, deterministic=True, verbose=verbose))
    if checkpoint_freq and out is not None:
        callbacks.append(CheckpointCallback(save_freq=max(1, int(checkpoint_freq) // int(n_envs)),
                                            save_path=str(out / "checkpoints"), name_prefix=algo,
                                            save_vecnormalize=True))
    model.learn(int(total_timesteps), callback=callbacks or None, progress_bar=progress_bar)
    return model, env


def save_policy(model, vecnorm, path, residual_scale: float = 0.0) -> pathlib.Path:
    """Write ``model.zip``, ``vecnormalize.pkl`` (and ``residual.json`` for a residual policy)."""
    import json

    path = pathlib.Path(path)
    path.mkdir(parents=True, exist_ok=True)
    model.save(path / MODEL_FILE)
    vecnorm.save(str(path / NORM_FILE))
    if residual_scale:
        (path / "residual.json").write_text(json.dumps({"residual_scale": float(residual_scale)}))
    return path


def load_policy(path, config: dict | None = None) -> Callable[[np.ndarray], np.ndarray]:
    """A batched, deterministic policy ``obs (N, 14) -> actions (N, 2)`` from a folder written by
    :func:`save_policy`, normalising observations with the saved statistics.

    Raises FileNotFoundError naming the missing file, and ValueError when the policy's spaces do not
    fit ParachuteGlide-v0 with ``config``.
    """
    from stable_baselines3 import PPO, SAC
    from stable_baselines3.common.vec_env import VecNormalize

    path = pathlib.Path(path)
    for name in (MODEL_FILE, NORM_FILE):
        if not (path / name).is_file():
            raise FileNotFoundError(f"policy folder {path} has no {name}: train one with scripts/train_agent.py")
    model = None
    for cls in (PPO, SAC):
        try:
            model = cls.load(path / MODEL_FILE, device="cpu")
            break
        except (ValueError, KeyError, TypeError, AttributeError):
            continue
    if model is None:
        raise ValueError(f"{path / MODEL_FILE} is neither a PPO nor a SAC model")
    env = make_vec_env(1, 0, config, training=False)
    if model.observation_space != env.observation_space or model.action_space != env.action_space:
        raise ValueError(f"the policy in {path} was trained for observations {model.observation_space} and "
                         f"actions {model.action_space}; this env has {env.observation_space} and "
                         f"{env.action_space}")
    norm = VecNormalize.load(str(path / NORM_FILE), env.venv)
    norm.training = False
    norm.norm_reward = False

    scale = 0.0
    if (path / "residual.json").is_file():
        import json

        from .heuristic import GuidanceController

        scale = float(json.loads((path / "residual.json").read_text())["residual_scale"])
        guidance = GuidanceController()

    def policy(obs: np.ndarray) -> np.ndarray:
        obs = np.asarray(obs, dtype=np.float32)
        action, _ = model.predict(norm.normalize_obs(obs), deterministic=True)
        action = np.asarray(action, dtype=np.float32)
        if scale:
            action = np.clip(guidance(obs) + scale * action, -1.0, 1.0).astype(np.float32)
        return action

    return policy
