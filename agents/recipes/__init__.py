"""Training recipes as files: one YAML file per shipped recipe, loaded into a frozen :class:`Recipe`.

    from agents.recipes import RECIPES, load_recipe, train_recipe
    recipe = load_recipe("gusty-pred")            # a shipped name, or the path of a .yml file
    train_recipe(recipe, seed=100000, out_dir="policies/gusty")

A recipe says everything a training run needs but the seed and where it writes: the task
(``env_id``, ``env_config``), the algorithm and its length, the reward, the residual set-up (the
guidance the agent corrects), the Stable-Baselines3 hyper-parameters, and, for a fine-tuning
recipe, ``init``: the recipe whose run at the same seed it starts from. The shipped policy folders'
``train_args.json`` record the recipe that trained them; ``parachute-glide train --recipe NAME --seed S
--out DIR`` trains it again.

File format (every key but ``name`` optional; the defaults are those of :class:`Recipe`)::

    name: v0-wide
    description: one line
    env_id: ParachuteGlide-v0
    algo: ppo                       # ppo | sac
    total_timesteps: 4000000
    n_envs: 64
    env_config: {target_radius: 0.9, target_density: radius}   # overrides of the task's config
    init: v0                        # fine-tunes the v0 recipe's run at the same seed
    reward: {kind: landing, effort_cost: 0.001}                # kind: env | landing
    residual: {scale: 1.0, mode: aim, wind_features: false, guidance_gains: null,
               predictor: null, residual_cost: 0.0, frame: earth, wind_estimate: false}
    hyperparams: {learning_rate: 3.0e-4, gamma: 0.999, batch_size: 4096, n_steps: 256, n_epochs: 10}
    lr_schedule: constant           # constant | linear (learning_rate falls to 0 at the last step)
    policy_kwargs: {log_std_init: -2.5}                        # net_arch, log_std_init
    eval_freq: 2000000              # environment steps between evaluations (0: off)
    n_eval_episodes: 64
"""

from __future__ import annotations

import dataclasses
import math
import pathlib
from typing import Any, Mapping

import parachute_env

from ..wrappers import FRAMES, check_guidance_gains, check_predictor, check_residual_setup  # gymnasium and numpy, no torch

__all__ = ["Recipe", "Reward", "Residual", "RecipeError", "RECIPES", "RECIPE_DIR", "load_recipe", "recipe_path",
           "train_recipe"]

#: The folder of the shipped recipe files (package data).
RECIPE_DIR = pathlib.Path(__file__).resolve().parent
#: The shipped recipes, in the order they are listed.
RECIPES = ("v0", "v0-wide", "calm-turn", "gusty-pred", "largetilt", "unstable", "unstable-wide", "field", "field-sac",
           "field-residual", "field-ekf-residual")

ALGOS = ("ppo", "sac")
REWARD_KINDS = ("env", "landing")
RESIDUAL_MODES = ("action", "aim")
LR_SCHEDULES = ("constant", "linear")
#: Stable-Baselines3 constructor arguments a recipe may set, per algorithm (policy_kwargs apart).
HYPERPARAMS = {
    "ppo": ("learning_rate", "n_steps", "batch_size", "n_epochs", "gamma", "gae_lambda", "clip_range", "clip_range_vf",
            "normalize_advantage", "ent_coef", "vf_coef", "max_grad_norm", "use_sde", "sde_sample_freq", "target_kl"),
    "sac": ("learning_rate", "buffer_size", "learning_starts", "batch_size", "tau", "gamma", "train_freq",
            "gradient_steps", "n_steps", "ent_coef", "target_update_interval", "target_entropy", "use_sde",
            "sde_sample_freq", "use_sde_at_warmup"),
}
_INTEGER_HYPERPARAMS = {"n_steps", "batch_size", "n_epochs", "buffer_size", "learning_starts", "train_freq",
                        "gradient_steps", "target_update_interval", "sde_sample_freq"}
_BOOL_HYPERPARAMS = {"normalize_advantage", "use_sde", "use_sde_at_warmup"}
POLICY_KWARGS = ("net_arch", "log_std_init")
#: What ``train_recipe`` passes on to :func:`agents.training.train` besides the recipe.
RUN_OPTIONS = ("init_policy", "eval_freq", "n_eval_episodes", "checkpoint_freq", "tensorboard", "progress_bar", "verbose")


class RecipeError(ValueError):
    """A recipe file or field that cannot be trained: unknown recipe, unknown key or bad value."""


def _fail(where: str, message: str):
    raise RecipeError(f"recipe {where}: {message}")


def _number(where: str, key: str, value, *, integer=False, low=None, positive=False, nonneg=False):
    if isinstance(value, bool) or not isinstance(value, (int, float)):
        hint = " (YAML reads a number like 3e-4 as text: write 3.0e-4)" if isinstance(value, str) else ""
        _fail(where, f"{key} must be a number, got {value!r}{hint}")
    if not math.isfinite(value):
        _fail(where, f"{key} must be finite, got {value!r}")
    if integer:
        if float(value) != int(value):
            _fail(where, f"{key} must be a whole number, got {value!r}")
        value = int(value)
    if low is not None and value < low:
        _fail(where, f"{key} must be at least {low}, got {value!r}")
    if positive and value <= 0:
        _fail(where, f"{key} must be > 0, got {value!r}")
    if nonneg and value < 0:
        _fail(where, f"{key} must be >= 0, got {value!r}")
    return value


def _choice(where: str, key: str, value, choices):
    if value not in choices:
        _fail(where, f"{key} must be one of {', '.join(choices)}, got {value!r}")
    return value


def _mapping(where: str, key: str, value, known=None) -> dict:
    if value is None:
        return {}
    if not isinstance(value, Mapping):
        _fail(where, f"{key} must be a mapping, got {value!r}")
    if known is not None:
        unknown = sorted(set(value) - set(known))
        if unknown:
            _fail(where, f"unknown key(s) {unknown} in {key} (known: {', '.join(known)})")
    return dict(value)


@dataclasses.dataclass(frozen=True)
class Reward:
    """The training reward: the env's own (``env``) or the landing reward (``landing``: minus the
    miss in L at the end, minus 10 for a failed end), less ``effort_cost`` times the squared action
    per step (landing only)."""

    kind: str = "env"
    effort_cost: float = 0.0


@dataclasses.dataclass(frozen=True)
class Residual:
    """The residual set-up (``scale`` 0: the agent flies the moments alone): the agent corrects the
    guidance's aim point (``mode: aim``, ``scale`` in L) or its moments (``action``);
    ``wind_features``: the guidance reads, and the agent sees, the identified wind;
    ``guidance_gains``: overrides of the gains of the guidance corrected; ``predictor``: the
    predictor-corrector's settings when it is the guidance corrected; ``residual_cost``: the
    training reward's charge per unit of the agent's squared action per step; ``frame``: the axes
    the agent sees and aims in (``earth``, or ``forecast``: the told wind direction's,
    :func:`agents.wrappers.forecast_frame`); ``wind_estimate``: the agent sees the filtered wind
    departure (:class:`agents.estimation.WindEstimate`)."""

    scale: float = 0.0
    mode: str = "action"
    wind_features: bool = False
    guidance_gains: dict | None = None
    predictor: dict | None = None
    residual_cost: float = 0.0
    frame: str = "earth"
    wind_estimate: bool = False


@dataclasses.dataclass(frozen=True)
class Recipe:
    """One training recipe (see the module docstring for the file format). Build with
    :func:`load_recipe` or :meth:`Recipe.from_dict`, which validate every field; the mappings it
    holds are copies: change a recipe with :meth:`replace` or :meth:`override`."""

    name: str
    description: str = ""
    env_id: str = "ParachuteGlide-v0"
    algo: str = "ppo"
    total_timesteps: int = 1_000_000
    n_envs: int = 64
    env_config: dict | None = None
    reward: Reward = Reward()
    residual: Residual = Residual()
    hyperparams: dict = dataclasses.field(default_factory=dict)
    lr_schedule: str = "constant"
    policy_kwargs: dict = dataclasses.field(default_factory=dict)
    eval_freq: int = 100_000
    n_eval_episodes: int = 64
    init: str | None = None

    def __post_init__(self):
        check_recipe(self)

    # -- building ---------------------------------------------------------------------------------
    @classmethod
    def from_dict(cls, data: Mapping, *, source: str | None = None) -> "Recipe":
        """The recipe of a mapping in the file format; :class:`RecipeError` naming an unknown key
        or a bad value (``source``: what the message calls it, default its name)."""
        where = source or (data.get("name") if isinstance(data, Mapping) else None) or "?"
        if not isinstance(data, Mapping):
            _fail(where, f"a recipe is a mapping of its fields, got {type(data).__name__}")
        fields = [f.name for f in dataclasses.fields(cls)]
        unknown = sorted(set(data) - set(fields))
        if unknown:
            _fail(where, f"unknown key(s) {unknown} (known: {', '.join(fields)})")
        if "name" not in data:
            _fail(where, "needs a name")
        kw = dict(data)
        kw["reward"] = Reward(**_mapping(where, "reward", kw.get("reward"), [f.name for f in dataclasses.fields(Reward)]))
        kw["residual"] = Residual(**_mapping(where, "residual", kw.get("residual"),
                                             [f.name for f in dataclasses.fields(Residual)]))
        for key in ("hyperparams", "policy_kwargs"):
            kw[key] = _mapping(where, key, kw.get(key))
        return cls(**kw)

    def to_dict(self) -> dict:
        """The recipe in the file format (plain data: YAML- and JSON-able)."""
        return dataclasses.asdict(self)

    def replace(self, **changes) -> "Recipe":
        """A copy with ``changes`` to top-level fields (validated)."""
        return Recipe.from_dict({**self.to_dict(), **changes}, source=self.name)

    def override(self, settings: Mapping[str, Any]) -> "Recipe":
        """A copy with ``settings`` applied: keys are field names, dotted into the nested ones
        (``total_timesteps``, ``hyperparams.gamma``, ``residual.scale``, ``reward.effort_cost``,
        ``env_config.target_radius``); ``None`` for a nested key removes it (a hyper-parameter back
        to Stable-Baselines3's default)."""
        data = self.to_dict()
        for key, value in settings.items():
            head, _, rest = str(key).partition(".")
            if head not in data:
                _fail(self.name, f"unknown key {key!r} to set (known: {', '.join(data)})")
            if not rest:
                data[head] = value
                continue
            if head not in ("reward", "residual", "hyperparams", "policy_kwargs", "env_config") or "." in rest:
                _fail(self.name, f"cannot set {key!r}: only reward, residual, hyperparams, policy_kwargs and "
                                 "env_config have keys of their own")
            inner = dict(data[head] or {})
            if value is None and head in ("hyperparams", "policy_kwargs", "env_config"):
                inner.pop(rest, None)
            else:
                inner[rest] = value
            data[head] = inner
        return Recipe.from_dict(data, source=self.name)

    # -- what trains -------------------------------------------------------------------------------
    def train_kwargs(self, *, seed: int, out_dir=None, **run_options) -> dict:
        """The keywords of :func:`agents.training.train` that train this recipe at ``seed``, the
        evaluation log and checkpoints going to ``out_dir``; ``run_options`` (:data:`RUN_OPTIONS`)
        set how it runs: ``init_policy`` (the folder of the ``init`` recipe's run, which a
        fine-tuning recipe needs), ``eval_freq`` and ``n_eval_episodes`` (default the recipe's),
        ``checkpoint_freq``, ``tensorboard``, ``progress_bar``, ``verbose``."""
        check_recipe(self)  # again: its nested dicts could have been changed in place since it was loaded
        unknown = sorted(set(run_options) - set(RUN_OPTIONS))
        if unknown:
            raise TypeError(f"unknown run option(s) {unknown} (known: {', '.join(RUN_OPTIONS)})")
        if isinstance(seed, bool) or not isinstance(seed, int) or seed < 0:
            raise RecipeError(f"seed must be a whole number >= 0, got {seed!r}")
        init_policy = run_options.pop("init_policy", None)
        if self.init is not None and init_policy is None:
            raise RecipeError(
                f"recipe {self.name} fine-tunes the {self.init} recipe's run at the same seed: train that first "
                f"(parachute-glide train --recipe {self.init} --seed {seed} --out DIR) and give its folder as "
                "init_policy (--init-policy DIR)")
        hp = dict(self.hyperparams)
        if self.lr_schedule == "linear":
            try:
                from stable_baselines3.common.utils import LinearSchedule as linear
            except ImportError:  # stable-baselines3 before 2.6
                from stable_baselines3.common.utils import get_linear_fn as linear
            hp["learning_rate"] = linear(float(hp.get("learning_rate", 3e-4)), 0.0, 1.0)  # 3e-4: SB3's default
        if self.policy_kwargs:
            hp["policy_kwargs"] = dict(self.policy_kwargs)
        res = self.residual
        predictor = None
        if res.predictor is not None:
            predictor = check_predictor(dict(res.predictor))
        return dict(algo=self.algo, total_timesteps=self.total_timesteps, n_envs=self.n_envs, seed=seed,
                    env_id=self.env_id, config=None if self.env_config is None else dict(self.env_config),
                    hyperparams=hp, out_dir=out_dir,
                    eval_freq=int(run_options.pop("eval_freq", self.eval_freq)),
                    n_eval_episodes=int(run_options.pop("n_eval_episodes", self.n_eval_episodes)),
                    checkpoint_freq=int(run_options.pop("checkpoint_freq", 0)),
                    tensorboard=run_options.pop("tensorboard", None),
                    progress_bar=bool(run_options.pop("progress_bar", False)),
                    verbose=int(run_options.pop("verbose", 0)),
                    residual_scale=res.scale, residual_mode=res.mode, reward=self.reward.kind,
                    reward_effort_cost=self.reward.effort_cost, wind_features=res.wind_features,
                    init_policy=init_policy, residual_cost=res.residual_cost,
                    guidance_gains=None if not res.guidance_gains else dict(res.guidance_gains),
                    predictor=predictor, frame=res.frame, wind_estimate=res.wind_estimate)


def check_recipe(r: Recipe) -> None:
    """Validate every field of ``r`` (RecipeError naming the recipe and the field)."""
    where = r.name if isinstance(r.name, str) and r.name else repr(r.name)
    if not isinstance(r.name, str) or not r.name:
        _fail(where, "name must be a non-empty string")
    if not isinstance(r.description, str):
        _fail(where, f"description must be text, got {r.description!r}")

    if r.env_id not in parachute_env.ENV_IDS:
        _fail(where, f"env_id must be a registered task, one of {', '.join(parachute_env.ENV_IDS)}; got {r.env_id!r}")
    _choice(where, "algo", r.algo, ALGOS)
    _number(where, "total_timesteps", r.total_timesteps, integer=True, low=1)
    _number(where, "n_envs", r.n_envs, integer=True, low=1)
    if r.env_config is not None and not isinstance(r.env_config, Mapping):
        _fail(where, f"env_config must be a mapping of config overrides or null, got {r.env_config!r}")
    if not isinstance(r.reward, Reward):
        _fail(where, f"reward must be a Reward, got {r.reward!r}")
    _choice(where, "reward.kind", r.reward.kind, REWARD_KINDS)
    _number(where, "reward.effort_cost", r.reward.effort_cost, nonneg=True)
    if r.reward.kind == "env" and r.reward.effort_cost:
        _fail(where, "reward.effort_cost shapes the landing reward: give reward.kind landing")
    res = r.residual
    if not isinstance(res, Residual):
        _fail(where, f"residual must be a Residual, got {res!r}")
    _number(where, "residual.scale", res.scale, nonneg=True)
    _choice(where, "residual.mode", res.mode, RESIDUAL_MODES)
    if not isinstance(res.wind_features, bool):
        _fail(where, f"residual.wind_features must be true or false, got {res.wind_features!r}")
    _number(where, "residual.residual_cost", res.residual_cost, nonneg=True)
    if not res.scale:
        for key, value in (("mode", res.mode != "action"), ("wind_features", res.wind_features),
                           ("residual_cost", res.residual_cost), ("guidance_gains", res.guidance_gains),
                           ("predictor", res.predictor is not None), ("frame", res.frame != "earth"),
                           ("wind_estimate", res.wind_estimate)):
            if value:
                _fail(where, f"residual.{key} needs residual.scale > 0")

    _choice(where, "residual.frame", res.frame, FRAMES)
    if not isinstance(res.wind_estimate, bool):
        _fail(where, f"residual.wind_estimate must be true or false, got {res.wind_estimate!r}")
    try:
        check_guidance_gains(None if res.guidance_gains is None else dict(res.guidance_gains))
    except ValueError as err:
        _fail(where, f"residual.guidance_gains: {err}")
    if res.predictor is not None:
        if not isinstance(res.predictor, Mapping):
            _fail(where, f"residual.predictor must be a mapping of its settings or null, got {res.predictor!r}")
        try:
            spec = check_predictor(dict(res.predictor))
        except ValueError as err:
            _fail(where, f"residual.{err}")
        if not spec.get("estimating") and (not res.wind_features or res.mode != "aim"):
            _fail(where, "residual.predictor needs residual.wind_features and residual.mode aim (the field "
                         "controller's, estimating, needs mode aim alone)")
        try:
            check_residual_setup(res.mode, res.wind_features, spec, res.frame, res.wind_estimate)
        except ValueError as err:
            _fail(where, f"residual.{err}")
    allowed = HYPERPARAMS[r.algo]
    unknown = sorted(set(r.hyperparams) - set(allowed))
    if unknown:
        _fail(where, f"unknown {r.algo} hyper-parameter(s) {unknown} (known: {', '.join(allowed)}; "
                     "network settings go in policy_kwargs)")
    for key, value in r.hyperparams.items():
        if key in _BOOL_HYPERPARAMS:
            if not isinstance(value, bool):
                _fail(where, f"hyperparams.{key} must be true or false, got {value!r}")
        elif key == "ent_coef" and r.algo == "sac" and isinstance(value, str):
            if not (value == "auto" or value.startswith("auto_")):
                _fail(where, f"hyperparams.ent_coef must be a number, 'auto' or 'auto_X', got {value!r}")
        elif key == "sde_sample_freq":
            _number(where, f"hyperparams.{key}", value, integer=True, low=-1)
        else:
            counts_from_zero = key in ("learning_starts",)  # SAC may learn from the first step
            _number(where, f"hyperparams.{key}", value, integer=key in _INTEGER_HYPERPARAMS,
                    positive=key in ("learning_rate", "gamma", "tau", "clip_range", "gae_lambda")
                    or (key in _INTEGER_HYPERPARAMS and not counts_from_zero),
                    nonneg=key in ("ent_coef", "vf_coef", "max_grad_norm", "clip_range_vf", "target_kl")
                    or counts_from_zero)
    for key in ("gamma", "gae_lambda", "tau"):
        if r.hyperparams.get(key, 0.0) > 1.0:
            _fail(where, f"hyperparams.{key} must be at most 1, got {r.hyperparams[key]}")
    _choice(where, "lr_schedule", r.lr_schedule, LR_SCHEDULES)
    unknown = sorted(set(r.policy_kwargs) - set(POLICY_KWARGS))
    if unknown:
        _fail(where, f"unknown policy_kwargs {unknown} (known: {', '.join(POLICY_KWARGS)})")
    if "net_arch" in r.policy_kwargs:
        arch = r.policy_kwargs["net_arch"]
        if not isinstance(arch, (list, tuple)) or not arch or not all(
                isinstance(n, int) and not isinstance(n, bool) and n > 0 for n in arch):
            _fail(where, f"policy_kwargs.net_arch must be a list of layer sizes, got {arch!r}")
    if "log_std_init" in r.policy_kwargs:
        _number(where, "policy_kwargs.log_std_init", r.policy_kwargs["log_std_init"])
    _number(where, "eval_freq", r.eval_freq, integer=True, low=0)
    _number(where, "n_eval_episodes", r.n_eval_episodes, integer=True, low=1)
    if r.init is not None and r.init not in RECIPES:
        _fail(where, f"init must name a shipped recipe ({', '.join(RECIPES)}), got {r.init!r}")


def recipe_path(name: str) -> pathlib.Path:
    """The file of the shipped recipe ``name``."""
    return RECIPE_DIR / f"{name}.yml"


def load_recipe(name_or_path) -> Recipe:
    """The recipe named ``name_or_path`` (one of :data:`RECIPES`) or in the YAML file at that
    path; :class:`RecipeError` for an unknown name, a missing file or a bad field."""
    if isinstance(name_or_path, Recipe):
        return name_or_path
    text = str(name_or_path)
    if text in RECIPES:
        path = recipe_path(text)
    else:
        path = pathlib.Path(text)
        if not (path.suffix in (".yml", ".yaml") and path.is_file()):
            raise RecipeError(f"unknown recipe {text!r}: the shipped recipes are {', '.join(RECIPES)} "
                              "(parachute-glide recipes lists them), or give the path of a .yml file")
    try:
        import yaml
    except ImportError:  # pragma: no cover - pyyaml comes with the rl extra
        raise ImportError("recipes are YAML files: pip install 'parachute-glide[rl]' (pyyaml)") from None
    try:
        data = yaml.safe_load(path.read_text())
    except yaml.YAMLError as err:
        raise RecipeError(f"recipe file {path}: not YAML ({err})") from None
    return Recipe.from_dict(data if data is not None else {}, source=str(path) if text not in RECIPES else text)


def train_record(recipe: Recipe, kwargs: dict) -> dict:
    """What ``train_args.json`` records of a run: the recipe and the train() keywords (as JSON)."""
    record = {k: v for k, v in kwargs.items() if k not in ("hyperparams", "out_dir", "init_policy")}
    record["hyperparams"] = {k: (v if isinstance(v, (int, float, str, bool, list, dict, type(None))) else repr(v))
                             for k, v in kwargs["hyperparams"].items()}
    record["init_policy"] = None if kwargs.get("init_policy") is None else str(kwargs["init_policy"])
    record["env_config"] = kwargs["config"]
    record["recipe"] = recipe.name
    record["recipe_fields"] = recipe.to_dict()
    return record


def train_recipe(recipe, *, seed: int, out_dir, command: str | None = None, **run_options):
    """Train ``recipe`` (a :class:`Recipe`, a shipped name or a file path) at ``seed`` with
    :func:`agents.training.train` and write the policy folder ``out_dir`` whole (model, policy.json,
    residual.json, train_args.json, the evaluation log and checkpoints); ``run_options`` as in
    :meth:`Recipe.train_kwargs`; ``command``: the command line recorded in train_args.json.
    Returns (model, the folder)."""
    import shutil
    import time

    from agents.training import check_policy_out, save_policy, staging_folder, train

    recipe = load_recipe(recipe)
    out_dir = pathlib.Path(out_dir)
    kwargs = recipe.train_kwargs(seed=seed, **run_options)  # refuses a bad option before anything is written
    check_policy_out(out_dir)
    start = time.perf_counter()
    logs = staging_folder(out_dir)  # the evaluation log and checkpoints, moved into the folder with the policy
    try:
        kwargs["out_dir"] = logs
        model, vecnorm = train(**kwargs)
        record = train_record(recipe, kwargs)
        record["out"] = str(out_dir)
        if command is not None:
            record["command"] = command
        record["wall_time_s"] = f"{time.perf_counter() - start:.0f}"
        # torch's intra-op threads round its sums differently: two runs of one recipe with other
        # counts part at the first update
        import torch

        record["torch_threads"] = torch.get_num_threads()
        res = recipe.residual
        save_policy(model, vecnorm, out_dir, residual_scale=res.scale, residual_mode=res.mode, logs=logs,
                    train_args=record, wind_features=res.wind_features, guidance_gains=kwargs["guidance_gains"],
                    predictor=kwargs["predictor"], frame=res.frame, wind_estimate=res.wind_estimate)
    finally:
        shutil.rmtree(logs, ignore_errors=True)
    return model, out_dir
