"""The node's /diagnostics: one DiagnosticStatus per concern (see docs/ros.md).

Input: the :class:`~.health.Health` of the node, the sample worker's
:meth:`~cdpr_accuracy.ros.worker.Worker.state`, the workspace progress, the kernels'
warm-up state and the configuration; output: four ``diagnostic_msgs/DiagnosticStatus``
named ``<node>: samples``, ``<node>: service``, ``<node>: workspace action`` and
``<node>: robot description`` (diagnostic_updater's ``node_name: task`` convention;
hardware_id the robot). Each has its own level: ERROR when the sample worker thread
stopped, WARN while the concern's latest input was rejected or failed (back to OK after
a good one), else OK. Every key is distinct across the four statuses.
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from typing import Any

from diagnostic_msgs.msg import DiagnosticStatus, KeyValue

from .config import NodeConfig
from .health import ConcernState, Health

__all__ = ["TASKS", "diagnostic_statuses", "status_values"]

#: the task name of each concern's status
TASKS = {'samples': 'samples', 'service': 'service', 'workspace': 'workspace action',
         'description': 'robot description'}


def _t(value: float) -> str:
    return f'{value:.4f}'


def _counts(state: ConcernState) -> dict[str, str]:
    return {k: str(v) for k, v in state.counts.items()}


def _level(state: ConcernState, ok_message: str) -> tuple[int, str]:
    """WARN with the error while the concern's latest input failed, else OK."""
    if state.error:
        return DiagnosticStatus.WARN, state.error[:200]
    return DiagnosticStatus.OK, ok_message


def status_values(health: Health, worker_alive: bool, worker_state: Mapping[str, Any],
                  workspace_state: str, cfg: NodeConfig, kernels: Mapping[str, Any] | None = None
                  ) -> dict[str, tuple[int, str, dict[str, str]]]:
    """Per concern: (level, message, key-values) in their published order. ``kernels``:
    ``{'state': 'warming' | 'ready' | 'failed: ...', 'time': s}`` of the compiled
    kernels' warm-up (None: not reported yet, shown as ``warming``).
    """
    OK, WARN, ERROR = DiagnosticStatus.OK, DiagnosticStatus.WARN, DiagnosticStatus.ERROR
    kernels = kernels or {'state': 'warming', 'time': math.nan}
    window = f'{health.window:g}'
    out: dict[str, tuple[int, str, dict[str, str]]] = {}
    s = health.state('samples')
    st = worker_state
    values = {
        'kernels': str(kernels['state']), 'kernels_warmup_time': f"{kernels['time']:.3f}",
        'worker_state': str(st['state']), 'running_for': f"{st['running_for']:.3f}",
        'queue_depth': str(st['waiting']), 'queue_policy': str(st['policy']),
        **_counts(s),
        'samples_replaced': str(st['replaced']), 'worker_exceptions': str(st['failed']),
        'input_rate': f'{s.input_rate:.3f}', 'recent_window': window,
        'samples_rejected_recent': str(s.recent_failures),
        'last_estimate_time': _t(s.times['estimate']),
        'last_result_time': _t(s.times['result']),
        'last_sample_error': s.error, 'alpha': f'{cfg.alpha:g}', 'certify': str(cfg.certify),
    }
    if not worker_alive:
        level, message = ERROR, 'worker thread stopped'
    elif s.error:
        level, message = WARN, s.error[:200]
    elif kernels['state'] == 'warming':
        level, message = OK, 'warming kernels'
    elif kernels['state'] != 'ready':
        level, message = WARN, str(kernels['state'])[:200]
    else:
        level, message = OK, str(st['state'])
    out['samples'] = (level, message, values)

    s = health.state('service')
    values = {**_counts(s), 'service_rate': f'{s.input_rate:.3f}',
              'service_failed_recent': str(s.recent_failures),
              'last_service_time': _t(s.times['service']), 'last_service_error': s.error}
    out['service'] = (*_level(s, 'ready'), values)

    s = health.state('workspace')
    values = {**_counts(s), 'workspace_state': workspace_state or 'idle',
              'workspace_failed_recent': str(s.recent_failures),
              'last_workspace_time': _t(s.times['workspace']),
              'last_workspace_error': s.error}
    out['workspace'] = (*_level(s, workspace_state or 'idle'), values)

    s = health.state('description')
    values = {'robot': cfg.scenario.robot.name, 'description_version': str(cfg.version),
              'description_source': cfg.description_source or cfg.scenario_file,
              **_counts(s), 'robot_parameters_rejected_recent': str(s.recent_failures),
              'last_description_error': s.error}
    text = (f"'{cfg.scenario.robot.name}', {cfg.scenario.robot.n_cables} cables, "
            f'version {cfg.version}')
    out['description'] = (*_level(s, text), values)
    return out


def diagnostic_statuses(node_name: str, health: Health, worker_alive: bool,
                        worker_state: Mapping[str, Any], workspace_state: str, cfg: NodeConfig,
                        kernels: Mapping[str, Any] | None = None) -> list[DiagnosticStatus]:
    """The four statuses ``'<node_name>: <task>'`` (:data:`TASKS`) of the robot."""
    out = []
    for concern, (level, message, values) in status_values(
            health, worker_alive, worker_state, workspace_state, cfg, kernels).items():
        status = DiagnosticStatus(name=f'{node_name}: {TASKS[concern]}', level=level,
                                  message=message, hardware_id=cfg.scenario.robot.name)
        status.values = [KeyValue(key=k, value=v) for k, v in values.items()]
        out.append(status)
    return out
