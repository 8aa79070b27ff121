"""Compiled interval residual (numba): :class:`~.interval_residual.IntervalResidual`'s
enclosures of ``H`` and its Jacobians per box, in the scalar interval arithmetic of
:mod:`~cdpr_accuracy.certify.interval.scalar` (docs/method.md §3, §7.3, §12).

The formulas are those of the numpy reference (the interval Rodrigues series, the
vertex rule of the horizontal cable direction, the cable enclosures of
:mod:`~.compiled_cable`, the same assembly of the Jacobian); two things differ, both
valid in every rounding mode and never wider beyond rounding (the tests allow 1e-6 of
the width):

- a product with an exact zero interval is the exact zero, and adding an exact zero
  returns the other operand (the exact results), so a planar robot's out-of-plane
  terms stay exactly zero without the numpy version's skipped terms;
- sums are outward-rounded one term at a time (the numpy version bounds the float sum
  a priori, ``gamma_{n-1} sum |x|``).

Inputs: boxes of the unknowns ``y = (pose, Fx, Fz)`` (m, rad in the world frame, z up;
N), rest lengths (m) and moduli (Pa) as bounds; outputs the bounds of ``h`` (B, N), the
Jacobian (B, N, N) and the parameter Jacobians (B, N, n), each as a (2, ...) array of
lower and upper bounds.
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit

from ..model import kernel_cache
from .compiled_cable import N_NATURAL, N_PARTS, enclosure_with_partials, natural_enclosure
from .interval import scalar as s
from .interval.pairs import is_nan as _nan
from .interval.pairs import is_zero as _zero
from .interval.pairs import neg as _neg
from .interval.pairs import zadd as _add
from .interval.pairs import zdiv as _div
from .interval.pairs import zmul as _mul
from .interval.pairs import zsqr as _sqr
from .interval.pairs import zsqrt as _sqrt
from .interval.pairs import zsub as _sub

kernel_cache.refresh()   # before any kernel is loaded (stale callee caches)

__all__ = ["SERIES_TERMS", "evaluate_bounds", "rodrigues_table", "rotated_bounds"]

_INF = math.inf
_J = {"cache": True, "error_model": "numpy"}
#: terms of the Rodrigues series (as the numpy reference)
SERIES_TERMS = 14


def rodrigues_table() -> tuple[np.ndarray, np.ndarray]:
    """Bounds (T, 3, 2) of the series coefficients ``1/(2k + j)!`` (j = 1, 2, 3) and
    the divisors (3,) of the remainder ``u^T / (2T + j)!``.
    """
    from math import factorial

    c = np.array([[1.0 / factorial(2 * k + j) for j in (1, 2, 3)]
                  for k in range(SERIES_TERMS)])
    table = np.stack([np.nextafter(c, -np.inf), np.nextafter(c, np.inf)], -1)
    dens = np.array([float(factorial(2 * SERIES_TERMS + j)) for j in (1, 2, 3)])
    return np.ascontiguousarray(table), dens


@njit(**_J)
def _get(x, i):
    return x[i, 0], x[i, 1]


@njit(**_J)
def _set(x, i, v):
    x[i, 0] = v[0]
    x[i, 1] = v[1]


@njit(**_J)
def _get2(x, i, j):
    return x[i, j, 0], x[i, j, 1]


@njit(**_J)
def _set2(x, i, j, v):
    x[i, j, 0] = v[0]
    x[i, j, 1] = v[1]


# -- rotation -------------------------------------------------------------------------
@njit(**_J)
def _rodrigues(r, table, dens, out):
    """Enclosures (3, 2) of sin(t)/t, (1 - cos t)/t^2, (t - sin t)/t^3 at ``t = |r|``
    (Horner on the alternating series, plus the bound of its remainder; the whole
    line when ``|r|^2 > 10``).
    """
    u = (0.0, 0.0)
    for j in range(3):
        u = _add(u, _sqr(_get(r, j)))
    umax = s.nmax(abs(u[0]), abs(u[1]))
    terms = table.shape[0]
    for j in range(3):
        acc = _get2(table, terms - 1, j)
        for kk in range(terms - 2, -1, -1):
            acc = _sub(_get2(table, kk, j), _mul(u, acc))
        if not umax <= 10.0:
            _set(out, j, (-_INF, _INF))
            continue
        rem = s.ru(s.ru(s.ru(umax ** terms) / dens[j]) * (1.0 + 1e-12)) + 1e-300
        _set(out, j, (s.rd(acc[0] - rem), s.ru(acc[1] + rem)))


@njit(**_J)
def _skew(v, out):
    """[v]x (3, 3, 2) from v (3, 2) (exact)."""
    for i in range(3):
        _set2(out, i, i, (0.0, 0.0))
    _set2(out, 0, 1, _neg(_get(v, 2)))
    _set2(out, 0, 2, _get(v, 1))
    _set2(out, 1, 0, _get(v, 2))
    _set2(out, 1, 2, _neg(_get(v, 0)))
    _set2(out, 2, 0, _neg(_get(v, 1)))
    _set2(out, 2, 1, _get(v, 0))


@njit(**_J)
def _matmul3(a, b, out):
    for i in range(3):
        for j in range(3):
            acc = (0.0, 0.0)
            for k in range(3):
                acc = _add(acc, _mul(_get2(a, i, k), _get2(b, k, j)))
            _set2(out, i, j, acc)


@njit(**_J)
def _series_matrix(k, k2, ca, cb, out):
    """``k ca + k2 cb + I`` (3, 3, 2)."""
    for i in range(3):
        for j in range(3):
            v = _add(_mul(_get2(k, i, j), ca), _mul(_get2(k2, i, j), cb))
            if i == j:
                v = _add(v, (1.0, 1.0))
            _set2(out, i, j, v)


@njit(**_J)
def spatial_pose(y, pose_cols, pose_sign, planar, sp):
    """The spatial pose (6, 2) (position, rotation vector) of the pose box at the head
    of ``y`` (dof or more, 2): a planar pose's columns and signs placed, zeros elsewhere.
    """
    sp[:] = 0.0
    if planar:
        for j in range(3):
            v = (y[j, 0], y[j, 1])
            _set(sp, pose_cols[j], v if pose_sign[j] > 0 else _neg(v))
    else:
        for j in range(6):
            _set(sp, j, (y[j, 0], y[j, 1]))


@njit(**_J)
def rotation(sp, table, dens, coeffs, k, k2, rot):
    """The rotation of the spatial pose ``sp`` (6, 2): Rodrigues coefficients (3, 2),
    ``[r]x``, ``[r]x^2`` and ``R`` (3, 3, 2) into the given arrays.
    """
    _rodrigues(sp[3:6], table, dens, coeffs)
    _skew(sp[3:6], k)
    _matmul3(k, k, k2)
    _series_matrix(k, k2, _get(coeffs, 0), _get(coeffs, 1), rot)


@njit(**_J)
def rotate(rot, b, out):
    """``R b`` (3, 2) for a box ``b`` (3, 2)."""
    for j in range(3):
        acc = (0.0, 0.0)
        for m in range(3):
            acc = _add(acc, _mul(_get2(rot, j, m), _get(b, m)))
        _set(out, j, acc)


# -- horizontal direction ---------------------------------------------------------------
@njit(**_J)
def _unit_part(a, b):
    """``a / sqrt(a^2 + b^2)`` at the float point (a, b), outward rounded."""
    pa = (a, a)
    pb = (b, b)
    return _div(pa, _sqrt(_add(_sqr(pa), _sqr(pb))))


@njit(**_J)
def _extreme(num, other):
    lo = _INF
    hi = -_INF
    zero = min(max(0.0, other[0]), other[1])
    for ia in range(2):
        a = num[ia]
        for ib in range(3):
            b = other[ib] if ib < 2 else zero
            v = _unit_part(a, b)
            lo = s.nmin(lo, v[0])
            hi = s.nmax(hi, v[1])
    return s.nmax(lo, -1.0), s.nmin(hi, 1.0)


@njit(**_J)
def horizontal_direction(dx, dy, xh):
    """Ranges of ``(dx, dy) / |(dx, dy)|`` over the box (the vertex rule of
    :func:`~.interval_residual._horizontal_direction`); the natural extension
    ``dx / xh`` for a box that holds the origin.
    """
    origin = dx[0] <= 0.0 and dx[1] >= 0.0 and dy[0] <= 0.0 and dy[1] >= 0.0
    if origin or _nan(dx) or _nan(dy):
        return _div(dx, xh), _div(dy, xh)
    if _zero(dy):                           # planar robot: u = (sign(dx), 0) exactly
        return (1.0, 1.0) if dx[0] > 0.0 else (-1.0, -1.0), (0.0, 0.0)
    return _extreme(dx, dy), _extreme(dy, dx)


# -- residual ------------------------------------------------------------------------
@njit(cache=True, error_model="numpy", nogil=True)
def _evaluate(y, l0, e, anchors, attachments, area, weight, mass_g, pose_cols, pose_sign,
              eq_rows, planar, table, dens, jacobian, h, jac, jl0, je, jk):
    """Bounds of H, dH/dy, dH/dL0, dH/dE, dH/dkappa into the zeroed outputs
    ``h`` (2, B, N), ``jac`` (2, B, N, N), ``jl0``, ``je``, ``jk`` (2, B, N, n).
    """
    batch = y.shape[0]
    n = l0.shape[1]
    dof = 3 if planar else 6
    npc = pose_cols.shape[0]
    nf = 2 if planar else 3
    nm = 1 if planar else 3
    frows = np.array([0, 2]) if planar else np.array([0, 1, 2])
    mrows = np.array([1]) if planar else np.array([0, 1, 2])
    fz_row = 2 * n + (1 if planar else 2)
    sp = np.zeros((6, 2))
    coeffs = np.empty((3, 2))
    k = np.empty((3, 3, 2))
    k2 = np.empty((3, 3, 2))
    rot = np.empty((3, 3, 2))
    jlm = np.empty((3, 3, 2))
    rb = np.empty((3, 2))
    skrb = np.empty((3, 3, 2))
    drb_dr = np.empty((3, 3, 2))
    dd = np.empty((3, 6, 2))
    drb = np.empty((3, 6, 2))
    f = np.empty((3, 2))
    skf = np.empty((3, 3, 2))
    dfp = np.empty((3, 6, 2))
    eq6 = np.empty((6, 2))
    dm_dpose = np.empty((3, 6, 2))
    df_dpose = np.empty((3, 6, 2))
    cab = np.empty((N_PARTS, 2))
    for b in range(batch):
        spatial_pose(y[b], pose_cols, pose_sign, planar, sp)
        rotation(sp, table, dens, coeffs, k, k2, rot)
        if jacobian:
            _series_matrix(k, k2, _get(coeffs, 1), _get(coeffs, 2), jlm)
        eq6[:] = 0.0
        dm_dpose[:] = 0.0
        df_dpose[:] = 0.0
        for i in range(n):
            fx = (y[b, dof + i, 0], y[b, dof + i, 1])
            fz = (y[b, dof + n + i, 0], y[b, dof + n + i, 1])
            rotate(rot, attachments[i], rb)
            dx = _sub(_add(_get(sp, 0), _get(rb, 0)), _get(anchors[i], 0))
            dy = _sub(_add(_get(sp, 1), _get(rb, 1)), _get(anchors[i], 1))
            dz = _sub(_add(_get(sp, 2), _get(rb, 2)), _get(anchors[i], 2))
            xh = _sqrt(_add(_sqr(dx), _sqr(dy)))
            u0, u1 = horizontal_direction(dx, dy, xh)
            args_l0 = (l0[b, i, 0], l0[b, i, 1])
            args_e = (e[b, i, 0], e[b, i, 1])
            if jacobian:
                enclosure_with_partials(fx, fz, args_l0, args_e, _get(area, i),
                                        _get(weight, i), cab)
            else:
                parts = natural_enclosure(fx, fz, args_l0, args_e, _get(area, i),
                                          _get(weight, i))
                for j in range(N_NATURAL):
                    _set(cab, j, parts[j])
            hx = _sub(_get(cab, 0), xh)
            hz = _sub(_get(cab, 1), dz)
            h[0, b, i], h[1, b, i] = hx
            h[0, b, n + i], h[1, b, n + i] = hz
            for src, dst in ((5, jl0), (7, je), (9, jk)):
                dst[0, b, i, i], dst[1, b, i, i] = _get(cab, src)
                dst[0, b, n + i, i], dst[1, b, n + i, i] = _get(cab, src + 1)
            _set(f, 0, _neg(_mul(fx, u0)))
            _set(f, 1, _neg(_mul(fx, u1)))
            _set(f, 2, _neg(fz))
            _skew(rb, skrb)
            for j in range(3):
                _set(eq6, j, _add(_get(eq6, j), _get(f, j)))
                acc = (0.0, 0.0)
                for m in range(3):
                    acc = _add(acc, _mul(_get2(skrb, j, m), _get(f, m)))
                _set(eq6, 3 + j, _add(_get(eq6, 3 + j), acc))
            if not jacobian:
                continue
            # d(R b)/dr = -[R b]x J_l(r)
            _matmul3(skrb, jlm, drb_dr)
            for j in range(3):
                for m in range(3):
                    _set2(dd, j, m, (1.0, 1.0) if j == m else (0.0, 0.0))
                    _set2(drb, j, m, (0.0, 0.0))
                    v = _neg(_get2(drb_dr, j, m))
                    _set2(dd, j, 3 + m, v)
                    _set2(drb, j, 3 + m, v)
            xh3 = _mul(_sqr(xh), xh)
            p00 = _div(_sqr(dy), xh3)
            p01 = _neg(_div(_mul(dx, dy), xh3))
            p11 = _div(_sqr(dx), xh3)
            _skew(f, skf)
            for p in range(npc):
                c = pose_cols[p]
                d0, d1, d2 = _get2(dd, 0, c), _get2(dd, 1, c), _get2(dd, 2, c)
                rx = _neg(_add(_mul(u0, d0), _mul(u1, d1)))
                jac[0, b, i, p], jac[1, b, i, p] = rx
                jac[0, b, n + i, p], jac[1, b, n + i, p] = _neg(d2)
                du0 = _add(_mul(p00, d0), _mul(p01, d1))
                du1 = _add(_mul(p01, d0), _mul(p11, d1))
                _set2(dfp, 0, p, _neg(_mul(fx, du0)))
                _set2(dfp, 1, p, _neg(_mul(fx, du1)))
                _set2(dfp, 2, p, (0.0, 0.0))
                for j in range(3):
                    _set2(df_dpose, j, p, _add(_get2(df_dpose, j, p), _get2(dfp, j, p)))
            for jm in range(nm):
                mr = mrows[jm]
                for p in range(npc):
                    c = pose_cols[p]
                    a1 = (0.0, 0.0)
                    a2 = (0.0, 0.0)
                    for m in range(3):
                        a1 = _add(a1, _mul(_get2(skrb, mr, m), _get2(dfp, m, p)))
                        a2 = _add(a2, _mul(_get2(skf, mr, m), _get2(drb, m, c)))
                    _set2(dm_dpose, mr, p, _add(_get2(dm_dpose, mr, p), _sub(a1, a2)))
                # d moment / d Fx_i, d Fz_i  (df/dFx = (-u0, -u1, 0), df/dFz = -e_z)
                dmx = _add(_mul(_get2(skrb, mr, 0), _neg(u0)), _mul(_get2(skrb, mr, 1),
                                                                      _neg(u1)))
                r = 2 * n + nf + jm
                jac[0, b, r, dof + i], jac[1, b, r, dof + i] = dmx
                jac[0, b, r, dof + n + i], jac[1, b, r, dof + n + i] = _neg(
                    _get2(skrb, mr, 2))
            for jf in range(nf):
                fr = frows[jf]
                r = 2 * n + jf
                v = _neg(u0) if fr == 0 else (_neg(u1) if fr == 1 else (0.0, 0.0))
                jac[0, b, r, dof + i], jac[1, b, r, dof + i] = v
            jac[0, b, fz_row, dof + n + i] = -1.0
            jac[1, b, fz_row, dof + n + i] = -1.0
            jac[0, b, i, dof + i], jac[1, b, i, dof + i] = _get(cab, N_NATURAL)
            jac[0, b, i, dof + n + i], jac[1, b, i, dof + n + i] = _get(cab, N_NATURAL + 1)
            jac[0, b, n + i, dof + i], jac[1, b, n + i, dof + i] = _get(cab, N_NATURAL + 1)
            jac[0, b, n + i, dof + n + i], jac[1, b, n + i, dof + n + i] = _get(
                cab, N_NATURAL + 2)
        _set(eq6, 2, _sub(_get(eq6, 2), (mass_g[0], mass_g[1])))
        for j in range(eq_rows.shape[0]):
            h[0, b, 2 * n + j], h[1, b, 2 * n + j] = _get(eq6, eq_rows[j])
        if not jacobian:
            continue
        for jf in range(nf):
            for p in range(npc):
                jac[0, b, 2 * n + jf, p], jac[1, b, 2 * n + jf, p] = _get2(df_dpose,
                                                                           frows[jf], p)
        for jm in range(nm):
            for p in range(npc):
                r = 2 * n + nf + jm
                jac[0, b, r, p], jac[1, b, r, p] = _get2(dm_dpose, mrows[jm], p)
        if planar:                                   # theta = -ry: negate those columns
            for p in range(3):
                if pose_sign[p] < 0:
                    for r in range(jac.shape[2]):
                        lo, hi = jac[0, b, r, p], jac[1, b, r, p]
                        jac[0, b, r, p], jac[1, b, r, p] = -hi, -lo


@njit(cache=True, error_model="numpy", nogil=True)
def _rotated(pose, attachments, pose_cols, pose_sign, planar, table, dens, sp, coeffs, k, k2,
             rb):
    batch, n = pose.shape[0], attachments.shape[0]
    rot = np.empty((3, 3, 2))
    for b in range(batch):
        spatial_pose(pose[b], pose_cols, pose_sign, planar, sp[b])
        rotation(sp[b], table, dens, coeffs[b], k[b], k2[b], rot)
        for i in range(n):
            rotate(rot, attachments[i], rb[b, i])


def rotated_bounds(geometry: tuple, pose: np.ndarray) -> tuple[np.ndarray, ...]:
    """Bounds (..., 2) of the spatial pose (B, 6), the Rodrigues coefficients (B, 3),
    ``[r]x`` and ``[r]x^2`` (B, 3, 3) and ``R b_i`` (B, n, 3) over pose boxes ``pose``
    (B, dof, 2) (m, rad; world frame).
    """
    anchors, attachments, _, _, _, cols, sign, _, planar, table, dens = geometry
    batch, n = pose.shape[0], attachments.shape[0]
    sp = np.zeros((batch, 6, 2))
    coeffs = np.empty((batch, 3, 2))
    k = np.empty((batch, 3, 3, 2))
    k2 = np.empty((batch, 3, 3, 2))
    rb = np.empty((batch, n, 3, 2))
    _rotated(pose, attachments, cols, sign, planar, table, dens, sp, coeffs, k, k2, rb)
    return sp, coeffs, k, k2, rb


def evaluate_bounds(geometry: tuple, y: np.ndarray, l0: np.ndarray, e: np.ndarray,
                    jacobian: bool) -> tuple[np.ndarray, ...]:
    """Bounds of the interval residual over boxes: ``y`` (B, N, 2) of unknowns,
    ``l0`` (m) and ``e`` (Pa) (B, n, 2), with ``geometry`` the arrays of
    :meth:`~.interval_residual.IntervalResidual.kernel_geometry`. Returns ``h``
    (2, B, N), ``jac`` (2, B, N, N) (zeros without ``jacobian``), ``jac_l0``,
    ``jac_e``, ``jac_k`` (2, B, N, n), element ``[0]`` the lower bounds.
    """
    batch, size = y.shape[0], y.shape[1]
    n = l0.shape[1]
    h = np.zeros((2, batch, size))
    jac = np.zeros((2, batch, size, size) if jacobian else (2, batch, 0, 0))
    jl0 = np.zeros((2, batch, size, n))
    je = np.zeros((2, batch, size, n))
    jk = np.zeros((2, batch, size, n))
    _evaluate(y, l0, e, *geometry, jacobian, h, jac, jl0, je, jk)
    return h, jac, jl0, je, jk
