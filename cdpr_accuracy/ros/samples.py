"""The node's sample pipeline: cable_lengths in, results out (see docs/ros.md).

A ``cable_lengths`` JointState is validated on the node's executor thread and becomes a
job of the sample worker (:mod:`.worker`) with the configuration snapshot of that
moment; the job publishes the step-1 estimate (status ESTIMATE, when
``publish_estimate``), then the result on ``~/pose_error_bounds`` and
``~/tension_ranges`` and the markers on ``~/markers`` (with the platform frame on
``/tf`` where available). Bad input and failed jobs give a FAILED result naming the
reason and the markers' failed state. :func:`analyse` and :func:`fill` are shared with the
``~/analyze_pose`` service.
"""

from __future__ import annotations

import time
from collections.abc import Callable
from typing import TYPE_CHECKING

import numpy as np
from builtin_interfaces.msg import Time
from cdpr_accuracy_msgs.msg import PoseErrorBounds, TensionRanges
from rclpy.clock import Clock
from sensor_msgs.msg import JointState

from .. import messages as mf
from ..analysis import analyze
from ..model.robot import RobotModel, UncertaintyModel
from ..report import AnalysisReport
from .config import NodeConfig
from .markers import marker_array
from .worker import Job

if TYPE_CHECKING:
    from .node import CdprAccuracyNode

__all__ = ["SamplePipeline", "analyse", "fill", "stamp_or_now"]


def analyse(cfg: NodeConfig, lengths: np.ndarray | None = None, pose: np.ndarray | None = None,
            robot: RobotModel | None = None, uncertainty: UncertaintyModel | None = None,
            alpha: float | None = None, certify: bool | None = None,
            on_estimate: Callable[[AnalysisReport], None] | None = None) -> AnalysisReport:
    """One analysis (of ``lengths``, or of a target ``pose``) with ``cfg``'s scenario and
    budget; the arguments given override ``cfg``'s values.
    """
    sc = cfg.scenario
    return analyze(robot or sc.robot, uncertainty or sc.uncertainty, pose=pose,
                   lengths=lengths, redundancy=sc.nominal.redundancy if pose is not None
                   else None, alpha=cfg.alpha if alpha is None else alpha,
                   certify=cfg.certify if certify is None else certify,
                   budget=cfg.budget, on_estimate=on_estimate)


def fill(bounds: PoseErrorBounds, tensions: TensionRanges, rep: AnalysisReport, stamp: Time,
         frame_id: str) -> None:
    """Set the header and the fields of both messages from ``rep``."""
    for msg, fields in ((bounds, mf.bounds_fields(rep)), (tensions, mf.tension_fields(rep))):
        msg.header.stamp = stamp
        msg.header.frame_id = frame_id
        for key, value in fields.items():
            setattr(msg, key, value)


def stamp_or_now(stamp: Time, clock: Clock) -> Time:
    """The message's stamp, or now (node clock: /clock under use_sim_time) when unset."""
    if stamp.sec == 0 and stamp.nanosec == 0:
        return clock.now().to_msg()
    return stamp


class SamplePipeline:
    """The ``cable_lengths`` callback, the jobs it submits to ``host.worker`` and the
    publishing of their results on ``host``'s publishers.
    """

    def __init__(self, host: CdprAccuracyNode) -> None:
        self._host = host

    def on_cable_lengths(self, msg: JointState) -> None:
        """Subscription callback: validate the sample (only the robot's cable names are
        read, other joints are ignored and counted) and submit its job.
        """
        host = self._host
        cfg = host.config()
        stamp = stamp_or_now(msg.header.stamp, host.get_clock())
        seq = host.health.received('samples', 'samples_received')
        try:
            lengths, ignored = mf.cable_lengths_from_joint_state(msg.name, msg.position,
                                                                 cfg.scenario.robot)
        except mf.InputError as exc:
            self.reject(seq, f'cable_lengths: {exc}', stamp, cfg)
            return
        except Exception as exc:        # noqa: BLE001 - never let a message stop the node
            self.reject(seq, f'cable_lengths: cannot read the sample: '
                        f'{type(exc).__name__}: {exc}', stamp, cfg)
            return
        if ignored:
            host.health.count('samples', 'samples_ignored_joints', len(ignored))
        label = f'sample {stamp.sec + 1e-9 * stamp.nanosec:.9f}'
        host.worker.submit(Job(lambda: self._run(cfg, stamp, lengths, seq),
                               lambda exc: self._failed(cfg, stamp, exc, seq, lengths),
                               label))

    def reject(self, seq: int, text: str, stamp: Time, cfg: NodeConfig) -> None:
        """A bad sample: log, count, remember and publish a FAILED result (and the
        markers' failed state).
        """
        host = self._host
        host.get_logger().warning(text)
        host.health.failed('samples', seq, text, 'samples_invalid')
        rep = mf.failed_report(cfg.scenario.robot, text, cfg.alpha)
        self.publish(rep, stamp, cfg)
        self.publish_markers(rep, stamp, cfg)

    def publish(self, rep: AnalysisReport, stamp: Time, cfg: NodeConfig) -> None:
        """Publish ``rep`` on ~/pose_error_bounds and ~/tension_ranges."""
        host = self._host
        bounds, tensions = PoseErrorBounds(), TensionRanges()
        fill(bounds, tensions, rep, stamp, cfg.frame_id)
        try:
            host.pub_bounds.publish(bounds)
            host.pub_tensions.publish(tensions)
        except Exception as exc:        # the context went down at shutdown
            if not host.closing:
                raise RuntimeError(f'publishing failed: {exc}') from exc

    def publish_markers(self, rep: AnalysisReport, stamp: Time, cfg: NodeConfig) -> None:
        """Replace the markers by those of ``rep`` (its failed state when it failed) and,
        for a result with a nominal pose, broadcast the platform frame.
        """
        host = self._host
        markers = marker_array(rep, cfg.scenario.robot, stamp, cfg.frame_id,
                               cfg.marker_points, cfg.marker_lifetime)
        try:
            host.pub_markers.publish(markers)
            if rep.success:
                host.publish_platform_frame(rep, stamp, cfg)
        except Exception:               # the context went down at shutdown
            if not host.closing:
                raise

    def _run(self, cfg: NodeConfig, stamp: Time, lengths: np.ndarray, seq: int) -> None:
        """The job of one sample (worker thread)."""
        host = self._host
        t0 = time.perf_counter()
        host.faults.before_sample(stamp.sec)

        def estimate(rep: AnalysisReport) -> None:
            self.publish(rep, stamp, cfg)
            host.health.set_times('samples', estimate=time.perf_counter() - t0)
            host.faults.after_estimate(stamp.sec)

        rep = analyse(cfg, lengths=lengths,
                      on_estimate=estimate if cfg.publish_estimate else None)
        # counted before it is published
        times = {'result': time.perf_counter() - t0}
        host.health.count('samples', 'samples_analysed')
        if rep.success:
            host.health.succeeded('samples', seq, times=times)
        else:
            host.health.failed('samples', seq, f'sample: {rep.message}', 'samples_failed',
                               times)
        self.publish(rep, stamp, cfg)
        if not rep.success:
            host.get_logger().warning(f'sample not analysed: {rep.message}')
        self.publish_markers(rep, stamp, cfg)

    def _failed(self, cfg: NodeConfig, stamp: Time, exc: BaseException, seq: int,
                lengths: np.ndarray | tuple = ()) -> None:
        """A job's exception: log, count and publish a FAILED result naming it."""
        host = self._host
        text = f'internal error while analysing: {type(exc).__name__}: {exc}'
        if isinstance(exc, MemoryError):
            text = ('out of memory while analysing: the system refused an allocation '
                    '(lower max_memory or the uncertainty, or free memory)')
        host.get_logger().error(text)
        host.health.failed('samples', seq, text, 'samples_failed')
        rep = mf.failed_report(cfg.scenario.robot, text, cfg.alpha, lengths)
        self.publish(rep, stamp, cfg)
        self.publish_markers(rep, stamp, cfg)
