"""The real node starts, joins the ROS graph, and exits cleanly on SIGINT / SIGTERM;
the generated cdpr_accuracy_msgs types work through rclpy."""

import signal
import time

import pytest

pytestmark = pytest.mark.ros

NODE_NAME = 'cdpr_accuracy'
START_TIMEOUT = 30.0  # s; import + first node is 0.5-1 s, discovery adds a little


def wait_for_node_in_graph(probe, node_process, timeout=START_TIMEOUT):
    deadline = time.monotonic() + timeout
    while time.monotonic() < deadline:
        if (NODE_NAME, '/') in probe.get_node_names_and_namespaces():
            return True
        assert node_process.proc.poll() is None, (
            f'node exited with {node_process.proc.returncode}:\n{node_process.output()}')
        time.sleep(0.05)
    return False


def test_node_joins_graph_and_exits_on_sigint(ros_context, node_process):
    import rclpy

    probe = rclpy.create_node('cdpr_accuracy_smoke_probe', context=ros_context)
    try:
        assert wait_for_node_in_graph(probe, node_process), (
            f'{NODE_NAME} not in the graph after {START_TIMEOUT} s:\n{node_process.output()}')
    finally:
        probe.destroy_node()
    assert node_process.wait_for_output('started', timeout=5.0), node_process.output()
    assert 'does not exist' not in node_process.output()  # scenario_file resolved to share/

    start = time.monotonic()
    assert node_process.stop(signal.SIGINT) == 0, node_process.output()
    assert time.monotonic() - start < 5.0
    assert 'Traceback' not in node_process.output()


def test_node_exits_on_sigterm(node_process):
    assert node_process.wait_for_output('started', timeout=START_TIMEOUT), node_process.output()
    assert node_process.stop(signal.SIGTERM) == 0, node_process.output()
    assert 'Traceback' not in node_process.output()


def test_message_constants():
    from cdpr_accuracy_msgs.msg import PoseErrorBounds, TensionRanges
    from cdpr_accuracy_msgs.srv import AnalyzePose

    for msg in (PoseErrorBounds, TensionRanges):
        assert (msg.OK, msg.ESTIMATE, msg.NOT_CERTIFIED, msg.FAILED) == (0, 1, 2, 3)
    request = AnalyzePose.Request
    assert (request.CERTIFY_DEFAULT, request.CERTIFY_YES, request.CERTIFY_NO) == (0, 1, 2)


def sample_messages():
    from cdpr_accuracy_msgs.msg import PoseErrorBounds, RobotParameters, TensionRanges
    from cdpr_accuracy_msgs.srv import AnalyzePose

    bounds = PoseErrorBounds(
        dof_names=['x', 'z', 'theta'], nominal_pose=[0.1, 0.2, 0.03],
        lower=[-1e-3, -2e-3, -1e-4], upper=[1e-3, 2e-3, 1e-4],
        parameter_names=['E_1', 'E_2'], lower_codes=[1, -1, -1, 1, 1, 1],
        upper_codes=[-1, 1, 1, -1, -1, -1], certified=True, alpha=1e-5,
        status=PoseErrorBounds.OK, message='', compute_time=0.25,
        redundancy_resolution='min_norm', lengths=[1.5, 1.6], cable_names=['c1', 'c2'])
    bounds.header.frame_id = 'world'
    bounds.header.stamp.sec = 12
    bounds.header.stamp.nanosec = 345
    tensions = TensionRanges(
        cable_names=['c1', 'c2'], winch_nominal=[10.0, 11.0], winch_min=[9.0, 10.0],
        winch_max=[11.0, 12.0], platform_nominal=[9.5, 10.5], platform_min=[8.5, 9.5],
        platform_max=[10.5, 11.5], certified=False, status=TensionRanges.ESTIMATE,
        message='estimate')
    robot = RobotParameters(
        name='test', planar=True, gravity=9.81, platform_mass=2.0, cable_names=['c1', 'c2'],
        anchors=[0.0, 1.0, 2.0, 1.0], attachments=[-0.1, 0.0, 0.1, 0.0],
        diameters=[1e-3, 1e-3], linear_densities=[0.01, 0.01], young_moduli=[1e11, 1e11],
        young_modulus_lower=[9e10, 9e10], young_modulus_upper=[1.1e11, 1.1e11],
        length_tolerances=[1e-4, 1e-4], alpha=1e-5)
    request = AnalyzePose.Request(
        cable_names=['c1', 'c2'], lengths=[1.5, 1.6], target_pose=[],
        override_uncertainty=True, young_modulus_lower=[9e10], young_modulus_upper=[1.1e11],
        length_tolerances=[], alpha=0.0, certify=AnalyzePose.Request.CERTIFY_YES)
    response = AnalyzePose.Response(success=True, message='ok', bounds=bounds, tensions=tensions)
    return [bounds, tensions, robot, request, response]


@pytest.mark.parametrize('index', range(5))
def test_messages_round_trip_through_rclpy_serialization(index):
    from rclpy.serialization import deserialize_message, serialize_message

    message = sample_messages()[index]
    data = serialize_message(message)
    assert deserialize_message(data, type(message)) == message


def test_custom_type_publish_subscribe_in_process(ros_context):
    import rclpy
    from cdpr_accuracy_msgs.msg import PoseErrorBounds
    from rclpy.executors import SingleThreadedExecutor

    node = rclpy.create_node('cdpr_accuracy_pubsub_probe', context=ros_context)
    executor = SingleThreadedExecutor(context=ros_context)
    executor.add_node(node)
    received = []
    try:
        node.create_subscription(PoseErrorBounds, 'probe_bounds', received.append, 10)
        publisher = node.create_publisher(PoseErrorBounds, 'probe_bounds', 10)
        sent = sample_messages()[0]
        deadline = time.monotonic() + 10.0
        while not received and time.monotonic() < deadline:
            publisher.publish(sent)
            executor.spin_once(timeout_sec=0.1)
        assert received and received[0] == sent
    finally:
        executor.shutdown()
        node.destroy_node()
