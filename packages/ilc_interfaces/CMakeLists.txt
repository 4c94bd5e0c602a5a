cmake_minimum_required(VERSION 3.16)
project(ilc_interfaces NONE)

# C for the generated type support, C++ for the C++ one; Python for the rclpy bindings.
enable_language(C CXX)
if(NOT CMAKE_CXX_STANDARD)
  set(CMAKE_CXX_STANDARD 17)
endif()

# ROS 2 may come from a Python venv (the Jazzy PyPI wheels) named by AMENT_PREFIX_PATH rather
# than from a sourced /opt/ros: search those prefixes too, and by default build the Python bindings
# for the interpreter of the first prefix that has one (the venv's, whose rclpy loads them).
string(REPLACE ":" ";" _ilc_ament_prefixes "$ENV{AMENT_PREFIX_PATH}")
list(APPEND CMAKE_PREFIX_PATH ${_ilc_ament_prefixes})
if(NOT Python3_EXECUTABLE)
  foreach(_ilc_prefix ${_ilc_ament_prefixes})
    if(EXISTS "${_ilc_prefix}/bin/python3" AND EXISTS "${_ilc_prefix}/share/rclpy")
      set(Python3_EXECUTABLE "${_ilc_prefix}/bin/python3" CACHE FILEPATH "Python of the ROS 2 prefix")
      break()
    endif()
  endforeach()
endif()

find_package(ament_cmake REQUIRED)
find_package(rosidl_default_generators REQUIRED)
find_package(std_msgs REQUIRED)
find_package(Python3 REQUIRED COMPONENTS Interpreter Development NumPy)

# The Jazzy PyPI wheels export their Python bindings' targets with the include directories of the
# machine that built them (/opt/python/cp311-cp311/...). Point every such imported target at this
# interpreter's headers and NumPy's, or CMake's generate step fails on the missing paths.
set(_ilc_python_includes ${Python3_INCLUDE_DIRS} ${Python3_NumPy_INCLUDE_DIRS})
foreach(_ilc_dep std_msgs builtin_interfaces service_msgs type_description_interfaces)
  set(_ilc_target ${_ilc_dep}::${_ilc_dep}__rosidl_generator_py)
  if(TARGET ${_ilc_target})
    get_target_property(_ilc_dirs ${_ilc_target} INTERFACE_INCLUDE_DIRECTORIES)
    if(_ilc_dirs)
      list(FILTER _ilc_dirs EXCLUDE REGEX "^/opt/python/")
      list(APPEND _ilc_dirs ${_ilc_python_includes})
      list(REMOVE_DUPLICATES _ilc_dirs)
      set_target_properties(${_ilc_target} PROPERTIES INTERFACE_INCLUDE_DIRECTORIES
        "${_ilc_dirs}")
    endif()
  endif()
endforeach()

rosidl_generate_interfaces(${PROJECT_NAME}
  "msg/ModelCorrection.msg"
  DEPENDENCIES std_msgs
)

ament_export_dependencies(rosidl_default_runtime)
ament_package()
