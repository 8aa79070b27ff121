"""The node's /diagnostics status: one DiagnosticStatus from the counters of the node and
its sample worker (see docs/ros.md for the keys).

Input: the worker's :meth:`~cdpr_accuracy.ros.worker.Worker.state`, the node's counters,
last error and compute times, the configuration; output: a
``diagnostic_msgs/DiagnosticStatus`` (level ERROR when the worker thread stopped, WARN
while an error is remembered, else OK).
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from typing import Any

from diagnostic_msgs.msg import DiagnosticStatus, KeyValue

from .config import NodeConfig

__all__ = ["COUNTERS", "TIMES", "diagnostic_status", "diagnostic_values"]

#: the node's event counters (all reported)
COUNTERS = ('samples_received', 'samples_invalid', 'samples_analysed', 'samples_failed',
            'robot_parameters_accepted', 'robot_parameters_rejected', 'service_calls',
            'service_failed', 'workspace_goals', 'workspace_rejected', 'workspace_failed')
#: the compute times (s) the node remembers, reported as last_<key>_time
TIMES = ('estimate', 'result', 'service', 'workspace')


def diagnostic_values(worker_state: Mapping[str, Any], counts: Mapping[str, int],
                      times: Mapping[str, float], last_error: str, workspace_state: str,
                      cfg: NodeConfig, kernels: Mapping[str, Any] | None = None
                      ) -> dict[str, Any]:
    """The key-values of the status, in their published order (values not yet strings).
    ``kernels``: ``{'state': 'warming' | 'ready' | 'failed: ...', 'time': s}`` of the
    compiled kernels' warm-up (None: not reported yet, shown as ``warming``).
    """
    st = worker_state
    kernels = kernels or {'state': 'warming', 'time': math.nan}
    return {
        'kernels': kernels['state'], 'kernels_warmup_time': f"{kernels['time']:.3f}",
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
        'workspace_state': workspace_state or 'idle',
        'last_estimate_time': f"{times['estimate']:.4f}",
        'last_result_time': f"{times['result']:.4f}",
        'last_service_time': f"{times['service']:.4f}",
        'last_workspace_time': f"{times['workspace']:.4f}",
        'last_error': last_error, 'robot': cfg.scenario.robot.name,
        'description_version': cfg.version, 'alpha': f'{cfg.alpha:g}',
        'certify': cfg.certify,
    }


def diagnostic_status(node_name: str, worker_alive: bool, worker_state: Mapping[str, Any],
                      counts: Mapping[str, int], times: Mapping[str, float], last_error: str,
                      workspace_state: str, cfg: NodeConfig,
                      kernels: Mapping[str, Any] | None = None) -> DiagnosticStatus:
    """The status ``'<node_name>: analysis worker'`` of the robot (hardware_id); the
    message is ``warming kernels`` until the compiled kernels are loaded.
    """
    values = diagnostic_values(worker_state, counts, times, last_error, workspace_state, cfg,
                               kernels)
    status = DiagnosticStatus(name=f'{node_name}: analysis worker',
                              hardware_id=cfg.scenario.robot.name)
    if not worker_alive:
        status.level, status.message = DiagnosticStatus.ERROR, 'worker thread stopped'
    elif last_error:
        status.level, status.message = DiagnosticStatus.WARN, last_error[:200]
    elif values['kernels'] == 'warming':
        status.level, status.message = DiagnosticStatus.OK, 'warming kernels'
    elif values['kernels'] != 'ready':
        status.level, status.message = DiagnosticStatus.WARN, str(values['kernels'])[:200]
    else:
        status.level, status.message = DiagnosticStatus.OK, worker_state['state']
    status.values = [KeyValue(key=k, value=str(v)) for k, v in values.items()]
    return status
