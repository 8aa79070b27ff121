"""The ``cdpr_accuracy`` node (executable ``cdpr_accuracy_node``): a thin ROS adapter.

Inputs: ``cable_lengths`` (JointState) and ``robot_parameters``; outputs:
``~/pose_error_bounds``, ``~/tension_ranges``, ``~/markers`` (:mod:`.markers`) and
``/diagnostics`` (:mod:`.diagnostics`, one status per concern, from :mod:`.health`),
and the nominal platform frame on ``/tf`` where tf2_msgs is installed; the
``~/analyze_pose`` service
(:mod:`.pose_service`) and the ``~/analyze_workspace`` action (:mod:`.workspace_action`)
live on helper nodes with executors of their own. A sample becomes a job of the sample
worker thread (:mod:`.samples`, :mod:`.worker`) with one immutable
:class:`~.config.NodeConfig` snapshot. This module wires them and runs the process
(:func:`main`). Parameters (:mod:`.config`), threading model and QoS: docs/ros.md.
"""

from __future__ import annotations

import math
import os
import sys
import threading
import time
from dataclasses import replace
from typing import Any

import rclpy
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
from rclpy.executors import (
    Executor,
    ExternalShutdownException,
    MultiThreadedExecutor,
    SingleThreadedExecutor,
)
from rclpy.node import Node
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
from .pose_service import PoseService
from .samples import SamplePipeline, stamp_or_now
from .worker import Worker
from .workspace_action import WorkspaceAction

NODE_NAME = 'cdpr_accuracy'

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


class CdprAccuracyNode(Node):
    """Analyses cable-length samples and publishes guaranteed pose error bounds.

    The configuration is shared with the service and the action under ``lock``;
    ``health`` (thread-safe) holds the counters and outcomes of every concern;
    :meth:`close` sets ``closing``.
    """

    def __init__(self, **kwargs: Any) -> None:
        super().__init__(NODE_NAME, **kwargs)
        for spec in PARAMETERS.values():
            try:
                self.declare_parameter(spec.name, spec.default, parameter_descriptor(spec))
            except (InvalidParameterValueException, InvalidParameterTypeException) as exc:
                raise ConfigError(f'parameter {spec.name}: {exc}') from None
        self.lock = threading.Lock()
        try:
            # test-only (cdpr_accuracy.ros.faults): read once, inert when unset
            self.faults = faults_from_environment()
        except ValueError as exc:
            raise ConfigError(str(exc)) from None
        values = {name: self.get_parameter(name).value for name in PARAMETERS}
        self._config = build_config(values)          # ConfigError: caller exits
        self._values = values
        self.health = Health()
        self.closing = False
        self.worker = Worker(values['queue_policy'], values['queue_size'],
                             name='cdpr_accuracy_samples')
        self.pub_bounds = self.create_publisher(PoseErrorBounds, '~/pose_error_bounds', 10)
        self.pub_tensions = self.create_publisher(TensionRanges, '~/tension_ranges', 10)
        self.pub_markers = self.create_publisher(MarkerArray, '~/markers', 10)
        self.pub_diag = self.create_publisher(DiagnosticArray, '/diagnostics', 10)
        self.samples = SamplePipeline(self)
        self.create_subscription(JointState, 'cable_lengths', self.samples.on_cable_lengths,
                                 samples_qos(values['input_queue_depth']))
        self.create_subscription(
            RobotParameters, 'robot_parameters', self._on_robot_parameters, DESCRIPTION_QOS,
            event_callbacks=SubscriptionEventCallbacks(
                incompatible_qos=self._on_incompatible_description))
        self.pub_tf, self._tf_type = self._tf_publisher()
        self.pose_service = PoseService(self)
        self.workspace_action = WorkspaceAction(self)
        self._diag_timer = self.create_timer(values[DIAGNOSTICS_PERIOD],
                                             self._publish_diagnostics)
        self.add_on_set_parameters_callback(self._on_set_parameters)
        self.kernels = {'state': 'warming', 'time': math.nan}
        self._warmup = threading.Thread(target=self._warm_kernels, name='cdpr_accuracy_warmup',
                                        daemon=True)
        self._warmup.start()
        cfg = self._config
        if self.faults.active:
            self.get_logger().warning(f'TEST-ONLY fault injection active: {self.faults.spec}')
        self.get_logger().info(
            f"started (scenario_file: '{cfg.scenario_file}', robot '{cfg.scenario.robot.name}', "
            f"{cfg.scenario.robot.n_cables} cables, alpha {cfg.alpha:g}, certify {cfg.certify})")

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
            self.get_logger().info('tf2_msgs is not installed: the platform frame is not '
                                   'broadcast on /tf (markers and results are unaffected)')
            return None, None
        return self.create_publisher(TFMessage, '/tf', 100), TFMessage

    def publish_platform_frame(self, rep: Any, stamp: Any, cfg: NodeConfig) -> None:
        """Broadcast ``cfg.platform_frame_id`` at the nominal pose of ``rep`` in
        ``cfg.frame_id`` (nothing without tf2_msgs).
        """
        if self.pub_tf is None:
            return
        from geometry_msgs.msg import TransformStamped

        t, q = mf.platform_transform(cfg.scenario.robot, rep.nominal_pose)
        tf = TransformStamped()
        tf.header.stamp, tf.header.frame_id = stamp, cfg.frame_id
        tf.child_frame_id = cfg.platform_frame_id
        tf.transform.translation.x, tf.transform.translation.y, tf.transform.translation.z = (
            float(v) for v in t)
        r = tf.transform.rotation
        r.x, r.y, r.z, r.w = (float(v) for v in q)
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
        workers = (self.worker, self.pose_service.worker)
        for w in workers:
            w.request_stop()
        deadline = time.monotonic() + timeout
        for w in workers:
            w.join(deadline - time.monotonic())


def main(args: list[str] | None = None, exit_process: bool = True) -> int:
    """Create the node and spin until SIGINT / SIGTERM or an external shutdown.

    Returns 0 on a clean shutdown, 1 when the parameters are unusable (the reason is
    logged), 2 when rcl cannot parse the ROS arguments. With ``exit_process`` (the
    executable), a clean shutdown of a running node ends the process with status 0
    right after ROS is shut down and the output flushed (:func:`_exit_now`).
    """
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
    threads = []
    try:
        try:
            node = CdprAccuracyNode()
        except ConfigError as exc:
            rclpy.logging.get_logger(NODE_NAME).fatal(f'cannot start: {exc}')
            return 1
        executor.add_node(node)
        for ex, helper, name in (
                (service_executor, node.pose_service.node, 'cdpr_accuracy_service_executor'),
                (workspace_executor, node.workspace_action.node,
                 'cdpr_accuracy_workspace_executor')):
            ex.add_node(helper)
            threads.append(threading.Thread(target=_spin, args=(ex,), name=name, daemon=True))
            threads[-1].start()
        _spin(executor)
    except (KeyboardInterrupt, ExternalShutdownException):
        pass
    finally:
        if node is not None:
            node.close()
        for ex in (executor, service_executor, workspace_executor):
            ex.shutdown(timeout_sec=0.5)
        for thread in threads:
            thread.join(0.5)
        if node is not None:
            node.workspace_action.destroy()
            node.pose_service.node.destroy_node()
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
    within a second of SIGINT/SIGTERM.
    """
    for stream in (sys.stdout, sys.stderr):
        try:
            stream.flush()
        except Exception:               # noqa: BLE001 - a closed stream
            pass
    os._exit(code)


def _spin(executor: Executor) -> None:
    """Spin until shutdown. spin_once with a timeout instead of spin(): a SIGINT/SIGTERM
    whose shutdown lands between the executor's context check and its wait would
    otherwise leave spin() waiting forever (seen with rclpy 7.1.6); polling the context
    every 0.1 s bounds the exit time.
    """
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
