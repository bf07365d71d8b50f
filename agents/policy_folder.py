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
import math
import pathlib

import parachute_env
from parachute_env.envs.presets import preset_config
from parachute_env.envs.task import REWARD_KEYS, make_config, task_differences

from .guidance import check_guidance_gains
from .wrappers import FRAMES, RESIDUAL_MODES, check_predictor, check_residual_setup

__all__ = ["DEFAULT_POLICY", "SHIPPED_POLICIES", "MODEL_FILE", "POLICY_FILE", "RESIDUAL_FILE", "TARGET_KEYS",
           "REMOVED_DEVICES", "NORMALIZATION_KEYS", "check_env_id", "check_members", "check_normalization",
           "check_policy_record", "check_removed_devices", "check_residual_record", "config_mismatch", "covers_targets",
           "policy_frame", "policy_guidance_gains", "policy_predictor", "policy_task", "policy_wind_estimate", "read_json",
           "residual_spec", "task_mismatch"]

MODEL_FILE, POLICY_FILE, RESIDUAL_FILE = "model.zip", "policy.json", "residual.json"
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
    # A residual on the joint filter's predictor-corrector (predictor ekf, agents.kalman), in the
    # told wind's axes with the filtered wind departure: deployable (observation, nominal model, memory).
    "ParachuteGlideField-v0": _POLICIES / "runs" / "FieldEKFResidual-ppo-s100000",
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


def read_json(file, what: str = "a JSON object") -> dict:
    """The JSON object in ``file``; ValueError naming the file when it is not valid JSON or not an
    object (an empty file, a truncated one, a list)."""
    file = pathlib.Path(file)
    try:
        value = json.loads(file.read_text())
    except (UnicodeDecodeError, json.JSONDecodeError) as exc:
        raise ValueError(f"{file}: not valid JSON ({exc}); it should hold {what}") from None
    if not isinstance(value, dict):
        raise ValueError(f"{file}: holds a JSON {type(value).__name__}, not {what}")
    return value


def check_members(path) -> None:
    """ValueError if a member of the policy folder ``path`` (:data:`POLICY_ENTRIES`) is a symbolic
    link that leads out of the folder: a folder is read as one whole, never partly from elsewhere."""
    path = pathlib.Path(path)
    inside = path.resolve()
    for name in sorted(POLICY_ENTRIES):
        member = path / name
        if member.is_symlink():
            target = member.resolve()
            if target != inside and inside not in target.parents:
                raise ValueError(f"{member}: a symbolic link to {target}, outside the policy folder {path}: "
                                 "copy the file into the folder")


def _residual(path) -> dict:
    """The residual.json of the policy folder ``path`` ({} without one), checked
    (:func:`check_residual_record`)."""
    file = pathlib.Path(path) / RESIDUAL_FILE
    return check_residual_record(read_json(file, "the residual record"), file) if file.is_file() else {}


def check_residual_record(spec: dict, where) -> dict:
    """``spec`` (a residual.json) if its fields are of the right kind: ``residual_scale`` a finite
    real number >= 0 (0: the policy flies the env bare), ``residual_mode`` one of RESIDUAL_MODES,
    ``wind_features`` true or false, ``frame`` (absent: "earth") one of FRAMES and
    ``wind_estimate`` true or false, a residual's, the predictor's set-up one the wrappers fly; else a ValueError naming ``where`` and the field."""
    if "residual_scale" not in spec:
        raise ValueError(f"{where}: no residual_scale field (L per unit action; 0 for a policy that flies the env bare)")
    scale = spec["residual_scale"]
    if isinstance(scale, bool) or not isinstance(scale, (int, float)) or not math.isfinite(scale) or scale < 0:
        raise ValueError(f"{where}: residual_scale must be a finite number >= 0, got {scale!r}")
    mode = spec.get("residual_mode", "action")
    if mode not in RESIDUAL_MODES:
        raise ValueError(f"{where}: residual_mode must be one of {RESIDUAL_MODES}, got {mode!r}")
    if not isinstance(spec.get("wind_features", False), bool):
        raise ValueError(f"{where}: wind_features must be true or false, got {spec['wind_features']!r}")
    frame = spec.get("frame", "earth")
    if frame not in FRAMES:
        raise ValueError(f"{where}: frame must be one of {FRAMES}, got {frame!r}")
    estimate = spec.get("wind_estimate", False)
    if not isinstance(estimate, bool):
        raise ValueError(f"{where}: wind_estimate must be true or false, got {estimate!r}")
    predictor = spec.get("predictor") if spec["residual_scale"] else None
    try:
        check_residual_setup(mode, bool(spec.get("wind_features", False)),
                             None if predictor is None else check_predictor(predictor), frame, estimate,
                             spec["residual_scale"])
    except ValueError as err:
        raise ValueError(f"{where}: {err}") from None
    return spec


#: The fields of a policy.json's ``normalization`` that flying it reads.
NORMALIZATION_KEYS = ("norm_obs", "obs_mean", "obs_var", "clip_obs", "epsilon")


def check_normalization(stats, where) -> dict:
    """``stats`` (a policy.json's ``normalization``, VecNormalize's observation statistics) if
    flying can use it: ``norm_obs`` true or false, ``obs_mean`` finite, ``obs_var`` finite and >= 0
    (one number per observation each), ``clip_obs`` and ``epsilon`` finite and > 0; else a
    ValueError naming ``where`` and the field."""
    if not isinstance(stats, dict):
        raise ValueError(f"{where}: normalization must be an object of {', '.join(NORMALIZATION_KEYS)}, got {stats!r}")
    missing = [k for k in NORMALIZATION_KEYS if k not in stats]
    if missing:
        raise ValueError(f"{where}: normalization has no {', '.join(missing)}")
    if not isinstance(stats["norm_obs"], bool):
        raise ValueError(f"{where}: normalization.norm_obs must be true or false, got {stats['norm_obs']!r}")
    for key in ("obs_mean", "obs_var"):
        v = stats[key]
        if (not isinstance(v, list) or not v
                or not all(isinstance(x, (int, float)) and not isinstance(x, bool) and math.isfinite(x) for x in v)):
            raise ValueError(f"{where}: normalization.{key} must be a list of finite numbers, got {str(v)[:80]}")
    if min(stats["obs_var"]) < 0:
        raise ValueError(f"{where}: normalization.obs_var must be >= 0, got {min(stats['obs_var'])}")
    for key in ("clip_obs", "epsilon"):
        v = stats[key]
        if isinstance(v, bool) or not isinstance(v, (int, float)) or not math.isfinite(v) or v <= 0:
            raise ValueError(f"{where}: normalization.{key} must be a finite number > 0, got {v!r}")
    return stats


def _check_box(record, where, key) -> None:
    box = record.get(key)
    if (not isinstance(box, dict) or not isinstance(box.get("low"), list) or not isinstance(box.get("high"), list)
            or box.get("dtype") not in ("float32", "float64") or len(box["low"]) != len(box["high"])):
        raise ValueError(f"{where}: {key} must be an object of low, high (lists of one length) and dtype "
                         f"(float32 or float64), got {str(box)[:80]}")


def check_policy_record(record: dict, where, algos=("ppo", "sac")) -> dict:
    """``record`` (a policy.json) if its fields are of the right kind (``algo``, the spaces, the
    ``normalization``: :func:`check_normalization`); else a ValueError naming ``where`` and the field."""
    if record.get("algo") not in algos:
        raise ValueError(f"{where}: algo must be one of {algos}, got {record.get('algo')!r}")
    for key in ("observation_space", "action_space"):
        _check_box(record, where, key)
    if "normalization" not in record:
        raise ValueError(f"{where}: no normalization field (the observation statistics the policy was trained with)")
    check_normalization(record["normalization"], where)
    if len(record["normalization"]["obs_mean"]) != len(record["observation_space"]["low"]):
        raise ValueError(f"{where}: normalization.obs_mean has {len(record['normalization']['obs_mean'])} numbers, "
                         f"the observation space {len(record['observation_space']['low'])}")
    return record


def check_removed_devices(path) -> None:
    """ValueError if the policy folder ``path`` asks for a research device removed in this release
    (:data:`REMOVED_DEVICES`: a frozen base policy, base smoothing, wind moments, action repeat)."""
    path = pathlib.Path(path)
    asked = {k: v for k, v in _residual(path).items() if k in REMOVED_DEVICES and v}
    record = path / POLICY_FILE
    if record.is_file():
        repeat = read_json(record, "the policy record").get("action_repeat", 1)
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
    ``residual.json`` ((0.0, "action", False) for a policy that flies the env bare: residual_scale
    0 there). A folder without residual.json says how it flies in its ``train_args.json``
    (``residual_scale``, as the older folders of :func:`agents.training.save_policy` do); a folder
    with neither is refused (ValueError): flying a residual policy bare, or a bare one as a
    residual, scores it wrongly without a sign (a model.zip converted from another library's run
    needs its residual.json written: ``{"residual_scale": 1.0, "residual_mode": "aim"}`` for the
    shipped recipe, ``{"residual_scale": 0}`` for a policy that flies the env itself)."""
    path = pathlib.Path(path)
    file = path / RESIDUAL_FILE
    if file.is_file():
        spec = _residual(path)
    else:
        args = path / "train_args.json"
        scale = read_json(args, "the training record").get("residual_scale") if args.is_file() else None
        try:
            scale = float(scale) if scale is not None else None  # older records keep strings
        except (TypeError, ValueError):
            raise ValueError(f"{args}: residual_scale must be a number, got {scale!r}") from None
        if scale is None:
            raise ValueError(f"policy folder {path} has no {RESIDUAL_FILE} (nor a residual_scale in train_args.json): "
                             "whether it corrects the guidance (agents.wrappers.ResidualGuidance, and with which "
                             "scale and mode) or flies the env bare cannot be told; write its residual.json, e.g. "
                             '{"residual_scale": 1.0, "residual_mode": "aim"}, or {"residual_scale": 0} for a bare policy')
        if scale:
            raise ValueError(f"policy folder {path} was trained with residual_scale {scale} (train_args.json) but "
                             f"has no {RESIDUAL_FILE} saying its mode: write it")
        return 0.0, "action", False
    scale = float(spec["residual_scale"])
    if not scale:
        return 0.0, "action", False
    return scale, spec.get("residual_mode", "action"), bool(spec.get("wind_features", False))


def policy_predictor(path) -> dict | None:
    """The predictor-corrector settings (:class:`agents.predictor.OraclePredictorCorrector`) whose guidance
    the policy folder ``path`` corrects, from its ``residual.json``; None without."""
    try:
        return check_predictor(_residual(path).get("predictor"))
    except ValueError as err:
        raise ValueError(f"{pathlib.Path(path) / 'residual.json'}: {err}") from None


def policy_frame(path) -> str:
    """The axes the residual agent of the policy folder ``path`` sees and aims in
    (:data:`agents.wrappers.FRAMES`), from its ``residual.json``; "earth" without the field."""
    return _residual(path).get("frame", "earth")


def policy_wind_estimate(path) -> bool:
    """Whether the residual agent of the policy folder ``path`` sees the filtered wind departure
    (:class:`agents.estimation.WindEstimate`), from its ``residual.json``; False without the field."""
    return bool(_residual(path).get("wind_estimate", False))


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
    record = read_json(args_file, "the training record")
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
    return task_mismatch(trained_id, trained_cfg, env_id, config)


def task_mismatch(trained_id: str, trained_cfg: dict | None, env_id: str, config: dict | None) -> list[str]:
    """The config keys in which the task ``env_id`` with ``config`` differs from ``trained_id`` with
    ``trained_cfg`` (:func:`config_mismatch`'s rule, for a policy of any format)."""
    a = make_config(preset_config(check_env_id(trained_id), trained_cfg))
    b = make_config(preset_config(check_env_id(env_id), config))
    differ = task_differences(a, b)
    if covers_targets(a, b):
        differ = [k for k in differ if k not in TARGET_KEYS]
    return differ
