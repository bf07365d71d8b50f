"""Batch integration of the glide model: fixed-step RK4 histories and full descents to the ground.

Two backends run the same physics (:func:`parachute_env.dynamics.rhs`):

* ``"numba"``: compiled, one trajectory per parallel iteration, for calm air and the built-in winds
  of :mod:`parachute_env.wind`;
* ``"numpy"``: vectorised over the batch, for any wind callable of the wind protocol.

``backend="auto"`` (the default) picks numba when the wind allows it.
"""

from __future__ import annotations

import dataclasses
import enum
import math
import warnings

import numpy as np

from . import _interp, _kernels, _status
from .dynamics import N_STATES, PHI, THETA, X1, Y1, Z1, _check_state, evaluate_wind, rhs
from .params import GlideParams, ParamsBatch, _sequence_rows, check_params
from .results import Result
from .turbulence import GustTable
from .validate import finite_real, whole_number
from .wind import N_FORMULA_PARAMS, WindBatch, kernel_spec

__all__ = ["Status", "Outcomes", "Descent", "LevelCrossings", "IntegrateResult", "AdvanceResult", "integrate", "descend", "advance", "cross_levels",
           "cross_levels_field", "model_field", "check_levels", "default_max_time", "DEFAULT_THETA_LIMIT",
           "DEFAULT_DIVERGENCE_LIMIT", "MAX_STEPS", "MAX_ARRAY_BYTES", "MAX_TRAJECTORIES", "MAX_TIME_FACTOR",
           "check_array_bytes", "check_step_count"]

#: |theta| at which a trajectory is stopped as SINGULAR: the 3-2-1 Euler angles are singular at
#: +/- 90 deg (dphi/dt and dpsi/dt carry 1 / cos(theta)).
DEFAULT_THETA_LIMIT = math.radians(89.0)
#: |u|, |v|, |w|, |p| or |q| beyond this (steady glide: speed 1, no rates) counts as divergence.
DEFAULT_DIVERGENCE_LIMIT = 100.0
#: Most RK4 steps one call may take per trajectory (max_time / dt, t_end / dt, n_steps): more is
#: a mistake in the arguments (dt = 1e-300, max_time = 1e20), not an integration.
MAX_STEPS = 10**9
#: The bounds on what one call may ask for, in one place (this one; refused by name before anything
#: is allocated or integrated, so that a mistake in the arguments is an error, not a MemoryError or
#: a run of days). MAX_STEPS above; MAX_ARRAY_BYTES: the largest array one call allocates for what it
#: returns or reduces into (an integrate record, a footprint's landings or histogram, theta_moments'
#: node values): 4 GiB (bins=10**6, or t_end=1e7 with record_every=1, ask for TiB); MAX_TRAJECTORIES:
#: the most trajectories one adaptive quadrature may run (theta_moments' max_points; 10^7 descents
#: take minutes). Both are read when a call checks, so a machine with the memory and the time may
#: raise them (``parachute_env.simulate.MAX_ARRAY_BYTES = 64 * 2**30``). :func:`check_array_bytes`
#: is the check.
MAX_ARRAY_BYTES = 4 * 2**30
MAX_TRAJECTORIES = 10**7
#: Batches smaller than this run on the calling thread: for a handful of trajectories, waking the
#: thread pool costs more than the integration (measured: 8 ms against 0.6 ms for one descent).
SERIAL_BELOW = 64
#: Of the batches below SERIAL_BELOW, those from this size on run in lane blocks on the calling
#: thread (:func:`parachute_env._kernels.advance_lanes`) where the lanes give the scalar
#: integrator's bits: no steering, no gusts, every wind along +x1 (the drift descents of the envs'
#: starts). One block of 32 lanes costs about three scalar descents (measured: 2.3 ms for 7
#: trajectories against 4.6 ms one by one, 3.0 ms for 32 against 23 ms); from two blocks on, the
#: blocks run in parallel.
LANES_FROM = 4
#: The default max_time is this many straight-glide descent times (:func:`default_max_time`).
MAX_TIME_FACTOR = 5.0


def batch_kernel(n: int, plain: bool = False):
    """The compiled advance kernel for a batch of n trajectories (serial or parallel); ``plain``:
    unsteered, without gusts, every wind along +x1 (LANES_FROM)."""
    if n >= SERIAL_BELOW or (plain and n > _kernels.LANES):
        return _kernels.advance  # (two blocks or more of plain lanes: in parallel, the same bits)
    return _kernels.advance_lanes if plain and n >= LANES_FROM else _kernels.advance_serial


# Every code of parachute_env._status, the one definition the compiled kernels read too.
Status = enum.IntEnum("Status", {name: code for name, code in vars(_status).items() if name.isupper()},
                      module=__name__)
Status.__doc__ = """Why a trajectory stopped: RUNNING (still airborne; never in a returned result), LANDED
(reached the ground, or crossed every level), DIVERGED, SINGULAR (the theta or phi limit) or TIMEOUT
(still airborne at max_time)."""


class Outcomes(Result):
    """``ok``, ``n_failed`` and ``counts()`` of a result that holds a :class:`Status` per
    trajectory in ``status`` (shared by the result classes here and in :mod:`stochastic`), and
    :meth:`~parachute_env.results.Result.to_dict`."""

    __slots__ = ()

    @property
    def ok(self) -> np.ndarray:
        """True where the trajectory ended LANDED (reached the ground, or crossed every level);
        False where it diverged, hit the Euler-angle singularity or ran out of time."""
        return self.status == Status.LANDED

    @property
    def n_failed(self) -> int:
        return int(np.count_nonzero(~self.ok))

    def counts(self) -> dict[str, int]:
        """Number of trajectories per outcome, e.g. ``{"LANDED": 998, "DIVERGED": 2, ...}``."""
        return {s.name: int(np.count_nonzero(self.status == s)) for s in Status if s != Status.RUNNING}


@dataclasses.dataclass(frozen=True)
class Descent(Outcomes):
    """Result of :func:`descend` for N trajectories.

    Attributes
    ----------
    t_land : ndarray, shape (N,)
        Landing time (crossing of z1 = z_ground, interpolated inside the last step). For a failed
        trajectory: the time of its last valid state.
    x_land : ndarray, shape (N, 11)
        State at the crossing (for a failed trajectory: its last valid state).
    status : ndarray of int8, shape (N,)
        A :class:`Status` per trajectory.
    max_abs_theta : ndarray, shape (N,)
        Largest |theta| seen along each trajectory (radians, at step ends).
    """

    t_land: np.ndarray
    x_land: np.ndarray
    status: np.ndarray
    max_abs_theta: np.ndarray

    @property
    def landing_point(self) -> np.ndarray:
        """(x1, y1) at touchdown, shape (N, 2)."""
        return self.x_land[:, [X1, Y1]]


@dataclasses.dataclass(frozen=True)
class AdvanceResult(Result):
    """Result of :func:`advance` for N trajectories.

    Attributes
    ----------
    states : ndarray, shape (N, 11)
        State of each trajectory after the call (at the ground crossing for a LANDED one; the last
        valid state for a DIVERGED or SINGULAR one).
    times : ndarray, shape (N,)
        Time of each trajectory after the call.
    status : ndarray of int8, shape (N,)
        A :class:`Status` per trajectory: RUNNING for one still airborne after ``n_steps``.
    max_abs_theta : ndarray, shape (N,)
        Running maximum of |theta| (the array given as ``max_abs_theta``, updated in place).

    ``x_new, t_new, status, max_abs_theta = advance(...)`` unpacks it in that order (the tuple that
    :func:`advance` returned before it returned this object).
    """

    states: np.ndarray
    times: np.ndarray
    status: np.ndarray
    max_abs_theta: np.ndarray

    def __iter__(self):
        return iter((self.states, self.times, self.status, self.max_abs_theta))


@dataclasses.dataclass(frozen=True)
class IntegrateResult(Result):
    """Result of :func:`integrate`.

    Attributes
    ----------
    times : ndarray, shape (T,)
        Recorded times, steps 0, k, 2k, ... (k = record_every).
    states : ndarray, shape (T,) + x0.shape
        Recorded states: (T, N, 11) for a batch, (T, 11) for one start; NaN after a divergence.
    diverged : ndarray of bool, shape (N,) (or () for one start)
        True where the trajectory diverged (and is NaN in ``states`` from then on).

    ``t, x = integrate(...)`` unpacks it as (times, states) (the tuple that :func:`integrate`
    returned before it returned this object).
    """

    times: np.ndarray
    states: np.ndarray
    diverged: np.ndarray

    def __iter__(self):
        return iter((self.times, self.states))


#: The kernels' "no actuator" (no rows) and "no gusts" (no nodes) arguments.
NO_ACTUATOR = np.zeros((0, 2))
NO_GUSTS = np.zeros((1, 0, 3))


def gust_arrays(gusts, n: int) -> tuple[np.ndarray, np.ndarray, float]:
    """The kernels' gust arguments (G, M, spacing) of ``gusts`` (a GustTable of n rows, or None)."""
    if gusts is None:
        return NO_GUSTS, NO_GUSTS, 1.0
    if not isinstance(gusts, GustTable):
        raise ValueError(f"gusts must be a parachute_env.turbulence.GustTable or None, got {type(gusts).__name__}")
    if gusts.n != n:
        raise ValueError(f"gusts must hold one row per trajectory ({n}), got {gusts.n}")
    return gusts.values, gusts.slopes, gusts.spacing


def default_max_time(z_start, z_end: float, params=None) -> float:
    """The default time limit of a descent from ``z_start`` down to ``z_end``: MAX_TIME_FACTOR (5)
    times the straight-glide time, 5 (z_end - z_start) / cos(alpha0).

    In the steady glide the parachute falls at the vertical speed cos(alpha0) (speed 1 along a path
    alpha0 off the vertical), so (z_end - z_start) / cos(alpha0) is the descent time at the trim
    angle. The transient of a tilted start (the paper's theta0 up to 60 deg) and the built-in winds
    lengthen a descent by far less than five times; a trajectory still airborne then is caught
    (a resonance, a spin) and ends as TIMEOUT instead of running on.

    Parameters
    ----------
    z_start : float or array_like
        Start altitude(s) z1; for several starts the highest (smallest z1) sets the limit.
    z_end : float
        The last altitude to reach: the ground, or the lowest level.
    params : GlideParams, None, a sequence of GlideParams or a ParamsBatch
        For a sequence or a batch (one per trajectory) the largest alpha0, the slowest descent,
        sets the limit.

    >>> round(default_max_time(0.0, 60.0), 3)  # the paper's drop: alpha0 = 25 deg
    331.013
    """
    if isinstance(params, (list, tuple)):
        if not params:
            raise ValueError("params must hold at least one GlideParams, got an empty sequence")
        alpha0 = max(check_params(p).alpha0 for p in params)
    elif isinstance(params, ParamsBatch):
        alpha0 = float(params.alpha0.max())
    else:
        alpha0 = check_params(params).alpha0
    z_top = np.asarray(z_start)
    if z_top.size == 0 or np.iscomplexobj(z_top) or not np.all(np.isfinite(z_top)):
        raise ValueError(f"z_start must be finite real altitudes, got {z_start!r}")
    z_top = float(z_top.min())
    z_end = finite_real("z_end", z_end)
    if not z_end > z_top:
        raise ValueError(f"z_end must lie below the highest start (z1 grows downward): z_end = {z_end:g}, "
                         f"z_start = {z_top:g}")
    return MAX_TIME_FACTOR * (z_end - z_top) / math.cos(alpha0)


def _positive(name: str, value) -> float:
    return finite_real(name, value, positive=True)


def check_step_count(name: str, duration: float, dt: float, note: str = "") -> int:
    """ceil(duration / dt) steps, or a ValueError naming ``name`` and dt when that exceeds MAX_STEPS."""
    steps = duration / dt
    if not steps <= MAX_STEPS:
        raise ValueError(f"{name} / dt = {duration:g} / {dt:g} = {steps:.3g} steps, more than MAX_STEPS = "
                         f"{MAX_STEPS:.0e}: raise dt or lower {name}{note}")
    return int(math.ceil(steps - 1e-9))


def _size(nbytes: int) -> str:
    for unit, scale in (("TiB", 2**40), ("GiB", 2**30), ("MiB", 2**20)):
        if nbytes >= scale:
            return f"{nbytes / scale:.3g} {unit}"
    return f"{nbytes} bytes"


def check_array_bytes(name: str, shape, itemsize: int = 8, hint: str = "") -> int:
    """The bytes of an array of ``shape`` and ``itemsize``; ValueError naming ``name`` (the argument
    that asks for it) when that exceeds :data:`MAX_ARRAY_BYTES`, before anything is allocated.

    >>> check_array_bytes("bins", (10**6, 10**6))
    Traceback (most recent call last):
    ...
    ValueError: bins asks for an array of shape (1000000, 1000000) (7.28 TiB), more than MAX_ARRAY_BYTES = 4 GiB
    """
    shape = tuple(int(n) for n in shape)
    nbytes = int(itemsize) * math.prod(shape)
    if nbytes > MAX_ARRAY_BYTES:
        raise ValueError(f"{name} asks for an array of shape {shape} ({_size(nbytes)}), more than MAX_ARRAY_BYTES = "
                         f"{_size(MAX_ARRAY_BYTES)}{hint}")
    return nbytes


_step_count = check_step_count


def _params_rows(params, n: int) -> np.ndarray:
    """(n, 8) kernel layout of one GlideParams for all, of a sequence of n (one per trajectory),
    or of a ParamsBatch (of length n, or 1 for all)."""
    if isinstance(params, ParamsBatch):
        return params.as_array(n)
    if isinstance(params, (list, tuple)):
        if len(params) != n:
            raise ValueError(f"a sequence of params must hold one GlideParams per trajectory ({n}), got {len(params)}")
        return _sequence_rows(params)
    return np.ascontiguousarray(np.tile(check_params(params).as_array(), (n, 1)))


def _check_limits(theta_limit, phi_limit, divergence_limit) -> tuple[float, float, float]:
    theta_limit = finite_real("theta_limit", theta_limit)
    if not 0.0 < theta_limit <= math.pi / 2:
        raise ValueError(f"theta_limit must lie in (0, pi/2] (the Euler-angle singularity), got {theta_limit}")
    phi_limit = float(phi_limit)
    if math.isnan(phi_limit) or phi_limit <= 0.0:
        raise ValueError(f"phi_limit must be > 0 (math.inf: no roll limit), got {phi_limit}")
    divergence_limit = _positive("divergence_limit", divergence_limit)
    return theta_limit, phi_limit, divergence_limit


def _as_batch(x0) -> tuple[np.ndarray, bool]:
    x0 = _check_state(x0, "x0")
    if np.iscomplexobj(x0):
        raise ValueError("x0 must be real")
    if not np.all(np.isfinite(x0)):
        raise ValueError("x0 must be finite, got non-finite entries")
    single = x0.ndim == 1
    if x0.shape[0] == 0:
        raise ValueError("x0 must hold at least one state, got an empty batch")
    return np.ascontiguousarray(np.atleast_2d(x0), dtype=np.float64), single


class _WindBatch:
    """One wind for a whole batch, or one wind per trajectory (a sequence of N winds, or a
    :class:`parachute_env.wind.WindBatch` of N or of 1)."""

    def __init__(self, wind, n: int):
        if isinstance(wind, WindBatch):
            if len(wind) not in (1, n):
                raise ValueError(f"a WindBatch must hold one wind per trajectory ({n}) or one for all, got {len(wind)}")
            self.per_trajectory = self.compilable = True
            self.batch, self.winds = wind, None
            # Writeable copies: numba compiles another specialisation for a read-only array.
            self.codes = np.repeat(wind.codes, n // len(wind))
            self.params = np.repeat(wind.params, n // len(wind), axis=0)
            return
        self.batch = None
        self.per_trajectory = isinstance(wind, (list, tuple))
        winds = list(wind) if self.per_trajectory else [wind]
        if self.per_trajectory and len(winds) != n:
            raise ValueError(f"a sequence of winds must hold one wind per trajectory ({n}), got {len(winds)}")
        specs = [kernel_spec(w) for w in winds]  # validates: None or callable
        self.winds = winds
        self.compilable = all(sp is not None for sp in specs)
        if self.compilable:
            self.codes = np.array([sp[0] for sp in specs], dtype=np.int64)
            self.params = np.array([sp[1] for sp in specs], dtype=np.float64)
            if not self.per_trajectory:
                self.codes = np.repeat(self.codes, n)
                self.params = np.repeat(self.params, n, axis=0)

    def __call__(self, x1, z1, t, idx):
        """(V_w, dV_w/dx1, dV_w/dz1, dV_w/dt) for the trajectories ``idx`` on the numpy path."""
        if self.batch is not None:
            return self.batch.values(x1, z1, t, idx)
        if not self.per_trajectory:
            return evaluate_wind(self.winds[0], x1, z1, t)
        out = [np.zeros_like(x1) for _ in range(4)]
        groups: dict[int, list[int]] = {}
        for k, i in enumerate(idx):
            groups.setdefault(id(self.winds[i]), []).append(k)
        t = np.broadcast_to(t, np.shape(x1))
        for members in groups.values():
            m = np.array(members)
            vals = evaluate_wind(self.winds[idx[m[0]]], x1[m], z1[m], t[m])
            for o, v in zip(out, vals):
                o[m] = v
        return tuple(out)


def _one_wind(wind, n: int, backend: str, caller: str) -> tuple[_WindBatch, str]:
    """The wind of a whole batch of n (a sequence of winds is refused, naming ``caller``) and the
    backend that runs it."""
    winds = _WindBatch(wind, n)
    if winds.per_trajectory:
        raise ValueError(f"{caller} takes one wind for the whole batch")
    return winds, _select_backend(backend, winds)


def _select_backend(backend: str, winds: _WindBatch) -> str:
    if backend not in ("auto", "numba", "numpy"):
        raise ValueError(f"backend must be 'auto', 'numba' or 'numpy', got {backend!r}")
    if backend == "numba" and not winds.compilable:
        raise ValueError("the numba backend runs calm air and the built-in winds only, got "
                         f"{[w for w in winds.winds if kernel_spec(w) is None][0]!r}")
    return "numba" if backend != "numpy" and winds.compilable else "numpy"


# --- numpy backend: the same physics on (11, N) columns -----------------------------------------

def _f_cols(t, c, P, wind, Mp, Mq):
    """rhs on a column-major batch c of shape (11, n); ``wind(x1, z1, t)`` gives the wind values."""
    Vw = wind(c[X1], c[Z1], t)
    return np.array(rhs(c[0], c[1], c[2], c[6], c[7], c[8], c[9], c[10], *Vw, Mp, Mq, *P))


def _rk4(f, t, c, dt):
    """One classical RK4 step of the column batch c at times t under ``f(t, c)``; returns the next
    state and f(t, c) (the Hermite slope at the step's start)."""
    k1 = f(t, c)
    k2 = f(t + 0.5 * dt, c + 0.5 * dt * k1)
    k3 = f(t + 0.5 * dt, c + 0.5 * dt * k2)
    k4 = f(t + dt, c + dt * k3)
    return c + dt / 6.0 * (k1 + 2.0 * k2 + 2.0 * k3 + k4), k1


def _diverged_cols(c, div_limit):
    """Columns that are not finite (any row) or beyond div_limit in u, v, w, p, q (rows 6-10; rows
    after the model's 11, an augmented state's, are not rates)."""
    return ~np.all(np.isfinite(c), axis=0) | np.any(np.abs(c[6:N_STATES]) > div_limit, axis=0)


def model_field(params: GlideParams | None = None, wind=None):
    """The glide model as a vector field on column batches, for :func:`cross_levels_field`:
    ``f(t, c) -> dc/dt`` for states ``c`` of shape (11, n), real or complex, at times ``t`` (n,),
    in calm steering. The same :func:`parachute_env.dynamics.rhs` as every backend.

    >>> from parachute_env.dynamics import initial_state
    >>> f = model_field()
    >>> f(np.zeros(1), initial_state(np.zeros(1)).T).shape
    (11, 1)
    """
    P = tuple(check_params(params).as_array())
    kernel_spec(wind)  # validates: None or a callable

    def wind_values(x1, z1, t):
        return evaluate_wind(wind, x1, z1, t)

    def field(t, c):
        return _f_cols(t, c, P, wind_values, 0.0, 0.0)

    return field


@np.errstate(over="ignore", invalid="ignore")  # a diverging row overflows; it is flagged, not used
def _advance_numpy(X, T, dt, n_steps, z_ground, P, winds, control, theta_limit, phi_limit, div_limit,
                   max_abs_theta):
    N = X.shape[0]
    C = X.T.copy()  # never a view: for N = 1, X.T is already contiguous and would alias x0
    T = T.copy()
    status = np.full(N, Status.RUNNING, dtype=np.int8)
    for _ in range(n_steps):
        idx = np.flatnonzero(status == Status.RUNNING)
        if idx.size == 0:
            break
        c, t = C[:, idx], T[idx]
        Mp, Mq = control[idx, 0], control[idx, 1]
        Pi = tuple(P[idx].T)

        def wind(x1, z1, tt, idx=idx):
            return winds(x1, z1, tt, idx)

        def f(tt, cc, Pi=Pi, wind=wind, Mp=Mp, Mq=Mq):
            return _f_cols(tt, cc, Pi, wind, Mp, Mq)

        cn, k1 = _rk4(f, t, c, dt)
        bad = _diverged_cols(cn, div_limit)
        status[idx[bad]] = Status.DIVERGED
        good = ~bad
        cross = good & (cn[Z1] >= z_ground)
        if np.any(cross):
            j = np.flatnonzero(cross)
            c0, c1, m0 = c[:, j], cn[:, j], k1[:, j]
            m1 = _f_cols(t[j] + dt, c1, tuple(P[idx[j]].T), lambda x1, z1, tt: winds(x1, z1, tt, idx[j]),
                         Mp[j], Mq[j])
            tau = _interp.crossing_fraction(c0[Z1], m0[Z1], c1[Z1], m1[Z1], dt, z_ground)
            xl = _interp.hermite(c0, m0, c1, m1, tau, dt)
            xl[Z1] = z_ground
            C[:, idx[j]] = xl
            T[idx[j]] = t[j] + tau * dt
            status[idx[j]] = Status.LANDED
        # Stopped at the Euler-angle limits: keep the last state inside them.
        sing = good & ~cross & ((np.abs(cn[THETA]) >= theta_limit) | (np.abs(cn[PHI]) >= phi_limit))
        status[idx[sing]] = Status.SINGULAR
        move = good & ~cross & ~sing
        j = idx[move]
        C[:, j] = cn[:, move]
        T[j] += dt
        moved = idx[good & ~sing]
        max_abs_theta[moved] = np.maximum(max_abs_theta[moved], np.abs(C[THETA, moved]))
    return np.ascontiguousarray(C.T), T, status


# --- public API ----------------------------------------------------------------------------------

def advance(x, t, params: GlideParams | None = None, wind=None, *, dt: float = 0.05, n_steps: int = 1,
            z_ground: float = 60.0, control=None, theta_limit: float = DEFAULT_THETA_LIMIT,
            phi_limit: float = math.inf, divergence_limit: float = DEFAULT_DIVERGENCE_LIMIT,
            max_abs_theta=None, gusts=None, backend: str = "auto"):
    """Advance a batch by up to ``n_steps`` RK4 steps of ``dt``, stopping each trajectory at the
    ground (interpolated crossing) or at a failure. The building block of :func:`descend` and of
    the environments.

    Parameters
    ----------
    x : array_like, shape (N, 11)
    t : array_like, shape (N,) or scalar
        Current time of each trajectory.
    params : GlideParams, None, a sequence of N GlideParams (one per trajectory), or a
        :class:`parachute_env.params.ParamsBatch` (of N, or of 1 for all)
    wind : wind, None, a sequence of N winds (one per trajectory), or a
        :class:`parachute_env.wind.WindBatch` (of N, or of 1 for all)
    theta_limit, phi_limit : float
        A trajectory stops as SINGULAR once |theta| or |phi| reaches its limit.
    control : array_like, shape (N, 2), optional
        Steering angular accelerations (dp/dt, dq/dt increments), held over the whole call.
    max_abs_theta : ndarray, shape (N,), optional
        Running maximum of |theta|, updated in place when given.
    gusts : parachute_env.turbulence.GustTable, optional
        Turbulence: row i holds trajectory i's gusts (N rows), at the times ``t`` (the table's
        time 0 is the trajectory's t = 0). They add to the wind as in :mod:`parachute_env.dynamics`
        ("The wind vector"): u along the wind's direction, v across it, w down. Compiled kernels
        only (calm air or the built-in winds).

    Returns
    -------
    AdvanceResult
        ``states`` (N, 11), ``times`` (N,), ``status`` (int8, N) and ``max_abs_theta`` (N,);
        ``status`` is RUNNING for trajectories still airborne after n_steps; a DIVERGED or SINGULAR
        trajectory keeps its last valid state (inside the limits). Unpacks as the tuple
        ``(x_new, t_new, status, max_abs_theta)``.
    """
    X, _ = _as_batch(x)
    N = X.shape[0]
    P = _params_rows(params, N)
    dt = _positive("dt", dt)
    z_ground = finite_real("z_ground", z_ground)
    theta_limit, phi_limit, divergence_limit = _check_limits(theta_limit, phi_limit, divergence_limit)
    whole_number("n_steps", n_steps, 0)
    n_steps = int(n_steps)
    if n_steps > MAX_STEPS:
        raise ValueError(f"n_steps must be <= MAX_STEPS = {MAX_STEPS:.0e}, got {n_steps}")
    if np.iscomplexobj(t):
        raise ValueError("t must be real")
    T = np.ascontiguousarray(np.broadcast_to(np.asarray(t, dtype=np.float64), (N,)))
    if not np.all(np.isfinite(T)):
        raise ValueError(f"t must be finite, got {t!r}")
    if control is None:
        control = np.zeros((N, 2))
    else:
        control = np.ascontiguousarray(control, dtype=np.float64)
        if control.shape != (N, 2):
            raise ValueError(f"control must have shape ({N}, 2), got {control.shape}")
        if not np.all(np.isfinite(control)):
            raise ValueError("control must be finite, got non-finite entries")
    if max_abs_theta is None:
        mat = np.abs(X[:, THETA])
    else:
        mat = max_abs_theta
        # Updated in place by the kernel, which does not check bounds: insist on the exact layout.
        if not (isinstance(mat, np.ndarray) and mat.dtype == np.float64 and mat.shape == (N,)
                and mat.flags.c_contiguous and mat.flags.writeable):
            raise ValueError(f"max_abs_theta must be a writeable, C-contiguous float64 array of shape ({N},)")
    winds = _WindBatch(wind, N)
    G, M, gh = gust_arrays(gusts, N)
    kind = _select_backend(backend, winds)
    if gusts is not None and kind != "numba":
        raise ValueError("gusts fly on the compiled kernels only: give calm air or a built-in wind "
                         "(not a custom wind callable), and backend 'auto' or 'numba'")
    if kind == "numba":
        X_out, T_out = np.empty_like(X), np.empty(N)
        status = np.empty(N, dtype=np.int8)
        plain = G.shape[1] == 0 and not control.any() and not winds.params[:, N_FORMULA_PARAMS:].any()
        batch_kernel(N, plain)(X, T, dt, n_steps, float(z_ground), P, winds.codes, winds.params, control,
                         float(theta_limit), float(phi_limit), float(divergence_limit), X_out, T_out, status, mat,
                         G, M, gh, control, 0, NO_ACTUATOR, NO_ACTUATOR)
    else:
        X_out, T_out, status = _advance_numpy(X, T, dt, n_steps, float(z_ground), P, winds, control,
                                              float(theta_limit), float(phi_limit), float(divergence_limit), mat)
    return AdvanceResult(states=X_out, times=T_out, status=status, max_abs_theta=mat)


def descend(x0, params: GlideParams | None = None, wind=None, *, z_ground: float = 60.0, dt: float = 0.05,
            max_time: float | None = None, theta_limit: float = DEFAULT_THETA_LIMIT,
            phi_limit: float = math.inf, divergence_limit: float = DEFAULT_DIVERGENCE_LIMIT,
            gusts=None, backend: str = "auto") -> Descent:
    """Integrate every trajectory until its payload reaches z1 = z_ground.

    Memory is O(N): no history is kept.

    Parameters
    ----------
    x0 : array_like, shape (N, 11) or (11,)
        Start states, payload above the ground (z1 < z_ground).
    params : GlideParams, None, a sequence of N GlideParams (one per trajectory, e.g. a
        distribution of C_Nalpha), or a :class:`parachute_env.params.ParamsBatch` of N (or of 1),
        the same as arrays: ``ParamsBatch.from_params(p, CNalpha=draws)`` gives the results of
        ``[p.replace(CNalpha=c) for c in draws]`` bit for bit, without the N objects
    wind : wind callable, None, a sequence of N winds (one per trajectory), or a
        :class:`parachute_env.wind.WindBatch` of N (or of 1): the built-in winds as arrays, e.g.
        ``WindBatch.altitude_periodic(amplitude=a, omega=w, phase=ph)``, on either backend
    z_ground : float
        Ground level (z1 positive down), default 60 as in the paper.
    dt : float
        RK4 step.
    max_time : float, optional
        Time after which a trajectory still airborne is stopped as TIMEOUT (rounded up to a whole
        number of steps; a landing inside that last step counts). Default
        :func:`default_max_time` from the highest start: five times the steady-glide descent
        time, 5 (z_ground - min z1(0)) / cos(alpha0) (the largest alpha0 of a sequence of params).
    theta_limit, phi_limit, divergence_limit : float
        Failure thresholds, see :data:`DEFAULT_THETA_LIMIT` and :data:`DEFAULT_DIVERGENCE_LIMIT`
        (no roll limit by default).
    gusts : parachute_env.turbulence.GustTable, optional
        Turbulence, one row per trajectory (:func:`advance`), e.g.
        ``Dryden(...).gust_table(max_time, numpy.random.SeedSequence(seed).spawn(N))``; a
        trajectory that outlives its table flies the last node's gust.

    Returns
    -------
    Descent
        ``t_land``, ``x_land``, ``ok``, ``status``, ``max_abs_theta``; for a single start (11,) the
        arrays still have a leading axis of length 1.
    """
    X, _ = _as_batch(x0)
    P = _params_rows(params, X.shape[0])
    z_ground = finite_real("z_ground", z_ground)
    theta_limit, phi_limit, divergence_limit = _check_limits(theta_limit, phi_limit, divergence_limit)
    if np.any(X[:, Z1] >= z_ground):
        raise ValueError(f"every start must be above the ground (z1 < z_ground = {z_ground}); "
                         f"{int(np.count_nonzero(X[:, Z1] >= z_ground))} are not")
    dt = _positive("dt", dt)
    note = ""
    if max_time is None:
        max_time = default_max_time(X[:, Z1], z_ground, params)
        note = f" (its default 5 (z_ground - z1(0)) / cos(alpha0) follows z_ground = {z_ground:g})"
    max_time = _positive("max_time", max_time)
    n_steps = _step_count("max_time", max_time, dt, note)
    step = advance(X, 0.0, params, wind, dt=dt, n_steps=n_steps, z_ground=z_ground, theta_limit=theta_limit,
                   phi_limit=phi_limit, divergence_limit=divergence_limit, gusts=gusts, backend=backend)
    status = step.status
    status[status == Status.RUNNING] = Status.TIMEOUT
    return Descent(t_land=step.times, x_land=step.states, status=status, max_abs_theta=step.max_abs_theta)


def integrate(x0, t_end: float, params: GlideParams | None = None, wind=None, *, dt: float = 0.05,
              record_every: int = 1, t0: float = 0.0, divergence_limit: float = DEFAULT_DIVERGENCE_LIMIT,
              backend: str = "auto") -> IntegrateResult:
    """Fixed-step RK4 over a batch from ``t0`` to ``t0 + t_end``, recording every k-th step.

    The step used is ``t_end / ceil(t_end / dt)`` (at most ``dt``), so the run ends exactly at
    ``t0 + t_end``. A trajectory that diverges (non-finite, or |u, v, w, p, q| > divergence_limit)
    is recorded as NaN from then on and a RuntimeWarning says how many did.

    Returns
    -------
    IntegrateResult
        ``times`` (T,): the recorded times, steps 0, k, 2k, ... (k = record_every); ``states``
        (T,) + x0.shape: (T, N, 11) for a batch, (T, 11) for one start; ``diverged``. Unpacks as
        the tuple ``(times, states)``.
    """
    params = check_params(params)
    X, single = _as_batch(x0)
    t_end = _positive("t_end", t_end)
    dt = _positive("dt", dt)
    divergence_limit = _positive("divergence_limit", divergence_limit)
    whole_number("record_every", record_every, 1)
    record_every = int(record_every)
    n_steps = max(1, _step_count("t_end", t_end, dt))
    h = t_end / n_steps
    n_rec = n_steps // record_every + 1
    N = X.shape[0]
    check_array_bytes("record_every", (n_rec, N, N_STATES),
                      hint=f" (the record of t_end / dt = {n_steps} steps, one kept every record_every = "
                           f"{record_every}): raise record_every or dt, or lower t_end")
    t = float(t0) + h * record_every * np.arange(n_rec)
    winds, kind = _one_wind(wind, N, backend, "integrate")
    if kind == "numba":
        out = np.empty((n_rec, N, N_STATES))
        diverged = np.zeros(N, dtype=np.bool_)
        _kernels.integrate(X, float(t0), h, n_steps, record_every, params.as_array(), int(winds.codes[0]),
                           winds.params[0], float(divergence_limit), out, diverged)
    else:
        f = model_field(params, wind)
        out = np.empty((n_rec, N_STATES, N))
        c = X.T.copy()
        out[0] = c
        diverged = np.zeros(N, dtype=bool)
        for s in range(1, n_steps + 1):
            with np.errstate(over="ignore", invalid="ignore"):
                cn, _ = _rk4(f, float(t0) + (s - 1) * h, c, h)
            diverged |= _diverged_cols(cn, divergence_limit)
            cn[:, diverged] = np.nan
            c = cn
            if s % record_every == 0:
                out[s // record_every] = c
        out = np.ascontiguousarray(out.transpose(0, 2, 1))
    n_div = int(np.count_nonzero(diverged))
    if n_div:
        warnings.warn(f"{n_div} of {N} trajectories diverged; they are NaN in the record from then on",
                      RuntimeWarning, stacklevel=2)
    return IntegrateResult(times=t, states=out[:, 0] if single else out,
                           diverged=diverged[0] if single else diverged)


@dataclasses.dataclass(frozen=True)
class LevelCrossings(Outcomes):
    """Result of :func:`cross_levels` (and :func:`cross_levels_field`) for N trajectories and K
    altitude levels.

    Attributes
    ----------
    levels : ndarray (K,)
        The levels z1 (ascending: the parachute falls through them in this order).
    fields : tuple of int
        The state indices recorded (see :data:`parachute_env.dynamics.STATE_NAMES`; beyond 10, rows
        of an augmented state of :func:`cross_levels_field`).
    x : ndarray (N, K, len(fields))
        The recorded fields at the first crossing of each level, interpolated inside the step
        (cubic Hermite, like the ground crossing of :func:`descend`). NaN where ``reached`` is False.
    t : ndarray (N, K)
        Crossing times (NaN where not reached).
    reached : ndarray of bool (N, K)
    status : ndarray of int8 (N,)
        LANDED once the last level is crossed; DIVERGED, SINGULAR or TIMEOUT otherwise.
    max_abs_theta : ndarray (N,)
    """

    levels: np.ndarray
    fields: tuple
    x: np.ndarray
    t: np.ndarray
    reached: np.ndarray
    status: np.ndarray
    max_abs_theta: np.ndarray



def check_levels(levels, z_start: float) -> np.ndarray:
    """``levels`` as a float array of altitudes z1 to cross, checked: non-empty, 1-D, finite,
    strictly increasing (z1 grows downward, so this is the order of the crossings) and all below
    ``z_start`` (the highest start); ValueError naming ``levels`` otherwise.

    >>> check_levels([10, 20], 0.9)
    array([10., 20.])
    """
    levels = np.atleast_1d(np.asarray(levels, dtype=float))
    if levels.ndim != 1 or levels.size == 0:
        raise ValueError(f"levels must be a non-empty 1-D array, got shape {levels.shape}")
    if not np.all(np.isfinite(levels)):
        raise ValueError("levels must be finite")
    if np.any(np.diff(levels) <= 0):
        raise ValueError("levels must be strictly increasing (z1 grows downward)")
    if levels[0] <= z_start:
        raise ValueError(f"every level must lie below the highest start (z1 > {z_start}), got {levels[0]}")
    return levels


def _check_fields(fields, n_rows: int) -> tuple:
    if fields is None:
        return tuple(range(N_STATES))
    fields = tuple(whole_number(f"fields[{k}]", f, 0) for k, f in enumerate(fields))
    if not fields or any(not 0 <= f < n_rows for f in fields):
        raise ValueError(f"fields must be state indices in [0, {n_rows}), got {fields}")
    return fields


@np.errstate(over="ignore", invalid="ignore")
def _cross_levels_numpy(X, levels, f, dt, n_steps, theta_limit, phi_limit, div_limit, fields):
    """numpy backend of the level crossings, for the flow of ``f(t, c)`` on column batches. X may
    be complex (complex-step derivatives): the crossing fraction is then refined by complex Newton
    steps, so its imaginary part carries d tau. Rows of X beyond the model's 11 ride along."""
    N, K = X.shape[0], levels.size
    dtype = X.dtype
    C = X.T.copy()
    T = np.zeros(N, dtype=dtype)
    out = np.full((N, K, len(fields)), np.nan, dtype=dtype)
    t_out = np.full((N, K), np.nan, dtype=dtype)
    reached = np.zeros((N, K), dtype=bool)
    nxt = np.zeros(N, dtype=np.int64)
    status = np.full(N, Status.RUNNING, dtype=np.int8)
    mat = np.abs(X[:, THETA].real)
    fields = np.asarray(fields)

    for _ in range(n_steps):
        idx = np.flatnonzero(status == Status.RUNNING)
        if idx.size == 0:
            break
        c, t = C[:, idx], T[idx]
        cn, k1 = _rk4(f, t, c, dt)
        bad = _diverged_cols(cn, div_limit)
        status[idx[bad]] = Status.DIVERGED
        good = ~bad
        cross = good & (cn[Z1].real >= levels[np.minimum(nxt[idx], K - 1)])
        if np.any(cross):
            j = np.flatnonzero(cross)
            c0, c1, m0 = c[:, j], cn[:, j], k1[:, j]
            m1 = f(t[j] + dt, c1)
            for jj, ii in enumerate(idx[j]):
                while nxt[ii] < K and c1[Z1, jj].real >= levels[nxt[ii]]:
                    k = nxt[ii]
                    lev = levels[k]
                    tau = _interp.crossing_fraction(c0[Z1, jj].real, m0[Z1, jj].real, c1[Z1, jj].real,
                                                    m1[Z1, jj].real, dt, lev)
                    if np.iscomplexobj(c1):
                        for _ in range(2):  # Newton in complex arithmetic: the imaginary part is d tau
                            val = _interp.hermite(c0[Z1, jj], m0[Z1, jj], c1[Z1, jj], m1[Z1, jj], tau, dt) - lev
                            der = _interp.hermite_slope(c0[Z1, jj].real, m0[Z1, jj].real, c1[Z1, jj].real,
                                                        m1[Z1, jj].real, tau.real, dt)
                            tau = tau - val / der
                    state = _interp.hermite(c0[:, jj], m0[:, jj], c1[:, jj], m1[:, jj], tau, dt)
                    state[Z1] = lev
                    out[ii, k] = state[fields]
                    t_out[ii, k] = t[j[jj]] + tau * dt
                    reached[ii, k] = True
                    nxt[ii] += 1
                if nxt[ii] == K:
                    status[ii] = Status.LANDED
        live = good & (status[idx] == Status.RUNNING)
        sing = live & ((np.abs(cn[THETA].real) >= theta_limit) | (np.abs(cn[PHI].real) >= phi_limit))
        status[idx[sing]] = Status.SINGULAR
        move = live & ~sing
        jm = idx[move]
        C[:, jm] = cn[:, move]
        T[jm] += dt
        mat[jm] = np.maximum(mat[jm], np.abs(C[THETA, jm].real))
    status[status == Status.RUNNING] = Status.TIMEOUT
    return out, t_out, reached, status, mat


def cross_levels(x0, levels, params: GlideParams | None = None, wind=None, *, dt: float = 0.05,
                 max_time: float | None = None, fields=None, theta_limit: float = DEFAULT_THETA_LIMIT,
                 phi_limit: float = math.inf, divergence_limit: float = DEFAULT_DIVERGENCE_LIMIT,
                 backend: str = "auto") -> LevelCrossings:
    """Integrate each trajectory down through the altitude ``levels`` and record the state at the
    first crossing of each: the paper's densities are taken "at altitude z1", where trajectories of
    different theta0 arrive at different times.

    Parameters
    ----------
    x0 : array_like (N, 11) or (11,)
    levels : array_like (K,)
        Strictly increasing z1 values below every start (:func:`check_levels`).
    fields : sequence of int, optional
        State indices to record (default: all 11). Recording only theta keeps a 10^6-trajectory
        Monte Carlo at 8 bytes per trajectory and level.
    max_time : float, optional
        Default :func:`default_max_time` from the highest start to the last level: five times the
        steady-glide time.

    Returns
    -------
    LevelCrossings
    """
    params = check_params(params)
    X, _ = _as_batch(x0)
    levels = check_levels(levels, float(X[:, Z1].max()))
    theta_limit, phi_limit, divergence_limit = _check_limits(theta_limit, phi_limit, divergence_limit)
    fields = _check_fields(fields, N_STATES)
    dt = _positive("dt", dt)
    if max_time is None:
        max_time = default_max_time(X[:, Z1], levels[-1], params)
    n_steps = _step_count("max_time", _positive("max_time", max_time), dt)
    N = X.shape[0]
    winds, kind = _one_wind(wind, N, backend, "cross_levels")
    if kind == "numba":
        out = np.full((N, levels.size, len(fields)), np.nan)
        t_out = np.full((N, levels.size), np.nan)
        reached = np.zeros((N, levels.size), dtype=np.bool_)
        status = np.empty(N, dtype=np.int8)
        mat = np.empty(N)
        _kernels.cross_levels(X, dt, n_steps, levels, _params_rows(params, N), winds.codes, winds.params,
                              float(theta_limit), float(phi_limit), float(divergence_limit),
                              np.array(fields, dtype=np.int64), out, t_out, reached, status, mat)
        status[status == Status.RUNNING] = Status.TIMEOUT
    else:
        out, t_out, reached, status, mat = _cross_levels_numpy(
            X, levels, model_field(params, wind), dt, n_steps, float(theta_limit), float(phi_limit),
            float(divergence_limit), fields)
    return LevelCrossings(levels=levels, fields=fields, x=out, t=t_out, reached=reached, status=status,
                          max_abs_theta=mat)


def cross_levels_field(field, x0, levels, *, dt: float = 0.05, max_time: float, fields=None,
                       theta_limit: float = DEFAULT_THETA_LIMIT, phi_limit: float = math.inf,
                       divergence_limit: float = DEFAULT_DIVERGENCE_LIMIT) -> LevelCrossings:
    """:func:`cross_levels` for the flow of any vector field: the integrator of its numpy backend
    (the same RK4 steps, failure tests and Hermite crossings), open to the states it refuses.

    * Complex states (a complex-step perturbation x0 + i h dx0): RK4 is linear in its stages and
      the crossing fraction is refined by complex Newton steps, so the imaginary part of each
      recorded field is h times its derivative along the level (z1 = const, not t = const).
    * Augmented states: rows after the model's 11 (say a Jacobian integrated with the trajectory)
      take the same steps and are interpolated at the crossings like the others; they count in the
      finiteness test, not in the divergence limit (which bounds u, v, w, p, q).

    Parameters
    ----------
    field : callable
        ``field(t, c) -> dc/dt`` for a column batch ``c`` of shape (S, n), S >= 11 (rows 0-10 the
        model states, :data:`parachute_env.dynamics.STATE_NAMES` order), at times ``t`` (n,), with
        the dtype of ``x0``; :func:`model_field` gives the glide model's.
    x0 : array_like (N, S) or (S,), real or complex, finite
    levels : array_like (K,)
        As for :func:`cross_levels`, below the highest start (real part of z1).
    max_time : float
        Required: a field carries no parameters to take :func:`default_max_time` from.
    fields : sequence of int, optional
        Rows to record, any of the S (default: the 11 model states).
    dt, theta_limit, phi_limit, divergence_limit
        As for :func:`cross_levels` (the attitude limits apply to the real parts).

    Returns
    -------
    LevelCrossings
        ``x`` and ``t`` of the dtype of ``x0``.
    """
    if not callable(field):
        raise ValueError(f"field must be a callable field(t, c), got {field!r}")
    X = np.asarray(x0)
    if X.dtype.kind not in "fiuc":
        raise ValueError(f"x0 must be a numeric array, got dtype {X.dtype}")
    if X.ndim not in (1, 2) or X.shape[-1] < N_STATES:
        raise ValueError(f"x0 must have shape (S,) or (N, S) with S >= {N_STATES} states, got {X.shape}")
    X = np.atleast_2d(X).astype(complex if np.iscomplexobj(X) else float)
    if X.shape[0] == 0:
        raise ValueError("x0 must hold at least one state, got an empty batch")
    if not np.all(np.isfinite(X)):
        raise ValueError("x0 must be finite, got non-finite entries")
    levels = check_levels(levels, float(X[:, Z1].real.max()))
    theta_limit, phi_limit, divergence_limit = _check_limits(theta_limit, phi_limit, divergence_limit)
    fields = _check_fields(fields, X.shape[1])
    dt = _positive("dt", dt)
    n_steps = _step_count("max_time", _positive("max_time", max_time), dt)
    out, t_out, reached, status, mat = _cross_levels_numpy(X, levels, field, dt, n_steps, float(theta_limit),
                                                           float(phi_limit), float(divergence_limit), fields)
    return LevelCrossings(levels=levels, fields=fields, x=out, t=t_out, reached=reached, status=status,
                          max_abs_theta=mat)
