"""The group drop's model (paper Sec. VI): :class:`GroupDrop` (the random drop points and the
start states), the winds, and the landing map with its Jacobian by complex step. The problem and
the paper's choices: :mod:`stochastic.group`."""

from __future__ import annotations

import dataclasses
import math
from collections.abc import Sequence

import numpy as np

from parachute_env import GlideParams
from parachute_env.dynamics import X1, Y1, Z1, initial_state
from parachute_env.simulate import (Outcomes, Status, check_array_bytes, cross_levels_field, default_max_time,
                                     model_field)
from parachute_env.validate import finite_real, generator, renamed, whole_number
from parachute_env.wind import ShearWind

from ..beta import BetaLaw, check_exponent

__all__ = ["GROUP_WIND", "PAPER_SHEAR", "GroupDrop", "LandingJacobian", "landing_jacobian"]

#: The paper's shear law as printed, along +x1 (a tailwind for the glide toward +x1).
PAPER_SHEAR = ShearWind()
#: The default reading: the same law blowing toward -x1 (against the glide); see the module docstring.
GROUP_WIND = ShearWind(scale=-0.23)
_DROP_POINTS = ("payload", "mass_centre")
_H = 1e-20  # complex step: no subtractive cancellation, so any tiny h gives the derivative to rounding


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

    @renamed(n="n_samples", rng="seed")
    def sample(self, n_samples: int, seed) -> tuple[np.ndarray, np.ndarray]:
        """``n_samples`` drop points (y1(0), z1(0)) drawn from ``seed`` (an int, a SeedSequence or a
        Generator; y first, then z)."""
        n_samples = whole_number("n_samples", n_samples, 1)
        check_array_bytes("n_samples", (n_samples, 11), hint=": fewer drops")  # their start states
        rng = generator("seed", seed)
        return self.y_law.sample(n_samples, rng), self.z_law.sample(n_samples, rng)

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
        seedlike = isinstance(drop, (int, np.random.Generator, np.random.SeedSequence))
        hint = "; the seed is the keyword seed=" if seedlike else ""
        raise ValueError(f"drop must be a GroupDrop, got {type(drop).__name__}{hint}")  # noqa: TRY004 (bad input is a ValueError)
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
