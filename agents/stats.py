"""Aggregates over training runs, as RL results are now reported (Agarwal et al., *Deep RL at the
Edge of the Statistical Precipice*, NeurIPS 2021, the method of the rliable library).

One number per training run (here: the held-out median miss of the policy it trained), then

* the interquartile mean (IQM): the mean of the middle 50 % of the runs (``scipy.stats.trim_mean``
  with 25 % cut from each end, as rliable computes it), robust to one lucky or unlucky seed;
* a 95 % percentile-bootstrap confidence interval of it: resample the runs with replacement,
  recompute the IQM, take the 2.5 and 97.5 % quantiles.

rliable itself is not a dependency: the two functions below are what it computes for one task, on
scipy alone, and ``tests/test_stats.py`` checks them against closed forms.

>>> iqm([1.0, 2.0, 3.0, 4.0])
2.5
"""

from __future__ import annotations

import numpy as np
from scipy import stats as _st

from parachute_env.validate import finite_real, generator, whole_number

__all__ = ["iqm", "iqm_ci"]


def _runs(values) -> np.ndarray:
    x = np.asarray(values, dtype=float).ravel()
    if x.size == 0:
        raise ValueError("need at least one run")
    if not np.isfinite(x).all():
        raise ValueError(f"run scores must be finite, got {x.tolist()}")
    return x


def iqm(values) -> float:
    """Interquartile mean of the runs' scores."""
    return float(_st.trim_mean(_runs(values), 0.25))


def iqm_ci(values, *, level: float = 0.95, reps: int = 10_000, seed=0) -> tuple[float, float, float]:
    """(IQM, low, high): the IQM and its percentile-bootstrap confidence interval over the runs,
    resampled ``reps`` times from ``seed`` (an int, a SeedSequence or a Generator)."""
    x = _runs(values)
    level = finite_real("level", level, positive=True)
    if level >= 1.0:
        raise ValueError(f"level must be below 1, got {level}")
    reps = whole_number("reps", reps, 1)
    rng = generator("seed", seed)
    boot = _st.trim_mean(x[rng.integers(0, x.size, size=(reps, x.size))], 0.25, axis=1)
    lo, hi = np.quantile(boot, [(1.0 - level) / 2.0, (1.0 + level) / 2.0])
    return iqm(x), float(lo), float(hi)
