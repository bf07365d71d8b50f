import numpy as np
import pytest

from parachute_env import GlideParams
from parachute_env.dynamics import state_derivative


@pytest.fixture
def params() -> GlideParams:
    return GlideParams()


def _reference_solution(x0, t_end, params, wind=None, **kw):
    """An independent reference: SciPy's DOP853 at tight tolerances on the same right-hand side."""
    from scipy.integrate import solve_ivp

    sol = solve_ivp(lambda t, y: state_derivative(t, y, params, wind), (0.0, t_end), np.asarray(x0, float),
                    method="DOP853", rtol=1e-12, atol=1e-12, dense_output=True, **kw)
    assert sol.success, sol.message
    return sol


@pytest.fixture
def reference_solution():
    return _reference_solution
