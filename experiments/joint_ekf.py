"""The joint filter (agents.kalman.EKFPredictorCorrector) against the field controller, and where its noise miss comes from.

agents.kalman.EKFPredictorCorrector replaces the field controller's three estimators (the observer
of attitude, velocities, rates and height, the position-and-wind filter, the trim's running mean)
by one extended Kalman filter over the 11 states, the wind's departure from the forecast and six
model parameters (its module says how). Median miss / CEP90 in L on ParachuteGlide-v0 under stress
conditions (built from the nominal task, as the stress matrix does) and on ParachuteGlideField-v0,
on the tuning seeds 45000-45099 (disjoint from the reported 50000-50199, the calibration 0-999 and
the training seeds 100000-104999), the field controller and the joint filter on the same episodes:

    python experiments/joint_ekf.py                 # about ten minutes on 2 cores

It printed:

| estimator | nominal | noise_1pct | noise_3pct | noise_field | alpha0_-10pct | alpha0_+20pct | CT0_-20pct | CNalpha_-20pct | delay_1 | delay_2 | wind_mean_+30pct | time_periodic | turbulence | crosswind | Field |
|---|---|---|---|---|---|---|---|---|---|---|---|---|---|---|---|
| field controller | 0.015 / 0.071 | 0.292 / 0.519 | 0.543 / 1.287 | 0.476 / 0.985 | 0.095 / 0.142 | 0.059 / 0.109 | 0.446 / 0.858 | 0.084 / 0.201 | 0.019 / 0.070 | 0.019 / 0.098 | 0.019 / 0.208 | 0.715 / 1.349 | 2.841 / 6.119 | 0.749 / 2.688 | 3.275 / 7.664 |
| joint EKF (q_b 1e-08) | 0.000 / 0.000 | 0.141 / 0.284 | 0.251 / 0.491 | 0.336 / 0.803 | 0.001 / 0.004 | 0.004 / 0.032 | 0.005 / 0.163 | 0.003 / 0.009 | 0.000 / 0.000 | 0.000 / 0.000 | 0.000 / 0.002 | 2.118 / 5.596 | 3.877 / 7.405 | 2.645 / 4.980 | 2.574 / 7.568 |

Its first design, the trim alone among its parameters and declared turbulence in the departure's
walk only (``--only-ekf --identify alpha0 --no-gust-noise``): C_T0 and C_Nalpha off cost it, and on
the Field preset it lost to the field controller:

| estimator | nominal | noise_1pct | noise_3pct | noise_field | alpha0_-10pct | alpha0_+20pct | CT0_-20pct | CNalpha_-20pct | delay_1 | delay_2 | wind_mean_+30pct | time_periodic | turbulence | crosswind | Field |
|---|---|---|---|---|---|---|---|---|---|---|---|---|---|---|---|
| joint EKF (q_b 1e-08, identifying alpha0, no gust noise on the states) | 0.000 / 0.000 | 0.131 / 0.289 | 0.229 / 0.522 | 0.323 / 0.727 | 0.000 / 0.000 | 0.002 / 0.061 | 0.804 / 1.122 | 0.102 / 0.162 | 0.000 / 0.000 | 0.000 / 0.000 | 0.000 / 0.001 | 1.615 / 2.577 | 3.728 / 7.605 | 2.744 / 5.117 | 5.380 / 11.817 |

Where its 1 % noise miss comes from (``--truth``, an oracle: parts of its estimate replaced by the
truth of the env it flies; about five minutes):

| given the truth (oracle) | noise_1pct |
|---|---|
| nothing | 0.141 / 0.284 |
| state | 0.071 / 0.229 |
| params | 0.118 / 0.283 |
| wind | 0.140 / 0.261 |
| params, wind | 0.116 / 0.260 |
| state, params, wind | 0.005 / 0.110 |

Where the model's form is right and only its constants are off (the trim, C_T0, C_Nalpha, a delay,
the wind's mean) it identifies them and lands as the oracle does (0.000-0.005 L median) where the
field controller keeps 0.015-0.45 L; observation noise costs it half of what it costs the field
controller (1 %: 0.141 against 0.292 L); on the Field preset it lands closer (2.574 / 7.568 against
3.275 / 7.664). It follows worse what the nominal task does not announce and its random walks are
too slow for: a time-periodic wind (2.118 against 0.715), turbulence (3.877 against 2.841) and a
crosswind (2.645 against 0.749). With the truth for its state estimate it lands 1 % noise at 0.071
L, for its parameters at 0.118, for the wind at 0.140: the state estimate holds the largest share,
and the stress matrix's noise target for a controller whose noise-free median is 0.000 is 0.050 L.
100 episodes per cell, no interval: the reported figures are the stress matrix's and the docs'.
"""

from __future__ import annotations

import argparse

import gymnasium as gym

import parachute_env  # noqa: F401
from agents.estimation import _ALPHA0, EstimatingPredictorCorrector, identified_rows
from agents.kalman import _PARAMS, IDENTIFIED, Q_B, EKFPredictorCorrector
from agents.rollouts import bound_task
from observer_tradeoff import print_rows, stress_cells  # (this folder: run as python experiments/...)

CONDITIONS = ("nominal", "noise_1pct", "noise_3pct", "noise_field", "alpha0_-10pct", "alpha0_+20pct", "CT0_-20pct",
              "CNalpha_-20pct", "delay_1", "delay_2", "wind_mean_+30pct", "time_periodic", "turbulence", "crosswind")


class TruthFedEKF(EKFPredictorCorrector):
    """**Oracle** (a diagnostic): the joint filter with the parts ``given`` of its estimate replaced
    by the truth of the env it is bound to: ``state`` (the estimated observation but the wind
    columns), ``wind`` (the departure, and the wind columns), ``params`` (the identified
    parameters)."""

    privileged = True

    def __init__(self, config, given=(), **kw):
        self.given, self._truth_task = tuple(given), None
        super().__init__(config, **kw)

    def bind(self, env):
        self._truth_task = bound_task(env, None, "TruthFedEKF")[1]
        return super().bind(env)

    def _estimate(self, o, new, moved):
        est = super()._estimate(o, new, moved)
        truth = self._truth_task
        if "state" in self.given:
            est[:, :12] = truth._obs[:, :12]
        if "params" in self.given:
            self._z[:, _PARAMS:] = truth.P[:, self._cols] - self.params.as_array()[self._cols]
            self.alpha0[:] = truth.P[:, _ALPHA0]
        if "wind" in self.given:
            self._kf.s[:, 2:] = 0.0  # on this task the forecast is the true wind
            self._codes, self._wp = identified_rows(self._fc_codes, self._fc_wp, self._kf.departure)
            est[:, 12:14] = truth._obs[:, 12:14]
        return est


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--n-episodes", type=int, default=100)
    ap.add_argument("--seed", type=int, default=45000)
    ap.add_argument("--conditions", nargs="+", default=list(CONDITIONS), help="stress conditions on ParachuteGlide-v0")
    ap.add_argument("--q-b", type=float, default=Q_B, help="the departure's random walk per time unit")
    ap.add_argument("--identify", nargs="+", default=list(IDENTIFIED), help="the GlideParams fields it identifies")
    ap.add_argument("--no-gust-noise", action="store_true",
                    help="declared turbulence in the departure's random walk only, not in the states' process noise")
    ap.add_argument("--only-ekf", action="store_true", help="leave out the field controller's row")
    ap.add_argument("--no-field", action="store_true", help="leave out the Field preset's column")
    ap.add_argument("--truth", action="store_true",
                    help="instead: the (oracle) filter at noise_1pct with parts of its estimate replaced by the truth")
    args = ap.parse_args(argv)
    nominal = gym.make("ParachuteGlide-v0").unwrapped.config
    settings = dict(q_b=args.q_b, identify=tuple(args.identify), gust_noise=not args.no_gust_noise)
    if args.truth:
        print("| given the truth (oracle) | noise_1pct |\n|---|---|")
        for given in ((), ("state",), ("params",), ("wind",), ("params", "wind"), ("state", "params", "wind")):
            cell = stress_cells(lambda cfg, g=given: TruthFedEKF(cfg, given=g, **settings), nominal, ["noise_1pct"],
                                args.n_episodes, args.seed)[0]
            print(f"| {', '.join(given) or 'nothing'} | {cell} |", flush=True)
        return 0
    field = gym.make("ParachuteGlideField-v0").unwrapped.config
    rows = [] if args.only_ekf else [("field controller", lambda cfg: EstimatingPredictorCorrector(cfg))]
    tail = f"q_b {args.q_b:g}"
    if tuple(args.identify) != IDENTIFIED:
        tail += ", identifying " + " ".join(args.identify)
    if args.no_gust_noise:
        tail += ", no gust noise on the states"
    rows.append((f"joint EKF ({tail})", lambda cfg: EKFPredictorCorrector(cfg, **settings)))
    cols = tuple(args.conditions) + (() if args.no_field else ("Field",))
    print("| estimator | " + " | ".join(cols) + " |\n|---|" + "---|" * len(cols))
    print_rows(rows, nominal, args.conditions, args.n_episodes, args.seed, None if args.no_field else field)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
