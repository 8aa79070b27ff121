"""Mode-proof outward rounding of float64 arrays (docs/method.md §11).

Every computed lower bound ``c`` is replaced by a float ``<= pred(c)`` and every
upper bound by a float ``>= succ(c)``, correctly in every IEEE rounding mode
(nearest, up, down, toward zero): small arrays with ``np.nextafter``, large ones
with a branch-free formula of Rump, Zimmermann, Boldo and Melquiond. Also the ulp
budget of numpy's transcendental functions (``TRANSCENDENTAL_ULPS``) and the
a-priori error constants of sums and midpoint-radius products. Inputs and outputs
are float64 arrays (any shape); the values are dimensionless.
"""

from __future__ import annotations

import functools
import math
from fractions import Fraction
from typing import Any

import numpy as np

__all__ = ["ETA", "MAX_FLOAT", "NEXTAFTER_MAX_SIZE", "PHI", "TRANSCENDENTAL_ULPS",
           "midrad_constants", "quiet", "rd", "round_down", "round_up", "ru",
           "sum_error_factor", "widen_down", "widen_up"]

#: largest finite float64
MAX_FLOAT = float(np.finfo(np.float64).max)
#: smallest positive subnormal float64
ETA = 2.0**-1074
# relative error bound of one operation in *any* IEEE rounding mode (2 u)
_U = 2.0**-52
#: relative step of the branch-free pred/succ formula, 2^-52 (1 + 2^-50)
PHI = 2.0**-52 * (1.0 + 2.0**-50)
_INF = math.inf

#: Overflow/underflow are legitimate (they give infinite / outward-rounded bounds), so
#: public operations run under this errstate (decorator or context) and emit no numpy
#: warnings for them.
quiet = np.errstate(over="ignore", under="ignore", invalid="ignore",
                    divide="ignore")

#: ulp budget assumed for numpy's transcendental functions (docs/method.md §11).
TRANSCENDENTAL_ULPS = 4


# directed rounding (all return new arrays, never modify the input)
def _outward(c: Any, k: float, b: float, up: bool) -> np.ndarray:
    """Outward step ``c +- fl(fl(|c| * k) + b)`` with overflow clamps (docs/method.md §11).

    ``c`` is first clamped to ``[-MAX, MAX]`` on the side being moved, so
    ``up(-inf) = -MAX + e`` and ``down(+inf) = MAX - e``, while ``+-inf`` on the
    outward side stays infinite. On the moving side ``MAX`` is first mapped to
    ``inf``: in the directed modes toward 0 an overflowed result is returned as
    ``MAX``, so a bound equal to ``MAX`` may stand for any larger real.
    """
    if c.ndim and c.size:
        # fast path (a few in-place passes): the same arithmetic as below when no
        # bound is infinite, NaN or at +-MAX, which the min/max check rules out
        e = np.abs(c)
        e *= k
        e += b
        if up:
            e += c
            if e.min() > -_INF and e.max() < MAX_FLOAT:
                return e
        else:
            np.subtract(c, e, out=e)
            if e.max() < _INF and e.min() > -MAX_FLOAT:
                return e
    if up:
        m = np.asarray(np.maximum(c, -MAX_FLOAT))
        np.putmask(m, m == MAX_FLOAT, _INF)
    else:
        m = np.asarray(np.minimum(c, MAX_FLOAT))
        np.putmask(m, m == -MAX_FLOAT, -_INF)
    e = np.abs(m)
    e *= k
    e += b
    if up:
        m += e
    else:
        m -= e
    return m


#: Arrays up to this size are rounded with ``np.nextafter`` (exact pred/succ, one
#: numpy call: ~1 us per call against ~8 us for the branch-free formula, which
#: wins per element on large arrays).
NEXTAFTER_MAX_SIZE = 512


def rd(c: Any) -> np.ndarray:
    """:func:`round_down` without its own errstate (for callers under :data:`quiet`)."""
    c = np.asarray(c, dtype=np.float64)
    if c.size <= NEXTAFTER_MAX_SIZE:
        return np.nextafter(c, -_INF)
    return _outward(c, PHI, 2.0 * ETA, False)


def ru(c: Any) -> np.ndarray:
    """:func:`round_up` without its own errstate (for callers under :data:`quiet`)."""
    c = np.asarray(c, dtype=np.float64)
    if c.size <= NEXTAFTER_MAX_SIZE:
        return np.nextafter(c, _INF)
    return _outward(c, PHI, 2.0 * ETA, True)


@quiet
def round_down(c: Any) -> np.ndarray:
    """Float ``<= pred(c)`` elementwise, valid in every IEEE rounding mode.

    NaN stays NaN, ``-inf`` stays ``-inf``, ``+inf`` becomes ``<= MAX``.
    """
    return rd(c)


@quiet
def round_up(c: Any) -> np.ndarray:
    """Float ``>= succ(c)`` elementwise (mirror of :func:`round_down`)."""
    return ru(c)


def widen_down(c: Any, ulps: float = TRANSCENDENTAL_ULPS) -> np.ndarray:
    """Float ``<= c - ulps*(2^-52|c| + 2^-1074)`` (any rounding mode)."""
    return _outward(np.asarray(c, dtype=np.float64), (ulps + 1.0) * PHI,
                    (ulps + 2.0) * ETA, False)


def widen_up(c: Any, ulps: float = TRANSCENDENTAL_ULPS) -> np.ndarray:
    """Float ``>= c + ulps*(2^-52|c| + 2^-1074)`` (any rounding mode)."""
    return _outward(np.asarray(c, dtype=np.float64), (ulps + 1.0) * PHI,
                    (ulps + 2.0) * ETA, True)


# a-priori error constants of sums and products (u = 2^-52: valid in every mode)
@functools.lru_cache(maxsize=256)
def sum_error_factor(n: int) -> float:
    """Upper bound of ``g / (1 - g)``, ``g = gamma_{n-1}`` (the a-priori bound of a sum
    of n terms is ``gamma_{n-1} sum |x|`` relative to the computed ``sum |x|``).
    """
    g = _gamma_up(n - 1)
    if g == 0:
        return 0.0
    return _float_up(Fraction(g) / (1 - Fraction(g))) if g < 0.5 else _INF


@functools.lru_cache(maxsize=256)
def midrad_constants(k: int) -> tuple[float, float]:
    """``(gamma_k, 1 / (1 - gamma_2k))`` rounded up, for the midpoint-radius product."""
    g2 = _gamma_up(2 * k)
    if not g2 < 0.5:
        raise ValueError("matmul: inner dimension too large")
    return _gamma_up(k), _float_up(1 / (1 - Fraction(g2)))


def _float_up(q: Fraction) -> float:
    """Smallest-ish float >= the rational q (python scalar)."""
    f = float(q)
    if Fraction(f) < q:
        f = math.nextafter(f, _INF)
    return f


@functools.lru_cache(maxsize=256)
def _gamma_up(n: int) -> float:
    """Upper bound of gamma_n = n u / (1 - n u), u = 2^-52 (any rounding mode)."""
    if n <= 0:
        return 0.0
    nu = Fraction(n) * Fraction(_U)
    if nu >= Fraction(1, 2):
        return _INF
    return _float_up(nu / (1 - nu))

