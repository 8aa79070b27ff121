"""Launch the cdpr_accuracy node with a parameters file.

    ros2 launch cdpr_accuracy cdpr_accuracy.launch.py \\
        params_file:=/path/to/robot_node.yaml
"""

import os

from ament_index_python.packages import get_package_share_directory
from launch import LaunchDescription
from launch.actions import DeclareLaunchArgument
from launch.substitutions import LaunchConfiguration
from launch_ros.actions import Node


def generate_launch_description():
    default_params = os.path.join(
        get_package_share_directory('cdpr_accuracy'), 'config', 'merlet2019_planar_node.yaml')
    params_file = LaunchConfiguration('params_file')
    use_sim_time = LaunchConfiguration('use_sim_time')
    return LaunchDescription([
        DeclareLaunchArgument(
            'params_file', default_value=default_params,
            description='ROS parameters file of the cdpr_accuracy node'),
        DeclareLaunchArgument(
            'use_sim_time', default_value='false',
            description='Use /clock (e.g. when replaying a bag with ros2 bag play --clock)'),
        Node(
            package='cdpr_accuracy',
            executable='cdpr_accuracy_node',
            name='cdpr_accuracy',
            output='screen',
            emulate_tty=True,
            parameters=[params_file, {'use_sim_time': use_sim_time}],
        ),
    ])
