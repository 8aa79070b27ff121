"""The square residual ``H(X, F; L0, E)`` of the statics and its Jacobians (docs/method.md §3).

Unknowns ``y = (X, Fx_1..Fx_n, Fz_1..Fz_n)`` (pose in the robot's dof order, then the
forces on the cables at B, N). Equations (rows), in this order:

- ``x(Fx_i, Fz_i; L0_i, E_i) - x_i(X) = 0`` for every cable (Irvine, horizontal),
- ``z(Fx_i, Fz_i; L0_i, E_i) - z_i(X) = 0`` for every cable (Irvine, vertical),
- the equilibrium of the platform under gravity and the external wrench ``(F, M)``:
  ``sum f_i + m g + F = 0`` and ``sum (R b_i) x f_i + M = 0`` (moments about C), with
  ``f_i = -(Fx_i u_i + Fz_i e_z)`` the force of cable i on the platform and ``u_i`` the
  horizontal unit vector from A_i towards B_i. ``(F, M)`` is the robot's
  ``external_wrench`` unless an evaluation gives its own (the load parameters).

Everything is evaluated on a batch: arrays have a leading batch axis of size B,
so the walk over status codes can solve many codes with one call. The planar
robot is the spatial one restricted to ``y = 0, rx = rz = 0`` (see
:mod:`cdpr_accuracy.model.robot` for the sign of ``theta``).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ..model.cable import CableState, evaluate_cable
from ..model.robot import RobotModel
from . import compiled as _compiled

__all__ = ["Residual", "ResidualEval", "rotation_matrix", "left_jacobian_so3",
           "rotation_log"]

# Spatial pose columns used by the planar robot and their signs (theta = -ry).
PLANAR_POSE_COLS = np.array([0, 2, 4])
PLANAR_POSE_SIGN = np.array([1.0, 1.0, -1.0])
# Equilibrium rows kept for the planar robot: force x, force z, moment about y.
PLANAR_EQ_ROWS = np.array([0, 2, 4])


def _skew(v: np.ndarray) -> np.ndarray:
    """Batched cross-product matrices ``[v]x`` of shape (..., 3, 3)."""
    k = np.zeros(v.shape + (3,))
    k[..., 0, 1], k[..., 0, 2] = -v[..., 2], v[..., 1]
    k[..., 1, 0], k[..., 1, 2] = v[..., 2], -v[..., 0]
    k[..., 2, 0], k[..., 2, 1] = -v[..., 1], v[..., 0]
    return k


def _cross(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """Cross products along the last axis (cheaper than np.cross on small arrays)."""
    out = np.empty(np.broadcast_shapes(a.shape, b.shape))
    out[..., 0] = a[..., 1] * b[..., 2] - a[..., 2] * b[..., 1]
    out[..., 1] = a[..., 2] * b[..., 0] - a[..., 0] * b[..., 2]
    out[..., 2] = a[..., 0] * b[..., 1] - a[..., 1] * b[..., 0]
    return out


def _rot_coeffs(r: np.ndarray):
    th2 = np.sum(r * r, axis=-1)
    th = np.sqrt(th2)
    small = th2 < 1e-8
    ths = np.where(small, 1.0, th)
    # sin(t)/t, (1-cos t)/t^2, (t - sin t)/t^3 with Taylor series near 0
    s1 = np.where(small, 1.0 - th2 / 6.0 + th2 * th2 / 120.0, np.sin(ths) / ths)
    s2 = np.where(small, 0.5 - th2 / 24.0 + th2 * th2 / 720.0,
                  (1.0 - np.cos(ths)) / (ths * ths))
    s3 = np.where(small, 1.0 / 6.0 - th2 / 120.0 + th2 * th2 / 5040.0,
                  (ths - np.sin(ths)) / (ths ** 3))
    return s1, s2, s3


def rotation_matrix(r: np.ndarray) -> np.ndarray:
    """Rotation matrices ``exp([r]x)`` of rotation vectors r (..., 3) (rad)."""
    r = np.asarray(r, dtype=float)
    s1, s2, _ = _rot_coeffs(r)
    k = _skew(r)
    return np.eye(3) + s1[..., None, None] * k + s2[..., None, None] * (k @ k)


def left_jacobian_so3(r: np.ndarray) -> np.ndarray:
    """Left Jacobian ``J_l(r)`` of SO(3): ``d exp([r]x) = [J_l(r) dr]x exp([r]x)``."""
    _, s2, s3 = _rot_coeffs(r)
    k = _skew(r)
    return np.eye(3) + s2[..., None, None] * k + s3[..., None, None] * (k @ k)


def rotation_log(rot: np.ndarray) -> np.ndarray:
    """Rotation vector (..., 3) of rotation matrices (..., 3, 3), angle in [0, pi)."""
    rot = np.asarray(rot, dtype=float)
    tr = np.clip((np.trace(rot, axis1=-2, axis2=-1) - 1.0) / 2.0, -1.0, 1.0)
    th = np.arccos(tr)
    v = np.stack([rot[..., 2, 1] - rot[..., 1, 2], rot[..., 0, 2] - rot[..., 2, 0],
                  rot[..., 1, 0] - rot[..., 0, 1]], -1)
    small = th < 1e-6
    scale = np.where(small, 0.5 + th * th / 12.0, th / (2.0 * np.sin(np.where(small, 1.0, th))))
    return scale[..., None] * v


@dataclass
class ResidualEval:
    """Residual evaluated on a batch (B = batch size, N = 2n + dof, n cables).

    ``h`` (B, N); ``jac`` (B, N, N) = dH/dy; ``jac_l0`` and ``jac_e`` (B, N, n) =
    dH/dL0 and dH/dE; ``cable`` the Irvine state (arrays (B, n)); ``horizontal``
    (B, n) the horizontal distance x_i(X) from A_i to B_i (m), ``vertical`` z_i(X).
    With ``geometry_jacobian``: ``jac_a`` and ``jac_b`` (B, N, n, 3) = dH/dA_i (world
    coordinates) and dH/db_i (platform-frame coordinates), ``jac_g`` (B, N, 3) =
    dH/dg of the centre-of-mass offset (platform frame), ``jac_m`` (B, N) the moment of
    that offset per kg of platform mass (the mass's column beyond its constant one).
    """

    h: np.ndarray
    jac: np.ndarray | None
    jac_l0: np.ndarray | None
    jac_e: np.ndarray | None
    cable: CableState
    horizontal: np.ndarray
    vertical: np.ndarray
    jac_a: np.ndarray | None = None
    jac_b: np.ndarray | None = None
    jac_g: np.ndarray | None = None
    jac_m: np.ndarray | None = None

    def dh_dy(self) -> np.ndarray:
        """``jac``, which every evaluation with ``jacobian=True`` (the default) has."""
        if self.jac is None:
            raise ValueError("the residual was evaluated without its Jacobian")
        return self.jac


class Residual:
    """``H(X, F; L0, E)`` for one robot description; batched evaluation.

    ``compiled`` (default: the kernels are enabled, :data:`~.compiled.ENABLED`)
    evaluates with the compiled kernel of :mod:`~.compiled`; ``compiled=False`` with
    the numpy code below (the reference the kernel is tested against). The two agree
    to rounding (about 1e-14 relative), not bit for bit.
    """

    def __init__(self, robot: RobotModel, compiled: bool | None = None):
        self.robot = robot
        self.n = robot.n_cables
        self.dof = robot.dof
        self.size = 2 * self.n + self.dof
        self.compiled = _compiled.ENABLED if compiled is None else bool(compiled)
        self._geom = _compiled.robot_geometry(robot) if self.compiled else None

    # -- layout helpers --------------------------------------------------------------
    def split(self, y: np.ndarray):
        """Split unknowns (B, N) into pose (B, dof), Fx (B, n), Fz (B, n)."""
        d, n = self.dof, self.n
        return y[..., :d], y[..., d:d + n], y[..., d + n:d + 2 * n]

    def pack(self, pose, fx, fz) -> np.ndarray:
        """The unknowns ``y = (X, Fx, Fz)`` from their parts (the inverse of ``split``)."""
        return np.concatenate([np.asarray(pose, float), np.asarray(fx, float),
                               np.asarray(fz, float)], axis=-1)

    def spatial_pose(self, pose: np.ndarray) -> np.ndarray:
        """(B, 6) spatial pose (position, rotation vector) of robot poses (B, dof)."""
        pose = np.asarray(pose, dtype=float)
        if not self.robot.planar:
            return pose
        out = np.zeros(pose.shape[:-1] + (6,))
        out[..., PLANAR_POSE_COLS] = pose * PLANAR_POSE_SIGN
        return out

    def platform_points(self, pose: np.ndarray):
        """World positions of the attachments B_i (B, n, 3) and R b_i (B, n, 3)."""
        sp = self.spatial_pose(pose)
        rot = rotation_matrix(sp[..., 3:6])
        rb = np.einsum("...jk,ik->...ij", rot, self.robot.attachments)
        return sp[..., None, 0:3] + rb, rb

    # -- evaluation ------------------------------------------------------------------
    def evaluate(self, y: np.ndarray, l0: np.ndarray, young: np.ndarray,
                 jacobian: bool = True, parameter_jacobian: bool = False,
                 wrench: np.ndarray | None = None, anchors: np.ndarray | None = None,
                 attachments: np.ndarray | None = None, com: np.ndarray | None = None,
                 com_mass: np.ndarray | None = None,
                 geometry_jacobian: bool = False) -> ResidualEval:
        """Evaluate H (and Jacobians) at unknowns ``y`` (B, N), rest lengths ``l0`` (B, n)
        (m) and moduli ``young`` (B, n) (Pa). ``wrench`` (B, 6) or (6,): the external
        wrench (N, N m, world frame; default the robot's ``external_wrench``). H is affine
        in it with constant coefficients (its Jacobians do not depend on it).
        ``anchors`` and ``attachments`` (B, n, 3) (m; world and platform frame) replace
        the robot's per row; ``com`` (B, 3) (m, platform frame) is the offset of the
        centre of mass from the platform frame's origin (default 0: the weight acts at
        the origin), ``com_mass`` (B,) (kg, default the robot's) the mass whose weight
        acts there (its change from the robot's mass is a force in ``wrench``, so only
        the moment of the offset uses it). ``geometry_jacobian`` adds dH/dA, dH/db,
        dH/dg and the mass's moment column (with the Jacobians). Per-row geometry, a
        centre-of-mass offset or the geometry Jacobian use the numpy code.
        """
        per_row = anchors is not None or attachments is not None or com is not None
        if self._geom is not None and not per_row and not geometry_jacobian:
            ev = self._evaluate_compiled(self._geom, y, l0, young, jacobian,
                                         parameter_jacobian)
        else:
            ev = self._evaluate(y, l0, young, jacobian, parameter_jacobian, anchors,
                                attachments, com, com_mass, geometry_jacobian)
        w = self.robot.external_wrench if wrench is None else wrench
        if wrench is not None or np.any(w):
            rows = PLANAR_EQ_ROWS if self.robot.planar else slice(0, 6)
            ev.h[:, 2 * self.n:] += np.asarray(w, float)[..., rows]
        return ev

    def _evaluate(self, y: np.ndarray, l0: np.ndarray, young: np.ndarray,
                  jacobian: bool, parameter_jacobian: bool,
                  anchors: np.ndarray | None = None, attachments: np.ndarray | None = None,
                  com: np.ndarray | None = None, com_mass: np.ndarray | None = None,
                  geometry_jacobian: bool = False) -> ResidualEval:
        """:meth:`evaluate` with the numpy code, without the external wrench."""
        robot = self.robot
        n = self.n
        y = np.atleast_2d(np.asarray(y, dtype=float))
        batch = y.shape[0]
        l0 = np.broadcast_to(np.asarray(l0, dtype=float), (batch, n))
        young = np.broadcast_to(np.asarray(young, dtype=float), (batch, n))
        a_pts = np.broadcast_to(robot.anchors if anchors is None
                                else np.asarray(anchors, float), (batch, n, 3))
        b_pts = np.broadcast_to(robot.attachments if attachments is None
                                else np.asarray(attachments, float), (batch, n, 3))
        pose, fx, fz = self.split(y)
        sp = self.spatial_pose(pose)
        s1, s2, s3 = _rot_coeffs(sp[:, 3:6])
        kr = _skew(sp[:, 3:6])
        kr2 = kr @ kr
        eye = np.eye(3)
        rot = eye + s1[:, None, None] * kr + s2[:, None, None] * kr2
        rb = rot[:, None, :, :] @ b_pts[..., None]
        rb = rb[..., 0]                                                  # (B, n, 3)
        delta = sp[:, None, 0:3] + rb - a_pts                            # B_i - A_i
        xh = np.hypot(delta[..., 0], delta[..., 1])                      # (B, n)
        with np.errstate(divide="ignore", invalid="ignore"):
            u = delta[..., 0:2] / xh[..., None]                          # (B, n, 2)
        zi = delta[..., 2]
        cs = evaluate_cable(fx, fz, l0, young, robot.areas, robot.weights)
        # forces of the cables on the platform
        f = np.concatenate([-fx[..., None] * u, -fz[..., None]], axis=-1)  # (B, n, 3)
        weight = np.array([0.0, 0.0, -robot.mass * robot.gravity])
        force = f.sum(axis=1) + weight
        moment = _cross(rb, f).sum(axis=1)
        rg = None
        w_com = np.broadcast_to(weight, (batch, 3))
        if com is not None:                      # the weight acts at C + R g
            rg = (rot @ np.broadcast_to(np.asarray(com, float), (batch, 3))[..., None])[..., 0]
            if com_mass is not None:
                w_com = np.zeros((batch, 3))
                w_com[:, 2] = -np.broadcast_to(np.asarray(com_mass, float), (batch,)) \
                    * robot.gravity
            moment = moment + _cross(rg, w_com)
        eq6 = np.concatenate([force, moment], axis=-1)                   # (B, 6)
        eq = eq6[:, PLANAR_EQ_ROWS] if robot.planar else eq6
        h = np.concatenate([cs.x - xh, cs.z - zi, eq], axis=-1)
        if not jacobian:
            return ResidualEval(h, None, None, None, cs, xh, zi)

        nsz = self.size
        jac = np.zeros((batch, 2 * n + 6, 2 * n + 6))   # spatial layout, reduced below
        # d(B_i - A_i)/d(pose6): [I | -[R b_i]x J_l(r)]
        jl = eye + s2[:, None, None] * kr + s3[:, None, None] * kr2       # J_l(r) (B, 3, 3)
        d_rb_dr = -_skew(rb) @ jl[:, None]                                 # (B, n, 3, 3)
        d_delta = np.concatenate([np.broadcast_to(np.eye(3), d_rb_dr.shape), d_rb_dr], -1)
        # row blocks: x-eqs, z-eqs, equilibrium; column blocks: pose6, Fx, Fz
        u3 = np.concatenate([u, np.zeros(u.shape[:-1] + (1,))], axis=-1)  # (B, n, 3)
        jac[:, 0:n, 0:6] = -np.einsum("bik,bikl->bil", u3, d_delta)
        jac[:, n:2 * n, 0:6] = -d_delta[:, :, 2, :]
        idx = np.arange(n)
        jac[:, idx, 6 + idx] = cs.dx_dfx
        jac[:, idx, 6 + n + idx] = cs.dx_dfz
        jac[:, n + idx, 6 + idx] = cs.dx_dfz
        jac[:, n + idx, 6 + n + idx] = cs.dz_dfz
        # d u3 / d pose6 = P (I2 - u u^T)/x_h P^T d_delta
        with np.errstate(divide="ignore", invalid="ignore"):
            proj = np.zeros((batch, n, 3, 3))
            proj[..., 0:2, 0:2] = (np.eye(2) - u[..., :, None] * u[..., None, :]) \
                / xh[..., None, None]
        du = proj @ d_delta                                                # (B, n, 3, 6)
        df_dpose = -fx[..., None, None] * du                               # (B, n, 3, 6)
        df_dfx = -u3                                                       # (B, n, 3)
        df_dfz = np.broadcast_to(np.array([0.0, 0.0, -1.0]), u3.shape)
        r0 = 2 * n
        jac[:, r0:r0 + 3, 0:6] = df_dpose.sum(axis=1)
        jac[:, r0:r0 + 3, 6:6 + n] = np.swapaxes(df_dfx, 1, 2)
        jac[:, r0:r0 + 3, 6 + n:6 + 2 * n] = np.swapaxes(df_dfz, 1, 2)
        # moments m_i = (R b_i) x f_i
        skew_rb = _skew(rb)                                                # (B, n, 3, 3)
        d_rb = np.concatenate([np.zeros_like(d_rb_dr), d_rb_dr], -1)       # (B, n, 3, 6)
        dm_dpose = skew_rb @ df_dpose - _skew(f) @ d_rb
        jac[:, r0 + 3:r0 + 6, 0:6] = dm_dpose.sum(axis=1)
        if rg is not None:
            d_rg_dr = -_skew(rg) @ jl                                      # (B, 3, 3)
            jac[:, r0 + 3:r0 + 6, 3:6] += -_skew(w_com) @ d_rg_dr
        jac_geo = None
        if geometry_jacobian:
            jac_geo = self._geometry_columns(batch, u3, proj, fx, f, skew_rb, rot, rg, w_com)
        jac[:, r0 + 3:r0 + 6, 6:6 + n] = np.swapaxes(
            np.einsum("bikl,bil->bik", skew_rb, df_dfx), 1, 2)
        jac[:, r0 + 3:r0 + 6, 6 + n:6 + 2 * n] = np.swapaxes(
            np.einsum("bikl,bil->bik", skew_rb, df_dfz), 1, 2)
        # reduce spatial layout (pose6 first, eq6 last) to the robot's layout
        if robot.planar:
            rows = np.concatenate([np.arange(2 * n), 2 * n + PLANAR_EQ_ROWS])
            cols = np.concatenate([PLANAR_POSE_COLS, 6 + np.arange(2 * n)])
            jac = jac[:, rows][:, :, cols]
            jac[:, :, 0:3] *= PLANAR_POSE_SIGN
        # spatial: the layout (pose, Fx, Fz) x (x, z, equilibrium) is already the robot's
        jac_l0 = jac_e = None
        if parameter_jacobian:
            jac_l0 = np.zeros((batch, nsz, n))
            jac_e = np.zeros((batch, nsz, n))
            jac_l0[:, idx, idx] = cs.dx_dl0
            jac_l0[:, n + idx, idx] = cs.dz_dl0
            jac_e[:, idx, idx] = cs.dx_de
            jac_e[:, n + idx, idx] = cs.dz_de
        if jac_geo is None:
            return ResidualEval(h, jac, jac_l0, jac_e, cs, xh, zi)
        return ResidualEval(h, jac, jac_l0, jac_e, cs, xh, zi, *jac_geo)

    def _geometry_columns(self, batch, u3, proj, fx, f, skew_rb, rot, rg, w_com):
        """dH/dA_i, dH/db_i (B, N, n, 3), dH/dg (B, N, 3) and the moment of the offset
        per kg of mass (B, N) in the robot's row layout.

        Cable i depends on its anchor and attachment through ``delta_i = C + R b_i -
        A_i``: with ``D_i = dH/d delta_i`` (its x and z rows, the force rows through
        ``u_i``, the moment rows through ``(R b_i) x f_i``), ``dH/dA_i = -D_i`` and
        ``dH/db_i = D_i R`` plus the moment's direct part ``-[f_i]x R``. The centre of
        mass offset moves the weight's point of application: ``d((R g) x W)/dg =
        -[W]x R``, and ``d((R g) x W)/dm = (R g) x (0, 0, -g)``.
        """
        n = self.n
        rows6 = 2 * n + 6
        d_delta = np.zeros((batch, rows6, n, 3))
        idx = np.arange(n)
        d_delta[:, idx, idx, :] = -u3                                       # x rows
        d_delta[:, n + idx, idx, 2] = -1.0                                  # z rows
        df = -fx[..., None, None] * proj                                    # (B, n, 3, 3)
        d_delta[:, 2 * n:2 * n + 3] = df.transpose(0, 2, 1, 3)
        dm = skew_rb @ df                                                   # (B, n, 3, 3)
        d_delta[:, 2 * n + 3:] = dm.transpose(0, 2, 1, 3)
        jac_a = -d_delta
        jac_b = d_delta @ rot[:, None]                                      # (B, rows, n, 3)
        direct = -_skew(f) @ rot[:, None]                                   # (B, n, 3, 3)
        jac_b[:, 2 * n + 3:] += direct.transpose(0, 2, 1, 3)
        jac_g = np.zeros((batch, rows6, 3))
        jac_g[:, 2 * n + 3:] = -_skew(w_com) @ rot
        jac_m = np.zeros((batch, rows6))
        if rg is not None:
            jac_m[:, 2 * n + 3:] = _cross(rg, np.array([0.0, 0.0, -self.robot.gravity]))
        if self.robot.planar:
            rows = np.concatenate([np.arange(2 * n), 2 * n + PLANAR_EQ_ROWS])
            jac_a, jac_b, jac_g, jac_m = (jac_a[:, rows], jac_b[:, rows], jac_g[:, rows],
                                          jac_m[:, rows])
        return jac_a, jac_b, jac_g, jac_m

    def _evaluate_compiled(self, geom: tuple, y: np.ndarray, l0: np.ndarray,
                           young: np.ndarray, jacobian: bool,
                           parameter_jacobian: bool) -> ResidualEval:
        """:meth:`evaluate` with the compiled kernel (:func:`~.compiled.residual`)."""
        y = np.atleast_2d(np.asarray(y, dtype=float))
        batch = y.shape[0]
        l0 = np.broadcast_to(np.asarray(l0, dtype=float), (batch, self.n))
        young = np.broadcast_to(np.asarray(young, dtype=float), (batch, self.n))
        h, jac, jl0, je, cs = _compiled.residual(geom, y, l0, young, jacobian=jacobian)
        state = CableState(*(cs[..., k] for k in range(16)))
        if not jacobian:
            return ResidualEval(h, None, None, None, state, cs[..., 16], cs[..., 17])
        if not parameter_jacobian:
            jl0 = je = None
        return ResidualEval(h, jac, jl0, je, state, cs[..., 16], cs[..., 17])
