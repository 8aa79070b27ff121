"""Compiled parts of the slope Hessian (numba): the cable block of
:func:`~.slope_hessian.planar_slope_hessian` / ``spatial_slope_hessian`` and the row
rotation of the rotated residual with its direct entries (docs/method.md §7.4, §7.5,
§12).

The formulas are those of :mod:`~.slope_hessian` (the Irvine cable's exact second
derivatives in ``(Fx_i, t_i, kappa_i, L0_i)``), per box and cable in the pair interval
arithmetic of :mod:`~.interval.pairs`; the rotation uses its zero-exact operations, so
entries that are exactly zero stay so. Units: forces N, slopes dimensionless,
compliances 1/Pa, rest lengths m.
"""

from __future__ import annotations

import numpy as np
from numba import njit

from ..model import kernel_cache
from .compiled_cable import means, second_means
from .interval.pairs import add, div, meet, mul, neg, point, sqr, sqrt, sub, zadd, zmul

kernel_cache.refresh()   # before any kernel is loaded (stale callee caches)

__all__ = ["cable_block", "rotate_and_meet"]

_J = {"cache": True, "error_model": "numpy"}


@njit(**_J)
def _get(x, b, i):
    return x[b, i, 0], x[b, i, 1]


@njit(**_J)
def _put(lo, hi, b, r, i, j, v, accumulate):
    """Entry (r, i, j) and its transpose := v (or += v)."""
    if accumulate:
        v = add((lo[b, r, i, j], hi[b, r, i, j]), v)
    lo[b, r, i, j], hi[b, r, i, j] = v
    lo[b, r, j, i], hi[b, r, j, i] = v


@njit(**_J)
def _sag(lo, hi, b, row, cf, ct, cl, fx, l0, w, wl, wl2_fx2, dphi_b, mean_dphi,
         mean_ddphi, range_ddphi):
    """The sag part of one cable row (x or z), see ``slope_hessian._cable_block``."""
    _put(lo, hi, b, row, cf, cf, neg(mul(div(wl2_fx2, fx), dphi_b)), False)
    natural = mul(div(l0, fx), sub(mean_dphi, dphi_b))
    weighted = mul(mul(wl2_fx2, range_ddphi), point(0.5))
    both = meet(natural, weighted)
    if both[0] != both[0] or both[1] != both[1]:
        both = natural
    _put(lo, hi, b, row, cf, ct, both, False)
    _put(lo, hi, b, row, ct, ct, mul(l0, mean_ddphi), False)
    if cl >= 0:
        _put(lo, hi, b, row, cf, cl, mul(div(wl, sqr(fx)), dphi_b), False)
        _put(lo, hi, b, row, cl, cl, neg(mul(div(w, fx), dphi_b)), False)
        _put(lo, hi, b, row, ct, cl, dphi_b, False)


@njit(cache=True, error_model="numpy", nogil=True)
def _cable_block(fx, t, l0, e, area, w, col_l, col_k, dof, tau, with_tau, lo, hi, direct):
    batch, n = fx.shape[0], fx.shape[1]
    one = point(1.0)
    for b in range(batch):
        for i in range(n):
            f = _get(fx, b, i)
            tt = _get(t, b, i)
            ll = _get(l0, b, i)
            ee = _get(e, b, i)
            ar = (area[i, 0], area[i, 1])
            ww = (w[i, 0], w[i, 1])
            cf, ct, cl, ck = dof + i, dof + n + i, col_l[i], col_k[i]
            rx, rz = i, n + i
            kap_a = div(div(one, ee), ar)
            wl = mul(ww, ll)
            d = div(wl, f)
            bb = sub(tt, d)
            sb2 = add(sqr(bb), one)
            inv_sb3 = div(one, mul(sb2, sqrt(sb2)))
            mm = means(tt, bb, d)
            qs, rs = second_means(tt, bb, d)
            wl2_fx2 = div(mul(ww, sqr(ll)), sqr(f))
            _sag(lo, hi, b, rx, cf, ct, cl, f, ll, ww, wl, wl2_fx2, neg(mul(bb, inv_sb3)),
                 neg(mm[3]), neg(qs[2]), neg(rs[2]))
            m3 = point(-3.0)
            _sag(lo, hi, b, rz, cf, ct, cl, f, ll, ww, wl, wl2_fx2, inv_sb3, mm[2],
                 mul(m3, qs[3]), mul(m3, rs[3]))
            if with_tau:
                ta = point(tau[b, i])
                dphi_a = mul(sub(ta, bb), inv_sb3)
                direct[b, i, 0] = neg(mul(div(wl2_fx2, f), dphi_a))
                st2 = add(sqr(tt), one)
                st = sqrt(st2)
                phi_at = div(add(one, mul(ta, tt)), st)
                phi_ab = div(add(one, mul(ta, bb)), sqrt(sb2))
                dphi_at = mul(sub(ta, tt), div(one, mul(st2, st)))
                direct[b, i, 4] = add(sub(div(sub(phi_at, phi_ab), ww),
                                          mul(div(ll, f), dphi_a)), mul(mul(ta, ll), kap_a))
                direct[b, i, 5] = mul(div(f, ww), sub(dphi_at, dphi_a))
                if cl >= 0:
                    direct[b, i, 1] = add(mul(div(wl, sqr(f)), dphi_a),
                                          mul(kap_a, add(mul(tt, ta), one)))
                    direct[b, i, 2] = sub(neg(mul(div(ww, f), dphi_a)),
                                          mul(mul(ww, kap_a), ta))
                    direct[b, i, 3] = add(dphi_a, mul(mul(f, kap_a), ta))
            # elastic parts: kappa L0 Fx / A and kappa L0 (Fx t - w L0 / 2) / A
            _put(lo, hi, b, rz, cf, ct, mul(ll, kap_a), True)
            if cl >= 0:
                _put(lo, hi, b, rx, cf, cl, kap_a, True)
                _put(lo, hi, b, rz, cf, cl, mul(tt, kap_a), True)
                _put(lo, hi, b, rz, ct, cl, mul(f, kap_a), True)
                _put(lo, hi, b, rz, cl, cl, neg(mul(ww, kap_a)), True)
            if ck >= 0:
                _put(lo, hi, b, rx, cf, ck, div(ll, ar), False)
                _put(lo, hi, b, rz, cf, ck, div(mul(ll, tt), ar), False)
                _put(lo, hi, b, rz, ct, ck, div(mul(ll, f), ar), False)
            if cl >= 0 and ck >= 0:
                _put(lo, hi, b, rx, cl, ck, div(f, ar), False)
                _put(lo, hi, b, rz, cl, ck, div(sub(mul(f, tt), mul(ww, ll)), ar), False)


@njit(cache=True, error_model="numpy", nogil=True)
def _rotate_and_meet(lo, hi, tau, n, dof, col_l, direct):
    batch, nv = lo.shape[0], lo.shape[2]
    for b in range(batch):
        for i in range(n):
            ta = point(tau[b, i])
            for a in range(nv):
                for c in range(nv):
                    z = (lo[b, n + i, a, c], hi[b, n + i, a, c])
                    v = zadd((lo[b, i, a, c], hi[b, i, a, c]), zmul(z, ta))
                    lo[b, i, a, c], hi[b, i, a, c] = v
            cf, ct, cl = dof + i, dof + n + i, col_l[i]
            entries = ((cf, cf, 0), (cf, cl, 1), (cl, cl, 2), (ct, cl, 3), (cf, ct, 4),
                       (ct, ct, 5))
            for k in range(6):
                if cl < 0 and 1 <= k <= 3:
                    continue
                p, q, j = entries[k]
                cur = (lo[b, i, p, q], hi[b, i, p, q])
                both = meet(cur, (direct[b, i, j, 0], direct[b, i, j, 1]))
                if both[0] != both[0] or both[1] != both[1]:
                    continue
                lo[b, i, p, q], hi[b, i, p, q] = both
                lo[b, i, q, p], hi[b, i, q, p] = both


def cable_block(fx: np.ndarray, t: np.ndarray, l0: np.ndarray, e: np.ndarray,
                area: np.ndarray, w: np.ndarray, col_l: np.ndarray, col_k: np.ndarray,
                dof: int, tau: np.ndarray | None, lo: np.ndarray, hi: np.ndarray
                ) -> np.ndarray:
    """Write the cable block into the Hessian bounds ``lo``, ``hi`` (B, N, V, V) (zeros
    where nothing is written yet): boxes ``fx`` (N), ``t``, ``l0`` (m), ``e`` (Pa) as
    bounds (B, n, 2), ``area`` (m^2), ``w`` (N/m) (n, 2); ``col_l``, ``col_k`` (n,) the
    columns of each cable's rest length and compliance among the parameters (-1 when
    it has none). Returns the direct entries (B, n, 6, 2) of the rotated x rows
    (FxFx, FxL0, L0L0, tL0, Fxt, tt) when ``tau`` (B, n) is given.
    """
    batch, n = fx.shape[0], fx.shape[1]
    direct = np.zeros((batch, n, 6, 2))
    taus = np.zeros((batch, n)) if tau is None else np.ascontiguousarray(tau, dtype=float)
    _cable_block(fx, t, l0, e, area, w, col_l, col_k, dof, taus, tau is not None, lo, hi,
                 direct)
    return direct


def rotate_and_meet(lo: np.ndarray, hi: np.ndarray, tau: np.ndarray, n: int, dof: int,
                    col_l: np.ndarray, direct: np.ndarray) -> None:
    """In place: the x rows ``i`` of the Hessian bounds (B, N, V, V) := row ``i`` plus
    ``tau_i`` (B, n) times row ``n + i`` (the Hessian of the rotated residual), then
    intersected with the ``direct`` entries of :func:`cable_block` where they meet.
    """
    _rotate_and_meet(lo, hi, np.ascontiguousarray(tau, dtype=float), n, dof, col_l, direct)
