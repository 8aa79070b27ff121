"""The node as ROS users expect it, over real DDS (node started as `ros2 run` starts it):
QoS of every endpoint, a latched robot description, renaming and namespaces, one
diagnostics status per concern that returns to OK, combined JointStates, markers that
are replaced and expire, and the platform frame's fallback without tf2_msgs.
"""

import importlib.util
import time

import pytest
from test_node_analysis import (
    NODE,
    START,
    description_qos,
    joint_state,
    merged_diagnostics,
    started,
)

CABLES = ['cable_1', 'cable_2', 'cable_3', 'cable_4']
LENGTHS = [1.3947, 1.3947, 1.1537, 1.1537]          # a taut state of the example robot


def qos_of(probe, topic, kind):
    """The QoS profiles of the node's endpoints on ``topic`` (kind: publishers or
    subscriptions), as the graph reports them."""
    info = (probe.node.get_publishers_info_by_topic if kind == 'publishers'
            else probe.node.get_subscriptions_info_by_topic)(topic)
    return [i.qos_profile for i in info if i.node_name == NODE.strip('/')]


def test_best_effort_and_reliable_publishers_both_reach_the_node(start_node, probe):
    from cdpr_accuracy_msgs.msg import PoseErrorBounds
    from rclpy.qos import (
        DurabilityPolicy,
        QoSProfile,
        ReliabilityPolicy,
        qos_profile_sensor_data,
    )
    from sensor_msgs.msg import JointState

    node, nut = started(start_node, probe, 'certify:=false')
    (sub,) = probe.wait_for(lambda: qos_of(probe, '/cable_lengths', 'subscriptions'), START,
                            'the cable_lengths subscription')
    assert sub.reliability == ReliabilityPolicy.BEST_EFFORT   # (DDS does not share depths)
    assert sub.durability == DurabilityPolicy.VOLATILE
    (desc,) = qos_of(probe, '/robot_parameters', 'subscriptions')
    assert desc.reliability == ReliabilityPolicy.RELIABLE
    assert desc.durability == DurabilityPolicy.TRANSIENT_LOCAL
    for topic in ('pose_error_bounds', 'tension_ranges', 'markers'):
        (pub,) = qos_of(probe, f'{NODE}/{topic}', 'publishers')
        assert (pub.reliability, pub.durability) == (ReliabilityPolicy.RELIABLE,
                                                     DurabilityPolicy.VOLATILE), topic
    sensor = probe.node.create_publisher(JointState, '/cable_lengths', qos_profile_sensor_data)
    reliable = probe.node.create_publisher(
        JointState, '/cable_lengths', QoSProfile(depth=10,
                                                 reliability=ReliabilityPolicy.RELIABLE))
    for k, pub in enumerate((sensor, reliable)):
        probe.wait_for_subscribers(pub, START)
        stamp = (500 + k, 0)
        # best effort may lose a sample on the way: send it until its result comes
        deadline = time.monotonic() + 60.0
        while not nut.results(stamp) and time.monotonic() < deadline:
            pub.publish(joint_state(CABLES, LENGTHS, sec=stamp[0]))
            time.sleep(0.5)
        msg = nut.wait_result(stamp, timeout=30.0)
        assert msg.status == PoseErrorBounds.ESTIMATE, msg.message
    assert 'incompatible' not in node.output().lower(), node.output()


def test_a_description_published_before_the_node_starts_is_used(start_node, probe):
    """robot_parameters is latched: a transient-local description published before the
    node exists replaces the YAML description at start; a volatile publisher cannot
    reach it, and the node says so in its log and its robot-description status."""
    from cdpr_accuracy_msgs.msg import RobotParameters
    from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus

    latched = probe.node.create_publisher(RobotParameters, '/robot_parameters',
                                          description_qos())
    msg = RobotParameters(name='latched_robot', planar=True, gravity=9.81, platform_mass=1.5,
                          cable_names=CABLES,
                          anchors=[-1.0, 1.0, 1.0, 1.0, 1.0, -1.0, -1.0, -1.0],
                          attachments=[-.25, -.25, .25, -.25, .25, .25, -.25, .25],
                          diameters=[0.006], linear_densities=[0.2219], young_moduli=[5e6],
                          young_modulus_lower=[4e6], young_modulus_upper=[5e6])
    latched.publish(msg)                               # nobody listens yet
    diag = probe.collect(DiagnosticArray, '/diagnostics')
    node = start_node('certify:=false', 'diagnostic_updater.period:=0.2')
    assert node.wait_for_output("robot description replaced by robot_parameters "
                                "('latched_robot'", START), node.output()

    def values():
        d = merged_diagnostics(probe.messages(diag))
        return d if d.get('robot') == 'latched_robot' else None
    d = probe.wait_for(values, START, 'the latched description in /diagnostics')
    assert d['description_version'] == '2' and d['description_source'] == 'robot_parameters'
    # a volatile publisher offers less than the subscription requests
    volatile = probe.node.create_publisher(RobotParameters, '/robot_parameters', 10)
    assert node.wait_for_output('incompatible QoS', START), node.output()
    assert volatile.get_subscription_count() == 0

    def description_status():
        for arr in reversed(probe.messages(diag)):
            for s in arr.status:
                if s.name == 'cdpr_accuracy: robot description':
                    return s
        return None
    status = probe.wait_for(
        lambda: (s := description_status()) is not None and s.level == DiagnosticStatus.WARN
        and s, 10.0, 'the robot description status at WARN')
    assert 'transient local' in status.message
    probe.node.destroy_publisher(volatile)


def test_renamed_node_in_a_namespace_is_one_node_with_everything_under_it(
        start_node, probe):
    """`-r __node:=acc -r __ns:=/robot1`: one node /robot1/acc (helpers are hidden
    and named after it), the parameter file's `/**:` applies, and every topic, the
    service and the action are under the new name."""
    from cdpr_accuracy_msgs.srv import AnalyzePose

    node = start_node('certify:=false', args=['-r', '__node:=acc', '-r', '__ns:=/robot1'])
    assert node.wait_for_output('started', START), node.output()   # scenario_file applied
    n = probe.node

    def graph():
        names = n.get_node_names_and_namespaces()
        return names if ('acc', '/robot1') in names else None
    names = probe.wait_for(graph, START, 'the renamed node in the graph')
    time.sleep(1.0)                                  # let every helper appear
    names = n.get_node_names_and_namespaces()
    assert names.count(('acc', '/robot1')) == 1, names
    assert not [x for x in names if x[0] in ('cdpr_accuracy', 'acc') and x != ('acc',
                                                                            '/robot1')]
    assert {('_acc_service', '/robot1'), ('_acc_workspace', '/robot1')} <= set(names), names
    topics = dict(n.get_topic_names_and_types())
    for topic in ('/robot1/acc/pose_error_bounds', '/robot1/acc/tension_ranges',
                  '/robot1/acc/markers'):
        assert topic in topics, sorted(topics)
    assert n.count_subscribers('/robot1/cable_lengths') == 1
    assert n.count_subscribers('/robot1/robot_parameters') == 1
    services = dict(n.get_service_names_and_types())
    assert '/robot1/acc/analyze_pose' in services
    assert '/robot1/acc/analyze_workspace/_action/send_goal' in services
    assert '/robot1/acc/set_parameters' in services
    assert not [s for s in services if s.startswith('/cdpr_accuracy/')], sorted(services)
    client = n.create_client(AnalyzePose, '/robot1/acc/analyze_pose')
    res = probe.call(client, AnalyzePose.Request(cable_names=CABLES, lengths=LENGTHS,
                                                 certify=AnalyzePose.Request.CERTIFY_NO),
                     60.0)
    assert res.success, res.message


def test_diagnostics_one_status_per_concern_and_back_to_ok(start_node, probe):
    from diagnostic_msgs.msg import DiagnosticStatus

    node, nut = started(start_node, probe, 'certify:=false', 'diagnostic_updater.period:=0.2')

    def statuses():
        for arr in reversed(probe.messages(nut.diag)):
            mine = {s.name: s for s in arr.status if s.name.startswith('cdpr_accuracy: ')}
            if mine:
                return mine
        return {}
    names = probe.wait_for(statuses, START, 'diagnostics')
    assert list(names) == ['cdpr_accuracy: samples', 'cdpr_accuracy: service',
                           'cdpr_accuracy: workspace action',
                           'cdpr_accuracy: robot description']
    nut.send(joint_state(CABLES, [1.4, float('nan'), 1.2, 1.2], sec=600))
    nut.wait_result((600, 0))
    probe.wait_for(lambda: (s := statuses()['cdpr_accuracy: samples']).level
                   == DiagnosticStatus.WARN and 'not finite' in s.message, 10.0,
                   'samples at WARN with the reason')
    others = statuses()
    assert all(s.level == DiagnosticStatus.OK for k, s in others.items()
               if k != 'cdpr_accuracy: samples')
    nut.send(joint_state(CABLES, LENGTHS, sec=601))
    nut.wait_result((601, 0))
    ok = probe.wait_for(lambda: (s := statuses()['cdpr_accuracy: samples']).level
                        == DiagnosticStatus.OK and s, 10.0, 'samples back to OK')
    v = {kv.key: kv.value for kv in ok.values}
    # the handshake's samples were rejected too (test_node_analysis.NodeUnderTest)
    assert int(v['samples_invalid']) == 1 + nut.handshakes
    assert int(v['samples_rejected_recent']) == 1 + nut.handshakes
    assert float(v['input_rate']) > 0 and v['last_sample_error'] == ''
    assert node.proc.poll() is None


def test_a_combined_joint_state_uses_the_cables_and_counts_the_rest(start_node, probe):
    from cdpr_accuracy_msgs.msg import PoseErrorBounds

    node, nut = started(start_node, probe, 'certify:=false')
    names = ['shoulder', *CABLES[::-1], 'gripper']
    nut.send(joint_state(names, [float('nan'), *LENGTHS[::-1], -3.0], sec=700))
    msg = nut.wait_result((700, 0))
    assert msg.status == PoseErrorBounds.ESTIMATE, msg.message
    assert list(msg.lengths) == pytest.approx(LENGTHS)
    nut.send(joint_state(['shoulder', *CABLES[:3]], [0.1, *LENGTHS[:3]], sec=701))
    msg = nut.wait_result((701, 0))
    assert msg.status == PoseErrorBounds.FAILED
    assert 'missing cable length(s): cable_4' in msg.message and "'shoulder'" in msg.message
    probe.wait_for(lambda: nut.diagnostics_values().get('samples_ignored_joints') == '2',
                   10.0, 'the two ignored joints of the sample used counted')


def test_markers_are_replaced_expire_and_show_a_failure(start_node, probe):
    from visualization_msgs.msg import Marker

    has_tf = importlib.util.find_spec('tf2_msgs') is not None
    if has_tf:
        from tf2_msgs.msg import TFMessage
        tf = probe.collect(TFMessage, '/tf')
    node, nut = started(start_node, probe, 'certify:=false', 'marker_lifetime:=3.5')
    nut.send(joint_state(CABLES, LENGTHS, sec=800))
    nut.wait_result((800, 0))
    def markers_of(sec):
        return [m for m in probe.messages(nut.markers) if m.markers
                and m.markers[0].header.stamp.sec == sec]
    first = probe.wait_for(lambda: markers_of(800), 10.0, 'the markers of the sample')[-1]
    assert first.markers[0].action == Marker.DELETEALL
    shown = first.markers[1:]
    assert {m.ns for m in shown} == {'cables', 'error_box', 'status'}
    assert all((m.lifetime.sec, m.lifetime.nanosec) == (3, 500_000_000) for m in shown)
    nut.send(joint_state(CABLES[:3], LENGTHS[:3], sec=801))
    nut.wait_result((801, 0))
    last = probe.wait_for(lambda: markers_of(801), 10.0, 'the failed markers')[-1]
    assert last.markers[0].action == Marker.DELETEALL
    (text,) = last.markers[1:]
    assert text.ns == 'status' and text.text.startswith('FAILED: cable_lengths: missing')
    if has_tf:                          # a Jazzy workstation: the nominal platform frame
        (t,) = probe.messages(tf)[0].transforms
        assert (t.header.frame_id, t.child_frame_id) == ('world', 'platform')
        assert t.header.stamp.sec == 800
    else:                               # the pip wheels: said once, the node goes on
        assert node.output().count('tf2_msgs is not installed') == 1, node.output()
