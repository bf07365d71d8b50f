"""The corrected 5-DOF equations of motion of the gliding parachute.

This module holds the one implementation of the physics in the repository. :func:`rhs` is written
with elementwise array operations only, so the same source runs

* on numpy arrays (a whole batch at once: :func:`state_derivative`, the numpy integrator),
* on complex arrays (complex-step derivatives: :mod:`parachute_env.stability`), and
* on scalars inside the numba kernels of :mod:`parachute_env._kernels`, which compile it.

The equations correct the OCR copy of the paper's Eq. (3), whose signs and subscripts are garbled:

1. dw/dt carries +C_T0/(2k) cos(theta) cos(phi): with the printed minus sign no steady glide exists
   (at theta = 0, alpha = alpha0 the tangential force and the weight must cancel).
2. dq/dt carries +n u_c/(2 i (1 + R1)): the normal force acts at the canopy, z = -d, so its moment
   is r x F with that sign; the printed one makes the paper's stable case C_Nalpha = 0.552 unstable.
3. The cross terms of dw/dt are +q u - p v (rigid-body kinematics), not -p w + q u.
4. The payload velocity is (u + q e, v - p e, w) = v_O + omega x (0, 0, e).
5. phi is a state: the paper's phi = atan(cos(theta) psi' / theta') is an identity of the
   kinematics and cannot determine it (in the paper's cases phi stays 0).
6. Eq. (8b) has C_Talpha, not C_T0, as its slope factor.

With these the linearised model gives the paper's stability boundary and characteristic
frequencies (:mod:`parachute_env.stability`).

The wind vector
---------------
The paper's wind blows along +x1. Here the wind at the payload is

    W = V_w(s, z1, t) e_w + W_c e_c + W_z k,    e_w = (cos chi, sin chi, 0), e_c = (-sin chi, cos chi, 0),

a speed V_w along the horizontal unit vector e_w (the direction chi, from +x1 towards +y1), a
function of the along-wind coordinate s = e_w . (x1, y1), of z1 and of t, plus a cross-wind part W_c
and a vertical part W_z (positive down: the two a gust model gives). Its two effects are those of
the paper's V_w, derived the same way:

* kinematics: the payload's ground velocity is its air-relative velocity plus the wind,
  (x1', y1', z1') = L^T (u + q e, v - p e, w) + W;
* dynamics: (u, v, w) is the velocity of O relative to the air, so in the air's frame, which
  accelerates at the material derivative of the wind along the path, DW/Dt = dW/dt + (grad W) .
  (x1', y1', z1'), each mass element feels the inertial force -m DW/Dt. It acts at the total
  mass centre O (apparent mass included), so it has no moment about O, and adds
  -L DW/Dt to (u', v', w'). For the wind above, since e_w is constant,

      DW/Dt = (DV_w/Dt) e_w + (DW_c/Dt) e_c + (DW_z/Dt) k,
      DV_w/Dt = dV_w/ds s' + dV_w/dz1 z1' + dV_w/dt,   s' = e_w . (x1', y1'),

  and L e_w = (l11 cos chi + l12 sin chi, l21 cos chi + l22 sin chi, l31 cos chi + l32 sin chi),
  L e_c = (l12 cos chi - l11 sin chi, ...), L k = (l13, l23, l33).

At chi = 0 with W_c = W_z = 0 this is the paper's model term for term (s = x1, L e_w = (l11, l21,
l31), s' = x1'). :func:`rhs` computes the paper's case (``vector=False``, the default) operation for
operation as before, and the general one (``vector=True``) gives the same bits at chi = 0 without
cross or vertical wind (x * 1 and x + 0 are exact), so a wind along +x1 gives today's trajectories
to the last bit on every path. The equations are
invariant under a rotation by an angle beta about the vertical (gravity and the body's axial
symmetry have no horizontal direction): psi -> psi + beta, (x1, y1) rotated, chi -> chi + beta
maps solutions onto solutions, since L(psi + beta) = L(psi) R_z(beta)^T leaves L e_w, L e_c and
L k unchanged. The caller gives W_c, W_z and their material derivatives; the built-in winds (the
``direction`` field of :mod:`parachute_env.wind`) give V_w at s and chi.

State vector (nondimensional, earth axes z1 positive down, angles in radians)::

    index  name   meaning
    0      theta  pitch angle (3-2-1 Euler angles)
    1      phi    roll angle
    2      psi    yaw angle
    3      x1     payload position, earth axes
    4      y1
    5      z1     (positive down: z1 grows as the parachute falls)
    6      u      velocity of the mass centre O relative to the air, body axes
    7      v
    8      w
    9      p      body angular rates (r = 0: no spin about the symmetry axis)
    10     q
"""

from __future__ import annotations

import math

import numpy as np

from ._math import arctan, sincos
from .params import GlideParams, check_params

__all__ = ["STATE_NAMES", "N_STATES", "rhs", "state_derivative", "initial_state", "dcm", "direction_cosines"]

STATE_NAMES: tuple[str, ...] = ("theta", "phi", "psi", "x1", "y1", "z1", "u", "v", "w", "p", "q")
N_STATES = len(STATE_NAMES)
THETA, PHI, PSI, X1, Y1, Z1, U, V, W, P, Q = range(N_STATES)


def rhs(theta, phi, psi, u, v, w, p, q, Vw, dVw_dx1, dVw_dz1, dVw_dt, Mp, Mq,
        R1, R2, k, i, alpha0, CT0, CTalpha, CNalpha, vector=False, cw=1.0, sw=0.0, Wc=0.0, Wz=0.0, DWc_Dt=0.0,
        DWz_Dt=0.0):
    """Time derivative of the 11 states, elementwise (the corrected Eq. 3).

    The positions x1, y1, z1 enter only through the wind values (V_w and its partial derivatives at
    the payload), which the caller evaluates. ``Mp`` and ``Mq`` are steering angular accelerations
    added to dp/dt and dq/dt (zero: the paper's uncontrolled parachute). Returns the 11 derivatives
    in :data:`STATE_NAMES` order.

    With ``vector`` false (the default) the wind is the paper's, V_w along +x1, and the arguments
    after ``vector`` are not read. With ``vector`` true it is the wind vector of the module
    docstring ("The wind vector"): V_w along the horizontal unit vector (``cw``, ``sw``) =
    (cos chi, sin chi), a function of the along-wind coordinate s = cw x1 + sw y1, of z1 and of t
    (``dVw_dx1`` is dV_w/ds), plus a cross-wind component ``Wc`` along (-sw, cw) and a vertical one
    ``Wz`` (positive down), whose material derivatives ``DWc_Dt`` and ``DWz_Dt`` along the payload's
    path the caller gives. ``vector=True`` with chi = 0 and no cross or vertical wind gives the
    result of ``vector=False`` bit for bit (x * 1 and x + 0 are exact); the flag only spares the
    paper's case the extra arithmetic (the kernels pass it as a constant, which compiles it away).
    """
    d = 1.0 / (1.0 + R1)
    e = R1 * d
    inv2k = 0.5 / k
    inv2I = 0.5 / (i * (1.0 + R1))

    st, ct = sincos(theta)
    sf, cf = sincos(phi)
    sp, cp = sincos(psi)
    l11, l12, l13, l21, l22, l23, l31, l32, l33 = direction_cosines(st, ct, sf, cf, sp, cp)

    # Canopy air velocity (Eq. 6-7): the canopy sits at z = -d on the symmetry axis.
    uc = u - q * d
    vc = v + p * d
    s2 = uc * uc + vc * vc
    s = np.sqrt(s2)
    Vc2 = s2 + w * w
    Vc = np.sqrt(Vc2)
    # alpha = atan2(s, w) through the half-angle identity, which stays complex-analytic (for the
    # complex-step Jacobians); for w < 0 the denominator Vc + w is rewritten as s^2 / (Vc - w) to
    # avoid cancellation.
    fwd = w.real >= 0.0
    den = fwd * (Vc + w) + (1 - fwd) * s2 / (Vc - w + fwd)
    # s = 0 with w < 0 (air straight along -z): atan2(0, w) = pi, which the half-angle form misses.
    alpha = 2.0 * arctan(s / (den + (den == 0.0))) + np.pi * ((s == 0.0) * (1 - fwd))
    # Eq. 8a divided by s: n = C_N(alpha) Vc^2 / s, with n = 0 where s = 0 (then C_N(0) = 0).
    ra = alpha * (1.0 / alpha0)  # alpha / alpha0 (the reciprocal is loop-invariant in the kernels)
    n = CNalpha * (alpha / (s + (s == 0.0))) * (ra - 1.0) * Vc2
    # Eq. 8b with C_Talpha as the slope factor.
    CT = CT0 + 0.5 * CTalpha * alpha0 * (ra * ra - 1.0)

    # Payload velocity relative to the air, v_O + omega x (0, 0, e), rotated to earth axes.
    b1 = u + q * e
    b2 = v - p * e
    xa = l11 * b1 + l21 * b2 + l31 * w
    ya = l12 * b1 + l22 * b2 + l32 * w
    za = l13 * b1 + l23 * b2 + l33 * w
    if vector:
        # Ground velocity: air-relative velocity plus the wind V_w e_w + W_c e_c + W_z k (earth axes).
        dx1 = xa + Vw * cw - Wc * sw
        dy1 = ya + Vw * sw + Wc * cw
        dz1 = za + Wz
        # DV_w/Dt along the payload's path, s' = e_w . (x1', y1') its along-wind ground speed.
        aw = dVw_dx1 * (dx1 * cw + dy1 * sw) + dVw_dz1 * dz1 + dVw_dt
        # Body components of the wind's direction e_w = (cw, sw, 0): L e_w.
        e1 = l11 * cw + l12 * sw
        e2 = l21 * cw + l22 * sw
        e3 = l31 * cw + l32 * sw
    else:
        dx1 = xa + Vw
        dy1 = ya
        dz1 = za
        # Material derivative of the wind felt along the payload's path (the paper's DV_w/Dt).
        aw = dVw_dx1 * dx1 + dVw_dz1 * dz1 + dVw_dt
        e1, e2, e3 = l11, l21, l31

    g = CT0 * inv2k
    # The apparent acceleration -L DW/Dt, the along-wind term first.
    du = -n * uc * inv2k - g * st - q * w - aw * e1
    dv = -n * vc * inv2k + g * ct * sf + p * w - aw * e2
    dw = -CT * Vc2 * inv2k + g * ct * cf + q * u - p * v - aw * e3
    if vector:
        # ... and those of the cross-wind and vertical parts, e_c = (-sw, cw, 0) and k.
        du = du - (DWc_Dt * (l12 * cw - l11 * sw) + DWz_Dt * l13)
        dv = dv - (DWc_Dt * (l22 * cw - l21 * sw) + DWz_Dt * l23)
        dw = dw - (DWc_Dt * (l32 * cw - l31 * sw) + DWz_Dt * l33)
    # Normal force at the canopy, gravity at the real-mass centre R2/(1+R1) below O.
    dp = -n * vc * inv2I - CT0 * R2 * ct * sf * inv2I + Mp
    dq = n * uc * inv2I - CT0 * R2 * st * inv2I + Mq

    dtheta = q * cf
    dpsi = q * sf / ct
    dphi = p + dpsi * st
    return dtheta, dphi, dpsi, dx1, dy1, dz1, du, dv, dw, dp, dq


def direction_cosines(st, ct, sf, cf, sp, cp):
    """The earth-to-body direction cosines (3-2-1 sequence: body = L @ earth) from the sines and
    cosines of theta, phi and psi, as the nine entries ``(l11, l12, l13, l21, ..., l33)`` of L.

    Elementwise: numpy arrays (of one broadcast shape), complex arrays (complex-step derivatives)
    and, compiled, the scalars of the numba kernels (:mod:`parachute_env._kernels` inlines it into
    :func:`rhs`). :func:`dcm` stacks them into matrices from the angles.

    >>> [float(l) for l in direction_cosines(0.0, 1.0, 0.0, 1.0, 0.0, 1.0)]
    [1.0, 0.0, -0.0, 0.0, 1.0, 0.0, 0.0, 0.0, 1.0]
    """
    return (ct * cp, ct * sp, -st,
            sf * st * cp - cf * sp, sf * st * sp + cf * cp, sf * ct,
            cf * st * cp + sf * sp, cf * st * sp - sf * cp, cf * ct)


def dcm(theta, phi, psi) -> np.ndarray:
    """Earth-to-body direction-cosine matrix L_BV (3-2-1), shape ``theta.shape + (3, 3)``
    (:func:`direction_cosines` of the angles; the angles broadcast)."""
    theta, phi, psi = np.broadcast_arrays(*(np.asarray(a, dtype=float) for a in (theta, phi, psi)))
    entries = direction_cosines(np.sin(theta), np.cos(theta), np.sin(phi), np.cos(phi), np.sin(psi), np.cos(psi))
    return np.stack([np.stack(entries[:3], -1), np.stack(entries[3:6], -1), np.stack(entries[6:], -1)], -2)


def _check_state(x, name: str = "x") -> np.ndarray:
    arr = np.asarray(x)
    if arr.dtype.kind not in "fiuc":
        raise ValueError(f"{name} must be a numeric array, got dtype {arr.dtype}")
    if arr.ndim not in (1, 2) or arr.shape[-1] != N_STATES:
        raise ValueError(f"{name} must have shape (11,) or (N, 11), got {arr.shape}")
    return arr


def evaluate_wind(wind, x1, z1, t):
    """Call a wind on the numpy path, checking what it returns. Calm air (None) gives zeros."""
    if wind is None:
        zero = 0.0 * x1
        return zero, zero, zero, zero
    finite = np.isfinite(x1) & np.isfinite(z1)
    if np.ndim(finite) and not finite.all():
        # A diverged state (overflow inside an RK4 stage): the integrator flags it; the wind is not
        # asked about positions that are not numbers.
        vals = [np.zeros_like(x1) for _ in range(4)]
        tt = np.broadcast_to(t, np.shape(x1))[finite]
        for v, o in zip(vals, evaluate_wind(wind, x1[finite], z1[finite], tt)):
            v[finite] = o
        return tuple(vals)
    out = wind(x1, z1, t)
    if isinstance(out, list):
        out = tuple(out)
    if not isinstance(out, tuple) or len(out) != 4:
        raise ValueError(f"wind {wind!r} must return (V_w, dV_w/dx1, dV_w/dz1, dV_w/dt)")
    vals = []
    # Complex positions (complex-step derivatives of the flow) may give complex winds; real ones may not.
    kinds = "biufc" if any(np.iscomplexobj(v) for v in (x1, z1, t)) else "biuf"
    for label, o in zip(("V_w", "dV_w/dx1", "dV_w/dz1", "dV_w/dt"), out):
        o = np.asarray(o)
        if o.dtype.kind not in kinds:
            raise ValueError(f"wind {wind!r} returned {label} of dtype {o.dtype}, not real numbers")
        try:
            val = np.broadcast_to(o, np.shape(x1))
        except ValueError:
            raise ValueError(f"wind {wind!r} returned {label} of shape {o.shape}, which does not broadcast to the "
                             f"positions' shape {np.shape(x1)}") from None
        if not np.all(np.isfinite(val)):
            raise ValueError(f"wind {wind!r} returned a non-finite {label}")
        vals.append(val)
    return tuple(vals)


def state_derivative(t, x, params: GlideParams | None = None, wind=None, control=None) -> np.ndarray:
    """dx/dt of the corrected Eq. (3) for one state or a batch.

    Parameters
    ----------
    t : float or array_like, shape (N,)
        Time (nondimensional); only time-dependent winds use it.
    x : array_like, shape (11,) or (N, 11)
        States in :data:`STATE_NAMES` order.
    params : GlideParams, optional
        Defaults to ``GlideParams()`` (the paper's stable case).
    wind : callable or None
        A wind of :mod:`parachute_env.wind` or any callable of the wind protocol; None is calm air.
    control : array_like, shape (2,) or (N, 2), optional
        Steering angular accelerations added to dp/dt and dq/dt; None is the uncontrolled parachute.

    Returns
    -------
    numpy.ndarray
        Same shape as ``x``.
    """
    x = _check_state(x)
    params = check_params(params)
    cols = np.moveaxis(x, -1, 0)
    if control is None:
        Mp = Mq = 0.0
    else:
        control = np.asarray(control)
        if control.shape not in ((2,), x.shape[:-1] + (2,)):
            raise ValueError(f"control must have shape (2,) or {x.shape[:-1] + (2,)}, got {control.shape}")
        Mp, Mq = np.moveaxis(control, -1, 0)
    chi = getattr(wind, "direction", 0.0) if hasattr(wind, "along") else 0.0
    if chi == 0.0:
        Vw = evaluate_wind(wind, cols[X1], cols[Z1], t)
        out = rhs(cols[THETA], cols[PHI], cols[PSI], cols[U], cols[V], cols[W], cols[P], cols[Q],
                  *Vw, Mp, Mq, *params.as_array())
    else:
        # A built-in wind along (cos chi, sin chi): its formula at the along-wind coordinate s.
        cw, sw = math.cos(chi), math.sin(chi)
        Vw = evaluate_wind(wind.along, cols[X1] * cw + cols[Y1] * sw, cols[Z1], t)
        out = rhs(cols[THETA], cols[PHI], cols[PSI], cols[U], cols[V], cols[W], cols[P], cols[Q],
                  *Vw, Mp, Mq, *params.as_array(), True, cw, sw)
    return np.stack(np.broadcast_arrays(*out), axis=-1)


def initial_state(theta0, params: GlideParams | None = None) -> np.ndarray:
    """The paper's drop condition (Eq. 22) for pitch angle(s) ``theta0`` (radians).

    phi0 = psi0 = p0 = q0 = 0; the mass centre O at the earth origin, so the payload is at
    L^T (0, 0, e) = (e sin theta0, 0, e cos theta0); the air velocity is (sin alpha0, 0, cos alpha0)
    in earth axes, i.e. (u, v, w) = L (sin alpha0, 0, cos alpha0) in body axes. With theta0 = 0 this is
    exactly the steady glide.

    Returns shape (11,) for a scalar ``theta0`` and (N, 11) for an array of N values. A complex
    ``theta0`` (a complex-step perturbation, theta0 + i h) gives a complex state whose imaginary part
    is h d x(0) / d theta0.
    """
    params = check_params(params)
    th = np.asarray(theta0)
    th = th.astype(complex if np.iscomplexobj(th) else float)
    if th.ndim > 1:
        raise ValueError(f"theta0 must be a scalar or a 1-D array, got shape {th.shape}")
    if not np.all(np.isfinite(th)):
        raise ValueError("theta0 must be finite, got non-finite values")
    if np.any(np.abs(th.real) >= np.pi / 2):
        raise ValueError("theta0 must lie in (-pi/2, pi/2) radians (the Euler-angle singularity)")
    e = params.e
    sa, ca = np.sin(params.alpha0), np.cos(params.alpha0)
    st, ct = np.sin(th), np.cos(th)
    x = np.zeros(th.shape + (N_STATES,), dtype=th.dtype)
    x[..., THETA] = th
    x[..., X1] = e * st
    x[..., Z1] = e * ct
    # Body = L @ earth with phi = psi = 0: rows (ct, 0, -st), (0, 1, 0), (st, 0, ct).
    x[..., U] = ct * sa - st * ca
    x[..., W] = st * sa + ct * ca
    return x
