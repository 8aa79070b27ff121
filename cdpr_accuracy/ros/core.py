"""The behaviour the node and its managed (lifecycle) variant share (see docs/ros.md).

:class:`AccuracyNodeMixin` is mixed into an rclpy ``Node`` (:mod:`.node`) or
``LifecycleNode`` (:mod:`.lifecycle_node`): :meth:`~AccuracyNodeMixin.declare` declares
the parameters of the table (:mod:`.config`), :meth:`~AccuracyNodeMixin.configure`
validates them and loads the robot description, creates the publishers, workers, the
service and the action (on helper nodes handed to ``helpers``), the diagnostics timer
and the kernel warm-up; :meth:`~AccuracyNodeMixin.activate` subscribes to
``cable_lengths`` and ``robot_parameters`` and :meth:`~AccuracyNodeMixin.deactivate`
unsubscribes; :meth:`~AccuracyNodeMixin.close` stops the workers and
:meth:`~AccuracyNodeMixin.release` destroys what ``configure`` made.
"""

from __future__ import annotations

import math
import threading
import time
from collections.abc import Callable
from dataclasses import replace
from typing import Any

from cdpr_accuracy_msgs.msg import PoseErrorBounds, RobotParameters, TensionRanges
from diagnostic_msgs.msg import DiagnosticArray
from rcl_interfaces.msg import (
    FloatingPointRange,
    IntegerRange,
    ParameterDescriptor,
    SetParametersResult,
)
from rclpy.event_handler import SubscriptionEventCallbacks
from rclpy.exceptions import InvalidParameterTypeException, InvalidParameterValueException
from rclpy.parameter import Parameter
from rclpy.qos import (
    DurabilityPolicy,
    HistoryPolicy,
    QoSProfile,
    ReliabilityPolicy,
    qos_profile_sensor_data,
)
from sensor_msgs.msg import JointState
from visualization_msgs.msg import MarkerArray

from .. import messages as mf
from ..certify.warmup import warm_kernels
from .config import (
    DIAGNOSTICS_PERIOD,
    PARAMETERS,
    ConfigError,
    NodeConfig,
    ParameterSpec,
    build_config,
)
from .diagnostics import diagnostic_statuses
from .faults import from_environment as faults_from_environment
from .health import Health
from .markers import platform_transform_stamped
from .pose_service import PoseService
from .samples import SamplePipeline, stamp_or_now
from .worker import Worker
from .workspace_action import WorkspaceAction

__all__ = ["DESCRIPTION_QOS", "NODE_NAME", "AccuracyNodeMixin", "HelperHook",
           "parameter_descriptor", "samples_qos"]

NODE_NAME = 'cdpr_accuracy'
#: called with ('service' | 'workspace', helper node, True to add / False to remove):
#: the process spins each helper node on an executor of its own
HelperHook = Callable[[str, Any, bool], None]

#: robot_parameters is latched, like /robot_description: a description published
#: before the node starts reaches it (publishers must be reliable, transient local);
#: a burst of up to 10 is taken in order
DESCRIPTION_QOS = QoSProfile(history=HistoryPolicy.KEEP_LAST, depth=10,
                             reliability=ReliabilityPolicy.RELIABLE,
                             durability=DurabilityPolicy.TRANSIENT_LOCAL)


def samples_qos(depth: int) -> QoSProfile:
    """The ``cable_lengths`` subscription: sensor-data QoS (best effort, volatile), which
    matches reliable and best-effort publishers alike, with ``depth`` samples of history.
    """
    return QoSProfile(history=HistoryPolicy.KEEP_LAST, depth=depth,
                      reliability=qos_profile_sensor_data.reliability,
                      durability=qos_profile_sensor_data.durability)


def parameter_descriptor(spec: ParameterSpec) -> ParameterDescriptor:
    """The descriptor of a parameter of the table: its description and range."""
    desc = ParameterDescriptor(description=spec.description)
    if spec.range is not None:
        lo, hi = spec.range
        if spec.type is float:
            desc.floating_point_range = [FloatingPointRange(from_value=float(lo),
                                                            to_value=float(hi))]
        else:
            desc.integer_range = [IntegerRange(from_value=int(lo), to_value=int(hi))]
    return desc



class AccuracyNodeMixin:
    """The node's state and callbacks, on top of an rclpy node (``self``).

    The configuration is shared with the service and the action under ``lock``;
    ``health`` (thread-safe) holds the counters and outcomes of every concern;
    :meth:`close` sets ``closing``.
    """

    # provided by rclpy's Node / LifecycleNode
    get_logger: Any
    get_clock: Any
    get_parameter: Any
    declare_parameter: Any
    create_publisher: Any
    create_subscription: Any
    create_timer: Any
    destroy_timer: Any
    destroy_subscription: Any
    destroy_publisher: Any
    add_on_set_parameters_callback: Any
    remove_on_set_parameters_callback: Any

    def declare(self) -> None:
        """Declare every parameter of the table (ConfigError for a bad override) and set
        the state that exists in every lifecycle state (lock, flags).
        """
        for spec in PARAMETERS.values():
            try:
                self.declare_parameter(spec.name, spec.default, parameter_descriptor(spec))
            except (InvalidParameterValueException, InvalidParameterTypeException) as exc:
                raise ConfigError(f'parameter {spec.name}: {exc}') from None
        self.lock = threading.Lock()
        self.closing = False
        self._input_subscriptions: list[Any] = []
        self._helpers_hook: HelperHook | None = None
        self.configured = False
        self._tf_said = False                 # the missing tf2_msgs is logged once

    def output_publisher(self, msg_type: Any, topic: str, depth: int) -> Any:
        """A publisher of the results (lifecycle publishers in the managed node)."""
        return self.create_publisher(msg_type, topic, depth)

    def configure(self, helpers: HelperHook | None) -> None:
        """Validate the parameters, load the description and create everything but the
        subscriptions. Raises ConfigError (nothing is kept then).
        """
        try:
            # test-only (cdpr_accuracy.ros.faults): read once, inert when unset
            faults = faults_from_environment()
        except ValueError as exc:
            raise ConfigError(str(exc)) from None
        values = {name: self.get_parameter(name).value for name in PARAMETERS}
        config = build_config(values)                # ConfigError: nothing created yet
        self.faults = faults
        self._config, self._values = config, values
        self.health = Health()
        self.closing = False
        self._helpers_hook = helpers
        self.worker = Worker(values['queue_policy'], values['queue_size'],
                             name='cdpr_accuracy_samples')
        self.pub_bounds = self.output_publisher(PoseErrorBounds, '~/pose_error_bounds', 10)
        self.pub_tensions = self.output_publisher(TensionRanges, '~/tension_ranges', 10)
        self.pub_markers = self.output_publisher(MarkerArray, '~/markers', 10)
        self.pub_diag = self.create_publisher(DiagnosticArray, '/diagnostics', 10)
        self.pub_tf, self._tf_type = self._tf_publisher()
        self.samples = SamplePipeline(self)
        self.pose_service = PoseService(self)
        self.workspace_action = WorkspaceAction(self)
        if helpers is not None:
            helpers('service', self.pose_service.node, True)
            helpers('workspace', self.workspace_action.node, True)
        self._diag_timer = self.create_timer(values[DIAGNOSTICS_PERIOD],
                                             self._publish_diagnostics)
        self.add_on_set_parameters_callback(self._on_set_parameters)
        self.kernels = {'state': 'warming', 'time': math.nan}
        self._warmup = threading.Thread(target=self._warm_kernels, name='cdpr_accuracy_warmup',
                                        daemon=True)
        self._warmup.start()
        self.configured = True
        if self.faults.active:
            self.get_logger().warning(f'TEST-ONLY fault injection active: {self.faults.spec}')

    def activate(self) -> None:
        """Subscribe to cable_lengths and robot_parameters."""
        values = self._values
        self._input_subscriptions = [
            self.create_subscription(JointState, 'cable_lengths',
                                     self.samples.on_cable_lengths,
                                     samples_qos(values['input_queue_depth'])),
            self.create_subscription(
                RobotParameters, 'robot_parameters', self._on_robot_parameters,
                DESCRIPTION_QOS, event_callbacks=SubscriptionEventCallbacks(
                    incompatible_qos=self._on_incompatible_description)),
        ]

    def deactivate(self) -> None:
        """Unsubscribe (samples already queued are still analysed and published)."""
        for sub in self._input_subscriptions:
            self.destroy_subscription(sub)
        self._input_subscriptions = []

    def started_text(self) -> str:
        """The log line of a node that runs."""
        cfg = self._config
        return (f"started (scenario_file: '{cfg.scenario_file}', robot "
                f"'{cfg.scenario.robot.name}', {cfg.scenario.robot.n_cables} cables, alpha "
                f"{cfg.alpha:g}, certify {cfg.certify})")

    # -- configuration -----------------------------------------------------------------
    def config(self) -> NodeConfig:
        """The current configuration snapshot."""
        with self.lock:
            return self._config

    def _on_set_parameters(self, params: list[Parameter]) -> SetParametersResult:
        for p in params:
            if p.name == 'input_queue_depth' and p.value != self._values['input_queue_depth']:
                return SetParametersResult(
                    successful=False, reason='input_queue_depth is read at start only')
        with self.lock:
            values = dict(self._values)
            values.update({p.name: p.value for p in params if p.name in PARAMETERS})
            try:
                new = build_config(values, self._config)
                self.worker.configure(values['queue_policy'], values['queue_size'])
            except Exception as exc:    # noqa: BLE001 - ConfigError, or a file the checks missed
                text = str(exc) if isinstance(exc, (ConfigError, ValueError)) else \
                    f'{type(exc).__name__}: {exc}'
                self.get_logger().warning(f'parameter change rejected: {text}')
                return SetParametersResult(successful=False, reason=text)
            self._config, self._values = new, values
        if any(p.name == DIAGNOSTICS_PERIOD for p in params):
            self._diag_timer.cancel()
            self.destroy_timer(self._diag_timer)
            self._diag_timer = self.create_timer(values[DIAGNOSTICS_PERIOD],
                                                 self._publish_diagnostics)
        self.get_logger().info('parameters changed: ' + ', '.join(
            f'{p.name}={p.value!r}' for p in params) + f' (description version {new.version})')
        return SetParametersResult(successful=True)

    def _on_robot_parameters(self, msg: RobotParameters) -> None:
        """A new robot description (validated against the current scenario) or a
        FAILED result naming why it is rejected.
        """
        stamp = stamp_or_now(msg.header.stamp, self.get_clock())
        seq = self.health.received('description')
        with self.lock:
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
                                       else old.alpha, description_source='robot_parameters')
                version = self._config.version
        if err:
            text = f'robot_parameters rejected, the previous description stays: {err}'
            self.get_logger().warning(text)
            self.health.failed('description', seq, text, 'robot_parameters_rejected')
            rep = mf.failed_report(old.scenario.robot, text, old.alpha)
            self.samples.publish(rep, stamp, old)
            return
        self.health.succeeded('description', seq, 'robot_parameters_accepted')
        self.get_logger().info(f"robot description replaced by robot_parameters "
                               f"('{scenario.robot.name}', {scenario.robot.n_cables} cables, "
                               f'version {version})')

    def _on_incompatible_description(self, info: Any) -> None:
        """A robot_parameters publisher whose QoS cannot reach the subscription."""
        text = (f'robot_parameters: {info.total_count_change} publisher(s) with incompatible '
                f'QoS ({info.last_policy_kind.name}) cannot reach the node: publish it '
                f'reliable and transient local (latched), like /robot_description')
        self.get_logger().warning(text)
        self.health.failed('description', self.health.received('description'), text)

    def _tf_publisher(self) -> tuple[Any, Any]:
        """The /tf publisher of the nominal platform frame, or (None, None) without
        tf2_msgs (the pip wheels of ROS lack it; said once in the log).
        """
        try:
            from tf2_msgs.msg import TFMessage
        except ImportError:
            if not self._tf_said:
                self._tf_said = True
                self.get_logger().info('tf2_msgs is not installed: the platform frame is '
                                       'not broadcast on /tf (markers and results are '
                                       'unaffected)')
            return None, None
        return self.create_publisher(TFMessage, '/tf', 100), TFMessage

    def publish_platform_frame(self, rep: Any, stamp: Any, cfg: NodeConfig) -> None:
        """Broadcast ``cfg.platform_frame_id`` at the nominal pose of ``rep`` in
        ``cfg.frame_id`` (nothing without tf2_msgs).
        """
        if self.pub_tf is None:
            return
        tf = platform_transform_stamped(cfg.scenario.robot, rep.nominal_pose, stamp,
                                        cfg.frame_id, cfg.platform_frame_id)
        self.pub_tf.publish(self._tf_type(transforms=[tf]))

    def _warm_kernels(self) -> None:
        """Load (or, on the first run after an install, compile) the compiled kernels;
        samples arriving meanwhile wait for them (docs/ros.md, "Threading model").
        """
        t0 = time.perf_counter()
        try:
            warm_kernels()
            state = 'ready'
        except Exception as exc:        # noqa: BLE001 - reported, the node goes on
            state = f'failed: {type(exc).__name__}: {exc}'
        elapsed = time.perf_counter() - t0
        with self.lock:
            self.kernels = {'state': state, 'time': elapsed}
        if state == 'ready':
            self.get_logger().info(f'ready: compiled kernels loaded in {elapsed:.2f} s')
        else:
            self.get_logger().error(f'compiled kernels: {state}')

    # -- diagnostics and shutdown -------------------------------------------------------
    def _publish_diagnostics(self) -> None:
        cfg = self.config()
        with self.lock:
            kernels = dict(self.kernels)
            workspace_state = self.workspace_action.progress
        statuses = diagnostic_statuses(self.get_name(), self.health, self.worker.alive(),
                                       self.worker.state(), workspace_state, cfg, kernels)
        arr = DiagnosticArray(status=statuses)
        arr.header.stamp = self.get_clock().now().to_msg()
        self.pub_diag.publish(arr)

    def close(self, timeout: float = 0.1) -> None:
        """Stop both workers: waiting jobs are discarded, a running job gets at most
        ``timeout`` s (in total) to end, its results are not published any more.
        """
        self.closing = True
        if not self.configured:
            return
        workers = (self.worker, self.pose_service.worker)
        for w in workers:
            w.request_stop()
        deadline = time.monotonic() + timeout
        for w in workers:
            w.join(deadline - time.monotonic())

    def release(self) -> None:
        """Destroy what :meth:`configure` made (after :meth:`close`): the helper nodes
        (taken off their executors first), timers, publishers and the parameter
        callback.
        """
        if not self.configured:
            return
        self.deactivate()
        hook = self._helpers_hook
        if hook is not None:
            hook('service', self.pose_service.node, False)
            hook('workspace', self.workspace_action.node, False)
        self.workspace_action.destroy()
        self.pose_service.node.destroy_node()
        self._diag_timer.cancel()
        self.destroy_timer(self._diag_timer)
        self.remove_on_set_parameters_callback(self._on_set_parameters)
        for pub in (self.pub_bounds, self.pub_tensions, self.pub_markers, self.pub_diag,
                    self.pub_tf):
            if pub is not None:
                self.destroy_publisher(pub)
        self.configured = False

