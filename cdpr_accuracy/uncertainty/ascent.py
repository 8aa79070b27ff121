"""Projected gradient ascent along the float branch (docs/method.md §8.3).

When a box of step 2 shows a proven value above the best one so far (step 1 missed an
extremum inside the box), :meth:`GradientAscent.ascend` moves the point up the
side-signed objective ``s f`` inside the box: 25 steps on the sign of a
central-difference gradient, a quarter of the box width, halved when no better. All
in floats (parameters in Pa and m, solutions ``y`` as in
:class:`~cdpr_accuracy.kinematics.residual.Residual`); the point reached is then
proven by the verifier.
"""

from __future__ import annotations

import numpy as np

from ..kinematics.newton import newton_batch
from ..kinematics.residual import Residual
from ..model.parameters import ParameterSpace
from .objectives import Objective, objective_float

__all__ = ["GradientAscent"]


class GradientAscent:
    """Float values and gradients of side-signed objectives on the branch over
    ``space``; the pose errors are taken w.r.t. ``nominal``.
    """

    def __init__(self, res: Residual, space: ParameterSpace, objectives: list[Objective],
                 nominal: np.ndarray):
        self.res = res
        self.space = space
        self.objs = objectives
        self.nominal = nominal
        robot = space.robot
        self.dof, self.n = robot.dof, robot.n_cables
        self.weights = np.array([c.linear_density for c in robot.cables]) * robot.gravity

    def values(self, objs: np.ndarray, sgn: np.ndarray, y: np.ndarray, p: np.ndarray
               ) -> np.ndarray:
        """``s f`` (K,) at solutions y (K, N) for parameters p (K, m), with objective
        indices ``objs`` and signs ``sgn`` (K,).
        """
        l0, _ = self.space.cable_parameters(p)
        out = np.empty(len(objs))
        for r in range(len(objs)):
            out[r] = sgn[r] * objective_float(self.objs[objs[r]], y[r], l0[r], self.weights,
                                              self.nominal, self.dof, self.n)
        return out

    def gradients(self, objs: np.ndarray, sgn: np.ndarray, y: np.ndarray, p: np.ndarray
                  ) -> np.ndarray:
        """d(s f)/dp (K, m) by central differences of the float branch (direction only)."""
        sp = self.space
        g = np.zeros((len(objs), sp.m))
        h = 1e-6 * (sp.upper - sp.lower)
        for j in range(sp.m):
            pp, pm = p.copy(), p.copy()
            pp[:, j] += h[j]
            pm[:, j] -= h[j]
            yp, _, _ = newton_batch(self.res, sp, y.copy(), pp, 1e-12, 20)
            ym, _, _ = newton_batch(self.res, sp, y.copy(), pm, 1e-12, 20)
            g[:, j] = (self.values(objs, sgn, yp, pp)
                       - self.values(objs, sgn, ym, pm)) / (2 * h[j])
        return g

    def ascend(self, objs: np.ndarray, sgn: np.ndarray, y: np.ndarray, p: np.ndarray,
               lo: np.ndarray, hi: np.ndarray, steps: int = 25
               ) -> tuple[np.ndarray, np.ndarray]:
        """Points p (K, m) and solutions y (K, N) after ``steps`` projected ascent steps
        in the boxes ``[lo, hi]`` from ``(p, y)`` (updated in place).
        """
        step = 0.25 * (hi - lo)
        fval = self.values(objs, sgn, y, p)
        for _ in range(steps):
            grad = self.gradients(objs, sgn, y, p)
            direction = np.sign(grad) * step
            p_new = np.clip(p + direction, lo, hi)
            y_new, conv, _ = newton_batch(self.res, self.space, y.copy(), p_new, 1e-12, 20)
            f_new = self.values(objs, sgn, y_new, p_new)
            better = conv & (f_new > fval)
            p[better], y[better], fval[better] = p_new[better], y_new[better], f_new[better]
            step = np.where(better[:, None], step, 0.5 * step)
        return p, y
