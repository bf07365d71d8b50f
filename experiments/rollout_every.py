"""How often should the controller a Field residual corrects plan its rollout?

A residual agent on a predictor-corrector (recipe ``field-residual``: the field controller; recipe
``field-ekf-residual``: the joint filter's) trains on 1M env-steps, so the rollouts the controller
flies at every step set the training's cost. With the agent's action zero, the controller alone,
on ``ParachuteGlideField-v0``'s tuning episodes 45000-45199 (disjoint from the reported
50000-50199 and the training seeds 100000-104999), median miss / CEP90 in L and the controller's
wall time per parachute and control step:

    python experiments/rollout_every.py             # about a minute on 2 cores

It printed:

| controller | rollout every | median / CEP90 | ms per decision |
|---|---|---|---|
| EKFPredictorCorrector | 1000000 | 3.619 / 9.473 | 0.137 |
| EKFPredictorCorrector | 5 | 2.931 / 8.161 | 0.316 |
| EKFPredictorCorrector | 1 | 2.760 / 8.234 | 0.946 |
| EstimatingPredictorCorrector | 1000000 | 4.095 / 9.999 | 0.107 |
| EstimatingPredictorCorrector | 5 | 3.228 / 9.113 | 0.329 |

Planning at release only (1000000: one rollout per episode, the ``field-residual`` recipe's set-up)
costs the joint filter 0.86 L of median against a rollout per step; every fifth step costs it
0.17 L at a third of the compute. ``field-ekf-residual`` plans every fifth step (its 1M steps
train in 678-1140 s on a shared 2-core machine, two runs at a time). Wall times are a rough guide.
"""

from __future__ import annotations

import argparse

import gymnasium as gym

import parachute_env  # noqa: F401
from agents.estimation import EstimatingPredictorCorrector
from agents.evaluation import evaluate
from agents.kalman import EKFPredictorCorrector

FIELD = "ParachuteGlideField-v0"


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--n-episodes", type=int, default=200)
    ap.add_argument("--seed", type=int, default=45000)
    args = ap.parse_args(argv)
    cfg = gym.make(FIELD).unwrapped.config
    print("| controller | rollout every | median / CEP90 | ms per decision |\n|---|---|---|---|")
    for cls, everies in ((EKFPredictorCorrector, (1_000_000, 5, 1)), (EstimatingPredictorCorrector, (1_000_000, 5))):
        for every in everies:
            r = evaluate(cls(cfg, every=every), n_episodes=args.n_episodes, seed=args.seed, env_id=FIELD)
            d = r.to_dict()
            print(f"| {cls.__name__} | {every} | {d['median_miss']:.3f} / {d['cep90']:.3f} | "
                  f"{1e3 * r.decision_s:.3f} |", flush=True)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
