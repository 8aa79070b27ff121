"""Launch the cdpr_accuracy node with a parameters file, optionally under a namespace
and a name of its own, and optionally RViz with the shipped configuration.

    ros2 launch cdpr_accuracy cdpr_accuracy.launch.py \\
        params_file:=/path/to/robot_node.yaml [namespace:=robot1] [node_name:=accuracy] \\
        [use_sim_time:=true] [rviz:=true]

The parameter files use the wildcard ``/**:``, so they apply under any name and namespace.
"""

import os

from ament_index_python.packages import get_package_share_directory
from launch import LaunchDescription
from launch.actions import DeclareLaunchArgument
from launch.conditions import IfCondition
from launch.substitutions import LaunchConfiguration
from launch_ros.actions import Node


def generate_launch_description():
    share = get_package_share_directory('cdpr_accuracy')
    default_params = os.path.join(share, 'config', 'merlet2019_planar_node.yaml')
    rviz_config = os.path.join(share, 'rviz', 'cdpr_accuracy.rviz')
    params_file = LaunchConfiguration('params_file')
    use_sim_time = LaunchConfiguration('use_sim_time')
    return LaunchDescription([
        DeclareLaunchArgument(
            'params_file', default_value=default_params,
            description='ROS parameters file of the cdpr_accuracy node'),
        DeclareLaunchArgument(
            'namespace', default_value='',
            description='namespace of the node (its topics, service and action follow)'),
        DeclareLaunchArgument(
            'node_name', default_value='cdpr_accuracy', description='name of the node'),
        DeclareLaunchArgument(
            'use_sim_time', default_value='false',
            description='Use /clock (e.g. when replaying a bag with ros2 bag play --clock)'),
        DeclareLaunchArgument(
            'rviz', default_value='false',
            description='also start RViz with the markers and the platform frame'),
        Node(
            package='cdpr_accuracy',
            executable='cdpr_accuracy_node',
            name=LaunchConfiguration('node_name'),
            namespace=LaunchConfiguration('namespace'),
            output='screen',
            emulate_tty=True,
            parameters=[params_file, {'use_sim_time': use_sim_time}],
        ),
        Node(
            package='rviz2', executable='rviz2', name='rviz2', output='screen',
            arguments=['-d', rviz_config],
            parameters=[{'use_sim_time': use_sim_time}],
            condition=IfCondition(LaunchConfiguration('rviz')),
        ),
    ])
