"""Dryden turbulence (MIL-F-8785C / MIL-HDBK-1797) in the project's units, as frozen gust fields.

Units and conventions
---------------------
Speeds are in V0* (the steady-glide speed), lengths in L (the canopy-payload mass-centre distance),
as everywhere in :mod:`parachute_env`. The gusts are *frozen* turbulence (Taylor's hypothesis): a
field of the flown distance xi (in L) alone, which the parachute traverses.

The three components are those of the handbook: u along the mean wind (longitudinal), v across it
(lateral, horizontal) and w vertical. Their spectra are functions of the spatial frequency Omega
(rad per L), written in the handbook's **one-sided** convention: Phi(Omega) is defined for
Omega >= 0 and

    integral_0^inf Phi(Omega) dOmega = sigma^2,      R(xi) = integral_0^inf Phi(Omega) cos(Omega xi) dOmega,

so Phi is twice the two-sided density of the same process (:meth:`Dryden.psd` returns the formula
for any real Omega; it is even). The closed forms:

    Phi_u(Omega) = sigma_u^2 (2 L_u / pi) / (1 + (L_u Omega)^2),
    Phi_v(Omega) = sigma_v^2 (L_v / pi) (1 + 3 (L_v Omega)^2) / (1 + (L_v Omega)^2)^2   (w alike),
    R_u(xi) = sigma_u^2 exp(-|xi| / L_u),
    R_v(xi) = sigma_v^2 (1 - |xi| / (2 L_v)) exp(-|xi| / L_v)                          (w alike).

Realisations (exact discretisation)
-----------------------------------
The u component is the Ornstein-Uhlenbeck process of its spectrum: between grid points a distance
h apart, with a = exp(-h / L_u),

    z_{k+1} = a z_k + sqrt(1 - a^2) eps_k,        u_k = sigma_u z_k,

which is exact (the AR(1) of the continuous process) for any spacing. The v and w components are the
output of the handbook's shaping filter (1 + sqrt(3) L s) / (1 + L s)^2 driven by white noise. In
state coordinates scaled to a unit stationary covariance (the filter in controllable canonical form
has stationary covariance diag(L^3/4, L/4)), with r = h / L,

    Phi(r) = exp(-r) [[1 + r, r], [-r, 1 - r]],     z_{k+1} = Phi(r) z_k + chol(I - Phi Phi^T) eps_k,
    v_k = sigma_v (z_k1 + sqrt(3) z_k2) / 2,

since the filter's matrix A has the double eigenvalue -1/L, so exp(A h) = exp(-h/L) (I + h (A + I/L))
in closed form; ``c Phi(r) c^T`` with c = (1/2, sqrt(3)/2) is (1 - r/2) exp(-r), the closed-form
R_v. The initial state is drawn from the stationary distribution, so every realisation is a
sample of the stationary process, on any non-decreasing grid (uniform or not), without burn-in.

Random numbers: ``numpy.random.default_rng(seed)`` (:func:`parachute_env.validate.generator`)
draws one array of standard normals of shape (n, 5), row k holding eps for u and the two
components' eps for v and then w of the step into point k (row 0: the stationary initial states).

Gust tables: the gusts a trajectory flies
-----------------------------------------
:class:`GustTable` holds the gusts of N trajectories on a uniform grid of times t_k = k h (the
frozen field traversed at the nominal airspeed V0* = 1, so that the flown distance is xi = t: the
standard simulation of frozen turbulence, exact for a parachute flying at V0*; its airspeed
varies by a few per cent in flight), built by :meth:`Dryden.gust_table`. Between nodes the gusts
are the cubic Hermite interpolant with central-difference node slopes (C1, so that their time
derivative, which the dynamics need as the material derivative of the air velocity, is
continuous): the realisation band-limited at the grid's Nyquist frequency pi / h. With h = 0.5 L
that cut-off (6.3 rad/L) lies above every Dryden corner frequency 1/L_i of the handbook's models
at a parachute's heights (L_i of tens to hundreds of L) and above the parachute's own modes
(about 0.5-1 rad per unit time). The components are u along the mean wind's direction chi, v
across it (to its left, along (-sin chi, cos chi)) and w vertical, positive down like z1; they
enter the dynamics as the wind does (:mod:`parachute_env.dynamics`, "The wind vector").

Physical scale and the low-altitude model
-----------------------------------------
The only place a physical size enters is the handbook's low-altitude model, whose formulas are in
feet: :data:`LENGTH_SCALE_M` (L = 5 m, a canopy-payload mass-centre distance of a personnel or
light-cargo gliding parachute, whose suspension lines are about 5-7 m long) and
:data:`SPEED_SCALE_MPS` (V0* = 10 m/s, a gliding parachute's airspeed) are nominal values, passed
explicitly to :meth:`Dryden.low_altitude` to use others. MIL-F-8785C, Sec. 3.7.2 (h in ft, 10 ft <
h < 1000 ft, W20 the wind speed at 20 ft):

    L_w = h,   L_u = L_v = h / (0.177 + 0.000823 h)^1.2,
    sigma_w = 0.1 W20,   sigma_u / sigma_w = sigma_v / sigma_w = 1 / (0.177 + 0.000823 h)^0.4.

Ratios of lengths and of speeds need no scale, so in the project's units the model reads the same
with h and the lengths in L and W20 and the sigmas in V0*, except that the term 0.000823 h takes h
in feet: 0.000823 h_ft = 0.000823 (LENGTH_SCALE_M / 0.3048) h_L. The handbook's W20 are 15 kt
(light), 30 kt (moderate) and 45 kt (severe): 0.772, 1.543 and 2.315 V0* at V0* = 10 m/s.
"""

from __future__ import annotations

import functools
import math

import numpy as np

from ._kernels import dryden_tables
from .validate import finite_real, generator

__all__ = ["Dryden", "GustTable", "low_altitude_parameters", "LENGTH_SCALE_M", "SPEED_SCALE_MPS", "FOOT_M", "KNOT_MPS",
           "W20_LIGHT_KT", "W20_MODERATE_KT", "W20_SEVERE_KT"]

#: The nominal physical size of L (m) and of V0* (m/s), see the module docstring.
LENGTH_SCALE_M = 5.0
SPEED_SCALE_MPS = 10.0
#: One foot and one knot in SI.
FOOT_M = 0.3048
KNOT_MPS = 1852.0 / 3600.0
#: The handbook's wind speeds at 20 ft for light, moderate and severe low-altitude turbulence (kt).
W20_LIGHT_KT, W20_MODERATE_KT, W20_SEVERE_KT = 15.0, 30.0, 45.0

_COMPONENTS = ("u", "v", "w")
_SQRT3 = math.sqrt(3.0)


def _triple(name: str, values, *, positive: bool) -> tuple[float, float, float]:
    arr = np.asarray(values)
    if arr.dtype.kind not in "iuf" or arr.shape != (3,):
        raise ValueError(f"Dryden: {name} must be three real numbers (u, v, w), got {values!r}")
    return tuple(finite_real(f"Dryden: {name}[{k}] ({c})", float(arr[k]), positive=positive, nonneg=not positive)
                 for k, c in enumerate(_COMPONENTS))


def low_altitude_parameters(height, w20, *, length_scale_m: float = LENGTH_SCALE_M):
    """The handbook's low-altitude intensities and scales at ``height`` (in L), for the wind speed
    ``w20`` at 20 ft (in V0*): ``(sigma, length)``, each of shape ``np.shape(height) + (3,)``
    (components u, v, w), in V0* and L. ValueError unless 10 ft <= height <= 1000 ft (the
    model's range) with L = ``length_scale_m`` metres, and w20 >= 0.

    >>> s, l = low_altitude_parameters(100.0, 1.0)   # 100 L = 500 m = 1640 ft: above the range
    Traceback (most recent call last):
    ...
    ValueError: low_altitude_parameters: height must lie in [10, 1000] ft (0.6096 to 60.96 L at L = 5 m), got 100 L = 1640 ft
    """
    scale = finite_real("low_altitude_parameters: length_scale_m", length_scale_m, positive=True)
    w20 = finite_real("low_altitude_parameters: w20", w20, nonneg=True)
    h = np.asarray(height, dtype=float)
    h_ft = h * (scale / FOOT_M)
    ok = np.isfinite(h_ft) & (h_ft >= 10.0) & (h_ft <= 1000.0)
    if not ok.all():
        bad = float(h.reshape(-1)[np.argmin(ok.reshape(-1))])
        lo, hi = 10.0 * FOOT_M / scale, 1000.0 * FOOT_M / scale
        raise ValueError(f"low_altitude_parameters: height must lie in [10, 1000] ft ({lo:.4g} to {hi:.4g} L at "
                         f"L = {scale:g} m), got {bad:g} L = {bad * scale / FOOT_M:.4g} ft")
    base = 0.177 + 0.000823 * h_ft
    sigma_w = 0.1 * w20 + 0.0 * h
    sigma_uv = sigma_w / base**0.4
    length_uv = h / base**1.2
    sigma = np.stack([sigma_uv, sigma_uv, sigma_w], axis=-1)
    length = np.stack([length_uv, length_uv, h], axis=-1)
    return sigma, length


class Dryden:
    """Dryden turbulence with intensities ``sigma = (sigma_u, sigma_v, sigma_w)`` (V0*, >= 0) and
    scale lengths ``length = (L_u, L_v, L_w)`` (L, > 0): the spectra, autocorrelations and frozen
    realisations of the module docstring.

    >>> d = Dryden(sigma=(0.1, 0.1, 0.05), length=(20.0, 20.0, 10.0))
    >>> g = d.realise(np.linspace(0.0, 100.0, 501), seed=3)
    >>> g.shape
    (501, 3)
    >>> bool(np.array_equal(g, d.realise(np.linspace(0.0, 100.0, 501), seed=3)))
    True
    >>> d.autocorrelation(0.0).tolist()
    [0.010000000000000002, 0.010000000000000002, 0.0025000000000000005]
    >>> Dryden(sigma=(0.1, -1.0, 0.1), length=(1.0, 1.0, 1.0))
    Traceback (most recent call last):
    ...
    ValueError: Dryden: sigma[1] (v) must be >= 0, got -1.0
    """

    def __init__(self, sigma=(0.1, 0.1, 0.1), length=(10.0, 10.0, 10.0)):
        self.sigma = _triple("sigma", sigma, positive=False)
        self.length = _triple("length", length, positive=True)

    @classmethod
    def low_altitude(cls, height: float, w20: float, *, length_scale_m: float = LENGTH_SCALE_M) -> "Dryden":
        """The handbook's low-altitude turbulence at one ``height`` (L) for the 20-ft wind ``w20``
        (V0*), see :func:`low_altitude_parameters`."""
        if np.ndim(height) != 0:
            raise ValueError(f"Dryden.low_altitude: height must be one number, got shape {np.shape(height)}")
        height = finite_real("Dryden.low_altitude: height", height, positive=True)
        sigma, length = low_altitude_parameters(height, w20, length_scale_m=length_scale_m)
        return cls(sigma=tuple(sigma.tolist()), length=tuple(length.tolist()))

    def __repr__(self) -> str:
        return f"Dryden(sigma={self.sigma}, length={self.length})"

    def __eq__(self, other) -> bool:
        return isinstance(other, Dryden) and (self.sigma, self.length) == (other.sigma, other.length)

    __hash__ = None

    @staticmethod
    def _real_array(name: str, values) -> np.ndarray:
        a = np.asarray(values)
        if a.dtype.kind not in "iuf":
            raise ValueError(f"Dryden.{name} must be real numbers, got dtype {a.dtype}")
        a = a.astype(float)
        if not np.isfinite(a).all():
            raise ValueError(f"Dryden.{name} must be finite")
        return a

    def psd(self, Omega) -> np.ndarray:
        """The one-sided spectra Phi_u, Phi_v, Phi_w at spatial frequencies ``Omega`` (rad / L):
        shape ``np.shape(Omega) + (3,)``, in V0*^2 L; integral over [0, inf) = sigma^2."""
        Om = self._real_array("psd: Omega", Omega)[..., None]
        s2 = np.square(self.sigma)
        Lu, Lv, Lw = self.length
        out = np.empty(Om.shape[:-1] + (3,))
        out[..., 0:1] = s2[0] * (2.0 * Lu / math.pi) / (1.0 + (Lu * Om) ** 2)
        for k, L in ((1, Lv), (2, Lw)):
            x2 = (L * Om) ** 2
            out[..., k:k + 1] = s2[k] * (L / math.pi) * (1.0 + 3.0 * x2) / (1.0 + x2) ** 2
        return out

    def autocorrelation(self, xi) -> np.ndarray:
        """R_u, R_v, R_w at separations ``xi`` (L): shape ``np.shape(xi) + (3,)``, in V0*^2."""
        a = np.abs(self._real_array("autocorrelation: xi", xi))[..., None]
        s2 = np.square(self.sigma)
        Lu, Lv, Lw = self.length
        out = np.empty(a.shape[:-1] + (3,))
        out[..., 0:1] = s2[0] * np.exp(-a / Lu)
        out[..., 1:2] = s2[1] * (1.0 - a / (2.0 * Lv)) * np.exp(-a / Lv)
        out[..., 2:3] = s2[2] * (1.0 - a / (2.0 * Lw)) * np.exp(-a / Lw)
        return out

    @staticmethod
    def _steps(caller: str, distance) -> np.ndarray:
        """The spacings of a valid grid (ValueError naming ``caller`` otherwise)."""
        xi = np.asarray(distance)
        if xi.dtype.kind not in "iuf" or xi.ndim != 1 or xi.size == 0:
            raise ValueError(f"Dryden.{caller}: distance must be a non-empty 1-D array of real numbers, got "
                             f"{xi.dtype} of shape {xi.shape}")
        xi = xi.astype(float)
        if not np.isfinite(xi).all():
            raise ValueError(f"Dryden.{caller}: distance must be finite")
        h = np.diff(xi)
        if (h < 0.0).any():
            k = int(np.argmax(h < 0.0))
            raise ValueError(f"Dryden.{caller}: distance must be non-decreasing, got distance[{k + 1}] = {xi[k + 1]} "
                             f"< distance[{k}] = {xi[k]}")
        return h

    def realise(self, distance, seed) -> np.ndarray:
        """Gust velocities (u, v, w) in V0* at the flown distances ``distance`` (L; a non-empty,
        finite, non-decreasing 1-D array, uniform or not): shape (len(distance), 3). One
        realisation of the stationary process per ``seed`` (an int >= 0, a SeedSequence or a
        Generator), exact at the grid points for any spacing (module docstring)."""
        h = self._steps("realise", distance)
        eps = generator("Dryden.realise: seed", seed).standard_normal((h.size + 1, 5))
        out = np.empty((h.size + 1, 3))
        out[:, 0] = self.sigma[0] * _ou(h / self.length[0], eps[:, 0])
        out[:, 1] = self.sigma[1] * _second_order(h / self.length[1], eps[:, 1], eps[:, 2])
        out[:, 2] = self.sigma[2] * _second_order(h / self.length[2], eps[:, 3], eps[:, 4])
        return out

    def realise_many(self, distance, seeds) -> np.ndarray:
        """One realisation per seed on one grid, shape (len(seeds), len(distance), 3): row k is
        ``realise(distance, seeds[k])`` bit for bit (the recursion runs over all of them at once,
        the same operations in the same order). For the gust tables of a batch of trajectories,
        e.g. ``seeds = numpy.random.SeedSequence(seed).spawn(n)``: each trajectory's gusts then
        depend on its own seed only, however the batch is split."""
        h = self._steps("realise_many", distance)
        seeds = list(seeds)
        if not seeds:
            raise ValueError("Dryden.realise_many: seeds must hold at least one seed, got none")
        eps = np.stack([generator(f"Dryden.realise_many: seeds[{k}]", s).standard_normal((h.size + 1, 5))
                        for k, s in enumerate(seeds)], axis=-1)  # (n points, 5, n seeds)
        out = np.empty((len(seeds), h.size + 1, 3))
        out[:, :, 0] = (self.sigma[0] * _ou(h / self.length[0], eps[:, 0])).T
        out[:, :, 1] = (self.sigma[1] * _second_order(h / self.length[1], eps[:, 1], eps[:, 2])).T
        out[:, :, 2] = (self.sigma[2] * _second_order(h / self.length[2], eps[:, 3], eps[:, 4])).T
        return out


    def gust_table(self, duration: float, seeds, *, spacing: float = 0.5) -> "GustTable":
        """The gusts of one trajectory per seed over [0, ``duration``] (time = flown distance, L):
        a :class:`GustTable` on the grid t_k = k ``spacing``, k = 0 ... ceil(duration / spacing),
        whose row j is ``realise(grid, seeds[j])`` bit for bit (the same draws, the same
        arithmetic, compiled). ``seeds``: ints >= 0, SeedSequences or Generators (a Generator is
        advanced by the draws), e.g. ``numpy.random.SeedSequence(seed).spawn(n)``."""
        duration = finite_real("Dryden.gust_table: duration", duration, nonneg=True)
        spacing = finite_real("Dryden.gust_table: spacing", spacing, positive=True)
        K = int(math.ceil(duration / spacing)) + 1
        K = max(K, 2)
        seeds = list(seeds)
        if not seeds:
            raise ValueError("Dryden.gust_table: seeds must hold at least one seed, got none")
        eps = np.empty((len(seeds), K, 5))
        for j, s in enumerate(seeds):
            generator(f"Dryden.gust_table: seeds[{j}]", s).standard_normal((K, 5), out=eps[j])
        return GustTable(self.tables(eps, spacing), spacing)

    def tables(self, eps: np.ndarray, spacing: float) -> np.ndarray:
        """Realisations (n, K, 3) on the uniform grid of ``spacing`` from standard normals ``eps``
        (n, K, 5) laid out as :meth:`realise` draws them (compiled; row j equals ``realise`` of a
        generator whose next draws are eps[j])."""
        sigma, ou, second_v, second_w = _table_coefficients(float(spacing), self.sigma, self.length)
        out = np.empty(eps.shape[:2] + (3,))
        dryden_tables(np.ascontiguousarray(eps, dtype=np.float64), sigma, ou, second_v, second_w, out)
        return out


@functools.lru_cache(maxsize=256)
def _table_coefficients(spacing: float, sigma: tuple, length: tuple) -> tuple:
    """The recursions' coefficients of :meth:`Dryden.tables` at one grid ``spacing`` (the same for
    every table of one model: computed once; the kernel reads the arrays, never writes them)."""
    r = np.array([spacing])
    ou = np.array([np.exp(-r / length[0])[0], np.sqrt(-np.expm1(-2.0 * (r / length[0])))[0]])
    return (np.array(sigma), ou, _second_order_coefficients(r / length[1]).ravel(),
            _second_order_coefficients(r / length[2]).ravel())


class GustTable:
    """The gusts (u, v, w) of N trajectories at times t_k = k ``spacing`` (module docstring, "Gust
    tables"): ``values`` of shape (N, K, 3), K >= 2, in V0*; between nodes the cubic Hermite with
    central-difference slopes (second-order one-sided at the ends), before t = 0 the first node,
    after the last node the last one held.

    >>> table = GustTable(np.array([[[0.0, 0.0, 0.0], [1.0, 0.0, 0.0], [2.0, 0.0, 0.0]]]), 0.5)
    >>> g, dg = table.at([0.25, 0.75])
    >>> g[0, :, 0].tolist(), dg[0, :, 0].tolist()
    ([0.5, 1.5], [2.0, 2.0])
    """

    def __init__(self, values, spacing: float):
        v = np.asarray(values)
        if v.dtype.kind not in "iuf" or v.ndim != 3 or v.shape[2] != 3 or v.shape[1] < 2 or v.shape[0] < 1:
            raise ValueError(f"GustTable: values must be real numbers of shape (N, K, 3) with N >= 1 and K >= 2, "
                             f"got {v.dtype} of shape {v.shape}")
        v = np.ascontiguousarray(v, dtype=np.float64)
        if not np.isfinite(v).all():
            raise ValueError("GustTable: values must be finite")
        self.values = v
        self.spacing = finite_real("GustTable: spacing", spacing, positive=True)
        self.slopes = node_slopes(v)

    @property
    def n(self) -> int:
        """Trajectories (rows)."""
        return self.values.shape[0]

    @property
    def duration(self) -> float:
        """Time the nodes cover, (K - 1) spacing."""
        return (self.values.shape[1] - 1) * self.spacing

    def __len__(self) -> int:
        return self.n

    def __repr__(self) -> str:
        return f"GustTable(n={self.n}, nodes={self.values.shape[1]}, spacing={self.spacing})"

    def rows(self, idx) -> "GustTable":
        """The table of rows ``idx`` (an index array, mask or slice)."""
        return GustTable(self.values[idx].reshape(-1, *self.values.shape[1:]), self.spacing)

    @classmethod
    def calm(cls, n: int, duration: float, spacing: float = 0.5) -> "GustTable":
        """No gusts, as a table: n rows of zeros over [0, duration]."""
        K = max(int(math.ceil(duration / spacing)) + 1, 2)
        return cls(np.zeros((n, K, 3)), spacing)

    def at(self, t, rows=None) -> tuple[np.ndarray, np.ndarray]:
        """The gusts and their time derivatives of every row (or of ``rows``) at times ``t``
        (1-D): two arrays of shape (rows, len(t), 3), the interpolation the kernels fly."""
        t = np.atleast_1d(np.asarray(t, dtype=float))
        V = self.values if rows is None else self.values[rows].reshape(-1, *self.values.shape[1:])
        Mt = self.slopes if rows is None else self.slopes[rows].reshape(-1, *self.slopes.shape[1:])
        h, K = self.spacing, V.shape[1]
        r = t / h
        k = np.clip(np.floor(r).astype(np.int64), 0, K - 2)
        s = np.clip(r - k, 0.0, 1.0)[None, :, None]
        before, after = r < 0.0, r >= K - 1
        a, b, ma, mb = V[:, k], V[:, k + 1], Mt[:, k], Mt[:, k + 1]
        s2, s3 = s * s, s * s * s
        g = (2 * s3 - 3 * s2 + 1) * a + (s3 - 2 * s2 + s) * ma + (3 * s2 - 2 * s3) * b + (s3 - s2) * mb
        dg = ((6 * s2 - 6 * s) * (a - b) + (3 * s2 - 4 * s + 1) * ma + (3 * s2 - 2 * s) * mb) / h
        g[:, before], dg[:, before] = V[:, :1], 0.0
        g[:, after], dg[:, after] = V[:, -1:], 0.0
        return g, dg


def node_slopes(values: np.ndarray) -> np.ndarray:
    """The node spacing times the node slopes of gust tables ``values`` (N, K, 3), K >= 2: central
    differences, second-order one-sided at the ends (what :class:`GustTable` and the kernels
    interpolate with)."""
    m = np.empty_like(values)
    if values.shape[1] == 2:
        m[:] = values[:, 1:2] - values[:, 0:1]
        return m
    m[:, 1:-1] = 0.5 * (values[:, 2:] - values[:, :-2])
    # second-order one-sided differences at the ends
    m[:, 0] = 0.5 * (4.0 * values[:, 1] - 3.0 * values[:, 0] - values[:, 2])
    m[:, -1] = 0.5 * (3.0 * values[:, -1] - 4.0 * values[:, -2] + values[:, -3])
    return m


def _second_order_coefficients(r: np.ndarray) -> np.ndarray:
    """(E, r, c11, c21, c22) of the second-order recursion at steps r (shape (n,)), shape (5, n):
    the numbers :func:`_second_order` steps with (E = exp(-r), the Cholesky factor c of
    I - Phi Phi^T)."""
    E = np.exp(-r)
    E2 = E * E
    # I - Phi Phi^T = [[1 - E2 (1 + 2r + 2r^2), 2 r^2 E2], [2 r^2 E2, 1 - E2 (1 - 2r + 2r^2)]], the
    # diagonal written with expm1 against the cancellation at small r.
    om = -np.expm1(-2.0 * r)
    q11 = np.maximum(om - E2 * (2.0 * r + 2.0 * r * r), 0.0)
    q22 = np.maximum(om + E2 * (2.0 * r - 2.0 * r * r), 0.0)
    q12 = 2.0 * r * r * E2
    c11 = np.sqrt(q11)
    c21 = np.divide(q12, c11, out=np.zeros_like(q12), where=c11 > 0.0)
    c22 = np.sqrt(np.maximum(q22 - c21 * c21, 0.0))
    return np.array([E, r, c11, c21, c22])


def _ou(r: np.ndarray, eps: np.ndarray) -> np.ndarray:
    """Unit-variance exponentially correlated samples at steps r = h / L (exact AR(1)); ``eps`` of
    shape (n,), or (n, m) for m sequences at once (the same operations, vectorised)."""
    a = np.exp(-r)
    b = np.sqrt(-np.expm1(-2.0 * r))
    if eps.ndim == 2:
        z = np.empty(eps.shape)
        z[0] = zk = eps[0]
        for k in range(1, eps.shape[0]):
            z[k] = zk = a[k - 1] * zk + b[k - 1] * eps[k]
        return z
    z = np.empty(eps.size)
    zk = float(eps[0])
    z[0] = zk
    for k, (ak, bk, e) in enumerate(zip(a.tolist(), b.tolist(), eps[1:].tolist()), start=1):
        zk = ak * zk + bk * e
        z[k] = zk
    return z


def _second_order(r: np.ndarray, e1: np.ndarray, e2: np.ndarray) -> np.ndarray:
    """Unit-variance samples of the Dryden lateral/vertical form at steps r = h / L: the normalised
    state recursion of the module docstring, output (z1 + sqrt(3) z2) / 2."""
    E, _, c11, c21, c22 = _second_order_coefficients(r)
    if e1.ndim == 2:
        y = np.empty(e1.shape)
        z1, z2 = e1[0], e2[0]
        y[0] = 0.5 * (z1 + _SQRT3 * z2)
        for k in range(1, e1.shape[0]):
            Ek, rk, n1, n2 = E[k - 1], r[k - 1], e1[k], e2[k]
            z1, z2 = (Ek * ((1.0 + rk) * z1 + rk * z2) + c11[k - 1] * n1,
                      Ek * (-rk * z1 + (1.0 - rk) * z2) + c21[k - 1] * n1 + c22[k - 1] * n2)
            y[k] = 0.5 * (z1 + _SQRT3 * z2)
        return y
    z1, z2 = float(e1[0]), float(e2[0])
    y = np.empty(e1.size)
    y[0] = 0.5 * (z1 + _SQRT3 * z2)
    rows = zip(E.tolist(), r.tolist(), c11.tolist(), c21.tolist(), c22.tolist(), e1[1:].tolist(), e2[1:].tolist())
    for k, (Ek, rk, a11, a21, a22, n1, n2) in enumerate(rows, start=1):
        z1, z2 = Ek * ((1.0 + rk) * z1 + rk * z2) + a11 * n1, Ek * (-rk * z1 + (1.0 - rk) * z2) + a21 * n1 + a22 * n2
        y[k] = 0.5 * (z1 + _SQRT3 * z2)
    return y
