"""How far the field controller's fixed-gain observer can trade model robustness for noise robustness.

The field controller (agents.estimation.EstimatingPredictorCorrector) estimates attitude, velocities,
rates and height by moving the nominal model's one-step prediction toward each measurement by the
weight ``blend`` (0.3, chosen on the Field preset's tuning seeds). On ``ParachuteGlide-v0`` built
from the nominal task (which declares exact sensors), a smaller weight filters the stress matrix's
unannounced 1 % noise better, and follows a model that is wrong (alpha0 off, a delay it does not
know) worse. This script measures both sides on the tuning seeds 45000-45099 (disjoint from the
reported 50000-50199, the calibration 0-999 and the training seeds 100000-104999):

    python experiments/observer_tradeoff.py          # about three minutes on 2 cores

Median miss / CEP90 in L per blend and stress condition
(parachute_glide.commands.stress_test.condition_override).
"""

from __future__ import annotations

import argparse

import gymnasium as gym

import parachute_env  # noqa: F401
from agents.estimation import DEFAULT_BLEND, EstimatingPredictorCorrector
from agents.evaluation import evaluate
from parachute_glide.commands.stress_test import bind_nominal, condition_override

ENV_ID = "ParachuteGlide-v0"
CONDITIONS = ("nominal", "noise_1pct", "alpha0_-10pct", "delay_1")


def stress_cells(make, nominal: dict, conditions, n_episodes: int, seed: int) -> list[str]:
    """"median / CEP90" of the controller ``make(nominal)`` built afresh in each stress condition
    on ENV_ID (bound to the nominal task, as the stress matrix binds it), condition by condition."""
    cells = []
    for cond in conditions:
        controller = bind_nominal(make(nominal), nominal)
        s = evaluate(controller, n_episodes, seed=seed, env_id=ENV_ID, config=condition_override(cond, nominal)).to_dict()
        cells.append(f"{s['median_miss']:.3f} / {s['cep90']:.3f}")
    return cells


def print_rows(rows, nominal: dict, conditions, n_episodes: int, seed: int, field: dict | None) -> None:
    """One markdown row per ``(label, make)`` of ``rows``: :func:`stress_cells` of ``make`` and, given
    the Field preset's config ``field``, the median / CEP90 there of ``make(field)``."""
    for label, make in rows:
        cells = stress_cells(make, nominal, conditions, n_episodes, seed)
        if field is not None:
            s = evaluate(make(field), n_episodes, seed=seed, env_id="ParachuteGlideField-v0").to_dict()
            cells.append(f"{s['median_miss']:.3f} / {s['cep90']:.3f}")
        print(f"| {label} | " + " | ".join(cells) + " |", flush=True)


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--n-episodes", type=int, default=100)
    ap.add_argument("--seed", type=int, default=45000)
    ap.add_argument("--blends", type=float, nargs="+", default=[DEFAULT_BLEND, 0.1, 0.05])
    args = ap.parse_args(argv)
    nominal = gym.make(ENV_ID).unwrapped.config
    print("| blend | " + " | ".join(CONDITIONS) + " |\n|---|" + "---|" * len(CONDITIONS))
    for blend in args.blends:
        cells = stress_cells(lambda cfg, b=blend: EstimatingPredictorCorrector(cfg, blend=b), nominal, CONDITIONS,
                             args.n_episodes, args.seed)
        print(f"| {blend:g} | " + " | ".join(cells) + " |", flush=True)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
