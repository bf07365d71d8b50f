"""The guidance law with other gains, on every task and its neighbours: how a gain was chosen.

    python scripts/guidance_gains.py --episodes 200 --seed 0 --gains '{}' '{"k_turn": 0.1}' '{"k_turn": 0.2}'

Each JSON object overrides fields of :class:`parachute_env.guidance.GuidanceGains` (``{}``: the
default law). Every set of gains flies the same seeded episodes of each task of ``--env-ids`` and
of each neighbour of :data:`agents.evaluation.NEIGHBOURS` (the task itself, wide targets, targets
near the centre), uncalibrated; printed per cell: the median miss / CEP90 in L of each set (failed
episodes counted apart, in the JSON). The turn-around gains ``TURN_AROUND_GAINS`` were chosen with
this script on seeds 0-199, the guidance-tuning seeds (the default gains' were 0-49 of
ParachuteGlide-v0): ``--gains '{}' '{"k_turn": 0.1}' '{"k_turn": 0.2}' '{"k_turn": 0.4}' '{"k_turn":
0.2, "turn_error": 0.75}' '{"k_turn": 0.2, "turn_error": 1.25}'``.
"""

from __future__ import annotations

import argparse
import json
import pathlib

import gymnasium as gym

import parachute_env
from agents.evaluation import NEIGHBOURS, evaluate
from agents.heuristic import GuidanceController
from agents.training import check_env_id
from agents.wrappers import check_guidance_gains
from parachute_env.validate import whole_number


def main(argv=None) -> dict:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--episodes", type=int, default=200)
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--env-ids", nargs="+", default=list(parachute_env.ENV_IDS))
    ap.add_argument("--gains", nargs="+", type=json.loads, default=[{}], metavar="JSON")
    ap.add_argument("--json", type=pathlib.Path)
    args = ap.parse_args(argv)
    try:
        for env_id in args.env_ids:
            check_env_id(env_id)
        whole_number("--episodes", args.episodes, 1)
        gains = [check_guidance_gains(g) for g in args.gains]
    except ValueError as exc:
        ap.error(str(exc))
    if args.json is not None and not args.json.parent.is_dir():
        ap.error(f"cannot write {args.json}: no folder {args.json.parent}")
    print("gains: " + "  ".join(f"[{k}] {json.dumps(g)}" for k, g in enumerate(gains)))
    out: dict = {}
    for env_id in args.env_ids:
        for name, cfg in NEIGHBOURS.items():
            full = gym.make(env_id, config=cfg).unwrapped.config
            rows = []
            for g in gains:
                d = evaluate(GuidanceController(full, **g), args.episodes, args.seed, cfg, env_id=env_id).to_dict()
                rows.append({"gains": g, **{k: d[k] for k in ("median_miss", "cep90", "failure_rate")}})
            out.setdefault(env_id, {})[name] = rows
            print(f"{env_id:28s} {name:16s} " + "  ".join(f"[{k}] {r['median_miss']:.3f} / {r['cep90']:.3f}"
                                                           for k, r in enumerate(rows)), flush=True)
    if args.json is not None:
        args.json.write_text(json.dumps(out, indent=1))
    return out


if __name__ == "__main__":
    main()
