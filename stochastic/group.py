"""The group drop of the paper's Sec. VI (Figs. 8a-c): random drop points, landing density on the ground.

The problem
-----------
A group of identical parachutes is dropped at t = 0 on the plane x1(0) = 0.5 y1(0) (the slope is
:attr:`GroupDrop.x_per_y`). y1(0) and z1(0) are independent and symmetrically beta-distributed
around their means; every other initial value is Eq. 22's with theta0 = 0 (the steady glide). The
parachutes land at z1 = z1f = 60. The motion is planar (theta0 = 0, phi = psi = 0, the wind is
along x1), so y1(t) = y1(0) along every trajectory, and the map
(y1(0), z1(0)) -> (x1f, y1f) has the triangular Jacobian

    J = [[d x1f / d y1(0), d x1f / d z1(0)],
         [1,               0             ]],     det J = -d x1f / d z1(0).

The density of the landing points is then P_ground(x1f, y1f) = P_Y(y1f) P_Z(z1(0)) / |d x1f / d z1(0)|
summed over the branches z1(0) of x1f = X(y1f, z1(0)) (:func:`ground_density_exact`). The derivative
is taken by complex step through :func:`parachute_env.simulate.cross_levels_field`, which carries the
crossing-time dependence, so it is the exact derivative of the discrete landing map.

Choices the paper leaves open (all options)
-------------------------------------------
* Spreads: y1(0) ~ BetaLaw(2, 2) on [mean_y - 5, mean_y + 5] (mean_y = 0), z1(0) ~ BetaLaw(2, 2) on
  [mean_z - 5, mean_z + 5]; lengths in units of L.
* Drop point: the drawn (x1, y1, z1)(0) is the PAYLOAD position (the paper's x1, y1, z1 are the
  payload's coordinates), the mass centre O is e = R1/(1+R1) above it, exactly Eq. 22a's
  offset for theta0 = 0. ``drop_point="mass_centre"`` draws O instead (payload at z1(0) + e).
  With the payload reading the steady glide gives the calm-air closed form
  x1f = x1(0) + (z1f - z1(0)) tan(alpha0), y1f = y1(0).
* Mean drop altitude z1(0) = 40, i.e. 20 L above the ground (see the wind below).
* Wind: :data:`GROUP_WIND`, the paper's shear law with its magnitude, blowing toward -x1.

The paper's shear law, read literally
-------------------------------------
V_w = 0.23 (1 + 0.03 x1) (z1f - z1)^0.7 along +x1 (:data:`PAPER_SHEAR`, ``ShearWind()``). From the
height of the paper's other figures (z1(0) ~ 0, 60 L above the ground) it is a tailwind of 4.0
glide speeds, and the factor (1 + 0.03 x1) makes it grow exponentially along the drift: the steady
glide from z1 = 0 pitches into the Euler-angle limit after 36 time units (SINGULAR), and so do 88 %
of drops around z1(0) = 20 (measured, 2 * 10^4 draws). From z1(0) = 40 +/- 5 every drop lands, but
the drift is +44 L on a 9 L glide (mean x1f 53 against 9.3 in calm air), pitch up to 37 deg, and no
parachute lands short of the calm-air footprint. The paper says the wind spreads the touch points
along x1f AND raises "the probability of landing at shorter x1f than for V_w = 0": only a wind
AGAINST the glide (the glide is toward +x1) lands short. :data:`GROUP_WIND` = ShearWind(scale=-0.23)
does both at z1(0) = 40 +/- 5 (std of x1f 2.1 against 1.3 in calm air, every landing short of the
calm mean, pitch below 35 deg, no failure). Drops from above z1(0) ~ 31 with the headwind drift to
the line x1 = -1/0.03 = -33.3 where the law's factor (1 + 0.03 x1) vanishes and reverses the wind:
the map has a near-jump there (x1f changes by 9 L between z1(0) = 31 and 32), another artefact of
the law outside |0.03 x1| << 1.

Units: nondimensional (lengths in L, time in L / V0*); z1 positive down.

>>> drop = GroupDrop()
>>> drop.z_law.lo, drop.z_law.hi
(35.0, 45.0)
"""

from __future__ import annotations

import dataclasses
import math
from collections.abc import Sequence

import numpy as np
from scipy import interpolate, optimize

from parachute_env import GlideParams
from parachute_env.dynamics import X1, Y1, Z1, initial_state
from parachute_env.simulate import Outcomes, Status, cross_levels_field, default_max_time, descend, model_field
from parachute_env.validate import finite_real, whole_number
from parachute_env.wind import ShearWind

from .beta import BetaLaw, check_exponent
from .density import mc_total_variation_floor, total_variation

__all__ = [
    "GAUSSIAN_COVERAGE",
    "GROUP_WIND",
    "PAPER_SHEAR",
    "GroundDensityExact",
    "GroundMonteCarlo",
    "GroupDrop",
    "GroupDropCase",
    "GroupDropResult",
    "InitialDensity",
    "LandingJacobian",
    "LandingStatistics",
    "SigmaEllipse",
    "gaussian_cep",
    "ground_density_exact",
    "ground_density_mc",
    "group_drop",
    "initial_density",
    "landing_jacobian",
    "landing_statistics",
    "mc_total_variation_floor",
    "plot_fig8a",
    "plot_fig8b",
    "plot_fig8c",
    "total_variation",
]

#: The paper's shear law as printed, along +x1 (a tailwind for the glide toward +x1).
PAPER_SHEAR = ShearWind()
#: The default reading: the same law blowing toward -x1 (against the glide); see the module docstring.
GROUP_WIND = ShearWind(scale=-0.23)
#: Probability that a 2-D Gaussian falls inside its k-sigma ellipse, 1 - exp(-k^2 / 2), k = 1, 2, 3.
GAUSSIAN_COVERAGE = tuple(1.0 - math.exp(-0.5 * k * k) for k in (1, 2, 3))
_DROP_POINTS = ("payload", "mass_centre")
_H = 1e-20  # complex step: no subtractive cancellation, so any tiny h gives the derivative to rounding




def _rng(rng) -> np.random.Generator:
    if not isinstance(rng, np.random.Generator):
        raise ValueError(  # noqa: TRY004 (bad input is a ValueError)
            f"rng must be a numpy.random.Generator (np.random.default_rng(seed)), got {rng!r}")
    return rng


def _check_wind(wind):
    if wind is not None and not callable(wind):
        raise ValueError(f"wind must be None (calm air) or a wind callable, got {wind!r}")
    return wind


@dataclasses.dataclass(frozen=True)
class GroupDrop:
    """The random drop of Sec. VI: y1(0), z1(0) independent symmetric beta laws, x1(0) = x_per_y y1(0).

    Parameters
    ----------
    mean_y, half_width_y : float
        y1(0) ~ BetaLaw(a_y, a_y, mean_y - half_width_y, mean_y + half_width_y) (units of L).
    mean_z, half_width_z : float
        z1(0) ~ BetaLaw(a_z, a_z, mean_z - half_width_z, mean_z + half_width_z); z1 positive down, so
        the drop height above the ground is z_ground - z1(0).
    a_y, a_z : float
        Exponents of the symmetric laws P0 ~ s^a (1 - s)^a (> -1; 2 is the paper's symmetric case).
    x_per_y : float
        Slope of the drop plane x1(0) = x_per_y y1(0) (paper: 0.5).
    z_ground : float
        Landing level z1f (paper: 60).
    drop_point : {"payload", "mass_centre"}
        Which point the drawn (x1, y1, z1)(0) is: the payload (default; O is e above it, Eq. 22a)
        or the mass centre O (payload at z1(0) + e).
    params : GlideParams
    dt : float
        RK4 step of every simulation.
    """

    mean_y: float = 0.0
    half_width_y: float = 5.0
    mean_z: float = 40.0
    half_width_z: float = 5.0
    a_y: float = 2.0
    a_z: float = 2.0
    x_per_y: float = 0.5
    z_ground: float = 60.0
    drop_point: str = "payload"
    params: GlideParams = dataclasses.field(default_factory=GlideParams)
    dt: float = 0.05

    def __post_init__(self) -> None:
        for name in ("mean_y", "half_width_y", "mean_z", "half_width_z", "a_y", "a_z", "x_per_y", "z_ground", "dt"):
            object.__setattr__(self, name, finite_real(name, getattr(self, name)))
        for name in ("half_width_y", "half_width_z", "dt"):
            if getattr(self, name) <= 0.0:
                raise ValueError(f"{name} must be > 0, got {getattr(self, name)}")
        for name in ("a_y", "a_z"):
            check_exponent(name, getattr(self, name))
        if self.drop_point not in _DROP_POINTS:
            raise ValueError(f"drop_point must be one of {_DROP_POINTS}, got {self.drop_point!r}")
        if not isinstance(self.params, GlideParams):
            raise ValueError(  # noqa: TRY004 (bad input is a ValueError)
                f"params must be a GlideParams, got {type(self.params).__name__}")
        lowest = self.mean_z + self.half_width_z + self.payload_offset
        if lowest >= self.z_ground:
            raise ValueError(f"mean_z + half_width_z must put every payload above the ground: the lowest is at "
                             f"z1 = {lowest} >= z_ground = {self.z_ground} (mean_z = {self.mean_z}, "
                             f"half_width_z = {self.half_width_z})")

    @property
    def payload_offset(self) -> float:
        """How far below the drawn z1(0) the payload starts: 0 ("payload") or e ("mass_centre")."""
        return self.params.e if self.drop_point == "mass_centre" else 0.0

    @property
    def y_law(self) -> BetaLaw:
        return BetaLaw(self.a_y, self.a_y, self.mean_y - self.half_width_y, self.mean_y + self.half_width_y)

    @property
    def z_law(self) -> BetaLaw:
        return BetaLaw(self.a_z, self.a_z, self.mean_z - self.half_width_z, self.mean_z + self.half_width_z)

    def p0(self, y0, z0) -> np.ndarray:
        """P0[y1(0), z1(0)] = P_Y(y1(0)) P_Z(z1(0)) (Fig. 8a); broadcasts."""
        return self.y_law.pdf(y0) * self.z_law.pdf(z0)

    def sample(self, n: int, rng: np.random.Generator) -> tuple[np.ndarray, np.ndarray]:
        """n drop points (y1(0), z1(0)) drawn through ``rng`` (y first, then z)."""
        n = whole_number("n", n, 1)
        rng = _rng(rng)
        return self.y_law.sample(n, rng), self.z_law.sample(n, rng)

    def start_states(self, y0, z0) -> np.ndarray:
        """Start states (N, 11): Eq. 22 with theta0 = 0, payload at (x_per_y y0, y0, z0 + offset).

        Complex y0 / z0 (complex step) give a complex state.
        """
        y0, z0 = np.broadcast_arrays(np.atleast_1d(y0), np.atleast_1d(z0))
        dtype = complex if (np.iscomplexobj(y0) or np.iscomplexobj(z0)) else float
        x = np.repeat(initial_state(0.0, self.params)[None].astype(dtype), y0.size, axis=0)
        x[:, X1] = self.x_per_y * y0.ravel()
        x[:, Y1] = y0.ravel()
        x[:, Z1] = z0.ravel() + self.payload_offset
        return x

    def calm_landing(self, y0, z0) -> tuple[np.ndarray, np.ndarray]:
        """The closed form of the steady glide in calm air: x1f = x1(0) + (z1f - z1(0)) tan(alpha0), y1f = y1(0)."""
        y0, z0 = np.asarray(y0, dtype=float), np.asarray(z0, dtype=float)
        z_payload = z0 + self.payload_offset
        return self.x_per_y * y0 + (self.z_ground - z_payload) * math.tan(self.params.alpha0), y0.copy()


def _resolve(drop) -> GroupDrop:
    if drop is None:
        return GroupDrop()
    if not isinstance(drop, GroupDrop):
        raise ValueError(f"drop must be a GroupDrop, got {type(drop).__name__}")  # noqa: TRY004 (bad input is a ValueError)
    return drop


# --- complex step through the landing map ---------------------------------------------------------

def _landing_complex(drop: GroupDrop, wind, y0: np.ndarray, z0: np.ndarray, directions: Sequence[str]):
    """Landing point and its derivatives along ``directions`` ("y": y1(0), moving x1(0) = x_per_y y1(0)
    with it; "z": z1(0)) by complex step, one batch for all directions."""
    y0, z0 = np.asarray(y0, dtype=float).ravel(), np.asarray(z0, dtype=float).ravel()
    n = y0.size
    yc = np.concatenate([y0 + (1j * _H if d == "y" else 0.0) for d in directions])
    zc = np.concatenate([z0 + (1j * _H if d == "z" else 0.0) for d in directions])
    X = drop.start_states(yc, zc)
    cr = cross_levels_field(model_field(drop.params, wind), X, [drop.z_ground], dt=drop.dt,
                            max_time=default_max_time(X[:, Z1].real, drop.z_ground, drop.params), fields=(X1, Y1))
    out = cr.x[:, 0, :].reshape(len(directions), n, 2)
    t_land = cr.t[:, 0].reshape(len(directions), n)
    status = cr.status.reshape(len(directions), n)
    # Every direction runs the same real trajectory: take the real parts from the first.
    ok = np.all(status == Status.LANDED, axis=0)
    deriv = {d: out[k].imag / _H for k, d in enumerate(directions)}
    xy = out[0].real
    for v in deriv.values():
        v[~ok] = np.nan
    xy[~ok] = np.nan
    st = np.where(ok, Status.LANDED, np.max(np.where(status == Status.LANDED, 0, status), axis=0)).astype(np.int8)
    return xy[:, 0], xy[:, 1], t_land[0].real, deriv, st


@dataclasses.dataclass(frozen=True)
class LandingJacobian(Outcomes):
    """The landing map (y1(0), z1(0)) -> (x1f, y1f) and its exact Jacobian at N drop points.

    Attributes
    ----------
    x_land, y_land, t_land : ndarray (N,)
    jacobian : ndarray (N, 2, 2)
        Rows (x1f, y1f), columns (y1(0), z1(0)); NaN where the trajectory failed.
    det : ndarray (N,)
    status : ndarray of int8 (N,)
        :class:`parachute_env.simulate.Status` per drop.
    """

    x_land: np.ndarray
    y_land: np.ndarray
    t_land: np.ndarray
    jacobian: np.ndarray
    det: np.ndarray
    status: np.ndarray



def landing_jacobian(y0, z0, drop: GroupDrop | None = None, wind=None) -> LandingJacobian:
    """Exact 2-D Jacobian of the discrete landing map at drop points (y0, z0) (arrays of one shape, or
    scalars), by complex step in y1(0) and in z1(0) (2N trajectories on the numpy path).

    The second row is (1, 0) to rounding for the planar motion; that is a check, not an assumption.
    """
    drop = _resolve(drop)
    wind = _check_wind(wind)
    y0, z0 = _drop_points(drop, y0, z0)
    x, y, t, d, st = _landing_complex(drop, wind, y0, z0, ("y", "z"))
    jac = np.stack([np.stack([d["y"][:, 0], d["z"][:, 0]], -1), np.stack([d["y"][:, 1], d["z"][:, 1]], -1)], -2)
    det = jac[:, 0, 0] * jac[:, 1, 1] - jac[:, 0, 1] * jac[:, 1, 0]
    return LandingJacobian(x_land=x, y_land=y, t_land=t, jacobian=jac, det=det, status=st)


def _drop_points(drop: GroupDrop, y0, z0) -> tuple[np.ndarray, np.ndarray]:
    y0, z0 = np.asarray(y0, dtype=float), np.asarray(z0, dtype=float)
    try:
        y0, z0 = np.broadcast_arrays(y0, z0)
    except ValueError:
        raise ValueError(f"y0 and z0 must broadcast together, got shapes {y0.shape} and {z0.shape}") from None
    for name, v in (("y0", y0), ("z0", z0)):
        if v.size == 0 or not np.all(np.isfinite(v)):
            raise ValueError(f"{name} must be finite and non-empty")
    if np.any(z0 + drop.payload_offset >= drop.z_ground):
        raise ValueError(f"z0 must put every payload above the ground z_ground = {drop.z_ground}")
    return y0.ravel(), z0.ravel()


# --- Fig. 8a ---------------------------------------------------------------------------------------

@dataclasses.dataclass(frozen=True)
class InitialDensity:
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


def ground_density_mc(n: int, rng: np.random.Generator, drop: GroupDrop | None = None, wind=None, *,
                      x_edges=None, y_edges=None, bins: tuple[int, int] = (32, 24)) -> GroundMonteCarlo:
    """n Monte Carlo drops (``rng`` draws y1(0) then z1(0)), compiled descents to z_ground, a 2-D histogram.

    Without ``x_edges`` / ``y_edges`` the grid spans the landed points (``bins`` bins).
    """
    drop = _resolve(drop)
    wind = _check_wind(wind)
    n = whole_number("n", n, 1)
    y0, z0 = drop.sample(n, _rng(rng))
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




# --- landing statistics ------------------------------------------------------------------------------

@dataclasses.dataclass(frozen=True)
class SigmaEllipse:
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
class LandingStatistics:
    """Statistics of n landing points.

    Attributes
    ----------
    n : int
    mean : ndarray (2,)
        Mean point (x1f, y1f).
    cov : ndarray (2, 2)
        Sample covariance (ddof = 1).
    cep50, cep90 : float
        Radius about the mean point holding 50 / 90 % of the landings (empirical quantiles of the
        distances).
    cep50_gauss, cep90_gauss : float
        The same radii for a Gaussian with this covariance (:func:`gaussian_cep`).
    ellipses : tuple of SigmaEllipse
        1-, 2- and 3-sigma ellipses.
    """

    n: int
    mean: np.ndarray
    cov: np.ndarray
    cep50: float
    cep90: float
    cep50_gauss: float
    cep90_gauss: float
    ellipses: tuple

    @property
    def std(self) -> np.ndarray:
        return np.sqrt(np.diag(self.cov))

    def as_dict(self) -> dict:
        return {"n": self.n, "mean": self.mean.tolist(), "cov": self.cov.tolist(), "std": self.std.tolist(),
                "cep50": self.cep50, "cep90": self.cep90, "cep50_gauss": self.cep50_gauss,
                "cep90_gauss": self.cep90_gauss,
                "ellipses": [dataclasses.asdict(e) for e in self.ellipses]}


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


def landing_statistics(x, y) -> LandingStatistics:
    """Mean, covariance, CEP50/90 (empirical and Gaussian) and the 1-2-3 sigma ellipses of landing points.

    Parameters
    ----------
    x, y : array_like (n,)
        Landing coordinates x1f, y1f (finite; n >= 3).
    """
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
    lam, vec = np.linalg.eigh(cov)
    lam = np.clip(lam, 0.0, None)
    major = vec[:, 1]
    angle = math.atan2(major[1], major[0])
    if angle <= -math.pi / 2:
        angle += math.pi
    elif angle > math.pi / 2:
        angle -= math.pi
    # Mahalanobis distances; a singular covariance (all points on a line) uses the pseudo-inverse.
    d = pts - mean
    m2 = np.einsum("ni,ij,nj->n", d, np.linalg.pinv(cov), d)
    ellipses = tuple(SigmaEllipse(k=k, semi_major=k * math.sqrt(lam[1]), semi_minor=k * math.sqrt(lam[0]),
                                  angle=angle, coverage=float(np.mean(m2 <= k * k)),
                                  coverage_gauss=GAUSSIAN_COVERAGE[k - 1]) for k in (1, 2, 3))
    return LandingStatistics(n=int(x.size), mean=mean, cov=cov, cep50=float(np.quantile(r, 0.5)),
                             cep90=float(np.quantile(r, 0.9)), cep50_gauss=gaussian_cep(cov, 0.5),
                             cep90_gauss=gaussian_cep(cov, 0.9), ellipses=ellipses)


# --- the whole analysis ------------------------------------------------------------------------------

@dataclasses.dataclass(frozen=True)
class GroupDropCase:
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

    def as_dict(self) -> dict:
        return {"label": self.label, "wind": repr(self.wind), "tv_exact_vs_mc": self.tv,
                "tv_mc_noise_floor": self.tv_floor, "exact_mass_on_grid": float(self.p_exact.sum()),
                "mc_outside_grid": self.mc.outside, "n_mc": self.mc.n, "n_failed_mc": self.mc.n_failed,
                "mc_status": self.mc.counts(), "n_failed_exact_grid": self.exact.n_failed,
                "folded": self.exact.folded, "n_det_sign_flips": self.exact.n_det_sign_flips,
                "n_slopes_limited": self.exact.n_limited, "y_deviation_mc": self.mc.y_deviation,
                "y_deviation_exact": self.exact.y_deviation, "stats": self.stats.as_dict(),
                "exact_mean": self.exact_mean.tolist(), "exact_cov": self.exact_cov.tolist()}


@dataclasses.dataclass(frozen=True)
class GroupDropResult:
    """Figs. 8b (``calm``) and 8c (``windy``) with the numbers a report quotes (:meth:`as_dict`).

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

    def as_dict(self) -> dict:
        d = self.drop
        return {"drop": {"mean_y": d.mean_y, "half_width_y": d.half_width_y, "mean_z": d.mean_z,
                         "half_width_z": d.half_width_z, "a_y": d.a_y, "a_z": d.a_z, "x_per_y": d.x_per_y,
                         "z_ground": d.z_ground, "drop_point": d.drop_point, "dt": d.dt},
                "calm": self.calm.as_dict(), "windy": self.windy.as_dict(), "spreading_x": self.spreading,
                "p_short_of_calm_mean": self.p_short, "n_failed": self.n_failed}


def _case(label, drop, wind, n_mc, rng, n_y, n_z, n_x_bins) -> GroupDropCase:
    exact = ground_density_exact(drop, wind, n_y=n_y, n_z=n_z)
    if exact.n_failed == exact.status.size:
        raise RuntimeError(f"{label}: every drop of the exact grid failed ({exact.n_failed}); see the module "
                           f"docstring on the shear law")
    xe, ye = exact.default_x_edges(n_x_bins), exact.y_edges
    mc = ground_density_mc(n_mc, rng, drop, wind, x_edges=xe, y_edges=ye)
    p_exact = exact.bin_probabilities(xe)
    ok = mc.ok
    stats = landing_statistics(mc.x_land[ok], mc.y_land[ok])
    mean, cov = exact.moments()
    return GroupDropCase(label=label, wind=wind, exact=exact, mc=mc, p_exact=p_exact, p_mc=mc.probability,
                         tv=total_variation(p_exact, mc.probability),
                         tv_floor=mc_total_variation_floor(p_exact, int(ok.sum())), stats=stats,
                         exact_mean=mean, exact_cov=cov)


def group_drop(rng: np.random.Generator, drop: GroupDrop | None = None, wind=GROUP_WIND, *, n_mc: int = 100_000,
               n_y: int = 12, n_z: int = 81, n_x_bins: int = 32) -> GroupDropResult:
    """The whole Sec. VI analysis: calm air (Fig. 8b) and ``wind`` (Fig. 8c), exact and Monte Carlo.

    The common grid: ``n_x_bins`` bins over the exact map's landings in x1f, the exact density's
    ``n_y`` bins in y1f (:func:`ground_density_exact`). ``rng`` draws the calm Monte Carlo first,
    then the windy one. Pass ``wind=PAPER_SHEAR`` for the
    paper's law as printed (tailwind; see the module docstring).
    """
    rng = _rng(rng)
    drop = _resolve(drop)
    wind = _check_wind(wind)
    n_mc = whole_number("n_mc", n_mc, 3)
    calm = _case("calm air (Fig. 8b)", drop, None, n_mc, rng, n_y, n_z, n_x_bins)
    windy = _case("shear wind (Fig. 8c)", drop, wind, n_mc, rng, n_y, n_z, n_x_bins)
    return GroupDropResult(drop=drop, calm=calm, windy=windy)


# --- plots -------------------------------------------------------------------------------------------

def plot_fig8a(drop: GroupDrop | None = None, n: int = 101):
    """Fig. 8a: P0 against y1(0) and z1(0), with x1(0) = x_per_y y1(0) on the top axis. Returns a Figure."""
    import matplotlib.figure

    dens = initial_density(drop, n, n)
    drop = _resolve(drop)
    fig = matplotlib.figure.Figure(figsize=(6.4, 5.0), layout="constrained")
    ax = fig.add_subplot()
    cs = ax.contourf(dens.y, dens.z, dens.density.T, levels=14, cmap="viridis")
    ax.contour(dens.y, dens.z, dens.density.T, levels=7, colors="k", linewidths=0.5)
    fig.colorbar(cs, ax=ax, label="P0 [1/L^2]")
    ax.invert_yaxis()  # z1 positive down: higher drops at the top
    ax.set_xlabel("y1(0) [L]")
    ax.set_ylabel("z1(0) [L] (positive down)")
    top = ax.secondary_xaxis("top", functions=(lambda v: drop.x_per_y * v, lambda v: v / drop.x_per_y))
    top.set_xlabel(f"x1(0) = {drop.x_per_y:g} y1(0) [L]")
    ax.set_title("Fig. 8a: density of the drop points P0[y1(0), z1(0)]", fontsize=10)
    return fig


def _fine_density(case: GroupDropCase, n: int = 160) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    xe, ye = case.mc.x_edges, case.mc.y_edges
    xs, ys = np.linspace(xe[0], xe[-1], n), np.linspace(ye[0], ye[-1], n)
    return xs, ys, case.exact.pdf(xs[:, None], ys[None, :])


def _draw_ground(ax, case: GroupDropCase, cmap="viridis", reference: GroupDropCase | None = None):
    import matplotlib.patches as mpatches

    xs, ys, dens = _fine_density(case)
    img = ax.pcolormesh(xs, ys, dens.T, cmap=cmap, shading="nearest")
    xe, ye = case.mc.x_edges, case.mc.y_edges
    area = np.outer(np.diff(xe), np.diff(ye))
    hist = case.p_mc / area
    xc, yc = 0.5 * (xe[1:] + xe[:-1]), 0.5 * (ye[1:] + ye[:-1])
    if hist.max() > 0:
        ax.contour(xc, yc, hist.T, levels=np.linspace(0.15, 0.9, 5) * hist.max(), colors="w", linewidths=0.6)
    if reference is not None:
        rx, ry, rd = _fine_density(reference)
        ax.contour(rx, ry, rd.T, levels=np.linspace(0.15, 0.9, 4) * rd.max(), colors="0.6", linestyles="--",
                   linewidths=0.7)
    st = case.stats
    m = st.mean
    ax.plot(*m, "r+", ms=10)
    for r, name in ((st.cep50, "CEP50"), (st.cep90, "CEP90")):
        ax.add_patch(mpatches.Circle(m, r, fill=False, ec="r", ls="--", lw=1.0, label=f"{name} = {r:.2f}"))
    for e in st.ellipses:
        ax.add_patch(mpatches.Ellipse(m, 2 * e.semi_major, 2 * e.semi_minor, angle=math.degrees(e.angle), fill=False,
                                      ec="orange", lw=1.0,
                                      label=f"{e.k} sigma: {100 * e.coverage:.1f} % "
                                            f"(Gauss {100 * e.coverage_gauss:.1f})"))
    ax.set_xlabel("x1f [L]")
    ax.set_ylabel("y1f [L]")
    ax.legend(fontsize=6, loc="upper right")
    return img


def plot_fig8b(result: GroupDropResult):
    """Fig. 8b: the landing density in calm air (exact: image; Monte Carlo histogram: white contours),
    CEP circles (red) and 1-2-3 sigma ellipses (orange) of the Monte Carlo landings. Returns a Figure."""
    import matplotlib.figure

    c = result.calm
    fig = matplotlib.figure.Figure(figsize=(7.0, 5.0), layout="constrained")
    ax = fig.add_subplot()
    img = _draw_ground(ax, c)
    fig.colorbar(img, ax=ax, label="P_ground [1/L^2]")
    ax.set_aspect("equal", adjustable="datalim")
    ax.set_title(f"Fig. 8b: landing density at z1f = {result.drop.z_ground:g}, no wind "
                 f"(TV exact-MC {c.tv:.3f}, {c.mc.n_failed} failed)", fontsize=9)
    return fig


def plot_fig8c(result: GroupDropResult):
    """Fig. 8c: the landing density in the shear wind (as Fig. 8b; grey dashes: the calm-air density),
    and the x1f marginals with and without wind (the paper's "spreading" and "shorter x1f").
    Returns a Figure."""
    import matplotlib.figure

    w, c = result.windy, result.calm
    fig = matplotlib.figure.Figure(figsize=(12.0, 4.8), layout="constrained")
    ax, ax2 = fig.subplots(1, 2, gridspec_kw={"width_ratios": [1.4, 1.0]})
    img = _draw_ground(ax, w, reference=c)
    fig.colorbar(img, ax=ax, label="P_ground [1/L^2]")
    ax.set_title(f"Fig. 8c: landing density, shear wind (TV exact-MC {w.tv:.3f}, {w.mc.n_failed} failed)",
                 fontsize=9)
    for case, name in ((c, "no wind"), (w, "shear wind")):
        xe = case.mc.x_edges
        ax2.stairs(case.p_exact.sum(axis=1) / np.diff(xe), xe, label=f"{name}, exact")
        ax2.stairs(case.p_mc.sum(axis=1) / np.diff(xe), xe, ls=":", label=f"{name}, Monte Carlo")
    ax2.set_xlabel("x1f [L]")
    ax2.set_ylabel("marginal density of x1f [1/L]")
    ax2.set_title(f"x1f spread x{result.spreading:.2f}; {100 * result.p_short:.0f} % land short of the calm mean",
                  fontsize=9)
    ax2.legend(fontsize=7)
    return fig
