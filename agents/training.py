"""Stable-Baselines3 training on the batched physics of ParachuteGlide-v0 (importing it loads
Stable-Baselines3 and torch; :mod:`agents.policy_folder` reads a policy folder without them).

:func:`make_vec_env` stacks ``VecNormalize(VecMonitor(NativeVecEnvAdapter(native vector env)))``,
so every parallel parachute of a rollout is stepped in one compiled call. :func:`train` runs PPO or
SAC with periodic evaluation and checkpoints; :func:`save_policy` / :func:`load_policy` keep the
model and its observation-normalisation statistics together, and refuse a policy that does not fit
the env.
"""

from __future__ import annotations

import io
import json
import os
import pickle
import pathlib
import shutil
import sys
import tempfile
import zipfile
from typing import Any, Callable

import gymnasium as gym
import numpy as np
import torch
from stable_baselines3 import PPO, SAC
from stable_baselines3.common.buffers import ReplayBuffer, RolloutBuffer
from stable_baselines3.common.callbacks import CheckpointCallback, EvalCallback
from stable_baselines3.common.logger import HumanOutputFormat, Logger
from stable_baselines3.common.policies import ActorCriticPolicy
from stable_baselines3.common.type_aliases import TrainFreq, TrainFrequencyUnit
from stable_baselines3.common.vec_env import VecMonitor, VecNormalize
from stable_baselines3.sac.policies import SACPolicy

import parachute_env  # noqa: F401  (registers ParachuteGlide-v0)
from parachute_env.envs.task import REWARD_KEYS
from parachute_env.guidance import GuidanceController
from parachute_env.validate import finite_real, renamed, whole_number

from .estimation import WindEstimate
from .guidance import check_guidance_gains
from .policy_folder import (DEFAULT_POLICY, LEGACY_NORM_FILE, MODEL_FILE, POLICY_ENTRIES, POLICY_FILE, RESIDUAL_FILE,
                            SHIPPED_POLICIES, TARGET_KEYS, check_env_id, check_members, check_normalization,
                            check_policy_record, check_removed_devices, config_mismatch, covers_targets,
                            policy_frame, policy_guidance_gains, policy_predictor, policy_task,
                            policy_wind_estimate, read_json, residual_spec)
from .rollouts import NominalView
from .vec_adapter import NativeVecEnvAdapter
from .wind_id import WindIdentifier
from .wrappers import (RESIDUAL_MODES, ResidualGuidanceVector, _turn_predictor_columns, check_predictor,
                       check_residual_setup, estimate_columns, estimating_action, forecast_aim_action, forecast_frame,
                       identified, make_predictor, predictor_columns, predictor_share, residual_action)

__all__ = ["make_vec_env", "train", "save_policy", "load_policy", "policy_task", "config_mismatch", "landing_config",
           "policy_guidance_gains", "policy_predictor", "residual_spec", "check_env_id", "ALGOS", "DEFAULT_POLICY",
           "SHIPPED_POLICIES", "REWARD_KEYS", "TARGET_KEYS", "covers_targets", "residual_controller", "check_model_zip",
           "build_model", "zip_algo"]

ALGOS = ("ppo", "sac")
REWARDS = ("env", "landing")
#: What a failed end (attitude failure, divergence, time limit) costs under the landing reward (L).
LANDING_FAILURE_PENALTY = 10.0


def landing_config(effort_cost: float = 0.0) -> dict:
    """The env config keys of the landing objective the shipped policies train on: minus the miss
    in L at the end, minus LANDING_FAILURE_PENALTY more for an end other than a landing, minus
    ``effort_cost`` |action|^2 per step on the action the env flies."""
    return {"reward": "landing", "effort_cost": float(effort_cost), "failure_penalty": LANDING_FAILURE_PENALTY}


def make_vec_env(n_envs: int, seed: int, config: dict | None = None, *, env_id: str = "ParachuteGlide-v0",
                 training: bool = True, norm_reward: bool = True, residual_scale: float = 0.0,
                 residual_mode: str = "action", reward: str = "env", reward_effort_cost: float = 0.0,
                 gamma: float = 0.99, wind_features: bool = False, residual_cost: float = 0.0,
                 guidance_gains: dict | None = None, predictor: dict | None = None, frame: str = "earth",
                 wind_estimate: bool = False):
    """The SB3 training stack over ``n_envs`` batched parachutes, seeded (sub-env i: seed + i).
    ``residual_scale`` > 0 makes the agent's action a correction of the guidance baseline
    (``residual_mode`` "action": of its moments; "aim": of its aim point, in L); ``reward``
    "landing" trains on minus the miss distance at the end (the env's ``reward: "landing"`` mode,
    :func:`landing_config`) instead of the env's progress reward; ``gamma``
    is the discount of the returns whose spread VecNormalize divides the rewards by (the agent's);
    ``wind_features`` (a residual only) gives the guidance and the agent the identified wind
    (:class:`agents.wrappers.ResidualGuidanceVector`, :mod:`agents.wind_id`); ``residual_cost`` (a
    residual only) charges the agent's squared action per control step
    (:class:`agents.wrappers.ResidualGuidance`); ``guidance_gains`` (a residual only) overrides gains
    of the guidance it corrects; ``predictor`` (an aim residual with ``wind_features``) makes the
    guidance corrected the predictor-corrector with these settings (:mod:`agents.predictor`: the
    oracle, or the deployable one with ``deployable``); ``frame`` (a residual only) the axes the
    agent sees and aims in (:data:`agents.wrappers.FRAMES`); ``wind_estimate`` (a residual only)
    gives the agent the filtered wind departure (:class:`agents.estimation.WindEstimate`)."""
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
    if wind_features and not residual_scale:
        raise ValueError("wind_features needs a residual policy (residual_scale > 0)")
    if finite_real("residual_cost", residual_cost, nonneg=True) and not residual_scale:
        raise ValueError("residual_cost needs a residual policy (residual_scale > 0)")
    gains = check_guidance_gains(guidance_gains)
    if gains and not residual_scale:
        raise ValueError("guidance_gains needs a residual policy (residual_scale > 0)")
    spec = check_predictor(predictor)
    check_residual_setup(residual_mode, wind_features, spec, frame, wind_estimate, residual_scale)
    venv = gym.make_vec(env_id, num_envs=int(n_envs), vectorization_mode="vector_entry_point", config=cfg)
    if residual_scale:
        venv = ResidualGuidanceVector(venv, residual_scale, residual_mode, wind_features=wind_features,
                                      residual_cost=residual_cost, guidance_gains=gains, predictor=spec, frame=frame,
                                      wind_estimate=wind_estimate)
    env = NativeVecEnvAdapter(venv)
    env.seed(int(seed))
    return VecNormalize(VecMonitor(env), norm_obs=True, norm_reward=norm_reward and training, training=training,
                        gamma=float(gamma))


#: What ``train(recipe, ...)`` takes besides the recipe: how the run goes, not what it trains.
RECIPE_RUN_OPTIONS = ("seed", "out_dir", "eval_freq", "n_eval_episodes", "checkpoint_freq", "tensorboard",
                      "progress_bar", "verbose", "init_policy")


def _train_recipe(recipe, given: dict):
    """:func:`train` of a recipe: the recipe's keywords, ``given``'s run options (those that differ
    from train's defaults; a set-up keyword that differs is refused)."""
    import inspect

    defaults = {k: p.default for k, p in inspect.signature(train).parameters.items()}
    fixed = sorted(k for k, v in given.items() if k not in RECIPE_RUN_OPTIONS and v != defaults[k])
    if fixed:
        raise TypeError(f"train(recipe, ...) takes the run's set-up from the recipe {recipe.name!r}: {fixed} "
                        "are recipe fields (change them with recipe.override({...})); the run options are "
                        f"{', '.join(RECIPE_RUN_OPTIONS)}")
    options = {k: given[k] for k in RECIPE_RUN_OPTIONS[2:] if given[k] != defaults[k]}
    return train(**recipe.train_kwargs(seed=given["seed"], out_dir=given["out_dir"], **options))


@renamed(eval_episodes="n_eval_episodes")
def train(algo: str = "ppo", total_timesteps: int = 200_000, *, n_envs: int = 64, seed: int = 0,
          env_id: str = "ParachuteGlide-v0", config: dict | None = None, hyperparams: dict[str, Any] | None = None,
          out_dir=None, eval_freq: int = 0, n_eval_episodes: int = 64, checkpoint_freq: int = 0,
          tensorboard: str | None = None, progress_bar: bool = False, verbose: int = 0, residual_scale: float = 0.0,
          residual_mode: str = "action", reward: str = "env", reward_effort_cost: float = 0.0,
          wind_features: bool = False, init_policy=None, residual_cost: float = 0.0,
          guidance_gains: dict | None = None, predictor: dict | None = None, frame: str = "earth",
          wind_estimate: bool = False):
    """Train a PPO or SAC policy; returns (model, training VecNormalize).

    ``train(recipe, seed=S, out_dir=D)``: ``algo`` may be a recipe (:class:`agents.recipes.Recipe`,
    from :func:`agents.recipes.load_recipe`), which sets every keyword of the run's set-up; then
    only the run options may be given (``seed``, ``out_dir``, ``eval_freq``, ``n_eval_episodes``,
    ``checkpoint_freq``, ``tensorboard``, ``progress_bar``, ``verbose``, ``init_policy``), and a
    recipe field passed as a keyword is a TypeError (``recipe.override({...})`` changes a field).
    The keywords below are the engine the recipe fills in. :func:`agents.recipes.train_recipe`
    also writes the policy folder.

    ``eval_freq`` and ``checkpoint_freq`` count environment steps (0: off); ``n_eval_episodes``
    (``eval_episodes``, its old name, is deprecated) episodes per evaluation, from seed
    ``seed + 10**6`` on, apart from the training ones; evaluations and checkpoints write to ``out_dir``.

    ``init_policy``: a policy folder (:func:`save_policy`) whose weights start the training
    (fine-tuning). It must have this algorithm, the same network and residual set-up; its
    observation statistics are kept (given a count of 1e12, so the running update leaves them in
    place). A ``log_std_init`` in the hyper-parameters' ``policy_kwargs`` overrides its exploration
    spread.

    ``residual_cost``: the training reward's charge per unit of the agent's squared action and
    control step (:class:`agents.wrappers.ResidualGuidance`), a regulariser toward the baseline.

    ``guidance_gains``: overrides of the gains of the guidance a residual corrects (e.g.
    :data:`parachute_env.guidance.TURN_AROUND_GAINS`); save with ``save_policy(..., guidance_gains=...)``.

    ``predictor``: the guidance a residual corrects is the predictor-corrector with these settings
    (:mod:`agents.predictor`: the oracle, or the deployable one with ``deployable``); save with
    ``save_policy(..., predictor=...)``.

    ``frame``: the axes a residual agent sees and aims in (:data:`agents.wrappers.FRAMES`; save
    with ``save_policy(..., frame=...)``); ``wind_estimate``: the agent sees the filtered wind
    departure (:class:`agents.estimation.WindEstimate`; ``save_policy(..., wind_estimate=True)``).
    """
    if not isinstance(algo, str) and hasattr(algo, "train_kwargs"):  # a recipe
        return _train_recipe(algo, {k: v for k, v in locals().items() if k != "algo"})
    if algo not in ALGOS:
        raise ValueError(f"algo must be one of {ALGOS}, got {algo!r}")
    whole_number("total_timesteps", total_timesteps, 1)
    stack = dict(env_id=env_id, residual_scale=residual_scale, residual_mode=residual_mode, reward=reward,
                 reward_effort_cost=reward_effort_cost, gamma=(hyperparams or {}).get("gamma", 0.99),
                 wind_features=wind_features, guidance_gains=guidance_gains, predictor=predictor, frame=frame,
                 wind_estimate=wind_estimate)
    # The evaluation env below is built without residual_cost: it reports the task's own return.
    env = make_vec_env(n_envs, seed, config, residual_cost=residual_cost, **stack)
    cls = PPO if algo == "ppo" else SAC
    kwargs = dict(hyperparams or {})
    model = cls("MlpPolicy", env, seed=seed, device="cpu", tensorboard_log=tensorboard, verbose=verbose, **kwargs)
    if tensorboard is None:
        # Without a log folder SB3's default logger makes an empty one per run ($SB3_LOGDIR, else
        # the temp dir's SB3-<date>): log what verbose asks for to stdout, and write nothing.
        model.set_logger(Logger(folder=None, output_formats=[HumanOutputFormat(sys.stdout)] if verbose else []))
    if init_policy is not None:
        _start_from(model, env, init_policy, algo, residual_scale, residual_mode, wind_features,
                    (kwargs.get("policy_kwargs") or {}).get("log_std_init"), check_guidance_gains(guidance_gains),
                    check_predictor(predictor), frame, wind_estimate)
    callbacks = []
    out = pathlib.Path(out_dir) if out_dir is not None else None
    if eval_freq:
        eval_env = make_vec_env(min(int(n_eval_episodes), 256), seed + 10**6, config, training=False, **stack)
        callbacks.append(EvalCallback(eval_env, n_eval_episodes=int(n_eval_episodes),
                                      eval_freq=max(1, int(eval_freq) // int(n_envs)),
                                      best_model_save_path=str(out) if out else None,
                                      log_path=str(out) if out else None, deterministic=True, verbose=verbose))
    if checkpoint_freq and out is not None:
        callbacks.append(CheckpointCallback(save_freq=max(1, int(checkpoint_freq) // int(n_envs)),
                                            save_path=str(out / "checkpoints"), name_prefix=algo,
                                            save_vecnormalize=True))
    model.learn(int(total_timesteps), callback=callbacks or None, progress_bar=progress_bar)
    return model, env


def _normalizer(stats: dict, shape: tuple, where) -> Callable[[np.ndarray], np.ndarray]:
    """VecNormalize's observation normalisation from the numbers of a ``policy.json``
    (``normalization``): ``clip((obs - mean) / sqrt(var + epsilon), -clip_obs, clip_obs)`` as
    float32, or the observations as they are when ``norm_obs`` is off; ValueError naming ``where``
    when the statistics do not have the observations' ``shape`` or are not statistics
    (:func:`agents.policy_folder.check_normalization`)."""
    check_normalization(stats, where)
    mean, var = np.asarray(stats["obs_mean"], np.float64), np.asarray(stats["obs_var"], np.float64)
    if mean.shape != tuple(shape) or var.shape != tuple(shape):
        raise ValueError(f"{where}: the normalisation statistics have shape {mean.shape}, the observations {tuple(shape)}")
    clip, eps = float(stats["clip_obs"]), float(stats["epsilon"])
    if not bool(stats["norm_obs"]):
        return lambda obs: np.asarray(obs, np.float32)
    scale = np.sqrt(var + eps)
    return lambda obs: np.clip((np.asarray(obs, np.float64) - mean) / scale, -clip, clip).astype(np.float32)


def _start_from(model, env, path, algo, residual_scale, residual_mode, wind_features, log_std_init,
                guidance_gains: dict | None = None, predictor: dict | None = None, frame: str = "earth",
                wind_estimate: bool = False) -> None:
    """Load the weights and observation statistics of the policy folder ``path`` into ``model`` and
    ``env`` (see :func:`train`'s ``init_policy``); ValueError naming what does not fit."""
    path = pathlib.Path(path)
    if not (path / POLICY_FILE).is_file() or not (path / MODEL_FILE).is_file():
        raise ValueError(f"init_policy {path} is not a policy folder (no {POLICY_FILE} or {MODEL_FILE})")
    check_members(path)
    check_removed_devices(path)
    record = check_policy_record(read_json(path / POLICY_FILE, "the policy record"), path / POLICY_FILE, ALGOS)
    if record.get("algo") != algo:
        raise ValueError(f"init_policy {path} is a {record.get('algo')} policy, this run trains {algo}")
    theirs = residual_spec(path)
    ours = (float(residual_scale), residual_mode if residual_scale else "action", bool(wind_features))
    if theirs != ours:
        raise ValueError(f"init_policy {path} has residual (scale, mode, wind_features) {theirs}, this run {ours}")
    their_gains = policy_guidance_gains(path)
    if their_gains != (guidance_gains or {}):
        raise ValueError(f"init_policy {path} corrects the guidance with gains {their_gains}, this run {guidance_gains or {}}")
    if policy_predictor(path) != predictor:  # its predictor columns, and the aim it corrects, would differ
        raise ValueError(f"init_policy {path} corrects the predictor-corrector {policy_predictor(path)}, this run "
                         f"{predictor} (--predictor)")
    if policy_frame(path) != frame:
        raise ValueError(f"init_policy {path} sees and aims in the {policy_frame(path)!r} frame, this run {frame!r}")
    if policy_wind_estimate(path) != bool(wind_estimate):
        raise ValueError(f"init_policy {path} has wind_estimate {policy_wind_estimate(path)}, this run {wind_estimate}")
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
    path = pathlib.Path(path)
    if path.exists():
        if not path.is_dir():
            raise ValueError(f"policy folder {path} exists and is not a folder")
        other = sorted(p.name for p in path.iterdir() if p.name not in POLICY_ENTRIES)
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
    path = check_policy_out(path)
    return pathlib.Path(tempfile.mkdtemp(prefix=f".{path.name}.partial-", dir=path.resolve().parent))


def replace_folder(staging, path) -> pathlib.Path:
    """Put the complete folder ``staging`` in the place of ``path``: renames only, so ``path`` is
    always either its old whole self or the new one (if the process dies between the two renames,
    ``path`` is missing and its old contents wait beside it in a hidden ``.NAME.old-*`` folder)."""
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
                guidance_gains: dict | None = None, predictor: dict | None = None,
                frame: str = "earth", wind_estimate: bool = False) -> pathlib.Path:
    """Write the policy folder ``path`` whole: ``model.zip``, ``policy.json`` (the algorithm, the
    spaces and the observation-normalisation statistics, as numbers), ``residual.json`` (for a
    policy that flies the env bare ``{"residual_scale": 0.0}``; for a residual policy its scale and
    mode, its ``guidance_gains`` where it corrects a guidance with other gains, and ``predictor``
    where the guidance corrected is the predictor-corrector (:mod:`agents.predictor`: the oracle,
    or the deployable one with ``deployable``), ``frame`` where the agent sees and aims in the told
    forecast's axes (absent: the earth's), ``wind_estimate`` where it sees the filtered wind
    departure, ``train_args.json`` from ``train_args``, and the
    contents of the folder ``logs`` (the evaluation log and checkpoints :func:`train` wrote there),
    which is moved in.

    Everything goes to a fresh folder beside ``path``, which then replaces ``path`` (renames only):
    a reader finds the old policy or the new one, never a mix, and nothing of an older policy saved
    to ``path`` (its residual.json, its evaluations.npz) survives. ``path`` must not exist or hold
    only what a policy folder holds (:data:`agents.policy_folder.POLICY_ENTRIES`), else ValueError.
    """
    if residual_scale:
        finite_real("residual_scale", residual_scale, positive=True)
        if residual_mode not in RESIDUAL_MODES:
            raise ValueError(f"residual_mode must be one of {RESIDUAL_MODES}, got {residual_mode!r}")
    spec_predictor = check_predictor(predictor)
    if spec_predictor is not None and not residual_scale:
        raise ValueError("predictor: the predictor-corrector's guidance is corrected by a residual agent")
    check_residual_setup(residual_mode, wind_features, spec_predictor, frame, wind_estimate, residual_scale)
    record = policy_record(model, vecnorm)
    staging = staging_folder(path)
    try:
        if logs is not None:
            for entry in sorted(pathlib.Path(logs).iterdir()):
                shutil.move(str(entry), str(staging / entry.name))
        model.save(staging / MODEL_FILE)
        (staging / POLICY_FILE).write_text(json.dumps(record, indent=1))
        # Always: a folder without it is refused (policy_folder.residual_spec), bare or not.
        spec = {"residual_scale": 0.0}
        if residual_scale:
            spec = {"residual_scale": float(residual_scale), "residual_mode": residual_mode}
            if wind_features:
                spec["wind_features"] = True
            gains = check_guidance_gains(guidance_gains)
            if gains:
                spec["guidance_gains"] = gains
            if spec_predictor is not None:
                spec["predictor"] = spec_predictor
            if frame != "earth":
                spec["frame"] = frame
            if wind_estimate:
                spec["wind_estimate"] = True
        (staging / RESIDUAL_FILE).write_text(json.dumps(spec))
        if train_args is not None:
            (staging / "train_args.json").write_text(json.dumps(train_args, indent=2))
        replace_folder(staging, path)
    except BaseException:
        shutil.rmtree(staging, ignore_errors=True)
        raise
    return pathlib.Path(path)


#: The policy class of each algorithm, as SB3's zip names it, and the default hidden layers
#: (SB3's: PPO's MlpPolicy 64-64, SAC's 256-256) with the weights that hold each network's layers.
_NETS = {"ppo": ("ActorCriticPolicy", [64, 64], {"pi": "mlp_extractor.policy_net", "vf": "mlp_extractor.value_net"}),
         "sac": ("SACPolicy", [256, 256], {"pi": "actor.latent_pi", "qf": "critic.qf0"})}


def _zip_data(file) -> dict:
    try:
        with zipfile.ZipFile(file) as archive:
            return json.loads(archive.read("data"))
    except (OSError, KeyError, ValueError, zipfile.BadZipFile) as exc:
        raise ValueError(f"{file} is not a Stable-Baselines3 model ({exc})") from None


def zip_algo(file, data: dict | None = None) -> str | None:
    """The algorithm (one of ALGOS) whose policy class SB3's zip ``file`` names, read from the zip's
    ``data`` without unpickling it; None for another class."""
    data = _zip_data(file) if data is None else data
    cls = data.get("policy_class")
    init = str(cls.get("__init__", "")) if isinstance(cls, dict) else ""
    for algo, (name, _, _) in _NETS.items():
        if init.startswith(f"<function {name}.__init__"):
            return algo
    return None


def check_model_zip(file, algo: str, n_obs: int, n_act: int, where=None) -> dict:
    """Check SB3's zip ``file`` against what its record says, before any network is built: its
    policy class is ``algo``'s, and the layers of its saved weights (``policy.pth``, read as tensors
    only) are those its ``policy_kwargs`` (``net_arch``) would build, from ``n_obs`` observations
    to ``n_act`` actions. ValueError naming the file and the field; returns the zip's ``data``."""
    where = where or file
    data = _zip_data(file)
    theirs = zip_algo(file, data)
    if theirs != algo:
        raise ValueError(f"{where}: algo is {algo!r} but {file} holds a {theirs or 'another'} model "
                         f"(policy_class {str((data.get('policy_class') or {}).get('__init__', '?'))[:60]})")
    kwargs = data.get("policy_kwargs") or {}
    if not isinstance(kwargs, dict):
        raise ValueError(f"{file}: data: policy_kwargs must be an object, got {kwargs!r}")
    name, default, nets = _NETS[algo]
    arch = kwargs.get("net_arch", default)
    arch = default if arch is None else arch
    want = {k: arch.get(k, []) for k in nets} if isinstance(arch, dict) else {k: arch for k in nets}
    if not all(isinstance(v, list) and all(isinstance(x, int) and not isinstance(x, bool) and x > 0 for x in v)
               for v in want.values()):
        raise ValueError(f"{file}: data: policy_kwargs.net_arch must be a list of layer widths (or pi/{'/'.join(nets)}),"
                         f" got {arch!r}")
    try:
        with zipfile.ZipFile(file) as archive, archive.open("policy.pth") as f:
            weights = torch.load(io.BytesIO(f.read()), map_location="cpu", weights_only=True)
    except (OSError, KeyError, RuntimeError, zipfile.BadZipFile, pickle.UnpicklingError) as exc:
        raise ValueError(f"{file}: policy.pth is not a state dict of tensors ({exc})") from None
    for net, prefix in nets.items():
        layers = sorted((int(k[len(prefix) + 1:].split(".")[0]), tuple(v.shape)) for k, v in weights.items()
                        if k.startswith(prefix + ".") and k.endswith(".weight"))
        widths = [shape[0] for _, shape in layers]
        if net == "qf":  # SAC's critic holds its output layer (one Q value) in the same Sequential
            widths = widths[:-1] if widths and widths[-1] == 1 else widths + ["no Q output"]
        if widths != want[net]:
            raise ValueError(f"{file}: data: policy_kwargs.net_arch builds {net} layers {want[net]}, its weights "
                             f"(policy.pth, {prefix}) have {widths}")
        n_in = n_obs + n_act if net == "qf" else n_obs  # SAC's critic reads the action too
        if layers and layers[0][1][1] != n_in:
            raise ValueError(f"{file}: its {net} network reads {layers[0][1][1]} inputs, the record's spaces give {n_in}")
    out = weights.get("action_net.weight" if algo == "ppo" else "actor.mu.weight")
    if out is None or out.shape[0] != n_act:
        raise ValueError(f"{file}: its actor's output ({None if out is None else out.shape[0]}) is not the "
                         f"record's {n_act} actions")
    return data


def _load_model_safely(file, record: dict):
    """The SB3 model in ``file`` without unpickling anything. SB3's own ``load`` reads the weights with
    ``torch.load(weights_only=True)`` but cloudpickle-loads every entry of the zip's ``data`` JSON
    marked ``:serialized:`` (the policy class, the spaces, the schedules, buffers); here every such
    entry is replaced (SB3's ``custom_objects``) by its value rebuilt from ``record``, by a
    placeholder where only training uses it (schedules, buffer classes, train_freq: a loaded
    policy is for inference, not for resuming training), or by None. The zip is checked against the
    record first (:func:`check_model_zip`): nothing is built from a zip that does not fit."""
    algo = record.get("algo")
    if algo not in ALGOS:
        raise ValueError(f"{file.parent / POLICY_FILE}: algo must be one of {ALGOS}, got {algo!r}")
    data = check_model_zip(file, algo, len(record["observation_space"]["low"]), len(record["action_space"]["low"]),
                           where=file.parent / POLICY_FILE)
    return build_model(file, algo, data, _box(record["observation_space"]), _box(record["action_space"]))


def build_model(file, algo: str, data: dict, observation_space, action_space):
    """The SB3 ``algo`` model of the zip ``file`` (its ``data`` read already, checked by
    :func:`check_model_zip`) with these spaces, unpickling nothing (:func:`_load_model_safely`)."""
    constant = lambda _progress: 0.0  # noqa: E731  (schedules: training only)
    known = {"policy_class": ActorCriticPolicy if algo == "ppo" else SACPolicy,
             "observation_space": observation_space, "action_space": action_space,
             "lr_schedule": constant, "learning_rate": constant, "clip_range": constant,
             "rollout_buffer_class": RolloutBuffer,
             "replay_buffer_class": ReplayBuffer, "train_freq": TrainFreq(1, TrainFrequencyUnit.STEP)}
    custom = {k: known.get(k) for k, v in data.items() if isinstance(v, dict) and ":serialized:" in v}
    if algo == "ppo":
        return PPO.load(file, device="cpu", custom_objects=custom)
    # n-step returns are a training setting whose buffer the placeholder class does not take.
    return SAC.load(file, device="cpu", custom_objects=custom, n_steps=1, replay_buffer_kwargs={})


def _load_model_trusted(file):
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
    ``parachute-glide convert-policy`` rewrites it in the safe format.

    Raises FileNotFoundError naming the missing file, and ValueError when the policy's spaces do not
    fit the env. (Whether the policy was trained for this task is :func:`config_mismatch`.)
    """
    path = pathlib.Path(path)
    if not (path / MODEL_FILE).is_file():
        raise FileNotFoundError(f"policy folder {path} has no {MODEL_FILE}: train one with parachute-glide train")
    check_members(path)
    if not (path / POLICY_FILE).is_file() and (path / LEGACY_NORM_FILE).is_file() and not trusted:
        raise ValueError(f"policy folder {path} keeps its statistics in {LEGACY_NORM_FILE}, a pickle, which can "
                         "run arbitrary code when loaded: if you trust the folder, load it with trusted=True or "
                         "convert it once with parachute-glide convert-policy")
    check_removed_devices(path)
    scale, mode, wind_features = residual_spec(path)  # refused before any model where it cannot be told
    gains = policy_guidance_gains(path)
    frame = policy_frame(path)
    estimate = policy_wind_estimate(path)
    predictor = policy_predictor(path)
    if (path / POLICY_FILE).is_file():
        record = check_policy_record(read_json(path / POLICY_FILE, "the policy record"), path / POLICY_FILE, ALGOS)
        model = _load_model_safely(path / MODEL_FILE, record)
    elif (path / LEGACY_NORM_FILE).is_file():
        record = None
        model = _load_model_trusted(path / MODEL_FILE)
    else:
        raise FileNotFoundError(f"policy folder {path} has no {POLICY_FILE}: train one with parachute-glide train")
    env = make_vec_env(1, 0, config, env_id=env_id, training=False, residual_scale=scale, residual_mode=mode,
                       wind_features=wind_features, guidance_gains=gains, predictor=predictor, frame=frame,
                       wind_estimate=estimate)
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
    task_config = env.get_attr("config")[0]
    env.close()
    return residual_controller(lambda x: model.predict(x, deterministic=True)[0], normalize, task_config,
                               scale=scale, mode=mode, wind_features=wind_features, guidance_gains=gains,
                               predictor=predictor, frame=frame, wind_estimate=estimate)


def residual_controller(act: Callable[[np.ndarray], np.ndarray], normalize: Callable[[np.ndarray], np.ndarray],
                        task_config: dict, *, scale: float = 0.0, mode: str = "action", wind_features: bool = False,
                        guidance_gains: dict | None = None, predictor: dict | None = None, frame: str = "earth",
                        wind_estimate: bool = False) -> Callable[[np.ndarray], np.ndarray]:
    """The batched controller ``obs (N, 14) -> env actions (N, 2)`` of a trained network ``act``
    (normalised agent observations -> the agent's actions, deterministic) flown as it was trained:
    the agent's observations as :class:`agents.wrappers.ResidualGuidance` with these settings made
    them (the identified wind's columns, the predictor's), normalised by ``normalize``, and its
    actions turned into the env's (a correction of the guidance of ``task_config`` with
    ``guidance_gains`` when ``scale`` > 0; the env's action itself at 0). Whatever library trained
    ``act``, it flies through here (:func:`agents.load_policy`). ``frame`` "forecast": the agent
    sees and aims in the axes of the told wind direction (:func:`agents.wrappers.forecast_frame`),
    which ``policy.on_reset(info)`` takes at each reset as the guidance does; ``wind_estimate``:
    the agent's observation ends with the filtered wind departure
    (:class:`agents.estimation.WindEstimate`, restarted by ``policy.on_reset``)."""
    gains = guidance_gains or {}
    predictor = check_predictor(predictor)  # its defaults filled in, as the training wrapper's
    estimating = bool(predictor is not None and predictor.get("estimating"))
    check_residual_setup(mode, wind_features, predictor if scale else None, frame, wind_estimate, scale)
    estimate = {"filter": None, "told": None}  # made at the first batch (its size), restarted at resets
    identifier = guidance = None
    if scale:
        guidance = GuidanceController(task_config, **gains)
        identifier = WindIdentifier(task_config) if wind_features else None
    npc = None
    if predictor is not None:
        # Its config is the env's it binds to (a footprint's chunk has its own limits on steps and positions).
        npc = make_predictor(predictor, None, gains)
        if not npc.privileged:
            # Flown unbound (a loop of one's own), its nominal task is the policy's: bound to it here.
            # bind(env) takes the env's public config instead (a footprint chunk's own limits).
            npc.bind(NominalView(task_config))

    def policy(obs: np.ndarray) -> np.ndarray:
        obs = np.asarray(obs, dtype=np.float32)
        # Stateful with the identified wind: an observation higher than the last starts anew.
        seen, guided = (obs, obs) if identifier is None else identified(identifier, obs)
        offset = None
        if npc is not None:
            ahead = npc.update(obs)
            if estimating:
                guided = ahead  # the field controller's estimates, predicted to where the command acts
            seen, offset = predictor_columns(npc, seen), npc.offset
            if frame == "forecast":
                seen = _turn_predictor_columns(seen, guidance.wind_direction)
        if wind_estimate:
            if estimate["filter"] is None or estimate["filter"].n != len(obs):
                estimate["filter"] = WindEstimate(task_config, len(obs))
                if estimate["told"] is not None and np.shape(estimate["told"].get("wind_forecast"))[:1] == (len(obs),):
                    estimate["filter"].restart(estimate["told"])
            seen = estimate_columns(estimate["filter"], obs, seen, guidance.wind_direction, frame)
        if frame == "forecast":
            seen = forecast_frame(seen, guidance.wind_direction)
        action = np.asarray(act(normalize(seen)), dtype=np.float32)
        if estimating:  # the field controller's aim, corrected (and held in its rollouts)
            return estimating_action(npc, predictor, guided, action, scale, frame, guidance.wind_direction, False)
        if frame == "forecast" and mode == "aim":  # aimed in the told wind's axes
            return forecast_aim_action(guidance, guided, action, scale, mode)
        if npc is not None:  # the correction flown on top of the predictor (and held in its next rollout)
            action = predictor_share(npc, predictor, guided, action, scale)
        if scale:
            action = residual_action(guidance, guided, action, scale, mode, offset)
        return action

    if npc is not None:
        # The oracle predictor's rollouts start from the env's state: bind the policy to the env it
        # flies (agents.evaluation.evaluate does), as agents.planner.OraclePlanner; the deployable one
        # takes the env's public config as its nominal task, and the reset info's forecast.
        def bind(env):
            npc.bind(env)
            return policy

        policy.bind = bind
        policy.privileged = npc.privileged  # an oracle where its predictor rolls out the simulator's true state
    def on_reset(info=None, rows=None):
        """Take the told forecasts of a reset (the wind directions the guidance flies, the
        deployable predictor's forecasts)."""
        if guidance is not None:
            guidance.on_reset(info, rows)
        if wind_estimate:
            if estimate["filter"] is None:
                estimate["told"] = info  # taken when the first batch makes the filter
            else:
                estimate["filter"].restart(info, rows)
        if hasattr(npc, "on_reset"):
            npc.on_reset(info, rows)

    policy.on_reset = on_reset
    return policy
