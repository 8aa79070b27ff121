<?xml version="1.0"?>
<?xml-model href="http://download.ros.org/schema/package_format3.xsd" schematypens="http://www.w3.org/2001/XMLSchema"?>
<package format="3">
  <name>cdpr_accuracy_msgs</name>
  <version>0.1.0</version>
  <description>
    Messages and services of cdpr_accuracy: certified pose error bounds and cable
    tension ranges of sagging-cable parallel robots, the robot description
    that replaces the node's model at run time, and the workspace action.
  </description>
  <maintainer email="maintainer@example.com">cdpr_accuracy maintainers</maintainer>
  <license>Apache-2.0</license>

  <buildtool_depend>ament_cmake</buildtool_depend>
  <buildtool_depend>rosidl_default_generators</buildtool_depend>

  <depend>builtin_interfaces</depend>
  <depend>std_msgs</depend>
  <depend>action_msgs</depend>

  <exec_depend>rosidl_default_runtime</exec_depend>

  <member_of_group>rosidl_interface_packages</member_of_group>

  <export>
    <build_type>ament_cmake</build_type>
  </export>
</package>
