"""Faults of the real node over real DDS (loopback, per-run domain): an exception inside
the worker and inside the service, a certification that exceeds its time-out, a new
robot description and a parameter change arriving while a sample computes, SIGINT /
SIGTERM in the middle of a computation.

Faults are injected through the test-only environment variable
CDPR_ACCURACY_FAULT_INJECTION (cdpr_accuracy/ros/faults.py), read once at node start.
"""

import os
import signal
import subprocess
import time

import numpy as np
import pytest
import test_node_analysis
from test_node_analysis import RESULT, START, analyze_request, joint_state, stamp_of, started

pytestmark = pytest.mark.ros

FAULT_ENV = 'CDPR_ACCURACY_FAULT_INJECTION'
library = test_node_analysis.library        # the module fixture (published lengths, report)


@pytest.fixture
def faults(monkeypatch):
    """Set the fault injection of the nodes started after this call (the test's env)."""
    def set_faults(spec):
        monkeypatch.setenv(FAULT_ENV, spec)
    yield set_faults


def worn_parameters(robot, **kw):
    """RobotParameters of the example robot with another modulus range (and more)."""
    from cdpr_accuracy_msgs.msg import RobotParameters

    fields = dict(name='worn', planar=True, gravity=9.81, platform_mass=1.0,
                  cable_names=list(robot.cable_names),
                  anchors=[v for a in robot.anchors for v in (a[0], a[2])],
                  attachments=[v for a in robot.attachments for v in (a[0], a[2])],
                  diameters=[0.006], linear_densities=[0.2219], young_moduli=[5e6],
                  young_modulus_lower=[4.5e6], young_modulus_upper=[5e6], alpha=0.0)
    fields.update(kw)
    return RobotParameters(**fields)


def diag_int(nut, key):
    return int(nut.diagnostics_values().get(key, '-1'))


def test_worker_exception_gives_an_error_result_and_the_worker_recovers(
        start_node, probe, library, faults):
    from cdpr_accuracy_msgs.msg import PoseErrorBounds

    sc, lengths, rep, _ = library
    faults('raise@700,raise_after_estimate@701,service_raise@1')
    node, nut = started(start_node, probe, 'diagnostic_updater.period:=0.2')
    assert 'TEST-ONLY fault injection active' in node.output()
    names = sc.robot.cable_names
    nut.send(joint_state(names, lengths, sec=700))
    failed = nut.wait_result((700, 0))
    assert failed.status == PoseErrorBounds.FAILED and not failed.certified
    assert 'internal error' in failed.message and 'InjectedFault' in failed.message
    assert list(failed.lengths) == list(lengths)        # which sample it was
    # an exception in the middle of a computation: the estimate, then an error result
    nut.send(joint_state(names, lengths, sec=701))
    failed = nut.wait_result((701, 0))
    assert failed.status == PoseErrorBounds.FAILED and 'after the estimate' in failed.message
    est = nut.results((701, 0), PoseErrorBounds.ESTIMATE)
    assert len(est) == 1 and not est[0].certified
    tens = probe.wait_for(lambda: [m for m in probe.messages(nut.tensions)
                                   if stamp_of(m) == (701, 0) and m.status == m.FAILED],
                          10.0, 'the failed tension ranges')
    assert not tens[0].certified
    # the worker goes on: the next sample is certified, equal to the library
    nut.send(joint_state(names, lengths, sec=702))
    ok = nut.wait_result((702, 0))
    assert ok.status == PoseErrorBounds.OK and ok.certified
    assert list(ok.upper) == rep.upper and list(ok.lower) == rep.lower
    # an exception in the service worker: a failed response, and the next call works
    # (regression: the callback used to see the job done before the error was stored,
    # died with a KeyError and took the service executor thread with it)
    res = probe.call(nut.analyze, analyze_request(lengths=lengths.tolist(), certify=2))
    assert not res.success and 'InjectedFault' in res.message
    assert res.bounds.status == PoseErrorBounds.FAILED
    res = probe.call(nut.analyze, analyze_request(lengths=lengths.tolist(), certify=2))
    assert res.success and res.bounds.status == PoseErrorBounds.ESTIMATE, res.message
    probe.wait_for(lambda: diag_int(nut, 'service_calls') == 2
                   and diag_int(nut, 'samples_analysed') == 1, 10.0, 'diagnostics')
    vals = nut.diagnostics_values()
    assert vals['worker_exceptions'] == '2' and vals['samples_failed'] == '2'
    assert vals['samples_received'] == '3' and vals['samples_replaced'] == '0'
    # the good sample and the good call after the faults cleared both warnings
    assert vals['last_sample_error'] == '' and vals['last_service_error'] == ''
    diag = [s for m in probe.messages(nut.diag) for s in m.status
            if s.name == 'cdpr_accuracy: samples'][-1]
    assert diag.level != diag.ERROR                     # the worker thread is alive
    assert node.proc.poll() is None


def test_out_of_memory_in_an_analysis_is_a_failed_result_and_the_node_goes_on(
        start_node, probe, library, faults):
    from cdpr_accuracy_msgs.msg import PoseErrorBounds

    sc, lengths, rep, _ = library
    faults('oom@710')
    node, nut = started(start_node, probe)
    names = sc.robot.cable_names
    nut.send(joint_state(names, lengths, sec=710))
    failed = nut.wait_result((710, 0))
    assert failed.status == PoseErrorBounds.FAILED and not failed.certified
    assert failed.message.startswith('out of memory while analysing')
    nut.send(joint_state(names, lengths, sec=711))
    ok = nut.wait_result((711, 0))
    assert ok.status == PoseErrorBounds.OK and ok.certified
    assert list(ok.upper) == rep.upper and list(ok.lower) == rep.lower
    assert node.proc.poll() is None and 'Traceback' not in node.output()


def test_a_certification_past_its_time_out_is_not_certified_with_the_reason(
        start_node, probe, library):
    from cdpr_accuracy_msgs.msg import PoseErrorBounds

    sc, lengths, rep, _ = library
    node, nut = started(start_node, probe, 'max_time:=0.01')
    nut.send(joint_state(sc.robot.cable_names, lengths, sec=720))
    msg = nut.wait_result((720, 0))
    # max_time bounds the whole analysis: 10 ms run out in step 2 (NOT_CERTIFIED, the
    # sides not proven) or, on a slow machine, already in step 1 (FAILED, the codes
    # whose paths the time stopped); never certified, always with the reason
    assert not msg.certified, msg.message
    if msg.status == PoseErrorBounds.NOT_CERTIFIED:
        assert 'budget exhausted' in msg.message and 'limit 0.01 s' in msg.message, msg.message
    else:
        assert msg.status == PoseErrorBounds.FAILED, (msg.status, msg.message)
        assert 'time budget exhausted' in msg.message, msg.message
    tens = probe.wait_for(lambda: [m for m in probe.messages(nut.tensions)
                                   if stamp_of(m) == (720, 0) and m.status != m.ESTIMATE],
                          10.0, 'the final tension ranges')
    assert not tens[-1].certified
    # the next sample with a sufficient budget is certified
    assert nut.set_parameters(max_time=30.0)[0].successful
    nut.send(joint_state(sc.robot.cable_names, lengths, sec=721))
    ok = nut.wait_result((721, 0))
    assert ok.certified and list(ok.upper) == rep.upper
    assert node.proc.poll() is None and 'Traceback' not in node.output()


def test_description_and_parameter_changes_during_a_computation_do_not_mix(
        start_node, probe, library, faults):
    """Sample 730 is held 3 s in the worker after its snapshot was taken; meanwhile a
    new robot description and a new alpha arrive. Every message of 730 (estimate and
    result) is of the old description, every message of 731 of the new one."""
    from cdpr_accuracy_msgs.msg import PoseErrorBounds

    from cdpr_accuracy.analysis import analyze
    from cdpr_accuracy.model.robot import UncertaintyModel

    sc, lengths, rep, budget = library
    faults('hold@730:3')
    node, nut = started(start_node, probe, 'diagnostic_updater.period:=0.2')
    names = sc.robot.cable_names
    nut.send(joint_state(names, lengths, sec=730))
    probe.wait_for(lambda: nut.diagnostics_values().get('worker_state') == 'computing',
                   20.0, 'the worker computing sample 730')
    version = diag_int(nut, 'description_version')
    nut.params_pub.publish(worn_parameters(sc.robot))
    assert nut.set_parameters(alpha=1e-4)[0].successful
    probe.wait_for(lambda: diag_int(nut, 'description_version') == version + 2, 20.0,
                   'both changes applied')
    assert nut.diagnostics_values()['worker_state'] == 'computing'   # still on 730
    nut.send(joint_state(names, lengths, sec=731))
    old = nut.wait_result((730, 0))
    new = nut.wait_result((731, 0))
    unc = UncertaintyModel(np.array([[4.5e6, 5e6]] * 4), np.zeros(4))
    want_new = analyze(sc.robot, unc, lengths=lengths, alpha=1e-4, budget=budget)
    assert old.certified and new.certified
    for m in nut.results((730, 0)):
        assert m.alpha == 1e-5
        assert list(m.nominal_pose) == rep.nominal_pose
    assert list(old.upper) == rep.upper and list(old.lower) == rep.lower
    for m in nut.results((731, 0)):
        assert m.alpha == 1e-4
    assert list(new.upper) == want_new.upper and list(new.lower) == want_new.lower
    assert new.upper[0] < old.upper[0]
    assert len(nut.results((730, 0), PoseErrorBounds.ESTIMATE)) == 1
    assert node.proc.poll() is None and 'Traceback' not in node.output()


def _exit_time_after(node, sig):
    """Send `sig`; the time (s) from the signal to the process exit, and its code."""
    t0 = time.monotonic()
    node.proc.send_signal(sig)
    try:
        code = node.proc.wait(30.0)
    except subprocess.TimeoutExpired:
        node.proc.kill()
        pytest.fail(f'node ignored {sig.name} for 30 s:\n{node.output()}')
    return time.monotonic() - t0, code


SHUTDOWN_LIMIT = float(os.environ.get('CDPR_SHUTDOWN_LIMIT', '1.0'))  # s, the requirement


@pytest.mark.parametrize('sig', [signal.SIGINT, signal.SIGTERM], ids=['SIGINT', 'SIGTERM'])
def test_shutdown_in_the_middle_of_a_certification_is_clean_and_prompt(
        start_node, probe, library, sig):
    """A real, long certification (8 uncertain parameters: moduli and rest lengths)
    runs in the worker and a service call computes too when the signal arrives."""
    from cdpr_accuracy_msgs.msg import PoseErrorBounds

    sc, lengths, rep, _ = library
    node, nut = started(start_node, probe, 'diagnostic_updater.period:=0.2', 'max_time:=60.0')
    nut.params_pub.publish(worn_parameters(sc.robot, length_tolerances=[0.01],
                                           young_modulus_lower=[4e6]))
    assert node.wait_for_output('robot description replaced', START)
    nut.send(joint_state(sc.robot.cable_names, lengths, sec=740))
    est = probe.wait_for(lambda: nut.results((740, 0), PoseErrorBounds.ESTIMATE), RESULT,
                         'the estimate of sample 740')
    assert len(est[0].parameter_names) == 8
    future = nut.analyze.call_async(analyze_request(lengths=lengths.tolist(), certify=1))
    probe.wait_for(lambda: diag_int(nut, 'service_calls') == 1, 20.0, 'the service call')
    assert nut.diagnostics_values()['worker_state'] == 'computing'
    assert not nut.results((740, 0), PoseErrorBounds.OK)      # still certifying
    elapsed, code = _exit_time_after(node, sig)
    out = node.output()
    print(f'{sig.name}: exit {elapsed:.3f} s after the signal, code {code}')
    assert code == 0, out
    assert 'Traceback' not in out and 'Segmentation' not in out
    assert elapsed < SHUTDOWN_LIMIT, f'exit took {elapsed:.3f} s after {sig.name}'
    assert not future.done() or not future.result().success


def test_shutdown_while_the_worker_is_held_is_prompt(start_node, probe, library, faults):
    sc, lengths, rep, _ = library
    faults('hold@750:20')
    node, nut = started(start_node, probe, 'diagnostic_updater.period:=0.2')
    nut.send(joint_state(sc.robot.cable_names, lengths, sec=750))
    probe.wait_for(lambda: nut.diagnostics_values().get('worker_state') == 'computing',
                   20.0, 'the worker holding sample 750')
    elapsed, code = _exit_time_after(node, signal.SIGINT)
    print(f'SIGINT while held: exit {elapsed:.3f} s after the signal, code {code}')
    assert code == 0 and 'Traceback' not in node.output()
    assert elapsed < SHUTDOWN_LIMIT, f'exit took {elapsed:.3f} s'


def test_bad_fault_injection_spec_is_refused_at_start(start_node, faults):
    faults('explode@1')
    node = start_node()
    node.proc.wait(30)
    assert node.proc.returncode == 1 and 'CDPR_ACCURACY_FAULT_INJECTION' in node.output()
