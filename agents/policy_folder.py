"""Reading a policy folder without loading its model: what it was trained on and how it flies.

A policy folder (written by :func:`agents.training.save_policy`) holds ``model.zip``,
``policy.json`` (the spaces and the observation statistics), ``residual.json`` for a residual
policy and ``train_args.json`` (its recipe). Everything here reads those JSON files only, so it
needs neither Stable-Baselines3 nor torch (:mod:`agents.steering` checks a footprint's policy on
the client with it); :func:`agents.training.load_policy` builds the flying policy.
"""

from __future__ import annotations

import ast
import json
import pathlib

import parachute_env
from parachute_env.envs.presets import preset_config
from parachute_env.envs.task import REWARD_KEYS, make_config, task_differences

from .guidance import check_guidance_gains
from .wrappers import RESIDUAL_MODES, check_predictor

__all__ = ["DEFAULT_POLICY", "SHIPPED_POLICIES", "MODEL_FILE", "POLICY_FILE", "TARGET_KEYS", "REMOVED_DEVICES",
           "check_env_id", "check_removed_devices", "config_mismatch", "covers_targets", "policy_guidance_gains",
           "policy_predictor", "policy_task", "residual_spec"]

MODEL_FILE, POLICY_FILE = "model.zip", "policy.json"
#: The pickle of SB3's VecNormalize that older policy folders hold instead of POLICY_FILE: trusted-only.
LEGACY_NORM_FILE = "vecnormalize.pkl"
#: What a policy folder may hold (save_policy replaces only a folder of these).
POLICY_ENTRIES = frozenset({MODEL_FILE, POLICY_FILE, LEGACY_NORM_FILE, "residual.json", "train_args.json",
                            "evaluations.npz", "best_model.zip", "checkpoints"})
_POLICIES = pathlib.Path(__file__).resolve().parent / "policies"
#: The shipped policy of ParachuteGlide-v0, the one the evaluator flies by default (its
#: train_args.json says how it was trained).
DEFAULT_POLICY = _POLICIES / "runs" / "v0Wide-ppo-s100000"
#: The shipped policy of each task (one per preset), each folder's train_args.json its recipe; the
#: folders ``runs/<recipe>-ppo-s<seed>`` beside each are the five seeds of its recipe (the first one,
#: seed 100000, the shipped policy itself). The v0 and Unstable policies were fine-tuned on wider
#: targets (0.9 R, density "radius"; their train_args.json): they hold on the neighbours of their
#: task (:data:`agents.evaluation.NEIGHBOURS`) where the runs they started from did not.
SHIPPED_POLICIES = {
    "ParachuteGlide-v0": DEFAULT_POLICY,
    # A residual on the turn-around guidance (guidance_gains, parachute_env.guidance.TURN_AROUND_GAINS).
    "ParachuteGlideCalm-v0": _POLICIES / "runs" / "CalmTurn-ppo-s100000",
    # Reads the identified wind (wind_features, agents.wind_id) and corrects the predictor-corrector
    # guidance (predictor, agents.predictor: the aim point corrected by one model rollout per step;
    # the loaded policy binds to the env it flies).
    "ParachuteGlideGusty-v0": _POLICIES / "runs" / "GustyPred-ppo-s100000",
    "ParachuteGlideLargeTilt-v0": _POLICIES / "ppo-largetilt",
    "ParachuteGlideUnstable-v0": _POLICIES / "runs" / "UnstableWide-ppo-s100000",
}

#: The config keys that say only where an episode's target is drawn (config_mismatch).
TARGET_KEYS = ("target_radius", "target_density", "target_reachable")

#: What older policy folders may ask for that this release no longer has: research devices, removed
#: (the last commit holding them is :data:`REMOVED_IN`). The key of residual.json (or policy.json,
#: for ``action_repeat``), and what it was.
REMOVED_DEVICES = {"base": "a frozen base policy", "base_smoothing": "base smoothing",
                   "wind_moments": "wind moments", "action_repeat": "action repeat"}
#: The commit on main that last held the removed research devices.
REMOVED_IN = "7ada5ea"


def _residual(path) -> dict:
    """The residual.json of the policy folder ``path`` ({} without one)."""
    file = pathlib.Path(path) / "residual.json"
    return json.loads(file.read_text()) if file.is_file() else {}


def check_removed_devices(path) -> None:
    """ValueError if the policy folder ``path`` asks for a research device removed in this release
    (:data:`REMOVED_DEVICES`: a frozen base policy, base smoothing, wind moments, action repeat)."""
    path = pathlib.Path(path)
    asked = {k: v for k, v in _residual(path).items() if k in REMOVED_DEVICES and v}
    record = path / POLICY_FILE
    if record.is_file():
        repeat = json.loads(record.read_text()).get("action_repeat", 1)
        if repeat not in (1, None):
            asked["action_repeat"] = repeat
    if asked:
        what = ", ".join(f"{REMOVED_DEVICES[k]} ({k}: {v!r})" for k, v in asked.items())
        raise ValueError(f"policy folder {path} asks for {what}: a research device removed in this release (the "
                         f"last commit holding it is {REMOVED_IN}); this release cannot fly the policy")


def check_env_id(env_id: str) -> str:
    """``env_id`` if it is one of parachute_env.ENV_IDS, else a ValueError naming it."""
    if env_id not in parachute_env.ENV_IDS:
        raise ValueError(f"unknown env id {env_id!r}; registered: {list(parachute_env.ENV_IDS)}")
    return env_id


def residual_spec(path) -> tuple[float, str, bool]:
    """(residual_scale, residual_mode, wind_features) of the policy folder ``path``, from its
    ``residual.json``; (0.0, "action", False) for a policy without a residual."""
    file = pathlib.Path(path) / "residual.json"
    if not file.is_file():
        return 0.0, "action", False
    spec = json.loads(file.read_text())
    mode = spec.get("residual_mode", "action")
    if mode not in RESIDUAL_MODES:
        raise ValueError(f"{file}: residual_mode must be one of {RESIDUAL_MODES}, got {mode!r}")
    return float(spec["residual_scale"]), mode, bool(spec.get("wind_features", False))


def policy_predictor(path) -> dict | None:
    """The predictor-corrector settings (:class:`agents.predictor.PredictorCorrector`) whose guidance
    the policy folder ``path`` corrects, from its ``residual.json``; None without."""
    try:
        return check_predictor(_residual(path).get("predictor"))
    except ValueError as err:
        raise ValueError(f"{pathlib.Path(path) / 'residual.json'}: {err}") from None


def policy_guidance_gains(path) -> dict:
    """The guidance gains (overrides of :class:`parachute_env.guidance.GuidanceGains`) that the
    residual policy folder ``path`` corrects, from its ``residual.json``; {} for the default law."""
    try:
        return check_guidance_gains(_residual(path).get("guidance_gains"))
    except ValueError as exc:
        raise ValueError(f"{pathlib.Path(path) / 'residual.json'}: {exc}") from None


def policy_task(path) -> tuple[str, dict]:
    """The env id and the env config overrides of the task a policy folder was trained on (its
    ``train_args.json``; a folder without one counts as ParachuteGlide-v0 with no overrides). The
    keys that shape only the reward (REWARD_KEYS) are left out: they belong to its training (where
    ``--reward landing`` set the reward mode some of them need), not to the task it flies."""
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
    trained_id, trained_cfg = policy_task(path)
    a = make_config(preset_config(check_env_id(trained_id), trained_cfg))
    b = make_config(preset_config(check_env_id(env_id), config))
    differ = task_differences(a, b)
    if covers_targets(a, b):
        differ = [k for k in differ if k not in TARGET_KEYS]
    return differ
