"""Which sensor's noise costs the field controller its landing on ``ParachuteGlide-v0``.

The stress matrix's ``noise_1pct`` adds 1 % of the documented scales to every sensor group at once
(parachute_glide.commands.stress_test.NOISE_SCALES). Here the field controller
(agents.estimation.EstimatingPredictorCorrector, built from the nominal task, which declares no
noise) flies the same noise one group at a time, on the tuning seeds 45000-45039 (disjoint from
the reported 50000-50199, the calibration 0-999 and the training seeds 100000-104999):

    python experiments/noise_attribution.py            # about a minute on 2 cores

Median miss / CEP90 in L per group ("none": no noise; "all": the stress matrix's noise_1pct).
"""

from __future__ import annotations

import argparse

import gymnasium as gym

import parachute_env  # noqa: F401
from agents.estimation import EstimatingPredictorCorrector
from agents.evaluation import evaluate
from parachute_glide.commands.stress_test import NOISE_LEVELS, NOISE_SCALES, bind_nominal

ENV_ID = "ParachuteGlide-v0"


def noise(group: str, level: float) -> dict | None:
    """The ``sensor_noise`` of ``group`` ("none", "all" or one of NOISE_SCALES) at ``level``."""
    if group == "none":
        return None
    scaled = {g: tuple(level * v for v in s) if isinstance(s, tuple) else level * s for g, s in NOISE_SCALES.items()}
    return scaled if group == "all" else {group: scaled[group]}


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--n-episodes", type=int, default=40)
    ap.add_argument("--seed", type=int, default=45000)
    args = ap.parse_args(argv)
    nominal = gym.make(ENV_ID).unwrapped.config
    level = NOISE_LEVELS["noise_1pct"]
    print("| noise on | median miss / CEP90 (L) |\n|---|---|")
    for group in ("none", "all", *NOISE_SCALES):
        sensors = noise(group, level)
        controller = bind_nominal(EstimatingPredictorCorrector(nominal), nominal)
        s = evaluate(controller, args.n_episodes, seed=args.seed, env_id=ENV_ID,
                     config=None if sensors is None else {"sensor_noise": sensors}).to_dict()
        print(f"| {group} | {s['median_miss']:.3f} / {s['cep90']:.3f} |", flush=True)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
