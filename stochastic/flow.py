"""Trajectories of the one-parameter family theta0 -> theta(z1; theta0), with the two Jacobians the
densities need, taken at the crossing of each altitude level z1 (not at a fixed time: trajectories
of different theta0 reach a level at different times).

* :func:`tangent_map`: theta at each level and the exact derivative d theta / d theta0 along the
  level (the tangent, or variational, equation). Computed by complex-step differentiation of the
  whole discrete flow: RK4 is linear in its stages, so integrating theta0 + i h is the RK4
  discretisation of the augmented system (x, dx/dtheta0); the crossing time's dependence on theta0
  enters through the complex crossing fraction, so the derivative is taken along z1 = const.
* :func:`liouville_map`: the paper's deterministic-stochastic method (Eqs. 16-20): the augmented
  system (X, J) with dJ/dt = -J div F integrated with the trajectories, div F = trace dF/dX over all
  11 states taken exactly by complex steps (wind gradients included), J interpolated at the crossing.
"""

from __future__ import annotations

import dataclasses
import math

import numpy as np

from parachute_env import GlideParams, _interp, check_params
from parachute_env.dynamics import N_STATES, PHI, THETA, Z1, evaluate_wind, initial_state, rhs
from parachute_env.simulate import (
    DEFAULT_DIVERGENCE_LIMIT,
    DEFAULT_THETA_LIMIT,
    Status,
    _check_levels,
    _cross_levels_numpy,
    _diverged_cols,
)

__all__ = ["LevelMap", "tangent_map", "liouville_map"]

_H = 1e-20  # complex-step size: no subtraction, so any tiny h is exact to rounding


@dataclasses.dataclass(frozen=True)
class LevelMap:
    """theta at the crossing of each level for each theta0, with a Jacobian.

    theta0 (M,); levels (K,); theta (M, K); jac (M, K): d theta / d theta0 along the level
    (tangent_map) or the Liouville J (liouville_map); ok (M,): crossed every level (failed
    trajectories are counted, and their entries are NaN)."""

    theta0: np.ndarray
    levels: np.ndarray
    theta: np.ndarray
    jac: np.ndarray
    ok: np.ndarray
    status: np.ndarray

    @property
    def n_failed(self) -> int:
        return int(np.count_nonzero(~self.ok))


def _n_steps(levels, params, dt, max_time):
    if max_time is None:
        max_time = 5.0 * levels[-1] / math.cos(params.alpha0)
    return int(math.ceil(max_time / dt - 1e-9))


def tangent_map(theta0, levels, params: GlideParams | None = None, wind=None, *, dt: float = 0.05,
                max_time: float | None = None, theta_limit: float = DEFAULT_THETA_LIMIT,
                divergence_limit: float = DEFAULT_DIVERGENCE_LIMIT) -> LevelMap:
    """theta(z_k; theta0) and d theta / d theta0 at fixed z_k for the Eq. 22 starts theta0 (radians)."""
    params = check_params(params)
    theta0 = np.atleast_1d(np.asarray(theta0, dtype=float))
    x0 = initial_state(theta0 + 1j * _H, params)
    levels = _check_levels(levels, float(x0[:, Z1].real.max()))
    out, _, reached, status, _ = _cross_levels_numpy(
        x0, levels, tuple(params.as_array()), wind, dt, _n_steps(levels, params, dt, max_time),
        float(theta_limit), math.inf, float(divergence_limit), (THETA,))
    status[status == Status.RUNNING] = Status.TIMEOUT
    ok = status == Status.LANDED
    theta = np.where(reached, out[..., 0].real, np.nan)
    jac = np.where(reached, out[..., 0].imag / _H, np.nan)
    return LevelMap(theta0=theta0, levels=levels, theta=theta, jac=jac, ok=ok, status=status)


def _f_and_div(t, c, P, wind):
    """F(c) and div F(c) for a column batch c (11, n), div F by 11 complex steps."""
    n = c.shape[1]
    cc = np.repeat(c[:, None, :].astype(complex), N_STATES, axis=1)  # (11, 11, n): copy j perturbs state j
    cc[np.arange(N_STATES), np.arange(N_STATES), :] += 1j * _H
    flat = cc.reshape(N_STATES, N_STATES * n)
    tt = np.repeat(np.broadcast_to(t, (n,))[None, :], N_STATES, axis=0).reshape(-1)
    Vw = evaluate_wind(wind, flat[3], flat[Z1], tt)
    f = np.array(rhs(flat[0], flat[1], flat[2], flat[6], flat[7], flat[8], flat[9], flat[10], *Vw, 0.0, 0.0, *P))
    f = f.reshape(N_STATES, N_STATES, n)
    F = f[:, 0, :].real
    div = np.einsum("jjn->n", f.imag) / _H
    return F, div


def liouville_map(theta0, levels, params: GlideParams | None = None, wind=None, *, dt: float = 0.05,
                  max_time: float | None = None, theta_limit: float = DEFAULT_THETA_LIMIT,
                  divergence_limit: float = DEFAULT_DIVERGENCE_LIMIT) -> LevelMap:
    """theta(z_k; theta0) and the Liouville Jacobian J (dJ/dt = -J div F, J(0) = 1) at the crossing
    of each level: the paper's augmented system (X, J), RK4 on both (Eq. 20)."""
    params = check_params(params)
    theta0 = np.atleast_1d(np.asarray(theta0, dtype=float))
    X = initial_state(theta0, params)
    levels = _check_levels(levels, float(X[:, Z1].max()))
    P = tuple(params.as_array())
    M, K = theta0.size, levels.size
    C = X.T.copy()
    J = np.ones(M)
    T = np.zeros(M)
    theta = np.full((M, K), np.nan)
    jac = np.full((M, K), np.nan)
    nxt = np.zeros(M, dtype=np.int64)
    status = np.full(M, Status.RUNNING, dtype=np.int8)
    for _ in range(_n_steps(levels, params, dt, max_time)):
        idx = np.flatnonzero(status == Status.RUNNING)
        if idx.size == 0:
            break
        c, j0, t = C[:, idx], J[idx], T[idx]
        k1, d1 = _f_and_div(t, c, P, wind)
        g1 = -j0 * d1
        k2, d2 = _f_and_div(t + 0.5 * dt, c + 0.5 * dt * k1, P, wind)
        g2 = -(j0 + 0.5 * dt * g1) * d2
        k3, d3 = _f_and_div(t + 0.5 * dt, c + 0.5 * dt * k2, P, wind)
        g3 = -(j0 + 0.5 * dt * g2) * d3
        k4, d4 = _f_and_div(t + dt, c + dt * k3, P, wind)
        g4 = -(j0 + dt * g3) * d4
        cn = c + dt / 6.0 * (k1 + 2 * k2 + 2 * k3 + k4)
        jn = j0 + dt / 6.0 * (g1 + 2 * g2 + 2 * g3 + g4)
        bad = _diverged_cols(cn, divergence_limit) | ~np.isfinite(jn)
        status[idx[bad]] = Status.DIVERGED
        cross = ~bad & (cn[Z1] >= levels[np.minimum(nxt[idx], K - 1)])
        if np.any(cross):
            s = np.flatnonzero(cross)
            m1, dm1 = _f_and_div(t[s] + dt, cn[:, s], P, wind)
            gm1 = -jn[s] * dm1
            for q, i in zip(s, idx[s]):
                while nxt[i] < K and cn[Z1, q] >= levels[nxt[i]]:
                    k = nxt[i]
                    tau = _interp.crossing_fraction(c[Z1, q], k1[Z1, q], cn[Z1, q], m1[Z1, s == q][0], dt, levels[k])
                    r = np.flatnonzero(s == q)[0]
                    theta[i, k] = _interp.hermite(c[THETA, q], k1[THETA, q], cn[THETA, q], m1[THETA, r], tau, dt)
                    jac[i, k] = _interp.hermite(j0[q], g1[q], jn[q], gm1[r], tau, dt)
                    nxt[i] += 1
                if nxt[i] == K:
                    status[i] = Status.LANDED
        live = ~bad & (status[idx] == Status.RUNNING)
        sing = live & ((np.abs(cn[THETA]) >= theta_limit) | (np.abs(cn[PHI]) >= math.inf))
        status[idx[sing]] = Status.SINGULAR
        move = live & ~sing
        C[:, idx[move]] = cn[:, move]
        J[idx[move]] = jn[move]
        T[idx[move]] += dt
    status[status == Status.RUNNING] = Status.TIMEOUT
    ok = status == Status.LANDED
    return LevelMap(theta0=theta0, levels=levels, theta=theta, jac=jac, ok=ok, status=status)
