import math

import numpy as np
import pytest

from parachute_env import GlideParams


def test_defaults_are_the_papers_stable_case():
    p = GlideParams()
    assert (p.R1, p.R2, p.k, p.i, p.CT0, p.CTalpha, p.CNalpha) == (0.1, 0.1, 1.0, 1.0, 0.7, -0.1, 0.552)
    assert p.alpha0 == pytest.approx(math.radians(25.0), abs=0.0)
    assert GlideParams.unstable().CNalpha == 0.152
    assert GlideParams.stable() == p
    assert p.e == pytest.approx(0.1 / 1.1) and p.d == pytest.approx(1 / 1.1)


@pytest.mark.parametrize("field,value,message", [
    ("CNalpha", float("nan"), "CNalpha must be finite, got nan"),
    ("CT0", float("inf"), "CT0 must be finite, got inf"),
    ("k", 0.0, "k must be > 0, got 0.0"),
    ("i", -1.0, "i must be > 0, got -1.0"),
    ("R1", -0.1, "R1 must be >= 0, got -0.1"),
    ("R2", -1e-9, "R2 must be >= 0"),
    ("alpha0", 0.0, "alpha0 must lie in (0, pi/2)"),
    ("alpha0", math.pi / 2, "alpha0 must lie in (0, pi/2)"),
    ("CTalpha", "0.1", "CTalpha must be a real number"),
    ("R1", True, "R1 must be a real number"),
])
def test_bad_values_name_the_field(field, value, message):
    with pytest.raises(ValueError, match=message.replace("(", r"\(").replace(")", r"\)")):
        GlideParams(**{field: value})


def test_frozen_and_replace_revalidates():
    p = GlideParams()
    with pytest.raises(Exception):
        p.k = 2.0
    assert p.replace(CNalpha=0.3).CNalpha == 0.3
    with pytest.raises(ValueError, match="CNalpha"):
        p.replace(CNalpha=np.nan)
    assert GlideParams(k=np.float32(2)).k == 2.0 and type(GlideParams(k=np.int64(2)).k) is float


@pytest.mark.parametrize("value", [True, 2.5, None, "3", float("nan"), float("inf"), 0])
def test_whole_number_names_the_argument(value):
    from parachute_env.validate import whole_number

    with pytest.raises(ValueError, match=r"^n_bins must be an integer >= 1, got "):
        whole_number("n_bins", value, 1)


def test_whole_number_accepts_integral_values():
    import numpy as np

    from parachute_env.validate import whole_number

    assert [whole_number("k", v, 0) for v in (0, 3, 3.0, np.int64(7), np.float32(2.0))] == [0, 3, 3, 7, 2]
    # One rule at every call site: the env and the evaluation name their own argument.
    from agents.evaluation import evaluate, zero_policy

    with pytest.raises(ValueError, match="episodes must be an integer >= 1, got None"):
        evaluate(zero_policy, n_episodes=None)
