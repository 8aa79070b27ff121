"""Matrix products of interval arrays (docs/method.md §11).

:func:`matmul_intervals` (numpy.matmul shapes and batching; behind ``@``,
:func:`~.array.matmul` and :func:`~.array.matvec`) by four methods: ``"loop"``,
interval products with an outward rounding after every product and accumulation;
``"midrad"``, the midpoint-radius form with Higham's a-priori error bound, valid for
any summation order and in every rounding mode; ``"midrad-blas"``, the same bound
with ``np.matmul`` (needs round-to-nearest and no flush-to-zero, probed at every call
by ``"auto"``); ``"compiled"``, the ``"loop"`` product in a numba kernel (``"auto"``
takes it for two interval operands unless the kernels are disabled). Exact zeros stay
``[0, 0]``. Operands and results are dimensionless :class:`~.array.IntervalArray`; the
results are built with the class of the operands (``type(a).from_bounds``), so that the
array module can use this one for ``@`` without an import cycle.
"""

from __future__ import annotations

import math
from typing import TYPE_CHECKING

import numpy as np
from numba import njit

from ...model import kernel_cache
from . import kernels
from .pairs import zadd, zmul
from .rounding import ETA, midrad_constants, quiet, rd, ru

kernel_cache.refresh()   # before any kernel is loaded (stale callee caches)

if TYPE_CHECKING:
    from .array import IntervalArray

__all__ = ["matmul_intervals"]

_INF = math.inf


def _promote(a: IntervalArray, b: IntervalArray
             ) -> tuple[IntervalArray, IntervalArray, bool, bool, tuple[int, ...], int, int, int]:
    """numpy.matmul vector promotion and shape checks."""
    if a.ndim == 0 or b.ndim == 0:
        raise ValueError("matmul: scalar operands are not allowed")
    va, vb = a.ndim == 1, b.ndim == 1
    A = a.reshape(1, -1) if va else a
    B = b.reshape(-1, 1) if vb else b
    n, k = A.shape[-2:]
    k2, m = B.shape[-2:]
    if k != k2:
        raise ValueError(f"matmul: inner dimensions differ ({k} vs {k2})")
    batch = np.broadcast_shapes(A.shape[:-2], B.shape[:-2])
    return A, B, va, vb, batch, n, k, m


def _to_batch_last(z: np.ndarray, batch: tuple, r: int, c: int) -> np.ndarray:
    """(..., r, c) -> contiguous (r, c, P): the batch is the fast axis."""
    P = math.prod(batch)
    z = np.broadcast_to(z, batch + (r, c)).reshape((P, r, c))
    return np.ascontiguousarray(np.moveaxis(z, 0, -1))


def _from_batch_last(z: np.ndarray, batch: tuple, va: bool, vb: bool) -> np.ndarray:
    r, c, _ = z.shape
    z = np.ascontiguousarray(np.moveaxis(z, -1, 0)).reshape(batch + (r, c))
    if va and vb:
        return z[..., 0, 0]
    if va:
        return z[..., 0, :]
    if vb:
        return z[..., :, 0]
    return z


def _bl(x: IntervalArray, batch: tuple, r: int, c: int) -> IntervalArray:
    if x.lo is x.hi:
        z = _to_batch_last(x.lo, batch, r, c)
        return type(x).from_bounds(z, z)
    return type(x).from_bounds(_to_batch_last(x.lo, batch, r, c),
                               _to_batch_last(x.hi, batch, r, c))


@quiet
def _matmul_loop(a: IntervalArray, b: IntervalArray) -> IntervalArray:
    """k-loop of interval products with outward rounding after every
    product and every accumulation (elementwise IEEE ops only; tight).
    """
    A, B, va, vb, batch, n, k, m = _promote(a, b)
    At = _bl(A, batch, n, k)  # (n, k, P)
    Bt = _bl(B, batch, k, m)  # (k, m, P)
    if k == 0:
        z = np.zeros((n, m, math.prod(batch)))
        acc = type(a).from_bounds(z, z)
    else:
        acc = At[:, 0:1, :] * Bt[0:1, :, :]
        for j in range(1, k):
            acc = acc + At[:, j:j + 1, :] * Bt[j:j + 1, :, :]
    return type(a).from_bounds(_from_batch_last(acc.lo, batch, va, vb),
                               _from_batch_last(acc.hi, batch, va, vb))


@quiet
def _matmul_midrad(a: IntervalArray, b: IntervalArray, blas: bool = False
                   ) -> IntervalArray:
    """Midpoint-radius product with Higham's a-priori bound.

    With A = mA +- rA, B = mB +- rB (rA, rB = 0 for points):
    A@B subset mA@mB +- (|mA| rB + rA (|mB| + rB)), and for any summation
    order |fl(mA@mB) - mA@mB| <= g_k |mA||mB| + k eta.  Hence
    R = |mA| W1 + rA W2 + k eta with W1 >= g_k|mB| + rB, W2 >= |mB| + rB;
    the float evaluation P of the nonnegative sum |mA| W1 + rA W2 (2k
    products) satisfies exact <= (P + 2k eta) / (1 - g_2k).
    ``blas=False`` evaluates the sums with an explicit numpy loop over k
    (batch on the fast axis); ``blas=True`` uses ``np.matmul``.
    """
    A, B, va, vb, batch, n, k, m = _promote(a, b)
    pa, pb = A.lo is A.hi, B.lo is B.hi
    mA, rA_ = (A.lo, None) if pa else A.mid_rad()
    mB, rB_ = (B.lo, None) if pb else B.mid_rad()
    g, c = midrad_constants(k)
    keta = 4 * k * ETA
    has_nan = bool(np.isnan(mA).any() or np.isnan(mB).any())
    with np.errstate(all="ignore"):
        absmB = np.abs(mB)
        # exact zeros stay exact (g * 0 + 0 = 0): no subnormal rounding residue, which
        # would slow the BLAS products down by about 100x
        if pb:
            W1 = np.where(absmB == 0.0, 0.0, ru(g * absmB))
            W2 = absmB
        else:
            rB = rB_
            zero = (absmB == 0.0) & (rB == 0.0)
            W1 = np.where(zero, 0.0, ru(ru(g * absmB) + rB))
            W2 = np.where(zero, 0.0, ru(absmB + rB))
        absmA = np.abs(mA)
        rA = rA_
        if blas:
            Cm = np.matmul(mA, mB)
            P = np.matmul(absmA, W1)
            if rA is not None:
                P = P + np.matmul(rA, W2)
            nan = None
            if has_nan:
                cnt = (np.matmul(np.isnan(mA).astype(np.float64), np.ones(mB.shape))
                       + np.matmul(np.ones(mA.shape), np.isnan(mB).astype(np.float64)))
                nan = cnt > 0
            # entries where every term has an exactly zero factor are exactly 0 (no
            # underflow either): keep them [0, 0] instead of a subnormal enclosure
            nz_a = absmA != 0.0 if rA is None else (absmA != 0.0) | (rA != 0.0)
            exact0 = np.matmul(nz_a.astype(np.float64), (W2 != 0.0).astype(np.float64)) == 0.0
        else:
            mAt = _to_batch_last(mA, batch, n, k)
            aAt = _to_batch_last(absmA, batch, n, k)
            mBt = _to_batch_last(mB, batch, k, m)
            W1t = _to_batch_last(W1, batch, k, m)
            rAt = None if rA is None else _to_batch_last(rA, batch, n, k)
            W2t = None if rA is None else _to_batch_last(W2, batch, k, m)
            P_ = math.prod(batch)
            Cm = np.zeros((n, m, P_))
            P = np.zeros((n, m, P_))
            for j in range(k):
                Cm += mAt[:, j:j + 1, :] * mBt[j:j + 1, :, :]
                P += aAt[:, j:j + 1, :] * W1t[j:j + 1, :, :]
                if rAt is not None:
                    P += rAt[:, j:j + 1, :] * W2t[j:j + 1, :, :]
            nan = None
            if has_nan:
                nA = np.isnan(mAt)
                nB = np.isnan(mBt)
                nan = np.zeros((n, m, P_), dtype=bool)
                for j in range(k):
                    nan |= nA[:, j:j + 1, :] | nB[j:j + 1, :, :]
            exact0 = None
        R = ru(ru(P + keta) * c)
        lo = rd(Cm - R)
        hi = ru(Cm + R)
        if exact0 is not None and exact0.any():
            lo = np.where(exact0, 0.0, lo)
            hi = np.where(exact0, 0.0, hi)
        bad = ~(np.isfinite(Cm) & (R < _INF))
        if bad.any():
            lo = np.where(bad, -_INF, lo)
            hi = np.where(bad, _INF, hi)
        if nan is not None:
            lo = np.where(nan, np.nan, lo)
            hi = np.where(nan, np.nan, hi)
    if blas:
        res = type(a).from_bounds(lo, hi)
        if va and vb:
            return res[..., 0, 0]
        if va:
            return res[..., 0, :]
        if vb:
            return res[..., :, 0]
        return res
    return type(a).from_bounds(_from_batch_last(lo, batch, va, vb),
                               _from_batch_last(hi, batch, va, vb))


@njit(cache=True, error_model="numpy", nogil=True)
def _matmul_kernel(alo, ahi, blo, bhi, lo, hi):
    """(P, n, k) @ (P, k, m) -> (P, n, m): interval products and sums, each rounded
    outward, exact where an operand is the exact zero (pairs ``zmul``, ``zadd``).
    """
    batch, n, k = alo.shape
    m = blo.shape[2]
    for p in range(batch):
        for i in range(n):
            for j in range(m):
                acc = (0.0, 0.0)
                for q in range(k):
                    acc = zadd(acc, zmul((alo[p, i, q], ahi[p, i, q]),
                                         (blo[p, q, j], bhi[p, q, j])))
                lo[p, i, j], hi[p, i, j] = acc


def _flat(z: np.ndarray, batch: tuple, r: int, c: int) -> np.ndarray:
    return np.ascontiguousarray(np.broadcast_to(z, batch + (r, c)).reshape((-1, r, c)),
                                dtype=np.float64)


def _matmul_compiled(a: IntervalArray, b: IntervalArray) -> IntervalArray:
    """The ``"loop"`` product by a compiled kernel (exact zeros stay exact)."""
    A, B, va, vb, batch, n, k, m = _promote(a, b)
    P = math.prod(batch)
    lo = np.empty((P, n, m))
    hi = np.empty((P, n, m))
    alo = _flat(A.lo, batch, n, k)
    blo = _flat(B.lo, batch, k, m)
    _matmul_kernel(alo, alo if A.lo is A.hi else _flat(A.hi, batch, n, k), blo,
                   blo if B.lo is B.hi else _flat(B.hi, batch, k, m), lo, hi)
    lo, hi = lo.reshape(batch + (n, m)), hi.reshape(batch + (n, m))
    if va and vb:
        lo, hi = lo[..., 0, 0], hi[..., 0, 0]
    elif va:
        lo, hi = lo[..., 0, :], hi[..., 0, :]
    elif vb:
        lo, hi = lo[..., :, 0], hi[..., :, 0]
    return type(a).from_bounds(lo, hi)


def _round_to_nearest() -> bool:
    """True if the FPU currently rounds to nearest (probed with float additions below
    and above half an ulp of 1, on both signs) and keeps subnormal numbers (no
    flush-to-zero / denormals-are-zero); the BLAS product's error bound needs both.
    """
    one, tiny = _PROBE[0], _PROBE[1]
    return (one + 5e-17 == 1.0 and one + 1.6653345369377348e-16 == 1.0000000000000002
            and -one - 5e-17 == -1.0 and -one - 1.6653345369377348e-16 == -1.0000000000000002
            and tiny * 0.5 > 0.0 and tiny + tiny > tiny)


# runtime values (the probe must not be constant-folded): 1 and a subnormal 2^-1070
_PROBE = [1.0, 2.0 ** -1070]


def matmul_intervals(A: IntervalArray, B: IntervalArray, method: str = "auto"
                     ) -> IntervalArray:
    """Rigorous batched matrix product ``A @ B`` of two interval arrays (numpy.matmul
    shapes), by ``method`` (see :func:`~.array.matmul`).
    """
    if method == "auto":
        point = A.lo is A.hi or B.lo is B.hi
        if point:
            method = "midrad-blas" if _round_to_nearest() else "midrad"
        else:
            # a point operand: BLAS with the a-priori bound is faster for all but the
            # smallest products; two intervals: the compiled loop unless disabled
            method = "compiled" if kernels.COMPILED else "loop"
    if method == "compiled":
        return _matmul_compiled(A, B)
    if method == "loop":
        return _matmul_loop(A, B)
    if method == "midrad":
        return _matmul_midrad(A, B, blas=False)
    if method == "midrad-blas":
        return _matmul_midrad(A, B, blas=True)
    raise ValueError(f"unknown matmul method {method!r}")
