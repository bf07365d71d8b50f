"""The steering leaderboard: every task preset x every controller on the same held-out seeds, and
the spread over training seeds.

    python scripts/leaderboard.py --episodes 200 --seed 50000 --json leaderboard.json --markdown leaderboard.md

For each id of parachute_env.ENV_IDS (or ``--env-ids``), ``scripts/evaluate_agent.py`` flies the
uncontrolled parachute, the guidance baseline, the calibrated baseline (seeds 0-999), the planner
and the task's shipped policy on episodes ``--seed`` .. ``--seed + episodes - 1``. Then every
training run under ``--runs`` (folders holding model.zip and a train_args.json that names the
task: ``agents/policies/runs`` by default, one per algorithm, task and training seed) is evaluated
on the same episodes, and each (task, algorithm) gets the interquartile mean of its runs' median
misses and CEP90s with 95 % bootstrap intervals (agents.stats.iqm_ci). ``--env-config JSON`` flies
every task with those config overrides (say a slice of the Gusty winds, ``'{"wind_amplitude_range":
[0.0, 0.1]}'``): the runs must have been trained on it (checked), and the shipped policy's row is
left out where it was not.
"""

from __future__ import annotations

import argparse
import importlib.util
import json
import pathlib

import numpy as np

import parachute_env
from agents.dispatch import is_dispatch
from agents.evaluation import evaluate
from agents.stats import iqm_ci
from agents.training import (TARGET_KEYS, config_mismatch, load_policy, policy_base_smoothing, policy_guidance_gains,
                             policy_predictor,
                             policy_task, policy_wind_moments)

ROOT = pathlib.Path(__file__).resolve().parents[1]
NAMES = {"uncontrolled": "uncontrolled", "heuristic": "guidance baseline",
         "heuristic_calibrated": "baseline, calibrated",
         "heuristic_wind_id": "baseline, identified wind",
         "predictor_corrector": "predictor-corrector guidance (identified wind, 1 rollout per step)",
         "heuristic_turn_around": "baseline, turn-around gains", "planner": "planner (knows the wind)",
         "planner_wind_id": "planner, identified wind",
         "planner_prior": "lean planner on the DAgger student (identified wind)",
         "policy": "shipped policy"}

#: How the markdown names each group of training runs (seed_runs).
ALGO_NAMES = {"ppo": "PPO", "sac": "SAC", "ppo+wind": "PPO with `--wind-features`", "sac+wind": "SAC with `--wind-features`",
              "dagger": "DAgger of the identified-wind planner",
              "ppo+wind+base": "PPO on the DAgger student (`--base-policy`)",
              "ppo+wind+base+oracle": "PPO on the oracle-DAgger student (`--base-policy`)",
              "ppo+wind+predictor0.5x1+fade40": "PPO on the predictor-corrector (`--predictor`)",
              "sac+wind+base": "SAC on the DAgger student (`--base-policy`)",
              "ppo+targets": "PPO on wide targets", "sac+targets": "SAC on wide targets",
              "ppo+gains": "PPO on the turn-around guidance (`--guidance-gains`)",
              "ppo+targets+gains": "PPO on the turn-around guidance, wide targets"}


def _evaluate_agent():
    spec = importlib.util.spec_from_file_location("evaluate_agent", ROOT / "scripts" / "evaluate_agent.py")
    mod = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(mod)
    return mod


def seed_runs(runs: pathlib.Path) -> dict[tuple[str, str], list[pathlib.Path]]:
    """Training-run folders under ``runs`` grouped by (env id, algorithm), the algorithm named
    "ALGO+wind" for runs trained with ``--wind-features``, "+base" added for runs on a base policy
    (``--base-policy``), "+oracle" after it where that base is a student of the from-here oracle
    (:func:`agents.oracle.oracle_dagger`), "+targets" for runs trained on their own target draw (``--env-config`` with
    a key of agents.training.TARGET_KEYS, e.g. the wide targets of scripts/neighbours.py), "+gains" for
    runs correcting a guidance with other gains (``--guidance-gains``, e.g. the turn-around law), "+moments"
    for runs reading wind moments (``--wind-moments``), "+smoothedA" for runs on a base smoothed
    with A (``--base-smoothing A``), "+shaped" for runs trained on a shaped reward
    (``--shaping``, or ``miss_scale`` in ``--env-config``)."""
    groups: dict[tuple[str, str], list[pathlib.Path]] = {}
    for folder in sorted(p for p in runs.glob("*") if (p / "model.zip").is_file()):
        env_id, overrides = policy_task(folder)
        record = json.loads((folder / "train_args.json").read_text())
        algo = record.get("algo", "ppo") + ("+wind" if str(record.get("wind_features")) == "True" else "")
        if record.get("base_policy") not in (None, "None"):
            algo += "+base"
            base_args = folder / "base" / "train_args.json"  # the copy of the base the folder keeps
            if base_args.is_file() and json.loads(base_args.read_text()).get("teacher") == "from_here_oracle":
                algo += "+oracle"
        algo += "+targets" if any(k in overrides for k in TARGET_KEYS) else ""
        algo += "+gains" if policy_guidance_gains(folder) else ""
        algo += "+moments" if policy_wind_moments(folder) else ""
        smoothing = policy_base_smoothing(folder)
        algo += f"+smoothed{smoothing:g}" if smoothing else ""
        predictor = policy_predictor(folder)
        algo += (f"+predictor{predictor['gain']:g}x{predictor['every']}"
                 f"{'' if predictor['agent_in_rollouts'] else '+outside'}"
                 f"{'+fade%g' % predictor['agent_fade'] if predictor['agent_fade'] else ''}") if predictor else ""
        raw = record.get("env_config") if isinstance(record.get("env_config"), dict) else {}
        algo += "+shaped" if record.get("shaping") not in (None, "None") or raw.get("miss_scale") else ""
        groups.setdefault((env_id, algo), []).append(folder)
    return groups


def seed_group(folders, env_id: str, episodes: int, seed: int, config: dict | None = None,
               other_targets: bool = False) -> dict:
    """Every run folder of one group flown on the same episodes of ``env_id`` (``config`` updating
    it; ValueError for a run trained for another task, :func:`agents.training.config_mismatch`;
    with ``other_targets`` a run whose task differs only in where targets are drawn, TARGET_KEYS, is
    flown: the neighbours of scripts/neighbours.py move the target draw on purpose):
    each run's median miss, CEP90, success and failure rates and control effort, and the
    interquartile mean of the medians and CEP90s with 95 % bootstrap intervals (agents.stats.iqm_ci)."""

    per_run = []
    for folder in folders:
        differ = [k for k in config_mismatch(folder, env_id, config) if not (other_targets and k in TARGET_KEYS)]
        if differ:
            raise ValueError(f"run {folder} was trained for another task than {env_id} with {config or {}} (it differs "
                             f"in {differ}): give the --env-config it was trained on")
        s = evaluate(load_policy(folder, config=config, env_id=env_id), episodes, seed, config, env_id=env_id).to_dict()
        per_run.append({"run": folder.name, **{k: s[k] for k in ("median_miss", "cep90", "success_rate",
                                                                   "failure_rate", "control_effort")}})
    return {"runs": per_run, "median_miss_iqm_ci": iqm_ci([r["median_miss"] for r in per_run]),
            "cep90_iqm_ci": iqm_ci([r["cep90"] for r in per_run])}


def main(argv=None) -> dict:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--episodes", type=int, default=200)
    ap.add_argument("--seed", type=int, default=50000)
    ap.add_argument("--env-ids", nargs="+", default=list(parachute_env.ENV_IDS))
    ap.add_argument("--runs", type=pathlib.Path, default=ROOT / "agents" / "policies" / "runs")
    ap.add_argument("--no-planner", action="store_true")
    ap.add_argument("--calibration-episodes", type=int, default=1000)
    ap.add_argument("--env-config", type=json.loads, default=None,
                    help="JSON overrides of every task's config, for controllers and runs alike (the runs must have "
                         "been trained on it: each is checked)")
    ap.add_argument("--json", type=pathlib.Path)
    ap.add_argument("--markdown", type=pathlib.Path)
    args = ap.parse_args(argv)
    if args.env_config is not None and not isinstance(args.env_config, dict):
        ap.error(f"--env-config must be a JSON object, got {args.env_config!r}")
    unknown = [e for e in args.env_ids if e not in parachute_env.ENV_IDS]
    if unknown:
        ap.error(f"unknown env ids {unknown}; registered: {list(parachute_env.ENV_IDS)}")
    for out_path in (args.json, args.markdown):
        if out_path is not None and not out_path.parent.is_dir():
            ap.error(f"cannot write {out_path}: no folder {out_path.parent}")
    groups = seed_runs(args.runs) if args.runs.is_dir() else {}
    ev_agent = _evaluate_agent()
    board: dict = {}
    for env_id in args.env_ids:
        cli = ["--env-id", env_id, "--episodes", str(args.episodes), "--seed", str(args.seed),
               "--calibration-episodes", str(args.calibration_episodes)]
        if args.no_planner:
            cli.append("--no-planner")
        if args.env_config is not None:
            cli += ["--env-config", json.dumps(args.env_config)]
        from agents.training import SHIPPED_POLICIES

        shipped = SHIPPED_POLICIES.get(env_id)
        # the shipped policy's row, where it is there and was trained for the task flown
        if not (shipped and ((shipped / "model.zip").is_file() or is_dispatch(shipped))) \
                or config_mismatch(shipped, env_id, args.env_config):
            cli.append("--no-policy")
        board[env_id] = {"controllers": ev_agent.main(cli), "seeds": {}}
        for (gid, algo), folders in sorted(groups.items()):
            if gid != env_id:
                continue
            try:
                agg = board[env_id]["seeds"][algo] = seed_group(folders, env_id, args.episodes, args.seed,
                                                                args.env_config)
            except ValueError as exc:
                ap.error(str(exc))
            per_run, med, c90 = agg["runs"], agg["median_miss_iqm_ci"], agg["cep90_iqm_ci"]
            print(f"{env_id} {algo}: {len(per_run)} runs, IQM median miss {med[0]:.3f} L [{med[1]:.3f}, {med[2]:.3f}], "
                  f"IQM CEP90 {c90[0]:.3f} [{c90[1]:.3f}, {c90[2]:.3f}]")
    if args.json:
        args.json.write_text(json.dumps(board, indent=2))
    if args.markdown:
        args.markdown.write_text(markdown(board, args))
    return board


def markdown(board: dict, args) -> str:
    lines = [f"Held-out episodes {args.seed}-{args.seed + args.episodes - 1} of each task "
             f"(`python scripts/leaderboard.py --episodes {args.episodes} --seed {args.seed}`).", "",
             "| task | controller | median miss | CEP90 | within 0.5 L | failures | control effort | compute per decision |",
             "|---|---|---|---|---|---|---|---|"]
    for env_id, entry in board.items():
        for key, s in entry["controllers"].items():
            lines.append(f"| {env_id} | {NAMES.get(key, key)} | {s['median_miss']:.3f} L | {s['cep90']:.3f} L | "
                         f"{100 * s['success_rate']:.1f} % | {100 * s['failure_rate']:.1f} % | {s['control_effort']:.1f} | "
                         f"{s['compute_per_decision_ms']:.3f} ms |")
        for algo, agg in entry["seeds"].items():
            m, c = agg["median_miss_iqm_ci"], agg["cep90_iqm_ci"]
            fail = np.mean([r["failure_rate"] for r in agg["runs"]])
            succ = np.mean([r["success_rate"] for r in agg["runs"]])
            eff = np.mean([r["control_effort"] for r in agg["runs"]])
            label = ALGO_NAMES.get(algo, algo.upper())
            lines.append(f"| {env_id} | {label}, IQM of {len(agg['runs'])} training seeds [95 % CI] | "
                         f"{m[0]:.3f} [{m[1]:.3f}, {m[2]:.3f}] L | {c[0]:.3f} [{c[1]:.3f}, {c[2]:.3f}] L | "
                         f"{100 * succ:.1f} % | {100 * fail:.1f} % | {eff:.1f} | |")
    return "\n".join(lines) + "\n"


if __name__ == "__main__":
    main()
