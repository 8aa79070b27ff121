<?xml version="1.0"?>
<?xml-model href="http://download.ros.org/schema/package_format3.xsd" schematypens="http://www.w3.org/2001/XMLSchema"?>
<package format="3">
  <name>cdpr_accuracy</name>
  <version>0.1.0</version>
  <description>
    Certified pose accuracy and cable tension ranges of cable-driven parallel
    robots with sagging cables: library, command line tool and ROS 2 node.
  </description>
  <maintainer email="maintainer@example.com">cdpr_accuracy maintainers</maintainer>
  <license>Apache-2.0</license>

  <!-- ROS packages the node, the launch file and the replay import
       (checked against the imports by test/unit/test_package_manifest.py) -->
  <depend>rclpy</depend>
  <depend>std_msgs</depend>
  <depend>sensor_msgs</depend>
  <depend>geometry_msgs</depend>
  <depend>diagnostic_msgs</depend>
  <depend>visualization_msgs</depend>
  <depend>builtin_interfaces</depend>
  <depend>rcl_interfaces</depend>
  <depend>cdpr_accuracy_msgs</depend>
  <exec_depend>ament_index_python</exec_depend>
  <exec_depend>launch</exec_depend>
  <exec_depend>launch_ros</exec_depend>
  <!-- the managed node's lifecycle services (rclpy.lifecycle) -->
  <exec_depend>lifecycle_msgs</exec_depend>
  <!-- the platform frame on /tf (the node runs without it and says so) -->
  <exec_depend>tf2_msgs</exec_depend>
  <!-- ros2 launch ... rviz:=true -->
  <exec_depend>rviz2</exec_depend>

  <!-- Python run-time dependencies (rosdep keys) -->
  <exec_depend>python3-numpy</exec_depend>
  <exec_depend>python3-scipy</exec_depend>
  <exec_depend>python3-numba</exec_depend>
  <exec_depend>python3-yaml</exec_depend>
  <exec_depend>python3-matplotlib</exec_depend>
  <exec_depend>python3-tqdm</exec_depend>
  <exec_depend>python3-rosbags</exec_depend>

  <test_depend>python3-pytest</test_depend>

  <export>
    <build_type>ament_python</build_type>
  </export>
</package>
