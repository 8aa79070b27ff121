"""The geometry of the node's markers, ROS-free: the sagging cable curves and the box
of positions that the bounds allow, and the platform frame of a pose.

Inputs are a robot model, a solved state ``y = (pose, Fx, Fz)`` (m, rad, N) and rest
lengths (m), or an :class:`~cdpr_accuracy.report.AnalysisReport`; outputs are points
and box centre/size in the world frame (m, z up). The curve of each cable is the
Irvine elastic catenary (docs/method.md section 2). The node turns them into a
``visualization_msgs/MarkerArray`` (docs/ros.md, "Markers").
"""

from __future__ import annotations

import math
from collections.abc import Sequence

import numpy as np

from ..kinematics.residual import Residual
from ..model.cable import evaluate_cable
from ..model.robot import RobotModel
from ..report import AnalysisReport

__all__ = ["cable_curves", "error_box", "platform_transform"]


def cable_curves(robot: RobotModel, y: np.ndarray, lengths: np.ndarray,
                 points: int = 30) -> list[np.ndarray]:
    """World points (``points``, 3) of each sagging cable from A to B at the solved state
    ``y`` (pose, Fx, Fz) with rest lengths ``lengths`` (m) and the nominal moduli.

    The part of cable i from A to the material point at rest arc length s is itself an
    Irvine cable of rest length s whose end force is ``(Fx, Fz - w (L0 - s))``, so the
    points are :func:`~cdpr_accuracy.model.cable.evaluate_cable` at those arguments.
    """
    res = Residual(robot)
    pose, fx, fz = res.split(np.asarray(y, float))
    b_world, _ = res.platform_points(pose[None])
    out = []
    s_frac = np.linspace(0.0, 1.0, points)
    for i in range(robot.n_cables):
        a = robot.anchors[i]
        chord = b_world[0, i] - a
        h = math.hypot(chord[0], chord[1])
        u = np.array([chord[0] / h, chord[1] / h, 0.0]) if h > 0 else np.zeros(3)
        s = s_frac * lengths[i]
        w = robot.weights[i]
        st = evaluate_cable(fx[i], fz[i] - w * (lengths[i] - s), s, robot.young_moduli[i],
                            robot.areas[i], w)
        x = np.where(s > 0, st.x, 0.0)
        z = np.where(s > 0, st.z, 0.0)
        pts = a[None, :] + x[:, None] * u[None, :] + z[:, None] * np.array([0.0, 0.0, 1.0])
        pts[-1] = b_world[0, i]            # the solved end point (equal to rounding)
        out.append(pts)
    return out


def error_box(report: AnalysisReport) -> tuple[np.ndarray, np.ndarray] | None:
    """Centre and size (3,) in the world frame (m) of the box of positions that the
    bounds allow (planar robots: x and z, y of zero size), or None without bounds.
    """
    if not report.success or not report.lower:
        return None
    names = list(report.dof_names)
    lo, hi = np.zeros(3), np.zeros(3)
    nominal = np.zeros(3)
    for k, axis in enumerate("xyz"):
        if axis in names:
            j = names.index(axis)
            lo[k], hi[k], nominal[k] = report.lower[j], report.upper[j], report.nominal_pose[j]
    return nominal + 0.5 * (lo + hi), hi - lo


def platform_transform(robot: RobotModel, pose: Sequence[float]) -> tuple[np.ndarray, np.ndarray]:
    """The platform frame of a pose in the world frame (REP-103, z up): its translation
    (3,) (m) and its rotation as a unit quaternion ``(x, y, z, w)``. Planar poses
    ``(x, z, theta)`` lie in the x-z plane, ``theta`` about -y; spatial poses
    ``(x, y, z, rx, ry, rz)`` carry a rotation vector (rad).
    """
    p = np.asarray(pose, dtype=float)
    if p.shape != (robot.dof,):
        raise ValueError(f"pose: need {robot.dof} values, got {p.shape}")
    if robot.planar:
        t, r = np.array([p[0], 0.0, p[1]]), np.array([0.0, -p[2], 0.0])
    else:
        t, r = p[:3].copy(), p[3:].copy()
    angle = float(np.linalg.norm(r))
    if angle < 1e-12:
        q = np.array([0.5 * r[0], 0.5 * r[1], 0.5 * r[2], 1.0])
    else:
        q = np.concatenate([r / angle * np.sin(0.5 * angle), [np.cos(0.5 * angle)]])
    return t, q / np.linalg.norm(q)
