"""Predictor-corrector guidance: the guidance law whose aim point is corrected by one model rollout.

The controllers here are classical, in the family of the numerical predictor-corrector guidance of
atmospheric entry: at every ``every``-th control step of a parachute they *predict* where it will
land, one closed-loop rollout of a model to the ground (a :class:`parachute_env.envs.task.GlideTask`
of their own, the env's compiled integrator) under the guidance law aimed at ``target + c``, and
*correct* the aim offset ``c`` against the predicted landing error ``e`` (landing point minus
target, L, earth axes):

    c <- clip(c - gain * e, -max_offset, max_offset).

If the landing moved one for one with the aim point (Jacobian I), ``gain = 1`` would land on the
target after one correction; the landing moves less than that where the guidance saturates near the
edge of its reach, and a gain below 1 damps the corrections made on an early, still uncertain wind.
The default (``gain=0.5``, every step) was chosen on the tuning seeds 45000-45199 of
``ParachuteGlideGusty-v0`` (see the README); it is a fixed-point iteration whose fixed point, in an
exactly known model and wind, is a plan that lands on the target.

Two controllers share the algorithm and differ in what their rollouts start from:

* :class:`PredictorCorrector` is **deployable**: it reads only the observation, a nominal model
  given at construction (a :class:`~parachute_env.params.GlideParams` and a wind forecast) and its
  own memory. A rollout starts from the state the observation gives: theta, phi, psi (from its sine
  and cosine), u, v, w, p, q, the position relative to the target (the target at the origin of the
  rollout) and z1 = z_ground - height; its clock is the controller's own (control steps since the
  episode began, times ``control_dt``); it flies the nominal parameters. The rollout therefore
  predicts the flight only as well as the nominal model, the forecast and the sensors allow: a
  hidden parameter (``config["params_ranges"]``), sensor noise, turbulence or a forecast error
  make its prediction, and so its aim, err as they would on a real parachute. A wind that
  depends on x1 (:class:`~parachute_env.wind.ShearWind`'s gradient) is evaluated at the position
  relative to the target, which is all the observation holds.
* :class:`OraclePredictorCorrector` is an **oracle**: it binds to the env's task and copies, at
  every decision, the true float64 state, the clock and each parachute's true parameters (and,
  with ``wind="true"``, the episode's own wind). It is the deployable controller's yardstick: what
  the same algorithm achieves with perfect knowledge of the parachute.

What the rollouts fly as the wind, ``wind=``:

* ``"identified"`` (the default of both): the altitude-periodic law identified from the
  controller's own observations so far (:class:`agents.wind_id.WindIdentifier`), about the
  forecast's mean wind; both the flight's guidance and the rollouts' read that law's mean wind
  ahead (as :class:`agents.guidance.WindIdentifiedGuidance` does). It corrects from an episode's
  second observation on (the first cannot give omega). Calm air and altitude-periodic winds only.
* ``"forecast"`` (deployable): the wind forecast itself, with the guidance reading the wind felt;
  it corrects from the first observation on. Exact where the forecast is (``ParachuteGlide-v0``
  tells the truth), wrong by the forecast's error where it is not.
* ``"true"`` (oracle): the episode's own wind, with the guidance reading the wind felt, so a
  prediction is the flight it predicts: a check of the algorithm, not a controller to fly.

The forecast is the nominal config's ``"wind"`` unless given (``forecast=``), and a reset's
``info["wind_forecast"]`` (the kernel row of the told forecast, when the env tells one) replaces it
for that parachute's episode: :func:`agents.evaluation.evaluate` hands the reset info to
:meth:`PredictorCorrector.on_reset`; any other loop may do the same.

Compute: one rollout to the ground per parachute per ``every`` control steps, each ``control_dt /
substep_dt`` RK4 steps of the 11-state model per control step left (``compute_per_decision()``).

>>> import gymnasium as gym, parachute_env
>>> from agents.predictor import PredictorCorrector
>>> envs = gym.make_vec("ParachuteGlideGusty-v0", num_envs=2, vectorization_mode="vector_entry_point")
>>> obs, info = envs.reset(seed=0)
>>> npc = PredictorCorrector(envs.unwrapped.config)
>>> npc.on_reset(info)
>>> npc(obs).shape
(2, 2)
"""

from __future__ import annotations

import warnings

import numpy as np

from parachute_env.dynamics import PHI, PSI, THETA, X1, Y1, Z1, U
from parachute_env.envs.task import LANDED, GlideTask, make_config
from parachute_env.guidance import GuidanceController
from parachute_env.params import GlideParams
from parachute_env.validate import finite_real, whole_number
from parachute_env.wind import ALTITUDE_PERIODIC, CALM, N_WIND_PARAMS, WindBatch, kernel_spec

from .guidance import check_guidance_gains
from .rollouts import bound_task, rollout_sim, steps_left
from .wind_id import WindIdentifier, read_law_ahead

__all__ = ["PredictorCorrector", "OraclePredictorCorrector", "PREDICTOR_WINDS", "ORACLE_PREDICTOR_WINDS",
           "NEW_EPISODE_RISE"]

#: What the rollouts of a (deployable) :class:`PredictorCorrector` fly: the wind it identifies, or the forecast.
PREDICTOR_WINDS = ("identified", "forecast")
#: What the rollouts of an :class:`OraclePredictorCorrector` fly: the wind it identifies, or the episode's own.
ORACLE_PREDICTOR_WINDS = ("identified", "true")
#: A parachute whose observed height rises by more than this (L) over one control step has started a
#: new episode (a parachute descends; every reset puts it back at the drop height, 60 L in every
#: preset), for a controller that keeps its own clock (:class:`PredictorCorrector`). Far above what
#: height noise can fake between two readings: at the 0.5 L this was, the stress matrix's 1 % noise
#: (0.3 L of height) restarted the controllers in mid-flight, its estimates taken afresh. A reset
#: after an episode cut short in its first 10 L of descent needs :meth:`on_reset` (which
#: agents.evaluation and the wrappers call at every reset).
NEW_EPISODE_RISE = 10.0
#: The config keys of the world outside the nominal model (hidden draws, sensors, gusts, forecast
#: errors) and of the actuator, whose state (the lag's output, the commands a delay holds) the
#: observation does not hold: a deployable controller's rollouts fly without them (an ideal actuator).
_WORLD_KEYS = ("params_ranges", "sensor_noise", "turbulence", "wind_forecast_error", "wind_direction_range",
               "actuator")


class _NotGiven:
    def __repr__(self) -> str:
        return "<the config's wind>"


#: ``forecast``'s default: the nominal config's wind (None would be calm air).
_NOT_GIVEN = _NotGiven()


class _AimCorrector:
    """What both predictor-correctors share: the aim offsets, their corrections, the flight's and
    the rollouts' guidance. A subclass says which rows move and start anew (:meth:`_episodes`), and
    where a rollout starts (:meth:`_rollouts`)."""

    privileged = False
    _winds: tuple = ()
    _who = "the predictor-corrector"

    def _settings(self, gain, every, max_offset, wind, gains) -> None:
        self.gain = finite_real("gain", gain, positive=True)
        if self.gain >= 2.0:
            raise ValueError(f"gain must lie in (0, 2) (2 and above overshoot without converging), got {gain}")
        self.every = whole_number("every", every, 1)
        self.max_offset = finite_real("max_offset", max_offset, positive=True)
        if wind not in self._winds:
            raise ValueError(f"wind must be one of {self._winds}, got {wind!r}")
        self.wind = wind
        for key in ("aim_x", "aim_y"):
            if key in gains:
                raise ValueError(f"{key}: the predictor-corrector sets the aim point itself")
        self.gains = check_guidance_gains(gains)  # an unknown or bad gain is refused here, by name
        self._sims: dict[int, GlideTask] = {}
        self._identifier = None
        self._n = None
        self.rollouts = 0  # rollouts to the ground so far
        self.rollout_steps = 0  # their control steps
        self.decisions = 0  # per-parachute control steps flown so far

    def _fly(self, config: dict) -> None:
        """Fly and roll out the task ``config``: the guidance law on it with the gains, and rollout
        tasks built anew."""
        self.config = config
        self.guidance = GuidanceController(config, **self.gains)
        self._sims.clear()

    def _memory(self, n: int) -> None:
        """Fresh per-parachute memory for ``n`` parachutes."""
        self._n = n
        self._offset = np.zeros((n, 2))
        self._extra = np.zeros((n, 2))  # what was flown on top of the offset on the last step (hold())
        self._fade = 0.0  # the height over which that extra fades (hold())
        self._error = np.zeros((n, 2))
        self._age = np.zeros(n, dtype=np.int64)
        self._guided = None

    def _check_ready(self) -> None:
        if self._n is None:
            raise RuntimeError(self._not_ready)

    @property
    def offset(self) -> np.ndarray:
        """The aim offset ``c`` every parachute flies now (L, earth axes), shape (n, 2)."""
        self._check_ready()
        return self._offset.copy()

    @property
    def error(self) -> np.ndarray:
        """Each parachute's last predicted landing error (landing point minus target, L) of the
        offset it flew before its last correction; 0 before its first, shape (n, 2)."""
        self._check_ready()
        return self._error.copy()

    def update(self, obs: np.ndarray) -> np.ndarray:
        """Take every parachute's observation of this control step (shape (n, 14)), correct the
        offsets of those due and return what the flight's guidance reads (the observation, with
        the identified wind ahead in place of the wind felt with ``wind="identified"``), float64
        (n, 14). :attr:`offset` and :attr:`error` are then this step's."""
        o = self._observations(obs)
        new, moved = self._episodes(o)
        self._offset[new] = 0.0
        self._extra[new] = 0.0
        self._error[new] = 0.0
        self._age[new] = 0
        start = 0
        if self.wind == "identified":
            guided = self._identifier.guidance_obs(o, self._identifier.update(o))
            start = 1  # the identifier needs two observations for omega
        else:
            guided = o.copy()
        age = self._age - start
        due = moved & (age >= 0) & (age % self.every == 0)
        if due.any():
            rows = np.flatnonzero(due)
            err, landed = self._predict(rows, self._offset[rows], self._extra[rows])
            ok = rows[landed]
            self._error[ok] = err[landed]
            self._offset[ok] = np.clip(self._offset[ok] - self.gain * err[landed], -self.max_offset, self.max_offset)
        self._age[moved] += 1
        self.decisions += int(moved.sum())
        self._guided = guided
        return guided

    def act(self, guided: np.ndarray, extra: np.ndarray | None = None, fade: float = 0.0) -> np.ndarray:
        """The guidance's actions for ``guided`` (what :meth:`update` returned) aimed at the target
        moved by :attr:`offset`, plus ``extra`` (L, (n, 2)) where given, faded over ``fade`` L
        (:meth:`hold`)."""
        self.hold(extra, fade)
        g = np.array(guided, dtype=np.float64, copy=True)
        g[:, 9:11] -= self._offset + self._faded(self._extra, g)  # obs[9:11] = payload - target
        self.guidance.set_wind_direction(self._wind_directions(np.arange(g.shape[0])))
        return self.guidance(g)

    def _wind_directions(self, rows: np.ndarray) -> np.ndarray:
        """The direction each of parachutes ``rows`` believes its wind blows toward: its told
        forecast's (the deployable controller), else the bound env's true wind's (the oracle),
        else the config's."""
        wp = getattr(self, "_wp", None)
        if wp is None and getattr(self, "_task", None) is not None:
            wp = self._task.wp
        if wp is None or wp.shape[0] <= int(np.max(rows, initial=0)):
            return np.full(len(rows), float(getattr(self.config.get("wind"), "direction", 0.0) or 0.0))
        return np.asarray(wp[rows, -1], dtype=np.float64)

    def hold(self, extra: np.ndarray | None, fade: float = 0.0) -> None:
        """Record the aim offset ``extra`` (L, (n, 2); None: 0) flown this step on top of
        :attr:`offset` (an agent's correction), times min(1, h / fade) at the height h where
        ``fade`` > 0: the next correction's rollout holds the whole aim, offset plus extra, faded
        the same way along the rollout's own heights, so the offset converges to the plan that
        lands *with* the extra flown."""
        self._check_ready()
        self._fade = finite_real("fade", fade, nonneg=True)
        if extra is None:
            self._extra[:] = 0.0
            return
        e = np.asarray(extra, dtype=np.float64).reshape(self._n, 2)
        if not np.all(np.isfinite(e)):
            raise ValueError("extra aim offsets must be finite")
        self._extra[:] = e

    def _faded(self, extra: np.ndarray, obs: np.ndarray) -> np.ndarray:
        """``extra`` (n, 2) times min(1, h / fade) at the heights of ``obs`` (all of it without a fade)."""
        if not self._fade:
            return extra
        return extra * np.clip(obs[:, 11] / self._fade, 0.0, 1.0)[:, None]

    def __call__(self, obs: np.ndarray) -> np.ndarray:
        o = np.asarray(obs)
        act = self.act(self.update(o))
        return act[0] if o.ndim == 1 else act

    def predict(self, offsets: np.ndarray | None = None) -> tuple[np.ndarray, np.ndarray]:
        """(landing error (n, 2), landed (n,)) of every parachute flying the aim offsets ``offsets``
        (default :attr:`offset`) from where it is now (as the last :meth:`update` saw it) to the
        ground, in the wind the rollouts fly (the law identified at the last :meth:`update` with
        ``wind="identified"``)."""
        self._check_ready()
        off = self._offset if offsets is None else np.asarray(offsets, dtype=np.float64).reshape(self._n, 2)
        return self._predict(np.arange(self._n), off, np.zeros_like(off))

    def _predict(self, rows: np.ndarray, offsets: np.ndarray, extra: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        sim, z1, left = self._rollouts(rows)
        directions = self._wind_directions(rows)
        if self.wind == "identified":
            laws = self._identifier.laws(z1)[rows]
            if np.any(directions != 0.0):  # the identified speed blows along the believed direction
                laws = np.column_stack([laws, directions])
            sim.set_rows(slice(None), wind=WindBatch(ALTITUDE_PERIODIC, laws))
            mean, omega = laws[:, 0] if np.ndim(self._identifier.mean) else self._identifier.mean, laws[:, 2]

            def fly(ob):
                g = read_law_ahead(ob, mean, omega)
                g[:, 9:11] -= offsets + self._faded(extra, g)
                return self.guidance(g)
        else:
            def fly(ob):
                g = ob.astype(np.float64)
                g[:, 9:11] -= offsets + self._faded(extra, g)
                return self.guidance(g)

        self.guidance.set_wind_direction(directions)
        try:
            reason, point, _, steps = sim.fly(self._flight(sim, fly), left)
        finally:
            self.guidance.set_wind_direction(self._wind_directions(np.arange(self._n)))
        self.rollouts += rows.size
        self.rollout_steps += steps
        return point - sim.target, reason == LANDED

    def _flight(self, sim: GlideTask, fly):
        """What a rollout on ``sim`` flies: the guidance ``fly(obs) -> actions`` (a subclass may wrap it)."""
        return fly

    def compute_per_decision(self) -> dict:
        """Average rollouts to the ground and their control steps per per-parachute control step so far."""
        d = max(self.decisions, 1)
        return {"rollouts": self.rollouts / d, "control_steps": self.rollout_steps / d}


class PredictorCorrector(_AimCorrector):
    """**Deployable.** The guidance law aimed at ``target + c``, ``c`` corrected by the landing one
    rollout of its nominal model predicts (see the module). It reads the observations, the nominal
    model and the forecast it is given, and its own memory (``privileged = False``): never the
    env's state, clock or parameters.

    Parameters
    ----------
    config : dict, optional
        The nominal task (a config of :func:`parachute_env.envs.task.make_config`, say
        ``env.unwrapped.config``, which is public): its ``params`` are the nominal parachute, its
        ``wind`` the forecast, its ``z_ground``, ``control_dt``, ``substep_dt``, limits and
        ``max_episode_steps`` the task. Its hidden draws, sensor noise and gusts (``params_ranges``,
        ``sensor_noise``, ``turbulence``, forecast errors) are not part of the model the rollouts
        fly, nor is its ``actuator`` (the rollouts fly an ideal one: the lag's and the delay's state
        is not observed).
        Default: the config of the env given to :meth:`bind` (its public ``config``), or the
        default task if it is never bound.
    params : GlideParams, optional
        The nominal parachute, in place of the config's ``params``.
    forecast : wind, optional
        The wind forecast (None: calm air), in place of the config's ``wind``; a reset's
        ``info["wind_forecast"]`` replaces it per episode (:meth:`on_reset`).
    gain : float
        Fraction of the predicted landing error taken off the aim offset per correction, in (0, 2).
    every : int
        Control steps between a parachute's corrections (>= 1); in between it flies the offset it has.
    max_offset : float
        Largest aim offset per earth axis (L).
    wind : {"identified", "forecast"}
        What the rollouts fly (see the module).
    oracle : bool
        Deprecated: ``PredictorCorrector(..., oracle=True)`` builds an
        :class:`OraclePredictorCorrector`, which this class was before it became deployable.
    **gains
        :class:`parachute_env.guidance.GuidanceGains` of the guidance flown and rolled out (not the
        aim point, which is the controller's).

    Notes
    -----
    A new episode starts for a parachute at its first observation, at :meth:`on_reset`, or where
    its observed height rises by more than :data:`NEW_EPISODE_RISE` over a step; an observation
    equal to the parachute's last one (a vector env's partial reset shows the rows that go on
    again) is not a step: its clock does not move and it is not corrected again.
    """

    privileged = False
    _winds = PREDICTOR_WINDS
    _not_ready = "the predictor-corrector has seen no observation yet: call it (or update(obs)) first"

    def __new__(cls, *args, oracle: bool = False, **kwargs):
        if cls is PredictorCorrector and (oracle or kwargs.get("wind") == "true"):
            warnings.warn("PredictorCorrector is the deployable predictor-corrector now (it reads the observation and "
                          "a nominal model); PredictorCorrector(oracle=True) and PredictorCorrector(wind='true') build "
                          "the oracle, OraclePredictorCorrector, under its old name: use OraclePredictorCorrector",
                          DeprecationWarning, stacklevel=2)
            return OraclePredictorCorrector(*args, **kwargs)
        return super().__new__(cls)

    def __init__(self, config: dict | None = None, *, params: GlideParams | None = None, forecast=_NOT_GIVEN,
                 gain: float = 0.5, every: int = 1, max_offset: float = 20.0, wind: str = "identified",
                 oracle: bool = False, **gains) -> None:
        self._settings(gain, every, max_offset, wind, gains)
        if params is not None and not isinstance(params, GlideParams):
            raise ValueError(f"params must be a GlideParams (the nominal parachute), got {params!r}")
        self._params = params
        self._forecast_given = forecast is not _NOT_GIVEN
        self._forecast = forecast
        if self._forecast_given:
            kernel_spec(forecast)  # None or a wind callable: checked here
        self._given = None if config is None else make_config(config)
        self._model(self._given if self._given is not None else make_config())
        self._bound_config = None

    def _model(self, cfg: dict) -> None:
        """Build the nominal model (the rollouts' config, the guidance, the identifier's mean) of ``cfg``."""
        cfg = dict(cfg)
        columns = cfg.get("wind_columns", "true")  # what the observations hold
        if self._params is not None:
            cfg["params"] = self._params
        if self._forecast_given:
            cfg["wind"] = self._forecast
        for key in _WORLD_KEYS:
            if key in cfg:
                cfg[key] = None
        # A rollout reads its own model's wind exactly: the true columns, whatever the sensors estimate.
        cfg.update(info_truth=False, target_reachable=False, wind_columns="true")
        self._fly(make_config(cfg))
        self.params = self.config["params"]
        if self.wind == "identified":
            # Raises for a wind the identifier cannot fit (only altitude-periodic winds and calm air).
            WindIdentifier(self.config, 1)
            if columns == "none":
                raise ValueError('wind="identified" identifies the wind from the observation\'s wind columns, which '
                                 'config["wind_columns"] = "none" leaves out: use wind="forecast"')
        spec = kernel_spec(self.config["wind"])
        self._nominal_wind = spec  # (code, params) of the forecast, None for a custom callable
        self._n = None

    def bind(self, env) -> "PredictorCorrector":
        """Take the public ``config`` of ``env`` (a ParachuteGlide vector env or single env,
        wrapped or not) as the nominal task where none was given at construction, and its
        ``num_envs``; reads nothing else of it, ever. Returns self."""
        base = env.unwrapped if hasattr(env, "unwrapped") else env
        if self._given is None:
            cfg = getattr(base, "config", None)
            if not isinstance(cfg, dict):
                raise TypeError(f"the predictor-corrector takes the nominal task from a ParachuteGlide env's config, "
                                f"got {env!r}")
            if cfg is not self._bound_config:
                self._model(cfg)
                self._bound_config = cfg
        n = getattr(env, "num_envs", None)
        self._start(int(n) if n is not None else 1)
        return self

    def _start(self, n: int) -> None:
        """Fresh memory for ``n`` parachutes: every one starts a new episode at its next observation."""
        self._memory(n)
        self._steps = np.zeros(n, dtype=np.int64)  # control steps since the episode began: the clock
        self._last = np.full((n, 14), np.nan)  # each parachute's last observation
        self._restart = np.ones(n, dtype=bool)  # a new episode at the next observation
        code, wp = self._nominal_wind if self._nominal_wind is not None else (CALM, np.zeros(N_WIND_PARAMS))
        self._codes = np.full(n, code, dtype=np.int64)  # each parachute's forecast, kernel rows
        self._wp = np.tile(np.asarray(wp, dtype=np.float64), (n, 1))
        self._told = np.zeros(n, dtype=bool)  # its forecast was told at reset (else the nominal)
        if self.wind == "identified":
            self._identifier = WindIdentifier(self.config, n)

    def on_reset(self, info: dict | None = None, rows=None) -> None:
        """Start new episodes for the parachutes ``rows`` (indices or a mask; default every one the
        reset ``info`` covers: all, or those of a vector info's ``"_wind_forecast"`` mask), taking
        each one's forecast from ``info["wind_forecast"]`` where the env tells one (the kernel row
        (6,) = code, four parameters, direction: :func:`parachute_env.wind.kernel_spec`'s layout; one
        row per parachute of a vector env), else the nominal forecast."""
        forecast = None if info is None else info.get("wind_forecast")
        if forecast is not None:
            forecast = np.asarray(forecast, dtype=np.float64)
            forecast = forecast.reshape(-1, forecast.shape[-1])
            if forecast.shape[1] != 1 + N_WIND_PARAMS:
                raise ValueError(f"info['wind_forecast'] must hold rows of {1 + N_WIND_PARAMS} (code, parameters, "
                                 f"direction), got shape {np.shape(info['wind_forecast'])}")
        if self._n is None or (rows is None and forecast is not None and forecast.shape[0] not in (1, self._n)):
            self._start(1 if forecast is None else forecast.shape[0])  # (a batch of another size starts anew)
        n = self._n
        if rows is None:
            mask = None if info is None else info.get("_wind_forecast")
            rows = np.ones(n, dtype=bool) if mask is None else np.asarray(mask, dtype=bool).reshape(n)
        idx = np.atleast_1d(np.arange(n)[rows])
        self._restart[idx] = True
        code, wp = self._nominal_wind if self._nominal_wind is not None else (CALM, np.zeros(N_WIND_PARAMS))
        self._codes[idx], self._wp[idx], self._told[idx] = code, wp, False
        if self._identifier is not None:
            self._identifier.set_mean(idx, self._identifier._config_mean)
        if forecast is not None:
            if forecast.shape[0] not in (idx.size, n):
                raise ValueError(f"info['wind_forecast'] must hold one row per parachute reset ({idx.size}) or per "
                                 f"parachute ({n}), got {forecast.shape[0]}")
            given = forecast if forecast.shape[0] == idx.size else forecast.reshape(n, -1)[idx]
            batch = WindBatch(given[:, 0].astype(np.int64), given[:, 1:])  # checks the rows, naming a bad one
            self._codes[idx], self._wp[idx], self._told[idx] = batch.codes, batch.params, True
            if self._identifier is not None:
                calm = batch.codes == CALM
                periodic = batch.codes == ALTITUDE_PERIODIC
                mean = np.where(periodic, batch.params[:, 0], 0.0)
                known = calm | periodic
                self._identifier.set_mean(idx[known], mean[known])

    def _observations(self, obs) -> np.ndarray:
        o = np.asarray(obs, dtype=np.float64)
        o = o.reshape(1, -1) if o.ndim == 1 else o
        if o.ndim != 2 or o.shape[1] < 14:
            raise ValueError(f"obs must have shape (14,) or (n, 14), got {np.shape(obs)}")
        o = o[:, :14]
        if self._n != o.shape[0]:
            self._start(o.shape[0])  # another batch: every parachute starts anew
        return o

    def _episodes(self, o: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        same = np.all(o == self._last, axis=1)  # seen again: no step since
        new = (self._restart & ~same) | (o[:, 11] > self._last[:, 11] + NEW_EPISODE_RISE)
        new |= np.isnan(self._last[:, 11])
        moved = new | ~same
        if self._identifier is not None and new.any():
            self._identifier.restart(np.flatnonzero(new))  # a reset it could not see from the heights alone
        self._steps[moved & ~new] += 1
        self._steps[new] = 0
        self._restart[moved] = False
        self._last = o.copy()
        return new, moved

    def _rollout_task(self, k: int) -> GlideTask:
        """The task of ``k`` parachutes the rollouts fly on (the nominal model)."""
        return rollout_sim(self._sims, self.config, k)

    def _state_obs(self) -> np.ndarray:
        """What the parachutes' states are read from: their last observations (n, 14)."""
        return self._last

    def _start_states(self, rows: np.ndarray) -> np.ndarray:
        """The 11-states (k, 11) the rollouts of parachutes ``rows`` start from: their last
        observations read as states (:meth:`_state_obs`), the target at the origin."""
        r = self._state_obs()[rows]
        X = np.empty((rows.size, 11))
        X[:, THETA] = r[:, 0]
        X[:, PHI] = r[:, 1]
        X[:, PSI] = np.arctan2(r[:, 2], r[:, 3])
        X[:, X1] = r[:, 9]  # the target at the origin
        X[:, Y1] = r[:, 10]
        X[:, Z1] = self.config["z_ground"] - r[:, 11]
        X[:, U:] = r[:, 4:9]
        return X

    def _rollouts(self, rows: np.ndarray) -> tuple[GlideTask, np.ndarray, int]:
        """The rollout task of parachutes ``rows``, started from their last observations, in their
        forecasts (the identified laws replace them with ``wind="identified"``); z1 of all parachutes;
        the control steps the rollouts may take."""
        cfg, o = self.config, self._last
        k = rows.size
        sim = self._rollout_task(k)
        X = self._start_states(rows)
        sim.X[:] = X
        sim.T[:] = self._steps[rows] * cfg["control_dt"]
        sim.target[:] = 0.0
        sim.dist[:] = np.hypot(X[:, X1], X[:, Y1])
        sim.max_abs_theta[:] = np.abs(X[:, THETA])
        sim.effort[:] = 0.0
        if self.wind == "forecast":
            if self._nominal_wind is None:  # a custom callable (the numpy path) where no forecast was told
                told = WindBatch(self._codes[rows], self._wp[rows])
                sim.set_rows(slice(None), wind=[told[j] if self._told[i] else self.config["wind"]
                                                for j, i in enumerate(rows)])
            else:
                sim.set_rows(slice(None), wind=WindBatch(self._codes[rows], self._wp[rows]))
        left = max(int(cfg["max_episode_steps"] - int(self._steps[rows].min())), 1)
        return sim, cfg["z_ground"] - o[:, 11], left


class OraclePredictorCorrector(_AimCorrector):
    """**Oracle.** The guidance law aimed at ``target + c``, ``c`` corrected by the landing one
    model rollout predicts (see the module), its rollouts started from the bound env's true state
    and clock and flying its true parameters (``privileged = True``): every table labels it an
    oracle. :class:`PredictorCorrector` is the same algorithm on the observation and a nominal model.

    Parameters
    ----------
    config : dict, optional
        The full task config (``env.unwrapped.config``); if given, the env bound must have it
        (apart from the keys that shape only the reward). Default: the bound env's own.
    gain : float
        Fraction of the predicted landing error taken off the aim offset per correction, in (0, 2).
    every : int
        Control steps between a parachute's corrections (>= 1); in between it flies the offset it has.
    max_offset : float
        Largest aim offset per earth axis (L).
    wind : {"identified", "true"}
        What the rollouts fly (see the module).
    **gains
        :class:`parachute_env.guidance.GuidanceGains` of the guidance flown and rolled out (not the
        aim point, which is the controller's).
    """

    #: Reads the simulator's true state (agents.evaluation.is_privileged).
    privileged = True
    _winds = ORACLE_PREDICTOR_WINDS
    _who = "the oracle predictor-corrector"
    _not_ready = "bind the oracle predictor-corrector to an env first: OraclePredictorCorrector(...).bind(env)"

    def __init__(self, config: dict | None = None, *, gain: float = 0.5, every: int = 1, max_offset: float = 20.0,
                 wind: str = "identified", **gains) -> None:
        self._settings(gain, every, max_offset, wind, gains)
        self._given = None if config is None else make_config(config)  # what a bound env must match
        self.config = self._given
        self._task: GlideTask | None = None

    def bind(self, env) -> "OraclePredictorCorrector":
        """Read the state, target (and, with ``wind="true"``, the wind) of ``env`` (a ParachuteGlide
        vector env or single env, wrapped or not) at every call. Returns self."""
        base, task = bound_task(env, self._given, self._who)
        if self._task is None or self._task.cfg is not base.config:
            self._fly(dict(base.config))
        if self.wind == "identified":
            # Raises for a wind the identifier cannot fit (only altitude-periodic winds and calm air).
            self._identifier = WindIdentifier(self.config, task.n)
        elif not task.compilable.all():
            raise ValueError("the predictor-corrector rolls out on the compiled kernel: it needs calm air or a "
                             "built-in wind")
        self._task = task
        self._memory(task.n)
        self._last_t = np.full(task.n, np.inf)
        return self

    def _observations(self, obs) -> np.ndarray:
        self._check_ready()
        return np.asarray(obs, dtype=np.float64).reshape(self._task.n, -1)[:, :14]

    def _episodes(self, o: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        # A parachute whose clock went back, or stands at 0, has started a new episode: it flies
        # without an offset. One whose clock did not move (seen again in the same control step, as
        # a vector env's partial reset shows the rows that go on) is not corrected again.
        task = self._task
        new = (task.T <= self._last_t - 1e-12) | (task.T <= 1e-12)
        moved = new | (task.T > self._last_t + 1e-12)
        self._last_t = task.T.copy()
        return new, moved

    def _rollouts(self, rows: np.ndarray) -> tuple[GlideTask, np.ndarray, int]:
        task = self._task
        sim = rollout_sim(self._sims, self.config, rows.size)
        sim.copy_rows(task, rows)
        return sim, task.X[:, Z1], steps_left(task, rows)
