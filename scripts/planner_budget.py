"""Precision against compute of the identified-wind planner: how few rollouts a controller that
knows the model but not the wind needs to land on the target.

    python scripts/planner_budget.py --env-id ParachuteGlideGusty-v0 --episodes 200 --seed 40000

Every row flies the same episodes (``--seed`` .. ``--seed + episodes - 1``) under
``agents.planner.Planner(wind="identified", ...)`` with one search budget: candidates and
cross-entropy iterations per decision, the same for an episode's first decision (which finds the
plan the later ones refine), and the control steps between decisions. Rows marked ``prior`` seed
the search with the policy of ``--prior`` (default: the task's entry of
agents.training.PLANNER_PRIORS; their guidance reads the identified wind, as the prior's does),
the row marked ``(lean_planner)`` is agents.planner.lean_planner's search. Printed per row: median miss,
CEP90 and largest miss (L), failures, closed-loop rollouts per decision and wall time per parachute
and control step (ms, the controller's ``compute per decision`` of evaluate_agent.py).
Seeds: 40000-40199 are the planner's tuning seeds; report held-out ones (50000 on) apart from them.
"""

from __future__ import annotations

import argparse
import json
import pathlib
import sys

import numpy as np

sys.path.insert(0, str(pathlib.Path(__file__).resolve().parents[1]))

import gymnasium as gym  # noqa: E402

import parachute_env  # noqa: E402
from agents.evaluation import evaluate  # noqa: E402
from agents.planner import LEAN_SEARCH, Planner, policy_prior  # noqa: E402
from agents.training import PLANNER_PRIORS, config_mismatch  # noqa: E402

#: (candidates, iterations, first_candidates, first_iterations, replan_every, with the prior).
BUDGETS = [
    (32, 3, 32, 8, 4, False),  # the yardstick's default search
    (4, 1, 32, 8, 4, False),
    (2, 1, 32, 8, 4, False),
    (2, 2, 16, 4, 4, False),
    (2, 1, 2, 8, 4, False),
    (2, 2, 2, 2, 4, False),
    (2, 2, 16, 4, 4, True),
    (2, 2, 2, 2, 4, True),  # LEAN_SEARCH, the search of lean_planner
    (3, 2, 3, 2, 4, True),
    (2, 2, 2, 2, 8, True),
    (2, 1, 2, 4, 4, True),
]


def main(argv=None) -> list[dict]:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--env-id", default="ParachuteGlideGusty-v0",
                    help=f"the task, one of {', '.join(parachute_env.ENV_IDS)}")
    ap.add_argument("--episodes", type=int, default=200)
    ap.add_argument("--seed", type=int, default=40000)
    ap.add_argument("--prior", type=pathlib.Path, default=None,
                    help="policy folder proposing the aim offset (default: agents.training.PLANNER_PRIORS[env id])")
    ap.add_argument("--no-prior", action="store_true", help="leave out the rows seeded by a prior")
    ap.add_argument("--json", type=pathlib.Path, default=None)
    args = ap.parse_args(argv)
    if args.env_id not in parachute_env.ENV_IDS:
        ap.error(f"unknown --env-id {args.env_id!r}; registered: {', '.join(parachute_env.ENV_IDS)}")
    if args.episodes < 1:
        ap.error(f"--episodes must be >= 1, got {args.episodes}")
    if args.json is not None and not args.json.parent.is_dir():
        ap.error(f"cannot write {args.json}: no folder {args.json.parent}")
    cfg = gym.make(args.env_id).unwrapped.config
    prior = None
    if not args.no_prior:
        folder = args.prior if args.prior is not None else PLANNER_PRIORS.get(args.env_id)
        if folder is None:
            ap.error(f"no planner prior for {args.env_id}: give --prior DIR or --no-prior")
        try:
            differ = config_mismatch(folder, args.env_id)
            prior = policy_prior(folder)
        except (ValueError, FileNotFoundError) as err:
            ap.error(f"--prior {folder}: {err}")
        if differ:
            ap.error(f"the prior in {folder} was trained on another task config: it differs in {differ}")
    rows = []
    budgets = [b for b in BUDGETS if prior is not None or not b[5]]
    lean = tuple(LEAN_SEARCH[k] for k in ("candidates", "iterations", "first_candidates", "first_iterations",
                                          "replan_every"))
    print(f"{args.env_id}, {args.episodes} episodes from seed {args.seed}; identified wind")
    print("  search (K, it, first K, first it, every)  prior  median   CEP90     max  failures  rollouts/decision  ms/decision")
    for *search, with_prior in budgets:
        kw = dict(zip(("candidates", "iterations", "first_candidates", "first_iterations", "replan_every"), search))
        if with_prior:
            kw.update(prior=prior, max_offset=float(prior.scale),
                      guidance_wind="identified" if prior.wind_features else "felt")
        planner = Planner(cfg, wind="identified", **kw)
        ev = evaluate(planner, args.episodes, args.seed, env_id=args.env_id)
        s = ev.to_dict()
        row = {"search": search, "prior": str(prior.path) if with_prior else None, "lean": with_prior and tuple(search) == lean,
               "median_miss": s["median_miss"], "cep90": s["cep90"], "max_miss": float(np.nanmax(ev.miss)) if ev.landed.any() else float("nan"),
               "failure_rate": s["failure_rate"], "rollouts_per_decision": planner.compute_per_decision()["rollouts"],
               "compute_per_decision_ms": s["compute_per_decision_ms"]}
        rows.append(row)
        print(f"  {str(tuple(search)):<40} {'yes' if with_prior else 'no':>5} {row['median_miss']:7.4f} {row['cep90']:7.3f} "
              f"{row['max_miss']:7.3f} {100 * row['failure_rate']:8.1f} % {row['rollouts_per_decision']:12.1f} "
              f"{row['compute_per_decision_ms']:12.3f}{'   (lean_planner)' if row['lean'] else ''}", flush=True)
    if args.json:
        args.json.write_text(json.dumps(rows, indent=2))
    return rows


if __name__ == "__main__":
    main()
