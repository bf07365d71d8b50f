"""The target probes of ``config["target_probe"] = "compiled"``: the guidance law flown to the
ground in one compiled loop.

A preset with ``target_reachable`` places each target where the guidance law
(:class:`parachute_env.guidance.GuidanceController`, default gains), aimed at a drawn point, lands
from the episode's start (:meth:`parachute_env.envs.task.GlideTask._reachable_targets`): one flight
of the law per reset. Flown step by step in numpy (``"numpy"``, the default: the Gusty preset's
targets as they always were) the probe costs about an episode's worth of Python calls, ten times
the episode itself. Here the law is compiled: :func:`guidance_action` is the law of
``GuidanceController.__call__`` written for one observation (every operation in the same order;
the elementary functions are the platform's libm, not numpy's, so the actions agree to
round-off: ``tests/test_gusts.py`` checks the two against each other, and the targets they
place), and :func:`fly_guidance` flies it with the task's own compiled step
(:func:`parachute_env.envs._task_kernels.step_all_serial`).
"""

from __future__ import annotations

import math
import sys

import numba as nb
import numpy as np

from .. import _kernels as K
from .. import _numba_cache
from . import _task_kernels as TK

_CACHE = _numba_cache.enable(__file__, _numba_cache.digest(sys._getframe(0).f_code, base=K.SOURCES_DIGEST))
_jit = nb.njit(cache=_CACHE, error_model="numpy")

#: The order of the gains in :func:`guidance_action`'s ``gains`` array (GuidanceGains' fields).
GAIN_ORDER = ("k_att", "k_rate", "k_chi", "k_tgo", "k_turn", "turn_error", "turn_rate_gate", "turn_rate_max",
              "tilt_max", "k_speed", "wind_shear_horizon", "reach_margin", "aim_x", "aim_y")


@_jit
def _wrap(a):
    return (a + math.pi) % (2.0 * math.pi) - math.pi


@_jit
def _clip(x, lo, hi):
    return min(max(x, lo), hi)


@_jit
def guidance_action(o, gains, g, v_trim, authority, chi_w):
    """The guidance law's (float32-rounded) actions for one observation ``o`` (14,), with the
    gains in :data:`GAIN_ORDER`, the law's g and trim speed, the control authority and the wind
    direction chi_w: ``GuidanceController.__call__`` step by step."""
    k_att, k_rate, k_chi, k_tgo, k_turn = gains[0], gains[1], gains[2], gains[3], gains[4]
    turn_error, turn_rate_gate, turn_rate_max, tilt_max, k_speed = gains[5], gains[6], gains[7], gains[8], gains[9]
    shear_h, reach_margin, aim_x, aim_y = gains[10], gains[11], gains[12], gains[13]
    th, ph, sp, cp = float(o[0]), float(o[1]), float(o[2]), float(o[3])
    u, v, w, p, q = float(o[4]), float(o[5]), float(o[6]), float(o[7]), float(o[8])
    dx, dy, h, vw, dvw = float(o[9]) - aim_x, float(o[10]) - aim_y, float(o[11]), float(o[12]), float(o[13])
    st, ct, sf, cf = math.sin(th), math.cos(th), math.sin(ph), math.cos(ph)
    l11, l12, l13 = ct * cp, ct * sp, -st
    l21, l22, l23 = sf * st * cp - cf * sp, sf * st * sp + cf * cp, sf * ct
    l31, l32, l33 = cf * st * cp + sf * sp, cf * st * sp - sf * cp, cf * ct
    vx = l11 * u + l21 * v + l31 * w
    vy = l12 * u + l22 * v + l32 * w
    vz = l13 * u + l23 * v + l33 * w
    vh = math.hypot(vx, vy)
    chi = math.atan2(vy, vx)
    t_go = max(h, 0.0) / max(vz, 0.3)
    wind = vw + 0.5 * dvw * min(max(h, 0.0), shear_h)
    if chi_w != 0.0:
        drift = wind * t_go
        ax = -dx - drift * math.cos(chi_w)
        ay = -dy - drift * math.sin(chi_w)
    else:
        ax = -dx - wind * t_go
        ay = -dy
    a_norm = math.hypot(ax, ay)
    bearing = math.atan2(ay, ax)
    reach = reach_margin * v_trim * t_go
    rho = _clip(a_norm / max(reach, 1e-9), 0.0, 1.0)
    offset = math.acos(rho)
    side = 1.0 if _wrap(chi - bearing) >= 0.0 else -1.0
    chi_c = bearing + side * offset
    err = _wrap(chi_c - chi)
    omega = (k_chi + k_tgo / max(t_go, 1.0)) * err
    if k_turn != 0.0:
        turn = k_turn * (err - _clip(err, -turn_error, turn_error))
        if turn_rate_gate > 0.0 and not math.hypot(p, q) < turn_rate_gate:
            turn = 0.0
        omega = omega + turn
    omega = _clip(omega, -turn_rate_max, turn_rate_max)
    a_lat = v_trim * omega
    a_lon = k_speed * (v_trim - vh)
    cx, sx = math.cos(chi), math.sin(chi)
    tx = (a_lon * cx - a_lat * sx) / g
    ty = (a_lon * sx + a_lat * cx) / g
    tilt = math.hypot(tx, ty)
    scale = min(1.0, tilt_max / max(tilt, 1e-12))
    tx, ty = tx * scale, ty * scale
    zn = math.sqrt(1.0 + tx * tx + ty * ty)
    zdx, zdy, zdz = -tx / zn, -ty / zn, 1.0 / zn
    ex = l32 * zdz - l33 * zdy
    ey = l33 * zdx - l31 * zdz
    ez = l31 * zdy - l32 * zdx
    ebx = l11 * ex + l12 * ey + l13 * ez
    eby = l21 * ex + l22 * ey + l23 * ez
    out = np.empty(2)
    for j, m in enumerate((k_att * ebx - k_rate * p, k_att * eby - k_rate * q)):
        a = m / authority
        if math.isnan(a):
            a = 0.0
        out[j] = float(np.float32(_clip(a, -1.0, 1.0)))
    return out[0], out[1]


@_jit
def fly_guidance(X, T, dt, n_sub, P, codes, wp, C, theta_limit, phi_limit, rate_limit, target, dist,
                 max_abs_theta, effort, X_out, T_out, status, control, reward, reason, obs, max_steps,
                 gains, g, v_trim, authority, chi_w, G, M, A, end_reason, end_point):
    """Fly the guidance law (aimed at each row's target) on every row of a task's arrays until its
    episode ends, at most ``max_steps`` control steps (GlideTask.fly with the compiled law): each
    row's end reason (RUNNING if it did not end) and horizontal position into ``end_reason`` and
    ``end_point``. The arrays are the task's (GlideTask.step's arguments); G, M and A are the
    kernels' "no gusts" and "no actuator"."""
    n = X.shape[0]
    alive = np.ones(n, dtype=np.bool_)
    actions = np.zeros((n, 2))
    for i in range(n):
        end_reason[i] = TK.RUNNING
        w = K.wind_eval(codes[i], wp[i], X[i, 3], X[i, 4], X[i, 5], T[i])
        TK.observe_one(i, X, target, C, w[0], w[2], obs)
    left = n
    for _ in range(max_steps):
        for i in range(n):
            actions[i, 0], actions[i, 1] = guidance_action(obs[i], gains, g, v_trim, authority, chi_w[i])
        TK.step_all_serial(X, T, dt, n_sub, P, codes, wp, actions, C, theta_limit, phi_limit, rate_limit, target,
                           dist, max_abs_theta, effort, X_out, T_out, status, control, reward, reason, obs,
                           G, M, 1.0, actions, actions, control, 0, A, A)
        for i in range(n):
            if alive[i] and reason[i] != TK.RUNNING:
                alive[i] = False
                left -= 1
                end_reason[i] = reason[i]
                end_point[i, 0], end_point[i, 1] = X[i, 3], X[i, 4]
        if left == 0:
            break
    for i in range(n):
        if alive[i]:
            end_point[i, 0], end_point[i, 1] = X[i, 3], X[i, 4]
