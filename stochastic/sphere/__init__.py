"""The falling sphere with a random initial speed (paper Sec. III, Eqs. 9-21, Figs. 2 and 3).

Units are the paper's (Eq. 10): time in V/g, length in V^2/g, speed in V, where V is the limit
speed of Eq. (9) before any drag change. ``xi`` is the vertical coordinate (positive downward,
``xi(0) = 0``), ``xi_dot`` = xi' its rate. The model is

    xi'' = 1 - (a xi')^2,      state X = (xi, xi'),  F = (xi', 1 - a^2 xi'^2),  div F = -2 a^2 xi',

with a = 1 in Fig. 2 and a = 1 -> 2 at xi = z_q = 0.62 in Fig. 3 (limit speed 1 -> 1/a = 0.5).
Only the initial speed xi'_0 is random; xi_0 is deterministic.

Two densities of xi'(t), and Monte Carlo as the judge
-----------------------------------------------------
* ``"liouville"`` (the paper's deterministic-stochastic method, Eqs. 16-20): integrate the augmented
  system w = (X, J), dJ/dt = -J div F = 2 a^2 xi' J, J(0) = 1, and take P = P0(xi'_0) J normalised by
  quadrature over the xi' grid (Eq. 19's P_n).
* ``"exact"``: the one-dimensional change of variables P = P0(xi'_0) / |d xi' / d xi'_0|, with the
  derivative from the tangent (variational) equation d(delta)/dt = -2 a^2 xi' delta, delta(0) = 1.

For this system the two coincide identically. F does not depend on xi, so the Jacobian matrix of
the flow is triangular, [[1, d xi/d xi'_0], [0, d xi'/d xi'_0]], and its determinant is
d xi'/d xi'_0 = delta; Liouville's J is the determinant of the inverse map, J = 1/delta. Equivalently
d(J delta)/dt = J delta (2 a^2 xi' - 2 a^2 xi') = 0: the product J delta = 1 is conserved. In closed
form (a = 1, T = tanh t): J = (cosh t + xi'_0 sinh t)^2 and d xi'/d xi'_0 = sech^2 t / (1 + xi'_0 T)^2,
whose product is 1. The parachute is different: there the equations depend on the
whole state and the full-state J is not 1/|d theta / d theta0|.

Numerically stable closed forms
-------------------------------
With s = a t, u0 = a xi'_0 and g = cosh s + u0 sinh s (= cosh(s + atanh u0) / cosh(atanh u0)):

    xi' = (tanh s + u0) / (a (1 + u0 tanh s)),   xi = log(g) / a^2,   J = g^2 = exp(2 a^2 xi).

These equal the paper's tanh(t + atanh xi'_0) and cosh^2(...)/cosh^2(...) but stay finite at
xi'_0 = 1 (atanh 1 = inf), where the Fig. 2b law vanishes, and also hold above the limit speed
(u0 > 1, the decelerating branch after the drag change of Fig. 3).

The Fig. 2b law
---------------
The OCR prints P0 = (5/4) xi'_0^2 (1 - xi'_0)^2 on [0, 1], which integrates to 1/24, not 1. This package reads
the paper's beta law as P0 = (a+b+1)!/(a! b!) s^a (1 - s)^b, i.e. Beta(a + 1, b + 1); the
a = b = 2 law is 30 s^2 (1 - s)^2 = Beta(3, 3), used here (:data:`FIG2B_LAW`). Since Eq. 19
normalises P_n anyway, the shape of the paper's curves is the same either way.

Where things live
-----------------
* :mod:`stochastic.sphere.model`: the laws, closed forms, the augmented RK4, the drag change;
* :mod:`stochastic.sphere.statistics`: densities, Monte Carlo speeds, distances, folds, moments;
* :mod:`stochastic.sphere.figures`: ``analyse_fig2/3a`` and ``plot_fig2/3a/3b``.

Every public name is also here: ``from stochastic.sphere import density``.
"""

from .figures import Fig2Result, Fig3aResult, analyse_fig2, analyse_fig3a, plot_fig2, plot_fig3a, plot_fig3b
from .model import (FIG2A_LAW, FIG2B_LAW, FIG3_LAW, Z_Q, AugmentedSolution, ClosedForm, DragChange, closed_form,
                    drag_change, drag_change_rk4, integrate_augmented, switch_time)
from .statistics import (Distances, DragMoments, FoldReport, SphereDensity, density, density_distances,
                         drag_change_moments, fold_points, is_monotone, monte_carlo_speeds)


__all__ = [
    "FIG2A_LAW", "FIG2B_LAW", "FIG3_LAW", "Z_Q",
    "ClosedForm", "closed_form",
    "AugmentedSolution", "integrate_augmented",
    "SphereDensity", "density", "monte_carlo_speeds", "Distances", "density_distances",
    "switch_time", "DragChange", "drag_change", "drag_change_rk4",
    "FoldReport", "fold_points", "is_monotone",
    "DragMoments", "drag_change_moments",
    "Fig2Result", "analyse_fig2", "plot_fig2",
    "Fig3aResult", "analyse_fig3a", "plot_fig3a", "plot_fig3b",
]
