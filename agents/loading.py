"""One policy protocol: :func:`load_policy` flies a controller trained by any client library,
scored on the same footing as the project's own (imported on first use of ``agents.load_policy``:
it loads Stable-Baselines3 and torch).

What ``load_policy(spec)`` takes (:func:`policy_format` tells which it is, without loading it):

* ``"folder"``: a policy folder of :func:`agents.training.save_policy` (``model.zip``,
  ``policy.json``, ``residual.json``), or a task id (its shipped policy);
* ``"zip"``: a plain Stable-Baselines3 ``.zip`` (PPO or SAC), with the observation statistics of
  a ``vecnormalize.pkl`` beside it if there is one (none there: the model reads raw observations),
  and its wrapper record: a ``residual.json`` beside it (the policy folder's format:
  ``{"residual_scale": 1.0, "residual_mode": "aim"}``, or ``{"residual_scale": 0}`` for a model
  that flies the env bare) or the ``residual=`` argument; neither is refused;
* ``"zoo"``: an rl-zoo3 run folder (``logs/ppo/ParachuteGlide-v0_1``) or a zip in it: its saved
  ``config.yml`` says the wrapper (``env_wrapper``: :class:`agents.wrappers.ResidualGuidance` and
  its kwargs, or none) and the normalisation (``normalize``: then its ``vecnormalize.pkl`` must be
  there), ``args.yml`` the algorithm and env id, and ``env_kwargs`` the task config;
* ``"cleanrl"``: a checkpoint (``.pt``) of ``scripts/cleanrl_ppo.py --save``, which records the
  env id, the task config, the residual, the observation statistics and the network;
* ``"callable"``: ``"module:function"``, a Python function ``obs (N, 14) -> actions (N, 2)`` (the
  env's actions: a controller like :class:`agents.guidance.GuidanceController`), probed on two
  reset observations before anything is flown.

Every format flies through :func:`agents.training.residual_controller`: the observations as the
wrapper made them, normalised as in training, and the agent's actions turned into the env's.
Nothing is guessed: a residual scale, wrapper or normalisation that the files do not say is a
ValueError naming what is missing; so is a model whose spaces do not fit the env, a task other
than the one trained on (unless ``allow_config_mismatch``), an unknown format, or a callable that
does not import or returns actions of another shape. No pickle is ever unpickled but for
``vecnormalize.pkl``, read by an unpickler that builds only numbers and arrays
(:func:`read_vecnormalize`); YAML is read with a safe loader.
"""

from __future__ import annotations

import importlib
import io
import pathlib
import pickle
import re
from typing import Callable

import gymnasium as gym
import numpy as np
import torch

from parachute_env.envs.task import REWARD_KEYS

from .policy_folder import (LEGACY_NORM_FILE, MODEL_FILE, POLICY_FILE, RESIDUAL_FILE, SHIPPED_POLICIES,
                            check_env_id, check_residual_record, config_mismatch, read_json, task_mismatch)
from .training import (ALGOS, _normalizer, _zip_data, build_model, check_model_zip, load_policy as load_folder,
                       make_vec_env, residual_controller, zip_algo)
from .wrappers import check_predictor

__all__ = ["FORMATS", "CLEANRL_FORMAT", "load_policy", "policy_folder_of", "policy_format", "read_vecnormalize",
           "zoo_record"]

FORMATS = ("folder", "zip", "zoo", "cleanrl", "callable")
#: The ``format`` field of a checkpoint of scripts/cleanrl_ppo.py.
CLEANRL_FORMAT = "parachute-glide/cleanrl-ppo/1"
#: The wrapper an rl-zoo3 config (or a wrapper record) may name, and the keys that only training reads.
WRAPPER = "agents.wrappers.ResidualGuidance"
_TRAINING_ONLY = ("residual_cost",)
_CALLABLE = re.compile(r"^[A-Za-z_][\w.]*:[A-Za-z_][\w.]*$")


# --- telling the formats apart --------------------------------------------------------------------

def _zoo_parts(path: pathlib.Path):
    """(run folder, zip, config folder) of an rl-zoo3 run folder or a zip in it; None otherwise."""
    run, zip_file = (path.parent, path) if path.is_file() else (path, None)
    if not run.is_dir():
        return None
    configs = [d for d in sorted(run.iterdir()) if d.is_dir() and (d / "config.yml").is_file()]
    if not configs:
        return None
    if len(configs) > 1:
        raise ValueError(f"rl-zoo3 run folder {run} holds several configs ({[d.name for d in configs]}): give the zip")
    conf = configs[0]
    if zip_file is None:
        zip_file = run / f"{conf.name}.zip"
        if not zip_file.is_file():
            raise FileNotFoundError(f"rl-zoo3 run folder {run} has no {zip_file.name} (the final model); give the "
                                    "zip to fly (best_model.zip, a checkpoint)")
    return run, zip_file, conf


def policy_format(spec) -> str:
    """Which of :data:`FORMATS` ``spec`` is (see the module), from its name and layout only;
    FileNotFoundError for a path that does not exist, ValueError for one of no known format."""
    if callable(spec):
        return "callable"
    text = str(spec)
    if text in SHIPPED_POLICIES:
        return "folder"
    path = pathlib.Path(spec)
    if not path.exists() and _CALLABLE.match(text):
        return "callable"
    if not path.exists():
        raise FileNotFoundError(f"controller {text}: no such file or folder (nor a module:function, nor a task id)")
    if path.is_dir():
        if (path / MODEL_FILE).is_file() or (path / POLICY_FILE).is_file() or (path / LEGACY_NORM_FILE).is_file():
            return "folder"
        return "zoo" if _zoo_parts(path) is not None else "folder"  # an empty folder: "no model.zip"
    if path.suffix == ".zip":
        if (path.parent / POLICY_FILE).is_file():  # a policy folder's model: its statistics are in policy.json
            if path.name != MODEL_FILE:
                raise ValueError(f"controller {path}: a zip in the policy folder {path.parent}, whose model is "
                                 f"{MODEL_FILE}: give the folder")
            return "folder"
        return "zoo" if _zoo_parts(path) is not None else "zip"
    if path.suffix in (".pt", ".pth"):
        return "cleanrl"
    raise ValueError(f"controller {path}: unknown format (known: a policy folder, an SB3 .zip, an rl-zoo3 run "
                     "folder, a scripts/cleanrl_ppo.py .pt checkpoint, module:function)")


def policy_folder_of(spec) -> pathlib.Path:
    """The policy folder a ``"folder"`` spec names: a task id's shipped folder, a folder's
    ``model.zip``'s folder, or the folder itself."""
    folder = pathlib.Path(SHIPPED_POLICIES.get(str(spec), spec))
    return folder.parent if folder.suffix == ".zip" else folder


# --- the records other libraries leave ---------------------------------------------------------

class _Stub:
    """What the statistics unpickler builds for a class it allows: its state, nothing run."""

    def __init__(self, *args, **kwargs):
        pass

    def __setstate__(self, state):
        parts = state if isinstance(state, tuple) else (state,)  # (dict, slots) or dict
        for part in parts:
            if isinstance(part, dict):
                self.__dict__.update(part)


def _nothing(*args, **kwargs):
    return _Stub()  # a random generator's state, which flying does not use


class _StatsUnpickler(pickle.Unpickler):
    """Builds numpy arrays and plain state only: VecNormalize, RunningMeanStd and the spaces become
    :class:`_Stub` records of their attributes, numpy's random generators empty records; any other global
    is refused (UnpicklingError naming it)."""

    _ARRAYS = {("numpy._core.multiarray", "_reconstruct"), ("numpy.core.multiarray", "_reconstruct"),
               ("numpy._core.multiarray", "scalar"), ("numpy.core.multiarray", "scalar"),
               ("numpy", "ndarray"), ("numpy", "dtype"), ("copyreg", "_reconstructor"), ("builtins", "object")}
    _RECORDS = {("stable_baselines3.common.vec_env.vec_normalize", "VecNormalize"),
                ("stable_baselines3.common.running_mean_std", "RunningMeanStd"),
                ("gymnasium.spaces.box", "Box"), ("numpy.random.bit_generator", "SeedSequence"),
                ("numpy.random._pcg64", "PCG64")}
    _NOTHING = {("numpy.random._pickle", "__generator_ctor"), ("numpy.random._pickle", "__bit_generator_ctor"),
                ("numpy.random.bit_generator", "__pyx_unpickle_SeedSequence")}

    def find_class(self, module, name):
        if (module, name) in self._ARRAYS:
            return super().find_class(module, name)
        if (module, name) in self._RECORDS:
            return _Stub
        if (module, name) in self._NOTHING:
            return _nothing
        raise pickle.UnpicklingError(f"refused to build {module}.{name}: not part of VecNormalize's statistics")


def read_vecnormalize(file) -> dict:
    """The observation statistics of SB3's ``vecnormalize.pkl`` as a policy.json's
    ``normalization`` (numbers), read without running any code of the pickle; ValueError naming
    the file when it holds anything else."""
    file = pathlib.Path(file)
    try:
        state = _StatsUnpickler(io.BytesIO(file.read_bytes())).load()
        rms = state.obs_rms
        stats = {"norm_obs": bool(state.norm_obs), "obs_mean": np.asarray(rms.mean, np.float64).tolist(),
                 "obs_var": np.asarray(rms.var, np.float64).tolist(), "clip_obs": float(state.clip_obs),
                 "epsilon": float(state.epsilon)}
    except (pickle.UnpicklingError, AttributeError, EOFError, TypeError, ValueError, IndexError) as exc:
        raise ValueError(f"{file}: not SB3 VecNormalize statistics of one Box observation ({exc})") from None
    if getattr(state, "norm_obs_keys", None):
        raise ValueError(f"{file}: normalises a dict observation (norm_obs_keys); ParachuteGlide's is one Box")
    return stats


class _SafeYaml:
    """yaml.SafeLoader plus the two tags rl-zoo3's saved files use (an OrderedDict, a tuple)."""

    @staticmethod
    def load(text: str):
        import yaml

        class Loader(yaml.SafeLoader):
            pass

        def ordered(loader, node):
            pairs = loader.construct_sequence(node.value[0], deep=True) if node.value else []
            return {k: v for k, v in pairs}

        Loader.add_constructor("tag:yaml.org,2002:python/object/apply:collections.OrderedDict", ordered)
        Loader.add_constructor("tag:yaml.org,2002:python/tuple", lambda loader, node: tuple(
            loader.construct_sequence(node, deep=True)))
        return yaml.load(text, Loader=Loader)  # noqa: S506  (a SafeLoader subclass)


def _yaml_file(file) -> dict:
    file = pathlib.Path(file)
    try:
        value = _SafeYaml.load(file.read_text())
    except Exception as exc:  # yaml's errors (and an unknown tag: a constructor error)
        raise ValueError(f"{file}: not an rl-zoo3 record ({type(exc).__name__}: {exc})") from None
    if not isinstance(value, dict):
        raise ValueError(f"{file}: holds {type(value).__name__}, not rl-zoo3's record of a run")
    return value


def _wrapper_spec(value, where) -> dict:
    """The residual (policy-folder form: residual_scale, residual_mode, ...) of rl-zoo3's
    ``env_wrapper`` entry ``value``; ValueError for a wrapper this protocol cannot fly."""
    if value in (None, [], {}):
        return {"residual_scale": 0.0}
    items = value if isinstance(value, list) else [value]
    if len(items) != 1:
        raise ValueError(f"{where}: env_wrapper has {len(items)} wrappers; only {WRAPPER} alone can be flown")
    item = items[0]
    name, kwargs = (item, {}) if isinstance(item, str) else next(iter(item.items())) if isinstance(item, dict) \
        and len(item) == 1 else (None, None)
    if name != WRAPPER:
        raise ValueError(f"{where}: env_wrapper {item!r} is not {WRAPPER}: the loader cannot tell how it changes "
                         "the observations or actions")
    return _residual_from_kwargs(kwargs or {}, where)


def _residual_from_kwargs(kwargs: dict, where) -> dict:
    """ResidualGuidance's kwargs (scale, mode, wind_features, guidance_gains, predictor, frame,
    wind_estimate) as a
    residual record; ValueError naming an unknown key."""
    known = {"scale", "mode", "wind_features", "guidance_gains", "predictor", "frame", "wind_estimate",
             *_TRAINING_ONLY}
    unknown = sorted(set(kwargs) - known)
    if unknown:
        raise ValueError(f"{where}: {WRAPPER} kwargs {unknown} unknown (known: {sorted(known)})")
    spec = {"residual_scale": kwargs.get("scale", 1.0), "residual_mode": kwargs.get("mode", "aim"),
            "wind_features": kwargs.get("wind_features", False)}
    if kwargs.get("guidance_gains"):
        spec["guidance_gains"] = kwargs["guidance_gains"]
    if kwargs.get("predictor") is not None:
        spec["predictor"] = kwargs["predictor"]
    if kwargs.get("frame", "earth") != "earth":
        spec["frame"] = kwargs["frame"]
    if kwargs.get("wind_estimate", False):
        spec["wind_estimate"] = kwargs["wind_estimate"]
    return check_residual_record(spec, where)


def zoo_record(spec) -> dict:
    """What an rl-zoo3 run folder (or a zip in it) says about its policy: ``zip``, ``algo``,
    ``env_id``, ``config`` (its env_kwargs' config), ``residual`` (a residual record) and
    ``normalization`` (statistics, or None); ValueError naming the file and field it cannot tell."""
    run, zip_file, conf = _zoo_parts(pathlib.Path(spec))
    config = _yaml_file(conf / "config.yml")
    args = _yaml_file(conf / "args.yml") if (conf / "args.yml").is_file() else {}
    algo = args.get("algo") or run.parent.name
    if algo not in ALGOS:
        raise ValueError(f"{conf / 'args.yml'}: algo {algo!r}; the loader flies {ALGOS}")
    env_id = args.get("env") or conf.name
    for key in ("frame_stack", "env_wrapper_kwargs"):
        if config.get(key):
            raise ValueError(f"{conf / 'config.yml'}: {key} {config[key]!r}: not part of how this loader flies a policy")
    residual = _wrapper_spec(config.get("env_wrapper"), conf / "config.yml")
    env_kwargs = config.get("env_kwargs") or {}
    if not isinstance(env_kwargs, dict) or set(env_kwargs) - {"config"}:
        raise ValueError(f"{conf / 'config.yml'}: env_kwargs {env_kwargs!r}: ParachuteGlide takes only config")
    normalize = config.get("normalize", False)
    if isinstance(normalize, str):  # rl-zoo3 allows "dict(norm_obs=..., ...)"
        raise ValueError(f"{conf / 'config.yml'}: normalize {normalize!r}: give true or false")
    stats = None
    pkl = conf / "vecnormalize.pkl"
    if normalize:
        if not pkl.is_file():
            raise ValueError(f"{conf / 'config.yml'}: normalize is true but {pkl} is missing: the observation "
                             "statistics the model was trained with cannot be told")
        stats = read_vecnormalize(pkl)
    elif pkl.is_file():
        raise ValueError(f"{conf / 'config.yml'}: normalize is false but {pkl} is there: which one holds?")
    return {"zip": zip_file, "algo": algo, "env_id": env_id, "config": env_kwargs.get("config"),
            "residual": residual, "normalization": stats}


# --- flying them -------------------------------------------------------------------------------

def _zip_shape(data: dict, key: str):
    try:
        return tuple(int(x) for x in re.findall(r"\d+", str(data[key]["_shape"])))
    except (KeyError, TypeError):
        return None


def _fly_zip(zip_file, algo: str | None, residual: dict, stats: dict | None, env_id: str, config: dict | None,
             where) -> Callable:
    """A plain SB3 zip flown with the residual record ``residual`` and statistics ``stats``."""
    zip_file = pathlib.Path(zip_file)
    found = zip_algo(zip_file)
    algo = algo or found
    if algo not in ALGOS:
        raise ValueError(f"{zip_file}: a model of another policy class than {ALGOS}' (SB3's PPO, SAC): the loader "
                         "cannot build it without unpickling it")
    env, task_config, residual = _residual_env(residual, env_id, config, where)
    obs_space, act_space = env.observation_space, env.action_space
    env.close()
    data = _zip_data(zip_file)
    for key, space in (("observation_space", obs_space), ("action_space", act_space)):
        shape = _zip_shape(data, key)
        if shape is not None and shape != space.shape:
            raise ValueError(f"{zip_file}: its {key} has shape {list(shape)}; {env_id} with the wrapper of {where} "
                             f"has {list(space.shape)}")
    check_model_zip(zip_file, algo, obs_space.shape[0], act_space.shape[0], where=where)
    model = build_model(zip_file, algo, data, obs_space, act_space)
    if stats is None:
        normalize = lambda obs: np.asarray(obs, np.float32)  # noqa: E731
    else:
        normalize = _normalizer(stats, obs_space.shape, where)
    return residual_controller(lambda x: model.predict(x, deterministic=True)[0], normalize, task_config,
                               **residual)


def _residual_env(residual: dict, env_id: str, config, where):
    """(the env with the residual's wrapper, its task config, residual_controller's kwargs)."""
    residual = check_residual_record(dict(residual), where)
    scale = float(residual["residual_scale"])
    kw = {"scale": scale, "mode": residual.get("residual_mode", "action") if scale else "action",
          "wind_features": bool(residual.get("wind_features", False)) if scale else False,
          "guidance_gains": residual.get("guidance_gains") or {},
          "predictor": check_predictor(residual.get("predictor")),
          "frame": residual.get("frame", "earth") if scale else "earth",
          "wind_estimate": bool(residual.get("wind_estimate", False)) if scale else False}
    try:
        env = make_vec_env(1, 0, config, env_id=env_id, training=False, residual_scale=scale, residual_mode=kw["mode"],
                           wind_features=kw["wind_features"], guidance_gains=kw["guidance_gains"],
                           predictor=kw["predictor"], frame=kw["frame"], wind_estimate=kw["wind_estimate"])
    except ValueError as exc:
        raise ValueError(f"{where}: {exc}") from None
    return env, env.get_attr("config")[0], kw


def _check_task(trained_id, trained_cfg, env_id, config, where, allow: bool) -> None:
    check_env_id(trained_id)
    cfg = {k: v for k, v in (trained_cfg or {}).items() if k not in REWARD_KEYS}
    differ = task_mismatch(trained_id, cfg, env_id, config)
    if differ and not allow:
        raise ValueError(f"{where} was trained on {trained_id} with {cfg}: another task than {env_id} with "
                         f"{config or {}} (it differs in {differ}; allow_config_mismatch flies it anyway)")


def _mlp(weights: dict, prefix: str) -> torch.nn.Sequential:
    """The tanh MLP ``prefix`` of scripts/cleanrl_ppo.py's Agent, rebuilt from its weights."""
    idx = sorted(int(k[len(prefix) + 1:].split(".")[0]) for k in weights if k.startswith(prefix + ".")
                 and k.endswith(".weight"))
    if not idx:
        raise ValueError(f"no {prefix} layers")
    layers = []
    for n, i in enumerate(idx):
        w, b = weights[f"{prefix}.{i}.weight"], weights[f"{prefix}.{i}.bias"]
        lin = torch.nn.Linear(w.shape[1], w.shape[0])
        with torch.no_grad():
            lin.weight.copy_(w)
            lin.bias.copy_(b)
        layers += [lin] + ([torch.nn.Tanh()] if n < len(idx) - 1 else [])
    return torch.nn.Sequential(*layers).eval()


def _fly_cleanrl(file, env_id, config, residual, allow) -> Callable:
    file = pathlib.Path(file)
    try:
        saved = torch.load(file, map_location="cpu", weights_only=True)
    except (OSError, RuntimeError, pickle.UnpicklingError, EOFError) as exc:
        raise ValueError(f"{file}: not a checkpoint of scripts/cleanrl_ppo.py ({type(exc).__name__}: {exc})") from None
    if not isinstance(saved, dict) or "agent" not in saved:
        raise ValueError(f"{file}: not a checkpoint of scripts/cleanrl_ppo.py (no agent)")
    if saved.get("format") != CLEANRL_FORMAT:
        if residual is None:
            raise ValueError(f"{file}: a checkpoint of an older scripts/cleanrl_ppo.py, which recorded neither its "
                             "residual scale nor its task: save it again with the current script, or give residual=")
        record = {"env_id": saved.get("env_id", env_id), "config": None, "residual": residual,
                  "clip_obs": 10.0, "epsilon": 1e-8}
    else:
        record = {k: saved[k] for k in ("env_id", "config", "residual", "clip_obs", "epsilon")}
        if residual is not None:
            raise ValueError(f"{file} records its residual {saved['residual']}: leave out residual=")
    _check_task(record["env_id"], record["config"], env_id, config, file, allow)
    env, task_config, kw = _residual_env(record["residual"], env_id, config, file)
    obs_space, act_space = env.observation_space, env.action_space
    env.close()
    try:
        actor = _mlp(saved["agent"], "actor_mean")
    except (KeyError, ValueError, RuntimeError) as exc:
        raise ValueError(f"{file}: agent.actor_mean is not the script's network ({exc})") from None
    n_in, n_out = actor[0].in_features, actor[-1].out_features
    if (n_in, n_out) != (obs_space.shape[0], act_space.shape[0]):
        raise ValueError(f"{file}: its actor maps {n_in} observations to {n_out} actions; {env_id} with its wrapper "
                         f"has {obs_space.shape[0]} and {act_space.shape[0]}")
    mean, var = (np.asarray(saved[k], np.float64).tolist() for k in ("obs_mean", "obs_var"))
    stats = {"norm_obs": True, "obs_mean": mean, "obs_var": var, "clip_obs": float(record["clip_obs"]),
             "epsilon": float(record["epsilon"])}
    normalize = _normalizer(stats, obs_space.shape, f"{file} (obs_mean, obs_var)")

    def act(x):
        with torch.no_grad():
            return actor(torch.as_tensor(x, dtype=torch.float32)).numpy()

    return residual_controller(act, normalize, task_config, **kw)


def _fly_callable(spec, env_id: str, config) -> Callable:
    if callable(spec):
        fn, name = spec, getattr(spec, "__qualname__", repr(spec))
    else:
        module, _, attr = str(spec).partition(":")
        try:
            fn = importlib.import_module(module)
            for part in attr.split("."):
                fn = getattr(fn, part)
        except Exception as exc:  # whatever importing the user's module raises
            raise ValueError(f"controller {spec}: cannot import it ({type(exc).__name__}: {exc})") from None
        if not callable(fn):
            raise ValueError(f"controller {spec}: {type(fn).__name__} is not callable")
        name = str(spec)
    envs = gym.make_vec(env_id, num_envs=2, vectorization_mode="vector_entry_point", config=config)
    obs, _ = envs.reset(seed=0)
    space = envs.single_action_space
    envs.close()
    try:
        out = np.asarray(fn(obs.copy()), dtype=np.float64)
    except Exception as exc:  # the probe: whatever the user's function raises
        raise ValueError(f"controller {name}: raised {type(exc).__name__} on a batch of 2 observations ({exc})") from None
    if out.shape != (2,) + space.shape or not np.isfinite(out).all():
        raise ValueError(f"controller {name}: returned {out.shape} actions on 2 observations (want (2, "
                         f"{space.shape[0]}), finite)")
    return fn


def load_policy(spec, config: dict | None = None, env_id: str = "ParachuteGlide-v0", *, residual: dict | None = None,
                trusted: bool = False, allow_config_mismatch: bool = False) -> Callable[[np.ndarray], np.ndarray]:
    """The batched controller ``obs (N, 14) -> actions (N, 2)`` of ``spec`` (any of
    :data:`FORMATS`, see the module) flying the task ``env_id`` with ``config``.

    ``residual``: the wrapper record of a plain SB3 zip or an older CleanRL checkpoint (a
    residual.json's fields: ``{"residual_scale": 1.0, "residual_mode": "aim"}``, or
    ``{"residual_scale": 0}``) where no file says it; refused where a file does. ``trusted``: a
    policy folder in the older pickle format (:func:`agents.training.load_policy`).
    ``allow_config_mismatch``: fly a policy folder, a zoo run or a CleanRL checkpoint on a task
    other than its own (:func:`agents.policy_folder.config_mismatch` for a folder).
    Raises FileNotFoundError for a path that is not there, ValueError for anything that cannot be
    flown as trained, before any episode.
    """
    check_env_id(env_id)
    kind = policy_format(spec)
    if kind == "callable":
        if residual is not None:
            raise ValueError("residual= is for a plain SB3 zip or a CleanRL checkpoint, not a callable")
        return _fly_callable(spec, env_id, config)
    if kind == "folder":
        if residual is not None:
            raise ValueError("a policy folder records its residual (residual.json): leave out residual=")
        folder = policy_folder_of(spec)
        differ = [] if allow_config_mismatch else config_mismatch(folder, env_id, config)
        if differ:
            raise ValueError(f"the policy in {folder} was trained on another task than {env_id} with this config: they "
                             f"differ in {differ} (allow_config_mismatch=True flies it anyway)")
        return load_folder(folder, config=config, env_id=env_id, trusted=trusted)
    if kind == "zoo":
        record = zoo_record(spec)
        if residual is not None:
            raise ValueError("an rl-zoo3 run records its wrapper (config.yml): leave out residual=")
        _check_task(record["env_id"], record["config"], env_id, config, f"rl-zoo3 run {spec}", allow_config_mismatch)
        return _fly_zip(record["zip"], record["algo"], record["residual"], record["normalization"], env_id, config,
                        where=pathlib.Path(record["zip"]).parent)
    if kind == "zip":
        path = pathlib.Path(spec)
        beside = path.parent / RESIDUAL_FILE
        if residual is not None and beside.is_file():
            raise ValueError(f"{beside} records the residual of {path.name}: leave out residual=")
        if residual is None:
            if not beside.is_file():
                raise ValueError(f"{path}: a plain SB3 zip without a wrapper record: whether it corrects the guidance "
                                 f"(agents.wrappers.ResidualGuidance, with which scale and mode) or flies the env bare "
                                 f"cannot be told; put a {RESIDUAL_FILE} beside it "
                                 '({"residual_scale": 1.0, "residual_mode": "aim"}, or {"residual_scale": 0}) or '
                                 "give residual=")
            residual = read_json(beside, "the residual record")
            where = beside
        else:
            where = f"{path} (residual={residual})"
        pkl = path.parent / LEGACY_NORM_FILE
        stats = read_vecnormalize(pkl) if pkl.is_file() else None
        return _fly_zip(path, None, residual, stats, env_id, config, where=where)
    return _fly_cleanrl(spec, env_id, config, residual, allow_config_mismatch)
