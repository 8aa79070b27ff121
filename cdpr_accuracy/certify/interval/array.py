"""The interval array and its operations (docs/method.md §11).

:class:`IntervalArray` is an immutable array (any shape, numpy broadcasting) of
closed real intervals ``[lo, hi]`` with float64 bounds, for Krawczyk tests and
branch and bound on many boxes at once. Every operation returns, elementwise, an
interval that contains the exact real result for every real input in the operand
intervals. Point operands (python and numpy numbers and arrays) are the exact reals
they represent (:mod:`~.points`). A NaN interval (both bounds NaN) is the result of
a NaN input or of an operation without a real result (empty); it is absorbing. Also
``stack``, ``concatenate``, ``where`` and the matrix products ``@``, :func:`matmul`,
:func:`matvec` (algorithms in :mod:`~.linalg`). The values carry no units of their
own.
"""

from __future__ import annotations

import math
from collections.abc import Callable, Iterable, Sequence
from typing import Any

import numpy as np

from . import kernels
from .kernels import add_bounds, div_bounds, mid_rad_bounds, mul_bounds, sub_bounds
from .linalg import matmul_intervals
from .points import point_bounds
from .rounding import MAX_FLOAT, NEXTAFTER_MAX_SIZE, quiet, rd, ru, sum_error_factor

__all__ = ["IntervalArray", "Operand", "as_interval", "concatenate", "matmul", "matvec",
           "stack", "sync_nan", "where"]

_INF = math.inf


def _convert(x: Any, allow_inf: bool = False) -> tuple[np.ndarray, np.ndarray]:
    """Bounds of an interval array, or the enclosure of points (:func:`point_bounds`)."""
    if isinstance(x, IntervalArray):
        return x.lo, x.hi
    return point_bounds(x, allow_inf)


def _point_bounds(x: Any) -> tuple[np.ndarray, np.ndarray]:
    """Enclosure of finite (or NaN) exact point value(s)."""
    return _convert(x, allow_inf=False)


def _bounds(x: Any) -> tuple[np.ndarray, np.ndarray]:
    if isinstance(x, IntervalArray):
        return x.lo, x.hi
    return point_bounds(x)


def _is_operand(x: Any) -> bool:
    return isinstance(x, (IntervalArray, float, int, np.ndarray, np.generic,
                          list, tuple))


def sync_nan(lo: np.ndarray, hi: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Make both bounds NaN wherever one of them is (copies if needed)."""
    nan = np.isnan(lo) | np.isnan(hi)
    if nan.any():
        lo = np.where(nan, np.nan, lo)
        hi = np.where(nan, np.nan, hi)
    return lo, hi


class IntervalArray:
    """Immutable array of closed real intervals [lo, hi].

    ``lo`` and ``hi`` are read-only float64 numpy arrays of the same shape.
    Invariants: ``lo <= hi``, ``lo < +inf``, ``hi > -inf``, or both NaN.
    The constructor does not copy: the arrays are read-only *views* of the
    given data (do not mutate the originals afterwards). Division by an interval
    containing 0 gives ``[-inf, inf]``; a NaN interval is absorbing (``hull``
    included) and stands for "no real result", never by itself for a proof of
    emptiness.
    """

    __slots__ = ("lo", "hi")
    __array_ufunc__ = None  # make ndarray (op) IntervalArray use our r-ops

    lo: np.ndarray
    hi: np.ndarray

    # -- construction ------------------------------------------------------
    def __init__(self, lo: Any, hi: Any = None) -> None:
        if (type(lo) is np.ndarray and type(hi) is np.ndarray and lo.dtype == np.float64
                and hi.dtype == np.float64 and lo.shape == hi.shape and lo.size
                and (lo <= hi).all() and lo.max() < _INF and hi.min() > -_INF):
            # the common case, checked in three passes: float64 bounds, no NaN
            # (a NaN fails lo <= hi), lo <= hi, no +inf lower or -inf upper bound
            self._set(lo, hi)
            return
        if hi is None:
            lo_, h = _point_bounds(lo)
        else:
            lo_ = _convert(lo, allow_inf=True)[0]
            h = _convert(hi, allow_inf=True)[1]
            if lo_.shape != h.shape:
                lo_, h = np.broadcast_arrays(lo_, h)
        self._check(lo_, h)
        if lo_ is not h:
            lo_, h = sync_nan(lo_, h)
        self._set(lo_, h)

    @staticmethod
    def _check(lo_: np.ndarray, h: np.ndarray) -> None:
        with np.errstate(invalid="ignore"):
            bad = (lo_ > h) | (lo_ == _INF) | (h == -_INF)
        if bad.any():
            raise ValueError("invalid interval bounds: need lo <= hi, "
                             "lo < +inf, hi > -inf")

    def _set(self, lo_: Any, h: Any) -> None:
        same = lo_ is h
        lo_ = np.asarray(lo_, dtype=np.float64)
        h = lo_ if same else np.asarray(h, dtype=np.float64)
        if lo_.flags.writeable:
            lo_ = lo_.view()
            lo_.flags.writeable = False
        if not same and h.flags.writeable:
            h = h.view()
            h.flags.writeable = False
        object.__setattr__(self, "lo", lo_)
        object.__setattr__(self, "hi", lo_ if same else h)

    @staticmethod
    def _fresh(lo_: np.ndarray, h: np.ndarray) -> IntervalArray:
        """Trusted constructor for arrays just computed by an operation and referenced
        nowhere else (they are frozen in place, without a view).
        """
        if type(lo_) is not np.ndarray:
            lo_ = np.asarray(lo_, dtype=np.float64)
        if type(h) is not np.ndarray:
            h = np.asarray(h, dtype=np.float64)
        lo_.flags.writeable = False
        h.flags.writeable = False
        obj = object.__new__(IntervalArray)
        _SET_LO(obj, lo_)
        _SET_HI(obj, h)
        return obj

    @classmethod
    def from_bounds(cls, lo_: Any, h: Any) -> IntervalArray:
        """Trusted constructor (no validation): the bounds must already satisfy the
        invariants (``lo <= hi``, both NaN together); no copy, as the constructor.
        """
        obj = object.__new__(cls)
        obj._set(lo_, h)
        return obj

    @classmethod
    def from_pairs(cls, b: np.ndarray) -> IntervalArray:
        """The interval array of bounds ``b`` (..., 2) (the layout of the compiled
        kernels: lower, upper on the last axis); trusted, as :meth:`from_bounds`.
        """
        return cls.from_bounds(np.ascontiguousarray(b[..., 0]), np.ascontiguousarray(b[..., 1]))

    def pairs(self) -> np.ndarray:
        """The bounds as one C-contiguous float64 array (..., 2) (lower, upper on the last
        axis: the layout of the compiled kernels).
        """
        return np.ascontiguousarray(np.stack([self.lo, self.hi], axis=-1), dtype=np.float64)

    def __setattr__(self, name: str, value: Any) -> None:
        raise AttributeError("IntervalArray is immutable")

    def __delattr__(self, name: str) -> None:
        raise AttributeError("IntervalArray is immutable")

    def __reduce__(self) -> tuple[type[IntervalArray], tuple[np.ndarray, np.ndarray]]:
        return (IntervalArray, (np.array(self.lo), np.array(self.hi)))

    @classmethod
    def point(cls, x: Any) -> IntervalArray:
        """Degenerate intervals ``[x, x]`` (one-ulp enclosure for inexact ints)."""
        lo_, h = _point_bounds(x)
        return cls.from_bounds(lo_, h)

    @classmethod
    def entire(cls, shape: int | tuple[int, ...]) -> IntervalArray:
        """Intervals ``[-inf, inf]`` of the given shape."""
        return cls.from_bounds(np.full(shape, -_INF), np.full(shape, _INF))

    @classmethod
    def empty(cls, shape: int | tuple[int, ...]) -> IntervalArray:
        """Empty (NaN) intervals of the given shape."""
        a = np.full(shape, np.nan)
        return cls.from_bounds(a, a)

    # -- array protocol ----------------------------------------------------
    @property
    def shape(self) -> tuple[int, ...]:
        """Shape of the array (that of ``lo`` and ``hi``)."""
        return self.lo.shape

    @property
    def ndim(self) -> int:
        """Number of dimensions."""
        return self.lo.ndim

    @property
    def size(self) -> int:
        """Number of intervals."""
        return self.lo.size

    def __len__(self) -> int:
        return len(self.lo)

    def __getitem__(self, idx: Any) -> IntervalArray:
        if self.lo is self.hi:
            a = self.lo[idx]
            return IntervalArray.from_bounds(a, a)
        return IntervalArray.from_bounds(self.lo[idx], self.hi[idx])

    def __repr__(self) -> str:
        if self.size <= 20:
            items = [f"[{lo_!r}, {h!r}]" for lo_, h in
                     zip(self.lo.ravel().tolist(), self.hi.ravel().tolist(), strict=True)]
            return f"IntervalArray(shape={self.shape}, {', '.join(items)})"
        return (f"IntervalArray(shape={self.shape},\n lo={self.lo!r},\n"
                f" hi={self.hi!r})")

    def _map(self, fn: Callable[[np.ndarray], np.ndarray]) -> IntervalArray:
        if self.lo is self.hi:
            a = fn(self.lo)
            return IntervalArray.from_bounds(a, a)
        return IntervalArray.from_bounds(fn(self.lo), fn(self.hi))

    def reshape(self, *shape: Any) -> IntervalArray:
        """The intervals in a new shape (``numpy.reshape`` of both bounds)."""
        if len(shape) == 1 and isinstance(shape[0], (tuple, list)):
            shape = tuple(shape[0])
        return self._map(lambda a: a.reshape(shape))

    def transpose(self, *axes: Any) -> IntervalArray:
        """Axes permuted as ``numpy.transpose``."""
        return self._map(lambda a: a.transpose(*axes))

    @property
    def T(self) -> IntervalArray:
        """Axes reversed."""
        return self.transpose()

    def swapaxes(self, axis1: int, axis2: int) -> IntervalArray:
        """Two axes exchanged, as ``numpy.swapaxes``."""
        return self._map(lambda a: a.swapaxes(axis1, axis2))

    def broadcast_to(self, shape: int | tuple[int, ...]) -> IntervalArray:
        """Read-only broadcast view of both bounds, as ``numpy.broadcast_to``."""
        return self._map(lambda a: np.broadcast_to(a, shape))

    # -- arithmetic --------------------------------------------------------
    def __pos__(self) -> IntervalArray:
        return self

    def __neg__(self) -> IntervalArray:
        if self.lo is self.hi:
            a = -self.lo
            return IntervalArray.from_bounds(a, a)
        return IntervalArray.from_bounds(-self.hi, -self.lo)

    @quiet
    def __add__(self, other: Operand) -> IntervalArray:
        if not _is_operand(other):
            return NotImplemented
        bl, bh = _bounds(other)
        return IntervalArray._fresh(*add_bounds(self.lo, self.hi, bl, bh))

    __radd__ = __add__

    @quiet
    def __sub__(self, other: Operand) -> IntervalArray:
        if not _is_operand(other):
            return NotImplemented
        bl, bh = _bounds(other)
        return IntervalArray._fresh(*sub_bounds(self.lo, self.hi, bl, bh))

    @quiet
    def __rsub__(self, other: Operand) -> IntervalArray:
        if not _is_operand(other):
            return NotImplemented
        bl, bh = _bounds(other)
        return IntervalArray._fresh(*sub_bounds(bl, bh, self.lo, self.hi))

    @quiet
    def __mul__(self, other: Operand) -> IntervalArray:
        if not _is_operand(other):
            return NotImplemented
        bl, bh = _bounds(other)
        return IntervalArray._fresh(*mul_bounds(self.lo, self.hi, bl, bh))

    __rmul__ = __mul__

    @quiet
    def __truediv__(self, other: Operand) -> IntervalArray:
        if not _is_operand(other):
            return NotImplemented
        bl, bh = _bounds(other)
        return IntervalArray._fresh(*div_bounds(self.lo, self.hi, bl, bh))

    @quiet
    def __rtruediv__(self, other: Operand) -> IntervalArray:
        if not _is_operand(other):
            return NotImplemented
        al, ah = _bounds(other)
        return IntervalArray._fresh(*div_bounds(al, ah, self.lo, self.hi))

    def __matmul__(self, other: Any) -> IntervalArray:
        if not _is_operand(other):
            return NotImplemented
        return matmul(self, other)

    def __rmatmul__(self, other: Any) -> IntervalArray:
        if not _is_operand(other):
            return NotImplemented
        return matmul(other, self)

    @quiet
    def __pow__(self, n: int) -> IntervalArray:
        """Integer power ``n >= 0`` with the exact range (rounded outward)."""
        if not isinstance(n, (int, np.integer)) or isinstance(n, bool) or n < 0:
            return NotImplemented
        n = int(n)
        if n == 0:
            one = np.where(self.is_nan(), np.nan, 1.0)
            return IntervalArray.from_bounds(one, one)
        if n == 1:
            return self
        if n == 2:
            return self.sqr()
        if n % 2 == 0:
            a = self.mig()
            b = self.mag()
            lo = _pow_pt(a, n)[0]
            hi = _pow_pt(b, n)[1]
            return IntervalArray.from_bounds(np.maximum(lo, 0.0), hi)
        lo = _pow_pt(self.lo, n)[0]
        hi = _pow_pt(self.hi, n)[1]
        return IntervalArray.from_bounds(lo, hi)

    @quiet
    def sqr(self) -> IntervalArray:
        """Exact range of x^2 (``[0, max^2]`` if the interval contains 0)."""
        mg = self.mig()
        mx = self.mag()
        lo = np.maximum(rd(mg * mg), 0.0)
        hi = ru(mx * mx)
        return IntervalArray.from_bounds(lo, hi)

    @quiet
    def sqrt(self) -> IntervalArray:
        """Square root of the nonnegative part; NaN if the interval is entirely < 0."""
        lo = np.maximum(self.lo, 0.0)
        hi = self.hi
        neg = hi < 0.0
        if neg.any():
            lo = np.where(neg, np.nan, lo)
            hi = np.where(neg, np.nan, hi)
        lo = np.maximum(rd(np.sqrt(lo)), 0.0)
        hi = ru(np.sqrt(hi))
        return IntervalArray.from_bounds(lo, hi)

    def abs(self) -> IntervalArray:
        """Exact range of |x|."""
        return IntervalArray.from_bounds(self.mig(), self.mag())

    __abs__ = abs

    @quiet
    def recip(self) -> IntervalArray:
        """1/x; ``[-inf, inf]`` if the interval contains 0."""
        one = np.asarray(1.0)
        return IntervalArray.from_bounds(*div_bounds(one, one, self.lo, self.hi))

    def max(self, other: Operand) -> IntervalArray:
        """Elementwise maximum of ``self`` and ``other`` over the intervals (exact)."""
        bl, bh = _bounds(other)
        return IntervalArray.from_bounds(np.maximum(self.lo, bl), np.maximum(self.hi, bh))

    def min(self, other: Operand) -> IntervalArray:
        """Elementwise minimum of ``self`` and ``other`` over the intervals (exact)."""
        bl, bh = _bounds(other)
        return IntervalArray.from_bounds(np.minimum(self.lo, bl), np.minimum(self.hi, bh))

    # -- metrics -----------------------------------------------------------
    @quiet
    def mid(self) -> np.ndarray:
        """A finite float inside each interval (approximately the midpoint).

        ``[-inf, inf] -> 0``, ``[-inf, b] -> -MAX``, ``[a, inf] -> MAX``.
        NaN intervals give NaN.
        """
        lo, hi = self.lo, self.hi
        if lo.size > NEXTAFTER_MAX_SIZE and lo.min() > -_INF and hi.max() < _INF:
            # finite bounds (NaN fails the test): no infinite or overflow case
            m = lo * 0.5
            m += hi * 0.5
            np.maximum(m, lo, out=m)
            np.minimum(m, hi, out=m)
            return m
        with np.errstate(invalid="ignore"):
            m = np.asarray(0.5 * lo + 0.5 * hi)
            ent = (lo == -_INF) & (hi == _INF)
            if ent.any():
                m[ent] = 0.0
            np.maximum(m, lo, out=m)
            np.minimum(m, hi, out=m)
            np.clip(m, -MAX_FLOAT, MAX_FLOAT, out=m)
        return m

    @quiet
    def mid_rad(self) -> tuple[np.ndarray, np.ndarray]:
        """``(mid(), rad())`` at once (one pass through compiled code for large arrays,
        the same values).
        """
        if kernels.COMPILED and self.lo.size > NEXTAFTER_MAX_SIZE:
            return mid_rad_bounds(self.lo, self.hi)
        m = self.mid()
        r = np.maximum(ru(m - self.lo), ru(self.hi - m))
        return m, np.where(self.lo == self.hi, 0.0, r)

    @quiet
    def rad(self) -> np.ndarray:
        """Upper bound r with ``[lo, hi] subset [mid() - r, mid() + r]``; exactly 0 for
        point intervals (``mid() = lo = hi`` there; an outward rounding of the zero
        difference would give a subnormal, which makes BLAS products ~100x slower).
        """
        return self.mid_rad()[1]

    @quiet
    def width(self) -> np.ndarray:
        """Upper bound of ``hi - lo``."""
        return ru(self.hi - self.lo)

    def mag(self) -> np.ndarray:
        """Largest ``|x|`` over the interval (exact)."""
        return np.maximum(-self.lo, self.hi)

    def mig(self) -> np.ndarray:
        """Smallest ``|x|`` over the interval (exact; 0 if it contains 0)."""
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
        """Bool array: NaN (empty) intervals."""
        return np.isnan(self.lo) | np.isnan(self.hi)

    def is_empty(self) -> np.ndarray:
        """Same predicate as :meth:`is_nan` (empty sets are stored as NaN)."""
        return self.is_nan()

    def hull(self, other: Operand) -> IntervalArray:
        """Interval hull of the union (NaN absorbing)."""
        bl, bh = _bounds(other)
        return IntervalArray.from_bounds(np.minimum(self.lo, bl), np.maximum(self.hi, bh))

    def intersect(self, other: Operand) -> IntervalArray:
        """Intersection; empty results are NaN intervals."""
        bl, bh = _bounds(other)
        lo = np.maximum(self.lo, bl)
        hi = np.minimum(self.hi, bh)
        emp = lo > hi
        if emp.any():
            lo = np.where(emp, np.nan, lo)
            hi = np.where(emp, np.nan, hi)
        return IntervalArray.from_bounds(lo, hi)

    @quiet
    def inflate(self, rel: Any, abs_: Any = 0.0) -> IntervalArray:
        """Widen each side by ``rel*|bound| + abs_`` (rounded outward)."""
        rel = np.asarray(rel, dtype=np.float64)
        abs_ = np.asarray(abs_, dtype=np.float64)
        if (rel < 0).any() or (abs_ < 0).any() or np.isnan(rel).any() \
                or np.isnan(abs_).any():
            raise ValueError("rel and abs_ must be >= 0")
        with np.errstate(invalid="ignore"):
            dl = ru(ru(rel * np.abs(self.lo)) + abs_)
            dh = ru(ru(rel * np.abs(self.hi)) + abs_)
            lo = rd(self.lo - dl)
            hi = ru(self.hi + dh)
        return IntervalArray.from_bounds(lo, hi)

    @quiet
    def sum(self, axis: int | tuple[int, ...] | None = None) -> IntervalArray:
        """Rigorous sum (np.sum + a-priori bound gamma_{n-1} * sum|x|)."""
        n = self.size if axis is None else int(
            np.prod([self.shape[a] for a in np.atleast_1d(axis)]))
        c = sum_error_factor(n)
        out = []
        for arr, rnd, sgn in ((self.lo, rd, -1.0), (self.hi, ru, 1.0)):
            s = np.sum(arr, axis=axis)
            if c == 0.0:
                out.append(rnd(s))
                continue
            t = np.sum(np.abs(arr), axis=axis)
            with np.errstate(invalid="ignore", over="ignore"):
                err = ru(t * c)
                b = rnd(s + sgn * err)
            tinf = np.isinf(t)
            if tinf.any():
                b = np.where(tinf, sgn * _INF, b)
            out.append(b)
        lo, hi = sync_nan(np.asarray(out[0]), np.asarray(out[1]))
        return IntervalArray.from_bounds(lo, hi)


_SET_LO = IntervalArray.lo.__set__
_SET_HI = IntervalArray.hi.__set__

#: what the operations accept: intervals, or points (exact reals)
Operand = IntervalArray | float | int | np.ndarray | Sequence[float]


def _pow_pt(x: np.ndarray, n: int) -> tuple[np.ndarray, np.ndarray]:
    """Enclosure bounds of x**n for float points x (n >= 2)."""
    base = IntervalArray.from_bounds(x, x)
    result = None
    while n:
        if n & 1:
            result = base if result is None else result * base
        n >>= 1
        if n:
            base = base.sqr()
    assert result is not None
    return result.lo, result.hi



def as_interval(x: Operand) -> IntervalArray:
    """``x`` itself if it is an :class:`IntervalArray`, else its point enclosure."""
    if isinstance(x, IntervalArray):
        return x
    lo_, h = _point_bounds(x)
    return IntervalArray.from_bounds(lo_, h)


def stack(seq: Iterable[Operand], axis: int = 0) -> IntervalArray:
    """numpy.stack for intervals (points allowed)."""
    items = [_bounds(x) for x in seq]
    return IntervalArray.from_bounds(np.stack([b[0] for b in items], axis=axis),
                                     np.stack([b[1] for b in items], axis=axis))


def concatenate(seq: Iterable[Operand], axis: int = 0) -> IntervalArray:
    """numpy.concatenate for intervals (points allowed)."""
    items = [_bounds(x) for x in seq]
    return IntervalArray.from_bounds(
        np.concatenate([b[0] for b in items], axis=axis),
        np.concatenate([b[1] for b in items], axis=axis))


def where(cond: Any, a: Operand, b: Operand) -> IntervalArray:
    """Elementwise choice between intervals (``cond`` is a bool array)."""
    al, ah = _bounds(a)
    bl, bh = _bounds(b)
    return IntervalArray.from_bounds(np.where(cond, al, bl), np.where(cond, ah, bh))


def matmul(a: Operand, b: Operand, method: str = "auto") -> IntervalArray:
    """Rigorous batched matrix product ``a @ b`` with numpy.matmul shape semantics
    (the algorithms: :mod:`~.linalg`).

    ``method``:

    * ``"loop"``: interval products + outward-rounded accumulation in a loop
      over the inner dimension k (tightest; elementwise IEEE ops only);
    * ``"midrad"``: midpoint-radius form with Higham's a-priori error bound,
      sums evaluated by an explicit numpy loop over k (no BLAS);
    * ``"midrad-blas"``: same bound, sums by ``np.matmul`` (assumes an IEEE
      round-to-nearest BLAS without flush-to-zero and without a Strassen-like
      algorithm, true of OpenBLAS / MKL dgemm; fastest for big matrices);
    * ``"compiled"``: the ``"loop"`` product in a compiled kernel, exact zeros kept
      exact;
    * ``"auto"`` (default): if one operand is a point matrix (the midpoint-radius
      form is then as tight as the 4-product form up to rounding, and faster),
      ``"midrad-blas"`` when the FPU rounds to nearest (probed at every call) and
      ``"midrad"`` otherwise; ``"compiled"`` for two interval operands (``"loop"``
      with ``CDPR_ACCURACY_KERNELS=numpy``).
    """
    return matmul_intervals(as_interval(a), as_interval(b), method)


def matvec(A: Operand, x: Operand, method: str = "auto") -> IntervalArray:
    """Batched matrix-vector product: ``(..., n, k) x (..., k) -> (..., n)``."""
    X = as_interval(x)
    return matmul(A, X[..., None], method=method)[..., 0]
