"""The footprint ensemble: :func:`landing_footprint` cuts ``n_samples`` drops into chunks, runs them
in this process or on Dask workers, and reduces them to a :class:`Footprint` (the seed tree, the
accounting and the streaming reduction: :mod:`stochastic.footprint`)."""

from __future__ import annotations

import dataclasses
import math
import os
import pathlib
import socket
import time
import uuid
from collections.abc import Callable

import numpy as np

from parachute_env.dynamics import X1, Y1
from parachute_env.results import Result, jsonable
from parachute_env.simulate import Status, check_array_bytes
from parachute_env.validate import finite_real, whole_number

from .. import steered
from ..landing import LandingStatistics, _histogram_statistics, _sample_statistics
from ..steered import MissSummary
from .inputs import FootprintInputs

__all__ = ["PILOT_SIZE", "STATUS_NAMES", "Footprint", "landing_footprint", "local_cluster"]

#: Outcomes a sample can end in, the keys of ``Footprint.counts``.
STATUS_NAMES: tuple[str, ...] = tuple(s.name for s in Status if s != Status.RUNNING)
#: Size of the pilot ensemble that estimates the streaming extent when none is given.
PILOT_SIZE = 4096
#: spawn_key of the pilot's seed child: beyond every chunk index (chunks use (0,), (1,), ...).
_PILOT_KEY = 2**32
_STATUS_CODES = np.array([int(Status[name]) for name in STATUS_NAMES], dtype=np.int8)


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
    if controller is None:
        drawn = inputs.draw_chunk(size, seed)
        d = inputs.descend(drawn)
        ok = d.ok
        x = np.where(ok, d.x_land[:, X1], np.nan)
        y = np.where(ok, d.x_land[:, Y1], np.nan)
        status = d.status.astype(np.int8)
    else:
        drawn = inputs.draw(size, np.random.default_rng(seed))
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


# --- the result ----------------------------------------------------------------------------------------

@dataclasses.dataclass(frozen=True)
class Footprint(Result):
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
    summary : stochastic.landing.LandingStatistics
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
    summary: LandingStatistics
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

    def to_dict(self) -> dict:
        """The run's numbers, JSON-ready: sizes, seed, counts, the statistics (``summary``,
        ``miss``: their own ``to_dict()``), the inputs and the timing; not the per-drop arrays nor
        the histogram (:meth:`save_npz` writes those)."""
        return {"n_samples": self.n_samples, "seed": jsonable(self.seed), "streaming": self.streaming,
                "counts": dict(self.counts), "n_failed": self.n_failed, "hist_outside": self.hist_outside,
                "n_chunks": self.n_chunks, "wall_s": self.wall_s, "controller": self.controller,
                "target": [float(v) for v in self.target], "summary": self.summary.to_dict(),
                "miss": None if self.miss is None else self.miss.to_dict(), "inputs": jsonable(self.inputs)}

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


# --- argument checks ----------------------------------------------------------------------------------------

def _check_bins(bins) -> tuple[int, int]:
    if isinstance(bins, (int, np.integer)) and not isinstance(bins, bool):
        bins = (bins, bins)
    if not (isinstance(bins, (tuple, list)) and len(bins) == 2):
        raise ValueError(f"bins must be an integer >= 1 or a pair of them, got {bins!r}")
    return whole_number("bins", bins[0]), whole_number("bins", bins[1])


def check_memory(n_samples: int, nx: int, ny: int, streaming: bool, names=("n_samples", "bins")) -> None:
    """ValueError naming the argument (``names``: of the drop count and of the bins) when the
    histogram (nx, ny) or, unless ``streaming``, the landings of every drop (x, y, status: 17 bytes a
    drop) would exceed :data:`parachute_env.simulate.MAX_ARRAY_BYTES`."""
    check_array_bytes(names[1], (nx, ny), hint=": fewer bins")
    if not streaming:
        check_array_bytes(names[0], (n_samples,), itemsize=17,
                          hint=" (the landing and outcome of every drop): stream them (streaming=True, --streaming)")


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
    if isinstance(seed, np.random.Generator):
        # The root is drawn from the generator (128 bits of entropy), so its stream advances: a
        # second call with the same generator gives another, independent ensemble.
        return np.random.SeedSequence(seed.integers(0, 2**32, size=4, dtype=np.uint32).tolist())
    if isinstance(seed, bool) or not isinstance(seed, (int, np.integer)) or seed < 0:
        raise ValueError(f"seed must be an integer >= 0, a numpy.random.SeedSequence or a numpy.random.Generator, "
                         f"got {seed!r}")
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
    root = str(pathlib.Path(__file__).resolve().parents[2])  # the folder that holds the stochastic package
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
    seed : int >= 0, numpy.random.SeedSequence or numpy.random.Generator
        Root of the seed tree; required (a run must be reproducible). From a Generator the root is
        drawn (so it advances, and its ensembles differ call to call).
    client : dask.distributed.Client, optional
        Run one task per chunk on its workers (which must import this package). Default: a loop over
        the chunks in this process.
    chunk_size : int >= 1
        Drops per chunk (the last chunk holds the remainder). Part of what a run depends on.
    inputs : FootprintInputs, optional
        The input distributions (default ``FootprintInputs()``).
    controller : None, a controller name, a policy folder, a ControllerFactory or a callable
        What steers every drop (:mod:`stochastic.steered`); None flies them uncontrolled, as before.
        "guidance" is built in; "planner", "predictor" and policy folders once :mod:`agents` is
        imported (it registers them).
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
    check_memory(n_samples, nx, ny, bool(streaming))
    extent = _check_extent(extent)
    if controller is not None and (inputs.params_ranges or inputs.turbulence is not None):
        what = " and ".join(n for n, on in (("params_ranges", inputs.params_ranges), ("turbulence", inputs.turbulence))
                            if on is not None and on != ())
        raise ValueError(f"inputs.{what}: per-drop parameter draws and turbulence are for uncontrolled footprints "
                         f"(controller=None), got controller={controller!r}")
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
        summary = _histogram_statistics(hist, spec.x_edges, spec.y_edges, total, spec.origin, n_failed)
        miss = (steered.histogram_miss_summary(miss_hist, miss_max, miss_outside, n_failed, target, confidence)
                if np.isfinite(target).all() else None)
        x_edges, y_edges = spec.x_edges, spec.y_edges
        x = y = status = None
    else:
        ok = status == Status.LANDED
        summary = _sample_statistics(x, y, ok)
        miss = steered.miss_summary(x, y, ok, target, confidence) if np.isfinite(target).all() else None
        (x_lo, x_hi), (y_lo, y_hi) = extent if extent is not None else _data_extent(x, y)
        x_edges, y_edges = np.linspace(x_lo, x_hi, nx + 1), np.linspace(y_lo, y_hi, ny + 1)
        h, _, _ = np.histogram2d(x[ok], y[ok], bins=(x_edges, y_edges))
        hist = h.astype(np.int64)
    return Footprint(n_samples=n_samples, seed=seed, inputs=inputs, streaming=bool(streaming), x=x, y=y,
                     status=status, counts=count_dict, summary=summary, hist=hist, x_edges=x_edges, y_edges=y_edges,
                     hist_outside=count_dict["LANDED"] - int(hist.sum()), chunk_sizes=sizes, chunk_wall_s=wall,
                     chunk_workers=tuple(workers), wall_s=time.perf_counter() - t_start,
                     controller=steered.spec_name(spec_controller), target=target, miss=miss)

