"""Steering on estimates: a Kalman filter of position and wind, and actuator-delay compensation.

The deployable :class:`agents.predictor.PredictorCorrector` takes the observation at its word: the
position it rolls out from is the GNSS fix (noise 0.5 L in ``ParachuteGlideField-v0``), the wind
it predicts with is the forecast (off by 0.15 V0* in speed and 15 deg in direction there), and its
guidance commands the risers as if they moved at once (they lag by 0.4 and wait 0.15 time units).
:class:`EstimatingPredictorCorrector` is the same predictor-corrector on three additions, each
reading only the observation, the nominal task and the controller's own memory:

**A Kalman filter of the horizontal position and the wind** (:class:`WindKalman`), per parachute,
state ``s = (x1, y1, b1, b2)``: the position relative to the target and the wind's departure ``b``
from the told forecast (its mean's error, the gust, the forecast profile's error), in earth axes.
Between two observations (``dt`` = the control interval)

    x(k+1) = x(k) + dt (a(k) + a(k+1)) / 2 + dt (F(k) + F(k+1)) / 2 + dt b(k),    b(k+1) = b(k) + w,

with ``a`` the payload's air velocity in earth axes (the air data (u + q e, v - p e, w) rotated by
the measured attitude, as the estimated wind column forms it), ``F`` the forecast wind vector at the
measured height and ``w`` a random walk of variance ``bias_noise * dt`` per step. It measures the
position (the GNSS fix: std the sensor model's position std and its bias's walk) and, where the
observation has wind columns, the wind: with estimated columns column 12 is the wind along the
forecast's direction, ``d_f . (F + b)`` (std that of the air data and GNSS velocity); with the true
columns it is the wind's speed along its own direction, ``|F + b|`` (an extended-Kalman update). The filter is
linear and exact for its model; a drifting position bias and a hidden parameter enter only as
what they are to it (noise, a slowly changing b). The wind the rollouts then fly is the forecast
profile about the **identified mean wind vector** ``M = m_f d_f + b`` (speed ``|M|``, direction
``atan2(M)``): the mean and the direction are estimated, not read from the config.

**Actuator-delay compensation** (a Smith predictor). With a nominal actuator (the nominal config's
``"actuator"``: lag, transport delay, rate limit), the controller replays its own commands through
that actuator (a :class:`~parachute_env.envs.task.GlideTask` of the nominal model, whose actuator
state it steps with each command it sends), and computes each command from the state predicted
``horizon`` control steps ahead, ``ceil(delay / control_dt)`` and at least 1 with a lag: the state
at which the command starts to act, flown from the estimate under the commands already on their
way. Its rollouts fly the nominal actuator from the replayed actuator state and the same predictor,
so a prediction is the flight the controller will fly.

**Delay identification** (``delays=``): a delay the nominal config does not declare (a servo
slower than its datasheet, a bus with latency) is identified online. The controller keeps one
replay per candidate delay (control steps) and scores each, every step, by how far the body rates
it predicts from the last step's estimate lie from the measured ones (the rates respond to the
steering moments within a step, so a wrong delay shows within a few steps); it flies the candidate
with the smallest exponentially weighted squared error (memory ``1 / (1 - delay_memory)`` steps).

Compute per decision: one filter step (a few 4x4 products), 1 + len(delays) replay steps, the
predictor's ``horizon`` steps, and one rollout to the ground that flies the predictor at every step
(about twice the plain predictor-corrector's rollout): ``compute_per_decision()``.
"""

from __future__ import annotations

import math

import numpy as np

from parachute_env.dynamics import direction_cosines
from parachute_env.envs.task import GlideTask, _sensor_columns, make_config
from parachute_env.params import GlideParams
from parachute_env.validate import finite_real, whole_number
from parachute_env.wind import ALTITUDE_PERIODIC, CALM, SHEAR, TIME_PERIODIC, WindBatch, kernel_spec

from .predictor import _NOT_GIVEN, NEW_EPISODE_RISE, PredictorCorrector

__all__ = ["WindKalman", "WindEstimate", "EstimatingPredictorCorrector", "DEFAULT_BIAS_NOISE", "DEFAULT_MAX_OFFSET", "DEFAULT_DELAYS",
           "air_velocity_earth", "identified_rows"]

#: Variance per time unit of the random walk of the wind's departure from the forecast (V0*^2 / time):
#: chosen on the tuning seeds 45000-45199 of ``ParachuteGlideField-v0``
#: (``python experiments/tune_estimator.py``).
DEFAULT_BIAS_NOISE = 1e-5
#: Largest aim offset per earth axis (L): the wind's forecast error of the Field preset moves the
#: landing by tens of L, which the plain predictor-corrector's 20 L clip cannot aim out (tuning seeds).
DEFAULT_MAX_OFFSET = 60.0
#: Extra transport delays (control steps, on top of the nominal actuator's) the controller identifies among.
DEFAULT_DELAYS = (0, 1, 2)
#: Weight of the measurement against the model's one-step prediction in the attitude, velocity, rate
#: and height estimates (1: the measurements as they come; tuning seeds).
DEFAULT_BLEND = 0.3
#: The observation columns blended so: theta, phi, sin/cos psi, u, v, w, p, q, the height.
_BLENDED = np.array([0, 1, 2, 3, 4, 5, 6, 7, 8, 11])
#: Forgetting factor per control step of the trim identification (the running mean of the measured
#: angle of attack; None: fly the nominal alpha0).
DEFAULT_TRIM_MEMORY = 0.97
#: The steady glide the trim identification samples: body rates below this (rad/time) and the
#: last command below this (of full travel) on both axes (tuning seeds).
_TRIM_RATES, _TRIM_ACTION = 0.03, 0.3
#: Departures of the measured trim from the nominal one (rad) smaller than this are not taken.
_TRIM_DEADBAND = 0.01
#: Weight, in observations, of the nominal alpha0 at an episode's start.
_TRIM_PRIOR = 10.0
#: Column of alpha0 in the kernels' parameter rows (GlideParams' field order).
_ALPHA0 = list(GlideParams.__dataclass_fields__).index("alpha0")
#: Floors of the measurement stds (L, V0*) where the sensor model says exact: the filter stays regular.
_POS_FLOOR, _WIND_FLOOR = 0.25, 0.02
#: Prior std of the wind's departure from the forecast at an episode's first observation (V0*).
_BIAS_PRIOR = 0.5


def air_velocity_earth(obs: np.ndarray, e: float) -> np.ndarray:
    """The payload's horizontal air velocity in earth axes (n, 2) from observations (n, 14): the
    air data (u + q e, v - p e, w) rotated by the observed attitude (``e = R1 / (1 + R1)``)."""
    th, ph, sp, cp = obs[:, 0], obs[:, 1], obs[:, 2], obs[:, 3]
    l11, l12, _, l21, l22, _, l31, l32, _ = direction_cosines(np.sin(th), np.cos(th), np.sin(ph), np.cos(ph), sp, cp)
    u = obs[:, 4] + obs[:, 8] * e
    v = obs[:, 5] - obs[:, 7] * e
    w = obs[:, 6]
    return np.column_stack([l11 * u + l21 * v + l31 * w, l12 * u + l22 * v + l32 * w])


class WindKalman:
    """Kalman filter of position and the wind's departure from the forecast for ``n`` parachutes
    (see the module). ``pos_std``, ``wind_std``: measurement stds (L, V0*; ``wind_std`` None: no
    wind measurement); ``bias_noise``: the departure's random-walk variance per time unit;
    ``e``: the nominal payload offset R1 / (1 + R1); ``dt``: the control interval."""

    def __init__(self, n: int, dt: float, pos_std: float, wind_std: float | None, bias_noise: float, e: float):
        self.n, self.dt, self.e = int(n), float(dt), float(e)
        self.r_pos = max(float(pos_std), _POS_FLOOR) ** 2
        self.r_wind = None if wind_std is None else max(float(wind_std), _WIND_FLOOR) ** 2
        self.q_bias = finite_real("bias_noise", bias_noise, nonneg=True)
        self.s = np.zeros((n, 4))
        self.P = np.zeros((n, 4, 4))
        self._air = np.zeros((n, 2))
        self._fwind = np.zeros((n, 2))

    def start(self, rows: np.ndarray, pos: np.ndarray, air: np.ndarray, fwind: np.ndarray) -> None:
        """Start parachutes ``rows`` at their first observation: position ``pos`` (k, 2), air
        velocity ``air`` and forecast wind vector ``fwind`` (k, 2) there."""
        self.s[rows, :2] = pos
        self.s[rows, 2:] = 0.0
        self.P[rows] = np.diag([self.r_pos, self.r_pos, _BIAS_PRIOR ** 2, _BIAS_PRIOR ** 2])
        self._air[rows] = air
        self._fwind[rows] = fwind

    def step(self, rows: np.ndarray, pos: np.ndarray, air: np.ndarray, fwind: np.ndarray,
             wind_meas: np.ndarray | None, direction: np.ndarray, speed: bool = False) -> None:
        """One control interval of parachutes ``rows``: predict with the air velocity and forecast
        wind at both ends, then update with the position fix ``pos`` and (where given) the measured
        wind ``wind_meas`` (k,): its component along ``direction`` (rad), or with ``speed`` its
        speed (the observation's true wind column, the speed along the wind's own direction: an
        extended-Kalman update, linearised at the estimate)."""
        dt = self.dt
        s, P = self.s[rows], self.P[rows]
        s[:, :2] += dt * (0.5 * (self._air[rows] + air) + 0.5 * (self._fwind[rows] + fwind) + s[:, 2:])
        F = np.eye(4)
        F[0, 2] = F[1, 3] = dt
        P = F @ P @ F.T
        P[:, 2, 2] += self.q_bias * dt
        P[:, 3, 3] += self.q_bias * dt
        # The position fix: H = [I 0].
        S = P[:, :2, :2] + self.r_pos * np.eye(2)
        K = P[:, :, :2] @ np.linalg.inv(S)
        s += np.einsum("kij,kj->ki", K, pos - s[:, :2])
        P = P - K @ P[:, :2, :]
        if wind_meas is not None and self.r_wind is not None:
            h = np.zeros((len(rows), 4))
            if speed:
                w = fwind + s[:, 2:]
                norm = np.hypot(w[:, 0], w[:, 1])
                safe = np.where(norm > 1e-9, norm, 1.0)
                h[:, 2] = np.where(norm > 1e-9, w[:, 0] / safe, np.cos(direction))
                h[:, 3] = np.where(norm > 1e-9, w[:, 1] / safe, np.sin(direction))
                predicted = norm
            else:
                h[:, 2], h[:, 3] = np.cos(direction), np.sin(direction)
                predicted = fwind[:, 0] * h[:, 2] + fwind[:, 1] * h[:, 3] + np.einsum("ki,ki->k", h, s)
            Ph = np.einsum("kij,kj->ki", P, h)
            S1 = np.einsum("ki,ki->k", h, Ph) + self.r_wind
            K1 = Ph / S1[:, None]
            s += K1 * (wind_meas - predicted)[:, None]
            P = P - K1[:, :, None] * Ph[:, None, :]
        self.s[rows], self.P[rows] = s, 0.5 * (P + np.transpose(P, (0, 2, 1)))
        self._air[rows] = air
        self._fwind[rows] = fwind

    @property
    def position(self) -> np.ndarray:
        return self.s[:, :2]

    @property
    def departure(self) -> np.ndarray:
        """The wind's estimated departure from the forecast, earth axes (n, 2)."""
        return self.s[:, 2:]


def filter_stds(cfg: dict) -> tuple[float, float | None, bool]:
    """(position std, wind-column std or None without wind columns, whether the wind column is the
    wind's speed) of the nominal task ``cfg``'s sensor model, for :class:`WindKalman`: the GNSS
    noise with three steps of its bias's walk; the estimated column's noise is the air data's and
    the GNSS velocity's with its own; the true column is the wind's speed along its own direction."""
    sigma, bias_std, gnss = _sensor_columns(cfg.get("sensor_noise"))
    mode = cfg.get("wind_columns", "true")
    pos_std = float(np.hypot(max(sigma[9], sigma[10]), 3.0 * max(bias_std.max(), 0.0)))
    if mode == "none":
        wind_std = None
    elif mode == "estimated":
        wind_std = float(np.sqrt(max(sigma[4], sigma[5]) ** 2 + gnss.max() ** 2 + sigma[12] ** 2))
    else:
        wind_std = float(sigma[12])
    return pos_std, wind_std, mode == "true"


class WindEstimate:
    """The wind's departure from the told forecast, estimated from the observations alone by a
    :class:`WindKalman` per parachute: what a learned policy reads where its observation shows the
    wind only along the forecast's direction (``ParachuteGlideField-v0``'s estimated columns). No
    model of the parachute enters: the filter integrates the measured air velocity, rotated to
    earth axes by the measured attitude, plus the forecast wind, and compares it with the GNSS fixes.

    ``config``: the nominal task (its sensor model sets the filter's measurement stds, its wind the
    forecast where a reset tells none); ``n``: parachutes. :meth:`restart` at each reset (with its
    ``info``, whose ``"wind_forecast"`` rows are the told forecasts), :meth:`observe` at each
    control step; a parachute whose height rises starts anew without it."""

    def __init__(self, config: dict | None, n: int, bias_noise: float = DEFAULT_BIAS_NOISE) -> None:
        cfg = make_config(config)
        self.n = whole_number("n", n, 1)
        pos_std, wind_std, self._speed = filter_stds(cfg)
        self._dt, self._zg, self._rise = float(cfg["control_dt"]), float(cfg["z_ground"]), NEW_EPISODE_RISE
        self._e = float(cfg["params"].e)
        self._kf = WindKalman(self.n, self._dt, pos_std, wind_std, bias_noise, self._e)
        spec = kernel_spec(cfg["wind"])
        self._nominal = spec if spec is not None else (CALM, np.zeros(5))
        self._codes = np.full(self.n, self._nominal[0], dtype=np.int64)
        self._wp = np.tile(np.asarray(self._nominal[1], dtype=np.float64), (self.n, 1))
        self._new = np.ones(self.n, dtype=bool)
        self._steps = np.zeros(self.n, dtype=np.int64)
        self._height = np.full(self.n, np.nan)

    def restart(self, info: dict | None = None, rows=None) -> None:
        """New episodes for the parachutes ``rows`` (default: those a vector info's
        ``"_wind_forecast"`` marks, else all), each flying the forecast its reset ``info`` tells
        (else the nominal one)."""
        mask = np.ones(self.n, dtype=bool)
        if info is not None and info.get("_wind_forecast") is not None:
            mask = np.asarray(info["_wind_forecast"], dtype=bool).reshape(self.n)
        if rows is not None:
            keep = np.zeros(self.n, dtype=bool)
            keep[rows] = True
            mask &= keep
        self._new |= mask
        self._codes[mask], self._wp[mask] = self._nominal[0], self._nominal[1]
        forecast = None if info is None else info.get("wind_forecast")
        if forecast is not None:
            f = np.asarray(forecast, dtype=np.float64).reshape(-1, 6)
            f = np.broadcast_to(f, (self.n, 6)) if f.shape[0] == 1 else f
            self._codes[mask], self._wp[mask] = f[mask, 0].astype(np.int64), f[mask, 1:]

    def observe(self, obs: np.ndarray) -> np.ndarray:
        """Take this control step's observations (n, 14); return the estimated departure of the
        wind from the forecast (n, 2), earth axes, V0*."""
        o = np.asarray(obs, dtype=np.float64).reshape(self.n, -1)
        self._new |= o[:, 11] > self._height + self._rise
        self._height = o[:, 11].copy()
        self._steps[self._new] = 0
        self._steps[~self._new] += 1  # the clock: control steps since the episode's first observation
        z1 = self._zg - o[:, 11]
        air = air_velocity_earth(o, self._e)
        fwind = _forecast_vectors(self._codes, self._wp, o[:, 9:11], z1, self._steps * self._dt)
        new = np.flatnonzero(self._new)
        go = np.flatnonzero(~self._new)
        if new.size:
            self._kf.start(new, o[new, 9:11], air[new], fwind[new])
        if go.size:
            meas = None if self._kf.r_wind is None else o[go, 12]
            self._kf.step(go, o[go, 9:11], air[go], fwind[go], meas, self._wp[go, -1], speed=self._speed)
        self._new[:] = False
        return self._kf.departure.copy()


def _law(codes: np.ndarray, wp: np.ndarray, xy: np.ndarray, z1: np.ndarray, t: np.ndarray):
    """(V_w, dV_w/dz1) of the kernel rows (codes, wp) at horizontal positions ``xy`` (n, 2), z1, t: a
    directed law reads the along-wind coordinate x1 cos d + y1 sin d where an undirected one reads x1."""
    d = wp[:, -1]
    flat = np.array(wp, dtype=np.float64)
    flat[:, -1] = 0.0
    s = xy[:, 0] * np.cos(d) + xy[:, 1] * np.sin(d)
    v, _, dz, _ = WindBatch(codes, flat).values(s, z1, t)
    return v, dz


def _forecast_vectors(codes: np.ndarray, wp: np.ndarray, xy: np.ndarray, z1: np.ndarray, t: np.ndarray) -> np.ndarray:
    """The wind vectors (n, 2) at (xy, z1, t) of the kernel rows (codes, wp)."""
    speed = _law(codes, wp, xy, z1, t)[0]
    d = wp[:, -1]
    return np.column_stack([speed * np.cos(d), speed * np.sin(d)])


def identified_rows(codes: np.ndarray, wp: np.ndarray, departure: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """The forecast rows with their mean wind vector moved by ``departure`` (n, 2): the periodic
    laws (and calm air, as an altitude-periodic law without amplitude) blow their mean
    ``|m_f d_f + b|`` toward ``atan2(m_f d_f + b)``; a shear keeps its profile, scaled and turned the
    same way at its reference height."""
    codes, wp = np.array(codes, dtype=np.int64), np.array(wp, dtype=np.float64)
    d = wp[:, -1]
    mean = np.where(codes == CALM, 0.0, wp[:, 0])
    mx, my = mean * np.cos(d) + departure[:, 0], mean * np.sin(d) + departure[:, 1]
    speed = np.hypot(mx, my)
    direction = np.where(speed > 0.0, np.arctan2(my, mx), d)
    calm = codes == CALM
    wp[calm] = 0.0
    codes[calm] = ALTITUDE_PERIODIC
    periodic = (codes == ALTITUDE_PERIODIC) | (codes == TIME_PERIODIC)
    wp[periodic, 0] = speed[periodic]
    sh = codes == SHEAR
    wp[sh, 0] = np.where(mean[sh] != 0.0, wp[sh, 0] * speed[sh] / np.where(mean[sh] != 0.0, mean[sh], 1.0), wp[sh, 0])
    wp[:, -1] = direction
    return codes, wp


class EstimatingPredictorCorrector(PredictorCorrector):
    """**Deployable.** The predictor-corrector on a Kalman filter of position and wind, flying a
    Smith predictor of its nominal actuator and, with ``delays``, identifying the actuation delay
    (see the module). It reads the observations, the nominal task given (its ``params``, ``wind``
    (the forecast; a reset's ``info["wind_forecast"]`` replaces it per episode), ``sensor_noise``
    (the filter's measurement stds), ``actuator`` (the nominal actuator) and limits) and its own
    memory (``privileged = False``).

    Parameters
    ----------
    config, params, forecast, gain, every, max_offset, **gains
        As :class:`agents.predictor.PredictorCorrector` (its rollouts fly the identified wind).
    bias_noise : float
        Random-walk variance per time unit of the wind's departure from the forecast (V0*^2/time).
    delays : sequence of int
        Candidate transport delays to identify among, in control steps on top of the nominal
        actuator's delay (with its lag and rate limit); ``(0,)`` or None: the nominal delay only.
    delay_memory : float
        Forgetting factor in (0, 1) of the delay candidates' squared rate errors.
    trim_memory : float or None
        Forgetting factor in (0, 1) per control step of the trim identification: alpha0 is the
        running mean of the measured angle of attack atan2(hypot(u, v), w) (the canopy glides at its
        trim), starting from the nominal alpha0 with the weight of 10 observations; the rollouts,
        predictions and guidance fly it. None: the nominal alpha0.
    blend : float
        Weight in (0, 1] of each measurement of attitude, velocities, rates and height against the
        nominal model's prediction of it from the last estimate under the command sent (a fixed-gain
        observer; 1 takes the measurements as they come).
    filtered_inputs : bool
        The wind filter's air velocity and the trim identification read the observer's estimates of
        attitude, velocities and rates rather than the measurements as they come (default False:
        the measurements; ``experiments/adaptive_observer.py`` measures both).
    """

    def __init__(self, config: dict | None = None, *, params: GlideParams | None = None, forecast=_NOT_GIVEN,
                 gain: float = 0.5, every: int = 1, max_offset: float = DEFAULT_MAX_OFFSET,
                 bias_noise: float = DEFAULT_BIAS_NOISE, delays=DEFAULT_DELAYS, delay_memory: float = 0.9,
                 blend: float = DEFAULT_BLEND, trim_memory: float | None = DEFAULT_TRIM_MEMORY,
                 filtered_inputs: bool = False, **gains) -> None:
        if trim_memory is not None:
            trim_memory = finite_real("trim_memory", trim_memory, positive=True)
            if trim_memory >= 1.0:
                raise ValueError(f"trim_memory must lie in (0, 1) (or be None: fly the nominal alpha0), got {trim_memory}")
        self.trim_memory = trim_memory
        if not isinstance(filtered_inputs, (bool, np.bool_)):
            raise ValueError(f"filtered_inputs must be a bool, got {filtered_inputs!r}")
        self.filtered_inputs = bool(filtered_inputs)
        self.blend = finite_real("blend", blend, positive=True)
        if self.blend > 1.0:
            raise ValueError(f"blend must lie in (0, 1] (1: the measurements as they come), got {blend}")
        self.bias_noise = finite_real("bias_noise", bias_noise, nonneg=True)
        self.delay_memory = finite_real("delay_memory", delay_memory, positive=True)
        if self.delay_memory >= 1.0:
            raise ValueError(f"delay_memory must lie in (0, 1), got {delay_memory}")
        delays = (0,) if delays is None else tuple(whole_number("delays", d, 0) for d in delays)
        if not delays or len(set(delays)) != len(delays):
            raise ValueError(f"delays must be distinct whole numbers of control steps, got {delays!r}")
        self.delays = delays
        super().__init__(config, params=params, forecast=forecast, gain=gain, every=every, max_offset=max_offset,
                         wind="forecast", **gains)

    # --- the nominal model ------------------------------------------------------------------------

    def _model(self, cfg: dict) -> None:
        src = make_config(cfg)
        super()._model(cfg)
        nominal = src.get("actuator")
        dt = src["control_dt"]
        base = dict(nominal) if nominal else {"time_constant": 0.0, "delay": 0.0, "rate_limit": math.inf}
        cands = [float(base["delay"]) + d * dt for d in self.delays]
        self._candidates = []
        for delay in cands:
            act = dict(base, delay=delay)
            ideal = act["time_constant"] == 0.0 and act["delay"] == 0.0 and act["rate_limit"] == math.inf
            c = dict(self.config, actuator=None if ideal else act)
            self._candidates.append(make_config(c))
        sigma = _sensor_columns(src.get("sensor_noise"))[0]
        self._pos_std, self._wind_std, self._wind_speed = filter_stds(src)
        self._rate_std = float(max(sigma[7], sigma[8], 1e-3))
        self._e = self.config["params"].e

    # --- memory -----------------------------------------------------------------------------------

    def _start(self, n: int) -> None:
        super()._start(n)
        self._fc_codes, self._fc_wp = self._codes.copy(), self._wp.copy()  # the told forecasts
        self._kf = WindKalman(n, self.config["control_dt"], self._pos_std, self._wind_std, self.bias_noise, self._e)
        self._replays = [GlideTask(c, n) for c in self._candidates]
        self._scratch = {}
        self._score = np.zeros((len(self._candidates), n))
        self._which = np.zeros(n, dtype=np.int64)  # each parachute's delay candidate
        self._prev_act = np.zeros((n, 2))
        self._est = np.full((n, 14), np.nan)  # the estimated observation (filtered position, identified wind)
        self._predicted_rates = np.full((len(self._candidates), n, 2), np.nan)
        self._prior = np.full((n, 14), np.nan)  # the model's prediction of each parachute's next observation
        a0 = float(self.params.alpha0)
        self._trim_sum = np.full(n, _TRIM_PRIOR * a0)
        self._trim_w = np.full(n, _TRIM_PRIOR)
        self.alpha0 = np.full(n, a0)  # the identified trim of each parachute
        self._active = 0

    def _groups(self, rows: np.ndarray):
        """(candidate, the positions in ``rows`` of the parachutes flying it), per candidate in use."""
        which = self._which[rows]
        for c in np.unique(which):
            yield int(c), np.flatnonzero(which == c)

    # --- one control step ---------------------------------------------------------------------------

    def _episodes(self, o: np.ndarray):
        restart = self._restart.copy()
        # A forecast told at reset stands in _codes/_wp until this step turns it into the identified law.
        self._fc_codes[restart], self._fc_wp[restart] = self._codes[restart], self._wp[restart]
        new, moved = super()._episodes(o)
        if new.any():
            r = np.flatnonzero(new)
            for rep in self._replays:
                _clear_actuator(rep, r)
            self._prev_act[r] = 0.0
            self._score[:, r] = 0.0
            self._which[r] = 0
            self._predicted_rates[:, r] = np.nan
            self._prior[r] = np.nan
        go = moved & ~new
        if go.any() and len(self._replays) > 1:
            r = np.flatnonzero(go)
            err = np.sum((self._predicted_rates[:, r] - o[r, 7:9]) ** 2, axis=-1) / self._rate_std ** 2
            self._score[:, r] = self.delay_memory * self._score[:, r] + np.nan_to_num(err, nan=0.0)
            self._which[r] = np.argmin(self._score[:, r], axis=0)
        self._est = self._estimate(o, new, moved)
        return new, moved

    def _estimate(self, o: np.ndarray, new: np.ndarray, moved: np.ndarray) -> np.ndarray:
        """This step's estimated observation (n, 14) from the observations ``o`` (n, 14) of the
        parachutes that ``moved`` (``new``: their episodes' first): the observer's attitude,
        velocities, rates and height, the filtered position, the identified wind (setting the
        identified law ``_codes``/``_wp``, the filter's departure and the identified trim
        ``alpha0``). A subclass may replace the estimator whole."""
        cfg = self.config
        z1 = cfg["z_ground"] - o[:, 11]
        t = self._steps * cfg["control_dt"]
        go = moved & ~new
        est = o.copy()
        if go.any() and self.blend < 1.0:
            # The attitude, velocities, rates and height: the model's prediction from the last
            # estimate under the command sent, moved toward the measurement by the observer's gain.
            r = np.flatnonzero(go & np.isfinite(self._prior[:, 0]))
            cols = _BLENDED
            innovation = o[np.ix_(r, cols)] - self._prior[np.ix_(r, cols)]
            est[np.ix_(r, cols)] = self._prior[np.ix_(r, cols)] + self._observer_gain(r, innovation) * innovation
            norm = np.hypot(est[r, 2], est[r, 3])
            est[r, 2] /= norm
            est[r, 3] /= norm
        # What the wind filter and the trim identification read: the measurements as they come, or
        # (filtered_inputs) the observer's estimates of attitude, velocities and rates.
        src = est if self.filtered_inputs else o
        air = air_velocity_earth(src, self._e)
        fwind = _forecast_vectors(self._fc_codes, self._fc_wp, o[:, 9:11], z1, t)
        if new.any():
            r = np.flatnonzero(new)
            self._kf.start(r, o[r, 9:11], air[r], fwind[r])
            self._trim_sum[r] = _TRIM_PRIOR * float(self.params.alpha0)
            self._trim_w[r] = _TRIM_PRIOR
        if go.any():
            r = np.flatnonzero(go)
            d = self._fc_wp[r, -1]
            meas = None if self._wind_std is None else o[r, 12]
            self._kf.step(r, o[r, 9:11], air[r], fwind[r], meas, d, speed=self._wind_speed)
            if self.trim_memory is not None:
                # Only a steady glide shows the trim: the canopy neither swinging nor steered hard.
                calm = r[(np.hypot(src[r, 7], src[r, 8]) < _TRIM_RATES)
                         & (np.abs(self._prev_act[r]).max(axis=1) < _TRIM_ACTION)]
                lam = self.trim_memory
                self._trim_sum[calm] = lam * self._trim_sum[calm] + np.arctan2(np.hypot(src[calm, 4], src[calm, 5]),
                                                                               src[calm, 6])
                self._trim_w[calm] = lam * self._trim_w[calm] + 1.0
                # A departure from the nominal trim within the deadband is the steering's, not the trim's.
                dev = self._trim_sum[calm] / self._trim_w[calm] - float(self.params.alpha0)
                self.alpha0[calm] = float(self.params.alpha0) + np.sign(dev) * np.maximum(np.abs(dev) - _TRIM_DEADBAND, 0.0)
        # The identified law: what the rollouts and the guidance fly (its direction included).
        self._codes, self._wp = identified_rows(self._fc_codes, self._fc_wp, self._kf.departure)
        est[:, 9:11] = self._kf.position
        vec = fwind + self._kf.departure
        est[:, 12] = vec[:, 0] * np.cos(self._wp[:, -1]) + vec[:, 1] * np.sin(self._wp[:, -1])
        est[:, 13] = _law(self._codes, self._wp, est[:, 9:11], z1, t)[1]
        return est

    def _observer_gain(self, rows: np.ndarray, innovation: np.ndarray):
        """The observer's weight of each measurement of the blended columns (_BLENDED) against the
        model's prediction, for parachutes ``rows`` whose innovations (measurement minus prediction,
        shape (len(rows), len(_BLENDED))) are given: the fixed ``blend``."""
        return self.blend

    def _state_obs(self) -> np.ndarray:
        return self._est  # the estimates: filtered position, observed attitude and rates, identified wind

    def update(self, obs: np.ndarray) -> np.ndarray:
        """Filter this step's observations (shape (n, 14)), correct the offsets of those due (their
        rollouts from the estimates), and return what the flight's guidance reads: the observation
        predicted where each parachute's command will act (the estimate itself without actuator
        dynamics), with the identified wind."""
        super().update(obs)
        guided = self._est.copy()
        rows = np.arange(self._n)
        for c, sel in self._groups(rows):
            h = _horizon(self._candidates[c])
            if h:
                guided[sel] = self._ahead(c, rows[sel], h)
        self._guided = guided
        return guided

    def _ahead(self, c: int, rows: np.ndarray, h: int) -> np.ndarray:
        """The observations of parachutes ``rows`` predicted ``h`` control steps ahead of their
        estimates, under candidate ``c``'s actuator state and their last commands held."""
        sim = self._scratch_task(("ahead", c, rows.size), self._candidates[c], rows.size)
        sim.X[:] = self._start_states(rows)
        sim.T[:] = self._steps[rows] * self.config["control_dt"]
        sim.target[:] = 0.0
        sim.set_rows(slice(None), wind=WindBatch(self._codes[rows], self._wp[rows]))
        self._fly_identified(sim, rows)
        _copy_actuator(sim, np.arange(rows.size), self._replays[c], rows)
        for _ in range(h):
            obs = sim.step(self._prev_act[rows]).obs
        return obs.astype(np.float64)

    def _fly_identified(self, sim: GlideTask, rows: np.ndarray) -> None:
        """Give the model rows of ``sim`` (one per parachute of ``rows``) the parameters identified
        for those parachutes: the trim ``alpha0`` (a subclass that identifies more sets more)."""
        sim.P[:, _ALPHA0] = self.alpha0[rows]

    def _scratch_task(self, key, cfg: dict, k: int) -> GlideTask:
        sim = self._scratch.get(key)
        if sim is None:
            if len(self._scratch) > 64:
                self._scratch.clear()
            sim = self._scratch[key] = GlideTask(cfg, k)
        return sim

    def act(self, guided: np.ndarray, extra: np.ndarray | None = None, fade: float = 0.0) -> np.ndarray:
        self.guidance.v_trim = np.sin(self.alpha0)  # the guidance's reach at the identified trim
        a = super().act(guided, extra, fade)
        self._record(np.asarray(a, dtype=np.float64).reshape(self._n, 2))
        return a

    def _record(self, a: np.ndarray) -> None:
        """Step every replay's actuator with the commands ``a`` sent, keeping each candidate's
        prediction of the body rates at the next observation (its score)."""
        X = self._start_states(np.arange(self._n))
        T = self._steps * self.config["control_dt"]
        for c, rep in enumerate(self._replays):
            rep.X[:] = X
            rep.T[:] = T
            rep.target[:] = 0.0
            rep.set_rows(slice(None), wind=WindBatch(self._codes, self._wp))
            self._fly_identified(rep, np.arange(self._n))
            obs = rep.step(a).obs
            self._predicted_rates[c] = obs[:, 7:9]
            mine = self._which == c
            self._prior[mine] = obs[mine]
        self._prev_act[:] = a

    # --- rollouts ---------------------------------------------------------------------------------

    def _predict(self, rows: np.ndarray, offsets: np.ndarray, extra: np.ndarray):
        err = np.zeros((rows.size, 2))
        landed = np.zeros(rows.size, dtype=bool)
        for c, sel in self._groups(rows):
            self._active = c
            self.guidance.v_trim = np.sin(self.alpha0[rows[sel]])
            err[sel], landed[sel] = super()._predict(rows[sel], offsets[sel], extra[sel])
        return err, landed

    def _rollout_task(self, k: int) -> GlideTask:
        return self._scratch_task(("rollout", self._active, k), self._candidates[self._active], k)

    def _rollouts(self, rows: np.ndarray):
        sim, z1, left = super()._rollouts(rows)
        self._fly_identified(sim, rows)
        _copy_actuator(sim, np.arange(rows.size), self._replays[self._active], rows)
        self._rollout_prev = self._prev_act[rows].copy()
        return sim, z1, left

    def _flight(self, sim: GlideTask, fly):
        """A rollout's guidance ``fly(obs)`` flown through the predictor: each step's command is
        computed from the state predicted ``horizon`` steps ahead under the rollout's actuator state."""
        h = _horizon(sim.cfg)
        if h == 0:
            return fly
        prev = self._rollout_prev
        rows = np.arange(sim.n)
        pred = self._scratch_task(("pilot", self._active, sim.n), sim.cfg, sim.n)

        def pilot(ob):
            pred.copy_rows(sim, rows)
            _copy_actuator(pred, rows, sim, rows)
            for _ in range(h):
                o = pred.step(prev).obs
            a = fly(o.astype(np.float64))
            prev[:] = a
            return a
        return pilot


def _horizon(cfg: dict) -> int:
    """Control steps ahead a command of task ``cfg`` starts to act: ceil(delay / control_dt), at least
    1 with any actuator dynamics, 0 with an ideal actuator."""
    act = cfg.get("actuator")
    if not act:
        return 0
    return max(1, int(math.ceil(act["delay"] / cfg["control_dt"] - 1e-9)))


def _clear_actuator(task: GlideTask, rows: np.ndarray) -> None:
    if task._m.shape[0]:
        task._m[rows] = 0.0
    if task._hist is not None:
        task._hist[rows] = 0.0
    task._prev_control[rows] = 0.0


def _copy_actuator(dst: GlideTask, dst_rows: np.ndarray, src: GlideTask, src_rows: np.ndarray) -> None:
    """Copy the actuator state (lag outputs, commands in the delay, last control) of ``src``'s rows."""
    if dst._m.shape[0] and src._m.shape[0]:
        dst._m[dst_rows] = src._m[src_rows]
    if dst._hist is not None and src._hist is not None:
        m = min(dst._hist.shape[1], src._hist.shape[1])
        dst._hist[dst_rows] = 0.0
        dst._hist[dst_rows, :m] = src._hist[src_rows, :m]
    dst._prev_control[dst_rows] = src._prev_control[src_rows]
