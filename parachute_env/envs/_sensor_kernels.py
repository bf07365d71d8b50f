"""Compiled sensor model of the steering task (``config["sensor_noise"]``, ``config["wind_columns"]``).

:class:`parachute_env.envs.task.GlideTask` measures its parachutes here after the compiled task
kernels (:mod:`parachute_env.envs._task_kernels`) have written the true observation: one call for
all of them (``measure_serial`` below :data:`PARALLEL_MEASURE_FROM` parachutes,
``measure_parallel`` from there: one loop body compiled twice, so the single env and the vector env
measure bit for bit alike). The standard normal draws come from each parachute's own
``numpy.random.Generator`` (its episode's child stream) in blocks of :data:`BLOCK` measurements
(``refill_serial`` / ``refill_parallel``, which draw with numba's port of numpy's own algorithm,
from the generator's bit generator state), so that no Python call per parachute and step is left;
the values a parachute measures depend on its stream alone, not on the block size. The estimated
wind columns read the true ground velocity from the model state: the payload's air velocity plus
the wind and the gust at the payload (``config["turbulence"]``'s tables).

The noise inputs of one measurement, :data:`N_DRAWS` of them; those of a non-zero std are drawn,
one standard normal each, in this order (the others are 0 and draw nothing):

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
import types

import numba as nb
import numpy as np

from .. import _kernels as K
from .. import _numba_cache
from .._math import sincos

_CACHE = _numba_cache.enable(__file__, _numba_cache.digest(sys._getframe(0).f_code, base=K.SOURCES_DIGEST))
_jit = nb.njit(cache=_CACHE, error_model="numpy")
_inner = nb.njit(error_model="numpy")
_inline = nb.njit(error_model="numpy", inline="always")

#: Standard normals per parachute and measurement (the table above).
N_DRAWS = 17
#: Measurements per block of draws: each parachute draws N_DRAWS * BLOCK normals at once.
BLOCK = 16
#: Values of config["wind_columns"], in the order of their codes.
WIND_COLUMNS = ("true", "estimated", "none")
TRUE, ESTIMATED, NONE = range(3)

# Layout of the constants array: per-column stds (14; column 2 is psi's, 3 unused), the bias's
# per-step stds (2), the GNSS velocity stds (2), the wind-column mode, the nominal payload offset
# e = R1 / (1 + R1), whether noise is drawn, whether the wind values are given (not evaluated from
# the kernel rows), the observation bounds (14 + 14), z_ground, the gust tables' node spacing, and
# whether each of the N_DRAWS noise inputs is drawn (1; -1: not drawn, its std is 0 and its entries
# of the blocks are 0).
SIGMA, BIAS_STD, GNSS_STD, MODE, E_NOMINAL, DRAW, GIVEN_WIND, LOW, HIGH, Z_GROUND, GUST_SPACING, DRAW_AT = (
    0, 14, 16, 18, 19, 20, 21, 22, 36, 50, 51, 52)
N_CONSTANTS = DRAW_AT + N_DRAWS
#: The std (index into the constants) of each noise input of the table above.
INPUT_STD = (SIGMA, SIGMA + 1, SIGMA + 2, SIGMA + 4, SIGMA + 5, SIGMA + 6, SIGMA + 7, SIGMA + 8, SIGMA + 9,
             SIGMA + 10, SIGMA + 11, SIGMA + 12, SIGMA + 13, BIAS_STD, BIAS_STD + 1, GNSS_STD, GNSS_STD + 1)
# Layout of a parachute's float64 row data R: the position bias (2), the previous wind estimate
# and measured height, the last shear estimate, the forecast row (code, four formula parameters,
# direction: parachute_env.wind.kernel_row), the wind values (V_w, dV_w/ds, dV_w/dz1, dV_w/dt;
# read where GIVEN_WIND), the cosine and sine of the forecast's direction.
BIAS, PREV_EST, PREV_H, LAST_SHEAR, FORECAST, WIND_VALUES, FORECAST_CS = 0, 2, 3, 4, 5, 11, 15
N_ROW = 17
#: From how many parachutes a task measures with the parallel kernel, and from how many blocks at
#: once it refills in parallel: below, threads cost more than they save (the serial measurement
#: takes about 20 ns a parachute, a block's draws about 1 us).
PARALLEL_MEASURE_FROM, PARALLEL_REFILL_FROM = 2048, 128
#: Smallest height change (L) over which successive wind estimates are differenced for the shear.
MIN_DH = 1e-6


@_inner
def _clip(x, lo, hi):
    return min(max(x, lo), hi)


@_inline
def _earth_horizontal(theta, phi, psi, b1, b2, b3):
    """The horizontal earth components of the body vector (b1, b2, b3): L^T b, 3-2-1 angles."""
    st, ct = sincos(theta)
    sf, cf = sincos(phi)
    sp, cp = sincos(psi)
    l11, l12 = ct * cp, ct * sp
    l21, l22 = sf * st * cp - cf * sp, sf * st * sp + cf * cp
    l31, l32 = cf * st * cp + sf * sp, cf * st * sp - sf * cp
    return l11 * b1 + l21 * b2 + l31 * b3, l12 * b1 + l22 * b2 + l32 * b3


@_inline
def _wind_speed(code, w0, w1, w2, w3, d, x1, y1, z1, t):
    """(V_w, dV_w/dz1, cos chi, sin chi) of a wind row (code, w0..w3, direction d) at the payload."""
    if d == 0.0:
        cw, sw = 1.0, 0.0
    else:
        sw, cw = sincos(d)
    v = K._wind_at(code, x1 * cw + y1 * sw, z1, t, w0, w1, w2, w3)
    return v[0], v[2], cw, sw


@_inner
def _gust(G, M, i, gh, t, j):
    """Gust component j of row i's table at time t: the cubic Hermite through its nodes (node k at
    t = k gh holds G[i, k] and gh times the node slope, M[i, k]), the end values held beyond them
    (what :class:`parachute_env.turbulence.GustTable` and the kernels fly)."""
    K = G.shape[1]
    r = t / gh
    if r <= 0.0:
        return G[i, 0, j]
    if r >= K - 1:
        return G[i, K - 1, j]
    k = int(r)
    s = r - k
    s2 = s * s
    s3 = s2 * s
    return ((2.0 * s3 - 3.0 * s2 + 1.0) * G[i, k, j] + (s3 - 2.0 * s2 + s) * M[i, k, j]
            + (3.0 * s2 - 2.0 * s3) * G[i, k + 1, j] + (s3 - s2) * M[i, k + 1, j])


def _measure_rows(rows, drift, obs, X, T, P, codes, wp, R, Z, cur, Cs, meas, spent, G, M):
    """Measure parachutes ``rows`` into ``meas`` from their true observations ``obs`` and states
    (written out in one loop body: a call passing arrays would cost more than the arithmetic);
    returns how many used up their block of draws (flagged in ``spent``, for ``refill_serial`` or ``refill_parallel``).
    ``G``, ``M``: the rows' gust tables (:func:`parachute_env._kernels.gust_at`; no nodes: no gusts)."""
    n_spent = 0
    draw = Cs[DRAW] != 0.0
    mode = int(Cs[MODE])
    given = Cs[GIVEN_WIND] != 0.0
    e = Cs[E_NOMINAL]
    gusty = G.shape[1] > 0
    for k in nb.prange(rows.size):
        i = rows[k]
        zi = i if draw else 0
        r = cur[i] if draw else 0
        if draw:
            cur[i] = r + 1
            if r + 1 >= Z.shape[1]:
                spent[i] = True
                n_spent += 1
        if drift:
            R[i, BIAS] += Cs[BIAS_STD] * Z[zi, r, 13]
            R[i, BIAS + 1] += Cs[BIAS_STD + 1] * Z[zi, r, 14]
        n_theta = Cs[SIGMA] * Z[zi, r, 0]
        n_phi = Cs[SIGMA + 1] * Z[zi, r, 1]
        n_psi = Cs[SIGMA + 2] * Z[zi, r, 2]
        meas[i, 0] = _clip(obs[i, 0] + n_theta, Cs[LOW], Cs[HIGH])
        meas[i, 1] = _clip(obs[i, 1] + n_phi, Cs[LOW + 1], Cs[HIGH + 1])
        if Cs[SIGMA + 2] != 0.0:
            sp, cp = sincos(X[i, 2] + n_psi)
            meas[i, 2] = sp
            meas[i, 3] = cp
        else:
            meas[i, 2] = obs[i, 2]
            meas[i, 3] = obs[i, 3]
        n_u = Cs[SIGMA + 4] * Z[zi, r, 3]
        n_v = Cs[SIGMA + 5] * Z[zi, r, 4]
        n_w = Cs[SIGMA + 6] * Z[zi, r, 5]
        n_p = Cs[SIGMA + 7] * Z[zi, r, 6]
        n_q = Cs[SIGMA + 8] * Z[zi, r, 7]
        meas[i, 4] = _clip(obs[i, 4] + n_u, Cs[LOW + 4], Cs[HIGH + 4])
        meas[i, 5] = _clip(obs[i, 5] + n_v, Cs[LOW + 5], Cs[HIGH + 5])
        meas[i, 6] = _clip(obs[i, 6] + n_w, Cs[LOW + 6], Cs[HIGH + 6])
        meas[i, 7] = _clip(obs[i, 7] + n_p, Cs[LOW + 7], Cs[HIGH + 7])
        meas[i, 8] = _clip(obs[i, 8] + n_q, Cs[LOW + 8], Cs[HIGH + 8])
        n_x = Cs[SIGMA + 9] * Z[zi, r, 8] + R[i, BIAS]
        n_y = Cs[SIGMA + 10] * Z[zi, r, 9] + R[i, BIAS + 1]
        meas[i, 9] = _clip(obs[i, 9] + n_x, Cs[LOW + 9], Cs[HIGH + 9])
        meas[i, 10] = _clip(obs[i, 10] + n_y, Cs[LOW + 10], Cs[HIGH + 10])
        h = obs[i, 11] + Cs[SIGMA + 11] * Z[zi, r, 10]
        meas[i, 11] = _clip(h, Cs[LOW + 11], Cs[HIGH + 11])
        n_wind = Cs[SIGMA + 12] * Z[zi, r, 11]
        n_shear = Cs[SIGMA + 13] * Z[zi, r, 12]
        if mode == TRUE:
            w12 = obs[i, 12] + n_wind
            w13 = obs[i, 13] + n_shear
        elif mode == NONE:
            w12 = 0.0
            w13 = 0.0
        else:
            # Ground velocity (GNSS) minus the air velocity read by the air data and the attitude
            # sensors, the payload's: (u + q e, v - p e, w) rotated to earth axes.
            ua, va, wa = X[i, 6] + n_u, X[i, 7] + n_v, X[i, 8] + n_w
            pa, qa = X[i, 9] + n_p, X[i, 10] + n_q
            ax, ay = _earth_horizontal(X[i, 0] + n_theta, X[i, 1] + n_phi, X[i, 2] + n_psi, ua + qa * e,
                                       va - pa * e, wa)
            # The true ground velocity, from the model state: the payload's air velocity (its true
            # offset e) plus the wind (V_w + gust_u) e_w + gust_v e_c at the payload.
            et = P[i, 0] / (1.0 + P[i, 0])
            tx, ty = _earth_horizontal(X[i, 0], X[i, 1], X[i, 2], X[i, 6] + X[i, 10] * et,
                                       X[i, 7] - X[i, 9] * et, X[i, 8])
            if given:
                vw, cw, sw = R[i, WIND_VALUES], 1.0, 0.0
            else:
                vw, _, cw, sw = _wind_speed(codes[i], wp[i, 0], wp[i, 1], wp[i, 2], wp[i, 3], wp[i, 4], X[i, 3],
                                            X[i, 4], X[i, 5], T[i])
            along, across = vw, 0.0
            if gusty:
                along += _gust(G, M, i, Cs[GUST_SPACING], T[i], 0)
                across = _gust(G, M, i, Cs[GUST_SPACING], T[i], 1)
            gx = tx + along * cw - across * sw + Cs[GNSS_STD] * Z[zi, r, 15]
            gy = ty + along * sw + across * cw + Cs[GNSS_STD + 1] * Z[zi, r, 16]
            est = (gx - ax) * R[i, FORECAST_CS] + (gy - ay) * R[i, FORECAST_CS + 1] + n_wind
            if drift:
                dh = h - R[i, PREV_H]
                shear = -(est - R[i, PREV_EST]) / dh if abs(dh) > MIN_DH else R[i, LAST_SHEAR]
            else:
                # No earlier estimate: the forecast's shear at the measured position.
                shear = 0.0
                code = R[i, FORECAST]
                if code == code:
                    f = FORECAST
                    _, shear, _, _ = _wind_speed(int(code), R[i, f + 1], R[i, f + 2], R[i, f + 3], R[i, f + 4],
                                                 R[i, f + 5], X[i, 3] + n_x, X[i, 4] + n_y, Cs[Z_GROUND] - h, T[i])
            shear += n_shear
            R[i, PREV_EST] = est
            R[i, PREV_H] = h
            R[i, LAST_SHEAR] = shear
            w12 = est
            w13 = shear
        meas[i, 12] = _clip(w12, Cs[LOW + 12], Cs[HIGH + 12])
        meas[i, 13] = _clip(w13, Cs[LOW + 13], Cs[HIGH + 13])
    return n_spent


def _named(func, name: str):
    """``func`` as a function of its own name: numba keys its cache on the qualified name, so the
    serial and the parallel compilation of one loop need two (or each would load the other's)."""
    out = types.FunctionType(func.__code__, func.__globals__, name, func.__defaults__, func.__closure__)
    out.__qualname__ = name
    out.__doc__ = func.__doc__
    return out


#: Measure a few parachutes, one after the other (the single env).
measure_serial = nb.njit(cache=_CACHE, error_model="numpy")(_named(_measure_rows, "measure_serial"))
#: Measure a large batch, parachutes in parallel (the same loop, the same bits).
measure_parallel = nb.njit(cache=_CACHE, parallel=True, error_model="numpy")(_named(_measure_rows, "measure_parallel"))


def _refill(gens, rows, Z, cur, spent, Cs):
    """Draw the next block of parachutes ``rows``' standard normals from their generators
    (``gens[i]``, a numba typed list, as ``Generator.standard_normal`` draws them, in order):
    per measurement, one for each noise input with a non-zero std, in table order (the
    others are 0)."""
    for k in nb.prange(rows.size):
        i = rows[k]
        g = gens[i]
        for r in range(Z.shape[1]):
            for j in range(Z.shape[2]):
                Z[i, r, j] = g.standard_normal() if Cs[DRAW_AT + j] >= 0.0 else 0.0
        cur[i] = 0
        spent[i] = False


#: Refill the blocks of a few parachutes, one after the other (the single env).
refill_serial = nb.njit(cache=_CACHE, error_model="numpy")(_named(_refill, "refill_serial"))
#: Refill the blocks of many parachutes in parallel (the same draws).
refill_parallel = nb.njit(cache=_CACHE, parallel=True, error_model="numpy")(_named(_refill, "refill_parallel"))
