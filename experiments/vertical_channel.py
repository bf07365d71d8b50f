"""Can the field controller estimate its height from kinematics instead of from the model?

The field controller (agents.estimation.EstimatingPredictorCorrector) estimates the height as it does
attitude, velocities and rates: the nominal model's one-step prediction moved toward each barometer
reading by the fixed weight ``blend`` (0.3). experiments/noise_attribution.py shows that of the
stress matrix's 1 % noise groups, the height's (0.3 L) costs the most on its own: on that script's
40 episodes 0.271 L median, as much as all groups together (0.267). With the model exact, a fixed weight k = 0.3 makes the estimate an
exponential mean of the readings that keeps sqrt(k / (2 - k)) = 0.42 of their noise; a smaller
weight follows a wrong model (experiments/observer_tradeoff.py).

This script tries what a navigation filter does instead. The height obeys kinematics that need no
aerodynamic model: dh/dt = -(l13 u_p + l23 v_p + l33 w) - W_z, the payload's air velocity (u + q e,
v - p e, w) rotated by the measured attitude, plus the vertical wind W_z. A Kalman filter per
parachute over (h, W_z) integrates the measured air data (trapezoid over the control interval) and
updates with each barometer reading:

    h(k+1) = h(k) - dt (vz(k) + vz(k+1)) / 2 - dt W_z(k),     W_z(k+1) = W_z(k) + w,

process variance per step ``(dt sigma_vz)^2`` on h, sigma_vz the hypotenuse of the declared
air-data and attitude noise (each at least ``--floor-air``), measurement variance the declared
barometer noise (at least ``--floor-height``), starting from the first reading. The vertical wind
is a state only with ``vertical_wind``: a random walk of variance ``2 sigma_w^2 / L_w`` per time unit
(the Dryden vertical gust's intensity and scale, from the nominal task's declared turbulence; none
declared: W_z = 0 and the channel is the scalar filter). A wrong aerodynamic model (alpha0 off, an
unknown delay) does not enter the prediction, so the gain can be small without following the model.

Median miss / CEP90 in L on ParachuteGlide-v0 under stress conditions (built from the nominal task,
as the stress matrix does) and on ParachuteGlideField-v0, on the tuning seeds 45000-45099 (disjoint
from the reported 50000-50199, the calibration 0-999 and the training seeds 100000-104999):

    python experiments/vertical_channel.py          # about eight minutes on 2 cores

It printed:

| height estimate | nominal | noise_1pct | noise_3pct | noise_field | alpha0_-10pct | delay_1 | turbulence | Field |
|---|---|---|---|---|---|---|---|---|
| the model's, fixed weight 0.3 (the field controller) | 0.015 / 0.071 | 0.292 / 0.519 | 0.543 / 1.287 | 0.476 / 0.985 | 0.095 / 0.142 | 0.019 / 0.070 | 2.841 / 6.119 | 3.275 / 7.664 |
| kinematic, (h) | 0.012 / 0.065 | 0.190 / 0.354 | 0.403 / 0.922 | 0.498 / 1.206 | 0.090 / 0.135 | 0.017 / 0.070 | 3.461 / 6.654 | 3.427 / 8.531 |
| kinematic, (h, W_z) | 0.012 / 0.065 | 0.190 / 0.354 | 0.403 / 0.922 | 0.498 / 1.206 | 0.090 / 0.135 | 0.017 / 0.070 | 3.461 / 6.654 | 3.188 / 8.265 |

On this task the nominal model declares no turbulence, so the (h, W_z) filter is the scalar one
(its cells equal the row above: a check that the vertical wind state stays out when undeclared).
The kinematic height takes a third off the 1 % noise miss (0.292 -> 0.190 L; 3 %: 0.543 -> 0.403)
and lands the nominal task, alpha0 off and one step of delay as well or better. It pays where the
air moves vertically and the nominal task does not say so: Dryden turbulence (0.1 V0* vertical
gusts) takes the turbulence cell from 2.841 to 3.461 L, because the filter, trusting the integrated
air-relative descent, lags the barometer by the gust's drift. On the Field preset, which declares
its turbulence, the vertical wind state takes the median from 3.427 to 3.188 L (the model's weight:
3.275) with a longer tail (CEP90 8.265 against 7.664). The Field sensors' 0.05 V0* air data,
unannounced on this task (``noise_field``), are noisier than the floors the filter assumes and
cost it 0.476 -> 0.498 L. 100 episodes per cell, no interval: nothing here is claimed beyond the
tuning episodes. Not the field controller's default: the 1 % noise target (1.5 x 0.015 + 0.05 =
0.073 L) is still 2.6 times away, and the shipped Field policies are residuals on the fixed
observer. See the research log ("The height from kinematics").

With the innovation-adaptive observer (adaptive_observer.py) on the other columns and the kinematic
height on top (``python experiments/vertical_channel.py --adaptive --no-field --conditions nominal
noise_1pct alpha0_-10pct delay_1 noise_field turbulence``, about three minutes):

| height estimate | nominal | noise_1pct | alpha0_-10pct | delay_1 | noise_field | turbulence |
|---|---|---|---|---|---|---|
| kinematic, (h, W_z), adaptive observer | 0.012 / 0.065 | 0.183 / 0.323 | 0.090 / 0.135 | 0.017 / 0.070 | 0.447 / 1.100 | 3.461 / 6.654 |
"""

from __future__ import annotations

import argparse
import math

import gymnasium as gym
import numpy as np

import parachute_env  # noqa: F401
from agents.estimation import EstimatingPredictorCorrector
from parachute_env.dynamics import direction_cosines
from parachute_env.envs.task import _sensor_columns, make_config
from observer_tradeoff import print_rows  # (this folder: run as python experiments/...)

CONDITIONS = ("nominal", "noise_1pct", "noise_3pct", "noise_field", "alpha0_-10pct", "delay_1", "turbulence")


def vertical_air_speed(o: np.ndarray, theta, phi, psi, e: float) -> np.ndarray:
    """dz1/dt of the payload relative to the air (positive down) from the air data and rates of
    observations ``o`` (k, 14), rotated by the attitude ``theta, phi, psi`` (k,)."""
    l = direction_cosines(np.sin(theta), np.cos(theta), np.sin(phi), np.cos(phi), np.sin(psi), np.cos(psi))
    return l[2] * (o[:, 4] + o[:, 8] * e) + l[5] * (o[:, 5] - o[:, 7] * e) + l[8] * o[:, 6]


class KinematicHeight(EstimatingPredictorCorrector):
    """**Deployable.** The field controller with its height from a kinematic Kalman filter over
    (h, W_z) (see the module); everything else as EstimatingPredictorCorrector."""

    def __init__(self, config=None, *, vertical_wind: bool = False, floor_height: float = 0.3,
                 floor_air: float = 0.01, **kw):
        self.vertical_wind, self.floor_height, self.floor_air = bool(vertical_wind), float(floor_height), float(floor_air)
        super().__init__(config, **kw)

    def _model(self, cfg):
        super()._model(cfg)
        src = make_config(cfg)
        sigma = _sensor_columns(src.get("sensor_noise"))[0]
        dt = src["control_dt"]
        air = max(float(sigma[4:7].max()), self.floor_air)
        att = max(float(sigma[0:2].max()), self.floor_air)  # rad of attitude tilt -> V0* of vertical speed
        self._r_h = max(float(sigma[11]), self.floor_height) ** 2
        self._q_h = (dt * math.hypot(air, att)) ** 2
        turb = src.get("turbulence")
        self._q_wz = 0.0
        if self.vertical_wind and turb:
            d = turb["dryden"]
            self._q_wz = 2.0 * float(d.sigma[2]) ** 2 / float(d.length[2])

    def _start(self, n):
        super()._start(n)
        self._h = np.full((n, 2), np.nan)  # (h, W_z)
        self._hP = np.zeros((n, 2, 2))
        self._vz = np.zeros(n)  # the last step's air-relative dz1/dt

    def _estimate(self, o, new, moved):
        est = super()._estimate(o, new, moved)
        dt = self.config["control_dt"]
        psi = np.arctan2(est[:, 2], est[:, 3])
        vz = vertical_air_speed(o, est[:, 0], est[:, 1], psi, self._e)
        first = np.flatnonzero(new | (moved & ~np.isfinite(self._h[:, 0])))
        go = np.flatnonzero(moved & ~new & np.isfinite(self._h[:, 0]))
        if first.size:
            self._h[first] = np.column_stack([o[first, 11], np.zeros(first.size)])
            self._hP[first] = np.diag([self._r_h, 0.0])
        if go.size:
            h, wz = self._h[go, 0], self._h[go, 1]
            h = h - 0.5 * dt * (self._vz[go] + vz[go]) - dt * wz
            F = np.array([[1.0, -dt], [0.0, 1.0]])
            P = F @ self._hP[go] @ F.T
            P[:, 0, 0] += self._q_h
            P[:, 1, 1] += self._q_wz * dt
            K = P[:, :, 0] / (P[:, 0, 0] + self._r_h)[:, None]
            nu = o[go, 11] - h
            self._h[go, 0] = h + K[:, 0] * nu
            self._h[go, 1] = wz + K[:, 1] * nu
            self._hP[go] = P - K[:, :, None] * P[:, 0, None, :]
        self._vz[moved] = vz[moved]
        est[moved, 11] = self._h[moved, 0]
        return est


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--n-episodes", type=int, default=100)
    ap.add_argument("--seed", type=int, default=45000)
    ap.add_argument("--floor-height", type=float, default=0.3, help="least barometer std the filter assumes (L)")
    ap.add_argument("--floor-air", type=float, default=0.01, help="least air-data (V0*) and attitude (rad) std it assumes")
    ap.add_argument("--conditions", nargs="+", default=list(CONDITIONS), help="stress conditions on ParachuteGlide-v0")
    ap.add_argument("--no-field", action="store_true", help="leave out the Field preset's column")
    ap.add_argument("--adaptive", action="store_true",
                    help="only the kinematic height on the innovation-adaptive observer (adaptive_observer.py)")
    args = ap.parse_args(argv)
    nominal = gym.make("ParachuteGlide-v0").unwrapped.config
    field = gym.make("ParachuteGlideField-v0").unwrapped.config
    floors = dict(floor_height=args.floor_height, floor_air=args.floor_air)
    rows = [("the model's, fixed weight 0.3 (the field controller)", lambda cfg: EstimatingPredictorCorrector(cfg)),
            ("kinematic, (h)", lambda cfg: KinematicHeight(cfg, **floors)),
            ("kinematic, (h, W_z)", lambda cfg: KinematicHeight(cfg, vertical_wind=True, **floors))]
    if args.adaptive:
        from adaptive_observer import AdaptiveObserver

        class AdaptiveKinematic(KinematicHeight, AdaptiveObserver):
            """**Deployable.** The kinematic height on the adaptive observer's other columns."""

        rows = [("kinematic, (h, W_z), adaptive observer", lambda cfg: AdaptiveKinematic(cfg, vertical_wind=True, **floors))]
    cols = tuple(args.conditions) + (() if args.no_field else ("Field",))
    print("| height estimate | " + " | ".join(cols) + " |\n|---|" + "---|" * len(cols))
    print_rows(rows, nominal, args.conditions, args.n_episodes, args.seed, None if args.no_field else field)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
