"""Which of the field controller's estimates carry 1 % observation noise into its landing (an oracle diagnostic).

On ``ParachuteGlide-v0`` with the stress matrix's ``noise_1pct`` (every sensor group at 1 % of its
scale, undeclared: the controller is built from the nominal task), the field controller
(agents.estimation.EstimatingPredictorCorrector) is flown with parts of what it estimates replaced by
the simulator's truth (the oracle binds to the env it flies), one part more per row:

* ``state``: its estimated observation (attitude, velocities, rates, height from the observer;
  position from the Kalman filter) is the true observation;
* ``wind``: its estimate of the wind's departure from the told forecast is zero (on this task the
  forecast is the true wind);
* ``trim``: it does not identify alpha0 (``trim_memory=None``);
* ``delay``: it does not identify a delay (``delays=(0,)``).

What is left once all four are the truth is the rollouts' and the guidance's own share. Tuning
episodes 45000-45099 (disjoint from the reported 50000-50199, the calibration 0-999 and the training
seeds 100000-104999); an oracle, never a controller:

    python experiments/noise_paths.py          # about two minutes on 2 cores

Median miss / CEP90 in L per row.
"""

from __future__ import annotations

import argparse

import gymnasium as gym

import parachute_env  # noqa: F401
from agents.estimation import EstimatingPredictorCorrector, identified_rows
from agents.evaluation import evaluate
from agents.rollouts import bound_task
from parachute_glide.commands.stress_test import condition_override

ENV_ID = "ParachuteGlide-v0"
ROWS = ((), ("state",), ("state", "wind"), ("state", "wind", "trim"), ("state", "wind", "trim", "delay"))


class TruthFed(EstimatingPredictorCorrector):
    """**Oracle** (a diagnostic): the field controller with the parts ``given`` of its estimate
    replaced by the truth: the true observations of the env it is bound to, read at every call."""

    privileged = True

    def __init__(self, config, given=(), **kw):
        self.given, self._truth_task = tuple(given), None
        super().__init__(config, **kw)

    def bind(self, env):
        self._truth_task = bound_task(env, None, "TruthFed")[1]
        return super().bind(env)  # the nominal task stays the one given at construction

    def _episodes(self, o):
        new, moved = super()._episodes(o)
        if "wind" in self.given:
            self._kf.s[:, 2:] = 0.0
            self._codes, self._wp = identified_rows(self._fc_codes, self._fc_wp, self._kf.departure)
        if "state" in self.given:
            self._est[:] = self._truth_task._obs  # the noise-free observation of this step
        return new, moved


def fly(given, n: int, seed: int) -> tuple[float, float]:
    nominal = gym.make(ENV_ID).unwrapped.config
    kw = {}
    if "trim" in given:
        kw["trim_memory"] = None
    if "delay" in given:
        kw["delays"] = (0,)
    s = evaluate(TruthFed(nominal, given, **kw), n, seed=seed, env_id=ENV_ID,
                 config=condition_override("noise_1pct", nominal)).to_dict()
    return s["median_miss"], s["cep90"]


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--n-episodes", type=int, default=100)
    ap.add_argument("--seed", type=int, default=45000)
    args = ap.parse_args(argv)
    print("| the truth in place of | median miss / CEP90 (L) |\n|---|---|")
    for given in ROWS:
        med, cep90 = fly(given, args.n_episodes, args.seed)
        print(f"| {', '.join(given) or 'nothing'} | {med:.3f} / {cep90:.3f} |", flush=True)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
