"""Where the joint filter's 1 % noise miss comes from: not its estimate, the guidance's terminal turn gain.

On ``ParachuteGlide-v0`` with the stress matrix's ``noise_1pct`` (every sensor group at 1 % of its
scale, undeclared: the controller is built from the nominal task), the joint filter
(agents.kalman.EKFPredictorCorrector) lands at 0.149 / 0.273 L on 200 tuning episodes, where the
noise target for a controller whose noise-free median is 0.000 is 0.050 L. Two measurements here,
on the tuning episodes 45000-45199 (disjoint from the reported 50000-50199, the calibration 0-999
and the training seeds 100000-104999):

    python experiments/terminal_gain.py             # about fifteen minutes on 2 cores

**1. The estimate at touchdown** (printed first: the first 20 episodes, an oracle diagnostic that
reads the simulator's noise-free observation beside the filter's). It printed: position error at
the last decision median 0.019 L (max 0.061), height error median 0.026 L (max 0.060); landing miss
median 0.169 L (max 0.589). The filter knows where it is to a few hundredths of an L when it lands
tenths of an L off: the miss is made after the estimate, by the flight.

**2. The terminal turn gain.** The guidance law turns the glide at (k_chi + k_tgo / t_go) times the
heading error, and its default k_tgo = 5 was chosen on noise-free flights. Late in the descent (t_go
small) it turns hard on what are small errors of the estimated position and spends the reach that
would take them out. The same filter with a gentler k_tgo (``EKFPredictorCorrector(config,
k_tgo=...)``), median / CEP90 in L per stress cell of ``ParachuteGlide-v0`` or task (100 episodes a
cell, 200 for ``noise_1pct``). It printed (the default's row from ``--gains 5``, the others from
``--gains 3.25 3``):

| k_tgo | noise_1pct | noise_3pct | nominal | wide_targets | turbulence | crosswind | time_periodic | Gusty | Field |
|---|---|---|---|---|---|---|---|---|---|
| 5 (the default) | 0.149 / 0.273 | 0.251 / 0.491 | 0.000 / 0.000 | 0.000 / 0.314 | 3.877 / 7.405 | 2.645 / 4.980 | 2.118 / 5.596 | 1.260 / 4.933 | 2.574 / 7.568 |
| 3.25 | 0.051 / 0.109 | 0.194 / 0.478 | 0.000 / 0.000 | 0.000 / 3.372 | 3.839 / 7.069 | 3.040 / 5.989 | 1.435 / 3.246 | 1.845 / 5.316 | 3.147 / 7.768 |
| 3 | 0.051 / 0.118 | 0.211 / 0.503 | 0.000 / 0.000 | 0.000 / 3.950 | 3.961 / 7.044 | 3.211 / 6.076 | 1.806 / 5.655 | 2.047 / 7.053 | 2.943 / 8.078 |

The gentler gain takes the 1 % noise miss to a third (0.149 -> 0.051 L), 3 % noise and the
time-periodic wind down too, and costs where a late turn is needed: wide targets (CEP90 0.314 ->
3.372 L), a crosswind, the Gusty task's drawn winds and the Field preset (2.574 -> 3.147). No
single k_tgo is best: the default stays 5. Scratch runs (not kept) of other gains (2.5 to 4), a lower
turn-rate limit, freezing the aim below a height, a reach margin below 1 and a turn gain growing
with the heading error found nothing clearly better at 1 % noise.

On the reported episodes, after the choice (``--seed 50000 --gains 5 3.25 --only noise_1pct
nominal``, 200 episodes for ``noise_1pct``, 100 for ``nominal``): k_tgo 5 lands ``noise_1pct`` at 0.153 / 0.299 L, k_tgo 3.25 at 0.051
/ 0.135, both ``nominal`` at 0.000 / 0.000: the gentle gain sits at the noise target (1.5 x 0.000 +
0.050 L) without meeting it. With ``--ci`` (the median's 95 % bootstrap interval, ``--seed 50000
--gains 5 3.25 --only noise_1pct --ci``): 0.1530 [0.1348, 0.1764] and 0.0514 [0.0467, 0.0577] L,
the target inside the gentle gain's interval.

**3. A schedule, tried and not adopted** (``--schedule``; ``--seed 50000`` for the reported
episodes): :class:`NoiseScheduled` flies the default gain until its noise test has seen an episode's
first 12 measured positions, and 3.25 from then on where the RMS of their second differences exceeds
0.05 L (chosen on tuning episodes between what a parachute's own motion gives over those steps on
the noise-free tasks and stress cells and what 1 % position noise gives) and the nominal task
declares no turbulence. Where the test never fires it is the joint filter bit for
bit (the nominal and turbulence cells: identical episodes). It printed, median / CEP90 in L, 100
episodes a cell:

| cell | joint filter, tuning | noise-scheduled, tuning | joint filter, reported | noise-scheduled, reported |
|---|---|---|---|---|
| nominal | 0.000 / 0.000 | 0.000 / 0.000 | 0.000 / 0.000 | 0.000 / 0.000 |
| noise_1pct | 0.141 / 0.284 | 0.051 / 0.108 | 0.175 / 0.305 | 0.052 / 0.113 |
| noise_3pct | 0.251 / 0.491 | 0.197 / 0.469 | 0.261 / 0.582 | 0.190 / 0.783 |
| noise_field | 0.336 / 0.803 | 0.328 / 1.071 | 0.386 / 0.969 | 0.344 / 2.393 |
| turbulence | 3.877 / 7.405 | 3.877 / 7.405 | 2.791 / 6.481 | 2.791 / 6.481 |

It takes the 1 % cell to 0.052 L (the target 0.050) and every noisy median down, and lengthens the
tail where the noise is heavier (the Field sensors' 0.5 L GNSS: CEP90 0.969 -> 2.393 L on the
reported episodes), so the joint filter does not adopt it.
"""

from __future__ import annotations

import argparse
import dataclasses
import types

import gymnasium as gym
import numpy as np

import parachute_env  # noqa: F401
from agents.evaluation import evaluate
from agents.kalman import EKFPredictorCorrector
from agents.rollouts import bound_task
from parachute_glide.commands.stress_test import condition_override

#: The gentler terminal turn gains compared with the default 5.
GAINS = (5.0, 3.25, 3.0)
#: The cells: (task, stress condition or "nominal", episodes).
CELLS = (("ParachuteGlide-v0", "noise_1pct", 200), ("ParachuteGlide-v0", "noise_3pct", 100),
         ("ParachuteGlide-v0", "nominal", 100), ("ParachuteGlide-v0", "wide_targets", 100),
         ("ParachuteGlide-v0", "turbulence", 100), ("ParachuteGlide-v0", "crosswind", 100),
         ("ParachuteGlide-v0", "time_periodic", 100), ("ParachuteGlideGusty-v0", "nominal", 100),
         ("ParachuteGlideField-v0", "nominal", 100))


#: The noise test of :class:`NoiseScheduled`: the RMS of the second differences of the measured
#: position (L) over an episode's first TEST_STEPS observations above THRESHOLD.
TEST_STEPS, THRESHOLD = 12, 0.05


class _RowGainGuidance:
    """The guidance ``inner`` (a GuidanceController) flying ``k_tgo`` one per parachute (``rows_k``;
    None: its own gains): its own call, with its gains read from a copy whose k_tgo is that array."""

    def __init__(self, inner):
        self.inner, self.rows_k = inner, None

    def __getattr__(self, name):
        return getattr(self.inner, name)

    def __setattr__(self, name, value):
        if name in ("inner", "rows_k"):
            object.__setattr__(self, name, value)
        else:
            setattr(self.inner, name, value)

    def __call__(self, obs):
        if self.rows_k is None:
            return self.inner(obs)
        own = self.inner.gains
        self.inner.gains = types.SimpleNamespace(**{**dataclasses.asdict(own), "k_tgo": np.asarray(self.rows_k, float)})
        try:
            return self.inner(obs)
        finally:
            self.inner.gains = own


class NoiseScheduled(EKFPredictorCorrector):
    """**Deployable** (a design tried, not the product's): the joint filter whose guidance flies
    ``noisy_k_tgo`` for the rest of an episode once its first TEST_STEPS measured positions jitter
    (the RMS of their second differences) above THRESHOLD, where the nominal task declares no
    turbulence; the default k_tgo otherwise (bit for bit the joint filter where the test never fires)."""

    def __init__(self, config, noisy_k_tgo: float = 3.25, **kw):
        self.noisy_k_tgo = float(noisy_k_tgo)
        super().__init__(config, **kw)
        self.guidance = _RowGainGuidance(self.guidance)

    def _model(self, cfg):
        super()._model(cfg)
        self._schedule = not cfg.get("turbulence")

    def _start(self, n):
        super()._start(n)
        self._pos3, self._n_pos = np.zeros((n, 3, 2)), np.zeros(n, dtype=np.int64)
        self._d2, self.noisy = np.zeros(n), np.zeros(n, dtype=bool)

    def _estimate(self, o, new, moved):
        fresh = np.flatnonzero(new)
        self._n_pos[fresh], self._d2[fresh], self.noisy[fresh] = 0, 0.0, False
        rows = np.flatnonzero(moved & (self._n_pos < TEST_STEPS))
        if self._schedule and rows.size:
            last = self._pos3[rows]
            last[:, :2] = last[:, 1:].copy()
            last[:, 2] = o[rows, 9:11]
            self._pos3[rows] = last
            self._n_pos[rows] += 1
            full = self._n_pos[rows] >= 3
            d = last[full, 2] - 2.0 * last[full, 1] + last[full, 0]
            self._d2[rows[full]] += (d * d).sum(axis=1)
            done = rows[self._n_pos[rows] == TEST_STEPS]
            self.noisy[done] = np.sqrt(self._d2[done] / (2.0 * (TEST_STEPS - 2))) > THRESHOLD
        return super()._estimate(o, new, moved)

    def _rows_k(self, rows):
        if not self.noisy[rows].any():
            return None
        return np.where(self.noisy[rows], self.noisy_k_tgo, self.guidance.inner.gains.k_tgo)

    def act(self, guided, extra=None, fade=0.0):
        self.guidance.rows_k = self._rows_k(np.arange(self._n))
        try:
            return super().act(guided, extra, fade)
        finally:
            self.guidance.rows_k = None

    def _rollouts(self, rows):
        self.guidance.rows_k = self._rows_k(rows)  # a rollout flies the gain its parachute flies
        return super()._rollouts(rows)

    def _predict(self, rows, offsets, extra):
        try:
            return super()._predict(rows, offsets, extra)
        finally:
            self.guidance.rows_k = None


def schedule(seed: int) -> None:
    """The noise-scheduled joint filter against the joint filter, ParachuteGlide-v0's noise cells
    and the nominal one (100 episodes from ``seed``)."""
    nominal = gym.make("ParachuteGlide-v0").unwrapped.config
    print("| cell | joint filter | noise-scheduled | identical episodes |")
    print("|---|---|---|---|")
    for cond in ("nominal", "noise_1pct", "noise_3pct", "noise_field", "turbulence"):
        override = {} if cond == "nominal" else condition_override(cond, nominal)
        a = evaluate(EKFPredictorCorrector(nominal), 100, seed=seed, config=override)
        b = evaluate(NoiseScheduled(nominal), 100, seed=seed, config=override)
        sa, sb = a.to_dict(), b.to_dict()
        print(f"| {cond} | {sa['median_miss']:.3f} / {sa['cep90']:.3f} | {sb['median_miss']:.3f} / {sb['cep90']:.3f} | "
              f"{'yes' if np.array_equal(a.miss, b.miss) else 'no'} |", flush=True)


def _column(env_id: str, condition: str) -> str:
    """A cell's column name: the stress condition on ParachuteGlide-v0, else the task's short name."""
    return condition if condition != "nominal" else (env_id.replace("ParachuteGlide", "").replace("-v0", "") or "nominal")


def cell(env_id: str, condition: str, n: int, k_tgo: float, seed: int, ci: bool = False) -> str:
    """Median / CEP90 of the joint filter at ``k_tgo`` in one cell; with ``ci``, the median to four
    places with its 95 % bootstrap interval (10,000 resamples of the landed misses, seeded)."""
    nominal = gym.make(env_id).unwrapped.config
    override = {} if condition == "nominal" else condition_override(condition, nominal)
    ev = evaluate(EKFPredictorCorrector(nominal, k_tgo=k_tgo), n, seed=seed, env_id=env_id, config=override)
    s = ev.to_dict()
    if not ci:
        return f"{s['median_miss']:.3f} / {s['cep90']:.3f}"
    m = ev.miss[ev.landed]
    boot = np.median(m[np.random.default_rng(0).integers(0, m.size, (10_000, m.size))], axis=1)
    lo, hi = np.quantile(boot, [0.025, 0.975])
    return f"{s['median_miss']:.4f} [{lo:.4f}, {hi:.4f}] / {s['cep90']:.3f}"


def trace(n: int, seed: int) -> None:
    """The filter's position and height errors at its last decision against the landing miss."""
    env_id = "ParachuteGlide-v0"
    nominal = gym.make(env_id).unwrapped.config
    override = condition_override("noise_1pct", nominal)
    env = gym.make(env_id, config=override)
    ctl = EKFPredictorCorrector(nominal)
    ctl.bind(env)
    truth = bound_task(env, None, "terminal_gain")[1]  # the oracle's side: the noise-free observation
    pos, height, miss = [], [], []
    for ep in range(n):
        obs, info = env.reset(seed=seed + ep)
        ctl.on_reset(info)
        while True:
            a = ctl(obs[None])[0]
            err = ctl._est[0, 9:12] - truth._obs[0, 9:12]
            obs, _, term, trunc, info = env.step(a)
            if term or trunc:
                break
        pos.append(float(np.hypot(err[0], err[1])))
        height.append(abs(float(err[2])))
        miss.append(float(info["miss_distance"]))
    print(f"{n} episodes from {seed}, noise_1pct, the joint filter at its last decision: position error "
          f"median {np.median(pos):.3f} L (max {max(pos):.3f}), height error median {np.median(height):.3f} L "
          f"(max {max(height):.3f}); landing miss median {np.median(miss):.3f} L (max {max(miss):.3f})")


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--seed", type=int, default=45000)
    ap.add_argument("--trace", action="store_true", help="only the estimate-at-touchdown diagnostic")
    ap.add_argument("--gains", type=float, nargs="+", default=list(GAINS))
    ap.add_argument("--only", nargs="+", metavar="COLUMN", help="only these columns (the table's names)")
    ap.add_argument("--ci", action="store_true", help="medians with their 95 %% bootstrap intervals")
    ap.add_argument("--schedule", action="store_true", help="only the noise-scheduled design against the joint filter")
    args = ap.parse_args(argv)
    if args.schedule:
        schedule(args.seed)
        return 0
    trace(20, args.seed)
    if args.trace:
        return 0
    cells = [c for c in CELLS if args.only is None or _column(*c[:2]) in args.only]
    print("| k_tgo | " + " | ".join(_column(e, c) for e, c, _ in cells) + " |")
    print("|---" * (len(cells) + 1) + "|")
    for k in args.gains:
        row = [cell(e, c, n, k, args.seed, args.ci) for e, c, n in cells]
        print(f"| {k:g}{' (the default)' if k == 5.0 else ''} | " + " | ".join(row) + " |", flush=True)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
