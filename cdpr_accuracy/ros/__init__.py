"""ROS 2 front end of cdpr_accuracy: the node (the only place that imports rclpy);
see docs/ros.md.
"""
