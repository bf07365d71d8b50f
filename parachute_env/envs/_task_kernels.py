"""Compiled per-step rules of the steering task (observation, reward, termination).

Written once and called by both environments through :class:`parachute_env.envs.task.GlideTask`:
``step_all`` (lane blocks, :func:`parachute_env._kernels.advance_block`) and ``step_all_serial``
(one by one, :func:`parachute_env._kernels.advance_one`) chain the physics with ``finish_one`` for
every parachute; on the numpy path (a custom wind callable) the physics runs in
numpy and ``finish_all`` applies the same rules.
"""

from __future__ import annotations

import math
import sys

import numba as nb

from .. import _kernels as K
from .. import _numba_cache
from .. import _status as S

# These kernels inline those of _kernels: their cache folder is keyed on both (parachute_env._numba_cache).
_CACHE = _numba_cache.enable(__file__, _numba_cache.digest(sys._getframe(0).f_code, base=K.SOURCES_DIGEST))
_jit = nb.njit(cache=_CACHE, error_model="numpy")

#: Why an episode ended (``info["termination_reason"]``), written once: a reason code is an index
#: into this tuple, and RUNNING (-1) means the episode goes on. The codes are module-level ints
#: because the kernels below return them (numba freezes globals); TIME_LIMIT is the env's own.
REASONS = ("landed", "attitude_failure", "diverged", "out_of_bounds", "time_limit")
LANDED, ATTITUDE, DIVERGED, OUT_OF_BOUNDS, TIME_LIMIT = range(len(REASONS))
RUNNING = -1
# Layout of the constants array C.
(AUTHORITY, CONTROL_DT, EFFORT_COST, FAILURE_PENALTY, REACH, POSITION_LIMIT, Z_GROUND, WIND_CLIP, POS_BOUND,
 H_BOUND, LANDING_REWARD, MISS_SCALE) = range(12)
N_CONSTANTS = 12


@_jit
def observe_one(i, X, target, C, wind_v, wind_dz, obs):
    clip = C[WIND_CLIP]
    obs[i, 0] = X[i, 0]
    obs[i, 1] = X[i, 1]
    obs[i, 2] = math.sin(X[i, 2])
    obs[i, 3] = math.cos(X[i, 2])
    for j in range(5):
        obs[i, 4 + j] = X[i, 6 + j]
    # Positions can outrun their bounds only in a wind beyond WIND_CLIP, and only on the step that
    # ends the episode out of bounds: clipped there.
    pb = C[POS_BOUND]
    obs[i, 9] = min(max(X[i, 3] - target[i, 0], -pb), pb)
    obs[i, 10] = min(max(X[i, 4] - target[i, 1], -pb), pb)
    obs[i, 11] = min(max(C[Z_GROUND] - X[i, 5], -1.0), C[H_BOUND])
    obs[i, 12] = min(max(wind_v, -clip), clip)
    obs[i, 13] = min(max(wind_dz, -clip), clip)


@_jit
def finish_one(i, X, status, a0, a1, target, dist, effort, C, wind_v, wind_dz, reward, reason, obs):
    """Distance, reward and reason of parachute i after its control interval, and its observation."""
    dx = X[i, 3] - target[i, 0]
    dy = X[i, 4] - target[i, 1]
    d = math.sqrt(dx * dx + dy * dy)
    e = a0 * a0 + a1 * a1
    effort[i] += e * C[CONTROL_DT]
    landing = C[LANDING_REWARD] != 0.0
    if landing:
        r = -C[EFFORT_COST] * e
    else:
        r = (dist[i] - d) / C[REACH] - C[EFFORT_COST] * e
    dist[i] = d
    st = status[i]
    lim = C[POSITION_LIMIT]
    rs = RUNNING
    if st == S.LANDED:
        rs = LANDED
        if not landing:
            r -= d / C[REACH]
        elif C[MISS_SCALE] > 0.0:  # the landing reward's logarithmic miss penalty
            r -= C[MISS_SCALE] * math.log1p(d / C[MISS_SCALE])
        else:
            r -= d
    elif st == S.SINGULAR:
        rs = ATTITUDE
    elif st == S.DIVERGED:
        rs = DIVERGED
    elif abs(dx) > lim or abs(dy) > lim or C[Z_GROUND] - X[i, 5] > C[Z_GROUND] + lim:
        rs = OUT_OF_BOUNDS
    if rs != RUNNING and rs != LANDED:
        r -= (d if landing else d / C[REACH]) + C[FAILURE_PENALTY]
    reward[i] = r
    reason[i] = rs
    observe_one(i, X, target, C, wind_v, wind_dz, obs)


@_jit
def _clipped(i, actions):
    """Action i clipped to the Box [-1, 1]^2 (what the env flies and charges for)."""
    return min(max(actions[i, 0], -1.0), 1.0), min(max(actions[i, 1], -1.0), 1.0)


@_jit
def _controls(i, actions, C, control):
    a0, a1 = _clipped(i, actions)
    control[i, 0] = a0 * C[AUTHORITY]
    control[i, 1] = a1 * C[AUTHORITY]
    return a0, a1


@_jit
def _commit(i, a0, a1, X, T, codes, wp, C, target, dist, effort, X_out, T_out, status, reward, reason, obs):
    for j in range(11):
        X[i, j] = X_out[i, j]
    T[i] = T_out[i]
    w = K.wind_eval(codes[i], wp[i], X[i, 3], X[i, 4], X[i, 5], T[i])
    finish_one(i, X, status, a0, a1, target, dist, effort, C, w[0], w[2], reward, reason, obs)


@_jit
def step_all_serial(X, T, dt, n_sub, P, codes, wp, actions, C, theta_limit, phi_limit, rate_limit, target, dist,
                    max_abs_theta, effort, X_out, T_out, status, control, reward, reason, obs,
                    G, M, gh, flown, flown_prev, control_prev, switch, act, m_state):
    """One control interval for a few parachutes, one after the other (the single env).

    ``actions`` are this interval's commands (charged as effort); the steering flown is ``flown``
    (``flown_prev`` on the first ``switch`` substeps): the commands themselves, or those of a
    transport delay. G, M, gh: the gust table (no nodes: no gusts); act, m_state: the actuators
    (no rows: none), see :func:`parachute_env._kernels.advance_one`."""
    for i in range(X.shape[0]):
        a0, a1 = _clipped(i, actions)
        _controls(i, flown, C, control)
        if switch > 0:
            _controls(i, flown_prev, C, control_prev)
        K.advance_one(i, X, T, dt, n_sub, C[Z_GROUND], P, codes, wp, control, theta_limit, phi_limit, rate_limit,
                      X_out, T_out, status, max_abs_theta, G, M, gh, control_prev, switch, act, m_state)
        _commit(i, a0, a1, X, T, codes, wp, C, target, dist, effort, X_out, T_out, status, reward, reason, obs)


@nb.njit(cache=_CACHE, parallel=True, error_model="numpy")
def step_all(X, T, dt, n_sub, P, codes, wp, actions, C, theta_limit, phi_limit, rate_limit, target, dist,
             max_abs_theta, effort, X_out, T_out, status, control, reward, reason, obs,
             G, M, gh, flown, flown_prev, control_prev, switch, act, m_state):
    """One control interval for a large batch: the physics in lane blocks, blocks in parallel
    (arguments as :func:`step_all_serial`)."""
    N = X.shape[0]
    for b in nb.prange((N + K.LANES - 1) // K.LANES):
        i0 = b * K.LANES
        i1 = min(N, i0 + K.LANES)
        for i in range(i0, i1):
            _controls(i, flown, C, control)
            if switch > 0:
                _controls(i, flown_prev, C, control_prev)
        K.advance_block(b, X, T, dt, n_sub, C[Z_GROUND], P, codes, wp, control, theta_limit, phi_limit,
                        rate_limit, X_out, T_out, status, max_abs_theta, G, M, gh, control_prev, switch, act,
                        m_state)
        for i in range(i0, i1):
            a0, a1 = _clipped(i, actions)
            _commit(i, a0, a1, X, T, codes, wp, C, target, dist, effort, X_out, T_out, status, reward, reason,
                    obs)


@_jit
def finish_all(X, status, actions, target, dist, effort, C, wind_vals, reward, reason, obs):
    for i in range(X.shape[0]):
        a0, a1 = _clipped(i, actions)
        finish_one(i, X, status, a0, a1, target, dist, effort, C, wind_vals[i, 0], wind_vals[i, 2],
                   reward, reason, obs)


@_jit
def observe_all(X, target, C, wind_vals, obs):
    for i in range(X.shape[0]):
        observe_one(i, X, target, C, wind_vals[i, 0], wind_vals[i, 2], obs)
