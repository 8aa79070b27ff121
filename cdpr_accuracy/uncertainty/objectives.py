"""The objectives of step 2 and their enclosures over boxes (docs/method.md §8.1).

An :class:`Objective` is a pose-error component ``X_r,k - X_n,k`` (m or rad), the
tension of a cable at its winch end ``tau_A,i`` or at the platform end ``tau_B,i``
(N). Given interval boxes of solutions ``y = (pose, Fx, Fz)`` (and of ``dy/dq``,
q the parameter coordinates of docs/method.md §5) and of the rest lengths (m), the
functions here enclose the objective's value and its gradient ``df/dq``; a float
version serves the gradient ascent.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ..certify.interval import IntervalArray as IA
from ..certify.interval import round_up
from ..model.parameters import ParameterSpace
from ..model.robot import RobotModel

__all__ = ["Objective", "objectives_for", "objective_value", "objective_gradient",
           "objective_float", "rotation_magnitude", "rest_length_boxes"]


@dataclass(frozen=True)
class Objective:
    """``kind``: ``"pose"`` (dof ``index``, error w.r.t. the nominal pose), ``"winch"``
    or ``"platform"`` (tension of cable ``index`` at A / at B); ``name`` as in the
    report (the dof name, ``winch_<cable>``, ``platform_<cable>``).
    """

    kind: str
    index: int
    name: str


def objectives_for(robot: RobotModel) -> list[Objective]:
    """Pose components and the two tensions of every cable. The orientation error of a
    spatial robot, the rotation vector of ``R_r R_n^T``, is verified when the nominal
    orientation is the identity (it is then the rotation vector ``r`` of the pose
    itself, for ``|r| < pi``); otherwise it has no interval enclosure yet and is
    reported as not certified.
    """
    objs = [Objective("pose", k, robot.dof_names[k]) for k in range(robot.dof)]
    objs += [Objective("winch", i, f"winch_{c}") for i, c in enumerate(robot.cable_names)]
    objs += [Objective("platform", i, f"platform_{c}") for i, c in enumerate(robot.cable_names)]
    return objs


def objective_value(obj: Objective, t: IA, l0: IA, w: IA, nominal: np.ndarray,
                    dof: int, n: int) -> IA:
    """Enclosure (B,) of the objective at the solutions enclosed by ``t`` (B, N), with
    rest lengths ``l0`` (B, n) (m), cable weights per length ``w`` (n,) (N/m) and the
    nominal pose ``nominal`` (the reference of the pose error).
    """
    if obj.kind == "pose":
        val = t[:, obj.index] - float(nominal[obj.index])
        if dof == 6 and obj.index >= 3:
            # the error is the rotation vector r itself only for |r| < pi
            big = ~(rotation_magnitude(t) < 3.0)
            val = IA(np.where(big, -np.inf, val.lo), np.where(big, np.inf, val.hi))
        return val
    fx, fz = t[:, dof + obj.index], t[:, dof + n + obj.index]
    if obj.kind == "platform":
        return (fx.sqr() + fz.sqr()).sqrt()
    v = fz - w[obj.index] * l0[:, obj.index]
    return (fx.sqr() + v.sqr()).sqrt()


def rotation_magnitude(y: IA) -> np.ndarray:
    """Upper bound (B,) of |r| (rad) over boxes of spatial unknowns (rotation vector
    ``y[:, 3:6]``).
    """
    mag = y[:, 3:6].mag()
    return round_up(np.sqrt(round_up(np.sum(round_up(mag * mag), axis=1))))


def objective_gradient(obj: Objective, space: ParameterSpace, y: IA, dy: IA, l0: IA,
                       w: IA, dof: int, n: int) -> IA:
    """Enclosure (B, m) of ``df/dq`` over boxes: ``y`` (B, N) the hull of the
    solutions, ``dy`` (B, N, m) of ``dy/dq``, ``l0`` (B, n) the rest lengths (m),
    ``w`` (n,) the cable weights per length (N/m).
    """
    if obj.kind == "pose":
        return dy[:, obj.index, :]
    i = obj.index
    fx, fz = y[:, dof + i], y[:, dof + n + i]
    dfx, dfz = dy[:, dof + i, :], dy[:, dof + n + i, :]
    if obj.kind == "platform":
        tau = (fx.sqr() + fz.sqr()).sqrt()
        return (fx[:, None] * dfx + fz[:, None] * dfz) / tau[:, None]
    v = fz - w[i] * l0[:, i]
    own = np.array([p.kind == "L0" and p.cable == i for p in space.parameters], dtype=float)
    tau = (fx.sqr() + v.sqr()).sqrt()
    return (fx[:, None] * dfx + v[:, None] * (dfz - w[i] * own[None, :])) / tau[:, None]


def objective_float(obj: Objective, y: np.ndarray, l0: np.ndarray, w: np.ndarray,
                    nominal: np.ndarray, dof: int, n: int) -> float:
    """The objective (float, no rounding control) at one solution ``y`` (N,) with rest
    lengths ``l0`` (n,) (m) and cable weights per length ``w`` (n,) (N/m).
    """
    if obj.kind == "pose":
        return y[obj.index] - nominal[obj.index]
    fx = y[dof + obj.index]
    fz = y[dof + n + obj.index]
    if obj.kind == "winch":
        fz = fz - w[obj.index] * l0[obj.index]
    return np.hypot(fx, fz)


def rest_length_boxes(space: ParameterSpace, lo: np.ndarray, hi: np.ndarray
                      ) -> tuple[np.ndarray, np.ndarray]:
    """Lower and upper rest lengths (K, n) (m) over parameter boxes ``[lo, hi]`` (K, m)."""
    l0_lo, _ = space.cable_parameters(lo)
    l0_hi, _ = space.cable_parameters(hi)
    return np.minimum(l0_lo, l0_hi), np.maximum(l0_lo, l0_hi)
