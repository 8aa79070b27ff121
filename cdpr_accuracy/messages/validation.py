"""Content of the ROS interface as plain Python values (no ROS import).

The node (:mod:`cdpr_accuracy.ros.node`) and the offline replay
(:mod:`cdpr_accuracy.replay`) fill their messages from the same functions, so a
bag written offline and a topic published live carry the same numbers:

- :func:`bounds_fields` / :func:`tension_fields`: the fields of
  ``cdpr_accuracy_msgs/PoseErrorBounds`` and ``TensionRanges`` (without the header)
  from an :class:`~cdpr_accuracy.report.AnalysisReport`;
- :func:`lengths_from_joint_state`: rest lengths in the robot's cable order from the
  ``name``/``position`` arrays of a ``sensor_msgs/JointState``, with a precise error;
- :func:`scenario_from_robot_parameters`: a validated scenario from a
  ``cdpr_accuracy_msgs/RobotParameters`` (any object with its attributes);
- :func:`cable_curves`: points of the sagging cables (Irvine model) for markers;
- :func:`workspace_grid` / :func:`workspace_result_fields` /
  :func:`workspace_feedback_fields`: the goal, result and feedback of the
  ``cdpr_accuracy_msgs/action/AnalyzeWorkspace`` action.

Units: SI (m, rad, N, Pa, s); world frame REP-103 (z up).
"""

from __future__ import annotations

import math
from typing import Any, Sequence

import numpy as np

from .kinematics.residual import Residual
from .model.cable import evaluate_cable
from .model.robot import RobotModel, UncertaintyModel
from .model.scenario import Scenario, ScenarioError, scenario_from_dict
from .report import AnalysisReport
from .workspace import GridError, WorkspaceGrid, WorkspaceResult

__all__ = ["OK", "ESTIMATE", "NOT_CERTIFIED", "FAILED", "InputError", "status_code",
           "failed_report", "bounds_fields", "tension_fields", "lengths_from_joint_state",
           "scenario_from_robot_parameters", "uncertainty_override", "target_pose",
           "cable_curves", "error_box", "WS_OK", "WS_PARTIAL", "WS_FAILED", "WS_CANCELED",
           "workspace_grid", "workspace_status", "workspace_result_fields",
           "workspace_feedback_fields", "CERTIFY_DEFAULT", "CERTIFY_YES", "CERTIFY_NO",
           "certify_choice", "finite_number"]

# the `status` constants of PoseErrorBounds.msg and TensionRanges.msg
OK, ESTIMATE, NOT_CERTIFIED, FAILED = 0, 1, 2, 3
_STATUS = {"ok": OK, "estimate": ESTIMATE, "not_certified": NOT_CERTIFIED, "failed": FAILED}
# the `status` constants of the result of AnalyzeWorkspace.action
WS_OK, WS_PARTIAL, WS_FAILED, WS_CANCELED = 0, 1, 2, 3
# the `certify` constants of AnalyzePose.srv and of the AnalyzeWorkspace.action goal
CERTIFY_DEFAULT, CERTIFY_YES, CERTIFY_NO = 0, 1, 2


class InputError(ValueError):
    """A message or request that cannot be analysed; the text names the problem."""


def status_code(report: AnalysisReport) -> int:
    """The message status of a report (``failed`` for anything unknown)."""
    return _STATUS.get(report.status, FAILED) if report.success else FAILED


def failed_report(robot: RobotModel | None, message: str, alpha: float = float("nan"),
                  lengths: Sequence[float] = ()) -> AnalysisReport:
    """A report with status ``failed`` and ``message`` (for input that never reached the
    analysis: bad sample, no description, worker error)."""
    rep = AnalysisReport(False, "failed", message, robot=robot.name if robot else "",
                         dof_names=list(robot.dof_names) if robot else [],
                         cable_names=list(robot.cable_names) if robot else [],
                         alpha=float(alpha))
    rep.lengths = [float(v) for v in lengths]
    return rep


def _codes(codes: list[list[int]] | None) -> list[int]:
    return [int(c) for row in (codes or []) for c in row]


def bounds_fields(report: AnalysisReport, compute_time: float | None = None) -> dict[str, Any]:
    """Fields of ``PoseErrorBounds`` (all but ``header``) from a report. Lower/upper are
    the guaranteed bounds of ``X_r - X_n`` when ``certified``, else the candidates."""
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
    """Fields of ``TensionRanges`` (all but ``header``) from a report (empty arrays when
    the analysis failed)."""
    t = report.tensions
    out: dict[str, Any] = {"cable_names": list(report.cable_names)}
    for key in ("winch_nominal", "winch_min", "winch_max", "platform_nominal",
                "platform_min", "platform_max"):
        out[key] = [float(v) for v in getattr(t, key)] if t is not None else []
    out["certified"] = bool(report.certified and report.success)
    out["status"] = status_code(report)
    out["message"] = report.message
    return out


def lengths_from_joint_state(names: Sequence[str], positions: Sequence[float],
                             robot: RobotModel) -> np.ndarray:
    """Rest lengths (m) in the robot's cable order from JointState ``name``/``position``.

    Names are matched (any order); every cable exactly once, no other name; lengths
    finite and positive. Raises :class:`InputError` naming the problem.
    """
    names = [str(n) for n in names]
    pos = list(positions)
    if len(names) != len(pos):
        raise InputError(f"JointState has {len(names)} names but {len(pos)} positions")
    known = robot.cable_names
    seen: dict[str, float] = {}
    for name, value in zip(names, pos):
        if name not in known:
            raise InputError(f"unknown cable name {name!r} (the robot {robot.name!r} has "
                             f"{', '.join(known)})")
        if name in seen:
            raise InputError(f"cable {name!r} appears twice")
        v = float(value)
        if not math.isfinite(v):
            raise InputError(f"length of {name!r} is not finite ({v!r})")
        if v <= 0.0:
            raise InputError(f"length of {name!r} must be positive, got {v!r} m")
        seen[name] = v
    missing = [c for c in known if c not in seen]
    if missing:
        raise InputError(f"missing cable length(s): {', '.join(missing)}")
    return np.array([seen[c] for c in known])


def _per_cable(values: Sequence[float], n: int, what: str) -> list[float] | None:
    v = [float(x) for x in values]
    if not v:
        return None
    if len(v) == 1:
        return v * n
    if len(v) != n:
        raise InputError(f"{what}: need 0, 1 or {n} values, got {len(v)}")
    return v


def uncertainty_override(robot: RobotModel, young_lower: Sequence[float],
                         young_upper: Sequence[float], tolerances: Sequence[float]
                         ) -> tuple[RobotModel, UncertaintyModel]:
    """The uncertainty model of an ``AnalyzePose`` request with ``override_uncertainty``:
    each array empty (moduli certain at the robot's nominal values; no length
    tolerance), one value for all cables, or one per cable. The nominal moduli become
    the upper bounds (the convention of the scenario files). Raises :class:`InputError`."""
    n = robot.n_cables
    lo = _per_cable(young_lower, n, "young_modulus_lower")
    hi = _per_cable(young_upper, n, "young_modulus_upper")
    if (lo is None) != (hi is None):
        raise InputError("young_modulus_lower and young_modulus_upper must both be given "
                         "or both be empty")
    if lo is None:
        lo = hi = [float(e) for e in robot.young_moduli]
    for i, (a, b) in enumerate(zip(lo, hi)):
        if not (math.isfinite(a) and math.isfinite(b) and 0 < a <= b):
            raise InputError(f"Young modulus range of {robot.cable_names[i]!r} must satisfy "
                             f"0 < lower <= upper (finite), got [{a!r}, {b!r}] Pa")
    tol = _per_cable(tolerances, n, "length_tolerances") or [0.0] * n
    for i, t in enumerate(tol):
        if not (math.isfinite(t) and t >= 0):
            raise InputError(f"length tolerance of {robot.cable_names[i]!r} must be finite "
                             f"and >= 0, got {t!r} m")
    unc = UncertaintyModel(np.array([lo, hi], dtype=float).T.copy(), np.array(tol, float))
    return robot.replace_moduli(hi), unc


def target_pose(values: Sequence[float], robot: RobotModel) -> np.ndarray:
    """A target pose (dof values, m and rad) for the IK; raises :class:`InputError`."""
    v = np.array([float(x) for x in values])
    if v.shape != (robot.dof,):
        raise InputError(f"target_pose: need {robot.dof} values "
                         f"({', '.join(robot.dof_names)}), got {v.size}")
    if not np.all(np.isfinite(v)):
        raise InputError(f"target_pose: values must be finite, got {v.tolist()}")
    return v


def scenario_from_robot_parameters(msg: Any, base: Scenario) -> Scenario:
    """A validated scenario from a ``RobotParameters`` message (any object with its
    attributes); the nominal specification (IK redundancy resolution) and the analysis
    budget are kept from ``base``; ``alpha > 0`` replaces the base alpha. Empty
    modulus ranges mean a certain modulus, empty tolerances zero. Raises
    :class:`InputError` with the reason."""
    n = len(msg.cable_names)
    planar = bool(msg.planar)
    dim = 2 if planar else 3
    if n == 0:
        raise InputError("RobotParameters: no cables")
    anchors = [float(v) for v in msg.anchors]
    atts = [float(v) for v in msg.attachments]
    for what, arr in (("anchors", anchors), ("attachments", atts)):
        if len(arr) != dim * n:
            raise InputError(f"RobotParameters.{what}: need {dim} values per cable "
                             f"({dim * n}), got {len(arr)}")
    per = {}
    for key in ("diameters", "linear_densities", "young_moduli"):
        per[key] = _per_cable(getattr(msg, key), n, f"RobotParameters.{key}")
        if per[key] is None:
            raise InputError(f"RobotParameters.{key}: empty")
    lo = _per_cable(msg.young_modulus_lower, n, "RobotParameters.young_modulus_lower")
    hi = _per_cable(msg.young_modulus_upper, n, "RobotParameters.young_modulus_upper")
    if (lo is None) != (hi is None):
        raise InputError("RobotParameters: young_modulus_lower and young_modulus_upper must "
                         "both be given or both be empty")
    tol = _per_cable(msg.length_tolerances, n, "RobotParameters.length_tolerances")
    cables = [{"name": str(msg.cable_names[i]),
               "anchor": anchors[dim * i:dim * (i + 1)],
               "attachment": atts[dim * i:dim * (i + 1)],
               "diameter": per["diameters"][i],
               "linear_density": per["linear_densities"][i],
               "young_modulus": per["young_moduli"][i]} for i in range(n)]
    if lo is None:
        bounds = [[e, e] for e in per["young_moduli"]]
    else:
        bounds = [[a, b] for a, b in zip(lo, hi)]
    nominal = base.nominal
    nom: dict[str, Any] = {}
    if nominal.pose is not None:
        nom["pose"] = list(nominal.pose)
    red = nominal.redundancy
    if red is not None:
        if red.kind == "min_tension_norm":
            nom["inverse_kinematics"] = {"resolution": red.kind, "min_tension": red.min_tension}
        else:
            nom["inverse_kinematics"] = {"resolution": red.kind, "cables": list(red.cables),
                                         "values": list(red.values)}
    if not nom:
        nom["lengths"] = [1.0] * n          # placeholder: samples bring their own lengths
    alpha = float(msg.alpha)
    d = {"robot": {"name": str(msg.name) or (base.robot.name if base.robot else "robot"),
                   "planar": planar,
                   "gravity": float(msg.gravity), "platform": {"mass": float(msg.platform_mass)},
                   "cables": cables},
         "uncertainty": {"young_modulus": bounds,
                         "length_tolerance": tol if tol is not None else 0.0},
         "nominal": nom,
         "analysis": {"alpha": alpha if math.isfinite(alpha) and alpha > 0
                      else base.analysis.alpha,
                      "certify": base.analysis.certify, "max_time": base.analysis.max_time,
                      "max_boxes": base.analysis.max_boxes}}
    try:
        return scenario_from_dict(d, "RobotParameters message")
    except ScenarioError as exc:
        raise InputError(f"RobotParameters: {exc}") from None
    except (ArithmeticError, ValueError, TypeError) as exc:
        # e.g. a diameter of 1e200 m: its area overflows while the model is built
        raise InputError(f"RobotParameters: values out of range "
                         f"({type(exc).__name__}: {exc})") from None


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
    bounds allow (planar robots: x and z, y of zero size), or None without bounds."""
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


def certify_choice(value: int, default: bool) -> bool:
    """Whether a request certifies: its ``certify`` field (``CERTIFY_DEFAULT``: the
    node's ``default``, ``CERTIFY_YES``, ``CERTIFY_NO``); raises :class:`InputError` for
    any other value."""
    if value == CERTIFY_YES:
        return True
    if value == CERTIFY_NO:
        return False
    if value == CERTIFY_DEFAULT:
        return bool(default)
    raise InputError(f'certify must be CERTIFY_DEFAULT (0), CERTIFY_YES (1) or '
                     f'CERTIFY_NO (2), got {value}')


def finite_number(name: str, value: float) -> float:
    """``value`` as a float; raises :class:`InputError` naming ``name`` for NaN/inf."""
    value = float(value)
    if not math.isfinite(value):
        raise InputError(f'{name} must be a finite number, got {value!r}')
    return value


def workspace_grid(names: Sequence[str], lower: Sequence[float], upper: Sequence[float],
                   counts: Sequence[int], robot: RobotModel, max_cells: int) -> WorkspaceGrid:
    """The grid of an ``AnalyzeWorkspace`` goal (``axis_*`` arrays: pose component
    names, first and last values in m or rad, value counts); raises :class:`InputError`
    naming the problem (sizes, unknown or repeated components, NaN, empty ranges, more
    than ``max_cells`` cells)."""
    names = list(names)
    sizes = {"axis_lower": len(lower), "axis_upper": len(upper), "axis_count": len(counts)}
    if not names:
        raise InputError("axis_names is empty: give the pose components to grid "
                         f"({', '.join(robot.dof_names)})")
    for key, size in sizes.items():
        if size != len(names):
            raise InputError(f"{key} has {size} values for {len(names)} axis_names")
    try:
        grid = WorkspaceGrid.from_items(
            [(n, float(lo), float(hi), int(c)) for n, lo, hi, c in zip(names, lower, upper,
                                                                      counts)],
            tuple(robot.dof_names))
    except GridError as exc:
        raise InputError(str(exc)) from None
    if grid.size > max_cells:
        raise InputError(f"the grid has {grid.size} cells, more than workspace_max_cells "
                         f"({max_cells})")
    return grid


def workspace_status(result: WorkspaceResult) -> int:
    """``WS_OK`` when every cell was analysed, ``WS_CANCELED`` when canceled, else
    ``WS_PARTIAL`` (some cells failed)."""
    if result.canceled:
        return WS_CANCELED
    return WS_OK if result.success else WS_PARTIAL


def workspace_result_fields(result: WorkspaceResult | None, dof_names: Sequence[str],
                            status: int | None = None, message: str = "",
                            compute_time: float = 0.0) -> dict[str, Any]:
    """Fields of the ``AnalyzeWorkspace`` result. ``result`` None (nothing was run):
    empty arrays with ``status`` (default ``WS_FAILED``) and ``message``. Per-cell
    arrays are in grid order; ``poses``/``lower``/``upper`` are cells x dof, row-major;
    a failed cell has NaN bounds and errors."""
    dof = len(dof_names)
    out: dict[str, Any] = {"dof_names": list(dof_names), "compute_time": float(compute_time)}
    if result is None:
        out.update(status=WS_FAILED if status is None else status, message=message,
                   cells_total=0, cells_certified=0, cells_failed=0,
                   max_position_error=math.nan, max_orientation_error=math.nan)
        return out
    cells = result.cells
    nan = [math.nan] * dof

    def row(c, key):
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
    return out


def workspace_feedback_fields(done: int, total: int, certified: int, failed: int
                              ) -> dict[str, int]:
    """Fields of the ``AnalyzeWorkspace`` feedback (cell counts)."""
    return {"cells_done": int(done), "cells_total": int(total),
            "cells_certified": int(certified), "cells_failed": int(failed)}
