"""The inputs of a landing footprint: the distributions an input is drawn from (:class:`Fixed`,
:class:`Uniform`, :class:`Normal`, :class:`stochastic.beta.BetaLaw`) and :class:`FootprintInputs`,
which draws every random input of a chunk (the drop, the wind, the parameter draws and the
turbulence seeds) and flies the drops."""

from __future__ import annotations

import dataclasses
import math

import numpy as np

from parachute_env import GlideParams
from parachute_env.dynamics import THETA, U, W, X1, Y1, Z1, N_STATES, initial_state
from parachute_env.params import FIELDS, ParamsBatch
from parachute_env.simulate import Descent, check_array_bytes, check_step_count, default_max_time, descend
from parachute_env.turbulence import (KNOT_MPS, SPEED_SCALE_MPS, W20_LIGHT_KT, W20_MODERATE_KT, W20_SEVERE_KT,
                                      Dryden)
from parachute_env.validate import finite_real, generator, renamed, whole_number
from parachute_env.wind import MAX_PHASE, WindBatch

from ..beta import BetaLaw

__all__ = ["Fixed", "Uniform", "Normal", "FootprintInputs", "PARAM_RANGE_FIELDS", "W20_KT", "check_turbulence",
           "check_params_ranges", "gust_descend", "PARAMS_STREAM_KEY", "GUST_STREAM_KEY", "GUST_TABLE_BYTES"]

#: The GlideParams fields a footprint may draw per drop (``FootprintInputs.params_ranges``), in draw order.
PARAM_RANGE_FIELDS: tuple[str, ...] = FIELDS
#: The handbook's named low-altitude intensities: the wind speed at 20 ft, in knots (MIL-F-8785C).
W20_KT = {"light": W20_LIGHT_KT, "moderate": W20_MODERATE_KT, "severe": W20_SEVERE_KT}
#: spawn_key suffixes of a chunk's own seed (``SeedSequence(seed).spawn(n_chunks)[i]``) for the
#: stream of its parameter draws and for the parent of its drops' turbulence seeds: beyond any child
#: index that a chunk's seed is ever spawned into (the chunk's own inputs use the seed itself).
PARAMS_STREAM_KEY = 2**32 + 1
GUST_STREAM_KEY = 2**32 + 2
#: The most bytes a block of gust tables may take: a chunk flies its turbulent drops in blocks of
#: at most 4096 drops, fewer when the tables (values, slopes and their realisation's random numbers,
#: 96 bytes a node) would exceed this.
GUST_TABLE_BYTES = 256 * 2**20
#: Most drops per gust block.
GUST_BLOCK = 4096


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


def _child(seed: np.random.SeedSequence, key: int) -> np.random.SeedSequence:
    """The child of ``seed`` with spawn key ``seed.spawn_key + (key,)``, built directly (a pure
    function of the seed: ``seed.spawn`` would advance the object's counter)."""
    return np.random.SeedSequence(seed.entropy, spawn_key=tuple(seed.spawn_key) + (key,), pool_size=seed.pool_size)


def _as_seed_sequence(seed) -> np.random.SeedSequence:
    if isinstance(seed, np.random.SeedSequence):
        return seed
    if isinstance(seed, (int, np.integer)) and not isinstance(seed, bool) and seed >= 0:
        return np.random.SeedSequence(int(seed))
    raise ValueError(f"seed must be an integer >= 0 or a numpy.random.SeedSequence (the chunk's own), got {seed!r}")


def check_params_ranges(value, params: GlideParams, name: str = "params_ranges"):
    """``value`` (None or a dict ``{field: (low, high)}`` over :data:`PARAM_RANGE_FIELDS`) as a
    tuple of ``(field, low, high)`` in :data:`PARAM_RANGE_FIELDS` order (None for None or an empty
    dict); ValueError naming ``name`` and the field for an unknown field, a range that is not a
    finite pair with low <= high, and an end the model refuses (alpha0 outside (0, pi/2), k or i
    not > 0, R1 or R2 negative: :class:`GlideParams`' own checks, at both ends, which bound the
    whole interval since every one of them is an interval).

    >>> check_params_ranges({"CT0": (0.6, 0.8), "CNalpha": (0.5, 0.6)}, GlideParams())
    (('CT0', 0.6, 0.8), ('CNalpha', 0.5, 0.6))
    >>> check_params_ranges({"alpha0": (0.0, 0.5)}, GlideParams())
    Traceback (most recent call last):
    ...
    ValueError: params_ranges['alpha0'] = (0.0, 0.5) leaves the model's validity: alpha0 must lie in (0, pi/2) radians, got 0.0
    """
    if value is None:
        return None
    if isinstance(value, tuple) and all(isinstance(r, tuple) and len(r) == 3 for r in value):
        value = {f: (lo, hi) for f, lo, hi in value}  # the normalised form, checked again
    if not isinstance(value, dict):
        raise ValueError(f"{name} must be None or a dict {{field: (low, high)}}, got {value!r}")
    out = {}
    for field, rng in value.items():
        if field not in PARAM_RANGE_FIELDS:
            raise ValueError(f"{name} has an unknown field {field!r}; known: {list(PARAM_RANGE_FIELDS)}")
        try:
            lo, hi = rng
        except (TypeError, ValueError):
            raise ValueError(f"{name}[{field!r}] must be a pair (low, high), got {rng!r}") from None
        lo, hi = finite_real(f"{name}[{field!r}]", lo), finite_real(f"{name}[{field!r}]", hi)
        if not lo <= hi:
            raise ValueError(f"{name}[{field!r}] must have low <= high, got {rng!r}")
        for end in (lo, hi):
            try:
                params.replace(**{field: end})
            except ValueError as exc:
                raise ValueError(f"{name}[{field!r}] = {(lo, hi)} leaves the model's validity: {exc}") from None
        out[field] = (lo, hi)
    if not out:
        return None
    return tuple((f, *out[f]) for f in PARAM_RANGE_FIELDS if f in out)


def _w20(name: str, w20) -> float:
    """A 20-ft wind speed: a number (V0*, >= 0) or one of the handbook's names (in knots, converted
    at SPEED_SCALE_MPS)."""
    if isinstance(w20, str):
        if w20 not in W20_KT:
            raise ValueError(f"{name} must be a number (V0*) or one of {list(W20_KT)}, got {w20!r}")
        return W20_KT[w20] * KNOT_MPS / SPEED_SCALE_MPS
    return finite_real(name, w20, nonneg=True)


def check_turbulence(value, name: str = "turbulence") -> Dryden | None:
    """``value`` as a :class:`parachute_env.turbulence.Dryden` (or None): a Dryden, a dict
    ``{"sigma": (su, sv, sw), "length": (Lu, Lv, Lw)}`` (V0*, L), or the handbook's low-altitude
    model ``{"height": h, "w20": W20}`` (h in L; W20 in V0* or "light", "moderate", "severe": 15,
    30, 45 kt; optional "length_scale_m", :meth:`Dryden.low_altitude`). ValueError naming ``name``
    otherwise (negative or non-finite intensities, non-positive scales, unknown keys).

    >>> check_turbulence({"sigma": (0.1, 0.1, 0.05), "length": (50.0, 50.0, 30.0)})
    Dryden(sigma=(0.1, 0.1, 0.05), length=(50.0, 50.0, 30.0))
    >>> check_turbulence({"sigma": (0.1, -0.1, 0.05), "length": (50.0, 50.0, 30.0)})
    Traceback (most recent call last):
    ...
    ValueError: turbulence: Dryden: sigma[1] (v) must be >= 0, got -0.1
    """
    if value is None or isinstance(value, Dryden):
        return value
    if not isinstance(value, dict):
        raise ValueError(f"{name} must be None, a Dryden or a dict ({{'sigma', 'length'}} or {{'height', 'w20'}}), "
                         f"got {type(value).__name__}")
    keys = set(value)
    try:
        if keys == {"sigma", "length"}:
            return Dryden(sigma=value["sigma"], length=value["length"])
        if {"height", "w20"} <= keys <= {"height", "w20", "length_scale_m"}:
            kw = {"length_scale_m": value["length_scale_m"]} if "length_scale_m" in value else {}
            return Dryden.low_altitude(value["height"], _w20("w20", value["w20"]), **kw)
    except ValueError as exc:
        raise ValueError(f"{name}: {exc}") from None
    raise ValueError(f"{name} must have the keys {{'sigma', 'length'}} or {{'height', 'w20'[, 'length_scale_m']}}, "
                     f"got {sorted(keys)}")


def gust_descend(x0, params, wind, turbulence: Dryden, seeds, *, duration: float, spacing: float, **kwargs) -> Descent:
    """:func:`parachute_env.simulate.descend` of the drops ``x0`` in the frozen turbulence
    ``turbulence``, drop k in the gusts of ``seeds[k]``: the table
    ``turbulence.gust_table(duration, seeds, spacing)`` (row k = ``turbulence.realise(grid, seeds[k])``,
    on a grid covering [0, duration]) passed as ``descend(..., gusts=table)``; ``kwargs`` go to descend."""
    table = turbulence.gust_table(duration, seeds, spacing=spacing)
    return descend(x0, params, wind, gusts=table, **kwargs)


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
    params_ranges : dict, optional
        Per-drop parameter draws ``{field: (low, high)}`` over :data:`PARAM_RANGE_FIELDS` (the
        GlideParams fields: C_Nalpha, C_T0, C_Talpha, alpha0, i, k, R1, R2): each drop flies
        ``params`` with these fields replaced by independent uniform draws U[low, high]
        (``rng.uniform(low, high, size)``; low == high gives exactly that value), drawn field by
        field in :data:`PARAM_RANGE_FIELDS` order from the chunk's parameter stream (the module
        docstring of :mod:`stochastic.footprint`), so the other inputs' draws are those of the
        inputs without it. Refused by name: an unknown field, a range that is not a finite pair with
        low <= high, an end the model refuses (:func:`check_params_ranges`), a range of C_Nalpha
        beside a C_Nalpha distribution, and an R1 range whose largest payload offset e reaches
        z_ground. A C_Nalpha range reaching below the stability boundary is allowed: such drops
        may diverge and are counted. The drop (Eq. 22) is each drop's own trim (its alpha0, e).
        Stored as a tuple of (field, low, high).
    turbulence : Dryden, dict or None
        Frozen Dryden turbulence per drop (:func:`check_turbulence`: a
        :class:`parachute_env.turbulence.Dryden`, ``{"sigma": ..., "length": ...}`` or the
        handbook's low-altitude ``{"height": h, "w20": W20}``). Default None (no gusts). Drop j of
        a chunk flies the gusts of its own seed, the j-th child of the chunk's turbulence seed
        (``SeedSequence`` children, :mod:`stochastic.footprint`), realised along
        [0, resolved_max_time] at ``gust_spacing`` (:func:`gust_descend`), so its gusts do not
        depend on the other drops. Uncontrolled footprints only.
    gust_spacing : float
        Node spacing of the gust tables (flown distance, L; default 0.5).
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
    params_ranges: tuple | None = None
    turbulence: Dryden | None = dataclasses.field(default=None, hash=False)  # a Dryden is not hashable
    gust_spacing: float = 0.5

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
        ranges = check_params_ranges(self.params_ranges, self.params, "FootprintInputs.params_ranges")
        object.__setattr__(self, "params_ranges", ranges)
        fields = self.ranges
        if "CNalpha" in fields and not isinstance(self.CNalpha, Fixed):
            raise ValueError(f"FootprintInputs: C_Nalpha has a law twice, params_ranges['CNalpha'] = "
                             f"{fields['CNalpha']} and CNalpha = {self.CNalpha!r}; give one (CNalpha=Fixed(...) "
                             "is the nominal value beside a range)")
        if "R1" in fields:
            e_max = self.params.replace(R1=fields["R1"][1]).e
            if self.z_ground <= e_max:
                raise ValueError(f"FootprintInputs.params_ranges['R1'] = {fields['R1']}: the payload offset "
                                 f"e = {e_max} reaches z_ground = {self.z_ground}; every start must lie above it")
        object.__setattr__(self, "turbulence", check_turbulence(self.turbulence, "FootprintInputs.turbulence"))
        object.__setattr__(self, "gust_spacing",
                           finite_real("FootprintInputs.gust_spacing", self.gust_spacing, positive=True))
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
        if self.turbulence is not None:
            # One drop's gust table (and its random numbers) must fit a block; refused here, not in a chunk.
            check_array_bytes("FootprintInputs.gust_spacing", (self.gust_nodes, 12), itemsize=8,
                              hint=f" (the gust table of one drop over max_time = {self.resolved_max_time:g}): "
                                   "raise gust_spacing or lower max_time")

    @property
    def ranges(self) -> dict[str, tuple[float, float]]:
        """``params_ranges`` as a dict ``{field: (low, high)}`` (empty without draws)."""
        return {f: (lo, hi) for f, lo, hi in (self.params_ranges or ())}

    @property
    def gust_nodes(self) -> int:
        """Nodes of a drop's gust table: a grid of ``gust_spacing`` covering [0, resolved_max_time]."""
        return int(math.ceil(self.resolved_max_time / self.gust_spacing)) + 1

    @property
    def gust_block(self) -> int:
        """Drops per gust block: :data:`GUST_BLOCK`, fewer where the tables would exceed
        :data:`GUST_TABLE_BYTES` (96 bytes a node: the values, their slopes and the normals)."""
        return max(1, min(GUST_BLOCK, GUST_TABLE_BYTES // (96 * self.gust_nodes)))

    @property
    def resolved_max_time(self) -> float:
        """``max_time``, or its default: :func:`parachute_env.simulate.default_max_time` from the drop
        origin z1 = 0 (not from the chunk's highest start) to ``z_ground``, at the largest alpha0 of
        ``params_ranges`` where alpha0 is drawn (the slowest steady descent)."""
        if self.max_time is not None:
            return self.max_time
        alpha0 = self.ranges.get("alpha0", (None, self.params.alpha0))[1]  # the slowest descent of the draws
        return default_max_time(0.0, self.z_ground, self.params.replace(alpha0=alpha0))

    @renamed(n="n_samples", rng="seed")
    def draw(self, n_samples: int, seed) -> dict[str, np.ndarray]:
        """``n_samples`` values of every random input, drawn from ``seed`` (an int, a SeedSequence or
        a Generator, one stream for all) in :attr:`RANDOM_FIELDS` order."""
        rng = generator("seed", seed)
        return {name: getattr(self, name).sample(n_samples, rng) for name in self.RANDOM_FIELDS}

    def draw_chunk(self, n_samples: int, seed) -> dict[str, np.ndarray]:
        """Every random input of a chunk of ``n_samples`` drops from its seed (an int or a
        SeedSequence): :meth:`draw` from ``default_rng(seed)``; the ``params_ranges`` fields from
        ``default_rng`` of the seed's child ``PARAMS_STREAM_KEY`` (``"param_" + field``), in
        :data:`PARAM_RANGE_FIELDS` order; with turbulence, ``"gust_seeds"``: the drops' turbulence
        seeds, ``SeedSequence`` children 0 .. n_samples - 1 of the seed's child ``GUST_STREAM_KEY``
        (drop j's gusts depend on that seed alone). A pure function of its arguments."""
        ss = _as_seed_sequence(seed)
        n_samples = whole_number("n_samples", n_samples, 0)
        drawn = self.draw(n_samples, np.random.default_rng(ss))
        if self.params_ranges:
            rng = np.random.default_rng(_child(ss, PARAMS_STREAM_KEY))
            for field, lo, hi in self.params_ranges:
                drawn["param_" + field] = rng.uniform(lo, hi, n_samples)
        if self.turbulence is not None:
            drawn["gust_seeds"] = _child(ss, GUST_STREAM_KEY).spawn(n_samples)
        return drawn

    def params_batch(self, drawn: dict[str, np.ndarray]) -> ParamsBatch:
        """The model parameters of the drops ``drawn`` (as from :meth:`draw` or :meth:`draw_chunk`)
        as arrays: ``params`` with each drop's C_Nalpha and its ``params_ranges`` draws (no
        GlideParams per drop)."""
        arrays = {"CNalpha": drawn["CNalpha"]}
        arrays.update({f: drawn["param_" + f] for f in self.ranges if "param_" + f in drawn})
        return ParamsBatch.from_params(self.params, **arrays)

    def start_states(self, drawn: dict[str, np.ndarray]) -> np.ndarray:
        """The drops' start states (Eq. 22 for theta0, shifted by x0, y0): each drop's own trim
        (its alpha0) and payload offset (its e) where ``params_ranges`` draws alpha0 or R1, the
        operations of :func:`parachute_env.dynamics.initial_state` on the arrays."""
        theta0 = drawn["theta0"]
        if not {"alpha0", "R1"} & set(self.ranges):
            x0 = initial_state(theta0, self.params)
        else:
            th = np.asarray(theta0, dtype=float)
            alpha0 = drawn.get("param_alpha0", np.full(th.shape, self.params.alpha0))
            R1 = drawn.get("param_R1", np.full(th.shape, self.params.R1))
            e = R1 / (1.0 + R1)
            sa, ca = np.sin(alpha0), np.cos(alpha0)
            st, ct = np.sin(th), np.cos(th)
            x0 = np.zeros(th.shape + (N_STATES,))
            x0[..., THETA] = th
            x0[..., X1] = e * st
            x0[..., Z1] = e * ct
            x0[..., U] = ct * sa - st * ca
            x0[..., W] = st * sa + ct * ca
        x0[:, X1] += drawn["x0"]
        x0[:, Y1] += drawn["y0"]
        return x0

    def wind_batch(self, drawn: dict[str, np.ndarray]) -> WindBatch:
        """The altitude-periodic winds of the drops ``drawn`` as arrays, one kernel row per drop
        (no wind object per drop)."""
        return WindBatch.altitude_periodic(*(drawn[f] for f in self.WIND_FIELDS))

    def descend(self, drawn: dict[str, np.ndarray]) -> Descent:
        """Fly the drops ``drawn`` (as from :meth:`draw_chunk`, or :meth:`draw` without parameter
        draws and turbulence); returns the :class:`parachute_env.simulate.Descent`. The drawn arrays
        go to the integrator as they are (:meth:`params_batch`, :meth:`wind_batch`), with no Python
        object per drop. With turbulence the drops fly in blocks of :attr:`gust_block`, each with the
        gust table of its drops' seeds (:func:`gust_descend`)."""
        x0 = self.start_states(drawn)
        kw = {"z_ground": self.z_ground, "dt": self.dt, "max_time": self.resolved_max_time}
        if self.turbulence is None:
            return descend(x0, self.params_batch(drawn), self.wind_batch(drawn), **kw)
        seeds = drawn.get("gust_seeds")
        n = x0.shape[0]
        if seeds is None or len(seeds) != n:
            raise ValueError(f"FootprintInputs.descend: turbulent drops need drawn['gust_seeds'], one seed per drop "
                             f"({n}); draw them with draw_chunk")
        parts = []
        for start in range(0, n, self.gust_block):
            sl = slice(start, min(n, start + self.gust_block))
            block = {k: v[sl] for k, v in drawn.items()}
            parts.append(gust_descend(x0[sl], self.params_batch(block), self.wind_batch(block), self.turbulence,
                                      list(block["gust_seeds"]), duration=self.resolved_max_time,
                                      spacing=self.gust_spacing, **kw))
        if len(parts) == 1:
            return parts[0]
        return Descent(**{f.name: np.concatenate([getattr(d, f.name) for d in parts])
                          for f in dataclasses.fields(Descent)})
