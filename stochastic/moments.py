"""Mean and standard deviation of theta at altitude levels (the paper's Eq. 21 fallback; Figs. 5b,
6b, and the wind sweep), by adaptive quadrature of the beta law, by scrambled Sobol points and by
Monte Carlo.

theta0 ~ the paper's beta law P0 on [lo, hi] (:class:`stochastic.beta.BetaLaw`); for each level z1
the moments are those of theta(z1; theta0) over the parachutes that reach z1 (below).

``method="quadrature"`` (the default) integrates, for every level at once, the three integrals

    I0 = int P0 ok,   I1 = int P0 ok theta,   I2 = int P0 ok theta^2

(ok = 1 where the trajectory from theta0 reaches z1, 0 where it failed before), and returns
mean = I1 / I0 and std = sqrt(I2 / I0 - mean^2). For large perturbations the map theta0 ->
theta(z1) is smooth over most of the interval but has a few near-jumps (for theta0 in [0, 60 deg],
C_Nalpha = 0.552: swings of 10 to 25 deg within ~1e-5 deg near theta0 = 18.54, 24.99, 27.62, 28.90
and 29.58 deg), which no single Gauss rule resolves. The quadrature is therefore global
adaptive, like QUADPACK's QAG: panels of [lo, hi], each integrated by the nested 7-point Gauss /
15-point Kronrod pair with P0 as a factor of the integrand; |K15 - G7| is the panel's error
estimate (of each of the 3K integrals), propagated to the means and standard deviations to first
order; the panels whose estimates are largest are bisected, as many per round as it takes to bring
the sum of the others under half of ``tol``, and all their new nodes go down in one batch descent
(:func:`parachute_env.simulate.cross_levels`). Every trajectory is integrated once: a panel's 15
nodes when it is made (a bisected panel's nodes leave the estimate, since Kronrod nodes do not
nest under bisection, but stay counted in ``n_trajectories``). It stops when the estimated error
of the returned means and standard deviations (the sum of the panels' estimates, max over levels)
is below ``tol``, or when the next round would exceed ``max_points`` trajectories. The estimate is
an upper bound in practice: on smooth panels |K15 - G7| is the error of G7, far larger than K15's.
For the case above (a = b = 2, z1 = 10, 20, 40, 60) the default tol = 1e-5 rad takes 1,695
trajectories in 15 rounds and lands 1.3e-4 deg from a dense reference (error estimate 5.0e-4 deg),
where the doubling scheme this replaced (Gauss-Jacobi orders 8 ... 256, then composite rules, each
rule's trajectories thrown away) ran 33,208 for 8.8e-4 deg and scrambled Sobol points need 65,536
for 7e-4 deg (``scripts/bench_moments.py``).

When a or b is not a whole number P0 is not smooth at an end of the interval, where Kronrod
panels converge slowly; there a Gauss-Jacobi fast path (P0 as the weight of the rule, exact for
it) is tried first: 8, 16, ... ``max_nodes`` nodes, returned when two successive rules agree to
``tol`` (its ``error`` is that difference, the error of the coarser rule, which bounds the finer
one's when the rules converge) and no trajectory failed. For whole a, b P0 is a polynomial and one
Kronrod panel already integrates a smooth map to ~1e-12 deg with 15 trajectories.

``method="sobol"`` is randomised quasi-Monte Carlo: ``replicates`` independent scramblings of
the Sobol sequence (:class:`scipy.stats.qmc.Sobol`), n_samples / replicates points each, mapped
to theta0 by the law's inverse CDF; the moments are those of all points together and ``error`` is
the largest Student-t 95 % half-width t(0.975, R - 1) s_R / sqrt(R), s_R the standard deviation of
the R replicates' own estimates, also given per level as ``mean_ci`` and ``std_ci``.

``method="monte_carlo"``: independent draws; normal-theory 95 % intervals (:func:`moments_from_rollouts`).

Trajectories that fail before a level (the unstable case, large perturbations; NaN theta) are left
out of that level's moments, which are those of the surviving parachutes (weights renormalised).
``failed_fraction`` is the probability under P0 of failing before each level (the quadrature's
estimate of 1 - I0, or the fraction of the points); ``n_failed`` counts the failed nodes of the
final rule (quadrature) or the failed points (Sobol, Monte Carlo).
"""

from __future__ import annotations

import dataclasses
import math

import numpy as np
from scipy import stats
from scipy.stats import qmc

from parachute_env import GlideParams
from parachute_env.dynamics import THETA, initial_state
from parachute_env import simulate as _simulate
from parachute_env.simulate import DEFAULT_THETA_LIMIT, check_array_bytes, cross_levels
from parachute_env.results import Result
from parachute_env.validate import finite_real, generator, renamed, whole_number

from .beta import BetaLaw
from .density import law_and_levels

__all__ = ["ThetaMoments", "theta_moments", "moments_from_rollouts", "METHODS"]

METHODS = ("quadrature", "sobol", "monte_carlo")


@dataclasses.dataclass(frozen=True)
class ThetaMoments(Result):
    """levels (K,), mean (K,), std (K,) of theta [rad] over the parachutes that reach each level.

    error [rad]: estimated error of the returned values, max over levels of |error of the mean| and
    |error of the std| (quadrature: the adaptive estimate; Gauss-Jacobi fast path: the difference to
    the previous rule; Sobol and Monte Carlo: the largest 95 % half-width; inf when nothing could
    be estimated). failed_fraction (K,): the probability under the law of failing before each
    level; n_failed (K,): failed nodes of the final rule, or failed points. converged: error <= tol
    (always True for the sampling methods). n_nodes: nodes of the final estimate (quadrature);
    rule: "adaptive-gauss-kronrod" or "gauss-jacobi" (quadrature), "scrambled-sobol" (Sobol);
    n_trajectories: every trajectory run; n_samples: points (Sobol, Monte Carlo); mean_ci, std_ci
    (K, 2): 95 % intervals (Sobol, Monte Carlo)."""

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
    failed_fraction: np.ndarray | None = None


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


# --------------------------------------------------------------------------------------------
# adaptive Gauss-Kronrod
# --------------------------------------------------------------------------------------------
# QUADPACK's qk15: the 15 Kronrod abscissae on [-1, 1] (x_1, x_3, x_5 and 0 are the 7-point Gauss
# rule's), Kronrod weights, and the Gauss weights on the Gauss nodes.
_XK = np.array([0.991455371120812639206854697526329, 0.949107912342758524526189684047851,
                0.864864423359769072789712788640926, 0.741531185599394439863864773280788,
                0.586087235467691130294144845693013, 0.405845151377397166906606412076961,
                0.207784955007898467600689403773245])
_WK = np.array([0.022935322010529224963732008058970, 0.063092092629978553290700663189204,
                0.104790010322250183839876322541518, 0.140653259715525918745189590510238,
                0.169004726639267902826583426598550, 0.190350578064785409913256402421014,
                0.204432940075298892414161999234649])
_WK0 = 0.209482141084727828012999174891714
_WG = np.array([0.129484966168869693270611432679082, 0.279705391489276667901467771423780,
                0.381830050505118944950369775488975])
_WG0 = 0.417959183673469387755102040816327
GK_NODES = np.concatenate([-_XK, [0.0], _XK[::-1]])
GK_WEIGHTS = np.concatenate([_WK, [_WK0], _WK[::-1]])
G_WEIGHTS = np.zeros(15)
G_WEIGHTS[[1, 3, 5]] = _WG
G_WEIGHTS[7] = _WG0
G_WEIGHTS[[9, 11, 13]] = _WG[::-1]
RULE_SIZE = GK_NODES.size


def _panels(law: BetaLaw, lo, hi, theta_at):
    """One batch descent for the panels [lo_p, hi_p]: their Kronrod estimates (P, 3, K) of
    (int P0 s, int P0 s theta, int P0 s theta^2), |K15 - G7| of each, failed nodes (P, K) and
    the Kronrod estimate of int P0 itself (P,)."""
    c, h = 0.5 * (lo + hi), 0.5 * (hi - lo)
    x = c[:, None] + h[:, None] * GK_NODES
    th = theta_at(x.ravel())
    th = th.reshape(x.shape + th.shape[-1:])  # (P, 15, K)
    ok = np.isfinite(th)
    t = np.where(ok, th, 0.0)
    pdf = law.pdf(x)
    f = pdf[:, :, None, None] * np.stack([ok, ok * t, t * t], axis=2)  # (P, 15, 3, K)
    kron = h[:, None, None] * np.einsum("n,pnjk->pjk", GK_WEIGHTS, f)
    gauss = h[:, None, None] * np.einsum("n,pnjk->pjk", G_WEIGHTS, f)
    return kron, np.abs(kron - gauss), (~ok).sum(axis=1), h * (pdf @ GK_WEIGHTS)


def _propagate(total, err):
    """Moments from the integrals ``total`` (3, K) and each panel's share (P, 2K) of the first-order
    error bound of the means and standard deviations, from the integrals' errors ``err`` (P, 3, K).
    Levels no node reaches contribute nothing (their moments are NaN)."""
    I0, I1, I2 = total
    reached = I0 > 0
    I0 = np.where(reached, I0, 1.0)
    mean = np.where(reached, I1 / I0, np.nan)
    m2 = I2 / I0
    std = np.where(reached, np.sqrt(np.maximum(m2 - np.nan_to_num(mean) ** 2, 0.0)), np.nan)
    mu = np.abs(np.nan_to_num(mean))
    e0, e1, e2 = err[:, 0], err[:, 1], err[:, 2]
    d_mean = (e1 + mu * e0) / I0
    d_var = (e2 + m2 * e0) / I0 + 2.0 * mu * d_mean  # var = I2 / I0 - mean^2
    # |sqrt(v +- dv) - sqrt(v)| <= dv / (sqrt(v) + sqrt(v - dv)) for dv <= v, and <= sqrt(dv).
    DV = d_var.sum(axis=0)
    s = np.nan_to_num(std)
    with np.errstate(invalid="ignore", divide="ignore"):
        DS = np.where(DV <= s**2, DV / (s + np.sqrt(np.maximum(s**2 - DV, 0.0))), np.sqrt(DV))
        share = np.where(DV > 0, DS / DV, 0.0)
    contrib = np.concatenate([d_mean, d_var * share], axis=1)
    contrib[:, np.concatenate([~reached, ~reached])] = 0.0
    return mean, std, contrib


def _adaptive(law: BetaLaw, theta_at, tol: float, budget: int):
    """Global adaptive G7/K15 quadrature (module docstring). Returns mean, std, error, converged,
    panels, trajectories run, failed nodes (K,), failed fraction (K,)."""
    lo, hi = np.array([law.lo]), np.array([law.hi])
    kron, err, nfail, mass = _panels(law, lo, hi, theta_at)
    spent = RULE_SIZE
    tiny = 64 * np.finfo(float).eps * max(abs(law.lo), abs(law.hi), law.width)
    while True:
        mean, std, contrib = _propagate(kron.sum(axis=0), err)
        total = contrib.sum(axis=0)
        error = float(total.max())
        k_max = (budget - spent) // (2 * RULE_SIZE)
        splittable = (hi - lo) > tiny
        if error <= tol or k_max < 1 or not splittable.any():
            break
        # Largest first; as many as it takes to leave the others' sum under tol / 2 everywhere.
        order = np.argsort(-np.where(splittable, contrib.max(axis=1), -1.0))
        order = order[:int(splittable.sum())]
        rest = total - np.cumsum(contrib[order], axis=0)
        enough = np.flatnonzero(rest.max(axis=1) <= 0.5 * tol)
        k = min(int(enough[0]) + 1 if enough.size else order.size, k_max)
        split, keep = order[:k], np.setdiff1d(np.arange(lo.size), order[:k])
        mid = 0.5 * (lo[split] + hi[split])
        new_lo, new_hi = np.concatenate([lo[split], mid]), np.concatenate([mid, hi[split]])
        parts = _panels(law, new_lo, new_hi, theta_at)
        spent += new_lo.size * RULE_SIZE
        lo, hi = np.concatenate([lo[keep], new_lo]), np.concatenate([hi[keep], new_hi])
        kron, err, nfail, mass = (np.concatenate([old[keep], new]) for old, new in
                                  zip((kron, err, nfail, mass), parts))
    total_mass = mass.sum()
    failed_fraction = np.clip(1.0 - kron[:, 0].sum(axis=0) / total_mass, 0.0, 1.0)
    return mean, std, error, error <= tol, lo.size, spent, nfail.sum(axis=0), failed_fraction


def _gauss_jacobi(law: BetaLaw, theta_at, tol: float, max_nodes: int, budget: int):
    """The fast path: Gauss-Jacobi rules of 8, 16, ... <= max_nodes nodes until two successive ones
    agree to ``tol`` with no failed node; (result or None, trajectories run)."""
    prev, n, spent = None, 8, 0
    while n <= max_nodes and spent + n <= budget:
        x, w = law.gauss_jacobi(n)
        theta = theta_at(x)
        spent += n
        if not np.all(np.isfinite(theta)):
            return None, spent  # the survivors' moments jump: the adaptive rule takes over
        mean, std, failed = _weighted(theta, w)
        if prev is not None:
            err = float(max(np.abs(mean - prev[0]).max(), np.abs(std - prev[1]).max()))
            if err <= tol:
                return (mean, std, err, n, failed), spent
        prev, n = (mean, std), 2 * n
    return None, spent


def _sobol_points(n: int, replicates: int, rng: np.random.Generator) -> np.ndarray:
    """(replicates, n / replicates) scrambled Sobol points in [0, 1), one scrambling per row, every
    scrambling drawn from ``rng``."""
    m = n // replicates
    rows = []
    for _ in range(replicates):
        try:
            engine = qmc.Sobol(1, scramble=True, rng=rng)
        except TypeError:  # SciPy < 1.15 calls it seed
            engine = qmc.Sobol(1, scramble=True, seed=rng)
        rows.append(engine.random_base2(int(round(math.log2(m))))[:, 0])
    return np.stack(rows)


def _sobol(law, theta_at, levels, n: int, replicates: int, rng):
    u = _sobol_points(n, replicates, rng)
    # ppf of the frozen beta law: theta0 in [lo, hi] (u = 0 maps to lo).
    theta = theta_at(law.dist.ppf(u.ravel()))  # (n, K), replicate r in rows r m ... (r + 1) m - 1
    m = n // replicates
    mean, std, failed = _weighted(theta, np.ones(n))
    reps = [_weighted(theta[r * m:(r + 1) * m], np.ones(m))[:2] for r in range(replicates)]
    rep_mean = np.array([r[0] for r in reps])
    rep_std = np.array([r[1] for r in reps])
    t = stats.t.ppf(0.975, replicates - 1)
    with np.errstate(invalid="ignore"):
        half_m = t * rep_mean.std(axis=0, ddof=1) / math.sqrt(replicates)
        half_s = t * rep_std.std(axis=0, ddof=1) / math.sqrt(replicates)
    both = np.concatenate([half_m, half_s])
    error = float(np.max(both)) if np.all(np.isfinite(both)) else math.inf
    return ThetaMoments(levels, mean, std, failed, "sobol", True, error, rule="scrambled-sobol", n_samples=n,
                        n_trajectories=n, mean_ci=np.stack([mean - half_m, mean + half_m], -1),
                        std_ci=np.stack([std - half_s, std + half_s], -1), failed_fraction=failed / n)


@renamed(z_levels="levels")
def theta_moments(levels, theta0_range, a, b, params: GlideParams | None = None, wind=None,
                  method: str = "quadrature", *, tol: float = 1e-5, max_nodes: int = 16,
                  max_points: int = 16384, n_samples: int | None = None, replicates: int = 8, seed=0,
                  dt: float = 0.05, z_ground: float = 60.0,
                  theta_limit: float = DEFAULT_THETA_LIMIT) -> ThetaMoments:
    """Mean and standard deviation of theta at each level z1 for theta0 ~ the paper's beta law.

    Parameters
    ----------
    method : "quadrature" (adaptive Gauss-Kronrod; see the module docstring), "sobol" (scrambled
        Sobol points) or "monte_carlo"
    tol : float
        Quadrature: the target [rad] of the estimated error of every returned mean and std
        (default 1e-5 rad = 5.7e-4 deg).
    max_nodes : int
        Quadrature: the largest Gauss-Jacobi rule of the fast path, run only when a or b is not a
        whole number (8, 16, ... max_nodes; 0 or 8 leave it out).
    max_points : int
        Quadrature: the most trajectories run in all (fast path and adaptive rule together); at
        least 15, one Kronrod panel, at most :data:`parachute_env.simulate.MAX_TRAJECTORIES`
        (10^7), so that a call always ends, whatever ``tol``. Past it the result says
        ``converged=False``.
    n_samples : int, optional
        Monte Carlo draws (default 100,000); Sobol points (a power of 2, at least 2 per replicate;
        default 2^14).
    replicates : int
        Sobol: independent scramblings behind the error estimate (a power of 2, at least 2).
    seed : int, numpy.random.SeedSequence or numpy.random.Generator
        Monte Carlo draws and Sobol scramblings, all through ``numpy.random.default_rng(seed)``.
    theta_limit : float
        |theta| at which a trajectory counts as failed (default 89 deg: the Euler-angle singularity);
        a lower value models an attitude envelope.
    """
    if method not in METHODS:
        raise ValueError(f"method must be one of {METHODS}, got {method!r}")
    params, law, levels = law_and_levels(levels, theta0_range, a, b, params, z_ground)
    tol = finite_real("tol", tol, positive=True)

    def theta_at(x):
        return _theta_at(x, levels, params, wind, dt, theta_limit)

    if method == "monte_carlo":
        n = whole_number("n_samples", 100_000 if n_samples is None else n_samples, 2)
        check_array_bytes("n_samples", (n, levels.size + 11), hint=": fewer draws")
        theta = theta_at(law.sample(n, generator("seed", seed)))
        return moments_from_rollouts(theta, levels)
    if method == "sobol":
        R = whole_number("replicates", replicates, 2)
        if R & (R - 1):
            raise ValueError(f"replicates must be a power of 2, got {R}")
        n = whole_number("n_samples", 2**14 if n_samples is None else n_samples, 2 * R)
        if n & (n - 1):
            raise ValueError(f"n_samples must be a power of 2 for method='sobol' (the Sobol points' "
                             f"balance), got {n}; the next one up is {1 << (n - 1).bit_length()}")
        check_array_bytes("n_samples", (n, levels.size + 11), hint=": fewer points")
        return _sobol(law, theta_at, levels, n, R, generator("seed", seed))

    max_nodes = whole_number("max_nodes", max_nodes, 0)
    budget = whole_number("max_points", max_points, RULE_SIZE)
    if budget > _simulate.MAX_TRAJECTORIES:  # the bound on the run time (tol may be unreachable: 1e-300)
        raise ValueError(f"max_points must be <= MAX_TRAJECTORIES = {_simulate.MAX_TRAJECTORIES:.0e} "
                         f"(parachute_env.simulate), got {budget}")
    check_array_bytes("max_points", (budget, levels.size, 3, 2), hint=": fewer points or levels")
    spent = 0
    if max_nodes >= 16 and not (law.a.is_integer() and law.b.is_integer()):
        fast, spent = _gauss_jacobi(law, theta_at, tol, max_nodes, budget - RULE_SIZE)
        if fast is not None:
            mean, std, err, n, failed = fast
            return ThetaMoments(levels, mean, std, failed, "quadrature", True, err, n, "gauss-jacobi",
                                n_trajectories=spent, failed_fraction=np.zeros(levels.size))
    mean, std, err, converged, panels, used, failed, frac = _adaptive(law, theta_at, tol, budget - spent)
    return ThetaMoments(levels, mean, std, failed, "quadrature", bool(converged), err, panels * RULE_SIZE,
                        "adaptive-gauss-kronrod", n_trajectories=spent + used, failed_fraction=frac)


def moments_from_rollouts(theta_at_levels, levels, confidence: float = 0.95) -> ThetaMoments:
    """Monte Carlo moments of recorded rollouts (M, K) (NaN: failed before that level), with
    normal-theory intervals: mean +/- z s / sqrt(n), std +/- z sqrt(m4 - s^4) / (2 s sqrt(n)), n the
    survivors at that level; ``error`` is the largest of these half-widths."""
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
    half = zq * np.concatenate([se_mean, se_std])
    error = float(np.max(half)) if np.all(np.isfinite(half)) else math.inf
    return ThetaMoments(levels, mean, std, failed, "monte_carlo", error=error, n_samples=M, n_trajectories=M,
                        mean_ci=np.stack([mean - zq * se_mean, mean + zq * se_mean], -1),
                        std_ci=np.stack([std - zq * se_std, std + zq * se_std], -1), failed_fraction=failed / M)
