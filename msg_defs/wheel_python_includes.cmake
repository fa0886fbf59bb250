# The ROS 2 wheels export their Python-generator targets with the include directory of the
# machine they were built on (/opt/python/cp311-cp311/include/python3.11), which does not
# exist here and makes cmake's generate step fail. Point them at this Python instead.
# Call after rosidl_generate_interfaces(), with the interface packages depended on.
function(fix_wheel_python_includes)
  find_package(Python3 REQUIRED COMPONENTS Interpreter Development)
  foreach(dep ${ARGN})
    if(TARGET ${dep}::${dep}__rosidl_generator_py)
      set_target_properties(${dep}::${dep}__rosidl_generator_py PROPERTIES
        INTERFACE_INCLUDE_DIRECTORIES "${Python3_INCLUDE_DIRS}")
    endif()
  endforeach()
endfunction()
