"""The managed (lifecycle) node over real DDS, started as `ros2 run cdpr_accuracy
cdpr_accuracy_lifecycle_node` would start it: configure loads and validates the
description, activate subscribes, deactivate unsubscribes, cleanup releases; a bad
description fails configure with the reason and the node stays unconfigured."""

import os
import sys

from test_node_analysis import NODE, START, joint_state, stamp_of

CABLES = ['cable_1', 'cable_2', 'cable_3', 'cable_4']
LENGTHS = [1.3947, 1.3947, 1.1537, 1.1537]


def lifecycle_executable():
    path = os.path.join(sys.prefix, 'lib', 'cdpr_accuracy', 'cdpr_accuracy_lifecycle_node')
    assert os.access(path, os.X_OK), f'{path} missing: run tools/bootstrap.sh'
    return path


class Managed:
    """Lifecycle services of the node under test, through the probe."""

    def __init__(self, probe):
        from lifecycle_msgs.srv import ChangeState, GetState

        self.probe = probe
        self.get = probe.node.create_client(GetState, f'{NODE}/get_state')
        self.change = probe.node.create_client(ChangeState, f'{NODE}/change_state')

    def state(self):
        from lifecycle_msgs.srv import GetState

        return self.probe.call(self.get, GetState.Request(), 20.0).current_state.label

    def transition(self, name):
        from lifecycle_msgs.msg import Transition
        from lifecycle_msgs.srv import ChangeState

        tid = getattr(Transition, f'TRANSITION_{name.upper()}')
        return self.probe.call(self.change, ChangeState.Request(
            transition=Transition(id=tid)), 120.0).success


def test_configure_activate_deactivate_cleanup(start_node, probe):
    from cdpr_accuracy_msgs.msg import PoseErrorBounds
    from cdpr_accuracy_msgs.srv import AnalyzePose
    from rclpy.qos import qos_profile_sensor_data
    from sensor_msgs.msg import JointState

    node = start_node('certify:=false', executable=lifecycle_executable())
    assert node.wait_for_output('unconfigured (managed node)', START), node.output()
    m = Managed(probe)
    assert m.state() == 'unconfigured'
    n = probe.node
    assert n.count_subscribers('/cable_lengths') == 0
    assert m.transition('configure'), node.output()
    assert m.state() == 'inactive' and 'configured: started' in node.output()
    # configured: the service answers, no subscription yet
    client = n.create_client(AnalyzePose, f'{NODE}/analyze_pose')
    res = probe.call(client, AnalyzePose.Request(
        cable_names=CABLES, lengths=LENGTHS, certify=AnalyzePose.Request.CERTIFY_NO), 60.0)
    assert res.success, res.message
    assert n.count_subscribers('/cable_lengths') == 0
    assert m.transition('activate') and m.state() == 'active'
    probe.wait_for(lambda: n.count_subscribers('/cable_lengths') == 1, 10.0,
                   'the subscription after activate')
    bounds = probe.collect(PoseErrorBounds, f'{NODE}/pose_error_bounds')
    pub = n.create_publisher(JointState, '/cable_lengths', qos_profile_sensor_data)

    def result():
        pub.publish(joint_state(CABLES, LENGTHS, sec=900))
        return [b for b in probe.messages(bounds) if stamp_of(b) == (900, 0)]
    (msg, *_) = probe.wait_for(result, 60.0, 'a result while active')
    assert msg.status == PoseErrorBounds.ESTIMATE, msg.message
    assert m.transition('deactivate') and m.state() == 'inactive'
    probe.wait_for(lambda: n.count_subscribers('/cable_lengths') == 0, 10.0,
                   'no subscription after deactivate')
    assert m.transition('cleanup') and m.state() == 'unconfigured'
    probe.wait_for(lambda: not client.service_is_ready(), 10.0,
                   'the service gone after cleanup')
    names = n.get_node_names_and_namespaces()
    assert not [x for x in names if x[0].startswith('_cdpr_accuracy_')], names
    # configured again from scratch
    assert m.transition('configure') and m.state() == 'inactive'
    assert node.proc.poll() is None
    assert node.stop() == 0, node.output()


def test_a_bad_description_fails_configure_and_stays_unconfigured(start_node, probe):
    node = start_node('scenario_file:=/nonexistent/robot.yaml',
                      executable=lifecycle_executable())
    assert node.wait_for_output('unconfigured (managed node)', START), node.output()
    m = Managed(probe)
    assert not m.transition('configure')
    assert m.state() == 'unconfigured'
    out = node.output()
    assert 'configure failed, the node stays unconfigured' in out
    assert '/nonexistent/robot.yaml' in out and 'Traceback' not in out
    assert node.proc.poll() is None
    assert node.stop() == 0, node.output()
