"""Statistics of landing points, one object for every analysis that lands drops (the group drop of
:mod:`stochastic.group`, the footprints of :mod:`stochastic.footprint`): :class:`LandingStatistics`
(mean, covariance, CEP50/90 empirical and Gaussian, the 1-2-3 sigma ellipses), computed from the
points (:func:`landing_statistics`) or, for a streamed footprint, from a histogram and moment sums.

>>> rng = np.random.default_rng(0)
>>> st = landing_statistics(rng.normal(size=4000), rng.normal(size=4000))
>>> st.n_landed, st.n_failed, st.source
(4000, 0, 'samples')
>>> round(gaussian_cep(np.eye(2), 0.5), 4)  # sqrt(2 ln 2) for a unit isotropic Gaussian
1.1774
"""

from __future__ import annotations

import dataclasses
import math
import warnings

import numpy as np
from scipy import optimize

from parachute_env.results import Result
from parachute_env.validate import finite_real, whole_number

__all__ = ["GAUSSIAN_COVERAGE", "SigmaEllipse", "LandingStatistics", "gaussian_cep", "landing_statistics"]

#: Probability that a 2-D Gaussian falls inside its k-sigma ellipse, 1 - exp(-k^2 / 2), k = 1, 2, 3.
GAUSSIAN_COVERAGE = tuple(1.0 - math.exp(-0.5 * k * k) for k in (1, 2, 3))


@dataclasses.dataclass(frozen=True)
class SigmaEllipse(Result):
    """The k-sigma ellipse (x - m)^T C^-1 (x - m) = k^2 of a covariance C.

    ``angle``: of the major axis from +x1 toward +y1, radians in (-pi/2, pi/2]. ``coverage``: the
    fraction of the sample inside; ``coverage_gauss``: 1 - exp(-k^2/2) (39.3, 86.5, 98.9 %).
    """

    k: int
    semi_major: float
    semi_minor: float
    angle: float
    coverage: float
    coverage_gauss: float


@dataclasses.dataclass(frozen=True)
class LandingStatistics(Result):
    """Statistics of the landed drops (failed drops are counted apart, in ``n_failed``).

    Attributes
    ----------
    n_landed, n_failed : int
        ``n`` is ``n_landed``.
    mean : ndarray (2,)
        Mean landing point (x1f, y1f).
    cov : ndarray (2, 2)
        Sample covariance (ddof = 1).
    cep50, cep90 : float
        Radius about the mean point holding 50 / 90 % of the landings (empirical quantiles of the
        distances; from the histogram of a streamed footprint, within ``cep_resolution`` of them).
    cep50_gauss, cep90_gauss : float
        The same radii for a Gaussian with this covariance (:func:`gaussian_cep`).
    ellipses : tuple of SigmaEllipse
        1-, 2- and 3-sigma ellipses with their coverage.
    cep_resolution : float
        Bound on |CEP - empirical CEP|: 0 from the samples, half the bin diagonal from the histogram.
    source : {"samples", "histogram"}

    Fewer than 3 landings (a footprint where almost every drop failed) give NaN statistics.
    :meth:`to_dict` is one flat table row (``mean_x``, ``cov_xy``, ``ellipse2_semi_major``, ...).
    """

    n_landed: int
    n_failed: int
    mean: np.ndarray
    cov: np.ndarray
    cep50: float
    cep90: float
    cep50_gauss: float
    cep90_gauss: float
    ellipses: tuple
    cep_resolution: float
    source: str

    @property
    def n(self) -> int:
        """The number of landings the statistics are of (``n_landed``)."""
        return self.n_landed

    @property
    def std(self) -> np.ndarray:
        return np.sqrt(np.diag(self.cov))

    def to_dict(self) -> dict:
        """One flat row of plain numbers (JSON- and CSV-ready)."""
        return {"n_landed": self.n_landed, "n_failed": self.n_failed, "mean_x": float(self.mean[0]),
                "mean_y": float(self.mean[1]), "cov_xx": float(self.cov[0, 0]), "cov_xy": float(self.cov[0, 1]),
                "cov_yy": float(self.cov[1, 1]), "cep50": self.cep50, "cep90": self.cep90,
                "cep50_gauss": self.cep50_gauss, "cep90_gauss": self.cep90_gauss,
                "cep_resolution": self.cep_resolution, "source": self.source,
                **{f"ellipse{e.k}_{f}": getattr(e, f) for e in self.ellipses
                   for f in ("semi_major", "semi_minor", "angle", "coverage")}}

    def as_dict(self) -> dict:
        """:meth:`to_dict` (the name before the one convention)."""
        return self.to_dict()


def gaussian_cep(cov, p: float) -> float:
    """Radius r with P(|X - m| <= r) = p for X ~ N(m, cov) in 2-D.

    With eigenvalues l1, l2 of cov and X - m = rho (sqrt(l1) cos f, sqrt(l2) sin f), rho^2 ~ chi^2(2):
    P(|X - m| <= r) = mean over f of 1 - exp(-r^2 / (2 (l1 cos^2 f + l2 sin^2 f))), a periodic integrand
    (the trapezoid rule converges geometrically). Isotropic: r = sigma sqrt(-2 ln(1 - p)).
    """
    cov = np.asarray(cov, dtype=float)
    if cov.shape != (2, 2) or not np.all(np.isfinite(cov)):
        raise ValueError(f"cov must be a finite 2 x 2 matrix, got {cov!r}")
    p = finite_real("p", p)
    if not 0.0 < p < 1.0:
        raise ValueError(f"p must lie in (0, 1), got {p}")
    lam = np.clip(np.linalg.eigvalsh(0.5 * (cov + cov.T)), 0.0, None)
    if lam[1] <= 0.0:
        return 0.0
    f = np.linspace(0.0, 2.0 * math.pi, 512, endpoint=False)
    q = lam[1] * np.cos(f) ** 2 + lam[0] * np.sin(f) ** 2

    def prob(r):
        with np.errstate(divide="ignore"):
            return float(np.mean(np.where(q > 0, 1.0 - np.exp(-r * r / (2.0 * np.where(q > 0, q, 1.0))), 1.0))) - p

    return float(optimize.brentq(prob, 0.0, 10.0 * math.sqrt(lam[1]), xtol=1e-14, rtol=1e-13))


def _ellipse_axes(cov: np.ndarray) -> tuple[float, float, float]:
    """Semi-axes sqrt(l_max), sqrt(l_min) of a covariance and the angle of its major axis from +x1
    toward +y1, in (-pi/2, pi/2]."""
    lam, vec = np.linalg.eigh(cov)
    lam = np.clip(lam, 0.0, None)
    angle = math.atan2(vec[1, 1], vec[0, 1])
    if angle <= -math.pi / 2:
        angle += math.pi
    elif angle > math.pi / 2:
        angle -= math.pi
    return math.sqrt(lam[1]), math.sqrt(lam[0]), angle


def landing_statistics(x, y, *, n_failed: int = 0) -> LandingStatistics:
    """Mean, covariance, CEP50/90 (empirical and Gaussian) and the 1-2-3 sigma ellipses of landing points.

    Parameters
    ----------
    x, y : array_like (n,)
        Landing coordinates x1f, y1f (finite; n >= 3): the landed drops only.
    n_failed : int
        Drops that did not land, counted apart (recorded in the result, in no statistic).
    """
    n_failed = whole_number("n_failed", n_failed, 0)
    x, y = np.asarray(x, dtype=float), np.asarray(y, dtype=float)
    if x.ndim != 1:
        raise ValueError(f"x must be 1-D, got shape {x.shape}")
    if y.shape != x.shape:
        raise ValueError(f"y must have the shape of x {x.shape}, got {y.shape}")
    if x.size < 3:
        raise ValueError(f"x must hold at least 3 points, got {x.size}")
    for name, v in (("x", x), ("y", y)):
        if not np.all(np.isfinite(v)):
            raise ValueError(f"{name} must be finite (count failed landings apart, do not pass them)")
    pts = np.stack([x, y], -1)
    mean = pts.mean(axis=0)
    cov = np.cov(pts, rowvar=False)
    r = np.hypot(x - mean[0], y - mean[1])
    a, b, angle = _ellipse_axes(cov)
    # Mahalanobis distances; a singular covariance (all points on a line) uses the pseudo-inverse.
    d = pts - mean
    m2 = np.einsum("ni,ij,nj->n", d, np.linalg.pinv(cov), d)
    ellipses = tuple(SigmaEllipse(k=k, semi_major=k * a, semi_minor=k * b, angle=angle,
                                  coverage=float(np.mean(m2 <= k * k)), coverage_gauss=GAUSSIAN_COVERAGE[k - 1])
                     for k in (1, 2, 3))
    return LandingStatistics(n_landed=int(x.size), n_failed=int(n_failed), mean=mean, cov=cov,
                             cep50=float(np.quantile(r, 0.5)), cep90=float(np.quantile(r, 0.9)),
                             cep50_gauss=gaussian_cep(cov, 0.5), cep90_gauss=gaussian_cep(cov, 0.9), ellipses=ellipses,
                             cep_resolution=0.0, source="samples")


# --- a footprint's statistics: from its samples, or streamed from a histogram and moment sums -----------

def _nan_statistics(n_landed: int, n_failed: int, source: str) -> LandingStatistics:
    nan = float("nan")
    return LandingStatistics(n_landed=n_landed, n_failed=n_failed, mean=np.full(2, nan), cov=np.full((2, 2), nan),
                             cep50=nan, cep90=nan, cep50_gauss=nan, cep90_gauss=nan, ellipses=(), cep_resolution=nan,
                             source=source)


def _moments(sums: np.ndarray, origin) -> tuple[np.ndarray, np.ndarray]:
    n, mx, my, sxx, sxy, syy = sums
    cov = np.array([[sxx, sxy], [sxy, syy]]) / (n - 1.0)
    return np.array([origin[0] + mx, origin[1] + my]), cov


def _hist_quantile(r_sorted: np.ndarray, cum: np.ndarray, n: int, q: float) -> float:
    """np.quantile(r, q) (linear) of n distances given as sorted bin radii with cumulative counts;
    the n - cum[-1] points outside the grid count as infinitely far."""
    pos = q * (n - 1)
    k = math.floor(pos)
    frac = pos - k

    def order_stat(j: int) -> float:  # j-th smallest, 0-based
        if j >= cum[-1]:
            return math.inf
        return float(r_sorted[np.searchsorted(cum, j + 1)])

    lo = order_stat(k)
    if frac == 0.0 or math.isinf(lo):
        return lo
    hi = order_stat(min(k + 1, n - 1))
    return math.inf if math.isinf(hi) else lo + frac * (hi - lo)


def _histogram_statistics(hist: np.ndarray, x_edges, y_edges, sums: np.ndarray, origin,
                          n_failed: int) -> LandingStatistics:
    n = int(sums[0])
    if n < 3:
        return _nan_statistics(n, n_failed, "histogram")
    mean, cov = _moments(sums, origin)
    xc, yc = 0.5 * (x_edges[1:] + x_edges[:-1]), 0.5 * (y_edges[1:] + y_edges[:-1])
    dx, dy = xc[:, None] - mean[0], yc[None, :] - mean[1]
    r = np.hypot(dx, dy).ravel()
    w = hist.ravel()
    order = np.argsort(r, kind="stable")
    r_sorted, cum = r[order], np.cumsum(w[order])
    h = 0.5 * math.hypot(x_edges[1] - x_edges[0], y_edges[1] - y_edges[0])
    cep50, cep90 = (_hist_quantile(r_sorted, cum, n, q) for q in (0.5, 0.9))
    edge = min(mean[0] - x_edges[0], x_edges[-1] - mean[0], mean[1] - y_edges[0], y_edges[-1] - mean[1])
    if cum[-1] < n and max(cep50, cep90) > edge - h:  # without outside landings the bound holds anyway
        warnings.warn(f"the CEP ({cep90:.4g}) reaches the histogram's edge ({edge:.4g} from the mean): widen the "
                      "extent; landings outside it count as infinitely far", RuntimeWarning, stacklevel=3)
    a, b, angle = _ellipse_axes(cov)
    pinv = np.linalg.pinv(cov)
    m2 = pinv[0, 0] * dx * dx + 2.0 * pinv[0, 1] * dx * dy + pinv[1, 1] * dy * dy
    ellipses = tuple(SigmaEllipse(k=k, semi_major=k * a, semi_minor=k * b, angle=angle,
                                   coverage=float(w[(m2 <= k * k).ravel()].sum() / n),
                                   coverage_gauss=GAUSSIAN_COVERAGE[k - 1]) for k in (1, 2, 3))
    return LandingStatistics(n_landed=n, n_failed=n_failed, mean=mean, cov=cov, cep50=cep50, cep90=cep90,
                             cep50_gauss=gaussian_cep(cov, 0.5), cep90_gauss=gaussian_cep(cov, 0.9),
                             ellipses=ellipses, cep_resolution=h, source="histogram")


def _sample_statistics(x: np.ndarray, y: np.ndarray, ok: np.ndarray) -> LandingStatistics:
    n, n_failed = int(np.count_nonzero(ok)), int(np.count_nonzero(~ok))
    if n < 3:
        return _nan_statistics(n, n_failed, "samples")
    return landing_statistics(x[ok], y[ok], n_failed=n_failed)
