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
from parachute_env.envs.task import REWARD_KEYS
from parachute_env.validate import finite_real, whole_number

from .vec_adapter import NativeVecEnvAdapter
from .wind_id import WindIdentifier
from .wrappers import (RESIDUAL_MODES, ResidualGuidanceVector, check_base_smoothing, check_guidance_gains, check_predictor,
                       identified, residual_action)

__all__ = ["make_vec_env", "train", "save_policy", "load_policy", "policy_task", "config_mismatch", "landing_config",
           "base_actor", "policy_guidance_gains", "policy_base_smoothing", "policy_predictor", "ALGOS", "DEFAULT_POLICY", "SHIPPED_POLICIES", "PLANNER_PRIORS", "REWARD_KEYS",
           "TARGET_KEYS", "covers_targets"]

ALGOS = ("ppo", "sac")
MODEL_FILE, POLICY_FILE = "model.zip", "policy.json"
#: The pickle of SB3's VecNormalize that older policy folders hold instead of POLICY_FILE: trusted-only.
LEGACY_NORM_FILE = "vecnormalize.pkl"
#: What a policy folder may hold (save_policy replaces only a folder of these).
POLICY_ENTRIES = frozenset({MODEL_FILE, POLICY_FILE, LEGACY_NORM_FILE, "residual.json", "train_args.json",
                            "evaluations.npz", "best_model.zip", "checkpoints", "base"})
#: The folder inside a policy folder that keeps its frozen base policy (see base_actor).
BASE_FOLDER = "base"
_POLICIES = pathlib.Path(__file__).resolve().parent / "policies"
#: The shipped policy of ParachuteGlide-v0, the one scripts/evaluate_agent.py uses by default (its
#: train_args.json says how it was trained). agents/policies/ppo is the first one shipped (seed 0,
#: 20 million steps, without --log-std-init), kept for comparison.
DEFAULT_POLICY = _POLICIES / "runs" / "v0Wide-ppo-s100000"
#: The shipped policy of each task (one per preset), each folder's train_args.json its recipe.
#: The v0 and Unstable runs were fine-tuned on wider targets (0.9 R, density "radius"; their
#: train_args.json) from the seed-100000 run of the recipe: they hold on scripts/neighbours.py's
#: neighbours of their task where the runs they started from do not.
SHIPPED_POLICIES = {
    "ParachuteGlide-v0": DEFAULT_POLICY,
    # A residual on the turn-around guidance (--guidance-gains, parachute_env.guidance.TURN_AROUND_GAINS).
    "ParachuteGlideCalm-v0": _POLICIES / "runs" / "CalmTurn-ppo-s100000",
    # Trained with --wind-features (agents.wind_id: the policy identifies the episode's wind) on the
    # predictor-corrector guidance (--predictor, agents.predictor: the aim point corrected by one model
    # rollout per step; the loaded policy binds to the env it flies).
    "ParachuteGlideGusty-v0": _POLICIES / "runs" / "GustyPred-ppo-s100000",
    "ParachuteGlideLargeTilt-v0": _POLICIES / "ppo-largetilt",
    "ParachuteGlideUnstable-v0": _POLICIES / "runs" / "UnstableWide-ppo-s100000",
}

#: The policy that seeds the lean identified-wind planner (agents.planner.lean_planner) of a task:
#: the DAgger student of the identified-wind planner, which learned where to aim in each wind.
PLANNER_PRIORS = {
    "ParachuteGlideGusty-v0": _POLICIES / "pilots" / "GustyDAgger-s310000",
}


#: The config keys that say only where an episode's target is drawn (config_mismatch).
TARGET_KEYS = ("target_radius", "target_density", "target_reachable")

REWARDS = ("env", "landing")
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
                 reward: str = "env", reward_effort_cost: float = 0.0, gamma: float = 0.99,
                 wind_features: bool = False, base_policy=None, action_repeat: int = 1,
                 residual_cost: float = 0.0, guidance_gains: dict | None = None, shaping: str | None = None,
                 shaping_every: int = 1, wind_moments: int = 0, base_smoothing: float = 0.0,
                 predictor: dict | None = None):
    """The SB3 training stack over ``n_envs`` batched parachutes, seeded (sub-env i: seed + i).
    ``residual_scale`` > 0 makes the agent's action a correction of the guidance baseline
    (``residual_mode`` "action": of its moments; "aim": of its aim point, in L); ``reward``
    "landing" trains on minus the miss distance at the end (the env's ``reward: "landing"`` mode,
    :func:`landing_config`) instead of the env's progress reward; ``gamma``
    is the discount of the returns whose spread VecNormalize divides the rewards by (the agent's);
    ``wind_features`` (a residual only) gives the guidance and the agent the identified wind
    (:class:`agents.wrappers.ResidualGuidanceVector`, :mod:`agents.wind_id`); ``base_policy`` (an
    aim residual only) is a policy folder whose frozen policy the agent corrects
    (:func:`base_actor`). ``action_repeat`` > 1 holds each action of the agent that many control
    steps (:class:`agents.wrappers.ActionRepeat`); the parachutes then fly as SB3's ``DummyVecEnv``
    of single envs (sub-env i seeded seed + i, as the native vector env's), since a batch of
    parachutes cannot hold a step for some and end it for others. ``residual_cost`` (a residual
    only) charges the agent's squared action per control step (:class:`agents.wrappers.ResidualGuidance`);
    ``guidance_gains`` (a residual only) overrides gains of the guidance it corrects; ``shaping``
    "hold" (an aim residual on the landing reward only) shapes the reward with the potential of
    :class:`agents.wrappers.HoldPotential`, found anew every ``shaping_every`` steps; ``wind_moments``
    (with ``wind_features``) adds that many moments of the identified wind to what the
    agent sees (:func:`agents.wrappers.identified`); ``base_smoothing`` (with ``base_policy``) averages
    the base's proposals along each descent (:class:`agents.wrappers.SmoothedBase`); ``predictor`` (an
    aim residual with ``wind_features``) makes the guidance corrected the predictor-corrector
    (:class:`agents.predictor.PredictorCorrector` with these settings)."""
    from stable_baselines3.common.vec_env import DummyVecEnv, VecMonitor, VecNormalize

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
    whole_number("action_repeat", action_repeat, 1)
    if wind_features and not residual_scale:
        raise ValueError("wind_features needs a residual policy (residual_scale > 0)")
    if base_policy is not None and not residual_scale:
        raise ValueError("base_policy needs a residual policy (residual_scale > 0)")
    if finite_real("residual_cost", residual_cost, nonneg=True) and not residual_scale:
        raise ValueError("residual_cost needs a residual policy (residual_scale > 0)")
    gains = check_guidance_gains(guidance_gains)
    if gains and not residual_scale:
        raise ValueError("guidance_gains needs a residual policy (residual_scale > 0)")
    if shaping is not None and (residual_mode != "aim" or not residual_scale or reward != "landing"):
        raise ValueError(f"shaping {shaping!r} needs an aim residual (residual_scale > 0, residual_mode 'aim') "
                         f"on the landing reward, got residual_scale {residual_scale}, residual_mode "
                         f"{residual_mode!r}, reward {reward!r}")
    shaped = {} if shaping is None else {"shaping": shaping, "shaping_every": shaping_every}
    if shaping is None and whole_number("shaping_every", shaping_every, 1) != 1:
        raise ValueError(f"shaping_every {shaping_every} needs a shaping")
    if whole_number("wind_moments", wind_moments, 0):
        if not wind_features:
            raise ValueError("wind_moments needs wind_features (a residual reading the identified wind)")
        shaped["wind_moments"] = int(wind_moments)
    if check_base_smoothing(base_smoothing):
        if base_policy is None:
            raise ValueError("base_smoothing smooths a base policy's proposals: give base_policy")
        shaped["base_smoothing"] = float(base_smoothing)
    spec = check_predictor(predictor)
    if spec is not None:
        if not wind_features or residual_mode != "aim":
            raise ValueError("predictor needs an aim residual reading the identified wind (residual_mode 'aim', "
                             "wind_features)")
        shaped["predictor"] = spec
    if action_repeat > 1:
        from .wrappers import ActionRepeat, ResidualGuidance

        def single():
            e = gym.make(env_id, config=cfg)
            if residual_scale:
                e = ResidualGuidance(e, residual_scale, residual_mode, wind_features=wind_features,
                                     base_policy=base_policy, residual_cost=residual_cost, guidance_gains=gains,
                                     **shaped)
            return ActionRepeat(e, int(action_repeat))

        env = DummyVecEnv([single] * int(n_envs))
    else:
        venv = gym.make_vec(env_id, num_envs=int(n_envs), vectorization_mode="vector_entry_point", config=cfg)
        if residual_scale:
            venv = ResidualGuidanceVector(venv, residual_scale, residual_mode, wind_features=wind_features,
                                          base_policy=base_policy, residual_cost=residual_cost, guidance_gains=gains,
                                          **shaped)
        env = NativeVecEnvAdapter(venv)
    env.seed(int(seed))
    return VecNormalize(VecMonitor(env), norm_obs=True, norm_reward=norm_reward and training, training=training,
                        gamma=float(gamma))


def train(algo: str = "ppo", total_timesteps: int = 200_000, *, n_envs: int = 64, seed: int = 0,
          env_id: str = "ParachuteGlide-v0", config: dict | None = None, hyperparams: dict[str, Any] | None = None, out_dir=None,
          eval_freq: int = 0, eval_episodes: int = 64, checkpoint_freq: int = 0, tensorboard: str | None = None,
          progress_bar: bool = False, verbose: int = 0, residual_scale: float = 0.0, residual_mode: str = "action",
          reward: str = "env", reward_effort_cost: float = 0.0, wind_features: bool = False, init_policy=None,
          base_policy=None, action_repeat: int = 1, residual_cost: float = 0.0, guidance_gains: dict | None = None,
          shaping: str | None = None, shaping_every: int = 1, wind_moments: int = 0, base_smoothing: float = 0.0,
          predictor: dict | None = None):
    """Train a PPO or SAC policy; returns (model, training VecNormalize).

    ``eval_freq`` and ``checkpoint_freq`` count environment steps (the agent's steps with
    ``action_repeat``; 0: off); evaluations use seeds
    from ``seed + 10**6`` on, apart from the training ones, and write to ``out_dir``.

    ``init_policy``: a policy folder (:func:`save_policy`, e.g. a DAgger student of
    :mod:`agents.distill`) whose weights start the training (fine-tuning). It must have this
    algorithm, the same network and residual set-up; its observation statistics are kept (given a
    count of 1e12, so the running update leaves them in place). A ``log_std_init`` in the
    hyper-parameters' ``policy_kwargs`` overrides its exploration spread.

    ``base_policy``: a policy folder (an aim residual) whose frozen policy the agent corrects
    (:func:`base_actor`); save with ``save_policy(..., base_policy=...)``. ``base_smoothing``: its
    proposals averaged along each descent (:class:`agents.wrappers.SmoothedBase`); save with
    ``save_policy(..., base_smoothing=...)``.

    ``residual_cost``: the training reward's charge per unit of the agent's squared action and
    control step (:class:`agents.wrappers.ResidualGuidance`), a regulariser toward the baseline.

    ``guidance_gains``: overrides of the gains of the guidance a residual corrects (e.g.
    :data:`parachute_env.guidance.TURN_AROUND_GAINS`); save with ``save_policy(..., guidance_gains=...)``.

    ``shaping``, ``shaping_every``: the training reward's potential-based shaping (:func:`make_vec_env`;
    the evaluations report the task's own return).

    ``predictor``: the guidance a residual corrects is the predictor-corrector with these settings
    (:class:`agents.predictor.PredictorCorrector`); save with ``save_policy(..., predictor=...)``.

    ``action_repeat``: control steps each action is held (:class:`agents.wrappers.ActionRepeat`;
    ``total_timesteps`` then counts the agent's steps); save with ``save_policy(...,
    action_repeat=...)``.
    """
    from stable_baselines3 import PPO, SAC
    from stable_baselines3.common.callbacks import CheckpointCallback, EvalCallback

    if algo not in ALGOS:
        raise ValueError(f"algo must be one of {ALGOS}, got {algo!r}")
    whole_number("total_timesteps", total_timesteps, 1)
    stack = dict(env_id=env_id, residual_scale=residual_scale, residual_mode=residual_mode, reward=reward, reward_effort_cost=reward_effort_cost, gamma=(hyperparams or {}).get("gamma", 0.99),
                 wind_features=wind_features, base_policy=base_policy, action_repeat=action_repeat,
                 guidance_gains=guidance_gains, wind_moments=wind_moments, base_smoothing=base_smoothing,
                 predictor=predictor)
    # The evaluation env below is built without residual_cost and shaping: it reports the task's own return.
    env = make_vec_env(n_envs, seed, config, residual_cost=residual_cost, shaping=shaping, shaping_every=shaping_every,
                       **stack)
    cls = PPO if algo == "ppo" else SAC
    kwargs = dict(hyperparams or {})
    model = cls("MlpPolicy", env, seed=seed, device="cpu", tensorboard_log=tensorboard, verbose=verbose, **kwargs)
    if init_policy is not None:
        _start_from(model, env, init_policy, algo, residual_scale, residual_mode, wind_features,
                    (kwargs.get("policy_kwargs") or {}).get("log_std_init"), check_guidance_gains(guidance_gains),
                    base_smoothing, check_predictor(predictor))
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


def base_actor(path):
    """(actor, scale, wind_features) of the policy folder ``path`` as a frozen base policy: ``actor``
    maps the agent's observations (N, D) to the policy's own deterministic actions (N, 2) in
    [-1, 1], before any residual is applied; ``scale`` is its aim offset in L per unit action.
    ``path`` must be an aim residual in the safe format (``policy.json``) without a base of its own;
    ValueError naming what does not fit."""
    import json

    from .dispatch import is_dispatch

    path = pathlib.Path(path)
    if is_dispatch(path):
        raise ValueError(f"base policy {path} is a dispatch of specialists (agents.dispatch): name one of its members")
    if not (path / POLICY_FILE).is_file() or not (path / MODEL_FILE).is_file():
        raise ValueError(f"base policy {path} is not a policy folder (no {POLICY_FILE} or {MODEL_FILE})")
    scale, mode, wind_features = residual_spec(path)
    if not scale or mode != "aim":
        raise ValueError(f"base policy {path} must be an aim residual (residual.json with residual_mode 'aim'), "
                         f"got scale {scale} and mode {mode!r}")
    if base_folder(path) is not None:
        raise ValueError(f"base policy {path} has a base policy of its own: one level only")
    if policy_predictor(path) is not None:
        raise ValueError(f"base policy {path} corrects the predictor-corrector (its residual.json has a predictor): "
                         "a base or a planner prior proposes offsets for the plain guidance")
    if policy_wind_moments(path):
        raise ValueError(f"base policy {path} reads {policy_wind_moments(path)} wind moments: a base reads the "
                         "observation and the identified wind only")
    record = json.loads((path / POLICY_FILE).read_text())
    if whole_number(f"{path / POLICY_FILE}: action_repeat", record.get("action_repeat", 1), 1) != 1:
        raise ValueError(f"base policy {path} holds its actions {record['action_repeat']} control steps: a base "
                         "acts on every step")
    model = _load_model_safely(path / MODEL_FILE, record)
    width = model.observation_space.shape[0]
    normalize = _normalizer(record["normalization"], model.observation_space.shape, path / POLICY_FILE)

    def actor(obs: np.ndarray) -> np.ndarray:
        x = np.asarray(obs)
        if x.ndim != 2 or x.shape[1] != width:
            raise ValueError(f"base policy {path} reads observations of width {width}, got shape {x.shape}")
        action, _ = model.predict(normalize(x), deterministic=True)
        return np.asarray(action, dtype=np.float64)

    return actor, scale, wind_features


def _held(hold: dict, obs: np.ndarray, action: np.ndarray, repeat: int) -> np.ndarray:
    """The agent's actions with each parachute's held for ``repeat`` calls from its episode's first
    (an observation higher than the last starts an episode, as for :class:`agents.wind_id.WindIdentifier`):
    what :class:`agents.wrappers.ActionRepeat` made of them in training. ``hold`` keeps the state."""
    from .wind_id import H

    rows = action.reshape(-1, action.shape[-1])
    height = np.asarray(obs, dtype=np.float64).reshape(rows.shape[0], -1)[:, H]
    if hold["height"] is None or hold["height"].shape != height.shape:
        hold["height"], hold["age"] = np.full(height.shape, np.nan), np.zeros(height.shape, dtype=np.int64)
        hold["action"] = rows.copy()
    start = ~(height <= hold["height"])  # higher than before, or no observation before (NaN)
    hold["age"][start] = 0
    due = hold["age"] % repeat == 0
    hold["action"][due] = rows[due]
    hold["age"] += 1
    hold["height"] = height
    return hold["action"].copy().reshape(action.shape)


def _normalizer(stats: dict, shape: tuple, where) -> Callable[[np.ndarray], np.ndarray]:
    """VecNormalize's observation normalisation from the numbers of a ``policy.json``
    (``normalization``): ``clip((obs - mean) / sqrt(var + epsilon), -clip_obs, clip_obs)`` as
    float32, or the observations as they are when ``norm_obs`` is off; ValueError naming ``where``
    when the statistics do not have the observations' ``shape``."""
    mean, var = np.asarray(stats["obs_mean"], np.float64), np.asarray(stats["obs_var"], np.float64)
    if mean.shape != tuple(shape) or var.shape != tuple(shape):
        raise ValueError(f"{where}: the normalisation statistics have shape {mean.shape}, the observations {tuple(shape)}")
    clip, eps = float(stats["clip_obs"]), float(stats["epsilon"])
    if not bool(stats["norm_obs"]):
        return lambda obs: np.asarray(obs, np.float32)
    scale = np.sqrt(var + eps)
    return lambda obs: np.clip((np.asarray(obs, np.float64) - mean) / scale, -clip, clip).astype(np.float32)


def base_folder(path) -> pathlib.Path | None:
    """The base policy folder kept inside the policy folder ``path``, or None (no base)."""
    import json

    file = pathlib.Path(path) / "residual.json"
    if not file.is_file() or not json.loads(file.read_text()).get("base"):
        return None
    return pathlib.Path(path) / BASE_FOLDER


def residual_spec(path) -> tuple[float, str, bool]:
    """(residual_scale, residual_mode, wind_features) of the policy folder ``path``, from its
    ``residual.json``; (0.0, "action", False) for a policy without a residual."""
    import json

    file = pathlib.Path(path) / "residual.json"
    if not file.is_file():
        return 0.0, "action", False
    spec = json.loads(file.read_text())
    mode = spec.get("residual_mode", "action")
    if mode not in RESIDUAL_MODES:
        raise ValueError(f"{file}: residual_mode must be one of {RESIDUAL_MODES}, got {mode!r}")
    return float(spec["residual_scale"]), mode, bool(spec.get("wind_features", False))


def policy_wind_moments(path) -> int:
    """How many moments of the identified wind the residual policy folder ``path`` reads after the
    identifier's columns (:func:`agents.wrappers.identified`), from its ``residual.json``; 0 without."""
    import json

    file = pathlib.Path(path) / "residual.json"
    if not file.is_file():
        return 0
    return whole_number(f"{file}: wind_moments", json.loads(file.read_text()).get("wind_moments", 0), 0)


def policy_base_smoothing(path) -> float:
    """The weight on the past with which the policy folder ``path`` averages its base's proposals
    (:class:`agents.wrappers.SmoothedBase`), from its ``residual.json``; 0.0 without."""
    import json

    file = pathlib.Path(path) / "residual.json"
    if not file.is_file():
        return 0.0
    spec = json.loads(file.read_text())
    a = check_base_smoothing(spec.get("base_smoothing", 0.0), f"{file}: base_smoothing")
    if a and not spec.get("base"):
        raise ValueError(f"{file}: base_smoothing {a} smooths a base policy's proposals, and the folder has no base")
    return a


def policy_predictor(path) -> dict | None:
    """The predictor-corrector settings (:class:`agents.predictor.PredictorCorrector`) whose guidance
    the policy folder ``path`` corrects, from its ``residual.json``; None without."""
    import json

    file = pathlib.Path(path) / "residual.json"
    if not file.is_file():
        return None
    spec = json.loads(file.read_text())
    try:
        return check_predictor(spec.get("predictor"))
    except ValueError as err:
        raise ValueError(f"{file}: {err}") from None


def policy_guidance_gains(path) -> dict:
    """The guidance gains (overrides of :class:`parachute_env.guidance.GuidanceGains`) that the
    residual policy folder ``path`` corrects, from its ``residual.json``; {} for the default law."""
    import json

    file = pathlib.Path(path) / "residual.json"
    if not file.is_file():
        return {}
    try:
        return check_guidance_gains(json.loads(file.read_text()).get("guidance_gains"))
    except ValueError as exc:
        raise ValueError(f"{file}: {exc}") from None


def _start_from(model, env, path, algo, residual_scale, residual_mode, wind_features, log_std_init,
                guidance_gains: dict | None = None, base_smoothing: float = 0.0, predictor: dict | None = None) -> None:
    """Load the weights and observation statistics of the policy folder ``path`` into ``model`` and
    ``env`` (see :func:`train`'s ``init_policy``); ValueError naming what does not fit."""
    import json

    import torch

    from .dispatch import is_dispatch

    path = pathlib.Path(path)
    if is_dispatch(path):
        raise ValueError(f"init_policy {path} is a dispatch of specialists (agents.dispatch): name one of its members")
    if not (path / POLICY_FILE).is_file() or not (path / MODEL_FILE).is_file():
        raise ValueError(f"init_policy {path} is not a policy folder (no {POLICY_FILE} or {MODEL_FILE})")
    record = json.loads((path / POLICY_FILE).read_text())
    if record.get("algo") != algo:
        raise ValueError(f"init_policy {path} is a {record.get('algo')} policy, this run trains {algo}")
    theirs = residual_spec(path)
    ours = (float(residual_scale), residual_mode if residual_scale else "action", bool(wind_features))
    if theirs != ours:
        raise ValueError(f"init_policy {path} has residual (scale, mode, wind_features) {theirs}, this run {ours}")
    their_gains = policy_guidance_gains(path)
    if their_gains != (guidance_gains or {}):
        raise ValueError(f"init_policy {path} corrects the guidance with gains {their_gains}, this run {guidance_gains or {}}")
    if policy_base_smoothing(path) != float(base_smoothing):  # its base columns would mean another thing
        raise ValueError(f"init_policy {path} was trained on its base smoothed with {policy_base_smoothing(path)}, "
                         f"this run {float(base_smoothing)} (--base-smoothing)")
    if policy_predictor(path) != predictor:  # its predictor columns, and the aim it corrects, would differ
        raise ValueError(f"init_policy {path} corrects the predictor-corrector {policy_predictor(path)}, this run "
                         f"{predictor} (--predictor)")
    start = _load_model_safely(path / MODEL_FILE, record)
    if start.observation_space != model.observation_space or start.action_space != model.action_space:
        raise ValueError(f"init_policy {path} has spaces {start.observation_space}, {start.action_space}; "
                         f"this run {model.observation_space}, {model.action_space}")
    try:
        model.policy.load_state_dict(start.policy.state_dict())
    except RuntimeError as exc:
        raise ValueError(f"init_policy {path} has another network than this run (give its --net-arch): {exc}") from None
    if log_std_init is not None and hasattr(model.policy, "log_std"):
        with torch.no_grad():
            model.policy.log_std.fill_(float(log_std_init))
    stats = record["normalization"]
    env.obs_rms.mean = np.asarray(stats["obs_mean"], np.float64)
    env.obs_rms.var = np.asarray(stats["obs_var"], np.float64)
    env.obs_rms.count = 1e12


def check_env_id(env_id: str) -> str:
    """``env_id`` if it is one of parachute_env.ENV_IDS, else a ValueError naming it."""
    if env_id not in parachute_env.ENV_IDS:
        raise ValueError(f"unknown env id {env_id!r}; registered: {list(parachute_env.ENV_IDS)}")
    return env_id


def _box_record(space) -> dict:
    return {"low": np.asarray(space.low, np.float64).tolist(), "high": np.asarray(space.high, np.float64).tolist(),
            "dtype": np.dtype(space.dtype).name}


def _box(record: dict):
    dtype = np.dtype(record["dtype"])
    return gym.spaces.Box(low=np.asarray(record["low"], dtype), high=np.asarray(record["high"], dtype), dtype=dtype)


def policy_record(model, vecnorm) -> dict:
    """What :data:`POLICY_FILE` holds, as plain numbers: the algorithm, the spaces and the
    observation-normalisation statistics of ``vecnorm`` (float64 values, exact in JSON)."""
    algo = type(model).__name__.lower()
    if algo not in ALGOS:
        raise ValueError(f"model must be one of {ALGOS}, got {type(model).__name__}")
    rms, ret = vecnorm.obs_rms, vecnorm.ret_rms
    return {"format": 1, "algo": algo, "observation_space": _box_record(model.observation_space),
            "action_space": _box_record(model.action_space),
            "normalization": {"norm_obs": bool(vecnorm.norm_obs), "obs_mean": np.asarray(rms.mean, np.float64).tolist(),
                              "obs_var": np.asarray(rms.var, np.float64).tolist(), "obs_count": float(rms.count),
                              "clip_obs": float(vecnorm.clip_obs), "epsilon": float(vecnorm.epsilon),
                              "ret_mean": float(np.asarray(ret.mean)), "ret_var": float(np.asarray(ret.var)),
                              "ret_count": float(ret.count), "clip_reward": float(vecnorm.clip_reward),
                              "gamma": float(vecnorm.gamma)}}


def check_policy_out(path) -> pathlib.Path:
    """``path`` if :func:`save_policy` may write a policy folder there: it does not exist, or it is a
    folder of only what a policy folder holds (it will be replaced whole); else a ValueError naming it."""
    import tempfile

    path = pathlib.Path(path)
    if path.exists():
        if not path.is_dir():
            raise ValueError(f"policy folder {path} exists and is not a folder")
        from .dispatch import DISPATCH_FILE, is_dispatch

        allowed = POLICY_ENTRIES
        if is_dispatch(path):  # a dispatch folder: its spec and its members (agents.dispatch)
            allowed = allowed | {DISPATCH_FILE} | {p.name for p in path.iterdir()
                                                   if p.name.startswith("member") and p.name[6:].isdigit()}
        other = sorted(p.name for p in path.iterdir() if p.name not in allowed)
        if other:
            raise ValueError(f"policy folder {path} holds {other}, which are not part of a policy folder: "
                             "saving replaces the folder whole, choose another one")
    parent = path.resolve().parent
    try:
        parent.mkdir(parents=True, exist_ok=True)
        tempfile.TemporaryFile(dir=parent).close()
    except OSError as exc:
        raise ValueError(f"cannot write the policy folder {path}: {parent} is not writable ({exc})") from None
    return path


def staging_folder(path) -> pathlib.Path:
    """A fresh hidden folder beside ``path`` (same file system, so it can be renamed into place)."""
    import tempfile

    path = check_policy_out(path)
    return pathlib.Path(tempfile.mkdtemp(prefix=f".{path.name}.partial-", dir=path.resolve().parent))


def replace_folder(staging, path) -> pathlib.Path:
    """Put the complete folder ``staging`` in the place of ``path``: renames only, so ``path`` is
    always either its old whole self or the new one (if the process dies between the two renames,
    ``path`` is missing and its old contents wait beside it in a hidden ``.NAME.old-*`` folder)."""
    import os
    import shutil
    import tempfile

    path, staging = pathlib.Path(path), pathlib.Path(staging)
    old = None
    if path.exists():
        check_policy_out(path)
        old = pathlib.Path(tempfile.mkdtemp(prefix=f".{path.name}.old-", dir=path.resolve().parent))
        os.replace(path, old / path.name)
    os.replace(staging, path)
    if old is not None:
        shutil.rmtree(old, ignore_errors=True)
    return path


def save_policy(model, vecnorm, path, residual_scale: float = 0.0, residual_mode: str = "action", *,
                logs=None, train_args: dict | None = None, wind_features: bool = False,
                base_policy=None, action_repeat: int = 1, guidance_gains: dict | None = None,
                wind_moments: int = 0, base_smoothing: float = 0.0, predictor: dict | None = None) -> pathlib.Path:
    """Write the policy folder ``path`` whole: ``model.zip``, ``policy.json`` (the algorithm, the
    spaces and the observation-normalisation statistics, as numbers, and ``action_repeat`` when
    the policy holds its actions more than one control step), ``residual.json`` for a
    residual policy (with its ``guidance_gains`` where it corrects a guidance with other gains), ``train_args.json`` from ``train_args``, and the contents of the folder ``logs``
    (the evaluation log and checkpoints :func:`train` wrote there), which is moved in. A policy
    trained on a ``base_policy`` keeps a copy of that folder's policy in ``base/``, so the folder
    stands alone, and ``residual.json`` records ``base_smoothing`` where its proposals are averaged
    (:class:`agents.wrappers.SmoothedBase`), and ``predictor`` where the guidance corrected is the
    predictor-corrector (:class:`agents.predictor.PredictorCorrector`).

    Everything goes to a fresh folder beside ``path``, which then replaces ``path`` (renames only):
    a reader finds the old policy or the new one, never a mix, and nothing of an older policy saved
    to ``path`` (its residual.json, its evaluations.npz) survives. ``path`` must not exist or hold
    only what a policy folder holds (:data:`POLICY_ENTRIES`), else ValueError.
    """
    import json
    import shutil

    if residual_scale:
        finite_real("residual_scale", residual_scale, positive=True)
        if residual_mode not in RESIDUAL_MODES:
            raise ValueError(f"residual_mode must be one of {RESIDUAL_MODES}, got {residual_mode!r}")
    if check_base_smoothing(base_smoothing):
        if base_policy is None or not residual_scale:
            raise ValueError("base_smoothing smooths a base policy's proposals: give base_policy (and a residual)")
    spec_predictor = check_predictor(predictor)
    if spec_predictor is not None and (not residual_scale or residual_mode != "aim" or not wind_features):
        raise ValueError("predictor: the predictor-corrector's guidance is corrected by an aim residual with "
                         "wind_features")
    record = policy_record(model, vecnorm)
    whole_number("action_repeat", action_repeat, 1)
    if action_repeat > 1:
        record["action_repeat"] = int(action_repeat)
    staging = staging_folder(path)
    try:
        if logs is not None:
            for entry in sorted(pathlib.Path(logs).iterdir()):
                shutil.move(str(entry), str(staging / entry.name))
        model.save(staging / MODEL_FILE)
        (staging / POLICY_FILE).write_text(json.dumps(record, indent=1))
        if residual_scale:
            spec = {"residual_scale": float(residual_scale), "residual_mode": residual_mode}
            if wind_features:
                spec["wind_features"] = True
            if whole_number("wind_moments", wind_moments, 0):
                spec["wind_moments"] = int(wind_moments)
            gains = check_guidance_gains(guidance_gains)
            if gains:
                spec["guidance_gains"] = gains
            if spec_predictor is not None:
                spec["predictor"] = spec_predictor
            if base_policy is not None:
                (staging / BASE_FOLDER).mkdir()
                for name in (MODEL_FILE, POLICY_FILE, "residual.json", "train_args.json"):
                    if (pathlib.Path(base_policy) / name).is_file():
                        shutil.copy2(pathlib.Path(base_policy) / name, staging / BASE_FOLDER / name)
                spec["base"] = BASE_FOLDER
                if base_smoothing:
                    spec["base_smoothing"] = float(base_smoothing)
            (staging / "residual.json").write_text(json.dumps(spec))
        if train_args is not None:
            (staging / "train_args.json").write_text(json.dumps(train_args, indent=2))
        replace_folder(staging, path)
    except BaseException:
        shutil.rmtree(staging, ignore_errors=True)
        raise
    return pathlib.Path(path)


def policy_task(path) -> tuple[str, dict]:
    """The env id and the env config overrides of the task a policy folder was trained on (its
    ``train_args.json``; a folder without one counts as ParachuteGlide-v0 with no overrides). The
    keys that shape only the reward (REWARD_KEYS) are left out: they belong to its training (where
    ``--reward landing`` set the reward mode some of them need), not to the task it flies."""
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
    return env_id, {k: v for k, v in (cfg or {}).items() if k not in REWARD_KEYS}


def covers_targets(trained: dict, evaluated: dict) -> bool:
    """Whether a policy trained on the target draw of the validated config ``trained`` has been
    trained where the draw of ``evaluated`` puts targets: in a disc at least as wide
    (``target_radius``). How the targets are spread over it (``target_density``) and whether they
    are moved into reach (``target_reachable``: moved by the guidance law's own error, a few tenths
    of an L, or inward to the edge of the reachable region) change how often a target falls
    somewhere, not where."""
    return trained["target_radius"] >= evaluated["target_radius"]


def config_mismatch(path, env_id: str = "ParachuteGlide-v0", config: dict | None = None) -> list[str]:
    """The config keys in which the task ``env_id`` with ``config`` differs from the one the policy
    in ``path`` was trained on, leaving out the keys that shape only the reward (REWARD_KEYS), and
    the target draw's (TARGET_KEYS) where the policy's covers the task's (:func:`covers_targets`: a
    policy trained on wider targets is fit for the task's narrower ones, not the other way round)."""
    from parachute_env.envs.task import make_config, task_differences
    from parachute_env.envs.presets import preset_config

    trained_id, trained_cfg = policy_task(path)
    a = make_config(preset_config(check_env_id(trained_id), trained_cfg))
    b = make_config(preset_config(check_env_id(env_id), config))
    differ = task_differences(a, b)
    if covers_targets(a, b):
        differ = [k for k in differ if k not in TARGET_KEYS]
    return differ


def _load_model_safely(file, record: dict):
    """The SB3 model in ``file`` without unpickling anything. SB3's own ``load`` reads the weights with
    ``torch.load(weights_only=True)`` but cloudpickle-loads every entry of the zip's ``data`` JSON
    marked ``:serialized:`` (the policy class, the spaces, the schedules, buffers); here every such
    entry is replaced (SB3's ``custom_objects``) by its value rebuilt from ``record``, by a
    placeholder where only training uses it (schedules, buffer classes, train_freq: a loaded
    policy is for inference, not for resuming training), or by None."""
    import json
    import zipfile

    from stable_baselines3 import PPO, SAC
    from stable_baselines3.common.buffers import ReplayBuffer, RolloutBuffer
    from stable_baselines3.common.policies import ActorCriticPolicy
    from stable_baselines3.common.type_aliases import TrainFreq, TrainFrequencyUnit
    from stable_baselines3.sac.policies import SACPolicy

    algo = record.get("algo")
    if algo not in ALGOS:
        raise ValueError(f"{file.parent / POLICY_FILE}: algo must be one of {ALGOS}, got {algo!r}")
    try:
        with zipfile.ZipFile(file) as archive:
            data = json.loads(archive.read("data"))
    except (OSError, KeyError, ValueError, zipfile.BadZipFile) as exc:
        raise ValueError(f"{file} is not a Stable-Baselines3 model ({exc})") from None
    constant = lambda _progress: 0.0  # noqa: E731  (schedules: training only)
    known = {"policy_class": ActorCriticPolicy if algo == "ppo" else SACPolicy,
             "observation_space": _box(record["observation_space"]), "action_space": _box(record["action_space"]),
             "lr_schedule": constant, "learning_rate": constant, "clip_range": constant,
             "rollout_buffer_class": RolloutBuffer,
             "replay_buffer_class": ReplayBuffer, "train_freq": TrainFreq(1, TrainFrequencyUnit.STEP)}
    custom = {k: known.get(k) for k, v in data.items() if isinstance(v, dict) and ":serialized:" in v}
    if algo == "ppo":
        return PPO.load(file, device="cpu", custom_objects=custom)
    # n-step returns are a training setting whose buffer the placeholder class does not take.
    return SAC.load(file, device="cpu", custom_objects=custom, n_steps=1, replay_buffer_kwargs={})


def _load_model_trusted(file):
    from stable_baselines3 import PPO, SAC

    for cls in (PPO, SAC):
        try:
            return cls.load(file, device="cpu")
        except (ValueError, KeyError, TypeError, AttributeError):
            continue
    raise ValueError(f"{file} is neither a PPO nor a SAC model")


def load_policy(path, config: dict | None = None, env_id: str = "ParachuteGlide-v0", *,
                trusted: bool = False) -> Callable[[np.ndarray], np.ndarray]:
    """A batched, deterministic policy ``obs (N, 14) -> actions (N, 2)`` from a folder written by
    :func:`save_policy`, normalising observations with the saved statistics; a residual policy
    flies the guidance of the task ``env_id`` with ``config``.

    Loading a folder written by :func:`save_policy` unpickles nothing: the statistics are numbers in
    ``policy.json`` and the model is rebuilt from its weights (:func:`_load_model_safely`). A folder
    in the older format keeps the statistics in ``vecnormalize.pkl``, a pickle, which can run any
    code when loaded: such a folder is trusted-only, loaded with ``trusted=True`` (and then through
    SB3's own pickle-based ``load``), else refused with a ValueError;
    ``scripts/convert_policy.py`` rewrites it in the safe format.

    Raises FileNotFoundError naming the missing file, and ValueError when the policy's spaces do not
    fit the env. (Whether the policy was trained for this task is :func:`config_mismatch`.)
    """
    import json

    from stable_baselines3.common.vec_env import VecNormalize

    from .dispatch import is_dispatch, load_dispatch

    path = pathlib.Path(path)
    if is_dispatch(path):  # specialists, one per slice of the identified wind (agents.dispatch)
        return load_dispatch(path, config=config, env_id=env_id, trusted=trusted)
    if not (path / MODEL_FILE).is_file():
        raise FileNotFoundError(f"policy folder {path} has no {MODEL_FILE}: train one with scripts/train_agent.py")
    if (path / POLICY_FILE).is_file():
        record = json.loads((path / POLICY_FILE).read_text())
        model = _load_model_safely(path / MODEL_FILE, record)
    elif (path / LEGACY_NORM_FILE).is_file():
        if not trusted:
            raise ValueError(f"policy folder {path} keeps its statistics in {LEGACY_NORM_FILE}, a pickle, which can "
                             "run arbitrary code when loaded: if you trust the folder, load it with trusted=True or "
                             "convert it once with scripts/convert_policy.py")
        record = None
        model = _load_model_trusted(path / MODEL_FILE)
    else:
        raise FileNotFoundError(f"policy folder {path} has no {POLICY_FILE}: train one with scripts/train_agent.py")
    scale, mode, wind_features = residual_spec(path)
    gains = policy_guidance_gains(path)
    moments = policy_wind_moments(path)
    base_path = base_folder(path)
    predictor = policy_predictor(path)
    env = make_vec_env(1, 0, config, env_id=env_id, training=False, residual_scale=scale, residual_mode=mode,
                       wind_features=wind_features, base_policy=base_path, guidance_gains=gains, wind_moments=moments,
                       predictor=predictor)
    if model.observation_space != env.observation_space or model.action_space != env.action_space:
        raise ValueError(f"the policy in {path} was trained for observations {model.observation_space} and "
                         f"actions {model.action_space}; this env has {env.observation_space} and "
                         f"{env.action_space}")
    if record is None:
        norm = VecNormalize.load(str(path / LEGACY_NORM_FILE), env.venv)
        norm.training, norm.norm_reward = False, False
        normalize = norm.normalize_obs
    else:
        normalize = _normalizer(record["normalization"], env.observation_space.shape, path / POLICY_FILE)

    identifier = None
    if scale:
        from parachute_env.guidance import GuidanceController

        task_config = env.get_attr("config")[0]
        guidance = GuidanceController(task_config, **gains)
        identifier = WindIdentifier(task_config) if wind_features else None
    base, base_scale = (None, 0.0) if base_path is None else base_actor(base_path)[:2]
    smoothing = policy_base_smoothing(path)
    if smoothing:
        from .wrappers import SmoothedBase

        base = SmoothedBase(base, smoothing)
    repeat = 1 if record is None else int(whole_number(f"{path / POLICY_FILE}: action_repeat",
                                                       record.get("action_repeat", 1), 1))
    hold = {"height": None, "age": None, "action": None}  # per parachute, with action_repeat > 1
    npc = None
    if predictor is not None:
        from .predictor import PredictorCorrector
        from .wrappers import predictor_columns, predictor_settings, predictor_share

        # Its config is the env's it binds to (a footprint's chunk has its own limits on steps and positions).
        npc = PredictorCorrector(None, **predictor_settings(predictor), **gains)

    def policy(obs: np.ndarray) -> np.ndarray:
        obs = np.asarray(obs, dtype=np.float32)
        # Stateful with the identified wind: an observation higher than the last starts anew.
        seen, guided = (obs, obs) if identifier is None else identified(identifier, obs, moments)
        offset = None
        if npc is not None:
            npc.update(obs)
            seen, offset = predictor_columns(npc, seen), npc.offset
        if base is not None:
            b = np.clip(base(seen[:, :seen.shape[1] - moments]), -1.0, 1.0)  # the base reads no moments
            seen, offset = np.concatenate([seen, b.astype(seen.dtype)], axis=-1), base_scale * b
        action, _ = model.predict(normalize(seen), deterministic=True)
        action = np.asarray(action, dtype=np.float32)
        if repeat > 1:
            action = _held(hold, obs, action, repeat)
        if npc is not None:  # the correction flown on top of the predictor (and held in its next rollout)
            action = predictor_share(npc, predictor, guided, action, scale)
        if scale:
            action = residual_action(guidance, guided, action, scale, mode, offset)
        return action

    if npc is not None:
        # The predictor's rollouts start from the env's state: bind the policy to the env it flies
        # (agents.evaluation.evaluate does), as agents.planner.Planner.
        def bind(env):
            npc.bind(env)
            return policy

        policy.bind = bind
    return policy
