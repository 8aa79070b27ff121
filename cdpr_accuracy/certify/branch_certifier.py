"""The step-1 certifier of continuation steps (docs/method.md §6.2).

:class:`BranchCertifier` proves that one solution branch joins the two ends of each
continuation step, from an affine branch enclosure over the parameter box the step
spans (:func:`~cdpr_accuracy.certify.enclosure.enclose_branch`) and point proofs
of both ends (:func:`~cdpr_accuracy.certify.point_proofs.prove_points`). Solutions
``y`` (B, N) are in the unknowns of :class:`~cdpr_accuracy.kinematics.residual.Residual`
(world frame, z up; m, rad, N), parameters ``p`` (B, m) in Pa and m.
"""

from __future__ import annotations

import numpy as np

from ..kinematics.newton import newton_batch
from ..kinematics.residual import Residual
from ..model.parameters import ParameterSpace
from .enclosure import enclose_branch
from .interval_residual import IntervalResidual
from .krawczyk import END_RADIUS
from .parameter_boxes import box_centres, q_box
from .point_proofs import prove_points

__all__ = ["BranchCertifier"]


class BranchCertifier:
    """Certifier of continuation steps (step 1) for
    :func:`cdpr_accuracy.uncertainty.continuation.certify_segments` and
    :func:`~cdpr_accuracy.uncertainty.continuation.continue_batch`.

    A step from ``y_a`` at ``p_a`` to ``y_b`` at ``p_b`` is proven when the affine
    branch enclosure (:func:`enclose_branch`) over the parameter box spanned by
    ``p_a`` and ``p_b`` succeeds (for every parameter of the box, one solution in the
    tube), both ends are proven unique in their end boxes (radius
    ``END_RADIUS (1 + |y|)``, :func:`prove_points`) and both end enclosures lie in the
    tube at their parameters. The box is convex and the tube's solution is
    continuous in the parameters, so one branch joins the two ends; consecutive steps
    share end boxes, so a chain of steps follows one branch. The tube holds a
    first-order Taylor model, so a whole edge of the parameter box is usually one
    step (``pieces = 1``).
    """

    pieces = 1

    def __init__(self, space: ParameterSpace, end_radius: float = END_RADIUS) -> None:
        self.space = space
        self.res = Residual(space.robot)
        self.ires = IntervalResidual(space.robot)
        self.end_radius = end_radius
        self.tests = 0

    def __call__(self, y_a: np.ndarray, y_b: np.ndarray, p_a: np.ndarray,
                 p_b: np.ndarray) -> np.ndarray:
        """(B,) bool: one solution branch provably joins ``y_a`` (at ``p_a``) to ``y_b``."""
        batch = len(y_a)
        lo, hi = np.minimum(p_a, p_b), np.maximum(p_a, p_b)
        p_c = box_centres(self.space, lo, hi)
        y_c, _, _ = newton_batch(self.res, self.space, 0.5 * (y_a + y_b), p_c, 1e-15, 10)
        enc = enclose_branch(self.space, y_c, lo, hi, sensitivities=False, res=self.res,
                             ires=self.ires)
        # each distinct end (y, p) is proven once (steps share their ends)
        ends = np.concatenate([np.hstack([y_a, p_a]), np.hstack([y_b, p_b])])
        uniq, inverse = np.unique(ends, axis=0, return_inverse=True)
        inverse = inverse.reshape(-1)
        n_y = y_a.shape[1]
        pr = prove_points(self.space, uniq[:, :n_y], uniq[:, n_y:], radius=self.end_radius,
                          res=self.res, ires=self.ires)
        self.tests += batch + len(uniq)
        ok = enc.ok & np.all(np.isfinite(y_c), axis=1)
        ok &= pr.ok[inverse[:batch]] & pr.ok[inverse[batch:]]
        rows = np.arange(batch)
        for half, p in ((inverse[:batch], p_a), (inverse[batch:], p_b)):
            ok &= enc.contains_solution(pr.t[half], q_box(self.space, p, p), rows)
        return ok

    def certify_point(self, y: np.ndarray, p: np.ndarray) -> np.ndarray:
        """(B,) bool: a unique solution lies in the end box of each ``y`` (B, N) at ``p``."""
        self.tests += len(y)
        return prove_points(self.space, y, p, radius=self.end_radius, res=self.res,
                            ires=self.ires).ok
