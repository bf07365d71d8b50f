"""Ground-crossing interpolation, elementwise (runs on numpy arrays and, compiled, on scalars).

Inside the RK4 step that crosses z1 = z_ground the state is represented by the cubic Hermite
polynomial through the step's two end states and their derivatives (error O(dt^4), one order below
RK4's local error, against O(dt^2) for linear interpolation). The crossing fraction tau in [0, 1] is
the root of the cubic for z1, found by safeguarded Newton iterations from the linear guess.
"""

from __future__ import annotations

import numpy as np

NEWTON_ITERATIONS = 8


def hermite(y0, m0, y1, m1, tau, dt):
    """Cubic Hermite value at fraction ``tau`` of a step of length ``dt``."""
    t2 = tau * tau
    t3 = t2 * tau
    return ((2.0 * t3 - 3.0 * t2 + 1.0) * y0 + (t3 - 2.0 * t2 + tau) * dt * m0
            + (-2.0 * t3 + 3.0 * t2) * y1 + (t3 - t2) * dt * m1)


def hermite_slope(y0, m0, y1, m1, tau, dt):
    """d hermite / d tau at fraction ``tau`` (per unit tau, not per unit time)."""
    t2 = tau * tau
    return ((6.0 * t2 - 6.0 * tau) * y0 + (3.0 * t2 - 4.0 * tau + 1.0) * dt * m0
            + (-6.0 * t2 + 6.0 * tau) * y1 + (3.0 * t2 - 2.0 * tau) * dt * m1)


def crossing_fraction(z0, m0, z1, m1, dt, z_ground):
    """tau in [0, 1] with hermite(z0, m0, z1, m1, tau, dt) = z_ground, given z0 < z_ground <= z1."""
    gap = z1 - z0
    tau = np.minimum(np.maximum((z_ground - z0) / (gap + (gap == 0.0)), 0.0), 1.0)
    for _ in range(NEWTON_ITERATIONS):
        t2 = tau * tau
        t3 = t2 * tau
        # The cubic of hermite() written out: the compiled kernel cannot call a Python global.
        val = ((2.0 * t3 - 3.0 * t2 + 1.0) * z0 + (t3 - 2.0 * t2 + tau) * dt * m0
               + (-2.0 * t3 + 3.0 * t2) * z1 + (t3 - t2) * dt * m1) - z_ground
        der = ((6.0 * t2 - 6.0 * tau) * z0 + (3.0 * t2 - 4.0 * tau + 1.0) * dt * m0
               + (-6.0 * t2 + 6.0 * tau) * z1 + (3.0 * t2 - 2.0 * tau) * dt * m1)
        ok = der > 0.0
        tau = np.minimum(np.maximum(tau - ok * val / (der + (1 - ok)), 0.0), 1.0)
    return tau
