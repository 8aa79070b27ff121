"""Compiled Krawczyk operators (numba): one round of the affine branch enclosure of
:func:`~cdpr_accuracy.certify.enclosure.enclose_branch` per box, from the slope
Hessian over the tube to the Krawczyk image (docs/method.md §7.2-§7.5, §12), and the
point Krawczyk image of :func:`~cdpr_accuracy.certify.krawczyk.krawczyk_test` (§7.1).

The same formulas as the numpy round (``_hessian_products``, ``_quadratic_form``,
``e_term`` and the image in :mod:`~.enclosure`), in the same association (``C H`` is
formed before it meets an interval, ``C (H W)`` rather than ``(C H) W``), with
interval products and sums each rounded outward (:mod:`~.interval.pairs`, zero-exact)
instead of numpy's midpoint-radius products with an a-priori bound: the result is an
enclosure of the same quantities, equal up to rounding. The Hessian is visited over
its nonzero entries only (the pattern of the chunk). Dimensionless (the quantities of
the slope coordinates and parameters, see :mod:`~.enclosure`).
"""

from __future__ import annotations

import numpy as np
from numba import njit

from ..model import kernel_cache
from .interval.pairs import neg, pmul, point, zadd, zmul, zsqr, zsub

kernel_cache.refresh()   # before any kernel is loaded (stale callee caches)

__all__ = ["enclosure_terms", "point_krawczyk_image", "sparsity"]

_J = {"cache": True, "error_model": "numpy"}


@njit(**_J)
def _acc3(x, i, j, k, v):
    """``x[i, j, k] += v`` for a bounds array (..., 2)."""
    x[i, j, k, 0], x[i, j, k, 1] = zadd((x[i, j, k, 0], x[i, j, k, 1]), v)


@njit(**_J)
def _acc2(x, i, j, v):
    x[i, j, 0], x[i, j, 1] = zadd((x[i, j, 0], x[i, j, 1]), v)


@njit(**_J)
def _any_nan(x):
    """True when the array ``x`` holds a NaN."""
    for v in x.ravel():
        if v != v:
            return True
    return False


@njit(cache=True, error_model="numpy", nogil=True)
def _terms(hs, triples, pairs, col_a, wptr, widx, act, cnt, cmat, wmat, z, d, h_c, d_c, ch,
           cd_c, cj_c, ej_c, emat, kimg, mout, cdout):
    nb, nn, nv = hs.shape[0], hs.shape[1], hs.shape[2]
    m = wmat.shape[2]
    nt, npair, na = triples.shape[0], pairs.shape[0], col_a.shape[0]
    hw = np.zeros((nn, nv, m, 2))
    chw = np.zeros((nn, nv, m, 2))
    rr = np.zeros((nn, m, m, 2))
    cr = np.zeros((nn, m, m, 2))
    hz = np.zeros((nn, nn, 2))
    chz = np.zeros((nn, nn, 2))
    chp = np.zeros((nn, 2))
    g0 = np.zeros((nn, 2))
    cg = np.zeros((nn, 2))
    djb = np.zeros((nn, nn, 2))
    dbox = np.zeros((nn, m, 2))
    for b in range(nb):
        hw[:] = 0.0
        chw[:] = 0.0
        rr[:] = 0.0
        cr[:] = 0.0
        hz[:] = 0.0
        chz[:] = 0.0
        ab = act[b, :cnt[b]]
        # H W over the nonzero entries (n, a, c) of H and the pattern of W
        for t in range(nt):
            n, a, c = triples[t, 0], triples[t, 1], triples[t, 2]
            h = (hs[b, n, a, c, 0], hs[b, n, a, c, 1])
            for iq in range(wptr[c], wptr[c + 1]):
                q = widx[iq]
                _acc3(hw, n, a, q, pmul(wmat[b, c, q], h))
        # C (H W) over the (k, a) of the pattern; W' (H W); W' C H W
        for t in range(nt):
            k, a = triples[t, 0], triples[t, 1]
            if t > 0 and triples[t - 1, 0] == k and triples[t - 1, 1] == a:
                continue                                  # (k, a) seen (sorted triples)
            for n in range(nn):
                cnk = cmat[b, n, k]
                for q in range(m):
                    _acc3(chw, n, a, q, pmul(cnk, (hw[k, a, q, 0], hw[k, a, q, 1])))
            for ij in range(wptr[a], wptr[a + 1]):
                j = widx[ij]
                waj = wmat[b, a, j]
                for q in range(m):
                    _acc3(rr, k, j, q, pmul(waj, (hw[k, a, q, 0], hw[k, a, q, 1])))
        for ia in range(na):
            a = col_a[ia]
            for ij in range(wptr[a], wptr[a + 1]):
                j = widx[ij]
                waj = wmat[b, a, j]
                for n in range(nn):
                    for q in range(m):
                        _acc3(cr, n, j, q, pmul(waj, (chw[n, a, q, 0], chw[n, a, q, 1])))
        # sum_c H[n, a, c] z_c and sum_c (C H)[n, a, c] z_c over the pairs a, c < N
        for p in range(npair):
            a, c = pairs[p, 0], pairs[p, 1]
            zc = (z[b, c, 0], z[b, c, 1])
            for n in range(nn):
                acc = (0.0, 0.0)
                for k in range(nn):
                    acc = zadd(acc, pmul(cmat[b, n, k], (hs[b, k, a, c, 0], hs[b, k, a, c, 1])))
                chp[n, 0], chp[n, 1] = acc
                _acc2(hz, n, a, zmul((hs[b, n, a, c, 0], hs[b, n, a, c, 1]), zc))
                _acc2(chz, n, a, zmul(acc, zc))
        # g0 = h_c + D_c d + q(R, d); cg = C h_c + C D_c d + q(C R, d) + E(g0)
        for n in range(nn):
            v = (h_c[b, n, 0], h_c[b, n, 1])
            w = (ch[b, n, 0], ch[b, n, 1])
            s1 = _dot_d(d_c[b, n], d, b, ab)
            s2 = _dot_d(cd_c[b, n], d, b, ab)
            g0[n, 0], g0[n, 1] = zadd(zadd(v, s1), _quadratic(rr, n, d, b, ab))
            cg[n, 0], cg[n, 1] = zadd(zadd(w, s2), _quadratic(cr, n, d, b, ab))
        g0c = g0.reshape(nn, 1, 2)
        for n in range(nn):
            cg[n, 0], cg[n, 1] = zadd((cg[n, 0], cg[n, 1]), _e_term(emat, b, n, g0c, 0, d, ab))
        # J(w) - J_c = sum_l (H W)_l d_l + H z; C(q) J and M = I - C(q) J
        for n in range(nn):
            for a in range(nn):
                djb[n, a, 0], djb[n, a, 1] = zadd(_dot_d(hw[n, a], d, b, ab),
                                                  (hz[n, a, 0], hz[n, a, 1]))
        for n in range(nn):
            for a in range(nn):
                s1 = (0.0, 0.0)
                for q in ab:
                    f = zadd((chw[n, a, q, 0], chw[n, a, q, 1]),
                             (ej_c[b, n, a, q, 0], ej_c[b, n, a, q, 1]))
                    s1 = zadd(s1, zmul(f, (d[b, q, 0], d[b, q, 1])))
                v = zadd(zadd((cj_c[b, n, a, 0], cj_c[b, n, a, 1]), s1),
                         (chz[n, a, 0], chz[n, a, 1]))
                cj = zadd(v, _e_term(emat, b, n, djb, a, d, ab))
                mv = zsub((1.0, 1.0) if n == a else (0.0, 0.0), cj)
                mout[b, n, a, 0], mout[b, n, a, 1] = mv
        # D over the box and C(q) D
        for n in range(nn):
            for j in range(m):
                s1 = _dot_d(rr[n, j], d, b, ab)
                s2 = _dot_d(cr[n, j], d, b, ab)
                s3 = (0.0, 0.0)
                s4 = (0.0, 0.0)
                for a in range(nn):
                    za = (z[b, a, 0], z[b, a, 1])
                    s3 = zadd(s3, zmul((hw[n, a, j, 0], hw[n, a, j, 1]), za))
                    s4 = zadd(s4, zmul((chw[n, a, j, 0], chw[n, a, j, 1]), za))
                dbox[n, j, 0], dbox[n, j, 1] = zadd(zadd((d_c[b, n, j, 0], d_c[b, n, j, 1]),
                                                         s1), s3)
                cdout[b, n, j, 0], cdout[b, n, j, 1] = zadd(
                    zadd((cd_c[b, n, j, 0], cd_c[b, n, j, 1]), s2), s4)
        for n in range(nn):
            for j in range(m):
                cdout[b, n, j, 0], cdout[b, n, j, 1] = zadd(
                    (cdout[b, n, j, 0], cdout[b, n, j, 1]), _e_term(emat, b, n, dbox, j, d, ab))
        # the Krawczyk image -cg + M z
        for n in range(nn):
            s1 = neg((cg[n, 0], cg[n, 1]))
            for a in range(nn):
                s1 = zadd(s1, zmul((mout[b, n, a, 0], mout[b, n, a, 1]),
                                   (z[b, a, 0], z[b, a, 1])))
            kimg[b, n, 0], kimg[b, n, 1] = s1
        # the products skipped above have an exact zero factor (an entry of W outside its
        # pattern, a parameter offset (0, 0)): exact zeros unless the other factor is
        # NaN. A NaN in the box's operands or intermediates makes the whole box NaN (its
        # enclosure fails, as a NaN reaching the image made it fail before).
        if (_any_nan(hs[b]) or _any_nan(wmat[b]) or _any_nan(cmat[b]) or _any_nan(z[b])
                or _any_nan(d[b]) or _any_nan(h_c[b]) or _any_nan(d_c[b]) or _any_nan(ch[b])
                or _any_nan(cd_c[b]) or _any_nan(cj_c[b]) or _any_nan(ej_c[b])
                or _any_nan(emat[b]) or _any_nan(hw) or _any_nan(chw) or _any_nan(rr)
                or _any_nan(cr) or _any_nan(hz) or _any_nan(chz) or _any_nan(g0)
                or _any_nan(djb) or _any_nan(dbox)):
            kimg[b] = np.nan
            mout[b] = np.nan
            cdout[b] = np.nan


@njit(**_J)
def _dot_d(row, d, b, ab):
    """``sum_q row[q] d_q`` for bounds ``row`` (m, 2) and the offsets ``d[b]``, ``q`` over
    ``ab`` (the parameters whose offset is not the exact zero).
    """
    acc = (0.0, 0.0)
    for q in ab:
        acc = zadd(acc, zmul((row[q, 0], row[q, 1]), (d[b, q, 0], d[b, q, 1])))
    return acc


@njit(**_J)
def _e_term(emat, b, n, x, col, d, ab):
    """Row ``n``, column ``col`` of ``sum_q (E_q x) d_q`` (``E_q = emat[b, q]`` float
    (N, N), ``x`` (N, C, 2) bounds, ``d`` the parameter offsets, ``q`` over ``ab``):
    ``E_q x`` is formed before it meets ``d_q``, as in the numpy ``e_term``.
    """
    nn = x.shape[0]
    e = (0.0, 0.0)
    for q in ab:
        pr = (0.0, 0.0)
        for k in range(nn):
            pr = zadd(pr, pmul(emat[b, q, n, k], (x[k, col, 0], x[k, col, 1])))
        e = zadd(e, zmul(pr, (d[b, q, 0], d[b, q, 1])))
    return e


@njit(**_J)
def _quadratic(cr, n, d, b, ab):
    """``1/2 sum_jl cr[n, j, q] d_j d_l`` with ``d_j^2`` for the diagonal
    (``_quadratic_form`` of :mod:`~.enclosure`), ``j, l`` over ``ab``.
    """
    half = point(0.5)
    acc = (0.0, 0.0)
    for ij in range(ab.shape[0]):
        j = ab[ij]
        dj = (d[b, j, 0], d[b, j, 1])
        term = zmul(zmul((cr[n, j, j, 0], cr[n, j, j, 1]), zsqr(dj)), half)
        for ik in range(ij + 1, ab.shape[0]):
            k = ab[ik]
            dk = (d[b, k, 0], d[b, k, 1])
            both = zadd((cr[n, j, k, 0], cr[n, j, k, 1]), (cr[n, k, j, 0], cr[n, k, j, 1]))
            term = zadd(term, zmul(zmul(both, half), zmul(dj, dk)))
        acc = zadd(acc, term)
    return acc


def sparsity(wmat: np.ndarray, d, dense: bool = False) -> tuple[np.ndarray, ...]:
    """The patterns :func:`enclosure_terms` visits: the rows of ``W`` (b, V, m) as CSR
    (``wptr`` (V + 1,), ``widx``: the columns nonzero in some box of the chunk), and per
    box the parameters whose offset ``d`` (b, m) is not the exact zero (``act`` (b, m),
    the first ``cnt`` (b,) of each row, ascending). ``dense``: every entry (the loops
    over every index, the reference of the tests).
    """
    nb, nv, m = wmat.shape
    wnz = np.ones((nv, m), bool) if dense else np.any(wmat != 0.0, axis=0)
    wptr = np.concatenate([[0], np.cumsum(wnz.sum(axis=1))]).astype(np.int64)
    widx = np.ascontiguousarray(np.nonzero(wnz)[1], dtype=np.int64)
    live = np.ones((nb, m), bool) if dense else ~((d.lo == 0.0) & (d.hi == 0.0))
    cnt = live.sum(axis=1).astype(np.int64)
    act = np.ascontiguousarray(np.argsort(~live, axis=1, kind="stable"), dtype=np.int64)
    return wptr, widx, act, cnt


def enclosure_terms(hs, precond: np.ndarray, wmat: np.ndarray, z, d, h_c, d_c, ch, cd_c,
                    cj_c, ej_c, emat: np.ndarray, dense: bool = False
                    ) -> tuple[np.ndarray, ...]:
    """One Krawczyk round of the affine enclosure for a chunk of b boxes: the image
    (b, N), ``M = I - C(q) J`` (b, N, N) and ``C(q) D`` (b, N, m) as bounds arrays
    (..., 2), from the interval arrays ``hs`` (the slope Hessian over the tube, (b, N,
    V, V)), ``z`` (b, N), ``d = q - q_c`` (b, m), ``h_c``, ``ch`` (b, N), ``d_c``,
    ``cd_c`` (b, N, m), ``cj_c`` (b, N, N), ``ej_c`` (b, N, N, m) and the float
    matrices ``precond`` (b, N, N), ``wmat`` (b, V, m), ``emat`` (b, m, N, N). The loops
    skip the products with an exact zero factor (:func:`sparsity`; ``dense``: none):
    the result is the same, bit for bit, and a box with a NaN operand is NaN.
    """
    nb, nn = hs.shape[0], hs.shape[1]
    m = wmat.shape[-1]
    nz = np.any((hs.lo != 0.0) | (hs.hi != 0.0), axis=0)                 # (N, V, V)
    triples = np.ascontiguousarray(np.argwhere(nz), dtype=np.int64)      # sorted (n, a, c)
    inner = np.any(nz[:, :nn, :nn], axis=0)
    pairs = np.ascontiguousarray(np.argwhere(inner), dtype=np.int64)
    col_a = np.ascontiguousarray(np.unique(triples[:, 1]), dtype=np.int64)
    kimg = np.empty((nb, nn, 2))
    mout = np.empty((nb, nn, nn, 2))
    cdout = np.empty((nb, nn, m, 2))
    wmat = np.ascontiguousarray(wmat, dtype=float)
    wptr, widx, act, cnt = sparsity(wmat, d, dense)
    _terms(hs.pairs(), triples, pairs, col_a, wptr, widx, act, cnt,
           np.ascontiguousarray(precond, dtype=float),
           wmat, z.pairs(), d.pairs(), h_c.pairs(),
           d_c.pairs(), ch.pairs(), cd_c.pairs(), cj_c.pairs(), ej_c.pairs(),
           np.ascontiguousarray(emat, dtype=float), kimg, mout, cdout)
    return kimg, mout, cdout


@njit(cache=True, error_model="numpy", nogil=True)
def _point_image(cmat, center, box, h_c, jac, jp_l0, dl0, jp_k, dk, kimg):
    nb, nn = center.shape
    npar = dl0.shape[1]
    for b in range(nb):
        for n in range(nn):
            ch = (0.0, 0.0)
            for k in range(nn):
                ch = zadd(ch, pmul(cmat[b, n, k], (h_c[b, k, 0], h_c[b, k, 1])))
            cp = (0.0, 0.0)
            for jp, dp in ((jp_l0, dl0), (jp_k, dk)):
                for j in range(npar):
                    cj = (0.0, 0.0)
                    for k in range(nn):
                        cj = zadd(cj, pmul(cmat[b, n, k], (jp[b, k, j, 0], jp[b, k, j, 1])))
                    cp = zadd(cp, zmul(cj, (dp[b, j, 0], dp[b, j, 1])))
            acc = zsub(zsub(point(center[b, n]), ch), cp)
            for a in range(nn):
                cj = (0.0, 0.0)
                for k in range(nn):
                    cj = zadd(cj, pmul(cmat[b, n, k], (jac[b, k, a, 0], jac[b, k, a, 1])))
                mv = zsub((1.0, 1.0) if n == a else (0.0, 0.0), cj)
                dy = zsub((box[b, a, 0], box[b, a, 1]), point(center[b, a]))
                acc = zadd(acc, zmul(mv, dy))
            kimg[b, n, 0], kimg[b, n, 1] = acc


def point_krawczyk_image(precond: np.ndarray, center: np.ndarray, box, h_c, jac, jp_l0, dl0,
                         jp_k, dk) -> np.ndarray:
    """The point Krawczyk image (B, N, 2) ``c - C H(c, p_m) - (C J_L0) dL0 - (C J_kappa)
    dkappa + (I - C J) (Y - c)`` of :func:`~.krawczyk.krawczyk_test`, with ``C J_p``
    and ``C J`` formed before they meet an interval: float ``precond`` (B, N, N) and
    centres (B, N), interval arrays ``box``, ``h_c`` (B, N), ``jac`` (B, N, N),
    ``jp_l0``, ``jp_k`` (B, N, n) and the parameter offsets ``dl0`` (m), ``dk`` (1/Pa)
    (B, n).
    """
    kimg = np.empty(box.shape + (2,))
    _point_image(np.ascontiguousarray(precond, dtype=float),
                 np.ascontiguousarray(center, dtype=float), box.pairs(), h_c.pairs(),
                 jac.pairs(), jp_l0.pairs(), dl0.pairs(), jp_k.pairs(), dk.pairs(), kimg)
    return kimg
