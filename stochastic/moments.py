"""Mean and standard deviation of theta at altitude levels (the paper's Eq. 21 fallback; Figs. 5b,
6b, and the wind sweep), by Gauss-Jacobi quadrature of the beta law and by Monte Carlo.

For large perturbations the map theta0 -> theta(z1) varies sharply over small ranges of theta0, and
a Gauss rule of fixed order misses it. :func:`theta_moments` therefore doubles the number of
Gauss-Jacobi nodes until two successive rules agree to ``tol`` at every level; past
``max_nodes`` it falls back to a composite Gauss-Legendre rule on 2^m panels with the beta density
as a factor of the integrand, doubling the panels, and reports whether and how well it converged.
Trajectories that fail before a level (the unstable case, large perturbations) are left out of that
level's moments and counted in ``n_failed``; the moments are then those of the surviving
parachutes (weights renormalised), which the result says.
"""

from __future__ import annotations

import dataclasses

import math

import numpy as np
from scipy import stats

from parachute_env import GlideParams
from parachute_env.dynamics import THETA, _check_params, initial_state
from parachute_env.simulate import DEFAULT_THETA_LIMIT, cross_levels

from .beta import BetaLaw
from .density import check_levels, make_law, start_height
from parachute_env._validate import whole_number

__all__ = ["ThetaMoments", "theta_moments", "moments_from_rollouts"]


@dataclasses.dataclass
class ThetaMoments:
    """levels (K,), mean (K,), std (K,) of theta [rad]; n_failed (K,) trajectories left out at each
    level; for quadrature: converged, error (estimate, max of |d mean|, |d std| between the last two
    rules; inf when only one rule ran), n_nodes (of the last rule), rule, n_trajectories (every
    rule's together); for Monte Carlo: n_samples and 95 % intervals mean_ci, std_ci (K, 2)."""

    levels: np.ndarray
    mean: np.ndarray
    std: np.ndarray
    n_failed: np.ndarray
    method: str
    converged: bool = True
    error: float = 0.0
    n_nodes: int = 0
    rule: str = ""
    n_samples: int = 0
    n_trajectories: int = 0
    mean_ci: np.ndarray | None = None
    std_ci: np.ndarray | None = None


def _theta_at(theta0, levels, params, wind, dt, theta_limit):
    cr = cross_levels(initial_state(theta0, params), levels, params, wind, dt=dt, fields=(THETA,),
                      theta_limit=theta_limit)
    return cr.x[..., 0]  # NaN where a level was not reached


def _weighted(theta, w):
    """Mean and std over the finite entries of each column, weights renormalised."""
    ok = np.isfinite(theta)
    W = np.where(ok, w[:, None], 0.0)
    tot = W.sum(axis=0)
    th = np.where(ok, theta, 0.0)
    with np.errstate(invalid="ignore", divide="ignore"):
        mean = (W * th).sum(axis=0) / tot
        var = (W * (th - mean) ** 2).sum(axis=0) / tot
    return mean, np.sqrt(np.maximum(var, 0.0)), (~ok).sum(axis=0)


def _composite_rule(law: BetaLaw, panels: int, order: int = 8):
    """Composite Gauss-Legendre nodes on [lo, hi] with weights w_k = pdf(x_k) * h_k."""
    u, wu = np.polynomial.legendre.leggauss(order)
    edges = np.linspace(law.lo, law.hi, panels + 1)
    half = 0.5 * np.diff(edges)
    mid = 0.5 * (edges[1:] + edges[:-1])
    x = (mid[:, None] + half[:, None] * u[None, :]).ravel()
    w = (half[:, None] * wu[None, :]).ravel() * law.pdf(x)
    return x, w / w.sum()


def theta_moments(z_levels, theta0_range, a, b, params: GlideParams | None = None, wind=None,
                  method: str = "quadrature", *, tol: float = 1e-4, max_nodes: int = 256,
                  max_points: int = 16384, n_samples: int = 100_000, seed: int = 0, dt: float = 0.05,
                  z_ground: float = 60.0, theta_limit: float = DEFAULT_THETA_LIMIT) -> ThetaMoments:
    """Mean and standard deviation of theta at each level z1 for theta0 ~ the paper's beta law.

    Parameters
    ----------
    method : "quadrature" (Gauss-Jacobi, refined; see the module docstring) or "monte_carlo"
    tol : float
        Quadrature: largest change of any mean or std [rad] between two successive rules.
    max_nodes, max_points : int
        Quadrature: the Gauss-Jacobi orders tried (8, 16, ... max_nodes), then the composite rule
        up to max_points nodes.
    n_samples, seed : Monte Carlo draws through ``numpy.random.default_rng(seed)``.
    theta_limit : float
        |theta| at which a trajectory counts as failed (default 89 deg: the Euler-angle singularity);
        a lower value models an attitude envelope.
    """
    if method not in ("quadrature", "monte_carlo"):
        raise ValueError(f"method must be 'quadrature' or 'monte_carlo', got {method!r}")
    params = _check_params(params)
    law = make_law(theta0_range, a, b)
    z_start = start_height(law, params)
    levels = check_levels(z_levels, z_start, z_ground)
    if not np.isfinite(tol) or tol <= 0:
        raise ValueError(f"tol must be finite and > 0, got {tol}")

    if method == "monte_carlo":
        whole_number("n_samples", n_samples, 2)
        rng = np.random.default_rng(seed)
        theta = _theta_at(law.sample(int(n_samples), rng), levels, params, wind, dt, theta_limit)
        return moments_from_rollouts(theta, levels)

    whole_number("max_nodes", max_nodes, 8)
    whole_number("max_points", max_points, 8)
    prev = None
    n = 8
    rule = "gauss-jacobi"
    err = math.inf
    spent = 0
    while True:
        if rule == "gauss-jacobi":
            x, w = law.gauss_jacobi(n)
        else:
            x, w = _composite_rule(law, n // 8)
        mean, std, failed = _weighted(_theta_at(x, levels, params, wind, dt, theta_limit), w)
        spent += x.size
        if prev is not None:
            err = float(np.nanmax(np.abs(np.concatenate([mean - prev[0], std - prev[1]]))))
            if err < tol:
                return ThetaMoments(levels, mean, std, failed, "quadrature", True, err, n, rule,
                                    n_trajectories=spent)
        prev = (mean, std)
        if rule == "gauss-jacobi" and n >= max_nodes:
            # A sharp map: panels resolve it where a single high-order rule oscillates.
            # Its first rule has 64 nodes (8 panels of 8), or fewer within max_points.
            rule, n, prev, err = "composite-gauss-legendre", min(64, 8 * (int(max_points) // 8)), None, math.inf
            continue
        if rule != "gauss-jacobi" and n >= max_points:
            return ThetaMoments(levels, mean, std, failed, "quadrature", False, err, n, rule, n_trajectories=spent)
        n *= 2


def moments_from_rollouts(theta_at_levels, levels, confidence: float = 0.95) -> ThetaMoments:
    """Monte Carlo moments of recorded rollouts (M, K) (NaN: failed before that level), with
    normal-theory intervals: mean +/- z s / sqrt(n), std +/- z sqrt(m4 - s^4) / (2 s sqrt(n))."""
    theta = np.asarray(theta_at_levels, dtype=float)
    levels = np.asarray(levels, dtype=float)
    if theta.ndim != 2 or theta.shape[1] != levels.size:
        raise ValueError(f"theta_at_levels must have shape (M, {levels.size}), got {theta.shape}")
    M = theta.shape[0]
    mean, std, failed = _weighted(theta, np.ones(M))
    n = M - failed
    zq = stats.norm.ppf(0.5 + confidence / 2)
    with np.errstate(invalid="ignore", divide="ignore"):
        m4 = np.nanmean((theta - mean) ** 4, axis=0)
        se_mean = std / np.sqrt(n)
        se_std = np.sqrt(np.maximum(m4 - std**4, 0.0)) / (2 * std * np.sqrt(n))
    return ThetaMoments(levels, mean, std, failed, "monte_carlo", n_samples=M,
                        mean_ci=np.stack([mean - zq * se_mean, mean + zq * se_mean], -1),
                        std_ci=np.stack([std - zq * se_std, std + zq * se_std], -1))
