"""Why a continuation path stopped short of its end (docs/method.md §6.5).

:func:`classify_stops` looks at the last point a float continuation accepted (unknowns
y, parameters p: Pa, m) and at the start of its path, and names the cause: a cable
going slack, a fold of the equilibrium branch (a turning point: the Jacobian becomes
singular, and beyond it there is no nearby equilibrium: the platform flips or drops
onto another branch), the corrector failing without either, or the time budget. The
walk of step 1 puts these causes, with the codes and the parameters where each path
stopped, in its report instead of a generic failure.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ..kinematics.residual import Residual
from ..model.parameters import ParameterSpace

__all__ = ["FOLD_GROWTH", "SLACK_FRACTION", "PathStop", "classify_stops"]

# a cable whose tension is below this fraction of the largest tension is called slack
SLACK_FRACTION = 1e-3
# a condition number of the Jacobian that grew by this factor along the path marks a fold
FOLD_GROWTH = 10.0


@dataclass
class PathStop:
    """One path that stopped: ``cause`` (``"slack"``, ``"fold"``, ``"corrector"`` or
    ``"time"``), ``text`` (the cause in words, with the cable and figures),
    ``cable`` (the slack cable's name, else ""), ``fraction`` of the path reached and
    ``parameters`` (m,) where it stopped (Pa, m; parameter order of the space).
    """

    cause: str
    text: str
    cable: str
    fraction: float
    parameters: list[float]


def _condition(jac: np.ndarray) -> np.ndarray:
    """2-norm condition numbers (B,) of Jacobians (B, N, N) (inf where singular)."""
    with np.errstate(all="ignore"):
        sv = np.linalg.svd(jac, compute_uv=False)
    return np.where(sv[:, -1] > 0, sv[:, 0] / np.maximum(sv[:, -1], 1e-300), np.inf)


def classify_stops(res: Residual, space: ParameterSpace, y_start: np.ndarray,
                   p_start: np.ndarray, y_stop: np.ndarray, p_stop: np.ndarray,
                   fraction: np.ndarray, timed_out: np.ndarray) -> list[PathStop]:
    """The cause of each stop: paths from ``(y_start, p_start)`` (B, N), (B, m) whose
    last accepted point is ``(y_stop, p_stop)`` at path ``fraction`` (B,);
    ``timed_out`` (B,) marks paths stopped by the deadline. Slack is checked first
    (a cable below ``SLACK_FRACTION`` of the largest tension at the stop), then a fold
    (the Jacobian's condition number grown by ``FOLD_GROWTH`` from the start).
    """
    y_start, y_stop = np.atleast_2d(y_start), np.atleast_2d(y_stop)
    p_start, p_stop = np.atleast_2d(p_start), np.atleast_2d(p_stop)
    if len(y_stop) == 0:
        return []
    robot = space.robot
    dof = robot.dof
    p_both = np.concatenate([p_start, p_stop])
    l0_b, e_b = space.cable_parameters(p_both)
    ev = res.evaluate(np.concatenate([y_start, y_stop]), l0_b, e_b,
                      **space.residual_inputs(p_both))
    cond = _condition(ev.dh_dy())
    k = len(y_stop)
    cond_a, cond_b = cond[:k], cond[k:]
    ten = np.minimum(ev.cable.tau_a, ev.cable.tau_b)[k:]                   # (B, n)
    top = np.max(np.maximum(ev.cable.tau_a, ev.cable.tau_b)[k:], axis=1)
    move = y_stop[:, :dof] - y_start[:, :dof]
    pos = np.linalg.norm(move[:, :2 if robot.planar else 3], axis=1)
    turn = np.abs(move[:, 2]) if robot.planar else np.linalg.norm(move[:, 3:6], axis=1)
    out = []
    for b in range(k):
        params = [float(v) for v in p_stop[b]]
        frac = float(fraction[b])
        c = int(np.argmin(ten[b]))
        if timed_out[b]:
            out.append(PathStop("time", "time budget exhausted", "", frac,
                                params))
        elif not np.isfinite(ten[b, c]) or ten[b, c] < SLACK_FRACTION * top[b]:
            name = robot.cable_names[c]
            out.append(PathStop("slack", f"{name} goes slack (tension {ten[b, c]:.3g} N, "
                                f"{top[b]:.3g} N in the most loaded cable)", name, frac,
                                params))
        elif cond_b[b] > FOLD_GROWTH * cond_a[b]:
            out.append(PathStop(
                "fold", "the equilibrium branch folds (a turning point: the Jacobian's "
                f"condition number grows from {cond_a[b]:.3g} to {cond_b[b]:.3g}; the "
                f"platform moved {pos[b]:.3g} m and turned {turn[b]:.3g} rad on the "
                "way, and beyond it no nearby equilibrium exists)", "", frac, params))
        else:
            out.append(PathStop(
                "corrector", "the corrector did not converge on the path (condition "
                f"number {cond_b[b]:.3g}; the platform moved {pos[b]:.3g} m and turned "
                f"{turn[b]:.3g} rad on the way)", "", frac, params))
    return out
