"""The ~/analyze_workspace action of the node, on its helper node (see docs/ros.md).

Goal: a grid of nominal poses (``cdpr_accuracy_msgs/action/AnalyzeWorkspace``); each
cell is analysed by :func:`cdpr_accuracy.workspace.analyze_workspace` with the node's
configuration snapshot, in the execute callback's thread (or a process pool with
``workspace_workers`` > 1); feedback after every cell, the result when all ran or the
goal was cancelled. One goal runs at a time: another one meanwhile is rejected.
"""

from __future__ import annotations

import time
from dataclasses import replace
from typing import TYPE_CHECKING

from cdpr_accuracy_msgs.action import AnalyzeWorkspace
from rclpy.action import ActionServer, CancelResponse, GoalResponse
from rclpy.action.server import ServerGoalHandle
from rclpy.callback_groups import ReentrantCallbackGroup

from .. import messages as mf
from ..model import defaults
from ..workspace import WorkspaceResult, analyze_workspace
from .config import NodeConfig
from .helper_nodes import helper_node

if TYPE_CHECKING:
    from .node import CdprAccuracyNode

__all__ = ["WorkspaceAction"]


class WorkspaceAction:
    """The action server on a hidden helper node (spun by its own executor), named
    ``~/analyze_workspace`` of ``host``; counts, errors and logs go to ``host``.
    """

    def __init__(self, host: CdprAccuracyNode) -> None:
        self._host = host
        #: '' when idle, else 'starting' or 'k/n cells' (written under host.lock)
        self.progress = ''
        #: the health sequence number of the running goal
        self._seq = -1
        self.node = helper_node(host, 'workspace')
        self.server = ActionServer(
            self.node, AnalyzeWorkspace,
            host.resolve_topic_name('~/analyze_workspace'), self._on_execute,
            goal_callback=self._on_goal, cancel_callback=self._on_cancel,
            callback_group=ReentrantCallbackGroup())

    def destroy(self) -> None:
        """Destroy the action server, then the helper node."""
        self.server.destroy()
        self.node.destroy_node()

    def _on_goal(self, goal: AnalyzeWorkspace.Goal) -> GoalResponse:
        """One goal at a time: a goal arriving while one runs is rejected (logged)."""
        host = self._host
        seq = host.health.received('workspace')
        with host.lock:
            busy = bool(self.progress) or host.closing
            if busy:
                text = ('analyze_workspace: goal rejected: '
                        + ('the node is shutting down' if host.closing else
                           f'a workspace analysis is running ({self.progress})'))
            else:
                self.progress = 'starting'
                self._seq = seq
        if busy:
            host.health.failed('workspace', seq, text, 'workspace_rejected')
            host.get_logger().warning(text)
            return GoalResponse.REJECT
        return GoalResponse.ACCEPT

    def _on_cancel(self, goal_handle: ServerGoalHandle) -> CancelResponse:
        self._host.get_logger().info('analyze_workspace: cancel requested (the running cell '
                                     'finishes, the others are not run)')
        return CancelResponse.ACCEPT

    def _on_execute(self, goal_handle: ServerGoalHandle) -> AnalyzeWorkspace.Result:
        """Run the cells of the goal's grid, publishing feedback after each one."""
        host = self._host
        cfg = host.config()
        goal = goal_handle.request
        dof_names = list(cfg.scenario.robot.dof_names)
        t0 = time.perf_counter()
        host.health.count('workspace', 'workspace_goals')
        seq = self._seq
        try:
            result = self._run(goal_handle, goal, cfg)
            fields = mf.workspace_result_fields(result, dof_names,
                                                compute_time=time.perf_counter() - t0)
        except mf.InputError as exc:
            fields = mf.workspace_result_fields(None, dof_names, message=str(exc))
        except Exception as exc:        # noqa: BLE001 - reported in the result
            fields = mf.workspace_result_fields(
                None, dof_names, message=f'internal error: {type(exc).__name__}: {exc}')
        finally:
            with host.lock:
                self.progress = ''
            elapsed = time.perf_counter() - t0
        out = AnalyzeWorkspace.Result()
        for key, value in fields.items():
            setattr(out, key, value)
        status = fields['status']
        if status == mf.WS_FAILED:
            host.health.failed('workspace', seq, f'analyze_workspace: {out.message}',
                               'workspace_failed', {'workspace': elapsed})
            host.get_logger().warning(f'analyze_workspace: {out.message}')
        else:
            host.health.succeeded('workspace', seq, times={'workspace': elapsed})
            host.get_logger().info(f'analyze_workspace: {out.message}')
        try:
            if status == mf.WS_CANCELED and goal_handle.is_cancel_requested:
                goal_handle.canceled()
            elif status == mf.WS_FAILED or host.closing:
                goal_handle.abort()
            else:
                goal_handle.succeed()
        except Exception:               # the context went down at shutdown
            if not host.closing:
                raise
        return out

    def _run(self, goal_handle: ServerGoalHandle, goal: AnalyzeWorkspace.Goal,
             cfg: NodeConfig) -> WorkspaceResult:
        """The WorkspaceResult of a goal (raises InputError for a bad goal)."""
        host = self._host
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
            with host.lock:
                self.progress = f'{done}/{total} cells'
            fb = AnalyzeWorkspace.Feedback(**mf.workspace_feedback_fields(
                done, total, counts['certified'], counts['failed']))
            try:
                goal_handle.publish_feedback(fb)
            except Exception:           # the context went down at shutdown
                if not host.closing:
                    raise

        host.get_logger().info(f'analyze_workspace: {grid.size} cells '
                               f'({cfg.workspace_workers} worker(s))')
        depth = int(goal.max_depth) if goal.max_depth >= 0 else defaults.CELL_MAX_DEPTH
        try:
            return analyze_workspace(
                scenario, grid, alpha=alpha if alpha > 0 else cfg.alpha, certify=certify,
                max_time=max_time if max_time > 0 else cfg.max_time,
                workers=cfg.workspace_workers, on_cell=on_cell,
                cancel=lambda: goal_handle.is_cancel_requested or host.closing,
                cells=bool(goal.cells), max_depth=depth)
        except ValueError as exc:       # a goal the library refuses (cells without an IK
            raise mf.InputError(str(exc)) from None     # that fixes values, ...)
