"""A minimal rclpy client of the cdpr_accuracy node: publish cable lengths, read the
bounds, and ask the service how accurate a target pose will be.

    ros2 run cdpr_accuracy cdpr_accuracy_node --ros-args --params-file \\
        $(ros2 pkg prefix --share cdpr_accuracy)/config/merlet2019_planar_node.yaml &
    python3 examples/client.py [--node /cdpr_accuracy] [--timeout 60]

Exit status 0 when both answers came (and printed), 1 otherwise.
"""

import argparse
import sys
import time

import rclpy
from cdpr_accuracy_msgs.msg import PoseErrorBounds
from cdpr_accuracy_msgs.srv import AnalyzePose
from rclpy.qos import qos_profile_sensor_data
from sensor_msgs.msg import JointState

# rest lengths (m) of the published planar robot at its nominal pose
CABLES = ['cable_1', 'cable_2', 'cable_3', 'cable_4']
LENGTHS = [1.3947, 1.3947, 1.1537, 1.1537]


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument('--node', default='/cdpr_accuracy', help='the node (with namespace)')
    parser.add_argument('--timeout', type=float, default=60.0, help='seconds per answer')
    args = parser.parse_args()
    rclpy.init()
    node = rclpy.create_node('cdpr_accuracy_example_client')
    try:
        return run(node, args.node, args.timeout)
    finally:
        node.destroy_node()
        rclpy.try_shutdown()


def run(node, target: str, timeout: float) -> int:
    # 1. a sample on cable_lengths (sensor-data QoS, as drivers publish), its result on
    #    ~/pose_error_bounds: the step-1 estimate first, then the certified result
    results = []
    node.create_subscription(PoseErrorBounds, f'{target}/pose_error_bounds',
                             results.append, 10)
    pub = node.create_publisher(JointState, 'cable_lengths', qos_profile_sensor_data)
    msg = JointState(name=CABLES, position=LENGTHS)
    msg.header.stamp = node.get_clock().now().to_msg()
    deadline = time.monotonic() + timeout

    def final():
        return [r for r in results if r.header.stamp == msg.header.stamp
                and r.status != PoseErrorBounds.ESTIMATE]
    last_sent = 0.0
    while not final() and time.monotonic() < deadline:
        if time.monotonic() - last_sent > 1.0:   # best effort: repeat until answered
            pub.publish(msg)
            last_sent = time.monotonic()
        rclpy.spin_once(node, timeout_sec=0.05)
    if not final():
        print(f'no result on {target}/pose_error_bounds within {timeout} s', file=sys.stderr)
        return 1
    r = final()[-1]
    print(f'sample: certified={r.certified} status={r.status} {r.message}')
    for name, lo, hi in zip(r.dof_names, r.lower, r.upper):
        print(f'  {name:6s} [{lo:+.6f}, {hi:+.6f}]')

    # 2. the service: how accurate will this pose be? (IK first, then the analysis)
    client = node.create_client(AnalyzePose, f'{target}/analyze_pose')
    if not client.wait_for_service(timeout_sec=timeout):
        print(f'service {target}/analyze_pose not available', file=sys.stderr)
        return 1
    request = AnalyzePose.Request(target_pose=[0.0, -0.2, 0.0],
                                  certify=AnalyzePose.Request.CERTIFY_YES)
    future = client.call_async(request)
    rclpy.spin_until_future_complete(node, future, timeout_sec=timeout)
    response = future.result()
    if response is None:
        print('no response from the service', file=sys.stderr)
        return 1
    b = response.bounds
    print(f'pose (0, -0.2, 0): success={response.success} certified={b.certified} '
          f'{response.message}')
    for name, lo, hi in zip(b.dof_names, b.lower, b.upper):
        print(f'  {name:6s} [{lo:+.6f}, {hi:+.6f}]')
    return 0 if response.success else 1


if __name__ == '__main__':
    sys.exit(main())
