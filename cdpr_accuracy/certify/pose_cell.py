"""Certified enclosure of the IK over a cell of poses (docs/method.md §13).

A cell is a box ``X = [lo, hi]`` of nominal poses (m, rad; world frame, z up). With a
resolution that fixes values (``fixed_vertical_force``, ``fixed_lengths``) the IK is a
square system in the free unknowns ``z`` (rest lengths, Fx, the Fz not fixed) with the
pose as parameter; :func:`enclose_ik_over_cell` proves with the parametric Krawczyk
operator (mean-value form in the pose, ``z~``, ``x~`` the float IK and the centre)

    K(Z, X) = z~ - C H(z~, x~) - (C J_x(Z, X)) (X - x~) + (I - C J_z(Z, X)) (Z - z~)

that for every pose of the cell exactly one IK solution lies in ``Z``, so that the rest
lengths of every pose of the cell lie in the box of the ``L0`` rows of ``K``. The
length-box verifier (§9), started at the IK solution of the centre, then bounds the
error at every pose of the cell (the argument is in §13).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ..kinematics.inverse import solve_inverse_kinematics
from ..kinematics.residual import Residual
from ..model.robot import RobotModel
from ..model.scenario import Redundancy
from .interval import IntervalArray as IA
from .interval import matvec, round_down, round_up
from .interval_residual import IntervalResidual
from .krawczyk import preconditioners

__all__ = ["CellIK", "CELL_RESOLUTIONS", "enclose_ik_over_cell"]

#: the IK resolutions whose IK is a square system (a cell needs one of them)
CELL_RESOLUTIONS = ("fixed_vertical_force", "fixed_lengths")
#: epsilon-inflation of the Krawczyk iterations: each side moves out by this share of
#: the width, plus a few ulps of the bound
_INFLATE = 0.1
_ITERATIONS = 12


def _widen(box: IA) -> IA:
    """The box widened by ``_INFLATE`` of its width and ``1e-12 (1 + |bound|)``."""
    pad = _INFLATE * (box.hi - box.lo)
    return IA(round_down(box.lo - pad - 1e-12 * (1 + np.abs(box.lo))),
              round_up(box.hi + pad + 1e-12 * (1 + np.abs(box.hi))))


@dataclass
class CellIK:
    """The outcome of :func:`enclose_ik_over_cell`: ``ok`` (the IK of every pose of the
    cell proven unique in the boxes), ``message`` (why not), ``lengths`` (n, 2) the box
    of rest lengths (m), ``fx``, ``fz`` (n, 2) the boxes of the forces at B (N).
    """

    ok: bool
    message: str
    lengths: np.ndarray
    fx: np.ndarray
    fz: np.ndarray


def _columns(robot: RobotModel, redundancy: Redundancy) -> tuple[np.ndarray, np.ndarray,
                                                                   np.ndarray]:
    """Free unknowns of the square IK: indices into (L0 (n), Fx (n), Fz (n)) and the
    fixed ones with their values.
    """
    n = robot.n_cables
    idx = np.array([robot.cable_index(c) for c in redundancy.cables], dtype=int)
    off = 2 * n if redundancy.kind == "fixed_vertical_force" else 0
    fixed = off + idx
    free = np.setdiff1d(np.arange(3 * n), fixed)
    return free, fixed, np.asarray(redundancy.values, dtype=float)


def _split(w: IA | np.ndarray, n: int):
    return w[..., :n], w[..., n:2 * n], w[..., 2 * n:]


def enclose_ik_over_cell(robot: RobotModel, lo: np.ndarray, hi: np.ndarray,
                         redundancy: Redundancy, centre_l0: np.ndarray,
                         centre_fx: np.ndarray, centre_fz: np.ndarray) -> CellIK:
    """Prove the IK over the cell of poses ``[lo, hi]`` (dof,) (m, rad) with a
    resolution that fixes values, from the float IK at the centre (rest lengths m,
    forces at B N). The first box is the hull of the float IK at the centre and at the
    corners of the cell (its axes of nonzero width).
    """
    n, dof = robot.n_cables, robot.dof
    nan = np.full((n, 2), np.nan)
    if redundancy.kind not in CELL_RESOLUTIONS:
        return CellIK(False, f"a cell needs an IK resolution that fixes values "
                      f"({', '.join(CELL_RESOLUTIONS)}), not {redundancy.describe()}",
                      nan, nan, nan)
    free, fixed, values = _columns(robot, redundancy)
    if len(free) != 2 * n + dof:
        return CellIK(False, f"{redundancy.describe()} fixes {len(fixed)} values; a cell "
                      f"needs exactly {n - dof} (a square IK)", nan, nan, nan)
    res, ires = Residual(robot), IntervalResidual(robot)
    e = np.asarray(robot.young_moduli, float)
    x_c = 0.5 * (lo + hi)
    w_c = np.concatenate([centre_l0, centre_fx, centre_fz])
    w_c[fixed] = values
    z_c = w_c[free]
    # the float Jacobian in z at the centre and its inverse
    l0c, fxc, fzc = _split(w_c, n)
    ev = res.evaluate(res.pack(x_c, fxc, fzc)[None], l0c[None], e[None],
                      parameter_jacobian=True)
    assert ev.jac_l0 is not None
    jz_full = np.concatenate([ev.jac_l0[0], ev.dh_dy()[0][:, dof:]], axis=1)
    precond, good = preconditioners(jz_full[:, free][None])
    if not good[0]:
        return CellIK(False, "the IK Jacobian at the centre of the cell is singular", nan,
                      nan, nan)
    cmat = precond[0]
    xbox = IA(round_down(np.minimum(lo, hi)), round_up(np.maximum(lo, hi)))
    xc = IA(x_c)
    sols = [z_c]
    wide = np.flatnonzero(hi > lo)
    for k in range(1 << len(wide)):
        corner = np.array(lo, dtype=float)
        for j, axis in enumerate(wide):
            if k >> j & 1:
                corner[axis] = hi[axis]
        got = solve_inverse_kinematics(robot, corner, redundancy)
        if got.success:
            sols.append(np.concatenate([got.lengths, got.fx, got.fz])[free])
    zbox = IA(np.min(sols, axis=0), np.max(sols, axis=0))
    fixed_iv = IA(values)
    eye = np.eye(len(free))

    def full(z: IA) -> IA:
        parts_lo = np.empty(3 * n)
        parts_hi = np.empty(3 * n)
        parts_lo[free], parts_hi[free] = z.lo, z.hi
        parts_lo[fixed], parts_hi[fixed] = fixed_iv.lo, fixed_iv.hi
        return IA(parts_lo, parts_hi)

    def evaluate(x: IA, z: IA):
        w = full(z)
        l0, fx, fz = _split(w, n)
        y = IA(np.concatenate([x.lo, fx.lo, fz.lo]), np.concatenate([x.hi, fx.hi, fz.hi]))
        return ires.evaluate(y[None], l0[None], IA(e)[None], jacobian=True)

    centre_h = evaluate(xc, IA(z_c)).h[0]
    ch = matvec(cmat, centre_h)

    def image(zb: IA) -> IA:
        evb = evaluate(xbox, zb)
        assert evb.jac is not None
        jz = IA(np.concatenate([evb.jac_l0.lo[0], evb.jac.lo[0][:, dof:]], axis=1)[:, free],
                np.concatenate([evb.jac_l0.hi[0], evb.jac.hi[0][:, dof:]], axis=1)[:, free])
        jx = evb.jac[0][:, :dof]
        return (z_c - ch - matvec(cmat @ jx, xbox - x_c)
                + matvec(eye - cmat @ jz, zb - z_c))

    def inside(img: IA, zb: IA) -> bool:
        return bool(np.all((zb.lo < img.lo) & (img.hi < zb.hi)))

    why = "the Krawczyk image never fell inside its box"
    proven = None
    for _ in range(_ITERATIONS):
        zbox = _widen(zbox)
        kimg = image(zbox)
        if (np.any(kimg.is_nan()) or not np.all(np.isfinite(kimg.lo) & np.isfinite(kimg.hi))
                or np.any(kimg.hi - kimg.lo > 4.0 * (zbox.hi - zbox.lo) + 1e-9)):
            why = ("the Krawczyk image of the IK diverges (a cell too large for one "
                   "enclosure, or a cable near slack in it)")
            break
        if inside(kimg, zbox):
            proven = kimg
            break
        zbox = zbox.hull(kimg)
    if proven is None:
        return CellIK(False, f"IK over the cell not proven: {why}", nan, nan, nan)
    # tighten: K(Z) inside Z holds every solution, so does K(K(Z)) when inside K(Z)
    for _ in range(3):
        tighter = image(proven)
        if not inside(tighter, proven):
            break
        proven = tighter
    w = full(proven)
    l0, fx, fz = _split(w, n)
    if np.any(l0.lo <= 0) or np.any(fx.lo <= 0):
        return CellIK(False, "the IK over the cell reaches a non-positive rest length or "
                      "horizontal force", nan, nan, nan)
    return CellIK(True, "", np.stack([l0.lo, l0.hi], -1), np.stack([fx.lo, fx.hi], -1),
                  np.stack([fz.lo, fz.hi], -1))
