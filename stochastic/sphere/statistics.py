"""The falling sphere's statistics (paper Sec. III, Eqs. 18-19, 21): the density of xi'(t) by
Liouville's method and the exact change of variables, Monte Carlo speeds and the distances that
judge a density, where the drag-change map folds, and the mean and standard deviation of Fig. 3b."""

from __future__ import annotations

import dataclasses
import math
from itertools import pairwise

import numpy as np
from scipy import special

from parachute_env.results import Result
from parachute_env.validate import finite_real, generator, renamed, whole_number

from ..beta import BetaLaw
from ..density import mc_total_variation_floor, total_variation
from .model import FIG2A_LAW, Z_Q, _check_drag, _drag_change, _flow, _law, _times, integrate_augmented

__all__ = ["SphereDensity", "density", "monte_carlo_speeds", "Distances", "density_distances", "FoldReport",
           "fold_points", "is_monotone", "DragMoments", "drag_change_moments"]

# --------------------------------------------------------------------------------------------
# densities of xi'(t) (Eqs. 18-19)
# --------------------------------------------------------------------------------------------
@dataclasses.dataclass(frozen=True)
class SphereDensity(Result):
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


@renamed(t="times")
def density(times, law: BetaLaw = FIG2A_LAW, *, method: str = "liouville", integrator: str = "closed_form",
            n_points: int = 2001, a: float = 1.0, dt: float = 1e-3) -> SphereDensity:
    """P_n(xi', t) of Eqs. (18-19) for xi'_0 ~ ``law``, with constant drag factor a.

    Parameters
    ----------
    times : array_like, shape (T,) or scalar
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
    t = _times("times", times)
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


@renamed(t="times", n="n_samples", rng="seed")
def monte_carlo_speeds(times, law: BetaLaw, n_samples: int, *, seed, a: float = 1.0) -> np.ndarray:
    """xi'(t) at ``times`` for ``n_samples`` draws of xi'_0 ~ law from ``seed`` (an int, a
    SeedSequence or a Generator), each from the closed form: shape (T, n_samples)."""
    t = _times("times", times)
    law = _law("law", law)
    a = finite_real("a", a, positive=True)
    n = whole_number("n_samples", n_samples)
    v0 = law.sample(n, generator("seed", seed))
    return _flow(v0[None, :], t[:, None], a)[1]


@dataclasses.dataclass(frozen=True)
class Distances(Result):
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


@dataclasses.dataclass(frozen=True)
class FoldReport(Result):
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


@renamed(t_eval="times")
def fold_points(times, z_q: float = Z_Q, a_after: float = 2.0, a_before: float = 1.0,
                v0_range: tuple[float, float] = (0.0, 1.0), n_grid: int = 4001) -> FoldReport:
    """Detect where d xi'/d xi'_0 changes sign on a xi'_0 grid, at each time (Fig. 3a).

    The analytic derivative of :func:`drag_change` is used (no finite differences, which would
    mistake round-off for folds where xi' ~ 0.5 + 1e-9 at large t); a sign change between two grid
    points is then bisected on the derivative itself.

    Parameters
    ----------
    times : array_like, shape (T,)
        Non-decreasing times >= 0, V/g.
    z_q, a_after, a_before
        As :func:`drag_change`.
    v0_range : (float, float)
        The xi'_0 interval, 0 <= lo < hi.
    n_grid : int
        Grid points, >= 3.
    """
    t_eval = _times("times", times)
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


@renamed(t_eval="times")
def is_monotone(times, **kwargs) -> np.ndarray:
    """True at each time where xi'_0 -> xi'(t) of Fig. 3 is one-to-one (see :func:`fold_points`)."""
    return fold_points(times, **kwargs).monotone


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
class DragMoments(Result):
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
        Monte Carlo estimates from ``n_samples`` seeded draws, V.
    mc_mean_ci, mc_std_ci : ndarray, shape (T, 2)
        Their ``confidence`` intervals (normal approximation; for the std the delta method with the
        sample fourth central moment).
    n_samples : int
        (``n_mc`` is the same.)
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
    n_samples: int
    confidence: float

    @property
    def n_mc(self) -> int:
        """``n_samples`` (the name before the one convention)."""
        return self.n_samples


@renamed(t_eval="times", n_mc="n_samples", rng="seed")
def drag_change_moments(times, z_q: float = Z_Q, a_after: float = 2.0, a_before: float = 1.0,
                        v0_range: tuple[float, float] = (0.0, 1.0), *, tol: float = 1e-12, n_start: int = 8,
                        n_max: int = 4096, n_samples: int = 200_000, seed=0,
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
    times : array_like, shape (T,)
        Non-decreasing times >= 0, V/g.
    z_q, a_after, a_before
        As :func:`drag_change`.
    v0_range : (float, float)
        Interval of the uniform law of xi'_0 (paper: P0 = 1 on [0, 1]).
    tol : float
        Absolute convergence tolerance on mean and std, V, > 0.
    n_start, n_max : int
        First and largest Gauss-Legendre node counts per piece.
    n_samples : int
        Monte Carlo draws, >= 2.
    seed : int >= 0, numpy.random.SeedSequence or numpy.random.Generator
        The seeded generator (or its seed) for the Monte Carlo draws
        (:func:`parachute_env.validate.generator`).
    confidence : float
        Level of the Monte Carlo intervals, in (0, 1).

    Returns
    -------
    DragMoments
    """
    t_eval = _times("times", times)
    z_q, a1, a2 = _check_drag(z_q, a_before, a_after)
    lo, hi = _range("v0_range", v0_range)
    tol = finite_real("tol", tol, positive=True)
    n_start = whole_number("n_start", n_start)
    n_max = whole_number("n_max", n_max, n_start)
    n_mc = whole_number("n_samples", n_samples, 2)
    rng = generator("seed", seed)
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
