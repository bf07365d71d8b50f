"""DAgger with the from-here constant-aim oracle as teacher (:func:`agents.oracle.oracle_dagger`).

    python scripts/oracle_dagger.py --start agents/policies/pilots/GustyDAgger-s310000 --out OUT \\
        --episodes 8000 --iterations 4 --per-episode 4 --fit-steps 4000 --seed 3000000

Each iteration flies the current student on ``--episodes`` episodes (seeds ``--seed`` + 100000 k + i,
training data), labels ``--per-episode`` of each episode's calls with the constant aim that lands from
there (the student flying up to that call, the identified-wind law with the aim after it; 8
safeguarded fixed-point flights), and fits the student on every label so far. Each iteration's
student is kept beside ``--out`` (``OUT-itK``); evaluate one with ``scripts/evaluate_agent.py
--policy OUT-itK``. With ``--data DIR`` each iteration's labels and student are kept in DIR, and a
rerun of the same command resumes after the last iteration kept.
"""

from __future__ import annotations

import argparse
import shlex
import sys

from agents.oracle import oracle_dagger
from agents.training import base_actor, check_env_id, check_policy_out
from parachute_env.validate import finite_real, whole_number


def main(argv=None) -> list:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--start", required=True, help="the student to start from (a wind-feature aim residual folder)")
    ap.add_argument("--out", required=True)
    ap.add_argument("--env-id", default="ParachuteGlideGusty-v0")
    ap.add_argument("--episodes", type=int, default=8000)
    ap.add_argument("--iterations", type=int, default=4)
    ap.add_argument("--per-episode", type=int, default=4)
    ap.add_argument("--fit-steps", type=int, default=4000)
    ap.add_argument("--learning-rate", type=float, default=3e-4)
    ap.add_argument("--tolerance", type=float, default=0.05,
                    help="keep a label whose best flight lands within this many L (inf: every label that landed)")
    ap.add_argument("--seed", type=int, default=3000000)
    ap.add_argument("--data", help="keep each iteration's labels and student here; a rerun resumes from them")
    args = ap.parse_args(argv)
    try:
        check_env_id(args.env_id)
        whole_number("--episodes", args.episodes, 1)
        whole_number("--iterations", args.iterations, 1)
        whole_number("--per-episode", args.per_episode, 1)
        whole_number("--fit-steps", args.fit_steps, 1)
        finite_real("--learning-rate", args.learning_rate, positive=True)
        if not args.tolerance >= 0.0:  # inf allowed, NaN not
            raise ValueError(f"--tolerance must be >= 0, got {args.tolerance}")
        whole_number("--seed", args.seed, 0)
        check_policy_out(args.out)
        _, _, wind_features = base_actor(args.start)
        if not wind_features:
            raise ValueError(f"--start {args.start} must read the identified wind (wind_features)")
    except ValueError as exc:
        ap.error(str(exc))
    command = shlex.join(["python", "scripts/oracle_dagger.py", *(sys.argv[1:] if argv is None else argv)])
    return oracle_dagger(args.start, args.out, episodes=args.episodes, iterations=args.iterations,
                         per_episode=args.per_episode, fit_steps=args.fit_steps, learning_rate=args.learning_rate,
                         tolerance=args.tolerance, seed=args.seed, env_id=args.env_id, command=command,
                         data_dir=args.data)


if __name__ == "__main__":
    main()
