"""A stress matrix of controllers by conditions, each condition a config override of one task:
`parachute-glide stress-test --env-id ParachuteGlide-v0 --controller guidance --controller
predictor_corrector --n-episodes 200 --seed 50000 --json stress.json --plot stress.png`.

Every controller is built from the task's NOMINAL config (the env's own, without the condition)
and flies each condition's env: the env flies the mismatched parachute, the noisy sensors, the
delayed actuator or the other wind; the controller keeps what it was told. Each cell is
agents.evaluation.evaluate(controller, n_episodes=N, seed=S, config=override, env_id=ID) (sub-env i
replays the single env seeded S + i), so every controller flies the same episodes in a condition.

Controllers (``--controller``, repeated): ``guidance`` (the guidance law with its default gains),
``guidance_calibrated`` (the same with its median landing offset on ``--calibration-episodes``
episodes of the nominal task from seed 0 aimed out, agents.evaluation.calibrated_controller),
``guidance_identified`` (agents.guidance.WindIdentifiedGuidance), ``predictor_corrector``
(deployable, agents.predictor.PredictorCorrector, its rollouts in the identified wind where the
nominal wind is altitude-periodic or calm, else in the forecast, as ``parachute-glide evaluate``
builds it), ``predictor_estimating`` (deployable, agents.estimation.EstimatingPredictorCorrector:
the same on a Kalman filter of position and wind, flying a Smith predictor of the nominal actuator
and identifying an actuation delay of 0-2 control steps the nominal task does not declare),
``predictor_ekf`` (deployable, agents.kalman.EKFPredictorCorrector: the same with one extended
Kalman filter of the state, the wind's departure and six model parameters as its estimator),
``oracle_predictor`` (an oracle: agents.predictor.OraclePredictorCorrector, bound to
each cell's env, so it reads the true state and parameters; refused in a cell whose wind it cannot
identify), or any policy spec agents.load_policy takes (a task id: its shipped policy; a policy
folder; an SB3 zip; ...). A policy folder trained on another task config than the nominal one is
refused unless ``--allow-config-mismatch``. A named controller but ``guidance_calibrated`` takes
guidance gains (parachute_env.guidance.GuidanceGains fields) over its own as
``NAME:GAIN=VALUE[,GAIN=VALUE...]``, e.g. ``predictor_ekf:k_tgo=3.25`` (the joint filter with a
gentler terminal turn gain); the spec is its key in the JSON, and an unknown or bad gain is an error
before any compute.

Conditions (``--conditions NAME ...`` runs a subset; default all), the override of the task's
config (``cfg``: the nominal task's validated config):

========================  ==========================================================================
name                      override
========================  ==========================================================================
``nominal``               ``{}``
``P_{-20,-10,+10,+20}pct``  model mismatch, P one of ``CNalpha``, ``CT0``, ``alpha0``, ``i``:
                          ``params_ranges = {**cfg["params_ranges"], P: (v, v)}`` with
                          ``v = getattr(cfg["params"], P) * (1 + x)``, x = -0.2, -0.1, 0.1, 0.2 (every
                          episode flies that parachute; the nominal one stays the model). A cell
                          make_config refuses (a C_Nalpha at or below the stability boundary of a
                          stable nominal parachute) is reported ``{"refused": why}``
``noise_1pct``            ``sensor_noise``: std = 0.01 x :data:`NOISE_SCALES` per group
``noise_3pct``            the same at 0.03
``noise_field``           ``sensor_noise = parachute_env.envs.presets.FIELD_SENSORS``
``delay_1``, ``delay_2``  ``actuator = {**cfg["actuator"], "delay": k * cfg["control_dt"]}``, k = 1, 2
``time_periodic``         ``wind = TimePeriodicWind(mean=1, amplitude=0.2, omega=0.3)``, the wind
                          ranges (``wind_omega_range``, ...) None
``turbulence``            ``turbulence = parachute_env.envs.presets.TURBULENCE`` (Dryden)
``wind_mean_-30pct``      ``wind = replace(cfg["wind"], mean=0.7 * mean)`` (refused in calm air)
``wind_mean_+30pct``      ``wind = replace(cfg["wind"], mean=1.3 * mean)``
``crosswind``             ``wind = replace(cfg["wind"], direction=pi / 2)``: the controllers are not
                          told (their nominal wind blows along +x1)
``wide_targets``          ``target_radius = 0.9``
========================  ==========================================================================

Left out: a shear wind (parachute_env.wind.ShearWind with its defaults: the steady glide does not
land in it, so the env refuses to place targets), and winds of two altitude components or shear
plus periodic (no built-in wind: a custom wind callable flies the numpy path, far slower than the
compiled kernels every other cell flies).

The JSON: ``{"env_id", "seed", "n_episodes", "conditions": {name: override as JSON}, "controllers":
{name: {"privileged": bool, "cells": {condition: {"median_miss", "cep90", "failure_rate"} or
{"refused": why}}}}}`` (L). ``--plot`` writes a heatmap of the median misses (controllers by
conditions, log colour scale, values annotated). Cells run in ``--workers`` processes (default
min(2, CPUs); 1: in this process); the numbers do not depend on it. Every output is checked before
any computation and written whole at the end, the JSON last. Seeds: 0-999 calibrate the
``guidance_calibrated`` baseline; evaluate from ``--seed`` on, apart from them.
"""

from __future__ import annotations

import argparse
import concurrent.futures
import dataclasses
import math
import multiprocessing
import os
import pathlib

import numpy as np

import parachute_env
from parachute_glide._args import add_alias, check_outputs, write_outputs

#: The controllers given by name (the rest are policy specs); True for an oracle.
NAMED_CONTROLLERS = {"guidance": False, "guidance_calibrated": False, "guidance_identified": False,
                     "predictor_corrector": False, "predictor_estimating": False, "predictor_ekf": False,
                     "oracle_predictor": True}

#: The model-mismatch parameters (GlideParams fields) and their relative offsets.
MISMATCH_FIELDS = ("CNalpha", "CT0", "alpha0", "i")
MISMATCH_OFFSETS = (-20, -10, 10, 20)

#: The observation noise conditions' scales: ``noise_Xpct`` draws each group's noise with a standard
#: deviation of X % of these (the observation's units; see parachute_env.envs.config.SENSOR_GROUPS):
#: attitude 1 rad (theta, phi, psi), air velocity 1 V0* (the steady glide's airspeed), rates 0.1
#: V0*/L (p, q), position 10 L (x1, y1 relative to the target: a third of the reach z_ground
#: tan(alpha0) = 28 L of the default task), height 30 L (mid-descent of the 60 L drop), wind
#: speed 1 V0* and shear 0.01 V0*/L (the paper's wind's mean and its amplitude times omega).
NOISE_SCALES = {"attitude": 1.0, "air_velocity": 1.0, "rates": 0.1, "position": 10.0, "height": 30.0,
                "wind": (1.0, 0.01)}
NOISE_LEVELS = {"noise_1pct": 0.01, "noise_3pct": 0.03}


def _mismatch_name(field: str, pct: int) -> str:
    return f"{field}_{pct:+d}pct"


#: Every condition, in the matrix's order.
CONDITIONS = (("nominal",) + tuple(_mismatch_name(f, p) for f in MISMATCH_FIELDS for p in MISMATCH_OFFSETS)
              + tuple(NOISE_LEVELS) + ("noise_field", "delay_1", "delay_2", "time_periodic", "turbulence",
                                       "wind_mean_-30pct", "wind_mean_+30pct", "crosswind", "wide_targets"))


class Refused(ValueError):
    """A condition the task cannot fly (the message says why)."""


def condition_override(name: str, cfg: dict) -> dict:
    """The config override of condition ``name`` on the task whose validated nominal config is
    ``cfg`` (see the module's table); :class:`Refused` where the condition does not apply."""
    from parachute_env.envs.presets import FIELD_SENSORS, TURBULENCE
    from parachute_env.wind import TimePeriodicWind

    if name == "nominal":
        return {}
    for field in MISMATCH_FIELDS:
        for pct in MISMATCH_OFFSETS:
            if name == _mismatch_name(field, pct):
                v = float(getattr(cfg["params"], field)) * (1.0 + pct / 100.0)
                return {"params_ranges": {**(cfg["params_ranges"] or {}), field: (v, v)}}
    if name in NOISE_LEVELS:
        frac = NOISE_LEVELS[name]
        return {"sensor_noise": {g: (tuple(frac * s for s in scale) if isinstance(scale, tuple) else frac * scale)
                                 for g, scale in NOISE_SCALES.items()}}
    if name == "noise_field":
        return {"sensor_noise": dict(FIELD_SENSORS)}
    if name in ("delay_1", "delay_2"):
        k = int(name[-1])
        return {"actuator": {**(cfg["actuator"] or {}), "delay": k * float(cfg["control_dt"])}}
    if name == "time_periodic":
        return {"wind": TimePeriodicWind(mean=1.0, amplitude=0.2, omega=0.3), "wind_omega_range": None,
                "wind_amplitude_range": None, "wind_phase_range": None}
    if name == "turbulence":
        return {"turbulence": dict(TURBULENCE)}
    if name in ("wind_mean_-30pct", "wind_mean_+30pct", "crosswind"):
        wind = cfg["wind"]
        if name == "crosswind":
            if wind is None or not hasattr(wind, "direction"):
                raise Refused(f"the task's wind {wind!r} has no direction to turn")
            return {"wind": dataclasses.replace(wind, direction=math.pi / 2)}
        if wind is None or not hasattr(wind, "mean"):
            raise Refused(f"the task's wind {wind!r} has no mean to scale")
        scale = 0.7 if "-30" in name else 1.3
        return {"wind": dataclasses.replace(wind, mean=scale * float(wind.mean))}
    if name == "wide_targets":
        return {"target_radius": 0.9}
    raise KeyError(name)


def _jsonable(value):
    """An override as JSON: winds and other dataclasses as {"type", fields}, tuples as lists."""
    if dataclasses.is_dataclass(value) and not isinstance(value, type):
        return {"type": type(value).__name__, **{f.name: _jsonable(getattr(value, f.name))
                                                   for f in dataclasses.fields(value)}}
    if isinstance(value, dict):
        return {str(k): _jsonable(v) for k, v in value.items()}
    if isinstance(value, (list, tuple, np.ndarray)):
        return [_jsonable(v) for v in value]
    if isinstance(value, (np.floating, np.integer)):
        return value.item()
    return value


def check_condition(env_id: str, override: dict) -> None:
    """:class:`Refused` (with make_config's reason) where the task's config with ``override`` is refused."""
    from parachute_env.envs.config import make_config
    from parachute_env.envs.presets import preset_config

    try:
        make_config(preset_config(env_id, override))
    except ValueError as err:
        raise Refused(str(err)) from None


def build_parser() -> argparse.ArgumentParser:
    ap = argparse.ArgumentParser(prog="parachute-glide stress-test", description=__doc__,
                                 formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--env-id", default="ParachuteGlide-v0",
                    help=f"the task, one of {', '.join(parachute_env.ENV_IDS)}")
    ap.add_argument("--controller", action="append", default=None, metavar="NAME_OR_SPEC",
                    help=f"a controller (repeat for more): one of {', '.join(NAMED_CONTROLLERS)}, any of these "
                         "except guidance_calibrated also as NAME:GAIN=VALUE,... (guidance gains over its own, e.g. "
                         "predictor_ekf:k_tgo=3.25), or a policy spec agents.load_policy takes (a task id, a "
                         "policy folder, ...)")
    ap.add_argument("--n-episodes", type=int, default=100, help="episodes each cell flies")
    add_alias(ap, "--episodes", "--n-episodes", dest="n_episodes", type=int)
    ap.add_argument("--seed", type=int, default=1000)
    ap.add_argument("--conditions", nargs="+", default=None, metavar="NAME",
                    help=f"the conditions to run (default every one): {', '.join(CONDITIONS)}")
    ap.add_argument("--workers", type=int, default=None, help="processes the cells run in (default min(2, CPUs))")
    ap.add_argument("--calibration-episodes", type=int, default=1000,
                    help="episodes (seeds 0, 1, ...) of the nominal task guidance_calibrated is calibrated on")
    ap.add_argument("--allow-config-mismatch", action="store_true",
                    help="fly a policy folder trained on another task config")
    ap.add_argument("--json", type=pathlib.Path, default=None)
    ap.add_argument("--plot", type=pathlib.Path, default=None, help="heatmap of the median misses (an image)")
    return ap


def _policy_folder(spec: str):
    from agents.policy_folder import SHIPPED_POLICIES

    return SHIPPED_POLICIES.get(spec, spec)


def _load_policy(spec: str, env_id: str, allow: bool):
    import agents

    return agents.load_policy(_policy_folder(spec), env_id=env_id, allow_config_mismatch=allow)


def _build(name: str, env_id: str, calibrated, allow: bool):
    """The controller ``name`` (a name, a name with guidance gains, ``NAME:GAIN=VALUE,...``, or a
    policy spec) built from the nominal task (``calibrated``: the calibrated guidance)."""
    import gymnasium as gym

    from ._controllers import named_controller, parse_spec

    if name == "guidance_calibrated":
        return calibrated
    base, gains = parse_spec(name, NAMED_CONTROLLERS)
    if base not in NAMED_CONTROLLERS:
        return _load_policy(name, env_id, allow)
    if base == "oracle_predictor":  # binds to each cell's env: its true state and parameters
        return named_controller(base, None, gains=gains)
    return named_controller(base, gym.make(env_id).unwrapped.config, gains=gains)


def bind_nominal(controller, nominal: dict):
    """``controller`` with its ``bind`` (if any) handed the nominal config rather than the env's
    own, where it is deployable: a controller that takes its nominal task from the env it is bound
    to (a policy's predictor-corrector) keeps the nominal task in every condition. An oracle binds
    to the env itself (it reads the truth, its label says so). Returns ``controller``."""
    from agents.evaluation import is_privileged
    from agents.rollouts import NominalView

    bind = getattr(controller, "bind", None)
    if bind is None or is_privileged(controller):
        return controller

    def nominal_bind(env):
        bind(NominalView(nominal, int(getattr(env, "num_envs", 1))))
        return controller

    try:
        controller.bind = nominal_bind
    except AttributeError:  # (a controller whose attributes are fixed)
        raise ValueError(f"cannot bind {controller!r} to the nominal task") from None
    return controller


def run_cell(job: tuple) -> dict:
    """One cell: ``job = (env_id, controller name, calibrated guidance or None, allow, condition,
    override, n_episodes, seed)``; its statistics, or ``{"refused": why}`` where the controller
    cannot fly the condition (a ValueError before the first step, as an oracle's bind)."""
    from agents.evaluation import evaluate

    env_id, name, calibrated, allow, cond, override, n, seed = job
    if name.partition(":")[0] == "oracle_predictor":
        from parachute_env.envs.config import make_config
        from parachute_env.envs.presets import preset_config

        from ._controllers import identifiable

        cfg = make_config(preset_config(env_id, override))
        wind = cfg["wind"]
        if not identifiable(cfg):
            return {"refused": f"the oracle predictor-corrector identifies only altitude-periodic winds and calm air, "
                               f"not {wind!r}"}
    import gymnasium as gym

    controller = bind_nominal(_build(name, env_id, calibrated, allow), gym.make(env_id).unwrapped.config)
    s = evaluate(controller, n, seed=seed, config=override, env_id=env_id).to_dict()
    return {k: s[k] for k in ("median_miss", "cep90", "failure_rate")}


def plot(out: dict, path: pathlib.Path) -> None:
    """Heatmap of the median misses: controllers by conditions, log colour scale, values annotated."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    from matplotlib.colors import LogNorm

    ctrls = list(out["controllers"])
    conds = list(out["conditions"])
    m = np.full((len(ctrls), len(conds)), np.nan)
    for i, c in enumerate(ctrls):
        for j, k in enumerate(conds):
            cell = out["controllers"][c]["cells"][k]
            if "median_miss" in cell:
                m[i, j] = cell["median_miss"]
    floor = 1e-3
    shown = np.where(np.isfinite(m), np.maximum(m, floor), np.nan)
    hi = np.nanmax(shown) if np.isfinite(shown).any() else 1.0
    lo = np.nanmin(shown) if np.isfinite(shown).any() else floor
    fig, ax = plt.subplots(figsize=(max(6.0, 2.5 + 0.45 * len(conds)), 2.2 + 0.45 * len(ctrls)))
    cmap = matplotlib.colormaps["viridis"].with_extremes(bad="0.85")
    norm = LogNorm(vmin=lo, vmax=max(hi, lo * 1.01))
    im = ax.imshow(np.ma.masked_invalid(shown), cmap=cmap, norm=norm, aspect="auto")
    for i in range(len(ctrls)):
        for j in range(len(conds)):
            if np.isfinite(m[i, j]):
                ax.text(j, i, f"{m[i, j]:.2f}", ha="center", va="center", fontsize=6.5,
                        color="k" if norm(shown[i, j]) > 0.6 else "w")
            else:
                ax.text(j, i, "refused", ha="center", va="center", fontsize=6, color="k")
    ax.set_xticks(range(len(conds)), conds, rotation=60, ha="right", fontsize=8)
    labels = [f"{c} [oracle]" if out["controllers"][c]["privileged"] else c for c in ctrls]
    ax.set_yticks(range(len(ctrls)), labels, fontsize=8)
    fig.colorbar(im, ax=ax, label="median miss [L]", fraction=0.03, pad=0.01)
    ax.set_title(f"{out['env_id']}: median miss, {out['n_episodes']} episodes from seed {out['seed']}", fontsize=9)
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)


def run(argv=None) -> dict:
    """The command; returns the JSON it writes."""
    ap = build_parser()
    args = ap.parse_args(argv)
    if args.env_id not in parachute_env.ENV_IDS:
        ap.error(f"unknown --env-id {args.env_id!r}; registered: {', '.join(parachute_env.ENV_IDS)}")
    if not args.controller:
        ap.error("give at least one --controller NAME_OR_SPEC")
    if len(set(args.controller)) != len(args.controller):
        ap.error(f"--controller names a controller twice: {args.controller}")
    if args.n_episodes < 1:
        ap.error(f"--n-episodes must be >= 1, got {args.n_episodes}")
    conds = list(CONDITIONS) if args.conditions is None else list(args.conditions)
    unknown = [c for c in conds if c not in CONDITIONS]
    if unknown:
        ap.error(f"unknown condition(s) {unknown}; known: {', '.join(CONDITIONS)}")
    if len(set(conds)) != len(conds):
        ap.error(f"--conditions names a condition twice: {conds}")
    workers = min(2, os.cpu_count() or 1) if args.workers is None else args.workers
    if workers < 1:
        ap.error(f"--workers must be >= 1, got {workers}")
    if "guidance_calibrated" in args.controller:
        if args.calibration_episodes < 1:
            ap.error(f"--calibration-episodes must be >= 1 for guidance_calibrated, got {args.calibration_episodes}")
        if args.seed < args.calibration_episodes:
            ap.error(f"--seed {args.seed} overlaps the calibration seeds 0-{args.calibration_episodes - 1} of "
                     "guidance_calibrated: evaluate on held-out seeds")
    targets = check_outputs(ap, {"--json": args.json, "--plot": args.plot}, plots=("--plot",))
    args.plot = targets.get("--plot")

    import gymnasium as gym

    from agents.evaluation import is_privileged

    from ._controllers import parse_spec

    nominal = gym.make(args.env_id).unwrapped.config
    privileged, bases, flown = {}, {}, {}
    for name in args.controller:
        if name.partition(":")[0] == "guidance_calibrated" and name != "guidance_calibrated":
            ap.error(f"--controller {name}: guidance_calibrated takes no gains (it is calibrated with its own); "
                     "give guidance:GAIN=VALUE,... for the uncalibrated law")
        try:
            bases[name], gains = parse_spec(name, NAMED_CONTROLLERS)
        except ValueError as err:
            ap.error(f"--controller {name}: {err}")
        if bases[name] in NAMED_CONTROLLERS:
            from agents.guidance import check_guidance_gains

            key = (bases[name], tuple(check_guidance_gains(gains).items()))  # a gain at its default is the default
            if key in flown:
                ap.error(f"--controller {name} flies the same controller as --controller {flown[key]}")
            flown[key] = name
            privileged[name] = NAMED_CONTROLLERS[bases[name]]
            continue
        import agents
        from agents.loading import policy_folder_of

        from .evaluate import _check_task

        spec = _policy_folder(name)
        try:  # an unknown name or an unfit policy: an error naming the flag, before any compute
            if agents.policy_format(spec) == "folder":
                _check_task(ap, argparse.Namespace(env_id=args.env_id, env_config=None,
                                                   allow_config_mismatch=args.allow_config_mismatch),
                            policy_folder_of(spec), "--controller", "policy")
            privileged[name] = is_privileged(_load_policy(name, args.env_id, args.allow_config_mismatch))
        except (FileNotFoundError, ValueError) as err:
            ap.error(f"--controller {name}: not one of {', '.join(NAMED_CONTROLLERS)} nor a policy agents.load_policy "
                     f"takes ({err})")
    overrides, refused = {}, {}
    for cond in conds:
        try:
            overrides[cond] = condition_override(cond, nominal)
            check_condition(args.env_id, overrides[cond])
        except Refused as err:
            refused[cond] = str(err)
    try:  # controllers whose construction may refuse the task (or a gain): before any compute
        for name in args.controller:
            if bases[name] in ("predictor_corrector", "guidance_identified") or bases[name] != name:
                _build(name, args.env_id, None, False)
    except ValueError as err:
        ap.error(f"--controller {name}: {err}")

    calibrated = None
    if "guidance_calibrated" in args.controller:
        from agents.evaluation import calibrated_controller

        calibrated = calibrated_controller(args.calibration_episodes, seed=0, env_id=args.env_id)
    jobs = [(args.env_id, name, calibrated, args.allow_config_mismatch, cond, overrides[cond], args.n_episodes,
             args.seed) for name in args.controller for cond in conds if cond not in refused]
    if workers == 1 or len(jobs) <= 1:
        results = [run_cell(job) for job in jobs]
    else:
        ctx = multiprocessing.get_context("spawn")  # no fork of a process that may hold torch's or numba's threads
        with concurrent.futures.ProcessPoolExecutor(max_workers=min(workers, len(jobs)), mp_context=ctx) as pool:
            results = list(pool.map(run_cell, jobs))
    done = {(job[1], job[4]): res for job, res in zip(jobs, results)}
    out = {"env_id": args.env_id, "seed": args.seed, "n_episodes": args.n_episodes,
           "conditions": {c: _jsonable(overrides[c]) if c in overrides else None for c in conds},
           "controllers": {}}
    for name in args.controller:
        cells = {}
        for cond in conds:
            cells[cond] = {"refused": refused[cond]} if cond in refused else done[(name, cond)]
        out["controllers"][name] = {"privileged": privileged[name], "cells": cells}
    print(f"{args.env_id}: median miss / CEP90 [L] (failures %), {args.n_episodes} episodes from seed {args.seed}")
    for name, rec in out["controllers"].items():
        label = f"{name} [oracle]" if rec["privileged"] else name
        print(f"{label}:")
        for cond, cell in rec["cells"].items():
            if "refused" in cell:
                print(f"  {cond:>18}: refused ({cell['refused']})")
            else:
                print(f"  {cond:>18}: {cell['median_miss']:7.3f} / {cell['cep90']:7.3f} "
                      f"({100 * cell['failure_rate']:.1f} %)")
    write_outputs(args.json, out, [(args.plot, lambda path: plot(out, path))])
    return out


def main(argv=None) -> int:
    run(argv)
    return 0
