"""Can the field controller's observer estimate the measurement noise online instead of fixing it?

The field controller (agents.estimation.EstimatingPredictorCorrector) moves the nominal model's
one-step prediction of attitude, velocities, rates and height toward each measurement by a fixed
weight (``blend`` = 0.3, chosen on the Field preset's tuning seeds). experiments/observer_tradeoff.py
shows the trade-off a fixed weight makes: a small one filters the stress matrix's unannounced 1 %
noise and follows a wrong model (alpha0 off, an unknown delay) badly.

This script tries the classical way out, innovation-based adaptive estimation (R. K. Mehra, "On the
identification of variances and adaptive Kalman filtering", IEEE Trans. Automatic Control 15(2),
1970): per parachute and per column, the innovations nu (measurement minus prediction) of a
fixed-gain observer with gain K on a slowly varying state x (x' = x + w, Var w = Q) measured with
white noise (Var v = R) have

    C0 = E[nu^2] = P + R,      C1 = E[nu_t nu_(t-1)] = (1 - K) C0 - R,

where P is the prediction's error variance. Running means of nu^2 and of nu_t nu_(t-1) (forgetting
factor ``memory``) give R = (1 - K) C0 - C1, P = C0 - R and Q = P (1 - (1 - K)^2) - K^2 R; the gain
is then the steady Kalman gain of that random walk, K* = P*/(P* + R), P* = (Q + sqrt(Q^2 + 4 Q R))/2,
held within [``k_min``, ``k_max``] (the estimate takes the gain as the one its innovations came
from; it changes slowly). With ``blend=1`` the field controller runs no observer, and nothing is
adapted. Noise makes the innovations anticorrelated (R > 0, the gain falls); a
wrong model makes them correlated (R ~ 0, the gain rises toward 1: the measurements are trusted).

Median miss / CEP90 in L on ParachuteGlide-v0 under stress conditions (built from the nominal task,
as the stress matrix does) and on ParachuteGlideField-v0, on the tuning seeds 45000-45099 (disjoint
from the reported 50000-50199, the calibration 0-999 and the training 100000-104999):

    python experiments/adaptive_observer.py             # about ten minutes on 2 cores

The adaptive gains start at the fixed gain 0.3 and never exceed it (``--k-start``, ``--k-max``):
where the innovations show no measurement noise the observer is the fixed one (the noise-free
cells below equal the fixed row's to every printed digit; that row is, digit for digit,
observer_tradeoff.py's blend 0.3 row, measured before the observer's gain became a method);
``filtered inputs`` is EstimatingPredictorCorrector(filtered_inputs=True). It printed:

| observer | nominal | noise_1pct | alpha0_-10pct | delay_1 | Field |
|---|---|---|---|---|---|
| fixed 0.3 | 0.015 / 0.071 | 0.292 / 0.519 | 0.095 / 0.142 | 0.019 / 0.070 | 3.275 / 7.664 |
| adaptive, memory 0.98 | 0.015 / 0.071 | 0.217 / 0.436 | 0.095 / 0.142 | 0.019 / 0.070 | 3.182 / 7.842 |
| fixed 0.3, filtered inputs | 0.016 / 0.072 | 0.274 / 0.537 | 0.124 / 0.191 | 0.017 / 0.074 | 2.802 / 7.790 |
| adaptive, memory 0.98, filtered inputs | 0.016 / 0.072 | 0.216 / 0.417 | 0.124 / 0.191 | 0.017 / 0.074 | 2.918 / 7.854 |

The noise estimate takes a quarter off the 1 % noise miss and leaves every noise-free condition as
it was; it is still three times the stress matrix's noise target (1.5 x 0.015 + 0.05 = 0.073 L).
A fixed weight of 0.1 does about as well at 1 % noise (observer_tradeoff.py: 0.209 / 0.391) but
loses the delay's tail (``delay_1`` CEP90 0.070 -> 0.192); the adaptive one keeps it.
Filtered inputs pull the trim identification toward the model's prediction (alpha0 off: 0.095 ->
0.124 L). On the Field preset the filtered inputs lower the median (3.275 -> 2.802 L) and raise the
CEP90 (7.664 -> 7.790), the noise estimate the same by less; 100 tuning episodes, no interval
computed, so nothing is claimed there. Not made the field controller's default: the shipped Field
policies are residuals trained on the fixed observer, and a change would be chosen on the tuning
seeds, retrained and measured on the reported ones.
"""

from __future__ import annotations

import argparse

import gymnasium as gym
import numpy as np

import parachute_env  # noqa: F401
from agents.estimation import _BLENDED, DEFAULT_BLEND, EstimatingPredictorCorrector
from observer_tradeoff import CONDITIONS, print_rows  # (this folder: run as python experiments/...)


class AdaptiveObserver(EstimatingPredictorCorrector):
    """**Deployable.** The field controller with the observer's gains identified online from the
    innovations' variance and lag-one covariance (see the module)."""

    def __init__(self, config=None, *, memory: float = 0.98, k_min: float = 0.05, k_start: float = DEFAULT_BLEND,
                 k_max: float = DEFAULT_BLEND, warmup: float = 10.0, **kw):
        self.memory, self.k_min, self.k_start, self.warmup = float(memory), float(k_min), float(k_start), float(warmup)
        self.k_max = float(k_max)
        super().__init__(config, **kw)

    def _start(self, n: int) -> None:
        super()._start(n)
        m = len(_BLENDED)
        self._c0, self._c1 = np.zeros((n, m)), np.zeros((n, m))
        self._count = np.zeros(n)
        self._nu = np.full((n, m), np.nan)
        self._gain = np.full((n, m), self.k_start)

    def _episodes(self, o):
        new, moved = super()._episodes(o)
        r = np.flatnonzero(new)
        if r.size:
            self._c0[r] = self._c1[r] = 0.0
            self._count[r] = 0
            self._nu[r] = np.nan
            self._gain[r] = self.k_start
        return new, moved

    def _observer_gain(self, rows, innovation):
        k = self._gain[rows].copy()  # the gain this step applies (the estimate below takes it for the last one's)
        prev = self._nu[rows]
        lam = self.memory
        upd = np.flatnonzero(np.isfinite(prev[:, 0]))
        if upd.size:
            i = rows[upd]
            nu, nu0 = innovation[upd], prev[upd]
            self._c0[i] = lam * self._c0[i] + (1.0 - lam) * nu * nu
            self._c1[i] = lam * self._c1[i] + (1.0 - lam) * nu * nu0
            self._count[i] += 1
            ready = self._count[i] >= self.warmup
            if ready.any():
                j = i[ready]
                # The running moments, not debiased: the gain does not depend on their common scale.
                c0, c1 = self._c0[j], self._c1[j]
                kj = self._gain[j]
                R = np.maximum((1.0 - kj) * c0 - c1, 0.0)
                P = np.maximum(c0 - R, 1e-30)
                Q = np.maximum(P * (1.0 - (1.0 - kj) ** 2) - kj * kj * R, 1e-30)
                Ps = 0.5 * (Q + np.sqrt(Q * Q + 4.0 * Q * R))
                self._gain[j] = np.clip(Ps / (Ps + R), self.k_min, self.k_max)
        self._nu[rows] = innovation
        return k


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--n-episodes", type=int, default=100)
    ap.add_argument("--seed", type=int, default=45000)
    ap.add_argument("--memories", type=float, nargs="+", default=[0.98])
    ap.add_argument("--k-min", type=float, default=0.05)
    ap.add_argument("--k-start", type=float, default=DEFAULT_BLEND, help="the gain before the innovations say more")
    ap.add_argument("--k-max", type=float, default=DEFAULT_BLEND, help="the largest gain (default: the fixed one)")
    ap.add_argument("--only-adaptive", action="store_true", help="leave out the fixed-gain rows")
    ap.add_argument("--no-field", action="store_true", help="leave out the Field preset's column")
    ap.add_argument("--conditions", nargs="+", default=list(CONDITIONS), help="stress conditions on ParachuteGlide-v0")
    args = ap.parse_args(argv)
    nominal = gym.make("ParachuteGlide-v0").unwrapped.config
    field = gym.make("ParachuteGlideField-v0").unwrapped.config
    cols = tuple(args.conditions) + (() if args.no_field else ("Field",))
    print("| observer | " + " | ".join(cols) + " |\n|---|" + "---|" * len(cols))
    rows = []
    for filtered in (False, True):
        tail = ", filtered inputs" if filtered else ""
        if not args.only_adaptive:
            rows.append((f"fixed 0.3{tail}", lambda cfg, f=filtered: EstimatingPredictorCorrector(cfg, filtered_inputs=f)))
        rows += [(f"adaptive, memory {m:g}{tail}",
                  lambda cfg, m=m, f=filtered: AdaptiveObserver(cfg, memory=m, k_min=args.k_min, k_start=args.k_start,
                                                                  k_max=args.k_max,
                                                                  filtered_inputs=f))
                 for m in args.memories]
    print_rows(rows, nominal, args.conditions, args.n_episodes, args.seed, None if args.no_field else field)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
