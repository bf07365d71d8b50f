"""The checks behind every numeric argument of the packages (parachute_env, stochastic, agents,
scripts): a real, finite number, a whole number, or an array of finite real numbers, else a
ValueError naming the argument (and, for an array, the first entry at fault); :func:`generator`,
the one reading of a ``seed`` (an int, a SeedSequence or a Generator); :func:`renamed`, the
deprecated old keyword names.

>>> finite_real("dt", 0.05, positive=True)
0.05
>>> whole_number("n", 3.0)
3
>>> finite_real("dt", float("nan"))
Traceback (most recent call last):
...
ValueError: dt must be finite, got nan
>>> finite_array("CNalpha", [0.5, float("nan")])
Traceback (most recent call last):
...
ValueError: CNalpha[1] must be finite, got nan
"""

from __future__ import annotations

import functools
import math
import warnings

import numpy as np

__all__ = ["finite_real", "whole_number", "finite_array", "generator", "renamed"]


def finite_real(name: str, value, *, positive: bool = False, nonneg: bool = False) -> float:
    """``value`` as a float; ValueError naming ``name`` if it is not a finite real number (bools
    excluded), or not > 0 / >= 0 when ``positive`` / ``nonneg``."""
    if isinstance(value, bool) or not isinstance(value, (int, float, np.integer, np.floating)):
        raise ValueError(f"{name} must be a real number, got {value!r}")
    value = float(value)
    if not math.isfinite(value):
        raise ValueError(f"{name} must be finite, got {value}")
    if positive and value <= 0.0:
        raise ValueError(f"{name} must be > 0, got {value}")
    if nonneg and value < 0.0:
        raise ValueError(f"{name} must be >= 0, got {value}")
    return value


def generator(name: str, seed) -> np.random.Generator:
    """``numpy.random.default_rng(seed)`` for an integer >= 0 or a ``numpy.random.SeedSequence``;
    a ``numpy.random.Generator`` is used as it is (its stream advances). ValueError naming ``name``
    for anything else (bools, floats, negative integers).

    >>> float(generator("seed", 0).random()) == float(np.random.default_rng(0).random())
    True
    >>> generator("rng", -1)
    Traceback (most recent call last):
    ...
    ValueError: rng must be an integer >= 0, a numpy.random.SeedSequence or a numpy.random.Generator, got -1
    """
    if isinstance(seed, (np.random.SeedSequence, np.random.Generator)):
        return np.random.default_rng(seed)
    if isinstance(seed, bool) or not isinstance(seed, (int, np.integer)) or seed < 0:
        raise ValueError(f"{name} must be an integer >= 0, a numpy.random.SeedSequence or a "
                         f"numpy.random.Generator, got {seed!r}")
    return np.random.default_rng(int(seed))


def renamed(**old_to_new):
    """Decorator: each keyword ``old=...`` of the decorated function is still taken, as its new name,
    with a DeprecationWarning naming both (the old names stay for one release). TypeError if a call
    gives both names.

    >>> @renamed(n="n_samples")
    ... def draws(n_samples):
    ...     return n_samples
    >>> import warnings
    >>> with warnings.catch_warnings(record=True) as caught:
    ...     warnings.simplefilter("always")
    ...     draws(n=3), str(caught[0].message)
    (3, 'draws(n=...) is deprecated: use n_samples=...')
    """
    def decorate(func):
        @functools.wraps(func)
        def wrapper(*args, **kwargs):
            for old, new in old_to_new.items():
                if old in kwargs:
                    if new in kwargs:
                        raise TypeError(f"{func.__name__}() got both {old}= (deprecated) and {new}=; give {new}= only")
                    warnings.warn(f"{func.__name__}({old}=...) is deprecated: use {new}=...", DeprecationWarning,
                                  stacklevel=2)
                    kwargs[new] = kwargs.pop(old)
            return func(*args, **kwargs)

        wrapper.renamed_keywords = dict(old_to_new)
        return wrapper

    return decorate


def whole_number(name: str, value, minimum: int = 1) -> int:
    """``value`` as an int; ValueError naming ``name`` unless it is a whole number >= ``minimum``
    (an int, or a float without a fractional part; bools excluded)."""
    if (isinstance(value, bool) or not isinstance(value, (int, float, np.integer, np.floating))
            or not math.isfinite(value) or int(value) != value or value < minimum):
        raise ValueError(f"{name} must be an integer >= {minimum}, got {value!r}")
    return int(value)


def finite_array(name: str, values, *, positive: bool = False, nonneg: bool = False) -> np.ndarray:
    """``values`` (a real number or a 1-D array of them) as a new C-contiguous float64 array of
    shape (n,), n >= 1 (a scalar gives n = 1); ValueError naming ``name`` for another shape, a boolean,
    complex or non-numeric dtype, and naming the first culprit ``name[k]`` for an entry that is
    not finite, or not > 0 / >= 0 when ``positive`` / ``nonneg`` (the messages of
    :func:`finite_real`; a scalar is checked by it, under ``name`` alone)."""
    if np.ndim(values) == 0:
        return np.array([finite_real(name, values.item() if isinstance(values, np.ndarray) else values,
                                     positive=positive, nonneg=nonneg)])
    raw = np.asarray(values)
    if raw.dtype.kind not in "iuf":
        raise ValueError(f"{name} must be real numbers, got dtype {raw.dtype}")
    if raw.ndim != 1 or raw.size == 0:
        raise ValueError(f"{name} must be a number or a non-empty 1-D array, got shape {raw.shape}")
    a = np.array(raw, dtype=np.float64)  # a copy, never the caller's array
    for bad, what in ((~np.isfinite(a), "finite"), (a <= 0.0 if positive else None, "> 0"),
                      (a < 0.0 if nonneg else None, ">= 0")):
        if bad is not None and bad.any():
            k = int(np.argmax(bad))
            raise ValueError(f"{name}[{k}] must be {what}, got {a[k]}")
    return a
