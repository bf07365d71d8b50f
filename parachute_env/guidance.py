"""A classical guidance law for the ParachuteGlide envs: predict the landing point, turn the glide.

It lives with the model because the envs use it too: a preset with ``target_reachable`` places each
target where this law, aimed at a drawn point, actually lands (:mod:`parachute_env.envs.task`).
:mod:`agents.guidance` presents it as the steering baseline, with its calibrated variant.


:class:`GuidanceController` maps observations of ``ParachuteGlide-v0`` (one, shape (14,), or a
batch, shape (N, 14)) to steering actions in [-1, 1]. It is what a flight-dynamics engineer would
write for this model: no learning, three nested loops, every gain a documented number.

Why the loops look the way they do (nondimensional units of :mod:`parachute_env.dynamics`):

* The canopy is axisymmetric. Its steady glide has the symmetry axis vertical and the air velocity
  at the trim angle alpha0 from it, in *any* azimuth: the glide direction chi is a neutral mode, and
  the glide speed V_h = |V| sin(alpha0) (about 0.42 V0*) is fixed by the trim. The steering moments
  cannot make the canopy glide faster or slower for long, only change where it glides.
* The force along the axis carries the weight (g = C_T0 / 2k = 0.35 as an acceleration). Tilting the
  canopy by a small angle tau toward a horizontal direction tilts that force and accelerates the
  mass horizontally by about g tau that way: a bank-to-turn. A tilt across the air velocity turns
  it at chi' ~ g tau / V_h (0.83 tau rad per time unit).
* The wind (1 V0* by default) is faster than the glide (0.42), so the parachute cannot penetrate;
  what it can reach at touchdown is a disc of radius V_h t_go around the point where the wind alone
  would carry it.
* An uncontrolled pulse excites a coning motion (the lateral pendulum, neutrally stable at about
  0.178 rad per time unit, coupled to the longitudinal modes), which swings the glide direction
  round and round. The attitude loop therefore has to damp the body rates p, q.
"""

from __future__ import annotations

import dataclasses
from typing import Any

import numpy as np

from .dynamics import direction_cosines
from .envs.config import make_config

__all__ = ["GuidanceGains", "GuidanceController", "TURN_AROUND_GAINS"]


@dataclasses.dataclass(frozen=True)
class GuidanceGains:
    """Gains of :class:`GuidanceController` (nondimensional: lengths L, times L/V0*, angles rad).

    The defaults come from a grid search over the fields below on training seeds 0-49 of the
    default env, ranked by mean miss (the search itself is not kept in the repository). What it
    found: the 1 / t_go term matters most (compare ``evaluate(GuidanceController(k_tgo=0.0), 100,
    1000)`` with the default); stiffer attitude loops help a little; extrapolating the shear and
    planning with less than the full reach made it worse.

    Attributes
    ----------
    k_att : float
        Attitude stiffness: angular acceleration per radian of tilt error (1/time^2).
    k_rate : float
        Rate damping: angular acceleration per unit body rate p, q (1/time).
    k_chi : float
        Turn rate commanded per radian of glide-direction error (1/time).
    k_tgo : float
        Extra turn-rate gain that grows as 1 / t_go (proportional-navigation-like): late errors
        need fast turns because little time is left to fly them out (1/time * time).
    k_turn : float
        Turn rate commanded per radian of glide-direction error *beyond* ``turn_error`` (1/time): a
        turn-around term. Early in a descent k_tgo / t_go is small (5 / 66 per time unit at the
        start), so a target behind the glide is turned toward over tens of time units while the
        canopy glides away from it, and the law, whose reach V_h t_go counts no turn, runs out of
        height on the way back. 0 (the default, the law the targets of ``target_reachable`` are
        placed with) leaves the law as it was; :data:`TURN_AROUND_GAINS` is the tuned setting.
    turn_error : float
        Glide-direction error (rad) beyond which ``k_turn`` acts.
    turn_rate_gate : float
        If > 0, ``k_turn`` acts only while the body rates are below it, ``|(p, q)| < turn_rate_gate``
        (rad/time): while the canopy swings hard the glide direction read from the air velocity
        swings with it, and the term would turn on that noise. 0 (the default): no gate.
    turn_rate_max : float
        Largest commanded turn rate of the glide direction (rad/time).
    tilt_max : float
        Largest commanded tilt of the symmetry axis from the vertical (rad).
    k_speed : float
        Along-track acceleration per unit error of the horizontal air speed (1/time): a weak
        regulation of the glide speed to its trim value, which damps the longitudinal oscillation
        through the tilt loop.
    wind_shear_horizon : float
        Height over which the observed shear dV_w/dz1 is extrapolated when the wind over the rest of
        the descent is predicted (L); 0 uses the current wind only.
    reach_margin : float
        Fraction of the remaining reach V_h t_go the guidance plans to use; below 1 the excess reach
        is burnt early by flying off the target bearing (see :meth:`GuidanceController.__call__`).
    aim_x, aim_y : float
        Aim point relative to the target in earth axes (L); 0 aims at the target.
        :func:`agents.evaluation.calibrated_controller` sets them to minus the median landing offset of the
        controller's other gains on training seeds, which removes the baseline's systematic bias:
        with the default env it lands 0.28 L short along the wind on average (offset mean from
        ``parachute-glide evaluate --n-episodes 1000 --seed 0 --calibration-episodes 0 --no-policy``)
        and 0.27 L at the median (``calibrated_controller().gains.aim_x``), an error of its
        straight-glide, current-wind landing prediction that no gain of the grid search removed.
    """

    k_att: float = 1.0
    k_rate: float = 0.7
    k_chi: float = 0.0
    k_tgo: float = 5.0
    k_turn: float = 0.0
    turn_error: float = 1.0
    turn_rate_gate: float = 0.0
    turn_rate_max: float = 0.4
    tilt_max: float = 0.5
    k_speed: float = 0.0
    wind_shear_horizon: float = 0.0
    reach_margin: float = 1.0
    aim_x: float = 0.0
    aim_y: float = 0.0

    def __post_init__(self) -> None:
        for field in dataclasses.fields(self):
            value = getattr(self, field.name)
            if isinstance(value, bool) or not isinstance(value, (int, float, np.integer, np.floating)):
                raise ValueError(f"guidance gain {field.name} must be a real number, got {value!r}")
            if not np.isfinite(value):
                raise ValueError(f"guidance gain {field.name} must be finite, got {value}")
        for name in ("k_turn", "turn_error", "turn_rate_gate", "turn_rate_max", "tilt_max", "reach_margin"):
            if getattr(self, name) < 0.0:
                raise ValueError(f"guidance gain {name} must be >= 0, got {getattr(self, name)}")


#: The turn-around setting of :class:`GuidanceGains` (``GuidanceController(**TURN_AROUND_GAINS)``):
#: a heading error beyond 1 rad is turned at 0.2 rad per time unit and radian more.
TURN_AROUND_GAINS = {"k_turn": 0.2, "turn_error": 1.0}


class GuidanceController:
    """Landing-point guidance with a bank-to-turn tilt loop and rate damping.

    Parameters
    ----------
    config : dict, optional
        The environment config (keys of ``parachute_env.envs.DEFAULT_CONFIG``); only ``params``
        (alpha0, C_T0, k) and ``control_authority`` are used. Defaults to the env's defaults;
        validated as the env validates it.
    **gains : float
        Overrides of the fields of :class:`GuidanceGains`.

    Notes
    -----
    With the observation of the env (theta, phi, psi, air velocity (u, v, w) in body axes, body
    rates p, q, offset (dx, dy) = payload - target, height h, wind V_w along +x1), each call does:

    1. **State in earth axes.** With the 3-2-1 direction cosines L (body = L earth), the air
       velocity in earth axes is ``V = L^T (u, v, w)``: horizontal part V_h (speed |V_h|, direction
       chi), descent rate V_z. The body axis z (toward the payload) is the third row of L.
    2. **Landing prediction.** Time to go ``t_go = h / V_z``; predicted wind over the rest of the
       descent ``W = V_w + dV_w/dz1 * min(h, H) / 2`` (H = ``wind_shear_horizon``; the shear law is
       periodic in height, so it is only extrapolated a little); the air-mass displacement needed to
       land on the target is ``A = -(dx, dy) - W (cos chi_w, sin chi_w) t_go``
       (chi_w the direction the wind blows toward, :attr:`wind_direction`: the config's wind's, or
       a forecast's, :meth:`on_reset`; 0 is +x1). Flying the trim glide straight along A
       lands on the target exactly when ``|A| = V_h t_go``.
    3. **Guidance (where to glide).** With ``rho = |A| / (m V_h t_go)`` (m = ``reach_margin``):
       if rho >= 1 glide along A (``chi_c = atan2(A)``); if rho < 1 the canopy has reach to spare,
       and gliding at ``chi_c = atan2(A) +/- arccos(rho)`` (the side nearer the present heading)
       makes the along-A progress exactly |A| over t_go while the cross-track part is re-aimed at
       every step, so the path bends into an arc that ends on the target.
    4. **Turn loop (how to turn).** Commanded turn rate ``omega = clip((k_chi + k_tgo / t_go)
       wrap(chi_c - chi), +/- turn_rate_max)``; the lateral acceleration ``V_h omega`` needs a canopy tilt
       ``tau = V_h omega / g`` across the glide (g = C_T0 / 2k), plus an along-track tilt
       ``k_speed (V_trim - |V_h|) / g``; the tilt vector is limited to ``tilt_max``.
    5. **Attitude loop (how to tilt).** The desired axis is ``z_d ~ (tau_x, tau_y, -1)``-tilted
       vertical (the canopy leans toward the acceleration); the error rotation ``e = z_b x z_d`` in
       body axes gives ``M_p = k_att e_x - k_rate p`` and ``M_q = k_att e_y - k_rate q``. The rate
       terms are what damps the lateral pendulum (p, phi) and the pitch oscillation (q); as a PD on
       a double integrator, k_att = 1, k_rate = 0.7 give a natural frequency of 1 rad/time, more
       than five times the pendulum's 0.178, with damping ratio 0.35 (the aerodynamic and gravity
       moments add stiffness and damping of their own).
    6. **Saturation.** action = clip(M / control_authority, -1, 1).

    Examples
    --------
    >>> import gymnasium as gym, parachute_env
    >>> from parachute_env.guidance import GuidanceController
    >>> env = gym.make("ParachuteGlide-v0")
    >>> ctrl = GuidanceController()
    >>> obs, info = env.reset(seed=0)
    >>> ctrl(obs).shape
    (2,)
    """

    def __init__(self, config: dict | None = None, **gains: Any) -> None:
        cfg = make_config(config)  # the env's own validation: a misspelt key is an error
        self.gains = GuidanceGains(**gains)
        params = cfg["params"]
        self.authority = float(cfg["control_authority"])
        self.g = params.CT0 / (2.0 * params.k)
        # Trim glide speed: at alpha0 the axial force carries the weight, C_T0 V^2 / 2k = g, so
        # |V| = 1 (V0* is the trim speed) and V_h = sin(alpha0).
        self.v_trim = float(np.sin(params.alpha0))
        #: The direction the wind blows toward (rad from +x1 toward +y1), one number or one per
        #: parachute: the observed wind speed is along it. The nominal wind's (the config's) until
        #: :meth:`set_wind_direction` or :meth:`on_reset` tells another.
        self.wind_direction = float(getattr(cfg["wind"], "direction", 0.0) or 0.0)

    def set_wind_direction(self, direction) -> None:
        """Fly with the wind blowing toward ``direction`` (rad; one number, or one per parachute
        of the batches that follow)."""
        d = np.asarray(direction, dtype=np.float64)
        if d.ndim > 1 or not np.isfinite(d).all():
            raise ValueError(f"wind direction must be a finite number or a 1-D array of them, got {direction!r}")
        self.wind_direction = float(d) if d.ndim == 0 else d.copy()

    def on_reset(self, info: dict | None = None, rows=None) -> None:
        """Take the wind direction of each new episode's forecast, ``info["wind_forecast"]`` (the
        kernel row (6,): code, four parameters, direction; one row per parachute of a vector env;
        with a vector info's ``"_wind_forecast"`` mask, only the rows it marks), where the env
        tells one. ``rows`` (indices or mask) restricts it further."""
        forecast = None if info is None else info.get("wind_forecast")
        if forecast is None:
            return
        f = np.asarray(forecast, dtype=np.float64)
        d = f[..., -1]
        if d.ndim == 0:
            self.set_wind_direction(float(d))
            return
        mask = info.get("_wind_forecast")
        mask = np.ones(d.shape[0], dtype=bool) if mask is None else np.asarray(mask, dtype=bool).reshape(d.shape[0])
        if rows is not None:
            keep = np.zeros(d.shape[0], dtype=bool)
            keep[rows] = True
            mask &= keep
        cur = np.broadcast_to(np.asarray(self.wind_direction, dtype=np.float64), d.shape).copy()
        cur[mask] = d[mask]
        self.set_wind_direction(cur)

    def __call__(self, obs: np.ndarray) -> np.ndarray:
        """Steering action(s) for observation(s).

        Parameters
        ----------
        obs : array_like, shape (14,) or (N, 14)

        Returns
        -------
        numpy.ndarray, float32, shape (2,) or (N, 2)
            Roll and pitch steering commands in [-1, 1].
        """
        o = np.asarray(obs, dtype=np.float64)
        if o.shape[-1:] != (14,) or o.ndim not in (1, 2):
            raise ValueError(f"obs must have shape (14,) or (N, 14), got {o.shape}")
        gains = tuple(getattr(self.gains, k) for k in GAIN_ORDER)
        mp, mq = guidance_law(*np.moveaxis(o, -1, 0), np.asarray(self.wind_direction), gains, self.g, self.v_trim)
        # 6. Saturation (steps 1-5: guidance_law).
        act = np.stack([mp, mq], axis=-1) / self.authority
        act = np.clip(np.nan_to_num(act, nan=0.0, posinf=1.0, neginf=-1.0), -1.0, 1.0)
        return act.astype(np.float32)


#: The order of the gains in :func:`guidance_law`'s ``gains`` (GuidanceGains' fields).
GAIN_ORDER = ("k_att", "k_rate", "k_chi", "k_tgo", "k_turn", "turn_error", "turn_rate_gate", "turn_rate_max",
              "tilt_max", "k_speed", "wind_shear_horizon", "reach_margin", "aim_x", "aim_y")


def _op(func, n: int):
    """One of the law's elementwise operations: ``func`` (numpy's) of ``n`` arguments, as a
    function of its own, which the compiled target probes (parachute_env.envs._probe_kernels)
    overload with its scalar form on floats (math's functions, min, max, a conditional): so one
    source of the law serves both."""
    return {1: lambda a: func(a), 2: lambda a, b: func(a, b), 3: lambda a, b, c: func(a, b, c)}[n]


_sin, _cos, _arccos, _sqrt, _any = (_op(f, 1) for f in (np.sin, np.cos, np.arccos, np.sqrt, np.any))
_hypot, _atan2, _maximum, _minimum = (_op(f, 2) for f in (np.hypot, np.arctan2, np.maximum, np.minimum))
_clip, _select = _op(np.clip, 3), _op(np.where, 3)


def guidance_law(th, ph, sp, cp, u, v, w, p, q, dx, dy, h, vw, dvw, chi_w, gains, g, v_trim):
    """The moments (Mp, Mq) the guidance law commands, elementwise: the observation's columns
    (numpy arrays of one shape, or, compiled, floats), the wind direction chi_w (rad), the gains
    in :data:`GAIN_ORDER`, the law's g and trim glide speed. :meth:`GuidanceController.__call__`
    saturates them into actions; compiled, the target probes of
    :mod:`parachute_env.envs._probe_kernels` fly it."""
    k_att, k_rate, k_chi, k_tgo, k_turn = gains[0], gains[1], gains[2], gains[3], gains[4]
    turn_error, turn_rate_gate, turn_rate_max, tilt_max, k_speed = gains[5], gains[6], gains[7], gains[8], gains[9]
    shear_h, reach_margin, aim_x, aim_y = gains[10], gains[11], gains[12], gains[13]
    dx, dy = dx - aim_x, dy - aim_y  # offset from the aim point
    # obs carries sin psi and cos psi, not psi
    l11, l12, l13, l21, l22, l23, l31, l32, l33 = direction_cosines(_sin(th), _cos(th), _sin(ph), _cos(ph), sp, cp)

    # 1. Air velocity in earth axes.
    vx = l11 * u + l21 * v + l31 * w
    vy = l12 * u + l22 * v + l32 * w
    vz = l13 * u + l23 * v + l33 * w
    vh = _hypot(vx, vy)
    chi = _atan2(vy, vx)

    # 2. Landing prediction. The descent rate is floored so t_go stays finite in a wild swing.
    t_go = _maximum(h, 0.0) / _maximum(vz, 0.3)
    wind = vw + 0.5 * dvw * _minimum(_maximum(h, 0.0), shear_h)
    ax = -dx - wind * t_go
    ay = -dy
    if _any(chi_w != 0.0):
        # The wind blows toward chi_w: its drift over t_go is along (cos chi_w, sin chi_w).
        drift = wind * t_go
        turned = chi_w != 0.0
        ax = _select(turned, -dx - drift * _cos(chi_w), ax)
        ay = _select(turned, -dy - drift * _sin(chi_w), ay)
    a_norm = _hypot(ax, ay)
    bearing = _atan2(ay, ax)

    # 3. Guidance: spend the reach that is left so the arc ends on the target.
    reach = reach_margin * v_trim * t_go
    rho = _clip(a_norm / _maximum(reach, 1e-9), 0.0, 1.0)
    offset = _arccos(rho)
    side = _select(_wrap(chi - bearing) >= 0.0, 1.0, -1.0)
    chi_c = bearing + side * offset

    # 4. Turn loop -> desired horizontal acceleration -> canopy tilt (bank-to-turn).
    err = _wrap(chi_c - chi)
    omega = (k_chi + k_tgo / _maximum(t_go, 1.0)) * err
    if k_turn:
        turn = k_turn * (err - _clip(err, -turn_error, turn_error))
        if turn_rate_gate > 0.0:
            turn = _select(_hypot(p, q) < turn_rate_gate, turn, 0.0)
        omega = omega + turn
    omega = _clip(omega, -turn_rate_max, turn_rate_max)
    a_lat = v_trim * omega
    a_lon = k_speed * (v_trim - vh)
    cx, sx = _cos(chi), _sin(chi)
    tx = (a_lon * cx - a_lat * sx) / g
    ty = (a_lon * sx + a_lat * cx) / g
    tilt = _hypot(tx, ty)
    scale = _minimum(1.0, tilt_max / _maximum(tilt, 1e-12))
    tx, ty = tx * scale, ty * scale

    # 5. Attitude loop. Body z points from the canopy to the payload (down); leaning the canopy
    # toward +tau means body z, seen from the payload, points up-and-toward -tau... i.e. the
    # desired body z in earth axes is (-tau_x, -tau_y, 1) normalised.
    zn = _sqrt(1.0 + tx * tx + ty * ty)
    zdx, zdy, zdz = -tx / zn, -ty / zn, 1.0 / zn
    ex = l32 * zdz - l33 * zdy
    ey = l33 * zdx - l31 * zdz
    ez = l31 * zdy - l32 * zdx
    ebx = l11 * ex + l12 * ey + l13 * ez
    eby = l21 * ex + l22 * ey + l23 * ez
    return k_att * ebx - k_rate * p, k_att * eby - k_rate * q


def _wrap(a):
    """Angle wrapped to [-pi, pi)."""
    return (a + np.pi) % (2.0 * np.pi) - np.pi
