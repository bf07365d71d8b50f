"""The paper's beta law for a random initial value on an interval (Sec. IV).

P0 = (a+b+1)! / (a! b!) s^a (1 - s)^b on s in [0, 1] is the Beta(a + 1, b + 1) law; the random
value is x = lo + (hi - lo) s. The OCR copy drops the factorial; a = b = 2 is the paper's symmetric
case, a = 1, b = 3 its skewed one. Any a, b > -1 is a law (a = b = 0: uniform).
"""

from __future__ import annotations

import dataclasses
import math

import numpy as np
from scipy import special, stats

from parachute_env.validate import finite_real, generator, renamed, whole_number

__all__ = ["BetaLaw", "check_exponent"]


def check_exponent(name: str, value) -> float:
    """An exponent of P0 ~ s^a (1 - s)^b as a float; ValueError naming ``name`` unless it is a finite
    real number > -1 (the law must be integrable).

    >>> check_exponent("a", 2)
    2.0
    >>> check_exponent("b", -1)
    Traceback (most recent call last):
    ...
    ValueError: b must be > -1 (P0 ~ s^a (1 - s)^b must be integrable), got -1.0
    """
    value = finite_real(name, value)
    if value <= -1.0:
        raise ValueError(f"{name} must be > -1 (P0 ~ s^a (1 - s)^b must be integrable), got {value}")
    return value


@dataclasses.dataclass(frozen=True)
class BetaLaw:
    """x = lo + (hi - lo) s with s ~ Beta(a + 1, b + 1): the paper's P0 on [lo, hi].

    >>> law = BetaLaw(2, 2, 0.0, 1.0)
    >>> float(law.pdf(0.5))
    1.875
    >>> round(float(law.mean), 12), round(float(law.std ** 2), 12)
    (0.5, 0.035714285714)
    """

    a: float
    b: float
    lo: float
    hi: float

    def __post_init__(self) -> None:
        for name in ("a", "b", "lo", "hi"):
            object.__setattr__(self, name, finite_real(name, getattr(self, name)))
        for name in ("a", "b"):
            check_exponent(name, getattr(self, name))
        if not self.lo < self.hi:
            raise ValueError(f"the interval must have lo < hi, got ({self.lo}, {self.hi})")

    @property
    def width(self) -> float:
        return self.hi - self.lo

    @property
    def dist(self):
        """The frozen scipy distribution of x."""
        return stats.beta(self.a + 1.0, self.b + 1.0, loc=self.lo, scale=self.width)

    @property
    def mean(self) -> float:
        return self.lo + self.width * (self.a + 1.0) / (self.a + self.b + 2.0)

    @property
    def std(self) -> float:
        p, q = self.a + 1.0, self.b + 1.0
        return self.width * math.sqrt(p * q / ((p + q) ** 2 * (p + q + 1.0)))

    def pdf(self, x) -> np.ndarray:
        """Density of x (zero outside [lo, hi])."""
        return self.dist.pdf(x)

    def cdf(self, x) -> np.ndarray:
        return self.dist.cdf(x)

    @renamed(n="n_samples", rng="seed")
    def sample(self, n_samples: int, seed) -> np.ndarray:
        """``n_samples`` draws from ``seed`` (an int, a SeedSequence or a Generator)."""
        rng = generator("seed", seed)
        n_samples = whole_number("n_samples", n_samples, 1)
        return self.lo + self.width * rng.beta(self.a + 1.0, self.b + 1.0, n_samples)

    def gauss_jacobi(self, n: int) -> tuple[np.ndarray, np.ndarray]:
        """Nodes x_k and weights w_k (summing to 1) with sum w_k f(x_k) = E f(x), exact for
        polynomials of degree < 2n.

        Beta(a+1, b+1) on [0, 1] has weight s^a (1-s)^b; with s = (1 + u)/2 this is the Jacobi
        weight (1 - u)^b (1 + u)^a on [-1, 1], i.e. scipy's roots_jacobi(n, alpha=b, beta=a).
        """
        whole_number("n", n, 1)
        u, w = special.roots_jacobi(int(n), self.b, self.a)
        return self.lo + self.width * 0.5 * (1.0 + u), w / w.sum()
