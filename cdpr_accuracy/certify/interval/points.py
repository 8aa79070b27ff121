"""Exact enclosures of point operands (docs/method.md §11).

Python and numpy numbers and arrays used as operands are the exact real numbers
they represent: float64 (and smaller) floats and integers up to 2^53 are returned
as they are (both bounds the same array), integers beyond 2^53 and long doubles get
a one-ulp enclosure, and infinite values are rejected (``ValueError``) unless they
are interval bounds. The bounds are float64 arrays of the operand's shape.
"""

from __future__ import annotations

import math
from typing import Any

import numpy as np

from .rounding import MAX_FLOAT

__all__ = ["point_bounds"]

_INF = math.inf


def _check_no_inf(a: np.ndarray) -> None:
    if np.isinf(a).any():
        raise ValueError("infinite point values are not real numbers; "
                         "use IntervalArray(lo, hi) with infinite bounds instead")


def point_bounds(x: Any, allow_inf: bool = False) -> tuple[np.ndarray, np.ndarray]:
    """Enclosure (lo, hi) of the real value(s) ``x`` (not an interval array); ``lo is hi``
    if exact.

    Python/numpy floats (<= 64 bit) are exact; integers beyond 2^53 and long
    doubles get a one-ulp enclosure.  Infinite values raise ``ValueError``
    unless ``allow_inf`` (used for interval *bounds*).
    """
    if isinstance(x, float):  # includes np.float64
        if math.isinf(x) and not allow_inf:
            _check_no_inf(np.asarray(x))
        a = np.asarray(x, dtype=np.float64)
        return a, a
    if isinstance(x, (int, np.integer)) and not isinstance(x, (bool, np.bool_)):
        xi = int(x)
        try:
            f = float(xi)
        except OverflowError:
            lo, hi = (MAX_FLOAT, _INF) if xi > 0 else (-_INF, -MAX_FLOAT)
            return np.asarray(lo), np.asarray(hi)
        if int(f) == xi:
            a = np.asarray(f)
            return a, a
        return (np.asarray(math.nextafter(f, -_INF)),
                np.asarray(math.nextafter(f, _INF)))
    arr = np.asarray(x)
    kind = arr.dtype.kind
    if kind == "f":
        a = arr.astype(np.float64, copy=False)
        if not allow_inf:
            _check_no_inf(a)
        if arr.dtype.itemsize <= 8:
            return a, a
        # long double: one-ulp enclosure where the conversion is inexact
        inexact = a.astype(arr.dtype) != arr
        if not inexact.any():
            return a, a
        lo = np.where(inexact, np.nextafter(a, -_INF), a)
        hi = np.where(inexact, np.nextafter(a, _INF), a)
        return lo, hi
    if kind in "iub":
        a = arr.astype(np.float64)
        inexact = np.abs(a) > 2.0**53
        if not inexact.any():
            return a, a
        return (np.where(inexact, np.nextafter(a, -_INF), a),
                np.where(inexact, np.nextafter(a, _INF), a))
    raise TypeError(f"cannot use {type(x).__name__} (dtype {arr.dtype}) "
                    "as exact real values")
