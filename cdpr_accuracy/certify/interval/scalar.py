"""Compiled scalar interval arithmetic (numba): the operations of
:class:`~.array.IntervalArray` on one interval ``(lo, hi)`` at a time (docs/method.md §11).

Each function takes and returns bounds as floats; a NaN interval is ``(nan, nan)``.
The rounding model is that of the array core's small-array path, so the results are
bit-identical to it: IEEE basic operations and the correctly rounded square root, each
bound stepped one ulp outward (``nextafter``, by integer steps of the bit pattern; valid
in every rounding mode); the transcendental functions widened by ``TRANSCENDENTAL_ULPS``
ulps with the overflow clamps of :func:`~.rounding.widen_down`. Dimensionless. The
kernels run with ``error_model="numpy"`` (IEEE results of a division by zero).
"""

from __future__ import annotations

import math

from llvmlite import ir
from numba import njit, types
from numba.extending import intrinsic

from ...model import kernel_cache
from .rounding import ETA, MAX_FLOAT, PHI, TRANSCENDENTAL_ULPS

kernel_cache.refresh()   # before any kernel is loaded (stale callee caches)

__all__ = ["iadd", "iasinh", "idiv", "ihull", "iintersect", "ilog1p_over_x", "imid",
           "imul", "ineg", "isqr", "isqrt", "isub", "rd", "ru"]

_INF = math.inf
_K_WIDEN = (TRANSCENDENTAL_ULPS + 1.0) * PHI
_B_WIDEN = (TRANSCENDENTAL_ULPS + 2.0) * ETA
_PSI_SMALL = 1e-8
_PSI_SERIES_ERR = 2.0**-50


@intrinsic
def _bits(typingctx, x):
    """The IEEE bit pattern of a float64 as an int64 (an exact reinterpretation)."""
    def codegen(context, builder, signature, args):
        return builder.bitcast(args[0], ir.IntType(64))
    return types.int64(types.float64), codegen


@intrinsic
def _float(typingctx, i):
    def codegen(context, builder, signature, args):
        return builder.bitcast(args[0], ir.DoubleType())
    return types.float64(types.int64), codegen


@njit(cache=True, error_model="numpy")
def _next_up(x):
    """``nextafter(x, +inf)`` by integer steps of the bit pattern (no floating-point
    operation, so no rounding mode applies; 2 ns against 15 ns for the libm call).
    """
    if x != x or x == _INF:
        return x
    if x == 0.0:
        return ETA
    i = _bits(x)
    return _float(i + 1 if x > 0.0 else i - 1)


@njit(cache=True, error_model="numpy")
def rd(x):
    """Next float below x (NaN stays NaN, -inf stays -inf, +inf becomes MAX)."""
    return -_next_up(-x)


@njit(cache=True, error_model="numpy")
def ru(x):
    """Next float above x."""
    return _next_up(x)


@njit(cache=True, error_model="numpy")
def nmin(x, y):
    """``np.minimum``: NaN if either is NaN."""
    if x != x or y != y:
        return math.nan
    return x if x <= y else y


@njit(cache=True, error_model="numpy")
def nmax(x, y):
    """``np.maximum``: NaN if either is NaN."""
    if x != x or y != y:
        return math.nan
    return x if x >= y else y


@njit(cache=True, error_model="numpy")
def fmin(x, y):
    """``np.fmin``: the other one when one is NaN."""
    if x != x:
        return y
    if y != y:
        return x
    return x if x <= y else y


@njit(cache=True, error_model="numpy")
def fmax(x, y):
    """``np.fmax``."""
    if x != x:
        return y
    if y != y:
        return x
    return x if x >= y else y


@njit(cache=True, error_model="numpy")
def sync(lo, hi):
    if lo != lo or hi != hi:
        return math.nan, math.nan
    return lo, hi


@njit(cache=True, error_model="numpy")
def ineg(al, ah):
    """-[al, ah] (exact)."""
    return -ah, -al


@njit(cache=True, error_model="numpy")
def iadd(al, ah, bl, bh):
    """[al, ah] + [bl, bh]."""
    return rd(al + bl), ru(ah + bh)


@njit(cache=True, error_model="numpy")
def isub(al, ah, bl, bh):
    """[al, ah] - [bl, bh]."""
    return rd(al - bh), ru(ah - bl)


@njit(cache=True, error_model="numpy")
def imul(al, ah, bl, bh):
    """Product (IEEE 1788: 0 * inf contributes 0)."""
    p1 = al * bl
    p2 = al * bh
    p3 = ah * bl
    p4 = ah * bh
    lo = fmin(fmin(p1, p2), fmin(p3, p4))
    hi = fmax(fmax(p1, p2), fmax(p3, p4))
    if lo != lo and not (al != al or bl != bl):
        lo = 0.0
        hi = 0.0
    return rd(lo), ru(hi)


@njit(cache=True, error_model="numpy")
def idiv(al, ah, bl, bh):
    """Quotient; the whole line when 0 is in [bl, bh]."""
    q1 = al / bl
    q2 = al / bh
    q3 = ah / bl
    q4 = ah / bh
    lo = rd(fmin(fmin(q1, q2), fmin(q3, q4)))
    hi = ru(fmax(fmax(q1, q2), fmax(q3, q4)))
    if bl <= 0.0 and bh >= 0.0 and al == al:
        return -_INF, _INF
    return lo, hi


@njit(cache=True, error_model="numpy")
def imig(al, ah):
    return max(al, 0.0) - min(ah, 0.0) if (al == al and ah == ah) else math.nan


@njit(cache=True, error_model="numpy")
def imag(al, ah):
    return nmax(-al, ah)


@njit(cache=True, error_model="numpy")
def isqr(al, ah):
    """Square (>= 0; the whole range of x^2 over the interval)."""
    mg = imig(al, ah)
    mx = imag(al, ah)
    return nmax(rd(mg * mg), 0.0), ru(mx * mx)


@njit(cache=True, error_model="numpy")
def isqrt(al, ah):
    """Square root of the non-negative part; NaN when the interval is negative."""
    lo = nmax(al, 0.0)
    hi = ah
    if hi < 0.0:
        return math.nan, math.nan
    return nmax(rd(math.sqrt(lo)), 0.0), ru(math.sqrt(hi))


@njit(cache=True, error_model="numpy")
def ihull(al, ah, bl, bh):
    """Interval hull (exact)."""
    return nmin(al, bl), nmax(ah, bh)


@njit(cache=True, error_model="numpy")
def iintersect(al, ah, bl, bh):
    """Intersection (exact); NaN when empty."""
    lo = nmax(al, bl)
    hi = nmin(ah, bh)
    if lo > hi:
        return math.nan, math.nan
    return lo, hi


@njit(cache=True, error_model="numpy")
def imid(al, ah):
    """:meth:`~.array.IntervalArray.mid`."""
    if al == -_INF and ah == _INF:
        m = 0.0
    else:
        m = 0.5 * al + 0.5 * ah
    m = nmin(nmax(m, al), ah)
    return nmin(nmax(m, -MAX_FLOAT), MAX_FLOAT)


@njit(cache=True, error_model="numpy")
def widen_down(c):
    """:func:`~.rounding.widen_down` with the transcendental ulp budget."""
    m = nmin(c, MAX_FLOAT)
    if m == -MAX_FLOAT:
        m = -_INF
    return m - (abs(m) * _K_WIDEN + _B_WIDEN)


@njit(cache=True, error_model="numpy")
def widen_up(c):
    m = nmax(c, -MAX_FLOAT)
    if m == MAX_FLOAT:
        m = _INF
    return m + (abs(m) * _K_WIDEN + _B_WIDEN)


@njit(cache=True, error_model="numpy")
def iasinh(al, ah):
    """Asinh (increasing), widened by the transcendental ulp budget."""
    return sync(widen_down(math.asinh(al)), widen_up(math.asinh(ah)))


@njit(cache=True, error_model="numpy")
def _psi_bound(x, upper):
    """Bound of log1p(t)/t at a float t > -1 (:func:`~.functions.log1p_over_x`)."""
    if abs(x) < _PSI_SMALL:
        v = 1.0 - x * 0.5 + (x * x) / 3.0
        return ru(v + _PSI_SERIES_ERR) if upper else rd(v - _PSI_SERIES_ERR)
    c = math.log1p(x) if x > -1.0 else (-_INF if x == -1.0 else math.nan)
    num = widen_up(c) if (x > 0) == upper else widen_down(c)
    q = num / x
    return ru(q) if upper else rd(q)


@njit(cache=True, error_model="numpy")
def ilog1p_over_x(al, ah):
    """Range of log1p(x)/x (psi(0) = 1) on the part of [al, ah] in (-1, inf)."""
    lo = nmax(al, -1.0)
    hi = ah
    if hi <= -1.0:
        return math.nan, math.nan
    up = _INF if lo <= -1.0 else _psi_bound(lo, True)
    low = 0.0 if hi == _INF else _psi_bound(hi, False)
    low = nmax(low, 0.0)
    return sync(low, up)
