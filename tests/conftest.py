import numpy as np
import pytest

from parachute_env import GlideParams
from parachute_env.dynamics import state_derivative


@pytest.fixture(autouse=True, scope="session")
def _sb3_logs_in_pytest_tmp(tmp_path_factory):
    """Stable-Baselines3 makes a log folder for every model, in the system temp dir unless
    SB3_LOGDIR says otherwise: keep the test runs' folders in pytest's own temp tree."""
    import os

    old = os.environ.get("SB3_LOGDIR")
    os.environ["SB3_LOGDIR"] = str(tmp_path_factory.mktemp("sb3_logs"))
    yield
    if old is None:
        os.environ.pop("SB3_LOGDIR", None)
    else:
        os.environ["SB3_LOGDIR"] = old


@pytest.fixture(autouse=True, scope="session")
def _one_torch_thread():
    """Small networks on a 2-core machine: torch's second thread only spins, and under pytest-xdist
    (``-n 2``) each worker process has a core to itself, so its intra-op threads would only contend
    with the other worker's."""
    try:
        import torch
    except ImportError:
        yield
        return
    before = torch.get_num_threads()
    torch.set_num_threads(1)
    yield
    torch.set_num_threads(before)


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


@pytest.fixture
def zero_action_misses():
    """``fly(venv, seed)``: the miss of each sub-env's first episode of the vector env ``venv``
    (a residual wrapper: a zero action flies what it corrects) flown with zero actions from
    ``reset(seed=seed)``."""
    def fly(venv, seed, steps: int = 400):
        n = venv.num_envs
        venv.reset(seed=seed)
        miss = np.full(n, np.nan)
        for _ in range(steps):
            _, _, term, trunc, info = venv.step(np.zeros((n, 2), np.float32))
            ended = (term | trunc) & np.isnan(miss)
            miss[ended] = info["miss_distance"][ended]
            if not np.isnan(miss).any():
                break
        return miss

    return fly
