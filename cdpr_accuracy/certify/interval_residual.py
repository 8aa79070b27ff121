"""Interval extension of the residual H (docs/method.md §3, §7.3, §7.4, §10).

:class:`IntervalResidual` evaluates
:class:`~cdpr_accuracy.kinematics.residual.Residual` (same layout of unknowns and
equations: pose in m and rad in the world frame, z up, forces in N; rest lengths in
m, moduli in Pa) on boxes of unknowns and parameters, with the cable rows from
:mod:`cdpr_accuracy.certify.interval_cable`; the rotation of a spatial platform by
interval Rodrigues series. Also the change to slope coordinates
``(pose, Fx, t = Fz/Fx)`` and the row rotation ``P`` of the rotated residual.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ..kinematics import compiled as kernels
from ..kinematics.residual import PLANAR_EQ_ROWS, PLANAR_POSE_COLS, PLANAR_POSE_SIGN
from ..model.robot import RobotModel
from . import compiled_residual
from .interval import IntervalArray as IA
from .interval import concatenate, round_down, round_up
from .interval_cable import PI, interval_cable, interval_cable_with_partials

__all__ = ["IntervalResidual", "IntervalResidualEval", "force_coordinates",
           "force_derivatives", "rotate_rows", "skew", "slope_coordinates", "slope_jacobian",
           "small_matmul"]


def _pt(x) -> IA:
    return IA(np.asarray(x, dtype=float))


_SERIES_TERMS = 14


def _rodrigues_coefficients(u: IA) -> IA:
    """Enclose ``sum_k (-u)^k / (2k + j)!`` for j = 1, 2, 3 (last axis), ``u = |r|^2``:
    sin(t)/t, (1 - cos t)/t^2, (t - sin t)/t^3. Valid (alternating series with
    decreasing terms) for u <= 10; beyond, the result is the whole real line.
    """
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
    lo, hi = round_down(acc.lo - rem), round_up(acc.hi + rem)      # outward: the sum rounds
    return IA(np.where(bad, -np.inf, lo), np.where(bad, np.inf, hi))


_SKEW_ENTRIES = {(0, 1): (2, -1), (0, 2): (1, 1), (1, 0): (2, 1),
                 (1, 2): (0, -1), (2, 0): (1, -1), (2, 1): (0, 1)}


def skew(v: IA) -> IA:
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


def small_matmul(a: IA, b: IA) -> IA:
    """Batched interval matrix product (..., i, k) @ (..., k, j); terms whose factor
    is exactly zero (frequent: planar robots, skew matrices) are skipped.
    """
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


def _from(b: np.ndarray) -> IA:
    """The interval array of bounds ``b`` (2, ...) (lower, upper)."""
    return IA.from_bounds(b[0], b[1])


def _place(shape, blocks) -> IA:
    """An interval array of zeros with the blocks ``(index, IA)`` placed in it."""
    lo = np.zeros(shape)
    hi = np.zeros(shape)
    for idx, val in blocks:
        lo[idx] = val.lo
        hi[idx] = val.hi
    return IA(lo, hi)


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


@dataclass
class IntervalResidualEval:
    """Enclosures over a box: ``h`` (B, N), ``jac`` = dH/dy (B, N, N), ``jac_l0`` and
    ``jac_e`` = dH/dL0, dH/dE (B, N, n); ``jac_k`` = dH/dkappa, kappa = 1/E.
    """

    h: IA
    jac: IA | None
    jac_l0: IA
    jac_e: IA
    jac_k: IA
    #: with per-row geometry and the Jacobian: dH/dA, dH/db (B, N, n, 3), dH/dg
    #: (B, N, 3) and the moment of the centre-of-mass offset per kg (B, N), as in
    #: :class:`~cdpr_accuracy.kinematics.residual.ResidualEval`
    jac_a: IA | None = None
    jac_b: IA | None = None
    jac_g: IA | None = None
    jac_m: IA | None = None


class IntervalResidual:
    """Interval extension of :class:`~cdpr_accuracy.kinematics.residual.Residual`
    (same layout of unknowns and equations).
    """

    def __init__(self, robot: RobotModel, compiled: bool | None = None) -> None:
        """``compiled``: evaluate with the compiled kernels
        (:mod:`~cdpr_accuracy.certify.compiled_residual`: residual, Jacobians and
        rotation; also the slope Hessian's cable block, :mod:`~.slope_hessian`), whose
        enclosures overlap the numpy ones and are never wider beyond rounding;
        ``False`` uses the numpy reference; ``None``: compiled unless the kernels are
        disabled (``CDPR_ACCURACY_KERNELS=numpy``).
        """
        self.robot = robot
        self.compiled = kernels.ENABLED if compiled is None else compiled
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
            b = np.asarray(robot.attachments, dtype=float)
            self.attachments = IA(round_down(b - rad), round_up(b + rad))
        self._kernel_geometry: tuple | None = None

    def kernel_geometry(self) -> tuple:
        """The arrays of :mod:`~.compiled_residual` (bounds as trailing axes of 2):
        anchors and attachment boxes (n, 3, 2) in m, cable areas (m^2) and weights per
        length (N/m) (n, 2), the platform weight (N), the planar pose columns, signs and
        equilibrium rows, the planar flag and the Rodrigues series table.
        """
        if self._kernel_geometry is None:
            table, dens = compiled_residual.rodrigues_table()
            planar = bool(self.robot.planar)
            self._kernel_geometry = (
                self.anchors.pairs(), self.attachments.pairs(), self.area.pairs(),
                self.weight.pairs(), self.mass_g.pairs(),
                np.ascontiguousarray(PLANAR_POSE_COLS if planar else np.arange(6),
                                     dtype=np.int64),
                np.ascontiguousarray(PLANAR_POSE_SIGN if planar else np.ones(6),
                                     dtype=np.float64),
                np.ascontiguousarray(PLANAR_EQ_ROWS if planar else np.arange(6),
                                     dtype=np.int64),
                planar, table, dens)
        return self._kernel_geometry

    def _spatial_pose(self, pose: IA) -> IA:
        if not self.robot.planar:
            return pose
        lo = np.zeros(pose.shape[:-1] + (6,))
        hi = np.zeros_like(lo)
        for j, (c, sgn) in enumerate(zip(PLANAR_POSE_COLS, PLANAR_POSE_SIGN, strict=True)):
            lo[..., c], hi[..., c] = ((pose.lo[..., j], pose.hi[..., j]) if sgn > 0
                                      else (-pose.hi[..., j], -pose.lo[..., j]))
        return IA(lo, hi)

    def rotated_attachments(self, pose: IA, attachments: IA | None = None
                            ) -> tuple[IA, IA, IA, IA, IA]:
        """Spatial pose, Rodrigues coefficients, [r]x, [r]x^2 and ``R b_i`` (B, n, 3);
        ``attachments`` (B, n, 3) boxes per row instead of the robot's (numpy code).
        """
        if self.compiled and attachments is None:
            out = compiled_residual.rotated_bounds(self.kernel_geometry(), pose.pairs())
            sp, coeffs, k, k2, rb = (IA.from_pairs(v) for v in out)
            return sp, coeffs, k, k2, rb
        sp = self._spatial_pose(pose)
        r = sp[:, 3:6]
        coeffs = _rodrigues_coefficients(r.sqr().sum(axis=-1))          # (B, 3)
        k = skew(r)                                                    # (B, 3, 3)
        k2 = small_matmul(k, k)
        rot = k * coeffs[:, 0, None, None] + k2 * coeffs[:, 1, None, None] + np.eye(3)
        att = self.attachments[None] if attachments is None else attachments
        rb = (rot[:, None, :, :] * att[:, :, None, :]).sum(axis=-1)                # (B,n,3)
        return sp, coeffs, k, k2, rb

    def evaluate(self, y: IA, l0: IA, e: IA, jacobian: bool = True,
                 wrench: IA | None = None, anchors: IA | None = None,
                 attachments: IA | None = None, com: IA | None = None,
                 com_mass: IA | None = None,
                 geometry_jacobian: bool = False) -> IntervalResidualEval:
        """Enclosures of H and its Jacobians over boxes ``y`` (B, N) of unknowns and
        parameter boxes ``l0``, ``e`` (B, n); ``wrench`` (B, 6) boxes of the external
        wrench (N, N m, world frame; default the robot's ``external_wrench``), which
        enters the equilibrium rows additively (the Jacobians do not depend on it).
        ``anchors``, ``attachments`` (B, n, 3), ``com`` (B, 3) and ``com_mass`` (B,):
        boxes of the geometry per row, as in
        :meth:`~cdpr_accuracy.kinematics.residual.Residual.evaluate` (numpy code);
        ``geometry_jacobian`` (with per-row geometry and ``jacobian``) encloses the
        geometry columns too.
        """
        geometry = {k: v for k, v in (("anchors", anchors), ("attachments", attachments),
                                      ("com", com), ("com_mass", com_mass)) if v is not None}
        with np.errstate(all="ignore"):
            ev = self._evaluate(y, l0, e, jacobian, geometry_jacobian=geometry_jacobian,
                                **geometry)
            w = self.robot.external_wrench
            if wrench is None and not np.any(w):
                return ev
            wb = _pt(w) if wrench is None else wrench
            wb = wb[..., PLANAR_EQ_ROWS] if self.robot.planar else wb
            h = concatenate([ev.h[:, :2 * self.n], ev.h[:, 2 * self.n:] + wb], 1)
            return IntervalResidualEval(h, ev.jac, ev.jac_l0, ev.jac_e, ev.jac_k, ev.jac_a,
                                        ev.jac_b, ev.jac_g, ev.jac_m)

    def _evaluate_compiled(self, y: IA, l0: IA, e: IA, jacobian: bool
                           ) -> IntervalResidualEval:
        shape = (y.shape[0], self.n)
        h, jac, jl0, je, jk = compiled_residual.evaluate_bounds(
            self.kernel_geometry(), y.pairs(), l0.broadcast_to(shape).pairs(),
            e.broadcast_to(shape).pairs(), jacobian)
        return IntervalResidualEval(_from(h), _from(jac) if jacobian else None, _from(jl0),
                                    _from(je), _from(jk))

    def _evaluate(self, y: IA, l0: IA, e: IA, jacobian: bool, anchors: IA | None = None,
                  attachments: IA | None = None, com: IA | None = None,
                  com_mass: IA | None = None,
                  geometry_jacobian: bool = False) -> IntervalResidualEval:
        per_row = not (anchors is None and attachments is None and com is None)
        if self.compiled and not per_row:
            return self._evaluate_compiled(y, l0, e, jacobian)
        robot, n, dof = self.robot, self.n, self.dof
        batch = y.shape[0]
        pose, fx, fz = y[:, :dof], y[:, dof:dof + n], y[:, dof + n:]
        sp, coeffs, k, k2, rb = self.rotated_attachments(pose, attachments)
        eye = np.eye(3)
        a_pts = self.anchors[None] if anchors is None else anchors
        delta = sp[:, None, 0:3] + rb - a_pts
        dx, dy, dz = delta[..., 0], delta[..., 1], delta[..., 2]
        xh = (dx.sqr() + dy.sqr()).sqrt()
        u0, u1 = _horizontal_direction(dx, dy)
        if jacobian:
            cab, partials = interval_cable_with_partials(fx, fz, l0, e, self.area, self.weight)
        else:
            cab, partials = interval_cable(fx, fz, l0, e, self.area, self.weight), None
        f = concatenate([(-(fx * u0))[..., None], (-(fx * u1))[..., None], (-fz)[..., None]], -1)
        force = f.sum(axis=1) - _place((3,), [((2,), self.mass_g)])
        skrb = skew(rb)                                                # (B, n, 3, 3)
        mom = small_matmul(skrb, f[..., None])[..., 0].sum(axis=1)
        rot = rg = w_com = None
        if per_row:
            rot = k * coeffs[:, 0, None, None] + k2 * coeffs[:, 1, None, None] + eye
        if com is not None:                  # the weight acts at C + R g
            assert rot is not None
            rg = small_matmul(rot, com[..., None])[..., 0]                  # (B, 3)
            m_g = (self.mass_g * np.ones(batch) if com_mass is None
                   else com_mass * float(robot.gravity))
            w_com = _place((batch, 3), [((slice(None), 2), -m_g)])
            mom = mom + small_matmul(skew(rg), w_com[..., None])[..., 0]
        eq6 = concatenate([force, mom], -1)
        eq = eq6[:, PLANAR_EQ_ROWS] if robot.planar else eq6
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
            pcols, frows, mrows = PLANAR_POSE_COLS, np.array([0, 2]), np.array([1])
        else:
            pcols, frows, mrows = np.arange(6), np.arange(3), np.arange(3)
        npc = len(pcols)
        jl = k * coeffs[:, 1, None, None] + k2 * coeffs[:, 2, None, None] + eye
        drb_dr = -small_matmul(skrb, jl[:, None])                                # (B, n, 3, 3)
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
        dm_dpose = (small_matmul(sk_m, dfp) - small_matmul(skew(f)[..., mrows, :], drb)).sum(axis=1)
        if rg is not None:
            # d((R g) x W)/dr = -[W]x d(R g)/dr, d(R g)/dr = -[R g]x J_l
            assert w_com is not None
            d_rg = small_matmul(skew(w_com), small_matmul(skew(rg), jl))           # (B, 3, 3)
            full_g = concatenate([IA(np.zeros((batch, 3, 3))), d_rg], -1)[:, mrows][..., pcols]
            dm_dpose = dm_dpose + full_g
        dm_dfx = small_matmul(sk_m, dfx[..., None])[..., 0]                      # (B, n, M)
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
            neg = PLANAR_POSE_SIGN < 0                                  # theta = -ry
            lo3, hi3 = lo[:, :, 0:3].copy(), hi[:, :, 0:3].copy()
            lo[:, :, 0:3] = np.where(neg, -hi3, lo3)
            hi[:, :, 0:3] = np.where(neg, -lo3, hi3)
        if not (per_row and geometry_jacobian):
            return IntervalResidualEval(h, IA(lo, hi), jac_l0, jac_e, jac_k)
        assert rot is not None
        cols = self._geometry_columns(batch, u0, u1, p00, p01, p11, fx, f, skrb, rot, rg,
                                      w_com)
        return IntervalResidualEval(h, IA(lo, hi), jac_l0, jac_e, jac_k, *cols)

    def _geometry_columns(self, batch, u0, u1, p00, p01, p11, fx, f, skrb, rot, rg, w_com):
        """Enclosures of dH/dA_i, dH/db_i (B, N, n, 3), dH/dg (B, N, 3) and of the moment
        of the centre-of-mass offset per kg (B, N): the formulas of
        :meth:`~cdpr_accuracy.kinematics.residual.Residual._geometry_columns` on boxes.
        """
        n = self.n
        rows6 = 2 * n + 6
        zero = IA(np.zeros(u0.shape))
        one = IA(np.ones(u0.shape))
        # D_i = dH/d delta_i: (B, n, rows6, 3), assembled per row block
        u3 = concatenate([u0[..., None], u1[..., None], zero[..., None]], -1)        # (B,n,3)
        ez = concatenate([zero[..., None], zero[..., None], one[..., None]], -1)
        proj = concatenate([concatenate([p00[..., None], p01[..., None], zero[..., None]],
                                        -1)[..., None, :],
                            concatenate([p01[..., None], p11[..., None], zero[..., None]],
                                        -1)[..., None, :],
                            concatenate([zero[..., None]] * 3, -1)[..., None, :]], -2)
        df = -(fx[..., None, None] * proj)                                         # (B,n,3,3)
        dm = small_matmul(skrb, df)                                                # (B,n,3,3)
        lo = np.zeros((batch, n, rows6, 3))
        hi = np.zeros_like(lo)
        idx = np.arange(n)
        lo[:, idx, idx, :], hi[:, idx, idx, :] = (-u3).lo, (-u3).hi
        lo[:, idx, n + idx, :], hi[:, idx, n + idx, :] = (-ez).lo, (-ez).hi
        lo[:, :, 2 * n:2 * n + 3], hi[:, :, 2 * n:2 * n + 3] = df.lo, df.hi
        lo[:, :, 2 * n + 3:], hi[:, :, 2 * n + 3:] = dm.lo, dm.hi
        d_delta = IA(lo, hi)
        jac_a = -d_delta
        jac_b = small_matmul(d_delta, rot[:, None])                                # (B,n,r,3)
        direct = -small_matmul(skew(f), rot[:, None])                              # (B,n,3,3)
        lo_b, hi_b = jac_b.lo.copy(), jac_b.hi.copy()
        mb = jac_b[:, :, 2 * n + 3:] + direct
        lo_b[:, :, 2 * n + 3:], hi_b[:, :, 2 * n + 3:] = mb.lo, mb.hi
        jac_b = IA(lo_b, hi_b)
        lo_g = np.zeros((batch, rows6, 3))
        hi_g = np.zeros_like(lo_g)
        lo_m = np.zeros((batch, rows6))
        hi_m = np.zeros_like(lo_m)
        if rg is not None:
            g_m = -small_matmul(skew(w_com), rot)                                  # (B, 3, 3)
            lo_g[:, 2 * n + 3:], hi_g[:, 2 * n + 3:] = g_m.lo, g_m.hi
            wz = _place((batch, 3), [((slice(None), 2), IA(np.full(batch,
                                                                   -float(self.robot.gravity))))])
            m_m = small_matmul(skew(rg), wz[..., None])[..., 0]
            lo_m[:, 2 * n + 3:], hi_m[:, 2 * n + 3:] = m_m.lo, m_m.hi
        # (B, n, rows, 3) -> (B, rows, n, 3), the robot's rows
        jac_a, jac_b = (IA(x.lo.transpose(0, 2, 1, 3), x.hi.transpose(0, 2, 1, 3))
                        for x in (jac_a, jac_b))
        jac_g, jac_m = IA(lo_g, hi_g), IA(lo_m, hi_m)
        if self.robot.planar:
            rows = np.concatenate([np.arange(2 * n), 2 * n + PLANAR_EQ_ROWS])
            jac_a, jac_b, jac_g, jac_m = jac_a[:, rows], jac_b[:, rows], jac_g[:, rows], \
                jac_m[:, rows]
        return jac_a, jac_b, jac_g, jac_m


def slope_coordinates(y: np.ndarray | IA, dof: int = 3) -> np.ndarray | IA:
    """Unknowns ``(pose, Fx, Fz)`` to the slope coordinates ``v = (pose, Fx, t)``,
    ``t = Fz / Fx`` the slope of the cable at its platform end (float arrays or
    interval boxes, last axis N = dof + 2n; ``Fx > 0`` is the caller's condition;
    ``dof`` 3 for planar robots, 6 for spatial ones).
    """
    f = dof + (y.shape[-1] - dof) // 2
    if isinstance(y, IA):
        return concatenate([y[..., :f], y[..., f:] / y[..., dof:f]], -1)
    return np.concatenate([y[..., :f], y[..., f:] / y[..., dof:f]], -1)


def force_coordinates(v: np.ndarray | IA, dof: int = 3) -> np.ndarray | IA:
    """Inverse of :func:`slope_coordinates`: ``Fz = Fx t``."""
    f = dof + (v.shape[-1] - dof) // 2
    if isinstance(v, IA):
        return concatenate([v[..., :f], v[..., f:] * v[..., dof:f]], -1)
    return np.concatenate([v[..., :f], v[..., f:] * v[..., dof:f]], -1)


def slope_jacobian(jac: np.ndarray | IA, v: np.ndarray | IA, dof: int = 3
                   ) -> np.ndarray | IA:
    """``dH/dv = dH/dy . dy/dv`` (..., N, N) from ``jac = dH/dy`` and ``v``: the Fx
    columns gain ``t dH/dFz``, the t columns are ``Fx dH/dFz`` (floats or intervals).
    """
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
    ``dFz = t dFx + Fx dt``.
    """
    f = dof + (v.shape[-1] - dof) // 2
    fx, t = v[..., dof:f, None], v[..., f:, None]
    return concatenate([dv[..., :f, :], t * dv[..., dof:f, :] + fx * dv[..., f:, :]], -2)


def rotate_rows(x: np.ndarray | IA, tau: np.ndarray, n: int, axis: int = -1
                ) -> np.ndarray | IA:
    """``P x`` for the row transform ``P`` that adds ``tau_i`` times the z equation of
    cable i (row ``n + i``) to its x equation (row ``i``), along ``axis`` of ``x``
    (floats or intervals; ``tau`` (B, n) floats, B the leading axis of ``x``).

    ``P`` is unit triangular, so ``P H = 0`` has the solutions of ``H = 0``. With
    ``tau_i`` the cable's slope, the sag's second derivatives in the force nearly
    cancel in the rotated row (the sag moves the chord across the cable, to first
    order), which the interval Hessian of the separate rows cannot see.
    """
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
