"""Batched undamped Newton corrector for ``H(y; p) = 0`` (docs/method.md §6.1).

Used by the step-1 continuation and by the enclosures and verification of step 2
(the float solutions at box centres); the residual is
:class:`~cdpr_accuracy.kinematics.residual.Residual`, the parameters come from a
:class:`~cdpr_accuracy.model.parameters.ParameterSpace`.
"""

from __future__ import annotations

import numpy as np

from ..model.parameters import ParameterSpace
from . import compiled
from .residual import Residual

__all__ = ["NOISE_FLOOR_STEP", "newton_batch", "newton_batch_reference"]

#: Newton has converged when the relative step ``max |dy| / (1 + |y|)`` is below the
#: tolerance, or below this value and no longer shrinking (at least a quarter of the
#: previous one): the iterate is at the rounding-noise floor, where a tolerance below
#: that floor would turn convergence into a coin toss (docs/method.md §6.1).
NOISE_FLOOR_STEP = compiled.NOISE_FLOOR_STEP


def newton_batch(res: Residual, space: ParameterSpace, y: np.ndarray, p: np.ndarray,
                 tol: float, max_iter: int) -> tuple[np.ndarray, np.ndarray, int]:
    """Undamped Newton corrections on a batch; returns (y, converged mask, iterations).
    Converged: relative step below ``tol`` or at the noise floor
    (:data:`NOISE_FLOOR_STEP`). ``y`` (B, N) is updated in place (pass a copy to keep
    it). Runs the compiled
    kernel (:func:`cdpr_accuracy.kinematics.compiled.newton`) when it models the
    parameters of ``space``, else :func:`newton_batch_reference`.
    """
    if compiled.supports(space):
        return compiled.newton(compiled.geometry(res.robot, space), y, p, tol, max_iter)
    return newton_batch_reference(res, space, y, p, tol, max_iter)


def newton_batch_reference(res: Residual, space: ParameterSpace, y: np.ndarray,
                           p: np.ndarray, tol: float, max_iter: int
                           ) -> tuple[np.ndarray, np.ndarray, int]:
    """The numpy implementation of :func:`newton_batch` (the tested reference of the
    compiled kernel; same arguments and results).
    """
    l0, e = space.cable_parameters(p)
    extra = space.residual_inputs(p)
    prev = np.full(len(y), np.inf)
    conv = np.zeros(len(y), dtype=bool)
    alive = np.ones(len(y), dtype=bool)
    its = 0
    for _ in range(max_iter):
        idx = np.flatnonzero(alive & ~conv)
        if idx.size == 0:
            break
        its += 1
        ev = res.evaluate(y[idx], l0[idx], e[idx], **{k: v[idx] for k, v in extra.items()})
        hnorm = np.max(np.abs(ev.h), axis=1)
        ok = np.isfinite(hnorm)
        alive[idx[~ok]] = False
        try:
            step = np.linalg.solve(ev.dh_dy()[ok], -ev.h[ok][..., None])[..., 0]
        except np.linalg.LinAlgError:
            step = np.full_like(y[idx[ok]], np.nan)
            for k, (jk, hk) in enumerate(zip(ev.dh_dy()[ok], ev.h[ok], strict=True)):
                try:
                    step[k] = np.linalg.solve(jk, -hk)
                except np.linalg.LinAlgError:
                    pass
        good = np.all(np.isfinite(step), axis=1)
        sel = idx[ok]
        alive[sel[~good]] = False
        sel, step = sel[good], step[good]
        y[sel] = y[sel] + step
        rel = np.max(np.abs(step) / (1.0 + np.abs(y[sel])), axis=1)
        small = (rel < tol) | ((rel < NOISE_FLOOR_STEP) & (rel >= 0.25 * prev[sel]))
        prev[sel] = rel
        conv[sel[small]] = True
    return y, conv & alive, its
