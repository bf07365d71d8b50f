"""The config of a ParachuteGlide task: :data:`DEFAULT_CONFIG`, its validation (:func:`make_config`,
:func:`env_config`) and how two configs differ as tasks (:func:`task_differences`). Re-exported by
:mod:`parachute_env.envs.task`; a module of its own so that the guidance law
(:mod:`parachute_env.guidance`) validates its config without importing the task it flies in."""

from __future__ import annotations

import dataclasses
import functools
import itertools
import math
from typing import Any

import numpy as np

from ..params import GlideParams
from ..turbulence import Dryden
from ..validate import finite_real, whole_number
from ..wind import AltitudePeriodicWind, ShearWind, TimePeriodicWind, kernel_spec
from .presets import preset_config

__all__ = ["DEFAULT_CONFIG", "PARAM_RANGE_FIELDS", "TURBULENCE_KEYS", "ACTUATOR_KEYS", "SENSOR_GROUPS", "WIND_COLUMNS",
           "FORECAST_FIELDS", "INFO_ONLY_KEYS", "REWARD_KEYS", "REWARD_MODES", "TARGET_DENSITIES", "env_config", "make_config",
           "task_differences"]

DEFAULT_CONFIG: dict[str, Any] = {
    "params": GlideParams(),
    "z_ground": 60.0,
    "control_dt": 0.5,
    "substep_dt": 0.05,
    "theta0_range": (0.0, math.radians(10.0)),
    "beta_a": 2.0,
    "beta_b": 2.0,
    "wind": AltitudePeriodicWind(),
    "wind_omega_range": None,
    "wind_amplitude_range": None,
    "wind_phase_range": None,
    "target_radius": 0.5,
    "target_density": "area",
    "control_authority": 0.05,
    "effort_cost": 0.01,
    "failure_penalty": 1.0,
    "miss_scale": 0.0,
    "theta_limit": math.radians(80.0),
    "phi_limit": math.radians(80.0),
    "rate_limit": 5.0,
    "position_limit": 500.0,
    "max_episode_steps": 400,
    "reward": "progress",
    "target_reachable": False,
    # The uncertain world (issue 31), each off by default (None / False): see the keys' comments below.
    "params_ranges": None,
    "sensor_noise": None,
    "info_truth": False,
    "turbulence": None,
    "actuator": None,
    "target_probe": "numpy",
    "wind_columns": "true",
    "wind_direction_range": None,
    "wind_forecast_error": None,
}
#: ``config["params_ranges"]``: hidden parameters. None (default: every episode flies
#: ``config["params"]``) or a dict ``{field: (low, high)}`` over PARAM_RANGE_FIELDS; each episode of
#: each parachute flies ``config["params"]`` with these fields replaced by independent uniform draws
#: U[low, high] (low == high: a fixed value), in PARAM_RANGE_FIELDS order, drawn at reset once the
#: start (theta0, wind, target) is drawn and accepted, from a child stream of the episode's generator
#: (``Generator.spawn``, which draws nothing from it): the start draws of this and every later
#: episode are those of the config without the key. Targets (the disc, ``target_reachable``'s probe)
#: are placed with the nominal parachute. The drawn values are hidden: never in the observation (``info`` holds them only with
#: ``info_truth``); ``config["params"]`` stays the nominal model a deployable controller is given,
#: and the target disc and the reward's reach R are those of the nominal model. The drop (Eq. 22)
#: is the drawn parachute's own trim (its alpha0). Refused when the env is built (ValueError naming
#: the field): an unknown field, a range that is not a finite pair with low <= high, a value the
#: model refuses (alpha0 outside (0, pi/2), k or i not positive), and, where the nominal parachute
#: is stable (C_Nalpha above :func:`parachute_env.stability.stability_boundary`), a C_Nalpha range
#: that reaches down to the boundary at any corner of the other ranges (a preset that promises a
#: stable parachute stays stable in every draw).
PARAM_RANGE_FIELDS = ("CNalpha", "CT0", "CTalpha", "alpha0", "i", "k", "R1", "R2")
#: ``config["sensor_noise"]``: the observation model. None (default: the observation is the exact
#: state) or a dict over the groups below, each a standard deviation (a number for the whole group,
#: or one per column), in the observation's units; absent groups are exact. A measurement is the
#: exact observation plus independent zero-mean Gaussian noise per column and measurement (at reset
#: and after each step), drawn from the episode's child stream after its hidden parameters (see
#: above: the start draws are unchanged, and the vector env's sub-env i and the single env seeded
#: alike measure alike), added after the compiled kernel computes the observation, then clipped to the
#: observation space's bounds (so a measurement near a bound is biased toward the inside).
#:
#: =====================  ===========  =====================================================
#: group                  columns      noise
#: =====================  ===========  =====================================================
#: ``"attitude"``         0-3          theta, phi, psi (rad; psi's noise enters sin/cos psi,
#:                                     which stay on the unit circle); 1 or 3 values
#: ``"air_velocity"``     4-6          u, v, w (V0*); 1 or 3 values
#: ``"rates"``            7-8          p, q (V0*/L); 1 or 2 values
#: ``"position"``         9-10         x1, y1 relative to the target (L); 1 or 2 values
#: ``"height"``           11           the height above ground (L); 1 value
#: ``"wind"``             12-13        the wind speed and shear (V0*, V0*/L); 1 or 2 values
#:                                     (with ``wind_columns`` "estimated": the estimate's own
#:                                     error, on top of what the sensors below give it)
#: ``"ground_velocity"``  (12-13)      the GNSS ground velocity (x1', y1'; V0*), which only
#:                                     the "estimated" wind columns read; 1 or 2 values
#: ``"position_bias"``    9-10         a drifting bias added to the position columns: a
#:                                     random walk from 0 at reset, each control step adding
#:                                     N(0, s^2) per axis (so after n steps its variance is
#:                                     n s^2); 1 or 2 values (L per step)
#: =====================  ===========  =====================================================
#:
#: A negative or non-finite value, a wrong count or an unknown group: ValueError when the env is built.
SENSOR_GROUPS = {"attitude": 3, "air_velocity": 3, "rates": 2, "position": 2, "height": 1, "wind": 2,
                 "position_bias": 2, "ground_velocity": 2}
#: ``config["wind_columns"]``: what observation columns 12 and 13 hold.
#:
#: * ``"true"`` (default): the wind speed V_w along the wind's direction and its shear dV_w/dz1 at
#:   the payload, exact (plus the ``"wind"`` noise of ``sensor_noise``), clipped to +/- 20.
#: * ``"estimated"``: what the parachute's own sensors give. Column 12 is the wind along the
#:   *forecast's* direction chi_f (the episode's wind, or its forecast with
#:   ``wind_forecast_error``), formed as ground velocity minus air velocity:
#:   (g - L_m^T (u_m + q_m e, v_m - p_m e, w_m)) . (cos chi_f, sin chi_f), where g is the GNSS
#:   ground velocity (the payload's true (x1', y1') from the model state, plus the
#:   ``"ground_velocity"`` noise), L_m the direction cosines of the measured attitude, u_m ... q_m
#:   the measured air velocity and rates (their ``sensor_noise`` groups) and e = R1 / (1 + R1) of
#:   the nominal ``config["params"]``; plus the ``"wind"`` noise. Without noise it is the true wind
#:   vector at the payload projected on chi_f (V_w cos(chi - chi_f)), to round-off. Column 13 is
#:   the finite difference of successive estimates over the measured height change,
#:   -(est_k - est_{k-1}) / (h_k - h_{k-1}) (dV/dz1; the last value is kept where the height
#:   changed by less than 1e-6 L), plus the ``"wind"`` noise; at reset, with no earlier estimate,
#:   the forecast's shear dV_w/dz1 at the measured position. A time-varying wind shows in it as
#:   shear (its change over the step is attributed to the height change), as it would to a real
#:   estimator.
#: * ``"none"``: both columns are 0 (their bounds too): no wind information in the observation.
WIND_COLUMNS = ("true", "estimated", "none")
#: ``config["wind_direction_range"]``: None (default: the wind's own ``direction``) or (low, high)
#: radians: each episode's built-in wind gets a ``direction`` drawn uniformly on [low, high] from
#: the episode's generator, after its omega, amplitude and phase (``wind_omega_range`` etc.). The
#: target disc's centre, the drift point, rotates with the wind (the drift of the steady glide
#: flown along the wind); the reachable-target probe's guidance law knows the direction. Calm air
#: or a custom wind: ValueError.
#: ``config["wind_forecast_error"]``: None (default) or a dict of standard deviations of the
#: errors of the forecast the controller is told, by field of the wind: ``"mean"``
#: (V0*), ``"amplitude"`` (V0*), ``"omega"`` (1/L or 1/time), ``"phase"`` (rad) and
#: ``"direction"`` (rad) for the periodic winds; ``"scale"``, ``"x_gradient"`` and
#: ``"direction"`` for the shear wind. Each episode's forecast is its true wind (drawn as above)
#: with each field plus an independent N(0, std^2) error (one standard normal drawn per field of
#: :data:`FORECAST_FIELDS` in its order, absent fields too), from a child stream of its own
#: (spawned from the episode's generator after the sensor stream, and after the turbulence's
#: when that is on); a forecast phase beyond MAX_PHASE is reduced modulo 2 pi. Missing fields
#: have no error. An unknown field, a std that is negative or not finite, calm air or a custom
#: wind: ValueError. With this key or ``wind_direction_range`` set, every ``info`` (reset and step;
#: constant over the episode) holds ``"wind_forecast"``, the forecast's kernel row (float64 (6,):
#: code, the four formula parameters, direction; :func:`parachute_env.wind.forecast_wind` turns
#: it into a wind), (N, 6) in the vector env.
FORECAST_FIELDS = {"periodic": ("mean", "amplitude", "omega", "phase", "direction"),
                   "shear": ("scale", "x_gradient", "direction")}
#: ``config["info_truth"]``: False (default) or True, which adds to every ``info`` (reset and step,
#: single and vector env) the hidden truth for analysis code: ``true_params`` (the parachute's
#: GlideParams as an (8,) float64 array in :data:`parachute_env.params.FIELDS` order),
#: ``true_state`` (the (11,) float64 state) and ``true_obs`` (the noise-free (14,) float32
#: observation). A deployable controller never reads them.
#: ``config["turbulence"]``: None (default: no gusts) or Dryden turbulence, a
#: :class:`parachute_env.turbulence.Dryden` or a dict ``{"sigma": (su, sv, sw), "length": (Lu, Lv,
#: Lw)}`` (V0*, L; optionally ``"spacing"``, the gust table's node spacing, default 0.5). Each
#: episode of each parachute flies its own frozen realisation (:meth:`Dryden.gust_table`, the
#: components along, across and below the mean wind's direction), drawn at reset from a child
#: stream of the episode's generator of its own (spawned after the hidden parameters' and sensor
#: noise's stream, drawing nothing from the generator): the start draws are those of the config
#: without the key, and the single env and the vector env's sub-env seeded alike fly the same
#: gusts. The gusts are hidden: the wind columns of the observation are the mean wind's.
#: ``config["actuator"]``: None (default: the riser commands act at once) or a dict with any of
#: ``"time_constant"`` (tau >= 0, a first-order lag), ``"delay"`` (a transport delay >= 0, in time
#: units, a whole number of ``substep_dt``) and ``"rate_limit"`` (> 0, the largest rate of change
#: of the output in action units per unit time; inf: none). The command of control step n is
#: issued at its start and reaches the lag ``delay`` later (before the first command arrives the
#: actuator holds 0); the lag's output moves toward it exactly for a held command, its change per
#: substep clipped by the rate limit (a ramp), and each substep flies the output's exact mean over
#: it (:func:`parachute_env._kernels.actuate`). The effort is charged on the commands. Every reset starts the actuator at 0.
#: ``config["target_probe"]``: how ``target_reachable`` flies its probes, "numpy" (default: the
#: guidance law step by step, the targets the Gusty preset always had) or "compiled" (the same
#: law compiled, :mod:`parachute_env.envs._probe_kernels`: the same targets to round-off, at a
#: small fraction of the cost; the Field preset's).
TARGET_PROBES = ("numpy", "compiled")
TURBULENCE_KEYS = ("sigma", "length", "spacing")
ACTUATOR_KEYS = ("time_constant", "delay", "rate_limit")
_BUILT_IN = (AltitudePeriodicWind, TimePeriodicWind, ShearWind)
#: Config keys that shape only the reward: a policy or a planner may fly a config that differs in these.
REWARD_KEYS = ("reward", "effort_cost", "failure_penalty", "miss_scale")
#: Config keys that shape only what ``info`` holds (not the task): ignored by :func:`task_differences`.
INFO_ONLY_KEYS = ("info_truth",)
#: Values of config["target_density"]: targets uniform over the disc's area, or uniform in their
#: distance from its centre (as many within 0.1 of the radius as in the outermost tenth).
TARGET_DENSITIES = ("area", "radius")
#: Values of config["reward"]: "progress" (potential-based shaping, the env's own) or "landing".
REWARD_MODES = ("progress", "landing")


def _number(key: str, value, *, positive=False, nonneg=False) -> float:
    return finite_real(f"config[{key!r}]", value, positive=positive, nonneg=nonneg)


def _range(key: str, value, *, optional=False):
    if value is None and optional:
        return None
    try:
        lo, hi = value
    except (TypeError, ValueError):
        raise ValueError(f"config[{key!r}] must be a pair (low, high), got {value!r}") from None
    lo, hi = _number(key, lo), _number(key, hi)
    if not lo <= hi:
        raise ValueError(f"config[{key!r}] must have low <= high, got {value!r}")
    return lo, hi


def env_config(owner: str, preset: str | None, config: dict | None, overrides: dict[str, Any],
               step_limit: int | None = None) -> dict[str, Any]:
    """The validated config of an env constructor ``owner`` (its qualified name): the preset's
    config (DEFAULT_CONFIG for None) updated by ``config`` (unknown keys: ValueError) and the
    keyword ``overrides`` (an unknown keyword is the TypeError Python raises for it), with
    ``max_episode_steps`` lowered to ``step_limit`` where that is smaller."""
    for key in overrides:
        if key not in DEFAULT_CONFIG:
            raise TypeError(f"{owner}() got an unexpected keyword argument {key!r}; "
                            f"the config keys are {sorted(DEFAULT_CONFIG)}")
    if config is not None and not isinstance(config, dict):
        raise ValueError(f"config must be a dict, got {type(config).__name__}")
    cfg = make_config(preset_config(preset, config), **overrides)
    if step_limit is not None:
        whole_number("max_episode_steps", step_limit, 1)
        cfg["max_episode_steps"] = min(cfg["max_episode_steps"], int(step_limit))
    return cfg


def make_config(config: dict | None = None, **overrides) -> dict[str, Any]:
    """DEFAULT_CONFIG updated by ``config`` and keyword overrides, validated."""
    cfg = dict(DEFAULT_CONFIG)
    for source in (config or {}, overrides):
        for key, value in source.items():
            if key not in DEFAULT_CONFIG:
                raise ValueError(f"unknown config key {key!r}; known keys: {sorted(DEFAULT_CONFIG)}")
            cfg[key] = value
    if not isinstance(cfg["params"], GlideParams):
        raise ValueError(f"config['params'] must be a GlideParams, got {cfg['params']!r}")
    for key in ("z_ground", "control_dt", "substep_dt", "position_limit", "rate_limit"):
        cfg[key] = _number(key, cfg[key], positive=True)
    for key in ("beta_a", "beta_b"):
        cfg[key] = _number(key, cfg[key])
        if cfg[key] <= -1:
            raise ValueError(f"config[{key!r}] must be > -1 (Beta(a+1, b+1)), got {cfg[key]}")
    for key in ("target_radius", "control_authority", "effort_cost", "failure_penalty", "miss_scale"):
        cfg[key] = _number(key, cfg[key], nonneg=True)
    for key in ("theta_limit", "phi_limit"):
        cfg[key] = _number(key, cfg[key], positive=True)
        if cfg[key] >= math.pi / 2:
            raise ValueError(f"config[{key!r}] must be below pi/2 (the Euler-angle singularity), got {cfg[key]}")
    lo, hi = cfg["theta0_range"] = _range("theta0_range", cfg["theta0_range"])
    if max(abs(lo), abs(hi)) >= cfg["theta_limit"]:
        raise ValueError(f"config['theta0_range'] {cfg['theta0_range']} must lie inside +/- theta_limit")
    for key in ("wind_omega_range", "wind_amplitude_range", "wind_phase_range"):
        cfg[key] = _range(key, cfg[key], optional=True)
        if cfg[key] is not None and not isinstance(cfg["wind"], (AltitudePeriodicWind, TimePeriodicWind)):
            raise ValueError(f"config[{key!r}] randomises a periodic wind; config['wind'] is {cfg['wind']!r}")
    kernel_spec(cfg["wind"])  # None or a callable
    ratio = cfg["control_dt"] / cfg["substep_dt"]
    if abs(ratio - round(ratio)) > 1e-9 or round(ratio) < 1:
        raise ValueError(f"config['control_dt'] must be a whole multiple of config['substep_dt'], "
                         f"got {cfg['control_dt']} and {cfg['substep_dt']}")
    if cfg["reward"] not in REWARD_MODES:
        raise ValueError(f"config['reward'] must be one of {REWARD_MODES}, got {cfg['reward']!r}")
    if cfg["miss_scale"] and cfg["reward"] != "landing":
        raise ValueError(f"config['miss_scale'] shapes the landing reward's miss penalty: give config['reward'] "
                         f"'landing', got {cfg['reward']!r}")
    if cfg["target_density"] not in TARGET_DENSITIES:
        raise ValueError(f"config['target_density'] must be one of {TARGET_DENSITIES}, got {cfg['target_density']!r}")
    if not isinstance(cfg["target_reachable"], bool):
        raise ValueError(f"config['target_reachable'] must be True or False, got {cfg['target_reachable']!r}")
    cfg["params_ranges"] = _params_ranges(cfg["params_ranges"], cfg["params"])
    cfg["sensor_noise"] = _sensor_noise(cfg["sensor_noise"])
    if not isinstance(cfg["info_truth"], bool):
        raise ValueError(f"config['info_truth'] must be True or False, got {cfg['info_truth']!r}")
    if not isinstance(cfg["wind_columns"], str) or cfg["wind_columns"] not in WIND_COLUMNS:
        raise ValueError(f"config['wind_columns'] must be one of {WIND_COLUMNS}, got {cfg['wind_columns']!r}")
    cfg["wind_direction_range"] = _range("wind_direction_range", cfg["wind_direction_range"], optional=True)
    if cfg["wind_direction_range"] is not None and not isinstance(cfg["wind"], _BUILT_IN):
        raise ValueError(f"config['wind_direction_range'] turns a built-in wind (AltitudePeriodicWind, "
                         f"TimePeriodicWind, ShearWind); config['wind'] is {cfg['wind']!r}")
    cfg["wind_forecast_error"] = _forecast_error(cfg["wind_forecast_error"], cfg["wind"])
    steps = cfg["max_episode_steps"]
    whole_number("config['max_episode_steps']", steps, 1)
    cfg["max_episode_steps"] = int(steps)
    if cfg["target_probe"] not in TARGET_PROBES:
        raise ValueError(f"config['target_probe'] must be one of {TARGET_PROBES}, got {cfg['target_probe']!r}")
    cfg["turbulence"] = _turbulence(cfg["turbulence"])
    cfg["actuator"] = _actuator(cfg["actuator"], cfg)
    return cfg


def _turbulence(value):
    """config['turbulence'] validated: None, or a dict {"dryden": Dryden, "spacing": float}."""
    if value is None:
        return None
    if isinstance(value, dict) and set(value) == {"dryden", "spacing"} and isinstance(value["dryden"], Dryden):
        return value  # already validated
    if isinstance(value, Dryden):
        return {"dryden": value, "spacing": 0.5}
    if not isinstance(value, dict):
        raise ValueError(f"config['turbulence'] must be None, a Dryden or a dict {{'sigma': (su, sv, sw), "
                         f"'length': (Lu, Lv, Lw)}}, got {value!r}")
    unknown = set(value) - set(TURBULENCE_KEYS)
    if unknown:
        raise ValueError(f"config['turbulence'] has unknown keys {sorted(unknown)}; known: {list(TURBULENCE_KEYS)}")
    for key in ("sigma", "length"):
        if key not in value:
            raise ValueError(f"config['turbulence'] needs {key!r} (three numbers: u, v, w)")
    try:
        dryden = Dryden(sigma=value["sigma"], length=value["length"])
    except ValueError as exc:
        raise ValueError(f"config['turbulence']: {exc}") from None
    spacing = finite_real("config['turbulence']['spacing']", value.get("spacing", 0.5), positive=True)
    return {"dryden": dryden, "spacing": spacing}


def _actuator(value, cfg):
    """config['actuator'] validated: None, or a dict with all of ACTUATOR_KEYS (floats)."""
    if value is None:
        return None
    if not isinstance(value, dict):
        raise ValueError(f"config['actuator'] must be None or a dict over {list(ACTUATOR_KEYS)}, got {value!r}")
    unknown = set(value) - set(ACTUATOR_KEYS)
    if unknown:
        raise ValueError(f"config['actuator'] has unknown keys {sorted(unknown)}; known: {list(ACTUATOR_KEYS)}")
    tau = finite_real("config['actuator']['time_constant']", value.get("time_constant", 0.0), nonneg=True)
    delay = finite_real("config['actuator']['delay']", value.get("delay", 0.0), nonneg=True)
    rate = value.get("rate_limit", math.inf)
    if not (isinstance(rate, (int, float)) and not isinstance(rate, bool) and rate > 0 and not math.isnan(rate)):
        raise ValueError(f"config['actuator']['rate_limit'] must be a number > 0 (inf: none), got {rate!r}")
    q = delay / cfg["substep_dt"]
    if abs(q - round(q)) > 1e-9:
        raise ValueError(f"config['actuator']['delay'] must be a whole number of substeps (substep_dt = "
                         f"{cfg['substep_dt']}), got {delay}")
    horizon = cfg["max_episode_steps"] * cfg["control_dt"]
    if delay >= horizon:
        raise ValueError(f"config['actuator']['delay'] = {delay} is not shorter than the episode "
                         f"(max_episode_steps * control_dt = {horizon:g}): no command would ever act")
    return {"time_constant": tau, "delay": delay, "rate_limit": float(rate)}


@functools.lru_cache(maxsize=256)
def _boundary(params: GlideParams) -> float:
    """The stability boundary of ``params`` (memoised: a config is validated again wherever it is
    flown, and each boundary is a root search)."""
    from ..stability import stability_boundary  # scipy: only when a C_Nalpha range is given

    return stability_boundary(params)


def _params_ranges(value, nominal: GlideParams):
    """config['params_ranges'] validated: None, or a dict field -> (low, high) floats."""
    if value is None:
        return None
    if not isinstance(value, dict):
        raise ValueError(f"config['params_ranges'] must be None or a dict {{field: (low, high)}}, got {value!r}")
    out = {}
    for field, rng in value.items():
        if field not in PARAM_RANGE_FIELDS:
            raise ValueError(f"config['params_ranges'] has an unknown field {field!r}; known: {list(PARAM_RANGE_FIELDS)}")
        name = f"config['params_ranges'][{field!r}]"
        try:
            lo, hi = rng
        except (TypeError, ValueError):
            raise ValueError(f"{name} must be a pair (low, high), got {rng!r}") from None
        lo, hi = finite_real(name, lo), finite_real(name, hi)
        if not lo <= hi:
            raise ValueError(f"{name} must have low <= high, got {rng!r}")
        out[field] = (lo, hi)
    for field, (lo, hi) in out.items():
        for end in (lo, hi):
            try:
                dataclasses.replace(nominal, **{field: end})
            except ValueError as exc:
                raise ValueError(f"config['params_ranges'][{field!r}] = {out[field]} leaves the model's "
                                 f"validity: {exc}") from None
    if "CNalpha" in out:
        try:
            stable = nominal.CNalpha > _boundary(nominal)
        except ValueError:
            stable = False
        if stable:
            others = [f for f in out if f != "CNalpha"]
            worst = -math.inf
            for corner in itertools.product(*(out[f] for f in others)):
                try:
                    worst = max(worst, _boundary(dataclasses.replace(nominal, **dict(zip(others, corner)))))
                except ValueError as exc:
                    raise ValueError(f"config['params_ranges']: no stability boundary at the corner "
                                     f"{dict(zip(others, corner))} of the ranges ({exc})") from None
            if out["CNalpha"][0] <= worst:
                raise ValueError(f"config['params_ranges']['CNalpha'] = {out['CNalpha']} reaches the stability "
                                 f"boundary C_Nalpha = {worst:.4f} (at a corner of the other ranges) while the "
                                 f"nominal parachute (C_Nalpha = {nominal.CNalpha}) is stable: raise its low end "
                                 "above the boundary, or give an unstable nominal params")
    return out


def _sensor_noise(value):
    """config['sensor_noise'] validated: None, or a dict group -> float64 array of the group's width."""
    if value is None:
        return None
    if not isinstance(value, dict):
        raise ValueError(f"config['sensor_noise'] must be None or a dict {{group: std}}, got {value!r}")
    out = {}
    for group, std in value.items():
        if group not in SENSOR_GROUPS:
            raise ValueError(f"config['sensor_noise'] has an unknown group {group!r}; known: {list(SENSOR_GROUPS)}")
        width = SENSOR_GROUPS[group]
        try:
            arr = np.array(std, dtype=np.float64)
        except (TypeError, ValueError):
            raise ValueError(f"config['sensor_noise'][{group!r}] must be a number or {width} numbers, got {std!r}") from None
        if arr.ndim == 0:
            arr = np.full(width, float(arr))
        if arr.shape != (width,) or (width == 1 and np.ndim(std) > 1):
            raise ValueError(f"config['sensor_noise'][{group!r}] must be a number or {width} numbers "
                             f"(one per column), got shape {np.shape(std)}")
        if not np.all(np.isfinite(arr)) or np.any(arr < 0):
            raise ValueError(f"config['sensor_noise'][{group!r}] must be finite and >= 0, got {std!r}")
        arr.setflags(write=False)
        out[group] = arr
    return out


def _forecast_error(value, wind):
    """config['wind_forecast_error'] validated: None, or a dict field -> std (float >= 0)."""
    if value is None:
        return None
    if not isinstance(value, dict):
        raise ValueError(f"config['wind_forecast_error'] must be None or a dict {{field: std}}, got {value!r}")
    if not isinstance(wind, _BUILT_IN):
        raise ValueError(f"config['wind_forecast_error'] perturbs the forecast of a built-in wind (AltitudePeriodicWind, "
                         f"TimePeriodicWind, ShearWind); config['wind'] is {wind!r}")
    known = FORECAST_FIELDS["shear" if isinstance(wind, ShearWind) else "periodic"]
    out = {}
    for field, std in value.items():
        if field not in known:
            raise ValueError(f"config['wind_forecast_error'] has an unknown field {field!r} for a "
                             f"{type(wind).__name__}; known: {list(known)}")
        out[field] = finite_real(f"config['wind_forecast_error'][{field!r}]", std, nonneg=True)
    return out


def task_differences(a: dict, b: dict) -> list[str]:
    """The keys in which two validated configs (``make_config``) differ as tasks: every key but
    REWARD_KEYS and INFO_ONLY_KEYS, compared with ``==`` (params and the built-in winds are frozen
    dataclasses; params_ranges and sensor_noise dicts by their values)."""
    return sorted(k for k in a if k not in REWARD_KEYS and k not in INFO_ONLY_KEYS and not _same(a[k], b[k]))


def _same(a, b) -> bool:
    if isinstance(a, dict) and isinstance(b, dict):  # params_ranges, sensor_noise (arrays)
        return a.keys() == b.keys() and all(np.array_equal(a[k], b[k]) for k in a)
    try:
        return bool(a == b)
    except Exception:  # noqa: BLE001  (a custom wind without a usable ==)
        return a is b
