"""Model parameters of the 5-DOF gliding-parachute model.

All quantities are nondimensional: lengths in units of the canopy-payload mass-centre distance L,
velocities in units of the steady-glide speed V0*, time in L/V0*. Angles are in radians.
"""

from __future__ import annotations

import dataclasses
import math

import numpy as np

from .validate import finite_real

__all__ = ["GlideParams", "check_params"]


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
        for field in dataclasses.fields(self):
            object.__setattr__(self, field.name, finite_real(field.name, getattr(self, field.name)))
        for name in ("k", "i"):
            if getattr(self, name) <= 0.0:
                raise ValueError(f"{name} must be > 0, got {getattr(self, name)}")
        for name in ("R1", "R2"):
            if getattr(self, name) < 0.0:
                raise ValueError(f"{name} must be >= 0, got {getattr(self, name)}")
        if not 0.0 < self.alpha0 < math.pi / 2:
            raise ValueError(f"alpha0 must lie in (0, pi/2) radians, got {self.alpha0}")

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
        return np.array([getattr(self, f.name) for f in dataclasses.fields(self)], dtype=np.float64)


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
