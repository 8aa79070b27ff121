"""Content of the ROS interface as plain Python values (no ROS import).

The node (:mod:`cdpr_accuracy.ros.node`) and the offline replay
(:mod:`cdpr_accuracy.replay`) fill their messages from the same functions, so a
bag written offline and a topic published live carry the same numbers:

- :mod:`.fields`: the fields of ``cdpr_accuracy_msgs/PoseErrorBounds`` and
  ``TensionRanges`` from an :class:`~cdpr_accuracy.report.AnalysisReport`, the status
  constants (:data:`STATUS_CODES`), the result and feedback of the
  ``AnalyzeWorkspace`` action;
- :mod:`.validation`: ``JointState``, ``RobotParameters``, ``AnalyzePose`` and
  ``AnalyzeWorkspace`` inputs checked, :class:`InputError` naming the problem;
- :mod:`.markers`: the sagging cable curves (Irvine model) and the error box.

Units: SI (m, rad, N, Pa, s); world frame REP-103 (z up). See docs/ros.md.
"""

from .fields import (
    ESTIMATE,
    FAILED,
    NOT_CERTIFIED,
    OK,
    STATUS_CODES,
    WS_CANCELED,
    WS_FAILED,
    WS_OK,
    WS_PARTIAL,
    bounds_fields,
    failed_report,
    status_code,
    tension_fields,
    workspace_feedback_fields,
    workspace_result_fields,
    workspace_status,
)
from .markers import cable_curves, error_box, platform_transform
from .validation import (
    CERTIFY_DEFAULT,
    CERTIFY_NO,
    CERTIFY_YES,
    LOAD_FIELDS,
    InputError,
    cable_lengths_from_joint_state,
    certify_choice,
    finite_number,
    lengths_from_joint_state,
    load_uncertainty,
    scenario_error,
    scenario_from_robot_parameters,
    target_pose,
    uncertainty_override,
    workspace_grid,
)

__all__ = ["OK", "ESTIMATE", "NOT_CERTIFIED", "FAILED", "InputError", "status_code",
           "failed_report", "bounds_fields", "tension_fields", "lengths_from_joint_state",
           "cable_lengths_from_joint_state", "scenario_from_robot_parameters",
           "uncertainty_override", "target_pose", "cable_curves", "error_box",
           "platform_transform", "WS_OK", "WS_PARTIAL", "WS_FAILED", "WS_CANCELED",
           "workspace_grid", "workspace_status", "workspace_result_fields",
           "workspace_feedback_fields", "CERTIFY_DEFAULT", "CERTIFY_YES", "CERTIFY_NO",
           "certify_choice", "finite_number", "STATUS_CODES", "load_uncertainty",
           "scenario_error", "LOAD_FIELDS"]
