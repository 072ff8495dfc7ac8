<?xml version="1.0"?>
<?xml-model href="http://download.ros.org/schema/package_format3.xsd" schematypens="http://www.w3.org/2001/XMLSchema"?>
<package format="3">
  <name>tf2_msgs</name>
  <version>0.36.4</version>
  <description>The tf2_msgs interfaces of ROS 2 Jazzy (geometry2 0.36.4), built into a venv
    that has the ROS 2 PyPI wheels, where no tf2_msgs wheel exists. Only for that venv: on a
    ROS 2 install the system's tf2_msgs is used (and colcon ignores this folder).</description>
  <maintainer email="gr-drl-ros@example.org">gr_drl_ros developers</maintainer>
  <license>BSD-3-Clause</license>

  <buildtool_depend>ament_cmake</buildtool_depend>
  <buildtool_depend>rosidl_default_generators</buildtool_depend>
  <depend>builtin_interfaces</depend>
  <depend>geometry_msgs</depend>
  <exec_depend>rosidl_default_runtime</exec_depend>
  <member_of_group>rosidl_interface_packages</member_of_group>

  <export>
    <build_type>ament_cmake</build_type>
  </export>
</package>
