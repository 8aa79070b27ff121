"""Fuzzing of the real node over real DDS (loopback, per-run domain) with hypothesis:
generated JointState, RobotParameters and AnalyzePose inputs, valid, borderline and
invalid (fuzz_inputs.py), sent to the running node.

Checked: every input gets a response or a published result with a meaningful status
(or is counted as replaced in /diagnostics: latest wins), the counters add up to what
was sent, the node never dies, /diagnostics keep coming, and every certified bound
holds at an independent direct-kinematics solution at the vertices and random interior
points of the uncertainty box.

The default run is a short deterministic subset; the full campaign (10 000 inputs) is
``slow``: ``CDPR_SLOW_TESTS=1 .venv/bin/python -m pytest -m slow
test/integration/test_node_fuzz.py -s`` prints the counts.
"""

import json
import math
import os
import time
import types

import fuzz_inputs as fz
import numpy as np
import pytest
import test_node_analysis
from hypothesis import HealthCheck, given, settings
from test_node_analysis import START, joint_state, stamp_of

pytestmark = pytest.mark.ros
library = test_node_analysis.library        # the module fixture (published lengths, report)

NODE = '/cdpr_accuracy'
FAILED, ESTIMATE, OK, NOT_CERTIFIED = 3, 1, 0, 2
STATUS_NAMES = {OK: 'OK', ESTIMATE: 'ESTIMATE', NOT_CERTIFIED: 'NOT_CERTIFIED', FAILED: 'FAILED'}
DIAG_GAP = 5.0       # s: /diagnostics (period 0.2 s) must never pause longer than this
SUBSET = dict(js=150, rp=60, ap=30, cert=2)
FULL = dict(js=7500, rp=2000, ap=500, cert=20)         # 10 000 inputs (+23)


class Harness:
    """Publishers, collected topics and clients of one probe towards the fuzzed node."""

    def __init__(self, probe, node):
        from cdpr_accuracy_msgs.msg import PoseErrorBounds, RobotParameters, TensionRanges
        from cdpr_accuracy_msgs.srv import AnalyzePose
        from diagnostic_msgs.msg import DiagnosticArray
        from rcl_interfaces.srv import SetParameters
        from sensor_msgs.msg import JointState

        self.probe, self.node = probe, node
        n = probe.node
        self.bounds = probe.collect(PoseErrorBounds, f'{NODE}/pose_error_bounds', 10000)
        self.tensions = probe.collect(TensionRanges, f'{NODE}/tension_ranges', 10000)
        self.diag = probe.collect(DiagnosticArray, '/diagnostics', 1000)
        self.js_pub = n.create_publisher(JointState, '/cable_lengths', 1000)
        self.rp_pub = n.create_publisher(RobotParameters, '/robot_parameters',
                                         test_node_analysis.description_qos(1000))
        self.analyze = n.create_client(AnalyzePose, f'{NODE}/analyze_pose')
        self.set_params = n.create_client(SetParameters, f'{NODE}/set_parameters')
        probe.wait_for_subscribers(self.js_pub, START)
        probe.wait_for_subscribers(self.rp_pub, START)
        probe.wait_for(lambda: n.count_publishers(self.bounds) > 0, START, 'the publisher')
        #: samples of the handshake (counted by the node as received and invalid)
        self.handshakes = probe.handshake(self.js_pub, self.bounds)
        assert self.analyze.wait_for_service(START)
        self.by_stamp = {}                  # stamp -> [bounds messages]
        self._seen = 0

    def results(self, stamp):
        msgs = self.probe.messages(self.bounds)
        for m in msgs[self._seen:]:
            self.by_stamp.setdefault(stamp_of(m), []).append(m)
        self._seen = len(msgs)
        return self.by_stamp.get(stamp, [])

    def wait_result(self, stamp, final=True, timeout=60.0):
        def done():
            got = [m for m in self.results(stamp) if not final or m.status != ESTIMATE]
            return got[-1] if got else None
        return self.probe.wait_for(done, timeout, f'a result for stamp {stamp}')

    def diagnostics(self):
        """The node's key-values; the sample counters count the test's own samples."""
        return test_node_analysis.without_handshake(
            test_node_analysis.merged_diagnostics(self.probe.messages(self.diag)),
            self.handshakes)

    def diag_int(self, key):
        return int(self.diagnostics().get(key, '-1'))

    def assert_alive(self):
        assert self.node.proc.poll() is None, self.node.output()[-3000:]
        times = [t for t, _ in self.probe.timed(self.diag)]
        assert times and time.monotonic() - times[-1] < DIAG_GAP, 'diagnostics stopped'

    def max_diag_gap(self):
        times = [t for t, _ in self.probe.timed(self.diag)]
        return max(np.diff(times)) if len(times) > 1 else math.inf

    def set_parameters(self, **values):
        return test_node_analysis.NodeUnderTest.set_parameters(self, **values)

    def wait_idle(self, received, timeout):
        self.probe.wait_for(
            lambda: (self.diagnostics().get('worker_state') == 'idle'
                     and self.diagnostics().get('queue_depth') == '0'
                     and self.diag_int('samples_received') == received), timeout,
            f'the worker idle after {received} samples')


def _rp_message(fields, sec):
    from cdpr_accuracy_msgs.msg import RobotParameters

    msg = RobotParameters(**fields)
    msg.header.stamp.sec = sec
    return msg


def _predict_lengths(case, robot):
    from cdpr_accuracy import messages as mf

    try:
        return mf.cable_lengths_from_joint_state(case['name'], case['position'], robot)[0], ''
    except mf.InputError as exc:
        return None, str(exc)


def _check_result_meaningful(msg, what):
    assert msg.status in (OK, ESTIMATE, NOT_CERTIFIED, FAILED), (what, msg.status)
    if msg.status == FAILED:
        assert msg.message and not msg.certified, (what, msg.message)
        return
    lo, hi = np.array(msg.lower), np.array(msg.upper)
    assert len(lo) == len(hi) == 3 and np.all(np.isfinite(lo)) and np.all(np.isfinite(hi))
    # the nominal moduli are a vertex of the box: an error of 0 is attained
    assert np.all(lo <= 1e-12) and np.all(hi >= -1e-12), (what, lo, hi)
    assert msg.certified == (msg.status == OK and msg.certified)


def run_campaign(h, sc, lengths, counts, slow_values, seed_note):
    """Run the four phases; returns the summary dict (counts per type and status)."""
    from cdpr_accuracy_msgs.srv import AnalyzePose

    from cdpr_accuracy import messages as mf
    from cdpr_accuracy.analysis import nominal_state
    from cdpr_accuracy.model.robot import UncertaintyModel

    robot = sc.robot
    summary = {'seed': seed_note, 'JointState': {}, 'RobotParameters': {},
               'AnalyzePose': {}, 'certified_checks': {}}
    cfg = dict(deadline=None, database=None, derandomize=True, print_blob=True,
               suppress_health_check=list(HealthCheck))

    def bump(kind, key):
        summary[kind][key] = summary[kind].get(key, 0) + 1

    # -- phase 1: JointState (certify off, latest wins) --------------------------------
    sent, valid = [], []

    @settings(max_examples=counts['js'], **cfg)
    @given(fz.joint_states(lengths, slow_values=slow_values))
    def one_sample(case):
        sec = 100000 + len(sent)
        msg = joint_state(case['name'], case['position'], sec=sec)
        msg.velocity = [float(v) for v in case['velocity']]
        want, reason = _predict_lengths(case, robot)
        h.js_pub.publish(msg)
        sent.append((sec, 0))
        if want is None:
            got = h.wait_result((sec, 0), final=False, timeout=30.0)
            assert got.status == FAILED and reason in got.message, (case, got.message)
            bump('JointState', 'FAILED (invalid input)')
        else:
            valid.append((sec, 0))
            time.sleep(0.001)
        if len(sent) % 200 == 0:
            h.assert_alive()

    one_sample()
    h.wait_idle(len(sent), 600.0)
    d = h.diagnostics()
    n_invalid = len(sent) - len(valid)
    analysed, replaced = int(d['samples_analysed']), int(d['samples_replaced'])
    assert int(d['samples_received']) == len(sent)
    assert int(d['samples_invalid']) == n_invalid
    assert int(d['worker_exceptions']) == 0
    assert analysed + replaced == len(valid), d
    # every analysed one published, once (the result may trail the diagnostics)
    h.probe.wait_for(lambda: sum(bool(h.results(s)) for s in valid) >= analysed, 30.0,
                     'the results of the analysed samples')
    with_result = [s for s in valid if h.results(s)]
    assert len(with_result) == analysed
    for s in with_result:
        msgs = h.results(s)
        assert len(msgs) == 1, msgs
        _check_result_meaningful(msgs[0], s)
        bump('JointState', {OK: 'OK', ESTIMATE: 'ESTIMATE', NOT_CERTIFIED: 'NOT_CERTIFIED',
                            FAILED: 'FAILED (analysis)'}[msgs[0].status])
    summary['JointState'].update(sent=len(sent), valid=len(valid), analysed=analysed,
                                 replaced=replaced)
    h.assert_alive()

    # -- phase 2: RobotParameters --------------------------------------------------------
    n_rp = [0]
    accepted = [0]
    current = [sc]
    base_accepted = h.diag_int('robot_parameters_accepted')
    base_rejected = h.diag_int('robot_parameters_rejected')

    @settings(max_examples=counts['rp'], **cfg)
    @given(fz.robot_parameters(robot))
    def one_description(fields):
        sec = 200000 + n_rp[0]
        n_rp[0] += 1
        try:
            new = mf.scenario_from_robot_parameters(types.SimpleNamespace(**fields),
                                                    current[0])
        except mf.InputError:
            new = None
        h.rp_pub.publish(_rp_message(fields, sec))
        if new is None:
            got = h.wait_result((sec, 0), final=False, timeout=30.0)
            assert got.status == FAILED and 'robot_parameters rejected' in got.message
            bump('RobotParameters', 'rejected (FAILED published)')
        else:
            current[0] = new
            accepted[0] += 1
            bump('RobotParameters', 'accepted')
            time.sleep(0.002)
        if n_rp[0] % 200 == 0:
            h.assert_alive()

    one_description()
    h.probe.wait_for(lambda: h.diag_int('robot_parameters_accepted') - base_accepted
                     + h.diag_int('robot_parameters_rejected') - base_rejected == n_rp[0],
                     60.0, 'every RobotParameters counted')
    assert h.diag_int('robot_parameters_accepted') - base_accepted == accepted[0]
    summary['RobotParameters']['sent'] = n_rp[0]
    # back to the example description (the service phase expects it)
    h.rp_pub.publish(_rp_message(fz.base_parameters(robot), 299999))
    h.probe.wait_for(lambda: h.diag_int('robot_parameters_accepted') - base_accepted
                     == accepted[0] + 1, 30.0, 'the example description back')
    h.assert_alive()

    # -- phase 3: AnalyzePose ------------------------------------------------------------
    n_ap = [0]
    dk = summary['certified_checks']

    @settings(max_examples=counts['ap'], **cfg)
    @given(fz.analyze_requests(lengths, certify_share=0.03 if slow_values else 0.0))
    def one_request(fields):
        n_ap[0] += 1
        req = AnalyzePose.Request()
        for k, v in fields.items():
            setattr(req, k, v)
        res = h.probe.call(h.analyze, req, timeout=300.0)
        b = res.bounds
        if not res.success:
            assert res.message and b.status == FAILED and not b.certified, res.message
            bump('AnalyzePose', 'success=false (FAILED)')
        else:
            _check_result_meaningful(b, fields)
            bump('AnalyzePose', {OK: 'OK', ESTIMATE: 'ESTIMATE',
                                 NOT_CERTIFIED: 'NOT_CERTIFIED'}[b.status])
        if b.certified:
            if fields.get('override_uncertainty'):
                rb, unc = mf.uncertainty_override(robot, fields.get('young_modulus_lower', []),
                                                  fields.get('young_modulus_upper', []),
                                                  fields.get('length_tolerances', []))
            else:
                rb, unc = robot, sc.uncertainty
            _dk_assert(dk, rb, unc, b, res.tensions)
        if n_ap[0] % 100 == 0:
            h.assert_alive()

    one_request()
    summary['AnalyzePose']['sent'] = n_ap[0]
    h.assert_alive()

    # -- phase 4: certified samples (fifo, every one analysed), two descriptions ---------
    assert all(r.successful for r in h.set_parameters(certify=True, queue_policy='fifo',
                                                      queue_size=1000, max_time=10.0))
    rng = np.random.default_rng(7)
    stiff = dict(fz.base_parameters(robot), young_moduli=[5e9],
                 young_modulus_lower=[4e9], young_modulus_upper=[5e9])
    n_cert = 0
    for part, fields in enumerate((fz.base_parameters(robot), stiff)):
        version = h.diag_int('description_version')
        h.rp_pub.publish(_rp_message(fields, 300000 + part))
        desc = mf.scenario_from_robot_parameters(types.SimpleNamespace(**fields), sc)
        h.probe.wait_for(lambda version=version: h.diag_int('description_version') > version,
                         30.0, 'the description of the certify phase')
        k_part = counts['cert'] // 2 if part == 0 else counts['cert'] - counts['cert'] // 2
        # the IK lengths of this description at the example pose (stiff cables stretch
        # little: their samples vary by 1e-4 relative, the soft ones' by 2 %)
        nom = nominal_state(desc.robot, pose=sc.nominal.pose, redundancy=sc.nominal.redundancy)
        assert nom.success, nom.message
        spread = 0.02 if part == 0 else 1e-4
        for j in range(k_part):
            sec = 310000 + 1000 * part + j
            f = 1.0 + rng.uniform(-spread, spread, 4)
            if j % 3 == 2 and part == 0:
                f[rng.integers(0, 4)] = rng.uniform(1.05, 1.15)      # a cable near slack
            names = list(robot.cable_names)
            h.js_pub.publish(joint_state(names, np.asarray(nom.lengths) * f, sec=sec))
            n_cert += 1
            got = h.wait_result((sec, 0), timeout=300.0)
            _check_result_meaningful(got, sec)
            bump('JointState', 'certify phase: ' + STATUS_NAMES[got.status])
            if got.status == FAILED:
                summary.setdefault('certify_phase_failures', []).append(got.message[:200])
            if got.certified:
                tens = h.probe.wait_for(
                    lambda sec=sec: [m for m in h.probe.messages(h.tensions)
                                     if stamp_of(m) == (sec, 0) and m.status == OK], 10.0,
                    'the certified tension ranges')
                _dk_assert(dk, desc.robot, UncertaintyModel(
                    desc.uncertainty.young_modulus_bounds, desc.uncertainty.length_tolerance),
                    got, tens[-1])
    summary['JointState']['certify_phase_sent'] = n_cert
    h.assert_alive()
    summary['max_diagnostics_gap_s'] = round(float(h.max_diag_gap()), 3)
    summary['total_inputs'] = (summary['JointState']['sent'] + n_cert
                               + summary['RobotParameters']['sent'] + 3
                               + summary['AnalyzePose']['sent'])
    assert h.max_diag_gap() < DIAG_GAP
    out = h.node.output()
    assert 'Traceback' not in out, out[-3000:]
    return summary


def _dk_assert(stats, robot, unc, bounds, tensions):
    """The independent DK check of one certified result (fuzz_inputs.dk_check)."""
    tr = (tensions.winch_min, tensions.winch_max, tensions.platform_min,
          tensions.platform_max) if tensions.certified else None
    tried, solved, bad = fz.dk_check(robot, unc.young_modulus_bounds, unc.length_tolerance,
                                     bounds.lengths, bounds.nominal_pose, bounds.lower,
                                     bounds.upper, tensions=tr)
    assert not bad, bad[:3]
    assert solved >= 1, 'the DK solved at no point of the box'
    stats['results'] = stats.get('results', 0) + 1
    stats['dk_points'] = stats.get('dk_points', 0) + tried
    stats['dk_solved'] = stats.get('dk_solved', 0) + solved


def _start(start_node, probe):
    node = start_node('certify:=false', 'queue_policy:=latest', 'max_time:=2.0',
                      'diagnostic_updater.period:=0.2', 'input_queue_depth:=1000')
    assert node.wait_for_output('started', START), node.output()
    return Harness(probe, node)


def _report(summary):
    text = json.dumps(summary, indent=1, sort_keys=True)
    print('\nfuzz summary:\n' + text)
    path = os.environ.get('CDPR_FUZZ_REPORT')
    if path:
        with open(path, 'w') as f:
            f.write(text)


def test_fuzz_subset(start_node, probe, library):
    """Deterministic subset (derandomised hypothesis): about 240 inputs."""
    sc, lengths, _, _ = library
    h = _start(start_node, probe)
    summary = run_campaign(h, sc, lengths, SUBSET, slow_values=False, seed_note='derandomized')
    _report(summary)
    assert summary['certified_checks'].get('results', 0) >= 1


@pytest.mark.slow
def test_fuzz_full_campaign(start_node, probe, library):
    """10 000 inputs: JointState 7 500 (+20 certified), RobotParameters 2 000 (+3),
    AnalyzePose 500 (a valid request computes about 1 s: the service is synchronous)."""
    sc, lengths, _, _ = library
    h = _start(start_node, probe)
    summary = run_campaign(h, sc, lengths, FULL, slow_values=True, seed_note='derandomized')
    _report(summary)
    assert summary['total_inputs'] >= 10000
    assert summary['certified_checks'].get('results', 0) >= 10
