"""The fields of the published messages and of the workspace action's result and
feedback, as plain Python values (no ROS import).

- :func:`bounds_fields` / :func:`tension_fields`: ``cdpr_accuracy_msgs/PoseErrorBounds``
  and ``TensionRanges`` (all but the header) from an
  :class:`~cdpr_accuracy.report.AnalysisReport`; their ``status`` is
  :func:`status_code`, the one mapping :data:`STATUS_CODES` of
  :class:`~cdpr_accuracy.report.Status` to the constants of the ``.msg`` files;
- :func:`failed_report`: the report of input that never reached the analysis;
- :func:`workspace_result_fields` / :func:`workspace_feedback_fields` /
  :func:`workspace_status`: ``cdpr_accuracy_msgs/action/AnalyzeWorkspace``.

Units SI (m, rad, N, s); poses and errors ``X_r - X_n`` in the world frame (z up).
See docs/ros.md for the topics, the service and the action.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from typing import Any

from ..model.robot import RobotModel
from ..report import AnalysisReport, Status
from ..workspace.run import CellResult, WorkspaceResult

__all__ = ["STATUS_CODES", "OK", "ESTIMATE", "NOT_CERTIFIED", "FAILED", "status_code",
           "failed_report", "bounds_fields", "tension_fields", "WS_OK", "WS_PARTIAL",
           "WS_FAILED", "WS_CANCELED", "workspace_status", "workspace_result_fields",
           "workspace_feedback_fields"]

#: The ``status`` constants of PoseErrorBounds.msg and TensionRanges.msg per report status.
STATUS_CODES: dict[Status, int] = {Status.OK: 0, Status.ESTIMATE: 1,
                                   Status.NOT_CERTIFIED: 2, Status.FAILED: 3}
OK = STATUS_CODES[Status.OK]
ESTIMATE = STATUS_CODES[Status.ESTIMATE]
NOT_CERTIFIED = STATUS_CODES[Status.NOT_CERTIFIED]
FAILED = STATUS_CODES[Status.FAILED]
# the `status` constants of the result of AnalyzeWorkspace.action
WS_OK, WS_PARTIAL, WS_FAILED, WS_CANCELED = 0, 1, 2, 3


def status_code(report: AnalysisReport) -> int:
    """The message status of a report (``FAILED`` for anything unknown)."""
    return STATUS_CODES.get(report.status, FAILED) if report.success else FAILED


def failed_report(robot: RobotModel | None, message: str, alpha: float = float("nan"),
                  lengths: Sequence[float] = ()) -> AnalysisReport:
    """A report with status ``failed`` and ``message`` (for input that never reached the
    analysis: bad sample, no description, worker error); ``lengths`` (m) as given.
    """
    return AnalysisReport.failed(message, robot, alpha=alpha, lengths=lengths)


def _codes(codes: list[list[int]] | None) -> list[int]:
    """Sign codes flattened row-major (dof x parameter)."""
    return [int(c) for row in (codes or []) for c in row]


def bounds_fields(report: AnalysisReport, compute_time: float | None = None) -> dict[str, Any]:
    """Fields of ``PoseErrorBounds`` (all but ``header``) from a report. Lower/upper are
    the guaranteed bounds of ``X_r - X_n`` when ``certified``, else the candidates;
    ``compute_time`` (s) defaults to the report's total time.
    """
    t = report.timings.get("total", 0.0) if compute_time is None else compute_time
    return {
        "dof_names": list(report.dof_names),
        "nominal_pose": [float(v) for v in report.nominal_pose],
        "lower": [float(v) for v in report.lower],
        "upper": [float(v) for v in report.upper],
        "parameter_names": list(report.parameter_names),
        "lower_codes": _codes(report.lower_codes),
        "upper_codes": _codes(report.upper_codes),
        "certified": bool(report.certified and report.success),
        "alpha": float(report.alpha),
        "status": status_code(report),
        "message": report.message,
        "compute_time": float(t),
        "redundancy_resolution": report.redundancy_resolution or "",
        "lengths": [float(v) for v in report.lengths],
        "cable_names": list(report.cable_names),
    }


def tension_fields(report: AnalysisReport) -> dict[str, Any]:
    """Fields of ``TensionRanges`` (all but ``header``; N) from a report (empty arrays
    when the analysis failed).
    """
    t = report.tensions
    out: dict[str, Any] = {"cable_names": list(report.cable_names)}
    for key in ("winch_nominal", "winch_min", "winch_max", "platform_nominal",
                "platform_min", "platform_max"):
        out[key] = [float(v) for v in getattr(t, key)] if t is not None else []
    out["certified"] = bool(report.certified and report.success)
    out["status"] = status_code(report)
    out["message"] = report.message
    return out


def workspace_status(result: WorkspaceResult) -> int:
    """``WS_OK`` when every cell was analysed, ``WS_CANCELED`` when canceled, else
    ``WS_PARTIAL`` (some cells failed).
    """
    if result.canceled:
        return WS_CANCELED
    return WS_OK if result.success else WS_PARTIAL


def workspace_result_fields(result: WorkspaceResult | None, dof_names: Sequence[str],
                            status: int | None = None, message: str = "",
                            compute_time: float = 0.0) -> dict[str, Any]:
    """Fields of the ``AnalyzeWorkspace`` result. ``result`` None (nothing was run):
    empty arrays with ``status`` (default ``WS_FAILED``) and ``message``. Per-cell
    arrays are in grid order; ``poses``/``lower``/``upper`` are cells x dof, row-major
    (m, rad); a failed cell has NaN bounds and errors.
    """
    dof = len(dof_names)
    out: dict[str, Any] = {"dof_names": list(dof_names), "compute_time": float(compute_time)}
    if result is None:
        out.update(status=WS_FAILED if status is None else status, message=message,
                   cells_total=0, cells_certified=0, cells_failed=0,
                   max_position_error=math.nan, max_orientation_error=math.nan)
        return out
    cells = result.cells
    nan = [math.nan] * dof

    def row(c: CellResult, key: str) -> list[float]:
        values = getattr(c, key)
        return [float(v) for v in values] if c.success and len(values) == dof else nan

    pmax, rmax = result.max_errors()
    n_cancel = result.n_canceled
    text = message or (f"{len(cells)} cells: {result.n_certified} certified, "
                       f"{result.n_failed - n_cancel} failed"
                       + (f", {n_cancel} canceled" if n_cancel else "")
                       + f" ({result.executor}, {result.elapsed:.2f} s)")
    out.update(
        status=workspace_status(result) if status is None else status, message=text,
        cells_total=len(cells), cells_certified=result.n_certified,
        cells_failed=result.n_failed,
        poses=[float(v) for c in cells for v in c.pose],
        lower=[v for c in cells for v in row(c, "lower")],
        upper=[v for c in cells for v in row(c, "upper")],
        certified=[bool(c.certified and c.success) for c in cells],
        cell_status=[c.status for c in cells], cell_messages=[c.message for c in cells],
        position_error=[float(c.position_error) for c in cells],
        orientation_error=[float(c.orientation_error) for c in cells],
        max_position_error=float(pmax), max_orientation_error=float(rmax),
        compute_time=float(compute_time or result.elapsed))
    if result.cells_mode:
        out.update(cell_lower=[float(v) for c in cells for v in (c.cell_lower or nan)],
                   cell_upper=[float(v) for c in cells for v in (c.cell_upper or nan)],
                   subcells=[int(c.subcells) for c in cells])
    return out


def workspace_feedback_fields(done: int, total: int, certified: int, failed: int
                              ) -> dict[str, int]:
    """Fields of the ``AnalyzeWorkspace`` feedback (cell counts)."""
    return {"cells_done": int(done), "cells_total": int(total),
            "cells_certified": int(certified), "cells_failed": int(failed)}
