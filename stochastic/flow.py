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

import numpy as np

from parachute_env import GlideParams, check_params
from parachute_env.results import Result
from parachute_env.dynamics import N_STATES, THETA, Z1, evaluate_wind, initial_state, rhs
from parachute_env.simulate import (DEFAULT_DIVERGENCE_LIMIT, DEFAULT_THETA_LIMIT, LevelCrossings, check_levels,
                                    cross_levels_field, default_max_time, model_field)

__all__ = ["LevelMap", "tangent_map", "liouville_map"]

_H = 1e-20  # complex-step size: no subtraction, so any tiny h is exact to rounding


@dataclasses.dataclass(frozen=True)
class LevelMap(Result):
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


def _crossings(field, x0, levels, params, dt, max_time, theta_limit, divergence_limit, fields) -> LevelCrossings:
    """The level crossings of the flow of ``field`` from the Eq. 22 starts ``x0`` (the numpy
    integrator of cross_levels, which carries complex and augmented states)."""
    z_start = x0[:, Z1].real
    if max_time is None:
        max_time = default_max_time(z_start, check_levels(levels, float(z_start.max()))[-1], params)
    return cross_levels_field(field, x0, levels, dt=dt, max_time=max_time, fields=fields, theta_limit=theta_limit,
                              divergence_limit=divergence_limit)


def tangent_map(theta0, levels, params: GlideParams | None = None, wind=None, *, dt: float = 0.05,
                max_time: float | None = None, theta_limit: float = DEFAULT_THETA_LIMIT,
                divergence_limit: float = DEFAULT_DIVERGENCE_LIMIT) -> LevelMap:
    """theta(z_k; theta0) and d theta / d theta0 at fixed z_k for the Eq. 22 starts theta0 (radians)."""
    params = check_params(params)
    theta0 = np.atleast_1d(np.asarray(theta0, dtype=float))
    x0 = initial_state(theta0 + 1j * _H, params)
    cr = _crossings(model_field(params, wind), x0, levels, params, dt, max_time, theta_limit, divergence_limit,
                    (THETA,))
    theta = np.where(cr.reached, cr.x[..., 0].real, np.nan)
    jac = np.where(cr.reached, cr.x[..., 0].imag / _H, np.nan)
    return LevelMap(theta0=theta0, levels=cr.levels, theta=theta, jac=jac, ok=cr.ok, status=cr.status)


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
    of each level: the paper's augmented system (X, J), RK4 on both (Eq. 20), J the 12th row of the
    state that the level-crossing integrator carries."""
    params = check_params(params)
    theta0 = np.atleast_1d(np.asarray(theta0, dtype=float))
    X = initial_state(theta0, params)
    P = tuple(params.as_array())

    def augmented(t, c):
        F, div = _f_and_div(t, c[:N_STATES], P, wind)
        return np.concatenate([F, (-c[N_STATES] * div)[None]])

    x0 = np.concatenate([X, np.ones((theta0.size, 1))], axis=1)
    cr = _crossings(augmented, x0, levels, params, dt, max_time, theta_limit, divergence_limit, (THETA, N_STATES))
    return LevelMap(theta0=theta0, levels=cr.levels, theta=cr.x[..., 0], jac=cr.x[..., 1], ok=cr.ok, status=cr.status)
