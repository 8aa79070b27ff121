"""The real node over real DDS (loopback, per-run domain): samples, service, bad input,
parameters, robot_parameters, diagnostics, markers, simulated time.

The node is started through its installed console script with
config/merlet2019_planar_node.yaml; the expected numbers come from the ROS-free
library called with the same input in this process.
"""

import pathlib
import time

import numpy as np
import pytest

pytestmark = pytest.mark.ros

REPO = pathlib.Path(__file__).resolve().parents[2]
SCENARIO = REPO / 'config' / 'merlet2019_planar.yaml'
NODE = '/cdpr_accuracy'
START = 30.0          # s: node start and discovery
RESULT = 120.0        # s: one certified analysis on a slow CI machine


@pytest.fixture(scope='module')
def library():
    """Published lengths (IK at the nominal pose) and the library's certified report at
    those lengths with the node's budget (alpha 1e-5, max_time 30 s)."""
    from cdpr_accuracy.analysis import analyze, analyze_scenario
    from cdpr_accuracy.model.scenario import load_scenario
    from cdpr_accuracy.uncertainty.verify import Budget

    sc = load_scenario(SCENARIO)
    lengths = np.array(analyze_scenario(sc, certify=False).lengths)
    budget = Budget(max_boxes=sc.analysis.max_boxes, max_time=30.0)
    rep = analyze(sc.robot, sc.uncertainty, lengths=lengths, alpha=1e-5, budget=budget)
    assert rep.certified
    return sc, lengths, rep, budget


def joint_state(names, positions, sec=0, nanosec=0):
    from sensor_msgs.msg import JointState

    msg = JointState(name=list(names), position=[float(p) for p in positions])
    msg.header.stamp.sec, msg.header.stamp.nanosec = sec, nanosec
    return msg


def stamp_of(msg):
    return (msg.header.stamp.sec, msg.header.stamp.nanosec)


class NodeUnderTest:
    """Publishers, subscriptions and clients of one probe towards the node."""

    def __init__(self, probe, certify=True):
        from cdpr_accuracy_msgs.msg import PoseErrorBounds, RobotParameters, TensionRanges
        from cdpr_accuracy_msgs.srv import AnalyzePose
        from diagnostic_msgs.msg import DiagnosticArray
        from rcl_interfaces.srv import SetParameters
        from sensor_msgs.msg import JointState
        from visualization_msgs.msg import MarkerArray

        self.probe = probe
        self.certify = certify          # false: the estimate is the final result
        n = probe.node
        self.bounds = probe.collect(PoseErrorBounds, f'{NODE}/pose_error_bounds')
        self.tensions = probe.collect(TensionRanges, f'{NODE}/tension_ranges')
        self.markers = probe.collect(MarkerArray, f'{NODE}/markers')
        self.diag = probe.collect(DiagnosticArray, '/diagnostics')
        self.lengths_pub = n.create_publisher(JointState, '/cable_lengths', 100)
        self.params_pub = n.create_publisher(RobotParameters, '/robot_parameters',
                                             description_qos())
        self.analyze = n.create_client(AnalyzePose, f'{NODE}/analyze_pose')
        self.set_params = n.create_client(SetParameters, f'{NODE}/set_parameters')
        probe.wait_for_subscribers(self.lengths_pub, START)
        probe.wait_for_subscribers(self.params_pub, START)
        probe.wait_for(lambda: probe.node.count_publishers(self.bounds) > 0, START,
                       'the bounds publisher')
        #: samples of the handshake (counted by the node as received and invalid)
        self.handshakes = probe.handshake(self.lengths_pub, self.bounds)

    def results(self, stamp, status=None):
        out = [m for m in self.probe.messages(self.bounds) if stamp_of(m) == stamp]
        return [m for m in out if status is None or m.status == status]

    def send(self, msg):
        self.lengths_pub.publish(msg)

    def wait_result(self, stamp, final=None, timeout=RESULT):
        """The final bounds for a stamp (not the ESTIMATE when the node certifies)."""
        from cdpr_accuracy_msgs.msg import PoseErrorBounds

        final = self.certify if final is None else final

        def done():
            got = [m for m in self.results(stamp) if not final or
                   m.status != PoseErrorBounds.ESTIMATE]
            return got[-1] if got else None
        return self.probe.wait_for(done, timeout, f'a result for stamp {stamp}')

    def diagnostics_values(self):
        """The key-values of the node's statuses in its latest DiagnosticArray (the keys
        are distinct across them); the sample counters count the test's own samples
        (the handshake's subtracted)."""
        return without_handshake(merged_diagnostics(self.probe.messages(self.diag)),
                                 self.handshakes)

    def set_parameters(self, **values):
        from rcl_interfaces.msg import Parameter, ParameterType, ParameterValue
        from rcl_interfaces.srv import SetParameters

        params = []
        for name, v in values.items():
            pv = ParameterValue()
            if isinstance(v, bool):
                pv.type, pv.bool_value = ParameterType.PARAMETER_BOOL, v
            elif isinstance(v, int):
                pv.type, pv.integer_value = ParameterType.PARAMETER_INTEGER, v
            elif isinstance(v, float):
                pv.type, pv.double_value = ParameterType.PARAMETER_DOUBLE, v
            else:
                pv.type, pv.string_value = ParameterType.PARAMETER_STRING, v
            params.append(Parameter(name=name, value=pv))
        return self.probe.call(self.set_params, SetParameters.Request(parameters=params),
                               30.0).results


def description_qos(depth=1):
    """The QoS a robot_parameters publisher needs: reliable, transient local (latched)."""
    from rclpy.qos import DurabilityPolicy, QoSProfile, ReliabilityPolicy

    return QoSProfile(depth=depth, reliability=ReliabilityPolicy.RELIABLE,
                      durability=DurabilityPolicy.TRANSIENT_LOCAL)


PREFIX = NODE.strip('/') + ': '


def merged_diagnostics(arrays, prefix=PREFIX):
    """{key: value} of every status named ``<node>: ...`` in the latest array that has
    one."""
    for arr in reversed(arrays):
        mine = [s for s in arr.status if s.name.startswith(prefix)]
        if mine:
            return {kv.key: kv.value for s in mine for kv in s.values}
    return {}


def without_handshake(values, handshakes):
    """``values`` with the handshake samples taken out of the counters that count them."""
    out = dict(values)
    for key in ('samples_received', 'samples_invalid'):
        if key in out:
            out[key] = str(int(out[key]) - handshakes)
    return out


def started(start_node, probe, *params, args=()):
    node = start_node(*params, args=args)
    assert node.wait_for_output('started', START), node.output()
    return node, NodeUnderTest(probe, certify='certify:=false' not in params)


def assert_same_bounds(msg, rep):
    assert list(msg.dof_names) == rep.dof_names
    assert list(msg.lower) == rep.lower and list(msg.upper) == rep.upper
    assert list(msg.nominal_pose) == rep.nominal_pose
    assert msg.certified == rep.certified


def test_sample_gives_estimate_then_certified_result_equal_to_the_library(
        start_node, probe, library):
    from cdpr_accuracy_msgs.msg import PoseErrorBounds

    sc, lengths, rep, _ = library
    node, nut = started(start_node, probe)
    order = [2, 0, 3, 1]                               # names in another order
    names = [sc.robot.cable_names[i] for i in order]
    nut.send(joint_state(names, lengths[order], sec=123, nanosec=456))
    final = nut.wait_result((123, 456))
    est = nut.results((123, 456), PoseErrorBounds.ESTIMATE)
    assert len(est) == 1 and not est[0].certified
    # the estimate came first and is the step-1 extremum (inside the certified bounds)
    all_for_stamp = nut.results((123, 456))
    assert all_for_stamp.index(est[0]) < all_for_stamp.index(final)
    assert np.all(np.array(est[0].lower) >= np.array(final.lower))
    assert final.status == PoseErrorBounds.OK and final.certified
    assert_same_bounds(final, rep)
    assert final.alpha == 1e-5 and list(final.cable_names) == list(sc.robot.cable_names)
    np.testing.assert_array_equal(final.lengths, lengths)
    assert final.header.frame_id == 'world' and final.compute_time > 0
    codes = np.array(final.upper_codes).reshape(3, 4)
    assert codes.tolist() == rep.upper_codes
    # tensions for the same stamp, certified, equal to the library's
    ten = probe.wait_for(lambda: [m for m in probe.messages(nut.tensions)
                                  if stamp_of(m) == (123, 456) and m.certified],
                         RESULT, 'certified tensions')[-1]
    assert list(ten.winch_max) == rep.tensions.winch_max
    assert list(ten.platform_min) == rep.tensions.platform_min
    # markers: 4 sagging cables from A to B and the error box
    arr = probe.wait_for(lambda: [m for m in probe.messages(nut.markers)
                                  if m.markers and stamp_of(m.markers[0]) == (123, 456)],
                         30.0, 'markers')[-1]
    cables = [m for m in arr.markers if m.ns == 'cables']
    assert len(cables) == 4 and all(len(m.points) == 30 for m in cables)
    a0 = cables[0].points[0]
    assert (a0.x, a0.z) == pytest.approx((-1.0, 1.0), abs=1e-12)
    # the cable sags: its middle point lies below the straight chord A-B
    pa, pm, pb = cables[0].points[0], cables[0].points[15], cables[0].points[-1]
    chord_z = pa.z + (pb.z - pa.z) * (pm.x - pa.x) / (pb.x - pa.x)
    assert pm.z < chord_z - 1e-3
    box = [m for m in arr.markers if m.ns == 'error_box'][0]
    assert box.scale.x == pytest.approx(rep.upper[0] - rep.lower[0])
    assert box.pose.position.z == pytest.approx(
        rep.nominal_pose[1] + 0.5 * (rep.lower[1] + rep.upper[1]))
    # diagnostics count the sample
    probe.wait_for(lambda: nut.diagnostics_values().get('samples_analysed') == '1', 10.0,
                   'diagnostics with samples_analysed = 1')
    vals = nut.diagnostics_values()
    assert vals['samples_received'] == '1' and vals['samples_failed'] == '0'
    assert 'Traceback' not in node.output()


def analyze_request(**kw):
    from cdpr_accuracy_msgs.srv import AnalyzePose

    req = AnalyzePose.Request()
    for k, v in kw.items():
        setattr(req, k, v)
    return req


def test_service_with_lengths_and_with_a_target_pose(start_node, probe, library):
    from cdpr_accuracy_msgs.srv import AnalyzePose

    sc, lengths, rep, budget = library
    node, nut = started(start_node, probe)
    res = probe.call(nut.analyze, analyze_request(
        cable_names=list(sc.robot.cable_names)[::-1], lengths=lengths[::-1].tolist()))
    assert res.success, res.message
    assert_same_bounds(res.bounds, rep)
    assert res.tensions.certified and list(res.tensions.winch_min) == rep.tensions.winch_min
    # a target pose: IK with the scenario's resolution first (the published lengths)
    res = probe.call(nut.analyze, analyze_request(
        target_pose=[0.0, -0.2, 0.0], certify=AnalyzePose.Request.CERTIFY_YES))
    assert res.success and res.bounds.certified, res.message
    np.testing.assert_allclose(res.bounds.lengths, lengths, rtol=0, atol=1e-12)
    assert 'fixed_vertical_force' in res.bounds.redundancy_resolution
    assert np.allclose(res.bounds.upper, rep.upper, atol=1e-5)
    # step 1 only, a coarser alpha, an uncertainty override
    res = probe.call(nut.analyze, analyze_request(
        target_pose=[0.0, -0.2, 0.0], certify=AnalyzePose.Request.CERTIFY_NO, alpha=1e-3,
        override_uncertainty=True, young_modulus_lower=[4.5e6], young_modulus_upper=[5e6]))
    assert res.success and not res.bounds.certified
    assert res.bounds.status == res.bounds.ESTIMATE and res.bounds.alpha == 1e-3
    assert res.bounds.upper[0] < rep.upper[0]          # a narrower modulus range
    assert 'Traceback' not in node.output()


BAD_SAMPLES = [
    (['cable_1', 'cable_2', 'cable_3', 'cable_4'], [1.4, float("nan"), 1.2, 1.2],
     'not finite'),
    (['cable_1', 'cable_2', 'cable_3', 'cable_4'], [1.4, -1.4, 1.2, 1.2], 'must be positive'),
    (['cable_1', 'cable_2', 'cable_3', 'cable_9'], [1.4, 1.4, 1.2, 1.2],
     "missing cable length(s): cable_4 (the robot 'merlet2019_planar' has cable_1, cable_2, "
     "cable_3, cable_4; ignored joints: 'cable_9')"),
    (['cable_1', 'cable_2', 'cable_3'], [1.4, 1.4, 1.2], 'missing cable length'),
    (['cable_1', 'cable_2', 'cable_3', 'cable_4'], [1.4, 1.4, 1.2], '4 names but 3 positions'),
    (['cable_1', 'cable_1', 'cable_3', 'cable_4'], [1.4, 1.4, 1.2, 1.2], 'appears twice'),
    (['cable_1', 'cable_2', 'cable_3', 'cable_4'], [float('inf'), 1.4, 1.2, 1.2], 'not finite'),
]
# (Positive rest lengths always have a taut equilibrium in the elastic catenary model:
# too long cables sag and the platform hangs low; see test_bad_input.py. Unreachable,
# slack and vertical configurations come from target poses, below.)


def test_bad_input_fails_with_a_reason_and_the_node_keeps_answering(
        start_node, probe, library):
    from cdpr_accuracy_msgs.msg import PoseErrorBounds, RobotParameters

    sc, lengths, rep, _ = library
    node, nut = started(start_node, probe, 'certify:=false')
    for k, (names, pos, _text) in enumerate(BAD_SAMPLES):
        nut.send(joint_state(names, pos, sec=1000 + k))
    for k, (_names, _pos, text) in enumerate(BAD_SAMPLES):
        msg = nut.wait_result((1000 + k, 0))
        assert msg.status == PoseErrorBounds.FAILED and not msg.certified
        assert text in msg.message, (k, msg.message)
    # an invalid robot description is rejected and the old one stays
    bad = RobotParameters(name='bad', planar=True, gravity=9.81, platform_mass=-1.0,
                          cable_names=list(sc.robot.cable_names),
                          anchors=[-1.0, 1.0, 1.0, 1.0, 1.0, -1.0, -1.0, -1.0],
                          attachments=[-.25, -.25, .25, -.25, .25, .25, -.25, .25],
                          diameters=[0.006], linear_densities=[0.2219], young_moduli=[5e6])
    bad.header.stamp.sec = 2000
    nut.params_pub.publish(bad)
    msg = nut.wait_result((2000, 0))
    assert msg.status == PoseErrorBounds.FAILED and 'platform_mass' in msg.message
    short = RobotParameters(name='short', planar=True, gravity=9.81, platform_mass=1.0,
                            cable_names=list(sc.robot.cable_names), anchors=[0.0] * 3,
                            attachments=[0.0] * 8, diameters=[0.006],
                            linear_densities=[0.2219], young_moduli=[5e6])
    short.header.stamp.sec = 2001
    nut.params_pub.publish(short)
    assert 'anchors' in nut.wait_result((2001, 0)).message
    # service requests with bad input: success = false and a reason
    for req, text in ((analyze_request(target_pose=[0.0, -0.2]), 'need 3 values'),
                      (analyze_request(lengths=[1.4, 1.4, 1.2, 1.2], cable_names=['a', 'b', 'c',
                                                                                  'd']),
                       'unknown cable name'),
                      (analyze_request(target_pose=[0.0, -0.2, 0.0], alpha=float('nan')),
                       'alpha'),
                      (analyze_request(), 'give lengths'),
                      (analyze_request(target_pose=[0.0, -0.2, 0.0], override_uncertainty=True,
                                       young_modulus_lower=[6e6], young_modulus_upper=[5e6]),
                       'lower <= upper'),
                      (analyze_request(target_pose=[0.0, 5.0, 0.0]), 'no solution'),
                      (analyze_request(target_pose=[0.75, -0.2, 0.0]), 'vertical cable')):
        res = probe.call(nut.analyze, req)
        assert not res.success and text in res.message, (text, res.message)
        assert res.bounds.status == PoseErrorBounds.FAILED
    # the node still answers with the original description
    nut.send(joint_state(sc.robot.cable_names, lengths, sec=3000))
    ok = nut.wait_result((3000, 0))
    assert ok.status == PoseErrorBounds.ESTIMATE
    assert list(ok.lower) == rep_estimate_lower(library)
    probe.wait_for(lambda: nut.diagnostics_values().get('samples_analysed') == '1', 10.0,
                   'diagnostics counting the analysed sample')
    vals = nut.diagnostics_values()
    assert vals['samples_invalid'] == '7' and vals['samples_received'] == '8'
    vals = nut.diagnostics_values()
    assert vals['robot_parameters_rejected'] == '2'
    assert vals['samples_failed'] == '0' and vals['samples_analysed'] == '1'
    assert int(vals['service_failed']) == 7
    # per concern: the rejected descriptions stay reported (none accepted since), the
    # samples' warning was cleared by the good sample
    assert 'robot_parameters rejected' in vals['last_description_error']
    assert vals['last_sample_error'] == ''
    assert node.proc.poll() is None and 'Traceback' not in node.output()


def rep_estimate(library):
    from cdpr_accuracy.analysis import analyze

    sc, lengths, _, _ = library
    return analyze(sc.robot, sc.uncertainty, lengths=lengths, certify=False)


def rep_estimate_lower(library):
    return rep_estimate(library).lower


def rep_estimate_upper(library):
    return rep_estimate(library).upper


def test_parameter_changes_take_effect_and_bad_values_are_rejected(
        start_node, probe, library):
    sc, lengths, rep, _ = library
    node, nut = started(start_node, probe, 'certify:=false')
    res = nut.set_parameters(alpha=1e-4)
    assert res[0].successful
    nut.send(joint_state(sc.robot.cable_names, lengths, sec=10))
    assert nut.wait_result((10, 0)).alpha == 1e-4
    for kw, text in (({'alpha': -1.0}, ''), ({'queue_policy': 'bogus'}, 'queue_policy'),
                     ({'scenario_file': '/nonexistent/robot.yaml'}, 'cannot read'),
                     ({'frame_id': ''}, 'frame_id'),
                     ({'input_queue_depth': 5}, 'read at start')):
        res = nut.set_parameters(**kw)
        assert not res[0].successful and text in res[0].reason, (kw, res[0].reason)
    nut.send(joint_state(sc.robot.cable_names, lengths, sec=11))
    msg = nut.wait_result((11, 0))
    assert msg.alpha == 1e-4 and msg.header.frame_id == 'world'
    # a new scenario file (the stiff variant) at run time: the next sample uses it
    res = nut.set_parameters(scenario_file='config/merlet2019_planar_stiff.yaml', alpha=0.0)
    assert res[0].successful, res[0].reason
    nut.send(joint_state(sc.robot.cable_names, lengths, sec=12))
    msg = nut.wait_result((12, 0))
    from cdpr_accuracy.analysis import analyze
    from cdpr_accuracy.model.scenario import load_scenario

    stiff = load_scenario(REPO / 'config' / 'merlet2019_planar_stiff.yaml')
    want = analyze(stiff.robot, stiff.uncertainty, lengths=lengths, certify=False)
    assert msg.alpha == 1e-9 and list(msg.upper) == want.upper
    assert list(msg.upper) != rep_estimate_upper(library)
    assert 'Traceback' not in node.output()


def planar_description(r, **over) -> dict:
    """The fields of a RobotParameters message of the planar robot ``r`` (its
    geometry, 6 mm cables, E = 5e6 Pa), with ``over`` replacing or adding fields."""
    d = dict(planar=True, gravity=9.81, platform_mass=1.0, cable_names=list(r.cable_names),
             anchors=[v for a in r.anchors for v in (a[0], a[2])],
             attachments=[v for a in r.attachments for v in (a[0], a[2])],
             diameters=[0.006], linear_densities=[0.2219], young_moduli=[5e6], alpha=0.0)
    d.update(over)
    return d


def test_robot_parameters_replace_the_description(start_node, probe, library):
    from cdpr_accuracy_msgs.msg import RobotParameters

    from cdpr_accuracy.analysis import analyze
    from cdpr_accuracy.model.robot import UncertaintyModel

    sc, lengths, rep, budget = library
    node, nut = started(start_node, probe)
    r = sc.robot
    msg = RobotParameters(**planar_description(r, name='worn', young_modulus_lower=[4.5e6],
                                               young_modulus_upper=[5e6]))
    nut.params_pub.publish(msg)
    node.wait_for_output("robot description replaced", 20.0)
    nut.send(joint_state(r.cable_names, lengths, sec=20))
    got = nut.wait_result((20, 0))
    unc = UncertaintyModel(np.array([[4.5e6, 5e6]] * 4), np.zeros(4))
    want = analyze(r, unc, lengths=lengths, alpha=1e-5, budget=budget)
    assert got.certified and list(got.upper) == want.upper
    assert got.upper[0] < rep.upper[0]


def test_load_uncertainty_over_ros(start_node, probe, library):
    """A description with an uncertain mass and external force, then an AnalyzePose
    override with a moment: certified results equal the library's, and their
    parameter_names list the load parameters."""
    from cdpr_accuracy_msgs.msg import RobotParameters

    from cdpr_accuracy.analysis import analyze
    from cdpr_accuracy.messages import scenario_from_robot_parameters, uncertainty_override

    sc, lengths, rep, budget = library
    node, nut = started(start_node, probe)
    r = sc.robot
    fields = planar_description(r, name='loaded', mass_range=[0.9, 1.1],
                                external_force_lower=[-0.2, -0.5],
                                external_force_upper=[0.2, 0.0])
    nut.params_pub.publish(RobotParameters(**fields))
    node.wait_for_output("robot description replaced", 20.0)
    nut.send(joint_state(r.cable_names, lengths, sec=21))
    got = nut.wait_result((21, 0))
    want_sc = scenario_from_robot_parameters(RobotParameters(**fields), sc)
    want = analyze(want_sc.robot, want_sc.uncertainty, lengths=lengths, alpha=1e-5,
                   budget=budget)
    assert want.certified and got.certified
    assert list(got.parameter_names) == ['mass', 'Fx_ext', 'Fz_ext']
    assert list(got.upper) == want.upper and list(got.lower) == want.lower
    # the service override: the moment uncertain too, the mass certain
    req = analyze_request(lengths=list(lengths), override_uncertainty=True,
                          external_force_lower=[-0.2, -0.5], external_force_upper=[0.2, 0.0],
                          external_moment_lower=[-0.01], external_moment_upper=[0.01])
    res = probe.call(nut.analyze, req)
    assert res.success, res.message
    assert list(res.bounds.parameter_names) == ['Fx_ext', 'Fz_ext', 'My_ext']
    robot, unc = uncertainty_override(want_sc.robot, [], [], [], load=req)
    lib = analyze(robot, unc, lengths=lengths, alpha=1e-5, budget=budget)
    assert res.bounds.certified and list(res.bounds.upper) == lib.upper
    # a bad load field: a precise failure, and the node keeps its description
    bad = probe.call(nut.analyze, analyze_request(lengths=list(lengths),
                                                  override_uncertainty=True,
                                                  mass_range=[1.2, 1.1]))
    assert not bad.success and 'mass_range: lower bound 1.2 > upper bound 1.1' in bad.message
    nut.send(joint_state(r.cable_names, lengths, sec=22))
    again = nut.wait_result((22, 0))
    assert list(again.parameter_names) == ['mass', 'Fx_ext', 'Fz_ext']
    assert 'Traceback' not in node.output()


def test_service_does_not_block_samples_and_diagnostics(start_node, probe, library):
    """During a long certification (8 uncertain parameters) a sample still gets its
    estimate and /diagnostics keeps coming."""
    import time

    from cdpr_accuracy_msgs.msg import PoseErrorBounds

    sc, lengths, rep, _ = library
    node, nut = started(start_node, probe, 'max_time:=8.0', 'diagnostic_updater.period:=0.2')
    req = analyze_request(target_pose=[0.0, -0.2, 0.0], override_uncertainty=True,
                          young_modulus_lower=[4e6], young_modulus_upper=[5e6],
                          length_tolerances=[0.01])
    future = nut.analyze.call_async(req) if nut.analyze.wait_for_service(20.0) else None
    assert future is not None
    probe.wait_for(lambda: nut.diagnostics_values().get('service_calls') == '1', 20.0,
                   'the service call to start')
    t_call = time.monotonic()
    nut.send(joint_state(sc.robot.cable_names, lengths, sec=30))
    est = probe.wait_for(lambda: nut.results((30, 0), PoseErrorBounds.ESTIMATE), RESULT,
                         'the estimate during the service call')
    assert not future.done(), 'the service finished before the sample: not a concurrency test'
    assert est
    probe.wait_for(future.done, RESULT, 'the service response')
    t_done = time.monotonic()
    res = future.result()
    assert res.success and len(res.bounds.parameter_names) == 8
    # /diagnostics kept coming (every 0.2 s) while the service computed: at least half
    # of them, and two
    during = [t for t, _ in probe.timed(nut.diag) if t_call < t < t_done]
    assert len(during) >= max(2, int(0.5 * (t_done - t_call) / 0.2)), (len(during),
                                                                       t_done - t_call)
    assert 'Traceback' not in node.output()


def test_simulated_time_stamps(start_node, probe, library):
    from rosgraph_msgs.msg import Clock

    sc, lengths, rep, _ = library
    node, nut = started(start_node, probe, 'use_sim_time:=true', 'certify:=false')
    clock_pub = probe.node.create_publisher(Clock, '/clock', 10)
    probe.wait_for_subscribers(clock_pub, START)
    clock = Clock()
    clock.clock.sec = 5000
    for _ in range(5):
        clock_pub.publish(clock)
        time.sleep(0.05)
    nut.send(joint_state(sc.robot.cable_names, lengths, sec=4242, nanosec=7))
    assert stamp_of(nut.wait_result((4242, 7))) == (4242, 7)
    # A sample without a stamp gets the simulated time. /clock is volatile (and best
    # effort in the node's time source): a message sent before discovery completes in
    # both directions is lost, so the clock and the unstamped sample are re-sent until
    # the node has a simulated time; every result of an unstamped sample must carry
    # either no time yet (0) or the simulated one, never the wall clock.
    tries = []

    def stamped_by_clock():
        if not tries or time.monotonic() - tries[-1] > 0.5:
            clock_pub.publish(clock)
            nut.send(joint_state(sc.robot.cable_names, lengths))
            tries.append(time.monotonic())
        return [m for m in probe.messages(nut.bounds) if m.header.stamp.sec == 5000]

    msg = probe.wait_for(stamped_by_clock, RESULT, 'a /clock stamp')
    assert msg[-1].header.stamp.sec == 5000 and msg[-1].header.stamp.nanosec == 0
    others = {m.header.stamp.sec for m in probe.messages(nut.bounds)}
    assert others <= {0, 4242, 5000}, others


def test_the_node_reports_its_kernels_ready(start_node, probe):
    """The compiled kernels are loaded (or compiled) after start; diagnostics say when."""
    node, nut = started(start_node, probe)
    vals = probe.wait_for(lambda: (v := nut.diagnostics_values()).get('kernels') == 'ready'
                          and v, RESULT, 'kernels ready in the diagnostics')
    assert 0.0 < float(vals['kernels_warmup_time']) < RESULT
    probe.wait_for(lambda: 'ready: compiled kernels loaded in' in node.output(), START,
                   'the ready log line')


@pytest.mark.parametrize('param,text', [
    ('scenario_file:=/nonexistent/robot.yaml', 'cannot read scenario file'),
    ("scenario_file:=''", 'scenario_file is empty'),
    ('queue_policy:=lifo', 'queue_policy must be one of'),
    ('alpha:=-1.0', 'alpha'),
    ('scenario_file:=', 'invalid ROS arguments'),
])
def test_bad_parameters_at_start_exit_non_zero_with_the_reason(start_node, param, text):
    node = start_node(param)
    node.proc.wait(30)
    assert node.proc.returncode == (2 if text == 'invalid ROS arguments' else 1), \
        node.output()
    assert text in node.output() and 'Traceback' not in node.output()


def test_a_running_computation_keeps_its_snapshot_and_latest_wins(start_node, probe, library):
    """alpha changed while a sample computes: that result keeps the old alpha, the next
    sample has the new one. A burst while the worker is busy: every sample is analysed
    or counted as replaced."""
    sc, lengths, rep, _ = library
    node, nut = started(start_node, probe)
    nut.send(joint_state(sc.robot.cable_names, lengths, sec=40))
    probe.wait_for(lambda: nut.results((40, 0)), RESULT, 'the estimate of the first sample')
    assert nut.set_parameters(alpha=1e-4)[0].successful
    first = nut.wait_result((40, 0))
    assert first.alpha == 1e-5 and first.certified
    nut.send(joint_state(sc.robot.cable_names, lengths, sec=41))
    assert nut.wait_result((41, 0)).alpha == 1e-4
    for k in range(20):
        nut.send(joint_state(sc.robot.cable_names, lengths, sec=50, nanosec=k))
    last = nut.wait_result((50, 19))
    assert last.certified
    # a diagnostics message published after the last sample (an older one also says
    # idle: the burst can end within one diagnostics period)
    vals = probe.wait_for(lambda: (v := nut.diagnostics_values()).get('worker_state') == 'idle'
                          and v.get('queue_depth') == '0' and v.get('samples_received') == '22'
                          and v, RESULT, 'idle after all 22 samples')
    analysed, replaced = int(vals['samples_analysed']), int(vals['samples_replaced'])
    assert analysed + replaced == 22 and replaced >= 10
    finals = {stamp_of(m) for m in probe.messages(nut.bounds) if m.status == m.OK}
    assert len(finals) == analysed
