"""Landing footprints at scale: Monte Carlo ensembles of drops in chunks, in-process or on Dask.

:func:`landing_footprint` draws ``n_samples`` drops whose inputs are distributions
(:class:`FootprintInputs`: theta0, the drop offset, the altitude-periodic wind's mean, amplitude,
Omega_z and phase, C_Nalpha), flies each with :func:`parachute_env.simulate.descend` and returns the
landing points, every sample's outcome and the footprint statistics (mean, covariance, CEP50/90,
1-2-3 sigma ellipses, from :func:`stochastic.group.landing_statistics`).

Chunks and seeds
----------------
The ensemble is cut into ``ceil(n_samples / chunk_size)`` chunks of ``chunk_size`` samples (the
last one shorter). Chunk ``i`` draws all its inputs from ``np.random.default_rng(children[i])`` with
``children = np.random.SeedSequence(seed).spawn(n_chunks)``, in the field order of
:class:`FootprintInputs` (theta0, x0, y0, wind_mean, wind_amplitude, wind_omega, wind_phase, CNalpha;
each non-fixed input draws its ``size`` values in one call; a :class:`Fixed` input draws nothing).
A chunk is a pure function of (index, size, seed child, inputs), so the result is bit-identical
whether the chunks run in this process (``client=None``, the default: a plain loop) or on any
number of Dask workers (``client=``: one task per chunk, gathered by index).

The result is NOT invariant under a change of ``chunk_size``: sample j of chunk i is the j-th draw
of stream i, so another chunk size assigns samples to other streams and other stream positions. The
two ensembles are different, equally valid Monte Carlo samples of the same law (their statistics
agree within the Monte Carlo error); keep ``chunk_size`` fixed, with the seed, to reproduce a run.

Accounting
----------
Every sample ends as one :class:`parachute_env.simulate.Status`: LANDED, DIVERGED, SINGULAR (Euler
angle limit) or TIMEOUT (still airborne at ``max_time``). The client checks that every chunk index
arrives exactly once with its expected size and that its outcome counts sum to that size, so the
final ``counts`` sum to ``n_samples`` or the run raises. A Dask worker that dies mid-run loses its
chunks; the scheduler runs them again elsewhere (``distributed.scheduler.allowed-failures`` times at
most) and, the chunk being pure, with the same numbers.

Streaming mode
--------------
``streaming=True`` reduces each chunk on its worker to a fixed 2-D histogram of the landed points
(int64 counts on ``bins`` over ``extent``) and the moment sums (count, sum x, sum y, sum xx, sum xy,
sum yy, taken about the centre of the extent so that the variance does not cancel), so the client
holds O(bins + n_chunks) numbers whatever ``n_samples`` is. Histograms are added as integers and the
per-chunk sums with :func:`math.fsum` (correctly rounded), so the merge does not depend on the
order the chunks arrive in and streaming results are bit-identical wherever they run too.

* The extent must be fixed before the chunks run. Given (``extent=((x_lo, x_hi), (y_lo, y_hi))``)
  it is used as is. Otherwise it is estimated from a pilot ensemble of ``min(n_samples, 4096)``
  drops run in this process from its own child of the same seed tree
  (``SeedSequence(seed, spawn_key=(2**32,))``, beyond any chunk index): the pilot's range of landed
  x and y, widened by half that range on each side (an axis with a degenerate range, e.g. y when
  every drop is planar, gets 5 % of the other axis' width). Landings outside the extent are counted
  in ``hist_outside`` (not lost: they are in the moments and the counts).
* The mean and covariance are exact (from the moment sums; equal to the non-streaming ones to
  rounding). CEP50/90 come from the histogram: each landing is moved to its bin centre, which moves
  its distance from the (exact) mean by at most half the bin diagonal
  h = 0.5 sqrt(dx^2 + dy^2), so every order statistic of the distances, and hence the CEP
  (``np.quantile``'s linear interpolation of two order statistics), is within h of the empirical CEP
  of the same landings. ``summary.cep_resolution`` holds h (0 without streaming). Landings outside
  the extent count as infinitely far; a RuntimeWarning says when a CEP reaches the extent's edge.
  The sigma-ellipse coverages are likewise counted at bin centres.

Units: nondimensional (lengths in L, time in L / V0*), z1 positive down, angles in radians.

>>> fp = landing_footprint(200, seed=1, chunk_size=100)
>>> sum(fp.counts.values()), fp.counts["LANDED"]
(200, 200)
"""

from __future__ import annotations

import dataclasses
import math
import os
import pathlib
import socket
import time
import uuid
import warnings
from collections.abc import Callable

import numpy as np

from parachute_env import GlideParams
from parachute_env.dynamics import X1, Y1, initial_state
from parachute_env.params import ParamsBatch
from parachute_env.simulate import Status, default_max_time, descend
from parachute_env.validate import finite_real, whole_number
from parachute_env.wind import WindBatch

from .beta import BetaLaw
from . import steered
from .group import GAUSSIAN_COVERAGE, LandingStatistics, SigmaEllipse, gaussian_cep, landing_statistics
from .steered import MissSummary

__all__ = [
    "PILOT_SIZE",
    "local_cluster",
    "STATUS_NAMES",
    "BetaLaw",
    "Fixed",
    "Footprint",
    "FootprintInputs",
    "FootprintSummary",
    "MissSummary",
    "Normal",
    "Uniform",
    "landing_footprint",
    "plot_footprint",
    "plot_steered",
]

#: Outcomes a sample can end in, the keys of ``Footprint.counts``.
STATUS_NAMES: tuple[str, ...] = tuple(s.name for s in Status if s != Status.RUNNING)
#: Size of the pilot ensemble that estimates the streaming extent when none is given.
PILOT_SIZE = 4096
#: spawn_key of the pilot's seed child: beyond every chunk index (chunks use (0,), (1,), ...).
_PILOT_KEY = 2**32
_STATUS_CODES = np.array([int(Status[name]) for name in STATUS_NAMES], dtype=np.int8)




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

    def sample(self, n: int, rng: np.random.Generator) -> np.ndarray:
        return np.full(n, self.value)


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

    def sample(self, n: int, rng: np.random.Generator) -> np.ndarray:
        return rng.uniform(self.lo, self.hi, n)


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

    def sample(self, n: int, rng: np.random.Generator) -> np.ndarray:
        return rng.normal(self.mean, self.std, n)


_DISTRIBUTIONS = (Fixed, Uniform, Normal, BetaLaw)


def _support(dist) -> tuple[float, float]:
    return (dist.lo, dist.hi) if isinstance(dist, BetaLaw) else dist.support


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

    @property
    def resolved_max_time(self) -> float:
        """``max_time``, or its default: :func:`parachute_env.simulate.default_max_time` from the drop
        origin z1 = 0 (not from the chunk's highest start) to ``z_ground``."""
        return self.max_time if self.max_time is not None else default_max_time(0.0, self.z_ground, self.params)

    def draw(self, n: int, rng: np.random.Generator) -> dict[str, np.ndarray]:
        """n values of every random input, drawn through ``rng`` in :attr:`RANDOM_FIELDS` order."""
        return {name: getattr(self, name).sample(n, rng) for name in self.RANDOM_FIELDS}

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


# --- one chunk (runs on a worker) ----------------------------------------------------------------------

@dataclasses.dataclass(frozen=True)
class _Histogram:
    """What a streaming chunk reduces to: a fixed grid and where the moment sums are taken about."""

    x_edges: np.ndarray
    y_edges: np.ndarray
    origin: tuple[float, float]
    target: tuple[float, float] = (0.0, 0.0)
    miss_max: float = 1.0


@dataclasses.dataclass(frozen=True)
class _ChunkResult:
    index: int
    size: int
    counts: np.ndarray  # per STATUS_NAMES
    wall_s: float
    worker: str
    x: np.ndarray | None = None
    y: np.ndarray | None = None
    status: np.ndarray | None = None
    hist: np.ndarray | None = None
    sums: np.ndarray | None = None  # n, mean x, mean y (about the origin), Mxx, Mxy, Myy (about the mean)
    miss_hist: np.ndarray | None = None  # streaming: misses from the target on [0, r_max]
    miss_outside: int = 0


def _moment_sums(x: np.ndarray, y: np.ndarray, origin) -> np.ndarray:
    """Count, mean (relative to ``origin``) and central co-moment sums of one chunk: central sums
    do not cancel however far the origin is from the landings (raw sums about the origin would)."""
    n = x.size
    if n == 0:
        return np.zeros(6)
    dx, dy = x - origin[0], y - origin[1]
    mx, my = math.fsum(dx) / n, math.fsum(dy) / n
    cx, cy = dx - mx, dy - my
    return np.array([float(n), mx, my, math.fsum(cx * cx), math.fsum(cx * cy), math.fsum(cy * cy)])


def _merge_moments(parts: np.ndarray) -> np.ndarray:
    """Chan et al.'s pairwise update over the chunks in index order (deterministic wherever the
    chunks ran): the (n, mean, co-moment) of the union."""
    n, mx, my, sxx, sxy, syy = 0.0, 0.0, 0.0, 0.0, 0.0, 0.0
    for nb, bx, by, bxx, bxy, byy in parts:
        if nb == 0:
            continue
        tot = n + nb
        dx, dy = bx - mx, by - my
        f = n * nb / tot
        sxx, sxy, syy = sxx + bxx + dx * dx * f, sxy + bxy + dx * dy * f, syy + byy + dy * dy * f
        mx, my, n = mx + dx * nb / tot, my + dy * nb / tot, tot
    return np.array([n, mx, my, sxx, sxy, syy])


def _run_chunk(index: int, size: int, seed: np.random.SeedSequence, inputs: FootprintInputs,
               hist: _Histogram | None = None, controller=None, target=(0.0, 0.0)) -> _ChunkResult:
    """Chunk ``index``: ``size`` drops from ``default_rng(seed)``, uncontrolled (``controller``
    None) or steered toward ``target`` (:func:`stochastic.steered.fly_chunk`); raw landings, or
    (``hist`` given) their histograms and moment sums. A pure function of its arguments."""
    t0 = time.perf_counter()
    rng = np.random.default_rng(seed)
    drawn = inputs.draw(size, rng)
    if controller is None:
        d = inputs.descend(drawn)
        ok = d.ok
        x = np.where(ok, d.x_land[:, X1], np.nan)
        y = np.where(ok, d.x_land[:, Y1], np.nan)
        status = d.status.astype(np.int8)
    else:
        x, y, status = steered.fly_chunk(index, inputs, drawn, controller, target, seed)
        ok = status == Status.LANDED
    counts = np.array([np.count_nonzero(status == c) for c in _STATUS_CODES], dtype=np.int64)
    worker = f"{socket.gethostname()}:{os.getpid()}"
    if hist is None:
        return _ChunkResult(index=index, size=size, counts=counts, wall_s=time.perf_counter() - t0, worker=worker,
                            x=x, y=y, status=status)
    xl, yl = x[ok], y[ok]
    h, _, _ = np.histogram2d(xl, yl, bins=(hist.x_edges, hist.y_edges))
    if np.isfinite(hist.target).all():
        miss, outside = steered.miss_histogram(xl, yl, hist.target, hist.miss_max)
    else:  # an uncontrolled run without a target: no miss statistics
        miss, outside = np.zeros(steered.MISS_BINS, dtype=np.int64), 0
    return _ChunkResult(index=index, size=size, counts=counts, wall_s=time.perf_counter() - t0, worker=worker,
                        hist=h.astype(np.int64), sums=_moment_sums(xl, yl, hist.origin), miss_hist=miss,
                        miss_outside=outside)


# --- results -----------------------------------------------------------------------------------------------

@dataclasses.dataclass(frozen=True)
class FootprintSummary:
    """Statistics of the landed drops (failed drops are counted apart, in ``n_failed``).

    Attributes
    ----------
    n_landed, n_failed : int
    mean : ndarray (2,)
        Mean landing point (x1f, y1f).
    cov : ndarray (2, 2)
        Sample covariance (ddof = 1).
    cep50, cep90 : float
        Radius about the mean holding 50 / 90 % of the landings (empirical; from the histogram in
        streaming mode, within ``cep_resolution`` of the empirical value).
    cep50_gauss, cep90_gauss : float
        The same radii for a Gaussian with this covariance.
    ellipses : tuple of SigmaEllipse
        1-, 2-, 3-sigma ellipses with their coverage.
    cep_resolution : float
        Bound on |CEP - empirical CEP|: 0 from the samples, half the bin diagonal from the histogram.
    source : {"samples", "histogram"}
    """

    n_landed: int
    n_failed: int
    mean: np.ndarray
    cov: np.ndarray
    cep50: float
    cep90: float
    cep50_gauss: float
    cep90_gauss: float
    ellipses: tuple
    cep_resolution: float
    source: str

    @property
    def std(self) -> np.ndarray:
        return np.sqrt(np.diag(self.cov))

    def as_dict(self) -> dict:
        return {"n_landed": self.n_landed, "n_failed": self.n_failed, "mean_x": float(self.mean[0]),
                "mean_y": float(self.mean[1]), "cov_xx": float(self.cov[0, 0]), "cov_xy": float(self.cov[0, 1]),
                "cov_yy": float(self.cov[1, 1]), "cep50": self.cep50, "cep90": self.cep90,
                "cep50_gauss": self.cep50_gauss, "cep90_gauss": self.cep90_gauss,
                "cep_resolution": self.cep_resolution, "source": self.source,
                **{f"ellipse{e.k}_{f}": getattr(e, f) for e in self.ellipses
                   for f in ("semi_major", "semi_minor", "angle", "coverage")}}


def _nan_summary(n_landed: int, n_failed: int, source: str) -> FootprintSummary:
    nan = float("nan")
    return FootprintSummary(n_landed=n_landed, n_failed=n_failed, mean=np.full(2, nan), cov=np.full((2, 2), nan),
                            cep50=nan, cep90=nan, cep50_gauss=nan, cep90_gauss=nan, ellipses=(), cep_resolution=nan,
                            source=source)


@dataclasses.dataclass(frozen=True)
class Footprint:
    """Result of :func:`landing_footprint`.

    Attributes
    ----------
    n_samples : int
    seed : the seed given
    inputs : FootprintInputs
    streaming : bool
    x, y : ndarray (n_samples,) or None
        Landing point x1f, y1f of every drop in sample order (chunk by chunk); NaN where the drop
        did not land. None in streaming mode.
    status : ndarray of int8 (n_samples,) or None
        :class:`parachute_env.simulate.Status` per drop. None in streaming mode.
    counts : dict
        Drops per outcome (:data:`STATUS_NAMES`); sums to ``n_samples``.
    summary : FootprintSummary
    hist : ndarray of int64 (nx, ny)
        Landed drops per bin of ``x_edges`` x ``y_edges`` (streaming: merged from the chunks;
        otherwise computed here from x, y).
    hist_outside : int
        Landed drops outside the histogram's extent.
    chunk_sizes : ndarray of int (n_chunks,)
    chunk_wall_s : ndarray (n_chunks,)
        Time spent inside each chunk's function (draws, descent, reduction), where it ran.
    chunk_workers : tuple of str
        "host:pid" of the process that ran each chunk.
    wall_s : float
        Wall time of the whole call.
    controller : str
        "none", "guidance", "planner", "policy PATH" or the callable's name.
    target : (float, float)
        The point misses are measured from.
    miss : MissSummary or None
        CEP50, CEP90 and the 99th-percentile miss from ``target``, with confidence intervals (None
        for an uncontrolled run whose nominal drop does not land, when no target was given).
    """

    n_samples: int
    seed: object
    inputs: FootprintInputs
    streaming: bool
    x: np.ndarray | None
    y: np.ndarray | None
    status: np.ndarray | None
    counts: dict
    summary: FootprintSummary
    hist: np.ndarray
    x_edges: np.ndarray
    y_edges: np.ndarray
    hist_outside: int
    chunk_sizes: np.ndarray
    chunk_wall_s: np.ndarray
    chunk_workers: tuple
    wall_s: float
    controller: str = "none"
    target: tuple = (0.0, 0.0)
    miss: MissSummary | None = None

    @property
    def ok(self) -> np.ndarray | None:
        """True where the drop landed (None in streaming mode)."""
        return None if self.status is None else self.status == Status.LANDED

    @property
    def n_failed(self) -> int:
        return self.n_samples - self.counts["LANDED"]

    @property
    def n_chunks(self) -> int:
        return int(self.chunk_sizes.size)

    def save_npz(self, path) -> None:
        """Landings (unless streaming), counts, histogram, summary and chunk metadata in one .npz."""
        arrays = {"hist": self.hist, "x_edges": self.x_edges, "y_edges": self.y_edges,
                  "hist_outside": self.hist_outside, "chunk_sizes": self.chunk_sizes,
                  "chunk_wall_s": self.chunk_wall_s, "n_samples": self.n_samples,
                  "counts_names": np.array(STATUS_NAMES), "counts": np.array([self.counts[k] for k in STATUS_NAMES]),
                  "mean": self.summary.mean, "cov": self.summary.cov,
                  "cep": np.array([self.summary.cep50, self.summary.cep90])}
        if not self.streaming:
            arrays.update(x=self.x, y=self.y, status=self.status)
        np.savez_compressed(path, **arrays)


# --- statistics from a histogram and moment sums ----------------------------------------------------------

def _moments(sums: np.ndarray, origin) -> tuple[np.ndarray, np.ndarray]:
    n, mx, my, sxx, sxy, syy = sums
    cov = np.array([[sxx, sxy], [sxy, syy]]) / (n - 1.0)
    return np.array([origin[0] + mx, origin[1] + my]), cov


def _hist_quantile(r_sorted: np.ndarray, cum: np.ndarray, n: int, q: float) -> float:
    """np.quantile(r, q) (linear) of n distances given as sorted bin radii with cumulative counts;
    the n - cum[-1] points outside the grid count as infinitely far."""
    pos = q * (n - 1)
    k = math.floor(pos)
    frac = pos - k

    def order_stat(j: int) -> float:  # j-th smallest, 0-based
        if j >= cum[-1]:
            return math.inf
        return float(r_sorted[np.searchsorted(cum, j + 1)])

    lo = order_stat(k)
    if frac == 0.0 or math.isinf(lo):
        return lo
    hi = order_stat(min(k + 1, n - 1))
    return math.inf if math.isinf(hi) else lo + frac * (hi - lo)


def _ellipse_axes(cov: np.ndarray) -> tuple[float, float, float]:
    # The geometry of stochastic.group.landing_statistics' ellipses (which needs the points).
    lam, vec = np.linalg.eigh(cov)
    lam = np.clip(lam, 0.0, None)
    angle = math.atan2(vec[1, 1], vec[0, 1])
    if angle <= -math.pi / 2:
        angle += math.pi
    elif angle > math.pi / 2:
        angle -= math.pi
    return math.sqrt(lam[1]), math.sqrt(lam[0]), angle


def _histogram_summary(hist: np.ndarray, x_edges, y_edges, sums: np.ndarray, origin, n_failed: int) -> FootprintSummary:
    n = int(sums[0])
    if n < 3:
        return _nan_summary(n, n_failed, "histogram")
    mean, cov = _moments(sums, origin)
    xc, yc = 0.5 * (x_edges[1:] + x_edges[:-1]), 0.5 * (y_edges[1:] + y_edges[:-1])
    dx, dy = xc[:, None] - mean[0], yc[None, :] - mean[1]
    r = np.hypot(dx, dy).ravel()
    w = hist.ravel()
    order = np.argsort(r, kind="stable")
    r_sorted, cum = r[order], np.cumsum(w[order])
    h = 0.5 * math.hypot(x_edges[1] - x_edges[0], y_edges[1] - y_edges[0])
    cep50, cep90 = (_hist_quantile(r_sorted, cum, n, q) for q in (0.5, 0.9))
    edge = min(mean[0] - x_edges[0], x_edges[-1] - mean[0], mean[1] - y_edges[0], y_edges[-1] - mean[1])
    if cum[-1] < n and max(cep50, cep90) > edge - h:  # without outside landings the bound holds anyway
        warnings.warn(f"the CEP ({cep90:.4g}) reaches the histogram's edge ({edge:.4g} from the mean): widen the "
                      "extent; landings outside it count as infinitely far", RuntimeWarning, stacklevel=3)
    a, b, angle = _ellipse_axes(cov)
    pinv = np.linalg.pinv(cov)
    m2 = pinv[0, 0] * dx * dx + 2.0 * pinv[0, 1] * dx * dy + pinv[1, 1] * dy * dy
    ellipses = tuple(SigmaEllipse(k=k, semi_major=k * a, semi_minor=k * b, angle=angle,
                                  coverage=float(w[(m2 <= k * k).ravel()].sum() / n),
                                  coverage_gauss=GAUSSIAN_COVERAGE[k - 1]) for k in (1, 2, 3))
    return FootprintSummary(n_landed=n, n_failed=n_failed, mean=mean, cov=cov, cep50=cep50, cep90=cep90,
                            cep50_gauss=gaussian_cep(cov, 0.5), cep90_gauss=gaussian_cep(cov, 0.9),
                            ellipses=ellipses, cep_resolution=h, source="histogram")


def _sample_summary(x: np.ndarray, y: np.ndarray, ok: np.ndarray) -> FootprintSummary:
    n, n_failed = int(np.count_nonzero(ok)), int(np.count_nonzero(~ok))
    if n < 3:
        return _nan_summary(n, n_failed, "samples")
    st: LandingStatistics = landing_statistics(x[ok], y[ok])
    return FootprintSummary(n_landed=n, n_failed=n_failed, mean=st.mean, cov=st.cov, cep50=st.cep50, cep90=st.cep90,
                            cep50_gauss=st.cep50_gauss, cep90_gauss=st.cep90_gauss, ellipses=st.ellipses,
                            cep_resolution=0.0, source="samples")


# --- argument checks ----------------------------------------------------------------------------------------

def _check_bins(bins) -> tuple[int, int]:
    if isinstance(bins, (int, np.integer)) and not isinstance(bins, bool):
        bins = (bins, bins)
    if not (isinstance(bins, (tuple, list)) and len(bins) == 2):
        raise ValueError(f"bins must be an integer >= 1 or a pair of them, got {bins!r}")
    return whole_number("bins", bins[0]), whole_number("bins", bins[1])


def _check_extent(extent):
    if extent is None:
        return None
    try:
        (x_lo, x_hi), (y_lo, y_hi) = extent
    except (TypeError, ValueError):
        raise ValueError(f"extent must be ((x_lo, x_hi), (y_lo, y_hi)), got {extent!r}") from None
    vals = [finite_real("extent", v) for v in (x_lo, x_hi, y_lo, y_hi)]
    if not (vals[0] < vals[1] and vals[2] < vals[3]):
        raise ValueError(f"extent needs x_lo < x_hi and y_lo < y_hi, got {extent!r}")
    return (vals[0], vals[1]), (vals[2], vals[3])


def _check_seed(seed) -> np.random.SeedSequence:
    if isinstance(seed, np.random.SeedSequence):
        # A fresh copy: spawn() advances the object's child counter, so reusing the caller's own
        # SeedSequence would give other children on a second call.
        # The chunks hang under a dedicated branch of the caller's tree (spawn key + (2**32 - 1,)), so
        # they never coincide with the children the caller spawns from the same object for itself.
        return np.random.SeedSequence(seed.entropy, spawn_key=tuple(seed.spawn_key) + (2**32 - 1,),
                                      pool_size=seed.pool_size)
    if isinstance(seed, bool) or not isinstance(seed, (int, np.integer)) or seed < 0:
        raise ValueError(f"seed must be an integer >= 0 (or a numpy.random.SeedSequence), got {seed!r}")
    return np.random.SeedSequence(int(seed))


def _check_client(client):
    if client is None:
        return None
    from distributed import Client

    if not isinstance(client, Client):
        raise ValueError(f"client must be None (in-process) or a dask.distributed.Client, got {type(client).__name__}")  # noqa: TRY004 (bad input is a ValueError)
    return client


def _pilot_extent(inputs: FootprintInputs, root: np.random.SeedSequence, n_samples: int, controller=None,
                  target=(0.0, 0.0)):
    """The histogram extent and the largest miss (from the pilot ensemble)."""
    pilot_seed = np.random.SeedSequence(root.entropy, spawn_key=tuple(root.spawn_key) + (_PILOT_KEY,),
                                        pool_size=root.pool_size)
    r = _run_chunk(-1, min(n_samples, PILOT_SIZE), pilot_seed, inputs, controller=controller, target=target)
    ok = np.isfinite(r.x)
    if np.count_nonzero(ok) < 2:
        raise ValueError(f"extent: the pilot ensemble of {r.size} drops landed {int(np.count_nonzero(ok))}; "
                         "cannot estimate the histogram's extent, pass extent=((x_lo, x_hi), (y_lo, y_hi))")
    lo = np.array([r.x[ok].min(), r.y[ok].min()])
    hi = np.array([r.x[ok].max(), r.y[ok].max()])
    width = 2.0 * (hi - lo)  # the pilot range widened by half of it on each side
    width = np.maximum(width, 0.05 * width.max())
    width = np.maximum(width, 1e-6 * max(1.0, float(np.abs(hi).max())))
    centre = 0.5 * (lo + hi)
    extent = ((centre[0] - width[0] / 2, centre[0] + width[0] / 2), (centre[1] - width[1] / 2, centre[1] + width[1] / 2))
    miss = np.hypot(r.x[ok] - target[0], r.y[ok] - target[1])
    return extent, (2.0 * float(miss.max()) + 1e-3) if np.isfinite(miss).all() else 1.0


def _data_extent(x: np.ndarray, y: np.ndarray):
    ok = np.isfinite(x)
    if not ok.any():
        return (-1.0, 1.0), (-1.0, 1.0)
    out = []
    for v in (x[ok], y[ok]):
        lo, hi = float(v.min()), float(v.max())
        pad = max(0.025 * (hi - lo), 1e-6 * max(1.0, abs(hi)))
        out.append((lo - pad, hi + pad))
    return tuple(out)


# --- the ensemble ------------------------------------------------------------------------------------------

def local_cluster(n_workers: int, cores: int | None = None):
    """A ``distributed.LocalCluster`` of ``n_workers`` single-threaded worker processes whose numba
    pools share the machine's ``cores`` (default: all) instead of each taking all of them, and
    a Client on it: returns (cluster, client); close both (or use them as context managers).

    The workers import this package from where this process found it."""
    from distributed import Client, LocalCluster

    n_workers = whole_number("n_workers", n_workers, 1)
    cores = whole_number("cores", cores if cores is not None else (os.cpu_count() or 1), 1)
    root = str(pathlib.Path(__file__).resolve().parents[1])
    saved = {k: os.environ.get(k) for k in ("NUMBA_NUM_THREADS", "PYTHONPATH")}
    # Read by numba when a worker imports it, and by the worker processes when they start.
    os.environ["NUMBA_NUM_THREADS"] = str(max(1, cores // n_workers))
    os.environ["PYTHONPATH"] = os.pathsep.join(p for p in (root, saved["PYTHONPATH"]) if p)
    try:
        cluster = LocalCluster(n_workers=n_workers, threads_per_worker=1, processes=True, dashboard_address=None)
    finally:
        for k, v in saved.items():
            if v is None:
                os.environ.pop(k, None)
            else:
                os.environ[k] = v
    return cluster, Client(cluster)


def landing_footprint(n_samples: int, *, seed, client=None, chunk_size: int = 50_000,
                      inputs: FootprintInputs | None = None, controller=None, target=None,
                      allow_config_mismatch: bool = False, confidence: float = 0.95, miss_max: float | None = None,
                      streaming: bool = False, bins=200, extent=None,
                      progress: Callable[[int, int], None] | None = None) -> Footprint:
    """Landing footprint of ``n_samples`` random drops (see the module docstring for the seed tree,
    the accounting and the streaming reduction).

    Parameters
    ----------
    n_samples : int >= 1
    seed : int >= 0 or numpy.random.SeedSequence
        Root of the seed tree; required (a run must be reproducible).
    client : dask.distributed.Client, optional
        Run one task per chunk on its workers (which must import this package). Default: a loop over
        the chunks in this process.
    chunk_size : int >= 1
        Drops per chunk (the last chunk holds the remainder). Part of what a run depends on.
    inputs : FootprintInputs, optional
        The input distributions (default ``FootprintInputs()``).
    controller : None, "guidance", "planner", policy folder or callable
        What steers every drop (:mod:`stochastic.steered`); None flies them uncontrolled, as before.
    target : (x, y), optional
        The point misses are measured from (and the steered drops aim at). Default: the nominal
        impact point, :func:`stochastic.steered.nominal_target`.
    allow_config_mismatch : bool
        Fly a policy folder trained on another task than the inputs imply (refused by default).
    confidence : float
        Coverage of the miss quantiles' intervals (``Footprint.miss``).
    miss_max : float, optional
        Streaming: the miss histogram's range [0, miss_max] (L); default twice the pilot's largest miss.
    streaming : bool
        Reduce each chunk to a histogram and moment sums where it runs; no per-drop arrays.
    bins : int or (int, int)
        Histogram bins along x1f and y1f.
    extent : ((x_lo, x_hi), (y_lo, y_hi)), optional
        Histogram extent. Default: streaming, from a pilot ensemble; otherwise the landings' range
        padded by 2.5 %.
    progress : callable(done, total), optional
        Called after each chunk with the number of drops done so far and ``n_samples``.

    Returns
    -------
    Footprint
    """
    t_start = time.perf_counter()
    n_samples = whole_number("n_samples", n_samples)
    root = _check_seed(seed)
    client = _check_client(client)
    chunk_size = whole_number("chunk_size", chunk_size)
    if inputs is None:
        inputs = FootprintInputs()
    if not isinstance(inputs, FootprintInputs):
        raise ValueError(f"inputs must be a FootprintInputs, got {type(inputs).__name__}")  # noqa: TRY004 (bad input is a ValueError)
    if not isinstance(streaming, (bool, np.bool_)):
        raise ValueError(f"streaming must be True or False, got {streaming!r}")  # noqa: TRY004 (bad input is a ValueError)
    nx, ny = _check_bins(bins)
    extent = _check_extent(extent)
    spec_controller = steered.check_controller(controller, inputs, bool(allow_config_mismatch))
    if target is None:
        try:
            target = steered.nominal_target(inputs)
        except ValueError:
            if spec_controller is not None:
                raise
            target = (math.nan, math.nan)  # uncontrolled: no miss statistics, the rest as ever
    else:
        try:
            tx, ty = target
        except (TypeError, ValueError):
            raise ValueError(f"target must be an (x, y) pair, got {target!r}") from None
        target = (finite_real("target", tx), finite_real("target", ty))
    confidence = finite_real("confidence", confidence)
    if not 0.0 < confidence < 1.0:
        raise ValueError(f"confidence must lie in (0, 1), got {confidence}")
    if miss_max is not None:
        miss_max = finite_real("miss_max", miss_max, positive=True)
    if progress is not None and not callable(progress):
        raise ValueError(f"progress must be None or a callable(done, total), got {progress!r}")

    n_chunks = -(-n_samples // chunk_size)
    sizes = np.full(n_chunks, chunk_size, dtype=np.int64)
    sizes[-1] = n_samples - chunk_size * (n_chunks - 1)
    starts = np.concatenate([[0], np.cumsum(sizes)[:-1]])
    children = root.spawn(n_chunks)

    spec = None
    if streaming:
        if extent is None:
            pilot_extent, pilot_miss = _pilot_extent(inputs, root, n_samples, spec_controller, target)
            extent = pilot_extent
            miss_max = pilot_miss if miss_max is None else miss_max
        elif miss_max is None:
            # No pilot for a given extent: the misses of the landings inside it reach its farthest
            # corner at most (those outside are counted outside both histograms).
            (x_lo, x_hi), (y_lo, y_hi) = extent
            miss_max = (max(math.hypot(x - target[0], y - target[1]) for x in (x_lo, x_hi) for y in (y_lo, y_hi))
                        if np.isfinite(target).all() else 1.0)
        (x_lo, x_hi), (y_lo, y_hi) = extent
        spec = _Histogram(x_edges=np.linspace(x_lo, x_hi, nx + 1), y_edges=np.linspace(y_lo, y_hi, ny + 1),
                          origin=(0.5 * (x_lo + x_hi), 0.5 * (y_lo + y_hi)), target=target, miss_max=miss_max)
        hist = np.zeros((nx, ny), dtype=np.int64)
        miss_hist = np.zeros(steered.MISS_BINS, dtype=np.int64)
        miss_outside = 0
        sums = np.zeros((n_chunks, 6))
    else:
        x = np.empty(n_samples)
        y = np.empty(n_samples)
        status = np.empty(n_samples, dtype=np.int8)

    seen = np.zeros(n_chunks, dtype=bool)
    counts = np.zeros(len(STATUS_NAMES), dtype=np.int64)
    wall = np.zeros(n_chunks)
    workers: list[str] = [""] * n_chunks
    done = 0

    def take(r: _ChunkResult) -> None:
        nonlocal done, miss_outside
        i = r.index
        if not (0 <= i < n_chunks) or seen[i]:
            raise RuntimeError(f"chunk {i} arrived twice or does not exist (of {n_chunks}): refusing to double-count")
        if r.size != sizes[i] or int(r.counts.sum()) != sizes[i]:
            raise RuntimeError(f"chunk {i} accounts for {int(r.counts.sum())} of {r.size} drops, expected {sizes[i]}")
        seen[i] = True
        counts[:] += r.counts
        wall[i], workers[i] = r.wall_s, r.worker
        if streaming:
            hist[:] += r.hist
            sums[i] = r.sums
            miss_hist[:] += r.miss_hist
            miss_outside += r.miss_outside
        else:
            sl = slice(starts[i], starts[i] + sizes[i])
            x[sl], y[sl], status[sl] = r.x, r.y, r.status
        done += int(sizes[i])
        if progress is not None:
            progress(done, n_samples)

    if client is None:
        for i in range(n_chunks):
            take(_run_chunk(i, int(sizes[i]), children[i], inputs, spec, spec_controller, target))
    else:
        from distributed import as_completed

        name = f"footprint-chunk-{uuid.uuid4().hex}"
        futures = [client.submit(_run_chunk, i, int(sizes[i]), children[i], inputs, spec, spec_controller, target,
                                 key=f"{name}-{i}", pure=False) for i in range(n_chunks)]
        ac = as_completed(futures)
        del futures  # as_completed holds each future until it is yielded; then it is released
        for fut in ac:
            take(fut.result())
            fut.release()

    if not seen.all():
        raise RuntimeError(f"chunks {np.flatnonzero(~seen).tolist()} never arrived")
    count_dict = {name: int(c) for name, c in zip(STATUS_NAMES, counts)}
    if sum(count_dict.values()) != n_samples:
        raise RuntimeError(f"counts {count_dict} do not sum to n_samples = {n_samples}")
    n_failed = n_samples - count_dict["LANDED"]

    if streaming:
        total = _merge_moments(sums)
        if int(total[0]) != count_dict["LANDED"]:
            raise RuntimeError(f"moment count {int(total[0])} != landed count {count_dict['LANDED']}")
        summary = _histogram_summary(hist, spec.x_edges, spec.y_edges, total, spec.origin, n_failed)
        miss = (steered.histogram_miss_summary(miss_hist, miss_max, miss_outside, n_failed, target, confidence)
                if np.isfinite(target).all() else None)
        x_edges, y_edges = spec.x_edges, spec.y_edges
        x = y = status = None
    else:
        ok = status == Status.LANDED
        summary = _sample_summary(x, y, ok)
        miss = steered.miss_summary(x, y, ok, target, confidence) if np.isfinite(target).all() else None
        (x_lo, x_hi), (y_lo, y_hi) = extent if extent is not None else _data_extent(x, y)
        x_edges, y_edges = np.linspace(x_lo, x_hi, nx + 1), np.linspace(y_lo, y_hi, ny + 1)
        h, _, _ = np.histogram2d(x[ok], y[ok], bins=(x_edges, y_edges))
        hist = h.astype(np.int64)
    return Footprint(n_samples=n_samples, seed=seed, inputs=inputs, streaming=bool(streaming), x=x, y=y,
                     status=status, counts=count_dict, summary=summary, hist=hist, x_edges=x_edges, y_edges=y_edges,
                     hist_outside=count_dict["LANDED"] - int(hist.sum()), chunk_sizes=sizes, chunk_wall_s=wall,
                     chunk_workers=tuple(workers), wall_s=time.perf_counter() - t_start,
                     controller=_controller_name(spec_controller), target=target, miss=miss)


def _controller_name(spec) -> str:
    if spec is None:
        return "none"
    if isinstance(spec, str):
        return spec
    if isinstance(spec, tuple):
        return f"policy {spec[1]}"
    return getattr(spec, "__name__", type(spec).__name__)


# --- plot ---------------------------------------------------------------------------------------------------

def plot_footprint(fp: Footprint, title: str | None = None):
    """The footprint on the ground: landing density (histogram, 1/L^2), the mean point, CEP50/90
    circles (red) and 1-2-3 sigma ellipses (orange). Returns a matplotlib Figure."""
    import matplotlib.figure
    import matplotlib.patches as mpatches

    if not isinstance(fp, Footprint):
        raise ValueError(f"fp must be a Footprint, got {type(fp).__name__}")  # noqa: TRY004 (bad input is a ValueError)
    s = fp.summary
    fig = matplotlib.figure.Figure(figsize=(7.0, 5.5), layout="constrained")
    ax = fig.add_subplot()
    area = np.outer(np.diff(fp.x_edges), np.diff(fp.y_edges))
    dens = fp.hist / (max(s.n_landed, 1) * area)
    img = ax.pcolormesh(fp.x_edges, fp.y_edges, np.ma.masked_equal(dens, 0.0).T, cmap="viridis", shading="flat")
    fig.colorbar(img, ax=ax, label="landing density [1/L^2]")
    if s.n_landed >= 3:
        ax.plot(*s.mean, "r+", ms=10)
        for r, name in ((s.cep50, "CEP50"), (s.cep90, "CEP90")):
            if math.isfinite(r):
                ax.add_patch(mpatches.Circle(s.mean, r, fill=False, ec="r", ls="--", lw=1.0, label=f"{name} = {r:.3g}"))
        for e in s.ellipses:
            ax.add_patch(mpatches.Ellipse(s.mean, 2 * e.semi_major, 2 * e.semi_minor, angle=math.degrees(e.angle),
                                          fill=False, ec="orange", lw=1.0,
                                          label=f"{e.k} sigma: {100 * e.coverage:.1f} % (Gauss {100 * e.coverage_gauss:.1f})"))
        ax.legend(fontsize=7, loc="upper right")
    ax.set_aspect("equal", adjustable="datalim")  # CEP circles drawn as circles
    ax.set_xlabel("x1f [L]")
    ax.set_ylabel("y1f [L]")
    ax.set_title(title or f"landing footprint: {fp.n_samples} drops, {fp.n_failed} failed "
                          f"({', '.join(f'{k} {v}' for k, v in fp.counts.items() if v)})", fontsize=9)
    return fig


def plot_steered(free: Footprint, steered_fp: Footprint, max_points: int = 20_000):
    """Uncontrolled and steered footprints of the same drops, each about the target with its miss
    CEP50/CEP90 circles (the axes scale to each), and the steered CEP90 with its order-statistic
    interval against the number of drops (the first n of the ensemble). Both need their per-drop
    landings (not streaming). Returns a matplotlib Figure."""
    import matplotlib.figure
    import matplotlib.patches as mpatches

    for name, fp in (("free", free), ("steered_fp", steered_fp)):
        if not isinstance(fp, Footprint) or fp.x is None or fp.miss is None:
            raise ValueError(f"{name} must be a non-streaming Footprint with miss statistics")
    if not np.allclose(free.target, steered_fp.target):
        raise ValueError(f"the footprints have other targets: {free.target} and {steered_fp.target}")
    fig = matplotlib.figure.Figure(figsize=(15.0, 4.8), layout="constrained")
    axes = fig.subplots(1, 3)
    tx, ty = steered_fp.target
    name = steered_fp.controller
    if name.startswith("policy "):
        name = "policy " + pathlib.Path(name.removeprefix("policy ")).name
    for ax, fp, label in ((axes[0], free, "uncontrolled"), (axes[1], steered_fp, f"steered: {name}")):
        ok = fp.ok
        dx, dy = fp.x[ok][:max_points] - tx, fp.y[ok][:max_points] - ty
        ax.plot(dx, dy, ".", ms=1.5, alpha=0.4, rasterized=True)
        ax.plot(0.0, 0.0, "r+", ms=12, mew=2)
        m = fp.miss
        for r, ls, nm in ((m.cep50, "--", "CEP50"), (m.cep90, ":", "CEP90")):
            ax.add_patch(mpatches.Circle((0.0, 0.0), r, fill=False, ec="k", ls=ls, lw=1.2, label=f"{nm} {r:.3g} L"))
        ax.set_aspect("equal", adjustable="datalim")
        ax.legend(fontsize=8, loc="upper right")
        ax.set_xlabel("x1f - target [L]")
        ax.set_ylabel("y1f - target [L]")
        ax.set_title(f"{label}: {fp.counts['LANDED']} landed, {fp.n_failed} failed", fontsize=9)
    ax = axes[2]
    ok = steered_fp.ok
    r = np.hypot(steered_fp.x[ok] - tx, steered_fp.y[ok] - ty)
    ns = np.unique(np.geomspace(min(30, r.size), r.size, 30).astype(int))
    est = np.array([steered.quantile_ci(np.sort(r[:n]), 0.9) for n in ns])
    ax.fill_between(ns, est[:, 1], np.minimum(est[:, 2], est[:, 0] * 10), alpha=0.3, label="95 % interval")
    ax.plot(ns, est[:, 0], "o-", ms=3, label="CEP90 estimate")
    ax.set_xscale("log")
    ax.set_xlabel("landed drops")
    ax.set_ylabel("steered CEP90 [L]")
    ax.legend(fontsize=8)
    ax.set_title("how well the CEP90 is known", fontsize=9)
    return fig
