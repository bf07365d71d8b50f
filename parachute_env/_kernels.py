"""numba kernels: the RK4 batch integrator compiled from the one source of the physics.

Nothing here restates the equations: :func:`parachute_env.dynamics.rhs`, the wind formulas of
:mod:`parachute_env.wind` and the crossing interpolation of :mod:`parachute_env._interp` are
compiled as they are. Each trajectory runs on its own (one prange iteration), so a descent keeps
only its current state: memory is O(N), not O(N x steps).
"""

from __future__ import annotations

import math

import numba as nb
import numpy as np

from . import _interp, dynamics, wind as _wind

_FASTMATH = {"nsz", "arcp", "contract", "afn", "reassoc"}
_jit = nb.njit(cache=True, fastmath=_FASTMATH, error_model="numpy")

rhs = _jit(dynamics.rhs)
altitude_periodic = _jit(_wind.altitude_periodic)
time_periodic = _jit(_wind.time_periodic)
shear = _jit(_wind.shear)
hermite = _jit(_interp.hermite)
crossing_fraction = _jit(_interp.crossing_fraction)

# Trajectory status codes (parachute_env.simulate.Status).
RUNNING, LANDED, DIVERGED, SINGULAR, TIMEOUT = -1, 0, 1, 2, 3


@_jit
def wind_eval(code, wp, x1, z1, t):
    if code == _wind.ALTITUDE_PERIODIC:
        return altitude_periodic(x1, z1, t, wp[0], wp[1], wp[2], wp[3])
    if code == _wind.TIME_PERIODIC:
        return time_periodic(x1, z1, t, wp[0], wp[1], wp[2], wp[3])
    if code == _wind.SHEAR:
        return shear(x1, z1, t, wp[0], wp[1], wp[2], wp[3])
    return 0.0, 0.0, 0.0, 0.0


@_jit
def deriv(t, x, P, code, wp, Mp, Mq, out):
    Vw, dVdx, dVdz, dVdt = wind_eval(code, wp, x[3], x[5], t)
    r = rhs(x[0], x[1], x[2], x[6], x[7], x[8], x[9], x[10], Vw, dVdx, dVdz, dVdt, Mp, Mq,
            P[0], P[1], P[2], P[3], P[4], P[5], P[6], P[7])
    for j in range(11):
        out[j] = r[j]


@_jit
def rk4_step(t, x, dt, P, code, wp, Mp, Mq, k1, k2, k3, k4, xt, xn):
    """One classical RK4 step from (t, x) into xn; k1 is left holding f(t, x)."""
    deriv(t, x, P, code, wp, Mp, Mq, k1)
    for j in range(11):
        xt[j] = x[j] + 0.5 * dt * k1[j]
    deriv(t + 0.5 * dt, xt, P, code, wp, Mp, Mq, k2)
    for j in range(11):
        xt[j] = x[j] + 0.5 * dt * k2[j]
    deriv(t + 0.5 * dt, xt, P, code, wp, Mp, Mq, k3)
    for j in range(11):
        xt[j] = x[j] + dt * k3[j]
    deriv(t + dt, xt, P, code, wp, Mp, Mq, k4)
    for j in range(11):
        xn[j] = x[j] + dt / 6.0 * (k1[j] + 2.0 * k2[j] + 2.0 * k3[j] + k4[j])


@_jit
def is_diverged(x, div_limit):
    for j in range(11):
        if not math.isfinite(x[j]):
            return True
    for j in range(6, 11):
        if abs(x[j]) > div_limit:
            return True
    return False


@_jit
def advance_one(i, X, T, dt, n_steps, z_ground, P, codes, wp, control, theta_limit, phi_limit, div_limit,
                X_out, T_out, status, max_abs_theta):
    """Advance trajectory i up to n_steps RK4 steps, stopping it at the ground or a failure.

    Trajectory i flies in wind ``codes[i]`` with parameters ``wp[i]`` under the constant steering
    ``control[i]``. On return ``status[i]`` is RUNNING (still airborne), LANDED (X_out, T_out
    interpolated at the crossing of z_ground), DIVERGED (non-finite or |u, v, w, p, q| > div_limit:
    X_out is the last good state) or SINGULAR (|theta| >= theta_limit or |phi| >= phi_limit).
    ``max_abs_theta[i]`` is updated in place.
    """
    x = X[i].copy()
    xn = np.empty(11)
    xt = np.empty(11)
    k1 = np.empty(11)
    k2 = np.empty(11)
    k3 = np.empty(11)
    k4 = np.empty(11)
    t = T[i]
    code = codes[i]
    wpi = wp[i]
    Mp = control[i, 0]
    Mq = control[i, 1]
    st = RUNNING
    mt = max_abs_theta[i]
    for _ in range(n_steps):
        rk4_step(t, x, dt, P, code, wpi, Mp, Mq, k1, k2, k3, k4, xt, xn)
        if is_diverged(xn, div_limit):
            st = DIVERGED
            break
        if xn[5] >= z_ground:
            deriv(t + dt, xn, P, code, wpi, Mp, Mq, k4)
            tau = crossing_fraction(x[5], k1[5], xn[5], k4[5], dt, z_ground)
            for j in range(11):
                x[j] = hermite(x[j], k1[j], xn[j], k4[j], tau, dt)
            x[5] = z_ground
            t += tau * dt
            mt = max(mt, abs(x[0]))
            st = LANDED
            break
        for j in range(11):
            x[j] = xn[j]
        t += dt
        mt = max(mt, abs(x[0]))
        if abs(x[0]) >= theta_limit or abs(x[1]) >= phi_limit:
            st = SINGULAR
            break
    for j in range(11):
        X_out[i, j] = x[j]
    T_out[i] = t
    status[i] = st
    max_abs_theta[i] = mt


@nb.njit(cache=True, parallel=True, fastmath=_FASTMATH, error_model="numpy")
def advance(X, T, dt, n_steps, z_ground, P, codes, wp, control, theta_limit, phi_limit, div_limit,
            X_out, T_out, status, max_abs_theta):
    """advance_one over the batch, one trajectory per parallel iteration."""
    for i in nb.prange(X.shape[0]):
        advance_one(i, X, T, dt, n_steps, z_ground, P, codes, wp, control, theta_limit, phi_limit, div_limit,
                    X_out, T_out, status, max_abs_theta)


@_jit
def advance_serial(X, T, dt, n_steps, z_ground, P, codes, wp, control, theta_limit, phi_limit, div_limit,
                   X_out, T_out, status, max_abs_theta):
    """advance_one over a small batch on the calling thread: for one trajectory (a single
    environment) waking the thread pool costs more than the step."""
    for i in range(X.shape[0]):
        advance_one(i, X, T, dt, n_steps, z_ground, P, codes, wp, control, theta_limit, phi_limit, div_limit,
                    X_out, T_out, status, max_abs_theta)


@_jit
def wind_batch(codes, wp, x1, z1, t, out):
    """Wind values (V_w, dV_w/dx1, dV_w/dz1, dV_w/dt) of trajectory i into out[i]."""
    for i in range(x1.shape[0]):
        r = wind_eval(codes[i], wp[i], x1[i], z1[i], t[i])
        for j in range(4):
            out[i, j] = r[j]


@nb.njit(cache=True, parallel=True, fastmath=_FASTMATH, error_model="numpy")
def integrate(X0, t0, dt, n_steps, record_every, P, code, wp, div_limit, out, diverged):
    """Fixed-step RK4 from X0 for n_steps, writing every record_every-th state into out.

    A trajectory that diverges is recorded as NaN from then on and flagged in ``diverged``.
    """
    N = X0.shape[0]
    for i in nb.prange(N):
        x = X0[i].copy()
        xn = np.empty(11)
        xt = np.empty(11)
        k1 = np.empty(11)
        k2 = np.empty(11)
        k3 = np.empty(11)
        k4 = np.empty(11)
        for j in range(11):
            out[0, i, j] = x[j]
        r = 1
        dead = False
        for s in range(1, n_steps + 1):
            if not dead:
                rk4_step(t0 + (s - 1) * dt, x, dt, P, code, wp, 0.0, 0.0, k1, k2, k3, k4, xt, xn)
                if is_diverged(xn, div_limit):
                    dead = True
                else:
                    for j in range(11):
                        x[j] = xn[j]
            if s % record_every == 0:
                for j in range(11):
                    out[r, i, j] = np.nan if dead else x[j]
                r += 1
        diverged[i] = dead
