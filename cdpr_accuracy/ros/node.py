"""The `cdpr_accuracy` node (executable `cdpr_accuracy_node`).

For now it declares its parameters, logs that it started and spins; the
analysis pipeline is attached later. Only rclpy is imported at module import so
that the node starts fast; the numerical library is imported when it is needed.
"""

from rcl_interfaces.msg import ParameterDescriptor
import rclpy
from rclpy.executors import ExternalShutdownException, SingleThreadedExecutor
from rclpy.node import Node

NODE_NAME = 'cdpr_accuracy'


class CdprAccuracyNode(Node):
    """Analyses cable-length samples and publishes certified pose error bounds."""

    def __init__(self, **kwargs):
        super().__init__(NODE_NAME, **kwargs)
        self.declare_parameter(
            'scenario_file', '',
            ParameterDescriptor(description='YAML robot description (scenario) to load'))
        scenario_file = self.get_parameter('scenario_file').get_parameter_value().string_value
        self.get_logger().info(
            f"started (scenario_file: '{scenario_file or '<none>'}')")


def main(args=None):
    """Create the node and spin until SIGINT / SIGTERM or an external shutdown."""
    rclpy.init(args=args)
    node = None
    executor = SingleThreadedExecutor()
    try:
        node = CdprAccuracyNode()
        executor.add_node(node)
        executor.spin()
    except (KeyboardInterrupt, ExternalShutdownException):
        pass
    finally:
        executor.shutdown()
        if node is not None:
            node.destroy_node()
        rclpy.try_shutdown()
    return 0


if __name__ == '__main__':
    raise SystemExit(main())
