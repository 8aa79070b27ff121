"""The ~/analyze_pose service of the node, on its helper node (see docs/ros.md).

Request: cable lengths (with names) or a target pose, optional uncertainty override,
alpha and certify choice (``cdpr_accuracy_msgs/srv/AnalyzePose``); response: the bounds
and tension ranges of one analysis with the node's configuration snapshot. The
computation runs on the service's own worker thread; the callback (on the helper node's
executor thread) waits for it, so the node's own executor keeps serving samples.
"""

from __future__ import annotations

import threading
import time
from typing import TYPE_CHECKING, Any

import rclpy
from builtin_interfaces.msg import Time
from cdpr_accuracy_msgs.srv import AnalyzePose

from .. import messages as mf
from .config import NodeConfig
from .helper_nodes import helper_node
from .samples import analyse, fill
from .worker import Job, Worker

if TYPE_CHECKING:
    from .node import CdprAccuracyNode

__all__ = ["PoseService"]


class PoseService:
    """The service on a hidden helper node (spun by its own executor), named
    ``~/analyze_pose`` of ``host``; counts, errors and logs go to ``host``.
    """

    def __init__(self, host: CdprAccuracyNode) -> None:
        self._host = host
        #: runs the requests' analyses, one at a time
        self.worker = Worker('fifo', 16, name='cdpr_accuracy_service')
        self.node = helper_node(host, 'service')
        self.node.create_service(AnalyzePose, host.resolve_service_name('~/analyze_pose'),
                                 self._on_request)

    def _on_request(self, request: AnalyzePose.Request,
                    response: AnalyzePose.Response) -> AnalyzePose.Response:
        host = self._host
        cfg = host.config()
        stamp = host.get_clock().now().to_msg()
        seq = host.health.received('service', 'service_calls')
        number = host.health.counts()['service_calls']
        try:
            kwargs = request_inputs(request, cfg)
        except mf.InputError as exc:
            return self._failed(response, cfg, stamp, seq, str(exc))
        except Exception as exc:        # noqa: BLE001 - a request the checks missed
            return self._failed(response, cfg, stamp, seq,
                                f'bad request: {type(exc).__name__}: {exc}')
        done = threading.Event()
        box: dict = {}

        def run():
            # the outcome is stored before `done` is set: the waiting callback must
            # never see `done` without a report or an error
            try:
                host.faults.service_call(number)
                box['report'] = analyse(cfg, **kwargs)
            except Exception as exc:    # noqa: BLE001 - reported in the response
                box['error'] = f'internal error: {type(exc).__name__}: {exc}'
            finally:
                done.set()

        t0 = time.perf_counter()
        self.worker.submit(Job(run, None, 'analyze_pose'))
        # wait in short slices so that a shutdown is not held up by a computation
        while not done.wait(0.1):
            if host.closing or not rclpy.ok(context=host.context):
                return self._failed(response, cfg, stamp, seq, 'node shutting down')
        if 'error' in box:
            return self._failed(response, cfg, stamp, seq, box['error'])
        rep = box['report']
        times = {'service': time.perf_counter() - t0}
        if rep.success:
            host.health.succeeded('service', seq, times=times)
        else:
            host.health.failed('service', seq, f'analyze_pose: {rep.message}',
                               'service_failed', times)
        fill(response.bounds, response.tensions, rep, stamp, cfg.frame_id)
        response.success = bool(rep.success)
        response.message = rep.message
        return response

    def _failed(self, response: AnalyzePose.Response, cfg: NodeConfig, stamp: Time,
                seq: int, text: str) -> AnalyzePose.Response:
        host = self._host
        host.get_logger().warning(f'analyze_pose: {text}')
        host.health.failed('service', seq, f'analyze_pose: {text}', 'service_failed')
        fill(response.bounds, response.tensions,
             mf.failed_report(cfg.scenario.robot, text, cfg.alpha), stamp, cfg.frame_id)
        response.success = False
        response.message = text
        return response


def request_inputs(request: AnalyzePose.Request, cfg: NodeConfig) -> dict[str, Any]:
    """Analysis arguments of an AnalyzePose request; raises InputError."""
    robot = cfg.scenario.robot
    kwargs: dict = {}
    if request.override_uncertainty:
        kwargs['robot'], kwargs['uncertainty'] = mf.uncertainty_override(
            robot, request.young_modulus_lower, request.young_modulus_upper,
            request.length_tolerances, load=request)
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
