cmake_minimum_required(VERSION 3.16)
project(control_msgs)

find_package(ament_cmake REQUIRED)
find_package(rosidl_default_generators REQUIRED)
find_package(action_msgs REQUIRED)

# Only what a gripper action needs; upstream's other messages and actions are left out.
rosidl_generate_interfaces(${PROJECT_NAME}
  "msg/GripperCommand.msg"
  "action/GripperCommand.action"
  DEPENDENCIES action_msgs
)

include(${CMAKE_CURRENT_SOURCE_DIR}/../wheel_python_includes.cmake)
fix_wheel_python_includes(action_msgs unique_identifier_msgs builtin_interfaces service_msgs)

ament_export_dependencies(rosidl_default_runtime)
ament_package()
