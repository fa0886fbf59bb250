cmake_minimum_required(VERSION 3.16)
project(grasp_interfaces)

find_package(ament_cmake REQUIRED)
find_package(rosidl_default_generators REQUIRED)
find_package(geometry_msgs REQUIRED)
find_package(std_msgs REQUIRED)
find_package(action_msgs REQUIRED)

rosidl_generate_interfaces(${PROJECT_NAME}
  "msg/GraspCandidate.msg"
  "msg/BestGrasp.msg"
  "msg/SimObject.msg"
  "msg/SimObjects.msg"
  "msg/RunEvent.msg"
  "srv/ResetScene.srv"
  "srv/RemoveObject.srv"
  "action/Pick.action"
  DEPENDENCIES geometry_msgs std_msgs action_msgs
)

include(${CMAKE_CURRENT_SOURCE_DIR}/../wheel_python_includes.cmake)
fix_wheel_python_includes(geometry_msgs std_msgs builtin_interfaces service_msgs
                          action_msgs unique_identifier_msgs)

ament_export_dependencies(rosidl_default_runtime)
ament_package()
