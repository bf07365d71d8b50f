"""The group drop's statistics (paper Sec. VI, Figs. 8a-c): the density of the drop points, the
exact ground density by the change of variables, the Monte Carlo ground density, and the whole
analysis of calm air against the wind (:func:`group_drop`). The landing-point statistics are
:mod:`stochastic.landing`'s."""

from __future__ import annotations

import dataclasses
import math

import numpy as np
from scipy import interpolate

from parachute_env.dynamics import X1, Y1
from parachute_env.results import Result
from parachute_env.simulate import Outcomes, Status, descend
from parachute_env.validate import generator, renamed, whole_number

from ..density import mc_total_variation_floor, total_variation
from ..landing import LandingStatistics, landing_statistics
from .model import GROUP_WIND, GroupDrop, _check_wind, _landing_complex, _resolve

__all__ = ["InitialDensity", "initial_density", "GroundDensityExact", "ground_density_exact", "GroundMonteCarlo",
           "ground_density_mc", "GroupDropCase", "GroupDropResult", "group_drop"]

# --- Fig. 8a ---------------------------------------------------------------------------------------

@dataclasses.dataclass(frozen=True)
class InitialDensity(Result):
    """P0 on a grid: ``density[i, j] = P0(y[i], z[j])``; x = x_per_y y is the drop plane's x1(0)."""

    y: np.ndarray
    z: np.ndarray
    x: np.ndarray
    density: np.ndarray


def initial_density(drop: GroupDrop | None = None, n_y: int = 81, n_z: int = 81) -> InitialDensity:
    """P0[y1(0), z1(0)] on an n_y x n_z grid over the support (Fig. 8a)."""
    drop = _resolve(drop)
    n_y, n_z = whole_number("n_y", n_y, 2), whole_number("n_z", n_z, 2)
    y = np.linspace(drop.y_law.lo, drop.y_law.hi, n_y)
    z = np.linspace(drop.z_law.lo, drop.z_law.hi, n_z)
    return InitialDensity(y=y, z=z, x=drop.x_per_y * y, density=drop.p0(y[:, None], z[None, :]))


# --- exact ground density ----------------------------------------------------------------------------

def _branch_density(xq: np.ndarray, z: np.ndarray, xf: np.ndarray, dxdz: np.ndarray, pz) -> tuple[np.ndarray, int]:
    """Density of x = X(z), z ~ pz, at the points xq: the sum over the monotone branches of pz(z) |dz/dx|.

    ``xf`` and ``dxdz`` are X and dX/dz at the nodes ``z``. A branch is a maximal run of finite nodes
    whose secants of X share one sign (a fold, i.e. a turning point of X, ends a branch; its end node
    starts the next). Each branch is inverted by the cubic Hermite interpolant z(x) with the exact
    slopes dz/dx = 1 / dX/dz, limited to Fritsch-Carlson's monotone region [0, 3 x the adjacent
    secants] so that z(x) stays monotone and each interval carries exactly its P0 mass. Slopes that
    the limiter had to change are counted (second return value): the complex-step slope is exact for
    the discrete map, but where an RK4 stage lands just above the ground the shear law's unbounded
    gradient gives it isolated spikes.
    """
    out = np.zeros(np.shape(xq))
    n_limited = 0
    good = np.isfinite(xf) & np.isfinite(dxdz)
    n = z.size
    runs, start = [], 0
    while start < n:  # maximal runs of finite nodes, then split at secant sign changes
        if not good[start]:
            start += 1
            continue
        stop = start
        while stop + 1 < n and good[stop + 1]:
            stop += 1
        sg = np.sign(np.diff(xf[start:stop + 1]))
        i = 0
        while i < sg.size:
            j = i
            while j + 1 < sg.size and sg[j + 1] == sg[i]:
                j += 1
            if sg[i] != 0:
                runs.append((start + i, start + j + 1))
            i = j + 1
        start = stop + 1
    for i0, i1 in runs:
        xs, zs = xf[i0:i1 + 1], z[i0:i1 + 1]
        with np.errstate(divide="ignore"):
            m = 1.0 / dxdz[i0:i1 + 1]
        if xs[-1] < xs[0]:
            xs, zs, m = xs[::-1], zs[::-1], m[::-1]
        sec = np.diff(zs) / np.diff(xs)  # dz/dx secants, all of one sign (z may run either way)
        sgn = np.sign(sec[0])
        sec, m = sgn * sec, sgn * m  # work with positive slopes
        left = np.concatenate([sec[:1], sec])
        right = np.concatenate([sec, sec[-1:]])
        cap = 3.0 * np.minimum(left, right)
        bad = ~np.isfinite(m) | (m < 0.0) | (m > cap)
        if np.any(bad):
            n_limited += int(np.count_nonzero(bad))
            m = np.where(np.isfinite(m) & (m >= 0.0), np.minimum(m, cap), 2.0 * left * right / (left + right))
        spline = interpolate.CubicHermiteSpline(xs, sgn * zs, m)
        inside = (xq >= xs[0]) & (xq <= xs[-1])
        if np.any(inside):
            xi = xq[inside]
            out[inside] += pz(sgn * spline(xi)) * np.abs(spline(xi, 1))
    return out, n_limited


@dataclasses.dataclass(frozen=True)
class GroundDensityExact(Outcomes):
    """The exact density of the landing points, from the complex-step Jacobian on a grid of drops.

    Attributes
    ----------
    drop : GroupDrop
    y_edges : ndarray (n_y + 1,)
        Equal bins over the support of the y1(0) law.
    y0, y_weights : ndarray (n_y rows_per_bin,)
        The rows y1(0) = y1f of the grid: the Gauss-Legendre nodes of each y bin, and their weights
        (integral of f(y) dy over the support ~ sum y_weights f(y0)).
    z0 : ndarray (n_z,)
        Uniform over the support of the z1(0) law, ends included.
    x_land, y_land : ndarray (n_rows, n_z)
        Landing point of the drop (y0[i], z0[j]); NaN where it failed.
    dx_dz0 : ndarray (n_rows, n_z)
        d x1f / d z1(0) (complex step); det J = -dx_dz0 (the Jacobian is triangular).
    dx_dy0, dy_dz0 : ndarray (n_rows, n_z) or None
        d x1f / d y1(0) and d y1f / d z1(0) (zero for the planar motion); only with ``full_jacobian``.
    status : ndarray of int8 (n_rows, n_z)
    folded : bool
        True where x1f(z1(0)) is not monotone along some row (the secants change sign; det J changes
        sign): the map is not one-to-one, :meth:`pdf` sums the branches (integrable peaks at the fold
        images) and :meth:`moments` (the paper's fallback, Eq. 21) holds regardless.
    n_det_sign_flips : int
        Nodes where the complex-step det J has the opposite sign of both adjacent secants: isolated
        spikes of the discrete map's derivative (see :func:`_branch_density`), not folds.
    """

    drop: GroupDrop
    y_edges: np.ndarray
    y0: np.ndarray
    y_weights: np.ndarray
    z0: np.ndarray
    x_land: np.ndarray
    y_land: np.ndarray
    dx_dz0: np.ndarray
    dx_dy0: np.ndarray | None
    dy_dz0: np.ndarray | None
    status: np.ndarray
    folded: bool
    n_det_sign_flips: int

    @property
    def rows_per_bin(self) -> int:
        return self.y0.size // (self.y_edges.size - 1)

    @property
    def det(self) -> np.ndarray:
        """det J = (d x1f/d y0)(d y1f/d z0) - (d x1f/d z0)(d y1f/d y0) = -d x1f / d z1(0)."""
        return -self.dx_dz0


    @property
    def p0(self) -> np.ndarray:
        return self.drop.p0(self.y0[:, None], self.z0[None, :])

    @property
    def density_at_landings(self) -> np.ndarray:
        """P0 / |det J| at the landing point of each grid drop, (n_rows, n_z) (one branch)."""
        with np.errstate(divide="ignore"):
            return self.p0 / np.abs(self.det)

    @property
    def y_deviation(self) -> float:
        """max |y1f - y1(0)| over the grid (0 for the planar motion)."""
        return float(np.nanmax(np.abs(self.y_land - self.y0[:, None])))

    def _rows(self, y: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        # Linear in y between the rows: no overshoot where a steep feature of x1f(z1(0)) moves with y1(0);
        # exact in calm air (x1f is linear in y1(0)); at a row it returns the row itself.
        if self.y0.size == 1:
            return np.repeat(self.x_land, y.size, 0), np.repeat(self.dx_dz0, y.size, 0)
        kw = {"axis": 0, "fill_value": "extrapolate", "assume_sorted": True}
        return interpolate.interp1d(self.y0, self.x_land, **kw)(y), interpolate.interp1d(self.y0, self.dx_dz0, **kw)(y)

    def pdf(self, x, y) -> np.ndarray:
        """P_ground(x1f, y1f) = P_Y(y1f) sum over branches P_Z(z1(0)) / |det J| at points (x, y) of one
        shape (0 off the support).

        Within a row y1f = y1(0) the map z1(0) -> x1f is inverted by :func:`_branch_density`; between rows
        x1f(z1(0)) and its derivative are interpolated linearly in y1(0).
        """
        x, y = np.broadcast_arrays(np.asarray(x, dtype=float), np.asarray(y, dtype=float))
        out = np.zeros(x.shape)
        inside = (y >= self.y_edges[0]) & (y <= self.y_edges[-1])
        if not np.any(inside):
            return out
        yu, inv = np.unique(y[inside], return_inverse=True)
        xs, ds = self._rows(yu)
        xi = x[inside]
        inv = inv.ravel()
        vals = np.zeros(xi.shape)
        for k in range(yu.size):
            sel = inv == k
            vals[sel] = _branch_density(xi[sel], self.z0, xs[k], ds[k], self.drop.z_law.pdf)[0]
        out[inside] = vals * self.drop.y_law.pdf(y[inside])
        return out

    @property
    def n_limited(self) -> int:
        """Slopes along the rows that the monotone limiter of :func:`_branch_density` changed."""
        return sum(_branch_density(np.zeros(0), self.z0, self.x_land[i], self.dx_dz0[i], self.drop.z_law.pdf)[1]
                   for i in range(self.y0.size))

    def bin_probabilities(self, x_edges, y_edges=None, order: int = 3) -> np.ndarray:
        """Probability of each bin (nx, ny): order Gauss-Legendre points per bin in x; in y the grid's
        own rows when ``y_edges`` is None (then ``y_edges`` = :attr:`y_edges`: no interpolation across
        y), else order points per bin in y too."""
        x_edges = _edges_arg("x_edges", x_edges)
        order = whole_number("order", order, 1)
        xn, wx = _gauss_nodes(x_edges, order)
        if y_edges is None:
            y_edges, yn, wy, oy = self.y_edges, self.y0, self.y_weights, self.rows_per_bin
        else:
            y_edges = _edges_arg("y_edges", y_edges)
            (yn, wy), oy = _gauss_nodes(y_edges, order), order
        dens = self.pdf(xn[:, None], yn[None, :]) * wx[:, None] * wy[None, :]
        return dens.reshape(x_edges.size - 1, order, y_edges.size - 1, oy).sum(axis=(1, 3))

    def moments(self) -> tuple[np.ndarray, np.ndarray]:
        """Mean (2,) and covariance (2, 2) of (x1f, y1f) by quadrature over the drop grid (the paper's
        fallback, Eq. 21, valid with folds): composite Gauss-Legendre in y1(0), trapezoid in z1(0)
        (P0 and its first derivative vanish at the ends for a > 1, so O(h^4)). Failed drops are left
        out and the weights renormalised (count them with :attr:`n_failed`)."""
        w = self.p0 * self.y_weights[:, None] * _trapezoid_weights(self.z0)[None, :]
        ok = self.status == Status.LANDED
        w = np.where(ok, w, 0.0)
        w = w / w.sum()
        xs = np.where(ok, self.x_land, 0.0)
        ys = np.where(ok, self.y_land, 0.0)
        mean = np.array([np.sum(w * xs), np.sum(w * ys)])
        dx, dy = np.where(ok, xs - mean[0], 0.0), np.where(ok, ys - mean[1], 0.0)
        cov = np.array([[np.sum(w * dx * dx), np.sum(w * dx * dy)], [np.sum(w * dx * dy), np.sum(w * dy * dy)]])
        return mean, cov

    def default_x_edges(self, n_bins: int = 32, pad: float = 0.02) -> np.ndarray:
        """Bin edges in x1f covering the grid's landings (plus ``pad`` of the span on each side)."""
        lo, hi = np.nanmin(self.x_land), np.nanmax(self.x_land)
        span = hi - lo
        return np.linspace(lo - pad * span, hi + pad * span, whole_number("n_bins", n_bins, 1) + 1)


def _gauss_nodes(edges: np.ndarray, order: int) -> tuple[np.ndarray, np.ndarray]:
    """Composite Gauss-Legendre nodes and weights, ``order`` per interval of ``edges``."""
    u, w = np.polynomial.legendre.leggauss(order)
    mid, half = 0.5 * (edges[1:] + edges[:-1]), 0.5 * np.diff(edges)
    return (mid[:, None] + half[:, None] * u).ravel(), (half[:, None] * w).ravel()


def _trapezoid_weights(v: np.ndarray) -> np.ndarray:
    w = np.zeros(v.size)
    d = np.diff(v)
    w[:-1] += 0.5 * d
    w[1:] += 0.5 * d
    return w


def _edges_arg(name: str, e) -> np.ndarray:
    e = np.asarray(e, dtype=float)
    if e.ndim != 1 or e.size < 2 or not np.all(np.isfinite(e)) or np.any(np.diff(e) <= 0):
        raise ValueError(f"{name} must be a finite, strictly increasing 1-D array of >= 2 edges")
    return e


def ground_density_exact(drop: GroupDrop | None = None, wind=None, *, n_y: int = 12, n_z: int = 81,
                         rows_per_bin: int = 2, full_jacobian: bool = False) -> GroundDensityExact:
    """The exact landing density from a grid of drops: n_y equal bins in y1(0) with ``rows_per_bin``
    Gauss-Legendre rows each, times n_z uniform values of z1(0); complex step in z1(0) (and in y1(0)
    with ``full_jacobian``). Cost: n_y rows_per_bin n_z numpy trajectories (x2), about 1.2 ms each.

    Parameters
    ----------
    drop : GroupDrop, optional
    wind : None (calm air), a built-in wind, or a wind callable that accepts complex arrays.
    n_y, rows_per_bin, n_z : int
        The grid (see above). The y bins are the ones :meth:`GroundDensityExact.bin_probabilities`
        uses by default, so the rows are the quadrature nodes and nothing is interpolated across y.
    """
    drop = _resolve(drop)
    wind = _check_wind(wind)
    n_y, n_z = whole_number("n_y", n_y, 1), whole_number("n_z", n_z, 3)
    rows_per_bin = whole_number("rows_per_bin", rows_per_bin, 1)
    y_edges = np.linspace(drop.y_law.lo, drop.y_law.hi, n_y + 1)
    y0, wy = _gauss_nodes(y_edges, rows_per_bin)
    z0 = np.linspace(drop.z_law.lo, drop.z_law.hi, n_z)
    Y, Z = np.meshgrid(y0, z0, indexing="ij")
    dirs = ("z", "y") if full_jacobian else ("z",)
    x, y, _, d, st = _landing_complex(drop, wind, Y.ravel(), Z.ravel(), dirs)
    shape = Y.shape
    x, dxdz = x.reshape(shape), d["z"][:, 0].reshape(shape)
    sec = np.sign(np.diff(x, axis=1))
    folded = bool(np.any(sec[:, 1:] * sec[:, :-1] < 0))
    s = np.sign(dxdz[:, 1:-1])
    flips = int(np.count_nonzero((sec[:, 1:] == sec[:, :-1]) & (s * sec[:, 1:] < 0)))
    return GroundDensityExact(drop=drop, y_edges=y_edges, y0=y0, y_weights=wy, z0=z0, x_land=x,
                              y_land=y.reshape(shape), dx_dz0=dxdz,
                              dx_dy0=d["y"][:, 0].reshape(shape) if full_jacobian else None,
                              dy_dz0=d["z"][:, 1].reshape(shape) if full_jacobian else None,
                              status=st.reshape(shape), folded=folded, n_det_sign_flips=flips)


# --- Monte Carlo -----------------------------------------------------------------------------------

@dataclasses.dataclass(frozen=True)
class GroundMonteCarlo(Outcomes):
    """Monte Carlo landings of a group drop.

    Attributes
    ----------
    y0, z0 : ndarray (n,)
        The drawn drop points.
    x_land, y_land : ndarray (n,)
        Landing points (for a failed drop, its last valid state: use ``ok``).
    status : ndarray of int8 (n,)
    x_edges, y_edges : ndarray
        The histogram grid.
    probability : ndarray (nx, ny)
        Landed counts per bin over ALL n drops, like the exact bin probabilities: the failed drops
        (``n_failed``) are the mass missing from the ground.
    """

    y0: np.ndarray
    z0: np.ndarray
    x_land: np.ndarray
    y_land: np.ndarray
    status: np.ndarray
    x_edges: np.ndarray
    y_edges: np.ndarray
    probability: np.ndarray

    @property
    def n(self) -> int:
        return int(self.status.size)

    @property
    def density(self) -> np.ndarray:
        """Histogram density (nx, ny): probability over bin area."""
        return self.probability / np.outer(np.diff(self.x_edges), np.diff(self.y_edges))

    @property
    def outside(self) -> float:
        """Fraction of the drops that landed outside the grid."""
        return float(np.count_nonzero(self.ok) / self.n - self.probability.sum())

    @property
    def y_deviation(self) -> float:
        """max |y1f - y1(0)| over the landed drops (0 for the planar motion)."""
        ok = self.ok
        return float(np.max(np.abs(self.y_land[ok] - self.y0[ok]))) if ok.any() else math.nan


@renamed(n="n_samples", rng="seed")
def ground_density_mc(n_samples: int, drop: GroupDrop | None = None, wind=None, *, seed,
                      x_edges=None, y_edges=None, bins: tuple[int, int] = (32, 24)) -> GroundMonteCarlo:
    """``n_samples`` Monte Carlo drops (``seed``, an int, a SeedSequence or a Generator, draws y1(0)
    then z1(0)), compiled descents to z_ground, a 2-D histogram.

    Without ``x_edges`` / ``y_edges`` the grid spans the landed points (``bins`` bins).
    """
    drop = _resolve(drop)
    wind = _check_wind(wind)
    n = whole_number("n_samples", n_samples, 1)
    y0, z0 = drop.sample(n, generator("seed", seed))
    d = descend(drop.start_states(y0, z0), drop.params, wind, z_ground=drop.z_ground, dt=drop.dt)
    x, y = d.x_land[:, X1].copy(), d.x_land[:, Y1].copy()
    ok = d.ok
    if x_edges is None or y_edges is None:
        nx, ny = whole_number("bins[0]", bins[0], 1), whole_number("bins[1]", bins[1], 1)
        if not ok.any():
            raise RuntimeError(f"no drop landed ({d.counts()}): no grid to build")
        if x_edges is None:
            x_edges = np.linspace(x[ok].min(), x[ok].max(), nx + 1)
        if y_edges is None:
            y_edges = np.linspace(drop.y_law.lo, drop.y_law.hi, ny + 1)
    x_edges, y_edges = _edges_arg("x_edges", x_edges), _edges_arg("y_edges", y_edges)
    counts, _, _ = np.histogram2d(x[ok], y[ok], [x_edges, y_edges])
    prob = counts / n
    return GroundMonteCarlo(y0=y0, z0=z0, x_land=x, y_land=y, status=d.status, x_edges=x_edges, y_edges=y_edges,
                            probability=prob)


# --- the whole analysis ------------------------------------------------------------------------------

@dataclasses.dataclass(frozen=True)
class GroupDropCase(Result):
    """One wind condition of the group drop: exact and Monte Carlo densities on one grid, and statistics.

    Attributes
    ----------
    label : str
    wind : the wind (None: calm air)
    exact : GroundDensityExact
    mc : GroundMonteCarlo
    p_exact, p_mc : ndarray (nx, ny)
        Bin probabilities on the common grid ``mc.x_edges`` x ``mc.y_edges``.
    tv : float
        Total variation distance between them.
    tv_floor : float
        The total variation expected from Monte Carlo noise alone (:func:`mc_total_variation_floor`).
    stats : LandingStatistics
        Of the Monte Carlo landings (landed drops only).
    exact_mean, exact_cov : ndarray
        Moments by quadrature over the exact map.
    """

    label: str
    wind: object
    exact: GroundDensityExact
    mc: GroundMonteCarlo
    p_exact: np.ndarray
    p_mc: np.ndarray
    tv: float
    tv_floor: float
    stats: LandingStatistics
    exact_mean: np.ndarray
    exact_cov: np.ndarray

    @property
    def n_failed(self) -> int:
        """Failed drops: Monte Carlo and exact grid together."""
        return self.mc.n_failed + self.exact.n_failed

    def to_dict(self) -> dict:
        """The numbers a report quotes, JSON-ready (``stats``: :meth:`LandingStatistics.to_dict`)."""
        return {"label": self.label, "wind": repr(self.wind), "tv_exact_vs_mc": self.tv,
                "tv_mc_noise_floor": self.tv_floor, "exact_mass_on_grid": float(self.p_exact.sum()),
                "mc_outside_grid": self.mc.outside, "n_samples": self.mc.n, "n_failed_mc": self.mc.n_failed,
                "mc_status": self.mc.counts(), "n_failed_exact_grid": self.exact.n_failed,
                "folded": self.exact.folded, "n_det_sign_flips": self.exact.n_det_sign_flips,
                "n_slopes_limited": self.exact.n_limited, "y_deviation_mc": self.mc.y_deviation,
                "y_deviation_exact": self.exact.y_deviation, "stats": self.stats.to_dict(),
                "exact_mean": self.exact_mean.tolist(), "exact_cov": self.exact_cov.tolist()}

    def as_dict(self) -> dict:
        """:meth:`to_dict` (the name before the one convention)."""
        return self.to_dict()


@dataclasses.dataclass(frozen=True)
class GroupDropResult(Result):
    """Figs. 8b (``calm``) and 8c (``windy``) with the numbers a report quotes (:meth:`to_dict`).

    ``spreading`` = std of x1f with wind over calm; ``p_short`` = fraction of the windy landings short of
    the calm-air mean x1f (calm air: about 0.5), the paper's two claims for Fig. 8c.
    """

    drop: GroupDrop
    calm: GroupDropCase
    windy: GroupDropCase

    @property
    def spreading(self) -> float:
        return float(self.windy.stats.std[0] / self.calm.stats.std[0])

    @property
    def p_short(self) -> float:
        ok = self.windy.mc.ok
        return float(np.mean(self.windy.mc.x_land[ok] < self.calm.stats.mean[0]))

    @property
    def n_failed(self) -> int:
        return self.calm.n_failed + self.windy.n_failed

    def to_dict(self) -> dict:
        """The numbers a report quotes, JSON-ready."""
        d = self.drop
        return {"drop": {"mean_y": d.mean_y, "half_width_y": d.half_width_y, "mean_z": d.mean_z,
                         "half_width_z": d.half_width_z, "a_y": d.a_y, "a_z": d.a_z, "x_per_y": d.x_per_y,
                         "z_ground": d.z_ground, "drop_point": d.drop_point, "dt": d.dt},
                "calm": self.calm.to_dict(), "windy": self.windy.to_dict(), "spreading_x": self.spreading,
                "p_short_of_calm_mean": self.p_short, "n_failed": self.n_failed}

    def as_dict(self) -> dict:
        """:meth:`to_dict` (the name before the one convention)."""
        return self.to_dict()


def _case(label, drop, wind, n_samples, rng, n_y, n_z, n_x_bins) -> GroupDropCase:
    exact = ground_density_exact(drop, wind, n_y=n_y, n_z=n_z)
    if exact.n_failed == exact.status.size:
        raise RuntimeError(f"{label}: every drop of the exact grid failed ({exact.n_failed}); see the module "
                           f"docstring on the shear law")
    xe, ye = exact.default_x_edges(n_x_bins), exact.y_edges
    mc = ground_density_mc(n_samples, drop, wind, seed=rng, x_edges=xe, y_edges=ye)
    p_exact = exact.bin_probabilities(xe)
    ok = mc.ok
    stats = landing_statistics(mc.x_land[ok], mc.y_land[ok])
    mean, cov = exact.moments()
    return GroupDropCase(label=label, wind=wind, exact=exact, mc=mc, p_exact=p_exact, p_mc=mc.probability,
                         tv=total_variation(p_exact, mc.probability),
                         tv_floor=mc_total_variation_floor(p_exact, int(ok.sum())), stats=stats,
                         exact_mean=mean, exact_cov=cov)


@renamed(rng="seed", n_mc="n_samples")
def group_drop(drop: GroupDrop | None = None, wind=GROUP_WIND, *, seed, n_samples: int = 100_000,
               n_y: int = 12, n_z: int = 81, n_x_bins: int = 32) -> GroupDropResult:
    """The whole Sec. VI analysis: calm air (Fig. 8b) and ``wind`` (Fig. 8c), exact and Monte Carlo.

    The common grid: ``n_x_bins`` bins over the exact map's landings in x1f, the exact density's
    ``n_y`` bins in y1f (:func:`ground_density_exact`). ``seed`` (an int, a SeedSequence or a Generator)
    draws the calm Monte Carlo first, then the windy one (``n_samples`` drops each). Pass ``wind=PAPER_SHEAR`` for the
    paper's law as printed (tailwind; see the module docstring).
    """
    drop = _resolve(drop)
    rng = generator("seed", seed)
    wind = _check_wind(wind)
    n_samples = whole_number("n_samples", n_samples, 3)
    calm = _case("calm air (Fig. 8b)", drop, None, n_samples, rng, n_y, n_z, n_x_bins)
    windy = _case("shear wind (Fig. 8c)", drop, wind, n_samples, rng, n_y, n_z, n_x_bins)
    return GroupDropResult(drop=drop, calm=calm, windy=windy)
