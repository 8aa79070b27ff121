"""Endpoint formulas of the interval product and quotient (docs/method.md §11).

:func:`mul_bounds` and :func:`div_bounds` take the bounds ``(lo, hi)`` of two
interval operands as float64 arrays (broadcasting; a point operand passes the same
array as both bounds) and return the outward-rounded bounds of the product or
quotient, dimensionless, valid in every IEEE rounding mode.
"""

from __future__ import annotations

import math

import numpy as np

from .rounding import rd, ru

__all__ = ["div_bounds", "mul_bounds"]

_INF = math.inf


def mul_bounds(al: np.ndarray, ah: np.ndarray, bl: np.ndarray, bh: np.ndarray
               ) -> tuple[np.ndarray, np.ndarray]:
    """Bounds of [al, ah] * [bl, bh] (IEEE 1788: 0 * inf contributes 0); callers run
    under ``quiet`` (0 * inf is an expected invalid operation).
    """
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
            zero &= ~np.isnan(al)
            lo = np.where(zero, -_INF, lo)
            hi = np.where(zero, _INF, hi)
    return lo, hi

