"""Rigorous, vectorised interval arithmetic on numpy float64 arrays (docs/method.md §11).

An :class:`IntervalArray` holds closed real intervals ``[lo, hi]`` (any shape, numpy
broadcasting); every operation returns, elementwise, an interval containing the
exact real result for every real input in the operands, in every IEEE rounding mode.
The modules: :mod:`.rounding` (outward rounding, the ulp budget of the
transcendental functions, a-priori error constants), :mod:`.kernels` (bounds of
products and quotients), :mod:`.points` (exact enclosures of point operands),
:mod:`.linalg` (the algorithms of matrix products), :mod:`.array` (the interval
array, its operations, ``stack``, ``concatenate``, ``where``, ``matmul``,
``matvec``) and :mod:`.functions` (elementary functions). This package re-exports
the public API.
"""

from .array import IntervalArray, concatenate, matmul, matvec, stack, where
from .functions import (
    asinh,
    atan,
    exp,
    expm1,
    log,
    log1p,
    log1p_over_x,
    monotone,
    sqrt,
    sqrt1p_sq,
)
from .rounding import TRANSCENDENTAL_ULPS, round_down, round_up, widen_down, widen_up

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
    "matvec",
    "round_down",
    "round_up",
    "widen_down",
    "widen_up",
]
