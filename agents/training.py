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
from .wrappers import RESIDUAL_MODES, ResidualGuidanceVector, residual_action

__all__ = ["make_vec_env", "train", "save_policy", "load_policy", "policy_task", "config_mismatch", "landing_config",
           "ALGOS", "DEFAULT_POLICY", "SHIPPED_POLICIES", "REWARD_KEYS"]

ALGOS = ("ppo", "sac")
MODEL_FILE, NORM_FILE = "model.zip", "vecnormalize.pkl"
_POLICIES = pathlib.Path(__file__).resolve().parent / "policies"
#: The policy scripts/evaluate_agent.py uses by default (its train_args.json says how it was trained).
DEFAULT_POLICY = _POLICIES / "ppo"
#: The shipped policy of each task (one per preset), each folder's train_args.json its recipe.
SHIPPED_POLICIES = {
    "ParachuteGlide-v0": DEFAULT_POLICY,
    "ParachuteGlideCalm-v0": _POLICIES / "ppo-calm",
    "ParachuteGlideGusty-v0": _POLICIES / "ppo-gusty-reachable",
    "ParachuteGlideLargeTilt-v0": _POLICIES / "ppo-largetilt",
    "ParachuteGlideUnstable-v0": _POLICIES / "ppo-unstable",
}


REWARDS = ("env", "landing")
#: Config keys that shape only the reward: a policy may be evaluated in a config that differs in these.
REWARD_KEYS = ("reward", "effort_cost", "failure_penalty")
#: What a failed end (attitude failure, divergence, time limit) costs under the landing reward (L).
LANDING_FAILURE_PENALTY = 10.0


def landing_config(effort_cost: float = 0.0) -> dict:
    """The env config keys of the landing objective the shipped policies train on: minus the miss
    in L at the end, minus LANDING_FAILURE_PENALTY more for an end other than a landing, minus
    ``effort_cost`` |action|^2 per step on the action the env flies."""
    return {"reward": "landing", "effort_cost": float(effort_cost), "failure_penalty": LANDING_FAILURE_PENALTY}


def make_vec_env(n_envs: int, seed: int, config: dict | None = None, *, env_id: str = "ParachuteGlide-v0",
                 training: bool = True,
                 norm_reward: bool = True, residual_scale: float = 0.0, residual_mode: str = "action",
                 reward: str = "env", reward_effort_cost: float = 0.0, gamma: float = 0.99):
    """The SB3 training stack over ``n_envs`` batched parachutes, seeded (sub-env i: seed + i).
    ``residual_scale`` > 0 makes the agent's action a correction of the guidance baseline
    (``residual_mode`` "action": of its moments; "aim": of its aim point, in L); ``reward``
    "landing" trains on minus the miss distance at the end (the env's ``reward: "landing"`` mode,
    :func:`landing_config`) instead of the env's progress reward; ``gamma``
    is the discount of the returns whose spread VecNormalize divides the rewards by (the agent's)."""
    from stable_baselines3.common.vec_env import VecMonitor, VecNormalize

    whole_number("n_envs", n_envs, 1)
    if residual_mode not in RESIDUAL_MODES:
        raise ValueError(f"residual_mode must be one of {RESIDUAL_MODES}, got {residual_mode!r}")
    if reward not in REWARDS:
        raise ValueError(f"reward must be one of {REWARDS}, got {reward!r}")
    finite_real("residual_scale", residual_scale, nonneg=True)
    finite_real("reward_effort_cost", reward_effort_cost, nonneg=True)
    check_env_id(env_id)
    cfg = dict(config or {})
    if reward == "landing":
        cfg.update(landing_config(reward_effort_cost))
    venv = gym.make_vec(env_id, num_envs=int(n_envs), vectorization_mode="vector_entry_point", config=cfg)
    if residual_scale:
        venv = ResidualGuidanceVector(venv, residual_scale, residual_mode)
    env = NativeVecEnvAdapter(venv)
    env.seed(int(seed))
    return VecNormalize(VecMonitor(env), norm_obs=True, norm_reward=norm_reward and training, training=training,
                        gamma=float(gamma))


def train(algo: str = "ppo", total_timesteps: int = 200_000, *, n_envs: int = 64, seed: int = 0,
          env_id: str = "ParachuteGlide-v0", config: dict | None = None, hyperparams: dict[str, Any] | None = None, out_dir=None,
          eval_freq: int = 0, eval_episodes: int = 64, checkpoint_freq: int = 0, tensorboard: str | None = None,
          progress_bar: bool = False, verbose: int = 0, residual_scale: float = 0.0, residual_mode: str = "action",
          reward: str = "env", reward_effort_cost: float = 0.0):
    """Train a PPO or SAC policy; returns (model, training VecNormalize).

    ``eval_freq`` and ``checkpoint_freq`` count environment steps (0: off); evaluations use seeds
    from ``seed + 10**6`` on, apart from the training ones, and write to ``out_dir``.
    """
    from stable_baselines3 import PPO, SAC
    from stable_baselines3.common.callbacks import CheckpointCallback, EvalCallback

    if algo not in ALGOS:
        raise ValueError(f"algo must be one of {ALGOS}, got {algo!r}")
    whole_number("total_timesteps", total_timesteps, 1)
    stack = dict(env_id=env_id, residual_scale=residual_scale, residual_mode=residual_mode, reward=reward, reward_effort_cost=reward_effort_cost, gamma=(hyperparams or {}).get("gamma", 0.99))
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


def policy_task(path) -> tuple[str, dict]:
    """The env id and the env config overrides a policy folder was trained with (its
    ``train_args.json``; a folder without one counts as ParachuteGlide-v0 with no overrides)."""
    import ast
    import json

    args_file = pathlib.Path(path) / "train_args.json"
    if not args_file.is_file():
        return "ParachuteGlide-v0", {}
    record = json.loads(args_file.read_text())
    env_id = record.get("env_id", "ParachuteGlide-v0")
    cfg = record.get("env_config")
    if isinstance(cfg, str):  # older records kept str(dict)
        cfg = None if cfg == "None" else ast.literal_eval(cfg)
    return env_id, dict(cfg or {})


def config_mismatch(path, env_id: str = "ParachuteGlide-v0", config: dict | None = None) -> list[str]:
    """The config keys in which the task ``env_id`` with ``config`` differs from the one the policy
    in ``path`` was trained on, leaving out the keys that shape only the reward (REWARD_KEYS)."""
    from parachute_env.envs._task import make_config
    from parachute_env.envs.presets import preset_config

    trained_id, trained_cfg = policy_task(path)
    a = make_config(preset_config(check_env_id(trained_id), trained_cfg))
    b = make_config(preset_config(check_env_id(env_id), config))
    return sorted(k for k in a if k not in REWARD_KEYS and not _same(a[k], b[k]))


def _same(a, b) -> bool:
    try:
        return bool(a == b)
    except Exception:  # noqa: BLE001  (objects without a usable ==)
        return a is b


def load_policy(path, config: dict | None = None, env_id: str = "ParachuteGlide-v0") -> Callable[[np.ndarray], np.ndarray]:
    """A batched, deterministic policy ``obs (N, 14) -> actions (N, 2)`` from a folder written by
    :func:`save_policy`, normalising observations with the saved statistics; a residual policy
    flies the guidance of the task ``env_id`` with ``config``.

    Raises FileNotFoundError naming the missing file, and ValueError when the policy's spaces do not
    fit the env. (Whether the policy was trained for this task is :func:`config_mismatch`.)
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
    env = make_vec_env(1, 0, config, env_id=env_id, training=False)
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

        from parachute_env.guidance import GuidanceController

        spec = json.loads((path / "residual.json").read_text())
        scale, mode = float(spec["residual_scale"]), spec.get("residual_mode", "action")
        if mode not in RESIDUAL_MODES:
            raise ValueError(f"{path / 'residual.json'}: residual_mode must be one of {RESIDUAL_MODES}, got {mode!r}")
        guidance = GuidanceController(env.get_attr("config")[0])

    def policy(obs: np.ndarray) -> np.ndarray:
        obs = np.asarray(obs, dtype=np.float32)
        action, _ = model.predict(norm.normalize_obs(obs), deterministic=True)
        action = np.asarray(action, dtype=np.float32)
        if scale:
            action = residual_action(guidance, obs, action, scale, mode)
        return action

    return policy
