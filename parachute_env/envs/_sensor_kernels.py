"""Compiled sensor model of the steering task (``config["sensor_noise"]``, ``config["wind_columns"]``).

:class:`parachute_env.envs.task.GlideTask` measures its parachutes here after the compiled task
kernels (:mod:`parachute_env.envs._task_kernels`) have written the true observation: one call for
all of them (``measure_serial`` below :data:`parachute_env.simulate.SERIAL_BELOW` parachutes,
``measure_parallel`` above; both run :func:`measure_one`, so the single env and the vector env
measure bit for bit alike). The standard normal draws come from each parachute's own
``numpy.random.Generator`` (its episode's child stream) in blocks of :data:`BLOCK` measurements
(``refill``, which draws with numba's port of numpy's own algorithm, from the same bit generator
state), so that no Python call per parachute and step is left.

The noise inputs of one measurement, :data:`N_DRAWS` standard normals, in this order:

=======  ==================================================================
index    what it drives
=======  ==================================================================
0, 1     theta, phi (obs columns 0, 1)
2        psi (columns 2 and 3, sin and cos of the measured psi)
3 - 7    u, v, w, p, q (columns 4 - 8)
8, 9     x1, y1 relative to the target (columns 9, 10)
10       the height (column 11)
11, 12   the wind columns (12, 13)
13, 14   the position bias's random-walk increments (x1, y1)
15, 16   the GNSS ground velocity (x1', y1'), for the estimated wind
=======  ==================================================================
"""

from __future__ import annotations

import math
import sys

import numba as nb
import numpy as np

from .. import _kernels as K
from .. import _numba_cache

_CACHE = _numba_cache.enable(__file__, _numba_cache.digest(sys._getframe(0).f_code, base=K.SOURCES_DIGEST))
_jit = nb.njit(cache=_CACHE, error_model="numpy")
_inner = nb.njit(error_model="numpy")

#: Standard normals per parachute and measurement (the table above).
N_DRAWS = 17
#: Measurements per block of draws: each parachute draws N_DRAWS * BLOCK normals at once.
BLOCK = 64
#: Values of config["wind_columns"], in the order of their codes.
WIND_COLUMNS = ("true", "estimated", "none")
TRUE, ESTIMATED, NONE = range(3)

# Layout of the constants array: per-column stds (14; column 2 is psi's, 3 unused), the bias's
# per-step stds (2), the GNSS velocity stds (2), the wind-column mode, the nominal payload offset
# e = R1 / (1 + R1), whether noise is drawn, whether the wind values are given (not evaluated from
# the kernel rows), the observation bounds (14 + 14), z_ground.
SIGMA, BIAS_STD, GNSS_STD, MODE, E_NOMINAL, DRAW, GIVEN_WIND, LOW, HIGH, Z_GROUND = 0, 14, 16, 18, 19, 20, 21, 22, 36, 50
N_CONSTANTS = 51
# Layout of a parachute's float64 row data R: the position bias (2), the previous wind estimate
# and measured height, the last shear estimate, the forecast row (code, four formula parameters,
# direction: parachute_env.wind.kernel_spec), the wind values (V_w, dV_w/ds, dV_w/dz1, dV_w/dt;
# read where GIVEN_WIND), the gust velocity at the payload (along the wind, across it, down).
BIAS, PREV_EST, PREV_H, LAST_SHEAR, FORECAST, WIND_VALUES, GUST = 0, 2, 3, 4, 5, 11, 15
N_ROW = 18
#: Smallest height change (L) over which successive wind estimates are differenced for the shear.
MIN_DH = 1e-6


@_inner
def _clip(x, lo, hi):
    return min(max(x, lo), hi)


@_inner
def _earth_horizontal(theta, phi, psi, b1, b2, b3):
    """The horizontal earth components of the body vector (b1, b2, b3): L^T b, 3-2-1 angles."""
    st, ct = math.sin(theta), math.cos(theta)
    sf, cf = math.sin(phi), math.cos(phi)
    sp, cp = math.sin(psi), math.cos(psi)
    l11, l12 = ct * cp, ct * sp
    l21, l22 = sf * st * cp - cf * sp, sf * st * sp + cf * cp
    l31, l32 = cf * st * cp + sf * sp, cf * st * sp - sf * cp
    return l11 * b1 + l21 * b2 + l31 * b3, l12 * b1 + l22 * b2 + l32 * b3


@_inner
def measure_one(i, drift, obs, X, T, P, codes, wp, R, Z, cur, Cs, meas):
    """Measure parachute i into ``meas[i]`` from its true observation ``obs[i]`` and state; returns
    whether its block of draws is used up (to be refilled before its next measurement)."""
    draw = Cs[DRAW] != 0.0
    zi = i if draw else 0
    r = cur[i] if draw else 0
    z = Z[zi, r]
    spent = False
    if draw:
        cur[i] = r + 1
        spent = r + 1 >= Z.shape[1]
    if drift:
        R[i, BIAS] += Cs[BIAS_STD] * z[13]
        R[i, BIAS + 1] += Cs[BIAS_STD + 1] * z[14]
    lo, hi = LOW, HIGH
    meas[i, 0] = _clip(obs[i, 0] + Cs[SIGMA] * z[0], Cs[lo], Cs[hi])
    meas[i, 1] = _clip(obs[i, 1] + Cs[SIGMA + 1] * z[1], Cs[lo + 1], Cs[hi + 1])
    if Cs[SIGMA + 2] != 0.0:
        psi = math.atan2(float(obs[i, 2]), float(obs[i, 3])) + Cs[SIGMA + 2] * z[2]
        meas[i, 2] = math.sin(psi)
        meas[i, 3] = math.cos(psi)
    else:
        meas[i, 2] = obs[i, 2]
        meas[i, 3] = obs[i, 3]
    for c in range(4, 9):
        meas[i, c] = _clip(obs[i, c] + Cs[SIGMA + c] * z[c - 1], Cs[lo + c], Cs[hi + c])
    meas[i, 9] = _clip(obs[i, 9] + Cs[SIGMA + 9] * z[8] + R[i, BIAS], Cs[lo + 9], Cs[hi + 9])
    meas[i, 10] = _clip(obs[i, 10] + Cs[SIGMA + 10] * z[9] + R[i, BIAS + 1], Cs[lo + 10], Cs[hi + 10])
    h = obs[i, 11] + Cs[SIGMA + 11] * z[10]
    meas[i, 11] = _clip(h, Cs[lo + 11], Cs[hi + 11])
    mode = int(Cs[MODE])
    if mode == TRUE:
        w12 = obs[i, 12] + Cs[SIGMA + 12] * z[11]
        w13 = obs[i, 13] + Cs[SIGMA + 13] * z[12]
    elif mode == NONE:
        w12 = 0.0
        w13 = 0.0
    else:
        # Ground velocity (GNSS) minus the air velocity read by the air data and the attitude sensors,
        # the payload's: (u + q e, v - p e, w) rotated to earth axes.
        e = Cs[E_NOMINAL]
        ua = X[i, 6] + Cs[SIGMA + 4] * z[3]
        va = X[i, 7] + Cs[SIGMA + 5] * z[4]
        wa = X[i, 8] + Cs[SIGMA + 6] * z[5]
        pa = X[i, 9] + Cs[SIGMA + 7] * z[6]
        qa = X[i, 10] + Cs[SIGMA + 8] * z[7]
        ax, ay = _earth_horizontal(X[i, 0] + Cs[SIGMA] * z[0], X[i, 1] + Cs[SIGMA + 1] * z[1],
                                   X[i, 2] + Cs[SIGMA + 2] * z[2], ua + qa * e, va - pa * e, wa)
        # The true ground velocity, from the model state: the payload's air velocity (its true
        # offset e) plus the wind (V_w + gust_u) e_w + gust_v e_c at the payload.
        et = P[i, 0] / (1.0 + P[i, 0])
        tx, ty = _earth_horizontal(X[i, 0], X[i, 1], X[i, 2], X[i, 6] + X[i, 10] * et, X[i, 7] - X[i, 9] * et,
                                   X[i, 8])
        if Cs[GIVEN_WIND] != 0.0:
            vw, cw, sw = R[i, WIND_VALUES], 1.0, 0.0
        else:
            vw = K.wind_eval(codes[i], wp[i], X[i, 3], X[i, 4], X[i, 5], T[i])[0]
            cw, sw = K.direction_cs(wp[i])
        along = vw + R[i, GUST]
        across = R[i, GUST + 1]
        gx = tx + along * cw - across * sw + Cs[GNSS_STD] * z[15]
        gy = ty + along * sw + across * cw + Cs[GNSS_STD + 1] * z[16]
        fd = R[i, FORECAST + 5]
        if fd == 0.0 or fd != fd:
            cf, sf = 1.0, 0.0
        else:
            cf, sf = math.cos(fd), math.sin(fd)
        est = (gx - ax) * cf + (gy - ay) * sf + Cs[SIGMA + 12] * z[11]
        if drift:
            dh = h - R[i, PREV_H]
            shear = -(est - R[i, PREV_EST]) / dh if abs(dh) > MIN_DH else R[i, LAST_SHEAR]
        else:
            # No earlier estimate: the forecast's shear at the measured position.
            shear = 0.0
            code = R[i, FORECAST]
            if code == code:
                xm = X[i, 3] + Cs[SIGMA + 9] * z[8] + R[i, BIAS]
                ym = X[i, 4] + Cs[SIGMA + 10] * z[9] + R[i, BIAS + 1]
                shear = K.wind_eval(int(code), R[i, FORECAST + 1:FORECAST + 6], xm, ym, Cs[Z_GROUND] - h, T[i])[2]
        shear += Cs[SIGMA + 13] * z[12]
        R[i, PREV_EST] = est
        R[i, PREV_H] = h
        R[i, LAST_SHEAR] = shear
        w12 = est
        w13 = shear
    meas[i, 12] = _clip(w12, Cs[lo + 12], Cs[hi + 12])
    meas[i, 13] = _clip(w13, Cs[lo + 13], Cs[hi + 13])
    return spent


@_jit
def measure_serial(rows, drift, obs, X, T, P, codes, wp, R, Z, cur, Cs, meas, spent):
    """Measure parachutes ``rows`` one after the other; returns how many used up their block
    (flagged in ``spent``)."""
    n = 0
    for k in range(rows.size):
        i = rows[k]
        if measure_one(i, drift, obs, X, T, P, codes, wp, R, Z, cur, Cs, meas):
            spent[i] = True
            n += 1
    return n


@nb.njit(cache=_CACHE, parallel=True, error_model="numpy")
def measure_parallel(rows, drift, obs, X, T, P, codes, wp, R, Z, cur, Cs, meas, spent):
    """:func:`measure_serial` for a large batch, parachutes in parallel."""
    n = 0
    for k in nb.prange(rows.size):
        i = rows[k]
        if measure_one(i, drift, obs, X, T, P, codes, wp, R, Z, cur, Cs, meas):
            spent[i] = True
            n += 1
    return n


@nb.njit(cache=_CACHE, parallel=True, error_model="numpy")
def refill(gens, rows, Z, cur, spent):
    """Draw the next block of standard normals of parachutes ``rows`` from their generators
    (``gens[i]``, a numba typed list), in C order, as ``Generator.standard_normal(out=Z[i])``."""
    for k in nb.prange(rows.size):
        i = rows[k]
        g = gens[i]
        for r in range(Z.shape[1]):
            for j in range(Z.shape[2]):
                Z[i, r, j] = g.standard_normal()
        cur[i] = 0
        spent[i] = False
