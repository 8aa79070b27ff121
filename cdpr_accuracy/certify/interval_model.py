"""Rigorous interval extension of the cable model and of the residual ``H``.

The same formulas as :mod:`cdpr_accuracy.model.cable` and
:mod:`cdpr_accuracy.kinematics.residual`, evaluated in outward-rounded interval
arithmetic (:mod:`cdpr_accuracy.certify.interval`) on boxes of unknowns and
parameters. The five means ``M_k`` of the cable model are enclosed twice and the
two enclosures intersected:

- by the closed forms (identities valid for every real point of the box), and
- by the range of the integrand over ``[b, a]`` (mean value theorem), which is
  tight when the interval [b, a] is short: the ideal and elastic limits.

Physical constants are enclosed too: ``A0 = pi d^2 / 4`` with an enclosure of pi,
``w = mu g`` rounded outward, so the enclosures hold for the data as written in
the scenario, not for their floating-point roundings.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ..kinematics.residual import _PLANAR_EQ_ROWS, _PLANAR_POSE_COLS, _PLANAR_POSE_SIGN
from ..model.robot import RobotModel
from .interval import IntervalArray as IA
from .interval import asinh, concatenate, log1p_over_x

__all__ = ["IntervalCable", "interval_cable", "interval_cable_position",
           "interval_cable_with_partials", "interval_means",
           "IntervalResidual", "IntervalResidualEval", "PI", "force_coordinates",
           "force_derivatives", "planar_slope_hessian", "rotate_rows", "slope_coordinates",
           "slope_jacobian",
           "spatial_slope_hessian", "slope_hessian"]

PI = IA(np.pi, np.nextafter(np.pi, np.inf))   # np.pi < pi < next double


def _pt(x) -> IA:
    return IA(np.asarray(x, dtype=float))


def _range_increasing(f, lo: np.ndarray, hi: np.ndarray) -> IA:
    """Range of an increasing function given as an interval function ``f`` over
    [lo, hi] (NaN bounds give the whole real line)."""
    bad = np.isnan(lo) | np.isnan(hi)
    lo2, hi2 = np.where(bad, 0.0, np.minimum(lo, hi)), np.where(bad, 0.0, np.maximum(lo, hi))
    return IA(np.where(bad, -np.inf, f(_pt(lo2)).lo), np.where(bad, np.inf, f(_pt(hi2)).hi))


def _phi1(t: IA) -> IA:
    return t / (t.sqr() + 1.0).sqrt()


def _phi3(t: IA) -> IA:
    u = t.sqr() + 1.0
    return t / (u * u.sqrt())


def _phi4_abs(t: IA) -> IA:
    u = t.sqr() + 1.0
    return t.sqr() / (u * u.sqrt())


def interval_means(a: IA, b: IA, d: IA) -> tuple[IA, IA, IA, IA, IA]:
    """Enclosures of the means over [b, a] of 1/s, t/s, 1/s^3, t/s^3, t^2/s^3.

    ``a``, ``b``, ``d`` enclose ``Fz/Fx``, ``(Fz - w L0)/Fx`` and ``w L0 / Fx``
    (so ``b <= a`` pointwise, ``d >= 0``).
    """
    # [b, a] lies inside [tl, th]; clipping to +-1e300 keeps the ranges below rigorous
    # (the integrands are within one ulp of their limits beyond)
    tl = np.clip(b.lo, -1e300, 1e300)
    th = np.clip(a.hi, -1e300, 1e300)
    t_all = IA(np.minimum(tl, th), np.maximum(tl, th))
    u_all = t_all.sqr() + 1.0
    sa = (a.sqr() + 1.0).sqrt()
    sb = (b.sqr() + 1.0).sqrt()
    # ranges of the integrands over [tl, th]
    r0 = 1.0 / u_all.sqrt()
    r1 = _range_increasing(_phi1, tl, th)
    r2 = 1.0 / (u_all * u_all.sqrt())
    # t/s^3: increasing on |t| <= 1/sqrt(2), max 2/(3 sqrt 3) there
    c3 = 2.0 / (3.0 * _pt(3.0).sqrt())
    e_lo, e_hi = _phi3(_pt(tl)), _phi3(_pt(th))
    r3 = e_lo.hull(e_hi)
    crit = 1.0 / np.sqrt(2.0)
    has_max = (tl <= crit * (1 + 1e-12)) & (th >= crit * (1 - 1e-12))
    has_min = (tl <= -crit * (1 - 1e-12)) & (th >= -crit * (1 + 1e-12))
    r3 = IA(np.where(has_min, np.minimum(r3.lo, (-c3).lo), r3.lo),
            np.where(has_max, np.maximum(r3.hi, c3.hi), r3.hi))
    # t^2/s^3: even, increasing in |t| up to sqrt(2), max 2/3^(3/2)
    c4 = 2.0 / (3.0 * _pt(3.0).sqrt())
    m_lo = np.where((tl <= 0) & (th >= 0), 0.0, np.minimum(np.abs(tl), np.abs(th)))
    m_hi = np.maximum(np.abs(tl), np.abs(th))
    r4 = _phi4_abs(_pt(m_lo)).hull(_phi4_abs(_pt(m_hi)))
    root2 = np.sqrt(2.0)
    has4 = (m_lo <= root2 * (1 + 1e-12)) & (m_hi >= root2 * (1 - 1e-12))
    r4 = IA(r4.lo, np.where(has4, np.maximum(r4.hi, c4.hi), r4.hi))
    # closed forms (identities for every point of the box)
    neg = a.hi <= 0.0
    p = IA(np.where(neg, -b.hi, a.lo), np.where(neg, -b.lo, a.hi))
    q = IA(np.where(neg, -a.hi, b.lo), np.where(neg, -a.lo, b.hi))
    sp = IA(np.where(neg, sb.lo, sa.lo), np.where(neg, sb.hi, sa.hi))
    sq = IA(np.where(neg, sa.lo, sb.lo), np.where(neg, sa.hi, sb.hi))
    k = 1.0 + (p + q) / (sp + sq)
    qq = q + sq
    m0_same = (k / qq) * log1p_over_x(d * k / qq)
    # opposite signs: asinh(a) - asinh(b) adds two terms of one sign (no cancellation),
    # while q + s_q would cancel for q << 0
    m0_cross = (asinh(a) - asinh(b)) / d
    cross = (a.hi > 0.0) & (b.lo < 0.0)
    m0c = IA(np.where(cross, m0_cross.lo, m0_same.lo), np.where(cross, m0_cross.hi, m0_same.hi))
    same = (b.lo > 0.0) | (a.hi < 0.0)
    m2_same = (a + b) / ((a * sb + b * sa) * sa * sb)
    m2_cross = (a / sa - b / sb) / d
    m2c = IA(np.where(same, m2_same.lo, m2_cross.lo), np.where(same, m2_same.hi, m2_cross.hi))
    m0 = m0c.intersect(r0)
    m2 = m2c.intersect(r2)
    m4 = (m0 - m2).intersect(r4)
    m1 = ((a + b) / (sa + sb)).intersect(r1)
    m3 = ((a + b) / ((sa + sb) * sa * sb)).intersect(r3)
    return m0, m1, m2, m3, m4


@dataclass
class IntervalCable:
    """Interval enclosures of the Irvine model outputs and partials (see CableState)."""

    x: IA
    z: IA
    dx_dfx: IA
    dx_dfz: IA
    dz_dfz: IA
    dx_dl0: IA
    dz_dl0: IA
    dx_de: IA
    dz_de: IA
    dx_dk: IA
    dz_dk: IA


def interval_cable(fx: IA, fz: IA, l0: IA, e: IA, area: IA, w: IA) -> IntervalCable:
    """Enclose x, z and their force partials over boxes (Fx must be > 0 on the box;
    where it is not, the enclosure is the whole real line)."""
    c = 1.0 / (e * area)
    wl = w * l0
    a = fz / fx
    b = (fz - wl) / fx
    d = wl / fx
    m0, m1, m2, m3, m4 = interval_means(a, b, d)
    x = l0 * (fx * c + m0)
    z = l0 * ((fz - 0.5 * wl) * c + m1)
    lf = l0 / fx
    vz_a = fz - wl                                    # vertical force at A
    k = c + 1.0 / (fx.sqr() + vz_a.sqr()).sqrt()      # c + 1/tau_A
    dc_de = -(c / e)
    # derivatives in the compliance kappa = 1/E: H is linear in kappa, so a
    # parameter box in kappa gives the tight mean-value form
    dx_dk = l0 * fx / area
    dz_dk = l0 * (fz - 0.5 * wl) / area
    parts = [x, z, l0 * c + lf * m4, -(lf * m3), l0 * c + lf * m2, fx * k, vz_a * k,
             fx * l0 * dc_de, (fz - 0.5 * wl) * l0 * dc_de, dx_dk, dz_dk]
    bad = ~(fx.lo > 0.0)
    if np.any(bad):
        parts = [IA(np.where(bad, -np.inf, v.lo), np.where(bad, np.inf, v.hi)) for v in parts]
    return IntervalCable(*parts)


def interval_cable_position(fx: IA, fz: IA, l0: IA, e: IA, area: IA, w: IA) -> tuple[IA, IA]:
    """Enclosures of the cable-plane coordinates (x, z) of B over boxes, exact (up to
    rounding) where the monotonicity facts of MODEL.md section 1 apply.

    On a box whose Fz range lies entirely below ``w L0 / 2`` (or entirely above),
    every partial derivative of x and z has a constant sign: dx/dFx > 0, dz/dFz > 0,
    dx/dFz = dz/dFx has the sign of ``w L0/2 - Fz``, dx/dL0 > 0, dx/dE < 0, dz/dE has
    the sign of ``w L0/2 - Fz`` and dz/dL0 the sign of ``Fz - w L0`` (known below, and
    above when ``Fz > w L0``). The range is then attained at two vertices, evaluated as
    point boxes; elsewhere (and for L0 when its sign is unknown) the natural enclosure
    of :func:`interval_cable` is used. The result is intersected with it.
    """
    natural = interval_cable(fx, fz, l0, e, area, w)
    shape = np.broadcast_shapes(fx.shape, fz.shape, l0.shape, e.shape)
    fx, fz, l0, e = (v.broadcast_to(shape) for v in (fx, fz, l0, e))
    half_lo = (w * l0.lo * 0.5).lo           # lower bound of w L0 / 2 over the box
    half_hi = (w * l0.hi * 0.5).hi
    below = fz.hi < half_lo
    above = fz.lo > half_hi
    above_wl = fz.lo > (w * l0.hi).hi         # then also Fz - w L0 > 0 everywhere
    one_side = (below | above) & (fx.lo > 0.0)
    if not np.any(one_side):
        return natural.x, natural.z

    def pick(lo_if, v):                       # vertex coordinate: lo where lo_if
        return np.where(lo_if, v.lo, v.hi)

    # x: up in Fx, L0; down in E; in Fz up below, down above
    x_min_pt = [pick(True, fx), pick(below, fz), pick(True, l0), pick(False, e)]
    x_max_pt = [pick(False, fx), pick(~below, fz), pick(False, l0), pick(True, e)]
    # z: up in Fz; in Fx and E up below, down above; in L0 down below, up above w L0
    z_min_pt = [pick(below, fx), pick(True, fz), pick(~below, l0), pick(below, e)]
    z_max_pt = [pick(~below, fx), pick(False, fz), pick(below, l0), pick(~below, e)]
    pts = [np.stack([a, b, c, d]) for a, b, c, d in zip(x_min_pt, x_max_pt, z_min_pt, z_max_pt)]
    safe_fx = np.where(one_side, pts[0], 1.0)
    vert = interval_cable(IA(safe_fx), IA(pts[1]), IA(pts[2]), IA(pts[3]), area, w)
    x_lo, x_hi = vert.x.lo[0], vert.x.hi[1]
    z_lo, z_hi = vert.z.lo[2], vert.z.hi[3]
    z_known = one_side & (below | above_wl)
    x = IA(np.where(one_side, np.maximum(x_lo, natural.x.lo), natural.x.lo),
           np.where(one_side, np.minimum(x_hi, natural.x.hi), natural.x.hi))
    z = IA(np.where(z_known, np.maximum(z_lo, natural.z.lo), natural.z.lo),
           np.where(z_known, np.minimum(z_hi, natural.z.hi), natural.z.hi))
    return x, z


def _horizontal_direction(dx: IA, dy: IA) -> tuple[IA, IA]:
    """Ranges of the horizontal unit vector ``u = (dx, dy) / sqrt(dx^2 + dy^2)``.

    ``u0`` is non-decreasing in ``dx`` (``du0/ddx = dy^2 / r^3``) and, for fixed ``dx``,
    unimodal in ``dy`` with its extremum at ``dy = 0`` (``du0/ddy = -dx dy / r^3``); so
    its range over a box that excludes the origin is the hull of its values at
    ``dx in {lo, hi}``, ``dy in {lo, hi}`` (and ``dy = 0`` when the box contains it),
    each evaluated as a point interval. ``u1`` likewise with the roles exchanged.
    This removes the dependency of ``dx / xh`` (``u0 = +-1`` exactly for a planar
    robot). Boxes containing the origin (vertical cable) give the natural extension.
    """
    def extreme(num: IA, other: IA) -> IA:
        cands_n = [num.lo, num.hi]
        cands_o = [other.lo, other.hi, np.clip(0.0, other.lo, other.hi)]
        lo = np.full(num.shape, np.inf)
        hi = np.full(num.shape, -np.inf)
        for a in cands_n:
            for b in cands_o:
                pa, pb = _pt(a), _pt(b)
                v = pa / (pa.sqr() + pb.sqr()).sqrt()
                lo = np.minimum(lo, v.lo)
                hi = np.maximum(hi, v.hi)
        return IA(np.maximum(lo, -1.0), np.minimum(hi, 1.0))

    origin = (dx.lo <= 0.0) & (dx.hi >= 0.0) & (dy.lo <= 0.0) & (dy.hi >= 0.0)
    bad = origin | dx.is_nan() | dy.is_nan()
    safe_x = IA(np.where(bad, 1.0, dx.lo), np.where(bad, 1.0, dx.hi))
    safe_y = IA(np.where(bad, 0.0, dy.lo), np.where(bad, 0.0, dy.hi))
    u0, u1 = extreme(safe_x, safe_y), extreme(safe_y, safe_x)
    if np.any(bad):
        xh = (dx.sqr() + dy.sqr()).sqrt()
        n0, n1 = dx / xh, dy / xh
        u0 = IA(np.where(bad, n0.lo, u0.lo), np.where(bad, n0.hi, u0.hi))
        u1 = IA(np.where(bad, n1.lo, u1.lo), np.where(bad, n1.hi, u1.hi))
    return u0, u1


def _second_derivative_means(a: IA, b: IA, with_ranges: bool = False):
    """Enclosures of the means over [b, a] of t^2/s^5, t(2 - t^2)/s^5, (1 - 2t^2)/s^5,
    t/s^5 (``s = sqrt(1 + t^2)``); with ``with_ranges`` also the four ranges of these
    functions over the hull of [b, a] (the natural extension), as a second tuple.

    Each is the intersection of the range of the integrand over the hull of [b, a]
    (natural extension) with the midpoint rule and its remainder,
    ``mean_[b,a] phi = phi(c) + phi''(xi) (a - b)^2 / 24`` (``c = (a + b)/2``, ``xi``
    in [b, a]), which is tight when the box of forces is small: the remainder is of
    the order of the squared slope change along the cable. The second derivatives are
    ``P(t) / (1 + t^2)^(9/2)`` with ``P`` = ``12t^4 - 21t^2 + 2``,
    ``-6t^5 + 63t^3 - 36t``, ``-24t^4 + 72t^2 - 9``, ``20t^3 - 15t`` respectively.
    """
    tl = np.clip(b.lo, -1e300, 1e300)
    th = np.clip(a.hi, -1e300, 1e300)
    t = IA(np.minimum(tl, th), np.maximum(tl, th))

    def phis(x: IA):
        x2 = x.sqr()
        u = x2 + 1.0
        inv_s5 = 1.0 / (u.sqr() * u.sqrt())
        return [x2 * inv_s5, x * (2.0 - x2) * inv_s5, (1.0 - 2.0 * x2) * inv_s5, x * inv_s5]

    ranges = phis(t)
    t2 = t.sqr()
    u = t2 + 1.0
    inv_s9 = 1.0 / (u.sqr().sqr() * u.sqrt())
    t3 = t2 * t
    second = [(12.0 * t2.sqr() - 21.0 * t2 + 2.0) * inv_s9,
              (-6.0 * t3 * t2 + 63.0 * t3 - 36.0 * t) * inv_s9,
              (-24.0 * t2.sqr() + 72.0 * t2 - 9.0) * inv_s9,
              (20.0 * t3 - 15.0 * t) * inv_s9]
    c = (a + b) * 0.5
    rem = (a - b).sqr() / 24.0
    out = []
    for rg, at_c, d2 in zip(ranges, phis(c), second):
        mid_rule = at_c + d2 * rem
        both = rg.intersect(mid_rule)
        bad = np.isnan(both.lo) | np.isnan(both.hi)
        out.append(IA(np.where(bad, rg.lo, both.lo), np.where(bad, rg.hi, both.hi)))
    return (tuple(out), tuple(ranges)) if with_ranges else tuple(out)


def interval_cable_with_partials(fx: IA, fz: IA, l0: IA, e: IA, area: IA,
                                 w: IA) -> tuple["IntervalCable", list[IA]]:
    """The natural enclosure of the cable (:func:`interval_cable`) and tight
    enclosures of its force partials ``(dx/dFx, dx/dFz, dz/dFz)`` over a box.

    The partials are the natural extension intersected with the mean-value form
    around the box midpoint, ``J(box) in J(mid) + grad J(box) . (box - mid)``, whose
    second derivatives are the integrals (``V = Fz - w s``, ``T = sqrt(Fx^2 + V^2)``)

        d(x_Fx)/dFx = -3 Fx int V^2/T^5,  d(x_Fx)/dFz = d(x_Fz)/dFx = int V (2Fx^2 - V^2)/T^5,
        d(x_Fz)/dFz = d(z_Fz)/dFx = -Fx int (Fx^2 - 2V^2)/T^5,  d(z_Fz)/dFz = -3 Fx^2 int V/T^5

    (means over t = V/Fx enclosed by the range of the integrand), plus the integrands
    at ``s = L0`` for the L0 derivatives and ``-L0 c / E`` for E. Box and midpoint
    are evaluated in one stacked call.
    """
    shape = np.broadcast_shapes(fx.shape, fz.shape, l0.shape, e.shape)
    boxes = [v.broadcast_to(shape) for v in (fx, fz, l0, e)]
    mids = [IA(v.mid()) for v in boxes]
    both = interval_cable(*[concatenate([bx[None], md[None]], 0) for bx, md in zip(boxes, mids)],
                          area, w)
    natural = IntervalCable(*[getattr(both, f)[0] for f in IntervalCable.__dataclass_fields__])
    centre = [both.dx_dfx[1], both.dx_dfz[1], both.dz_dfz[1]]
    fx, fz, l0, e = boxes
    c = 1.0 / (e * area)
    wl = w * l0
    a = fz / fx
    b = (fz - wl) / fx
    q2, q21, q12, q1 = _second_derivative_means(a, b)
    k = l0 / fx.sqr()
    d_fx = [-3.0 * k * q2, k * q21, -(k * q12)]             # d/dFx of (x_Fx, x_Fz, z_Fz)
    d_fz = [k * q21, -(k * q12), -3.0 * k * q1]             # d/dFz
    va = fz - wl
    ta2 = fx.sqr() + va.sqr()
    ta3 = ta2 * ta2.sqrt()
    d_l0 = [c + va.sqr() / ta3, -(fx * va) / ta3, c + fx.sqr() / ta3]
    dc_de = -(c / e)
    d_e = [l0 * dc_de, None, l0 * dc_de]
    deltas = [fx - mids[0], fz - mids[1], l0 - mids[2], e - mids[3]]
    out = []
    for j, nat in enumerate((natural.dx_dfx, natural.dx_dfz, natural.dz_dfz)):
        mv = centre[j] + d_fx[j] * deltas[0] + d_fz[j] * deltas[1] + d_l0[j] * deltas[2]
        if d_e[j] is not None:
            mv = mv + d_e[j] * deltas[3]
        inter = nat.intersect(mv)
        # an empty intersection can only come from NaN (Fx <= 0): keep the natural one
        out.append(IA(np.where(np.isnan(inter.lo), nat.lo, inter.lo),
                      np.where(np.isnan(inter.hi), nat.hi, inter.hi)))
    return natural, out


# -- rotations and small matrices (vectorised: one interval op per formula) ---------------
_SERIES_TERMS = 14


def _rodrigues_coefficients(u: IA) -> IA:
    """Enclose ``sum_k (-u)^k / (2k + j)!`` for j = 1, 2, 3 (last axis), ``u = |r|^2``:
    sin(t)/t, (1 - cos t)/t^2, (t - sin t)/t^3. Valid (alternating series with
    decreasing terms) for u <= 10; beyond, the result is the whole real line."""
    from math import factorial

    dens = (1, 2, 3)
    uu = u[..., None]
    terms = _SERIES_TERMS

    def coef(kk: int) -> IA:
        c = np.array([1.0 / factorial(2 * kk + j) for j in dens])
        return IA(np.nextafter(c, -np.inf), np.nextafter(c, np.inf))

    acc = coef(terms - 1)
    for kk in range(terms - 2, -1, -1):          # Horner: c_k - u * (...)
        acc = coef(kk) - uu * acc
    umax = np.maximum(np.abs(uu.lo), np.abs(uu.hi))
    with np.errstate(over="ignore", invalid="ignore"):      # umax > 10 is rejected below
        rem = np.stack([umax[..., 0] ** terms / factorial(2 * terms + j) for j in dens], -1)
    rem = rem * (1 + 1e-12) + 1e-300
    bad = ~(umax <= 10.0)
    return IA(np.where(bad, -np.inf, acc.lo - rem), np.where(bad, np.inf, acc.hi + rem))


_SKEW_ENTRIES = {(0, 1): (2, -1), (0, 2): (1, 1), (1, 0): (2, 1),
                 (1, 2): (0, -1), (2, 0): (1, -1), (2, 1): (0, 1)}


def _skew(v: IA) -> IA:
    """Cross-product matrices [v]x (..., 3, 3); exact (only sign changes)."""
    lo = np.zeros(v.shape[:-1] + (3, 3))
    hi = np.zeros_like(lo)
    for (i, j), (k, sgn) in _SKEW_ENTRIES.items():
        if sgn > 0:
            lo[..., i, j], hi[..., i, j] = v.lo[..., k], v.hi[..., k]
        else:
            lo[..., i, j], hi[..., i, j] = -v.hi[..., k], -v.lo[..., k]
    return IA(lo, hi)


def _is_zero(v: IA) -> bool:
    return not (np.any(v.lo) or np.any(v.hi))


def _mm(a: IA, b: IA) -> IA:
    """Batched interval matrix product (..., i, k) @ (..., k, j); terms whose factor
    is exactly zero (frequent: planar robots, skew matrices) are skipped."""
    acc = None
    for k in range(a.shape[-1]):
        ak, bk = a[..., :, k], b[..., k, :]
        if _is_zero(ak) or _is_zero(bk):
            continue
        term = ak[..., :, None] * bk[..., None, :]
        acc = term if acc is None else acc + term
    if acc is None:
        shape = np.broadcast_shapes(a.shape[:-1] + (1,), b.shape[:-2] + (1, b.shape[-1]))
        return IA(np.zeros(shape))
    return acc


def _place(shape, blocks) -> IA:
    """An interval array of zeros with the blocks ``(index, IA)`` placed in it."""
    lo = np.zeros(shape)
    hi = np.zeros(shape)
    for idx, val in blocks:
        lo[idx] = val.lo
        hi[idx] = val.hi
    return IA(lo, hi)


@dataclass
class IntervalResidualEval:
    """Enclosures over a box: ``h`` (B, N), ``jac`` = dH/dy (B, N, N), ``jac_l0`` and
    ``jac_e`` = dH/dL0, dH/dE (B, N, n); ``jac_k`` = dH/dkappa, kappa = 1/E."""

    h: IA
    jac: IA | None
    jac_l0: IA
    jac_e: IA
    jac_k: IA


class IntervalResidual:
    """Interval extension of :class:`~cdpr_accuracy.kinematics.residual.Residual`
    (same layout of unknowns and equations)."""

    def __init__(self, robot: RobotModel):
        self.robot = robot
        self.n = robot.n_cables
        self.dof = robot.dof
        self.size = 2 * self.n + self.dof
        d = np.array([c.diameter for c in robot.cables])
        mu = np.array([c.linear_density for c in robot.cables])
        self.area = PI * _pt(d).sqr() / 4.0
        self.weight = _pt(mu) * float(robot.gravity)
        self.mass_g = _pt(robot.mass) * float(robot.gravity)
        self.anchors = _pt(robot.anchors)
        rad = robot.attachment_radius
        if rad is None or not np.any(rad):
            self.attachments = _pt(robot.attachments)
        else:                      # boxes holding the exact attachment points
            from .interval import round_down, round_up

            b = np.asarray(robot.attachments, dtype=float)
            self.attachments = IA(round_down(b - rad), round_up(b + rad))

    def _spatial_pose(self, pose: IA) -> IA:
        if not self.robot.planar:
            return pose
        lo = np.zeros(pose.shape[:-1] + (6,))
        hi = np.zeros_like(lo)
        for j, (c, sgn) in enumerate(zip(_PLANAR_POSE_COLS, _PLANAR_POSE_SIGN)):
            lo[..., c], hi[..., c] = ((pose.lo[..., j], pose.hi[..., j]) if sgn > 0
                                      else (-pose.hi[..., j], -pose.lo[..., j]))
        return IA(lo, hi)

    def _rotated_attachments(self, pose: IA):
        """Spatial pose, Rodrigues coefficients, [r]x, [r]x^2 and ``R b_i`` (B, n, 3)."""
        sp = self._spatial_pose(pose)
        r = sp[:, 3:6]
        coeffs = _rodrigues_coefficients(r.sqr().sum(axis=-1))          # (B, 3)
        k = _skew(r)                                                    # (B, 3, 3)
        k2 = _mm(k, k)
        rot = k * coeffs[:, 0, None, None] + k2 * coeffs[:, 1, None, None] + np.eye(3)
        rb = (rot[:, None, :, :] * self.attachments[None, :, None, :]).sum(axis=-1)  # (B,n,3)
        return sp, coeffs, k, k2, rb

    def evaluate(self, y: IA, l0: IA, e: IA, jacobian: bool = True) -> IntervalResidualEval:
        """Enclosures of H and its Jacobians over boxes ``y`` (B, N) of unknowns and
        parameter boxes ``l0``, ``e`` (B, n)."""
        with np.errstate(all="ignore"):
            return self._evaluate(y, l0, e, jacobian)

    def _evaluate(self, y: IA, l0: IA, e: IA, jacobian: bool) -> IntervalResidualEval:
        robot, n, dof = self.robot, self.n, self.dof
        batch = y.shape[0]
        pose, fx, fz = y[:, :dof], y[:, dof:dof + n], y[:, dof + n:]
        sp, coeffs, k, k2, rb = self._rotated_attachments(pose)
        eye = np.eye(3)
        delta = sp[:, None, 0:3] + rb - self.anchors[None]
        dx, dy, dz = delta[..., 0], delta[..., 1], delta[..., 2]
        xh = (dx.sqr() + dy.sqr()).sqrt()
        u0, u1 = _horizontal_direction(dx, dy)
        if jacobian:
            cab, partials = interval_cable_with_partials(fx, fz, l0, e, self.area, self.weight)
        else:
            cab, partials = interval_cable(fx, fz, l0, e, self.area, self.weight), None
        f = concatenate([(-(fx * u0))[..., None], (-(fx * u1))[..., None], (-fz)[..., None]], -1)
        force = f.sum(axis=1) - _place((3,), [((2,), self.mass_g)])
        skrb = _skew(rb)                                                # (B, n, 3, 3)
        mom = _mm(skrb, f[..., None])[..., 0].sum(axis=1)
        eq6 = concatenate([force, mom], -1)
        eq = eq6[:, _PLANAR_EQ_ROWS] if robot.planar else eq6
        h = concatenate([cab.x - xh, cab.z - dz, eq], 1)
        nsz = self.size
        idx = np.arange(n)
        b_all = np.arange(batch)[:, None]
        jac_l0 = _place((batch, nsz, n), [((b_all, idx, idx), cab.dx_dl0),
                                          ((b_all, n + idx, idx), cab.dz_dl0)])
        jac_e = _place((batch, nsz, n), [((b_all, idx, idx), cab.dx_de),
                                         ((b_all, n + idx, idx), cab.dz_de)])
        jac_k = _place((batch, nsz, n), [((b_all, idx, idx), cab.dx_dk),
                                         ((b_all, n + idx, idx), cab.dz_dk)])
        if not jacobian:
            return IntervalResidualEval(h, None, jac_l0, jac_e, jac_k)
        dx_dfx, dx_dfz, dz_dfz = partials
        # Only the pose columns and equilibrium rows of this robot are computed (the
        # planar robot uses columns x, z, ry and rows force x, force z, moment y).
        if robot.planar:
            pcols, frows, mrows = _PLANAR_POSE_COLS, np.array([0, 2]), np.array([1])
        else:
            pcols, frows, mrows = np.arange(6), np.arange(3), np.arange(3)
        npc = len(pcols)
        jl = k * coeffs[:, 1, None, None] + k2 * coeffs[:, 2, None, None] + eye
        drb_dr = -_mm(skrb, jl[:, None])                                # (B, n, 3, 3)
        full = concatenate([IA(np.broadcast_to(eye, drb_dr.shape)), drb_dr], -1)  # (B, n, 3, 6)
        dd = full[..., pcols]                                           # (B, n, 3, P)
        rows_x = -(u0[..., None] * dd[..., 0, :] + u1[..., None] * dd[..., 1, :])
        rows_z = -dd[..., 2, :]
        # d u / d(dx, dy) = (I - u u^T) / xh = [[dy^2, -dx dy], [-dx dy, dx^2]] / xh^3:
        # written in dx, dy (not u), so that a planar robot (dy = 0) gets exact zeros
        xh3 = xh.sqr() * xh
        p00 = dy.sqr() / xh3
        p01 = -(dx * dy) / xh3
        p11 = dx.sqr() / xh3
        du0 = p00[..., None] * dd[..., 0, :] + p01[..., None] * dd[..., 1, :]
        du1 = p01[..., None] * dd[..., 0, :] + p11[..., None] * dd[..., 1, :]
        zero_p = IA(np.zeros(du0.shape))
        dfp = -(fx[..., None, None] * concatenate([du0[..., None, :], du1[..., None, :],
                                             zero_p[..., None, :]], -2))  # (B, n, 3, P)
        dfx = concatenate([(-u0)[..., None], (-u1)[..., None], IA(np.zeros(u0.shape + (1,)))], -1)
        drb = concatenate([IA(np.zeros(drb_dr.shape)), drb_dr], -1)[..., pcols]
        sk_m = skrb[..., mrows, :]                                      # (B, n, M, 3)
        dm_dpose = (_mm(sk_m, dfp) - _mm(_skew(f)[..., mrows, :], drb)).sum(axis=1)
        dm_dfx = _mm(sk_m, dfx[..., None])[..., 0]                      # (B, n, M)
        dm_dfz = -sk_m[..., :, 2]                                       # df/dFz = -e_z
        nf, nm = len(frows), len(mrows)
        r0 = 2 * n
        cf = dof + np.arange(n)                      # Fx columns
        cz = dof + n + np.arange(n)                  # Fz columns
        pc = np.arange(npc)[None, None, :]
        fr = np.arange(nf)[None, :, None]
        mr = np.arange(nm)[None, :, None]
        blocks = [
            ((b_all[..., None], idx[None, :, None], pc), rows_x),
            ((b_all[..., None], (n + idx)[None, :, None], pc), rows_z),
            ((b_all, idx, cf), dx_dfx), ((b_all, idx, cz), dx_dfz),
            ((b_all, n + idx, cf), dx_dfz), ((b_all, n + idx, cz), dz_dfz),
            ((slice(None), slice(r0, r0 + nf), slice(0, npc)), dfp.sum(axis=1)[:, frows, :]),
            ((b_all[..., None], r0 + fr, cf[None, None, :]), dfx[..., frows].swapaxes(1, 2)),
            ((slice(None), slice(r0 + nf, r0 + nf + nm), slice(0, npc)), dm_dpose),
            ((b_all[..., None], r0 + nf + mr, cf[None, None, :]), dm_dfx.swapaxes(1, 2)),
            ((b_all[..., None], r0 + nf + mr, cz[None, None, :]), dm_dfz.swapaxes(1, 2)),
        ]
        jac = _place((batch, nsz, nsz), blocks)
        lo, hi = jac.lo.copy(), jac.hi.copy()
        fz_row = r0 + int(np.flatnonzero(frows == 2)[0])                # d force_z / d Fz
        lo[:, fz_row, cz] = -1.0
        hi[:, fz_row, cz] = -1.0
        if robot.planar:
            neg = _PLANAR_POSE_SIGN < 0                                  # theta = -ry
            lo3, hi3 = lo[:, :, 0:3].copy(), hi[:, :, 0:3].copy()
            lo[:, :, 0:3] = np.where(neg, -hi3, lo3)
            hi[:, :, 0:3] = np.where(neg, -lo3, hi3)
        return IntervalResidualEval(h, IA(lo, hi), jac_l0, jac_e, jac_k)


def slope_coordinates(y, dof: int = 3):
    """Unknowns ``(pose, Fx, Fz)`` to the slope coordinates ``v = (pose, Fx, t)``,
    ``t = Fz / Fx`` the slope of the cable at its platform end (float arrays or
    interval boxes, last axis N = dof + 2n; ``Fx > 0`` is the caller's condition;
    ``dof`` 3 for planar robots, 6 for spatial ones)."""
    f = dof + (y.shape[-1] - dof) // 2
    if isinstance(y, IA):
        return concatenate([y[..., :f], y[..., f:] / y[..., dof:f]], -1)
    return np.concatenate([y[..., :f], y[..., f:] / y[..., dof:f]], -1)


def force_coordinates(v, dof: int = 3):
    """Inverse of :func:`slope_coordinates`: ``Fz = Fx t``."""
    f = dof + (v.shape[-1] - dof) // 2
    if isinstance(v, IA):
        return concatenate([v[..., :f], v[..., f:] * v[..., dof:f]], -1)
    return np.concatenate([v[..., :f], v[..., f:] * v[..., dof:f]], -1)


def slope_jacobian(jac, v, dof: int = 3):
    """``dH/dv = dH/dy . dy/dv`` (..., N, N) from ``jac = dH/dy`` and ``v``: the Fx
    columns gain ``t dH/dFz``, the t columns are ``Fx dH/dFz`` (floats or intervals)."""
    f = dof + (v.shape[-1] - dof) // 2
    fx, t = v[..., None, dof:f], v[..., None, f:]
    jf, jz = jac[..., dof:f], jac[..., f:]
    parts = [jac[..., :dof], jf + jz * t, jz * fx]
    if isinstance(jac, IA) or isinstance(v, IA):
        return concatenate(parts, -1)
    return np.concatenate(parts, -1)


def force_derivatives(dv: IA, v: IA, dof: int = 3) -> IA:
    """Derivatives ``dy/ds = dy/dv . dv/ds`` (..., N, K) of the unknowns from those of
    the slope coordinates ``dv`` (..., N, K) over boxes ``v`` (..., N):
    ``dFz = t dFx + Fx dt``."""
    f = dof + (v.shape[-1] - dof) // 2
    fx, t = v[..., dof:f, None], v[..., f:, None]
    return concatenate([dv[..., :f, :], t * dv[..., dof:f, :] + fx * dv[..., f:, :]], -2)


class _HessianBuilder:
    """Interval Hessian tensor (B, N, V, V) under construction (zeros elsewhere)."""

    def __init__(self, batch: int, size: int, nq: int):
        self.batch = batch
        nv = size + nq
        self.lo = np.zeros((batch, size, nv, nv))
        self.hi = np.zeros_like(self.lo)

    def put(self, rows, a, b, val: IA, add: bool = False) -> None:
        """Entries (rows[k], a[k], b[k]) and their transposes := (or +=) val[:, k]."""
        lo, hi = self.lo, self.hi
        val = val.broadcast_to((self.batch, len(rows)))
        if add:
            val = IA(lo[:, rows, a, b], hi[:, rows, a, b]) + val
        for aa, bb in ((a, b), (b, a)):
            lo[:, rows, aa, bb] = val.lo
            hi[:, rows, aa, bb] = val.hi

    def rotate(self, n: int, tau: np.ndarray) -> None:
        """Rows ``i`` (the x equations of the cables) := row ``i + tau_i`` row ``n + i``
        (the z equations), ``tau`` (B, n) floats: the Hessian of ``P H`` (see
        :func:`rotate_rows`)."""
        rot = rotate_rows(IA(self.lo, self.hi), tau, n, 1)
        self.lo, self.hi = rot.lo.copy(), rot.hi.copy()     # writable (intersect)

    def intersect(self, rows, a, b, val: IA) -> None:
        """Entries (rows[k], a[k], b[k]) and their transposes := their intersection
        with ``val[:, k]`` (another enclosure of the same entries; kept as they are
        where the two do not meet)."""
        lo, hi = self.lo, self.hi
        val = val.broadcast_to((self.batch, len(rows)))
        cur = IA(lo[:, rows, a, b], hi[:, rows, a, b])
        both = cur.intersect(val)
        bad = np.isnan(both.lo) | np.isnan(both.hi)
        both = IA(np.where(bad, cur.lo, both.lo), np.where(bad, cur.hi, both.hi))
        for aa, bb in ((a, b), (b, a)):
            lo[:, rows, aa, bb] = both.lo
            hi[:, rows, aa, bb] = both.hi

    def result(self, bad: np.ndarray) -> IA:
        """The tensor, the whole line in the rows ``bad`` (B,) and where NaN."""
        lo, hi = self.lo, self.hi
        lo[bad] = -np.inf
        hi[bad] = np.inf
        return IA(np.where(np.isnan(lo), -np.inf, lo), np.where(np.isnan(hi), np.inf, hi))


def _cable_block(hb: _HessianBuilder, ires: IntervalResidual, fx: IA, t: IA, l0: IA, e: IA,
                 qvars: list[tuple[str, int]], dof: int,
                 tau: np.ndarray | None = None) -> list:
    """The cable equations' second derivatives in ``(Fx_i, t_i, kappa_i, L0_i)`` (exact
    Irvine forms, see :func:`planar_slope_hessian`): rows x_i, z_i of every cable, the
    same for planar (``dof`` 3) and spatial (6) robots.

    With ``tau`` (B, n): also the direct forms of the entries of the rotated rows
    ``x_i + tau_i z_i`` whose sag part is ``phi'(b)`` (``phi = (1 + tau t)/s``,
    ``phi'(b) = (tau - b)/s_b^3``), as ``(rows, a, b, value)`` for
    :meth:`_HessianBuilder.intersect` after :meth:`_HessianBuilder.rotate`: the sum of
    the x and z entries loses their correlation, the direct form keeps it (it is
    small where ``tau`` is near ``b``)."""
    put = hb.put
    n = ires.n
    size = ires.size
    cab = np.arange(n)
    col_fx = dof + cab
    col_t = dof + n + cab
    rows_x, rows_z = cab, n + cab
    w = ires.weight
    area = ires.area
    kap_a = (1.0 / e) / area                                          # kappa / A
    wl = w * l0
    d = wl / fx
    b = t - d
    sb2 = b.sqr() + 1.0
    inv_sb3 = 1.0 / (sb2 * sb2.sqrt())
    _, _, m2, m3, _ = interval_means(t, b, d)
    # means of phi'' over [b, t], and its ranges over the hull of [b, t] (for
    # int_0^1 r phi'' = range / 2): phi_x'' = -(1 - 2t^2)/s^5, phi_z'' = -3 t/s^5
    (_, _, q12, q1), (_, _, r12, r1) = _second_derivative_means(t, b, with_ranges=True)
    qcol = {(kind, c): size + j for j, (kind, c) in enumerate(qvars)}
    l_cab = np.array([c for c in cab if ("L0", c) in qcol], dtype=int)
    k_cab = np.array([c for c in cab if ("E", c) in qcol], dtype=int)
    lk_cab = np.array([c for c in l_cab if c in set(k_cab)], dtype=int)
    col_l = np.array([qcol[("L0", c)] for c in l_cab], dtype=int)
    col_k = np.array([qcol[("E", c)] for c in k_cab], dtype=int)
    wl2_fx2 = w * l0.sqr() / fx.sqr()
    # sag parts: phi = 1/s (x rows), t/s (z rows); phi'(b), means of phi' and phi''
    for rows, dphi_b, mean_dphi, mean_ddphi, range_ddphi in (
            (rows_x, -(b * inv_sb3), -m3, -q12, -r12),
            (rows_z, inv_sb3, m2, -3.0 * q1, -3.0 * r1)):
        put(rows, col_fx, col_fx, -(wl2_fx2 / fx) * dphi_b)
        natural = (l0 / fx) * (mean_dphi - dphi_b)
        weighted = wl2_fx2 * range_ddphi * 0.5
        both = natural.intersect(weighted)
        bad = np.isnan(both.lo) | np.isnan(both.hi)
        put(rows, col_fx, col_t, IA(np.where(bad, natural.lo, both.lo),
                                    np.where(bad, natural.hi, both.hi)))
        put(rows, col_t, col_t, l0 * mean_ddphi)
        if l_cab.size:
            p1 = dphi_b[:, l_cab]
            put(rows[l_cab], col_fx[l_cab], col_l, (wl[:, l_cab] / fx[:, l_cab].sqr()) * p1)
            put(rows[l_cab], col_l, col_l, -(w[l_cab] / fx[:, l_cab]) * p1)
            put(rows[l_cab], col_t[l_cab], col_l, p1)
    direct = []
    if tau is not None:
        # rotated x rows: sag with phi = (1 + tau t)/s, plus the elastic x + tau z parts
        dphi_a = (IA(tau) - b) * inv_sb3
        direct.append((rows_x, col_fx, col_fx, -(wl2_fx2 / fx) * dphi_a))
        if l_cab.size:
            ka = kap_a[:, l_cab]
            tl = tau[:, l_cab]
            da = dphi_a[:, l_cab]
            direct.append((rows_x[l_cab], col_fx[l_cab], col_l,
                           (wl[:, l_cab] / fx[:, l_cab].sqr()) * da
                           + ka * (t[:, l_cab] * tl + 1.0)))
            direct.append((rows_x[l_cab], col_l, col_l,
                           -(w[l_cab] / fx[:, l_cab]) * da - (w[l_cab] * ka) * tl))
            direct.append((rows_x[l_cab], col_t[l_cab], col_l, da + (fx[:, l_cab] * ka) * tl))
    # elastic parts: kappa L0 Fx / A and kappa L0 (Fx t - w L0 / 2) / A
    put(rows_z, col_fx, col_t, l0 * kap_a, add=True)
    if l_cab.size:
        ka = kap_a[:, l_cab]
        put(rows_x[l_cab], col_fx[l_cab], col_l, ka, add=True)
        put(rows_z[l_cab], col_fx[l_cab], col_l, t[:, l_cab] * ka, add=True)
        put(rows_z[l_cab], col_t[l_cab], col_l, fx[:, l_cab] * ka, add=True)
        put(rows_z[l_cab], col_l, col_l, -(w[l_cab] * ka), add=True)
    if k_cab.size:
        ar = area[k_cab]
        put(rows_x[k_cab], col_fx[k_cab], col_k, l0[:, k_cab] / ar)
        put(rows_z[k_cab], col_fx[k_cab], col_k, l0[:, k_cab] * t[:, k_cab] / ar)
        put(rows_z[k_cab], col_t[k_cab], col_k, l0[:, k_cab] * fx[:, k_cab] / ar)
    if lk_cab.size:
        ar = area[lk_cab]
        cl = np.array([qcol[("L0", c)] for c in lk_cab], dtype=int)
        ck = np.array([qcol[("E", c)] for c in lk_cab], dtype=int)
        put(rows_x[lk_cab], cl, ck, fx[:, lk_cab] / ar)
        put(rows_z[lk_cab], cl, ck, (fx[:, lk_cab] * t[:, lk_cab] - w[lk_cab] * l0[:, lk_cab]) / ar)
    return direct


def _finish(hb: _HessianBuilder, n: int, tau: np.ndarray | None, direct: list,
            bad: np.ndarray) -> IA:
    """The builder's tensor, with the x rows rotated by ``tau`` (and the direct forms
    of :func:`_cable_block` intersected in) when given."""
    if tau is not None:
        hb.rotate(n, tau)
        for rows, a, b, val in direct:
            hb.intersect(rows, a, b, val)
    return hb.result(bad)


def planar_slope_hessian(ires: IntervalResidual, v: IA, l0: IA, e: IA,
                         qvars: list[tuple[str, int]],
                         tau: np.ndarray | None = None) -> IA | None:
    """Enclosure over boxes of the Hessian tensor ``d2 G_i / dw_a dw_b`` (B, N, V, V)
    of a planar robot's residual ``G(v, q) = H(pose, Fx, Fx t; q)`` in the slope
    coordinates ``v = (x, z, theta, Fx_1..n, t_1..n)`` (:func:`slope_coordinates`)
    and the uncertain parameters: ``w = (v, q)``, V = N + len(qvars), ``q`` given as
    ``(kind, cable)`` with ``"E"`` entering as the compliance ``kappa = 1/E`` and
    ``"L0"`` as the rest length. None for spatial robots.

    Why these coordinates: along a solution branch a cable's force mostly changes in
    magnitude at a fixed direction, and the chord of a light cable depends on the
    force mainly through its direction. In ``(Fx, Fz)`` that dependence is a strongly
    curved function whose interval Hessian, multiplied by the force variation squared
    and by the cable stiffness in the preconditioned contraction, dominates the
    remainder; in ``(Fx, t)`` it depends on ``t`` alone, which barely moves.

    With ``d = w L0 / Fx``, ``b = t - d``, ``phi_x = 1/s``, ``phi_z = t/s``
    (``s = sqrt(1 + t^2)``) and ``P = (Fx/w) (Phi(t) - Phi(b))`` (``Phi' = phi``) the
    sag part of the x (z) equation, the Irvine model gives exactly::

        P_FxFx = -(w L0^2 / Fx^3) phi'(b)   P_FxL0 = (w L0 / Fx^2) phi'(b)
        P_L0L0 = -(w / Fx) phi'(b)          P_tL0 = phi'(b)
        P_tFx = (L0/Fx) (mean_[b,t] phi' - phi'(b)) = (w L0^2/Fx^2) int_0^1 r phi''(t - d r) dr
        P_tt = L0 mean_[b,t] phi''

    (``phi_x' = -t/s^3``, ``phi_x'' = (2t^2 - 1)/s^5``, ``phi_z' = 1/s^3``,
    ``phi_z'' = -3t/s^5``), plus the elastic parts ``kappa L0 Fx / A`` and
    ``kappa L0 (Fx t - w L0/2) / A``, bilinear in their variables. Geometry
    (``rb = R(theta) b``, ``drb/dtheta = (-rb_z, rb_x)``, ``sigma_i`` the sign of
    ``dx_i``, constant on the box or the result is the whole line there): the
    x-equation has ``d2/dtheta2 = sigma rb_x``, the z-equation ``rb_z``; the moment
    ``M_i = Fx (rb_x t - sigma rb_z)`` has ``M_thth = -M_i``,
    ``M_thFx = -(sigma rb_x + t rb_z)``, ``M_tht = -Fx rb_z``, ``M_Fxt = rb_x``; the
    vertical force ``-sum Fx t`` has ``-1`` in (Fx, t); the horizontal one is linear.
    """
    robot = ires.robot
    if not robot.planar:
        return None
    n = ires.n
    hb = _HessianBuilder(v.shape[0], ires.size, len(qvars))
    put = hb.put
    batch = hb.batch
    cab = np.arange(n)
    rb = ires._rotated_attachments(v[:, 0:3])[-1]
    rbx, rbz = rb[..., 0], rb[..., 2]                                 # (B, n)
    dx = v[:, 0:1] + rbx - ires.anchors[None, :, 0]
    sigma = np.where(dx.lo > 0.0, 1.0, np.where(dx.hi < 0.0, -1.0, np.nan))
    fx = v[:, 3:3 + n]
    t = v[:, 3 + n:3 + 2 * n]
    col_fx = 3 + cab
    col_t = 3 + n + cab
    rows_x = cab
    direct = _cable_block(hb, ires, fx, t, l0, e, qvars, 3, tau)
    # geometry
    two = np.full(n, 2)
    put(rows_x, two, two, rbx * sigma)
    put(n + cab, two, two, rbz)
    fz_row, mom = 2 * n + 1, 2 * n + 2
    mom_rows = np.full(n, mom)
    put(mom_rows, two, col_fx, -(rbx * sigma + t * rbz))
    put(mom_rows, two, col_t, -(fx * rbz))
    put(mom_rows, col_fx, col_t, rbx)
    put(np.full(n, fz_row), col_fx, col_t, IA(np.full((batch, n), -1.0)))
    m_sum = (fx * (rbx * t - rbz * sigma)).sum(axis=1)
    put(np.array([mom]), np.array([2]), np.array([2]), -m_sum[:, None])
    # a cable whose dx straddles 0 (vertical) has no constant sigma: whole line
    bad = np.any(np.isnan(sigma), axis=1) | ~np.all(fx.lo > 0.0, axis=1)
    return _finish(hb, n, tau, direct, bad)


def _cross(a: IA, b: IA) -> IA:
    """Cross products over the last axis (3) of interval arrays (broadcasting)."""
    return concatenate([(a[..., 1] * b[..., 2] - a[..., 2] * b[..., 1])[..., None],
                        (a[..., 2] * b[..., 0] - a[..., 0] * b[..., 2])[..., None],
                        (a[..., 0] * b[..., 1] - a[..., 1] * b[..., 0])[..., None]], -1)


def _stack_last(parts: list) -> IA:
    return concatenate([p[..., None] for p in parts], -1)


def spatial_slope_hessian(ires: IntervalResidual, v: IA, l0: IA, e: IA,
                          qvars: list[tuple[str, int]],
                          tau: np.ndarray | None = None) -> IA:
    """Enclosure over boxes of the Hessian tensor (B, N, V, V) of a spatial robot's
    residual ``G(v, q) = H(pose, Fx, Fx t; q)`` in the slope coordinates ``v = (p,
    r, Fx_1..n, t_1..n)`` (position p, rotation vector r) and the uncertain
    parameters (``w = (v, q)`` as in :func:`planar_slope_hessian`).

    The cable rows' parts in ``(Fx_i, t_i, kappa_i, L0_i)`` are the planar ones (the
    cable equations live in the cable's vertical plane). The geometry, with
    ``delta_i = p + R(r) b_i - a_i``, ``xh_i = |(dx, dy)|``, ``u_i = (dx, dy)/xh_i``:
    the x rows ``-xh_i(delta_i(pose))``, the z rows ``-dz_i``, the force rows
    ``-sum Fx_i (u_i, t_i)``, the moment rows ``-sum Fx_i (R b_i) x (u_i, t_i)``, by the
    chain rule with the exact derivatives of ``xh`` and ``u`` in ``delta`` and
    ``d(R b)/dr`` of the residual's Jacobian. The second derivatives of ``R(r) b``
    come from the exponential series: the quadratic term gives the constant
    ``(e_j (e_k . b) + e_k (e_j . b))/2 - delta_jk b``, and the terms of degree >= 3
    are bounded by ``|b| (exp(rho) - 1)`` per component for ``|r| <= rho`` (each
    degree-n term has second derivatives of norm at most ``rho^(n-2) |b| / (n-2)!``).
    A box with a vertical cable (``xh`` reaching 0) or ``Fx <= 0`` gets the whole line.
    """
    from .interval import expm1

    n = ires.n
    size = ires.size
    hb = _HessianBuilder(v.shape[0], size, len(qvars))
    put = hb.put
    batch = hb.batch
    cab = np.arange(n)
    fx = v[:, 6:6 + n]
    t = v[:, 6 + n:6 + 2 * n]
    direct = _cable_block(hb, ires, fx, t, l0, e, qvars, 6, tau)
    # rotation: R b (B, n, 3), its first derivatives (B, n, 3 comp, 3 r)
    sp, coeffs, k, k2, rb = ires._rotated_attachments(v[:, 0:6])
    jl = k * coeffs[:, 1, None, None] + k2 * coeffs[:, 2, None, None] + np.eye(3)
    drb_dr = -_mm(_skew(rb), jl[:, None])                           # (B, n, 3, 3)
    # second derivatives of R b: (B, n, 3 comp, 3, 3)
    b = ires.attachments                                             # (n, 3) (boxes)
    rho = v[:, 3:6].mag()
    rho = (IA(rho).sqr().sum(axis=1)).sqrt().hi                       # |r| <= rho (B,)
    tail = (expm1(IA(rho))[:, None] * (b.sqr().sum(axis=1)).sqrt()[None, :]).hi   # (B, n)
    eye3 = np.eye(3)
    const = ((b[:, None, :, None] * eye3[None, :, None, :]               # e_k[c] b_j
              + b[:, None, None, :] * eye3[None, :, :, None]) * 0.5      # e_j[c] b_k
             - b[:, :, None, None] * eye3[None, None, :, :])             # (n, 3c, 3j, 3k)
    d2rb = const[None] + IA(-tail[:, :, None, None, None],
                            tail[:, :, None, None, None])               # (B, n, 3, 3, 3)
    # delta and its pose derivatives: D (B, n, 3 comp, 6 pose)
    delta = sp[:, None, 0:3] + rb - ires.anchors[None]
    dx, dy = delta[..., 0], delta[..., 1]
    xh2 = dx.sqr() + dy.sqr()
    xh = xh2.sqrt()
    u0, u1 = dx / xh, dy / xh
    eye_b = IA(np.broadcast_to(np.eye(3), drb_dr.shape))
    dmat = concatenate([eye_b, drb_dr], -1)                             # (B, n, 3, 6)
    xh3 = xh2 * xh
    xh5 = xh3 * xh2
    zero = IA(np.zeros(dx.shape))
    # gradients (B, n, 3) and Hessians (B, n, 3, 3) in delta of xh, u0, u1
    g_xh = _stack_last([u0, u1, zero])
    g_u0 = _stack_last([dy.sqr() / xh3, -(dx * dy) / xh3, zero])
    g_u1 = _stack_last([-(dx * dy) / xh3, dx.sqr() / xh3, zero])

    def hess3(h00, h01, h11) -> IA:
        rows = [_stack_last([h00, h01, zero]), _stack_last([h01, h11, zero]),
                _stack_last([zero, zero, zero])]
        return concatenate([r[..., None, :] for r in rows], -2)

    h_xh = hess3(dy.sqr() / xh3, -(dx * dy) / xh3, dx.sqr() / xh3)
    a_ = 2.0 * dx.sqr() - dy.sqr()
    c_ = 2.0 * dy.sqr() - dx.sqr()
    h_u0 = hess3(-3.0 * dx * dy.sqr() / xh5, dy * a_ / xh5, dx * c_ / xh5)
    h_u1 = hess3(dy * a_ / xh5, dx * c_ / xh5, -3.0 * dy * dx.sqr() / xh5)
    dmat_t = dmat.swapaxes(-1, -2)                                      # (B, n, 6, 3)

    def pose_grad(g: IA) -> IA:
        """d g(delta(pose)) / d pose (B, n, 6)."""
        return (dmat_t * g[..., None, :]).sum(axis=-1)

    def pose_hess(g: IA, h: IA) -> IA:
        """d2 g(delta(pose)) / d pose2 (B, n, 6, 6)."""
        hd = (h[..., :, :, None] * dmat[..., None, :, :]).sum(axis=-2)  # (B, n, 3, 6)
        out = (dmat_t[..., :, :, None] * hd[..., None, :, :]).sum(axis=-2)
        rr = (g[..., :, None, None] * d2rb).sum(axis=-3)                # (B, n, 3, 3)
        lo_, hi_ = out.lo.copy(), out.hi.copy()
        s = out[..., 3:6, 3:6] + rr
        lo_[..., 3:6, 3:6], hi_[..., 3:6, 3:6] = s.lo, s.hi
        return IA(lo_, hi_)

    du0, du1 = pose_grad(g_u0), pose_grad(g_u1)                        # (B, n, 6)
    hxh = pose_hess(g_xh, h_xh)
    hu0, hu1 = pose_hess(g_u0, h_u0), pose_hess(g_u1, h_u1)
    iu, ju = np.triu_indices(6)
    pairs = len(iu)
    for i in range(n):
        row = np.full(pairs, i)
        put(row, iu, ju, -hxh[:, i, iu, ju])                           # x row: -xh
        rz = d2rb[:, i, 2]                                              # z row: -dz
        ri, rj = np.triu_indices(3)
        put(np.full(len(ri), n + i), 3 + ri, 3 + rj, -rz[:, ri, rj])
    # force rows
    f0, fz_row, m0 = 2 * n, 2 * n + 2, 2 * n + 3
    col_fx, col_t = 6 + cab, 6 + n + cab
    for c, du, hu in ((0, du0, hu0), (1, du1, hu1)):
        for a in range(6):
            put(np.full(n, f0 + c), col_fx, np.full(n, a), -du[:, :, a])
        put(np.full(pairs, f0 + c), iu, ju, -(fx[:, :, None] * hu[:, :, iu, ju]).sum(axis=1))
    put(np.full(n, fz_row), col_fx, col_t, IA(np.full((batch, n), -1.0)))
    # moment rows: M = -sum Fx_i (R b_i) x w_i, w = (u0, u1, t)
    w_vec = _stack_last([u0, u1, t])                                    # (B, n, 3)
    dw = _stack_last([du0, du1, IA(np.zeros(du0.shape))])               # (B, n, 6, 3)
    drb = concatenate([IA(np.zeros(drb_dr.shape)), drb_dr], -1).swapaxes(-1, -2)  # (B,n,6,3)
    ez = IA(np.broadcast_to(np.array([0.0, 0.0, 1.0]), rb.shape))
    rb_x_ez = _cross(rb, ez)                                            # (B, n, 3)
    d_fx = -(_cross(drb, w_vec[..., None, :]) + _cross(rb[..., None, :], dw))   # (B,n,6,3)
    d_t = -(fx[..., None, None] * _cross(drb, ez[..., None, :]))        # (B, n, 6, 3)
    d2w = _stack_last([hu0, hu1, IA(np.zeros(hu0.shape))])              # (B, n, 6, 6, 3)
    d2rb_full = IA(np.zeros(d2w.shape))
    lo_, hi_ = d2rb_full.lo.copy(), d2rb_full.hi.copy()
    sw = d2rb.swapaxes(-3, -1).swapaxes(-3, -2)                         # (B, n, 3j, 3k, 3c)
    lo_[..., 3:6, 3:6, :], hi_[..., 3:6, 3:6, :] = sw.lo, sw.hi
    d2rb_full = IA(lo_, hi_)
    pp = (_cross(d2rb_full, w_vec[..., None, None, :])
          + _cross(drb[..., :, None, :], dw[..., None, :, :])
          + _cross(drb[..., None, :, :], dw[..., :, None, :])
          + _cross(rb[..., None, None, :], d2w))                        # (B, n, 6, 6, 3)
    pp = -(fx[..., None, None, None] * pp).sum(axis=1)                  # (B, 6, 6, 3)
    for c in range(3):
        r = m0 + c
        put(np.full(n, r), col_fx, col_t, -rb_x_ez[..., c])
        for a in range(6):
            put(np.full(n, r), col_fx, np.full(n, a), d_fx[:, :, a, c])
            put(np.full(n, r), col_t, np.full(n, a), d_t[:, :, a, c])
        put(np.full(pairs, r), iu, ju, pp[:, iu, ju, c])
    bad = ~np.all(xh.lo > 0.0, axis=1) | ~np.all(fx.lo > 0.0, axis=1)
    return _finish(hb, n, tau, direct, bad)


def slope_hessian(ires: IntervalResidual, v: IA, l0: IA, e: IA,
                  qvars: list[tuple[str, int]], tau: np.ndarray | None = None) -> IA:
    """:func:`planar_slope_hessian` or :func:`spatial_slope_hessian` for the robot;
    with ``tau`` (B, n) that of the rotated residual ``P G`` (:func:`rotate_rows`)."""
    if ires.robot.planar:
        return planar_slope_hessian(ires, v, l0, e, qvars, tau)
    return spatial_slope_hessian(ires, v, l0, e, qvars, tau)


def rotate_rows(x, tau: np.ndarray, n: int, axis: int = -1):
    """``P x`` for the row transform ``P`` that adds ``tau_i`` times the z equation of
    cable i (row ``n + i``) to its x equation (row ``i``), along ``axis`` of ``x``
    (floats or intervals; ``tau`` (B, n) floats, B the leading axis of ``x``).

    ``P`` is unit triangular, so ``P H = 0`` has the solutions of ``H = 0``. With
    ``tau_i`` the cable's slope, the sag's second derivatives in the force nearly
    cancel in the rotated row (the sag moves the chord across the cable, to first
    order), which the interval Hessian of the separate rows cannot see."""
    tb = tau[(slice(None),) + (None,) * (x.ndim - 2) + (slice(None),)]
    if isinstance(x, IA):
        lo = np.moveaxis(x.lo, axis, -1).copy()
        hi = np.moveaxis(x.hi, axis, -1).copy()
        rot = IA(lo[..., :n], hi[..., :n]) + IA(lo[..., n:2 * n], hi[..., n:2 * n]) * tb
        lo[..., :n], hi[..., :n] = rot.lo, rot.hi
        return IA(np.moveaxis(lo, -1, axis), np.moveaxis(hi, -1, axis))
    out = np.moveaxis(x, axis, -1).copy()
    out[..., :n] = out[..., :n] + out[..., n:2 * n] * tb
    return np.moveaxis(out, -1, axis)
