"""Make one policy of specialists, each trained on a slice of the task's randomised wind.

    python scripts/dispatch_policy.py --env-id ParachuteGlideGusty-v0 --field amplitude \\
        --edges 0 0.1 0.2 0.3 --members A B C --out OUT

writes the dispatch folder OUT (:mod:`agents.dispatch`): member k (the policy folder given k-th,
copied in) flies each parachute whose identified ``field`` lies in ``[edges[k], edges[k + 1])``.
Each member must have been trained on the task with ``--env-config '{"wind_<field>_range": [lo,
hi]}'`` for a range [lo, hi] that holds its slice (the slice itself, or wider: a generalist trained
on the whole task may fly a slice), the other config keys the task's (checked, before anything is
written). OUT then flies wherever a policy folder does: ``scripts/evaluate_agent.py --policy OUT``,
``scripts/neighbours.py --policy ID=OUT``, :data:`agents.training.SHIPPED_POLICIES` (the
leaderboard's ``--runs`` groups training runs, which it is not).
"""

from __future__ import annotations

import argparse
import json
import pathlib
import shlex
import sys

sys.path.insert(0, str(pathlib.Path(__file__).resolve().parents[1]))

import parachute_env  # noqa: E402
from agents.dispatch import DISPATCH_FIELDS, save_dispatch  # noqa: E402


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--env-id", choices=parachute_env.ENV_IDS, default="ParachuteGlideGusty-v0")
    ap.add_argument("--env-config", type=json.loads, default=None, help="JSON overrides of the task's config")
    ap.add_argument("--field", choices=DISPATCH_FIELDS, default="amplitude")
    ap.add_argument("--edges", type=float, nargs="+", required=True, help="slice edges, the task's range at both ends")
    ap.add_argument("--members", type=pathlib.Path, nargs="+", required=True, help="one policy folder per slice")
    ap.add_argument("--out", type=pathlib.Path, required=True)
    args = ap.parse_args(argv)
    command = "python scripts/dispatch_policy.py " + " ".join(shlex.quote(a) for a in (argv if argv is not None
                                                                                        else sys.argv[1:]))
    try:
        out = save_dispatch(args.out, args.members, args.edges, field=args.field, env_id=args.env_id,
                            config=args.env_config, command=command)
    except ValueError as exc:
        ap.error(str(exc))
    print(f"wrote {out}: {len(args.members)} members split on the identified {args.field} at {args.edges}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
