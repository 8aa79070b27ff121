"""The hidden helper nodes that host the node's service and action (docs/ros.md,
"Threading model"): one per role, in the node's namespace, named after the node so that
a renamed node (``-r __node:=X``) keeps exactly one node of its name.
"""

from __future__ import annotations

from typing import TYPE_CHECKING

import rclpy
from rclpy.node import Node

if TYPE_CHECKING:
    from .node import CdprAccuracyNode

__all__ = ["helper_node", "helper_node_name"]


def helper_node_name(host_name: str, role: str) -> str:
    """The helper node of ``role`` for the node ``host_name``: ``_<host_name>_<role>``
    (hidden, and distinct for every node name).
    """
    return f'_{host_name}_{role}'


def helper_node(host: CdprAccuracyNode, role: str) -> Node:
    """A hidden helper node of ``host`` in its namespace (:func:`helper_node_name`),
    without the global ROS arguments (a ``__node`` remap would give it the host's name)
    and without parameter services. The names of its service or action are resolved by
    the host, with the host's remappings.
    """
    return rclpy.create_node(
        helper_node_name(host.get_name(), role), namespace=host.get_namespace(),
        context=host.context, start_parameter_services=False, use_global_arguments=False)
