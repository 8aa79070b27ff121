"""Endpoint formulas of the interval product and quotient (docs/method.md §11).

:func:`add_bounds`, :func:`sub_bounds`, :func:`mul_bounds` and :func:`div_bounds` take
the bounds ``(lo, hi)`` of two interval operands as float64 arrays (broadcasting; a
point operand passes the same array as both bounds) and return the outward-rounded
bounds of the sum, difference, product or quotient, dimensionless, valid in every IEEE
rounding mode. Beyond ``NEXTAFTER_MAX_SIZE`` elements the first three run as compiled
elementwise kernels (the scalar operations of :mod:`~.scalar`: one pass and a one-ulp
step, where numpy's branch-free rounding of large arrays steps wider).
"""

from __future__ import annotations

import math
import os

import numpy as np
from numba import guvectorize

from ...model import kernel_cache
from . import scalar
from .rounding import NEXTAFTER_MAX_SIZE, rd, ru

kernel_cache.refresh()   # before any kernel is loaded (stale callee caches)

__all__ = ["COMPILED", "add_bounds", "div_bounds", "mid_rad_bounds", "mul_bounds",
           "sub_bounds"]

#: large operands (beyond ``NEXTAFTER_MAX_SIZE`` elements) go through compiled
#: elementwise kernels (one pass, one-ulp steps) unless ``CDPR_ACCURACY_KERNELS=numpy``
COMPILED = os.environ.get("CDPR_ACCURACY_KERNELS", "compiled").strip().lower() != "numpy"

_SIG = ["void(f8, f8, f8, f8, f8[:], f8[:])"]
_LAYOUT = "(),(),(),()->(),()"


@guvectorize(_SIG, _LAYOUT, nopython=True, cache=True)
def _add_kernel(al, ah, bl, bh, lo, hi):
    lo[0], hi[0] = scalar.iadd(al, ah, bl, bh)


@guvectorize(_SIG, _LAYOUT, nopython=True, cache=True)
def _sub_kernel(al, ah, bl, bh, lo, hi):
    lo[0], hi[0] = scalar.isub(al, ah, bl, bh)


@guvectorize(_SIG, _LAYOUT, nopython=True, cache=True)
def _mul_kernel(al, ah, bl, bh, lo, hi):
    lo[0], hi[0] = scalar.imul(al, ah, bl, bh)


@guvectorize(["void(f8, f8, f8[:], f8[:])"], "(),()->(),()", nopython=True, cache=True)
def _mid_rad_kernel(lo, hi, m, r):
    c = scalar.imid(lo, hi)
    m[0] = c
    r[0] = 0.0 if lo == hi else scalar.nmax(scalar.ru(c - lo), scalar.ru(hi - c))


def mid_rad_bounds(lo: np.ndarray, hi: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Midpoints and radii of :meth:`~.array.IntervalArray.mid_rad` in one compiled
    pass.
    """
    return _mid_rad_kernel(lo, hi)


def _large(al: np.ndarray, bl: np.ndarray) -> bool:
    return COMPILED and (np.size(al) > NEXTAFTER_MAX_SIZE or np.size(bl) > NEXTAFTER_MAX_SIZE)


def add_bounds(al: np.ndarray, ah: np.ndarray, bl: np.ndarray, bh: np.ndarray
               ) -> tuple[np.ndarray, np.ndarray]:
    """Bounds of [al, ah] + [bl, bh] (broadcasting)."""
    if _large(al, bl):
        return _add_kernel(al, ah, bl, bh)
    return rd(al + bl), ru(ah + bh)


def sub_bounds(al: np.ndarray, ah: np.ndarray, bl: np.ndarray, bh: np.ndarray
               ) -> tuple[np.ndarray, np.ndarray]:
    """Bounds of [al, ah] - [bl, bh] (broadcasting)."""
    if _large(al, bl):
        return _sub_kernel(al, ah, bl, bh)
    return rd(al - bh), ru(ah - bl)

_INF = math.inf


def mul_bounds(al: np.ndarray, ah: np.ndarray, bl: np.ndarray, bh: np.ndarray
               ) -> tuple[np.ndarray, np.ndarray]:
    """Bounds of [al, ah] * [bl, bh] (IEEE 1788: 0 * inf contributes 0); callers run
    under ``quiet`` (0 * inf is an expected invalid operation).
    """
    if _large(al, bl):
        return _mul_kernel(al, ah, bl, bh)
    if bl is bh:
        p1 = al * bl
        p2 = ah * bl
        lo = np.fmin(p1, p2)
        hi = np.fmax(p1, p2)
    elif al is ah:
        p1 = al * bl
        p2 = al * bh
        lo = np.fmin(p1, p2)
        hi = np.fmax(p1, p2)
    else:
        p1 = al * bl
        p2 = al * bh
        p3 = ah * bl
        p4 = ah * bh
        lo = np.fmin(np.fmin(p1, p2), np.fmin(p3, p4))
        hi = np.fmax(np.fmax(p1, p2), np.fmax(p3, p4))
    # fmin/fmax skip the NaN of 0*inf (that product is covered by the others)
    # unless *all* products are NaN: genuine NaN input, or [0,0] * [-inf,inf]
    nan = np.isnan(lo)
    if nan.any():
        real = ~(np.isnan(al) | np.isnan(bl))
        fix = nan & real
        if fix.any():
            lo = np.where(fix, 0.0, lo)
            hi = np.where(fix, 0.0, hi)
    return rd(lo), ru(hi)


def div_bounds(al: np.ndarray, ah: np.ndarray, bl: np.ndarray, bh: np.ndarray
               ) -> tuple[np.ndarray, np.ndarray]:
    """Bounds of [al, ah] / [bl, bh]; entire if 0 in [bl, bh]."""
    with np.errstate(invalid="ignore", divide="ignore"):
        if bl is bh:
            q1 = al / bl
            q2 = ah / bl
            lo = np.fmin(q1, q2)
            hi = np.fmax(q1, q2)
        else:
            q1 = al / bl
            q2 = al / bh
            q3 = ah / bl
            q4 = ah / bh
            if al is ah:
                lo = np.fmin(q1, q2)
                hi = np.fmax(q1, q2)
            else:
                lo = np.fmin(np.fmin(q1, q2), np.fmin(q3, q4))
                hi = np.fmax(np.fmax(q1, q2), np.fmax(q3, q4))
        # inf/inf NaNs are skipped by fmin/fmax (covered by the other
        # quotients); all four are NaN only for NaN inputs.
        lo = rd(lo)
        hi = ru(hi)
        zero = (bl <= 0.0) & (bh >= 0.0)
        if zero.any():
            zero = zero & ~np.isnan(al)          # broadcast: a may have more rows
            lo = np.where(zero, -_INF, lo)
            hi = np.where(zero, _INF, hi)
    return lo, hi

