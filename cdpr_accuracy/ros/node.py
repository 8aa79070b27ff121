"""The `cdpr_accuracy` node (executable `cdpr_accuracy_node`).

For now it declares its parameters, logs that it started and spins; the
analysis pipeline is attached later. Only rclpy is imported at module import so
that the node starts fast; the numerical library is imported when it is needed.
"""

import os
import sys

from ament_index_python.packages import get_package_share_directory, PackageNotFoundError
from rcl_interfaces.msg import ParameterDescriptor
import rclpy
from rclpy.executors import ExternalShutdownException, SingleThreadedExecutor
from rclpy.node import Node

NODE_NAME = 'cdpr_accuracy'
PACKAGE_NAME = 'cdpr_accuracy'


def package_share_directory():
    """Return share/cdpr_accuracy of the install (ament index, else this interpreter's prefix)."""
    try:
        return get_package_share_directory(PACKAGE_NAME)
    except (PackageNotFoundError, OSError, ValueError, LookupError):
        # Outside a sourced workspace (the pip venv of tools/bootstrap.sh) the
        # ament index is not on AMENT_PREFIX_PATH; the venv prefix has the layout.
        return os.path.join(sys.prefix, 'share', PACKAGE_NAME)


def resolve_scenario_file(value):
    """Absolute paths stay; a relative path is taken relative to the package share directory."""
    if not value or os.path.isabs(value):
        return value
    return os.path.join(package_share_directory(), value)


class CdprAccuracyNode(Node):
    """Analyses cable-length samples and publishes certified pose error bounds."""

    def __init__(self, **kwargs):
        super().__init__(NODE_NAME, **kwargs)
        self.declare_parameter(
            'scenario_file', '',
            ParameterDescriptor(description=(
                'YAML robot description (scenario); a relative path is resolved '
                'against share/cdpr_accuracy, e.g. config/merlet2019_planar.yaml')))
        value = self.get_parameter('scenario_file').get_parameter_value().string_value
        scenario_file = resolve_scenario_file(value)
        if scenario_file and not os.path.isfile(scenario_file):
            self.get_logger().warning(f"scenario_file '{scenario_file}' does not exist")
        self.get_logger().info(f"started (scenario_file: '{scenario_file or '<none>'}')")


def main(args=None):
    """Create the node and spin until SIGINT / SIGTERM or an external shutdown."""
    rclpy.init(args=args)
    node = None
    executor = SingleThreadedExecutor()
    try:
        node = CdprAccuracyNode()
        executor.add_node(node)
        # spin_once with a timeout instead of spin(): a SIGINT/SIGTERM whose shutdown
        # lands between the executor's context check and its wait would otherwise
        # leave spin() waiting forever (seen with rclpy 7.1.6); polling the context
        # every 0.1 s bounds the exit time.
        while rclpy.ok():
            executor.spin_once(timeout_sec=0.1)
    except (KeyboardInterrupt, ExternalShutdownException):
        pass
    except Exception:
        # A SIGINT/SIGTERM that shuts the context down while the executor is still
        # setting up its wait set surfaces as an RCLError ("context is not valid"):
        # that is a clean shutdown too. Anything else while ROS is up is a real error.
        if rclpy.ok():
            raise
    finally:
        executor.shutdown()
        if node is not None:
            node.destroy_node()
        rclpy.try_shutdown()
    return 0


if __name__ == '__main__':
    raise SystemExit(main())
