"""The predictor-corrector on one extended Kalman filter over the state, the wind and the model's parameters.

:class:`agents.estimation.EstimatingPredictorCorrector` (the field controller) estimates in three
separate pieces: a fixed-weight observer of attitude, velocities, rates and height, a Kalman filter
of the position and the wind's departure from the forecast, and a running mean of the measured
angle of attack for the trim. :class:`EKFPredictorCorrector` replaces the three by one extended
Kalman filter per parachute, and keeps the rest (the delay identification, the Smith predictor of
the nominal actuator, the rollouts and the guidance, which fly the identified parameters). Its state

    z = (theta, phi, psi, x1, y1, z1, u, v, w, p, q, b1, b2, dP_1, ..., dP_m)

holds the 11 states of the model (the position relative to the target), the wind's departure ``b``
from the told forecast (earth axes: the forecast profile blows about the mean wind vector
``m_f d_f + b``, as the field controller's identified law) and the departures of m model parameters
from their nominal values (``params``; by default :data:`IDENTIFIED`, the six the Field preset
hides).

**Prediction.** One control interval of the nominal model: the delay candidate the controller flies,
with its actuator state before the command sent, in the identified wind, with the identified
parameters. The Jacobian comes from forward differences: 13 + m more rows of the same batched
:class:`~parachute_env.envs.task.GlideTask` step, ``eps`` apart (no derivative is written by hand, so
the filter's model is the simulator's own, actuator included). The wind's departure and the
parameters are random walks.

**Measurement.** theta, phi, psi (from its sine and cosine), u, v, w, p, q, the position, the height
and the wind column (the wind's speed, linearised at the estimate, or its component along the
forecast's direction where the columns are estimated; none without wind columns).

**Noise.** Measurement stds: the nominal task's declared sensor model (``config["sensor_noise"]``;
the position's with three steps of its bias's walk, the estimated wind column's from the air data
and the GNSS velocity), each at least a floor (:data:`FLOORS`). Process noise per control step:
:data:`Q_STATE` on the states (the model's own error), a random walk of the wind's departure of
``q_b`` per time unit, the parameters :data:`Q_PARAM` of their nominal values (hidden constants);
their prior std is the declared range's (uniform) where the nominal task declares
``params_ranges``, else 2 deg for alpha0 and 10 % of the nominal value for the others. Where the
nominal task declares turbulence, its Dryden intensities and scales add their share (``gust_noise``):
2 sigma_u^2 / L_u per time unit to the departure's walk, the largest component's Gauss-Markov
increment max(2 sigma^2 / L) dt to each air-velocity component, and the gust's displacement
(dt sigma)^2 to the position and the height. Where the nominal task draws each episode's wind from
declared altitude-periodic laws and does not tell it (``wind_amplitude_range`` and
``wind_omega_range`` without a forecast, the Gusty task), the departure is a difference of two
sinusoids, and walks as a Gauss-Markov departure of their variance at the faster one's rate:
(A_max^2 + A_nominal^2) omega_max per time unit more. The identified mass ratio, inertia and trim are held
where the model is defined (:data:`POSITIVE`: positive; alpha0 below 90 deg). Where nothing is declared, the parameters and the wind's departure are
constants to it: it averages them over the whole flight.

**Divergence.** A filter whose estimate is not finite, or one of whose identified parameters lies
more than :data:`DIVERGED` times its nominal magnitude (or its prior std, where larger) from it or
left where the model is defined (:data:`POSITIVE`), has lost its parachute: it restarts from that
parachute's observation with the nominal parameters and the prior covariance, and the restart is
counted (``filter_restarts``; ``python experiments/filter_restarts.py`` counts them on every task's
held-out episodes and in the stress matrix's cells).

What it is good for, and what not (tuning episodes, ``python experiments/joint_ekf.py``): where the
model's form is right and only its constants are off (the trim, C_T0, C_Nalpha, an undeclared delay,
the wind's mean) it identifies them and lands as the oracle does; it takes a quarter to a half off
the field controller's miss under observation noise; on the Field preset (which declares its
turbulence) it lands closer. A wind that varies in time or a crosswind the nominal task does not announce, and
turbulence it is not told of, it follows worse than the field controller, whose observer trusts the
measurements more; so it does winds drawn per episode and not told (the Gusty task, the
leaderboard's Gusty block), where the field controller's identifier of the altitude-periodic law
leads.

Compute per decision: the field controller's (its rollout, predictor and delay replays) plus one
batched model step of (14 + m) rows per parachute and a few (13 + m)-square matrix products.
"""

from __future__ import annotations

import math

import numpy as np

from parachute_env.dynamics import PHI, PSI, THETA, U, X1, Y1, Z1
from parachute_env.envs.task import _sensor_columns, make_config
from parachute_env.params import FIELDS
from parachute_env.validate import finite_real
from parachute_env.wind import WindBatch

from .estimation import (_BIAS_PRIOR, EstimatingPredictorCorrector, _clear_actuator, _forecast_vectors, _law,
                         filter_stds, identified_rows)
from .predictor import _NOT_GIVEN

__all__ = ["EKFPredictorCorrector", "IDENTIFIED", "FLOORS", "Q_STATE", "Q_B", "Q_PARAM", "POSITIVE", "DIVERGED"]

#: The model parameters identified by default: the six ``ParachuteGlideField-v0`` hides.
IDENTIFIED = ("CNalpha", "CT0", "CTalpha", "alpha0", "i", "k")
#: Least measurement stds the filter assumes where the nominal sensor model says less: attitude
#: (rad), air velocity (V0*), rates (rad per time unit), position and height (L), wind column (V0*).
FLOORS = {"attitude": 0.005, "air": 0.005, "rates": 0.0005, "position": 0.1, "height": 0.1, "wind": 0.01}
#: Process noise stds per control step of the states (the nominal model's own error): attitude
#: (rad), velocities (V0*), rates, position and z1 (L). Chosen on the tuning seeds 45000-45099.
Q_STATE = {"attitude": 1e-4, "velocity": 2e-4, "rates": 1e-4, "position": 1e-4, "z1": 1e-4}
#: Default random-walk variance per time unit of the wind's departure where no turbulence is declared
#: (V0*^2 per time unit: a constant, all but).
Q_B = 1e-8
#: The identified parameters' random-walk std per control step, relative to their nominal values.
Q_PARAM = 2.3e-6
#: The parameters that must stay positive for the model to be defined (the mass ratio, the
#: inertia, the trim, the lengths): an identified one is held at or above this fraction of its
#: nominal value (a filter that diverged would otherwise hand the model a negative inertia), the
#: trim also below 90 deg. The aerodynamic coefficients are left free.
POSITIVE, POSITIVE_FLOOR = ("R1", "R2", "k", "i", "alpha0"), 1e-3
#: A filter whose identified parameter moved farther than this many times its nominal value's
#: magnitude from it (or its prior std, where that is larger: a nominal value of 0), or left
#: where the model is defined (:data:`POSITIVE`), or whose estimate is not finite, has diverged:
#: it restarts from the parachute's observation, with the nominal parameters (counted in
#: ``filter_restarts``).
DIVERGED = 3.0
#: Where the parameters start in the filter's state (after the 11 states and the departure).
_B, _PARAMS = 11, 13
#: The measurement rows: theta, phi, psi, u, v, w, p, q, x1, y1, height, wind column.
_N_MEAS = 12


class EKFPredictorCorrector(EstimatingPredictorCorrector):
    """**Deployable.** The predictor-corrector on one extended Kalman filter over the 11 states, the
    wind's departure from the forecast and the model parameters ``params`` (see the module); its
    delay identification, Smith predictor, rollouts and guidance are those of
    :class:`~agents.estimation.EstimatingPredictorCorrector`, flying the identified parameters. It
    reads the observations, the nominal task given (its ``params``, ``wind`` (the forecast; a
    reset's ``info["wind_forecast"]`` replaces it per episode), ``sensor_noise``, ``turbulence``,
    ``params_ranges``, ``actuator`` and limits) and its own memory (``privileged = False``).

    Parameters
    ----------
    config, params, forecast, gain, every, max_offset, delays, delay_memory, **gains
        As :class:`~agents.estimation.EstimatingPredictorCorrector` (``params`` is the nominal model).
    identify : sequence of str
        The GlideParams fields the filter identifies (default :data:`IDENTIFIED`); ``()``: none.
    q_b : float
        Random-walk variance per time unit of the wind's departure (V0*^2 per time unit), before
        the declared turbulence's share.
    gust_noise : bool
        Whether declared turbulence also enters the states' process noise (air velocity, position,
        height), not only the departure's walk.
    eps : float
        The Jacobian's forward-difference step.

    Attributes
    ----------
    filter_restarts : int
        How many times a parachute's filter diverged (an estimate not finite, an identified
        parameter more than :data:`DIVERGED` times its nominal magnitude or prior std from it, or
        one held where the model is defined) and restarted from its observation with the nominal
        parameters, over every episode flown.
    """

    def __init__(self, config: dict | None = None, *, params=None, forecast=_NOT_GIVEN, identify=IDENTIFIED,
                 q_b: float = Q_B, gust_noise: bool = True, eps: float = 1e-6, **kw) -> None:
        identify = tuple(identify)
        unknown = [f for f in identify if f not in FIELDS]
        if unknown:
            raise ValueError(f"identify: {unknown} are not GlideParams fields; known: {list(FIELDS)}")
        if len(set(identify)) != len(identify):
            raise ValueError(f"identify names a field twice: {list(identify)}")
        self.identify = identify
        self._cols = np.array([FIELDS.index(f) for f in identify], dtype=np.int64)
        self.nz = _PARAMS + len(identify)
        self.q_b = finite_real("q_b", q_b, nonneg=True)
        self.eps = finite_real("eps", eps, positive=True)
        if not isinstance(gust_noise, (bool, np.bool_)):
            raise ValueError(f"gust_noise must be a bool, got {gust_noise!r}")
        self.gust_noise = bool(gust_noise)
        #: How many times a parachute's filter diverged and restarted (:data:`DIVERGED`), all episodes.
        self.filter_restarts = 0
        ignored = sorted(set(kw) & {"blend", "trim_memory", "filtered_inputs", "bias_noise"})
        if ignored:
            raise ValueError(f"{ignored}: settings of the field controller's separate estimators, which "
                             "EKFPredictorCorrector replaces (its noise: FLOORS, Q_STATE, q_b, Q_PARAM)")
        super().__init__(config, params=params, forecast=forecast, **kw)

    # --- the nominal model's noise ------------------------------------------------------------------

    def _model(self, cfg: dict) -> None:
        super()._model(cfg)
        src = make_config(cfg)
        sigma = _sensor_columns(src.get("sensor_noise"))[0]
        pos_std, wind_std, _ = filter_stds(src)
        f = FLOORS
        r = np.empty(_N_MEAS)
        r[0:3] = np.maximum(sigma[0:3], f["attitude"])
        r[3:6] = np.maximum(sigma[4:7], f["air"])
        r[6:8] = np.maximum(sigma[7:9], f["rates"])
        r[8:10] = max(pos_std, f["position"])
        r[10] = max(sigma[11], f["height"])
        r[11] = max(wind_std or 0.0, f["wind"])
        self._r = r ** 2
        self._has_wind = wind_std is not None
        dt = src["control_dt"]
        q = np.zeros(self.nz)
        q[[THETA, PHI, PSI]] = Q_STATE["attitude"] ** 2
        q[[U, U + 1, U + 2]] = Q_STATE["velocity"] ** 2
        q[[U + 3, U + 4]] = Q_STATE["rates"] ** 2
        q[[X1, Y1]] = Q_STATE["position"] ** 2
        q[Z1] = Q_STATE["z1"] ** 2
        qb = self.q_b
        turb = src.get("turbulence")
        if turb:
            d = turb["dryden"]
            su, sw = float(d.sigma[0]), float(d.sigma[2])
            qb += 2.0 * su ** 2 / float(d.length[0])
            if self.gust_noise:
                # The gusts change the air velocity the model predicts (a Gauss-Markov gust's
                # increment over dt at airspeed 1) and carry the parachute with the air.
                q[U:U + 3] += 2.0 * float(np.max(np.asarray(d.sigma) ** 2 / np.asarray(d.length))) * dt
                q[[X1, Y1]] += (dt * su) ** 2
                q[Z1] += (dt * sw) ** 2
        told = src.get("wind_forecast_error") is not None or src.get("wind_direction_range") is not None
        amplitudes, omegas = src.get("wind_amplitude_range"), src.get("wind_omega_range")
        if not told and amplitudes is not None and omegas is not None:
            # Each episode's wind is drawn from the declared altitude-periodic laws and not told:
            # its departure from the nominal wind is a difference of two sinusoids, walked as a
            # Gauss-Markov departure of their variance at the faster one's rate (a sink rate of at
            # most the airspeed, 1).
            w0 = src["wind"]
            qb += (max(amplitudes) ** 2 + getattr(w0, "amplitude", 0.0) ** 2) * max(max(omegas),
                                                                                  getattr(w0, "omega", 0.0))
        q[_B:_B + 2] = qb * dt
        nominal = self.params.as_array()[self._cols]
        q[_PARAMS:] = (Q_PARAM * np.abs(nominal)) ** 2
        self._q = np.diag(q)
        # The measurement matrix's constant rows (the wind column's depend on the estimate).
        self._H = np.zeros((_N_MEAS, self.nz))
        for i, j in enumerate((THETA, PHI, PSI, U, U + 1, U + 2, U + 3, U + 4, X1, Y1)):
            self._H[i, j] = 1.0
        self._H[10, Z1] = -1.0
        free = np.array([name != "alpha0" for name in self.identify], dtype=bool)
        self._free_cols, self._free_idx = self._cols[free], np.flatnonzero(free)  # set by _fly_identified
        ranges = src.get("params_ranges") or {}
        self._p0 = np.array([(ranges[name][1] - ranges[name][0]) / math.sqrt(12.0) if name in ranges
                             else (math.radians(2.0) if name == "alpha0" else 0.1 * abs(v))
                             for name, v in zip(self.identify, nominal)])

    # --- memory -------------------------------------------------------------------------------------

    def _start(self, n: int) -> None:
        super()._start(n)
        self._z = np.full((n, self.nz), np.nan)
        self._zP = np.zeros((n, self.nz, self.nz))
        self._before = None  # the replays' actuator states before the last command sent
        self._held = np.zeros(n, dtype=bool)  # whose last update had a parameter to hold (_bounded)

    def _record(self, a: np.ndarray) -> None:
        self._before = [(rep._m.copy() if rep._m.shape[0] else None, None if rep._hist is None else rep._hist.copy(),
                         rep._prev_control.copy()) for rep in self._replays]
        super()._record(a)

    @property
    def identified(self) -> dict:
        """Each identified parameter's estimate per parachute (name -> (n,) array; NaN before a
        parachute's first observation)."""
        self._check_ready()
        nominal = self.params.as_array()[self._cols]
        return {name: nominal[j] + self._z[:, _PARAMS + j] for j, name in enumerate(self.identify)}

    # --- the filter -----------------------------------------------------------------------------------

    def _estimate(self, o: np.ndarray, new: np.ndarray, moved: np.ndarray) -> np.ndarray:
        cfg = self.config
        zg, dt = cfg["z_ground"], cfg["control_dt"]
        first = np.flatnonzero(new | (moved & ~np.isfinite(self._z[:, 0])))
        go = np.flatnonzero(moved & ~new & np.isfinite(self._z[:, 0]))
        if first.size:
            self._initialise(first, o[first])
        if go.size:
            which = self._which[go]
            for c in np.unique(which):
                rows = go[which == c]
                self._step_filter(int(c), rows, o[rows])
            # (a parameter whose nominal value is 0: on the scale of its prior std instead)
            scale = np.maximum(np.abs(self.params.as_array()[self._cols]), self._p0)
            z = self._z[go]
            diverged = go[self._held[go] | ~(np.isfinite(z).all(axis=1)
                                              & (np.abs(z[:, _PARAMS:]) <= DIVERGED * scale).all(axis=1))]
            if diverged.size:
                self.filter_restarts += diverged.size
                self._initialise(diverged, o[diverged])
        est = o.copy()
        r = np.flatnonzero(np.isfinite(self._z[:, 0]))  # every parachute with an estimate (moved or not)
        z = self._z[r]
        est[r, 0], est[r, 1] = z[:, THETA], z[:, PHI]
        est[r, 2], est[r, 3] = np.sin(z[:, PSI]), np.cos(z[:, PSI])
        est[r, 4:9] = z[:, U:11]
        est[r, 9], est[r, 10] = z[:, X1], z[:, Y1]
        est[r, 11] = zg - z[:, Z1]
        self._kf.s[r, :2] = z[:, [X1, Y1]]  # what the field controller's code reads: position, departure
        self._kf.s[r, 2:] = z[:, _B:_B + 2]
        if "alpha0" in self.identify:
            self.alpha0[r] = float(self.params.alpha0) + z[:, _PARAMS + self.identify.index("alpha0")]
        self._codes, self._wp = identified_rows(self._fc_codes, self._fc_wp, self._kf.departure)
        z1 = zg - est[:, 11]
        t = self._steps * dt
        vec = _forecast_vectors(self._fc_codes, self._fc_wp, est[:, 9:11], z1, t) + self._kf.departure
        est[:, 12] = vec[:, 0] * np.cos(self._wp[:, -1]) + vec[:, 1] * np.sin(self._wp[:, -1])
        est[:, 13] = _law(self._codes, self._wp, est[:, 9:11], z1, t)[1]
        return est

    def _fly_identified(self, sim, rows: np.ndarray) -> None:
        super()._fly_identified(sim, rows)
        z = np.nan_to_num(self._z[rows, _PARAMS:], nan=0.0)  # no estimate yet: the nominal value
        sim.P[:, self._free_cols] = self.params.as_array()[self._free_cols] + z[:, self._free_idx]

    def _bounded(self, z: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """``z`` with the identified parameters of :data:`POSITIVE` held where the model is defined,
        and which rows had one to hold (a filter that diverged)."""
        nominal = self.params.as_array()[self._cols]
        value = nominal + z[:, _PARAMS:]
        positive = np.array([name in POSITIVE for name in self.identify], dtype=bool)
        lo = np.where(positive, POSITIVE_FLOOR * nominal, -np.inf)
        hi = np.where(np.array([name == "alpha0" for name in self.identify], dtype=bool), 0.5 * math.pi - 1e-3, np.inf)
        out = (value < lo) | (value > hi)
        if out.any():  # (only there: adding and taking away the nominal value would round the rest)
            z[:, _PARAMS:] = np.where(out, np.clip(value, lo, hi) - nominal, z[:, _PARAMS:])
        return z, out.any(axis=1)

    def _initialise(self, rows: np.ndarray, o: np.ndarray) -> None:
        """Start the filters of parachutes ``rows`` from their observations ``o``: the measured
        state, no departure, the nominal parameters, the prior covariance."""
        self._z[rows] = self._measured_state(o)
        r = self._r
        p0 = np.zeros(self.nz)
        p0[[THETA, PHI, PSI]] = r[0:3]
        p0[U:U + 5] = r[3:8]
        p0[[X1, Y1]] = r[8:10]
        p0[Z1] = r[10]
        p0[_B:_B + 2] = _BIAS_PRIOR ** 2
        p0[_PARAMS:] = self._p0 ** 2
        self._zP[rows] = np.diag(p0)

    def _measured_state(self, o: np.ndarray) -> np.ndarray:
        """The filter's state read from first observations ``o`` (k, 14): no departure, the nominal parameters."""
        z = np.zeros((o.shape[0], self.nz))
        z[:, THETA], z[:, PHI], z[:, PSI] = o[:, 0], o[:, 1], np.arctan2(o[:, 2], o[:, 3])
        z[:, X1], z[:, Y1], z[:, Z1] = o[:, 9], o[:, 10], self.config["z_ground"] - o[:, 11]
        z[:, U:11] = o[:, 4:9]
        return z

    def _step_filter(self, c: int, rows: np.ndarray, o: np.ndarray) -> None:
        """Predict parachutes ``rows`` (flying delay candidate ``c``) over the last control interval
        and update them with their observations ``o`` (k, 14)."""
        nz, cfg, k = self.nz, self.config, rows.size
        m = nz + 1
        sim = self._scratch_task(("ekf", c, k * m), self._candidates[c], k * m)
        z0 = self._z[rows]
        Z = np.repeat(z0[:, None, :], m, axis=1)
        Z[:, 1:, :] += self.eps * np.eye(nz)
        Zf = Z.reshape(k * m, nz)
        sim.X[:] = Zf[:, :11]
        sim.T[:] = np.repeat((self._steps[rows] - 1) * cfg["control_dt"], m)
        sim.target[:] = 0.0
        codes, wp = identified_rows(np.repeat(self._fc_codes[rows], m), np.repeat(self._fc_wp[rows], m, axis=0),
                                    Zf[:, _B:_B + 2])
        sim.set_rows(slice(None), wind=WindBatch(codes, wp))
        sim.P[:, self._cols] = self.params.as_array()[self._cols] + Zf[:, _PARAMS:]
        _clear_actuator(sim, np.arange(k * m))
        if self._before is not None:
            act, hist, prev = self._before[c]
            if act is not None and sim._m.shape[0]:
                sim._m[:] = np.repeat(act[rows], m, axis=0)
            if hist is not None and sim._hist is not None:
                sim._hist[:] = np.repeat(hist[rows], m, axis=0)
            sim._prev_control[:] = np.repeat(prev[rows], m, axis=0)
        sim.step(np.repeat(self._prev_act[rows], m, axis=0))
        Xn = sim.X.reshape(k, m, 11)
        zp = z0.copy()
        zp[:, :11] = Xn[:, 0]
        F = np.zeros((k, nz, nz))
        F[:, :11, :] = np.transpose((Xn[:, 1:, :] - Xn[:, :1, :]) / self.eps, (0, 2, 1))
        F[:, 11:, 11:] = np.eye(nz - 11)
        P = F @ self._zP[rows] @ np.transpose(F, (0, 2, 1)) + self._q
        H = np.repeat(self._H[None], k, axis=0)
        pred = np.column_stack([zp[:, [THETA, PHI, PSI]], zp[:, U:11], zp[:, [X1, Y1]], cfg["z_ground"] - zp[:, Z1],
                                np.zeros(k)])
        meas = np.column_stack([o[:, 0:2], np.arctan2(o[:, 2], o[:, 3]), o[:, 4:12], o[:, 12]])
        use = np.ones(_N_MEAS, dtype=bool)
        if self._has_wind:
            t = self._steps[rows] * cfg["control_dt"]
            w = _forecast_vectors(self._fc_codes[rows], self._fc_wp[rows], zp[:, [X1, Y1]], zp[:, Z1], t) + zp[:, _B:_B + 2]
            if self._wind_speed:  # the wind's speed along its own direction, linearised at the estimate
                norm = np.hypot(w[:, 0], w[:, 1])
                safe = np.where(norm > 1e-9, norm, 1.0)
                d = self._fc_wp[rows, -1]
                H[:, 11, _B] = np.where(norm > 1e-9, w[:, 0] / safe, np.cos(d))
                H[:, 11, _B + 1] = np.where(norm > 1e-9, w[:, 1] / safe, np.sin(d))
                pred[:, 11] = norm
            else:  # its component along the forecast's direction
                d = self._fc_wp[rows, -1]
                H[:, 11, _B], H[:, 11, _B + 1] = np.cos(d), np.sin(d)
                pred[:, 11] = w[:, 0] * np.cos(d) + w[:, 1] * np.sin(d)
        else:
            use[11] = False
        nu = meas - pred
        nu[:, 2] = np.angle(np.exp(1j * nu[:, 2]))  # the heading's innovation, wrapped
        H, nu = H[:, use], nu[:, use]
        Ht = np.transpose(H, (0, 2, 1))
        K = P @ Ht @ np.linalg.inv(H @ P @ Ht + np.diag(self._r[use]))
        z = zp + np.einsum("kij,kj->ki", K, nu)
        self._z[rows], self._held[rows] = self._bounded(z)
        P = (np.eye(nz) - K @ H) @ P
        self._zP[rows] = 0.5 * (P + np.transpose(P, (0, 2, 1)))
