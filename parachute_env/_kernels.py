"""numba kernels: the RK4 batch integrator compiled from the one source of the physics.

Nothing here restates the equations: :func:`parachute_env.dynamics.rhs`, the wind formulas of
:mod:`parachute_env.wind` and the crossing interpolation of :mod:`parachute_env._interp` are
compiled as they are. The elementary functions they call (:mod:`parachute_env._math`) compile to
branch-free polynomial code (the overloads below), so the whole right-hand side inlines into a loop
without calls or branches.

Two layouts
-----------
*Scalar* (:func:`advance_one`, :func:`advance_serial`): one trajectory at a time, for the small
batches of the environments (a block of 32 lanes would waste 31 on a single parachute).

*Lane blocks* (:func:`advance`, :func:`integrate`): each prange iteration integrates a block of :data:`LANES` trajectories together, in
structure-of-arrays layout: one flat scratch array per block, slot ``k`` of lane ``l`` at
``k * LANES + l``. Every right-hand-side evaluation is a loop over the lanes with constant trip
count and no calls or branches, which LLVM's loop vectoriser turns into SIMD code (each
trajectory on its own is a serial chain; a block of them fills the vector registers). A
trajectory that lands or fails is frozen: the block keeps computing on its frozen state (finite,
so harmless) but never commits it, and the block stops when every lane has stopped. The per-lane
bookkeeping (failure tests, ground crossing, Hermite interpolation) is scalar and identical in
meaning to a one-trajectory-at-a-time integrator. Memory stays O(N): no history is kept.
"""

from __future__ import annotations

import math
import sys

import numba as nb
import numpy as np
from numba.core import types
from numba.extending import overload

from . import _interp, _math, _numba_cache, _status, dynamics
from . import wind as _wind
from ._status import DIVERGED, LANDED, RUNNING, SINGULAR

#: The modules whose code or constants the kernels compile (besides this one): every package
#: module imported above but the cache itself (tests/test_numba_cache.py checks that).
COMPILED_MODULES = (_math, _interp, _status, dynamics, _wind)
# Cached in a folder keyed on everything the kernels compile (this module and COMPILED_MODULES, as
# loaded), so an edit of the physics can never be served stale from the cache (parachute_env._numba_cache).
SOURCES_DIGEST = _numba_cache.digest(sys._getframe(0).f_code, *COMPILED_MODULES)
_CACHE = _numba_cache.enable(__file__, SOURCES_DIGEST)

# Not 'nnan' / 'ninf' (divergence detection relies on isfinite), not 'reassoc' / 'arcp' (they would
# change rounding against the numpy backend and can undo the compensated arithmetic of _math).
_FASTMATH = {"nsz", "contract"}
_jit = nb.njit(cache=_CACHE, fastmath=_FASTMATH, error_model="numpy")
# Callees are compiled (not cached) into the cached kernels below, so that a change to _math or to
# this file can never be linked against stale cached callees.
_inner = nb.njit(fastmath=_FASTMATH, error_model="numpy")
# The physics is inlined at numba-IR level into the lane loops: LLVM's inliner would leave rhs (too
# large) as a call, and a call in the loop body blocks vectorisation.
_inline = nb.njit(fastmath=_FASTMATH, error_model="numpy", inline="always")


def _overload_poly(func, poly) -> None:
    """Compile ``func`` of a float as its polynomial ``poly``, with the order of its operations kept
    ('contract' only)."""
    @overload(func, jit_options={"fastmath": {"contract"}, "error_model": "numpy"}, inline="never")
    def _impl(x):
        if isinstance(x, types.Float):
            return poly
        return None


_overload_poly(_math.sincos, _math.sincos_poly)
_overload_poly(_math.arctan, _math.arctan_poly)


# The direction cosines are arithmetic only: inlined into rhs as they are (the numpy function itself).
@overload(dynamics.direction_cosines, inline="always")
def _direction_cosines_impl(st, ct, sf, cf, sp, cp):
    return dynamics.direction_cosines


sincos = _inner(_math.sincos)
arctan = _inner(_math.arctan)
rhs = _inline(dynamics.rhs)
altitude_periodic = _inline(_wind.altitude_periodic)
time_periodic = _inline(_wind.time_periodic)
shear = _inline(_wind.shear)
hermite = _inner(_interp.hermite)
crossing_fraction = _inner(_interp.crossing_fraction)

_SQRT3 = math.sqrt(3.0)

# Block-internal lane states, beside the status codes of parachute_env._status.
_PADDING, _CROSSING = -3, -2

#: Trajectories per block. LLVM vectorises the lane loops 4 wide (ymm; it prefers 256-bit vectors
#: on AVX-512 parts) and interleaves several vectors per iteration: 32 lanes measured ~30% faster
#: than 8 (more independent chains in flight), and a block's scratch (84 x 32 doubles) stays in L1.
LANES = 32
# Scratch slots of a block (each LANES wide): states, stage state, next state, RK4 stages, wind
# values, time, control, wind parameters (the formula's four), model parameters
# (GlideParams.as_array, per lane), the wind direction's cosine and sine, the gusts' cross-wind and
# vertical parts and their time derivatives (W_c, W_z, DW_c/Dt, DW_z/Dt), the gust interval.
_X, _XT, _XN, _K1, _K2, _K3, _K4 = 0, 11, 22, 33, 44, 55, 66
_WIND, _T, _CTL, _WP, _PP, _DIR, _GST, _GC = 77, 81, 82, 84, 88, 96, 98, 102
_NSLOT = 116
#: Slots of a gust interval (gust_interval): its start and end times, then the cubic's four
#: coefficients of each component.
_NGC = 14
_NWF = _wind.N_FORMULA_PARAMS



@_inline
def _wind_at(code, x1, z1, t, w0, w1, w2, w3):
    """The built-in wind ``code`` (calm air for any other) at one point: the kernels' one dispatch."""
    if code == _wind.ALTITUDE_PERIODIC:
        return altitude_periodic(x1, z1, t, w0, w1, w2, w3)
    if code == _wind.TIME_PERIODIC:
        return time_periodic(x1, z1, t, w0, w1, w2, w3)
    if code == _wind.SHEAR:
        return shear(x1, z1, t, w0, w1, w2, w3)
    return 0.0, 0.0, 0.0, 0.0


@_inline
def direction_cs(wp):
    """(cos chi, sin chi) of a wind row's direction chi (its entry N_FORMULA_PARAMS; a row without
    one is the wind along +x1): exactly (1, 0) for chi = 0, so that the along-wind coordinate
    x1 cos chi + y1 sin chi and the rotated wind are x1 and the wind along +x1 bit for bit."""
    d = wp[_NWF] if wp.shape[0] > _NWF else 0.0
    if d == 0.0:
        return 1.0, 0.0
    return math.cos(d), math.sin(d)


@_inner
def wind_eval(code, wp, x1, y1, z1, t):
    """The wind row's (V_w, dV_w/ds, dV_w/dz1, dV_w/dt) at the payload (x1, y1, z1): its formula
    at the along-wind coordinate s = x1 cos chi + y1 sin chi."""
    cw, sw = direction_cs(wp)
    return _wind_at(code, x1 * cw + y1 * sw, z1, t, wp[0], wp[1], wp[2], wp[3])


# --- scalar layout ---------------------------------------------------------------------------------

@_inner
def gust_interval(G, M, i, gh, tm, c):
    """The gusts of trajectory i on the node interval of its table holding time ``tm``, into
    ``c`` (_NGC): the interval's start and end times, then per component the coefficients
    (c0, c1, c2, c3) of its cubic Hermite g = c0 + c1 tau + c2 tau^2 + c3 tau^3 in tau = t - start
    (node k at t = k gh holds G[i, k] and gh times the node slope, M[i, k]). Before the first node
    the first value is held, after the last node the last one (the cubic a constant). Every RK4
    step interpolates on the interval holding its midpoint (a node never falls inside a step
    when the spacing is a whole number of steps, as in the environments)."""
    K = G.shape[1]
    r = tm / gh
    if r < 0.0 or r >= K - 1:
        # A constant (finite start: tau stays finite, and the cubic's higher terms are 0).
        k = 0 if r < 0.0 else K - 1
        c[0] = 0.0 if r < 0.0 else k * gh
        c[1] = 0.0 if r < 0.0 else math.inf
        for j in range(3):
            c[2 + 4 * j] = G[i, k, j]
            c[3 + 4 * j] = 0.0
            c[4 + 4 * j] = 0.0
            c[5 + 4 * j] = 0.0
        return
    k = int(r)
    c[0] = k * gh
    c[1] = (k + 1) * gh
    ih = 1.0 / gh
    for j in range(3):
        a = G[i, k, j]
        b = G[i, k + 1, j]
        ma = M[i, k, j]
        mb = M[i, k + 1, j]
        c[2 + 4 * j] = a
        c[3 + 4 * j] = ma * ih
        c[4 + 4 * j] = (3.0 * (b - a) - 2.0 * ma - mb) * (ih * ih)
        c[5 + 4 * j] = (2.0 * (a - b) + ma + mb) * (ih * ih * ih)


@_inline
def gust_eval(tau, c0, c1, c2, c3):
    """A gust component and its time derivative at tau from its cubic's coefficients."""
    return c0 + tau * (c1 + tau * (c2 + tau * c3)), c1 + tau * (2.0 * c2 + 3.0 * c3 * tau)


@_inline
def gust_at(c, t):
    """(u, v, w, du/dt, dv/dt, dw/dt) at time t from a gust interval ``c`` (gust_interval)."""
    tau = t - c[0]
    gu, du = gust_eval(tau, c[2], c[3], c[4], c[5])
    gv, dv = gust_eval(tau, c[6], c[7], c[8], c[9])
    gw, dw = gust_eval(tau, c[10], c[11], c[12], c[13])
    return gu, gv, gw, du, dv, dw


@_inner
def deriv(t, x, P, code, wp, cw, sw, Mp, Mq, out, gc, gusty):
    """f(t, x) of one trajectory whose wind (row ``wp``) blows along (cw, sw), with, where
    ``gusty``, the gusts of the gust interval ``gc`` (gust_interval)."""
    if gusty:
        Vw, dVdx, dVdz, dVdt = _wind_at(code, x[3] * cw + x[4] * sw, x[5], t, wp[0], wp[1], wp[2], wp[3])
        gu, gv, gw, du, dv, dw = gust_at(gc, t)
        r = rhs(x[0], x[1], x[2], x[6], x[7], x[8], x[9], x[10], Vw + gu, dVdx, dVdz, dVdt + du, Mp, Mq,
                P[0], P[1], P[2], P[3], P[4], P[5], P[6], P[7], True, cw, sw, gv, gw, dv, dw)
    elif sw == 0.0 and cw == 1.0:  # the wind along +x1: the paper's arithmetic
        Vw, dVdx, dVdz, dVdt = _wind_at(code, x[3], x[5], t, wp[0], wp[1], wp[2], wp[3])
        r = rhs(x[0], x[1], x[2], x[6], x[7], x[8], x[9], x[10], Vw, dVdx, dVdz, dVdt, Mp, Mq,
                P[0], P[1], P[2], P[3], P[4], P[5], P[6], P[7])
    else:
        Vw, dVdx, dVdz, dVdt = _wind_at(code, x[3] * cw + x[4] * sw, x[5], t, wp[0], wp[1], wp[2], wp[3])
        r = rhs(x[0], x[1], x[2], x[6], x[7], x[8], x[9], x[10], Vw, dVdx, dVdz, dVdt, Mp, Mq,
                P[0], P[1], P[2], P[3], P[4], P[5], P[6], P[7], True, cw, sw)
    for j in range(11):
        out[j] = r[j]


@_inner
def rk4_step(t, x, dt, P, code, wp, cw, sw, Mp, Mq, k1, k2, k3, k4, xt, xn, gc, gusty):
    """One classical RK4 step from (t, x) into xn; k1 is left holding f(t, x)."""
    deriv(t, x, P, code, wp, cw, sw, Mp, Mq, k1, gc, gusty)
    for j in range(11):
        xt[j] = x[j] + 0.5 * dt * k1[j]
    deriv(t + 0.5 * dt, xt, P, code, wp, cw, sw, Mp, Mq, k2, gc, gusty)
    for j in range(11):
        xt[j] = x[j] + 0.5 * dt * k2[j]
    deriv(t + 0.5 * dt, xt, P, code, wp, cw, sw, Mp, Mq, k3, gc, gusty)
    for j in range(11):
        xt[j] = x[j] + dt * k3[j]
    deriv(t + dt, xt, P, code, wp, cw, sw, Mp, Mq, k4, gc, gusty)
    for j in range(11):
        xn[j] = x[j] + dt / 6.0 * (k1[j] + 2.0 * k2[j] + 2.0 * k3[j] + k4[j])


@_inline
def _actuate_axis(m, c, f, mean_factor, lim):
    """One axis of :func:`actuate`: (output after the substep, its mean over the substep)."""
    d = (c - m) * f
    if d > lim:
        return m + lim, m + 0.5 * lim
    if d < -lim:
        return m - lim, m - 0.5 * lim
    return m + d, c + (m - c) * mean_factor


@_inline
def actuate(m0, m1, c0, c1, tau, rate, dt):
    """The actuators over one substep of dt from outputs (m0, m1) toward the held commands (c0, c1):
    ``(n0, n1, mean0, mean1)``, their outputs at the substep's end and their means over it. The
    first-order lag of time constant tau is exact for a held command (m(t) = c + (m - c) e^(-t/tau),
    mean c + (m - c) tau (1 - e^(-dt/tau)) / dt; tau = 0 follows the command at once); where that
    change exceeds the rate limit, rate * dt, the output ramps at the limit instead (mean: the
    mid-point)."""
    if tau > 0.0:
        f = -math.expm1(-dt / tau)
        mean_factor = f * tau / dt
    else:
        f = 1.0
        mean_factor = 0.0
    lim = rate * dt
    n0, a0 = _actuate_axis(m0, c0, f, mean_factor, lim)
    n1, a1 = _actuate_axis(m1, c1, f, mean_factor, lim)
    return n0, n1, a0, a1


@_inner
def is_diverged(x, div_limit):
    for j in range(11):
        if not math.isfinite(x[j]):
            return True
    for j in range(6, 11):
        if abs(x[j]) > div_limit:
            return True
    return False


@_inner
def advance_one(i, X, T, dt, n_steps, z_ground, P, codes, wp, control, theta_limit, phi_limit, div_limit,
                X_out, T_out, status, max_abs_theta, G, M, gh, control_prev, switch, act, m_state):
    """Advance trajectory i up to n_steps RK4 steps, stopping it at the ground or a failure.

    Trajectory i has model parameters ``P[i]`` and flies in wind ``codes[i]`` with parameters
    ``wp[i]`` (plus, where the gust table G has nodes, the gusts of its row i) under the steering
    ``control[i]`` (``control_prev[i]`` on the first ``switch`` steps: a transport delay's older
    command). With an actuator (``act`` of N rows: time constant and rate limit of row i) the
    steering flown over each step is the actuator's mean output over it (:func:`actuate`, from
    ``m_state[i]``, where its output is left). On return
    ``status[i]`` is RUNNING (still airborne), LANDED (X_out, T_out interpolated at the crossing of
    z_ground), DIVERGED (non-finite or |u, v, w, p, q| > div_limit: X_out is the last good state)
    or SINGULAR (the next step would reach |theta| >= theta_limit or |phi| >= phi_limit: X_out is
    the last state inside the limits). ``max_abs_theta[i]`` is updated in place.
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
    Pi = P[i]
    cw, sw = direction_cs(wpi)
    actuated = act.shape[0] > 0
    c0, c1 = control_prev[i, 0], control_prev[i, 1]
    if switch <= 0:
        c0, c1 = control[i, 0], control[i, 1]
    Mp, Mq = c0, c1
    m0, m1 = 0.0, 0.0
    if actuated:
        m0, m1 = m_state[i, 0], m_state[i, 1]
    st = RUNNING
    mt = max_abs_theta[i]
    gusty = G.shape[1] > 0
    gc = np.empty(_NGC)
    gc[0] = math.inf  # no interval yet
    gc[1] = -math.inf
    for s in range(n_steps):
        if gusty:
            tm = t + 0.5 * dt
            if tm < gc[0] or tm >= gc[1]:
                gust_interval(G, M, i, gh, tm, gc)
        if s == switch:
            c0, c1 = control[i, 0], control[i, 1]
            if not actuated:
                Mp, Mq = c0, c1
        if actuated:
            # The step flies the actuator's mean output over it.
            m0, m1, Mp, Mq = actuate(m0, m1, c0, c1, act[i, 0], act[i, 1], dt)
        rk4_step(t, x, dt, Pi, code, wpi, cw, sw, Mp, Mq, k1, k2, k3, k4, xt, xn, gc, gusty)
        if is_diverged(xn, div_limit):
            st = DIVERGED
            break
        if xn[5] >= z_ground:
            deriv(t + dt, xn, Pi, code, wpi, cw, sw, Mp, Mq, k4, gc, gusty)
            tau = crossing_fraction(x[5], k1[5], xn[5], k4[5], dt, z_ground)
            for j in range(11):
                x[j] = hermite(x[j], k1[j], xn[j], k4[j], tau, dt)
            x[5] = z_ground
            t += tau * dt
            mt = max(mt, abs(x[0]))
            st = LANDED
            break
        if abs(xn[0]) >= theta_limit or abs(xn[1]) >= phi_limit:
            st = SINGULAR  # keep the last state inside the attitude limits
            break
        for j in range(11):
            x[j] = xn[j]
        t += dt
        mt = max(mt, abs(x[0]))
    for j in range(11):
        X_out[i, j] = x[j]
    T_out[i] = t
    status[i] = st
    max_abs_theta[i] = mt
    if actuated:
        m_state[i, 0] = m0
        m_state[i, 1] = m1


@_jit
def advance_serial(X, T, dt, n_steps, z_ground, P, codes, wp, control, theta_limit, phi_limit, div_limit,
                   X_out, T_out, status, max_abs_theta, G, M, gh, control_prev, switch, act, m_state):
    """advance_one over a small batch on the calling thread: for a handful of trajectories (a single
    environment) waking the thread pool, or filling a block of lanes, costs more than the step."""
    for i in range(X.shape[0]):
        advance_one(i, X, T, dt, n_steps, z_ground, P, codes, wp, control, theta_limit, phi_limit, div_limit,
                    X_out, T_out, status, max_abs_theta, G, M, gh, control_prev, switch, act, m_state)


@_jit
def wind_batch(codes, wp, x1, y1, z1, t, out):
    """Wind values (V_w, dV_w/ds, dV_w/dz1, dV_w/dt) of trajectory i at (x1, y1, z1)[i] into out[i]."""
    for i in range(x1.shape[0]):
        r = wind_eval(codes[i], wp[i], x1[i], y1[i], z1[i], t[i])
        for j in range(4):
            out[i, j] = r[j]


# --- lane blocks -------------------------------------------------------------------------------------

@_inline
def _rhs_lane(S, src, l, vector):
    """rhs of lane l of state slot src (the wind values in _WIND); ``vector`` a constant: false,
    the paper's wind along +x1; true, the wind vector: the wind values along the lane's direction
    (_DIR), the gusts' cross-wind and vertical parts in _GST (the slots rhs reads only then)."""
    Q = _PP * LANES
    p0, p1, p2, p3 = S[Q + l], S[Q + LANES + l], S[Q + 2 * LANES + l], S[Q + 3 * LANES + l]
    p4, p5, p6, p7 = S[Q + 4 * LANES + l], S[Q + 5 * LANES + l], S[Q + 6 * LANES + l], S[Q + 7 * LANES + l]
    return rhs(S[(src + 0) * LANES + l], S[(src + 1) * LANES + l], S[(src + 2) * LANES + l],
               S[(src + 6) * LANES + l], S[(src + 7) * LANES + l], S[(src + 8) * LANES + l],
               S[(src + 9) * LANES + l], S[(src + 10) * LANES + l],
               S[(_WIND + 0) * LANES + l], S[(_WIND + 1) * LANES + l], S[(_WIND + 2) * LANES + l],
               S[(_WIND + 3) * LANES + l], S[(_CTL + 0) * LANES + l], S[(_CTL + 1) * LANES + l],
               p0, p1, p2, p3, p4, p5, p6, p7, vector, S[_DIR * LANES + l], S[(_DIR + 1) * LANES + l],
               S[_GST * LANES + l], S[(_GST + 1) * LANES + l], S[(_GST + 2) * LANES + l],
               S[(_GST + 3) * LANES + l])


@_inner
def _stage_state(S, h, k):
    """_XT = _X + h * k for every lane."""
    for m in range(11 * LANES):
        S[_XT * LANES + m] = S[_X * LANES + m] + h * S[k * LANES + m]


@_inline
def _wind_loop(S, src, tofs, code, directed):
    """The wind values of every lane of state slot src at time T + tofs into _WIND (the lane's
    along-wind coordinate where ``directed``)."""
    W = _WP * LANES
    for l in range(LANES):
        if directed:
            x = S[(src + 3) * LANES + l] * S[_DIR * LANES + l] + S[(src + 4) * LANES + l] * S[(_DIR + 1) * LANES + l]
        else:
            x = S[(src + 3) * LANES + l]
        r = _wind_at(code, x, S[(src + 5) * LANES + l], S[_T * LANES + l] + tofs,
                     S[W + l], S[W + LANES + l], S[W + 2 * LANES + l], S[W + 3 * LANES + l])
        for j in range(4):
            S[(_WIND + j) * LANES + l] = r[j]


def _lane_functions(directed: bool, gusty: bool):
    """The lane loops of a block, compiled with ``directed`` and ``gusty`` constants: for blocks
    whose winds all blow along +x1 (the paper's arithmetic, at x1), for blocks with a directed wind
    in some lane (every lane at its along-wind coordinate; the same bits where chi = 0), and for
    blocks with gusts (directed, plus each lane's gusts from its row of the table G, M, gh: lane l
    is row i0 + min(l, n - 1)). A run-time flag inside the loops costs the undirected case ~15 %;
    the constant costs nothing."""

    @_inner
    def wind_lanes(S, src, tofs, code, G, M, gh, i0, n):
        """Wind values at the payload of every lane of state slot src, time T + tofs, into _WIND
        (and the gusts' other parts into _GST).

        The wind kind is the block's and its parameters are per lane: one loop per kind, each
        compiled with its kind a constant (for the undirected loop the compiler finds that itself;
        for the directed one it does not, and the loop with the kind's branch inside measured 2x
        slower)."""
        if not directed:
            _wind_loop(S, src, tofs, code, False)
        elif code == _wind.ALTITUDE_PERIODIC:
            _wind_loop(S, src, tofs, _wind.ALTITUDE_PERIODIC, True)
        elif code == _wind.TIME_PERIODIC:
            _wind_loop(S, src, tofs, _wind.TIME_PERIODIC, True)
        elif code == _wind.SHEAR:
            _wind_loop(S, src, tofs, _wind.SHEAR, True)
        else:
            _wind_loop(S, src, tofs, _wind.CALM, True)
        if gusty:
            for l in range(LANES):
                tau = S[_T * LANES + l] + tofs - S[_GC * LANES + l]
                gu, du = gust_eval(tau, S[(_GC + 2) * LANES + l], S[(_GC + 3) * LANES + l],
                                   S[(_GC + 4) * LANES + l], S[(_GC + 5) * LANES + l])
                gv, dv = gust_eval(tau, S[(_GC + 6) * LANES + l], S[(_GC + 7) * LANES + l],
                                   S[(_GC + 8) * LANES + l], S[(_GC + 9) * LANES + l])
                gw, dw = gust_eval(tau, S[(_GC + 10) * LANES + l], S[(_GC + 11) * LANES + l],
                                   S[(_GC + 12) * LANES + l], S[(_GC + 13) * LANES + l])
                S[_WIND * LANES + l] += gu
                S[(_WIND + 3) * LANES + l] += du
                S[_GST * LANES + l] = gv
                S[(_GST + 1) * LANES + l] = gw
                S[(_GST + 2) * LANES + l] = dv
                S[(_GST + 3) * LANES + l] = dw

    @_inner
    def deriv_lanes(S, src, dst, tofs, code, G, M, gh, i0, n):
        """dst = f(T + tofs, src) for every lane of the block (slots of 11)."""
        wind_lanes(S, src, tofs, code, G, M, gh, i0, n)
        for l in range(LANES):
            r = _rhs_lane(S, src, l, directed)
            for j in range(11):
                S[(dst + j) * LANES + l] = r[j]

    @_inner
    def rk4_lanes(S, dt, code, G, M, gh, i0, n):
        """One classical RK4 step of every lane from (_T, _X) into _XN; _K1 is left holding f(t, x)."""
        deriv_lanes(S, _X, _K1, 0.0, code, G, M, gh, i0, n)
        _stage_state(S, 0.5 * dt, _K1)
        deriv_lanes(S, _XT, _K2, 0.5 * dt, code, G, M, gh, i0, n)
        _stage_state(S, 0.5 * dt, _K2)
        deriv_lanes(S, _XT, _K3, 0.5 * dt, code, G, M, gh, i0, n)
        _stage_state(S, dt, _K3)
        deriv_lanes(S, _XT, _K4, dt, code, G, M, gh, i0, n)
        for m in range(11 * LANES):
            S[_XN * LANES + m] = S[_X * LANES + m] + dt / 6.0 * (
                S[_K1 * LANES + m] + 2.0 * S[_K2 * LANES + m] + 2.0 * S[_K3 * LANES + m] + S[_K4 * LANES + m])

    return deriv_lanes, rk4_lanes


_deriv_plain, _rk4_plain = _lane_functions(False, False)
_deriv_directed, _rk4_directed = _lane_functions(True, False)
_deriv_gusty, _rk4_gusty = _lane_functions(True, True)

# The lane loops a block runs (_block_mode).
_PLAIN, _DIRECTED, _GUSTY = 0, 1, 2


@_inner
def _block_mode(S, G):
    """Which lane loops a block runs: _GUSTY where the gust table has nodes, else _DIRECTED where
    some lane's wind has a direction (sin chi != 0 or cos chi != 1), else _PLAIN."""
    if G.shape[1] > 0:
        return _GUSTY
    for l in range(LANES):
        if S[(_DIR + 1) * LANES + l] != 0.0 or S[_DIR * LANES + l] != 1.0:
            return _DIRECTED
    return _PLAIN


@_inline
def _rk4_lanes(S, dt, code, mode, G, M, gh, i0, n):
    if mode == _GUSTY:
        _rk4_gusty(S, dt, code, G, M, gh, i0, n)
    elif mode == _DIRECTED:
        _rk4_directed(S, dt, code, G, M, gh, i0, n)
    else:
        _rk4_plain(S, dt, code, G, M, gh, i0, n)


@_inline
def _deriv_lanes(S, src, dst, tofs, code, mode, G, M, gh, i0, n):
    if mode == _GUSTY:
        _deriv_gusty(S, src, dst, tofs, code, G, M, gh, i0, n)
    elif mode == _DIRECTED:
        _deriv_directed(S, src, dst, tofs, code, G, M, gh, i0, n)
    else:
        _deriv_plain(S, src, dst, tofs, code, G, M, gh, i0, n)


@_inner
def _lane_diverged(S, src, l, div_limit):
    for j in range(11):
        if not math.isfinite(S[(src + j) * LANES + l]):
            return True
    for j in range(6, 11):
        if abs(S[(src + j) * LANES + l]) > div_limit:
            return True
    return False


@_inner
def _zero_gusts(S):
    """No gusts in the block's gust slots, and no gust interval yet."""
    for m in range((_GC - _GST) * LANES):
        S[_GST * LANES + m] = 0.0
    for l in range(LANES):
        S[_GC * LANES + l] = math.inf
        S[(_GC + 1) * LANES + l] = -math.inf


def _block_advance(mode_c):
    """advance_block compiled for one kind of block (mode_c: _PLAIN, _DIRECTED or _GUSTY, a
    constant): one copy of the lane loops per function, which LLVM optimises as well as alone (the
    three in one function measured up to 2x slower)."""
    rk4 = (_rk4_plain, _rk4_directed, _rk4_gusty)[mode_c]
    deriv_l = (_deriv_plain, _deriv_directed, _deriv_gusty)[mode_c]

    @_inner
    def block(b, X, T, dt, n_steps, z_ground, P, codes, wp, control, theta_limit, phi_limit, div_limit,
                      X_out, T_out, status, max_abs_theta, G, M, gh, control_prev, switch, act, m_state):
        """:func:`advance_one` for trajectories b*LANES ... b*LANES + LANES - 1 at once, in lanes.

        A block whose trajectories fly in winds of different kinds runs them one by one instead."""
        N = X.shape[0]
        i0 = b * LANES
        n = min(LANES, N - i0)
        code = codes[i0]
        for i in range(i0 + 1, i0 + n):
            if codes[i] != code:
                for k in range(i0, i0 + n):
                    advance_one(k, X, T, dt, n_steps, z_ground, P, codes, wp, control, theta_limit, phi_limit,
                                div_limit, X_out, T_out, status, max_abs_theta, G, M, gh, control_prev, switch, act,
                                m_state)
                return
        S = np.empty(_NSLOT * LANES)
        st = np.empty(LANES, dtype=np.int64)
        mt = np.empty(LANES)
        actuated = act.shape[0] > 0
        # The actuators' commands and outputs per lane (the outputs' step means go to _CTL).
        cmd = np.empty((LANES, 2))
        out = np.zeros((LANES, 2))
        for l in range(LANES):
            i = i0 + min(l, n - 1)  # padding lanes run a copy of the block's last trajectory
            for j in range(11):
                S[(_X + j) * LANES + l] = X[i, j]
            for j in range(4):
                S[(_WP + j) * LANES + l] = wp[i, j]
            S[_DIR * LANES + l], S[(_DIR + 1) * LANES + l] = direction_cs(wp[i])
            for j in range(8):
                S[(_PP + j) * LANES + l] = P[i, j]
            S[_T * LANES + l] = T[i]
            if switch > 0:
                cmd[l, 0], cmd[l, 1] = control_prev[i, 0], control_prev[i, 1]
            else:
                cmd[l, 0], cmd[l, 1] = control[i, 0], control[i, 1]
            S[_CTL * LANES + l] = cmd[l, 0]
            S[(_CTL + 1) * LANES + l] = cmd[l, 1]
            if actuated:
                out[l, 0], out[l, 1] = m_state[i, 0], m_state[i, 1]
            mt[l] = max_abs_theta[i]
            st[l] = RUNNING if l < n else _PADDING
        _zero_gusts(S)
        running = n
        gc = np.empty(_NGC)
        for s in range(n_steps):
            if running == 0:
                break
            if mode_c == _GUSTY:
                for l in range(LANES):
                    tm = S[_T * LANES + l] + 0.5 * dt
                    if tm < S[_GC * LANES + l] or tm >= S[(_GC + 1) * LANES + l]:
                        gust_interval(G, M, i0 + min(l, n - 1), gh, tm, gc)
                        for j in range(_NGC):
                            S[(_GC + j) * LANES + l] = gc[j]
            if s == switch and switch > 0:
                for l in range(LANES):
                    i = i0 + min(l, n - 1)
                    cmd[l, 0], cmd[l, 1] = control[i, 0], control[i, 1]
                    if not actuated:
                        S[_CTL * LANES + l] = cmd[l, 0]
                        S[(_CTL + 1) * LANES + l] = cmd[l, 1]
            if actuated:
                for l in range(LANES):
                    i = i0 + min(l, n - 1)
                    if st[l] != RUNNING and st[l] != _PADDING:
                        continue
                    n0, n1, a0, a1 = actuate(out[l, 0], out[l, 1], cmd[l, 0], cmd[l, 1], act[i, 0], act[i, 1], dt)
                    S[_CTL * LANES + l] = a0
                    S[(_CTL + 1) * LANES + l] = a1
                    out[l, 0], out[l, 1] = n0, n1
            rk4(S, dt, code, G, M, gh, i0, n)
            crossing = 0
            for l in range(LANES):
                if st[l] != RUNNING:
                    continue
                if _lane_diverged(S, _XN, l, div_limit):
                    st[l] = DIVERGED
                    running -= 1
                elif S[(_XN + 5) * LANES + l] >= z_ground:
                    st[l] = _CROSSING
                    crossing += 1
                elif abs(S[_XN * LANES + l]) >= theta_limit or abs(S[(_XN + 1) * LANES + l]) >= phi_limit:
                    st[l] = SINGULAR  # keep the last state inside the attitude limits
                    running -= 1
                else:
                    for j in range(11):
                        S[(_X + j) * LANES + l] = S[(_XN + j) * LANES + l]
                    S[_T * LANES + l] += dt
                    mt[l] = max(mt[l], abs(S[_X * LANES + l]))
            if crossing > 0:
                # f(t + dt, x_next) for the Hermite interpolation (k1 still holds f(t, x)).
                deriv_l(S, _XN, _K4, dt, code, G, M, gh, i0, n)
                for l in range(LANES):
                    if st[l] != _CROSSING:
                        continue
                    tau = crossing_fraction(S[(_X + 5) * LANES + l], S[(_K1 + 5) * LANES + l],
                                            S[(_XN + 5) * LANES + l], S[(_K4 + 5) * LANES + l], dt, z_ground)
                    for j in range(11):
                        m = j * LANES + l
                        S[_X * LANES + m] = hermite(S[_X * LANES + m], S[_K1 * LANES + m],
                                                    S[_XN * LANES + m], S[_K4 * LANES + m], tau, dt)
                    S[(_X + 5) * LANES + l] = z_ground
                    S[_T * LANES + l] += tau * dt
                    mt[l] = max(mt[l], abs(S[_X * LANES + l]))
                    st[l] = LANDED
                    running -= 1
        for l in range(n):
            i = i0 + l
            for j in range(11):
                X_out[i, j] = S[(_X + j) * LANES + l]
            T_out[i] = S[_T * LANES + l]
            status[i] = st[l]
            max_abs_theta[i] = mt[l]
            if actuated:
                m_state[i, 0], m_state[i, 1] = out[l, 0], out[l, 1]

    return block


_advance_plain = _block_advance(_PLAIN)
_advance_directed = _block_advance(_DIRECTED)
_advance_gusty = _block_advance(_GUSTY)


@_inner
def advance_block(b, X, T, dt, n_steps, z_ground, P, codes, wp, control, theta_limit, phi_limit, div_limit,
                  X_out, T_out, status, max_abs_theta, G, M, gh, control_prev, switch, act, m_state):
    """:func:`advance_one` for trajectories b*LANES ... b*LANES + LANES - 1 at once, in lanes (the
    block's kind: gusty where the table has nodes, else directed where some row's wind has a
    direction, else plain).

    A block whose trajectories fly in winds of different kinds runs them one by one instead."""
    i0 = b * LANES
    n = min(LANES, X.shape[0] - i0)
    if G.shape[1] > 0:
        _advance_gusty(b, X, T, dt, n_steps, z_ground, P, codes, wp, control, theta_limit, phi_limit, div_limit,
                       X_out, T_out, status, max_abs_theta, G, M, gh, control_prev, switch, act, m_state)
        return
    for i in range(i0, i0 + n):
        cw, sw = direction_cs(wp[i])
        if sw != 0.0 or cw != 1.0:
            _advance_directed(b, X, T, dt, n_steps, z_ground, P, codes, wp, control, theta_limit, phi_limit,
                              div_limit, X_out, T_out, status, max_abs_theta, G, M, gh, control_prev, switch, act,
                              m_state)
            return
    _advance_plain(b, X, T, dt, n_steps, z_ground, P, codes, wp, control, theta_limit, phi_limit, div_limit,
                   X_out, T_out, status, max_abs_theta, G, M, gh, control_prev, switch, act, m_state)


@nb.njit(cache=_CACHE, parallel=True, fastmath=_FASTMATH, error_model="numpy")
def advance(X, T, dt, n_steps, z_ground, P, codes, wp, control, theta_limit, phi_limit, div_limit,
            X_out, T_out, status, max_abs_theta, G, M, gh, control_prev, switch, act, m_state):
    """:func:`advance_one` over a batch, in blocks of LANES trajectories, blocks in parallel."""
    n_blocks = (X.shape[0] + LANES - 1) // LANES
    for b in nb.prange(n_blocks):
        advance_block(b, X, T, dt, n_steps, z_ground, P, codes, wp, control, theta_limit, phi_limit, div_limit,
                      X_out, T_out, status, max_abs_theta, G, M, gh, control_prev, switch, act, m_state)


@_jit
def advance_lanes(X, T, dt, n_steps, z_ground, P, codes, wp, control, theta_limit, phi_limit, div_limit,
                  X_out, T_out, status, max_abs_theta, G, M, gh, control_prev, switch, act, m_state):
    """:func:`advance` on the calling thread, its blocks one after the other: for a few
    trajectories (from a handful up to a block or two) one block of lanes costs less than the
    scalar integrator over each (the same bits), and waking the thread pool more than either."""
    for b in range((X.shape[0] + LANES - 1) // LANES):
        advance_block(b, X, T, dt, n_steps, z_ground, P, codes, wp, control, theta_limit, phi_limit, div_limit,
                      X_out, T_out, status, max_abs_theta, G, M, gh, control_prev, switch, act, m_state)


@nb.njit(cache=_CACHE, parallel=True, fastmath=_FASTMATH, error_model="numpy")
def integrate(X0, t0, dt, n_steps, record_every, P, code, wp, div_limit, out, diverged):
    """Fixed-step RK4 from X0 for n_steps (one wind ``code``, ``wp`` for all), writing every
    record_every-th state into out. A trajectory that diverges is recorded as NaN from then on and
    flagged in ``diverged``.
    """
    N = X0.shape[0]
    n_blocks = (N + LANES - 1) // LANES
    for b in nb.prange(n_blocks):
        S = np.empty(_NSLOT * LANES)
        dead = np.zeros(LANES, dtype=np.bool_)
        i0 = b * LANES
        n = min(LANES, N - i0)
        for l in range(LANES):
            i = i0 + min(l, n - 1)
            for j in range(11):
                S[(_X + j) * LANES + l] = X0[i, j]
            for j in range(4):
                S[(_WP + j) * LANES + l] = wp[j]
            S[_DIR * LANES + l], S[(_DIR + 1) * LANES + l] = direction_cs(wp)
            for j in range(8):
                S[(_PP + j) * LANES + l] = P[j]
            S[_CTL * LANES + l] = 0.0
            S[(_CTL + 1) * LANES + l] = 0.0
        for l in range(n):
            for j in range(11):
                out[0, i0 + l, j] = S[(_X + j) * LANES + l]
        n_dead = 0
        G0 = np.empty((1, 0, 3))
        _zero_gusts(S)
        mode = _block_mode(S, G0)
        r = 1
        for s in range(1, n_steps + 1):
            if n_dead < n:
                for l in range(LANES):
                    S[_T * LANES + l] = t0 + (s - 1) * dt
                _rk4_lanes(S, dt, code, mode, G0, G0, 1.0, i0, n)
                for l in range(n):
                    if dead[l]:
                        continue
                    if _lane_diverged(S, _XN, l, div_limit):
                        dead[l] = True
                        n_dead += 1
                    else:
                        for j in range(11):
                            S[(_X + j) * LANES + l] = S[(_XN + j) * LANES + l]
            if s % record_every == 0:
                for l in range(n):
                    for j in range(11):
                        out[r, i0 + l, j] = np.nan if dead[l] else S[(_X + j) * LANES + l]
                r += 1
        for l in range(n):
            diverged[i0 + l] = dead[l]


@_inner
def cross_block(b, X, dt, n_steps, levels, P, codes, wp, theta_limit, phi_limit, div_limit, fields,
                out, t_out, reached, status, max_abs_theta):
    """Integrate trajectories b*LANES ... in lanes until each has crossed every level z1 = levels[k]
    (ascending), recording the ``fields`` of the state and the time at each first crossing
    (interpolated inside the step like the ground crossing of advance_block)."""
    N = X.shape[0]
    K = levels.shape[0]
    F = fields.shape[0]
    i0 = b * LANES
    n = min(LANES, N - i0)
    code = codes[i0]
    S = np.empty(_NSLOT * LANES)
    st = np.empty(LANES, dtype=np.int64)
    mt = np.empty(LANES)
    nxt = np.zeros(LANES, dtype=np.int64)
    pending = np.zeros(LANES, dtype=np.bool_)
    for l in range(LANES):
        i = i0 + min(l, n - 1)
        for j in range(11):
            S[(_X + j) * LANES + l] = X[i, j]
        for j in range(4):
            S[(_WP + j) * LANES + l] = wp[i, j]
        S[_DIR * LANES + l], S[(_DIR + 1) * LANES + l] = direction_cs(wp[i])
        for j in range(8):
            S[(_PP + j) * LANES + l] = P[i, j]
        S[_T * LANES + l] = 0.0
        S[_CTL * LANES + l] = 0.0
        S[(_CTL + 1) * LANES + l] = 0.0
        mt[l] = abs(X[i, 0])
        st[l] = RUNNING if l < n else _PADDING
    running = n
    G0 = np.empty((1, 0, 3))
    _zero_gusts(S)
    mode = _block_mode(S, G0)
    for _ in range(n_steps):
        if running == 0:
            break
        _rk4_lanes(S, dt, code, mode, G0, G0, 1.0, i0, n)
        any_pending = False
        for l in range(LANES):
            pending[l] = False
            if st[l] != RUNNING:
                continue
            if _lane_diverged(S, _XN, l, div_limit):
                st[l] = DIVERGED
                running -= 1
            elif S[(_XN + 5) * LANES + l] >= levels[nxt[l]]:
                pending[l] = True
                any_pending = True
        if any_pending:
            _deriv_lanes(S, _XN, _K4, dt, code, mode, G0, G0, 1.0, i0, n)
            for l in range(LANES):
                if not pending[l]:
                    continue
                i = i0 + l
                z0 = S[(_X + 5) * LANES + l]
                z1 = S[(_XN + 5) * LANES + l]
                while nxt[l] < K and z1 >= levels[nxt[l]]:
                    k = nxt[l]
                    tau = crossing_fraction(z0, S[(_K1 + 5) * LANES + l], z1, S[(_K4 + 5) * LANES + l], dt,
                                            levels[k])
                    for f in range(F):
                        m = fields[f] * LANES + l
                        out[i, k, f] = hermite(S[_X * LANES + m], S[_K1 * LANES + m], S[_XN * LANES + m],
                                               S[_K4 * LANES + m], tau, dt)
                        if fields[f] == 5:
                            out[i, k, f] = levels[k]
                    t_out[i, k] = S[_T * LANES + l] + tau * dt
                    reached[i, k] = True
                    nxt[l] += 1
                if nxt[l] == K:
                    st[l] = LANDED
                    running -= 1
        for l in range(LANES):
            if st[l] != RUNNING:
                continue
            if abs(S[_XN * LANES + l]) >= theta_limit or abs(S[(_XN + 1) * LANES + l]) >= phi_limit:
                st[l] = SINGULAR
                running -= 1
            else:
                for j in range(11):
                    S[(_X + j) * LANES + l] = S[(_XN + j) * LANES + l]
                S[_T * LANES + l] += dt
                mt[l] = max(mt[l], abs(S[_X * LANES + l]))
    for l in range(n):
        status[i0 + l] = st[l]
        max_abs_theta[i0 + l] = mt[l]


@nb.njit(cache=_CACHE, parallel=True, fastmath=_FASTMATH, error_model="numpy")
def cross_levels(X, dt, n_steps, levels, P, codes, wp, theta_limit, phi_limit, div_limit, fields,
                 out, t_out, reached, status, max_abs_theta):
    """:func:`cross_block` over a batch, blocks in parallel (one wind kind for all)."""
    n_blocks = (X.shape[0] + LANES - 1) // LANES
    for b in nb.prange(n_blocks):
        cross_block(b, X, dt, n_steps, levels, P, codes, wp, theta_limit, phi_limit, div_limit, fields,
                    out, t_out, reached, status, max_abs_theta)


# --- gust tables ---------------------------------------------------------------------------------

# IEEE arithmetic as written (no fast-math): the tables equal the numpy recursions of
# parachute_env.turbulence bit for bit.
_exact = nb.njit(cache=_CACHE, error_model="numpy")


@_exact
def _second_order_row(eps, i, col, co, scale, out, c):
    Ek, rk, c11, c21, c22 = co[0], co[1], co[2], co[3], co[4]
    z1, z2 = eps[i, 0, col], eps[i, 0, col + 1]
    out[i, 0, c] = scale * (0.5 * (z1 + _SQRT3 * z2))
    for k in range(1, eps.shape[1]):
        n1, n2 = eps[i, k, col], eps[i, k, col + 1]
        z1, z2 = (Ek * ((1.0 + rk) * z1 + rk * z2) + c11 * n1,
                  Ek * (-rk * z1 + (1.0 - rk) * z2) + c21 * n1 + c22 * n2)
        out[i, k, c] = scale * (0.5 * (z1 + _SQRT3 * z2))


@_exact
def dryden_tables(eps, sigma, ou, second_v, second_w, out):
    """Dryden realisations on a uniform grid from standard normals ``eps`` (n, K, 5), one row per
    trajectory, into ``out`` (n, K, 3): u the exact AR(1) ``ou = (a, b)``, v and w the normalised
    second-order recursion with coefficients ``(E, r, c11, c21, c22)`` (see
    :mod:`parachute_env.turbulence`), scaled by ``sigma``; the operations of its numpy recursion."""
    a, b = ou[0], ou[1]
    for i in range(eps.shape[0]):
        z = eps[i, 0, 0]
        out[i, 0, 0] = sigma[0] * z
        for k in range(1, eps.shape[1]):
            z = a * z + b * eps[i, k, 0]
            out[i, k, 0] = sigma[0] * z
        _second_order_row(eps, i, 1, second_v, sigma[1], out, 1)
        _second_order_row(eps, i, 3, second_w, sigma[2], out, 2)
