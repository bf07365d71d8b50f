"""Does a task's shipped policy hold next to the task it was trained on? Every task preset x its
neighbours x the controllers, on the same seeded episodes.

    parachute-glide neighbours --n-episodes 200 --seed 50000 --json neighbours.json --markdown neighbours.md

A result that holds only on the training distribution is not the result. For each id of
parachute_env.ENV_IDS (or ``--env-ids``) the controllers fly the task itself and each neighbour of
NEIGHBOURS, a config on top of the task's:

- ``wide targets``: targets drawn in a disc of 0.9 R around the drift point instead of 0.5 R
  (R = 28 L, the reach), each moved to where the guidance law aimed at it lands
  (``target_reachable``), so that every one can be reached (without the move some lie beyond the
  reach, even of the planner);
- ``near the centre``: targets within 0.1 R of the drift point, moved the same way: the centre of
  the reachable region, where a controller must spend the whole glide run on arcs before landing,
  and where a landing footprint (``stochastic.landing_footprint``) aims every drop.

The controllers are the guidance baseline, the baseline calibrated on the task itself (seeds 0-999
of the task, not of the neighbour: the engineer calibrates once), the planner that knows the model
and the wind as the reach check (a small search: 4 candidates and 1 iteration per decision after a
first search of 32 x 8, every 4 control steps; ``--no-planner`` leaves it out), where the task's
wind can be identified the predictor-corrector guidance (``agents.predictor.PredictorCorrector``),
and the task's
shipped policy (``agents.training.SHIPPED_POLICIES``; ``--policy ID=DIR`` evaluates another in its
place). A policy flies every neighbour, also one it was not trained for: that is the point here.

Printed, and in the JSON per task, neighbour and controller: median miss, CEP90, the fraction
within 0.5 L of the target (the env's ``is_success``), the failure rate; and per neighbour whether
the policy's median and CEP90 are both below the calibrated baseline's (``holds``). ``--runs DIR``
also flies every training run under DIR on every neighbour and reports each group's interquartile
mean with its 95 % bootstrap interval (agents.stats.iqm_ci), as parachute-glide leaderboard does on the
tasks alone.
Seeds: 0-999 calibrate; evaluate from ``--seed`` on, apart from them and from the training seeds.
"""

from __future__ import annotations

import argparse
import pathlib

import parachute_env
from parachute_glide._args import add_alias, check_outputs, write_outputs
from parachute_glide.commands import leaderboard as board_mod

#: The planner's search for the reach check (a lean search: 4 x 1 after a first 32 x 8).
REACH_SEARCH = dict(candidates=4, iterations=1, first_candidates=32, first_iterations=8, replan_every=4)
NAMES = {"guidance": "guidance baseline", "guidance_calibrated": "baseline, calibrated on the task",
         "guidance_turn_around": "baseline, turn-around gains",
         "planner": "planner (reach check)", "predictor_corrector": "predictor-corrector guidance",
         "policy": "policy"}


def _policies(ap, items: list[str] | None, allow_mismatch: bool = False) -> dict[str, pathlib.Path]:
    from agents.training import SHIPPED_POLICIES, config_mismatch

    out = dict(SHIPPED_POLICIES)
    for item in items or []:
        env_id, sep, folder = item.partition("=")
        if not sep or env_id not in parachute_env.ENV_IDS:
            ap.error(f"--policy takes ID=DIR with ID one of {list(parachute_env.ENV_IDS)}, got {item!r}")
        if not (pathlib.Path(folder) / "model.zip").is_file():
            ap.error(f"--policy {item}: {folder} holds no model.zip")
        # The neighbours move the target draw on purpose; the task itself must be the policy's.
        differ = config_mismatch(folder, env_id)
        if differ and not allow_mismatch:
            ap.error(f"--policy {item}: {folder} was trained for another task than {env_id} (it differs in "
                     f"{differ}); give --allow-config-mismatch to fly it anyway")
        out[env_id] = pathlib.Path(folder)
    return out


def stats(ev) -> dict:
    """What the tables print of an evaluation, as parachute-glide evaluate reports it: median and
    CEP90 of the landed episodes, the fraction of all episodes within 0.5 L (the env's
    ``is_success``), the failures counted apart."""
    d = ev.to_dict()
    return {"median_miss": d["median_miss"], "cep90": d["cep90"], "within_half_L": d["success_rate"],
            "failure_rate": d["failure_rate"]}


def build_parser() -> argparse.ArgumentParser:
    ap = argparse.ArgumentParser(prog="parachute-glide neighbours", description=__doc__,
                                 formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--n-episodes", type=int, default=200, help="episodes each controller flies per neighbour")
    add_alias(ap, "--episodes", "--n-episodes", dest="n_episodes", type=int)
    ap.add_argument("--seed", type=int, default=50000)
    ap.add_argument("--env-ids", nargs="+", default=list(parachute_env.ENV_IDS))
    ap.add_argument("--policy", nargs="+", metavar="ID=DIR", help="evaluate DIR in place of ID's shipped policy")
    ap.add_argument("--allow-config-mismatch", action="store_true",
                    help="fly a --policy trained for another task than its ID")
    ap.add_argument("--no-planner", action="store_true", help="leave out the reach check")
    ap.add_argument("--runs", type=pathlib.Path,
                    help="also fly every training run under DIR (grouped as parachute-glide leaderboard groups them) on "
                         "every neighbour: the IQM of their median misses and CEP90s with 95 %% bootstrap intervals")
    ap.add_argument("--calibration-episodes", type=int, default=1000)
    ap.add_argument("--json", type=pathlib.Path)
    ap.add_argument("--markdown", type=pathlib.Path)
    return ap


def run(argv=None) -> dict:
    """The command; returns the board it writes ({env id: {neighbour: rows}})."""
    ap = build_parser()
    args = ap.parse_args(argv)
    import gymnasium as gym

    from agents.evaluation import NEIGHBOURS, calibrated_controller, evaluate
    from agents.guidance import GuidanceController
    from agents.planner import OraclePlanner
    from agents.predictor import PredictorCorrector
    from agents.training import load_policy
    from parachute_env.guidance import TURN_AROUND_GAINS
    from parachute_env.wind import AltitudePeriodicWind

    unknown = [e for e in args.env_ids if e not in parachute_env.ENV_IDS]
    if unknown:
        ap.error(f"unknown env ids {unknown}; registered: {list(parachute_env.ENV_IDS)}")
    if args.n_episodes < 1:
        ap.error(f"--n-episodes must be >= 1, got {args.n_episodes}")
    if args.calibration_episodes < 1:
        ap.error(f"--calibration-episodes must be >= 1, got {args.calibration_episodes}")
    if args.seed < args.calibration_episodes:
        ap.error(f"--seed {args.seed} overlaps the calibration seeds 0-{args.calibration_episodes - 1}")
    check_outputs(ap, {"--json": args.json, "--markdown": args.markdown})
    policies = _policies(ap, args.policy, args.allow_config_mismatch)
    if args.runs is not None and not args.runs.is_dir():
        ap.error(f"--runs {args.runs}: no such folder")
    groups = board_mod.seed_runs(args.runs) if args.runs is not None else {}
    if args.runs is not None and not groups:
        ap.error(f"--runs {args.runs}: no training runs there (folders holding model.zip and train_args.json)")
    board: dict = {}
    for env_id in args.env_ids:
        calibrated = calibrated_controller(args.calibration_episodes, seed=0, env_id=env_id)
        aim = (calibrated.gains.aim_x, calibrated.gains.aim_y)
        for name, cfg in NEIGHBOURS.items():
            full = gym.make(env_id, config=cfg).unwrapped.config
            controllers = {"guidance": GuidanceController(full),
                           "guidance_calibrated": GuidanceController(full, aim_x=aim[0], aim_y=aim[1]),
                           "guidance_turn_around": GuidanceController(full, **TURN_AROUND_GAINS)}
            if not args.no_planner:
                controllers["planner"] = OraclePlanner(full, **REACH_SEARCH)
            if full["wind"] is None or isinstance(full["wind"], AltitudePeriodicWind):
                controllers["predictor_corrector"] = PredictorCorrector(full)
            if env_id in policies:
                controllers["policy"] = load_policy(policies[env_id], config=cfg, env_id=env_id)
            rows = {}
            for key, controller in controllers.items():
                ev = evaluate(controller, args.n_episodes, seed=args.seed, config=cfg, env_id=env_id)
                rows[key] = stats(ev)
                print(f"{env_id:28s} {name:16s} {NAMES[key]:34s} median {rows[key]['median_miss']:6.3f} L  "
                      f"CEP90 {rows[key]['cep90']:6.3f} L  within 0.5 L {100 * rows[key]['within_half_L']:5.1f} %  "
                      f"failures {100 * rows[key]['failure_rate']:.1f} %", flush=True)
            if "policy" in rows:
                p, c = rows["policy"], rows["guidance_calibrated"]
                rows["holds"] = bool(p["median_miss"] < c["median_miss"] and p["cep90"] < c["cep90"])
            for (gid, algo), folders in sorted(groups.items()):
                if gid != env_id:
                    continue
                agg = rows.setdefault("seeds", {})[algo] = board_mod.seed_group(folders, env_id, args.n_episodes,
                                                                                 args.seed, cfg, other_targets=True)
                per_run, med, c90 = agg["runs"], agg["median_miss_iqm_ci"], agg["cep90_iqm_ci"]
                print(f"{env_id:28s} {name:16s} {algo} ({len(per_run)} runs): IQM median {med[0]:.3f} L "
                      f"[{med[1]:.3f}, {med[2]:.3f}], IQM CEP90 {c90[0]:.3f} L [{c90[1]:.3f}, {c90[2]:.3f}]", flush=True)
            board.setdefault(env_id, {})[name] = rows
        board[env_id]["policy_folder"] = str(policies.get(env_id))
    write_outputs(args.json, board, [(args.markdown, lambda path: path.write_text(markdown(board)))])
    return board


def main(argv=None) -> int:
    run(argv)
    return 0


def markdown(board: dict) -> str:
    from agents.evaluation import NEIGHBOURS

    def pair(row):
        return f"{row['median_miss']:.3f} / {row['cep90']:.3f} L" if row else ""

    lines = ["| task | neighbour | baseline, calibrated on the task: median / CEP90 | baseline, turn-around gains | "
             "policy: median / CEP90 | policy holds | predictor-corrector: median / CEP90 | "
             "planner (reach check) within 0.5 L |",
             "|---|---|---|---|---|---|---|---|"]
    for env_id, cells in board.items():
        for name in NEIGHBOURS:
            rows = cells.get(name)
            if rows is None:
                continue
            reach = f"{100 * rows['planner']['within_half_L']:.1f} %" if "planner" in rows else ""
            holds = ("yes" if rows["holds"] else "**no**") if "holds" in rows else ""
            lines.append(f"| {env_id} | {name} | {pair(rows['guidance_calibrated'])} | "
                         f"{pair(rows.get('guidance_turn_around'))} | {pair(rows.get('policy'))} | "
                         f"{holds} | {pair(rows.get('predictor_corrector'))} | {reach} |")
            for algo, agg in rows.get("seeds", {}).items():
                m, c = agg["median_miss_iqm_ci"], agg["cep90_iqm_ci"]
                lines.append(f"| {env_id} | {name} | | | {algo}, IQM of {len(agg['runs'])} training seeds: "
                             f"{m[0]:.3f} [{m[1]:.3f}, {m[2]:.3f}] / {c[0]:.3f} [{c[1]:.3f}, {c[2]:.3f}] L | | | |")
    return "\n".join(lines) + "\n"

