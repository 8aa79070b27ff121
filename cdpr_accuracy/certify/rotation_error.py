"""Interval enclosure of the orientation error between two rotation vectors
(docs/method.md §9, §10).

``z(a, b) = log(exp([a]x) exp([b]x)^T)`` (rad) and its Jacobians ``dz/da``, ``dz/db``
over boxes of the rotation vectors a, b (rad), batched (rows). Quaternions: with
``u = |r|^2``, ``q_r = (C(u), S(u) r)``, ``C(u) = cos(sqrt(u)/2)``,
``S(u) = sin(sqrt(u)/2)/sqrt(u)``; ``q = q_a conj(q_b) = (w, v)`` and
``z = 2 H(t) v / w``, ``t = |v|^2 / w^2``, ``H(t) = atan(sqrt(t))/sqrt(t)``. C, S, H
and their derivatives are power series summed by Horner in interval arithmetic plus a
rigorous bound of the tail; derivatives are carried forward (chain rule in intervals).
Domain: ``|a|^2, |b|^2 <= 4`` and ``w > 0``, ``t <= 1/4`` (error angle <= 2 atan(1/2),
53.1 deg) over the box; other rows get ``[-inf, inf]`` ("cannot enclose").
"""

from __future__ import annotations

from collections.abc import Callable
from fractions import Fraction
from math import factorial

import numpy as np

from .interval import IntervalArray as IA
from .interval import stack, where

__all__ = ["rotation_error", "rotation_error_float"]

#: terms summed (Horner) of the series of C, S (argument u <= 4), H (t <= 1/4) and of
#: their derivatives (dC, dS, dH)
_TERMS = {"C": 12, "S": 12, "H": 30, "dC": 12, "dS": 12, "dH": 30}
_U_MAX = 4.0
_T_MAX = 0.25


class _Series:
    """Power series ``sum_k c_k x^k`` with exact coefficients ``coef(k)``, or (``deriv``)
    its term-by-term derivative ``sum_k (k + 1) c_{k+1} x^k``. ``limit`` is the limit of
    ``|c_{k+1} / c_k|``; the ratios of all series here are monotone in k (C, S and their
    derivatives: decreasing to 0; H: increasing to 1; H': decreasing to 1), so their
    supremum over ``k >= K`` is ``max(ratio(K), limit)``.
    """

    def __init__(self, name: str, coef: Callable[[int], Fraction], limit: Fraction,
                 deriv: bool = False) -> None:
        self.name, self._coef, self.limit, self.deriv = name, coef, limit, deriv

    def c(self, k: int) -> Fraction:
        """Exact coefficient of x^k."""
        return (k + 1) * self._coef(k + 1) if self.deriv else self._coef(k)

    def derivative(self) -> _Series:
        """The term-by-term derivative series."""
        return _Series("d" + self.name, self._coef, self.limit, deriv=True)

    def ratio_sup(self, k: int) -> Fraction:
        """``sup_{j >= k} |c_{j+1} / c_j|``."""
        return max(abs(self.c(k + 1) / self.c(k)), self.limit)


_C = _Series("C", lambda k: Fraction((-1) ** k, 4**k * factorial(2 * k)), Fraction(0))
_S = _Series("S", lambda k: Fraction((-1) ** k, 2 * 4**k * factorial(2 * k + 1)), Fraction(0))
_H = _Series("H", lambda k: Fraction((-1) ** k, 2 * k + 1), Fraction(1))


def _coef_interval(c: Fraction) -> IA:
    """A tiny interval around the exact rational c (float(c) is correctly rounded)."""
    f = float(c)
    return IA(np.nextafter(f, -np.inf), np.nextafter(f, np.inf))


def _up(c: Fraction) -> float:
    """A float >= c."""
    return float(np.nextafter(float(c), np.inf))


def _tail(xmax: np.ndarray, series: _Series, terms: int) -> np.ndarray:
    """Upper bound (rounded up) of ``sum_{k >= terms} |c_k| |x|^k`` for ``|x| <= xmax``:
    ``|c_K| X^K / (1 - rho)``, ``rho = X sup_{k >= K} |c_{k+1}/c_k|``; inf if rho >= 1.
    """
    finite = np.isfinite(xmax)
    x = IA(np.where(finite, xmax, 0.0))
    rho = x * _up(series.ratio_sup(terms))
    bound = (x**terms) * _up(abs(series.c(terms))) / (1.0 - rho)
    return np.where(finite & (rho.hi < 1.0), bound.hi, np.inf)


def _eval(x: IA, series: _Series) -> IA:
    """Enclosure of the series over the intervals x (Horner sum plus tail bound)."""
    terms = _TERMS[series.name]
    acc = _coef_interval(series.c(terms - 1))
    for k in range(terms - 2, -1, -1):
        acc = _coef_interval(series.c(k)) + x * acc
    tail = _tail(x.mag(), series, terms)
    return acc + IA(-tail, tail)


class _Dual:
    """A quantity: enclosure ``v`` (B,) and of its derivatives ``d`` (B, 6) with respect
    to (a0, a1, a2, b0, b1, b2), or ``d = None`` (no Jacobian asked).
    """

    __slots__ = ("v", "d")

    def __init__(self, v: IA, d: IA | None) -> None:
        self.v, self.d = v, d

    def __add__(self, o: _Dual) -> _Dual:
        return _Dual(self.v + o.v, None if self.d is None or o.d is None else self.d + o.d)

    def __sub__(self, o: _Dual) -> _Dual:
        return _Dual(self.v - o.v, None if self.d is None or o.d is None else self.d - o.d)

    def __mul__(self, o: _Dual) -> _Dual:
        if self.d is None or o.d is None:
            return _Dual(self.v * o.v, None)
        return _Dual(self.v * o.v, self.v[:, None] * o.d + o.v[:, None] * self.d)

    def __truediv__(self, o: _Dual) -> _Dual:
        q = self.v / o.v
        if self.d is None or o.d is None:
            return _Dual(q, None)
        # the divisor broadcast explicitly: the kernel's zero-divisor case needs it
        return _Dual(q, (self.d - q[:, None] * o.d) / o.v[:, None].broadcast_to(o.d.shape))

    def scale(self, c: float) -> _Dual:
        """``c`` times the quantity (c an exact float)."""
        return _Dual(self.v * c, None if self.d is None else self.d * c)

    def sqr(self) -> _Dual:
        """The square (value by the exact range of x^2)."""
        return _Dual(self.v.sqr(), None if self.d is None else (self.v * 2.0)[:, None] * self.d)

    def apply(self, series: _Series) -> _Dual:
        """``f(x)`` for the series f; derivative ``f'(x) dx`` with f' by its own series."""
        if self.d is None:
            return _Dual(_eval(self.v, series), None)
        return _Dual(_eval(self.v, series),
                     _eval(self.v, series.derivative())[:, None] * self.d)


def _dot(x: list[_Dual], y: list[_Dual]) -> _Dual:
    return x[0] * y[0] + x[1] * y[1] + x[2] * y[2]


def _norm2(x: list[_Dual]) -> _Dual:
    return x[0].sqr() + x[1].sqr() + x[2].sqr()


def _rows(x: IA | np.ndarray, name: str) -> IA:
    x = x if isinstance(x, IA) else IA(np.asarray(x, dtype=np.float64))
    if x.ndim != 2 or x.shape[1] != 3:
        raise ValueError(f"{name} must have shape (B, 3), got {x.shape}")
    return x


def rotation_error(a: IA, b: IA, jacobian: bool = True) -> tuple[IA, IA | None, IA | None]:
    """Enclosures (B, 3), (B, 3, 3), (B, 3, 3) of z, dz/da, dz/db over the boxes.

    Parameters
    ----------
    a, b : IntervalArray (B, 3)
        Boxes of the rotation vectors (rad) of ``R_a = exp([a]x)`` and ``R_b``.
    jacobian : bool
        Also enclose the Jacobians (else they are returned as None).

    Returns
    -------
    z : IntervalArray (B, 3)
        Encloses ``log(R_a R_b^T)`` (rotation vector, rad) for every a, b in the boxes.
    ja, jb : IntervalArray (B, 3, 3) or None
        Enclose ``dz_i/da_j`` and ``dz_i/db_j`` (rad/rad) over the boxes.

    Rows whose box leaves the domain (``|a| > 2`` or ``|b| > 2`` rad somewhere, or an
    error angle above 2 atan(1/2) = 53.1 deg, up to the overestimation of the interval
    evaluation) get ``[-inf, inf]`` everywhere.
    """
    a, b = _rows(a, "a"), _rows(b, "b")
    if a.shape != b.shape:
        raise ValueError(f"a and b differ in shape: {a.shape}, {b.shape}")
    n = a.shape[0]
    seed = np.eye(6)

    def components(x: IA, off: int) -> list[_Dual]:
        return [_Dual(x[:, i], IA(np.tile(seed[off + i], (n, 1))) if jacobian else None)
                for i in range(3)]

    av, bv = components(a, 0), components(b, 3)
    ua, ub = _norm2(av), _norm2(bv)
    ca, sa, cb, sb = ua.apply(_C), ua.apply(_S), ub.apply(_C), ub.apply(_S)
    sa_sb = sa * sb
    w = ca * cb + sa_sb * _dot(av, bv)
    sa_cb, ca_sb = sa * cb, ca * sb
    cross = [av[(i + 1) % 3] * bv[(i + 2) % 3] - av[(i + 2) % 3] * bv[(i + 1) % 3]
             for i in range(3)]
    v = [sa_cb * av[i] - ca_sb * bv[i] - sa_sb * cross[i] for i in range(3)]
    t = _norm2(v) / w.sqr()
    factor = (t.apply(_H) / w).scale(2.0)
    zs = [factor * v[i] for i in range(3)]

    with np.errstate(invalid="ignore"):     # NaN bounds compare False: out of domain
        ok = ((ua.v.hi <= _U_MAX) & (ub.v.hi <= _U_MAX) & (w.v.lo > 0.0)
              & (t.v.hi <= _T_MAX))
    z = where(ok[:, None], stack([zi.v for zi in zs], axis=-1), IA.entire((n, 3)))
    if not jacobian:
        return z, None, None
    jac = stack([zi.d for zi in zs if zi.d is not None], axis=1)           # (B, 3, 6)
    entire = IA.entire((n, 3, 3))
    return (z, where(ok[:, None, None], jac[:, :, :3], entire),
            where(ok[:, None, None], jac[:, :, 3:], entire))


def rotation_error_float(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """The same z in floats (B, 3), no rounding control (for tests / estimates).

    Parameters
    ----------
    a, b : ndarray (..., 3)
        Rotation vectors (rad).

    Returns
    -------
    ndarray (..., 3)
        ``log(exp([a]x) exp([b]x)^T)`` (rad, angle in [0, pi]).
    """
    a = np.asarray(a, dtype=np.float64)
    b = np.asarray(b, dtype=np.float64)
    tha, thb = np.linalg.norm(a, axis=-1), np.linalg.norm(b, axis=-1)
    ca, sa = np.cos(tha / 2), 0.5 * np.sinc(tha / (2 * np.pi))
    cb, sb = np.cos(thb / 2), 0.5 * np.sinc(thb / (2 * np.pi))
    w = ca * cb + sa * sb * np.sum(a * b, axis=-1)
    v = ((sa * cb)[..., None] * a - (ca * sb)[..., None] * b
         - (sa * sb)[..., None] * np.cross(a, b))
    sgn = np.where(w < 0, -1.0, 1.0)                 # the quaternion with w >= 0
    w, v = w * sgn, v * sgn[..., None]
    nv = np.linalg.norm(v, axis=-1)
    safe = np.where(nv > 0, nv, 1.0)
    factor = np.where(nv > 0, 2 * np.arctan2(nv, w) / safe, 2 / np.where(nv > 0, 1.0, w))
    return factor[..., None] * v
