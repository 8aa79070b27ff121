"""The managed variant of the node (executable ``cdpr_accuracy_lifecycle_node``), for
bringups that drive their nodes through the lifecycle (nav2 style; see docs/ros.md,
"Managed node").

``configure`` validates the parameters and loads the robot description (a bad one
fails the transition with the reason in the log; the node stays unconfigured), creates
the publishers, the service and the action; ``activate`` subscribes to
``cable_lengths`` and ``robot_parameters`` and enables the result publishers;
``deactivate`` unsubscribes; ``cleanup`` and ``shutdown`` stop the workers and destroy
what ``configure`` made. The behaviour is that of the plain node
(:class:`~.core.AccuracyNodeMixin`).
"""

from __future__ import annotations

from typing import Any

from rclpy.lifecycle import LifecycleNode, LifecycleState, TransitionCallbackReturn

from .config import ConfigError
from .core import NODE_NAME, AccuracyNodeMixin, HelperHook
from .node import run

__all__ = ["CdprAccuracyLifecycleNode", "main"]


class CdprAccuracyLifecycleNode(AccuracyNodeMixin, LifecycleNode):
    """The node, unconfigured until its ``configure`` transition."""

    def __init__(self, helpers: HelperHook | None = None, **kwargs: Any) -> None:
        LifecycleNode.__init__(self, NODE_NAME, **kwargs)
        self.declare()
        self._hook = helpers
        self.get_logger().info('unconfigured (managed node): configure loads the robot '
                               'description, activate subscribes')

    def output_publisher(self, msg_type: Any, topic: str, depth: int) -> Any:
        """Result publishers that publish only while the node is active."""
        return self.create_lifecycle_publisher(msg_type, topic, depth)

    def on_configure(self, state: LifecycleState) -> TransitionCallbackReturn:
        """Validate, load the description and create all but the subscriptions."""
        try:
            self.configure(self._hook)
        except ConfigError as exc:
            self.get_logger().error(f'configure failed, the node stays unconfigured: {exc}')
            return TransitionCallbackReturn.FAILURE
        self.get_logger().info('configured: ' + self.started_text())
        return TransitionCallbackReturn.SUCCESS

    def on_activate(self, state: LifecycleState) -> TransitionCallbackReturn:
        """Subscribe and enable the result publishers."""
        self.activate()
        self.get_logger().info('active: subscribed to cable_lengths and robot_parameters')
        return super().on_activate(state)     # enables the lifecycle publishers

    def on_deactivate(self, state: LifecycleState) -> TransitionCallbackReturn:
        """Unsubscribe and disable the result publishers."""
        self.deactivate()
        self.get_logger().info('inactive: unsubscribed')
        return super().on_deactivate(state)

    def on_cleanup(self, state: LifecycleState) -> TransitionCallbackReturn:
        """Stop the workers and release what configure made."""
        self.close()
        self.release()
        self.get_logger().info('cleaned up: unconfigured')
        return TransitionCallbackReturn.SUCCESS

    def on_shutdown(self, state: LifecycleState) -> TransitionCallbackReturn:
        """As cleanup, from any state."""
        self.close()
        self.release()
        return TransitionCallbackReturn.SUCCESS


def main(args: list[str] | None = None, exit_process: bool = True) -> int:
    """Run the managed node until SIGINT / SIGTERM (statuses as the plain node's)."""
    return run(CdprAccuracyLifecycleNode, 'cdpr_accuracy_lifecycle_node', args, exit_process)


if __name__ == '__main__':
    raise SystemExit(main())
