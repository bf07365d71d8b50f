"""How the field controller's settings were chosen (agents.estimation.EstimatingPredictorCorrector).

Each setting flies the tuning seeds 45000-45039 (disjoint from the reported 50000-50199, the
calibration 0-999 and the training seeds 100000-104999) of ``ParachuteGlideField-v0`` and of
``ParachuteGlide-v0`` at 1 % observation noise and with the Field preset's sensors (the stress
matrix's ``noise_1pct`` and ``noise_field``), one setting changed at a time from the shipped defaults:

    python experiments/tune_estimator.py            # about 5 minutes on 2 cores

What it found (and the defaults took): ``max_offset`` 20 L, the plain predictor-corrector's,
cannot aim out the tens of L a 0.15 V0* forecast error moves the landing by (60 L); the observer
blend helps under noise (0.3); a slow random walk of the wind's departure (1e-5 V0*^2 per time
unit) keeps the GNSS noise out of the identified wind: with the Field sensors on the paper's task
it takes the median from 1.3 L (1e-3) to 0.46 L, and on the Field task the CEP90 from 9.0 to 7.8 L
for a median 0.4 L worse.
"""

from __future__ import annotations

import argparse

import gymnasium as gym

import parachute_env  # noqa: F401
from agents.estimation import EstimatingPredictorCorrector
from agents.evaluation import evaluate
from parachute_glide.commands.stress_test import condition_override

GRID = {"max_offset": (20.0, 60.0, 100.0), "blend": (1.0, 0.5, 0.3, 0.15), "bias_noise": (1e-5, 1e-4, 1e-3, 1e-2)}


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--n-episodes", type=int, default=40)
    ap.add_argument("--seed", type=int, default=45000)
    args = ap.parse_args()
    if not (45000 <= args.seed and args.seed + args.n_episodes <= 45200):
        ap.error("tune on the tuning seeds 45000-45199 only")
    v0 = gym.make("ParachuteGlide-v0").unwrapped.config
    cases = {"Field": ("ParachuteGlideField-v0", None),
             "v0 noise_1pct": ("ParachuteGlide-v0", condition_override("noise_1pct", v0)),
             "v0 noise_field": ("ParachuteGlide-v0", condition_override("noise_field", v0))}
    for field, values in GRID.items():
        for value in values:
            cells = []
            for label, (env_id, override) in cases.items():
                nominal = gym.make(env_id).unwrapped.config
                ev = evaluate(EstimatingPredictorCorrector(nominal, **{field: value}), args.n_episodes, args.seed,
                              config=override, env_id=env_id).to_dict()
                cells.append(f"{label} {ev['median_miss']:.3f} / {ev['cep90']:.3f}")
            print(f"{field}={value}: " + "   ".join(cells), flush=True)


if __name__ == "__main__":
    main()
