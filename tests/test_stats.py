"""IQM and its bootstrap interval against closed forms."""

import numpy as np
import pytest

from agents.stats import iqm, iqm_ci


def test_iqm_is_the_mean_of_the_middle_half():
    assert iqm([10.0, 1.0, 2.0, 3.0, 4.0, 5.0, 6.0, -50.0]) == pytest.approx((2 + 3 + 4 + 5) / 4)
    assert iqm([3.0, 1.0, 2.0, 100.0, 4.0]) == pytest.approx(3.0)  # 5 runs: one cut from each end
    assert iqm([7.0]) == 7.0


def test_bootstrap_interval():
    # Identical runs: no spread, the interval is the point.
    assert iqm_ci([0.2] * 5) == (pytest.approx(0.2), pytest.approx(0.2), pytest.approx(0.2))
    # Many normal runs: the interval covers the true centre and narrows like 1/sqrt(n).
    rng = np.random.default_rng(3)
    wide = iqm_ci(rng.normal(1.0, 1.0, 20), reps=4000)
    narrow = iqm_ci(rng.normal(1.0, 1.0, 320), reps=4000)
    assert wide[1] < 1.0 < wide[2] and narrow[1] < 1.0 < narrow[2]
    assert (wide[2] - wide[1]) / (narrow[2] - narrow[1]) == pytest.approx(4.0, rel=0.35)
    assert iqm_ci([1.0, 2.0, 3.0], seed=5) == iqm_ci([1.0, 2.0, 3.0], seed=5)  # seeded


def test_bad_runs_are_named():
    with pytest.raises(ValueError, match="must be finite"):
        iqm([1.0, np.nan])
    with pytest.raises(ValueError, match="at least one run"):
        iqm([])
    with pytest.raises(ValueError, match="level must be below 1"):
        iqm_ci([1.0, 2.0], level=1.0)
