"""The ~/markers MarkerArray of one analysed sample (see docs/ros.md).

Input: an :class:`~cdpr_accuracy.report.AnalysisReport` and its robot; output: one
LINE_STRIP per cable (namespace ``cables``, the sagging cable of the nominal state, from
the ROS-free :func:`cdpr_accuracy.messages.cable_curves`) and, when the report has
bounds, a translucent CUBE (namespace ``error_box``): green when certified,
yellow otherwise.
"""

from __future__ import annotations

import numpy as np
from builtin_interfaces.msg import Time
from geometry_msgs.msg import Point
from visualization_msgs.msg import Marker, MarkerArray

from .. import messages as mf
from ..model.robot import RobotModel
from ..report import AnalysisReport

__all__ = ["marker_array"]


def marker_array(rep: AnalysisReport, robot: RobotModel, stamp: Time, frame_id: str,
                 points: int) -> MarkerArray:
    """The cables (``points`` points each) and the error box of ``rep``."""
    lengths = np.array(rep.lengths)
    # the nominal state of the analysis itself (pose and cable forces at B)
    y = np.concatenate([rep.nominal_pose, rep.nominal_fx, rep.nominal_fz])
    arr = MarkerArray()
    for i, pts in enumerate(mf.cable_curves(robot, y, lengths, points)):
        m = Marker(ns='cables', id=i, type=Marker.LINE_STRIP, action=Marker.ADD)
        m.header.stamp, m.header.frame_id = stamp, frame_id
        m.pose.orientation.w = 1.0
        m.scale.x = max(float(robot.cables[i].diameter), 0.002)
        m.color.r, m.color.g, m.color.b, m.color.a = 0.9, 0.5, 0.1, 1.0
        m.points = [Point(x=float(p[0]), y=float(p[1]), z=float(p[2])) for p in pts]
        m.text = robot.cable_names[i]
        arr.markers.append(m)
    box = mf.error_box(rep)
    if box is not None:
        centre, size = box
        m = Marker(ns='error_box', id=0, type=Marker.CUBE, action=Marker.ADD)
        m.header.stamp, m.header.frame_id = stamp, frame_id
        m.pose.position = Point(x=float(centre[0]), y=float(centre[1]), z=float(centre[2]))
        m.pose.orientation.w = 1.0
        m.scale.x, m.scale.y, m.scale.z = (float(max(v, 1e-4)) for v in size)
        certified = bool(rep.certified)
        m.color.r, m.color.g, m.color.b = (0.1, 0.8, 0.2) if certified else (0.9, 0.8, 0.1)
        m.color.a = 0.4
        arr.markers.append(m)
    return arr
