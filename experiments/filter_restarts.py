"""Where does the joint filter diverge? agents.kalman.EKFPredictorCorrector's restarts, counted.

A filter whose estimate is not finite, or whose identified parameter leaves its box
(agents.kalman.DIVERGED) or where the model is defined, restarts from the parachute's observation
with the nominal parameters; ``filter_restarts`` counts it. This script flies the joint filter
(the evaluator's ``predictor_ekf``) on every task's reported episodes (200 from seed 50000, as the
leaderboard does) and in the ParachuteGlide-v0 stress matrix's cells (100 from seed 50000, built
from the nominal task as the stress matrix builds them), and prints the median / CEP90 in L and
the restarts of each:

    python experiments/filter_restarts.py           # about five minutes on 2 cores

It printed:

| where | episodes | median / CEP90 | filter restarts |
|---|---|---|---|
| `ParachuteGlide-v0` | 200 | 0.000 / 0.000 | 0 |
| `ParachuteGlideCalm-v0` | 200 | 0.015 / 0.196 | 0 |
| `ParachuteGlideGusty-v0` | 200 | 1.442 / 5.547 | 126 |
| `ParachuteGlideLargeTilt-v0` | 200 | 0.000 / 0.000 | 0 |
| `ParachuteGlideUnstable-v0` | 200 | 0.000 / 0.000 | 0 |
| `ParachuteGlideTurbulent-v0` | 200 | 1.894 / 5.646 | 0 |
| `ParachuteGlideField-v0` | 200 | 2.614 / 7.484 | 0 |
| `ParachuteGlide-v0`, `nominal` | 100 | 0.000 / 0.000 | 0 |
| `ParachuteGlide-v0`, `CNalpha_-20pct` | 100 | 0.003 / 0.010 | 0 |
| `ParachuteGlide-v0`, `CNalpha_-10pct` | 100 | 0.002 / 0.006 | 0 |
| `ParachuteGlide-v0`, `CNalpha_+10pct` | 100 | 0.003 / 0.021 | 0 |
| `ParachuteGlide-v0`, `CNalpha_+20pct` | 100 | 0.006 / 0.209 | 0 |
| `ParachuteGlide-v0`, `CT0_-20pct` | 100 | 0.005 / 0.064 | 0 |
| `ParachuteGlide-v0`, `CT0_-10pct` | 100 | 0.002 / 0.269 | 0 |
| `ParachuteGlide-v0`, `CT0_+10pct` | 100 | 0.003 / 0.004 | 0 |
| `ParachuteGlide-v0`, `CT0_+20pct` | 100 | 0.006 / 0.007 | 0 |
| `ParachuteGlide-v0`, `alpha0_-20pct` | 100 | 0.005 / 0.011 | 0 |
| `ParachuteGlide-v0`, `alpha0_-10pct` | 100 | 0.001 / 0.003 | 0 |
| `ParachuteGlide-v0`, `alpha0_+10pct` | 100 | 0.001 / 0.006 | 0 |
| `ParachuteGlide-v0`, `alpha0_+20pct` | 100 | 0.007 / 0.035 | 0 |
| `ParachuteGlide-v0`, `i_-20pct` | 100 | 0.003 / 0.013 | 0 |
| `ParachuteGlide-v0`, `i_-10pct` | 100 | 0.002 / 0.010 | 0 |
| `ParachuteGlide-v0`, `i_+10pct` | 100 | 0.003 / 0.015 | 0 |
| `ParachuteGlide-v0`, `i_+20pct` | 100 | 0.008 / 0.043 | 0 |
| `ParachuteGlide-v0`, `noise_1pct` | 100 | 0.175 / 0.305 | 0 |
| `ParachuteGlide-v0`, `noise_3pct` | 100 | 0.261 / 0.582 | 0 |
| `ParachuteGlide-v0`, `noise_field` | 100 | 0.386 / 0.969 | 1 |
| `ParachuteGlide-v0`, `delay_1` | 100 | 0.000 / 0.000 | 0 |
| `ParachuteGlide-v0`, `delay_2` | 100 | 0.000 / 0.000 | 0 |
| `ParachuteGlide-v0`, `time_periodic` | 100 | 2.470 / 4.927 | 84 |
| `ParachuteGlide-v0`, `turbulence` | 100 | 2.791 / 6.481 | 16 |
| `ParachuteGlide-v0`, `wind_mean_-30pct` | 100 | 0.000 / 0.000 | 0 |
| `ParachuteGlide-v0`, `wind_mean_+30pct` | 100 | 0.000 / 0.044 | 0 |
| `ParachuteGlide-v0`, `crosswind` | 100 | 2.955 / 5.064 | 0 |
| `ParachuteGlide-v0`, `wide_targets` | 100 | 0.000 / 0.352 | 0 |

No filter restarts on any task's reported episodes but the Gusty task's, whose winds are drawn per
episode and never told; in the stress matrix, where the wind varies in a way the nominal task does
not announce (a time-periodic wind, turbulence) and once under the Field sensors' noise.
"""

from __future__ import annotations

import argparse
import warnings

import gymnasium as gym

import parachute_env
from agents.evaluation import evaluate
from agents.kalman import EKFPredictorCorrector
from parachute_glide.commands.stress_test import CONDITIONS, bind_nominal, condition_override

STRESS_ENV = "ParachuteGlide-v0"


def row(label: str, controller: EKFPredictorCorrector, n: int, seed: int, env_id: str, **kw) -> str:
    """One table row: ``controller``'s median / CEP90 on ``n`` episodes of ``env_id`` from ``seed``
    (``kw``: agents.evaluation.evaluate's, say a stress condition's ``config``) and its restarts."""
    s = evaluate(controller, n, seed=seed, env_id=env_id, **kw).to_dict()
    return f"| {label} | {n} | {s['median_miss']:.3f} / {s['cep90']:.3f} | {controller.filter_restarts} |"


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--seed", type=int, default=50000)
    ap.add_argument("--no-stress", action="store_true", help="the tasks only")
    args = ap.parse_args(argv)
    print("| where | episodes | median / CEP90 | filter restarts |\n|---|---|---|---|")
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", RuntimeWarning)  # (a diverging filter's overflow, before its restart)
        for env_id in parachute_env.ENV_IDS:
            controller = EKFPredictorCorrector(gym.make(env_id).unwrapped.config)
            print(row(f"`{env_id}`", controller, 200, args.seed, env_id), flush=True)
        if args.no_stress:
            return 0
        nominal = gym.make(STRESS_ENV).unwrapped.config
        for cond in CONDITIONS:
            controller = EKFPredictorCorrector(nominal)
            bind_nominal(controller, nominal)
            print(row(f"`{STRESS_ENV}`, `{cond}`", controller, 100, args.seed, STRESS_ENV,
                      config=condition_override(cond, nominal)), flush=True)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
