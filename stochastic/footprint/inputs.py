"""The inputs of a landing footprint: the distributions an input is drawn from (:class:`Fixed`,
:class:`Uniform`, :class:`Normal`, :class:`stochastic.beta.BetaLaw`) and :class:`FootprintInputs`,
which draws every random input of a chunk and flies the drops."""

from __future__ import annotations

import dataclasses
import math

import numpy as np

from parachute_env import GlideParams
from parachute_env.dynamics import X1, Y1, initial_state
from parachute_env.params import ParamsBatch
from parachute_env.simulate import check_step_count, default_max_time, descend
from parachute_env.validate import finite_real, generator, renamed, whole_number
from parachute_env.wind import MAX_PHASE, WindBatch

from ..beta import BetaLaw

__all__ = ["Fixed", "Uniform", "Normal", "FootprintInputs"]


# --- input distributions ---------------------------------------------------------------------------

@dataclasses.dataclass(frozen=True)
class Fixed:
    """A constant input: every drop gets ``value`` (no random draw).

    >>> Fixed(0.1).sample(3, np.random.default_rng(0))
    array([0.1, 0.1, 0.1])
    """

    value: float

    def __post_init__(self) -> None:
        object.__setattr__(self, "value", finite_real("Fixed.value", self.value))

    @property
    def support(self) -> tuple[float, float]:
        return self.value, self.value

    @property
    def mean(self) -> float:
        return self.value

    @property
    def std(self) -> float:
        return 0.0

    @renamed(n="n_samples", rng="seed")
    def sample(self, n_samples: int, seed) -> np.ndarray:
        """``n_samples`` copies of ``value``; ``seed`` (checked as the others') draws nothing."""
        generator("seed", seed)
        return np.full(whole_number("n_samples", n_samples, 0), self.value)


@dataclasses.dataclass(frozen=True)
class Uniform:
    """Uniform on [lo, hi] (lo < hi), drawn with ``rng.uniform(lo, hi, n)``.

    >>> Uniform(-1.0, 3.0).mean, round(Uniform(0.0, 1.0).std ** 2, 15)
    (1.0, 0.083333333333333)
    """

    lo: float
    hi: float

    def __post_init__(self) -> None:
        object.__setattr__(self, "lo", finite_real("Uniform.lo", self.lo))
        object.__setattr__(self, "hi", finite_real("Uniform.hi", self.hi))
        if not self.lo < self.hi:
            raise ValueError(f"Uniform needs lo < hi, got lo = {self.lo}, hi = {self.hi} (use Fixed for a constant)")

    @property
    def support(self) -> tuple[float, float]:
        return self.lo, self.hi

    @property
    def mean(self) -> float:
        return 0.5 * (self.lo + self.hi)

    @property
    def std(self) -> float:
        return (self.hi - self.lo) / math.sqrt(12.0)

    @renamed(n="n_samples", rng="seed")
    def sample(self, n_samples: int, seed) -> np.ndarray:
        """``n_samples`` draws from ``seed`` (an int, a SeedSequence or a Generator)."""
        return generator("seed", seed).uniform(self.lo, self.hi, whole_number("n_samples", n_samples, 0))


@dataclasses.dataclass(frozen=True)
class Normal:
    """Gaussian N(mean, std^2), std > 0, drawn with ``rng.normal(mean, std, n)``. Unbounded: not
    allowed for theta0 (which must stay inside the Euler-angle limits)."""

    mean: float
    std: float

    def __post_init__(self) -> None:
        object.__setattr__(self, "mean", finite_real("Normal.mean", self.mean))
        object.__setattr__(self, "std", finite_real("Normal.std", self.std))
        if self.std <= 0.0:
            raise ValueError(f"Normal.std must be > 0, got {self.std} (use Fixed for a constant)")

    @property
    def support(self) -> tuple[float, float]:
        return -math.inf, math.inf

    @renamed(n="n_samples", rng="seed")
    def sample(self, n_samples: int, seed) -> np.ndarray:
        """``n_samples`` draws from ``seed`` (an int, a SeedSequence or a Generator)."""
        return generator("seed", seed).normal(self.mean, self.std, whole_number("n_samples", n_samples, 0))


_DISTRIBUTIONS = (Fixed, Uniform, Normal, BetaLaw)
#: Draws of a Normal beyond this many standard deviations are taken not to happen (P < 1e-300).
_NORMAL_REACH = 40.0


def _support(dist) -> tuple[float, float]:
    return (dist.lo, dist.hi) if isinstance(dist, BetaLaw) else dist.support


def _phase_range(dist) -> tuple[float, float]:
    """Where the draws of ``dist`` lie (a Normal's to 40 standard deviations)."""
    if isinstance(dist, Normal):
        return dist.mean - _NORMAL_REACH * dist.std, dist.mean + _NORMAL_REACH * dist.std
    return _support(dist)


@dataclasses.dataclass(frozen=True)
class FootprintInputs:
    """The random inputs of one drop and the fixed settings of every descent.

    Each distribution field is a :class:`Fixed`, :class:`Uniform`, :class:`Normal` or
    :class:`~stochastic.beta.BetaLaw`; they are drawn per drop in this field order.

    Parameters
    ----------
    theta0 : distribution, radians
        Initial pitch angle of Eq. 22. Default BetaLaw(2, 2, 0, 10 deg), the paper's symmetric law.
        Its support must lie inside (-pi/2, pi/2) (so not Normal).
    x0, y0 : distribution, L
        Offset of the drop point: added to the payload position of Eq. 22 (whose mass centre is at
        the earth origin, payload at (e sin theta0, 0, e cos theta0)). Default Fixed(0).
    wind_mean, wind_amplitude, wind_omega, wind_phase : distribution
        The altitude-periodic wind V_w = mean + amplitude sin(Omega_z z1 + phase) along +x1
        (:class:`parachute_env.wind.AltitudePeriodicWind`), in V0*, V0*, 1/L and radians. Defaults
        Fixed(1.0), Fixed(0.1), Fixed(0.1), Fixed(0.0): the paper's Sec. V wind. Calm air is
        wind_mean = wind_amplitude = Fixed(0).
    CNalpha : distribution
        Normal-force slope C_Nalpha per drop. Default Fixed(0.552), the paper's stable parachute
        (stable above 0.353 with the other defaults; drops below it may diverge, and are counted).
    params : GlideParams
        The other model parameters, shared by every drop (its CNalpha is replaced by the draw).
    z_ground : float
        Landing level z1 (default 60, the paper's), > e so that every payload starts above it.
    dt : float
        RK4 step (default 0.05).
    max_time : float or None
        Drops still airborne then are TIMEOUT. Default None: 5 z_ground / cos(alpha0), five times the
        steady-glide descent time from z1 = 0, the same for every chunk (``descend``'s own default
        depends on the highest start of the batch, which would tie the outcome to the chunking).
    """

    theta0: object = BetaLaw(2.0, 2.0, 0.0, math.radians(10.0))
    x0: object = Fixed(0.0)
    y0: object = Fixed(0.0)
    wind_mean: object = Fixed(1.0)
    wind_amplitude: object = Fixed(0.1)
    wind_omega: object = Fixed(0.1)
    wind_phase: object = Fixed(0.0)
    CNalpha: object = Fixed(0.552)
    params: GlideParams = dataclasses.field(default_factory=GlideParams)
    z_ground: float = 60.0
    dt: float = 0.05
    max_time: float | None = None

    #: The random fields, in draw order.
    RANDOM_FIELDS = ("theta0", "x0", "y0", "wind_mean", "wind_amplitude", "wind_omega", "wind_phase", "CNalpha")
    #: The wind's fields, in the order of AltitudePeriodicWind's (mean, amplitude, omega, phase).
    WIND_FIELDS = ("wind_mean", "wind_amplitude", "wind_omega", "wind_phase")

    def __post_init__(self) -> None:
        for name in self.RANDOM_FIELDS:
            dist = getattr(self, name)
            if not isinstance(dist, _DISTRIBUTIONS):
                raise ValueError(f"FootprintInputs.{name} must be a Fixed, Uniform, Normal or BetaLaw, got {dist!r}")  # noqa: TRY004 (bad input is a ValueError)
        lo, hi = _support(self.theta0)
        if not (-math.pi / 2 < lo and hi < math.pi / 2):
            raise ValueError(f"FootprintInputs.theta0 must have its support inside (-pi/2, pi/2) radians "
                             f"(the Euler-angle singularity), got [{lo}, {hi}] from {self.theta0!r}")
        if not isinstance(self.params, GlideParams):
            raise ValueError(f"FootprintInputs.params must be a GlideParams, got {type(self.params).__name__}")  # noqa: TRY004 (bad input is a ValueError)
        object.__setattr__(self, "z_ground", finite_real("FootprintInputs.z_ground", self.z_ground))
        if isinstance(self.CNalpha, Fixed) and self.CNalpha.value != self.params.CNalpha:
            # The CNalpha input is what the drops fly; a different params.CNalpha would be ignored.
            raise ValueError(f"FootprintInputs: params.CNalpha = {self.params.CNalpha} is replaced by the CNalpha input "
                             f"({self.CNalpha}); pass CNalpha=Fixed({self.params.CNalpha}) (or a distribution)")
        if self.z_ground <= self.params.e:
            raise ValueError(f"FootprintInputs.z_ground must lie below every start (> e = {self.params.e}), "
                             f"got {self.z_ground}")
        object.__setattr__(self, "dt", finite_real("FootprintInputs.dt", self.dt))
        if self.dt <= 0.0:
            raise ValueError(f"FootprintInputs.dt must be > 0, got {self.dt}")
        if self.max_time is not None:
            object.__setattr__(self, "max_time", finite_real("FootprintInputs.max_time", self.max_time))
            if self.max_time <= 0.0:
                raise ValueError(f"FootprintInputs.max_time must be > 0 or None, got {self.max_time}")

        lo, hi = _phase_range(self.wind_phase)
        if max(abs(lo), abs(hi)) > MAX_PHASE:
            raise ValueError(f"FootprintInputs.wind_phase must stay within +/- MAX_PHASE = {MAX_PHASE:g} rad (reduce it "
                             f"modulo 2 pi), got {self.wind_phase!r}")
        # The step count of every descent, refused here rather than in the first chunk.
        check_step_count("FootprintInputs.max_time", self.resolved_max_time, self.dt,
                    "" if self.max_time is not None else f" (its default follows z_ground = {self.z_ground:g})")

    @property
    def resolved_max_time(self) -> float:
        """``max_time``, or its default: :func:`parachute_env.simulate.default_max_time` from the drop
        origin z1 = 0 (not from the chunk's highest start) to ``z_ground``."""
        return self.max_time if self.max_time is not None else default_max_time(0.0, self.z_ground, self.params)

    @renamed(n="n_samples", rng="seed")
    def draw(self, n_samples: int, seed) -> dict[str, np.ndarray]:
        """``n_samples`` values of every random input, drawn from ``seed`` (an int, a SeedSequence or
        a Generator, one stream for all) in :attr:`RANDOM_FIELDS` order."""
        rng = generator("seed", seed)
        return {name: getattr(self, name).sample(n_samples, rng) for name in self.RANDOM_FIELDS}

    def params_batch(self, drawn: dict[str, np.ndarray]) -> ParamsBatch:
        """The model parameters of the drops ``drawn`` (as from :meth:`draw`) as arrays: ``params``
        with each drop's C_Nalpha (no GlideParams per drop)."""
        return ParamsBatch.from_params(self.params, CNalpha=drawn["CNalpha"])

    def wind_batch(self, drawn: dict[str, np.ndarray]) -> WindBatch:
        """The altitude-periodic winds of the drops ``drawn`` as arrays, one kernel row per drop
        (no wind object per drop)."""
        return WindBatch.altitude_periodic(*(drawn[f] for f in self.WIND_FIELDS))

    def descend(self, drawn: dict[str, np.ndarray]):
        """Fly the drops ``drawn`` (as from :meth:`draw`); returns the
        :class:`parachute_env.simulate.Descent`. The drawn arrays go to the integrator as they are
        (:meth:`params_batch`, :meth:`wind_batch`), with no Python object per drop."""
        x0 = initial_state(drawn["theta0"], self.params)
        x0[:, X1] += drawn["x0"]
        x0[:, Y1] += drawn["y0"]
        return descend(x0, self.params_batch(drawn), self.wind_batch(drawn), z_ground=self.z_ground, dt=self.dt,
                       max_time=self.resolved_max_time)
