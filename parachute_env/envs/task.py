"""The steering task behind ParachuteGlide-v0, written once for a batch of n parachutes.

The single environment runs it with n = 1 and the native vector environment with n = num_envs, so
the two share every line of the start, physics, observation, reward and termination logic.
Planners and ensembles (:mod:`agents.planner`, :mod:`stochastic.steered`) fly a
:class:`GlideTask` directly, on a config from :func:`make_config`; :func:`task_differences` says
in which keys two configs are different tasks. The termination reason codes (``LANDED``,
``ATTITUDE``, ``DIVERGED``, ``OUT_OF_BOUNDS``, ``TIME_LIMIT``, ``RUNNING``) index :data:`REASONS`;
they are defined with the compiled rules that return them (:mod:`parachute_env.envs._task_kernels`).
"""

from __future__ import annotations

import dataclasses
import math
from typing import Any

import numpy as np

from .. import _kernels
from ..dynamics import THETA, X1, Y1, Z1, U, initial_state
from ..guidance import GuidanceController
from ..params import FIELDS, GlideParams, ParamsBatch
from ..simulate import NO_ACTUATOR, NO_GUSTS, SERIAL_BELOW, Status, _params_rows, _WindBatch, advance, descend
from ..turbulence import node_slopes
from ..validate import finite_real
from ..wind import MAX_PHASE, N_WIND_PARAMS, SHEAR as _FORECAST_SHEAR, ShearWind, WindBatch, kernel_row, kernel_spec
from . import _probe_kernels as _pk
from . import _sensor_kernels as _sk
from . import _task_kernels as _tk
from .config import FORECAST_FIELDS, PARAM_RANGE_FIELDS, DEFAULT_CONFIG, REWARD_KEYS, REWARD_MODES, env_config, make_config, task_differences
from ._task_kernels import ATTITUDE, DIVERGED, LANDED, OUT_OF_BOUNDS, REASONS, RUNNING, TIME_LIMIT

__all__ = ["GlideTask", "StepResult", "TRUTH_KEYS", "DEFAULT_CONFIG", "REWARD_KEYS", "REWARD_MODES", "make_config", "env_config",
           "task_differences", "check_seed", "check_actions", "observation_bounds", "OBS_NAMES", "N_OBS",
           "INFO_KEYS", "REASONS", "LANDED", "ATTITUDE", "DIVERGED", "OUT_OF_BOUNDS", "TIME_LIMIT", "RUNNING",
           "SUCCESS_RADIUS", "WIND_OBS_CLIP", "MAX_DRAWS", "check_starts", "FORECAST_KEYS", "forecast_of"]

OBS_NAMES = ("theta", "phi", "sin_psi", "cos_psi", "u", "v", "w", "p", "q",
             "dx_target", "dy_target", "height", "wind", "wind_dz")
N_OBS = len(OBS_NAMES)
#: Observed wind speed and shear are clipped to this (the shear law's gradient is unbounded at the ground).
WIND_OBS_CLIP = 20.0

#: An episode is a success (``info["is_success"]``) when it lands within this distance of the target (L).
SUCCESS_RADIUS = 0.5
#: How many times a refused start is drawn again before reset gives up (GlideTask.reset).
MAX_DRAWS = 1000
#: How many trial starts an env draws when it is built (check_starts), and the fraction of them
#: the rules may refuse: above it the config is refused (a reset would risk MAX_DRAWS refusals in a
#: row: TRIAL_REFUSED ** MAX_DRAWS is 2e-46 per parachute at the bound, and a config whose true
#: refusal rate is 0.97, which 64 trials would put above the bound but for a 4-sigma chance, 6e-14).
TRIAL_STARTS, TRIAL_REFUSED = 64, 0.9
#: Starts drawn ahead (:meth:`GlideTask._look_ahead`): about this many per batch, and at most this
#: many episodes ahead of one parachute.
AHEAD_ROWS, AHEAD_DEPTH = 32, 32
#: :meth:`GlideTask.set_rows`' default: leave that part of the rows as it is.
_KEEP = object()
#: A row of ``GlideTask._wind_objects`` whose wind was given as a WindBatch: its object is rebuilt
#: from the kernel row when :attr:`GlideTask.winds` is read.
_FROM_ARRAYS = object()

#: The keys of every ``info`` the envs return (reset and step alike), in this order.
INFO_KEYS = ("distance", "landing_point", "miss_distance", "flight_time", "max_abs_theta", "control_effort",
             "termination_reason", "is_success")
#: The key a told wind forecast (``config["wind_forecast_error"]`` or ``["wind_direction_range"]``)
#: adds to every info, after INFO_KEYS.
FORECAST_KEYS = ("wind_forecast",)
#: The keys ``config["info_truth"]`` adds to every info, after INFO_KEYS (and FORECAST_KEYS).
TRUTH_KEYS = ("true_params", "true_state", "true_obs", "true_wind")
#: The columns of a forecast row's formula parameters that each config["wind_forecast_error"]
#: field perturbs (column 5 is the direction).
_FORECAST_COLUMNS = {"mean": 1, "amplitude": 2, "omega": 3, "phase": 4, "scale": 1, "x_gradient": 2, "direction": 5}


def probe_config(cfg: dict) -> dict:
    """The config the target probes of task config ``cfg`` fly: the nominal world (exact sensors,
    no gusts, an ideal actuator, the nominal parachute, the wind along its row's direction), no
    probes of its own."""
    return {**cfg, "target_reachable": False, "sensor_noise": None, "info_truth": False, "turbulence": None,
            "actuator": None, "params_ranges": None, "wind_columns": "true", "wind_direction_range": None,
            "wind_forecast_error": None}


def _child_stream(rng: np.random.Generator, which: int = 0) -> np.random.Generator:
    """A generator of its own for an episode's sensor noise, spawned from the episode's generator
    without drawing from it (its start draws are unchanged): each reset spawns the next child. A
    generator without a seed sequence to spawn from (one built from a raw state) seeds the child
    from a copy of itself, which leaves the original untouched too; ``which`` (0: the hidden
    parameters' and sensors' stream, 2: the forecast error's) keeps such children apart."""
    try:
        return rng.spawn(1)[0]
    except (TypeError, ValueError, AttributeError):
        import copy
        return np.random.default_rng(copy.deepcopy(rng).integers(2 ** 63, size=which + 1)[which])


def forecast_of(config: dict | None = None) -> np.ndarray:
    """The forecast without error of ``config``'s nominal wind (``config["wind"]``, default
    DEFAULT_CONFIG's) as a kernel row, float64 (6,): code, the four formula parameters, direction
    (:func:`parachute_env.wind.kernel_row`; the layout of ``info["wind_forecast"]``; calm air is
    zeros). Per-episode draws (``wind_direction_range``, ``wind_omega_range``, ...) are not in it:
    each episode's own forecast is in its info. ValueError for a custom wind (no kernel row).

    >>> forecast_of({"wind": None}).tolist()
    [0.0, 0.0, 0.0, 0.0, 0.0, 0.0]
    """
    wind = (config or {}).get("wind", DEFAULT_CONFIG["wind"])
    try:
        return kernel_row(wind)
    except ValueError as exc:
        raise ValueError(f"forecast_of: config['wind']: {exc}") from None


def _sensor_columns(noise: dict | None) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """config['sensor_noise'] as per-column stds (N_OBS,: column 2 is psi's, 3 unused), the
    position bias's per-step stds (2,) and the GNSS ground velocity's stds (2,)."""
    sigma, bias, gnss = np.zeros(N_OBS), np.zeros(2), np.zeros(2)
    for group, cols in (("attitude", [0, 1, 2]), ("air_velocity", [4, 5, 6]), ("rates", [7, 8]),
                        ("position", [9, 10]), ("height", [11]), ("wind", [12, 13])):
        if noise and group in noise:
            sigma[cols] = noise[group]
    if noise and "position_bias" in noise:
        bias[:] = noise["position_bias"]
    if noise and "ground_velocity" in noise:
        gnss[:] = noise["ground_velocity"]
    return sigma, bias, gnss

def check_starts(cfg: dict, owner: str) -> None:
    """Refuse, when an env is built, a config whose resets would fail: one that can produce no valid
    start without ``options`` (a fixed wind in which the steady glide does not land, so that no
    target can be drawn; a rate limit below every start), or whose draws are refused so often
    that a reset, an autoreset inside ``step`` included, could meet :data:`MAX_DRAWS` refusals in a
    row. Draws :data:`TRIAL_STARTS` trial starts from a fixed seed (no target probes) and raises
    ValueError naming the culprit, as ``owner``."""
    trial = GlideTask(cfg, TRIAL_STARTS)
    trial.probe_targets = False
    rng = np.random.default_rng(0)
    idx = np.arange(TRIAL_STARTS)
    try:
        refused, cause = trial._start(idx, [rng] * TRIAL_STARTS, [None] * TRIAL_STARTS)
    except ValueError as exc:
        raise ValueError(f"{owner}: this config can produce no valid start without reset options (every "
                         f"autoreset draws one): {exc}") from None
    if refused.mean() > TRIAL_REFUSED:
        raise ValueError(f"{owner}: {int(refused.sum())} of {TRIAL_STARTS} trial starts of this config were refused "
                         f"(the last: {cause}); a reset could fail {MAX_DRAWS} draws in a row: narrow the "
                         "config's ranges")


def check_seed(name: str, seed) -> None:
    """A seed is None or a whole number >= 0 (an int or numpy integer; not a bool or a float,
    which numpy and Gymnasium would otherwise accept or round silently)."""
    if seed is None:
        return
    if isinstance(seed, bool) or not isinstance(seed, (int, np.integer)) or seed < 0:
        raise ValueError(f"{name} must be None or an integer >= 0, got {seed!r}")


def check_actions(actions, shape: tuple, name: str = "action") -> np.ndarray:
    """Actions as float64 of ``shape``; ValueError for another shape, a complex, non-numeric or
    non-finite value (instead of numpy's silent cast of a complex action to its real part)."""
    raw = np.asarray(actions)
    if raw.dtype.kind not in "biuf":
        raise ValueError(f"{name} must be real numbers, got dtype {raw.dtype}")
    a = raw.astype(np.float64)
    if a.shape != shape:
        raise ValueError(f"{name} must have shape {shape}, got {a.shape}")
    if not np.isfinite(a).all():
        raise ValueError(f"{name} must be finite, got {actions!r}")
    return a


def observation_bounds(cfg: dict) -> tuple[np.ndarray, np.ndarray]:
    """Finite bounds of the observation Box, in OBS_NAMES order."""
    r, pos, zg = cfg["rate_limit"], cfg["position_limit"], cfg["z_ground"]
    margin = cfg["control_dt"] * (math.sqrt(3.0) * 2.0 * r + 2.0 * WIND_OBS_CLIP)
    high = np.array([math.pi / 2, math.pi / 2, 1, 1, r, r, r, r, r, pos + margin, pos + margin,
                     zg + pos + margin, WIND_OBS_CLIP, WIND_OBS_CLIP], dtype=np.float64)
    if not (high < np.finfo(np.float32).max).all():
        raise ValueError(f"config['rate_limit'] = {r}, config['position_limit'] = {pos} and config['z_ground'] = {zg} "
                         "must keep the observation bounds within float32 range")
    high = high.astype(np.float32)
    low = -high
    low[11] = -1.0
    if cfg.get("wind_columns") == "none":  # no wind information: the columns are 0
        low[12:14] = high[12:14] = 0.0
    return low, high


@dataclasses.dataclass
class StepResult:
    """What :meth:`GlideTask.step` returns for its n parachutes (copies, safe to keep)."""

    obs: np.ndarray  # (n, N_OBS) float32
    reward: np.ndarray
    terminated: np.ndarray
    reason: np.ndarray  # RUNNING or an index into REASONS


class GlideTask:
    """State and rules of n parachutes steering toward their targets.

    ``cfg`` is a validated config (:func:`make_config`); the state lives in plain arrays, one row
    per parachute: ``X`` (n, 11) and ``T`` (n,) the state and clock, ``target`` (n, 2), ``P`` (n, 8)
    the model parameters (:meth:`GlideParams.as_array` rows), and the wind in the kernels' layout,
    ``codes`` (n,) and ``wp`` (n, 5: the formula's four parameters and the direction), where ``compilable`` (calm air and the built-in winds; any
    other callable runs on the numpy path); :attr:`winds` gives each row's wind as an object.
    Write the state arrays freely; change the model parameters and the winds of some rows with
    :meth:`set_rows` only, which keeps ``P``, ``codes``, ``wp``, ``compilable`` and :attr:`winds`
    consistent. :meth:`reset` draws starts, :meth:`step` advances one control interval,
    :meth:`fly` runs a controller to the end.
    """

    def __init__(self, cfg: dict, n: int):
        self.cfg = cfg
        self.n = n
        self.params: GlideParams = cfg["params"]
        self.P = np.ascontiguousarray(np.tile(self.params.as_array(), (n, 1)))  # the kernels' per-trajectory rows
        self.n_sub = int(round(cfg["control_dt"] / cfg["substep_dt"]))
        self.reach = cfg["z_ground"] * self.params.glide_ratio  # reward length scale
        self.X = np.zeros((n, 11))
        self.T = np.zeros(n)
        self.target = np.zeros((n, 2))
        self.dist = np.zeros(n)
        self.max_abs_theta = np.zeros(n)
        self.effort = np.zeros(n)
        self._wind_objects: list = [None] * n  # what set_rows got per row, or _FROM_ARRAYS
        self._winds: list | None = [None] * n  # the objects of every row, built when first read
        self.codes = np.zeros(n, dtype=np.int64)
        self.wp = np.zeros((n, N_WIND_PARAMS))
        self.compilable = np.ones(n, dtype=bool)
        self._all_compilable = True
        # Preallocated kernel outputs.
        self._X_out = np.empty((n, 11))
        self._T_out = np.empty(n)
        self._status = np.empty(n, dtype=np.int8)
        self._wind_vals = np.empty((n, 4))
        self._step_kernel = _tk.step_all_serial if n < SERIAL_BELOW else _tk.step_all
        self._control = np.zeros((n, 2))
        self._reward = np.zeros(n)
        self._reason = np.full(n, RUNNING, dtype=np.int64)
        self._obs = np.zeros((n, N_OBS), dtype=np.float32)
        self.C = np.zeros(_tk.N_CONSTANTS)
        self.C[_tk.LANDING_REWARD] = float(cfg["reward"] == "landing")
        self.C[_tk.AUTHORITY] = cfg["control_authority"]
        self.C[_tk.CONTROL_DT] = cfg["control_dt"]
        self.C[_tk.EFFORT_COST] = cfg["effort_cost"]
        self.C[_tk.FAILURE_PENALTY] = cfg["failure_penalty"]
        self.C[_tk.MISS_SCALE] = cfg["miss_scale"]
        self.C[_tk.REACH] = self.reach
        self.C[_tk.POSITION_LIMIT] = cfg["position_limit"]
        self.C[_tk.Z_GROUND] = cfg["z_ground"]
        self.C[_tk.WIND_CLIP] = WIND_OBS_CLIP
        _, high = observation_bounds(cfg)
        self.C[_tk.POS_BOUND] = high[9]
        self.C[_tk.H_BOUND] = high[11]
        self._drift_cache: dict = {}
        self._probes: dict[int, GlideTask] = {}
        # Starts drawn ahead (_look_ahead): where a reset's drift descent cannot be cached (a wind
        # drawn per episode). Per row: the queue of its next starts, and the generator it was last
        # reset with.
        randomised = any(cfg.get(k) is not None for k in ("wind_omega_range", "wind_amplitude_range",
                                                             "wind_phase_range", "wind_direction_range"))
        self._ahead = randomised
        #: Probes flown step by step (config["target_probe"] "numpy") fly on the step kernel of their
        #: batch's size: those drawn ahead on the serial one, taken by resets that would fly theirs on it.
        self._numpy_probes = cfg["target_reachable"] and cfg["target_probe"] == "numpy"
        self._serial_probes = False
        self._queue: dict[int, list] = {}
        self._row_rngs: list = [None] * n
        self._resets = np.zeros(n, dtype=np.int64)  # resets of each row (with starts drawn ahead)
        self._queued = np.zeros(n, dtype=np.int64)  # starts in each row's queue
        self._eligible = np.zeros(n, dtype=bool)  # whether its generator is a PCG64 (one to copy)
        self._scratch: dict[int, GlideTask] = {}
        self._chain_rngs: list = []
        #: With ``target_reachable``, whether a start probes its target's reachability (one descent
        #: of the guidance law per reset). A caller that reads only the first episode of each
        #: parachute (:func:`agents.evaluation.evaluate`) turns it off after the first reset: the
        #: starts an autoreset draws after that are then not moved into the reachable set.
        self.probe_targets = True
        # The uncertain world (config["params_ranges"], ["sensor_noise"], ["info_truth"],
        # ["wind_columns"], ["wind_direction_range"], ["wind_forecast_error"]; all off by default).
        self._ranges = cfg.get("params_ranges")
        self._truth = bool(cfg.get("info_truth", False))
        self._init_sensors(cfg)
        # Turbulence (config["turbulence"]): each row's gust table over the longest episode, G the
        # gusts and M the spacing times their node slopes (the kernels' layout); no nodes: none.
        self._turb = cfg.get("turbulence")
        self.G, self.M, self.gh = NO_GUSTS, NO_GUSTS, 1.0
        if self._turb:
            self.gh = self._turb["spacing"]
            K = int(math.ceil(cfg["max_episode_steps"] * cfg["control_dt"] / self.gh)) + 2
            self.G = np.zeros((n, K, 3))
            self.M = np.zeros((n, K, 3))
        # Actuators (config["actuator"]): per row (time constant, rate limit in control units), their
        # outputs, and the last commands a transport delay still holds (newest first).
        act = cfg.get("actuator")
        self._act, self._m = NO_ACTUATOR, NO_ACTUATOR
        self._delay_steps, self._switch = 0, 0
        if act and (act["time_constant"] > 0.0 or act["rate_limit"] < math.inf):
            self._act = np.tile([act["time_constant"], act["rate_limit"] * cfg["control_authority"]], (n, 1))
            self._m = np.zeros((n, 2))
        if act and act["delay"] > 0.0:
            q = int(round(act["delay"] / cfg["substep_dt"]))
            self._delay_steps, self._switch = divmod(q, self.n_sub)
        self._hist = np.zeros((n, self._delay_steps + 2, 2)) if act and act["delay"] > 0.0 else None
        self._prev_control = np.zeros((n, 2))

    def _init_sensors(self, cfg: dict) -> None:
        """The sensor model's state (config["sensor_noise"], ["wind_columns"]) and the told forecast
        (["wind_forecast_error"], ["wind_direction_range"])."""
        n = self.n
        sigma, bias_std, gnss = _sensor_columns(cfg.get("sensor_noise"))
        self._wind_mode = _sk.WIND_COLUMNS.index(cfg.get("wind_columns", "true"))
        if self._wind_mode != _sk.ESTIMATED:
            gnss[:] = 0.0  # read by the estimated wind columns only
        if self._wind_mode == _sk.NONE:
            sigma[12:] = 0.0
        stds = np.concatenate([sigma, bias_std, gnss])
        drawn = np.array([stds[j] != 0.0 for j in _sk.INPUT_STD])  # the noise inputs drawn, in order
        self.noisy = bool(drawn.any())
        #: Whether the observation is a measurement (noise, or wind columns other than the true ones).
        self.measured = self.noisy or self._wind_mode != _sk.TRUE
        self._forecast_error = cfg.get("wind_forecast_error")
        #: Whether every info tells the episode's wind forecast (FORECAST_KEYS).
        self.told = self._forecast_error is not None or cfg.get("wind_direction_range") is not None
        if not (self.measured or self.told):
            return
        #: Per parachute: the position bias, the last wind estimate, the forecast row, ...
        #: (the layout of parachute_env.envs._sensor_kernels); ``forecast`` and ``bias`` are views.
        self._R = np.zeros((n, _sk.N_ROW))
        self._R[:, _sk.FORECAST:_sk.FORECAST + 6] = np.nan
        self.forecast = self._R[:, _sk.FORECAST:_sk.FORECAST + 6]
        self.bias = self._R[:, _sk.BIAS:_sk.BIAS + 2]
        if not self.measured:
            return
        low, high = observation_bounds(cfg)
        cs = np.zeros(_sk.N_CONSTANTS)
        cs[_sk.SIGMA:_sk.SIGMA + N_OBS] = sigma
        cs[_sk.BIAS_STD:_sk.BIAS_STD + 2] = bias_std
        cs[_sk.GNSS_STD:_sk.GNSS_STD + 2] = gnss
        cs[_sk.MODE] = self._wind_mode
        cs[_sk.E_NOMINAL] = self.params.e
        cs[_sk.DRAW] = float(self.noisy)
        cs[_sk.LOW:_sk.LOW + N_OBS] = low
        cs[_sk.HIGH:_sk.HIGH + N_OBS] = high
        cs[_sk.Z_GROUND] = cfg["z_ground"]
        cs[_sk.GUST_SPACING] = cfg["turbulence"]["spacing"] if cfg.get("turbulence") else 1.0
        cs[_sk.DRAW_AT:_sk.DRAW_AT + _sk.N_DRAWS] = np.where(drawn, 1.0, -1.0)
        self._cs = cs
        self._given_wind = False
        #: The last measurement of each parachute (what reset, step and observe return).
        self._meas = np.zeros((n, N_OBS), dtype=np.float32)
        self._all_rows = np.arange(n)
        self._measure_kernel = _sk.measure_serial if n < _sk.PARALLEL_MEASURE_FROM else _sk.measure_parallel
        self._estimating = self._wind_mode == _sk.ESTIMATED
        self._all_streams = not self.noisy  # whether every row has its noise stream (nothing to check)
        self._spent = np.zeros(n, dtype=bool)
        self._gen_list = None  # the generators as a numba typed list (refill), built when needed
        if self.noisy:
            #: Each row's sensor-noise generator: one object per row, set to its episode's child
            #: stream at reset (its bit generator's state), and its block of draws.
            self._noise_rngs: list = [None] * n
            self._has_stream = np.zeros(n, dtype=bool)
            self._Z = np.zeros((n, _sk.BLOCK, _sk.N_DRAWS))
            self._cur = np.zeros(n, dtype=np.int64)
        else:
            self._Z = np.zeros((1, 1, _sk.N_DRAWS))
            self._cur = np.zeros(1, dtype=np.int64)

    def __getstate__(self):
        # The typed list of generators does not pickle: rebuilt from _noise_rngs when next needed.
        state = self.__dict__.copy()
        if "_gen_list" in state:
            state["_gen_list"] = None
        # Starts drawn ahead are a cache: a copy draws its own.
        state.update(_queue={}, _row_rngs=[None] * self.n, _scratch={}, _chain_rngs=[],
                     _queued=np.zeros(self.n, dtype=np.int64), _eligible=np.zeros(self.n, dtype=bool))
        return state

    # --- per-row parameters and winds ----------------------------------------------------------

    def set_rows(self, rows, *, params=_KEEP, wind=_KEEP) -> None:
        """Give parachutes ``rows`` other model parameters and/or winds (a part left out stays as
        it is), keeping the kernel arrays ``P``, ``codes``, ``wp``, the ``compilable`` flags and
        :attr:`winds` consistent: the one way to change them.

        Parameters
        ----------
        rows : index array, boolean mask or slice into the n parachutes (k of them)
        params : GlideParams, None (the default GlideParams), a sequence of k GlideParams, or a
            :class:`parachute_env.params.ParamsBatch` of k (or of 1 for all)
        wind : a wind (any callable of the wind protocol), None (calm air), a sequence of k winds,
            or a :class:`parachute_env.wind.WindBatch` of k (or of 1): arrays straight into the
            kernel's rows, no object per parachute

        >>> from parachute_env.envs.task import GlideTask, make_config
        >>> task = GlideTask(make_config(), 3)
        >>> task.set_rows([0, 2], params=ParamsBatch(CNalpha=[0.5, 0.6]), wind=WindBatch.altitude_periodic(omega=0.3))
        >>> task.P[:, 7].tolist(), task.wp[:, 2].tolist()
        ([0.5, 0.552, 0.6], [0.3, 0.0, 0.3])
        >>> task.winds[2]
        AltitudePeriodicWind(mean=1.0, amplitude=0.1, omega=0.3, phase=0.0)
        """
        try:
            idx = np.arange(self.n)[rows]
        except (IndexError, TypeError, ValueError):
            raise ValueError(f"rows must index the {self.n} parachutes (indices, a mask or a slice), "
                             f"got {rows!r}") from None
        idx = np.atleast_1d(idx)
        k = idx.size
        # Everything is checked before anything is written: a refused argument changes no row.
        P = None if params is _KEEP else _params_rows(params, k)
        if isinstance(wind, WindBatch):
            batch = _WindBatch(wind, k)  # checks the length
            objects = [_FROM_ARRAYS] * k
        elif wind is not _KEEP:
            objects = list(wind) if isinstance(wind, (list, tuple)) else [wind] * k
            if len(objects) != k:
                raise ValueError(f"a sequence of winds must hold one wind per row ({k}), got {len(objects)}")
            specs = {}  # one kernel_spec per distinct object; validates: None or a callable
            for w in objects:
                if id(w) not in specs:
                    specs[id(w)] = kernel_spec(w)
        if P is not None:
            self.P[idx] = P
        if wind is _KEEP:
            return
        if isinstance(wind, WindBatch):
            self.codes[idx], self.wp[idx], self.compilable[idx] = batch.codes, batch.params, True
        else:
            for i, w in zip(idx, objects):
                spec = specs[id(w)]
                self.compilable[i] = spec is not None
                if spec is not None:
                    self.codes[i], self.wp[i] = spec
        for i, w in zip(idx.tolist(), objects):
            self._wind_objects[i] = w
        self._winds = None
        self._all_compilable = bool(self.compilable.all())

    @property
    def winds(self) -> list:
        """Each parachute's wind as an object (None: calm air), a new list: the object given to
        :meth:`set_rows`, or (for a row given as a WindBatch) the built-in wind of its kernel row."""
        if self._winds is None:
            rows = [i for i, w in enumerate(self._wind_objects) if w is _FROM_ARRAYS]
            winds = list(self._wind_objects)
            if rows:
                for i, w in zip(rows, WindBatch(self.codes[rows], self.wp[rows])):
                    winds[i] = w
            self._winds = winds
        return list(self._winds)

    def _params_batch(self) -> ParamsBatch:
        """The rows of ``P`` as a ParamsBatch (the numpy path's parameters)."""
        return ParamsBatch(**dict(zip(FIELDS, self.P.T)))

    # --- starts --------------------------------------------------------------------------------

    def _draw_wind(self, rng: np.random.Generator):
        base, cfg = self.cfg["wind"], self.cfg
        keys = (("wind_omega_range", "omega"), ("wind_amplitude_range", "amplitude"),
                ("wind_phase_range", "phase"), ("wind_direction_range", "direction"))
        if base is None or all(cfg.get(k) is None for k, _ in keys):
            return base
        changes = {}
        for key, field in keys:
            if cfg.get(key) is not None:
                changes[field] = rng.uniform(*cfg[key])
        return dataclasses.replace(base, **changes)

    def reset(self, idx: np.ndarray, rngs: list[np.random.Generator], options: list[dict | None]) -> None:
        """Start parachutes ``idx`` anew; rngs[k] and options[k] belong to idx[k].

        A start that the rules refuse (the steady glide does not land in the drawn wind, the drawn
        target lies beyond ``position_limit``, the drawn theta0 gives a start faster than
        ``rate_limit``) is drawn again from the same generator, up to MAX_DRAWS times: the starts
        follow the configured laws conditioned on a valid start, and an autoreset never raises.
        A refusal that no redraw can change (a value given in ``options``, a fixed wind, a fixed
        theta0) raises ValueError at once, naming the culprit; so does a config whose draws are
        refused MAX_DRAWS times in a row."""
        idx = np.asarray(idx)
        for opts in options:
            unknown = set(opts or {}) - {"theta0", "wind", "target"}
            if unknown:
                raise ValueError(f"unknown reset options {sorted(unknown)}; known: theta0, wind, target")
        todo = np.arange(idx.size)
        ahead = (self._ahead and all(opts is None for opts in options)
                 and not (self._numpy_probes and idx.size >= SERIAL_BELOW))
        if ahead:
            todo = self._take_ahead(idx, rngs)
            # Drawn ahead once a row comes back for another episode without a start in its queue
            # (not for a task reset once, whose later starts might never be flown).
            again = bool(self._resets[idx[todo]].any())
        for _ in range(MAX_DRAWS):
            if not todo.size:
                break
            refused, cause = self._start(idx[todo], [rngs[k] for k in todo], [options[k] for k in todo])
            if not refused.any():
                break
            todo = todo[refused]
        else:
            raise ValueError(f"{MAX_DRAWS} draws in a row gave no valid start (the last: {cause}); "
                             "narrow the config's ranges")
        # The episode's own stream for the uncertain world: a child of its generator, spawned once
        # the start is accepted (after every other draw, and drawing nothing from the generator:
        # the start draws of this and every later episode are those of the config without it).
        # It draws the hidden parameters, then the sensor noise, step after step.
        if self._ranges or self.noisy:
            streams = [_child_stream(rng) for rng in rngs]
        if self._ranges:
            # The drop is the drawn parachute's own trim (its alpha0) at the drawn theta0.
            drawn = [dataclasses.replace(self.params, **{f: streams[k].uniform(*self._ranges[f])
                                                         for f in PARAM_RANGE_FIELDS if f in self._ranges})
                     for k in range(idx.size)]
            self.set_rows(idx, params=drawn)
            theta0 = self.X[idx, THETA].copy()
            self.X[idx] = np.array([initial_state(t, gp) for t, gp in zip(theta0, drawn)]).reshape(idx.size, -1)
        if self._turb:
            # The episode's gusts: a child stream of its own, spawned after the one above.
            eps = np.empty((idx.size, self.G.shape[1], 5))
            for k, rng in enumerate(rngs):
                _child_stream(rng, which=1).standard_normal(eps.shape[1:], out=eps[k])
            self.G[idx] = self._turb["dryden"].tables(eps, self.gh)
            self.M[idx] = node_slopes(self.G[idx])
        if self._m.shape[0]:
            self._m[idx] = 0.0
        if self._hist is not None:
            self._hist[idx] = 0.0
        if self.told or self._wind_mode == _sk.ESTIMATED:
            self._tell_forecasts(idx, rngs)  # the forecast error's own child stream, spawned last
        if self.measured or self._truth:
            self._observe_rows(idx)  # the true obs
        if self.measured:
            self._R[idx, :_sk.FORECAST] = 0.0  # bias, last estimates
            if self.noisy:
                self._set_streams(idx, streams)
            self._measure(idx, drift=False)
        if ahead:
            for k, i in enumerate(idx.tolist()):
                self._row_rngs[i] = rngs[k]
                self._eligible[i] = type(rngs[k].bit_generator) is np.random.PCG64
            self._resets[idx] += 1
            # ... and before a row that has come back needs one: once AHEAD_ROWS of them (all, if
            # fewer) have none left.
            back = (self._resets > 1) & self._eligible
            if again or (back & (self._queued == 0)).sum() >= min(AHEAD_ROWS, back.sum()) > 0:
                self._look_ahead()

    # --- starts drawn ahead ----------------------------------------------------------------------

    def _take_ahead(self, idx: np.ndarray, rngs: list) -> np.ndarray:
        """Start the rows of ``idx`` whose next start was drawn ahead (:meth:`_look_ahead`) from
        their generator in its present state, as :meth:`_start` would (the generator left where
        those draws leave it); the positions in ``idx`` of the others, still to draw."""
        take, rest, entries = [], [], []
        for k, i in enumerate(idx.tolist()):
            q = self._queue.get(i)
            e = q[0] if q else None
            if (e is not None and e[0] is rngs[k] and e[1] == self.probe_targets
                    and type(rngs[k].bit_generator) is np.random.PCG64 and rngs[k].bit_generator.state == e[2]):
                q.pop(0)
                self._queued[i] -= 1
                take.append(i)
                entries.append(e)
            else:
                if q:
                    q.clear()
                    self._queued[i] = 0
                rest.append(k)
        if take:
            rows = np.array(take)
            winds = [e[4] for e in entries]
            if self._ranges:
                self.set_rows(rows, params=self.params, wind=winds)
            else:
                self.set_rows(rows, wind=winds)
            self.X[rows] = np.array([e[5] for e in entries])
            self.T[rows] = 0.0
            self.max_abs_theta[rows] = [e[6] for e in entries]
            self.effort[rows] = 0.0
            self.target[rows] = np.array([e[7] for e in entries])
            self.dist[rows] = [e[8] for e in entries]
            for k, e in zip(take, entries):
                e[0].bit_generator.state = e[3]
        return np.array(rest, dtype=np.int64)

    def _look_ahead(self) -> None:
        """Draw the next starts of every row whose queue is empty and whose generator is known (a
        PCG64), up to AHEAD_DEPTH episodes ahead of each (about AHEAD_ROWS in all), in one
        :meth:`_start` of a scratch task: on copies of the generators, so that the rows' own are
        untouched until a reset takes the start, in the state the draws began from
        (:meth:`_take_ahead`). A chain of starts of one row ends before its first refused one."""
        rows = np.flatnonzero(self._eligible & (self._queued == 0)).tolist()
        if not rows:
            return
        depth = max(1, min(AHEAD_DEPTH, -(-AHEAD_ROWS // len(rows))))
        m = len(rows) * depth
        scratch = self._scratch.get(m)
        if scratch is None:
            if len(self._scratch) > 8:
                self._scratch.clear()
            scratch = self._scratch[m] = GlideTask(self.cfg, m)
            scratch._ahead = False
            scratch._serial_probes = True
            scratch._drift_cache = self._drift_cache
        scratch.probe_targets = self.probe_targets
        while len(self._chain_rngs) < len(rows):
            self._chain_rngs.append(np.random.Generator(np.random.PCG64(0)))
        chain, starts = [], []
        for r, i in enumerate(rows):
            g = self._chain_rngs[r]
            g.bit_generator.state = start = self._row_rngs[i].bit_generator.state
            chain += [g] * depth
            starts.append(start)
        states: list = []
        try:
            refused, _ = scratch._start(np.arange(m), chain, [None] * m, record=states)
        except Exception:  # the reset itself will say why
            self._ahead = False
            return
        for r, i in enumerate(rows):
            q = self._queue.setdefault(i, [])
            before = starts[r]
            for d in range(depth):
                j = r * depth + d
                if refused[j]:
                    break
                q.append((self._row_rngs[i], scratch.probe_targets, before, states[j], scratch._wind_objects[j],
                          scratch.X[j].copy(), scratch.max_abs_theta[j], scratch.target[j].copy(), scratch.dist[j]))
                before = states[j]
            self._queued[i] = len(q)

    def _observe_rows(self, idx: np.ndarray) -> None:
        """The true observations of parachutes ``idx`` into ``_obs`` (all of them: observe_all)."""
        if idx.size == self.n or not self._all_compilable:
            _tk.observe_all(self.X, self.target, self.C, self._wind_values(), self._obs)
            return
        X = self.X[idx]
        vals = np.empty((idx.size, 4))
        _kernels.wind_batch(self.codes[idx], self.wp[idx], X[:, X1], X[:, Y1], X[:, Z1], self.T[idx], vals)
        obs = np.empty((idx.size, N_OBS), dtype=np.float32)
        _tk.observe_all(X, self.target[idx], self.C, vals, obs)
        self._obs[idx] = obs

    def _truth_rows(self, idx) -> np.ndarray:
        """The kernel rows (code, parameters, direction) of parachutes ``idx``' winds; NaN for a
        custom wind (no row)."""
        rows = np.concatenate([self.codes[idx, None].astype(np.float64), self.wp[idx]], axis=1)
        rows[~self.compilable[idx]] = np.nan
        return rows

    def _tell_forecasts(self, idx: np.ndarray, rngs: list) -> None:
        """The wind forecasts of parachutes ``idx`` into ``forecast``: each episode's wind plus,
        with config["wind_forecast_error"], its drawn errors (a child stream of its own, spawned
        after every other)."""
        rows = self._truth_rows(idx)
        if self._forecast_error is not None:
            fields = FORECAST_FIELDS["shear" if isinstance(self.cfg["wind"], ShearWind) else "periodic"]
            std = np.array([self._forecast_error.get(f, 0.0) for f in fields])
            for k, rng in enumerate(rngs):
                err = _child_stream(rng, which=2).standard_normal(len(fields)) * std
                code = rows[k, 0]
                if not code == code or code == 0:  # calm air or a custom wind (reset options): as it is
                    continue
                family = "shear" if code == _FORECAST_SHEAR else "periodic"
                for f, e in zip(fields, err):
                    if f in FORECAST_FIELDS[family]:
                        rows[k, _FORECAST_COLUMNS[f]] += e
                if family == "periodic" and abs(rows[k, 4]) > MAX_PHASE:
                    rows[k, 4] = math.remainder(rows[k, 4], 2.0 * math.pi)
        self.forecast[idx] = rows
        d = np.where(np.isfinite(rows[:, 5]), rows[:, 5], 0.0)
        self._R[idx, _sk.FORECAST_CS] = np.where(d == 0.0, 1.0, np.cos(d))
        self._R[idx, _sk.FORECAST_CS + 1] = np.where(d == 0.0, 0.0, np.sin(d))

    def _set_streams(self, idx: np.ndarray, streams: list) -> None:
        """Give parachutes ``idx`` their episodes' noise streams and draw their first blocks. Each
        row keeps one generator object (the typed list the refill kernels read holds it), set to
        the stream's state; a stream of another bit generator replaces it."""
        for k, i in enumerate(idx.tolist()):
            own, new = self._noise_rngs[i], streams[k]
            if own is not None and type(own.bit_generator) is type(new.bit_generator):
                own.bit_generator.state = new.bit_generator.state
            else:
                self._noise_rngs[i] = new
                self._gen_list = None
        self._has_stream[idx] = True
        self._all_streams = bool(self._has_stream.all())
        self._refill(np.asarray(idx, dtype=np.int64))

    def _generators(self):
        """The rows' noise generators as the numba typed list the kernels draw from."""
        if self._gen_list is None:
            from numba.typed import List
            spare = np.random.default_rng(0)  # rows never reset (or no noise): never drawn from
            self._gen_list = List([g if g is not None else spare for g in getattr(self, "_noise_rngs", [None])])
        return self._gen_list

    def _refill(self, rows: np.ndarray) -> None:
        kernel = _sk.refill_serial if rows.size < _sk.PARALLEL_REFILL_FROM else _sk.refill_parallel
        kernel(self._generators(), rows, self._Z, self._cur, self._spent, self._cs)

    def _measure(self, rows, drift: bool) -> None:
        """The sensors' measurements of parachutes ``rows`` (config["sensor_noise"],
        ["wind_columns"]) into ``_meas``: the true observation (``_obs``) plus each row's Gaussian
        noise and position bias (advanced one random-walk step first when ``drift``, i.e. after a
        step), the wind columns as configured, clipped to the observation bounds
        (:mod:`parachute_env.envs._sensor_kernels`)."""
        if not self._all_streams and not self._has_stream[rows].all():
            i = int(np.asarray(rows)[~self._has_stream[rows]][0])
            raise RuntimeError(f"sensor noise: parachute {i} was never reset (GlideTask.reset or copy_rows "
                               "from a noisy task gives it its noise stream)")
        if self._estimating:
            given = not self._all_compilable
            if given != self._given_wind:
                self._cs[_sk.GIVEN_WIND] = float(given)
                self._given_wind = given
            if given:  # a custom wind (the numpy path): its values, evaluated here
                self._R[:, _sk.WIND_VALUES:_sk.WIND_VALUES + 4] = self._wind_values()
        if self._measure_kernel(rows, drift, self._obs, self.X, self.T, self.P, self.codes, self.wp, self._R,
                                self._Z, self._cur, self._cs, self._meas, self._spent, self.G, self.M):
            self._refill(np.flatnonzero(self._spent))

    def _start(self, idx: np.ndarray, rngs: list, options: list, record: list | None = None) -> tuple[np.ndarray, str]:
        """One draw of the starts of parachutes ``idx``: which rows the rules refused for a drawn
        value (to draw again), and why. A refusal of a value no redraw changes raises. ``record``:
        a list that gets the state of each row's generator after its draws."""
        lo, hi = self.cfg["theta0_range"]
        a, b = self.cfg["beta_a"], self.cfg["beta_b"]
        theta0 = np.empty(idx.size)
        drawn_theta = np.zeros(idx.size, dtype=bool)
        drawn_wind = np.zeros(idx.size, dtype=bool)
        polar = np.full((idx.size, 2), np.nan)  # (radius, angle) of targets still to place
        winds = [None] * idx.size
        for k, i in enumerate(idx):
            opts = options[k] or {}
            rng = rngs[k]
            if "theta0" in opts:
                theta0[k] = finite_real("options['theta0'] (radians)", opts["theta0"])
                if abs(theta0[k]) >= self.cfg["theta_limit"]:
                    raise ValueError(f"options['theta0'] must lie inside +/- theta_limit, got {theta0[k]}")
            else:
                theta0[k] = lo + (hi - lo) * rng.beta(a + 1.0, b + 1.0)
                drawn_theta[k] = hi > lo
            if "wind" in opts:
                winds[k] = opts["wind"]
            else:
                winds[k] = self._draw_wind(rng)
                drawn_wind[k] = winds[k] is not self.cfg["wind"]  # randomised per episode
            if "target" in opts:
                tgt = np.asarray(opts["target"], dtype=float)
                if tgt.shape != (2,) or not np.all(np.isfinite(tgt)):
                    raise ValueError(f"options['target'] must be a finite (x, y) pair, got {opts['target']!r}")
                self.target[i] = tgt
            else:
                # In a disc of radius target_radius * reach around the drift point: uniform over its
                # area, or uniform in the distance from its centre (target_density "radius").
                u = rng.uniform()
                polar[k] = (self.cfg["target_radius"] * self.reach * (u if self.cfg["target_density"] == "radius"
                                                                      else math.sqrt(u)),
                            2.0 * math.pi * rng.uniform())
            if record is not None:
                record.append(rng.bit_generator.state)
        if self._ranges:  # the start is drawn and checked (targets probed) with the nominal parachute
            self.set_rows(idx, params=self.params, wind=winds)
        else:
            self.set_rows(idx, wind=winds)
        self.X[idx] = initial_state(theta0, self.params)
        self.T[idx] = 0.0
        self.max_abs_theta[idx] = np.abs(theta0)
        self.effort[idx] = 0.0
        refused = np.zeros(idx.size, dtype=bool)
        cause = ""
        # A start faster than rate_limit would end at once.
        speed = np.abs(self.X[idx][:, U:]).max(axis=1)
        fast = speed > self.cfg["rate_limit"]
        if fast.any():
            cause = (f"config['rate_limit'] = {self.cfg['rate_limit']} is below the start's air speed "
                     f"components ({speed[fast].max():.3f}): every such episode would end at once")
            if not drawn_theta[fast].all():
                raise ValueError(cause)
            refused |= fast
        place = ~np.isnan(polar[:, 0]) & ~refused
        if place.any():
            centers, ok, why = self._drift_points(idx[place])
            if not ok.all():
                if not drawn_wind[place][~ok].all():
                    raise ValueError(why)
                cause = why
                rows = np.flatnonzero(place)[~ok]
                refused[rows] = True
                place[rows] = False
                centers = centers[ok]
            if place.any():
                j = idx[place]
                rho, ang = polar[place, 0], polar[place, 1]
                self.target[j] = centers + rho[:, None] * np.stack([np.cos(ang), np.sin(ang)], axis=1)
                if self.cfg["target_reachable"] and self.probe_targets:
                    self._reachable_targets(j)
        # The first observation must lie in the space like every other.
        lim = self.cfg["position_limit"]
        off = np.abs(self.X[idx][:, [X1, Y1]] - self.target[idx]).max(axis=1)
        far = (off > lim) & ~refused
        if far.any():
            k = int(np.flatnonzero(far)[np.argmax(off[far])])
            given = "target" in (options[k] or {})
            source = "options['target']" if given else "config['position_limit']"
            cause = (f"{source}: the target lies {off[k]:.1f} L from the drop point along an axis, "
                     f"beyond position_limit = {lim}")
            if any("target" in (options[m] or {}) for m in np.flatnonzero(far)):
                raise ValueError(cause)
            refused |= far
        good = idx[~refused]
        self.dist[good] = self._distance(good)
        return refused, cause

    def _drift_points(self, idx: np.ndarray) -> tuple[np.ndarray, np.ndarray, str]:
        """Centre of the reachable region: where the steady glide from the drop point lands in the
        episode's wind, less the glide's own run along +x1 (the wind drift alone). For a built-in
        wind with a direction chi, the centre of the same wind along +x1 rotated by chi (the drift
        of the glide flown along the wind: the problem rotates with the wind). Cached per wind (the
        built-in winds are frozen and hashable; the direction apart), so a fixed wind costs one
        descent in all. Returns the centres (NaN where the glide does not land), which rows
        landed, and why one did not ("" when all did)."""
        out = np.full((idx.size, 2), np.nan)
        ok = np.ones(idx.size, dtype=bool)
        why = ""
        todo = []
        all_winds = self.winds
        bases, chis = [], np.zeros(idx.size)
        for k, i in enumerate(idx):
            w = all_winds[i]
            chi = getattr(w, "direction", 0.0) if kernel_spec(w) is not None else 0.0  # built-in winds
            if chi != 0.0:
                w = dataclasses.replace(w, direction=0.0)
            bases.append(w)
            chis[k] = chi
            try:
                out[k] = self._drift_cache[w]
            except (KeyError, TypeError):
                todo.append(k)
        if todo:
            x0 = initial_state(np.zeros(len(todo)), self.params)
            winds = [bases[k] for k in todo]
            r = descend(x0, self.params, winds, z_ground=self.cfg["z_ground"], dt=self.cfg["substep_dt"])
            if not r.ok.all():
                bad = int(np.argmin(r.ok))
                shown = all_winds[idx[todo[bad]]]
                why = (f"the steady glide does not land in the wind {shown!r} "
                       f"({Status(r.status[bad]).name}): no reachable region to draw a target in; "
                       "give options['target'] or a milder wind")
            run = (self.cfg["z_ground"] - x0[0, Z1]) * self.params.glide_ratio
            centers = r.x_land[:, [X1, Y1]] - np.array([run, 0.0])
            if len(self._drift_cache) > 4096:
                self._drift_cache.clear()
            for k, w, c, landed in zip(todo, winds, centers, r.ok):
                if not landed:
                    ok[k] = False
                    continue
                out[k] = c
                try:
                    self._drift_cache[w] = c
                except TypeError:  # an unhashable custom wind: no caching
                    pass
        turned = np.flatnonzero(chis != 0.0)
        if turned.size:
            c, s_ = np.cos(chis[turned]), np.sin(chis[turned])
            x, y = out[turned, 0].copy(), out[turned, 1].copy()
            out[turned, 0], out[turned, 1] = c * x - s_ * y, s_ * x + c * y
        return out, ok, why

    def _reachable_targets(self, idx: np.ndarray) -> None:
        """Move the drawn targets of parachutes ``idx`` to where the guidance law
        (:class:`parachute_env.guidance.GuidanceController`, default gains), aimed at them, lands
        from the episode's start in the episode's wind: a point that a controller reaches exactly.
        Where the drawn point is reachable the target moves by the law's own error (a few tenths
        of an L); where it is not (near the 0.4817 resonance the reachable region shrinks and
        drifts downwind of the disc) the target moves to the edge of the region, toward the drawn
        point. A probe that does not land keeps the drawn target."""
        k = idx.size
        probe = self._probes.get(k)
        if probe is None:
            if len(self._probes) > 64:
                self._probes.clear()
            cfg = probe_config(self.cfg)
            probe = self._probes[k] = GlideTask(cfg, k)
            probe._guidance = GuidanceController(cfg)
            if self._serial_probes:
                probe._step_kernel = _tk.step_all_serial
        probe.copy_rows(self, idx)
        probe.P[:] = self.params.as_array()  # not the rows' last episode's drawn parameters
        chi_w = probe.wp[:, N_WIND_PARAMS - 1].copy()  # the rows' mean winds' directions
        if self.cfg["target_probe"] == "compiled" and probe._all_compilable:
            reason, point = probe._fly_compiled(probe._guidance, chi_w, self.cfg["max_episode_steps"])
        else:
            probe._guidance.set_wind_direction(chi_w)
            reason, point, _, _ = probe.fly(probe._guidance, self.cfg["max_episode_steps"])
        landed = reason == LANDED
        self.target[idx[landed]] = point[landed]

    def fly(self, controller, max_steps: int) -> tuple[np.ndarray, np.ndarray, np.ndarray, int]:
        """Step every parachute under ``controller(obs (n, N_OBS)) -> actions (n, 2)`` until its
        episode ends, at most ``max_steps`` control steps. Returns each parachute's end reason
        (RUNNING if it did not end), its horizontal position and distance to the target at the
        end, and the control steps flown by all parachutes together (the rollouts of a planner,
        the probes of reachable targets)."""
        reason = np.full(self.n, RUNNING, dtype=np.int64)
        point = np.empty((self.n, 2))
        alive = np.ones(self.n, dtype=bool)
        steps = 0
        obs = self.observe()
        for _ in range(max_steps):
            res = self.step(controller(obs))
            steps += int(alive.sum())
            ended = res.terminated & alive
            reason[ended] = res.reason[ended]
            point[ended] = self.X[ended][:, [X1, Y1]]
            alive &= ~ended
            if not alive.any():
                break
            obs = res.obs
        point[alive] = self.X[alive][:, [X1, Y1]]
        dist = np.hypot(*(point - self.target).T)
        return reason, point, dist, steps

    def _fly_compiled(self, guidance, chi_w: np.ndarray, max_steps: int) -> tuple[np.ndarray, np.ndarray]:
        """:meth:`fly` of ``guidance`` (a GuidanceController) with the law compiled
        (:func:`parachute_env.envs._probe_kernels.fly_guidance_blocks`), the wind blowing toward
        ``chi_w`` per row: each row's end reason and horizontal position. Ideal world only (no
        gusts, actuator or sensor noise: the probes')."""
        cfg = self.cfg
        gains = np.array([getattr(guidance.gains, k) for k in _pk.GAIN_ORDER], dtype=np.float64)
        reason = np.empty(self.n, dtype=np.int64)
        point = np.empty((self.n, 2))
        # In lanes, blocks in parallel: one probe alone too, so that a target has the same bits
        # whichever batch probed it (the single env's, the vector env's, one drawn ahead).
        _pk.fly_guidance_blocks(
            self.X, self.T, cfg["substep_dt"], self.n_sub, self.P, self.codes, self.wp, self.C, cfg["theta_limit"],
            cfg["phi_limit"], cfg["rate_limit"], self.target, self.dist, self.max_abs_theta, self.effort, self._X_out,
            self._T_out, self._status, self._control, self._reward, self._reason, self._obs, int(max_steps), gains,
            guidance.g, guidance.v_trim, guidance.authority, np.ascontiguousarray(chi_w, dtype=np.float64),
            NO_GUSTS, NO_GUSTS, NO_ACTUATOR, reason, point)
        return reason, point

    def copy_rows(self, src: "GlideTask", idx: np.ndarray) -> None:
        """Make this task's n parachutes copies of ``src``'s parachutes ``idx`` (len n): state,
        clock, model parameters, target, wind and episode accumulators (and, where both tasks have
        ``sensor_noise``, copies of the rows' noise generators, position biases and last
        measurements), so that stepping them replays what ``src``
        would do under the same actions (a planner's rollouts)."""
        idx = np.asarray(idx)
        if idx.shape != (self.n,):
            raise ValueError(f"copy_rows needs {self.n} source rows, got shape {idx.shape}")
        for name in ("X", "T", "P", "target", "dist", "max_abs_theta", "effort", "codes", "wp", "compilable"):
            getattr(self, name)[:] = getattr(src, name)[idx]
        self._wind_objects = [src._wind_objects[i] for i in idx]
        self._winds = None
        self._all_compilable = bool(self.compilable.all())
        if self._turb and getattr(src, "_turb", None) and src.G.shape[1] == self.G.shape[1]:
            self.G[:] = src.G[idx]
            self.M[:] = src.M[idx]
        if self._m.shape[0] and getattr(src, "_m", NO_ACTUATOR).shape[0]:
            self._m[:] = src._m[idx]
        if self._hist is not None and getattr(src, "_hist", None) is not None and src._hist.shape == self._hist.shape:
            self._hist[:] = src._hist[idx]
        if (self.measured or self.told) and (src.measured or src.told):
            self._R[:] = src._R[idx]  # forecasts, biases, last wind estimates
        if self.measured and src.measured:
            self._meas[:] = src._meas[idx]
        if self.noisy and src.noisy:
            # The sensors too: the source rows' noise generators (their states), blocks of draws.
            import copy
            for j, i in enumerate(idx.tolist()):
                own, theirs = self._noise_rngs[j], src._noise_rngs[i]
                if theirs is None:
                    continue
                if own is not None and type(own.bit_generator) is type(theirs.bit_generator):
                    own.bit_generator.state = theirs.bit_generator.state
                else:
                    self._noise_rngs[j] = copy.deepcopy(theirs)
                    self._gen_list = None
            self._has_stream[:] = src._has_stream[idx]
            self._all_streams = bool(self._has_stream.all())
            self._Z[:] = src._Z[idx]
            self._cur[:] = src._cur[idx]

    # --- dynamics --------------------------------------------------------------------------------

    def _distance(self, idx) -> np.ndarray:
        return np.hypot(self.X[idx, X1] - self.target[idx, 0], self.X[idx, Y1] - self.target[idx, 1])

    def step(self, actions: np.ndarray) -> StepResult:
        """Advance all n parachutes by one control interval under ``actions`` (n, 2)."""
        a = np.asarray(actions, dtype=np.float64)
        if a.shape != (self.n, 2):
            raise ValueError(f"action must have shape {(2,) if self.n == 1 else (self.n, 2)}, got {a.shape}")
        if not np.isfinite(a).all():
            raise ValueError(f"action must be finite, got {actions!r}")
        cfg = self.cfg
        flown, flown_prev, switch = a, a, 0
        if self._hist is not None:
            # The transport delay: this interval flies the command of _delay_steps intervals ago
            # (the one before it on its first _switch substeps).
            self._hist[:, 1:] = self._hist[:, :-1]
            self._hist[:, 0] = a
            flown = np.ascontiguousarray(self._hist[:, self._delay_steps])
            flown_prev = np.ascontiguousarray(self._hist[:, self._delay_steps + 1])
            switch = self._switch
        if self._all_compilable:
            self._step_kernel(self.X, self.T, cfg["substep_dt"], self.n_sub, self.P, self.codes, self.wp, a,
                              self.C, cfg["theta_limit"], cfg["phi_limit"], cfg["rate_limit"], self.target,
                              self.dist, self.max_abs_theta, self.effort, self._X_out, self._T_out, self._status,
                              self._control, self._reward, self._reason, self._obs, self.G, self.M, self.gh,
                              flown, flown_prev, self._prev_control, switch, self._act, self._m)
        elif self._turb or self._m.shape[0] or self._hist is not None:
            raise ValueError("turbulence and actuators fly on the compiled kernels only: give calm air or a "
                             "built-in wind, not a custom wind callable")
        else:
            control = np.clip(a, -1.0, 1.0) * cfg["control_authority"]
            step = advance(self.X, self.T, self._params_batch(), self.winds, dt=cfg["substep_dt"],
                           n_steps=self.n_sub, z_ground=cfg["z_ground"], control=control,
                           theta_limit=cfg["theta_limit"], phi_limit=cfg["phi_limit"],
                           divergence_limit=cfg["rate_limit"], max_abs_theta=self.max_abs_theta, backend="numpy")
            self.X[:] = step.states
            self.T[:] = step.times
            self._status[:] = step.status
            _tk.finish_all(self.X, self._status, a, self.target, self.dist, self.effort, self.C,
                           self._wind_values(), self._reward, self._reason, self._obs)
        if self.measured:
            self._measure(self._all_rows, drift=True)
        return StepResult(obs=(self._meas if self.measured else self._obs).copy(), reward=self._reward.copy(), terminated=self._reason != RUNNING,
                          reason=self._reason.copy())

    # --- observation -----------------------------------------------------------------------------

    def _wind_values(self) -> np.ndarray:
        X = self.X
        if self._all_compilable:
            _kernels.wind_batch(self.codes, self.wp, X[:, X1], X[:, Y1], X[:, Z1], self.T, self._wind_vals)
        else:
            vals = _WindBatch(self.winds, self.n)(X[:, X1], X[:, Z1], self.T, np.arange(self.n))
            self._wind_vals[:] = np.stack(vals, axis=-1)
        return self._wind_vals

    def observe(self) -> np.ndarray:
        """The current observations, shape (n, N_OBS), float32. With config["sensor_noise"], the
        last measurements (taken by reset and step; observing again draws no new noise), as with
        config["wind_columns"] other than "true"."""
        _tk.observe_all(self.X, self.target, self.C, self._wind_values(), self._obs)
        return (self._meas if self.measured else self._obs).copy()

    def time_limit_reward(self, i: int) -> float:
        """What a truncation at the step limit adds to that step's reward: nothing for the progress
        reward; for the landing reward, a failure's (minus the distance and failure_penalty)."""
        if self.cfg["reward"] != "landing":
            return 0.0
        return -float(self.dist[i]) - self.cfg["failure_penalty"]

    def info(self, i: int, reason: int = RUNNING) -> dict[str, Any]:
        """The info of parachute i (INFO_KEYS: numpy scalars, a (2,) array and a str; see the env's docstring): its
        current values while it flies (``reason`` RUNNING), its episode's end values otherwise."""
        d = self.dist[i]  # indexing a float64 array gives numpy scalars
        info = {
            "distance": d,
            "landing_point": self.X[i, X1:Y1 + 1].copy(),
            "miss_distance": d,
            "flight_time": self.T[i],
            "max_abs_theta": self.max_abs_theta[i],
            "control_effort": self.effort[i],
            "termination_reason": "" if reason == RUNNING else REASONS[reason],
            "is_success": np.bool_(reason == LANDED and d <= SUCCESS_RADIUS),
        }
        if self.told:
            info["wind_forecast"] = self.forecast[i].copy()
        if self._truth:
            info.update(true_params=self.P[i].copy(), true_state=self.X[i].copy(), true_obs=self._obs[i].copy(),
                        true_wind=self._truth_rows([i])[0])
        return info

    def batch_info(self, reasons: np.ndarray) -> dict[str, np.ndarray]:
        """:meth:`info` of all n parachutes as arrays over them (``reasons`` (n,), RUNNING or an
        index into REASONS): float64 arrays, ``landing_point`` (n, 2), ``termination_reason`` an
        object array of strings, ``is_success`` bool."""
        reasons = np.asarray(reasons)
        names = np.array(("",) + REASONS, dtype=object)[reasons + 1]
        info = {
            "distance": self.dist.copy(),
            "landing_point": self.X[:, [X1, Y1]].copy(),
            "miss_distance": self.dist.copy(),
            "flight_time": self.T.copy(),
            "max_abs_theta": self.max_abs_theta.copy(),
            "control_effort": self.effort.copy(),
            "termination_reason": names,
            "is_success": (reasons == LANDED) & (self.dist <= SUCCESS_RADIUS),
        }
        if self.told:
            info["wind_forecast"] = self.forecast.copy()
        if self._truth:
            info.update(true_params=self.P.copy(), true_state=self.X.copy(), true_obs=self._obs.copy(),
                        true_wind=self._truth_rows(slice(None)))
        return info
