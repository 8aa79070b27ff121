"""Scenario files: robot description, uncertainty model, nominal state, analysis options.

The YAML contract is documented in the README ("Scenario file"). Every error is a
:class:`ScenarioError` whose message starts with the dotted path of the bad key,
e.g. ``robot.cables[2].diameter: must be a positive number, got -0.006``.
"""

from __future__ import annotations

import math
import re
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np
import yaml

from . import defaults
from .robot import CableSpec, RobotModel, UncertaintyModel

__all__ = ["ScenarioError", "Scenario", "NominalSpec", "Redundancy", "AnalysisSpec",
           "load_scenario", "scenario_from_dict", "parse_yaml", "REDUNDANCY_KINDS",
           "uncertainty_from_dict", "GEOMETRY_KEYS"]

REDUNDANCY_KINDS = ("fixed_vertical_force", "fixed_lengths", "min_tension_norm")


class _Loader(yaml.SafeLoader):
    """Safe loader that reads ``5.0e6`` and ``1e-5`` as floats (YAML 1.2 style);
    PyYAML's YAML 1.1 resolver would return them as strings.
    """


_Loader.add_implicit_resolver(
    "tag:yaml.org,2002:float",
    re.compile(r"""^(?:[-+]?(?:[0-9][0-9_]*)\.[0-9_]*(?:[eE][-+]?[0-9]+)?
                   |[-+]?(?:[0-9][0-9_]*)(?:[eE][-+]?[0-9]+)
                   |\.[0-9_]+(?:[eE][-+]?[0-9]+)?
                   |[-+]?\.(?:inf|Inf|INF)
                   |\.(?:nan|NaN|NAN))$""", re.X),
    list("-+0123456789."))


def parse_yaml(text: str) -> Any:
    """Parse YAML text with the scenario loader (floats in exponent notation)."""
    return yaml.load(text, Loader=_Loader)


class ScenarioError(ValueError):
    """A scenario (file, dict or message) that does not describe a valid problem."""


@dataclass(frozen=True)
class Redundancy:
    """How the inverse kinematics of a redundant robot is resolved.

    ``fixed_vertical_force``: ``Fz`` at B (N) of the named cables is fixed to ``values``;
    ``fixed_lengths``: rest lengths (m) of the named cables are fixed;
    ``min_tension_norm``: minimum 2-norm of the platform-end tensions, each at least
    ``min_tension`` (N).
    """

    kind: str
    cables: tuple[str, ...] = ()
    values: tuple[float, ...] = ()
    min_tension: float = 0.0

    def describe(self) -> str:
        """The resolution as text, e.g. ``fixed_vertical_force(cable_1=-20, cable_2=-20)``."""
        if self.kind == "min_tension_norm":
            return f"min_tension_norm(min_tension={self.min_tension:g} N)"
        pairs = ", ".join(f"{c}={v:g}" for c, v in zip(self.cables, self.values, strict=False))
        return f"{self.kind}({pairs})"


@dataclass(frozen=True)
class NominalSpec:
    """Nominal state: a pose with an IK resolution, rest lengths (DK), or a box of rest
    lengths ``lengths_box`` ((lo, hi) per cable, m; docs/method.md §9).
    """

    pose: tuple[float, ...] | None
    lengths: tuple[float, ...] | None
    redundancy: Redundancy | None
    lengths_box: tuple[tuple[float, float], ...] | None = None


#: step-1 walk strategies of a scenario (``auto`` picks by the number of codes)
WALKS = ("auto", "all", "predicted")


@dataclass(frozen=True)
class AnalysisSpec:
    """``alpha``: accuracy of the certified bounds (m, rad, N); ``certify``: run step 2;
    ``max_time`` (s) / ``max_boxes`` / ``max_memory`` (MiB the analysis may add to the
    process's resident memory): budget of step 2 (exhausted: not certified);
    ``walk``: the step-1 strategy, ``"auto"`` (every code up to 2^12, the predicted
    extremal codes beyond), ``"all"`` or ``"predicted"``
    (:mod:`cdpr_accuracy.uncertainty.walk`).
    """

    alpha: float = defaults.ALPHA
    certify: bool = defaults.CERTIFY
    max_time: float = defaults.MAX_TIME
    max_boxes: int = defaults.MAX_BOXES
    walk: str = defaults.WALK
    max_memory: float = defaults.MAX_MEMORY


@dataclass(frozen=True)
class Scenario:
    """A validated scenario file: the robot, its uncertainty, the nominal state and the
    analysis options; ``source`` names the file (or ``<dict>``).
    """

    robot: RobotModel
    uncertainty: UncertaintyModel
    nominal: NominalSpec
    analysis: AnalysisSpec
    source: str = "<dict>"

    @property
    def nominal_moduli(self) -> np.ndarray:
        """Moduli of the nominal state (Pa): the upper bound of each range."""
        return self.uncertainty.young_modulus_bounds[:, 1].copy()


# -- validation helpers ------------------------------------------------------------------
def _get(d: dict, key: str, path: str, default: Any = ...) -> Any:
    if not isinstance(d, dict):
        raise ScenarioError(f"{path or '<root>'}: must be a mapping, got {type(d).__name__}")
    if key not in d:
        if default is ...:
            raise ScenarioError(f"{_join(path, key)}: missing required key")
        return default
    return d[key]


def _join(path: str, key: str) -> str:
    return f"{path}.{key}" if path else key


def _number(v: Any, path: str, positive: bool = False, nonneg: bool = False) -> float:
    if isinstance(v, bool) or not isinstance(v, (int, float)):
        raise ScenarioError(f"{path}: must be a number, got {v!r}")
    x = float(v)
    if not math.isfinite(x):
        raise ScenarioError(f"{path}: must be finite, got {v!r}")
    if positive and x <= 0:
        raise ScenarioError(f"{path}: must be a positive number, got {v!r}")
    if nonneg and x < 0:
        raise ScenarioError(f"{path}: must be >= 0, got {v!r}")
    return x


def _name(v: Any, path: str) -> str:
    if not isinstance(v, str) or not v.strip():
        raise ScenarioError(f"{path}: must be a non-empty string, got {v!r}")
    return v


def _vector(v: Any, size: int, path: str) -> list[float]:
    if not isinstance(v, (list, tuple)):
        raise ScenarioError(f"{path}: must be a list of {size} numbers, got {v!r}")
    if len(v) != size:
        raise ScenarioError(f"{path}: must have {size} components, got {len(v)}")
    return [_number(x, f"{path}[{i}]") for i, x in enumerate(v)]


def _mapping(d: Any, path: str) -> dict:
    if not isinstance(d, dict):
        raise ScenarioError(f"{path or '<root>'}: must be a mapping, got "
                            f"{type(d).__name__} {d!r}")
    return d


def _check_keys(d: dict, allowed: set[str], path: str) -> None:
    _mapping(d, path)
    extra = sorted(str(k) for k in set(d) - allowed)
    if extra:
        raise ScenarioError(f"{_join(path, extra[0])}: unknown key (allowed: "
                            f"{', '.join(sorted(allowed))})")


def _per_cable(v: Any, n: int, path: str, pair: bool):
    """A value for all cables or a list with one value per cable."""
    def one(x, p):
        if pair:
            lo, hi = _vector(x, 2, p)
            if lo <= 0:
                raise ScenarioError(f"{p}: lower bound must be positive, got {lo!r}")
            if lo > hi:
                raise ScenarioError(f"{p}: lower bound {lo!r} > upper bound {hi!r}")
            return (lo, hi)
        return _number(x, p, nonneg=True)

    if pair and isinstance(v, (list, tuple)) and len(v) and isinstance(v[0], (list, tuple)):
        if len(v) != n:
            raise ScenarioError(f"{path}: per-cable list must have {n} entries, got {len(v)}")
        return [one(x, f"{path}[{i}]") for i, x in enumerate(v)]
    if not pair and isinstance(v, (list, tuple)):
        if len(v) != n:
            raise ScenarioError(f"{path}: per-cable list must have {n} entries, got {len(v)}")
        return [one(x, f"{path}[{i}]") for i, x in enumerate(v)]
    return [one(v, path)] * n


# -- loading -----------------------------------------------------------------------------
def _robot_from_dict(d: dict) -> RobotModel:
    path = "robot"
    _check_keys(d, {"name", "planar", "gravity", "platform", "cables"}, path)
    name = _name(_get(d, "name", path, "robot"), "robot.name")
    planar = _get(d, "planar", path, False)
    if not isinstance(planar, bool):
        raise ScenarioError(f"robot.planar: must be true or false, got {planar!r}")
    gravity = _number(_get(d, "gravity", path, 9.81), "robot.gravity", positive=True)
    platform = _get(d, "platform", path)
    _check_keys(platform, {"mass", "center_of_mass"}, "robot.platform")
    mass = _number(_get(platform, "mass", "robot.platform"), "robot.platform.mass",
                   positive=True)
    dim = 2 if planar else 3
    com = _vector(platform.get("center_of_mass", [0.0] * dim), dim,
                  "robot.platform.center_of_mass")
    cables_raw = _get(d, "cables", path)
    if not isinstance(cables_raw, list) or not cables_raw:
        raise ScenarioError("robot.cables: must be a non-empty list of cables")
    dof = 3 if planar else 6
    if len(cables_raw) < dof:
        raise ScenarioError(f"robot.cables: a {'planar' if planar else 'spatial'} robot needs "
                            f"at least {dof} cables, got {len(cables_raw)}")
    cables = []
    seen = set()
    for i, c in enumerate(cables_raw):
        p = f"robot.cables[{i}]"
        _check_keys(c, {"name", "anchor", "attachment", "diameter", "linear_density",
                        "young_modulus"}, p)
        cname = _name(_get(c, "name", p, f"cable_{i + 1}"), f"{p}.name")
        if cname in seen:
            raise ScenarioError(f"{p}.name: duplicate cable name {cname!r}")
        seen.add(cname)
        anchor = _vector(_get(c, "anchor", p), dim, f"{p}.anchor")
        att = _vector(_get(c, "attachment", p), dim, f"{p}.attachment")
        att = [a - o for a, o in zip(att, com, strict=False)]
        if planar:
            anchor = [anchor[0], 0.0, anchor[1]]
            att = [att[0], 0.0, att[1]]
        cables.append(CableSpec(
            name=cname, anchor=np.array(anchor), attachment=np.array(att),
            diameter=_number(_get(c, "diameter", p), f"{p}.diameter", positive=True),
            linear_density=_number(_get(c, "linear_density", p), f"{p}.linear_density",
                                   nonneg=True),
            young_modulus=_number(_get(c, "young_modulus", p), f"{p}.young_modulus",
                                  positive=True),
        ))
    return RobotModel.build(name, planar, gravity, mass, cables)


#: the uncertainty keys of the geometry (tolerances in m)
GEOMETRY_KEYS = ("anchor_tolerance", "attachment_tolerance", "center_of_mass_tolerance")


def _ranges(v: Any, size: int, path: str) -> np.ndarray:
    """``size`` ``[lo, hi]`` pairs (finite, lo <= hi) as a (size, 2) array."""
    if not isinstance(v, (list, tuple)) or len(v) != size:
        raise ScenarioError(f"{path}: must be a list of {size} [lo, hi] pairs, got {v!r}")
    out = np.empty((size, 2))
    for i, x in enumerate(v):
        lo, hi = _vector(x, 2, f"{path}[{i}]")
        if lo > hi:
            raise ScenarioError(f"{path}[{i}]: lower bound {lo!r} > upper bound {hi!r}")
        out[i] = lo, hi
    return out


def _tolerances(v: Any, n: int, dim: int, path: str) -> np.ndarray:
    """Tolerances (m, >= 0): one number for every coordinate, or (``n > 0``) one list of
    ``dim`` per cable, or (``n = 0``, a single point) one list of ``dim``.
    """
    if not isinstance(v, (list, tuple)):
        return np.full((max(n, 1), dim), _number(v, path, nonneg=True))
    if n == 0:
        return np.array([[_number(x, f"{path}[{k}]", nonneg=True)
                          for k, x in enumerate(_vector(v, dim, path))]])
    if len(v) != n:
        raise ScenarioError(f"{path}: per-cable list must have {n} entries, got {len(v)}")
    return np.array([[_number(x, f"{path}[{i}][{k}]", nonneg=True)
                      for k, x in enumerate(_vector(r, dim, f"{path}[{i}]"))]
                     for i, r in enumerate(v)])


def uncertainty_from_dict(d: dict | None, robot: RobotModel) -> UncertaintyModel:
    """Parse and validate the ``uncertainty`` section of a scenario for ``robot``."""
    n = robot.n_cables
    if d is None:
        d = {}
    _check_keys(d, {"young_modulus", "length_tolerance", "mass", "external_force",
                    "external_moment", *GEOMETRY_KEYS}, "uncertainty")
    d = dict(d)
    e_raw = d.get("young_modulus")
    if e_raw is None:
        bounds = [(c.young_modulus, c.young_modulus) for c in robot.cables]
    else:
        bounds = _per_cable(e_raw, n, "uncertainty.young_modulus", pair=True)
    tol = _per_cable(d.get("length_tolerance", 0.0), n, "uncertainty.length_tolerance",
                     pair=False)
    dim = 2 if robot.planar else 3
    geometry: dict[str, np.ndarray | None] = {key: None for key in GEOMETRY_KEYS}
    for key in GEOMETRY_KEYS:
        if key in d:
            path = f"uncertainty.{key}"
            t = _tolerances(d[key], 0 if key == "center_of_mass_tolerance" else n, dim, path)
            full = np.zeros((len(t), 3))
            full[:, [0, 2] if robot.planar else [0, 1, 2]] = t
            geometry[key] = full[0] if key == "center_of_mass_tolerance" else full
    mass = None
    if "mass" in d:
        lo, hi = _vector(d["mass"], 2, "uncertainty.mass")
        if lo <= 0:
            raise ScenarioError(f"uncertainty.mass: lower bound must be positive, got {lo!r}")
        if lo > hi:
            raise ScenarioError(f"uncertainty.mass: lower bound {lo!r} > upper bound {hi!r}")
        if not lo <= robot.mass <= hi:
            raise ScenarioError(f"uncertainty.mass: the range [{lo!r}, {hi!r}] kg must hold "
                                f"the platform's mass robot.platform.mass = {robot.mass!r} "
                                "kg (the nominal state)")
        mass = np.array([lo, hi])
    force = moment = None
    if "external_force" in d:
        r = _ranges(d["external_force"], dim, "uncertainty.external_force")
        force = np.zeros((3, 2))
        force[[0, 2] if robot.planar else [0, 1, 2]] = r
    if "external_moment" in d:
        r = _ranges(d["external_moment"], 1 if robot.planar else 3,
                    "uncertainty.external_moment")
        moment = np.zeros((3, 2))
        moment[[1] if robot.planar else [0, 1, 2]] = r
    return UncertaintyModel(np.array(bounds, dtype=float), np.array(tol, dtype=float),
                            mass, force, moment, geometry["anchor_tolerance"],
                            geometry["attachment_tolerance"],
                            geometry["center_of_mass_tolerance"])


def _nominal_from_dict(d: dict, robot: RobotModel) -> NominalSpec:
    path = "nominal"
    _check_keys(d, {"pose", "inverse_kinematics", "lengths", "lengths_box"}, path)
    pose = d.get("pose")
    if pose is not None:
        pose = tuple(_vector(pose, robot.dof, "nominal.pose"))
    lengths = d.get("lengths")
    ik = d.get("inverse_kinematics")
    box = d.get("lengths_box")
    if box is not None:
        if lengths is not None or ik is not None:
            raise ScenarioError("nominal: give one of 'inverse_kinematics', 'lengths' and "
                                "'lengths_box'")
        if not (isinstance(box, (list, tuple)) and len(box) == robot.n_cables):
            raise ScenarioError(f"nominal.lengths_box: must be a list of {robot.n_cables} "
                                "[lo, hi] pairs")
        pairs = _per_cable(box, robot.n_cables, "nominal.lengths_box", pair=True)
        return NominalSpec(pose, None, None, tuple(tuple(pr) for pr in pairs))
    if lengths is not None and ik is not None:
        raise ScenarioError("nominal: give either 'inverse_kinematics' or 'lengths', not both")
    if lengths is not None:
        vals = _vector(lengths, robot.n_cables, "nominal.lengths")
        for i, v in enumerate(vals):
            if v <= 0:
                raise ScenarioError(f"nominal.lengths[{i}]: rest length must be positive, "
                                    f"got {v!r}")
        return NominalSpec(pose, tuple(vals), None)
    if pose is None:
        raise ScenarioError("nominal.pose: missing required key (needed with "
                            "inverse_kinematics)")
    if ik is None:
        raise ScenarioError("nominal: missing 'inverse_kinematics' or 'lengths'")
    return NominalSpec(pose, None, redundancy_from_dict(ik, robot, "nominal.inverse_kinematics"))


def redundancy_from_dict(d: dict, robot: RobotModel, path: str) -> Redundancy:
    """Parse and validate an IK redundancy resolution."""
    _check_keys(d, {"resolution", "cables", "value", "values", "min_tension"}, path)
    kind = _get(d, "resolution", path)
    if kind not in REDUNDANCY_KINDS:
        raise ScenarioError(f"{path}.resolution: unknown resolution {kind!r} (one of "
                            f"{', '.join(REDUNDANCY_KINDS)})")
    if kind == "min_tension_norm":
        mt = _number(d.get("min_tension", 0.0), f"{path}.min_tension", nonneg=True)
        return Redundancy(kind, min_tension=mt)
    cables = _get(d, "cables", path)
    if not isinstance(cables, list) or not cables:
        raise ScenarioError(f"{path}.cables: must be a non-empty list of cable names")
    for i, c in enumerate(cables):
        if c not in robot.cable_names:
            raise ScenarioError(f"{path}.cables[{i}]: unknown cable name {c!r}; known cables: "
                                f"{', '.join(robot.cable_names)}")
    if "values" in d:
        values = _vector(d["values"], len(cables), f"{path}.values")
    else:
        values = [_number(_get(d, "value", path), f"{path}.value")] * len(cables)
    if kind == "fixed_lengths":
        for i, v in enumerate(values):
            if v <= 0:
                raise ScenarioError(f"{path}.values[{i}]: rest length must be positive, "
                                    f"got {v!r}")
    return Redundancy(kind, tuple(cables), tuple(values))


def scenario_from_dict(d: Any, source: str = "<dict>") -> Scenario:
    """Build and validate a :class:`Scenario` from a parsed YAML mapping."""
    if not isinstance(d, dict):
        raise ScenarioError(f"<root>: a scenario must be a mapping, got {type(d).__name__}")
    _check_keys(d, {"robot", "uncertainty", "nominal", "analysis"}, "")
    robot = _robot_from_dict(_get(d, "robot", ""))
    unc = uncertainty_from_dict(d.get("uncertainty"), robot)
    nominal = _nominal_from_dict(_get(d, "nominal", ""), robot)
    an = d.get("analysis")
    an = {} if an is None else an
    _check_keys(an, {"alpha", "certify", "max_time", "max_boxes", "max_memory", "walk"},
                "analysis")
    alpha = _number(an.get("alpha", defaults.ALPHA), "analysis.alpha", positive=True)
    certify = an.get("certify", defaults.CERTIFY)
    if not isinstance(certify, bool):
        raise ScenarioError(f"analysis.certify: must be true or false, got {certify!r}")
    # the nominal robot uses the upper modulus bounds, the midpoints of the external
    # force and moment ranges
    robot = robot.replace_moduli(unc.young_modulus_bounds[:, 1])
    robot = robot.with_load(robot.mass, unc.nominal_wrench())
    geometry = unc.parameter_names(robot)
    if nominal.lengths_box is not None and (unc.uncertain_mass or unc.uncertain_wrench
                                            or any(g[0] in "ABG" for g in geometry)):
        raise ScenarioError("nominal.lengths_box: not available with an uncertain load or "
                            "geometry yet (give nominal.lengths or "
                            "nominal.inverse_kinematics)")
    max_time = _number(an.get("max_time", defaults.MAX_TIME), "analysis.max_time", positive=True)
    max_boxes = an.get("max_boxes", defaults.MAX_BOXES)
    if isinstance(max_boxes, bool) or not isinstance(max_boxes, int) or max_boxes < 1:
        raise ScenarioError(f"analysis.max_boxes: must be a positive integer, got {max_boxes!r}")
    max_memory = _number(an.get("max_memory", defaults.MAX_MEMORY), "analysis.max_memory",
                         positive=True)
    walk = an.get("walk", defaults.WALK)
    if walk not in WALKS:
        raise ScenarioError(f"analysis.walk: must be one of {', '.join(WALKS)}, got {walk!r}")
    return Scenario(robot, unc, nominal,
                    AnalysisSpec(alpha, certify, max_time, max_boxes, walk, max_memory), source)


def load_scenario(path: str | Path) -> Scenario:
    """Read and validate a scenario YAML file."""
    p = Path(path)
    try:
        text = p.read_text()
    except OSError as exc:
        raise ScenarioError(f"cannot read scenario file {str(p)!r}: {exc.strerror}") from None
    try:
        data = parse_yaml(text)
    except yaml.YAMLError as exc:
        # the YAML error names its stream "<unicode string>": name the file instead
        where = str(exc).replace('"<unicode string>"', repr(str(p)).replace("'", '"'))
        raise ScenarioError(f"{p}: invalid YAML: {where}") from None
    return scenario_from_dict(data, source=str(p))
