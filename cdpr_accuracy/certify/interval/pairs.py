"""Compiled interval operations on pairs ``(lo, hi)`` (numba), over the scalar
functions of :mod:`~.scalar` (docs/method.md §11, §12).

``add``, ``sub``, ``mul``, ``div``, ``sqr``, ``sqrt`` are those functions on pairs: the
results of the array core, bit for bit. The ``z`` variants are exact where an operand
is the exact zero ``(0, 0)``: a product with it is zero, adding it returns the other
operand, zero over a box without zero is zero (the exact results; the plain operations
step such results one ulp outward). They keep the structural zeros of a planar robot
exact and are never wider. A NaN operand gives NaN in both. ``pmul`` is ``zmul`` with a
float first operand, bit for bit, in two products instead of four. Dimensionless.
"""

from __future__ import annotations

import math

from numba import njit

from ...model import kernel_cache
from . import scalar as s

kernel_cache.refresh()   # before any kernel is loaded (stale callee caches)

__all__ = ["add", "div", "hull", "is_nan", "is_zero", "meet", "mul", "neg", "pmul", "point",
           "sqr", "sqrt", "sub", "zadd", "zdiv", "zmul", "zsqr", "zsqrt", "zsub"]

_J = {"cache": True, "error_model": "numpy"}
_INF = math.inf


@njit(**_J)
def point(x):
    """The point interval ``(x, x)``."""
    return x, x


@njit(**_J)
def add(a, b):
    """The interval a + b."""
    return s.iadd(a[0], a[1], b[0], b[1])


@njit(**_J)
def sub(a, b):
    """The interval a - b."""
    return s.isub(a[0], a[1], b[0], b[1])


@njit(**_J)
def mul(a, b):
    """The interval a * b."""
    return s.imul(a[0], a[1], b[0], b[1])


@njit(**_J)
def div(a, b):
    """The interval a / b (the whole line when 0 is in b)."""
    return s.idiv(a[0], a[1], b[0], b[1])


@njit(**_J)
def neg(a):
    """-a (exact)."""
    return -a[1], -a[0]


@njit(**_J)
def sqr(a):
    """a^2."""
    return s.isqr(a[0], a[1])


@njit(**_J)
def sqrt(a):
    """Square root of the non-negative part of a."""
    return s.isqrt(a[0], a[1])


@njit(**_J)
def hull(a, b):
    """Interval hull (exact)."""
    return s.ihull(a[0], a[1], b[0], b[1])


@njit(**_J)
def meet(a, b):
    """Intersection; ``(nan, nan)`` when empty."""
    return s.iintersect(a[0], a[1], b[0], b[1])


@njit(**_J)
def is_zero(a):
    """True when a is the exact zero (0, 0)."""
    return a[0] == 0.0 and a[1] == 0.0


@njit(**_J)
def is_nan(a):
    """True when a is the NaN interval."""
    return a[0] != a[0] or a[1] != a[1]


@njit(**_J)
def zmul(a, b):
    """The interval a * b, exactly zero when one operand is the exact zero."""
    if (is_zero(a) and not is_nan(b)) or (is_zero(b) and not is_nan(a)):
        return 0.0, 0.0
    return s.imul(a[0], a[1], b[0], b[1])


@njit(**_J)
def pmul(c, b):
    """``zmul(point(c), b)`` for a float ``c``, bit for bit: for a finite nonzero c the
    two products of the bounds, the order given by the sign of c (rounding is monotone,
    so they are the minimum and the maximum of imul's four); otherwise imul itself.
    """
    if c == 0.0 and not is_nan(b):
        return 0.0, 0.0
    if is_zero(b) and c == c:
        return 0.0, 0.0
    if 0.0 < c < _INF:
        return s.rd(c * b[0]), s.ru(c * b[1])
    if -_INF < c < 0.0:
        return s.rd(c * b[1]), s.ru(c * b[0])
    return s.imul(c, c, b[0], b[1])


@njit(**_J)
def zadd(a, b):
    """The interval a + b, the other operand when one is the exact zero."""
    if is_zero(b):
        return a
    if is_zero(a):
        return b
    return s.iadd(a[0], a[1], b[0], b[1])


@njit(**_J)
def zsub(a, b):
    """The interval a - b, exact when one operand is the exact zero."""
    if is_zero(b):
        return a
    if is_zero(a):
        return -b[1], -b[0]
    return s.isub(a[0], a[1], b[0], b[1])


@njit(**_J)
def zdiv(a, b):
    """The interval a / b, exactly zero for the exact zero over a box without zero."""
    if is_zero(a) and not is_nan(b) and (b[0] > 0.0 or b[1] < 0.0):
        return 0.0, 0.0
    return s.idiv(a[0], a[1], b[0], b[1])


@njit(**_J)
def zsqr(a):
    """a^2, exact for the exact zero."""
    if is_zero(a):
        return 0.0, 0.0
    return s.isqr(a[0], a[1])


@njit(**_J)
def zsqrt(a):
    """Square root, exact for the exact zero."""
    if is_zero(a):
        return 0.0, 0.0
    return s.isqrt(a[0], a[1])
