"""Resonance of the stable parachute with the altitude-periodic wind (paper Sec. V, Fig. 7).

The wind V_w = mean + amplitude sin(Omega_z z1) varies with altitude; a parachute descending at the
rate dz1/dt ~ cos(alpha0) (= 0.906 in units of V0*) feels it at the temporal frequency
Omega_z dz1/dt. The paper compares Omega_z itself with the characteristic frequencies 0.1942 and
0.4817; :func:`wind_sweep` measures the response over a range of Omega_z and marks both readings.
"""

from __future__ import annotations

import dataclasses

import numpy as np

from parachute_env import GlideParams
from parachute_env.dynamics import THETA, initial_state
from parachute_env.simulate import cross_levels, descend
from parachute_env.stability import longitudinal_eigenvalues
from parachute_env.results import Result
from parachute_env.wind import AltitudePeriodicWind

from .density import law_and_levels

__all__ = ["WindSweep", "wind_sweep"]


@dataclasses.dataclass(frozen=True)
class WindSweep(Result):
    """omega (M,); response_mean (M,): max |mean theta| over the levels near the ground [rad];
    response_std (M,): max std of theta there; descent_rate (M,): dz1/dt of the steady glide in each
    wind; forcing (M,) = omega * descent_rate; characteristic (2,): the imaginary parts of the
    longitudinal eigenvalues; n_failed (M,)."""

    omega: np.ndarray
    levels: np.ndarray
    response_mean: np.ndarray
    response_std: np.ndarray
    descent_rate: np.ndarray
    forcing: np.ndarray
    characteristic: np.ndarray
    n_failed: np.ndarray
    n_nodes: int


def wind_sweep(omegas, theta0_range, a: float = 2.0, b: float = 2.0, params: GlideParams | None = None, *,
               mean: float = 1.0, amplitude: float = 0.1, levels=None, n_nodes: int = 24, dt: float = 0.05,
               z_ground: float = 60.0) -> WindSweep:
    """Response of theta near the ground to the wind mean + amplitude sin(Omega_z z1), per Omega_z.

    Moments by Gauss-Jacobi quadrature with ``n_nodes`` nodes (the small-perturbation map is smooth:
    16 nodes already agree with Monte Carlo to its confidence interval); ``levels`` default to
    41 levels on [40, 60].
    """
    levels = np.linspace(40.0, z_ground, 41) if levels is None else levels
    params, law, levels = law_and_levels(levels, theta0_range, a, b, params, z_ground)
    omegas = np.atleast_1d(np.asarray(omegas, dtype=float))
    if omegas.ndim != 1 or omegas.size == 0 or not np.all(np.isfinite(omegas)) or np.any(omegas < 0):
        raise ValueError(f"omegas must be a non-empty 1-D array of finite values >= 0, got {omegas!r}")
    x, w = law.gauss_jacobi(n_nodes)
    x0 = initial_state(x, params)
    M = omegas.size
    rm, rs, rate, failed = (np.zeros(M) for _ in range(4))
    for m, om in enumerate(omegas):
        wind = AltitudePeriodicWind(mean=mean, amplitude=amplitude, omega=om)
        th = cross_levels(x0, levels, params, wind, dt=dt, fields=(THETA,)).x[..., 0]
        ok = np.all(np.isfinite(th), axis=1)
        failed[m] = np.count_nonzero(~ok)
        ww = w[ok] / w[ok].sum()
        mu = ww @ th[ok]
        sd = np.sqrt(np.maximum(ww @ (th[ok] - mu) ** 2, 0.0))
        rm[m], rs[m] = np.max(np.abs(mu)), np.max(sd)
        glide = descend(initial_state(0.0, params), params, wind, z_ground=z_ground, dt=dt)
        rate[m] = (z_ground - initial_state(0.0, params)[5]) / glide.t_land[0]
    eig = longitudinal_eigenvalues(params)
    char = np.sort(np.unique(np.round(np.abs(eig.imag[eig.imag > 0]), 12)))
    return WindSweep(omegas, levels, rm, rs, rate, omegas * rate, char, failed.astype(int), int(n_nodes))
