"""Enclosures of the solution branch and of its sensitivities over parameter boxes.

For a box P of uncertain parameters and a float solution ``y_c`` at its centre, a
successful Krawczyk test (:func:`~cdpr_accuracy.certify.krawczyk.prove_boxes`) on a
box Y around ``y_c`` proves that for every ``p in P`` exactly one solution ``y(p)``
lies in Y, and encloses all of them. On that enclosure the implicit-function theorem
gives the sensitivities ``dy/dp = -J_y^-1 J_p``; they are enclosed by the
preconditioned fixed point ``X = -C J_p + (I - C J_y) X``: with
``rho = ||I - C J_y||_inf < 1``, every column satisfies ``||X_j|| <= ||B_j|| / (1 - rho)``
(``B = -C J_p``) and hence ``X in B + (I - C J_y) [-xi, xi]``.

These are the building blocks of step 2 (MODEL.md section 5): a sensitivity of
constant sign over a sub-box sends the extremum to one of its faces, and the
enclosure bounds every pose component and tension over the sub-box.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ..kinematics.residual import Residual
from ..uncertainty.parameters import ParameterSpace
from .interval import IntervalArray as IA
from .interval_model import IntervalResidual
from .krawczyk import prove_boxes

__all__ = ["BranchEnclosure", "enclose_branch"]


@dataclass
class BranchEnclosure:
    """``ok`` (B,): the enclosure is proven. ``y`` (B, N): encloses the unique solution
    in ``box`` for every parameter vector of the box (units of the unknowns: m, rad,
    N). ``dy_dp`` (B, N, m): encloses dy/dp over the parameter box (per Pa for moduli,
    per m for rest lengths), or the whole line where it could not be bounded
    (``sens_ok`` False)."""

    ok: np.ndarray
    y: IA
    box: IA
    dy_dp: IA | None
    sens_ok: np.ndarray | None
    tests: int


def _parameter_columns(space: ParameterSpace, jac_l0, jac_e):
    """dH/dp columns (..., N, m) from per-cable parameter Jacobians (floats or IA)."""
    cols = []
    for par in space.parameters:
        src = jac_e if par.kind == "E" else jac_l0
        cols.append(src[..., :, par.cable])
    return cols


def enclose_branch(space: ParameterSpace, y_center: np.ndarray, p_lo: np.ndarray,
                   p_hi: np.ndarray, sensitivities: bool = True, rounds: int = 4,
                   margin: float = 1.5) -> BranchEnclosure:
    """Enclose the solution branch through ``y_center`` (B, N) (a float solution at
    the centre of each parameter box ``[p_lo, p_hi]`` (B, m)) over the whole box."""
    res = Residual(space.robot)
    ires = IntervalResidual(space.robot)
    y_center = np.atleast_2d(np.asarray(y_center, float))
    batch, size = y_center.shape
    p_lo, p_hi = np.atleast_2d(p_lo), np.atleast_2d(p_hi)
    l0_lo, e_lo = space.cable_parameters(p_lo)
    l0_hi, e_hi = space.cable_parameters(p_hi)
    l0, e = IA(l0_lo, l0_hi), IA(e_lo, e_hi)
    ev = res.evaluate(y_center, l0.mid(), e.mid(), parameter_jacobian=True)
    with np.errstate(all="ignore"):
        try:
            precond = np.linalg.inv(ev.jac)
        except np.linalg.LinAlgError:
            precond = np.full_like(ev.jac, np.nan)
    usable = np.all(np.isfinite(precond), axis=(1, 2))
    precond = np.where(usable[:, None, None], precond, 0.0)
    # first box from the float sensitivities (the Krawczyk test decides)
    jp = np.stack(_parameter_columns(space, ev.jac_l0, ev.jac_e), axis=-1)     # (B, N, m)
    sens = -precond @ jp
    half = 0.5 * (p_hi - p_lo)
    rad = margin * np.abs(sens) @ half[..., None]
    rad = rad[..., 0] + 1e-9 * (1.0 + np.abs(y_center))
    box = IA(y_center - rad, y_center + rad)
    proof = prove_boxes(ires, box, y_center, l0, e, precond, usable=usable, rounds=rounds)
    encl = proof.image.intersect(proof.box)
    encl = IA(np.where(proof.ok[:, None], encl.lo, -np.inf),
              np.where(proof.ok[:, None], encl.hi, np.inf))
    if not sensitivities or space.m == 0:
        return BranchEnclosure(proof.ok, encl, proof.box, None, None, proof.tests)
    # IFT sensitivities over the enclosure
    safe = IA(np.where(proof.ok[:, None], encl.lo, y_center),
              np.where(proof.ok[:, None], encl.hi, y_center))
    iev = ires.evaluate(safe, l0, e, jacobian=True)
    jp_i = _stack_cols(_parameter_columns(space, iev.jac_l0, iev.jac_e))           # (B, N, m)
    bmat = -(precond @ jp_i)
    rmat = np.eye(size) - precond @ iev.jac                                        # (B, N, N)
    rho = rmat.abs().sum(axis=-1)                                                  # (B, N)
    rho_up = np.max(rho.hi, axis=-1)
    ok_s = proof.ok & (rho_up < 1.0)
    denom = 1.0 - IA(np.where(ok_s, rho_up, 0.0))                                 # > 0
    bmax = np.max(bmat.abs().hi, axis=-2)                                          # (B, m)
    xi = (IA(bmax) / denom[:, None]).hi                                            # (B, m)
    xi = np.where(ok_s[:, None], xi, 0.0)
    xbox = IA(-np.broadcast_to(xi[:, None, :], bmat.shape),
              np.broadcast_to(xi[:, None, :], bmat.shape))
    dy_dp = bmat + rmat @ xbox
    dy_dp = IA(np.where(ok_s[:, None, None], dy_dp.lo, -np.inf),
               np.where(ok_s[:, None, None], dy_dp.hi, np.inf))
    return BranchEnclosure(proof.ok, encl, proof.box, dy_dp, ok_s, proof.tests + len(safe))


def _stack_cols(cols) -> IA:
    return IA(np.stack([c.lo for c in cols], axis=-1), np.stack([c.hi for c in cols], axis=-1))
