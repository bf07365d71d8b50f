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
from parachute_env._validate import finite_real, whole_number

from .vec_adapter import NativeVecEnvAdapter

__all__ = ["make_vec_env", "train", "save_policy", "load_policy", "ALGOS", "DEFAULT_POLICY"]

ALGOS = ("ppo", "sac")
MODEL_FILE, NORM_FILE = "model.zip", "vecnormalize.pkl"
#: The policy scripts/evaluate_agent.py uses by default (its train_args.json says how it was trained).
DEFAULT_POLICY = pathlib.Path(__file__).resolve().parent / "policies" / "ppo"


RESIDUAL_MODES = ("action", "aim")
REWARDS = ("env", "landing")


def _wrappers():
    from stable_baselines3.common.vec_env import VecEnvWrapper

    from .heuristic import GuidanceController

    class ResidualGuidance(VecEnvWrapper):
        """The agent corrects the guidance baseline (a zero policy flies the baseline exactly).

        mode "action": env action = clip(guidance(obs) + scale * a, -1, 1), a correction of the
        steering moments; mode "aim": env action = guidance(obs with the target moved by scale * a),
        a correction of the aim point in earth axes (a in [-1, 1]^2, scale in L).
        """

        def __init__(self, venv, scale: float, mode: str = "action", config: dict | None = None):
            super().__init__(venv)
            self.scale = float(scale)
            self.mode = mode
            self.guidance = GuidanceController(config)
            self._obs = None

        def reset(self):
            self._obs = self.venv.reset()
            return self._obs

        def step_async(self, actions):
            self.venv.step_async(residual_action(self.guidance, self._obs, actions, self.scale, self.mode))

        def step_wait(self):
            obs, rew, done, infos = self.venv.step_wait()
            self._obs = obs
            return obs, rew, done, infos

    class LandingReward(VecEnvWrapper):
        """Training reward = minus the miss distance in L (``scale`` L per unit) when an episode
        lands, minus ``failure_penalty`` more when it ends any other way, minus ``effort_cost``
        times |action|^2 on every step (the env's action, clipped as the env clips it, so the sum
        is ``effort_cost * control_effort / control_dt``): the quantity evaluated, without the env's
        progress term (in units of the 28 L reach, that term swamps the last few tenths of an L
        that decide the median).

        A time-limit end is a failure here, as in the evaluation: it is penalised and reported to
        SB3 as a true end (``TimeLimit.truncated`` False), so no value is bootstrapped past it.
        """

        def __init__(self, venv, scale: float = 1.0, effort_cost: float = 0.0, failure_penalty: float = 10.0):
            super().__init__(venv)
            self.scale = float(scale)
            self.effort_cost = float(effort_cost)
            self.failure_penalty = float(failure_penalty)
            self._actions = None

        def reset(self):
            return self.venv.reset()

        def step_async(self, actions):
            self._actions = np.clip(np.asarray(actions, dtype=np.float64), -1.0, 1.0)
            self.venv.step_async(actions)

        def step_wait(self):
            obs, _, done, infos = self.venv.step_wait()
            rew = (-self.effort_cost * np.sum(self._actions ** 2, axis=1)).astype(np.float32)
            for i in np.flatnonzero(done):
                info = infos[i]
                r = -float(info["miss_distance"]) / self.scale
                if info.get("termination_reason") != "landed":
                    r -= self.failure_penalty
                info["TimeLimit.truncated"] = False
                rew[i] += r
            return obs, rew, done, infos

    return ResidualGuidance, LandingReward


def residual_action(guidance, obs: np.ndarray, actions: np.ndarray, scale: float, mode: str) -> np.ndarray:
    """The env action of a residual policy whose own output is ``actions`` (see ResidualGuidance)."""
    a = np.asarray(actions, dtype=np.float64)
    if mode == "action":
        return np.clip(guidance(obs) + scale * a, -1.0, 1.0).astype(np.float32)
    if mode == "aim":
        o = np.array(obs, dtype=np.float64, copy=True)
        # obs[9:11] = payload - target: moving the target by +s a moves these by -s a.
        o[..., 9:11] -= scale * np.clip(a, -1.0, 1.0)
        return guidance(o)
    raise ValueError(f"residual mode must be one of {RESIDUAL_MODES}, got {mode!r}")


def make_vec_env(n_envs: int, seed: int, config: dict | None = None, *, env_id: str = "ParachuteGlide-v0",
                 training: bool = True,
                 norm_reward: bool = True, residual_scale: float = 0.0, residual_mode: str = "action",
                 reward: str = "env", reward_scale: float = 1.0, reward_effort_cost: float = 0.0,
                 gamma: float = 0.99):
    """The SB3 training stack over ``n_envs`` batched parachutes, seeded (sub-env i: seed + i).
    ``residual_scale`` > 0 makes the agent's action a correction of the guidance baseline
    (``residual_mode`` "action": of its moments; "aim": of its aim point, in L); ``reward``
    "landing" trains on minus the miss distance at the end instead of the env's reward; ``gamma``
    is the discount of the returns whose spread VecNormalize divides the rewards by (the agent's)."""
    from stable_baselines3.common.vec_env import VecMonitor, VecNormalize

    whole_number("n_envs", n_envs, 1)
    if residual_mode not in RESIDUAL_MODES:
        raise ValueError(f"residual_mode must be one of {RESIDUAL_MODES}, got {residual_mode!r}")
    if reward not in REWARDS:
        raise ValueError(f"reward must be one of {REWARDS}, got {reward!r}")
    finite_real("residual_scale", residual_scale, nonneg=True)
    finite_real("reward_scale", reward_scale, positive=True)
    finite_real("reward_effort_cost", reward_effort_cost, nonneg=True)
    check_env_id(env_id)
    venv = gym.make_vec(env_id, num_envs=int(n_envs), vectorization_mode="vector_entry_point", config=config)
    env = NativeVecEnvAdapter(venv)
    env.seed(int(seed))
    residual, landing = _wrappers()
    if reward == "landing":
        env = landing(env, reward_scale, reward_effort_cost)
    if residual_scale:
        env = residual(env, residual_scale, residual_mode, venv.unwrapped.config)
    return VecNormalize(VecMonitor(env), norm_obs=True, norm_reward=norm_reward and training, training=training,
                        gamma=float(gamma))


def train(algo: str = "ppo", total_timesteps: int = 200_000, *, n_envs: int = 64, seed: int = 0,
          env_id: str = "ParachuteGlide-v0", config: dict | None = None, hyperparams: dict[str, Any] | None = None, out_dir=None,
          eval_freq: int = 0, eval_episodes: int = 64, checkpoint_freq: int = 0, tensorboard: str | None = None,
          progress_bar: bool = False, verbose: int = 0, residual_scale: float = 0.0, residual_mode: str = "action",
          reward: str = "env", reward_scale: float = 1.0, reward_effort_cost: float = 0.0):
    """Train a PPO or SAC policy; returns (model, training VecNormalize).

    ``eval_freq`` and ``checkpoint_freq`` count environment steps (0: off); evaluations use seeds
    from ``seed + 10**6`` on, apart from the training ones, and write to ``out_dir``.
    """
    from stable_baselines3 import PPO, SAC
    from stable_baselines3.common.callbacks import CheckpointCallback, EvalCallback

    if algo not in ALGOS:
        raise ValueError(f"algo must be one of {ALGOS}, got {algo!r}")
    whole_number("total_timesteps", total_timesteps, 1)
    stack = dict(env_id=env_id, residual_scale=residual_scale, residual_mode=residual_mode, reward=reward, reward_scale=reward_scale,
                 reward_effort_cost=reward_effort_cost, gamma=(hyperparams or {}).get("gamma", 0.99))
    env = make_vec_env(n_envs, seed, config, **stack)
    cls = PPO if algo == "ppo" else SAC
    kwargs = dict(hyperparams or {})
    model = cls("MlpPolicy", env, seed=seed, device="cpu", tensorboard_log=tensorboard, verbose=verbose, **kwargs)
    callbacks = []
    out = pathlib.Path(out_dir) if out_dir is not None else None
    if eval_freq:
        eval_env = make_vec_env(min(int(eval_episodes), 256), seed + 10**6, config, training=False, **stack)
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


def check_env_id(env_id: str) -> str:
    """``env_id`` if it is one of parachute_env.ENV_IDS, else a ValueError naming it."""
    if env_id not in parachute_env.ENV_IDS:
        raise ValueError(f"unknown env id {env_id!r}; registered: {list(parachute_env.ENV_IDS)}")
    return env_id


def save_policy(model, vecnorm, path, residual_scale: float = 0.0, residual_mode: str = "action") -> pathlib.Path:
    """Write ``model.zip``, ``vecnormalize.pkl`` (and ``residual.json`` for a residual policy)."""
    import json

    path = pathlib.Path(path)
    path.mkdir(parents=True, exist_ok=True)
    model.save(path / MODEL_FILE)
    vecnorm.save(str(path / NORM_FILE))
    if residual_scale:
        (path / "residual.json").write_text(json.dumps({"residual_scale": float(residual_scale),
                                                        "residual_mode": residual_mode}))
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

    scale, mode = 0.0, "action"
    if (path / "residual.json").is_file():
        import json

        from .heuristic import GuidanceController

        spec = json.loads((path / "residual.json").read_text())
        scale, mode = float(spec["residual_scale"]), spec.get("residual_mode", "action")
        if mode not in RESIDUAL_MODES:
            raise ValueError(f"{path / 'residual.json'}: residual_mode must be one of {RESIDUAL_MODES}, got {mode!r}")
        guidance = GuidanceController(config)

    def policy(obs: np.ndarray) -> np.ndarray:
        obs = np.asarray(obs, dtype=np.float32)
        action, _ = model.predict(norm.normalize_obs(obs), deterministic=True)
        action = np.asarray(action, dtype=np.float32)
        if scale:
            action = residual_action(guidance, obs, action, scale, mode)
        return action

    return policy
