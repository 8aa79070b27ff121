"""Rigorous, vectorized interval arithmetic on numpy float64 arrays.

An :class:`IntervalArray` is an immutable array (any shape, numpy broadcasting)
of closed real intervals ``[lo, hi]``.  It is meant for interval Newton /
Krawczyk existence tests and branch-and-bound, evaluated on many boxes at once.

Containment guarantee
---------------------
Every operation returns, elementwise, an interval that contains the exact real
result for *every* real input in the operand intervals (the "fundamental
theorem of interval arithmetic").  Point operands (python floats, numpy float
arrays) are taken as the exact real numbers they represent; integers that are
not exactly representable in float64 are converted to a one-ulp enclosure.

Bounds are float64 with ``lo < +inf`` and ``hi > -inf`` (an interval is a set
of *reals*; ``-inf``/``+inf`` bounds mean "unbounded", e.g. ``[-inf, inf]`` is
the entire real line).  ``+inf``/``-inf`` point values are rejected
(``ValueError``).

Rounding model (basic operations)
---------------------------------
numpy's float64 ``+ - * /`` and ``sqrt`` are IEEE-754 correctly rounded to
nearest (numpy never enables flush-to-zero; the x86-64 SSE/AVX units are used).
If ``c = RN(y)`` then ``pred(c) <= y <= succ(c)``.  Every computed lower bound
is therefore replaced by a float ``<= pred(c)`` and every upper bound by a
float ``>= succ(c)``.  Instead of the slow ``np.nextafter`` (~17 ns/element
here) we use the branch-free formula of Rump, Zimmermann, Boldo & Melquiond
("Computing predecessor and successor in rounding to nearest", BIT 49, 2009)::

    e    = fl(fl(|c| * phi) + eta),  phi = 2^-53 (1 + 2^-52),  eta = 2^-1074
    down = fl(c - e) <= pred(c),     up  = fl(c + e) >= succ(c)

(``fl(|c|*phi) > ulp(c)/2`` so ``c -/+ e`` lies strictly beyond the midpoint
between ``c`` and its neighbour).  It returns exactly pred/succ except in a few
subnormal corner cases, where it is one ulp wider.  Overflowed bounds are
handled by first clamping ``c`` to ``[-MAX, MAX]`` on the side being moved, so
``up(-inf) = -MAX + e`` and ``down(+inf) = MAX - e``; ``+-inf`` on the outward
side stays infinite.  ``tests`` compare this to ``np.nextafter`` on hard values.

Transcendental functions (ulp budget)
-------------------------------------
numpy's ``exp, expm1, log, log1p, asinh, arctan`` (SIMD or libm) are *not*
correctly rounded.  We assume the model

    |f(x) - c| <= K * (2^-52 |c| + 2^-1074),   K = ``TRANSCENDENTAL_ULPS`` = 4

for the returned ``c`` ("K ulps of the computed value"), evaluate the
(monotone) function at the endpoints and widen outward by
``(K + 1) * (2^-52 |c| + 2^-1074)`` (the extra unit absorbs the rounding of
the widening itself).  The published accuracy of glibc / numpy SIMD kernels
for these functions is <= 1-3 ulp; the test-suite checks the model against
python-flint ``arb`` (200-bit balls) on many random and hard points (tiny,
subnormal, huge, near 0, near 1, near -1) and reports the observed maximum.
This is the only non-proved ingredient for transcendental functions.
Results are additionally clipped to the known range of the function
(``exp >= 0``, ``expm1 >= -1``, ``|atan| <= pi/2`` upper-rounded, ...), which
is rigorous.

Matrix products
---------------
``A @ B`` has two rigorous methods (:func:`matmul`):

* ``"loop"``: k-loop over the inner dimension with interval products and
  outward-rounded accumulation after every step (only elementwise IEEE ops;
  tight).  Default when the inner dimension is at most 8.
* ``"midrad"``: midpoint-radius form evaluated with ``np.matmul`` (BLAS)
  and Higham's a-priori bound, valid for *any* summation order and FMA use:
  ``|fl(A@B) - A@B| <= gamma_k |A||B| + k*eta``, ``gamma_k = k u / (1 - k u)``.
  ``A@B subset mA@mB +- (|mA| rB + rA (|mB| + rB))`` (radius overestimation
  at most a factor 1.5 for interval x interval; exact range for
  point x interval up to rounding).  This method assumes the BLAS behind
  ``np.matmul`` uses IEEE round-to-nearest float64 operations (any order,
  FMA allowed), no flush-to-zero / denormals-are-zero and no Strassen-like
  algorithm -- true for OpenBLAS / MKL dgemm.

Sums (:meth:`IntervalArray.sum`) use ``np.sum`` with the a-priori bound
``|fl(sum) - sum| <= gamma_{n-1} sum|x_i|`` (any order; additions are exact on
underflow).

NaN / empty
-----------
A NaN input propagates to an interval with ``lo = hi = NaN`` (both bounds are
always NaN together).  Operations that have no real result (``sqrt`` of a
negative interval, ``log`` of a non-positive one, empty intersections) also
return NaN intervals; ``is_nan()`` and ``is_empty()`` are therefore the same
predicate.  Callers must *not* treat a NaN interval as a proof of emptiness
unless they know where it came from.  NaN is absorbing for every operation,
including ``hull``.

Division by an interval containing 0 returns ``[-inf, inf]``.
"""

from __future__ import annotations

import math
from fractions import Fraction
from typing import Any, Callable, Iterable, Sequence, Union

import numpy as np

__all__ = [
    "IntervalArray",
    "TRANSCENDENTAL_ULPS",
    "stack",
    "concatenate",
    "where",
    "asinh",
    "log1p",
    "log",
    "atan",
    "exp",
    "expm1",
    "sqrt",
    "log1p_over_x",
    "monotone",
    "sqrt1p_sq",
    "matmul",
    "dot",
    "matvec",
    "round_down",
    "round_up",
    "widen_down",
    "widen_up",
]

_F = np.float64
_MAX = float(np.finfo(np.float64).max)
_ETA = 2.0**-1074  # smallest positive subnormal
_U = 2.0**-53  # unit roundoff
_PHI = 2.0**-53 * (1.0 + 2.0**-52)
_INF = math.inf

#: ulp budget assumed for numpy's transcendental functions (see module doc).
TRANSCENDENTAL_ULPS = 4

Operand = Union["IntervalArray", float, int, np.ndarray, Sequence[float]]


# ---------------------------------------------------------------------------
# directed rounding helpers (all return new arrays, never modify the input)
# ---------------------------------------------------------------------------
def round_down(c: Any) -> np.ndarray:
    """Float ``<= pred(c)`` elementwise (``c`` a round-to-nearest result).

    NaN stays NaN, ``-inf`` stays ``-inf``, ``+inf`` becomes ``< MAX``.
    """
    m = np.minimum(c, _MAX)
    e = np.abs(m)
    e *= _PHI
    e += _ETA
    m -= e
    return m


def round_up(c: Any) -> np.ndarray:
    """Float ``>= succ(c)`` elementwise (mirror of :func:`round_down`)."""
    m = np.maximum(c, -_MAX)
    e = np.abs(m)
    e *= _PHI
    e += _ETA
    m += e
    return m


def widen_down(c: Any, ulps: float = TRANSCENDENTAL_ULPS) -> np.ndarray:
    """Float ``<= c - ulps*(2^-52|c| + 2^-1074)`` (rigorously rounded)."""
    m = np.minimum(c, _MAX)
    e = np.abs(m)
    e *= (ulps + 1.0) * 2.0**-52
    e += (ulps + 1.0) * _ETA
    m -= e
    return m


def widen_up(c: Any, ulps: float = TRANSCENDENTAL_ULPS) -> np.ndarray:
    """Float ``>= c + ulps*(2^-52|c| + 2^-1074)`` (rigorously rounded)."""
    m = np.maximum(c, -_MAX)
    e = np.abs(m)
    e *= (ulps + 1.0) * 2.0**-52
    e += (ulps + 1.0) * _ETA
    m += e
    return m


def _float_up(q: Fraction) -> float:
    """Smallest-ish float >= the rational q (python scalar)."""
    f = float(q)
    if Fraction(f) < q:
        f = math.nextafter(f, _INF)
    return f


def _gamma_up(n: int) -> float:
    """Upper bound of gamma_n = n u / (1 - n u) as a float (n u < 1)."""
    if n <= 0:
        return 0.0
    nu = Fraction(n) * Fraction(1, 2**53)
    if nu >= Fraction(1, 2):
        return _INF
    return _float_up(nu / (1 - nu))


# ---------------------------------------------------------------------------
# operand conversion
# ---------------------------------------------------------------------------
def _check_no_inf(a: np.ndarray) -> None:
    if np.isinf(a).any():
        raise ValueError("infinite point values are not real numbers; "
                         "use IntervalArray(lo, hi) with infinite bounds instead")


def _point_bounds(x: Any) -> tuple[np.ndarray, np.ndarray]:
    """Enclosure (lo, hi) of exact point value(s) ``x``; ``lo is hi`` if exact."""
    if isinstance(x, float):  # includes np.float64
        if math.isinf(x):
            _check_no_inf(np.asarray(x))
        a = np.asarray(x, dtype=_F)
        return a, a
    if isinstance(x, (int, np.integer)) and not isinstance(x, bool):
        xi = int(x)
        try:
            f = float(xi)
        except OverflowError:
            lo, hi = (_MAX, _INF) if xi > 0 else (-_INF, -_MAX)
            return np.asarray(lo), np.asarray(hi)
        if int(f) == xi:
            a = np.asarray(f)
            return a, a
        return (np.asarray(math.nextafter(f, -_INF)),
                np.asarray(math.nextafter(f, _INF)))
    if isinstance(x, IntervalArray):
        return x.lo, x.hi
    arr = np.asarray(x)
    kind = arr.dtype.kind
    if kind == "f":
        if arr.dtype.itemsize <= 8:
            a = arr.astype(_F, copy=False)
            _check_no_inf(a)
            return a, a
        # long double: convert with a one-ulp enclosure where inexact
        a = arr.astype(_F)
        _check_no_inf(a)
        inexact = a.astype(arr.dtype) != arr
        if not inexact.any():
            return a, a
        lo = np.where(inexact, np.nextafter(a, -_INF), a)
        hi = np.where(inexact, np.nextafter(a, _INF), a)
        return lo, hi
    if kind in "iub":
        a = arr.astype(_F)
        inexact = np.abs(a) > 2.0**53
        if not inexact.any():
            return a, a
        return (np.where(inexact, np.nextafter(a, -_INF), a),
                np.where(inexact, np.nextafter(a, _INF), a))
    raise TypeError(f"cannot use {type(x).__name__} (dtype {arr.dtype}) "
                    "as exact real point values")


def _bounds(x: Any) -> tuple[np.ndarray, np.ndarray]:
    if isinstance(x, IntervalArray):
        return x.lo, x.hi
    return _point_bounds(x)


def _is_operand(x: Any) -> bool:
    return isinstance(x, (IntervalArray, float, int, np.ndarray, np.generic,
                          list, tuple))


def _sync_nan(lo: np.ndarray, hi: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Make both bounds NaN wherever one of them is (copies if needed)."""
    nan = np.isnan(lo) | np.isnan(hi)
    if nan.any():
        lo = np.where(nan, np.nan, lo)
        hi = np.where(nan, np.nan, hi)
    return lo, hi


# ---------------------------------------------------------------------------
# the interval array
# ---------------------------------------------------------------------------
class IntervalArray:
    """Immutable array of closed real intervals [lo, hi].

    ``lo`` and ``hi`` are read-only float64 numpy arrays of the same shape.
    Invariants: ``lo <= hi``, ``lo < +inf``, ``hi > -inf``, or both NaN.
    The constructor does not copy: the arrays are read-only *views* of the
    given data (do not mutate the originals afterwards).
    """

    __slots__ = ("lo", "hi")
    __array_ufunc__ = None  # make ndarray (op) IntervalArray use our r-ops

    lo: np.ndarray
    hi: np.ndarray

    # -- construction ------------------------------------------------------
    def __init__(self, lo: Any, hi: Any = None) -> None:
        if hi is None:
            if isinstance(lo, IntervalArray):
                l, h = lo.lo, lo.hi
            else:
                l, h = _point_bounds(lo)
        else:
            l = _point_bounds(lo)[0]
            h = _point_bounds(hi)[1] if not isinstance(hi, float) else None
            if h is None:  # python float hi may be +inf legitimately
                h = np.asarray(hi, dtype=_F)
            if l is h:
                pass
            elif l.shape != h.shape:
                l, h = np.broadcast_arrays(l, h)
        self._check(l, h)
        if l is not h:
            l, h = _sync_nan(l, h)
        self._set(l, h)

    @staticmethod
    def _check(l: np.ndarray, h: np.ndarray) -> None:
        with np.errstate(invalid="ignore"):
            bad = (l > h) | (l == _INF) | (h == -_INF)
        if bad.any():
            raise ValueError("invalid interval bounds: need lo <= hi, "
                             "lo < +inf, hi > -inf")

    def _set(self, l: Any, h: Any) -> None:
        same = l is h
        l = np.asarray(l, dtype=_F)
        h = l if same else np.asarray(h, dtype=_F)
        if l.flags.writeable:
            l = l.view()
            l.flags.writeable = False
        if not same and h.flags.writeable:
            h = h.view()
            h.flags.writeable = False
        object.__setattr__(self, "lo", l)
        object.__setattr__(self, "hi", l if same else h)

    @classmethod
    def _make(cls, l: Any, h: Any) -> "IntervalArray":
        """Trusted constructor (no validation)."""
        obj = object.__new__(cls)
        obj._set(l, h)
        return obj

    def __setattr__(self, name: str, value: Any) -> None:
        raise AttributeError("IntervalArray is immutable")

    def __delattr__(self, name: str) -> None:
        raise AttributeError("IntervalArray is immutable")

    def __reduce__(self):
        return (IntervalArray, (np.array(self.lo), np.array(self.hi)))

    @classmethod
    def point(cls, x: Any) -> "IntervalArray":
        """Degenerate intervals ``[x, x]`` (one-ulp enclosure for inexact ints)."""
        l, h = _point_bounds(x)
        return cls._make(l, h)

    @classmethod
    def entire(cls, shape: Union[int, tuple[int, ...]]) -> "IntervalArray":
        """Intervals ``[-inf, inf]`` of the given shape."""
        return cls._make(np.full(shape, -_INF), np.full(shape, _INF))

    @classmethod
    def empty(cls, shape: Union[int, tuple[int, ...]]) -> "IntervalArray":
        """Empty (NaN) intervals of the given shape."""
        a = np.full(shape, np.nan)
        return cls._make(a, a)

    # -- array protocol ----------------------------------------------------
    @property
    def shape(self) -> tuple[int, ...]:
        return self.lo.shape

    @property
    def ndim(self) -> int:
        return self.lo.ndim

    @property
    def size(self) -> int:
        return self.lo.size

    def __len__(self) -> int:
        return len(self.lo)

    def __getitem__(self, idx: Any) -> "IntervalArray":
        if self.lo is self.hi:
            a = self.lo[idx]
            return IntervalArray._make(a, a)
        return IntervalArray._make(self.lo[idx], self.hi[idx])

    def __repr__(self) -> str:
        if self.size <= 20:
            items = [f"[{l!r}, {h!r}]" for l, h in
                     zip(self.lo.ravel().tolist(), self.hi.ravel().tolist())]
            return f"IntervalArray(shape={self.shape}, {', '.join(items)})"
        return (f"IntervalArray(shape={self.shape},\n lo={self.lo!r},\n"
                f" hi={self.hi!r})")

    def _map(self, fn: Callable[[np.ndarray], np.ndarray]) -> "IntervalArray":
        if self.lo is self.hi:
            a = fn(self.lo)
            return IntervalArray._make(a, a)
        return IntervalArray._make(fn(self.lo), fn(self.hi))

    def reshape(self, *shape: Any) -> "IntervalArray":
        if len(shape) == 1 and isinstance(shape[0], (tuple, list)):
            shape = tuple(shape[0])
        return self._map(lambda a: a.reshape(shape))

    def transpose(self, *axes: Any) -> "IntervalArray":
        return self._map(lambda a: a.transpose(*axes))

    @property
    def T(self) -> "IntervalArray":
        return self.transpose()

    def swapaxes(self, axis1: int, axis2: int) -> "IntervalArray":
        return self._map(lambda a: a.swapaxes(axis1, axis2))

    def broadcast_to(self, shape: Union[int, tuple[int, ...]]) -> "IntervalArray":
        return self._map(lambda a: np.broadcast_to(a, shape))

    # -- arithmetic --------------------------------------------------------
    def __pos__(self) -> "IntervalArray":
        return self

    def __neg__(self) -> "IntervalArray":
        if self.lo is self.hi:
            a = -self.lo
            return IntervalArray._make(a, a)
        return IntervalArray._make(-self.hi, -self.lo)

    def __add__(self, other: Operand) -> "IntervalArray":
        if not _is_operand(other):
            return NotImplemented
        bl, bh = _bounds(other)
        return IntervalArray._make(round_down(self.lo + bl),
                                   round_up(self.hi + bh))

    __radd__ = __add__

    def __sub__(self, other: Operand) -> "IntervalArray":
        if not _is_operand(other):
            return NotImplemented
        bl, bh = _bounds(other)
        return IntervalArray._make(round_down(self.lo - bh),
                                   round_up(self.hi - bl))

    def __rsub__(self, other: Operand) -> "IntervalArray":
        if not _is_operand(other):
            return NotImplemented
        bl, bh = _bounds(other)
        return IntervalArray._make(round_down(bl - self.hi),
                                   round_up(bh - self.lo))

    def __mul__(self, other: Operand) -> "IntervalArray":
        if not _is_operand(other):
            return NotImplemented
        bl, bh = _bounds(other)
        return IntervalArray._make(*_mul(self.lo, self.hi, bl, bh))

    __rmul__ = __mul__

    def __truediv__(self, other: Operand) -> "IntervalArray":
        if not _is_operand(other):
            return NotImplemented
        bl, bh = _bounds(other)
        return IntervalArray._make(*_div(self.lo, self.hi, bl, bh))

    def __rtruediv__(self, other: Operand) -> "IntervalArray":
        if not _is_operand(other):
            return NotImplemented
        al, ah = _bounds(other)
        return IntervalArray._make(*_div(al, ah, self.lo, self.hi))

    def __matmul__(self, other: Any) -> "IntervalArray":
        if not _is_operand(other):
            return NotImplemented
        return matmul(self, other)

    def __rmatmul__(self, other: Any) -> "IntervalArray":
        if not _is_operand(other):
            return NotImplemented
        return matmul(other, self)

    def __pow__(self, n: int) -> "IntervalArray":
        """Integer power ``n >= 0`` with the exact range (rounded outward)."""
        if not isinstance(n, (int, np.integer)) or isinstance(n, bool) or n < 0:
            return NotImplemented
        n = int(n)
        if n == 0:
            one = np.where(self.is_nan(), np.nan, 1.0)
            return IntervalArray._make(one, one)
        if n == 1:
            return self
        if n == 2:
            return self.sqr()
        if n % 2 == 0:
            a = self.mig()
            b = self.mag()
            lo = _pow_pt(a, n)[0]
            hi = _pow_pt(b, n)[1]
            return IntervalArray._make(np.maximum(lo, 0.0), hi)
        lo = _pow_pt(self.lo, n)[0]
        hi = _pow_pt(self.hi, n)[1]
        return IntervalArray._make(lo, hi)

    def sqr(self) -> "IntervalArray":
        """Exact range of x^2 (``[0, max^2]`` if the interval contains 0)."""
        mg = self.mig()
        mx = self.mag()
        lo = np.maximum(round_down(mg * mg), 0.0)
        hi = round_up(mx * mx)
        return IntervalArray._make(lo, hi)

    def sqrt(self) -> "IntervalArray":
        """sqrt of the nonnegative part; NaN if the interval is entirely < 0."""
        return sqrt(self)

    def abs(self) -> "IntervalArray":
        """Exact range of |x|."""
        return IntervalArray._make(self.mig(), self.mag())

    __abs__ = abs

    def recip(self) -> "IntervalArray":
        """1/x; ``[-inf, inf]`` if the interval contains 0."""
        one = np.asarray(1.0)
        return IntervalArray._make(*_div(one, one, self.lo, self.hi))

    def max(self, other: Operand) -> "IntervalArray":
        """Elementwise interval extension of max(x, y) (exact)."""
        bl, bh = _bounds(other)
        return IntervalArray._make(np.maximum(self.lo, bl), np.maximum(self.hi, bh))

    def min(self, other: Operand) -> "IntervalArray":
        """Elementwise interval extension of min(x, y) (exact)."""
        bl, bh = _bounds(other)
        return IntervalArray._make(np.minimum(self.lo, bl), np.minimum(self.hi, bh))

    # -- metrics -----------------------------------------------------------
    def mid(self) -> np.ndarray:
        """A finite float inside each interval (approximately the midpoint).

        ``[-inf, inf] -> 0``, ``[-inf, b] -> -MAX``, ``[a, inf] -> MAX``.
        NaN intervals give NaN.
        """
        lo, hi = self.lo, self.hi
        with np.errstate(invalid="ignore"):
            m = 0.5 * lo + 0.5 * hi
            ent = (lo == -_INF) & (hi == _INF)
            if ent.any():
                m[ent] = 0.0
            np.maximum(m, lo, out=m)
            np.minimum(m, hi, out=m)
            np.clip(m, -_MAX, _MAX, out=m)
        return m

    def rad(self) -> np.ndarray:
        """Upper bound r with ``[lo, hi] subset [mid() - r, mid() + r]``."""
        m = self.mid()
        return np.maximum(round_up(m - self.lo), round_up(self.hi - m))

    def width(self) -> np.ndarray:
        """Upper bound of ``hi - lo``."""
        return round_up(self.hi - self.lo)

    def mag(self) -> np.ndarray:
        """max |x| over the interval (exact)."""
        return np.maximum(-self.lo, self.hi)

    def mig(self) -> np.ndarray:
        """min |x| over the interval (exact; 0 if it contains 0)."""
        return np.maximum(self.lo, 0.0) - np.minimum(self.hi, 0.0)

    # -- set operations ----------------------------------------------------
    def contains(self, x: Operand) -> np.ndarray:
        """Bool array: ``x`` (points or intervals) is a subset of self."""
        bl, bh = _bounds(x)
        return (self.lo <= bl) & (bh <= self.hi)

    def interior_contains(self, other: Operand) -> np.ndarray:
        """Bool array: ``lo < other.lo and other.hi < hi`` (strict, literal)."""
        bl, bh = _bounds(other)
        return (self.lo < bl) & (bh < self.hi)

    def is_nan(self) -> np.ndarray:
        return np.isnan(self.lo) | np.isnan(self.hi)

    def is_empty(self) -> np.ndarray:
        """Same predicate as :meth:`is_nan` (empty sets are stored as NaN)."""
        return self.is_nan()

    def hull(self, other: Operand) -> "IntervalArray":
        """Interval hull of the union (NaN absorbing)."""
        bl, bh = _bounds(other)
        return IntervalArray._make(np.minimum(self.lo, bl), np.maximum(self.hi, bh))

    def intersect(self, other: Operand) -> "IntervalArray":
        """Intersection; empty results are NaN intervals."""
        bl, bh = _bounds(other)
        lo = np.maximum(self.lo, bl)
        hi = np.minimum(self.hi, bh)
        emp = lo > hi
        if emp.any():
            lo = np.where(emp, np.nan, lo)
            hi = np.where(emp, np.nan, hi)
        return IntervalArray._make(lo, hi)

    def inflate(self, rel: Any, abs_: Any = 0.0) -> "IntervalArray":
        """Widen each side by ``rel*|bound| + abs_`` (rounded outward)."""
        rel = np.asarray(rel, dtype=_F)
        abs_ = np.asarray(abs_, dtype=_F)
        if (rel < 0).any() or (abs_ < 0).any() or np.isnan(rel).any() \
                or np.isnan(abs_).any():
            raise ValueError("rel and abs_ must be >= 0")
        with np.errstate(invalid="ignore"):
            dl = round_up(round_up(rel * np.abs(self.lo)) + abs_)
            dh = round_up(round_up(rel * np.abs(self.hi)) + abs_)
            lo = round_down(self.lo - dl)
            hi = round_up(self.hi + dh)
        return IntervalArray._make(lo, hi)

    def sum(self, axis: Union[int, tuple[int, ...], None] = None) -> "IntervalArray":
        """Rigorous sum (np.sum + a-priori bound gamma_{n-1} * sum|x|)."""
        n = self.size if axis is None else int(
            np.prod([self.shape[a] for a in np.atleast_1d(axis)]))
        g = _gamma_up(n - 1)
        c = _float_up(Fraction(g) / (1 - Fraction(g))) if 0 < g < 0.5 else (
            0.0 if g == 0 else _INF)
        out = []
        for arr, rnd, sgn in ((self.lo, round_down, -1.0), (self.hi, round_up, 1.0)):
            s = np.sum(arr, axis=axis)
            if c == 0.0:
                out.append(rnd(s))
                continue
            t = np.sum(np.abs(arr), axis=axis)
            with np.errstate(invalid="ignore", over="ignore"):
                err = round_up(t * c)
                b = rnd(s + sgn * err)
            tinf = np.isinf(t)
            if tinf.any():
                b = np.where(tinf, sgn * _INF, b)
            out.append(b)
        lo, hi = _sync_nan(np.asarray(out[0]), np.asarray(out[1]))
        return IntervalArray._make(lo, hi)


# ---------------------------------------------------------------------------
# kernels
# ---------------------------------------------------------------------------
def _mul(al: np.ndarray, ah: np.ndarray, bl: np.ndarray, bh: np.ndarray
         ) -> tuple[np.ndarray, np.ndarray]:
    """Bounds of [al, ah] * [bl, bh] (IEEE 1788: 0 * inf contributes 0)."""
    with np.errstate(invalid="ignore"):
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
    return round_down(lo), round_up(hi)


def _div(al: np.ndarray, ah: np.ndarray, bl: np.ndarray, bh: np.ndarray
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
        lo = round_down(lo)
        hi = round_up(hi)
        zero = (bl <= 0.0) & (bh >= 0.0)
        if zero.any():
            zero &= ~np.isnan(al)
            lo = np.where(zero, -_INF, lo)
            hi = np.where(zero, _INF, hi)
    return lo, hi


def _pow_pt(x: np.ndarray, n: int) -> tuple[np.ndarray, np.ndarray]:
    """Enclosure bounds of x**n for float points x (n >= 2)."""
    base = IntervalArray._make(x, x)
    result = None
    while n:
        if n & 1:
            result = base if result is None else result * base
        n >>= 1
        if n:
            base = base.sqr()
    assert result is not None
    return result.lo, result.hi


# ---------------------------------------------------------------------------
# module-level functions
# ---------------------------------------------------------------------------
def _as_interval(x: Operand) -> IntervalArray:
    if isinstance(x, IntervalArray):
        return x
    l, h = _point_bounds(x)
    return IntervalArray._make(l, h)


def stack(seq: Iterable[Operand], axis: int = 0) -> IntervalArray:
    """numpy.stack for intervals (points allowed)."""
    items = [_bounds(x) for x in seq]
    return IntervalArray._make(np.stack([b[0] for b in items], axis=axis),
                               np.stack([b[1] for b in items], axis=axis))


def concatenate(seq: Iterable[Operand], axis: int = 0) -> IntervalArray:
    """numpy.concatenate for intervals (points allowed)."""
    items = [_bounds(x) for x in seq]
    return IntervalArray._make(np.concatenate([b[0] for b in items], axis=axis),
                               np.concatenate([b[1] for b in items], axis=axis))


def where(cond: Any, a: Operand, b: Operand) -> IntervalArray:
    """Elementwise choice between intervals (``cond`` is a bool array)."""
    al, ah = _bounds(a)
    bl, bh = _bounds(b)
    return IntervalArray._make(np.where(cond, al, bl), np.where(cond, ah, bh))


def monotone(f: Callable[[np.ndarray], np.ndarray], x: Operand,
             increasing: bool, ulps: float = TRANSCENDENTAL_ULPS) -> IntervalArray:
    """Range of an elementwise function monotone on every interval of ``x``.

    ``f`` is evaluated at the endpoints and widened outward by ``ulps`` ulps
    of the computed value (model ``|f - c| <= ulps*(2^-52|c| + 2^-1074)``);
    the caller is responsible for that accuracy model and for monotonicity.
    A NaN at either endpoint gives a NaN interval.
    """
    x = _as_interval(x)
    with np.errstate(all="ignore"):
        fl = f(x.lo)
        fh = fl if x.lo is x.hi else f(x.hi)
        if increasing:
            lo, hi = widen_down(fl, ulps), widen_up(fh, ulps)
        else:
            lo, hi = widen_down(fh, ulps), widen_up(fl, ulps)
    lo, hi = _sync_nan(lo, hi)
    return IntervalArray._make(lo, hi)


def _clip(r: IntervalArray, lo: float = -_INF, hi: float = _INF) -> IntervalArray:
    """Intersect with a known rigorous range [lo, hi] of the function."""
    return IntervalArray._make(np.clip(r.lo, lo, hi), np.clip(r.hi, lo, hi))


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
    """x intersected with (a, inf) for functions with limit -inf at a.

    Lower bounds below ``a`` are raised to ``a`` (f(a) = -inf); intervals with
    ``hi <= a`` have no point in the domain and become NaN.
    """
    lo = np.maximum(x.lo, a)
    hi = x.hi
    bad = hi <= a
    if bad.any():
        lo = np.where(bad, np.nan, lo)
        hi = np.where(bad, np.nan, hi)
    return IntervalArray._make(lo, hi)


def log(x: Operand) -> IntervalArray:
    """Natural log on the part of x in (0, inf); lo <= 0 gives -inf."""
    return monotone(np.log, _domain_restrict(_as_interval(x), 0.0), True)


def log1p(x: Operand) -> IntervalArray:
    """log(1 + x) on the part of x in (-1, inf); lo <= -1 gives -inf."""
    return monotone(np.log1p, _domain_restrict(_as_interval(x), -1.0), True)


def sqrt(x: Operand) -> IntervalArray:
    """sqrt of the nonnegative part of x; NaN if x is entirely negative."""
    x = _as_interval(x)
    lo = np.maximum(x.lo, 0.0)
    hi = x.hi
    neg = hi < 0.0
    if neg.any():
        lo = np.where(neg, np.nan, lo)
        hi = np.where(neg, np.nan, hi)
    lo = np.maximum(round_down(np.sqrt(lo)), 0.0)
    hi = round_up(np.sqrt(hi))
    return IntervalArray._make(lo, hi)


_PSI_SMALL = 1e-8
_PSI_SERIES_ERR = 2.0**-50


def _psi_bound(x: np.ndarray, upper: bool) -> np.ndarray:
    """Lower/upper bound of psi(t) = log1p(t)/t at float points t > -1.

    |t| < 1e-8: psi = 1 - t/2 + t^2/3 + R, |R| <= |t|^3/(4(1-|t|)) < 2^-79;
    the float evaluation of 1 - t/2 + t^2/3 has error < 2^-51.9 (two roundings
    of a value ~1 plus negligible terms), so +-2^-50 is a rigorous bound.
    Otherwise log1p(t) is enclosed with the transcendental ulp budget and the
    division is rounded outward (t < 0 flips the bounds).
    """
    small = np.abs(x) < _PSI_SMALL
    v = 1.0 - x * 0.5 + (x * x) / 3.0
    if upper:
        ser = round_up(v + _PSI_SERIES_ERR)
    else:
        ser = round_down(v - _PSI_SERIES_ERR)
    c = np.log1p(x)
    pos = x > 0
    # upper: numerator up if t > 0, down if t < 0; lower: the reverse
    num = np.where(pos == upper, widen_up(c), widen_down(c))
    q = num / x
    direct = round_up(q) if upper else round_down(q)
    return np.where(small, ser, direct)


def log1p_over_x(x: Operand) -> IntervalArray:
    """Range of psi(x) = log1p(x)/x, psi(0) = 1, on the part of x in (-1, inf).

    psi is strictly decreasing on (-1, inf): result ``[psi(hi), psi(lo)]``
    rounded outward; lo <= -1 gives +inf; hi = +inf gives 0.
    """
    x = _domain_restrict(_as_interval(x), -1.0)
    with np.errstate(all="ignore"):
        up = _psi_bound(x.lo, True)  # psi(-1) limit: log1p(-1) = -inf -> +inf
        up = np.where(x.lo <= -1.0, _INF, up)
        low = _psi_bound(x.hi, False)
        low = np.where(x.hi == _INF, 0.0, low)
        low = np.maximum(low, 0.0)
    lo, hi = _sync_nan(low, up)
    return IntervalArray._make(lo, hi)


_BIG_T = 2.0**27


def sqrt1p_sq(t: Operand) -> IntervalArray:
    """Exact range of sqrt(1 + t^2), rounded outward (even, increasing in |t|).

    For |t| >= 2^27, |t| < sqrt(1+t^2) < |t| + 1/(2|t|) < succ(|t|), which
    avoids overflow of t^2 for huge t.
    """
    t = _as_interval(t)
    m = t.mig()
    M = t.mag()
    with np.errstate(over="ignore", invalid="ignore"):
        lo = round_down(np.sqrt(round_down(1.0 + round_down(m * m))))
        lo = np.where(m >= _BIG_T, m, lo)
        lo = np.maximum(lo, 1.0)
        hi = round_up(np.sqrt(round_up(1.0 + round_up(M * M))))
        hi = np.where(M >= _BIG_T, round_up(M), hi)
    return IntervalArray._make(lo, hi)


# ---------------------------------------------------------------------------
# matrix products
# ---------------------------------------------------------------------------
def _matmul_loop(a: IntervalArray, b: IntervalArray) -> IntervalArray:
    """k-loop with outward rounding after every product and accumulation."""
    va, vb = a.ndim == 1, b.ndim == 1
    A = a.reshape(1, -1) if va else a
    B = b.reshape(-1, 1) if vb else b
    k = A.shape[-1]
    if B.shape[-2] != k:
        raise ValueError(f"matmul: inner dimensions differ ({k} vs {B.shape[-2]})")
    if k == 0:
        shape = np.broadcast_shapes(A.shape[:-2], B.shape[:-2]) + (
            A.shape[-2], B.shape[-1])
        acc = IntervalArray._make(np.zeros(shape), np.zeros(shape))
    else:
        acc = A[..., :, 0:1] * B[..., 0:1, :]
        for j in range(1, k):
            acc = acc + A[..., :, j:j + 1] * B[..., j:j + 1, :]
    if va and vb:
        return acc[..., 0, 0]
    if va:
        return acc[..., 0, :]
    if vb:
        return acc[..., :, 0]
    return acc


def _matmul_midrad(a: IntervalArray, b: IntervalArray) -> IntervalArray:
    """Midpoint-radius product with Higham's a-priori bound (uses BLAS)."""
    pa, pb = a.lo is a.hi, b.lo is b.hi
    mA = a.lo if pa else a.mid()
    mB = b.lo if pb else b.mid()
    k = mA.shape[-1]
    if (mB.shape[-2] if mB.ndim >= 2 else mB.shape[0]) != k:
        raise ValueError("matmul: inner dimensions differ")
    g = _gamma_up(k)
    if not g < 0.5:
        raise ValueError("matmul: inner dimension too large")
    c = _float_up(1 / (1 - Fraction(g)))
    keta = 4 * k * _ETA
    absmB = np.abs(mB)
    with np.errstate(all="ignore"):
        Cm = np.matmul(mA, mB)
        # W1 >= g |mB| + rB ; W2 >= |mB| + rB
        if pb:
            W1 = round_up(g * absmB)
            W2 = absmB
        else:
            rB = b.rad()
            W1 = round_up(round_up(g * absmB) + rB)
            W2 = round_up(absmB + rB)
        P = np.matmul(np.abs(mA), W1)
        if not pa:
            P = round_up(P + np.matmul(a.rad(), W2))
        R = round_up(round_up(P + keta) * c)
        lo = round_down(Cm - R)
        hi = round_up(Cm + R)
        bad = ~(np.isfinite(Cm) & (R < _INF))
    if bad.any():
        lo = np.where(bad, -_INF, lo)
        hi = np.where(bad, _INF, hi)
    nA = np.isnan(mA)
    nB = np.isnan(mB)
    if nA.any() or nB.any():
        one_b = np.ones(mB.shape)
        one_a = np.ones(mA.shape)
        cnt = np.matmul(nA.astype(_F), one_b) + np.matmul(one_a, nB.astype(_F))
        nan = cnt > 0
        lo = np.where(nan, np.nan, lo)
        hi = np.where(nan, np.nan, hi)
    return IntervalArray._make(lo, hi)


_LOOP_MAX_K = 8


def matmul(a: Operand, b: Operand, method: str = "auto") -> IntervalArray:
    """Rigorous batched matrix product with numpy.matmul shape semantics.

    ``method``: ``"loop"`` (elementwise k-loop, no BLAS, tightest),
    ``"midrad"`` (BLAS + a-priori bound, fast for large k or large matrices),
    ``"auto"`` (loop if the inner dimension is <= 8, else midrad).
    """
    A = _as_interval(a)
    B = _as_interval(b)
    if A.ndim == 0 or B.ndim == 0:
        raise ValueError("matmul: scalar operands are not allowed")
    k = A.shape[-1]
    if method == "auto":
        method = "loop" if k <= _LOOP_MAX_K else "midrad"
    if method == "loop":
        return _matmul_loop(A, B)
    if method == "midrad":
        return _matmul_midrad(A, B)
    raise ValueError(f"unknown matmul method {method!r}")


def dot(a: Operand, b: Operand, axis: int = -1) -> IntervalArray:
    """Rigorous sum over ``axis`` of a*b (broadcasting)."""
    return (_as_interval(a) * b).sum(axis=axis)


def matvec(A: Operand, x: Operand, method: str = "auto") -> IntervalArray:
    """Batched matrix-vector product: ``(..., n, k) x (..., k) -> (..., n)``."""
    X = _as_interval(x)
    return matmul(A, X[..., None], method=method)[..., 0]
