"""Point proofs: unique solutions at parameter points (docs/method.md §7.1).

:func:`prove_points` runs the point Krawczyk test
(:func:`~cdpr_accuracy.certify.krawczyk.krawczyk_test`) on small boxes around float
solutions ``y`` (B, N) (unknowns in the order of
:class:`~cdpr_accuracy.kinematics.residual.Residual`: pose in m and rad in the world
frame, z up, then forces in N) at parameter vectors (B, m) (Pa for moduli, m for
rest lengths), or at tiny parameter boxes; the result is a :class:`PointProof`.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ..kinematics.residual import Residual
from ..model.parameters import ParameterSpace
from .interval import IntervalArray as IA
from .interval_residual import IntervalResidual
from .krawczyk import krawczyk_test, preconditioners
from .parameter_boxes import geometry_box, wrench_box

__all__ = ["PointProof", "prove_points"]


@dataclass
class PointProof:
    """``ok`` (B,): a unique solution lies in ``box`` at the parameter point; ``t``
    (B, N) encloses it tightly (the Krawczyk image within the box).
    """

    ok: np.ndarray
    t: IA


def prove_points(space: ParameterSpace, y: np.ndarray, p: np.ndarray,
                 radius: float = 1e-10, res: Residual | None = None,
                 ires: IntervalResidual | None = None,
                 p_hi: np.ndarray | None = None) -> PointProof:
    """Krawczyk proofs (:func:`~cdpr_accuracy.certify.krawczyk.krawczyk_test`) at
    parameter points ``p`` (B, m) (exact floats: Pa, m) around float solutions ``y``
    (B, N), on boxes of radius ``radius (1 + |y|)``; the enclosure is the image. With
    ``p_hi``, the parameters are the (tiny) boxes ``[p, p_hi]`` instead: the proof and
    the enclosure then hold for every parameter vector in them.
    """
    res = res or Residual(space.robot)
    ires = ires or IntervalResidual(space.robot)
    y = np.atleast_2d(np.asarray(y, float))
    l0_p, e_p = space.cable_parameters(p)
    precond, good = preconditioners(res.evaluate(y, l0_p, e_p,
                                                 **space.residual_inputs(p)).dh_dy())
    good &= np.all(np.isfinite(y), axis=1)
    ysafe = np.where(good[:, None], y, 0.0)
    r = radius * (1.0 + np.abs(ysafe))
    box = IA(ysafe - r, ysafe + r)
    p = np.atleast_2d(np.asarray(p, float))
    if p_hi is None:
        l0_b, e_b = IA(l0_p), IA(e_p)
        w_b = wrench_box(space, IA(p))
        g_b = geometry_box(space, IA(p))
    else:
        p_box = IA(np.minimum(p, p_hi), np.maximum(p, p_hi))
        w_b, g_b = wrench_box(space, p_box), geometry_box(space, p_box)
        l0_h, e_h = space.cable_parameters(p_hi)
        l0_b = IA(np.minimum(l0_p, l0_h), np.maximum(l0_p, l0_h))
        e_b = IA(np.minimum(e_p, e_h), np.maximum(e_p, e_h))
    kr = krawczyk_test(ires, box, ysafe, l0_b, e_b, precond, wrench=w_b, geometry=g_b)
    ok = good & kr.ok
    t = kr.image.intersect(box)
    t = IA(np.where(ok[:, None], t.lo, -np.inf), np.where(ok[:, None], t.hi, np.inf))
    return PointProof(ok, t)
