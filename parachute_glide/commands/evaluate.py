"""Landing-miss statistics of every controller on the same seeded episodes of one task:
`parachute-glide evaluate --env-id ParachuteGlideGusty-v0 --n-episodes 200 --seed 50000 --json eval.json`.

Each controller flies the same N episodes (sub-env i of one native vector env replays the single
env reset with seed + i). The controllers are "uncontrolled", "guidance" (the guidance baseline
with its default gains), "guidance_identified" (the same law on the wind it identifies along the
way, agents.guidance.WindIdentifiedGuidance; for altitude-periodic winds and calm air),
"predictor_corrector" (deployable: the same law with its aim point corrected by one rollout per
control step of its nominal model (the task's params and wind) from the state the observation
gives, in the wind it identifies (the same winds; in the forecast wind for others),
agents.predictor.PredictorCorrector),
"predictor_estimating" (deployable: the same on a Kalman filter of position and of the wind's
departure from the forecast, its rollouts in the forecast profile about the identified mean wind
vector, flying a Smith predictor of the nominal actuator and identifying an unknown actuation delay
of 0-2 control steps, agents.estimation.EstimatingPredictorCorrector: the field controller),
"predictor_ekf" (deployable: the same with one extended Kalman filter of the state, the wind's
departure and six model parameters as its estimator, agents.kalman.EKFPredictorCorrector),
"oracle_predictor" (an oracle: the same algorithm with its rollouts started from the simulator's
true state and parameters, agents.predictor.OraclePredictorCorrector; identified winds only;
--no-predictor leaves the four out),
"guidance_turn_around" (the law with the turn-around gains
parachute_env.guidance.TURN_AROUND_GAINS, which the calm policy corrects),
"guidance_calibrated" (the same with its median landing offset on
``--calibration-episodes`` episodes from seed 0 aimed out, agents.evaluation.calibrated_controller),
"planner" (an oracle, agents.planner.OraclePlanner: knows the true state, model and wind, and in a
task with turbulence the episode's future gusts: the clairvoyant, achievable-miss yardstick),
"oracle_informed" (an oracle, only in a task with turbulence or a told forecast: the same planner
with the true state and model but planning in the told forecast wind without gusts,
OraclePlanner(wind="forecast"); between the two, what knowing the gusts is worth),
"planner_wind_id" (an oracle: the same planner reading the true state and model but not the wind:
it plans in the law it identifies from its observations, OraclePlanner(wind="identified"); for
altitude-periodic winds and calm air; --no-planner leaves both out)
and "policy" (the learned controller; an oracle where it carries a predictor-corrector, as the
Gusty task's does). In 0.1, "predictor_corrector" was the oracle that "oracle_predictor" is now.
The JSON has a top-level key per controller holding privileged (true for an oracle, which
reads the simulator's truth), median_miss, mean_miss, cep50,
cep90 (about the target, in L), failure_rate, control_effort, compute_per_decision_ms (wall time
of the controller per parachute and control step), and CEP50/CEP90 as fractions of the reach
radius z_ground tan(alpha0). ``--plot`` writes the landing scatter relative to the target with the
CEP circles, ``--curve`` the policy's training curve (its evaluations.npz). Every output is
checked before the evaluation (parachute_env._outputs.check_output: not a folder, not under /proc,
its folder there; a plot's suffix an image format, none adding .png) and written whole at the end,
the JSON last.

The policy defaults to the one shipped for the task (agents.training.SHIPPED_POLICIES; each
folder's train_args.json holds the recipe that trained it); ``--controller DIR`` evaluates another
policy folder (``--policy DIR``: its deprecated spelling), ``--no-policy`` leaves it out. A policy trained on another task config (other than in the keys
that shape only the reward) is refused unless ``--allow-config-mismatch`` is given.
Seeds: 0-999 calibrate the baseline; evaluate from --seed on, apart from them and from the
training seeds in the policies' train_args.json.
"""

from __future__ import annotations

import argparse
import json
import pathlib

import numpy as np

import gymnasium as gym

import parachute_env
from parachute_glide._args import add_alias, check_outputs, write_outputs


def plot(evals: dict, path: pathlib.Path) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, axes = plt.subplots(1, len(evals), figsize=(5 * len(evals), 4.6))
    for ax, (name, ev) in zip(np.atleast_1d(axes), evals.items()):
        s = ev.to_dict()
        ax.plot(ev.offset[ev.landed, 0], ev.offset[ev.landed, 1], ".", ms=4)
        ax.plot(0, 0, "r+", ms=14, mew=2)
        t = np.linspace(0, 2 * np.pi, 200)
        for r, ls in ((s["cep50"], "--"), (s["cep90"], ":")):
            ax.plot(r * np.cos(t), r * np.sin(t), "k", ls=ls, lw=1)
        ax.set_aspect("equal", adjustable="datalim")
        ax.set_title(f"{name}{' [oracle]' if s['privileged'] else ''}: CEP50 {s['cep50']:.2f} L, CEP90 {s['cep90']:.2f} L", fontsize=9)
        ax.set_xlabel("x1 - target [L]")
        ax.set_ylabel("y1 - target [L]")
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)


def _check_task(ap, args, folder, flag: str, what: str) -> None:
    """Refuse (an argparse error) a policy ``folder`` trained on another task config than the one
    evaluated, unless --allow-config-mismatch."""
    from agents.policy_folder import config_mismatch

    try:
        differ = config_mismatch(folder, args.env_id, args.env_config)
    except (ValueError, FileNotFoundError) as err:
        ap.error(f"{flag} {folder}: {err}")
    if differ and not args.allow_config_mismatch:
        ap.error(f"the {what} in {folder} was trained on another task config: it differs in {differ} "
                 "(--allow-config-mismatch evaluates it anyway)")


def build_parser() -> argparse.ArgumentParser:
    ap = argparse.ArgumentParser(prog="parachute-glide evaluate", description=__doc__,
                                 formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--env-id", default="ParachuteGlide-v0", help=f"the task, one of {', '.join(parachute_env.ENV_IDS)}")
    ap.add_argument("--n-episodes", type=int, default=100, help="episodes each controller flies")
    add_alias(ap, "--episodes", "--n-episodes", dest="n_episodes", type=int)
    ap.add_argument("--seed", type=int, default=1000)
    ap.add_argument("--json", type=pathlib.Path, default=None)
    ap.add_argument("--plot", type=pathlib.Path, default=None, help="landing scatter PNG")
    ap.add_argument("--curve", type=pathlib.Path, default=None, help="training-curve PNG of the policy")
    ap.add_argument("--controller", type=pathlib.Path, default=None, metavar="NAME_OR_FOLDER",
                    help="the policy flown as \"policy\", anything agents.load_policy takes: a policy folder, a "
                         "task id (its shipped policy), an SB3 zip with its residual.json, an rl-zoo3 run folder, a "
                         "CleanRL-style checkpoint (.pt) or module:function; default: the one shipped for --env-id")
    add_alias(ap, "--policy", "--controller", dest="controller", type=pathlib.Path)
    ap.add_argument("--no-policy", action="store_true")
    ap.add_argument("--allow-config-mismatch", action="store_true",
                    help="evaluate a policy on a task config other than the one it was trained on")
    ap.add_argument("--no-planner", action="store_true", help="leave out the planner (the costliest controller)")
    ap.add_argument("--no-predictor", action="store_true", help="leave out the predictor-corrector guidance (all four rows)")
    ap.add_argument("--predictor-gain", type=float, default=None, help="the predictor-corrector's gain, in (0, 2) "
                    "(default 0.5)")
    ap.add_argument("--predictor-wind", choices=("identified", "forecast"), default=None,
                    help="what the deployable predictor-corrector's rollouts fly: the wind it identifies (default where "
                         "the task's wind is altitude-periodic or calm) or the forecast (the task's wind; the default "
                         "for other winds)")
    ap.add_argument("--predictor-every", type=int, default=None,
                    help="control steps between the predictor-corrector's rollouts (default 1)")
    ap.add_argument("--planner-candidates", type=int, default=32, help="planner rollouts per iteration")
    ap.add_argument("--planner-iterations", type=int, default=3, help="planner cross-entropy iterations per decision")
    ap.add_argument("--planner-replan-every", type=int, default=4, help="control steps between planner decisions")
    ap.add_argument("--calibration-episodes", type=int, default=1000,
                    help="episodes (seeds 0, 1, ...) the calibrated baseline's aim offset is fitted on (0: leave it out)")
    ap.add_argument("--by-wind-omega", type=float, nargs="+", metavar="EDGE",
                    help="also print each controller's median miss per bin of the wind's omega (bin edges), "
                         "for a task that randomises it (wind_omega_range)")
    ap.add_argument("--by-wind-amplitude", type=float, nargs="+", metavar="EDGE",
                    help="the same per bin of the wind's amplitude, for a task that randomises it "
                         "(wind_amplitude_range)")
    ap.add_argument("--by-target-distance", type=float, nargs="+", metavar="EDGE",
                    help="also print each controller's median miss and CEP90 per bin of the target's distance "
                         "from the episode's drift point, in units of the reach R (bin edges, e.g. 0 0.3 0.6 0.8 1.1)")
    ap.add_argument("--by-target-bearing", type=float, nargs="+", metavar="EDGE",
                    help="also print them per bin of the target's bearing from the drift point, in degrees from "
                         "+x1 (the direction of the glide at the start), its absolute value (bin edges in [0, 180], "
                         "e.g. 0 45 135 180); with --by-target-distance, per bin of both")
    ap.add_argument("--env-config", type=json.loads, default=None,
                    help='config overrides as JSON on top of the task\'s, e.g. \'{"target_radius": 0.9}\' '
                         "(the calibration flies it too)")
    return ap


def run(argv=None) -> dict:
    """The command; returns the JSON it writes ({controller: statistics})."""
    ap = build_parser()
    args = ap.parse_args(argv)
    # Imported here, not above: `parachute-glide evaluate --help` loads no torch.
    from agents.evaluation import calibrated_controller, evaluate, zero_policy
    from agents.planner import OraclePlanner
    from agents.policy_folder import SHIPPED_POLICIES

    from ._controllers import identifiable as wind_identifiable, identifies_wind, named_controller

    if args.by_target_bearing and not all(0.0 <= e <= 180.0 for e in args.by_target_bearing):
        ap.error(f"--by-target-bearing edges must lie in [0, 180] degrees, got {args.by_target_bearing}")
    if args.env_id not in parachute_env.ENV_IDS:
        ap.error(f"unknown --env-id {args.env_id!r}; registered: {', '.join(parachute_env.ENV_IDS)}")
    cfg = args.env_config
    if cfg is not None and not isinstance(cfg, dict):
        ap.error(f"--env-config must be a JSON object, got {cfg!r}")
    if args.n_episodes < 1:
        ap.error(f"--n-episodes must be >= 1, got {args.n_episodes}")
    if args.no_predictor and (args.predictor_gain is not None or args.predictor_every is not None
                              or args.predictor_wind is not None):
        ap.error("--predictor-gain, --predictor-every and --predictor-wind set the predictor-corrector: leave out "
                 "--no-predictor")
    args.predictor_gain = 0.5 if args.predictor_gain is None else args.predictor_gain
    args.predictor_every = 1 if args.predictor_every is None else args.predictor_every
    if args.calibration_episodes < 0:
        ap.error(f"--calibration-episodes must be >= 0, got {args.calibration_episodes}")
    if args.seed < args.calibration_episodes:
        ap.error(f"--seed {args.seed} overlaps the calibration seeds 0-{args.calibration_episodes - 1}: "
                 "evaluate on held-out seeds")
    if args.no_policy and args.controller is not None:
        ap.error(f"--controller {args.controller} and --no-policy contradict each other: give one")
    if args.no_policy and args.curve is not None:
        ap.error("--curve plots the policy's training curve: leave out --no-policy")
    targets = check_outputs(ap, {"--json": args.json, "--plot": args.plot, "--curve": args.curve},
                            plots=("--plot", "--curve"))
    args.plot, args.curve = targets.get("--plot"), targets.get("--curve")
    try:
        task_config = gym.make(args.env_id, config=cfg).unwrapped.config
        search = dict(candidates=args.planner_candidates, iterations=args.planner_iterations,
                      replan_every=args.planner_replan_every)
        planner = None if args.no_planner else OraclePlanner(task_config, **search)
        identifiable = wind_identifiable(task_config)
        predictor = oracle_predictor = estimating = ekf = None
        if not args.no_predictor:
            settings = dict(gain=args.predictor_gain, every=args.predictor_every)
            predictor = named_controller("predictor_corrector", task_config, predictor_wind=args.predictor_wind,
                                         **settings)
            estimating = named_controller("predictor_estimating", task_config, **settings)
            ekf = named_controller("predictor_ekf", task_config, **settings)
            if identifies_wind(task_config):
                oracle_predictor = named_controller("oracle_predictor", task_config, **settings)
        planner_id = None if args.no_planner else OraclePlanner(task_config, wind="identified", **search)
        uncertain_wind = bool(task_config.get("turbulence")) or task_config.get("wind_forecast_error") is not None \
            or task_config.get("wind_direction_range") is not None
        informed = OraclePlanner(task_config, wind="forecast", **search) if planner is not None and uncertain_wind else None
    except ValueError as err:
        ap.error(str(err))
    policy = None
    if not args.no_policy:
        folder = args.controller
        if folder is not None and str(folder) in SHIPPED_POLICIES:  # a task's name: its shipped policy
            folder = SHIPPED_POLICIES[str(folder)]
        if folder is None:
            if args.env_id not in SHIPPED_POLICIES:
                ap.error(f"no policy is shipped for {args.env_id}: give --controller DIR or --no-policy")
            folder = SHIPPED_POLICIES[args.env_id]
        args.controller = folder
        # Any client's policy (agents.load_policy: a policy folder, an SB3 zip, an rl-zoo3 run, a
        # CleanRL checkpoint, module:function); a policy folder's task is checked here.
        import agents
        from agents.loading import policy_folder_of

        try:  # a missing or unfit policy fails first, as an error naming the flag
            if agents.policy_format(folder) == "folder":
                args.controller = policy_folder_of(folder)  # (--curve reads its evaluations.npz)
                _check_task(ap, args, args.controller, "--controller", "policy")
            policy = agents.load_policy(folder, config=cfg, env_id=args.env_id,
                                        allow_config_mismatch=args.allow_config_mismatch)
        except (FileNotFoundError, ValueError) as err:
            ap.error(f"--controller {folder}: {err}")
        curve_log = pathlib.Path(args.controller) / "evaluations.npz"
        if args.curve is not None and not curve_log.is_file():
            ap.error(f"--curve: no training log {curve_log} (train with parachute-glide train --eval-freq N)")

    def fly(controller):  # every controller on the same episodes
        return evaluate(controller, args.n_episodes, seed=args.seed, config=cfg, env_id=args.env_id)

    evals = {"uncontrolled": fly(zero_policy), "guidance": fly(named_controller("guidance", task_config))}
    if identifiable:
        evals["guidance_identified"] = fly(named_controller("guidance_identified", task_config))
    if predictor is not None:
        evals["predictor_corrector"] = fly(predictor)
    if estimating is not None:
        evals["predictor_estimating"] = fly(estimating)
    if ekf is not None:
        evals["predictor_ekf"] = fly(ekf)
    if oracle_predictor is not None:
        evals["oracle_predictor"] = fly(oracle_predictor)
    evals["guidance_turn_around"] = fly(named_controller("guidance_turn_around", task_config))
    if args.calibration_episodes:
        calibrated = calibrated_controller(args.calibration_episodes, seed=0, config=cfg, env_id=args.env_id)
        evals["guidance_calibrated"] = fly(calibrated)
    if planner is not None:
        evals["planner"] = fly(planner)
        if identifiable:
            evals["planner_wind_id"] = fly(planner_id)
        if informed is not None:
            evals["oracle_informed"] = fly(informed)
    if policy is not None:
        evals["policy"] = fly(policy)
    out = {name: ev.to_dict() for name, ev in evals.items()}
    if planner is not None:
        out["planner"]["planner_rollouts_per_decision"] = planner.compute_per_decision()
        if "planner_wind_id" in out:
            out["planner_wind_id"]["planner_rollouts_per_decision"] = planner_id.compute_per_decision()
        if "oracle_informed" in out:
            out["oracle_informed"]["planner_rollouts_per_decision"] = informed.compute_per_decision()
    if predictor is not None:
        out["predictor_corrector"]["rollouts_per_decision"] = predictor.compute_per_decision()
    if oracle_predictor is not None:
        out["oracle_predictor"]["rollouts_per_decision"] = oracle_predictor.compute_per_decision()
    print(f"{args.env_id}, {args.n_episodes} episodes from seed {args.seed}")
    for name, s in out.items():
        label = f"{name} [oracle]" if s["privileged"] else name  # it read the simulator's truth
        print(f"{label:>29}: median miss {s['median_miss']:7.3f} L  mean {s['mean_miss']:7.3f}  CEP50 {s['cep50']:7.3f} "
              f"({100 * s['cep50_fraction_of_reach']:.1f} % of reach)  CEP90 {s['cep90']:7.3f}  "
              f"failures {100 * s['failure_rate']:.1f} %  effort {s['control_effort']:.2f}  "
              f"{s['compute_per_decision_ms']:.3f} ms/decision  "
              f"offset mean ({s['offset_mean'][0]:+.3f}, {s['offset_mean'][1]:+.3f}) "
              f"std ({s['offset_std'][0]:.3f}, {s['offset_std'][1]:.3f})")
    for field, given in (("omega", args.by_wind_omega), ("amplitude", args.by_wind_amplitude)):
        if not given:
            continue
        edges = sorted(given)
        print(f"median miss [L] per wind {field} bin:", "  ".join(f"[{lo:g}, {hi:g})" for lo, hi in zip(edges, edges[1:])))
        for name, ev in evals.items():
            rows = ev.by_wind(field, edges)
            out[name][f"by_wind_{field}"] = rows
            print(f"{name:>20}: " + "  ".join(f"{r['median_miss']:7.3f}" for r in rows))
    if args.by_target_distance or args.by_target_bearing:
        distance, bearing, radial = target_polar(args.env_id, cfg, args.n_episodes, args.seed, direction=True)
        by_target(evals, out, distance, bearing, radial, args.by_target_distance, args.by_target_bearing)
    write_outputs(args.json, out, [(args.plot, lambda path: plot(evals, path)),
                                   (args.curve if policy is not None else None,
                                    lambda path: curve(pathlib.Path(args.controller) / "evaluations.npz", path))])
    return out


def main(argv=None) -> int:
    run(argv)
    return 0


def target_polar(env_id: str, config: dict | None, n_episodes: int, seed: int, *,
                 direction: bool = False) -> tuple[np.ndarray, ...]:
    """Each episode's target seen from its drift point (the centre of the disc the target is drawn
    in): its distance in units of the reach R, and the absolute value of its bearing from +x1, the
    direction the parachute glides at the start, in degrees (0: ahead, 180: behind); the same
    episodes evaluate() flies (sub-env i reset with seed + i). ``direction``: also the unit vector
    from the drift point to the target, (N, 2) (zero where they coincide)."""
    envs = gym.make_vec(env_id, num_envs=int(n_episodes), vectorization_mode="vector_entry_point", config=config)
    envs.reset(seed=seed)
    task = envs.unwrapped._task
    centre, _, _ = task._drift_points(np.arange(task.n))
    rel = task.target - centre
    envs.close()
    d = np.hypot(*rel.T)
    out = (d / task.reach, np.abs(np.degrees(np.arctan2(rel[:, 1], rel[:, 0]))))
    return out + (rel / np.where(d > 0, d, 1.0)[:, None],) if direction else out


def by_target(evals: dict, out: dict, distance: np.ndarray, bearing: np.ndarray, radial: np.ndarray, distance_edges,
              bearing_edges) -> None:
    """Print, and add to ``out``, each controller's median miss, CEP90 and mean radial offset per
    bin of the target's distance (``by_target_distance``), of its bearing (``by_target_bearing``),
    or of both (``by_target_bearing_distance``: per bearing bin, the distance bins). The radial
    offset is the landing's offset from the target along ``radial`` (the unit vector from the drift
    point to the target, per episode; zero where they coincide), averaged over the landed episodes:
    negative lands short of the target, toward the drift point."""
    def table(title, values, edges, key, only=None):
        v = np.where(only, values, np.nan) if only is not None else values
        print(title, "  ".join(f"[{lo:g}, {hi:g}): {int(((v >= lo) & (v < hi)).sum())} episodes"
                               for lo, hi in zip(edges, edges[1:])), "(median / CEP90 / mean radial offset)")
        for name, ev in evals.items():
            rows = ev.by_value(v, edges, means={"radial_offset_mean": np.sum(ev.offset * radial, axis=1)})
            key(name, rows)
            print(f"{name:>20}: " + "  ".join(f"{r['median_miss']:6.3f} / {r['cep90']:6.3f} / {r['radial_offset_mean']:+6.3f}"
                                              for r in rows))

    d_edges = sorted(distance_edges) if distance_edges else None
    b_edges = sorted(bearing_edges) if bearing_edges else None
    if d_edges:
        table("median miss / CEP90 [L] per bin of the target's distance from the drift point [R]:", distance, d_edges,
              lambda name, rows: out[name].__setitem__("by_target_distance", rows))
    if b_edges:
        # A target right behind (180 deg, the closed end of the range) falls in a last bin that ends there.
        b = np.where((bearing == 180.0) & (b_edges[-1] == 180.0), np.nextafter(180.0, -np.inf), bearing)
        table("median miss / CEP90 [L] per bin of the target's bearing from the drift point [deg from +x1]:", b, b_edges,
              lambda name, rows: out[name].__setitem__("by_target_bearing", rows))
        if d_edges:
            for lo, hi in zip(b_edges, b_edges[1:]):
                def keep(name, rows, lo=lo, hi=hi):
                    out[name].setdefault("by_target_bearing_distance", []).append(
                        {"bearing_low": float(lo), "bearing_high": float(hi), "by_target_distance": rows})
                table(f"bearing [{lo:g}, {hi:g}) deg, per distance bin [R]:", distance, d_edges, keep,
                      only=(b >= lo) & (b < hi))


def curve(npz: pathlib.Path, path: pathlib.Path) -> None:
    """Mean evaluation return against training steps (SB3's EvalCallback log)."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    if not npz.is_file():
        raise FileNotFoundError(f"no training log {npz}: train with parachute-glide train --eval-freq N")
    d = np.load(npz)
    r = d["results"]
    args_file = npz.parent / "train_args.json"
    landing = args_file.is_file() and json.loads(args_file.read_text()).get("reward") == "landing"
    fig, ax = plt.subplots(figsize=(6, 3.8))
    ax.plot(d["timesteps"], r.mean(axis=1), "o-")
    ax.fill_between(d["timesteps"], r.mean(axis=1) - r.std(axis=1), r.mean(axis=1) + r.std(axis=1), alpha=0.3)
    ax.set_xlabel("environment steps")
    ax.set_ylabel("landing-reward return (-miss / reward scale - effort cost)" if landing else "evaluation return")
    ax.set_title("training curve")
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)

