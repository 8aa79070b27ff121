"""Validation of incoming messages and requests (no ROS import): every check names
the problem in an :class:`InputError`, and a valid input comes back as model values.

- :func:`lengths_from_joint_state`, :func:`cable_lengths_from_joint_state`: rest lengths
  (m) in the robot's cable order from the ``name``/``position`` arrays of a
  ``sensor_msgs/JointState`` (the second ignores joints that are not cables);
- :func:`scenario_from_robot_parameters`: a validated scenario from a
  ``cdpr_accuracy_msgs/RobotParameters`` (any object with its attributes);
- the load and geometry fields of both (:func:`load_uncertainty`);
- ``AnalyzePose`` requests: :func:`uncertainty_override`, :func:`target_pose` (m, rad,
  world frame, z up), :func:`certify_choice`, :func:`finite_number`;
- :func:`workspace_grid`: the grid of an ``AnalyzeWorkspace`` goal.

Units SI (m, rad, N, Pa, kg/m, s). See docs/ros.md ("Robot descriptions at run time",
"The service ``~/analyze_pose``", "The action ``~/analyze_workspace``").
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from typing import Any

import numpy as np

from ..model.robot import RobotModel, UncertaintyModel
from ..model.scenario import Scenario, ScenarioError, scenario_from_dict, uncertainty_from_dict
from ..workspace.grid import GridError, WorkspaceGrid

__all__ = ["InputError", "lengths_from_joint_state", "cable_lengths_from_joint_state",
           "scenario_from_robot_parameters",
           "uncertainty_override", "load_uncertainty", "scenario_error", "LOAD_FIELDS",
           "target_pose", "CERTIFY_DEFAULT", "CERTIFY_YES",
           "CERTIFY_NO", "certify_choice", "finite_number", "workspace_grid"]

# the `certify` constants of AnalyzePose.srv and of the AnalyzeWorkspace.action goal
CERTIFY_DEFAULT, CERTIFY_YES, CERTIFY_NO = 0, 1, 2


class InputError(ValueError):
    """A message or request that cannot be analysed; the text names the problem."""


def lengths_from_joint_state(names: Sequence[str], positions: Sequence[float],
                             robot: RobotModel) -> np.ndarray:
    """Rest lengths (m) in the robot's cable order from JointState ``name``/``position``.

    Names are matched (any order); every cable exactly once, no other name; lengths
    finite and positive. Raises :class:`InputError` naming the problem. (The
    ``~/analyze_pose`` request; samples use :func:`cable_lengths_from_joint_state`.)
    """
    return _lengths(names, positions, robot, ignore_others=False)[0]


def cable_lengths_from_joint_state(names: Sequence[str], positions: Sequence[float],
                                   robot: RobotModel) -> tuple[np.ndarray, list[str]]:
    """Rest lengths (m) in the robot's cable order from a JointState that may hold other
    joints too (a robot's combined ``/joint_states``), and the names ignored.

    Only the robot's cable names are read (any order, each exactly once, finite and
    positive); other joints and their values are ignored. A missing cable is an
    :class:`InputError` naming it (and the names that were ignored).
    """
    return _lengths(names, positions, robot, ignore_others=True)


def _lengths(names: Sequence[str], positions: Sequence[float], robot: RobotModel,
             ignore_others: bool) -> tuple[np.ndarray, list[str]]:
    names = [str(n) for n in names]
    pos = list(positions)
    if len(names) != len(pos):
        raise InputError(f"JointState has {len(names)} names but {len(pos)} positions")
    known = robot.cable_names
    known_set = set(known)
    seen: dict[str, float] = {}
    ignored: list[str] = []
    for name, value in zip(names, pos, strict=True):
        if name not in known_set:
            if ignore_others:
                ignored.append(name)
                continue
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
        text = f"missing cable length(s): {', '.join(missing)}"
        if ignored:
            shown = ', '.join(repr(n) for n in ignored[:8]) + (', ...' if len(ignored) > 8
                                                               else '')
            text += (f" (the robot {robot.name!r} has {', '.join(known)}; ignored joints: "
                     f"{shown})")
        raise InputError(text)
    return np.array([seen[c] for c in known]), ignored


def _per_cable(values: Sequence[float], n: int, what: str) -> list[float] | None:
    """Per-cable values from 0 (None), 1 (repeated n times) or n values."""
    v = [float(x) for x in values]
    if not v:
        return None
    if len(v) == 1:
        return v * n
    if len(v) != n:
        raise InputError(f"{what}: need 0, 1 or {n} values, got {len(v)}")
    return v


#: the uncertainty keys of a scenario and the message fields that carry them
LOAD_FIELDS = {"uncertainty.mass": "mass_range",
               "uncertainty.external_force": "external_force_lower/upper",
               "uncertainty.external_moment": "external_moment_lower/upper",
               "uncertainty.anchor_tolerance": "anchor_tolerances",
               "uncertainty.attachment_tolerance": "attachment_tolerances",
               "uncertainty.center_of_mass_tolerance": "center_of_mass_tolerance"}


def load_uncertainty(msg: Any, planar: bool, n: int) -> dict[str, Any]:
    """The ``uncertainty`` keys of the load and geometry fields of a ``RobotParameters``
    message or an ``AnalyzePose`` request (any object with those attributes; a missing
    or empty field means certain): ``mass_range`` [lo, hi] (kg); the
    ``external_force_lower/upper`` (N) and ``external_moment_lower/upper`` (N m) world
    components (planar: force x, z and the moment about y; spatial: x, y, z);
    ``anchor_tolerances``, ``attachment_tolerances`` (m, one value or 2 (planar) / 3
    (spatial) per cable, flattened) and ``center_of_mass_tolerance`` (one value or one
    per coordinate). Sizes are checked here (:class:`InputError` naming the field); the
    values by the scenario parser (:func:`scenario_error`).
    """
    dim = 2 if planar else 3

    def field(name: str) -> list[float]:
        return [float(v) for v in getattr(msg, name, [])]

    out: dict[str, Any] = {}
    mass = field("mass_range")
    if mass:
        if len(mass) != 2:
            raise InputError(f"mass_range: need 0 or 2 values [lower, upper] (kg), got "
                             f"{len(mass)}")
        out["mass"] = mass
    for key, size in (("external_force", dim), ("external_moment", 1 if planar else 3)):
        lo, hi = field(f"{key}_lower"), field(f"{key}_upper")
        if len(lo) != len(hi) or len(lo) not in (0, size):
            raise InputError(f"{key}_lower/upper: need 0 or {size} values each, got "
                             f"{len(lo)} and {len(hi)}")
        if lo:
            out[key] = [[a, b] for a, b in zip(lo, hi, strict=True)]
    for key, fname, per in (("anchor_tolerance", "anchor_tolerances", n),
                            ("attachment_tolerance", "attachment_tolerances", n),
                            ("center_of_mass_tolerance", "center_of_mass_tolerance", 1)):
        v = field(fname)
        if len(v) == 1:
            out[key] = v[0]
        elif len(v) == dim * per:
            rows = [v[dim * i:dim * (i + 1)] for i in range(per)]
            out[key] = rows[0] if per == 1 else rows
        elif v:
            raise InputError(f"{fname}: need 0, 1 or {dim * per} values ({dim} per "
                             f"{'cable' if per > 1 else 'coordinate set'}), got {len(v)}")
    return out


def scenario_error(exc: ScenarioError) -> str:
    """The text of a scenario error, with the message field names instead of the
    scenario keys of :data:`LOAD_FIELDS`.
    """
    text = str(exc).replace("robot.platform.mass", "platform_mass")
    for key, fname in LOAD_FIELDS.items():
        text = text.replace(key, fname)
    return text


def uncertainty_override(robot: RobotModel, young_lower: Sequence[float],
                         young_upper: Sequence[float], tolerances: Sequence[float],
                         load: Any = None) -> tuple[RobotModel, UncertaintyModel]:
    """The uncertainty model of an ``AnalyzePose`` request with ``override_uncertainty``:
    each array empty (moduli certain at the robot's nominal values; no length
    tolerance), one value for all cables, or one per cable (moduli in Pa, tolerances in
    m); ``load`` the request itself for the load and geometry fields
    (:func:`load_uncertainty`; None: certain). The nominal moduli become the upper
    bounds, the nominal external wrench the midpoints of its ranges (the conventions of
    the scenario files). Raises :class:`InputError`.
    """
    n = robot.n_cables
    lo = _per_cable(young_lower, n, "young_modulus_lower")
    hi = _per_cable(young_upper, n, "young_modulus_upper")
    if (lo is None) != (hi is None):
        raise InputError("young_modulus_lower and young_modulus_upper must both be given "
                         "or both be empty")
    if lo is None:
        lo = hi = [float(e) for e in robot.young_moduli]
    for i, (a, b) in enumerate(zip(lo, hi, strict=True)):
        if not (math.isfinite(a) and math.isfinite(b) and 0 < a <= b):
            raise InputError(f"Young modulus range of {robot.cable_names[i]!r} must satisfy "
                             f"0 < lower <= upper (finite), got [{a!r}, {b!r}] Pa")
    tol = _per_cable(tolerances, n, "length_tolerances") or [0.0] * n
    for i, t in enumerate(tol):
        if not (math.isfinite(t) and t >= 0):
            raise InputError(f"length tolerance of {robot.cable_names[i]!r} must be finite "
                             f"and >= 0, got {t!r} m")
    d = {"young_modulus": [[a, b] for a, b in zip(lo, hi, strict=True)],
         "length_tolerance": tol, **load_uncertainty(load, robot.planar, n)}
    try:
        unc = uncertainty_from_dict(d, robot)
    except ScenarioError as exc:
        raise InputError(scenario_error(exc)) from None
    return robot.replace_moduli(hi).with_load(robot.mass, unc.nominal_wrench()), unc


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
    :class:`InputError` with the reason.
    """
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
        bounds = [[a, b] for a, b in zip(lo, hi, strict=True)]
    nom = _nominal_spec(base, n)
    alpha = float(msg.alpha)
    d = {"robot": {"name": str(msg.name) or (base.robot.name if base.robot else "robot"),
                   "planar": planar,
                   "gravity": float(msg.gravity), "platform": {"mass": float(msg.platform_mass)},
                   "cables": cables},
         "uncertainty": {"young_modulus": bounds,
                         "length_tolerance": tol if tol is not None else 0.0,
                         **load_uncertainty(msg, planar, n)},
         "nominal": nom,
         "analysis": _analysis_spec(base, alpha)}
    try:
        return scenario_from_dict(d, "RobotParameters message")
    except ScenarioError as exc:
        raise InputError(f"RobotParameters: {scenario_error(exc)}") from None
    except (ArithmeticError, ValueError, TypeError) as exc:
        # e.g. a diameter of 1e200 m: its area overflows while the model is built
        raise InputError(f"RobotParameters: values out of range "
                         f"({type(exc).__name__}: {exc})") from None


def _nominal_spec(base: Scenario, n: int) -> dict[str, Any]:
    """The ``nominal`` section of a scenario dict with the pose and IK of ``base``."""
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
    return nom


def _analysis_spec(base: Scenario, alpha: float) -> dict[str, Any]:
    """The ``analysis`` section: ``base``'s, with ``alpha`` if finite and positive."""
    return {"alpha": alpha if math.isfinite(alpha) and alpha > 0 else base.analysis.alpha,
            "certify": base.analysis.certify, "max_time": base.analysis.max_time,
            "max_boxes": base.analysis.max_boxes, "max_memory": base.analysis.max_memory}


def certify_choice(value: int, default: bool) -> bool:
    """Whether a request certifies: its ``certify`` field (``CERTIFY_DEFAULT``: the
    node's ``default``, ``CERTIFY_YES``, ``CERTIFY_NO``); raises :class:`InputError` for
    any other value.
    """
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
    than ``max_cells`` cells).
    """
    names = list(names)
    sizes = {"axis_lower": len(lower), "axis_upper": len(upper), "axis_count": len(counts)}
    if not names:
        raise InputError("axis_names is empty: give the pose components to grid "
                         f"({', '.join(robot.dof_names)})")
    for key, size in sizes.items():
        if size != len(names):
            raise InputError(f"{key} has {size} values for {len(names)} axis_names")
    items = [(n, float(lo), float(hi), int(c))
             for n, lo, hi, c in zip(names, lower, upper, counts, strict=True)]
    try:
        grid = WorkspaceGrid.from_items(items, tuple(robot.dof_names))
    except GridError as exc:
        raise InputError(str(exc)) from None
    if grid.size > max_cells:
        raise InputError(f"the grid has {grid.size} cells, more than workspace_max_cells "
                         f"({max_cells})")
    return grid
