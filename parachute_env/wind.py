"""Horizontal winds along +x1 (paper Sec. V and VI), or along any horizontal direction.

The wind protocol
-----------------
A wind is any callable ``wind(x1, z1, t) -> (V_w, dV_w/dx1, dV_w/dz1, dV_w/dt)``. ``x1`` and ``z1``
are the payload's earth coordinates (z1 positive down) as arrays of one shape, ``t`` is the time (a
scalar or an array of the same shape), and the four returned arrays broadcast like ``x1``. Every
quantity is nondimensional (velocities in V0*, lengths in L, time in L/V0*). The wind blows along
+x1 only, and the equations of motion feel it through its value (ground track) and its material
derivative DV_w/Dt (attitude and air velocity), so a constant wind only shifts the ground track.
Calm air is ``None``.

A wind's direction
------------------
Each built-in wind has a last field ``direction`` (chi, radians, default 0): it blows along the
horizontal unit vector e = (cos chi, sin chi) (from +x1 towards +y1), and its formula is a function
of the along-wind coordinate s = x1 cos chi + y1 sin chi instead of x1 (so that rotating the wind
and the parachute's start together about the vertical rotates the whole problem: the derivation is
in :mod:`parachute_env.dynamics`, "The wind vector"). ``direction = 0`` is the wind along +x1, bit
for bit. A wind with ``direction != 0`` runs through :func:`parachute_env.dynamics.state_derivative`,
the compiled kernels (``descend(..., backend="numba")``, the environments) and ``along``; calling
it through the protocol above (which passes x1, not s, and returns no direction) is a ValueError
rather than a silently wrong wind, and so is the numpy backend of :mod:`parachute_env.simulate`,
which does not carry a direction yet.

The three built-in winds below also carry a compact description that the compiled integrator
reads; any other callable runs on the numpy path of :mod:`parachute_env.simulate`.

The formula functions (``altitude_periodic``, ...) are written with array operations that mean the
same for numpy arrays and for scalars, so that one source serves numpy and the numba kernels.
"""

from __future__ import annotations

import dataclasses
import functools
from typing import Protocol, runtime_checkable

import numpy as np

from ._math import sincos
from .validate import finite_real

__all__ = [
    "Wind",
    "AltitudePeriodicWind",
    "TimePeriodicWind",
    "ShearWind",
    "WindBatch",
    "forecast_wind",
    "kernel_row",
    "altitude_periodic",
    "time_periodic",
    "shear",
]

# Kernel codes for the compiled integrator (parachute_env._kernels.wind_eval).
CALM, ALTITUDE_PERIODIC, TIME_PERIODIC, SHEAR = 0, 1, 2, 3
#: The kernels' parameters per wind: the formula's four and the direction (radians, last).
N_WIND_PARAMS = 5
N_FORMULA_PARAMS = 4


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


@functools.cache
def _field_names(cls) -> tuple[str, ...]:
    """The dataclass fields of a built-in wind class, in order (looked up once per class: a wind
    is built for every episode of a preset that draws its wind)."""
    return tuple(f.name for f in dataclasses.fields(cls))


class _FormulaWind:
    """What the built-in winds share: a frozen dataclass whose fields are, in order, the parameters
    of its formula ``_formula(x1, z1, t, *fields)``, and whose kernel code is ``_code``.

    The fields are checked finite (a ``|phase|`` up to :data:`MAX_PHASE`) and stored as floats; the
    dataclass of each subclass gives its repr, equality and pickling."""

    _code: int
    _formula: staticmethod

    def _values(self) -> tuple[float, ...]:
        """Every field, the formula's and then the direction: the kernels' row."""
        return tuple(getattr(self, name) for name in _field_names(type(self)))

    def _formula_values(self) -> tuple[float, ...]:
        return self._values()[:N_FORMULA_PARAMS]

    def __repr__(self) -> str:
        # The direction is shown only where it is not 0: a wind along +x1 reads as it always did.
        shown = [n for n in _field_names(type(self)) if n != "direction" or self.direction != 0.0]
        return f"{type(self).__name__}({', '.join(f'{n}={getattr(self, n)!r}' for n in shown)})"

    def __post_init__(self) -> None:
        names = _field_names(type(self))
        values = _finite(type(self).__name__, **{name: getattr(self, name) for name in names})
        for name, value in zip(names, values):
            object.__setattr__(self, name, value)

    def __call__(self, x1, z1, t):
        if self.direction != 0.0:
            raise ValueError(f"{type(self).__name__}(direction={self.direction}) blows along (cos chi, sin chi), "
                             "not +x1: the wind protocol wind(x1, z1, t) cannot give it. Use "
                             "parachute_env.dynamics.state_derivative, the numba backend or .along(s, z1, t)")
        return self.along(x1, z1, t)

    def along(self, s, z1, t):
        """(V_w, dV_w/ds, dV_w/dz1, dV_w/dt) at the along-wind coordinate ``s`` = x1 cos chi +
        y1 sin chi (``s = x1`` for direction 0): the wind's speed along its direction."""
        return self._formula(_real_or_complex(s), _real_or_complex(z1), t, *self._formula_values())

    @property
    def kernel_spec(self) -> tuple[int, np.ndarray]:
        return self._code, np.array(self._values())


@dataclasses.dataclass(frozen=True, repr=False)
class _PeriodicWind(_FormulaWind):
    """The fields of the two periodic winds, mean + amplitude sin(omega * (z1 or t) + phase)."""

    mean: float = 1.0
    amplitude: float = 0.1
    omega: float = 0.1
    phase: float = 0.0
    direction: float = 0.0


@dataclasses.dataclass(frozen=True, repr=False)
class AltitudePeriodicWind(_PeriodicWind):
    """Wind varying periodically with altitude: V_w = mean + amplitude sin(omega z1 + phase).

    Defaults are the paper's Sec. V law 1 + 0.1 sin(0.1 z1); the paper also runs omega = 0.4817
    and 2.0 (near and far from the characteristic frequencies 0.1942 and 0.4817).
    """

    _code = ALTITUDE_PERIODIC
    _formula = staticmethod(altitude_periodic)


@dataclasses.dataclass(frozen=True, repr=False)
class TimePeriodicWind(_PeriodicWind):
    """Wind varying periodically with time: V_w = mean + amplitude sin(omega t + phase).

    The paper (Sec. V) ran 1 + 0.1 sin(Omega_t t) without giving Omega_t; the default omega = 0.1
    mirrors the altitude law's default.
    """

    _code = TIME_PERIODIC
    _formula = staticmethod(time_periodic)


@dataclasses.dataclass(frozen=True, repr=False)
class ShearWind(_FormulaWind):
    """Shear wind of the group drop (Sec. VI): V_w = scale (1 + x_gradient x1) (z_ground - z1)^exponent.

    Defaults are the paper's 0.23 (1 + 0.03 x1) (60 - z1)^0.7, zero at and below z1 = z_ground.
    With a ``direction`` chi, x1 is the along-wind coordinate s = x1 cos chi + y1 sin chi.
    """

    _code = SHEAR
    _formula = staticmethod(shear)

    scale: float = 0.23
    x_gradient: float = 0.03
    exponent: float = 0.7
    z_ground: float = 60.0
    direction: float = 0.0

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


def kernel_row(wind) -> np.ndarray:
    """A built-in wind (or None, calm air) as one float64 row of 1 + N_WIND_PARAMS numbers: its
    kernel code, then its parameters (:func:`kernel_spec`): the layout of the forecast an env
    tells in ``info["wind_forecast"]``. ValueError for any other callable (which has no row).

    >>> kernel_row(AltitudePeriodicWind(omega=0.3)).tolist()
    [1.0, 1.0, 0.1, 0.3, 0.0, 0.0]
    """
    spec = kernel_spec(wind)
    if spec is None:
        raise ValueError(f"only calm air (None) and the built-in winds have a kernel row, got {wind!r}")
    return np.concatenate([[float(spec[0])], spec[1]])


def forecast_wind(row):
    """The wind object of a kernel row (:func:`kernel_row`; an env's ``info["wind_forecast"]``):
    a built-in wind, or None for calm air (code 0). ``kernel_row(forecast_wind(row))`` gives the
    row back, bit for bit (calm air: zeros). ValueError for a row of another shape, an unknown
    code or values the wind refuses.

    >>> forecast_wind([3.0, 0.23, 0.03, 0.7, 60.0, 0.5])
    ShearWind(scale=0.23, x_gradient=0.03, exponent=0.7, z_ground=60.0, direction=0.5)
    >>> forecast_wind(np.zeros(6)) is None
    True
    """
    arr = np.asarray(row)
    if arr.dtype.kind not in "iuf" or arr.shape != (1 + N_WIND_PARAMS,):
        raise ValueError(f"a forecast row must hold {1 + N_WIND_PARAMS} real numbers (code, four formula "
                         f"parameters, direction), got {row!r}")
    code = float(arr[0])
    if code == CALM:
        return None
    if code not in _CLASSES:
        raise ValueError(f"a forecast row's code must be CALM (0), ALTITUDE_PERIODIC (1), TIME_PERIODIC (2) or "
                         f"SHEAR (3), got {arr[0]!r}")
    return _CLASSES[int(code)](*(float(v) for v in arr[1:]))


# --- batches of built-in winds, as arrays -------------------------------------------------------------

#: The built-in wind of each kernel code; calm air (CALM) is None.
_CLASSES = {ALTITUDE_PERIODIC: AltitudePeriodicWind, TIME_PERIODIC: TimePeriodicWind, SHEAR: ShearWind}
_FORMULAS = {ALTITUDE_PERIODIC: altitude_periodic, TIME_PERIODIC: time_periodic, SHEAR: shear}


def _param_names(code: int) -> tuple[str, ...]:
    cls = _CLASSES.get(code)
    return tuple(f.name for f in dataclasses.fields(cls)) if cls else ("p0", "p1", "p2", "p3", "direction")


@dataclasses.dataclass(frozen=True, eq=False)
class WindBatch:
    """N built-in winds (calm air included) in the compiled kernels' layout: a wind code per
    trajectory and its parameters, what :func:`kernel_spec` gives for one wind.

    Attributes
    ----------
    codes : ndarray of int64, shape (n,)
        CALM (0), ALTITUDE_PERIODIC (1), TIME_PERIODIC (2) or SHEAR (3).
    params : ndarray of float64, shape (n, N_WIND_PARAMS)
        Row k holds the fields of trajectory k's wind in declaration order: (mean, amplitude,
        omega, phase, direction) for the periodic winds, (scale, x_gradient, exponent, z_ground,
        direction) for the shear; ignored for calm air. Given with 4 columns (the layout before
        the direction existed), the direction is 0 (the wind along +x1).

    ``codes`` may be one code and ``params`` one row (4,): they are broadcast to the other's
    length; a batch of length 1 applies to a batch of trajectories of any size. The values are
    checked as the wind classes check theirs (finite, |phase| <= MAX_PHASE, shear exponent > 0),
    and a ValueError names the field and the first trajectory at fault. Build one from arrays with
    :meth:`altitude_periodic`, :meth:`time_periodic` or :meth:`shear` (numbers broadcast), or from
    wind objects with :meth:`from_winds`. The integrators (:func:`parachute_env.simulate.descend`,
    :func:`~parachute_env.simulate.advance`, either backend) and
    :meth:`parachute_env.envs.task.GlideTask.set_rows` take a batch where they take one wind per
    trajectory, without a Python object per trajectory, and give the results of the sequence
    ``list(batch)`` bit for bit. The arrays are read-only copies.

    >>> w = WindBatch.altitude_periodic(amplitude=[0.1, 0.2], phase=0.5)
    >>> len(w), w.params.tolist()
    (2, [[1.0, 0.1, 0.1, 0.5, 0.0], [1.0, 0.2, 0.1, 0.5, 0.0]])
    >>> w[1]
    AltitudePeriodicWind(mean=1.0, amplitude=0.2, omega=0.1, phase=0.5)
    >>> WindBatch.altitude_periodic(omega=[0.1, float("nan")])
    Traceback (most recent call last):
    ...
    ValueError: WindBatch: omega[1] must be finite, got nan
    """

    codes: np.ndarray
    params: np.ndarray

    def __post_init__(self) -> None:
        codes, params = np.asarray(self.codes), np.asarray(self.params)
        if codes.dtype.kind not in "iu" or codes.ndim > 1:
            raise ValueError(f"WindBatch: codes must be an integer or a 1-D integer array, got {self.codes!r}")
        if (params.dtype.kind not in "iuf" or params.ndim not in (1, 2)
                or params.shape[-1] not in (N_FORMULA_PARAMS, N_WIND_PARAMS)):
            raise ValueError(f"WindBatch: params must be real numbers of shape ({N_FORMULA_PARAMS},) or "
                             f"(n, {N_FORMULA_PARAMS}) (direction 0), or ({N_WIND_PARAMS},) or (n, {N_WIND_PARAMS}) "
                             f"(the direction last), got {params.dtype} of shape {params.shape}")
        if params.shape[-1] == N_FORMULA_PARAMS:
            params = np.concatenate([params, np.zeros(params.shape[:-1] + (1,), dtype=params.dtype)], axis=-1)
        n_codes = codes.size if codes.ndim else 1
        n_params = params.shape[0] if params.ndim == 2 else 1
        if 0 in (n_codes, n_params) or (n_codes != n_params and 1 not in (n_codes, n_params)):
            raise ValueError(f"WindBatch: codes ({n_codes}) and params ({n_params}) must have one length "
                             f"(or length 1), at least 1")
        n = max(n_codes, n_params)
        codes = np.array(np.broadcast_to(codes.reshape(-1), (n,)), dtype=np.int64)
        params = np.array(np.broadcast_to(params.reshape(-1, N_WIND_PARAMS), (n, N_WIND_PARAMS)), dtype=np.float64)
        known = np.isin(codes, (CALM, *_CLASSES))
        if not known.all():
            k = int(np.argmin(known))
            raise ValueError(f"WindBatch: codes[{k}] must be CALM (0), ALTITUDE_PERIODIC (1), TIME_PERIODIC (2) "
                             f"or SHEAR (3), got {codes[k]}")
        for code in np.unique(codes):
            rows = np.flatnonzero(codes == code)
            for j, name in enumerate(_param_names(int(code))):
                col = params[rows, j]
                for bad, rule in ((~np.isfinite(col), "must be finite"),
                                  (np.abs(col) > MAX_PHASE if name == "phase" else None,
                                   f"must be <= MAX_PHASE = {MAX_PHASE:g} rad in size (reduce it modulo 2 pi)"),
                                  (col <= 0.0 if name == "exponent" else None,
                                   "must be > 0 (a wind continuous at the ground)")):
                    if bad is not None and bad.any():
                        m = int(np.argmax(bad))
                        raise ValueError(f"WindBatch: {name}[{rows[m]}] {rule}, got {col[m]}")
        codes.flags.writeable = params.flags.writeable = False
        object.__setattr__(self, "codes", codes)
        object.__setattr__(self, "params", params)

    @classmethod
    def _of(cls, code: int, fields: dict) -> "WindBatch":
        values = [np.asarray(v) for v in fields.values()]
        for name, v in zip(fields, values):
            if v.dtype.kind not in "iuf" or v.ndim > 1:
                raise ValueError(f"WindBatch: {name} must be a real number or a 1-D array of them, got {v!r}")
        try:
            columns = np.broadcast_arrays(*(v.reshape(-1) for v in values))
        except ValueError:
            raise ValueError("WindBatch: the fields' arrays must have one length (or length 1), got "
                             + ", ".join(f"{name} {v.size}" for name, v in zip(fields, values))) from None
        return cls(np.int64(code), np.stack(columns, axis=-1))

    @classmethod
    def altitude_periodic(cls, mean=1.0, amplitude=0.1, omega=0.1, phase=0.0, direction=0.0) -> "WindBatch":
        """Altitude-periodic winds (:class:`AltitudePeriodicWind`), each field a number or an array
        with one value per trajectory (defaults: the paper's 1 + 0.1 sin(0.1 z1))."""
        return cls._of(ALTITUDE_PERIODIC, {"mean": mean, "amplitude": amplitude, "omega": omega, "phase": phase,
                                           "direction": direction})

    @classmethod
    def time_periodic(cls, mean=1.0, amplitude=0.1, omega=0.1, phase=0.0, direction=0.0) -> "WindBatch":
        """Time-periodic winds (:class:`TimePeriodicWind`), each field a number or an array."""
        return cls._of(TIME_PERIODIC, {"mean": mean, "amplitude": amplitude, "omega": omega, "phase": phase,
                                       "direction": direction})

    @classmethod
    def shear(cls, scale=0.23, x_gradient=0.03, exponent=0.7, z_ground=60.0, direction=0.0) -> "WindBatch":
        """Shear winds (:class:`ShearWind`), each field a number or an array."""
        return cls._of(SHEAR, {"scale": scale, "x_gradient": x_gradient, "exponent": exponent,
                               "z_ground": z_ground, "direction": direction})

    @classmethod
    def from_winds(cls, winds) -> "WindBatch":
        """The batch of a non-empty sequence of built-in winds and None (calm air); a ValueError
        names ``winds[k]`` for any other callable (which runs on the numpy path only)."""
        winds = list(winds)
        if not winds:
            raise ValueError("winds must hold at least one wind, got an empty sequence")
        codes, params = np.empty(len(winds), dtype=np.int64), np.empty((len(winds), N_WIND_PARAMS))
        for k, w in enumerate(winds):
            spec = kernel_spec(w)
            if spec is None:
                raise ValueError(f"winds[{k}] must be None or a built-in wind (a WindBatch holds what the kernels "
                                 f"compile), got {w!r}")
            codes[k], params[k] = spec
        return cls(codes, params)

    def __len__(self) -> int:
        return self.codes.size

    def __getitem__(self, k: int):
        """Trajectory ``k``'s wind as an object: a built-in wind, or None for calm air."""
        cls = _CLASSES.get(int(self.codes[k]))
        return None if cls is None else cls(*self.params[k].tolist())

    def __iter__(self):
        return (self[k] for k in range(len(self)))

    def __repr__(self) -> str:
        kinds = {int(c): int(m) for c, m in zip(*np.unique(self.codes, return_counts=True))}
        return f"WindBatch(n={len(self)}, codes={kinds})"

    def values(self, x1, z1, t, rows=None) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
        """(V_w, dV_w/dx1, dV_w/dz1, dV_w/dt) of trajectories ``rows`` (default: all; a batch of
        length 1 serves any rows) at real positions ``x1``, ``z1`` of shape (len(rows),) and times
        ``t`` (a number or that shape): the numpy path's wind, each row as its own wind object
        would give it, bit for bit. Rows at non-finite positions (a diverged RK4 stage) get
        zeros, and a non-finite value is a ValueError, as
        :func:`parachute_env.dynamics.evaluate_wind` has them for one wind."""
        x1, z1 = np.asarray(x1, dtype=np.float64), np.asarray(z1, dtype=np.float64)
        t = np.broadcast_to(np.asarray(t, dtype=np.float64), x1.shape)
        pick = (lambda a: np.broadcast_to(a[0], x1.shape + a.shape[1:])) if len(self) == 1 else (
            (lambda a: a) if rows is None else (lambda a: a[rows]))
        codes, params = pick(self.codes), pick(self.params)
        if codes.shape != x1.shape:
            raise ValueError(f"WindBatch.values: {codes.shape[0]} rows for positions of shape {x1.shape}")
        directed = (params[:, N_FORMULA_PARAMS] != 0.0) & (codes != CALM)
        if directed.any():
            k = int(np.argmax(directed))
            raise ValueError(f"WindBatch.values: row {k} has direction {params[k, N_FORMULA_PARAMS]} != 0, which the "
                             "numpy path (x1, not the along-wind coordinate) cannot give; use the numba backend")
        out = tuple(np.zeros(x1.shape) for _ in range(4))
        finite = np.isfinite(x1) & np.isfinite(z1)
        for code, formula in _FORMULAS.items():
            sel = finite & (codes == code)
            # The shear's exponent goes in as a number, as a ShearWind passes it: numpy's power
            # takes other paths for a scalar exponent (x ** 0.5 is a sqrt) than for an array.
            groups = [(sel, None)] if code != SHEAR or not sel.any() else \
                [(sel & (params[:, 2] == e), float(e)) for e in np.unique(params[sel, 2])]
            for m, exponent in groups:
                if not m.any():
                    continue
                p = params[m]
                args = [p[:, j] for j in range(N_FORMULA_PARAMS)]
                if exponent is not None:
                    args[2] = exponent
                for o, v in zip(out, formula(x1[m], z1[m], t[m], *args)):
                    o[m] = v
        for label, o in zip(("V_w", "dV_w/dx1", "dV_w/dz1", "dV_w/dt"), out):
            if not np.isfinite(o).all():
                raise ValueError(f"WindBatch.values: a non-finite {label} at position {int(np.argmin(np.isfinite(o)))}")
        return out
