"""Parameter boxes in the coordinates q of the certificates (docs/method.md §5).

The certificates work in ``q``: the compliance ``kappa = 1/E`` (1/Pa) for a modulus
(the residual is linear in it), the parameter itself for the others (rest length ``L0``
in m, mass in kg, external force in N and moment in N m). A box
``[p_lo, p_hi]`` of parameters (Pa, m), rows (B, m) in ``ParameterSpace`` order,
maps to the outward-rounded box of q (the upper end in q is the lower end in E);
the centre of a box is its midpoint in q. Also the per-cable boxes of rest lengths
and moduli of a q box, the boxes of its external wrench, and the columns dH/dq of the
residual's parameter Jacobian.
"""

from __future__ import annotations

import numpy as np

from ..model.parameters import ParameterSpace
from .interval import IntervalArray as IA

__all__ = ["box_centres", "cable_boxes", "geometry_box", "q_box", "q_columns", "q_to_p",
           "wrench_box"]


def q_box(space: ParameterSpace, p_lo: np.ndarray, p_hi: np.ndarray) -> IA:
    """Outward-rounded boxes (B, m) of ``q`` (1/Pa for moduli, m for rest lengths)
    for parameter boxes ``[p_lo, p_hi]`` (B, m) (Pa, m).
    """
    p_lo, p_hi = np.atleast_2d(p_lo), np.atleast_2d(p_hi)
    is_e = np.array([par.kind == "E" for par in space.parameters], dtype=bool)
    inv_lo = (1.0 / IA(p_hi)).lo                  # 1 / E_hi, rounded down
    inv_hi = (1.0 / IA(p_lo)).hi
    return IA(np.where(is_e, inv_lo, p_lo), np.where(is_e, inv_hi, p_hi))


def cable_boxes(space: ParameterSpace, q: IA) -> tuple[IA, IA]:
    """Rest-length and modulus boxes (B, n) (m, Pa) for boxes ``q`` (B, m)."""
    batch = q.shape[0]
    n = space.robot.n_cables
    l0_lo = np.tile(space.l0_nominal, (batch, 1))
    l0_hi = l0_lo.copy()
    e_lo = np.tile(space.e_nominal, (batch, 1))
    e_hi = e_lo.copy()
    for j, par in enumerate(space.parameters):
        if par.kind == "E":
            inv = 1.0 / q[:, j]
            e_lo[:, par.cable], e_hi[:, par.cable] = inv.lo, inv.hi
        elif par.kind == "L0":
            l0_lo[:, par.cable], l0_hi[:, par.cable] = q.lo[:, j], q.hi[:, j]
    assert l0_lo.shape[1] == n
    return IA(l0_lo, l0_hi), IA(e_lo, e_hi)


def wrench_box(space: ParameterSpace, q: IA) -> IA | None:
    """Outward-rounded boxes (B, 6) of the external wrench (N, N m, world frame) over
    the boxes ``q`` (B, m); None without load parameters (the robot's own wrench).
    """
    if not space.has_load:
        return None
    robot = space.robot
    batch = q.shape[0]
    w = np.tile(np.asarray(robot.external_wrench, float), (batch, 1))
    lo, hi = w.copy(), w.copy()
    # the force and moment components first: the mass adds to the vertical force
    for j in space.load_indices:
        par = space.parameters[j]
        if par.kind != "mass":
            lo[:, par.component], hi[:, par.component] = q.lo[:, j], q.hi[:, j]
    for j in space.load_indices:
        if space.parameters[j].kind == "mass":
            dw = (q[:, j] - float(robot.mass)) * (-float(robot.gravity)) + IA(lo[:, 2], hi[:, 2])
            lo[:, 2], hi[:, 2] = dw.lo, dw.hi
    return IA(lo, hi)


def geometry_box(space: ParameterSpace, q: IA) -> dict[str, IA]:
    """Boxes of the geometry over the boxes ``q`` (B, m) as keyword arguments of
    :meth:`~cdpr_accuracy.certify.interval_residual.IntervalResidual.evaluate`:
    ``anchors``, ``attachments`` (B, n, 3), ``com`` (B, 3) (m) and ``com_mass`` (B,)
    (kg), those the parameters move (q = p for them); empty without geometry.
    """
    # the geometry places its parameters' values unchanged (no arithmetic, so no
    # rounding): the boxes are the geometry at the lower and at the upper ends
    lo, hi = space.geometry(q.lo), space.geometry(q.hi)
    return {k: IA(lo[k], hi[k]) for k in lo}


def q_columns(space: ParameterSpace, jac_l0: np.ndarray | IA, jac_k: np.ndarray | IA,
              ev: object = None) -> np.ndarray | IA:
    """dH/dq (..., N, m) from the per-cable columns dH/dL0 and dH/dkappa (..., N, n),
    floats or intervals (the type of ``jac_l0``); the load parameters' columns are the
    constant :meth:`~cdpr_accuracy.model.parameters.ParameterSpace.load_columns`
    (exact floats), plus the moment of a centre-of-mass offset for the mass; the
    geometry parameters' columns come from ``ev``, an evaluation with the geometry
    Jacobians (``jac_a``, ``jac_b``, ``jac_g``, ``jac_m``; without them: the whole
    line, floats NaN).
    """
    shape = jac_l0.shape[:-1]
    load = np.broadcast_to(space.load_columns(), shape + (space.m,))
    is_ia = isinstance(jac_l0, IA)
    geo = {k: getattr(ev, k, None) for k in ("jac_a", "jac_b", "jac_g", "jac_m")}

    def part(x, which: str):
        return x if not is_ia else getattr(x, which)

    def column(x, x_k, j: int, which: str) -> np.ndarray:
        p = space.parameters[j]
        bound = {"lo": -np.inf, "hi": np.inf, "": np.nan}[which]
        if p.kind in ("A", "B", "G"):
            src = geo["jac_a" if p.kind == "A" else "jac_b" if p.kind == "B" else "jac_g"]
            if src is None:
                return np.full(shape, bound)
            src = part(src, which)
            return src[..., p.cable, p.component] if p.kind != "G" else src[..., p.component]
        if p.kind == "mass" and geo["jac_m"] is not None:
            # outward: the constant column plus the moment's enclosure, in intervals
            total = (IA(np.ascontiguousarray(load[..., j])) + geo["jac_m"]) if is_ia \
                else load[..., j] + geo["jac_m"]
            return part(total, which)
        return (x_k[..., :, p.cable] if p.kind == "E" else x[..., :, p.cable]
                if p.kind == "L0" else load[..., j])

    if space.m == 0:
        empty = np.zeros(shape + (0,))
        return IA(empty, empty) if is_ia else empty
    if is_ia:
        assert isinstance(jac_l0, IA) and isinstance(jac_k, IA)
        lo = np.stack([column(jac_l0.lo, jac_k.lo, j, "lo") for j in range(space.m)], axis=-1)
        hi = np.stack([column(jac_l0.hi, jac_k.hi, j, "hi") for j in range(space.m)], axis=-1)
        return IA(lo, hi)
    assert not isinstance(jac_k, IA)
    return np.stack([column(jac_l0, jac_k, j, "") for j in range(space.m)], axis=-1)


def q_to_p(space: ParameterSpace, q: np.ndarray) -> np.ndarray:
    """Float parameter vectors (Pa, m) of float q vectors (B, m)."""
    q = np.atleast_2d(q)
    is_e = np.array([par.kind == "E" for par in space.parameters], dtype=bool)
    with np.errstate(divide="ignore"):
        return np.where(is_e, 1.0 / q, q)


def box_centres(space: ParameterSpace, p_lo: np.ndarray, p_hi: np.ndarray) -> np.ndarray:
    """Float parameter vectors (Pa, m) at the q-centres of the boxes."""
    return q_to_p(space, q_box(space, p_lo, p_hi).mid())
