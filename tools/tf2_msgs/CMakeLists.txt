# tf2_msgs for a venv that holds the ROS 2 Jazzy PyPI wheels (tools/build_tf2_msgs.sh).
# The interface definitions under msg/, srv/ and action/ are upstream's (see README.md).
cmake_minimum_required(VERSION 3.16)
project(tf2_msgs)

find_package(ament_cmake REQUIRED)
find_package(rosidl_default_generators REQUIRED)
find_package(builtin_interfaces REQUIRED)
find_package(geometry_msgs REQUIRED)

set(TF2_MSGS_INTERFACES msg/TFMessage.msg msg/TF2Error.msg)
if(NOT TF2_MSGS_MESSAGES_ONLY)
  list(APPEND TF2_MSGS_INTERFACES srv/FrameGraph.srv action/LookupTransform.action)
endif()

rosidl_generate_interfaces(${PROJECT_NAME} ${TF2_MSGS_INTERFACES}
  DEPENDENCIES builtin_interfaces geometry_msgs)

ament_package()
