"""The interval Hessian of the residual in slope coordinates (docs/method.md §7.5).

:func:`slope_hessian` encloses ``d2H/dv2`` (v: slope coordinates and the parameters
``q = 1/E``, ``L0``) over a box, for planar and spatial robots; the cable block is
exact point functions of the Irvine model, the geometry of a spatial robot enters by
the chain rule. With ``tau`` given, the rows are those of the rotated residual
``P H`` (docs/method.md §7.4), enclosed directly.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from . import compiled_hessian
from .interval import IntervalArray as IA
from .interval import concatenate
from .interval_cable import interval_means, second_derivative_means
from .interval_residual import IntervalResidual, rotate_rows, skew, small_matmul

__all__ = ["planar_slope_hessian", "slope_hessian", "spatial_slope_hessian"]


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
        :func:`rotate_rows`).
        """
        rot = rotate_rows(IA(self.lo, self.hi), tau, n, 1)
        self.lo, self.hi = rot.lo.copy(), rot.hi.copy()     # writable (intersect)

    def intersect(self, rows, a, b, val: IA) -> None:
        """Entries (rows[k], a[k], b[k]) and their transposes := their intersection
        with ``val[:, k]`` (another enclosure of the same entries; kept as they are
        where the two do not meet).
        """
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
    ``phi'(b) = (tau - b)/s_b^3``), and of the (Fx, t) and (t, t) entries from
    ``d/dt (x + tau z) = (Fx/w)(phi(t) - phi(b)) + ...``, as ``(rows, a, b, value)`` for
    :meth:`_HessianBuilder.intersect` after :meth:`_HessianBuilder.rotate`: the sum of
    the x and z entries loses their correlation, the direct form keeps it (it is
    small where ``tau`` is near ``b``).
    """
    if ires.compiled:
        return [_compiled_cable_block(hb, ires, fx, t, l0, e, qvars, dof, tau)]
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
    (_, _, q12, q1), (_, _, r12, r1) = second_derivative_means(t, b, d, with_ranges=True)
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
        # (Fx, t) and (t, t) from the sag's first derivative in t, (Fx/w)(phi(t) - phi(b)),
        # with no division by d = w L0/Fx: tight where the slope changes much along the
        # cable (a sagging cable), where the means over [b, t] are loose
        st2 = t.sqr() + 1.0
        st = st2.sqrt()
        phi_at = (1.0 + IA(tau) * t) / st
        phi_ab = (1.0 + IA(tau) * b) / sb2.sqrt()
        dphi_at = (IA(tau) - t) * (1.0 / (st2 * st))
        direct.append((rows_x, col_fx, col_t, ((phi_at - phi_ab) / w - (l0 / fx) * dphi_a)
                       + (IA(tau) * l0) * kap_a))
        direct.append((rows_x, col_t, col_t, (fx / w) * (dphi_at - dphi_a)))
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


@dataclass
class _CompiledDirect:
    """The direct entries of the rotated rows from the compiled cable block."""

    values: np.ndarray
    col_l: np.ndarray
    dof: int


def _compiled_cable_block(hb: _HessianBuilder, ires: IntervalResidual, fx: IA, t: IA, l0: IA,
                          e: IA, qvars: list[tuple[str, int]], dof: int,
                          tau: np.ndarray | None) -> _CompiledDirect:
    """:func:`_cable_block` by the compiled kernel (:mod:`~.compiled_hessian`)."""
    n, size = ires.n, ires.size
    qcol = {(kind, c): size + j for j, (kind, c) in enumerate(qvars)}
    col_l = np.array([qcol.get(("L0", c), -1) for c in range(n)], dtype=np.int64)
    col_k = np.array([qcol.get(("E", c), -1) for c in range(n)], dtype=np.int64)
    shape = (hb.batch, n)
    direct = compiled_hessian.cable_block(
        *(v.broadcast_to(shape).pairs() for v in (fx, t, l0, e)), ires.area.pairs(),
        ires.weight.pairs(), col_l, col_k, dof, tau, hb.lo, hb.hi)
    return _CompiledDirect(direct, col_l, dof)


def _finish(hb: _HessianBuilder, n: int, tau: np.ndarray | None, direct: list,
            bad: np.ndarray) -> IA:
    """The builder's tensor, with the x rows rotated by ``tau`` (and the direct forms
    of :func:`_cable_block` intersected in) when given.
    """
    if tau is not None and direct and isinstance(direct[0], _CompiledDirect):
        cd = direct[0]
        compiled_hessian.rotate_and_meet(hb.lo, hb.hi, tau, n, cd.dof, cd.col_l, cd.values)
    elif tau is not None:
        hb.rotate(n, tau)
        for rows, a, b, val in direct:
            hb.intersect(rows, a, b, val)
    return hb.result(bad)


def planar_slope_hessian(ires: IntervalResidual, v: IA, l0: IA, e: IA,
                         qvars: list[tuple[str, int]],
                         tau: np.ndarray | None = None,
                         geometry: dict[str, IA] | None = None,
                         qgeo: list[tuple[int, str, int, int]] | None = None) -> IA | None:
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

    ``geometry``: boxes of the anchors, attachments, centre-of-mass offset and its mass
    per row (:func:`~cdpr_accuracy.certify.parameter_boxes.geometry_box`); ``qgeo``:
    ``(column, kind, cable, coordinate)`` of the geometry parameters (and of the mass
    with a centre-of-mass offset) among the q columns. With ``(p, q) = R e_x`` and
    ``(r, s) = R e_z`` (x, z components): an anchor enters linearly (no second
    derivatives); an attachment has ``(theta, b_x)`` ``sigma q`` in the x row and ``-p``
    in the z row, ``(theta, b_z)`` ``sigma s`` and ``-r``, and in the moment
    ``(b_x, Fx) = t p - sigma q``, ``(b_x, t) = Fx p``, ``(b_x, theta) = -Fx (t q +
    sigma p)``, ``(b_z, Fx) = t r - sigma s``, ``(b_z, t) = Fx r``, ``(b_z, theta) =
    -Fx (t s + sigma r)``; the weight at the offset ``g`` adds the moment ``m g_0
    (R g)_x`` (``g_0`` the gravity): ``(theta, theta) = -m g_0 (R g)_x``, ``(theta,
    g_x) = -m g_0 q``, ``(theta, g_z) = -m g_0 s``, ``(theta, m) = -g_0 (R g)_z``,
    ``(g_x, m) = g_0 p``, ``(g_z, m) = g_0 r``.
    """
    robot = ires.robot
    if not robot.planar:
        return None
    geometry = geometry or {}
    n = ires.n
    hb = _HessianBuilder(v.shape[0], ires.size, len(qvars))
    put = hb.put
    batch = hb.batch
    cab = np.arange(n)
    rb = ires.rotated_attachments(v[:, 0:3], geometry.get("attachments"))[-1]
    rbx, rbz = rb[..., 0], rb[..., 2]                                 # (B, n)
    anchors = geometry.get("anchors")
    ax = ires.anchors[None, :, 0] if anchors is None else anchors[..., 0]
    dx = v[:, 0:1] + rbx - ax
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
    if qgeo or "com" in geometry:
        _planar_geometry_terms(hb, ires, v, geometry, qgeo or [], sigma, fx, t, mom)
    # a cable whose dx straddles 0 (vertical) has no constant sigma: whole line
    bad = np.any(np.isnan(sigma), axis=1) | ~np.all(fx.lo > 0.0, axis=1)
    return _finish(hb, n, tau, direct, bad)


def _planar_geometry_terms(hb: _HessianBuilder, ires: IntervalResidual, v: IA,
                           geometry: dict[str, IA], qgeo: list[tuple[int, str, int, int]],
                           sigma: np.ndarray, fx: IA, t: IA, mom: int) -> None:
    """The second derivatives of a planar residual in the geometry parameters and the
    weight at an offset centre of mass (see :func:`planar_slope_hessian`), added to
    ``hb``.
    """
    n, size, batch = ires.n, ires.size, hb.batch
    units = IA(np.broadcast_to(np.array([[1.0, 0.0, 0.0], [0.0, 0.0, 1.0]]), (batch, 2, 3)))
    ru = ires.rotated_attachments(v[:, 0:3], units)[-1]                 # (B, 2, 3)
    p_, q_ = ru[:, 0, 0], ru[:, 0, 2]                                   # R e_x
    r_, s_ = ru[:, 1, 0], ru[:, 1, 2]                                   # R e_z
    put = hb.put
    theta = np.array([2])
    for col, kind, i, c in qgeo:
        w = np.array([size + col])
        if kind != "B":
            continue
        sg = sigma[:, i]
        fx_i, t_i = fx[:, i], t[:, i]
        a, b = (p_, q_) if c == 0 else (r_, s_)                         # R e_c (x, z)
        put(np.array([i]), theta, w, (b * sg)[:, None], add=True)       # x row
        put(np.array([n + i]), theta, w, (-a)[:, None], add=True)      # z row
        put(np.array([mom]), w, np.array([3 + i]), (t_i * a - b * sg)[:, None], add=True)
        put(np.array([mom]), w, np.array([3 + n + i]), (fx_i * a)[:, None], add=True)
        put(np.array([mom]), w, theta, (-(fx_i * (t_i * b + a * sg)))[:, None], add=True)
    com = geometry.get("com")
    if com is None:
        return
    g0 = float(ires.robot.gravity)
    m = geometry.get("com_mass")
    mass = IA(np.full(batch, float(ires.robot.mass))) if m is None else m
    rg_x = com[:, 0] * p_ + com[:, 2] * r_
    rg_z = com[:, 0] * q_ + com[:, 2] * s_
    put(np.array([mom]), theta, theta, (-(mass * g0 * rg_x))[:, None], add=True)
    mass_col = [size + col for col, kind, _, _ in qgeo if kind == "mass"]
    for col, kind, _, c in qgeo:
        if kind != "G":
            continue
        w = np.array([size + col])
        a, b = (p_, q_) if c == 0 else (r_, s_)
        put(np.array([mom]), theta, w, (-(mass * g0 * b))[:, None], add=True)
        if mass_col:
            put(np.array([mom]), w, np.array(mass_col), (a * g0)[:, None], add=True)
    if mass_col:
        put(np.array([mom]), theta, np.array(mass_col), (-(rg_z * g0))[:, None], add=True)


def _cross(a: IA, b: IA) -> IA:
    """Cross products over the last axis (3) of interval arrays (broadcasting)."""
    return concatenate([(a[..., 1] * b[..., 2] - a[..., 2] * b[..., 1])[..., None],
                        (a[..., 2] * b[..., 0] - a[..., 0] * b[..., 2])[..., None],
                        (a[..., 0] * b[..., 1] - a[..., 1] * b[..., 0])[..., None]], -1)


def _stack_last(parts: list) -> IA:
    return concatenate([p[..., None] for p in parts], -1)


def spatial_slope_hessian(ires: IntervalResidual, v: IA, l0: IA, e: IA,
                          qvars: list[tuple[str, int]],
                          tau: np.ndarray | None = None,
                          geometry: dict[str, IA] | None = None,
                          qgeo: list[tuple[int, str, int, int]] | None = None) -> IA:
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

    ``geometry`` and ``qgeo`` as in :func:`planar_slope_hessian`: each cable's terms are
    then taken in its 12 local variables ``(p, r, A_i, b_i)``, with ``d delta_i =
    [I | d(R b_i)/dr | -I | R]`` and the second derivatives of ``R b_i`` in ``(r, r)``
    (above) and ``(r, b_c)`` (``d(R e_c)/dr = -[R e_c]x J_l``); the weight at the offset
    ``g`` adds the moment ``(R g) x (0, 0, -m g0)`` with its ``(r, r)``, ``(r, g)``,
    ``(r, m)`` and ``(g, m)`` terms.
    """
    from .interval import expm1

    geometry = geometry or {}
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
    sp, coeffs, k, k2, rb = ires.rotated_attachments(v[:, 0:6], geometry.get("attachments"))
    jl = k * coeffs[:, 1, None, None] + k2 * coeffs[:, 2, None, None] + np.eye(3)
    drb_dr = -small_matmul(skew(rb), jl[:, None])                           # (B, n, 3, 3)
    # second derivatives of R b: (B, n, 3 comp, 3, 3)
    b = geometry.get("attachments", ires.attachments[None])         # (B or 1, n, 3) boxes
    rho = v[:, 3:6].mag()
    rho = (IA(rho).sqr().sum(axis=1)).sqrt().hi                       # |r| <= rho (B,)

    def second_rotation(b: IA) -> IA:
        """Enclosure of d2(R b)/dr2 (B, K, 3 comp, 3, 3) for points b (B or 1, K, 3)."""
        tail = (expm1(IA(rho))[:, None] * (b.sqr().sum(axis=-1)).sqrt()).hi          # (B, K)
        eye3 = np.eye(3)
        const = ((b[..., None, :, None] * eye3[None, None, :, None, :]   # e_k[c] b_j
                  + b[..., None, None, :] * eye3[None, None, :, :, None]) * 0.5
                 - b[..., :, None, None] * eye3[None, None, None, :, :])  # (., K, 3c, 3j, 3k)
        return const + IA(-tail[..., None, None, None], tail[..., None, None, None])

    d2rb = second_rotation(b)                                          # (B, n, 3, 3, 3)
    # delta and its pose derivatives: D (B, n, 3 comp, 6 pose)
    anchors = geometry.get("anchors", ires.anchors[None])
    delta = sp[:, None, 0:3] + rb - anchors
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
        """Pose gradient ``d g(delta(pose)) / d pose`` (B, n, 6)."""
        return (dmat_t * g[..., None, :]).sum(axis=-1)

    def pose_hess(g: IA, h: IA) -> IA:
        """Pose Hessian ``d2 g(delta(pose)) / d pose2`` (B, n, 6, 6)."""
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
    if qgeo or "com" in geometry:
        rot = k * coeffs[:, 0, None, None] + k2 * coeffs[:, 1, None, None] + np.eye(3)
        _spatial_geometry_terms(hb, ires, geometry, qgeo or [], fx, t, rb, rot, jl, dmat,
                                d2rb, (g_xh, h_xh), (g_u0, h_u0), (g_u1, h_u1), w_vec,
                                second_rotation)
    bad = ~np.all(xh.lo > 0.0, axis=1) | ~np.all(fx.lo > 0.0, axis=1)
    return _finish(hb, n, tau, direct, bad)


def _spatial_geometry_terms(hb: _HessianBuilder, ires: IntervalResidual,
                            geometry: dict[str, IA], qgeo: list[tuple[int, str, int, int]],
                            fx: IA, t: IA, rb: IA, rot: IA, jl: IA, dmat: IA, d2rb: IA,
                            xh_gh: tuple[IA, IA], u0_gh: tuple[IA, IA], u1_gh: tuple[IA, IA],
                            w_vec: IA, second_rotation) -> None:
    """The entries of a spatial residual's Hessian that involve a geometry parameter
    (see :func:`spatial_slope_hessian`), added to ``hb``: per cable in its local
    variables ``z = (p, r, A_i, b_i)`` (12), only the pairs with an uncertain anchor or
    attachment coordinate; then the weight at the centre-of-mass offset.
    """
    n, size, batch = ires.n, ires.size, hb.batch
    put = hb.put
    col = {(kind, i, c): size + j for j, kind, i, c in qgeo if kind in ("A", "B")}
    eye_b = IA(np.broadcast_to(np.eye(3), (batch, n, 3, 3)))
    rot_b = IA(np.broadcast_to(rot.lo[:, None], (batch, n, 3, 3)),
               np.broadcast_to(rot.hi[:, None], (batch, n, 3, 3)))
    # d delta / dz (B, n, 3, 12) and its second derivatives (B, n, 3, 12, 12)
    d12 = concatenate([dmat, -eye_b, rot_b], -1)
    # d(R e_c)/dr_j = (-[R e_c]x J_l)[comp, j]: (B, 3 comp, 3 j, 3 c)
    de = concatenate([(-small_matmul(skew(rot[:, :, c]), jl))[..., None] for c in range(3)],
                     -1)
    lo = np.zeros((batch, n, 3, 12, 12))
    hi = np.zeros_like(lo)
    lo[..., 3:6, 3:6], hi[..., 3:6, 3:6] = d2rb.lo, d2rb.hi
    lo[..., 3:6, 9:12], hi[..., 3:6, 9:12] = de.lo[:, None], de.hi[:, None]
    lo[..., 9:12, 3:6] = np.swapaxes(de.lo, -1, -2)[:, None]
    hi[..., 9:12, 3:6] = np.swapaxes(de.hi, -1, -2)[:, None]
    d2 = IA(lo, hi)
    d12_t = d12.swapaxes(-1, -2)                                        # (B, n, 12, 3)

    def grad12(g: IA) -> IA:
        return (d12_t * g[..., None, :]).sum(axis=-1)                   # (B, n, 12)

    def hess12(g: IA, h: IA) -> IA:
        hd = (h[..., :, :, None] * d12[..., None, :, :]).sum(axis=-2)  # (B, n, 3, 12)
        out = (d12_t[..., :, :, None] * hd[..., None, :, :]).sum(axis=-2)
        return out + (g[..., :, None, None] * d2).sum(axis=-3)          # (B, n, 12, 12)

    # the pairs (a, b), a <= b, with at least one geometry variable of a cable
    pairs = [(a, bb) for a in range(12) for bb in range(a, 12) if bb >= 6]

    def glob(i: int, a: int) -> int | None:
        if a < 6:
            return a
        kind, c = ("A", a - 6) if a < 9 else ("B", a - 9)
        return col.get((kind, i, c))

    hxh = hess12(*xh_gh)
    du = [grad12(u0_gh[0]), grad12(u1_gh[0])]
    hu = [hess12(*u0_gh), hess12(*u1_gh)]
    # moment: M = -sum Fx (R b) x w, w = (u0, u1, t); rb's derivatives in z
    lo = np.zeros((batch, n, 12, 3))
    hi = np.zeros_like(lo)
    drb_r = d12[..., 3:6].swapaxes(-1, -2)                              # (B, n, 3 r, 3)
    lo[..., 3:6, :], hi[..., 3:6, :] = drb_r.lo, drb_r.hi
    lo[..., 9:12, :], hi[..., 9:12, :] = rot_b.swapaxes(-1, -2).lo, rot_b.swapaxes(-1, -2).hi
    drb = IA(lo, hi)                                                    # (B, n, 12, 3)
    d2rb12 = d2.swapaxes(-3, -1).swapaxes(-3, -2)                       # (B, n, 12, 12, 3)
    lo2 = np.zeros((batch, n, 12, 12, 3))
    hi2 = np.zeros_like(lo2)
    for cmp_, hh in enumerate(hu):
        lo2[..., cmp_], hi2[..., cmp_] = hh.lo, hh.hi
    dw = concatenate([du[0][..., None], du[1][..., None], IA(np.zeros(du[0].shape))[..., None]],
                     -1)                                                # (B, n, 12, 3)
    d2w = IA(lo2, hi2)
    ez = IA(np.broadcast_to(np.array([0.0, 0.0, 1.0]), rb.shape))
    d_fx = -(_cross(drb, w_vec[..., None, :]) + _cross(rb[..., None, :], dw))   # (B,n,12,3)
    d_t = -(fx[..., None, None] * _cross(drb, ez[..., None, :]))        # (B, n, 12, 3)
    pp = (_cross(d2rb12, w_vec[..., None, None, :])
          + _cross(drb[..., :, None, :], dw[..., None, :, :])
          + _cross(drb[..., None, :, :], dw[..., :, None, :])
          + _cross(rb[..., None, None, :], d2w))                        # (B, n, 12, 12, 3)
    pp = -(fx[..., None, None, None] * pp)
    f0, m0 = 2 * n, 2 * n + 3
    for i in range(n):
        for a, bb in pairs:
            ga, gb = glob(i, a), glob(i, bb)
            if ga is None or gb is None:
                continue
            ra, rb_ = np.array([ga]), np.array([gb])
            put(np.array([i]), ra, rb_, -hxh[:, i, a, bb][:, None], add=True)      # x row
            put(np.array([n + i]), ra, rb_, -d2[:, i, 2, a, bb][:, None], add=True)  # z row
            for c in range(2):                                          # force rows
                put(np.array([f0 + c]), ra, rb_, -(fx[:, i] * hu[c][:, i, a, bb])[:, None],
                    add=True)
            for c in range(3):                                          # moment rows
                put(np.array([m0 + c]), ra, rb_, pp[:, i, a, bb, c][:, None], add=True)
        for a in range(6, 12):
            ga = glob(i, a)
            if ga is None:
                continue
            ra, cf, ct = np.array([ga]), np.array([6 + i]), np.array([6 + n + i])
            for c in range(2):
                put(np.array([f0 + c]), cf, ra, -du[c][:, i, a][:, None], add=True)
            for c in range(3):
                put(np.array([m0 + c]), cf, ra, d_fx[:, i, a, c][:, None], add=True)
                put(np.array([m0 + c]), ct, ra, d_t[:, i, a, c][:, None], add=True)
    com = geometry.get("com")
    if com is None:
        return
    _spatial_com_terms(hb, ires, geometry, qgeo, com, rot, jl, second_rotation)


def _spatial_com_terms(hb: _HessianBuilder, ires: IntervalResidual, geometry: dict[str, IA],
                       qgeo: list[tuple[int, str, int, int]], com: IA, rot: IA, jl: IA,
                       second_rotation) -> None:
    """The moment ``(R g) x W`` of the weight ``W = (0, 0, -m g0)`` at the offset ``g``:
    its second derivatives in ``(r, r)``, ``(r, g)``, ``(r, m)`` and ``(g, m)``, added
    to ``hb``.
    """
    n, size, batch = ires.n, ires.size, hb.batch
    put = hb.put
    g0 = float(ires.robot.gravity)
    m = geometry.get("com_mass")
    mass = IA(np.full(batch, float(ires.robot.mass))) if m is None else m
    w = _stack_last([IA(np.zeros(batch)), IA(np.zeros(batch)), -(mass * g0)])     # (B, 3)
    wz = _stack_last([IA(np.zeros(batch)), IA(np.zeros(batch)), IA(np.full(batch, -g0))])
    rg = small_matmul(rot, com[..., None])[..., 0]                                  # (B, 3)
    d_rg = -small_matmul(skew(rg), jl)                                  # (B, 3 comp, 3 r)
    d2rg = second_rotation(com[:, None, :])[:, 0]                       # (B, 3, 3, 3)
    m0 = 2 * n + 3
    ri, rj = np.triu_indices(3)
    for c in range(3):
        # (r, r): d2(R g) x W
        rr = _cross(d2rg.swapaxes(-3, -1).swapaxes(-3, -2), w[:, None, None, :])   # (B,3,3,3)
        put(np.full(len(ri), m0 + c), 3 + ri, 3 + rj, rr[:, ri, rj, c], add=True)
    gcols = {cc: size + j for j, kind, _, cc in qgeo if kind == "G"}
    mcol = [size + j for j, kind, _, _ in qgeo if kind == "mass"]
    for cc, gc in gcols.items():
        de = -small_matmul(skew(rot[:, :, cc]), jl)                     # d(R e_cc)/dr (B,3,3)
        for j in range(3):
            v_rg = _cross(de[:, :, j], w)                               # (B, 3)
            for c in range(3):
                put(np.array([m0 + c]), np.array([3 + j]), np.array([gc]), v_rg[:, c][:, None],
                    add=True)
        if mcol:
            v_gm = _cross(rot[:, :, cc], wz)
            for c in range(3):
                put(np.array([m0 + c]), np.array([gc]), np.array(mcol), v_gm[:, c][:, None],
                    add=True)
    if mcol:
        for j in range(3):
            v_rm = _cross(d_rg[:, :, j], wz)
            for c in range(3):
                put(np.array([m0 + c]), np.array([3 + j]), np.array(mcol), v_rm[:, c][:, None],
                    add=True)


def slope_hessian(ires: IntervalResidual, v: IA, l0: IA, e: IA,
                  qvars: list[tuple[str, int]], tau: np.ndarray | None = None,
                  geometry: dict[str, IA] | None = None,
                  qgeo: list[tuple[int, str, int, int]] | None = None) -> IA:
    """:func:`planar_slope_hessian` or :func:`spatial_slope_hessian` for the robot;
    with ``tau`` (B, n) that of the rotated residual ``P G`` (:func:`rotate_rows`).
    With the geometry terms (``geometry``, ``qgeo``) of both.
    """
    if ires.robot.planar:
        out = planar_slope_hessian(ires, v, l0, e, qvars, tau, geometry, qgeo)
        assert out is not None
        return out
    return spatial_slope_hessian(ires, v, l0, e, qvars, tau, geometry, qgeo)
