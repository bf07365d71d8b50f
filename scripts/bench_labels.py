"""Cost of the oracle's labels on a student's own states (agents.oracle.from_here_aims), side by side.

    python scripts/bench_labels.py                 # 1000 episodes, 1 label each, 8 flights, 3 rounds
    python scripts/bench_labels.py --episodes 2000 --rounds 5

Workload: the student ``--student`` (default: the oracle-DAgger pilot) on ``ParachuteGlideGusty-v0``,
episodes from seed 7000000, one labelled call per episode drawn by ``default_rng(0)``. Three ways run
in alternating rounds, the best round of each counts (the least disturbed by other load):

* ``probed``: as ``called``, and every start an autoreset draws after an episode that
  ``agents.evaluation.evaluate`` has read probes its target (one descent of the guidance law), as
  before evaluate turned that off (``GlideTask.probe_targets``);
* ``called``: every fixed-point flight asks the student again at each call before its switch (the
  definition);
* ``replayed`` (what ``from_here_aims`` does): those proposals are the ones its own flight recorded.

Printed: each way's time and labels/s and its ratio to ``replayed``; the labels of the three are
checked equal to the bit.
"""

from __future__ import annotations

import argparse
import pathlib
import sys
import time

import numpy as np

ROOT = pathlib.Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

import agents.oracle as oracle  # noqa: E402
from agents.training import base_actor  # noqa: E402


def _always_probe():
    """GlideTask.probe_targets pinned to True (turning it off does nothing); undo with the returned callable."""
    from parachute_env.envs.task import GlideTask

    GlideTask.probe_targets = property(lambda self: True, lambda self, value: None)
    return lambda: delattr(GlideTask, "probe_targets")


def main(argv=None) -> dict:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--student", type=pathlib.Path,
                    default=ROOT / "agents" / "policies" / "pilots" / "GustyOracleDAgger-s3000000")
    ap.add_argument("--episodes", type=int, default=1000)
    ap.add_argument("--flights", type=int, default=8)
    ap.add_argument("--rounds", type=int, default=3)
    args = ap.parse_args(argv)
    if args.episodes < 1 or args.flights < 1 or args.rounds < 1:
        ap.error("--episodes, --flights and --rounds must be >= 1")
    actor, scale, _ = base_actor(args.student)
    best = {"probed": np.inf, "called": np.inf, "replayed": np.inf}
    labels = {}
    for _ in range(args.rounds):
        for name in best:
            undo = _always_probe() if name == "probed" else (lambda: None)
            try:
                t0 = time.perf_counter()
                labels[name] = oracle.from_here_aims(actor, scale, "ParachuteGlideGusty-v0", args.episodes, 7000000,
                                                     per_episode=1, iterations=args.flights,
                                                     rng=np.random.default_rng(0), replay=name == "replayed")
                best[name] = min(best[name], time.perf_counter() - t0)
            finally:
                undo()
    same = all(np.array_equal(labels[name][k], labels["replayed"][k]) for name in ("probed", "called")
               for k in ("x", "y", "miss", "step"))
    print(f"{args.episodes} labels, {args.flights} fixed-point flights each, best of {args.rounds} rounds:")
    for name in best:
        print(f"  {name:9s} {best[name]:7.2f} s  {args.episodes / best[name]:8.1f} labels/s  "
              f"x{best[name] / best['replayed']:.2f} the time of replayed")
    print(f"  labels equal to the bit: {same}")
    if not same:
        raise SystemExit("the three ways gave different labels")
    return {"seconds": best, "equal": same}


if __name__ == "__main__":
    main()
