"""The config of a ParachuteGlide task: :data:`DEFAULT_CONFIG`, its validation (:func:`make_config`,
:func:`env_config`) and how two configs differ as tasks (:func:`task_differences`). Re-exported by
:mod:`parachute_env.envs.task`; a module of its own so that the guidance law
(:mod:`parachute_env.guidance`) validates its config without importing the task it flies in."""

from __future__ import annotations

import math
from typing import Any

from ..params import GlideParams
from ..validate import finite_real, whole_number
from ..wind import AltitudePeriodicWind, TimePeriodicWind, kernel_spec
from .presets import preset_config

__all__ = ["DEFAULT_CONFIG", "REWARD_KEYS", "REWARD_MODES", "TARGET_DENSITIES", "env_config", "make_config",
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
}
#: Config keys that shape only the reward: a policy or a planner may fly a config that differs in these.
REWARD_KEYS = ("reward", "effort_cost", "failure_penalty", "miss_scale")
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
    steps = cfg["max_episode_steps"]
    whole_number("config['max_episode_steps']", steps, 1)
    cfg["max_episode_steps"] = int(steps)
    return cfg


def task_differences(a: dict, b: dict) -> list[str]:
    """The keys in which two validated configs (``make_config``) differ as tasks: every key but
    REWARD_KEYS, compared with ``==`` (params and the built-in winds are frozen dataclasses)."""
    return sorted(k for k in a if k not in REWARD_KEYS and not _same(a[k], b[k]))


def _same(a, b) -> bool:
    try:
        return bool(a == b)
    except Exception:  # noqa: BLE001  (a custom wind without a usable ==)
        return a is b
