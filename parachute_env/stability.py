"""Small-disturbance stability of the steady glide (paper Sec. IV).

The Jacobian of :func:`parachute_env.dynamics.rhs` about the trim state is taken by complex-step
differentiation, Im f(x + i h e_j) / h, which is exact to rounding (no subtractive cancellation),
so the eigenvalues carry no finite-difference error.
"""

from __future__ import annotations

import dataclasses

import numpy as np
from scipy import optimize

from .dynamics import N_STATES, PHI, THETA, P, Q, U, V, W, initial_state, rhs
from .params import GlideParams, check_params

__all__ = [
    "trim_state",
    "jacobian",
    "longitudinal_eigenvalues",
    "lateral_eigenvalues",
    "full_eigenvalues",
    "stability_boundary",
    "LONGITUDINAL",
    "LATERAL",
]

LONGITUDINAL = (THETA, U, W, Q)
LATERAL = (PHI, V, P)
_H = 1e-30


def trim_state(params: GlideParams | None = None) -> np.ndarray:
    """The steady glide: theta = phi = psi = 0, (u, v, w) = (sin alpha0, 0, cos alpha0), no rates."""
    return initial_state(0.0, params)


def jacobian(x: np.ndarray, params: GlideParams | None = None) -> np.ndarray:
    """Exact Jacobian d f / d x (11 x 11) of the calm-air dynamics at state ``x``."""
    params = check_params(params)
    x = np.asarray(x, dtype=float)
    if x.shape != (N_STATES,):
        raise ValueError(f"x must have shape (11,), got {x.shape}")
    # Column j is the complex-step derivative along e_j; all 11 perturbations run as one batch.
    xc = np.tile(x.astype(complex), (N_STATES, 1)) + 1j * _H * np.eye(N_STATES)
    c = xc.T
    zero = np.zeros(N_STATES, dtype=complex)
    f = rhs(c[THETA], c[PHI], c[2], c[U], c[V], c[W], c[P], c[Q], zero, zero, zero, zero, zero, zero,
            *params.as_array())
    return np.array([np.imag(fi) / _H for fi in f])


def _sorted(eig: np.ndarray) -> np.ndarray:
    return eig[np.lexsort((eig.imag, eig.real))]


def longitudinal_eigenvalues(params: GlideParams | None = None) -> np.ndarray:
    """Eigenvalues of the longitudinal subsystem (theta, u, w, q) about the steady glide.

    For the paper's stable case (CNalpha = 0.552): -0.4997 +/- 0.1942i and -0.0565 +/- 0.4817i.
    Sorted by real part, then imaginary part.
    """
    A = jacobian(trim_state(params), params)
    idx = np.array(LONGITUDINAL)
    return _sorted(np.linalg.eigvals(A[np.ix_(idx, idx)]))


def lateral_eigenvalues(params: GlideParams | None = None) -> np.ndarray:
    """Eigenvalues of the lateral subsystem (phi, v, p) about the steady glide."""
    A = jacobian(trim_state(params), params)
    idx = np.array(LATERAL)
    return _sorted(np.linalg.eigvals(A[np.ix_(idx, idx)]))


def full_eigenvalues(params: GlideParams | None = None) -> np.ndarray:
    """All 11 eigenvalues of the linearised calm-air model (zeros for psi, x1, y1, z1 included)."""
    return _sorted(np.linalg.eigvals(jacobian(trim_state(params), params)))


def max_real_part(params: GlideParams | None = None) -> float:
    """Largest real part of the longitudinal eigenvalues (negative: stable steady glide)."""
    return float(np.max(longitudinal_eigenvalues(params).real))


def stability_boundary(params: GlideParams | None = None, bracket: tuple[float, float] = (0.01, 5.0),
                       xtol: float = 1e-12) -> float:
    """Critical CNalpha where the largest longitudinal real part crosses zero (Brent's method).

    All other parameters are taken from ``params``. The paper's value for its parameters is 0.352.
    Raises ValueError if the bracket does not contain a sign change.
    """
    params = check_params(params)
    lo, hi = (float(b) for b in bracket)

    def margin(cna: float) -> float:
        return max_real_part(dataclasses.replace(params, CNalpha=cna))

    f_lo, f_hi = margin(lo), margin(hi)
    if np.sign(f_lo) == np.sign(f_hi):
        raise ValueError(f"bracket {bracket} holds no stability change: max Re = {f_lo:.4g}, {f_hi:.4g}")
    return float(optimize.brentq(margin, lo, hi, xtol=xtol))
