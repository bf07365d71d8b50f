"""The falling sphere with a random initial speed (paper Sec. III, Eqs. 9-21, Figs. 2 and 3).

Units are the paper's (Eq. 10): time in V/g, length in V^2/g, speed in V, where V is the limit
speed of Eq. (9) before any drag change. ``xi`` is the vertical coordinate (positive downward,
``xi(0) = 0``), ``xi_dot`` = xi' its rate. The model is

    xi'' = 1 - (a xi')^2,      state X = (xi, xi'),  F = (xi', 1 - a^2 xi'^2),  div F = -2 a^2 xi',

with a = 1 in Fig. 2 and a = 1 -> 2 at xi = z_q = 0.62 in Fig. 3 (limit speed 1 -> 1/a = 0.5).
Only the initial speed xi'_0 is random; xi_0 is deterministic.

Two densities of xi'(t), and Monte Carlo as the judge
-----------------------------------------------------
* ``"liouville"`` (the paper's deterministic-stochastic method, Eqs. 16-20): integrate the augmented
  system w = (X, J), dJ/dt = -J div F = 2 a^2 xi' J, J(0) = 1, and take P = P0(xi'_0) J normalised by
  quadrature over the xi' grid (Eq. 19's P_n).
* ``"exact"``: the one-dimensional change of variables P = P0(xi'_0) / |d xi' / d xi'_0|, with the
  derivative from the tangent (variational) equation d(delta)/dt = -2 a^2 xi' delta, delta(0) = 1.

For this system the two coincide identically. F does not depend on xi, so the Jacobian matrix of
the flow is triangular, [[1, d xi/d xi'_0], [0, d xi'/d xi'_0]], and its determinant is
d xi'/d xi'_0 = delta; Liouville's J is the determinant of the inverse map, J = 1/delta. Equivalently
d(J delta)/dt = J delta (2 a^2 xi' - 2 a^2 xi') = 0: the product J delta = 1 is conserved. In closed
form (a = 1, T = tanh t): J = (cosh t + xi'_0 sinh t)^2 and d xi'/d xi'_0 = sech^2 t / (1 + xi'_0 T)^2,
whose product is 1. The parachute is different: there the equations depend on the
whole state and the full-state J is not 1/|d theta / d theta0|.

Numerically stable closed forms
-------------------------------
With s = a t, u0 = a xi'_0 and g = cosh s + u0 sinh s (= cosh(s + atanh u0) / cosh(atanh u0)):

    xi' = (tanh s + u0) / (a (1 + u0 tanh s)),   xi = log(g) / a^2,   J = g^2 = exp(2 a^2 xi).

These equal the paper's tanh(t + atanh xi'_0) and cosh^2(...)/cosh^2(...) but stay finite at
xi'_0 = 1 (atanh 1 = inf), where the Fig. 2b law vanishes, and also hold above the limit speed
(u0 > 1, the decelerating branch after the drag change of Fig. 3).

The Fig. 2b law
---------------
The OCR prints P0 = (5/4) xi'_0^2 (1 - xi'_0)^2 on [0, 1], which integrates to 1/24, not 1. This package reads
the paper's beta law as P0 = (a+b+1)!/(a! b!) s^a (1 - s)^b, i.e. Beta(a + 1, b + 1); the
a = b = 2 law is 30 s^2 (1 - s)^2 = Beta(3, 3), used here (:data:`FIG2B_LAW`). Since Eq. 19
normalises P_n anyway, the shape of the paper's curves is the same either way.
"""

from __future__ import annotations

import dataclasses
import math
from collections.abc import Sequence
from itertools import pairwise
from typing import TYPE_CHECKING

import numpy as np
from scipy import special

from parachute_env.validate import finite_real, generator, whole_number

from .beta import BetaLaw
from .density import mc_total_variation_floor, total_variation

if TYPE_CHECKING:  # matplotlib is optional (the "plot" extra) and imported lazily
    from matplotlib.figure import Figure

__all__ = [
    "FIG2A_LAW", "FIG2B_LAW", "FIG3_LAW", "Z_Q",
    "ClosedForm", "closed_form",
    "AugmentedSolution", "integrate_augmented",
    "SphereDensity", "density", "monte_carlo_speeds", "Distances", "density_distances",
    "switch_time", "DragChange", "drag_change", "drag_change_rk4",
    "FoldReport", "fold_points", "is_monotone",
    "DragMoments", "drag_change_moments",
    "Fig2Result", "analyse_fig2", "plot_fig2",
    "Fig3aResult", "analyse_fig3a", "plot_fig3a", "plot_fig3b",
]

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
class ClosedForm:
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


def closed_form(v0, t, a: float = 1.0) -> ClosedForm:
    """The paper's closed form of Sec. III: xi' = tanh(t + atanh xi'_0), J = cosh^2(t + atanh xi'_0) /
    cosh^2(atanh xi'_0) (a = 1), generalised to xi'' = 1 - (a xi')^2.

    Parameters
    ----------
    v0 : array_like
        Initial speed xi'_0 in units of V, 0 <= v0 < 1/a (below the limit speed, where atanh(a v0) is
        finite). Broadcasts against ``t``.
    t : array_like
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
    t = _array("t", t, min_value=0.0)
    try:
        v0b, tb = np.broadcast_arrays(v0, t)
    except ValueError:
        raise ValueError(f"v0 (shape {v0.shape}) and t (shape {t.shape}) must broadcast") from None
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
class AugmentedSolution:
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


def integrate_augmented(v0, t_eval, a: float = 1.0, dt: float = 1e-3) -> AugmentedSolution:
    """Integrate the paper's augmented system (Eqs. 13, 16, 20) by classical RK4 for a batch of v0.

    w = (xi, xi', J, delta) with G = (xi', 1 - a^2 xi'^2, -J div F, (dF_2/d xi') delta),
    div F = -2 a^2 xi' (exact, not a finite difference), J(0) = delta(0) = 1.
    delta = d xi'/d xi'_0 is the tangent (variational) equation, the ingredient of the exact
    one-dimensional density; J delta = 1 is a conserved quantity of the exact flow (module docstring).

    Parameters
    ----------
    v0 : array_like, shape (N,) or scalar
        Initial speeds xi'_0 >= 0 in V (values above the limit speed 1/a decelerate towards it).
    t_eval : array_like, shape (T,) or scalar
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
    t_eval = _times("t_eval", t_eval)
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
# densities of xi'(t) (Eqs. 18-19)
# --------------------------------------------------------------------------------------------
@dataclasses.dataclass(frozen=True)
class SphereDensity:
    """Density of the speed xi' at each time, on the image of a xi'_0 grid.

    Attributes
    ----------
    t : ndarray, shape (T,)
        Times, V/g.
    v0 : ndarray, shape (N,)
        The xi'_0 grid (V); uniform on the law's interval.
    xi_dot : ndarray, shape (T, N)
        xi'(t; v0), increasing along each row (the map is one-to-one for constant a).
    density : ndarray, shape (T, N)
        P_n(xi', t), per unit speed (1/V), normalised by trapezoidal quadrature over each row.
    raw_mass : ndarray, shape (T,)
        The quadrature integral of the unnormalised P0 J (Eq. 19's denominator); 1 up to
        quadrature error, since for this system P0 J is already the exact density.
    method : str
        "liouville" or "exact".
    """

    t: np.ndarray
    v0: np.ndarray
    xi_dot: np.ndarray
    density: np.ndarray
    raw_mass: np.ndarray
    method: str


def _v0_grid(law: BetaLaw, n: int) -> np.ndarray:
    grid = np.linspace(law.lo, law.hi, n)
    if law.a < 0.0 or law.b < 0.0:
        # an endpoint where P0 is infinite cannot be a quadrature node of Eq. 19: shift it half
        # a spacing inwards
        h = 0.5 * (grid[1] - grid[0])
        if law.a < 0.0:
            grid[0] += h
        if law.b < 0.0:
            grid[-1] -= h
    return grid


def density(t, law: BetaLaw = FIG2A_LAW, *, method: str = "liouville", integrator: str = "closed_form",
            n_points: int = 2001, a: float = 1.0, dt: float = 1e-3) -> SphereDensity:
    """P_n(xi', t) of Eqs. (18-19) for xi'_0 ~ ``law``, with constant drag factor a.

    Parameters
    ----------
    t : array_like, shape (T,) or scalar
        Non-decreasing times >= 0, V/g.
    law : BetaLaw
        Law of xi'_0 on [lo, hi] with lo >= 0 (:data:`FIG2A_LAW`, :data:`FIG2B_LAW`). The endpoint
        xi'_0 = 1 (Fig. 2b) is handled: the stable closed form is finite there and P0 = 0.
    method : {"liouville", "exact"}
        "liouville": P = P0 J, J from Eq. (16) (the paper's method); "exact": P = P0 / |d xi'/d xi'_0|.
    integrator : {"closed_form", "rk4"}
        Where J and d xi'/d xi'_0 come from: the closed forms, or :func:`integrate_augmented`
        (the paper's numerical route, Eq. 20).
    n_points : int
        Number of xi'_0 grid points (the paper's N), >= 3.
    a : float
        Drag factor, > 0.
    dt : float
        RK4 step for ``integrator="rk4"``, > 0.

    Returns
    -------
    SphereDensity

    Examples
    --------
    >>> d = density([0.0, 1.0], FIG2A_LAW, n_points=101)
    >>> bool(np.allclose(d.density[0], 2.0)), bool(np.allclose(d.raw_mass, 1.0, atol=1e-4))
    (True, True)
    """
    t = _times("t", t)
    law = _law("law", law)
    a = finite_real("a", a, positive=True)
    n_points = whole_number("n_points", n_points, 3)
    if method not in ("liouville", "exact"):
        raise ValueError(f"method must be 'liouville' or 'exact', got {method!r}")
    if integrator not in ("closed_form", "rk4"):
        raise ValueError(f"integrator must be 'closed_form' or 'rk4', got {integrator!r}")
    v0 = _v0_grid(law, n_points)
    if integrator == "closed_form":
        _, speed, J, dspeed = _flow(v0[None, :], t[:, None], a)
    else:
        sol = integrate_augmented(v0, t, a=a, dt=dt)
        speed, J, dspeed = sol.xi_dot, sol.J, sol.dxidot_dv0
    p0 = law.pdf(v0)[None, :]
    raw = p0 * J if method == "liouville" else p0 / np.abs(dspeed)
    mass = np.trapezoid(raw, speed, axis=1)
    return SphereDensity(t, v0, speed, raw / mass[:, None], mass, method)


def monte_carlo_speeds(t, law: BetaLaw, n: int, rng: np.random.Generator | int, a: float = 1.0) -> np.ndarray:
    """xi'(t) for n draws of xi'_0 ~ law (seeded), each from the closed form: shape (T, n)."""
    t = _times("t", t)
    law = _law("law", law)
    a = finite_real("a", a, positive=True)
    n = whole_number("n", n)
    v0 = law.sample(n, generator("rng", rng))
    return _flow(v0[None, :], t[:, None], a)[1]


@dataclasses.dataclass(frozen=True)
class Distances:
    """Distances between a :class:`SphereDensity` and a sample, per time.

    Attributes
    ----------
    tv : ndarray, shape (T,)
        Total variation 0.5 sum |h_k - p_k| over ``bins`` equal bins spanning the support, h_k the
        sample fraction and p_k the density's probability of bin k.
    ks : ndarray, shape (T,)
        Kolmogorov-Smirnov sup |ECDF - CDF| (no binning).
    tv_noise : ndarray, shape (T,)
        The TV expected from sampling noise alone, 0.5 sum sqrt(2 p_k (1 - p_k) / (pi n)).
    """

    tv: np.ndarray
    ks: np.ndarray
    tv_noise: np.ndarray


def _grid_cdf(x: np.ndarray, p: np.ndarray) -> np.ndarray:
    c = np.concatenate([[0.0], np.cumsum(0.5 * (p[1:] + p[:-1]) * np.diff(x))])
    return c / c[-1]


def density_distances(dens: SphereDensity, samples: np.ndarray, bins: int = 100) -> Distances:
    """TV and KS distances between each row of ``dens`` and the matching row of ``samples`` (T, n).

    The model's bin probabilities and CDF come from the trapezoidal CDF of the density on its own
    xi' grid (linear interpolation between grid points), so the density itself is what is judged.
    """
    samples = np.atleast_2d(np.asarray(samples, dtype=float))
    if samples.shape[0] != dens.t.size:
        raise ValueError(f"samples must have one row per time ({dens.t.size}), got shape {samples.shape}")
    bins = whole_number("bins", bins)
    n = samples.shape[1]
    tv, ks, noise = (np.empty(dens.t.size) for _ in range(3))
    for k in range(dens.t.size):
        x, cdf = dens.xi_dot[k], _grid_cdf(dens.xi_dot[k], dens.density[k])
        edges = np.linspace(x[0], x[-1], bins + 1)
        p = np.diff(np.interp(edges, x, cdf))
        h = np.histogram(samples[k], bins=edges)[0] / n
        tv[k] = total_variation(h, p)
        noise[k] = mc_total_variation_floor(p, n)
        s = np.sort(samples[k])
        f = np.interp(s, x, cdf)
        i = np.arange(1, n + 1)
        ks[k] = max(np.max(i / n - f), np.max(f - (i - 1) / n))
    return Distances(tv, ks, noise)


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
class DragChange:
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


def drag_change(v0, t_eval, z_q: float = Z_Q, a_after: float = 2.0, a_before: float = 1.0) -> DragChange:
    """Closed-form trajectories of Fig. 3: xi'' = 1 - (a xi')^2, a = a_before until xi = z_q, then a_after.

    Each phase has the constant-a closed form (module docstring); the switch time t_q(v0) solves
    xi(t_q) = z_q exactly (:func:`switch_time`), so it depends on v0 and is not tied to any step.

    Parameters
    ----------
    v0 : array_like, shape (N,) or scalar
        Initial speeds xi'_0 >= 0 (V); xi(0) = 0.
    t_eval : array_like, shape (T,) or scalar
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
    t_eval = np.atleast_1d(_array("t_eval", t_eval, min_value=0.0, ndim_max=1))
    z_q, a1, a2 = _check_drag(z_q, a_before, a_after)
    t_q, xi, sp, d = _drag_change(v0, t_eval, z_q, a1, a2)
    return DragChange(t_eval, v0, t_q, xi, sp, d)


def drag_change_rk4(v0, t_eval, z_q: float = Z_Q, a_after: float = 2.0, a_before: float = 1.0,
                    dt: float = 1e-3) -> DragChange:
    """RK4 cross-check of :func:`drag_change`, with the switch located inside the step.

    In the step where xi passes z_q, the sub-step h* with RK4_xi(h*) = z_q is found by Newton
    iteration (d xi/dh = xi'), the state is advanced by h* under a_before and by h - h* under
    a_after. Switching at the step end instead would make the method first order.

    Parameters
    ----------
    v0, t_eval, z_q, a_after, a_before
        As :func:`drag_change`.
    dt : float
        Largest step, V/g, > 0.

    Returns
    -------
    DragChange
        ``dxidot_dv0`` is None.
    """
    v0 = np.atleast_1d(_array("v0", v0, min_value=0.0, ndim_max=1))
    t_eval = _times("t_eval", t_eval)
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


@dataclasses.dataclass(frozen=True)
class FoldReport:
    """Where the map xi'_0 -> xi'(t) of Fig. 3 folds.

    Attributes
    ----------
    t : ndarray, shape (T,)
        Times, V/g.
    monotone : ndarray of bool, shape (T,)
        True where d xi'/d xi'_0 keeps one sign on the whole grid (the map is one-to-one).
    direction : ndarray of int, shape (T,)
        +1 (increasing), -1 (decreasing) or 0 (folded).
    folds : list of T ndarrays
        The xi'_0 values where d xi'/d xi'_0 changes sign (located by bisection to round-off).
        Under the drag change the fold is a corner at the trajectory switching exactly at t,
        xi'_0* = (E - cosh(a t)) / (a sinh(a t)), E = exp(a^2 z_q), a = a_before.
    """

    t: np.ndarray
    monotone: np.ndarray
    direction: np.ndarray
    folds: list


def fold_points(t_eval, z_q: float = Z_Q, a_after: float = 2.0, a_before: float = 1.0,
                v0_range: tuple[float, float] = (0.0, 1.0), n_grid: int = 4001) -> FoldReport:
    """Detect where d xi'/d xi'_0 changes sign on a xi'_0 grid, at each time (Fig. 3a).

    The analytic derivative of :func:`drag_change` is used (no finite differences, which would
    mistake round-off for folds where xi' ~ 0.5 + 1e-9 at large t); a sign change between two grid
    points is then bisected on the derivative itself.

    Parameters
    ----------
    t_eval : array_like, shape (T,)
        Non-decreasing times >= 0, V/g.
    z_q, a_after, a_before
        As :func:`drag_change`.
    v0_range : (float, float)
        The xi'_0 interval, 0 <= lo < hi.
    n_grid : int
        Grid points, >= 3.
    """
    t_eval = _times("t_eval", t_eval)
    z_q, a1, a2 = _check_drag(z_q, a_before, a_after)
    lo, hi = _range("v0_range", v0_range)
    n_grid = whole_number("n_grid", n_grid, 3)
    v0 = np.linspace(lo, hi, n_grid)
    d = _drag_change(v0, t_eval, z_q, a1, a2)[3]
    sgn = np.sign(d)
    monotone = np.empty(t_eval.size, bool)
    direction = np.zeros(t_eval.size, int)
    folds = []
    for k, tk in enumerate(t_eval):
        nz = sgn[k][sgn[k] != 0]
        changes = np.nonzero(sgn[k][:-1] * sgn[k][1:] < 0)[0]
        monotone[k] = changes.size == 0
        if monotone[k] and nz.size:
            direction[k] = int(nz[0])
        locs = []
        for j in changes:
            left, right = v0[j], v0[j + 1]
            s_left = sgn[k, j]
            for _ in range(60):
                mid = 0.5 * (left + right)
                s_mid = np.sign(_drag_change(np.array([mid]), np.array([tk]), z_q, a1, a2)[3][0, 0])
                if s_mid == s_left:
                    left = mid
                else:
                    right = mid
            locs.append(0.5 * (left + right))
        folds.append(np.asarray(locs))
    return FoldReport(t_eval, monotone, direction, folds)


def is_monotone(t_eval, **kwargs) -> np.ndarray:
    """True at each time where xi'_0 -> xi'(t) of Fig. 3 is one-to-one (see :func:`fold_points`)."""
    return fold_points(t_eval, **kwargs).monotone


def _range(name: str, value) -> tuple[float, float]:
    try:
        lo, hi = value
    except (TypeError, ValueError):
        raise ValueError(f"{name} must be a pair (lo, hi), got {value!r}") from None
    lo, hi = finite_real(f"{name}[0]", lo, nonneg=True), finite_real(f"{name}[1]", hi)
    if not lo < hi:
        raise ValueError(f"{name} must have lo < hi, got ({lo}, {hi})")
    return lo, hi


# --------------------------------------------------------------------------------------------
# Fig. 3b: mean and standard deviation (Eq. 21)
# --------------------------------------------------------------------------------------------
@dataclasses.dataclass(frozen=True)
class DragMoments:
    """Mean and standard deviation of xi'(t) under the drag change, xi'_0 uniform on v0_range.

    Attributes
    ----------
    t : ndarray, shape (T,)
        Times, V/g.
    mean, std : ndarray, shape (T,)
        Gauss-Legendre quadrature (Eq. 21), V.
    mean_err, std_err : ndarray, shape (T,)
        Achieved error estimates: |Q_n - Q_{n/2}| between the last two refinements.
    n_nodes : ndarray of int, shape (T,)
        Nodes per sub-interval at convergence.
    converged : ndarray of bool, shape (T,)
        Whether the estimate fell below ``tol`` before ``n_max``.
    mc_mean, mc_std : ndarray, shape (T,)
        Monte Carlo estimates from ``n_mc`` seeded draws, V.
    mc_mean_ci, mc_std_ci : ndarray, shape (T, 2)
        Their ``confidence`` intervals (normal approximation; for the std the delta method with the
        sample fourth central moment).
    n_mc : int
    confidence : float
    """

    t: np.ndarray
    mean: np.ndarray
    std: np.ndarray
    mean_err: np.ndarray
    std_err: np.ndarray
    n_nodes: np.ndarray
    converged: np.ndarray
    mc_mean: np.ndarray
    mc_std: np.ndarray
    mc_mean_ci: np.ndarray
    mc_std_ci: np.ndarray
    n_mc: int
    confidence: float


def drag_change_moments(t_eval, z_q: float = Z_Q, a_after: float = 2.0, a_before: float = 1.0,
                        v0_range: tuple[float, float] = (0.0, 1.0), *, tol: float = 1e-12, n_start: int = 8,
                        n_max: int = 4096, n_mc: int = 200_000, rng: np.random.Generator | int = 0,
                        confidence: float = 0.95) -> DragMoments:
    """Mean and std of xi'(t) for xi'_0 uniform on ``v0_range`` (Fig. 3b), by quadrature and Monte Carlo.

    xi'(t; v0) is continuous in v0 but has a corner at the trajectory that switches exactly at t
    (v0* of :class:`FoldReport`), where plain Gauss-Legendre converges only algebraically; the
    interval is split there, and on each piece (analytic in v0) the node count doubles from
    ``n_start`` until both mean and std change by less than ``tol``. The variance is taken as
    E[(xi' - mean)^2] (two passes), not E[xi'^2] - mean^2, which cancels catastrophically once
    std ~ 1e-9 at large t.

    Parameters
    ----------
    t_eval : array_like, shape (T,)
        Non-decreasing times >= 0, V/g.
    z_q, a_after, a_before
        As :func:`drag_change`.
    v0_range : (float, float)
        Interval of the uniform law of xi'_0 (paper: P0 = 1 on [0, 1]).
    tol : float
        Absolute convergence tolerance on mean and std, V, > 0.
    n_start, n_max : int
        First and largest Gauss-Legendre node counts per piece.
    n_mc : int
        Monte Carlo draws, >= 2.
    rng : numpy.random.Generator, numpy.random.SeedSequence or int >= 0
        The seeded generator (or its seed) for the Monte Carlo draws
        (:func:`parachute_env.validate.generator`).
    confidence : float
        Level of the Monte Carlo intervals, in (0, 1).

    Returns
    -------
    DragMoments
    """
    t_eval = _times("t_eval", t_eval)
    z_q, a1, a2 = _check_drag(z_q, a_before, a_after)
    lo, hi = _range("v0_range", v0_range)
    tol = finite_real("tol", tol, positive=True)
    n_start = whole_number("n_start", n_start)
    n_max = whole_number("n_max", n_max, n_start)
    n_mc = whole_number("n_mc", n_mc, 2)
    rng = generator("rng", rng)
    confidence = finite_real("confidence", confidence)
    if not 0.0 < confidence < 1.0:
        raise ValueError(f"confidence must lie in (0, 1), got {confidence}")

    E = math.exp(a1 * a1 * z_q)
    T = t_eval.size
    mean, std, mean_err, std_err = (np.empty(T) for _ in range(4))
    n_nodes = np.empty(T, int)
    converged = np.zeros(T, bool)
    for k, tk in enumerate(t_eval):
        cuts = [lo, hi]
        if tk > 0.0:
            v_star = (E - math.cosh(a1 * tk)) / (a1 * math.sinh(a1 * tk))
            if lo < v_star < hi:
                cuts = [lo, v_star, hi]

        def moments(n: int, cuts: list = cuts, tk: float = tk) -> tuple[float, float]:
            x, w = special.roots_legendre(n)
            nodes, weights = [], []
            for left, right in pairwise(cuts):
                nodes.append(left + (right - left) * 0.5 * (x + 1.0))
                weights.append(w * 0.5 * (right - left) / (hi - lo))  # P0 = 1/(hi - lo)
            nodes, weights = np.concatenate(nodes), np.concatenate(weights)
            v = _drag_change(nodes, np.array([tk]), z_q, a1, a2)[2][0]
            m = float(weights @ v)
            return m, math.sqrt(max(float(weights @ (v - m) ** 2), 0.0))

        n = n_start
        m_prev, s_prev = moments(n)
        while True:
            n *= 2
            m, s = moments(n)
            dm, ds = abs(m - m_prev), abs(s - s_prev)
            if (dm < tol and ds < tol) or 2 * n > n_max:
                converged[k] = dm < tol and ds < tol
                break
            m_prev, s_prev = m, s
        mean[k], std[k], mean_err[k], std_err[k], n_nodes[k] = m, s, dm, ds, n

    # Monte Carlo: the same draws at every time (one family of trajectories, as in a real drop)
    v0 = lo + (hi - lo) * rng.random(n_mc)
    v = _drag_change(v0, t_eval, z_q, a1, a2)[2]
    z = float(special.ndtri(0.5 + 0.5 * confidence))
    mc_mean = v.mean(axis=1)
    dev = v - mc_mean[:, None]
    m2 = (dev**2).mean(axis=1)
    m4 = (dev**4).mean(axis=1)
    mc_std = np.sqrt(m2 * n_mc / (n_mc - 1))
    se_mean = mc_std / math.sqrt(n_mc)
    # delta method: Var(s^2) ~ (mu4 - sigma^4)/n, se(s) = se(s^2) / (2 s)
    with np.errstate(invalid="ignore", divide="ignore"):
        se_std = np.where(mc_std > 0, np.sqrt(np.maximum(m4 - m2**2, 0.0) / n_mc) / (2.0 * mc_std), 0.0)
    return DragMoments(t_eval, mean, std, mean_err, std_err, n_nodes, converged, mc_mean, mc_std,
                       np.stack([mc_mean - z * se_mean, mc_mean + z * se_mean], axis=1),
                       np.stack([mc_std - z * se_std, mc_std + z * se_std], axis=1), n_mc, confidence)


# --------------------------------------------------------------------------------------------
# figures
# --------------------------------------------------------------------------------------------
@dataclasses.dataclass(frozen=True)
class Fig2Result:
    """Numbers behind Fig. 2a / 2b.

    Attributes
    ----------
    panel : str
        "a" or "b".
    law : BetaLaw
        The law of xi'_0.
    times : ndarray, shape (T,)
        V/g.
    tv_liouville_mc, tv_exact_mc, ks_liouville_mc, ks_exact_mc : ndarray, shape (T,)
        Distances of each density method from the Monte Carlo histogram / ECDF.
    tv_noise : ndarray, shape (T,)
        TV expected from sampling noise alone with this many draws and bins.
    max_rel_liouville_vs_exact : ndarray, shape (T,)
        max |P_liouville - P_exact| / max P_exact: the two methods coincide for the sphere.
    mode_speed : ndarray, shape (T,)
        xi' of maximum probability (moves towards 1, the paper's observation).
    n_mc, bins, seed : int
    liouville, exact : SphereDensity
        The densities, for plotting.
    """

    panel: str
    law: BetaLaw
    times: np.ndarray
    tv_liouville_mc: np.ndarray
    tv_exact_mc: np.ndarray
    ks_liouville_mc: np.ndarray
    ks_exact_mc: np.ndarray
    tv_noise: np.ndarray
    max_rel_liouville_vs_exact: np.ndarray
    mode_speed: np.ndarray
    n_mc: int
    bins: int
    seed: int
    liouville: SphereDensity
    exact: SphereDensity
    samples: np.ndarray = dataclasses.field(repr=False, default=None)

    def summary(self) -> dict:
        """JSON-ready numbers (lists of floats)."""
        return {"panel": self.panel, "law": dataclasses.asdict(self.law), "times": self.times.tolist(),
                "tv_liouville_mc": self.tv_liouville_mc.tolist(), "tv_exact_mc": self.tv_exact_mc.tolist(),
                "ks_liouville_mc": self.ks_liouville_mc.tolist(), "ks_exact_mc": self.ks_exact_mc.tolist(),
                "tv_noise": self.tv_noise.tolist(),
                "max_rel_liouville_vs_exact": self.max_rel_liouville_vs_exact.tolist(),
                "mode_speed": self.mode_speed.tolist(), "n_mc": self.n_mc, "bins": self.bins, "seed": self.seed}


def _panel_law(panel: str) -> BetaLaw:
    if panel not in ("a", "b"):
        raise ValueError(f"panel must be 'a' or 'b', got {panel!r}")
    return FIG2A_LAW if panel == "a" else FIG2B_LAW


def analyse_fig2(panel: str = "a", times: Sequence[float] = (0.0, 0.5, 1.0, 1.5, 2.0), *,
                 n_points: int = 2001, n_mc: int = 1_000_000, bins: int = 100, seed: int = 0,
                 integrator: str = "rk4", dt: float = 1e-3) -> Fig2Result:
    """Densities of Fig. 2a/2b by the Liouville and the exact method, judged by a Monte Carlo.

    Parameters
    ----------
    panel : {"a", "b"}
        "a": P0 = 2 on [0, 0.5]; "b": Beta(3, 3) on [0, 1] (module docstring).
    times : sequence of float
        Non-decreasing times >= 0, V/g.
    n_points : int
        xi'_0 grid size of the densities.
    n_mc : int
        Monte Carlo draws (closed form for each draw).
    bins : int
        Histogram bins over the support at each time.
    seed : int
        Seed of the Monte Carlo generator.
    integrator : {"rk4", "closed_form"}
        How the densities get J and d xi'/d xi'_0 (default: the paper's numerical route, Eq. 20).
    dt : float
        RK4 step, V/g.
    """
    law = _panel_law(panel)
    seed = whole_number("seed", seed, 0)
    liou = density(times, law, method="liouville", integrator=integrator, n_points=n_points, dt=dt)
    exact = density(times, law, method="exact", integrator=integrator, n_points=n_points, dt=dt)
    samples = monte_carlo_speeds(liou.t, law, n_mc, np.random.default_rng(seed))
    d_l = density_distances(liou, samples, bins)
    d_e = density_distances(exact, samples, bins)
    rel = np.max(np.abs(liou.density - exact.density), axis=1) / np.max(exact.density, axis=1)
    mode = liou.xi_dot[np.arange(liou.t.size), np.argmax(liou.density, axis=1)]
    return Fig2Result(panel, law, liou.t, d_l.tv, d_e.tv, d_l.ks, d_e.ks, d_l.tv_noise, rel, mode, n_mc, bins,
                      seed, liou, exact, samples)


def plot_fig2(panel: str = "a", times: Sequence[float] = (0.0, 0.5, 1.0, 1.5, 2.0), **kwargs
              ) -> tuple[Figure, Fig2Result]:
    """Fig. 2a or 2b: P_n against xi' at several times, the Monte Carlo histogram underneath.

    Keyword arguments go to :func:`analyse_fig2`. Returns the Figure and the numbers.
    """
    from matplotlib.figure import Figure

    res = analyse_fig2(panel, times, **kwargs)
    fig = Figure(figsize=(7.5, 4.8), layout="constrained")
    ax = fig.add_subplot()
    colours = [f"C{k % 10}" for k in range(res.times.size)]
    for k, tk in enumerate(res.times):
        x = res.liouville.xi_dot[k]
        edges = np.linspace(x[0], x[-1], res.bins + 1)
        h = np.histogram(res.samples[k], bins=edges, density=True)[0]
        ax.stairs(h, edges, color=colours[k], alpha=0.35, fill=True, linewidth=0)
        ax.plot(x, res.liouville.density[k], color=colours[k], lw=1.8,
                label=f"t = {tk:g}  (TV vs MC {res.tv_liouville_mc[k]:.4f})")
        ax.plot(x, res.exact.density[k], color="k", lw=0.8, ls=":")
    law_txt = ("$P_0 = 2$, $0 \\leq \\dot\\xi_0 \\leq 0.5$" if panel == "a"
               else "$P_0 = 30\\,\\dot\\xi_0^2(1-\\dot\\xi_0)^2$ (Beta(3,3)), $0 \\leq \\dot\\xi_0 \\leq 1$")
    ax.set_title(f"Fig. 2{panel}  Falling sphere, random initial speed: $P_n(\\dot\\xi, t)$, {law_txt}",
                 fontsize=9)
    ax.set_xlabel("speed $\\dot\\xi$  [units of limit speed V]")
    ax.set_ylabel("$P_n$  [1/V]")
    ax.plot([], [], color="k", lw=0.8, ls=":", label="exact 1-D change of variables")
    ax.stairs([], [0], color="grey", alpha=0.35, fill=True, label=f"Monte Carlo, {res.n_mc:.0e} draws")
    ax.legend(fontsize=7, title="Liouville $P_0 J$ (lines); t in V/g", title_fontsize=7)
    ax.set_xlim(left=0.0, right=1.02)
    return fig, res


@dataclasses.dataclass(frozen=True)
class Fig3aResult:
    """Numbers behind Fig. 3a.

    Attributes
    ----------
    t_q_min, t_q_max : float
        Earliest (xi'_0 = hi) and latest (xi'_0 = lo) switch times, V/g.
    times : ndarray, shape (T,)
        Probe times of the fold detector, V/g.
    monotone : ndarray of bool, shape (T,)
    direction : ndarray of int, shape (T,)
    folds : list of ndarray
        See :class:`FoldReport`.
    rk4_max_abs_err : float
        max |xi'_RK4 - xi'_closed| over the plotted trajectories.
    """

    t_q_min: float
    t_q_max: float
    times: np.ndarray
    monotone: np.ndarray
    direction: np.ndarray
    folds: list
    rk4_max_abs_err: float

    def summary(self) -> dict:
        return {"t_q_min": self.t_q_min, "t_q_max": self.t_q_max, "times": self.times.tolist(),
                "monotone": self.monotone.tolist(), "direction": self.direction.tolist(),
                "folds": [f.tolist() for f in self.folds], "rk4_max_abs_err": self.rk4_max_abs_err}


def analyse_fig3a(times: Sequence[float] = (0.3, 0.6, 0.7, 0.9, 1.1, 1.3, 2.0, 4.0), z_q: float = Z_Q,
                  a_after: float = 2.0, dt: float = 1e-3) -> Fig3aResult:
    """Fold detection of the Fig. 3 map and an RK4 cross-check of the closed form (xi'_0 uniform on [0, 1])."""
    t_q = switch_time([0.0, 1.0], z_q)
    rep = fold_points(times, z_q=z_q, a_after=a_after)
    v0 = np.linspace(0.0, 1.0, 11)
    tt = np.linspace(0.0, 3.0, 61)
    err = float(np.max(np.abs(drag_change_rk4(v0, tt, z_q, a_after, dt=dt).xi_dot
                              - drag_change(v0, tt, z_q, a_after).xi_dot)))
    return Fig3aResult(float(t_q[1]), float(t_q[0]), rep.t, rep.monotone, rep.direction, rep.folds, err)


def plot_fig3a(times: Sequence[float] = (0.3, 0.6, 0.7, 0.9, 1.1, 1.3, 2.0, 4.0), z_q: float = Z_Q,
               a_after: float = 2.0, t_end: float = 3.0) -> tuple[Figure, Fig3aResult]:
    """Fig. 3a: xi'(xi'_0, t) for xi'_0 = 0, 0.1, ..., 1 against t, and xi' against xi'_0 at fixed times.

    Returns the Figure and the numbers (:class:`Fig3aResult`).
    """
    from matplotlib.figure import Figure

    res = analyse_fig3a(times, z_q, a_after)
    t_end = finite_real("t_end", t_end, positive=True)
    fig = Figure(figsize=(10, 4.3), layout="constrained")
    ax1, ax2 = fig.subplots(1, 2)
    v0 = np.linspace(0.0, 1.0, 11)
    tt = np.linspace(0.0, t_end, 601)
    dc = drag_change(v0, tt, z_q, a_after)
    from matplotlib import colormaps

    cmap = colormaps["viridis"]
    for j in range(v0.size):
        ax1.plot(tt, dc.xi_dot[:, j], color=cmap(j / (v0.size - 1)), lw=1.2, label=f"{v0[j]:.1f}")
    v_q = _switch(v0, z_q, 1.0)[1]
    ax1.plot(dc.t_q, v_q, "kx", ms=5, label="switch $\\xi = z_q$")
    ax1.axvspan(res.t_q_min, res.t_q_max, color="grey", alpha=0.15)
    ax1.axhline(1.0 / a_after, color="k", lw=0.6, ls="--")
    ax1.set_xlabel("t  [V/g]")
    ax1.set_ylabel("$\\dot\\xi$  [V]")
    ax1.legend(title="$\\dot\\xi_0$", fontsize=6, title_fontsize=7, ncol=2)
    vg = np.linspace(0.0, 1.0, 401)
    probe = drag_change(vg, res.times, z_q, a_after)
    for k, tk in enumerate(res.times):
        ax2.plot(vg, probe.xi_dot[k], color=f"C{k % 10}",
                 label=f"t = {tk:g}" + ("" if res.monotone[k] else " (folded)"))
        for f in res.folds[k]:
            ax2.plot(f, drag_change([f], [tk], z_q, a_after).xi_dot[0, 0], "ko", ms=3)
    ax2.set_xlabel("$\\dot\\xi_0$  [V]")
    ax2.set_ylabel("$\\dot\\xi(t)$  [V]")
    ax2.legend(fontsize=6)
    fig.suptitle(f"Fig. 3a  Falling weight, drag change (a: 1 -> {a_after:g}) at $z_q = {z_q:g}$: "
                 f"$\\dot\\xi(\\dot\\xi_0, t)$; not one-to-one for {res.t_q_min:.3f} < t < {res.t_q_max:.3f}",
                 fontsize=9)
    return fig, res


def plot_fig3b(t_eval=None, z_q: float = Z_Q, a_after: float = 2.0, **kwargs) -> tuple[Figure, DragMoments]:
    """Fig. 3b: mean and standard deviation of xi' against t (quadrature lines, Monte Carlo with CI).

    Keyword arguments go to :func:`drag_change_moments`. Returns the Figure and :class:`DragMoments`.
    """
    from matplotlib.figure import Figure

    if t_eval is None:
        t_eval = np.linspace(0.0, 4.0, 81)
    mom = drag_change_moments(t_eval, z_q, a_after, **kwargs)
    fig = Figure(figsize=(7, 4.3), layout="constrained")
    ax = fig.add_subplot()
    ax.plot(mom.t, mom.mean, "C0", label="mean $m_{\\dot\\xi}$ (Gauss-Legendre)")
    ax.plot(mom.t, mom.std, "C1", label="std $\\sigma_{\\dot\\xi}$ (Gauss-Legendre)")
    sub = slice(None, None, max(1, mom.t.size // 20))
    for val, ci, c in ((mom.mc_mean, mom.mc_mean_ci, "C0"), (mom.mc_std, mom.mc_std_ci, "C1")):
        ax.errorbar(mom.t[sub], val[sub], yerr=np.abs(ci[sub].T - val[sub]), fmt="o", ms=3, color=c,
                    mfc="none", capsize=2)
    ax.plot([], [], "ko", mfc="none", ms=3,
            label=f"Monte Carlo, {mom.n_mc:.0e} draws, {100 * mom.confidence:g}% CI")
    ax.axhline(1.0 / a_after, color="k", lw=0.6, ls="--", label=f"limit speed {1 / a_after:g}")
    ax.set_xlabel("t  [V/g]")
    ax.set_ylabel("$\\dot\\xi$ statistics  [V]")
    ax.set_title(f"Fig. 3b  Falling weight, drag change at $z_q = {z_q:g}$: mean and standard deviation "
                 "of $\\dot\\xi$ ($P_0 = 1$ on [0, 1])", fontsize=9)
    ax.legend(fontsize=7)
    return fig, mom
