"""Closed-loop drops for :func:`stochastic.footprint.landing_footprint`: where a *steered* parachute
lands under the random inputs, and how precisely its miss statistics are known.

Controllers
-----------
``controller`` names what flies every drop of a chunk, as one batch:

* ``None``: nobody (the uncontrolled ensemble of :func:`parachute_env.simulate.descend`, unchanged);
* ``"guidance"``: the guidance baseline, :class:`parachute_env.guidance.GuidanceController` (built in);
* a name registered with :func:`register_controller`: importing :mod:`agents` registers
  ``"planner"`` (:class:`agents.planner.OraclePlanner`, the oracle yardstick: it knows the true model and
  wind; costly, about 100 closed-loop rollouts per decision) and ``"predictor"``
  (:class:`agents.predictor.PredictorCorrector`, the guidance with its aim point corrected by one
  model rollout per step in the wind it identifies; altitude-periodic winds and calm air);
* a policy folder (``str`` or ``pathlib.Path``), once :mod:`agents` is imported (it registers the
  loader, :func:`register_policy_loader`); one whose task config differs from what the footprint's
  inputs imply (:func:`implied_config`) is refused, naming the keys, unless
  ``allow_config_mismatch=True``;
* a :class:`ControllerFactory` (say ``agents.steering.footprint_controller(name_or_folder)``): it is
  pickled to the workers, and each chunk builds its controller with ``factory.build(config, seed)``;
* any callable mapping a batch of observations (n, 14) (``ParachuteGlide-v0``'s observation) to a
  batch of actions (n, 2) in [-1, 1]. On Dask it is pickled to the workers. A stateful callable
  sees the chunk's drops from their first step to the end of the slowest.

This module imports nothing from :mod:`agents` (the layer above it): the controllers that live
there reach it through the factory protocol.

A chunk flies its drops on the env's task kernel (:class:`parachute_env.envs.task.GlideTask`): one
compiled step for the whole chunk and one controller call per control step of ``CONTROL_DT``. Each
drop's inputs go straight into the kernel arrays (start state, wind parameters, C_Nalpha), with no
per-drop objects. A drop ends as the env ends an episode: landed (LANDED), attitude beyond the env's
80 deg limits (SINGULAR), a rate beyond its ``rate_limit`` (DIVERGED), farther than
``POSITION_LIMIT`` (DIVERGED) or still airborne at the inputs' ``max_time`` (TIMEOUT). These are the
env's limits, stricter than the uncontrolled ``descend``'s (89 deg, no rate limit): a steered and an
uncontrolled footprint count failures differently, and say so in their counts.

Targets and misses
------------------
Misses are measured from a fixed ``target`` (x1, y1). By default it is the *nominal drift point*
(:func:`nominal_target`): where the wind alone carries the nominal drop (theta0 = 0, the mean drop
point, the mean wind), i.e. where the steady glide lands less the glide's own run along +x1. It is
the centre of the region a steered parachute can reach (the env draws its targets around the same
point), the target a controller can hit from every drop; an uncontrolled parachute, which glides
straight on, misses it by about the glide run, z_ground tan(alpha0).

Precision
---------
:class:`MissSummary` gives CEP50, CEP90 and the 99th-percentile miss of the landed drops (failed
drops are counted apart, never in the quantiles), each with a distribution-free confidence interval
from order statistics: for the q-quantile of n misses the interval runs from the j-th to the k-th
smallest, with j, k the binomial(n, q) quantiles (1 - c)/2 and (1 + c)/2 (+1), which covers the
true quantile with probability at least c whatever the law of the misses. In streaming mode the
misses are a histogram of ``MISS_BINS`` bins over [0, r_max], and every order statistic, hence every
estimate and bound, is read at its bin's edge within ``resolution`` (one bin width; a bound beyond
r_max is inf).
"""

from __future__ import annotations

import contextlib
import dataclasses
import math
import pathlib
from typing import Callable, Protocol, runtime_checkable

import numpy as np
from scipy import stats

from parachute_env.dynamics import X1, Y1, Z1, initial_state
from parachute_env.envs.task import ATTITUDE, DEFAULT_CONFIG, DIVERGED, LANDED, OUT_OF_BOUNDS, GlideTask, make_config
from parachute_env.guidance import GuidanceController
from parachute_env.results import Result
from parachute_env.simulate import Status, descend
from parachute_env.wind import AltitudePeriodicWind

from .beta import BetaLaw
from .footprint.inputs import Fixed, Uniform

__all__ = ["CONTROLLERS", "CONTROL_DT", "POSITION_LIMIT", "MISS_BINS", "ControllerFactory", "GuidanceFactory", "MissSummary",
           "controller_names", "implied_config", "nominal_target", "quantile_ci", "miss_summary",
           "histogram_miss_summary", "register_controller", "register_policy_loader"]

#: The controllers named by a string: "guidance" is built in; importing :mod:`agents` registers the others.
CONTROLLERS = ("guidance", "planner", "predictor")
#: Control interval of a steered drop (the env's).
CONTROL_DT = 0.5
#: A steered drop farther than this from the target along an axis counts as DIVERGED (L).
POSITION_LIMIT = 1.0e5
#: Bins of the streaming miss histogram.
MISS_BINS = 20_000
#: The quantiles reported, with their names.
QUANTILES = (("cep50", 0.5), ("cep90", 0.9), ("p99", 0.99))
_WIND_FIELDS = ("wind_mean", "wind_amplitude", "wind_omega", "wind_phase")


def _dist_mean(dist) -> float:
    return float(dist.mean)  # a field (Normal) or a property (Fixed, Uniform, BetaLaw)


def implied_config(inputs) -> tuple[dict, list[str]]:
    """The env config (``make_config``-valid) whose drops the footprint's ``inputs`` fly, and the
    config keys no env config can express for these inputs (a random wind mean or C_Nalpha, a
    theta0 law other than the env's beta law): a policy trained on an env differs there for sure."""
    loose: list[str] = []
    cfg: dict = {"z_ground": inputs.z_ground, "substep_dt": inputs.dt, "control_dt": CONTROL_DT,
                 "position_limit": POSITION_LIMIT, "target_reachable": False,
                 "max_episode_steps": max(1, math.ceil(inputs.resolved_max_time / CONTROL_DT))}
    if isinstance(inputs.CNalpha, Fixed):
        cfg["params"] = inputs.params.replace(CNalpha=inputs.CNalpha.value)
    else:
        cfg["params"] = inputs.params.replace(CNalpha=_dist_mean(inputs.CNalpha))
        loose.append("params")
    th = inputs.theta0
    lo, hi = (th.lo, th.hi) if isinstance(th, BetaLaw) else (th.value, th.value) if isinstance(th, Fixed) else th.support
    if max(abs(lo), abs(hi)) >= DEFAULT_CONFIG["theta_limit"]:
        loose.append("theta0_range")  # starts beyond the env's attitude limit (they fail at once)
    else:
        cfg["theta0_range"] = (lo, hi)
    if isinstance(th, BetaLaw):
        cfg.update(beta_a=th.a, beta_b=th.b)
    elif not isinstance(th, Fixed):
        loose.append("beta_a")
    mean, amp, omega, phase = (getattr(inputs, f) for f in _WIND_FIELDS)
    if not isinstance(mean, Fixed):
        loose.append("wind")
    # A randomised field keeps the default law's value in the base wind, as the env's presets do
    # (their ranges replace it per episode), so that the same laws compare equal.
    base = AltitudePeriodicWind()
    fixed = [d.value if isinstance(d, Fixed) else getattr(base, f.removeprefix("wind_"))
             for f, d in zip(_WIND_FIELDS, (mean, amp, omega, phase))]
    if isinstance(amp, Fixed) and fixed[0] == 0.0 and fixed[1] == 0.0:
        cfg["wind"] = None
    else:
        cfg["wind"] = AltitudePeriodicWind(*fixed)
        for key, d in (("wind_amplitude_range", amp), ("wind_omega_range", omega), ("wind_phase_range", phase)):
            if isinstance(d, Uniform):
                cfg[key] = (d.lo, d.hi)
            elif not isinstance(d, Fixed):
                loose.append(key)
    return cfg, loose


def nominal_target(inputs) -> tuple[float, float]:
    """The default target: where the steady glide (theta0 = 0) from the mean drop point lands in
    the mean wind (each wind input at its mean), with the mean C_Nalpha, less the glide's own run
    (z_ground - z1(0)) tan(alpha0) along +x1: the wind drift of the nominal drop."""
    means = {f: _dist_mean(getattr(inputs, f)) for f in ("x0", "y0", "CNalpha", *_WIND_FIELDS)}
    x0 = initial_state(np.zeros(1), inputs.params)
    x0[:, X1] += means["x0"]
    x0[:, Y1] += means["y0"]
    wind = AltitudePeriodicWind(*(means[f] for f in _WIND_FIELDS))
    d = descend(x0, inputs.params.replace(CNalpha=means["CNalpha"]), wind, z_ground=inputs.z_ground, dt=inputs.dt,
                max_time=inputs.resolved_max_time)
    if not d.ok[0]:
        raise ValueError(f"the nominal drop ({Status(d.status[0]).name}) does not land: give target=(x, y)")
    run = (inputs.z_ground - x0[0, Z1]) * inputs.params.glide_ratio
    return float(d.x_land[0, X1] - run), float(d.x_land[0, Y1])


@runtime_checkable
class ControllerFactory(Protocol):
    """What builds a footprint's controller on a worker: a picklable object with a ``name`` (how the
    footprint names its controller) and ``build(config, seed)``, which returns the controller of one
    chunk: a callable from observations (n, 14) to actions (n, 2) in [-1, 1], optionally with a
    ``bind(env)`` method (a controller that reads the true state; it is bound to the chunk's task).
    ``config`` is the chunk's full env config (:func:`implied_config`, validated), ``seed`` the
    chunk's :class:`numpy.random.SeedSequence` (the chunk's draws use it itself: a controller that
    samples takes a child of it).

    Optional members, read with ``getattr``: ``check(inputs, allow_config_mismatch)``, run once on
    the client before any chunk flies (ValueError where the controller cannot fly these inputs),
    and ``flying()``, a context manager each chunk's flight runs in (say, torch on one thread)."""

    name: str

    def build(self, config: dict, seed: np.random.SeedSequence) -> Callable[[np.ndarray], np.ndarray]: ...


@dataclasses.dataclass(frozen=True)
class GuidanceFactory:
    """The built-in ``"guidance"``: the guidance baseline of the chunk's config (a :class:`ControllerFactory`)."""

    name: str = "guidance"

    def build(self, config: dict, seed: np.random.SeedSequence) -> GuidanceController:
        return GuidanceController(config)


_REGISTRY: dict[str, ControllerFactory] = {"guidance": GuidanceFactory()}
_POLICY_LOADER: list = []  # the registered loader of policy folders (at most one)


def register_controller(name: str, factory: ControllerFactory) -> None:
    """Make ``landing_footprint(controller=name)`` fly what ``factory`` (a :class:`ControllerFactory`)
    builds. :mod:`agents` registers ``"planner"`` and ``"predictor"`` when it is imported; registering
    a name again replaces its factory."""
    if not isinstance(name, str) or not name:
        raise ValueError(f"a controller's name must be a non-empty string, got {name!r}")
    if not isinstance(factory, ControllerFactory):
        raise TypeError(f"factory must be a ControllerFactory (a name and build(config, seed)), got {factory!r}")
    _REGISTRY[name] = factory


def register_policy_loader(loader: Callable[[str | pathlib.Path], ControllerFactory]) -> None:
    """Make ``landing_footprint(controller=FOLDER)`` fly the policy folder FOLDER: ``loader(FOLDER)``
    returns its :class:`ControllerFactory` (ValueError for a folder that is no policy). :mod:`agents`
    registers :func:`agents.steering.footprint_controller`."""
    if not callable(loader):
        raise TypeError(f"loader must be a callable from a folder to a ControllerFactory, got {loader!r}")
    _POLICY_LOADER[:] = [loader]


def controller_names() -> tuple[str, ...]:
    """The controller names :func:`stochastic.footprint.landing_footprint` knows now."""
    return tuple(_REGISTRY)


def check_controller(controller, inputs, allow_config_mismatch: bool):
    """``controller`` as a picklable spec for the workers (None, a :class:`ControllerFactory` or a
    callable); a factory's ``check`` runs here, on the client (a policy folder: it must exist and,
    unless allowed, have been trained on the task the inputs imply)."""
    if controller is None:
        return None
    what = f"controller must be None, one of {controller_names()}, a policy folder, a ControllerFactory or a callable"
    if isinstance(controller, str) and controller in _REGISTRY:
        controller = _REGISTRY[controller]
    elif isinstance(controller, str) and controller in CONTROLLERS:
        raise ValueError(f"controller {controller!r} is implemented in the agents package: import agents first (it "
                         f"registers {', '.join(repr(c) for c in CONTROLLERS[1:])} and policy folders), or pass "
                         f"agents.steering.footprint_controller({controller!r})")
    elif isinstance(controller, str) and controller.startswith("lean:"):
        raise ValueError(f"controller {controller!r}: the lean planner was a research device, removed in this release")
    elif isinstance(controller, (str, pathlib.Path)):
        if not _POLICY_LOADER:
            if (pathlib.Path(controller) / "model.zip").is_file():
                raise ValueError(f"controller {str(controller)!r} is a policy folder: import agents first (it "
                                 "registers the policy loader), or pass agents.steering.footprint_controller(folder)")
            raise ValueError(f"{what}; {str(controller)!r} is none of them")
        controller = _POLICY_LOADER[0](controller)
    if isinstance(controller, ControllerFactory):
        check = getattr(controller, "check", None)
        if check is not None:
            check(inputs, allow_config_mismatch)
        return controller
    if callable(controller):
        return controller
    raise ValueError(f"{what}, got {controller!r}")


def spec_name(spec) -> str:
    """How a footprint names the controller of a checked spec."""
    if spec is None:
        return "none"
    if isinstance(spec, ControllerFactory):
        return spec.name
    return getattr(spec, "__name__", type(spec).__name__)


def _make_controller(spec, cfg: dict, seed: np.random.SeedSequence):
    if isinstance(spec, str) and spec in _REGISTRY:  # a name, given to fly_chunk directly
        spec = _REGISTRY[spec]
    if isinstance(spec, ControllerFactory):
        return spec.build(cfg, seed), spec.name
    return spec, spec_name(spec)


class _Bound:
    """What OraclePlanner.bind reads: an env with ``_task`` and ``config``."""

    def __init__(self, task):
        self._task = task
        self.config = task.cfg
        self.unwrapped = self


def fly_chunk(index: int, inputs, drawn: dict, spec, target, seed: np.random.SeedSequence):
    """Fly the drops ``drawn`` (FootprintInputs.draw) under the controller ``spec`` toward ``target``;
    returns (x, y, status) with NaN positions where a drop did not land."""
    cfg = make_config(implied_config(inputs)[0])
    n = drawn["theta0"].size
    task = GlideTask(cfg, n)
    X = initial_state(drawn["theta0"], inputs.params)
    X[:, X1] += drawn["x0"]
    X[:, Y1] += drawn["y0"]
    task.X[:] = X
    task.max_abs_theta[:] = np.abs(drawn["theta0"])
    task.target[:] = target
    task.set_rows(slice(None), params=inputs.params_batch(drawn), wind=inputs.wind_batch(drawn))
    task.dist[:] = np.hypot(task.X[:, X1] - target[0], task.X[:, Y1] - target[1])
    controller, name = _make_controller(spec, cfg, seed)
    if hasattr(controller, "bind"):
        controller.bind(_Bound(task))

    def checked(obs):
        a = controller(obs)
        arr = np.asarray(a)
        if arr.shape != (n, 2) or arr.dtype.kind not in "biuf" or not np.isfinite(arr).all():
            what = f"shape {arr.shape}, dtype {arr.dtype}" if arr.shape != (n, 2) or arr.dtype.kind not in "biuf" \
                else f"{int((~np.isfinite(arr)).sum())} non-finite values"
            raise ValueError(f"controller {name!r} returned {what} in chunk {index} (expected finite actions of "
                             f"shape ({n}, 2))")
        return arr.astype(np.float64)

    flying = getattr(spec, "flying", None)
    with (contextlib.nullcontext() if flying is None else flying()):
        reason, point, _, _ = task.fly(checked, cfg["max_episode_steps"])
    status = np.full(n, int(Status.TIMEOUT), dtype=np.int8)
    status[reason == LANDED] = int(Status.LANDED)
    status[reason == ATTITUDE] = int(Status.SINGULAR)
    status[(reason == DIVERGED) | (reason == OUT_OF_BOUNDS)] = int(Status.DIVERGED)
    landed = reason == LANDED
    x = np.where(landed, point[:, 0], np.nan)
    y = np.where(landed, point[:, 1], np.nan)
    return x, y, status


# --- miss statistics -------------------------------------------------------------------------------

def _ranks(n: int, q: float, confidence: float) -> tuple[int, int]:
    """1-based ranks (j, k) of the order statistics bounding the q-quantile of n draws with
    coverage >= confidence (k = n + 1 or j = 0: the bound is beyond the sample)."""
    lo = int(stats.binom.ppf((1.0 - confidence) / 2.0, n, q))
    hi = int(stats.binom.ppf((1.0 + confidence) / 2.0, n, q)) + 1
    return lo, hi


def quantile_ci(sorted_values: np.ndarray, q: float, confidence: float = 0.95) -> tuple[float, float, float]:
    """(estimate, low, high) of the q-quantile of a sorted sample: ``np.quantile``'s estimate and the
    distribution-free order-statistic interval (see the module). Bounds beyond the sample are
    -inf / inf."""
    v = np.asarray(sorted_values, dtype=float)
    n = v.size
    if n == 0:
        return math.nan, math.nan, math.nan
    j, k = _ranks(n, q, confidence)
    low = v[j - 1] if j >= 1 else -math.inf
    high = v[k - 1] if k <= n else math.inf
    return float(np.quantile(v, q)), float(low), float(high)


@dataclasses.dataclass(frozen=True)
class MissSummary(Result):
    """Misses of the landed drops from ``target`` (L): CEP50, CEP90 and the 99th percentile, each
    with its ``confidence`` interval (order statistics; see the module). ``n_failed`` drops did not
    land and are in no quantile. ``resolution``: 0 from the samples, the bin width in streaming."""

    target: tuple[float, float]
    n_landed: int
    n_failed: int
    cep50: float
    cep90: float
    p99: float
    cep50_ci: tuple[float, float]
    cep90_ci: tuple[float, float]
    p99_ci: tuple[float, float]
    confidence: float
    resolution: float
    method: str = "order statistics"

    def to_dict(self) -> dict:
        """One flat row of plain numbers (JSON- and CSV-ready), the miss quantiles as ``miss_cep50``..."""
        out = {"target_x": self.target[0], "target_y": self.target[1], "n_landed": self.n_landed,
               "n_failed": self.n_failed, "confidence": self.confidence, "resolution": self.resolution,
               "method": self.method}
        for name, _ in QUANTILES:
            out[f"miss_{name}"] = getattr(self, name)
            lo, hi = getattr(self, f"{name}_ci")
            out[f"miss_{name}_lo"], out[f"miss_{name}_hi"] = lo, hi
        return out

    def as_dict(self) -> dict:
        """:meth:`to_dict` (the name before the one convention)."""
        return self.to_dict()


def miss_summary(x: np.ndarray, y: np.ndarray, ok: np.ndarray, target, confidence: float = 0.95) -> MissSummary:
    """:class:`MissSummary` of landings (x, y) (``ok``: landed) from the samples."""
    r = np.sort(np.hypot(x[ok] - target[0], y[ok] - target[1]))
    fields = {}
    for name, q in QUANTILES:
        est, lo, hi = quantile_ci(r, q, confidence)
        fields[name], fields[f"{name}_ci"] = est, (lo, hi)
    return MissSummary(target=(float(target[0]), float(target[1])), n_landed=int(r.size),
                       n_failed=int(np.count_nonzero(~ok)), confidence=confidence, resolution=0.0, **fields)


def histogram_miss_summary(counts: np.ndarray, r_max: float, outside: int, n_failed: int, target,
                           confidence: float = 0.95) -> MissSummary:
    """:class:`MissSummary` from a miss histogram: ``counts`` on len(counts) equal bins over
    [0, r_max], ``outside`` landings beyond r_max (treated as infinitely far). Each estimate is within half a bin width of the samples' own;
each interval holds the samples' own interval; ``resolution`` is the bin width."""
    counts = np.asarray(counts, dtype=np.int64)
    n = int(counts.sum()) + int(outside)
    width = r_max / counts.size
    cum = np.cumsum(counts)

    def order_stat(j: int, where: float) -> float:
        """The j-th smallest miss (1-based) read in its bin at ``where`` (0: lower edge, 1: upper)."""
        if j < 1:
            return -math.inf
        if j > cum[-1]:
            return math.inf
        return (float(np.searchsorted(cum, j)) + where) * width

    fields = {}
    for name, q in QUANTILES:
        if n == 0:
            fields[name], fields[f"{name}_ci"] = math.nan, (math.nan, math.nan)
            continue
        j, k = _ranks(n, q, confidence)
        # np.quantile's linear interpolation between two order statistics, each at its bin centre.
        pos = q * (n - 1) + 1
        below, above = order_stat(math.floor(pos), 0.5), order_stat(math.ceil(pos), 0.5)
        frac = pos - math.floor(pos)
        fields[name] = below if frac == 0.0 or below == above else below + frac * (above - below)
        fields[f"{name}_ci"] = (order_stat(j, 0.0), order_stat(k, 1.0))
    return MissSummary(target=(float(target[0]), float(target[1])), n_landed=n, n_failed=int(n_failed),
                       confidence=confidence, resolution=width, **fields)


def miss_histogram(x: np.ndarray, y: np.ndarray, target, r_max: float, bins: int = MISS_BINS) -> tuple[np.ndarray, int]:
    """Counts of the misses of finite landings on ``bins`` bins over [0, r_max], and how many fell beyond."""
    r = np.hypot(x - target[0], y - target[1])
    r = r[np.isfinite(r)]
    counts, _ = np.histogram(r, bins=bins, range=(0.0, r_max))
    outside = int(np.count_nonzero(r > r_max))
    return counts.astype(np.int64), outside

