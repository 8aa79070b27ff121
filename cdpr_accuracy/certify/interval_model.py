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
from .interval import log1p_over_x, stack

__all__ = ["IntervalCable", "interval_cable", "interval_means", "IntervalResidual",
           "IntervalResidualEval", "PI"]

PI = IA(np.pi, np.nextafter(np.pi, np.inf))   # np.pi < pi < next double


def _pt(x) -> IA:
    return IA(np.asarray(x, dtype=float))


def _range_increasing(f, lo: np.ndarray, hi: np.ndarray) -> IA:
    """Range of an increasing function given as an interval function ``f``."""
    return IA(f(_pt(lo)).lo, f(_pt(hi)).hi)


def _phi1(t: IA) -> IA:
    return t / (t.sqr() + 1.0).sqrt()


def _phi3(t: IA) -> IA:
    u = t.sqr() + 1.0
    return t / (u * u.sqrt())


def _phi4_abs(t: IA) -> IA:
    u = t.sqr() + 1.0
    return t.sqr() / (u * u.sqrt())


def interval_means(a: IA, b: IA, d: IA):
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
    m0c = (k / qq) * log1p_over_x(d * k / qq)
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
    parts = [x, z, l0 * c + lf * m4, -(lf * m3), l0 * c + lf * m2, fx * k, vz_a * k,
             fx * l0 * dc_de, (fz - 0.5 * wl) * l0 * dc_de]
    bad = ~(fx.lo > 0.0)
    if np.any(bad):
        parts = [IA(np.where(bad, -np.inf, v.lo), np.where(bad, np.inf, v.hi)) for v in parts]
    return IntervalCable(*parts)


def _second_derivative_means(a: IA, b: IA):
    """Ranges over [b, a] of t^2/s^5, t(2 - t^2)/s^5, (1 - 2 t^2)/s^5, t/s^5
    (natural interval extension over the hull of [b, a]; crude but rigorous)."""
    tl = np.clip(b.lo, -1e300, 1e300)
    th = np.clip(a.hi, -1e300, 1e300)
    t = IA(np.minimum(tl, th), np.maximum(tl, th))
    t2 = t.sqr()
    u = t2 + 1.0
    inv_s5 = 1.0 / (u.sqr() * u.sqrt())
    return t2 * inv_s5, t * (2.0 - t2) * inv_s5, (1.0 - 2.0 * t2) * inv_s5, t * inv_s5


def interval_cable_partials(fx: IA, fz: IA, l0: IA, e: IA, area: IA, w: IA) -> list[IA]:
    """Tight enclosures of (dx/dFx, dx/dFz, dz/dFz) over a box.

    Natural interval extension intersected with the mean-value form around the box
    midpoint, ``J(box) in J(mid) + grad J(box) . (box - mid)``, whose second
    derivatives are the integrals (``V = Fz - w s``, ``T = sqrt(Fx^2 + V^2)``)

        d(dx/dFx)/dFx = -3 Fx int V^2/T^5,   d(dx/dFx)/dFz = d(dx/dFz)/dFx = int V (2Fx^2 - V^2)/T^5,
        d(dx/dFz)/dFz = d(dz/dFz)/dFx = -Fx int (Fx^2 - 2V^2)/T^5,   d(dz/dFz)/dFz = -3 Fx^2 int V/T^5,

    plus the integrands at ``s = L0`` for the L0 derivatives and ``-L0 c / E`` for E.
    """
    natural = interval_cable(fx, fz, l0, e, area, w)
    mids = [IA(v.mid()) for v in (fx, fz, l0, e)]
    centre = interval_cable(*mids, area, w)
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
    zero = IA(np.zeros(np.broadcast_shapes(fx.shape, l0.shape)))
    d_e = [l0 * dc_de, zero, l0 * dc_de]
    deltas = [fx - mids[0], fz - mids[1], l0 - mids[2], e - mids[3]]
    out = []
    for j, (nat, cen) in enumerate(zip((natural.dx_dfx, natural.dx_dfz, natural.dz_dfz),
                                       (centre.dx_dfx, centre.dx_dfz, centre.dz_dfz))):
        mv = cen + d_fx[j] * deltas[0] + d_fz[j] * deltas[1] + d_l0[j] * deltas[2] \
            + d_e[j] * deltas[3]
        both = nat.intersect(mv)
        # an empty intersection can only come from NaN (Fx <= 0): keep the natural one
        out.append(IA(np.where(np.isnan(both.lo), nat.lo, both.lo),
                      np.where(np.isnan(both.hi), nat.hi, both.hi)))
    return out


# -- rotations -----------------------------------------------------------------------------
def _series(u: IA, first_den: int, terms: int = 14) -> IA:
    """Enclose sum_k (-u)^k / (2k + first_den)! for u in [0, 10] (with remainder)."""
    from math import factorial

    def coef(kk: int) -> IA:
        c = 1.0 / factorial(2 * kk + first_den)
        return IA(np.full(u.shape, np.nextafter(c, -np.inf)), np.full(u.shape, np.nextafter(c, np.inf)))

    acc = coef(terms - 1)
    for kk in range(terms - 2, -1, -1):          # Horner: c_k - u * (...)
        acc = coef(kk) - u * acc
    # alternating series with decreasing terms (u <= 10): |remainder| <= first omitted term
    umax = np.maximum(np.abs(u.lo), np.abs(u.hi))
    rem = umax ** terms / factorial(2 * terms + first_den) * (1 + 1e-12) + 1e-300
    bad = ~(umax <= 10.0)
    return IA(np.where(bad, -np.inf, acc.lo - rem), np.where(bad, np.inf, acc.hi + rem))


def _skew_ia(v: IA):
    """[v]x as a nested list of IA components (3 x 3)."""
    z = _pt(np.zeros(v.shape[:-1]))
    x, y, w = v[..., 0], v[..., 1], v[..., 2]
    return [[z, -w, y], [w, z, -x], [-y, x, z]]


def _matmul3(a, b):
    return [[a[i][0] * b[0][j] + a[i][1] * b[1][j] + a[i][2] * b[2][j] for j in range(3)]
            for i in range(3)]


def _mat_stack(m) -> IA:
    return stack([stack(row, axis=-1) for row in m], axis=-2)


@dataclass
class IntervalResidualEval:
    """Enclosures over a box: ``h`` (B, N), ``jac`` = dH/dy (B, N, N), ``jac_l0`` and
    ``jac_e`` = dH/dL0, dH/dE (B, N, n)."""

    h: IA
    jac: IA | None
    jac_l0: IA
    jac_e: IA


class IntervalResidual:
    """Interval extension of :class:`~cdpr_accuracy.kinematics.residual.Residual`."""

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
        self.attachments = _pt(robot.attachments)

    def evaluate(self, y: IA, l0: IA, e: IA, jacobian: bool = True):
        """Enclosures of H and its Jacobians (:class:`IntervalResidualEval`) over boxes
        ``y`` (B, N) of unknowns and parameter boxes ``l0``, ``e`` (B, n)."""
        robot, n, dof = self.robot, self.n, self.dof
        batch = y.shape[0]
        pose, fx, fz = y[:, :dof], y[:, dof:dof + n], y[:, dof + n:]
        if robot.planar:
            zero = _pt(np.zeros(batch))
            cols = [zero] * 6
            for j, (c, s) in enumerate(zip(_PLANAR_POSE_COLS, _PLANAR_POSE_SIGN)):
                cols[c] = pose[:, j] * float(s)
            sp = stack(cols, axis=-1)
        else:
            sp = pose
        r = sp[:, 3:6]
        uu = r.sqr().sum(axis=-1)
        s1, s2, s3 = _series(uu, 1), _series(uu, 2), _series(uu, 3)
        k = _skew_ia(r)
        k2 = _matmul3(k, k)
        eye = [[1.0 if i == j else 0.0 for j in range(3)] for i in range(3)]
        rot = [[k[i][j] * s1 + k2[i][j] * s2 + eye[i][j] for j in range(3)] for i in range(3)]
        jl = [[k[i][j] * s2 + k2[i][j] * s3 + eye[i][j] for j in range(3)] for i in range(3)]
        att = self.attachments
        # R b_i, components (B, n)
        rb = [sum((rot[i][j][:, None] * att[:, j][None, :] for j in range(3)),
                  _pt(np.zeros((batch, n)))) for i in range(3)]
        delta = [sp[:, i][:, None] + rb[i] - self.anchors[:, i][None, :] for i in range(3)]
        xh = (delta[0].sqr() + delta[1].sqr()).sqrt()
        u = [delta[0] / xh, delta[1] / xh]
        l0b = l0
        cab = interval_cable(fx, fz, l0b, e, self.area[None, :], self.weight[None, :])
        if jacobian:
            cab.dx_dfx, cab.dx_dfz, cab.dz_dfz = interval_cable_partials(
                fx, fz, l0b, e, self.area[None, :], self.weight[None, :])
        f = [-(fx * u[0]), -(fx * u[1]), -fz]
        force = [f[0].sum(axis=1), f[1].sum(axis=1), f[2].sum(axis=1) - self.mass_g]
        mom = [(rb[1] * f[2] - rb[2] * f[1]).sum(axis=1),
               (rb[2] * f[0] - rb[0] * f[2]).sum(axis=1),
               (rb[0] * f[1] - rb[1] * f[0]).sum(axis=1)]
        eq6 = force + mom
        eq = [eq6[i] for i in _PLANAR_EQ_ROWS] if robot.planar else eq6
        h = _concat_cols([cab.x - xh, cab.z - delta[2]] + [v[:, None] for v in eq])
        nsz = self.size
        plo = np.zeros((2, batch, nsz, n))
        phi = np.zeros((2, batch, nsz, n))
        idx = np.arange(n)
        for j, (dx, dz) in enumerate(((cab.dx_dl0, cab.dz_dl0), (cab.dx_de, cab.dz_de))):
            plo[j][:, idx, idx], phi[j][:, idx, idx] = dx.lo, dx.hi
            plo[j][:, n + idx, idx], phi[j][:, n + idx, idx] = dz.lo, dz.hi
        jac_l0, jac_e = IA(plo[0], phi[0]), IA(plo[1], phi[1])
        if not jacobian:
            return IntervalResidualEval(h, None, jac_l0, jac_e)
        N6 = 2 * n + 6
        lo = np.zeros((batch, N6, N6))
        hi = np.zeros((batch, N6, N6))

        def put(rows, cols, val: IA):
            lo[:, rows, cols] = val.lo
            hi[:, rows, cols] = val.hi

        # d delta / d pose6 = [I | -[R b]x J_l]
        skrb = [[None] * 3 for _ in range(3)]
        zero = _pt(np.zeros((batch, n)))
        skrb[0] = [zero, -rb[2], rb[1]]
        skrb[1] = [rb[2], zero, -rb[0]]
        skrb[2] = [-rb[1], rb[0], zero]
        drb_dr = [[-(skrb[i][0] * jl[0][j][:, None] + skrb[i][1] * jl[1][j][:, None]
                     + skrb[i][2] * jl[2][j][:, None]) for j in range(3)] for i in range(3)]
        one = _pt(np.ones((batch, n)))
        dd = [[(one if i == j else zero) for j in range(3)] + drb_dr[i] for i in range(3)]
        for c in range(6):
            put(idx, c, -(u[0] * dd[0][c] + u[1] * dd[1][c]))
            put(n + idx, c, -dd[2][c])
        put(idx, 6 + idx, cab.dx_dfx)
        put(idx, 6 + n + idx, cab.dx_dfz)
        put(n + idx, 6 + idx, cab.dx_dfz)
        put(n + idx, 6 + n + idx, cab.dz_dfz)
        # du/dpose = (I - u u^T)/xh d delta_h
        p00 = (1.0 - u[0].sqr()) / xh
        p01 = -(u[0] * u[1]) / xh
        p11 = (1.0 - u[1].sqr()) / xh
        du = [[p00 * dd[0][c] + p01 * dd[1][c] for c in range(6)],
              [p01 * dd[0][c] + p11 * dd[1][c] for c in range(6)],
              [zero] * 6]
        dfp = [[-(fx * du[i][c]) for c in range(6)] for i in range(3)]
        dfx = [-u[0], -u[1], zero]
        dfz = [zero, zero, -one]
        r0 = 2 * n
        for i in range(3):
            for c in range(6):
                put(r0 + i, c, dfp[i][c].sum(axis=1))
            put(r0 + i, 6 + idx, dfx[i])
            put(r0 + i, 6 + n + idx, dfz[i])
        drb = [[zero] * 3 + drb_dr[i] for i in range(3)]
        skf = [[zero, -f[2], f[1]], [f[2], zero, -f[0]], [-f[1], f[0], zero]]
        for i in range(3):
            for c in range(6):
                val = (skrb[i][0] * dfp[0][c] + skrb[i][1] * dfp[1][c] + skrb[i][2] * dfp[2][c]
                       - (skf[i][0] * drb[0][c] + skf[i][1] * drb[1][c] + skf[i][2] * drb[2][c]))
                put(r0 + 3 + i, c, val.sum(axis=1))
            put(r0 + 3 + i, 6 + idx, skrb[i][0] * dfx[0] + skrb[i][1] * dfx[1]
                + skrb[i][2] * dfx[2])
            put(r0 + 3 + i, 6 + n + idx, skrb[i][0] * dfz[0] + skrb[i][1] * dfz[1]
                + skrb[i][2] * dfz[2])
        if robot.planar:
            rows = np.concatenate([np.arange(2 * n), 2 * n + _PLANAR_EQ_ROWS])
            cols = np.concatenate([_PLANAR_POSE_COLS, 6 + np.arange(2 * n)])
            lo, hi = lo[:, rows][:, :, cols], hi[:, rows][:, :, cols]
            neg = _PLANAR_POSE_SIGN < 0
            lo3, hi3 = lo[:, :, 0:3].copy(), hi[:, :, 0:3].copy()
            lo[:, :, 0:3] = np.where(neg, -hi3, lo3)
            hi[:, :, 0:3] = np.where(neg, -lo3, hi3)
        return IntervalResidualEval(h, IA(lo, hi), jac_l0, jac_e)


def _concat_cols(parts) -> IA:
    return IA(np.concatenate([p.lo for p in parts], axis=1),
              np.concatenate([p.hi for p in parts], axis=1))


def interval_cable_point(fx, fz, l0, e, area, w) -> IntervalCable:
    """Convenience: enclosure at float inputs (tests)."""
    return interval_cable(_pt(fx), _pt(fz), _pt(l0), _pt(e), _pt(area), _pt(w))

