"""The group drop of the paper's Sec. VI (Figs. 8a-c): random drop points, landing density on the ground.

The problem
-----------
A group of identical parachutes is dropped at t = 0 on the plane x1(0) = 0.5 y1(0) (the slope is
:attr:`GroupDrop.x_per_y`). y1(0) and z1(0) are independent and symmetrically beta-distributed
around their means; every other initial value is Eq. 22's with theta0 = 0 (the steady glide). The
parachutes land at z1 = z1f = 60. The motion is planar (theta0 = 0, phi = psi = 0, the wind is
along x1), so y1(t) = y1(0) along every trajectory, and the map
(y1(0), z1(0)) -> (x1f, y1f) has the triangular Jacobian

    J = [[d x1f / d y1(0), d x1f / d z1(0)],
         [1,               0             ]],     det J = -d x1f / d z1(0).

The density of the landing points is then P_ground(x1f, y1f) = P_Y(y1f) P_Z(z1(0)) / |d x1f / d z1(0)|
summed over the branches z1(0) of x1f = X(y1f, z1(0)) (:func:`ground_density_exact`). The derivative
is taken by complex step through :func:`parachute_env.simulate.cross_levels_field`, which carries the
crossing-time dependence, so it is the exact derivative of the discrete landing map.

Choices the paper leaves open (all options)
-------------------------------------------
* Spreads: y1(0) ~ BetaLaw(2, 2) on [mean_y - 5, mean_y + 5] (mean_y = 0), z1(0) ~ BetaLaw(2, 2) on
  [mean_z - 5, mean_z + 5]; lengths in units of L.
* Drop point: the drawn (x1, y1, z1)(0) is the PAYLOAD position (the paper's x1, y1, z1 are the
  payload's coordinates), the mass centre O is e = R1/(1+R1) above it, exactly Eq. 22a's
  offset for theta0 = 0. ``drop_point="mass_centre"`` draws O instead (payload at z1(0) + e).
  With the payload reading the steady glide gives the calm-air closed form
  x1f = x1(0) + (z1f - z1(0)) tan(alpha0), y1f = y1(0).
* Mean drop altitude z1(0) = 40, i.e. 20 L above the ground (see the wind below).
* Wind: :data:`GROUP_WIND`, the paper's shear law with its magnitude, blowing toward -x1.

The paper's shear law, read literally
-------------------------------------
V_w = 0.23 (1 + 0.03 x1) (z1f - z1)^0.7 along +x1 (:data:`PAPER_SHEAR`, ``ShearWind()``). From the
height of the paper's other figures (z1(0) ~ 0, 60 L above the ground) it is a tailwind of 4.0
glide speeds, and the factor (1 + 0.03 x1) makes it grow exponentially along the drift: the steady
glide from z1 = 0 pitches into the Euler-angle limit after 36 time units (SINGULAR), and so do 88 %
of drops around z1(0) = 20 (measured, 2 * 10^4 draws). From z1(0) = 40 +/- 5 every drop lands, but
the drift is +44 L on a 9 L glide (mean x1f 53 against 9.3 in calm air), pitch up to 37 deg, and no
parachute lands short of the calm-air footprint. The paper says the wind spreads the touch points
along x1f AND raises "the probability of landing at shorter x1f than for V_w = 0": only a wind
AGAINST the glide (the glide is toward +x1) lands short. :data:`GROUP_WIND` = ShearWind(scale=-0.23)
does both at z1(0) = 40 +/- 5 (std of x1f 2.1 against 1.3 in calm air, every landing short of the
calm mean, pitch below 35 deg, no failure). Drops from above z1(0) ~ 31 with the headwind drift to
the line x1 = -1/0.03 = -33.3 where the law's factor (1 + 0.03 x1) vanishes and reverses the wind:
the map has a near-jump there (x1f changes by 9 L between z1(0) = 31 and 32), another artefact of
the law outside |0.03 x1| << 1.

Units: nondimensional (lengths in L, time in L / V0*); z1 positive down.

>>> drop = GroupDrop()
>>> drop.z_law.lo, drop.z_law.hi
(35.0, 45.0)

Where things live
-----------------
* :mod:`stochastic.group.model`: :class:`GroupDrop`, the winds, the landing map and its Jacobian;
* :mod:`stochastic.group.statistics`: the drop-point density, the exact and Monte Carlo ground
  densities, :func:`group_drop`;
* :mod:`stochastic.group.figures`: ``plot_fig8a/b/c``;
* :mod:`stochastic.landing`: :class:`LandingStatistics` and :func:`landing_statistics`, here too.
"""

from ..density import mc_total_variation_floor, total_variation
from ..landing import GAUSSIAN_COVERAGE, LandingStatistics, SigmaEllipse, gaussian_cep, landing_statistics
from .figures import plot_fig8a, plot_fig8b, plot_fig8c
from .model import GROUP_WIND, PAPER_SHEAR, GroupDrop, LandingJacobian, landing_jacobian
from .statistics import (GroundDensityExact, GroundMonteCarlo, GroupDropCase, GroupDropResult, InitialDensity,
                         ground_density_exact, ground_density_mc, group_drop, initial_density)

__all__ = [
    "GAUSSIAN_COVERAGE",
    "GROUP_WIND",
    "PAPER_SHEAR",
    "GroundDensityExact",
    "GroundMonteCarlo",
    "GroupDrop",
    "GroupDropCase",
    "GroupDropResult",
    "InitialDensity",
    "LandingJacobian",
    "LandingStatistics",
    "SigmaEllipse",
    "gaussian_cep",
    "ground_density_exact",
    "ground_density_mc",
    "group_drop",
    "initial_density",
    "landing_jacobian",
    "landing_statistics",
    "mc_total_variation_floor",
    "plot_fig8a",
    "plot_fig8b",
    "plot_fig8c",
    "total_variation",
]
