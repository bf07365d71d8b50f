"""Horizontal winds along +x1 (paper Sec. V and VI).

The wind protocol
-----------------
A wind is any callable ``wind(x1, z1, t) -> (V_w, dV_w/dx1, dV_w/dz1, dV_w/dt)``. ``x1`` and ``z1``
are the payload's earth coordinates (z1 positive down) as arrays of one shape, ``t`` is the time (a
scalar or an array of the same shape), and the four returned arrays broadcast like ``x1``. Every
quantity is nondimensional (velocities in V0*, lengths in L, time in L/V0*). The wind blows along
+x1 only, and the equations of motion feel it through its value (ground track) and its material
derivative DV_w/Dt (attitude and air velocity), so a constant wind only shifts the ground track.
Calm air is ``None``.

The three built-in winds below also carry a compact description that the compiled integrator
reads; any other callable runs on the numpy path of :mod:`parachute_env.simulate`.

The formula functions (``altitude_periodic``, ...) are written with array operations that mean the
same for numpy arrays and for scalars, so that one source serves numpy and the numba kernels.
"""

from __future__ import annotations

import dataclasses
from typing import Protocol, runtime_checkable

import numpy as np

from ._math import sincos
from .validate import finite_real

__all__ = [
    "Wind",
    "AltitudePeriodicWind",
    "TimePeriodicWind",
    "ShearWind",
    "altitude_periodic",
    "time_periodic",
    "shear",
]

# Kernel codes for the compiled integrator (parachute_env._kernels.wind_eval).
CALM, ALTITUDE_PERIODIC, TIME_PERIODIC, SHEAR = 0, 1, 2, 3
N_WIND_PARAMS = 4


@runtime_checkable
class Wind(Protocol):
    """What the integrators accept as a wind: ``wind(x1, z1, t) -> (V, dV/dx1, dV/dz1, dV/dt)``."""

    def __call__(self, x1, z1, t): ...


def altitude_periodic(x1, z1, t, mean, amplitude, omega, phase):
    """V_w = mean + amplitude * sin(omega * z1 + phase) and its partial derivatives."""
    arg = omega * z1 + phase
    zero = 0.0 * x1
    sa, ca = sincos(arg)
    return (mean + amplitude * sa + zero, zero, amplitude * omega * ca + zero, zero)


def time_periodic(x1, z1, t, mean, amplitude, omega, phase):
    """V_w = mean + amplitude * sin(omega * t + phase) and its partial derivatives."""
    arg = omega * t + phase
    zero = 0.0 * x1
    sa, ca = sincos(arg)
    return (mean + amplitude * sa + zero, zero, zero, amplitude * omega * ca + zero)


def shear(x1, z1, t, scale, x_gradient, exponent, z_ground):
    """V_w = scale (1 + x_gradient x1) (z_ground - z1)^exponent above the ground, 0 at and below it.

    The z-gradient grows like (z_ground - z1)^(exponent - 1): unbounded at the ground for
    exponent < 1 but integrable, so velocities stay continuous. At and below the
    ground every output is exactly 0 (no 0 * inf).
    """
    depth = z_ground - z1
    above = depth.real > 0.0
    # Where the payload is at or below the ground, raise 1 (not 0) to the power, then mask to 0.
    safe = depth * above + (1 - above)
    power = safe**exponent * above
    slope = 1.0 + x_gradient * x1
    return (
        scale * slope * power,
        scale * x_gradient * power,
        -exponent * scale * slope * safe ** (exponent - 1.0) * above,
        0.0 * x1,
    )


def _real_or_complex(a) -> np.ndarray:
    """float64, or complex128 for complex-step derivatives (which a float cast would silently drop)."""
    a = np.asarray(a)
    return a.astype(complex) if np.iscomplexobj(a) else a.astype(float)


#: Largest |phase| (rad) of the periodic winds. The compiled sine reduces its argument exactly only
#: for |argument| below about 2e8 (parachute_env._math), and beyond ~1e16 a float64 holds no
#: fraction of a period at all; reduce a larger phase modulo 2 pi first.
MAX_PHASE = 1e6


def _finite(cls_name: str, **values: float) -> tuple[float, ...]:
    out = tuple(finite_real(f"{cls_name}: {name}", value) for name, value in values.items())
    if "phase" in values and abs(out[list(values).index("phase")]) > MAX_PHASE:
        raise ValueError(f"{cls_name}: |phase| must be <= MAX_PHASE = {MAX_PHASE:g} rad (reduce it modulo 2 pi), "
                         f"got {out[list(values).index('phase')]:g}")
    return out


class _FormulaWind:
    """What the built-in winds share: a frozen dataclass whose fields are, in order, the parameters
    of its formula ``_formula(x1, z1, t, *fields)``, and whose kernel code is ``_code``.

    The fields are checked finite (a ``|phase|`` up to :data:`MAX_PHASE`) and stored as floats; the
    dataclass of each subclass gives its repr, equality and pickling."""

    _code: int
    _formula: staticmethod

    def _values(self) -> tuple[float, ...]:
        return tuple(getattr(self, f.name) for f in dataclasses.fields(self))

    def __post_init__(self) -> None:
        names = [f.name for f in dataclasses.fields(self)]
        values = _finite(type(self).__name__, **{name: getattr(self, name) for name in names})
        for name, value in zip(names, values):
            object.__setattr__(self, name, value)

    def __call__(self, x1, z1, t):
        return self._formula(_real_or_complex(x1), _real_or_complex(z1), t, *self._values())

    @property
    def kernel_spec(self) -> tuple[int, np.ndarray]:
        return self._code, np.array(self._values())


@dataclasses.dataclass(frozen=True)
class _PeriodicWind(_FormulaWind):
    """The fields of the two periodic winds, mean + amplitude sin(omega * (z1 or t) + phase)."""

    mean: float = 1.0
    amplitude: float = 0.1
    omega: float = 0.1
    phase: float = 0.0


@dataclasses.dataclass(frozen=True)
class AltitudePeriodicWind(_PeriodicWind):
    """Wind varying periodically with altitude: V_w = mean + amplitude sin(omega z1 + phase).

    Defaults are the paper's Sec. V law 1 + 0.1 sin(0.1 z1); the paper also runs omega = 0.4817
    and 2.0 (near and far from the characteristic frequencies 0.1942 and 0.4817).
    """

    _code = ALTITUDE_PERIODIC
    _formula = staticmethod(altitude_periodic)


@dataclasses.dataclass(frozen=True)
class TimePeriodicWind(_PeriodicWind):
    """Wind varying periodically with time: V_w = mean + amplitude sin(omega t + phase).

    The paper (Sec. V) ran 1 + 0.1 sin(Omega_t t) without giving Omega_t; the default omega = 0.1
    mirrors the altitude law's default.
    """

    _code = TIME_PERIODIC
    _formula = staticmethod(time_periodic)


@dataclasses.dataclass(frozen=True)
class ShearWind(_FormulaWind):
    """Shear wind of the group drop (Sec. VI): V_w = scale (1 + x_gradient x1) (z_ground - z1)^exponent.

    Defaults are the paper's 0.23 (1 + 0.03 x1) (60 - z1)^0.7, zero at and below z1 = z_ground.
    """

    _code = SHEAR
    _formula = staticmethod(shear)

    scale: float = 0.23
    x_gradient: float = 0.03
    exponent: float = 0.7
    z_ground: float = 60.0

    def __post_init__(self) -> None:
        super().__post_init__()
        if self.exponent <= 0.0:
            raise ValueError(f"ShearWind: exponent must be > 0 (a wind continuous at the ground), "
                             f"got {self.exponent}")


def kernel_spec(wind) -> tuple[int, np.ndarray] | None:
    """(code, params) for the compiled integrator, or None for a callable it cannot compile."""
    if wind is None:
        return CALM, np.zeros(N_WIND_PARAMS)
    if isinstance(wind, (AltitudePeriodicWind, TimePeriodicWind, ShearWind)):
        return wind.kernel_spec
    if not callable(wind):
        raise ValueError(f"wind must be None or a callable wind(x1, z1, t), got {wind!r}")
    return None
