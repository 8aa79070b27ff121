"""Elementary functions of intervals (docs/method.md §11).

Ranges of ``exp``, ``expm1``, ``asinh``, ``atan``, ``log``, ``log1p``, ``sqrt``,
``log1p(x)/x`` and ``sqrt(1 + x^2)`` over :class:`~.array.IntervalArray` operands
(or points), and :func:`monotone` for any function monotone on each interval.
``sqrt`` and ``sqrt(1 + x^2)`` rest on the correctly rounded IEEE square root; the
transcendental functions on the ulp budget ``TRANSCENDENTAL_ULPS`` of numpy's
kernels, then are clipped to their known ranges; ``log1p(x)/x`` on that budget away
from 0 and on a proven series near 0. Inputs and results are dimensionless,
elementwise, any shape.
"""

from __future__ import annotations

import math
from collections.abc import Callable

import numpy as np

from .array import IntervalArray, Operand, as_interval, sync_nan
from .rounding import TRANSCENDENTAL_ULPS, quiet, rd, ru, widen_down, widen_up

__all__ = ["asinh", "atan", "exp", "expm1", "log", "log1p", "log1p_over_x", "monotone",
           "sqrt", "sqrt1p_sq"]

_INF = math.inf


@quiet
def monotone(f: Callable[[np.ndarray], np.ndarray], x: Operand,
             increasing: bool, ulps: float = TRANSCENDENTAL_ULPS) -> IntervalArray:
    """Range of an elementwise function monotone on every interval of ``x``.

    ``f`` is evaluated at the endpoints and widened outward by ``ulps`` ulps
    of the computed value (model ``|f - c| <= ulps*(2^-52|c| + 2^-1074)``);
    the caller is responsible for that accuracy model and for monotonicity.
    A NaN at either endpoint gives a NaN interval.
    """
    x = as_interval(x)
    with np.errstate(all="ignore"):
        fl = f(x.lo)
        fh = fl if x.lo is x.hi else f(x.hi)
        if increasing:
            lo, hi = widen_down(fl, ulps), widen_up(fh, ulps)
        else:
            lo, hi = widen_down(fh, ulps), widen_up(fl, ulps)
    lo, hi = sync_nan(lo, hi)
    return IntervalArray.from_bounds(lo, hi)


def _clip(r: IntervalArray, lo: float = -_INF, hi: float = _INF) -> IntervalArray:
    """Intersect with a known rigorous range [lo, hi] of the function."""
    return IntervalArray.from_bounds(np.clip(r.lo, lo, hi), np.clip(r.hi, lo, hi))


def exp(x: Operand) -> IntervalArray:
    """exp, widened by TRANSCENDENTAL_ULPS ulps; result >= 0."""
    return _clip(monotone(np.exp, x, True), 0.0)


def expm1(x: Operand) -> IntervalArray:
    """exp(x) - 1, widened by TRANSCENDENTAL_ULPS ulps; result >= -1."""
    return _clip(monotone(np.expm1, x, True), -1.0)


def asinh(x: Operand) -> IntervalArray:
    """asinh, widened by TRANSCENDENTAL_ULPS ulps."""
    return monotone(np.arcsinh, x, True)


# float(pi/2) < pi/2 < _HALF_PI_UP
_HALF_PI_UP = math.nextafter(math.pi / 2, _INF)


def atan(x: Operand) -> IntervalArray:
    """atan, widened by TRANSCENDENTAL_ULPS ulps; clipped to +-pi/2 (rounded up)."""
    return _clip(monotone(np.arctan, x, True), -_HALF_PI_UP, _HALF_PI_UP)


def _domain_restrict(x: IntervalArray, a: float) -> IntervalArray:
    """The part of x in (a, inf), for functions with limit -inf at a.

    Lower bounds below ``a`` are raised to ``a`` (f(a) = -inf); intervals with
    ``hi <= a`` have no point in the domain and become NaN.
    """
    lo = np.maximum(x.lo, a)
    hi = x.hi
    bad = hi <= a
    if bad.any():
        lo = np.where(bad, np.nan, lo)
        hi = np.where(bad, np.nan, hi)
    return IntervalArray.from_bounds(lo, hi)


def log(x: Operand) -> IntervalArray:
    """Natural log on the part of x in (0, inf); lo <= 0 gives -inf."""
    return monotone(np.log, _domain_restrict(as_interval(x), 0.0), True)


def log1p(x: Operand) -> IntervalArray:
    """log(1 + x) on the part of x in (-1, inf); lo <= -1 gives -inf."""
    return monotone(np.log1p, _domain_restrict(as_interval(x), -1.0), True)


def sqrt(x: Operand) -> IntervalArray:
    """Square root of the nonnegative part of x; NaN if x is entirely negative
    (:meth:`~.array.IntervalArray.sqrt`).
    """
    return as_interval(x).sqrt()


_PSI_SMALL = 1e-8
_PSI_SERIES_ERR = 2.0**-50


def _psi_bound(x: np.ndarray, upper: bool) -> np.ndarray:
    """Lower/upper bound of psi(t) = log1p(t)/t at float points t > -1.

    |t| < 1e-8: psi = 1 - t/2 + t^2/3 + R, |R| <= |t|^3/(4(1-|t|)) < 2^-79;
    the float evaluation of 1 - t/2 + t^2/3 has error < 2^-50.9 in any
    rounding mode (two roundings of a value ~1, each < 2^-52(1 + 1e-8), plus
    terms < 1e-31), so +-2^-50 is a rigorous bound.
    Otherwise log1p(t) is enclosed with the transcendental ulp budget and the
    division is rounded outward (t < 0 flips the bounds).
    """
    small = np.abs(x) < _PSI_SMALL
    v = 1.0 - x * 0.5 + (x * x) / 3.0
    if upper:
        ser = ru(v + _PSI_SERIES_ERR)
    else:
        ser = rd(v - _PSI_SERIES_ERR)
    c = np.log1p(x)
    pos = x > 0
    # upper: numerator up if t > 0, down if t < 0; lower: the reverse
    num = np.where(pos == upper, widen_up(c), widen_down(c))
    q = num / x
    direct = ru(q) if upper else rd(q)
    return np.where(small, ser, direct)


@quiet
def log1p_over_x(x: Operand) -> IntervalArray:
    """Range of psi(x) = log1p(x)/x, psi(0) = 1, on the part of x in (-1, inf).

    psi is strictly decreasing on (-1, inf): result ``[psi(hi), psi(lo)]``
    rounded outward; lo <= -1 gives +inf; hi = +inf gives 0.
    """
    x = _domain_restrict(as_interval(x), -1.0)
    with np.errstate(all="ignore"):
        up = _psi_bound(x.lo, True)  # psi(-1) limit: log1p(-1) = -inf -> +inf
        up = np.where(x.lo <= -1.0, _INF, up)
        low = _psi_bound(x.hi, False)
        low = np.where(x.hi == _INF, 0.0, low)
        low = np.maximum(low, 0.0)
    lo, hi = sync_nan(low, up)
    return IntervalArray.from_bounds(lo, hi)


_BIG_T = 2.0**27


@quiet
def sqrt1p_sq(t: Operand) -> IntervalArray:
    """Exact range of sqrt(1 + t^2), rounded outward (even, increasing in |t|).

    For |t| >= 2^27, |t| < sqrt(1+t^2) < |t| + 1/(2|t|) < succ(|t|), which
    avoids overflow of t^2 for huge t.
    """
    t = as_interval(t)
    m = t.mig()
    M = t.mag()
    with np.errstate(over="ignore", invalid="ignore"):
        lo = rd(np.sqrt(rd(1.0 + rd(m * m))))
        lo = np.where(m >= _BIG_T, m, lo)
        lo = np.maximum(lo, 1.0)
        hi = ru(np.sqrt(ru(1.0 + ru(M * M))))
        hi = np.where(M >= _BIG_T, ru(M), hi)
    return IntervalArray.from_bounds(lo, hi)
