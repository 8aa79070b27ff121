"""The `cdpr_accuracy` node (executable `cdpr_accuracy_node`): a thin ROS adapter.

Cable-length samples (``cable_lengths``, JointState) and ``~/analyze_pose`` requests
become jobs of the ROS-free library (:func:`cdpr_accuracy.analysis.analyze`)
run by worker threads (:mod:`cdpr_accuracy.ros.worker`); the executor threads only
validate input, take a snapshot of the configuration and publish. Every job uses
one immutable :class:`NodeConfig`, so a parameter change or a new
``robot_parameters`` message never mixes into a running computation.

Executors: the node spins in a ``SingleThreadedExecutor`` (a loopback round trip of a
rejected sample takes about 2 ms; a ``MultiThreadedExecutor`` measured about 18 ms).
``~/analyze_pose`` must not hold up that executor while its request computes, and
rclpy sends a service response only when the callback returns (an ``async``
callback would make the executor poll busily). So the service lives on a hidden
helper node (``_cdpr_accuracy_service``) with its own executor thread, under the
name the main node resolves for ``~/analyze_pose`` (namespaces and remappings
apply); its callback waits for the service worker while samples, timers and
parameter services keep being served.

The action ``~/analyze_workspace`` (a grid of nominal poses, :mod:`cdpr_accuracy.workspace`)
lives on a second helper node (``_cdpr_accuracy_workspace``) in a
``MultiThreadedExecutor``: its execute callback runs the cells (in its own thread,
or in a process pool with ``workspace_workers`` > 1) while another thread takes
cancel requests. One goal runs at a time; a goal arriving meanwhile is rejected
(logged and counted).
"""

from __future__ import annotations

import math
import os
import sys
import threading
import time
from dataclasses import dataclass, replace

import numpy as np

from ament_index_python.packages import get_package_share_directory, PackageNotFoundError
from builtin_interfaces.msg import Time
from cdpr_accuracy_msgs.action import AnalyzeWorkspace
from cdpr_accuracy_msgs.msg import PoseErrorBounds, RobotParameters, TensionRanges
from cdpr_accuracy_msgs.srv import AnalyzePose
from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus, KeyValue
from geometry_msgs.msg import Point
from rcl_interfaces.msg import FloatingPointRange, IntegerRange, ParameterDescriptor
from rcl_interfaces.msg import SetParametersResult
import rclpy
from rclpy.action import ActionServer, CancelResponse, GoalResponse
from rclpy.callback_groups import ReentrantCallbackGroup
from rclpy.exceptions import InvalidParameterTypeException, InvalidParameterValueException
from rclpy.executors import (ExternalShutdownException, MultiThreadedExecutor,
                             SingleThreadedExecutor)
from rclpy.node import Node
from sensor_msgs.msg import JointState
from visualization_msgs.msg import Marker, MarkerArray

from .. import messages as mf
from ..uncertainty.verify import Budget
from ..model.scenario import Scenario, ScenarioError, load_scenario
from ..report import AnalysisReport
from ..analysis import analyze
from ..workspace import analyze_workspace
from .faults import from_environment as faults_from_environment
from .worker import QUEUE_POLICIES, Job, Worker

NODE_NAME = 'cdpr_accuracy'
SERVICE_NODE_NAME = '_cdpr_accuracy_service'
WORKSPACE_NODE_NAME = '_cdpr_accuracy_workspace'
PACKAGE_NAME = 'cdpr_accuracy'


def package_share_directory():
    """Return share/cdpr_accuracy of the install (ament index, else this interpreter's prefix)."""
    try:
        return get_package_share_directory(PACKAGE_NAME)
    except (PackageNotFoundError, OSError, ValueError, LookupError):
        # Outside a sourced workspace (the pip venv of tools/bootstrap.sh) the
        # ament index is not on AMENT_PREFIX_PATH; the venv prefix has the layout.
        return os.path.join(sys.prefix, 'share', PACKAGE_NAME)


def resolve_scenario_file(value):
    """Absolute paths stay; a relative path is taken relative to the package share directory."""
    if not value or os.path.isabs(value):
        return value
    return os.path.join(package_share_directory(), value)


class ConfigError(ValueError):
    """A parameter value the node cannot work with (the text names it)."""


@dataclass(frozen=True)
class NodeConfig:
    """Immutable snapshot of everything one analysis depends on (SI units)."""

    scenario: Scenario
    scenario_file: str
    alpha: float
    certify: bool
    max_time: float
    max_boxes: int
    publish_estimate: bool
    frame_id: str
    marker_points: int
    workspace_workers: int = 1
    workspace_max_cells: int = 10000
    version: int = 1

    @property
    def budget(self) -> Budget:
        return Budget(max_boxes=self.max_boxes, max_time=self.max_time)


# name: (default, description, range) of the parameters besides the robot description
_PARAMETERS = {
    'scenario_file': ('', 'YAML robot description (scenario: robot, uncertainty, nominal IK '
                          'resolution, analysis); a relative path is resolved against '
                          'share/cdpr_accuracy, e.g. config/merlet2019_planar.yaml', None),
    'alpha': (0.0, 'accuracy of the certified bounds (m, rad, N); 0: the scenario value',
              FloatingPointRange(from_value=0.0, to_value=1.0)),
    'certify': (True, 'run step 2 (certification) after the fast step-1 estimate', None),
    'max_time': (0.0, 'time-out (s) of step 1 and of the certification of one sample, '
                      'each; 0: the scenario value (a side not proven in time is reported '
                      'not certified, a walk not done in time FAILED, with the reason)',
                 FloatingPointRange(from_value=0.0, to_value=86400.0)),
    'max_boxes': (0, 'box budget of one certification; 0: the scenario value',
                  IntegerRange(from_value=0, to_value=1_000_000_000)),
    'publish_estimate': (True, 'publish the step-1 estimate (status ESTIMATE) before the '
                               'certified result', None),
    'queue_policy': ('latest', "samples waiting while one computes: 'latest' (a new sample "
                               "replaces the waiting one) or 'fifo' (queue_size, oldest "
                               "dropped)", None),
    'queue_size': (1, "waiting samples kept with queue_policy 'fifo'",
                   IntegerRange(from_value=1, to_value=10000)),
    'input_queue_depth': (100, 'depth of the cable_lengths subscription (DDS history; read '
                               'at start): samples beyond it in a burst are lost before the '
                               'node sees them', IntegerRange(from_value=1, to_value=100000)),
    'frame_id': ('world', 'frame of the published headers and markers', None),
    'diagnostics_period': (1.0, 'period of /diagnostics (s)',
                           FloatingPointRange(from_value=0.05, to_value=60.0)),
    'marker_points': (30, 'points per cable LINE_STRIP in ~/markers',
                      IntegerRange(from_value=2, to_value=1000)),
    'workspace_workers': (1, 'processes that run the cells of ~/analyze_workspace (1: in '
                             "the node's process, one cell after the other, leaving the "
                             'other cores to the samples)',
                          IntegerRange(from_value=1, to_value=256)),
    'workspace_max_cells': (10000, 'largest grid ~/analyze_workspace accepts (cells)',
                            IntegerRange(from_value=1, to_value=10_000_000)),
}


def _stamp_to_float(stamp: Time) -> float:
    return stamp.sec + 1e-9 * stamp.nanosec


class CdprAccuracyNode(Node):
    """Analyses cable-length samples and publishes guaranteed pose error bounds."""

    def __init__(self, **kwargs):
        super().__init__(NODE_NAME, **kwargs)
        for name, (default, text, rng) in _PARAMETERS.items():
            desc = ParameterDescriptor(description=text)
            if isinstance(rng, FloatingPointRange):
                desc.floating_point_range = [rng]
            elif isinstance(rng, IntegerRange):
                desc.integer_range = [rng]
            try:
                self.declare_parameter(name, default, desc)
            except (InvalidParameterValueException, InvalidParameterTypeException) as exc:
                raise ConfigError(f'parameter {name}: {exc}') from None
        self._lock = threading.Lock()
        try:
            # test-only (cdpr_accuracy.ros.faults): read once, inert when unset
            self._faults = faults_from_environment()
        except ValueError as exc:
            raise ConfigError(str(exc)) from None
        values = {name: self.get_parameter(name).value for name in _PARAMETERS}
        self._config = self._build_config(values, None)   # ConfigError: caller exits
        self._values = values
        self.counts = {'samples_received': 0, 'samples_invalid': 0, 'samples_analysed': 0,
                       'samples_failed': 0, 'robot_parameters_accepted': 0,
                       'robot_parameters_rejected': 0, 'service_calls': 0,
                       'service_failed': 0, 'workspace_goals': 0,
                       'workspace_rejected': 0, 'workspace_failed': 0}
        self.last_error = ''
        self.last_times = {'estimate': math.nan, 'result': math.nan, 'service': math.nan,
                           'workspace': math.nan}
        self._workspace_progress = ''                 # 'k/n cells' while a goal runs
        self._closing = False
        self.worker = Worker(values['queue_policy'], values['queue_size'],
                             name='cdpr_accuracy_samples')
        self.service_worker = Worker('fifo', 16, name='cdpr_accuracy_service')

        self.pub_bounds = self.create_publisher(PoseErrorBounds, '~/pose_error_bounds', 10)
        self.pub_tensions = self.create_publisher(TensionRanges, '~/tension_ranges', 10)
        self.pub_markers = self.create_publisher(MarkerArray, '~/markers', 10)
        self.pub_diag = self.create_publisher(DiagnosticArray, '/diagnostics', 10)
        self.create_subscription(JointState, 'cable_lengths', self._on_cable_lengths,
                                 values['input_queue_depth'])
        self.create_subscription(RobotParameters, 'robot_parameters',
                                 self._on_robot_parameters, 10)
        # the service on the helper node (see the module doc), under this node's name
        self.service_node = rclpy.create_node(
            SERVICE_NODE_NAME, context=self.context, start_parameter_services=False,
            use_global_arguments=True)
        self.service_node.create_service(AnalyzePose, self.resolve_service_name('~/analyze_pose'),
                                         self._on_analyze_pose)
        # the workspace action on its own helper node (see the module doc)
        self.workspace_node = rclpy.create_node(
            WORKSPACE_NODE_NAME, context=self.context, start_parameter_services=False,
            use_global_arguments=True)
        self.workspace_server = ActionServer(
            self.workspace_node, AnalyzeWorkspace,
            self.resolve_topic_name('~/analyze_workspace'), self._on_workspace_execute,
            goal_callback=self._on_workspace_goal, cancel_callback=self._on_workspace_cancel,
            callback_group=ReentrantCallbackGroup())
        self._diag_timer = self.create_timer(values['diagnostics_period'],
                                             self._publish_diagnostics)
        self.add_on_set_parameters_callback(self._on_set_parameters)
        cfg = self._config
        if self._faults.active:
            self.get_logger().warning(f'TEST-ONLY fault injection active: {self._faults.spec}')
        self.get_logger().info(
            f"started (scenario_file: '{cfg.scenario_file}', robot '{cfg.scenario.robot.name}', "
            f"{cfg.scenario.robot.n_cables} cables, alpha {cfg.alpha:g}, certify {cfg.certify})")

    # -- configuration -----------------------------------------------------------------
    def _build_config(self, values: dict, old: NodeConfig | None) -> NodeConfig:
        """Validate parameter values into a new config (loads the scenario when its file
        changed or on the first call). Raises :class:`ConfigError`."""
        path = resolve_scenario_file(values['scenario_file'])
        if old is not None and path == old.scenario_file:
            scenario = old.scenario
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
        if values['queue_policy'] not in QUEUE_POLICIES:
            raise ConfigError(f"queue_policy must be one of {', '.join(QUEUE_POLICIES)}, "
                              f"got {values['queue_policy']!r}")
        if not values['frame_id']:
            raise ConfigError('frame_id must not be empty')
        an = scenario.analysis
        return NodeConfig(
            scenario=scenario, scenario_file=path,
            alpha=alpha if alpha > 0 else an.alpha, certify=bool(values['certify']),
            max_time=max_time if max_time > 0 else an.max_time,
            max_boxes=int(values['max_boxes']) or an.max_boxes,
            publish_estimate=bool(values['publish_estimate']), frame_id=values['frame_id'],
            marker_points=int(values['marker_points']),
            workspace_workers=int(values['workspace_workers']),
            workspace_max_cells=int(values['workspace_max_cells']),
            version=1 if old is None else old.version + 1)

    def config(self) -> NodeConfig:
        with self._lock:
            return self._config

    def _on_set_parameters(self, params) -> SetParametersResult:
        for p in params:
            if p.name == 'input_queue_depth' and p.value != self._values['input_queue_depth']:
                return SetParametersResult(
                    successful=False, reason='input_queue_depth is read at start only')
        with self._lock:
            values = dict(self._values)
            values.update({p.name: p.value for p in params if p.name in _PARAMETERS})
            try:
                new = self._build_config(values, self._config)
                self.worker.configure(values['queue_policy'], values['queue_size'])
            except Exception as exc:    # noqa: BLE001 - ConfigError, or a file the checks missed
                text = str(exc) if isinstance(exc, (ConfigError, ValueError)) else \
                    f'{type(exc).__name__}: {exc}'
                self.get_logger().warning(f'parameter change rejected: {text}')
                return SetParametersResult(successful=False, reason=text)
            self._config, self._values = new, values
        if any(p.name == 'diagnostics_period' for p in params):
            self._diag_timer.cancel()
            self.destroy_timer(self._diag_timer)
            self._diag_timer = self.create_timer(values['diagnostics_period'],
                                                 self._publish_diagnostics)
        self.get_logger().info('parameters changed: ' + ', '.join(
            f'{p.name}={p.value!r}' for p in params) + f' (description version {new.version})')
        return SetParametersResult(successful=True)

    # -- inputs ------------------------------------------------------------------------
    def _stamp(self, stamp: Time) -> Time:
        """The sample's stamp, or now (node clock: /clock under use_sim_time) when unset."""
        if stamp.sec == 0 and stamp.nanosec == 0:
            return self.get_clock().now().to_msg()
        return stamp

    def _on_cable_lengths(self, msg: JointState) -> None:
        cfg = self.config()
        stamp = self._stamp(msg.header.stamp)
        with self._lock:
            self.counts['samples_received'] += 1
        try:
            lengths = mf.lengths_from_joint_state(msg.name, msg.position, cfg.scenario.robot)
        except mf.InputError as exc:
            self._reject('samples_invalid', f'cable_lengths: {exc}', stamp, cfg)
            return
        except Exception as exc:        # noqa: BLE001 - never let a message stop the node
            self._reject('samples_invalid', f'cable_lengths: cannot read the sample: '
                         f'{type(exc).__name__}: {exc}', stamp, cfg)
            return
        label = f'sample {_stamp_to_float(stamp):.9f}'
        self.worker.submit(Job(lambda: self._run_sample(cfg, stamp, lengths),
                               lambda exc: self._job_failed(cfg, stamp, exc, lengths),
                               label))

    def _on_robot_parameters(self, msg: RobotParameters) -> None:
        stamp = self._stamp(msg.header.stamp)
        with self._lock:
            old = self._config
            try:
                scenario = mf.scenario_from_robot_parameters(msg, old.scenario)
            except mf.InputError as exc:
                err = str(exc)
            except Exception as exc:    # noqa: BLE001 - never let a message stop the node
                err = f'cannot validate the message: {type(exc).__name__}: {exc}'
            else:
                err = ''
                alpha = float(msg.alpha)
                self._config = replace(old, scenario=scenario, version=old.version + 1,
                                       alpha=alpha if math.isfinite(alpha) and alpha > 0
                                       else old.alpha)
                self.counts['robot_parameters_accepted'] += 1
                version = self._config.version
        if err:
            self._reject('robot_parameters_rejected',
                         f'robot_parameters rejected, the previous description stays: {err}',
                         stamp, old)
            return
        self.get_logger().info(f"robot description replaced by robot_parameters "
                               f"('{scenario.robot.name}', {scenario.robot.n_cables} cables, "
                               f'version {version})')

    def _reject(self, counter: str, text: str, stamp: Time, cfg: NodeConfig) -> None:
        """Bad input: log, count, remember and publish a FAILED result naming it."""
        self.get_logger().warning(text)
        with self._lock:
            self.counts[counter] += 1
            self.last_error = text
        self._publish(mf.failed_report(cfg.scenario.robot, text, cfg.alpha), stamp, cfg)

    # -- computation (worker threads) --------------------------------------------------
    def _analyse(self, cfg: NodeConfig, lengths=None, pose=None, robot=None,
                 uncertainty=None, alpha=None, certify=None, on_estimate=None
                 ) -> AnalysisReport:
        sc = cfg.scenario
        return analyze(robot or sc.robot, uncertainty or sc.uncertainty, pose=pose,
                       lengths=lengths, redundancy=sc.nominal.redundancy if pose is not None
                       else None, alpha=cfg.alpha if alpha is None else alpha,
                       certify=cfg.certify if certify is None else certify,
                       budget=cfg.budget, on_estimate=on_estimate)

    def _run_sample(self, cfg: NodeConfig, stamp: Time, lengths: np.ndarray) -> None:
        t0 = time.perf_counter()
        self._faults.before_sample(stamp.sec)

        def estimate(rep: AnalysisReport) -> None:
            self._publish(rep, stamp, cfg)
            with self._lock:
                self.last_times['estimate'] = time.perf_counter() - t0
            self._faults.after_estimate(stamp.sec)

        rep = self._analyse(cfg, lengths=lengths,
                            on_estimate=estimate if cfg.publish_estimate else None)
        with self._lock:                # counted before it is published
            self.counts['samples_analysed'] += 1
            self.last_times['result'] = time.perf_counter() - t0
            if not rep.success:
                self.counts['samples_failed'] += 1
                self.last_error = f'sample: {rep.message}'
        self._publish(rep, stamp, cfg)
        if not rep.success:
            self.get_logger().warning(f'sample not analysed: {rep.message}')
        else:
            self._publish_markers(rep, stamp, cfg)

    def _job_failed(self, cfg: NodeConfig, stamp: Time, exc: BaseException,
                    lengths=()) -> None:
        text = f'internal error while analysing: {type(exc).__name__}: {exc}'
        self.get_logger().error(text)
        with self._lock:
            self.counts['samples_failed'] += 1
            self.last_error = text
        self._publish(mf.failed_report(cfg.scenario.robot, text, cfg.alpha, lengths), stamp, cfg)

    # -- service -----------------------------------------------------------------------
    def _on_analyze_pose(self, request, response):
        cfg = self.config()
        stamp = self.get_clock().now().to_msg()
        with self._lock:
            self.counts['service_calls'] += 1
            number = self.counts['service_calls']
        try:
            kwargs = self._request_inputs(request, cfg)
        except mf.InputError as exc:
            return self._service_failed(response, cfg, stamp, str(exc))
        except Exception as exc:        # noqa: BLE001 - a request the checks missed
            return self._service_failed(response, cfg, stamp,
                                        f'bad request: {type(exc).__name__}: {exc}')
        done = threading.Event()
        box: dict = {}

        def run():
            # the outcome is stored before `done` is set: the waiting callback must
            # never see `done` without a report or an error
            try:
                self._faults.service_call(number)
                box['report'] = self._analyse(cfg, **kwargs)
            except Exception as exc:    # noqa: BLE001 - reported in the response
                box['error'] = f'internal error: {type(exc).__name__}: {exc}'
            finally:
                done.set()

        t0 = time.perf_counter()
        self.service_worker.submit(Job(run, None, 'analyze_pose'))
        # wait in short slices so that a shutdown is not held up by a computation
        while not done.wait(0.1):
            if self._closing or not rclpy.ok(context=self.context):
                return self._service_failed(response, cfg, stamp, 'node shutting down')
        if 'error' in box:
            return self._service_failed(response, cfg, stamp, box['error'])
        rep = box['report']
        with self._lock:
            self.last_times['service'] = time.perf_counter() - t0
            if not rep.success:
                self.counts['service_failed'] += 1
        self._fill(response.bounds, response.tensions, rep, stamp, cfg)
        response.success = bool(rep.success)
        response.message = rep.message
        return response

    def _request_inputs(self, request, cfg: NodeConfig) -> dict:
        """Analysis arguments of an AnalyzePose request; raises InputError."""
        robot = cfg.scenario.robot
        kwargs: dict = {}
        if request.override_uncertainty:
            kwargs['robot'], kwargs['uncertainty'] = mf.uncertainty_override(
                robot, request.young_modulus_lower, request.young_modulus_upper,
                request.length_tolerances)
            robot = kwargs['robot']
        if len(request.lengths):
            names = list(request.cable_names) or list(robot.cable_names)
            kwargs['lengths'] = mf.lengths_from_joint_state(names, request.lengths, robot)
        elif len(request.target_pose):
            if cfg.scenario.nominal.redundancy is None:
                raise mf.InputError('target_pose given, but the scenario has no IK '
                                    'redundancy resolution (nominal.inverse_kinematics)')
            kwargs['pose'] = mf.target_pose(request.target_pose, robot)
        else:
            raise mf.InputError('give lengths (with cable_names) or a target_pose')
        alpha = mf.finite_number('alpha', request.alpha)
        if alpha > 0:
            kwargs['alpha'] = alpha
        kwargs['certify'] = mf.certify_choice(request.certify, cfg.certify)
        return kwargs

    def _service_failed(self, response, cfg: NodeConfig, stamp: Time, text: str):
        self.get_logger().warning(f'analyze_pose: {text}')
        with self._lock:
            self.counts['service_failed'] += 1
            self.last_error = f'analyze_pose: {text}'
        self._fill(response.bounds, response.tensions,
                   mf.failed_report(cfg.scenario.robot, text, cfg.alpha), stamp, cfg)
        response.success = False
        response.message = text
        return response

    # -- workspace action --------------------------------------------------------------
    def _on_workspace_goal(self, goal) -> GoalResponse:
        """One goal at a time: a goal arriving while one runs is rejected (logged)."""
        with self._lock:
            busy = bool(self._workspace_progress) or self._closing
            if busy:
                self.counts['workspace_rejected'] += 1
                text = ('analyze_workspace: goal rejected: '
                        + ('the node is shutting down' if self._closing else
                           f'a workspace analysis is running ({self._workspace_progress})'))
                self.last_error = text
            else:
                self._workspace_progress = 'starting'
        if busy:
            self.get_logger().warning(text)
            return GoalResponse.REJECT
        return GoalResponse.ACCEPT

    def _on_workspace_cancel(self, goal_handle) -> CancelResponse:
        self.get_logger().info('analyze_workspace: cancel requested (the running cell '
                               'finishes, the others are not run)')
        return CancelResponse.ACCEPT

    def _on_workspace_execute(self, goal_handle):
        """Run the cells of the goal's grid, publishing feedback after each one."""
        cfg = self.config()
        goal = goal_handle.request
        dof_names = list(cfg.scenario.robot.dof_names)
        t0 = time.perf_counter()
        with self._lock:
            self.counts['workspace_goals'] += 1
        try:
            result = self._workspace_run(goal_handle, goal, cfg)
            fields = mf.workspace_result_fields(result, dof_names,
                                                compute_time=time.perf_counter() - t0)
        except mf.InputError as exc:
            fields = mf.workspace_result_fields(None, dof_names, message=str(exc))
        except Exception as exc:        # noqa: BLE001 - reported in the result
            fields = mf.workspace_result_fields(
                None, dof_names, message=f'internal error: {type(exc).__name__}: {exc}')
        finally:
            with self._lock:
                self._workspace_progress = ''
                self.last_times['workspace'] = time.perf_counter() - t0
        out = AnalyzeWorkspace.Result()
        for key, value in fields.items():
            setattr(out, key, value)
        status = fields['status']
        if status == mf.WS_FAILED:
            with self._lock:
                self.counts['workspace_failed'] += 1
                self.last_error = f'analyze_workspace: {out.message}'
            self.get_logger().warning(f'analyze_workspace: {out.message}')
        else:
            self.get_logger().info(f'analyze_workspace: {out.message}')
        try:
            if status == mf.WS_CANCELED and goal_handle.is_cancel_requested:
                goal_handle.canceled()
            elif status == mf.WS_FAILED or self._closing:
                goal_handle.abort()
            else:
                goal_handle.succeed()
        except Exception:               # noqa: BLE001 - the context went down at shutdown
            if not self._closing:
                raise
        return out

    def _workspace_run(self, goal_handle, goal, cfg: NodeConfig):
        """The WorkspaceResult of a goal (raises InputError for a bad goal)."""
        sc = cfg.scenario
        if sc.nominal.redundancy is None:
            raise mf.InputError('the scenario has no IK redundancy resolution '
                                '(nominal.inverse_kinematics): the workspace needs poses')
        grid = mf.workspace_grid(goal.axis_names, goal.axis_lower, goal.axis_upper,
                                 goal.axis_count, sc.robot, cfg.workspace_max_cells)
        alpha = mf.finite_number('alpha', goal.alpha)
        max_time = mf.finite_number('max_time_per_cell', goal.max_time_per_cell)
        certify = mf.certify_choice(goal.certify, cfg.certify)
        scenario = replace(sc, analysis=replace(sc.analysis, max_boxes=cfg.max_boxes))
        counts = {'certified': 0, 'failed': 0}

        def on_cell(cell, done: int, total: int) -> None:
            counts['certified'] += int(cell.certified)
            counts['failed'] += int(not cell.success)
            with self._lock:
                self._workspace_progress = f'{done}/{total} cells'
            fb = AnalyzeWorkspace.Feedback(**mf.workspace_feedback_fields(
                done, total, counts['certified'], counts['failed']))
            try:
                goal_handle.publish_feedback(fb)
            except Exception:           # noqa: BLE001 - the context went down at shutdown
                if not self._closing:
                    raise

        self.get_logger().info(f'analyze_workspace: {grid.size} cells '
                               f'({cfg.workspace_workers} worker(s))')
        return analyze_workspace(
            scenario, grid, alpha=alpha if alpha > 0 else cfg.alpha, certify=certify,
            max_time=max_time if max_time > 0 else cfg.max_time,
            workers=cfg.workspace_workers, on_cell=on_cell,
            cancel=lambda: goal_handle.is_cancel_requested or self._closing)

    # -- outputs -----------------------------------------------------------------------
    def _fill(self, bounds: PoseErrorBounds, tensions: TensionRanges, rep: AnalysisReport,
              stamp: Time, cfg: NodeConfig) -> None:
        for msg, fields in ((bounds, mf.bounds_fields(rep)), (tensions, mf.tension_fields(rep))):
            msg.header.stamp = stamp
            msg.header.frame_id = cfg.frame_id
            for key, value in fields.items():
                setattr(msg, key, value)

    def _publish(self, rep: AnalysisReport, stamp: Time, cfg: NodeConfig) -> None:
        bounds, tensions = PoseErrorBounds(), TensionRanges()
        self._fill(bounds, tensions, rep, stamp, cfg)
        try:
            self.pub_bounds.publish(bounds)
            self.pub_tensions.publish(tensions)
        except Exception as exc:        # noqa: BLE001 - the context went down at shutdown
            if not self._closing:
                raise RuntimeError(f'publishing failed: {exc}') from exc

    def _publish_markers(self, rep: AnalysisReport, stamp: Time, cfg: NodeConfig) -> None:
        robot = cfg.scenario.robot
        lengths = np.array(rep.lengths)
        # the nominal state of the analysis itself (pose and cable forces at B)
        y = np.concatenate([rep.nominal_pose, rep.nominal_fx, rep.nominal_fz])
        arr = MarkerArray()
        for i, pts in enumerate(mf.cable_curves(robot, y, lengths, cfg.marker_points)):
            m = Marker(ns='cables', id=i, type=Marker.LINE_STRIP, action=Marker.ADD)
            m.header.stamp, m.header.frame_id = stamp, cfg.frame_id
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
            m.header.stamp, m.header.frame_id = stamp, cfg.frame_id
            m.pose.position = Point(x=float(centre[0]), y=float(centre[1]), z=float(centre[2]))
            m.pose.orientation.w = 1.0
            m.scale.x, m.scale.y, m.scale.z = (float(max(v, 1e-4)) for v in size)
            certified = bool(rep.certified)
            m.color.r, m.color.g, m.color.b = (0.1, 0.8, 0.2) if certified else (0.9, 0.8, 0.1)
            m.color.a = 0.4
            arr.markers.append(m)
        try:
            self.pub_markers.publish(arr)
        except Exception:               # noqa: BLE001 - shutdown
            if not self._closing:
                raise

    def _publish_diagnostics(self) -> None:
        cfg = self.config()
        st = self.worker.state()
        with self._lock:
            counts = dict(self.counts)
            last_error = self.last_error
            times = dict(self.last_times)
        values = {
            'worker_state': st['state'], 'running_for': f"{st['running_for']:.3f}",
            'queue_depth': st['waiting'], 'queue_policy': st['policy'],
            'samples_received': counts['samples_received'],
            'samples_invalid': counts['samples_invalid'],
            'samples_analysed': counts['samples_analysed'],
            'samples_replaced': st['replaced'],
            'samples_failed': counts['samples_failed'],
            'worker_exceptions': st['failed'],
            'robot_parameters_accepted': counts['robot_parameters_accepted'],
            'robot_parameters_rejected': counts['robot_parameters_rejected'],
            'service_calls': counts['service_calls'], 'service_failed': counts['service_failed'],
            'workspace_goals': counts['workspace_goals'],
            'workspace_rejected': counts['workspace_rejected'],
            'workspace_failed': counts['workspace_failed'],
            'workspace_state': self._workspace_progress or 'idle',
            'last_estimate_time': f"{times['estimate']:.4f}",
            'last_result_time': f"{times['result']:.4f}",
            'last_service_time': f"{times['service']:.4f}",
            'last_workspace_time': f"{times['workspace']:.4f}",
            'last_error': last_error, 'robot': cfg.scenario.robot.name,
            'description_version': cfg.version, 'alpha': f'{cfg.alpha:g}',
            'certify': cfg.certify,
        }
        alive = self.worker.alive()
        status = DiagnosticStatus(name=f'{self.get_name()}: analysis worker',
                                  hardware_id=cfg.scenario.robot.name)
        if not alive:
            status.level, status.message = DiagnosticStatus.ERROR, 'worker thread stopped'
        elif last_error:
            status.level, status.message = DiagnosticStatus.WARN, last_error[:200]
        else:
            status.level, status.message = DiagnosticStatus.OK, st['state']
        status.values = [KeyValue(key=k, value=str(v)) for k, v in values.items()]
        arr = DiagnosticArray(status=[status])
        arr.header.stamp = self.get_clock().now().to_msg()
        self.pub_diag.publish(arr)

    def close(self, timeout: float = 0.1) -> None:
        """Stop both workers: waiting jobs are discarded, a running job gets at most
        ``timeout`` s (in total) to end, its results are not published any more."""
        self._closing = True
        self.worker.request_stop()
        self.service_worker.request_stop()
        deadline = time.monotonic() + timeout
        for w in (self.worker, self.service_worker):
            w.join(deadline - time.monotonic())


def main(args=None, exit_process: bool = True):
    """Create the node and spin until SIGINT / SIGTERM or an external shutdown.

    Returns 0 on a clean shutdown, 1 when the parameters are unusable (the reason is
    logged), 2 when rcl cannot parse the ROS arguments. With ``exit_process`` (the
    executable), a clean shutdown of a running node ends the process with status 0
    right after ROS is shut down and the output flushed (:func:`_exit_now`)."""
    try:
        rclpy.init(args=args)
    except Exception as exc:            # noqa: BLE001 - rcl's argument parser
        print(f'cdpr_accuracy_node: cannot start: invalid ROS arguments: {exc}',
              file=sys.stderr)
        return 2
    node = None
    executor = SingleThreadedExecutor()
    service_executor = SingleThreadedExecutor()
    # the action's execute callback holds one thread; cancel requests need another
    workspace_executor = MultiThreadedExecutor(num_threads=2)
    service_thread = workspace_thread = None
    try:
        try:
            node = CdprAccuracyNode()
        except ConfigError as exc:
            rclpy.logging.get_logger(NODE_NAME).fatal(f'cannot start: {exc}')
            return 1
        executor.add_node(node)
        service_executor.add_node(node.service_node)
        service_thread = threading.Thread(target=_spin, args=(service_executor,),
                                          name='cdpr_accuracy_service_executor', daemon=True)
        service_thread.start()
        workspace_executor.add_node(node.workspace_node)
        workspace_thread = threading.Thread(target=_spin, args=(workspace_executor,),
                                            name='cdpr_accuracy_workspace_executor',
                                            daemon=True)
        workspace_thread.start()
        _spin(executor)
    except (KeyboardInterrupt, ExternalShutdownException):
        pass
    finally:
        if node is not None:
            node.close()
        executor.shutdown(timeout_sec=0.5)
        service_executor.shutdown(timeout_sec=0.5)
        workspace_executor.shutdown(timeout_sec=0.5)
        for thread in (service_thread, workspace_thread):
            if thread is not None:
                thread.join(0.5)
        if node is not None:
            node.workspace_server.destroy()
            node.workspace_node.destroy_node()
            node.service_node.destroy_node()
            node.destroy_node()
        rclpy.try_shutdown()
    if node is not None and exit_process:
        _exit_now(0)
    return 0


def _exit_now(code: int) -> None:
    """End the process at once, skipping the interpreter's teardown.

    Everything the node owns is released by then (workers stopped, executors shut
    down, nodes destroyed, the rcl context and its logging shut down). What is left,
    the teardown of numpy/scipy/codac modules, takes 0.3-0.5 s, and a worker thread
    may still be inside a computation that is abandoned anyway; the node must exit
    within a second of SIGINT/SIGTERM."""
    for stream in (sys.stdout, sys.stderr):
        try:
            stream.flush()
        except Exception:               # noqa: BLE001 - a closed stream
            pass
    os._exit(code)


def _spin(executor) -> None:
    """Spin until shutdown. spin_once with a timeout instead of spin(): a SIGINT/SIGTERM
    whose shutdown lands between the executor's context check and its wait would
    otherwise leave spin() waiting forever (seen with rclpy 7.1.6); polling the context
    every 0.1 s bounds the exit time."""
    try:
        while rclpy.ok():
            executor.spin_once(timeout_sec=0.1)
    except (KeyboardInterrupt, ExternalShutdownException):
        pass
    except Exception:
        # A SIGINT/SIGTERM that shuts the context down while the executor is still
        # setting up its wait set surfaces as an RCLError ("context is not valid"):
        # that is a clean shutdown too. Anything else while ROS is up is a real error.
        if rclpy.ok():
            raise


if __name__ == '__main__':
    raise SystemExit(main())
