"""The steering leaderboard: every task preset x every controller on the same held-out seeds, and
the spread over training seeds.

    parachute-glide leaderboard --n-episodes 200 --seed 50000 --json leaderboard.json --markdown leaderboard.md

For each id of parachute_env.ENV_IDS (or ``--env-ids``), ``parachute-glide evaluate`` flies the
uncontrolled parachute, the guidance baseline and its variants, the calibrated baseline (seeds
0-999), the planner and the task's shipped policy on episodes ``--seed`` .. ``--seed + n_episodes - 1``.
Then every training run under ``--runs`` (folders holding model.zip and a train_args.json that
names the task: by default the five seed runs of each shipped recipe in ``agents/policies/runs``;
repeat ``--runs`` to pool folders, say with the Field preset's unshipped PPO and SAC runs in
``experiments/field-runs`` of the repository) is
evaluated on the same episodes, and each (task, recipe) gets the interquartile mean of its runs'
median misses and CEP90s with 95 % bootstrap intervals (agents.stats.iqm_ci). ``--env-config JSON``
flies every task with those config overrides (say a slice of the Gusty winds,
``'{"wind_amplitude_range": [0.0, 0.1]}'``): the runs must have been trained on it (checked), and
the shipped policy's row is left out where it was not.

``--update FILE`` reruns only the tasks of ``--env-ids`` into an existing board (a ``--json`` of
this command with the same ``--n-episodes``, ``--seed`` and ``--runs``: after a change that moves
one task's figures alone), keeping FILE's other tasks in its order, and writes the whole board
to ``--json`` (default FILE).
"""

from __future__ import annotations

import argparse
import json
import pathlib
import re

import numpy as np

import agents
import parachute_env
from parachute_glide._args import add_alias, check_outputs, write_outputs

#: The shipped training runs (the seed spread of the shipped recipes).
RUNS = pathlib.Path(agents.__file__).resolve().parent / "policies" / "runs"
NAMES = {"uncontrolled": "uncontrolled", "guidance": "guidance baseline",
         "guidance_calibrated": "baseline, calibrated",
         "guidance_identified": "baseline, identified wind",
         "predictor_corrector": "predictor-corrector guidance (1 rollout per step of its nominal model)",
         "predictor_estimating": "predictor-corrector on a position and wind Kalman filter, delay-compensated",
         "predictor_ekf": "predictor-corrector on an extended Kalman filter of state, wind and parameters",
         "oracle_predictor": "predictor-corrector guidance, rolled out from the true state",
         "guidance_turn_around": "baseline, turn-around gains",
         "planner": "clairvoyant planner (true state, model, wind and gusts)",
         "oracle_informed": "informed planner (true state and model, the forecast wind)",
         "planner_wind_id": "planner, identified wind (true state and model)",
         "policy": "shipped policy"}

#: The run families of the shipped recipes (a run folder is FAMILY-ALGO-sSEED): family -> recipe.
RUN_FAMILIES = {"v0Wide": "v0-wide", "CalmTurn": "calm-turn", "GustyPred": "gusty-pred", "LargeTilt": "largetilt",
                "UnstableWide": "unstable-wide", "FieldResidual": "field-residual",
                "FieldEKFResidual": "field-ekf-residual"}


def run_family(folder: pathlib.Path, record: dict) -> str:
    """The group a training run belongs to: the recipe its train_args.json names, else the recipe of
    its folder's family (FAMILY-ALGO-sSEED, :data:`RUN_FAMILIES`), else the family itself."""
    if record.get("recipe"):
        return str(record["recipe"])
    family = re.sub(r"-(ppo|sac)-s\d+.*$", "", folder.name)
    return RUN_FAMILIES.get(family, family)


def seed_runs(runs: pathlib.Path, families=None) -> dict[tuple[str, str], list[pathlib.Path]]:
    """Training-run folders under ``runs`` grouped by (env id, recipe) (:func:`run_family`);
    ``families``: keep only the groups of these recipes."""
    from agents.training import policy_task

    groups: dict[tuple[str, str], list[pathlib.Path]] = {}
    for folder in sorted(p for p in runs.glob("*") if (p / "model.zip").is_file() and (p / "train_args.json").is_file()):
        env_id, _ = policy_task(folder)
        record = json.loads((folder / "train_args.json").read_text())
        group = run_family(folder, record)
        if families is None or group in families:
            groups.setdefault((env_id, group), []).append(folder)
    return groups


def seed_group(folders, env_id: str, n_episodes: int, seed: int, config: dict | None = None,
               other_targets: bool = False) -> dict:
    """Every run folder of one group flown on the same episodes of ``env_id`` (``config`` updating
    it; ValueError for a run trained for another task, :func:`agents.training.config_mismatch`;
    with ``other_targets`` a run whose task differs only in where targets are drawn, TARGET_KEYS, is
    flown: the neighbours of parachute-glide neighbours move the target draw on purpose):
    each run's median miss, CEP90, success and failure rates and control effort, whether any run
    is an oracle (``privileged``: a policy whose predictor rolls out the true state), and the
    interquartile mean of the medians and CEP90s with 95 % bootstrap intervals (agents.stats.iqm_ci)."""
    from agents.evaluation import evaluate
    from agents.stats import iqm_ci
    from agents.training import TARGET_KEYS, config_mismatch, load_policy

    from agents.evaluation import is_privileged

    per_run = []
    privileged = False
    for folder in folders:
        differ = [k for k in config_mismatch(folder, env_id, config) if not (other_targets and k in TARGET_KEYS)]
        if differ:
            raise ValueError(f"run {folder} was trained for another task than {env_id} with {config or {}} (it differs "
                             f"in {differ}): give the --env-config it was trained on")
        policy = load_policy(folder, config=config, env_id=env_id)
        privileged |= is_privileged(policy)
        s = evaluate(policy, n_episodes, seed=seed, config=config, env_id=env_id).to_dict()
        per_run.append({"run": folder.name, **{k: s[k] for k in ("median_miss", "cep90", "success_rate",
                                                                   "failure_rate", "control_effort")}})
    return {"runs": per_run, "privileged": bool(privileged),
            "median_miss_iqm_ci": iqm_ci([r["median_miss"] for r in per_run]),
            "cep90_iqm_ci": iqm_ci([r["cep90"] for r in per_run])}


def build_parser() -> argparse.ArgumentParser:
    ap = argparse.ArgumentParser(prog="parachute-glide leaderboard", description=__doc__,
                                 formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--n-episodes", type=int, default=200, help="episodes each controller and run flies")
    add_alias(ap, "--episodes", "--n-episodes", dest="n_episodes", type=int)
    ap.add_argument("--seed", type=int, default=50000)
    ap.add_argument("--env-ids", nargs="+", default=list(parachute_env.ENV_IDS))
    ap.add_argument("--runs", type=pathlib.Path, action="append", default=None,
                    help="a folder of training runs; repeat it to pool several (default: the shipped recipes' seed "
                         "runs)")
    ap.add_argument("--no-planner", action="store_true")
    ap.add_argument("--calibration-episodes", type=int, default=1000)
    ap.add_argument("--env-config", type=json.loads, default=None,
                    help="JSON overrides of every task's config, for controllers and runs alike (the runs must have "
                         "been trained on it: each is checked)")
    ap.add_argument("--json", type=pathlib.Path)
    ap.add_argument("--markdown", type=pathlib.Path)
    ap.add_argument("--update", type=pathlib.Path, default=None,
                    help="an existing board JSON: rerun only --env-ids into it (the rest kept), written to --json "
                         "(default: this file)")
    return ap


def read_board(ap, path: pathlib.Path, n_episodes: int) -> dict:
    """The board of ``--update`` ``path``: {env id: {"controllers", "seeds"}}, its every
    controller flown on ``n_episodes`` episodes; else an argparse error naming it."""
    try:
        board = json.loads(path.read_text())
    except (OSError, ValueError) as exc:
        ap.error(f"--update {path}: not a readable board JSON ({exc})")
    if not isinstance(board, dict) or not all(
            isinstance(v, dict) and isinstance(v.get("controllers"), dict) for v in board.values()):
        ap.error(f"--update {path}: not a board of this command ({{env id: {{\"controllers\": ...}}}})")
    unknown = [e for e in board if e not in parachute_env.ENV_IDS]
    if unknown:
        ap.error(f"--update {path}: unknown env ids {unknown}")
    other = sorted({s.get("episodes") for v in board.values() for s in v["controllers"].values()} - {n_episodes})
    if other:
        ap.error(f"--update {path}: its controllers flew {other} episodes, not --n-episodes {n_episodes}")
    return board


def run(argv=None) -> dict:
    """The command; returns the board it writes ({env id: {"controllers": ..., "seeds": ...}})."""
    ap = build_parser()
    args = ap.parse_args(argv)
    from agents.training import SHIPPED_POLICIES, config_mismatch
    from parachute_glide.commands import evaluate as evaluate_command

    if args.n_episodes < 1:
        ap.error(f"--n-episodes must be >= 1, got {args.n_episodes}")
    if args.env_config is not None and not isinstance(args.env_config, dict):
        ap.error(f"--env-config must be a JSON object, got {args.env_config!r}")
    unknown = [e for e in args.env_ids if e not in parachute_env.ENV_IDS]
    if unknown:
        ap.error(f"unknown env ids {unknown}; registered: {list(parachute_env.ENV_IDS)}")
    for folder in args.runs or ():
        if not folder.is_dir():
            ap.error(f"--runs {folder}: no such folder")
    board: dict = {}
    if args.update is not None:
        board = read_board(ap, args.update, args.n_episodes)
        args.json = args.json or args.update
    check_outputs(ap, {"--json": args.json, "--markdown": args.markdown})
    groups: dict = {}
    if args.runs is None:
        groups = seed_runs(RUNS, set(RUN_FAMILIES.values())) if RUNS.is_dir() else {}
    for folder in args.runs or ():
        found = seed_runs(folder)
        if not found:
            ap.error(f"--runs {folder}: no training runs there (folders holding model.zip and train_args.json)")
        for key, folders in found.items():
            have = {f.resolve() for f in groups.get(key, [])}  # a folder given twice counts once
            groups.setdefault(key, []).extend(f for f in folders if f.resolve() not in have)
    for env_id in args.env_ids:
        cli = ["--env-id", env_id, "--n-episodes", str(args.n_episodes), "--seed", str(args.seed),
               "--calibration-episodes", str(args.calibration_episodes)]
        if args.no_planner:
            cli.append("--no-planner")
        if args.env_config is not None:
            cli += ["--env-config", json.dumps(args.env_config)]
        shipped = SHIPPED_POLICIES.get(env_id)
        # the shipped policy's row, where it is there and was trained for the task flown
        if not (shipped and (shipped / "model.zip").is_file()) \
                or config_mismatch(shipped, env_id, args.env_config):
            cli.append("--no-policy")
        board[env_id] = {"controllers": evaluate_command.run(cli), "seeds": {}}
        for (gid, algo), folders in sorted(groups.items()):
            if gid != env_id:
                continue
            try:
                agg = board[env_id]["seeds"][algo] = seed_group(folders, env_id, args.n_episodes, args.seed,
                                                                args.env_config)
            except ValueError as exc:
                ap.error(str(exc))
            per_run, med, c90 = agg["runs"], agg["median_miss_iqm_ci"], agg["cep90_iqm_ci"]
            print(f"{env_id} {algo}: {len(per_run)} runs, IQM median miss {med[0]:.3f} L [{med[1]:.3f}, {med[2]:.3f}], "
                  f"IQM CEP90 {c90[0]:.3f} [{c90[1]:.3f}, {c90[2]:.3f}]")
    write_outputs(args.json, board, [(args.markdown, lambda path: path.write_text(markdown(board, args)))])
    return board


def main(argv=None) -> int:
    run(argv)
    return 0


def markdown(board: dict, args) -> str:
    """The board as Markdown: per task, the deployable controllers (and the training-seed spreads)
    in one table, the oracles, which read the simulator's truth, in another."""
    head = ["| task | controller | median miss | CEP90 | within 0.5 L | failures | control effort | compute per decision |",
            "|---|---|---|---|---|---|---|---|"]
    deployable, oracles = list(head), list(head)
    for env_id, entry in board.items():
        for key, s in entry["controllers"].items():
            rows = oracles if s.get("privileged") else deployable
            rows.append(f"| {env_id} | {NAMES.get(key, key)} | {s['median_miss']:.3f} L | {s['cep90']:.3f} L | "
                        f"{100 * s['success_rate']:.1f} % | {100 * s['failure_rate']:.1f} % | {s['control_effort']:.1f} | "
                        f"{s['compute_per_decision_ms']:.3f} ms |")
        for algo, agg in entry["seeds"].items():
            m, c = agg["median_miss_iqm_ci"], agg["cep90_iqm_ci"]
            fail = np.mean([r["failure_rate"] for r in agg["runs"]])
            succ = np.mean([r["success_rate"] for r in agg["runs"]])
            eff = np.mean([r["control_effort"] for r in agg["runs"]])
            rows = oracles if agg.get("privileged") else deployable
            rows.append(f"| {env_id} | recipe {algo}, IQM of {len(agg['runs'])} training seeds [95 % CI] | "
                        f"{m[0]:.3f} [{m[1]:.3f}, {m[2]:.3f}] L | {c[0]:.3f} [{c[1]:.3f}, {c[2]:.3f}] L | "
                        f"{100 * succ:.1f} % | {100 * fail:.1f} % | {eff:.1f} | |")
    return "\n".join([f"Held-out episodes {args.seed}-{args.seed + args.n_episodes - 1} of each task "
                      f"(`parachute-glide leaderboard --n-episodes {args.n_episodes} --seed {args.seed}`).", "",
                      "**Deployable controllers** (they read the observation, a nominal model and their own memory):",
                      "", *deployable, "",
                      "**Oracles** (they read the simulator's true state, parameters or future wind: yardsticks, "
                      "not controllers):", "", *oracles]) + "\n"

