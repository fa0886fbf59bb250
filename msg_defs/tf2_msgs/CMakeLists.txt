cmake_minimum_required(VERSION 3.16)
project(tf2_msgs)

find_package(ament_cmake REQUIRED)
find_package(rosidl_default_generators REQUIRED)
find_package(geometry_msgs REQUIRED)

# Only the message of /tf and /tf_static; upstream's actions and services are left out.
rosidl_generate_interfaces(${PROJECT_NAME}
  "msg/TFMessage.msg"
  DEPENDENCIES geometry_msgs
)

include(${CMAKE_CURRENT_SOURCE_DIR}/../wheel_python_includes.cmake)
fix_wheel_python_includes(geometry_msgs std_msgs builtin_interfaces service_msgs)

ament_export_dependencies(rosidl_default_runtime)
ament_package()
