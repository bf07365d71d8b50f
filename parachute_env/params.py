"""Model parameters of the 5-DOF gliding-parachute model.

All quantities are nondimensional: lengths in units of the canopy-payload mass-centre distance L,
velocities in units of the steady-glide speed V0*, time in L/V0*. Angles are in radians.
"""

from __future__ import annotations

import dataclasses
import math

import numpy as np

from .validate import finite_array, finite_real

__all__ = ["GlideParams", "ParamsBatch", "check_params", "FIELDS"]


def _range_error(name: str, values) -> str | None:
    """What is wrong with the finite value(s) of field ``name`` (a number, or an array: its first
    culprit, ``name[k]``), or None: the one statement of the fields' ranges, for GlideParams and
    ParamsBatch alike."""
    v = np.asarray(values)
    if name in ("k", "i"):
        bad, rule = v <= 0.0, "must be > 0"
    elif name in ("R1", "R2"):
        bad, rule = v < 0.0, "must be >= 0"
    elif name == "alpha0":
        bad, rule = ~((0.0 < v) & (v < math.pi / 2)), "must lie in (0, pi/2) radians"
    else:
        return None
    if v.ndim == 0:
        return f"{name} {rule}, got {values}" if bad else None
    if not bad.any():
        return None
    k = int(np.argmax(bad))
    return f"{name}[{k}] {rule}, got {v[k]}"


@dataclasses.dataclass(frozen=True)
class GlideParams:
    """Characteristic numbers of the parachute-payload system (paper Sec. IV).

    Parameters
    ----------
    R1 : float
        Mass ratio (m_c + m_ch) / m_p (canopy plus apparent mass over payload), >= 0.
    R2 : float
        Mass ratio m_ch / (m_c + m_p) (apparent mass over real mass), >= 0.
    k : float
        Dimensionless mass, > 0.
    i : float
        Dimensionless inertia, > 0.
    alpha0 : float
        Trim angle of attack in radians, 0 < alpha0 < pi/2 (paper: 25 deg).
    CT0 : float
        Tangential-force coefficient at trim; it is also the weight ratio, since in steady glide
        weight = CT0 * (1/2 rho V0*^2 A).
    CTalpha : float
        Slope dC_T/dalpha at trim (the OCR text of Eq. 8b prints C_T0 here; read as the slope factor, see parachute_env.dynamics).
    CNalpha : float
        Slope dC_N/dalpha at trim. The steady glide is longitudinally stable for
        CNalpha > 0.352 with the other defaults (see :mod:`parachute_env.stability`).

    Examples
    --------
    >>> GlideParams().CNalpha
    0.552
    >>> GlideParams.unstable().CNalpha
    0.152
    >>> GlideParams(k=0.0)
    Traceback (most recent call last):
    ...
    ValueError: k must be > 0, got 0.0
    """

    R1: float = 0.1
    R2: float = 0.1
    k: float = 1.0
    i: float = 1.0
    alpha0: float = math.radians(25.0)
    CT0: float = 0.7
    CTalpha: float = -0.1
    CNalpha: float = 0.552

    def __post_init__(self) -> None:
        for name in self.__dataclass_fields__:  # (the eight fields, in order; no pseudo-fields)
            object.__setattr__(self, name, finite_real(name, getattr(self, name)))
        for name in ("k", "i", "R1", "R2", "alpha0"):
            error = _range_error(name, getattr(self, name))
            if error:
                raise ValueError(error)

    @classmethod
    def stable(cls, **changes: float) -> "GlideParams":
        """The paper's longitudinally stable parachute, CNalpha = 0.552 (Figs. 4, 6, 7)."""
        return cls(**{"CNalpha": 0.552, **changes})

    @classmethod
    def unstable(cls, **changes: float) -> "GlideParams":
        """The paper's longitudinally unstable parachute, CNalpha = 0.152 (Fig. 5)."""
        return cls(**{"CNalpha": 0.152, **changes})

    def replace(self, **changes: float) -> "GlideParams":
        """A copy with some fields changed (validated again)."""
        return dataclasses.replace(self, **changes)

    @property
    def d(self) -> float:
        """Distance from the mass centre O to the canopy, 1 / (1 + R1)."""
        return 1.0 / (1.0 + self.R1)

    @property
    def e(self) -> float:
        """Distance from the mass centre O to the payload, R1 / (1 + R1)."""
        return self.R1 / (1.0 + self.R1)

    @property
    def glide_ratio(self) -> float:
        """Horizontal over vertical distance in the steady glide, tan(alpha0)."""
        return math.tan(self.alpha0)

    def as_array(self) -> np.ndarray:
        """The eight fields, in declaration order, as a float64 array (the kernels' layout)."""
        return np.array([getattr(self, name) for name in self.__dataclass_fields__], dtype=np.float64)


#: The names of the model parameters, in the kernels' order (:meth:`GlideParams.as_array`).
FIELDS: tuple[str, ...] = tuple(f.name for f in dataclasses.fields(GlideParams))
_DEFAULTS = GlideParams()


@dataclasses.dataclass(frozen=True, eq=False)
class ParamsBatch:
    """The model parameters of a batch of trajectories, as arrays: each field of
    :class:`GlideParams` is a read-only float64 array of shape (n,), one value per trajectory.

    Give any field as a number or a 1-D array; numbers (and arrays of length 1) are broadcast to
    the batch's length n, the common length of the arrays given (1 when every field is a number:
    such a batch applies to a batch of trajectories of any size). Fields left out take the
    :class:`GlideParams` defaults; :meth:`from_params` takes them from another GlideParams. Every
    value is checked as GlideParams checks it, and a ValueError names the field and the first
    trajectory at fault. The integrators (:func:`parachute_env.simulate.descend`,
    :func:`~parachute_env.simulate.advance`) and :meth:`parachute_env.envs.task.GlideTask.set_rows`
    take a batch where they take one GlideParams per trajectory, without a Python object per
    trajectory; the results are those of the sequence ``list(batch)`` bit for bit.

    >>> batch = ParamsBatch.from_params(GlideParams(), CNalpha=[0.5, 0.552, 0.6])
    >>> len(batch), batch.CNalpha.tolist(), batch.k.tolist()
    (3, [0.5, 0.552, 0.6], [1.0, 1.0, 1.0])
    >>> batch[0] == GlideParams(CNalpha=0.5)
    True
    >>> batch.as_array().shape
    (3, 8)
    >>> ParamsBatch(CNalpha=[0.5, float("nan")])
    Traceback (most recent call last):
    ...
    ValueError: CNalpha[1] must be finite, got nan
    """

    R1: np.ndarray = _DEFAULTS.R1
    R2: np.ndarray = _DEFAULTS.R2
    k: np.ndarray = _DEFAULTS.k
    i: np.ndarray = _DEFAULTS.i
    alpha0: np.ndarray = _DEFAULTS.alpha0
    CT0: np.ndarray = _DEFAULTS.CT0
    CTalpha: np.ndarray = _DEFAULTS.CTalpha
    CNalpha: np.ndarray = _DEFAULTS.CNalpha

    def __post_init__(self) -> None:
        values = {name: finite_array(name, getattr(self, name)) for name in FIELDS}
        lengths = {a.size for a in values.values()} - {1}
        if len(lengths) > 1:
            given = ", ".join(f"{name} {a.size}" for name, a in values.items() if a.size > 1)
            raise ValueError(f"ParamsBatch: the fields' arrays must have one length (or length 1), got {given}")
        n = lengths.pop() if lengths else 1
        for name, a in values.items():
            error = _range_error(name, a if np.ndim(getattr(self, name)) else a[0])  # a number: GlideParams' message
            if error:
                raise ValueError(error)
            a = np.broadcast_to(a, (n,)) if a.size != n else a  # finite_array's own copy, or a view of it
            a.flags.writeable = False  # the batch is frozen, its arrays too
            object.__setattr__(self, name, a)

    @classmethod
    def from_params(cls, params: GlideParams | None = None, **arrays) -> "ParamsBatch":
        """The batch whose fields are ``params``' (default GlideParams()) but those in ``arrays``
        (per-trajectory values, or numbers), e.g. ``ParamsBatch.from_params(p, CNalpha=draws)``."""
        base = check_params(params)
        unknown = set(arrays) - set(FIELDS)
        if unknown:
            raise ValueError(f"ParamsBatch has no fields {sorted(unknown)}; the fields are {list(FIELDS)}")
        return cls(**{name: arrays.get(name, getattr(base, name)) for name in FIELDS})

    @classmethod
    def from_sequence(cls, params) -> "ParamsBatch":
        """The batch of a non-empty sequence of GlideParams, one per trajectory."""
        rows = _sequence_rows(params)
        return cls(**dict(zip(FIELDS, rows.T)))

    def __len__(self) -> int:
        return self.CNalpha.size

    def __getitem__(self, k: int) -> GlideParams:
        """Trajectory ``k``'s parameters as a GlideParams."""
        return GlideParams(**{name: float(getattr(self, name)[k]) for name in FIELDS})

    def __iter__(self):
        return (self[k] for k in range(len(self)))

    def __repr__(self) -> str:
        varying = [name for name in FIELDS if np.any(getattr(self, name) != getattr(self, name)[0])]
        return f"ParamsBatch(n={len(self)}, varying={varying})"

    def as_array(self, n: int | None = None) -> np.ndarray:
        """The kernels' layout: a new C-contiguous float64 array (n, 8), one
        :meth:`GlideParams.as_array` row per trajectory; ``n`` (default ``len(self)``) broadcasts a
        batch of length 1, and must equal ``len(self)`` otherwise."""
        m = len(self)
        n = m if n is None else n
        if m not in (1, n):
            raise ValueError(f"a ParamsBatch must hold one value per trajectory ({n}) or one for all, got {m}")
        out = np.empty((n, len(FIELDS)))
        for j, name in enumerate(FIELDS):
            out[:, j] = getattr(self, name)
        return out


def _sequence_rows(params) -> np.ndarray:
    """(n, 8) rows of a non-empty sequence of GlideParams; ValueError naming ``params[k]`` for an
    entry that is not one."""
    if not params:
        raise ValueError("params must hold at least one GlideParams, got an empty sequence")
    for k, p in enumerate(params):
        if not isinstance(p, GlideParams):
            raise ValueError(f"params[{k}] must be a GlideParams, got {type(p).__name__}")
    return np.array([p.as_array() for p in params], dtype=np.float64)


def check_params(params) -> GlideParams:
    """``params`` itself if it is a :class:`GlideParams`, the default parameters for None, else a
    ValueError naming ``params`` and what it got: the check behind every ``params`` argument.

    >>> check_params(None) == GlideParams()
    True
    >>> check_params({"CNalpha": 0.5})
    Traceback (most recent call last):
    ...
    ValueError: params must be a GlideParams, got dict
    """
    if params is None:
        return GlideParams()
    if not isinstance(params, GlideParams):
        raise ValueError(f"params must be a GlideParams, got {type(params).__name__}")
    return params
