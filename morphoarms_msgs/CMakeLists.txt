cmake_minimum_required(VERSION 3.16)
project(morphoarms_msgs)

find_package(ament_cmake REQUIRED)
find_package(rosidl_default_generators REQUIRED)
find_package(std_msgs REQUIRED)
find_package(geometry_msgs REQUIRED)
find_package(action_msgs REQUIRED)

# The ros-jazzy-* PyPI wheels were built with Python at /opt/python/cp311-cp311 and
# their exported *__rosidl_generator_py targets still name that include path. Point any
# such imported target at this interpreter's Python and NumPy headers. On an apt ROS
# install no target mentions /opt/python/, so this does nothing there.
find_package(Python3 REQUIRED COMPONENTS Interpreter Development NumPy)
get_property(_imported DIRECTORY PROPERTY IMPORTED_TARGETS)
foreach(_target IN LISTS _imported)
  get_target_property(_incs ${_target} INTERFACE_INCLUDE_DIRECTORIES)
  if(_incs AND "${_incs}" MATCHES "/opt/python/")
    set_target_properties(${_target} PROPERTIES
      INTERFACE_INCLUDE_DIRECTORIES "${Python3_INCLUDE_DIRS};${Python3_NumPy_INCLUDE_DIRS}")
  endif()
endforeach()

rosidl_generate_interfaces(${PROJECT_NAME}
  "msg/GestureCommand.msg"
  "msg/GaitStatus.msg"
  "msg/BridgeStatus.msg"
  "msg/HandState.msg"
  "srv/SetMode.srv"
  "srv/CalibrateNeutral.srv"
  "action/Execute.action"
  DEPENDENCIES std_msgs geometry_msgs
)

ament_export_dependencies(rosidl_default_runtime)
ament_package()
