"""The ~/markers MarkerArray of one result (see docs/ros.md).

Input: an :class:`~cdpr_accuracy.report.AnalysisReport` and its robot; output: a
DELETEALL (RViz drops the previous set), then, when the report has a nominal state, one
LINE_STRIP per cable (namespace ``cables``, the sagging cable of the nominal state, from
the ROS-free :func:`cdpr_accuracy.messages.cable_curves`; red when the analysis
failed), when it has bounds a translucent CUBE (namespace ``error_box``: green when
certified, yellow otherwise) and always a text above the anchors (namespace
``status``: ``certified``, ``not certified: ...`` or ``FAILED: ...``). Every marker has
the lifetime given (0: forever), so RViz drops a state no newer result confirms.
:func:`platform_transform_stamped` is the nominal platform frame for ``/tf``.
"""

from __future__ import annotations

import math
from typing import Any

import numpy as np
from builtin_interfaces.msg import Duration, Time
from geometry_msgs.msg import Point, TransformStamped
from visualization_msgs.msg import Marker, MarkerArray

from .. import messages as mf
from ..model.robot import RobotModel
from ..report import AnalysisReport

__all__ = ["STATUS_TEXT_LENGTH", "marker_array", "platform_transform_stamped"]

#: the status text is cut to this many characters
STATUS_TEXT_LENGTH = 80
_GREEN, _YELLOW, _RED = (0.1, 0.8, 0.2), (0.9, 0.8, 0.1), (0.9, 0.1, 0.1)


def _duration(seconds: float) -> Duration:
    sec = math.floor(seconds)
    return Duration(sec=int(sec), nanosec=int(round((seconds - sec) * 1e9)) % 1_000_000_000)


def _has_state(rep: AnalysisReport, robot: RobotModel) -> bool:
    """Whether the report holds a finite nominal state (pose, forces and lengths)."""
    parts = (rep.nominal_pose, rep.nominal_fx, rep.nominal_fz, rep.lengths)
    sizes = (robot.dof, robot.n_cables, robot.n_cables, robot.n_cables)
    return all(p is not None and len(p) == n and np.all(np.isfinite(p))
               for p, n in zip(parts, sizes, strict=True))


def marker_array(rep: AnalysisReport, robot: RobotModel, stamp: Time, frame_id: str,
                 points: int, lifetime: float = 0.0) -> MarkerArray:
    """DELETEALL, then the cables (``points`` points each), the error box and the status
    text of ``rep``, each living ``lifetime`` s (0: forever).
    """
    life = _duration(max(float(lifetime), 0.0))
    arr = MarkerArray()
    clear = Marker(action=Marker.DELETEALL)
    clear.header.stamp, clear.header.frame_id = stamp, frame_id
    arr.markers.append(clear)

    def marker(ns: str, mid: int, kind: int) -> Marker:
        m = Marker(ns=ns, id=mid, type=kind, action=Marker.ADD, lifetime=life)
        m.header.stamp, m.header.frame_id = stamp, frame_id
        m.pose.orientation.w = 1.0
        return m

    if _has_state(rep, robot):
        lengths = np.array(rep.lengths)
        # the nominal state of the analysis itself (pose and cable forces at B)
        y = np.concatenate([rep.nominal_pose, rep.nominal_fx, rep.nominal_fz])
        colour = (0.9, 0.5, 0.1) if rep.success else _RED
        for i, pts in enumerate(mf.cable_curves(robot, y, lengths, points)):
            m = marker('cables', i, Marker.LINE_STRIP)
            m.scale.x = max(float(robot.cables[i].diameter), 0.002)
            m.color.r, m.color.g, m.color.b = colour
            m.color.a = 1.0
            m.points = [Point(x=float(p[0]), y=float(p[1]), z=float(p[2])) for p in pts]
            m.text = robot.cable_names[i]
            arr.markers.append(m)
    box = mf.error_box(rep)
    if box is not None:
        centre, size = box
        m = marker('error_box', 0, Marker.CUBE)
        m.pose.position = Point(x=float(centre[0]), y=float(centre[1]), z=float(centre[2]))
        m.scale.x, m.scale.y, m.scale.z = (float(max(v, 1e-4)) for v in size)
        m.color.r, m.color.g, m.color.b = _GREEN if rep.certified else _YELLOW
        m.color.a = 0.4
        arr.markers.append(m)
    if not rep.success:
        text, colour = 'FAILED: ' + rep.message, _RED
    elif rep.certified:
        text, colour = 'certified', _GREEN
    else:
        text, colour = 'not certified: ' + rep.message, _YELLOW
    if len(text) > STATUS_TEXT_LENGTH:
        text = text[:STATUS_TEXT_LENGTH - 3] + '...'
    anchors = np.asarray(robot.anchors, float)
    span = float(np.ptp(anchors[:, 2])) if len(anchors) else 0.0
    m = marker('status', 0, Marker.TEXT_VIEW_FACING)
    top = anchors.mean(axis=0) if len(anchors) else np.zeros(3)
    m.pose.position = Point(x=float(top[0]), y=float(top[1]),
                            z=float(anchors[:, 2].max() + 0.1 + 0.05 * span
                                    if len(anchors) else 0.1))
    m.scale.z = 0.08
    m.color.r, m.color.g, m.color.b = colour
    m.color.a = 1.0
    m.text = text
    arr.markers.append(m)
    return arr


def platform_transform_stamped(robot: RobotModel, pose: Any, stamp: Time, frame_id: str,
                               child_frame_id: str) -> TransformStamped:
    """The platform frame ``child_frame_id`` at ``pose`` (m, rad) in ``frame_id``
    (:func:`cdpr_accuracy.messages.platform_transform`), stamped ``stamp``.
    """
    t, q = mf.platform_transform(robot, pose)
    tf = TransformStamped()
    tf.header.stamp, tf.header.frame_id = stamp, frame_id
    tf.child_frame_id = child_frame_id
    tr = tf.transform.translation
    tr.x, tr.y, tr.z = (float(v) for v in t)
    r = tf.transform.rotation
    r.x, r.y, r.z, r.w = (float(v) for v in q)
    return tf
