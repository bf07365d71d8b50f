"""The density of the pitch angle theta at altitude levels z1 (paper Sec. IV-V, Figs. 4, 7).

theta0 = lo + (hi - lo) s with s ~ Beta(a + 1, b + 1) (:class:`stochastic.beta.BetaLaw`); every
other initial value is Eq. 22's. Three methods, each giving the probability of theta falling in
each bin of a common grid per level (``mass``), and the bin-averaged density (``density``):

* ``"exact"``: the change of variables for the one-parameter family, P(theta) = sum over branches
  of P0(theta0) / |d theta / d theta0|, in its integrated form: the bin masses are the P0-measure
  of {theta0 : theta(z; theta0) in bin} (:func:`exact_cdf`), from theta at each level's crossing on
  a fine theta0 grid (compiled :func:`parachute_env.simulate.cross_levels`, ``n_theta0`` = 801
  points), so branches where the map folds are summed automatically and no derivative is needed.
  (:func:`stochastic.flow.tangent_map` gives d theta / d theta0 itself, by complex step.)
* ``"liouville"``: the paper's deterministic-stochastic method, faithfully (Eqs. 16-20):
  P_n = P0 J / integral P0 J d theta with J from the augmented system (X, J). Its J is the Jacobian
  of the whole 11-state flow, not 1 / |d theta / d theta0|: for the parachute the two differ (see
  the report); for the falling sphere they coincide.
* ``"monte_carlo"``: theta0 drawn from the law (seeded Generator), batch descents through the
  levels (:func:`parachute_env.simulate.cross_levels`), a histogram.

``folded[k]`` is True where theta(z_k; theta0) is not monotone in theta0 (d theta / d theta0
changes sign): there the paper's method has no J to speak of, and the exact density has
integrable 1/sqrt peaks at the fold images.
"""

from __future__ import annotations

import dataclasses
import math

import numpy as np

from parachute_env import GlideParams, check_params
from parachute_env.dynamics import THETA, initial_state
from parachute_env.simulate import check_array_bytes, cross_levels
from parachute_env.results import Result
from parachute_env.validate import generator, renamed, whole_number

from .beta import BetaLaw
from .flow import liouville_map

__all__ = ["ThetaDensity", "theta_density", "total_variation", "kolmogorov_smirnov", "make_law", "check_levels"]

METHODS = ("exact", "liouville", "monte_carlo")


def make_law(theta0_range, a, b) -> BetaLaw:
    """The beta law of theta0, with argument-naming errors."""
    try:
        lo, hi = theta0_range
    except (TypeError, ValueError):
        raise ValueError(f"theta0_range must be a pair (lo, hi) in radians, got {theta0_range!r}") from None
    for name, v in (("theta0_range", lo), ("theta0_range", hi)):
        if not isinstance(v, (int, float, np.integer, np.floating)) or not math.isfinite(float(v)):
            raise ValueError(f"{name} must hold two finite numbers, got {theta0_range!r}")
    if not float(lo) < float(hi):
        raise ValueError(f"theta0_range must be increasing (lo < hi), got {theta0_range!r}")
    if max(abs(float(lo)), abs(float(hi))) >= math.pi / 2:
        raise ValueError(f"theta0_range must lie inside (-pi/2, pi/2), got {theta0_range!r}")
    return BetaLaw(a, b, float(lo), float(hi))  # which checks a and b


def start_height(law: BetaLaw, params) -> float:
    """Lowest start z1 = e cos(theta0) of Eq. 22 over the law's interval (z1 grows downward): at
    the theta0 of least |theta0|, which is 0 when the interval straddles it."""
    return float(initial_state(np.array([np.clip(0.0, law.lo, law.hi)]), params)[0, 5])


def check_levels(levels, z_start: float, z_ground: float) -> np.ndarray:
    lv = np.atleast_1d(np.asarray(levels, dtype=float))
    if lv.ndim != 1 or lv.size == 0 or not np.all(np.isfinite(lv)):
        raise ValueError(f"levels must be a non-empty 1-D array of finite values, got {levels!r}")
    if np.any(np.diff(lv) <= 0):
        raise ValueError("levels must be strictly increasing (z1 grows downward)")
    if lv[0] <= z_start:
        raise ValueError(f"levels must lie below the start (z1 > {z_start:.4f}); {lv[0]} is above it")
    if lv[-1] > z_ground:
        raise ValueError(f"levels must not lie below the ground z1 = {z_ground}; got {lv[-1]}")
    return lv


def law_and_levels(levels, theta0_range, a, b, params, z_ground: float) -> tuple[GlideParams, BetaLaw, np.ndarray]:
    """The checks every analysis of theta at levels begins with: the model parameters
    (:func:`parachute_env.check_params`), the beta law of theta0 (:func:`make_law`) and the levels,
    strictly increasing between the law's lowest start (:func:`start_height`) and ``z_ground``
    (:func:`check_levels`)."""
    params = check_params(params)
    law = make_law(theta0_range, a, b)
    return params, law, check_levels(levels, start_height(law, params), z_ground)


@dataclasses.dataclass(frozen=True)
class ThetaDensity(Result):
    """Density of theta at each level: bins ``edges[k]`` (n+1,), probabilities ``mass[k]`` (n,),
    ``theta[k]`` the bin centres and ``density[k]`` = mass / width (radians^-1).

    ``n_failed``: trajectories that failed before the last level (left out, counted)."""

    levels: np.ndarray
    method: str
    edges: list
    mass: list
    folded: np.ndarray
    n_failed: int
    law: BetaLaw
    n_samples: int = 0
    extra: dict = dataclasses.field(default_factory=dict)

    @property
    def theta(self) -> list:
        return [0.5 * (e[1:] + e[:-1]) for e in self.edges]

    @property
    def density(self) -> list:
        return [m / np.diff(e) for m, e in zip(self.mass, self.edges)]


def total_variation(p, q) -> float:
    """Total variation distance of two probability arrays on the same bins, 0.5 sum |p - q|."""
    p, q = np.asarray(p, dtype=float), np.asarray(q, dtype=float)
    if p.shape != q.shape:
        raise ValueError(f"p and q must have one shape, got {p.shape} and {q.shape}")
    return float(0.5 * np.abs(p - q).sum())


def mc_total_variation_floor(p, n: int) -> float:
    """Expected total variation of an n-draw histogram from its own bin probabilities p:
    sum_k sqrt(p_k (1 - p_k) / (2 pi n)) (E|N(0, s^2)| = s sqrt(2/pi), halved)."""
    p = np.clip(np.asarray(p, dtype=float), 0.0, 1.0)
    return float(np.sum(np.sqrt(p * (1.0 - p) / (2.0 * math.pi * n))))


def kolmogorov_smirnov(p: np.ndarray, q: np.ndarray) -> float:
    """Largest difference of the two cumulative distributions at the bin edges."""
    return float(np.max(np.abs(np.cumsum(p) - np.cumsum(q))))


# --- the exact change of variables --------------------------------------------------------------

def exact_cdf(theta0: np.ndarray, theta: np.ndarray, law: BetaLaw, c: np.ndarray) -> np.ndarray:
    """P(theta <= c) for the map sampled at ascending theta0 (piecewise linear between samples,
    the samples fine enough that the map is monotone inside a cell): the law's measure of
    {theta0 : theta(theta0) <= c}, summed over the cells, so folds need no special case."""
    c = np.asarray(c, dtype=float)
    y0, y1 = theta[:-1, None], theta[1:, None]
    a0, a1 = theta0[:-1, None], theta0[1:, None]
    dy = y1 - y0
    frac = np.where(dy != 0, (c[None, :] - y0) / np.where(dy != 0, dy, 1.0), np.where(y0 <= c, 1.0, 0.0))
    frac = np.clip(frac, 0.0, 1.0)
    split = a0 + frac * (a1 - a0)
    F0, F1 = law.cdf(a0), law.cdf(a1)
    Fs = law.cdf(split)
    # Rising cell: theta <= c on [a0, split]; falling cell: on [split, a1].
    below = np.where(dy >= 0, Fs - F0, F1 - Fs)
    total = below.sum(axis=0)
    # Mass of the law outside the sampled range counts where theta there would be (none: the
    # samples span [lo, hi]).
    return total


def _edges(values: np.ndarray, n_bins: int) -> np.ndarray:
    lo, hi = np.nanmin(values), np.nanmax(values)
    pad = 0.02 * max(hi - lo, 1e-12)
    return np.linspace(lo - pad, hi + pad, n_bins + 1)


def _check_edges(k: int, e) -> np.ndarray:
    """Bin edges of level k: at least two finite real values, strictly increasing (else bins of
    negative width give negative masses, and NaN edges NaN ones)."""
    e = np.asarray(e)
    if e.ndim != 1 or e.size < 2 or not np.isrealobj(e) or e.dtype == bool or not np.issubdtype(e.dtype, np.number):
        raise ValueError(f"edges[{k}] must be a 1-D array of at least 2 real numbers, got {e!r}")
    e = e.astype(np.float64)
    if not np.all(np.isfinite(e)):
        raise ValueError(f"edges[{k}] must be finite, got {e}")
    if not np.all(np.diff(e) > 0):
        raise ValueError(f"edges[{k}] must be strictly increasing, got {e}")
    return e


@renamed(z_levels="levels")
def theta_density(levels, theta0_range, a, b, params: GlideParams | None = None, wind=None,
                  method: str = "exact", *, n_theta0: int = 801, n_samples: int = 1_000_000, seed=0,
                  n_bins: int = 80, edges=None, dt: float = 0.05, z_ground: float = 60.0,
                  rollouts=None, rollout_pdf=None) -> ThetaDensity:
    """Density of theta at each altitude level z1 for theta0 ~ the paper's beta law on theta0_range.

    Parameters
    ----------
    levels : array_like (K,)
        Increasing levels z1 (nondimensional, z1 down) between the start and ``z_ground``.
    theta0_range : (lo, hi)
        Interval of theta0 in radians.
    a, b : float
        Exponents of P0 ~ s^a (1 - s)^b, i.e. s ~ Beta(a + 1, b + 1) (paper: a = b = 2; a = 1, b = 3).
    method : "exact", "liouville" or "monte_carlo"
    n_theta0 : int
        theta0 samples of the deterministic methods (exact: the map and its tangent; liouville:
        the paper's "finite number of initial values").
    n_samples, seed : Monte Carlo draws from ``seed`` (an int, a SeedSequence or a Generator).
    edges : list of K arrays, optional
        Bin edges per level (default: ``n_bins`` bins spanning the values at that level), so that
        several methods can be compared on the same bins.
    rollouts : (theta0, theta_at_levels), optional
        Recorded rollouts from any source: theta0 (M,) and theta at the K levels (M, K), NaN where a
        rollout failed. "monte_carlo" histograms them as they are; "exact" uses them as the sampled
        map (sorted by theta0, d theta / d theta0 by finite differences).
    rollout_pdf : callable, optional
        Density of the law the rollouts' theta0 were drawn from, when it is not the beta law:
        the Monte Carlo histogram is then importance-weighted by P0 / rollout_pdf (self-normalised),
        so one set of rollouts (say uniform theta0) serves several beta laws.
    """
    if method not in METHODS:
        raise ValueError(f"method must be one of {METHODS}, got {method!r}")
    params, law, levels = law_and_levels(levels, theta0_range, a, b, params, z_ground)
    K = levels.size
    for name, v in (("n_theta0", n_theta0), ("n_samples", n_samples), ("n_bins", n_bins)):
        whole_number(name, v, 2)
        # a trajectory's state and theta at every level (theta0 samples, draws; bins per level)
        check_array_bytes(name, (int(v), K + 11) if name != "n_bins" else (K, int(v)))
    if edges is not None:
        if len(edges) != K:
            raise ValueError(f"edges must hold one array per level ({K}), got {len(edges)}")
        edges = [_check_edges(k, e) for k, e in enumerate(edges)]
    extra: dict = {}

    if rollouts is not None:
        th0, thz = (np.asarray(r, dtype=float) for r in rollouts)
        if th0.ndim != 1 or thz.shape != (th0.size, K):
            raise ValueError(f"rollouts must be (theta0 (M,), theta (M, {K})), got {th0.shape}, {thz.shape}")
        if method == "liouville":
            raise ValueError("the Liouville method integrates its own augmented system; rollouts cannot feed it")
        failed = ~np.all(np.isfinite(thz), axis=1)
        n_failed = int(failed.sum())
        if rollout_pdf is not None:
            q = np.asarray(rollout_pdf(th0), dtype=float)
            if np.any(~np.isfinite(q)) or np.any(q <= 0):
                raise ValueError("rollout_pdf must be finite and > 0 at every rollout's theta0")
            weights = law.pdf(th0) / q
            extra["weights_total"] = float(weights.sum())
            weights = weights[~failed]
        th0, thz = th0[~failed], thz[~failed]
    else:
        n_failed = 0

    if method == "monte_carlo":
        if rollouts is None:
            th0 = law.sample(int(n_samples), generator("seed", seed))
            cr = cross_levels(initial_state(th0, params), levels, params, wind, dt=dt, fields=(THETA,))
            thz = cr.x[..., 0]
            n_failed = cr.n_failed
            thz = thz[cr.ok]
        edges = edges if edges is not None else [_edges(thz[:, k], n_bins) for k in range(K)]
        n = thz.shape[0] + n_failed
        # Probabilities over all draws: a failed draw belongs to no bin (its mass is n_failed / n).
        if rollouts is not None and rollout_pdf is not None:
            mass = [np.histogram(thz[:, k], bins=edges[k], weights=weights)[0] / extra["weights_total"]
                    for k in range(K)]
            extra["effective_samples"] = float(weights.sum() ** 2 / np.sum(weights**2))
        else:
            mass = [np.histogram(thz[:, k], bins=edges[k])[0] / n for k in range(K)]
        # Fold detection from samples: sort by theta0 and look for a change of direction.
        # Samples carry no derivative: fold detection belongs to the deterministic methods.
        folded = np.zeros(K, dtype=bool)
        return ThetaDensity(levels, method, list(edges), mass, folded, n_failed, law, n_samples=n, extra=extra)

    if method == "exact":
        if rollouts is None:
            # Gauss-Chebyshev-like clustering is not needed: the law vanishes at the ends for a, b > 0.
            th0 = np.linspace(law.lo, law.hi, int(n_theta0))
            cr = cross_levels(initial_state(th0, params), levels, params, wind, dt=dt, fields=(THETA,))
            n_failed = cr.n_failed
            thz, th0 = cr.x[cr.ok, :, 0], th0[cr.ok]
        else:
            order = np.argsort(th0)
            th0, thz = th0[order], thz[order]
        # The masses need theta alone (exact_cdf); the slope only flags the folds.
        dth = np.gradient(thz, th0, axis=0)
        folded = np.array([np.any(dth[:, k] > 0) and np.any(dth[:, k] < 0) for k in range(K)])
        edges = edges if edges is not None else [_edges(thz[:, k], n_bins) for k in range(K)]
        mass = []
        for k in range(K):
            F = exact_cdf(th0, thz[:, k], law, edges[k])
            mass.append(np.diff(F))
        extra.update(theta0=th0, theta=thz, dtheta_dtheta0=dth)
        return ThetaDensity(levels, method, list(edges), mass, folded, n_failed, law, extra=extra)

    # The paper's method: P_n = P0(theta0) J, normalised by quadrature over theta at the level.
    th0 = np.linspace(law.lo, law.hi, int(n_theta0))
    lm = liouville_map(th0, levels, params, wind, dt=dt)
    n_failed = lm.n_failed
    th0, thz, J = th0[lm.ok], lm.theta[lm.ok], lm.jac[lm.ok]
    tm_sign = np.diff(thz, axis=0)
    folded = np.array([np.any(tm_sign[:, k] > 0) and np.any(tm_sign[:, k] < 0) for k in range(K)])
    edges = edges if edges is not None else [_edges(thz[:, k], n_bins) for k in range(K)]
    mass = []
    for k in range(K):
        order = np.argsort(thz[:, k])
        x = thz[order, k]
        p = law.pdf(th0[order]) * J[order, k]
        norm = np.trapezoid(p, x)
        pn = p / norm if norm > 0 else np.zeros_like(p)
        # Bin masses of the piecewise-linear P_n(theta) (zero outside the sampled theta range).
        grid = np.union1d(x, edges[k])
        dens = np.interp(grid, x, pn, left=0.0, right=0.0)
        cum = np.concatenate([[0.0], np.cumsum(0.5 * (dens[1:] + dens[:-1]) * np.diff(grid))])
        mass.append(np.diff(np.interp(edges[k], grid, cum)))
    extra.update(theta0=th0, theta=thz, J=J)
    return ThetaDensity(levels, "liouville", list(edges), mass, folded, n_failed, law, extra=extra)
