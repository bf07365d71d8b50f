"""The falling sphere's model (paper Sec. III, Eqs. 9-17, 20): the laws of Figs. 2 and 3, the
argument checks, the numerically stable closed forms, the augmented system by fixed-step RK4 and
the drag change at xi = z_q (Fig. 3). The units and the closed forms: :mod:`stochastic.sphere`."""

from __future__ import annotations

import dataclasses
import math

import numpy as np

from parachute_env.results import Result
from parachute_env.validate import finite_real, renamed, whole_number

from ..beta import BetaLaw

__all__ = ["FIG2A_LAW", "FIG2B_LAW", "FIG3_LAW", "Z_Q", "ClosedForm", "closed_form", "AugmentedSolution",
           "integrate_augmented", "switch_time", "DragChange", "drag_change", "drag_change_rk4"]


#: Fig. 2a: P0 = 2 on 0 <= xi'_0 <= 0.5 (uniform, the paper's a = b = 0).
FIG2A_LAW = BetaLaw(0.0, 0.0, 0.0, 0.5)
#: Fig. 2b: the normalised a = b = 2 beta law 30 s^2 (1 - s)^2 on [0, 1] (see the module docstring).
FIG2B_LAW = BetaLaw(2.0, 2.0, 0.0, 1.0)
#: Fig. 3: P0 = 1 on 0 <= xi'_0 <= 1.
FIG3_LAW = BetaLaw(0.0, 0.0, 0.0, 1.0)
#: Fig. 3: altitude (nondimensional depth V^2/g) at which the drag changes.
Z_Q = 0.62


# --------------------------------------------------------------------------------------------
# input checks: every public function raises ValueError naming the offending argument (numbers:
# parachute_env.validate's finite_real and whole_number, seeds: its generator; below, the checks of
# arrays, times and laws that only this model has)
# --------------------------------------------------------------------------------------------
def _array(name: str, value, *, min_value: float | None = None, max_value: float | None = None,
           max_open: bool = False, ndim_max: int | None = None) -> np.ndarray:
    try:
        arr = np.asarray(value, dtype=float)
    except (TypeError, ValueError):
        raise ValueError(f"{name} must be an array of real numbers, got {value!r}") from None
    if ndim_max is not None and arr.ndim > ndim_max:
        raise ValueError(f"{name} must have at most {ndim_max} dimension(s), got shape {arr.shape}")
    if arr.size == 0:
        raise ValueError(f"{name} must not be empty")
    if not np.all(np.isfinite(arr)):
        raise ValueError(f"{name} must be finite, got {value!r}")
    if min_value is not None and np.any(arr < min_value):
        raise ValueError(f"{name} must be >= {min_value}, got min {arr.min()}")
    if max_value is not None:
        bad = arr >= max_value if max_open else arr > max_value
        if np.any(bad):
            rel = "<" if max_open else "<="
            raise ValueError(f"{name} must be {rel} {max_value}, got max {arr.max()}")
    return arr


def _times(name: str, value) -> np.ndarray:
    t = np.atleast_1d(_array(name, value, min_value=0.0, ndim_max=1))
    if np.any(np.diff(t) < 0.0):
        raise ValueError(f"{name} must be non-decreasing")
    return t


def _law(name: str, law) -> BetaLaw:
    if not isinstance(law, BetaLaw):
        raise ValueError(f"{name} must be a stochastic.beta.BetaLaw, got {type(law).__name__}")
    if law.lo < 0.0:
        # xi'' = 1 - a^2 xi'^2 models drag on a DOWNWARD motion only (drag ~ -xi'|xi'|).
        raise ValueError(f"{name} must lie in xi'_0 >= 0 (downward motion), got lo = {law.lo}")
    return law


# --------------------------------------------------------------------------------------------
# closed forms (constant a)
# --------------------------------------------------------------------------------------------
def _log_g(s: np.ndarray, u0: np.ndarray) -> np.ndarray:
    """log(cosh s + u0 sinh s) for s >= 0, u0 >= 0, without overflow at large s.

    cosh s + u0 sinh s = e^s [(1 + u0)/2 + (1 - u0)/2 e^{-2s}], and the bracket is > 0 for u0 >= 0.
    """
    return s + np.log(0.5 * (1.0 + u0) + 0.5 * (1.0 - u0) * np.exp(-2.0 * s))


def _sech2(s: np.ndarray) -> np.ndarray:
    """sech^2 s = 1 - tanh^2 s, written so that it does not cancel to 0 for large s."""
    e = np.exp(-2.0 * np.abs(s))
    return 4.0 * e / (1.0 + e) ** 2


def _flow(v0: np.ndarray, t: np.ndarray, a: float) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """(xi, xi', J, d xi'/d xi'_0) at t from (0, v0) with constant a; no input checks."""
    s = a * t
    u0 = a * v0
    T = np.tanh(s)
    log_g = _log_g(s, u0)
    speed = (T + u0) / (a * (1.0 + u0 * T))
    with np.errstate(over="ignore"):
        J = np.exp(2.0 * log_g)
    # d xi'/d xi'_0 = (1/a) d/du0 [(T + u0)/(1 + u0 T)] * a = (1 - T^2)/(1 + u0 T)^2
    dspeed = _sech2(s) / (1.0 + u0 * T) ** 2
    return log_g / a**2, speed, J, dspeed


@dataclasses.dataclass(frozen=True)
class ClosedForm(Result):
    """The falling sphere in closed form (broadcast shape of ``v0`` and ``t``).

    Attributes
    ----------
    xi : ndarray
        Depth fallen since t = 0, in V^2/g.
    xi_dot : ndarray
        Speed xi', in V.
    J : ndarray
        Liouville Jacobian |d X_0 / d X| (Eq. 16), dimensionless.
    dxidot_dv0 : ndarray
        d xi'(t) / d xi'_0, the one-dimensional sensitivity; J * dxidot_dv0 == 1 for this system.
    """

    xi: np.ndarray
    xi_dot: np.ndarray
    J: np.ndarray
    dxidot_dv0: np.ndarray


@renamed(t="times")
def closed_form(v0, times, a: float = 1.0) -> ClosedForm:
    """The paper's closed form of Sec. III: xi' = tanh(t + atanh xi'_0), J = cosh^2(t + atanh xi'_0) /
    cosh^2(atanh xi'_0) (a = 1), generalised to xi'' = 1 - (a xi')^2.

    Parameters
    ----------
    v0 : array_like
        Initial speed xi'_0 in units of V, 0 <= v0 < 1/a (below the limit speed, where atanh(a v0) is
        finite). Broadcasts against ``times``.
    times : array_like
        Times >= 0 in units of V/g.
    a : float
        Drag factor, > 0 (limit speed 1/a).

    Returns
    -------
    ClosedForm
        ``xi``, ``xi_dot``, ``J``, ``dxidot_dv0``, each of the broadcast shape of v0 and t.

    Examples
    --------
    >>> cf = closed_form(0.5, 1.0)
    >>> bool(np.isclose(cf.xi_dot, np.tanh(1.0 + np.arctanh(0.5))))
    True
    >>> bool(np.isclose(cf.J, np.cosh(1.0 + np.arctanh(0.5))**2 / np.cosh(np.arctanh(0.5))**2))
    True
    >>> closed_form(1.0, 1.0)
    Traceback (most recent call last):
    ...
    ValueError: v0 must be < 1.0, got max 1.0
    """
    a = finite_real("a", a, positive=True)
    v0 = _array("v0", v0, min_value=0.0, max_value=1.0 / a, max_open=True)
    t = _array("times", times, min_value=0.0)
    try:
        v0b, tb = np.broadcast_arrays(v0, t)
    except ValueError:
        raise ValueError(f"v0 (shape {v0.shape}) and times (shape {t.shape}) must broadcast") from None
    return ClosedForm(*_flow(v0b, tb, a))


# --------------------------------------------------------------------------------------------
# the augmented system (Eq. 20) by fixed-step RK4
# --------------------------------------------------------------------------------------------
def _time_grid(t_eval: np.ndarray, dt: float) -> tuple[np.ndarray, np.ndarray]:
    """Step times from 0 through every t_eval, each interval cut into equal steps <= dt.

    Landing exactly on each t_eval (rather than interpolating) keeps the output at the full RK4
    accuracy, which the 4th-order convergence test relies on.
    Returns the grid (M,) and, for each t_eval, its index in the grid.
    """
    grid = [0.0]
    idx = np.empty(t_eval.size, dtype=int)
    for k, te in enumerate(t_eval):
        span = te - grid[-1]
        if span > 0.0:
            n = max(1, math.ceil(span / dt - 1e-9))
            grid.extend(np.linspace(grid[-1], te, n + 1)[1:].tolist())
        idx[k] = len(grid) - 1
    return np.asarray(grid), idx


def _rk4(f, y: np.ndarray, h) -> np.ndarray:
    k1 = f(y)
    k2 = f(y + 0.5 * h * k1)
    k3 = f(y + 0.5 * h * k2)
    k4 = f(y + h * k3)
    return y + h / 6.0 * (k1 + 2.0 * k2 + 2.0 * k3 + k4)


@dataclasses.dataclass(frozen=True)
class AugmentedSolution(Result):
    """RK4 solution of the augmented system w = (xi, xi', J, delta) (Eq. 20 plus the tangent equation).

    Attributes
    ----------
    t : ndarray, shape (T,)
        Output times, V/g.
    v0 : ndarray, shape (N,)
        Initial speeds, V.
    xi, xi_dot, J, dxidot_dv0 : ndarray, shape (T, N)
        Depth (V^2/g), speed (V), Liouville Jacobian (Eq. 16) and d xi'/d xi'_0 (tangent equation).
    """

    t: np.ndarray
    v0: np.ndarray
    xi: np.ndarray
    xi_dot: np.ndarray
    J: np.ndarray
    dxidot_dv0: np.ndarray


@renamed(t_eval="times")
def integrate_augmented(v0, times, a: float = 1.0, *, dt: float = 1e-3) -> AugmentedSolution:
    """Integrate the paper's augmented system (Eqs. 13, 16, 20) by classical RK4 for a batch of v0.

    w = (xi, xi', J, delta) with G = (xi', 1 - a^2 xi'^2, -J div F, (dF_2/d xi') delta),
    div F = -2 a^2 xi' (exact, not a finite difference), J(0) = delta(0) = 1.
    delta = d xi'/d xi'_0 is the tangent (variational) equation, the ingredient of the exact
    one-dimensional density; J delta = 1 is a conserved quantity of the exact flow (module docstring).

    Parameters
    ----------
    v0 : array_like, shape (N,) or scalar
        Initial speeds xi'_0 >= 0 in V (values above the limit speed 1/a decelerate towards it).
    times : array_like, shape (T,) or scalar
        Non-decreasing output times >= 0, V/g. Each is hit exactly by the step grid.
    a : float
        Drag factor, > 0.
    dt : float
        Largest step, V/g, > 0. The global error is O(dt^4).

    Returns
    -------
    AugmentedSolution
        Fields of shape (T, N).

    Examples
    --------
    >>> sol = integrate_augmented([0.0, 0.5], [1.0], dt=1e-2)
    >>> bool(np.allclose(sol.xi_dot[0], np.tanh(1.0 + np.arctanh([0.0, 0.5])), atol=1e-9))
    True
    """
    a = finite_real("a", a, positive=True)
    dt = finite_real("dt", dt, positive=True)
    v0 = np.atleast_1d(_array("v0", v0, min_value=0.0, ndim_max=1))
    t_eval = _times("times", times)
    a2 = a * a

    def rhs(w: np.ndarray) -> np.ndarray:
        v = w[1]
        return np.stack([v, 1.0 - a2 * v * v, 2.0 * a2 * v * w[2], -2.0 * a2 * v * w[3]])

    grid, idx = _time_grid(t_eval, dt)
    w = np.stack([np.zeros_like(v0), v0, np.ones_like(v0), np.ones_like(v0)])
    out = np.empty((t_eval.size, 4, v0.size))
    k_out = 0
    while k_out < t_eval.size and idx[k_out] == 0:
        out[k_out] = w
        k_out += 1
    for k in range(1, grid.size):
        w = _rk4(rhs, w, grid[k] - grid[k - 1])
        while k_out < t_eval.size and idx[k_out] == k:
            out[k_out] = w
            k_out += 1
    return AugmentedSolution(t_eval, v0, out[:, 0], out[:, 1], out[:, 2], out[:, 3])


# --------------------------------------------------------------------------------------------
# Fig. 3: drag change at xi = z_q
# --------------------------------------------------------------------------------------------
def _switch(v0: np.ndarray, z_q: float, a1: float) -> tuple[np.ndarray, np.ndarray]:
    """(t_q, xi'(t_q)) for start (0, v0) under a = a1. No checks.

    xi = log(g)/a1^2 = z_q  <=>  cosh s + u0 sinh s = E := exp(a1^2 z_q); with y = e^s this is
    (1 + u0) y^2 - 2 E y + (1 - u0) = 0, whose larger root is the crossing (s >= 0).
    The speed follows from 1 - u^2 = (1 - u0^2)/g^2 (an energy-like invariant of the a = const flow).
    """
    u0 = a1 * v0
    E = math.exp(a1 * a1 * z_q)
    s_q = np.log((E + np.sqrt(E * E - 1.0 + u0 * u0)) / (1.0 + u0))
    u_q = np.sqrt(1.0 - (1.0 - u0 * u0) / (E * E))
    return s_q / a1, u_q / a1


def switch_time(v0, z_q: float = Z_Q, a_before: float = 1.0) -> np.ndarray:
    """Time t_q (V/g) at which the sphere started at depth 0 with speed v0 reaches depth z_q.

    Parameters
    ----------
    v0 : array_like
        Initial speeds >= 0, V.
    z_q : float
        Depth of the drag change, V^2/g, >= 0.
    a_before : float
        Drag factor before the change, > 0.

    Examples
    --------
    >>> float(switch_time(1.0))   # at the limit speed, t_q = z_q
    0.62
    """
    v0 = _array("v0", v0, min_value=0.0)
    z_q = finite_real("z_q", z_q, nonneg=True)
    a_before = finite_real("a_before", a_before, positive=True)
    return _switch(v0, z_q, a_before)[0]


@dataclasses.dataclass(frozen=True)
class DragChange(Result):
    """Trajectories of the Fig. 3 sphere: a = a_before until xi = z_q, then a = a_after.

    Attributes
    ----------
    t : ndarray, shape (T,)
        Times, V/g.
    v0 : ndarray, shape (N,)
        Initial speeds, V.
    t_q : ndarray, shape (N,)
        Switch time of each trajectory (exact crossing of z_q), V/g.
    xi, xi_dot : ndarray, shape (T, N)
        Depth (V^2/g) and speed (V).
    dxidot_dv0 : ndarray or None, shape (T, N)
        d xi'(t)/d xi'_0 (closed form only; None from the RK4 cross-check).
    """

    t: np.ndarray
    v0: np.ndarray
    t_q: np.ndarray
    xi: np.ndarray
    xi_dot: np.ndarray
    dxidot_dv0: np.ndarray | None


def _drag_change(v0: np.ndarray, t: np.ndarray, z_q: float, a1: float, a2: float):
    """Closed form of the two-phase flow; v0 (N,), t (T,). Returns t_q, xi, xi', d xi'/d v0."""
    t_q, v_q = _switch(v0, z_q, a1)
    tt, vv = t[:, None], v0[None, :]
    xi1, sp1, _, d1 = _flow(vv, tt, a1)
    # phase 2 restarts the a = a2 closed form at (t_q, z_q, v_q); u = a2 v_q may exceed 1 (the
    # sphere is faster than its new limit speed), which the stable forms allow
    s2 = a2 * np.maximum(tt - t_q, 0.0)
    u_q = a2 * v_q
    T2 = np.tanh(s2)
    U2 = (T2 + u_q) / (1.0 + u_q * T2)
    xi2 = z_q + _log_g(s2, u_q) / a2**2
    sp2 = U2 / a2
    # chain rule through (t_q, v_q): dv/dv0 = dU/du_q * dv_q/dv0 - (1 - U^2) dt_q/dv0, with
    # dv_q/dv0 = a1 v0 / (E^2 u_q1) (from u_q1^2 = 1 - (1 - (a1 v0)^2)/E^2, u_q1 = a1 v_q) and
    # dt_q/dv0 = -sinh(a1 t_q) / (E u_q1) (implicit differentiation of cosh s + u0 sinh s = E, using
    # sinh s + u0 cosh s = g U = E u_q1 at the switch)
    E = math.exp(a1 * a1 * z_q)
    u_q1 = a1 * v_q
    dvq = (a1 * v0 / (E * E * u_q1))[None, :]
    dtq = (-np.sinh(a1 * t_q) / (E * u_q1))[None, :]
    d2 = _sech2(s2) / (1.0 + u_q * T2) ** 2 * dvq - (1.0 - U2 * U2) * dtq
    before = tt < t_q
    return (t_q, np.where(before, xi1, xi2), np.where(before, sp1, sp2), np.where(before, d1, d2))


def _check_drag(z_q, a_before, a_after) -> tuple[float, float, float]:
    return (finite_real("z_q", z_q, nonneg=True), finite_real("a_before", a_before, positive=True),
            finite_real("a_after", a_after, positive=True))


@renamed(t_eval="times")
def drag_change(v0, times, z_q: float = Z_Q, a_after: float = 2.0, a_before: float = 1.0) -> DragChange:
    """Closed-form trajectories of Fig. 3: xi'' = 1 - (a xi')^2, a = a_before until xi = z_q, then a_after.

    Each phase has the constant-a closed form (module docstring); the switch time t_q(v0) solves
    xi(t_q) = z_q exactly (:func:`switch_time`), so it depends on v0 and is not tied to any step.

    Parameters
    ----------
    v0 : array_like, shape (N,) or scalar
        Initial speeds xi'_0 >= 0 (V); xi(0) = 0.
    times : array_like, shape (T,) or scalar
        Times >= 0 (V/g), in any order.
    z_q : float
        Depth of the drag change (V^2/g), >= 0; paper 0.62.
    a_after, a_before : float
        Drag factors after and before the change, > 0; paper 2 and 1 (limit speed 1 -> 0.5).

    Returns
    -------
    DragChange
        With the analytic derivative ``dxidot_dv0``.

    Examples
    --------
    >>> dc = drag_change([0.0, 1.0], [0.0, 10.0])
    >>> bool(np.allclose(dc.xi_dot[1], 0.5))
    True
    """
    v0 = np.atleast_1d(_array("v0", v0, min_value=0.0, ndim_max=1))
    # a closed form needs no ordering of the output times (unlike the RK4 routines)
    t_eval = np.atleast_1d(_array("times", times, min_value=0.0, ndim_max=1))
    z_q, a1, a2 = _check_drag(z_q, a_before, a_after)
    t_q, xi, sp, d = _drag_change(v0, t_eval, z_q, a1, a2)
    return DragChange(t_eval, v0, t_q, xi, sp, d)


@renamed(t_eval="times")
def drag_change_rk4(v0, times, z_q: float = Z_Q, a_after: float = 2.0, a_before: float = 1.0, *,
                    dt: float = 1e-3) -> DragChange:
    """RK4 cross-check of :func:`drag_change`, with the switch located inside the step.

    In the step where xi passes z_q, the sub-step h* with RK4_xi(h*) = z_q is found by Newton
    iteration (d xi/dh = xi'), the state is advanced by h* under a_before and by h - h* under
    a_after. Switching at the step end instead would make the method first order.

    Parameters
    ----------
    v0, times, z_q, a_after, a_before
        As :func:`drag_change`.
    dt : float
        Largest step, V/g, > 0.

    Returns
    -------
    DragChange
        ``dxidot_dv0`` is None.
    """
    v0 = np.atleast_1d(_array("v0", v0, min_value=0.0, ndim_max=1))
    t_eval = _times("times", times)
    z_q, a1, a2 = _check_drag(z_q, a_before, a_after)
    dt = finite_real("dt", dt, positive=True)

    grid, idx = _time_grid(t_eval, dt)
    y = np.stack([np.zeros_like(v0), v0.copy()])
    switched = np.full(v0.size, z_q <= 0.0)
    t_q = np.where(switched, 0.0, np.nan)
    a_now = np.where(switched, a2, a1)
    out = np.empty((t_eval.size, 2, v0.size))
    k_out = 0
    while k_out < t_eval.size and idx[k_out] == 0:
        out[k_out] = y
        k_out += 1

    def step(y, h, a):
        return _rk4(lambda w: np.stack([w[1], 1.0 - (a * w[1]) ** 2]), y, h)

    for k in range(1, grid.size):
        t0, h = grid[k - 1], grid[k] - grid[k - 1]
        y_new = step(y, h, a_now)
        cross = ~switched & (y_new[0] >= z_q)
        if np.any(cross):
            yc = y[:, cross]
            hs = np.clip((z_q - yc[0]) / np.maximum(yc[1], 1e-300), 0.0, h)
            for _ in range(8):
                ys = step(yc, hs, a1)
                hs = np.clip(hs - (ys[0] - z_q) / ys[1], 0.0, h)
            ys = step(yc, hs, a1)
            ys[0] = z_q  # the Newton residual is at round-off level; pin the switch exactly
            y_new[:, cross] = step(ys, h - hs, a2)
            t_q[cross] = t0 + hs
            switched |= cross
            a_now = np.where(switched, a2, a1)
        y = y_new
        while k_out < t_eval.size and idx[k_out] == k:
            out[k_out] = y
            k_out += 1
    return DragChange(t_eval, v0, t_q, out[:, 0], out[:, 1], None)
