"""The node's parameters as plain data, and the configuration built from them (no ROS import).

:data:`PARAMETERS` is the one table of the node's parameters (name, type, default,
description, inclusive range); the node declares them from it. :func:`build_config`
turns a dict of parameter values into an immutable :class:`NodeConfig` (loading the
scenario file) or raises :class:`ConfigError` naming the parameter. See docs/ros.md.
"""

from __future__ import annotations

import math
import os
import sys
from collections.abc import Mapping
from dataclasses import dataclass
from typing import Any, cast

from ..model import defaults
from ..model.scenario import Scenario, ScenarioError, load_scenario
from ..uncertainty.verify import Budget
from .worker import QUEUE_POLICIES

__all__ = ["DIAGNOSTICS_PERIOD", "PACKAGE_NAME", "PARAMETERS", "ConfigError", "NodeConfig",
           "ParameterSpec", "build_config", "check_value", "default_values",
           "package_share_directory", "resolve_scenario_file"]

PACKAGE_NAME = "cdpr_accuracy"
#: the period parameter, named as diagnostic_updater names it
DIAGNOSTICS_PERIOD = 'diagnostic_updater.period'
#: relative tolerance at the ends of a float range (rclpy's Node.PARAM_REL_TOL)
RANGE_REL_TOL = 1e-6

ParameterValue = bool | int | float | str
_TYPE_NAMES = {bool: 'a bool', int: 'an integer', float: 'a double', str: 'a string'}


@dataclass(frozen=True)
class ParameterSpec:
    """One node parameter: ``range`` is ``(from, to)``, inclusive, or None (unbounded)."""

    name: str
    type: type
    default: ParameterValue
    description: str
    range: tuple[int, int] | tuple[float, float] | None = None


def _p(name: str, default: ParameterValue, description: str,
       range: tuple[int, int] | tuple[float, float] | None = None) -> ParameterSpec:
    return ParameterSpec(name, type(default), default, description, range)


#: every parameter of the node (besides use_sim_time), in declaration order. alpha,
#: max_time, max_boxes and max_memory default to 0, "the scenario's value" (its analysis section,
#: whose own defaults are those of cdpr_accuracy.model.defaults).
PARAMETERS: dict[str, ParameterSpec] = {p.name: p for p in (
    _p('scenario_file', '', 'YAML robot description (scenario: robot, uncertainty, nominal IK '
                            'resolution, analysis); a relative path is resolved against '
                            'share/cdpr_accuracy, e.g. config/merlet2019_planar.yaml'),
    _p('alpha', 0.0, 'accuracy of the certified bounds (m, rad, N); 0: the scenario value',
       (0.0, 1.0)),
    _p('certify', defaults.CERTIFY, 'run step 2 (certification) after the fast step-1 estimate'),
    _p('max_time', 0.0, 'time-out (s) of the whole analysis of one sample (step 1 and the '
                        'certification); 0: the scenario value (a side not proven in time '
                        'is reported not certified, a walk not done in time FAILED, with '
                        'the reason)',
       (0.0, 86400.0)),
    _p('max_boxes', 0, 'box budget of one certification; 0: the scenario value',
       (0, 1_000_000_000)),
    _p('max_memory', 0.0, 'memory (MiB) one certification may add to the process; beyond '
                          'it the open sides are reported not certified; 0: the scenario '
                          'value (default 2048)', (0.0, 1.0e7)),
    _p('publish_estimate', True, 'publish the step-1 estimate (status ESTIMATE) before the '
                                 'certified result'),
    _p('queue_policy', 'latest',
       "samples waiting while one computes: 'latest' (a new sample replaces the waiting "
       "one) or 'fifo' (queue_size, oldest dropped)"),
    _p('queue_size', 1, "waiting samples kept with queue_policy 'fifo'", (1, 10000)),
    _p('input_queue_depth', 100, 'depth of the cable_lengths subscription (DDS history; read '
                                 'at start): samples beyond it in a burst are lost before the '
                                 'node sees them', (1, 100000)),
    _p('frame_id', 'world', 'frame of the published headers and markers'),
    _p('platform_frame_id', 'platform', 'child frame of the nominal platform pose on /tf '
                                        '(where tf2_msgs is installed)'),
    _p(DIAGNOSTICS_PERIOD, 1.0, 'period of /diagnostics (s), as diagnostic_updater names it',
       (0.05, 60.0)),
    _p('marker_points', 30, 'points per cable LINE_STRIP in ~/markers', (2, 1000)),
    _p('marker_lifetime', 10.0, 'lifetime (s) of the markers in ~/markers (RViz drops them '
                                'when no newer result comes); 0: forever', (0.0, 86400.0)),
    _p('workspace_workers', 1, 'processes that run the cells of ~/analyze_workspace (1: in '
                               "the node's process, one cell after the other, leaving the "
                               'other cores to the samples)', (1, 256)),
    _p('workspace_max_cells', 10000, 'largest grid ~/analyze_workspace accepts (cells)',
       (1, 10_000_000)),
)}


class ConfigError(ValueError):
    """A parameter value the node cannot work with (the text names it)."""


@dataclass(frozen=True)
class NodeConfig:
    """Immutable snapshot of everything one analysis depends on (SI units).

    ``alpha``, ``max_time``, ``max_boxes`` and ``max_memory`` (MiB) are the effective
    values (a parameter 0 replaced by the scenario's); ``version`` counts the
    descriptions (1 at start).
    """

    scenario: Scenario
    scenario_file: str
    alpha: float
    certify: bool
    max_time: float
    max_boxes: int
    max_memory: float
    publish_estimate: bool
    frame_id: str
    platform_frame_id: str
    marker_points: int
    marker_lifetime: float
    workspace_workers: int
    workspace_max_cells: int
    version: int = 1
    #: where the description came from: '' (the scenario file) or 'robot_parameters'
    description_source: str = ''

    @property
    def budget(self) -> Budget:
        """The budget (boxes, seconds, MiB) of one analysis."""
        return Budget(max_boxes=self.max_boxes, max_time=self.max_time,
                      max_memory=self.max_memory)


def default_values() -> dict[str, ParameterValue]:
    """Every parameter at its default."""
    return {name: spec.default for name, spec in PARAMETERS.items()}


def check_value(name: str, value: Any) -> None:
    """Raise :class:`ConfigError` unless ``value`` has the type of parameter ``name`` and
    lies in its range (the checks rclpy makes with the node's descriptors: no implicit
    int-to-float conversion, the ends of a float range within a relative 1e-6).
    """
    spec = PARAMETERS.get(name)
    if spec is None:
        raise ConfigError(f'unknown parameter {name!r}')
    if type(value) is not spec.type:
        raise ConfigError(f'parameter {name}: expected {_TYPE_NAMES[spec.type]}, '
                          f'got {value!r} ({type(value).__name__})')
    if spec.range is None:
        return
    lo, hi = spec.range
    number = cast(float, value)         # an int or a float: the type check above
    if spec.type is float:
        at_end = (math.isclose(number, lo, rel_tol=RANGE_REL_TOL)
                  or math.isclose(number, hi, rel_tol=RANGE_REL_TOL))
    else:
        at_end = number in (lo, hi)
    if not at_end and not lo < number < hi:
        raise ConfigError(f'parameter {name}: out of range [{lo}, {hi}], got {value!r}')


def package_share_directory() -> str:
    """Return share/cdpr_accuracy of the install (ament index, else this interpreter's prefix)."""
    # Outside a sourced workspace (the pip venv of tools/bootstrap.sh) the ament index
    # is not on AMENT_PREFIX_PATH; the venv prefix has the layout.
    fallback = os.path.join(sys.prefix, 'share', PACKAGE_NAME)
    try:
        from ament_index_python.packages import PackageNotFoundError, get_package_share_directory
    except ImportError:
        return fallback
    try:
        return get_package_share_directory(PACKAGE_NAME)
    except (PackageNotFoundError, OSError, ValueError, LookupError):
        return fallback


def resolve_scenario_file(value: str) -> str:
    """Absolute paths stay; a relative path is taken relative to the package share directory."""
    if not value or os.path.isabs(value):
        return value
    return os.path.join(package_share_directory(), value)


def build_config(values: Mapping[str, Any], old: NodeConfig | None = None) -> NodeConfig:
    """Validate parameter values into a new config. Raises :class:`ConfigError`.

    ``values`` maps parameter names to values (a missing one takes its default). The
    scenario file is loaded on the first call (``old`` None) or when its resolved path
    differs from ``old``'s; otherwise ``old``'s scenario is kept and the version counts
    on.
    """
    values = {**default_values(), **values}
    for name, value in values.items():
        check_value(name, value)
    path = resolve_scenario_file(values['scenario_file'])
    source = ''
    if old is not None and path == old.scenario_file:
        scenario, source = old.scenario, old.description_source
    else:
        if not path:
            raise ConfigError('parameter scenario_file is empty: give a robot scenario '
                              '(e.g. config/merlet2019_planar.yaml)')
        try:
            scenario = load_scenario(path)
        except ScenarioError as exc:
            raise ConfigError(f'scenario_file: {exc}') from None
        if scenario.nominal.lengths_box is not None:
            raise ConfigError(f"scenario_file '{path}': a box of nominal lengths cannot "
                              'be a node description (the node analyses samples)')
    alpha = float(values['alpha'])
    if not math.isfinite(alpha) or alpha < 0:
        raise ConfigError(f'alpha must be >= 0 (0: the scenario value), got {alpha!r}')
    max_time = float(values['max_time'])
    if not math.isfinite(max_time) or max_time < 0:
        raise ConfigError(f'max_time must be >= 0 s, got {max_time!r}')
    max_memory = float(values['max_memory'])
    if not math.isfinite(max_memory) or max_memory < 0:
        raise ConfigError(f'max_memory must be >= 0 MiB, got {max_memory!r}')
    if values['queue_policy'] not in QUEUE_POLICIES:
        raise ConfigError(f"queue_policy must be one of {', '.join(QUEUE_POLICIES)}, "
                          f"got {values['queue_policy']!r}")
    for key in ('frame_id', 'platform_frame_id'):
        if not values[key]:
            raise ConfigError(f'{key} must not be empty')
    if values['frame_id'] == values['platform_frame_id']:
        raise ConfigError(f"platform_frame_id must differ from frame_id "
                          f"({values['frame_id']!r})")
    an = scenario.analysis
    return NodeConfig(
        scenario=scenario, scenario_file=path,
        alpha=alpha if alpha > 0 else an.alpha, certify=bool(values['certify']),
        max_time=max_time if max_time > 0 else an.max_time,
        max_boxes=int(values['max_boxes']) or an.max_boxes,
        max_memory=max_memory if max_memory > 0 else an.max_memory,
        publish_estimate=bool(values['publish_estimate']), frame_id=values['frame_id'],
        platform_frame_id=values['platform_frame_id'],
        marker_points=int(values['marker_points']),
        marker_lifetime=float(values['marker_lifetime']),
        workspace_workers=int(values['workspace_workers']),
        workspace_max_cells=int(values['workspace_max_cells']),
        version=1 if old is None else old.version + 1, description_source=source)
