"""The value checks of every configuration dataclass and command line (one module).

Each check raises ``ValueError`` with one line naming the field, the bad value and what
is allowed (``"bc.lr=0 is invalid: it must be a finite number > 0"``) and returns the
value when it passes. Booleans are never numbers here (``True`` is not ``1``).
"""

from __future__ import annotations

import math
import numbers
from collections.abc import Iterable
from typing import Any, NoReturn

import numpy as np

__all__ = [
    "distinct_subset",
    "fail",
    "finite",
    "int_min",
    "interval",
    "is_finite",
    "is_real",
    "nonneg",
    "one_of",
    "pair",
    "positive",
]


def is_real(value: Any) -> bool:
    """``value`` is a real number (Python or NumPy), not a boolean."""
    return isinstance(value, numbers.Real) and not isinstance(value, bool | np.bool_)


def is_finite(value: Any) -> bool:
    """``value`` is a finite real number, not a boolean."""
    return is_real(value) and math.isfinite(float(value))


def fail(name: str, value: Any, allowed: str) -> NoReturn:
    """Raise the one-line error: ``{name}={value!r} is invalid: it must be {allowed}``."""
    raise ValueError(f"{name}={value!r} is invalid: it must be {allowed}")


def finite(name: str, value: Any, allowed: str = "a finite number") -> float:
    """A finite real number."""
    if not is_finite(value):
        fail(name, value, allowed)
    return float(value)


def positive(name: str, value: Any, allowed: str = "a finite number > 0") -> float:
    """A finite real number ``> 0``."""
    if not (is_finite(value) and value > 0):
        fail(name, value, allowed)
    return float(value)


def nonneg(name: str, value: Any, allowed: str = "a finite number >= 0") -> float:
    """A finite real number ``>= 0``."""
    if not (is_finite(value) and value >= 0):
        fail(name, value, allowed)
    return float(value)


def int_min(name: str, value: Any, lo: int, allowed: str | None = None) -> int:
    """A Python integer (not a boolean) ``>= lo``."""
    if isinstance(value, bool) or not isinstance(value, int) or value < lo:
        fail(name, value, allowed or f"an integer >= {lo}")
    return value


def interval(name: str, value: Any, lo: float, hi: float, *, lo_open: bool = False,
             hi_open: bool = False, allowed: str | None = None) -> float:
    """A finite real number in the interval from ``lo`` to ``hi`` (each end closed unless
    ``lo_open``/``hi_open``); ``allowed`` overrides the interval's text in the error."""
    ok = is_finite(value) and (lo < value if lo_open else lo <= value) and (
        value < hi if hi_open else value <= hi)
    if not ok:
        fail(name, value, allowed or f"in {'(' if lo_open else '['}{lo:g}, {hi:g}"
                                     f"{')' if hi_open else ']'}")
    return float(value)


def pair(name: str, value: Any, lo: float = -math.inf,
         hi: float = math.inf) -> tuple[float, float]:
    """A pair ``(a, b)`` of finite numbers with ``lo <= a <= b <= hi``."""
    ok = (isinstance(value, tuple | list) and len(value) == 2
          and all(is_finite(v) for v in value) and lo <= value[0] <= value[1] <= hi)
    if not ok:
        bounds = "a <= b" if math.isinf(lo) and math.isinf(hi) else f"{lo:g} <= a <= b <= {hi:g}"
        fail(name, value, f"a pair (a, b) of finite numbers with {bounds}")
    return float(value[0]), float(value[1])


def one_of(name: str, value: Any, allowed: Iterable[Any]) -> Any:
    """One of ``allowed``: ``{name}={value!r} is invalid; allowed: a, b``."""
    allowed = tuple(allowed)
    if not any(value == a and type(value) is type(a) for a in allowed):
        raise ValueError(f"{name}={value!r} is invalid; allowed: {', '.join(map(str, allowed))}")
    return value


def distinct_subset(name: str, values: Any, allowed: Iterable[Any]) -> tuple:
    """A non-empty list (or tuple) of distinct members of ``allowed``."""
    allowed = tuple(allowed)
    ok = (isinstance(values, tuple | list) and len(values) > 0
          and all(isinstance(v, str | int) and v in allowed for v in values)
          and len(set(values)) == len(values))
    if not ok:
        fail(name, values, f"a non-empty list of distinct values from {', '.join(map(str, allowed))}")
    return tuple(values)
