"""The target probes of ``config["target_probe"] = "compiled"``: the guidance law flown to the
ground in one compiled loop.

A preset with ``target_reachable`` places each target where the guidance law
(:class:`parachute_env.guidance.GuidanceController`, default gains), aimed at a drawn point, lands
from the episode's start (:meth:`parachute_env.envs.task.GlideTask._reachable_targets`): one flight
of the law per reset. Flown step by step in numpy (``"numpy"``, the default: the Gusty preset's
targets as they always were) the probe costs about an episode's worth of Python calls, ten times
the episode itself. Here the law is compiled: :func:`guidance_action` is
:func:`parachute_env.guidance.guidance_law`, the elementwise law ``GuidanceController.__call__``
evaluates on arrays, compiled for one observation (every operation in the same order; its
elementary operations are overloaded below with their scalar forms, the platform's libm rather
than numpy's, so the actions agree to round-off: ``tests/test_gusts.py`` checks the two against
each other, and the targets they place), and :func:`fly_guidance_blocks` flies it with the task's
own compiled step in lanes (:func:`parachute_env._kernels.advance_block`, the vector env's), blocks
of rows in parallel. A row's bits do not depend on the other rows of its batch, so a target is the
same whether the single env, the vector env or a batch drawn ahead probed it.
"""

from __future__ import annotations

import math
import sys

import numba as nb
import numpy as np
from numba.core import types
from numba.extending import overload

from .. import _kernels as K
from .. import _numba_cache
from .. import guidance as _guidance
from . import _task_kernels as TK

# Keyed on the law's module too: an edit of the law is never served stale from the cache.
_CACHE = _numba_cache.enable(__file__, _numba_cache.digest(sys._getframe(0).f_code, _guidance,
                                                           base=K.SOURCES_DIGEST))
_jit = nb.njit(cache=_CACHE, error_model="numpy")

#: The order of the gains in :func:`guidance_action`'s ``gains`` array (GuidanceGains' fields).
GAIN_ORDER = _guidance.GAIN_ORDER


def _scalar(func, impl) -> None:
    """Compile ``func`` of :mod:`parachute_env.guidance` on floats (and booleans) as ``impl``
    (its arguments named a, b, c)."""
    def scalars(*args):
        return impl if all(isinstance(x, (types.Float, types.Boolean)) for x in args) else None

    typing = {1: lambda a: scalars(a), 2: lambda a, b: scalars(a, b), 3: lambda a, b, c: scalars(a, b, c)}
    overload(func, jit_options={"error_model": "numpy"})(typing[func.__code__.co_argcount])


_scalar(_guidance._sin, lambda a: math.sin(a))
_scalar(_guidance._cos, lambda a: math.cos(a))
_scalar(_guidance._hypot, lambda a, b: math.hypot(a, b))
_scalar(_guidance._atan2, lambda a, b: math.atan2(a, b))
_scalar(_guidance._arccos, lambda a: math.acos(a))
_scalar(_guidance._sqrt, lambda a: math.sqrt(a))
_scalar(_guidance._maximum, lambda a, b: max(a, b))
_scalar(_guidance._minimum, lambda a, b: min(a, b))
_scalar(_guidance._clip, lambda a, b, c: min(max(a, b), c))
_scalar(_guidance._select, lambda a, b, c: b if a else c)
_scalar(_guidance._any, lambda a: a)
_scalar(_guidance._wrap, _guidance._wrap)  # (the same arithmetic, on a float)

_law = nb.njit(error_model="numpy")(_guidance.guidance_law)


@_jit
def guidance_action(o, gains, g, v_trim, authority, chi_w):
    """The guidance law's (float32-rounded) actions for one observation ``o`` (14,), with the
    gains in :data:`GAIN_ORDER`, the law's g and trim speed, the control authority and the wind
    direction chi_w: :func:`parachute_env.guidance.guidance_law` compiled, saturated as
    ``GuidanceController.__call__`` saturates it."""
    mp, mq = _law(float(o[0]), float(o[1]), float(o[2]), float(o[3]), float(o[4]), float(o[5]), float(o[6]),
                  float(o[7]), float(o[8]), float(o[9]), float(o[10]), float(o[11]), float(o[12]), float(o[13]),
                  chi_w, gains, g, v_trim)
    out = np.empty(2)
    for j, m in enumerate((mp, mq)):
        a = m / authority
        if math.isnan(a):
            a = 0.0
        out[j] = float(np.float32(_guidance._clip(a, -1.0, 1.0)))
    return out[0], out[1]


@nb.njit(cache=_CACHE, parallel=True, error_model="numpy")
def fly_guidance_blocks(X, T, dt, n_sub, P, codes, wp, C, theta_limit, phi_limit, rate_limit, target, dist,
                        max_abs_theta, effort, X_out, T_out, status, control, reward, reason, obs, max_steps,
                        gains, g, v_trim, authority, chi_w, G, M, A, end_reason, end_point):
    """Fly the guidance law (aimed at each row's target) on every row of a task's arrays until its
    episode ends, at most ``max_steps`` control steps (GlideTask.fly with the compiled law): each
    row's end reason (RUNNING if it did not end) and horizontal position into ``end_reason`` and
    ``end_point``. The arrays are the task's (GlideTask.step's arguments); G, M and A are the
    kernels' "no gusts" and "no actuator". The physics of each block of ``LANES`` rows runs in
    lanes (:func:`parachute_env._kernels.advance_block`, the vector env's), blocks in parallel.
    Each row's bits are its own, whatever the other rows of the batch (lanes do not mix; a block
    whose rows fly winds of different kinds flies them one by one, as advance_block does). A row
    that has ended keeps its state: its lane flies on to the block's end, its results unread."""
    n = X.shape[0]
    actions = np.zeros((n, 2))
    for b in nb.prange((n + K.LANES - 1) // K.LANES):
        i0 = b * K.LANES
        i1 = min(n, i0 + K.LANES)
        alive = np.ones(i1 - i0, dtype=np.bool_)
        for i in range(i0, i1):
            end_reason[i] = TK.RUNNING
            w = K.wind_eval(codes[i], wp[i], X[i, 3], X[i, 4], X[i, 5], T[i])
            TK.observe_one(i, X, target, C, w[0], w[2], obs)
        left = i1 - i0
        for _ in range(max_steps):
            for i in range(i0, i1):
                if alive[i - i0]:
                    actions[i, 0], actions[i, 1] = guidance_action(obs[i], gains, g, v_trim, authority, chi_w[i])
                    TK._controls(i, actions, C, control)
            K.advance_block(b, X, T, dt, n_sub, C[TK.Z_GROUND], P, codes, wp, control, theta_limit, phi_limit,
                            rate_limit, X_out, T_out, status, max_abs_theta, G, M, 1.0, control, 0, A, A)
            for i in range(i0, i1):
                if alive[i - i0]:
                    a0, a1 = TK._clipped(i, actions)
                    TK._commit(i, a0, a1, X, T, codes, wp, C, target, dist, effort, X_out, T_out, status, reward,
                               reason, obs)
                    if reason[i] != TK.RUNNING:
                        alive[i - i0] = False
                        left -= 1
                        end_reason[i] = reason[i]
                        end_point[i, 0], end_point[i, 1] = X[i, 3], X[i, 4]
            if left == 0:
                break
        for i in range(i0, i1):
            if alive[i - i0]:
                end_point[i, 0], end_point[i, 1] = X[i, 3], X[i, 4]
