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

# The ROS 2 wheels export their Python-generator targets with the include directory of
# the machine they were built on (/opt/python/cp311-cp311/include/python3.11), which does
# not exist here and makes cmake's generate step fail. Point them at this Python instead
# (same fix as msg_defs/grasp_interfaces/CMakeLists.txt).
find_package(Python3 REQUIRED COMPONENTS Interpreter Development)
foreach(dep geometry_msgs std_msgs builtin_interfaces service_msgs)
  if(TARGET ${dep}::${dep}__rosidl_generator_py)
    set_target_properties(${dep}::${dep}__rosidl_generator_py PROPERTIES
      INTERFACE_INCLUDE_DIRECTORIES "${Python3_INCLUDE_DIRS}")
  endif()
endforeach()

ament_export_dependencies(rosidl_default_runtime)
ament_package()
