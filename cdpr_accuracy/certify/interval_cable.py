"""Interval extension of the cable model (docs/method.md §2, §11).

The formulas of :mod:`cdpr_accuracy.model.cable`, evaluated in outward-rounded
interval arithmetic (:mod:`cdpr_accuracy.certify.interval`) on boxes of forces
``Fx, Fz`` (N, on the cable at B, in the cable's vertical plane: origin at A,
horizontal axis towards B, z up), rest lengths ``L0`` (m) and moduli ``E`` (Pa); the
results are the coordinates (x, z) of B in that plane (m) and their partials. Each of
the five means of the model is enclosed twice and the enclosures intersected: by the
closed forms, and by the range of the integrand over ``[b, a]`` (tight for short
intervals: the ideal and elastic limits). ``A0 = pi d^2 / 4`` uses an enclosure of pi,
so the enclosures hold for the data as written, not for their floating-point roundings.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from .interval import IntervalArray as IA
from .interval import asinh, concatenate, log1p_over_x

__all__ = ["PI", "IntervalCable", "interval_cable", "interval_cable_position",
           "interval_cable_with_partials", "interval_means", "second_derivative_means"]

PI = IA(np.pi, np.nextafter(np.pi, np.inf))   # np.pi < pi < next double


def _pt(x) -> IA:
    return IA(np.asarray(x, dtype=float))


def _range_increasing(f, lo: np.ndarray, hi: np.ndarray) -> IA:
    """Range of an increasing function given as an interval function ``f`` over
    [lo, hi] (NaN bounds give the whole real line).
    """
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
    where it is not, the enclosure is the whole real line).
    """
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
    rounding) where the monotonicity facts of docs/method.md §2 apply.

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
    pts = [np.stack([a, b, c, d])
           for a, b, c, d in zip(x_min_pt, x_max_pt, z_min_pt, z_max_pt, strict=True)]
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


def _antiderivatives(x: IA) -> list[IA]:
    """Antiderivatives of the four integrands of :func:`second_derivative_means` at x:
    ``t^3/(3 s^3)``, ``t^2/s^3``, ``t/s^3``, ``-1/(3 s^3)``.
    """
    x2 = x.sqr()
    u = x2 + 1.0
    s3 = u * u.sqrt()
    return [(x2 * x) / (3.0 * s3), x2 / s3, x / s3, -(1.0 / (3.0 * s3))]


def second_derivative_means(a: IA, b: IA, d: IA | None = None, with_ranges: bool = False
                            ) -> tuple[IA, ...] | tuple[tuple[IA, ...], tuple[IA, ...]]:
    """Enclosures of the means over [b, a] of t^2/s^5, t(2 - t^2)/s^5, (1 - 2t^2)/s^5,
    t/s^5 (``s = sqrt(1 + t^2)``); with ``with_ranges`` also the four ranges of these
    functions over the hull of [b, a] (the natural extension), as a second tuple.

    Each is the intersection of the range of the integrand over the hull of [b, a]
    (natural extension) with the midpoint rule and its remainder,
    ``mean_[b,a] phi = phi(c) + phi''(xi) (a - b)^2 / 24`` (``c = (a + b)/2``, ``xi``
    in [b, a]), which is tight when the box of forces is small: the remainder is of
    the order of the squared slope change along the cable. With ``d`` (an enclosure of
    ``a - b`` at every point of the box, ``w L0 / Fx``), also intersected with the
    divided difference of the antiderivatives, ``(F(a) - F(b)) / d``, which is tight
    when the slope changes much along the cable (a sagging cable, where the other two
    are loose). The second derivatives are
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
    if d is not None:
        f_a, f_b = _antiderivatives(a), _antiderivatives(b)
        divided: list[IA | None] = [(fa - fb) / d for fa, fb in zip(f_a, f_b, strict=True)]
    else:
        divided = [None] * 4
    out = []
    for rg, at_c, d2, dv in zip(ranges, phis(c), second, divided, strict=True):
        mid_rule = at_c + d2 * rem
        both = rg.intersect(mid_rule)
        bad = np.isnan(both.lo) | np.isnan(both.hi)
        mean = IA(np.where(bad, rg.lo, both.lo), np.where(bad, rg.hi, both.hi))
        if dv is not None:
            # empty (NaN) where d contains 0 or an operand is NaN: keep the two others
            tight = mean.intersect(dv)
            bad = np.isnan(tight.lo) | np.isnan(tight.hi)
            mean = IA(np.where(bad, mean.lo, tight.lo), np.where(bad, mean.hi, tight.hi))
        out.append(mean)
    return (tuple(out), tuple(ranges)) if with_ranges else tuple(out)


def interval_cable_with_partials(fx: IA, fz: IA, l0: IA, e: IA, area: IA,
                                 w: IA) -> tuple[IntervalCable, list[IA]]:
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
    both = interval_cable(*[concatenate([bx[None], md[None]], 0)
                            for bx, md in zip(boxes, mids, strict=True)], area, w)
    natural = IntervalCable(*[getattr(both, f)[0] for f in IntervalCable.__dataclass_fields__])
    centre = [both.dx_dfx[1], both.dx_dfz[1], both.dz_dfz[1]]
    fx, fz, l0, e = boxes
    c = 1.0 / (e * area)
    wl = w * l0
    a = fz / fx
    b = (fz - wl) / fx
    q2, q21, q12, q1 = second_derivative_means(a, b, wl / fx)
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
