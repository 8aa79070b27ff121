"""Compiled interval cable (numba): :mod:`~cdpr_accuracy.certify.interval_cable`'s
enclosures per cable and box, in the scalar interval arithmetic of
:mod:`~cdpr_accuracy.certify.interval.scalar` (docs/method.md §2, §11).

The formulas and the order of the operations are those of the numpy functions, so the
enclosures are bit-identical to theirs in round-to-nearest (and valid in every mode).
Inputs are bounds of boxes of forces ``Fx, Fz`` (N), rest lengths ``L0`` (m) and moduli
``E`` (Pa), per batch element and cable; ``area`` (m^2) and ``w`` (N/m) per cable.
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit

from ..model import kernel_cache
from .interval import scalar as s
from .interval.pairs import add as _add
from .interval.pairs import div as _div
from .interval.pairs import hull as _hull
from .interval.pairs import meet as _meet
from .interval.pairs import mul as _mul
from .interval.pairs import neg as _neg
from .interval.pairs import point as _p
from .interval.pairs import sqr as _sqr
from .interval.pairs import sqrt as _sqrt
from .interval.pairs import sub as _sub

kernel_cache.refresh()   # before any kernel is loaded (stale callee caches)

__all__ = ["N_NATURAL", "N_PARTS", "cache_directories", "cable_with_partials",
           "enclosure_with_partials", "means", "natural_enclosure", "second_means"]

_INF = math.inf
_CRIT = 1.0 / np.sqrt(2.0)
_ROOT2 = float(np.sqrt(2.0))
#: natural enclosures: x, z, dx_dfx, dx_dfz, dz_dfz, dx_dl0, dz_dl0, dx_de, dz_de, dx_dk, dz_dk
N_NATURAL = 11
#: with the three tight force partials dx_dfx, dx_dfz, dz_dfz after them
N_PARTS = 14

_J = {"cache": True, "error_model": "numpy"}


@njit(**_J)
def _clip(x):
    return min(max(x, -1e300), 1e300) if x == x else x


@njit(**_J)
def _phi1(t):
    return _div(t, _sqrt(_add(_sqr(t), _p(1.0))))


@njit(**_J)
def _phi3(t):
    u = _add(_sqr(t), _p(1.0))
    return _div(t, _mul(u, _sqrt(u)))


@njit(**_J)
def _phi4_abs(t):
    u = _add(_sqr(t), _p(1.0))
    return _div(_sqr(t), _mul(u, _sqrt(u)))


@njit(**_J)
def means(a, b, d):
    """interval_means: enclosures of the five means over [b, a]."""
    tl = _clip(b[0])
    th = _clip(a[1])
    t_all = (s.nmin(tl, th), s.nmax(tl, th))
    u_all = _add(_sqr(t_all), _p(1.0))
    sa = _sqrt(_add(_sqr(a), _p(1.0)))
    sb = _sqrt(_add(_sqr(b), _p(1.0)))
    r0 = _div(_p(1.0), _sqrt(u_all))
    if tl != tl or th != th:
        r1 = (-_INF, _INF)
    else:
        r1 = (_phi1(_p(min(tl, th)))[0], _phi1(_p(max(tl, th)))[1])
    r2 = _div(_p(1.0), _mul(u_all, _sqrt(u_all)))
    c3 = _div(_p(2.0), _mul(_p(3.0), _sqrt(_p(3.0))))
    r3 = _hull(_phi3(_p(tl)), _phi3(_p(th)))
    has_max = (tl <= _CRIT * (1 + 1e-12)) and (th >= _CRIT * (1 - 1e-12))
    has_min = (tl <= -_CRIT * (1 - 1e-12)) and (th >= -_CRIT * (1 + 1e-12))
    r3 = (s.nmin(r3[0], -c3[1]) if has_min else r3[0],
          s.nmax(r3[1], c3[1]) if has_max else r3[1])
    c4 = c3
    if tl <= 0 and th >= 0:
        m_lo = 0.0
    else:
        m_lo = s.nmin(abs(tl), abs(th))
    m_hi = s.nmax(abs(tl), abs(th))
    r4 = _hull(_phi4_abs(_p(m_lo)), _phi4_abs(_p(m_hi)))
    has4 = (m_lo <= _ROOT2 * (1 + 1e-12)) and (m_hi >= _ROOT2 * (1 - 1e-12))
    r4 = (r4[0], s.nmax(r4[1], c4[1]) if has4 else r4[1])
    # closed forms
    if a[1] <= 0.0:
        p, q, sp, sq = _neg(b), _neg(a), sb, sa
    else:
        p, q, sp, sq = a, b, sa, sb
    k = _add(_p(1.0), _div(_add(p, q), _add(sp, sq)))
    qq = _add(q, sq)
    if a[1] > 0.0 and b[0] < 0.0:
        m0c = _div(_sub(s.iasinh(a[0], a[1]), s.iasinh(b[0], b[1])), d)
    else:
        psi = _div(_mul(d, k), qq)
        m0c = _mul(_div(k, qq), s.ilog1p_over_x(psi[0], psi[1]))
    if b[0] > 0.0 or a[1] < 0.0:
        m2c = _div(_add(a, b), _mul(_mul(_add(_mul(a, sb), _mul(b, sa)), sa), sb))
    else:
        m2c = _div(_sub(_div(a, sa), _div(b, sb)), d)
    m0 = _meet(m0c, r0)
    m2 = _meet(m2c, r2)
    m4 = _meet(_sub(m0, m2), r4)
    m1 = _meet(_div(_add(a, b), _add(sa, sb)), r1)
    m3 = _meet(_div(_add(a, b), _mul(_mul(_add(sa, sb), sa), sb)), r3)
    return m0, m1, m2, m3, m4


@njit(**_J)
def natural_enclosure(fx, fz, l0, e, area, w):
    """interval_cable: the N_NATURAL enclosures, a tuple of (lo, hi)."""
    c = _div(_p(1.0), _mul(e, area))
    wl = _mul(w, l0)
    a = _div(fz, fx)
    b = _div(_sub(fz, wl), fx)
    d = _div(wl, fx)
    m0, m1, m2, m3, m4 = means(a, b, d)
    half_wl = _mul(_p(0.5), wl)
    x = _mul(l0, _add(_mul(fx, c), m0))
    z = _mul(l0, _add(_mul(_sub(fz, half_wl), c), m1))
    lf = _div(l0, fx)
    vz_a = _sub(fz, wl)
    k = _add(c, _div(_p(1.0), _sqrt(_add(_sqr(fx), _sqr(vz_a)))))
    dc_de = _neg(_div(c, e))
    l0c = _mul(l0, c)
    parts = (x, z, _add(l0c, _mul(lf, m4)), _neg(_mul(lf, m3)), _add(l0c, _mul(lf, m2)),
             _mul(fx, k), _mul(vz_a, k), _mul(_mul(fx, l0), dc_de),
             _mul(_mul(_sub(fz, half_wl), l0), dc_de),
             _div(_mul(l0, fx), area), _div(_mul(l0, _sub(fz, half_wl)), area))
    if not (fx[0] > 0.0):
        ent = (-_INF, _INF)
        return (ent, ent, ent, ent, ent, ent, ent, ent, ent, ent, ent)
    return parts


@njit(**_J)
def _store(parts, out):
    for j in range(N_NATURAL):
        out[j, 0], out[j, 1] = parts[j]


@njit(**_J)
def _phis(x):
    x2 = _sqr(x)
    u = _add(x2, _p(1.0))
    inv_s5 = _div(_p(1.0), _mul(_sqr(u), _sqrt(u)))
    return (_mul(x2, inv_s5), _mul(_mul(x, _sub(_p(2.0), x2)), inv_s5),
            _mul(_sub(_p(1.0), _mul(_p(2.0), x2)), inv_s5), _mul(x, inv_s5))


@njit(**_J)
def _antiderivatives(x):
    x2 = _sqr(x)
    u = _add(x2, _p(1.0))
    s3 = _mul(u, _sqrt(u))
    return (_div(_mul(x2, x), _mul(_p(3.0), s3)), _div(x2, s3), _div(x, s3),
            _neg(_div(_p(1.0), _mul(_p(3.0), s3))))


@njit(**_J)
def second_means(a, b, d):
    """second_derivative_means with its ranges (and ``d``): the four means over [b, a]
    and the four ranges over the hull of [b, a], two tuples of (lo, hi).
    """
    tl = _clip(b[0])
    th = _clip(a[1])
    t = (s.nmin(tl, th), s.nmax(tl, th))
    ranges = _phis(t)
    t2 = _sqr(t)
    u = _add(t2, _p(1.0))
    inv_s9 = _div(_p(1.0), _mul(_sqr(_sqr(u)), _sqrt(u)))
    t3 = _mul(t2, t)
    t2s = _sqr(t2)
    second = (
        _mul(_add(_sub(_mul(_p(12.0), t2s), _mul(_p(21.0), t2)), _p(2.0)), inv_s9),
        _mul(_sub(_add(_mul(_mul(_p(-6.0), t3), t2), _mul(_p(63.0), t3)),
                  _mul(_p(36.0), t)), inv_s9),
        _mul(_sub(_add(_mul(_p(-24.0), t2s), _mul(_p(72.0), t2)), _p(9.0)), inv_s9),
        _mul(_sub(_mul(_p(20.0), t3), _mul(_p(15.0), t)), inv_s9),
    )
    c = _mul(_add(a, b), _p(0.5))
    rem = _div(_sqr(_sub(a, b)), _p(24.0))
    at_c = _phis(c)
    f_a = _antiderivatives(a)
    f_b = _antiderivatives(b)
    return ((_mid_rule(ranges[0], at_c[0], second[0], rem, _div(_sub(f_a[0], f_b[0]), d)),
             _mid_rule(ranges[1], at_c[1], second[1], rem, _div(_sub(f_a[1], f_b[1]), d)),
             _mid_rule(ranges[2], at_c[2], second[2], rem, _div(_sub(f_a[2], f_b[2]), d)),
             _mid_rule(ranges[3], at_c[3], second[3], rem, _div(_sub(f_a[3], f_b[3]), d))),
            ranges)


@njit(**_J)
def _mid_rule(rg, at_c, d2, rem, divided):
    both = _meet(rg, _add(at_c, _mul(d2, rem)))
    if both[0] != both[0] or both[1] != both[1]:
        both = rg
    tight = _meet(both, divided)
    if tight[0] != tight[0] or tight[1] != tight[1]:
        return both
    return tight


@njit(**_J)
def enclosure_with_partials(fx, fz, l0, e, area, w, out):
    """interval_cable_with_partials into ``out`` (N_PARTS, 2): the natural enclosure
    of the box, then the tight force partials.
    """
    nat = natural_enclosure(fx, fz, l0, e, area, w)
    _store(nat, out)
    mfx, mfz = _p(s.imid(fx[0], fx[1])), _p(s.imid(fz[0], fz[1]))
    ml0, me = _p(s.imid(l0[0], l0[1])), _p(s.imid(e[0], e[1]))
    mids = natural_enclosure(mfx, mfz, ml0, me, area, w)
    centre = (mids[2], mids[3], mids[4])
    c = _div(_p(1.0), _mul(e, area))
    wl = _mul(w, l0)
    a = _div(fz, fx)
    b = _div(_sub(fz, wl), fx)
    q2, q21, q12, q1 = second_means(a, b, _div(wl, fx))[0]
    k = _div(l0, _sqr(fx))
    d_fx = (_mul(_mul(_p(-3.0), k), q2), _mul(k, q21), _neg(_mul(k, q12)))
    d_fz = (_mul(k, q21), _neg(_mul(k, q12)), _mul(_mul(_p(-3.0), k), q1))
    va = _sub(fz, wl)
    ta2 = _add(_sqr(fx), _sqr(va))
    ta3 = _mul(ta2, _sqrt(ta2))
    d_l0 = (_add(c, _div(_sqr(va), ta3)), _div(_neg(_mul(fx, va)), ta3),
            _add(c, _div(_sqr(fx), ta3)))
    dc_de = _neg(_div(c, e))
    d_e = _mul(l0, dc_de)
    dfx, dfz, dl0, de = _sub(fx, mfx), _sub(fz, mfz), _sub(l0, ml0), _sub(e, me)
    for j in range(3):
        mv = _add(_add(_add(centre[j], _mul(d_fx[j], dfx)), _mul(d_fz[j], dfz)),
                  _mul(d_l0[j], dl0))
        if j != 1:
            mv = _add(mv, _mul(d_e, de))
        nj = nat[2 + j]
        inter = _meet(nj, mv)
        lo = nj[0] if inter[0] != inter[0] else inter[0]
        hi = nj[1] if inter[1] != inter[1] else inter[1]
        out[N_NATURAL + j, 0], out[N_NATURAL + j, 1] = lo, hi


@njit(cache=True, error_model="numpy", nogil=True)
def _batch(fx, fz, l0, e, area, w, partials, out):
    bsz, n = fx.shape[0], fx.shape[1]
    for b in range(bsz):
        for i in range(n):
            args = ((fx[b, i, 0], fx[b, i, 1]), (fz[b, i, 0], fz[b, i, 1]),
                    (l0[b, i, 0], l0[b, i, 1]), (e[b, i, 0], e[b, i, 1]),
                    (area[i, 0], area[i, 1]), (w[i, 0], w[i, 1]))
            if partials:
                enclosure_with_partials(args[0], args[1], args[2], args[3], args[4], args[5],
                               out[b, i])
            else:
                _store(natural_enclosure(args[0], args[1], args[2], args[3], args[4], args[5]),
                       out[b, i])


def cache_directories() -> set[str]:
    """Where numba caches the compiled kernels of the package (in the source tree when
    it is writable, else the user cache directory).
    """
    from ..kinematics import compiled

    return {str(_batch._cache._cache_path)} | compiled.cache_directories()


def cable_with_partials(fx, fz, l0, e, area, w, partials: bool = True) -> np.ndarray:
    """Bounds (B, n, N_PARTS, 2) (or N_NATURAL without ``partials``) of the interval
    cable over boxes ``fx, fz, l0, e`` (IntervalArrays (B, n)) with ``area``, ``w``
    (IntervalArrays (n,)); rows in :class:`~.interval_cable.IntervalCable` order.
    """
    bsz, n = fx.shape
    out = np.empty((bsz, n, N_PARTS if partials else N_NATURAL, 2))
    _batch(fx.pairs(), fz.pairs(), l0.pairs(), e.pairs(), area.pairs(), w.pairs(),
           partials, out)
    return out
