"""The elementary functions the physics calls: numpy's ufuncs here, vectorisable code when compiled.

:func:`parachute_env.dynamics.rhs` and the wind formulas call :func:`sincos` and :func:`arctan`
instead of ``np.sin`` / ``np.cos`` / ``np.arctan``. Called from Python (numpy arrays, complex arrays
for the complex-step Jacobians) they *are* numpy's ufuncs, so that path is unchanged.

Compiled by numba (:mod:`parachute_env._kernels` registers the overloads) they become the branch-free
scalar implementations :func:`sincos_poly` and :func:`arctan_poly` below: no libm call, no branch,
so LLVM inlines them and its loop vectoriser can run the lane loops of the kernels on SIMD registers
(numba's PyPI build has no vector math library, and a libm call blocks vectorisation).

* sin / cos: Cephes' scheme. x = q pi/2 + r with q = rint(2x/pi) and r reduced by a three-part
  Cody-Waite split of pi/2 (exact products for |q| < 2^27, so accurate to ~1 ulp far beyond the
  arguments met here), the Cephes minimax polynomials for sin and cos on [-pi/4, pi/4] (cos with the
  fdlibm correction term for the 1 - z/2 rounding), and the quadrant picked by selects.
* arctan: Cephes' scheme. The argument is reduced to |x'| <= 0.66 by x' = x, (x - 1)/(x + 1) or
  -1/x (chosen by selects, one division), then the Cephes 4/5 rational minimax approximation.

Both are within ~1 ulp of the correctly rounded result (tests/test_kernels.py checks <= 2 ulp
against numpy on wide ranges). They must be compiled without 'reassoc' (the Cody-Waite reduction
and the cos correction rely on the order of the operations); ``_kernels`` compiles them with
'contract' only.
"""

from __future__ import annotations

import numpy as np

__all__ = ["sincos", "arctan", "sincos_poly", "arctan_poly"]


def sincos(x):
    """(sin x, cos x), elementwise: numpy's ufuncs (compiled: :func:`sincos_poly`)."""
    return np.sin(x), np.cos(x)


def arctan(x):
    """arctan x, elementwise: numpy's ufunc (compiled: :func:`arctan_poly`)."""
    return np.arctan(x)


# --- scalar, branch-free implementations for the numba kernels --------------------------------------

_TWO_OVER_PI = 0.63661977236758134308
# pi/2 = _PIO2_1 + _PIO2_2 + _PIO2_3 (Cephes' DP1..DP3 for pi/4, doubled): _PIO2_1 and _PIO2_2 have
# short mantissas so q * _PIO2_1 and q * _PIO2_2 are exact.
_PIO2_1 = 2.0 * 7.853981554508209228515625e-1
_PIO2_2 = 2.0 * 7.94662735614792836714e-9
_PIO2_3 = 2.0 * 3.06161699786838294307e-17

# Cephes sin.c: sin r = r + r^3 S(r^2), cos r = 1 - r^2/2 + r^4 C(r^2) on |r| <= pi/4.
_S0, _S1, _S2 = 1.58962301576546568060e-10, -2.50507477628578072866e-8, 2.75573136213857245213e-6
_S3, _S4, _S5 = -1.98412698295895385996e-4, 8.33333333332211858878e-3, -1.66666666666666307295e-1
_C0, _C1, _C2 = -1.13585365213876817300e-11, 2.08757008419747316778e-9, -2.75573141792967388112e-7
_C3, _C4, _C5 = 2.48015872888517045348e-5, -1.38888888888730564116e-3, 4.16666666666665929218e-2


def sincos_poly(x):
    """(sin x, cos x) for a float64 scalar, branch-free (numba only; see the module docstring)."""
    q = np.rint(x * _TWO_OVER_PI)
    r = ((x - q * _PIO2_1) - q * _PIO2_2) - q * _PIO2_3
    z = r * r
    s = r + r * z * (((((_S0 * z + _S1) * z + _S2) * z + _S3) * z + _S4) * z + _S5)
    hz = 0.5 * z
    w = 1.0 - hz
    c = w + (((1.0 - w) - hz) + z * z * (((((_C0 * z + _C1) * z + _C2) * z + _C3) * z + _C4) * z + _C5))
    # Quadrant q mod 4 as a float (exact for |q| < 2^52; NaN stays NaN): 0: (s, c), 1: (c, -s),
    # 2: (-s, -c), 3: (-c, s).
    m = q - 4.0 * np.floor(0.25 * q)
    odd = (m == 1.0) | (m == 3.0)
    sv = c if odd else s
    cv = s if odd else c
    sv = -sv if m >= 2.0 else sv
    cv = -cv if (m == 1.0) | (m == 2.0) else cv
    return sv, cv


_T3P8 = 2.41421356237309504880  # tan(3 pi / 8)
_MOREBITS = 6.123233995736765886130e-17  # pi/2 - fl(pi/2)
_PIO2 = 1.57079632679489661923
_PIO4 = 7.85398163397448309616e-1
# Cephes atan.c: atan x = x + x^3 P(x^2) / Q(x^2) on |x| <= 0.66.
_P0, _P1, _P2 = -8.750608600031904122785e-1, -1.615753718733365076637e1, -7.500855792314704667340e1
_P3, _P4 = -1.228866684490136173410e2, -6.485021904942025371773e1
_Q0, _Q1, _Q2 = 2.485846490142306297962e1, 1.650270098316988542046e2, 4.328810604912902668951e2
_Q3, _Q4 = 4.853903996359136964868e2, 1.945506571482613964425e2


def arctan_poly(x):
    """arctan x for a float64 scalar, branch-free (numba only; see the module docstring)."""
    a = np.abs(x)
    big = a > _T3P8
    mid = a > 0.66
    num = -1.0 if big else (a - 1.0 if mid else a)
    den = a if big else (a + 1.0 if mid else 1.0)
    base = _PIO2 if big else (_PIO4 if mid else 0.0)
    corr = _MOREBITS if big else (0.5 * _MOREBITS if mid else 0.0)
    y = num / den
    z = y * y
    p = z * ((((_P0 * z + _P1) * z + _P2) * z + _P3) * z + _P4)
    p = p / (((((z + _Q0) * z + _Q1) * z + _Q2) * z + _Q3) * z + _Q4)
    return np.copysign(base + ((y + y * p) + corr), x)
