"""The one convention for result objects of the packages (parachute_env, stochastic, agents): a
frozen dataclass with a :meth:`Result.to_dict` that gives its numbers JSON-ready.

``to_dict()`` maps each field name to :func:`jsonable` of its value: numpy arrays become (nested)
lists, numpy scalars Python numbers, tuples lists, nested results their own ``to_dict()``, enums
their name; NaN and infinities stay floats (``json.dumps`` writes them as ``NaN`` / ``Infinity``,
as Python's ``json.loads`` reads them back). Objects that are not data (a wind callable, a
controller) become their ``repr``. A result may override ``to_dict`` to add derived numbers or to
flatten itself into one table row, as the ones the scripts write do.

>>> import dataclasses, json
>>> @dataclasses.dataclass(frozen=True)
... class Demo(Result):
...     x: np.ndarray
...     n: int
>>> json.dumps(Demo(np.array([1.0, 2.5]), np.int64(3)).to_dict())
'{"x": [1.0, 2.5], "n": 3}'
"""

from __future__ import annotations

import dataclasses
import enum

import numpy as np

__all__ = ["Result", "jsonable"]


def jsonable(value):
    """``value`` as plain Python data that ``json.dumps`` accepts (see the module)."""
    if value is None or isinstance(value, (bool, int, float, str)):
        return value
    if isinstance(value, enum.Enum):
        return value.name
    if isinstance(value, np.ndarray):
        return value.tolist()
    if isinstance(value, np.generic):
        return value.item()
    if hasattr(value, "to_dict") and callable(value.to_dict):
        return value.to_dict()
    if dataclasses.is_dataclass(value) and not isinstance(value, type):
        return {f.name: jsonable(getattr(value, f.name)) for f in dataclasses.fields(value)}
    if isinstance(value, (list, tuple)):
        return [jsonable(v) for v in value]
    if isinstance(value, dict):
        return {str(k): jsonable(v) for k, v in value.items()}
    return repr(value)


class Result:
    """Mixin of the frozen result dataclasses: :meth:`to_dict`."""

    __slots__ = ()

    def to_dict(self) -> dict:
        """Every field, JSON-ready (:func:`jsonable`)."""
        return {f.name: jsonable(getattr(self, f.name)) for f in dataclasses.fields(self)}
