"""How Dryden turbulence of rising intensity spreads the uncontrolled landing footprint of the
paper's drop, against the spread that the random theta0 alone causes.

The drop is :class:`~stochastic.footprint.FootprintInputs`' default, the paper's group of
parachutes dropped from one point: theta0 ~ BetaLaw(2, 2) on [0, 10 deg] (Eq. 22, the mass
centre at the origin z1 = 0), the Sec. V wind 1 + 0.1 sin(0.1 z1) along +x1, C_Nalpha = 0.552,
landing at z1 = 60. Each case adds the handbook's low-altitude Dryden turbulence
(:meth:`parachute_env.turbulence.Dryden.low_altitude`, MIL-F-8785C Sec. 3.7.2) for the wind speed
at 20 ft W20 = 15, 30 and 45 kt (light, moderate, severe; 0.772, 1.543 and 2.315 V0* at
V0* = 10 m/s), at one representative height, by default the middle of the descent, 30 L above
the ground (150 m, 492 ft at L = 5 m).

Why the low-altitude model: with L = 5 m the drop starts 60 L = 300 m (984 ft) above the ground,
so the whole descent lies inside the low-altitude model's range (10 to 1000 ft), where the
handbook ties the intensities to W20 and the scales to the height; the medium/high-altitude
intensities (from 2000 ft up) do not apply. Why one height: a gust table realises one stationary
Dryden process per drop; the handbook's intensities and scales vary with height (sigma_u /
sigma_w, L_u, L_w: 1.01, 61 L, 60 L at 60 L = 300 m; 1.24, 57 L, 30 L at 30 L; 1.59, 40 L, 10 L at
10 L = 50 m; sigma_w = 0.1 W20 throughout), so the mid-descent values stand for the whole descent,
a stated simplification.

Every case flies the same random numbers (common random numbers): the same seed gives every case
the same theta0 draws and every drop the same gust seed, and the low-altitude scales do not depend
on W20, so the three intensities fly one gust field per drop scaled by 1 : 2 : 3. The differences
between the cases are then the turbulence's, not sampling noise. The cases with theta0 = 0 (the
turbulence alone) fly the same gusts again.

>>> res = turbulence_spread(200, seed=0, intensities=("none",))
>>> res.rows[0].case, res.rows[0].counts["LANDED"]
('theta0 ~ beta, no turbulence', 200)
"""

from __future__ import annotations

import dataclasses
import time

import numpy as np

from parachute_env.results import Result
from parachute_env.turbulence import KNOT_MPS, LENGTH_SCALE_M, SPEED_SCALE_MPS, Dryden
from parachute_env.validate import finite_real, whole_number

from .ensemble import landing_footprint
from .inputs import W20_KT, Fixed, FootprintInputs

__all__ = ["INTENSITIES", "DEFAULT_HEIGHT", "SpreadRow", "TurbulenceSpread", "turbulence_spread"]

#: The intensities of the comparison, in order: none, then the handbook's light, moderate, severe.
INTENSITIES = ("none", "light", "moderate", "severe")
#: The representative height above the ground (L): the middle of the paper's 60 L descent.
DEFAULT_HEIGHT = 30.0


@dataclasses.dataclass(frozen=True)
class SpreadRow(Result):
    """One case: its intensity, its turbulence and the statistics of its landing points about their mean.

    ``w20_kt`` is 0 for "none"; ``sigma``, ``length``: the Dryden intensities (V0*) and scales (L),
    None without turbulence. ``theta0_random``: theta0 drawn from the beta law (else theta0 = 0).
    ``std``: the standard deviations of x1f and y1f (L); ``cep50``, ``cep90``: radii about the mean
    landing point holding 50 / 90 % of the landings (L); ``x``, ``y``: the landing points (NaN
    where a drop failed; not in :meth:`to_dict`).
    """

    case: str
    intensity: str
    w20_kt: float
    sigma: tuple | None
    length: tuple | None
    theta0_random: bool
    n_samples: int
    counts: dict
    mean: tuple
    std: tuple
    cep50: float
    cep90: float
    x: np.ndarray = dataclasses.field(repr=False)
    y: np.ndarray = dataclasses.field(repr=False)

    def to_dict(self) -> dict:
        return {f.name: (list(v) if isinstance(v, tuple) else v)
                for f in dataclasses.fields(self) if f.name not in ("x", "y") for v in [getattr(self, f.name)]}


@dataclasses.dataclass(frozen=True)
class TurbulenceSpread(Result):
    """Result of :func:`turbulence_spread`: the settings and one :class:`SpreadRow` per case
    (theta0 random at every intensity, then theta0 = 0 at every intensity but "none")."""

    n_samples: int
    seed: int
    height: float
    length_scale_m: float
    speed_scale_mps: float
    wall_s: float
    rows: tuple

    def row(self, intensity: str, theta0_random: bool = True) -> SpreadRow:
        """The case of ``intensity`` with theta0 random (or 0)."""
        for r in self.rows:
            if r.intensity == intensity and r.theta0_random == theta0_random:
                return r
        raise KeyError(f"no case {intensity!r} with theta0_random={theta0_random}")

    def to_dict(self) -> dict:
        return {"n_samples": self.n_samples, "seed": self.seed, "height": self.height,
                "length_scale_m": self.length_scale_m, "speed_scale_mps": self.speed_scale_mps,
                "wall_s": self.wall_s, "rows": [r.to_dict() for r in self.rows]}


def _turbulence(intensity: str, height: float) -> Dryden | None:
    if intensity == "none":
        return None
    return Dryden.low_altitude(height, W20_KT[intensity] * KNOT_MPS / SPEED_SCALE_MPS)


def turbulence_spread(n_samples: int, *, seed: int, height: float = DEFAULT_HEIGHT, intensities=INTENSITIES,
                      inputs: FootprintInputs | None = None, chunk_size: int = 4096, client=None) -> TurbulenceSpread:
    """The uncontrolled footprint of the paper's drop in low-altitude Dryden turbulence of rising
    intensity (module docstring): ``n_samples`` drops per case, every case from ``seed``.

    Parameters
    ----------
    n_samples : int >= 3
    seed : int >= 0
        The seed of every case (common random numbers).
    height : float
        The height above the ground (L) whose low-altitude intensities and scales the gusts take;
        inside the model's 10 to 1000 ft.
    intensities : sequence of {"none", "light", "moderate", "severe"}
    inputs : FootprintInputs, optional
        The drop (default ``FootprintInputs()``, the paper's); its turbulence is replaced per case,
        and its theta0 by Fixed(0) for the turbulence-alone cases.
    chunk_size, client
        As for :func:`~stochastic.footprint.landing_footprint`.
    """
    t0 = time.perf_counter()
    n_samples = whole_number("n_samples", n_samples, 3)
    height = finite_real("height", height, positive=True)
    intensities = tuple(intensities)
    for name in intensities:
        if name not in INTENSITIES:
            raise ValueError(f"intensities must be among {list(INTENSITIES)}, got {name!r}")
    if inputs is None:
        inputs = FootprintInputs()
    if not isinstance(inputs, FootprintInputs):
        raise ValueError(f"inputs must be a FootprintInputs, got {type(inputs).__name__}")  # noqa: TRY004
    turbulences = {name: _turbulence(name, height) for name in intensities}  # height checked before any flight
    rows = []
    for random_theta0 in (True, False):
        for name in intensities:
            if name == "none" and not random_theta0:
                continue  # one drop, repeated: no spread
            case = dataclasses.replace(inputs, turbulence=turbulences[name],
                                       **({} if random_theta0 else {"theta0": Fixed(0.0)}))
            fp = landing_footprint(n_samples, seed=seed, chunk_size=chunk_size, inputs=case, client=client)
            s = fp.summary
            d = turbulences[name]
            label = ("theta0 ~ beta" if random_theta0 else "theta0 = 0") + \
                (", no turbulence" if d is None else f", {name} turbulence")
            rows.append(SpreadRow(case=label, intensity=name, w20_kt=W20_KT.get(name, 0.0),
                                  sigma=None if d is None else d.sigma, length=None if d is None else d.length,
                                  theta0_random=random_theta0, n_samples=n_samples, counts=fp.counts,
                                  mean=tuple(float(v) for v in s.mean), std=tuple(float(v) for v in s.std),
                                  cep50=float(s.cep50), cep90=float(s.cep90), x=fp.x, y=fp.y))
    return TurbulenceSpread(n_samples=n_samples, seed=int(seed), height=height,
                            length_scale_m=LENGTH_SCALE_M, speed_scale_mps=SPEED_SCALE_MPS,
                            wall_s=time.perf_counter() - t0, rows=tuple(rows))
