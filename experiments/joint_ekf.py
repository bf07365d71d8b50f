"""One extended Kalman filter over the state, the wind's departure and the trim, under the field controller's guidance.

The field controller (agents.estimation.EstimatingPredictorCorrector) estimates in three separate
pieces: a fixed-weight observer of attitude, velocities, rates and height; a Kalman filter of the
position and the wind's departure from the forecast; a running mean of the measured angle of attack
for the trim. experiments/noise_paths.py and experiments/vertical_channel.py show that at 1 %
observation noise each piece lets some of the noise through. Here the three are replaced by one
extended Kalman filter per parachute (its delay identification, Smith predictor, rollouts and
guidance are the field controller's), over

    z = (theta, phi, psi, x1, y1, z1, u, v, w, p, q, b1, b2, d_alpha0):

the 11 states (position relative to the target), the wind's departure b from the told forecast
(earth axes) and the trim's departure from the nominal alpha0. Prediction: one control interval of
the nominal model (the delay candidate the controller flies, its actuator state before the command
sent, the forecast about the mean moved by b, the trim alpha0 + d_alpha0), its Jacobian by forward
differences (14 more rows of the same batched step, ``eps`` apart). Measurement: theta, phi, psi
(from its sine and cosine), u, v, w, p, q, the position, the height and the wind column (the wind's
speed, or its component along the forecast's direction where the columns are estimated).
Measurement stds: the nominal task's declared sensor model, each at least a floor (``FLOORS``).
Process noise per control step: ``Q_STATE`` on the states (the model's own error), a random walk of
the departure of ``Q_B`` per time unit plus 2 sigma_u^2 / L_u where the nominal task declares
turbulence (the Dryden gust's intensity and scale), and ``Q_TRIM`` on the trim (a hidden constant:
nearly none). The trim and the wind's departure are constants to it where nothing else is declared,
so it averages them over the whole flight.

Median miss / CEP90 in L on ParachuteGlide-v0 under stress conditions (built from the nominal task,
as the stress matrix does) and on ParachuteGlideField-v0, on the tuning seeds 45000-45099 (disjoint
from the reported 50000-50199, the calibration 0-999 and the training seeds 100000-104999); the
field controller and the joint filter on the same episodes, an (oracle) check of where the filter's
remaining miss comes from with ``--truth``:

    python experiments/joint_ekf.py                 # about six minutes on 2 cores (--truth: five)

It printed:

| estimator | nominal | noise_1pct | noise_3pct | noise_field | alpha0_-10pct | alpha0_+20pct | CT0_-20pct | CNalpha_-20pct | delay_1 | delay_2 | wind_mean_+30pct | time_periodic | turbulence | crosswind | Field |
|---|---|---|---|---|---|---|---|---|---|---|---|---|---|---|---|
| field controller | 0.015 / 0.071 | 0.292 / 0.519 | 0.543 / 1.287 | 0.476 / 0.985 | 0.095 / 0.142 | 0.059 / 0.109 | 0.446 / 0.858 | 0.084 / 0.201 | 0.019 / 0.070 | 0.019 / 0.098 | 0.019 / 0.208 | 0.715 / 1.349 | 2.841 / 6.119 | 0.749 / 2.688 | 3.275 / 7.664 |
| joint EKF (q_b 1e-08) | 0.000 / 0.000 | 0.129 / 0.260 | 0.229 / 0.522 | 0.327 / 0.727 | 0.000 / 0.000 | 0.002 / 0.060 | 0.804 / 1.122 | 0.102 / 0.162 | 0.000 / 0.000 | 0.000 / 0.000 | 0.000 / 0.001 | 1.606 / 2.577 | 3.726 / 7.605 | 2.744 / 5.118 | 5.457 / 11.426 |

The same filter with a faster-moving departure (``--only-ekf --q-b 1e-4 --conditions nominal
noise_1pct alpha0_-10pct delay_1 time_periodic turbulence crosswind``):

| estimator | nominal | noise_1pct | alpha0_-10pct | delay_1 | time_periodic | turbulence | crosswind | Field |
|---|---|---|---|---|---|---|---|---|
| joint EKF (q_b 0.0001) | 0.000 / 0.000 | 0.207 / 0.420 | 0.000 / 0.000 | 0.000 / 0.000 | 1.373 / 3.495 | 3.685 / 7.521 | 1.204 / 1.607 | 4.710 / 11.785 |

... and with the measurement noise identified from the innovations instead of taken from the
nominal task (covariance matching: the running mean of nu^2 - (H P H')_ii, forgetting factor 0.98,
at least the floors; ``--only-ekf --no-field --conditions nominal noise_1pct noise_3pct noise_field
--r-memory 0.98``):

| estimator | nominal | noise_1pct | noise_3pct | noise_field |
|---|---|---|---|---|
| joint EKF (q_b 1e-08, noise identified (memory 0.98)) | 0.000 / 0.000 | 0.123 / 0.306 | 0.587 / 10.099 | 4.376 / 17.154 |

Where the filter's 1 % noise miss comes from (``--truth``, an oracle: parts of its estimate replaced
by the truth of the env it flies):

| given the truth (oracle) | noise_1pct |
|---|---|
| nothing | 0.129 / 0.260 |
| state | 0.050 / 0.206 |
| trim | 0.131 / 0.325 |
| wind | 0.101 / 0.285 |
| trim, wind | 0.111 / 0.273 |
| state, trim, wind | 0.005 / 0.110 |

Where the model's form is right (the trim, a delay, the wind's mean: constants the filter
identifies) it lands as the oracle does, 0.000 L, where the field controller keeps 0.015-0.095 L of
its separate estimators' bias; observation noise costs it less than half of what it costs the field
controller. Where the wind varies in time or in space faster than its departure's random walk (a
time-periodic wind, turbulence, a crosswind it was not told of) or a parameter it does not identify
is off (C_T0; the Field preset has both), it is worse, and a faster random walk gives back part of that and
loses part of the noise gain. Identifying the noise from the innovations does not help at 1 % and
runs away at 3 % and with the Field sensors (the innovations of a filter that is wrong count as
noise). With its state estimate replaced by the truth it lands at 0.050 L, the stress matrix's
target for a controller whose noise-free median is 0.000 (1.5 x 0.000 + 0.05): the state estimate,
not the wind or the trim, is what stands between. 100 episodes per cell, no interval: nothing here
is claimed beyond the tuning episodes. Not a controller of the package: on the Field preset it
misses by two thirds more than the field controller (5.457 against 3.275 L).

"""

from __future__ import annotations

import argparse
import math

import gymnasium as gym
import numpy as np

import parachute_env  # noqa: F401
from agents.estimation import (_ALPHA0, EstimatingPredictorCorrector, _clear_actuator, _forecast_vectors, _law,
                               filter_stds, identified_rows)
from agents.evaluation import evaluate
from agents.rollouts import bound_task
from parachute_env.dynamics import PHI, PSI, THETA, U, X1, Y1, Z1
from parachute_env.envs.task import _sensor_columns, make_config
from parachute_env.wind import WindBatch
from observer_tradeoff import stress_cells  # (this folder: run as python experiments/...)

CONDITIONS = ("nominal", "noise_1pct", "noise_3pct", "noise_field", "alpha0_-10pct", "alpha0_+20pct", "CT0_-20pct",
              "CNalpha_-20pct", "delay_1", "delay_2", "wind_mean_+30pct", "time_periodic", "turbulence", "crosswind")
#: The filter's states: the 11 of the model, the wind's departure (2), the trim's departure.
NZ = 14
B, TRIM = 11, 13
#: Least measurement stds it assumes (rad, V0*, rad / time, L, L, V0*) where the sensor model says less.
FLOORS = {"attitude": 0.005, "air": 0.005, "rates": 0.0005, "position": 0.1, "height": 0.1, "wind": 0.01}
#: Process noise stds per control step of the states: attitude, velocities, rates, position, z1.
Q_STATE = {"attitude": 1e-4, "velocity": 2e-4, "rates": 1e-4, "position": 1e-4, "z1": 1e-4}
#: Random-walk variance per time unit of the wind's departure where no turbulence is declared, and
#: the trim's std per control step.
Q_B, Q_TRIM = 1e-8, 1e-6


class JointEKF(EstimatingPredictorCorrector):
    """**Deployable.** The field controller on one extended Kalman filter over the state, the wind's
    departure and the trim (see the module). ``q_b``: the departure's random walk where no
    turbulence is declared; ``eps``: the Jacobian's forward-difference step."""

    def __init__(self, config=None, *, q_b: float = Q_B, eps: float = 1e-6, r_memory: float | None = None,
                 r_warmup: int = 10, **kw):
        self.q_b, self.eps = float(q_b), float(eps)
        self.r_memory, self.r_warmup = r_memory, int(r_warmup)
        super().__init__(config, **kw)

    def _model(self, cfg):
        super()._model(cfg)
        src = make_config(cfg)
        sigma = _sensor_columns(src.get("sensor_noise"))[0]
        pos_std, wind_std, _ = filter_stds(src)
        f = FLOORS
        r = np.empty(12)  # theta, phi, psi, u, v, w, p, q, x1, y1, height, wind
        r[0:3] = np.maximum(sigma[0:3], f["attitude"])
        r[3:6] = np.maximum(sigma[4:7], f["air"])
        r[6:8] = np.maximum(sigma[7:9], f["rates"])
        r[8:10] = max(pos_std, f["position"])
        r[10] = max(sigma[11], f["height"])
        r[11] = max(wind_std or 0.0, f["wind"])
        self._r = r ** 2
        self._has_wind = wind_std is not None
        dt = src["control_dt"]
        q = np.zeros(NZ)
        q[[THETA, PHI, PSI]] = Q_STATE["attitude"] ** 2
        q[[U, U + 1, U + 2]] = Q_STATE["velocity"] ** 2
        q[[U + 3, U + 4]] = Q_STATE["rates"] ** 2
        q[[X1, Y1]] = Q_STATE["position"] ** 2
        q[Z1] = Q_STATE["z1"] ** 2
        qb = self.q_b
        turb = src.get("turbulence")
        if turb:
            d = turb["dryden"]
            qb += 2.0 * float(d.sigma[0]) ** 2 / float(d.length[0])
        q[B:B + 2] = qb * dt
        q[TRIM] = Q_TRIM ** 2
        self._q = np.diag(q)

    def _start(self, n):
        super()._start(n)
        self._z = np.full((n, NZ), np.nan)
        self._zP = np.zeros((n, NZ, NZ))
        self._snap = None
        self._nu2 = np.zeros((n, 12))  # running mean of the squared innovations minus their predicted part
        self._nk = np.zeros(n)

    def _record(self, a):
        # The replays' actuator states before this command: where the next prediction starts.
        self._snap = [(rep._m.copy() if rep._m.shape[0] else None, None if rep._hist is None else rep._hist.copy(),
                       rep._prev_control.copy()) for rep in self._replays]
        super()._record(a)

    def _estimate(self, o, new, moved):
        cfg = self.config
        zg, dt = cfg["z_ground"], cfg["control_dt"]
        first = np.flatnonzero(new | (moved & ~np.isfinite(self._z[:, 0])))
        go = np.flatnonzero(moved & ~new & np.isfinite(self._z[:, 0]))
        if first.size:
            self._z[first] = self._measured_state(o[first])
            p0 = np.zeros(NZ)
            r = self._r
            p0[[THETA, PHI, PSI]] = r[0:3]
            p0[U:U + 5] = r[3:8]
            p0[[X1, Y1]] = r[8:10]
            p0[Z1] = r[10]
            p0[B:B + 2] = 0.5 ** 2
            p0[TRIM] = math.radians(2.0) ** 2
            self._zP[first] = np.diag(p0)
            self._nu2[first] = 0.0
            self._nk[first] = 0
        if go.size:
            which = self._which[go]
            for c in np.unique(which):
                rows = go[which == c]
                self._step_filter(int(c), rows, o[rows])
        est = o.copy()
        r = np.flatnonzero(moved)
        z = self._z[r]
        est[r, 0], est[r, 1] = z[:, THETA], z[:, PHI]
        est[r, 2], est[r, 3] = np.sin(z[:, PSI]), np.cos(z[:, PSI])
        est[r, 4:9] = z[:, U:11]
        est[r, 9], est[r, 10] = z[:, X1], z[:, Y1]
        est[r, 11] = zg - z[:, Z1]
        self._kf.s[r, :2] = z[:, [X1, Y1]]
        self._kf.s[r, 2:] = z[:, B:B + 2]
        if self.trim_memory is not None:
            self.alpha0[r] = float(self.params.alpha0) + z[:, TRIM]
        self._codes, self._wp = identified_rows(self._fc_codes, self._fc_wp, self._kf.departure)
        z1 = zg - est[:, 11]
        t = self._steps * dt
        vec = _forecast_vectors(self._fc_codes, self._fc_wp, est[:, 9:11], z1, t) + self._kf.departure
        est[:, 12] = vec[:, 0] * np.cos(self._wp[:, -1]) + vec[:, 1] * np.sin(self._wp[:, -1])
        est[:, 13] = _law(self._codes, self._wp, est[:, 9:11], z1, t)[1]
        return est

    def _measured_state(self, o):
        z = np.zeros((o.shape[0], NZ))
        z[:, THETA], z[:, PHI], z[:, PSI] = o[:, 0], o[:, 1], np.arctan2(o[:, 2], o[:, 3])
        z[:, X1], z[:, Y1], z[:, Z1] = o[:, 9], o[:, 10], self.config["z_ground"] - o[:, 11]
        z[:, U:11] = o[:, 4:9]
        return z

    def _step_filter(self, c, rows, o):
        """Predict parachutes ``rows`` (flying delay candidate ``c``) over the last interval and
        update them with their observations ``o``."""
        cfg, k, m = self.config, rows.size, NZ + 1
        sim = self._scratch_task(("ekf", c, k * m), self._candidates[c], k * m)
        z0 = self._z[rows]
        Z = np.repeat(z0[:, None, :], m, axis=1)
        Z[:, 1:, :] += self.eps * np.eye(NZ)
        Zf = Z.reshape(k * m, NZ)
        sim.X[:] = Zf[:, :11]
        sim.T[:] = np.repeat((self._steps[rows] - 1) * cfg["control_dt"], m)
        sim.target[:] = 0.0
        codes, wp = identified_rows(np.repeat(self._fc_codes[rows], m), np.repeat(self._fc_wp[rows], m, axis=0),
                                    Zf[:, B:B + 2])
        sim.set_rows(slice(None), wind=WindBatch(codes, wp))
        sim.P[:, _ALPHA0] = float(self.params.alpha0) + Zf[:, TRIM]
        _clear_actuator(sim, np.arange(k * m))
        if self._snap is not None:
            act, hist, prev = self._snap[c]
            if act is not None and sim._m.shape[0]:
                sim._m[:] = np.repeat(act[rows], m, axis=0)
            if hist is not None and sim._hist is not None:
                sim._hist[:] = np.repeat(hist[rows], m, axis=0)
            sim._prev_control[:] = np.repeat(prev[rows], m, axis=0)
        sim.step(np.repeat(self._prev_act[rows], m, axis=0))
        Xn = sim.X.reshape(k, m, 11)
        zp = z0.copy()
        zp[:, :11] = Xn[:, 0]
        F = np.zeros((k, NZ, NZ))
        F[:, :11, :] = np.transpose((Xn[:, 1:, :] - Xn[:, :1, :]) / self.eps, (0, 2, 1))
        F[:, 11:, 11:] = np.eye(3)
        P = F @ self._zP[rows] @ np.transpose(F, (0, 2, 1)) + self._q
        H = np.zeros((k, 12, NZ))
        for i, j in enumerate((THETA, PHI, PSI, U, U + 1, U + 2, U + 3, U + 4, X1, Y1)):
            H[:, i, j] = 1.0
        H[:, 10, Z1] = -1.0
        pred = np.column_stack([zp[:, [THETA, PHI, PSI]], zp[:, U:11], zp[:, [X1, Y1]], cfg["z_ground"] - zp[:, Z1],
                                np.zeros(k)])
        meas = np.column_stack([o[:, 0:2], np.arctan2(o[:, 2], o[:, 3]), o[:, 4:12], o[:, 12]])
        use = np.ones(12, dtype=bool)
        if self._has_wind:
            t = self._steps[rows] * cfg["control_dt"]
            w = _forecast_vectors(self._fc_codes[rows], self._fc_wp[rows], zp[:, [X1, Y1]], zp[:, Z1], t) + zp[:, B:B + 2]
            if self._wind_speed:  # the wind's speed along its own direction (linearised at the estimate)
                norm = np.hypot(w[:, 0], w[:, 1])
                safe = np.where(norm > 1e-9, norm, 1.0)
                H[:, 11, B] = np.where(norm > 1e-9, w[:, 0] / safe, 1.0)
                H[:, 11, B + 1] = np.where(norm > 1e-9, w[:, 1] / safe, 0.0)
                pred[:, 11] = norm
            else:  # its component along the forecast's direction
                d = self._fc_wp[rows, -1]
                H[:, 11, B], H[:, 11, B + 1] = np.cos(d), np.sin(d)
                pred[:, 11] = w[:, 0] * np.cos(d) + w[:, 1] * np.sin(d)
        else:
            use[11] = False
        nu = meas - pred
        nu[:, 2] = np.angle(np.exp(1j * nu[:, 2]))
        R = np.broadcast_to(self._r, (k, 12)).copy()
        if self.r_memory is not None:
            # Measurement noise the nominal task does not declare, identified from the innovations:
            # E[nu^2] = (H P H')_ii + R_ii (covariance matching), R at least the floor.
            hph = np.einsum("kij,kjl,kil->ki", H, P, H)
            lam = self.r_memory
            self._nu2[rows] = lam * self._nu2[rows] + (1.0 - lam) * (nu ** 2 - hph)
            self._nk[rows] += 1
            w = 1.0 - lam ** self._nk[rows]  # the running mean's weight so far (debiased)
            ready = self._nk[rows] >= self.r_warmup
            R[ready] = np.maximum(R[ready], self._nu2[rows][ready] / w[ready, None])
        H, nu = H[:, use], nu[:, use]
        Ht = np.transpose(H, (0, 2, 1))
        Rm = np.zeros((k, use.sum(), use.sum()))
        Rm[:, np.arange(use.sum()), np.arange(use.sum())] = R[:, use]
        K = P @ Ht @ np.linalg.inv(H @ P @ Ht + Rm)
        self._z[rows] = zp + np.einsum("kij,kj->ki", K, nu)
        P = (np.eye(NZ) - K @ H) @ P
        self._zP[rows] = 0.5 * (P + np.transpose(P, (0, 2, 1)))


class TruthFedEKF(JointEKF):
    """**Oracle** (a diagnostic): the joint filter with the parts ``given`` of its estimate replaced
    by the truth of the env it is bound to: ``state`` (the estimated observation but the wind
    columns), ``wind`` (the departure, and the wind columns), ``trim``."""

    privileged = True

    def __init__(self, config, given=(), **kw):
        self.given, self._truth_task = tuple(given), None
        super().__init__(config, **kw)

    def bind(self, env):
        self._truth_task = bound_task(env, None, "TruthFedEKF")[1]
        return super().bind(env)

    def _estimate(self, o, new, moved):
        est = super()._estimate(o, new, moved)
        truth = self._truth_task
        if "state" in self.given:
            est[:, :12] = truth._obs[:, :12]
        if "trim" in self.given:
            self.alpha0[:] = truth.P[:, _ALPHA0]
        if "wind" in self.given:
            self._kf.s[:, 2:] = 0.0  # on this task the forecast is the true wind
            self._codes, self._wp = identified_rows(self._fc_codes, self._fc_wp, self._kf.departure)
            est[:, 12:14] = truth._obs[:, 12:14]
        return est


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--n-episodes", type=int, default=100)
    ap.add_argument("--seed", type=int, default=45000)
    ap.add_argument("--conditions", nargs="+", default=list(CONDITIONS), help="stress conditions on ParachuteGlide-v0")
    ap.add_argument("--q-b", type=float, default=Q_B, help="the departure's random walk per time unit")
    ap.add_argument("--r-memory", type=float, default=None,
                    help="identify the measurement noise from the innovations with this forgetting factor")
    ap.add_argument("--only-ekf", action="store_true", help="leave out the field controller's row")
    ap.add_argument("--no-field", action="store_true", help="leave out the Field preset's column")
    ap.add_argument("--truth", action="store_true",
                    help="instead: the (oracle) filter at noise_1pct with parts of its estimate replaced by the truth")
    args = ap.parse_args(argv)
    nominal = gym.make("ParachuteGlide-v0").unwrapped.config
    if args.truth:
        print("| given the truth (oracle) | noise_1pct |\n|---|---|")
        for given in ((), ("state",), ("trim",), ("wind",), ("trim", "wind"), ("state", "trim", "wind")):
            cell = stress_cells(lambda cfg, g=given: TruthFedEKF(cfg, given=g, q_b=args.q_b), nominal, ["noise_1pct"],
                                args.n_episodes, args.seed)[0]
            print(f"| {', '.join(given) or 'nothing'} | {cell} |", flush=True)
        return 0
    field = gym.make("ParachuteGlideField-v0").unwrapped.config
    rows = [] if args.only_ekf else [("field controller", lambda cfg: EstimatingPredictorCorrector(cfg))]
    tail = "" if args.r_memory is None else f", noise identified (memory {args.r_memory:g})"
    rows.append((f"joint EKF (q_b {args.q_b:g}{tail})", lambda cfg: JointEKF(cfg, q_b=args.q_b, r_memory=args.r_memory)))
    cols = tuple(args.conditions) + (() if args.no_field else ("Field",))
    print("| estimator | " + " | ".join(cols) + " |\n|---|" + "---|" * len(cols))
    for label, make in rows:
        cells = stress_cells(make, nominal, args.conditions, args.n_episodes, args.seed)
        if not args.no_field:
            s = evaluate(make(field), args.n_episodes, seed=args.seed, env_id="ParachuteGlideField-v0").to_dict()
            cells.append(f"{s['median_miss']:.3f} / {s['cep90']:.3f}")
        print(f"| {label} | " + " | ".join(cells) + " |", flush=True)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
