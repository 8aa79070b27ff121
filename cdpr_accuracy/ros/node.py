"""The ``cdpr_accuracy`` node (executable ``cdpr_accuracy_node``): a thin ROS adapter.

Inputs: ``cable_lengths`` (JointState) and ``robot_parameters``; outputs:
``~/pose_error_bounds``, ``~/tension_ranges``, ``~/markers`` (:mod:`.markers`),
``/diagnostics`` (:mod:`.diagnostics`, one status per concern, from :mod:`.health`)
and the nominal platform frame on ``/tf`` where tf2_msgs is installed; the
``~/analyze_pose`` service (:mod:`.pose_service`) and the ``~/analyze_workspace``
action (:mod:`.workspace_action`) live on helper nodes with executors of their own.
A sample becomes a job of the sample worker thread (:mod:`.samples`, :mod:`.worker`)
with one immutable :class:`~.config.NodeConfig` snapshot. The behaviour is
:class:`~.core.AccuracyNodeMixin`; this module makes the plain node of it and runs the
process (:func:`main`, :func:`run`; the managed variant: :mod:`.lifecycle_node`).
Parameters (:mod:`.config`), threading model and QoS: docs/ros.md.
"""

from __future__ import annotations

import os
import sys
import threading
from collections.abc import Callable
from typing import Any

import rclpy
from rclpy.executors import (
    Executor,
    ExternalShutdownException,
    MultiThreadedExecutor,
    SingleThreadedExecutor,
)
from rclpy.node import Node

from .config import ConfigError
from .core import NODE_NAME, AccuracyNodeMixin, HelperHook, parameter_descriptor

__all__ = ["NODE_NAME", "CdprAccuracyNode", "main", "parameter_descriptor", "run"]


class CdprAccuracyNode(AccuracyNodeMixin, Node):
    """Analyses cable-length samples and publishes guaranteed pose error bounds:
    configured and active from the start (ConfigError when the parameters are unusable).
    ``helpers`` receives the helper nodes of the service and the action.
    """

    def __init__(self, helpers: HelperHook | None = None, **kwargs: Any) -> None:
        Node.__init__(self, NODE_NAME, **kwargs)
        self.declare()
        self.configure(helpers)
        self.activate()
        self.get_logger().info(self.started_text())


def main(args: list[str] | None = None, exit_process: bool = True) -> int:
    """Create the node and spin until SIGINT / SIGTERM or an external shutdown.

    Returns 0 on a clean shutdown, 1 when the parameters are unusable (the reason is
    logged), 2 when rcl cannot parse the ROS arguments. With ``exit_process`` (the
    executable), a clean shutdown of a running node ends the process with status 0
    right after ROS is shut down and the output flushed (:func:`_exit_now`).
    """
    return run(CdprAccuracyNode, 'cdpr_accuracy_node', args, exit_process)


def run(make_node: Callable[[HelperHook], Any], executable: str,
        args: list[str] | None = None, exit_process: bool = True) -> int:
    """The process around a node made by ``make_node(helpers)``: the executors (the
    node's, and one per helper node, each spun in a thread of its own), the spin until
    shutdown, and the teardown. Statuses as :func:`main`.
    """
    try:
        rclpy.init(args=args)
    except Exception as exc:            # noqa: BLE001 - rcl's argument parser
        print(f'{executable}: cannot start: invalid ROS arguments: {exc}', file=sys.stderr)
        return 2
    node = None
    executor = SingleThreadedExecutor()
    helper_executors: dict[str, Executor] = {
        'service': SingleThreadedExecutor(),
        # the action's execute callback holds one thread; cancel requests need another
        'workspace': MultiThreadedExecutor(num_threads=2),
    }

    running = [True]                    # the executors, until the teardown

    def helpers(kind: str, helper: Any, add: bool) -> None:
        if add:
            helper_executors[kind].add_node(helper)
        elif running[0]:
            helper_executors[kind].remove_node(helper)

    threads = [threading.Thread(target=_spin, args=(ex,), daemon=True,
                                name=f'cdpr_accuracy_{kind}_executor')
               for kind, ex in helper_executors.items()]
    try:
        for thread in threads:
            thread.start()
        try:
            node = make_node(helpers)
        except ConfigError as exc:
            rclpy.logging.get_logger(NODE_NAME).fatal(f'cannot start: {exc}')
            return 1
        executor.add_node(node)
        _spin(executor)
    except (KeyboardInterrupt, ExternalShutdownException):
        pass
    finally:
        if node is not None:
            node.close()
        running[0] = False
        for ex in (executor, *helper_executors.values()):
            ex.shutdown(timeout_sec=0.5)
        for thread in threads:
            thread.join(0.5)
        if node is not None:
            node.release()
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
