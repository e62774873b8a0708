cmake_minimum_required(VERSION 3.16)
project(prfi_interfaces)

find_package(ament_cmake REQUIRED)
find_package(rosidl_default_generators REQUIRED)
find_package(std_msgs REQUIRED)
find_package(geometry_msgs REQUIRED)
find_package(nav_msgs REQUIRED)
find_package(action_msgs REQUIRED)

rosidl_generate_interfaces(${PROJECT_NAME}
  "msg/Box.msg"
  "msg/GeoPoint.msg"
  "msg/Prism.msg"
  "msg/RadioProfile.msg"
  "msg/ChannelMap.msg"
  "msg/RelayPlan.msg"
  "msg/MissionStatus.msg"
  "msg/RelayState.msg"
  "srv/PlanRelays.srv"
  "srv/LoadScene.srv"
  "srv/SetAbsorption.srv"
  "srv/ExportMissions.srv"
  "action/RelayMission.action"
  DEPENDENCIES std_msgs geometry_msgs nav_msgs action_msgs
)

# The ROS 2 wheels on PyPI export CMake targets whose include directories name the Python
# and NumPy of the machine that built them. Point every such missing directory at this
# machine's Python and NumPy headers; with an apt install of ROS nothing is missing and
# nothing changes.
find_package(Python3 REQUIRED COMPONENTS Interpreter Development.Module NumPy)
get_property(_prfi_imported DIRECTORY PROPERTY IMPORTED_TARGETS)
foreach(_target IN LISTS _prfi_imported)
  get_target_property(_dirs ${_target} INTERFACE_INCLUDE_DIRECTORIES)
  if(NOT _dirs)
    continue()
  endif()
  set(_fixed "")
  foreach(_dir IN LISTS _dirs)
    if(NOT _dir MATCHES "^\\$<" AND NOT EXISTS "${_dir}")
      if(_dir MATCHES "numpy/.*include$")
        set(_dir "${Python3_NumPy_INCLUDE_DIRS}")
      elseif(_dir MATCHES "include/python3")
        set(_dir "${Python3_INCLUDE_DIRS}")
      endif()
    endif()
    list(APPEND _fixed "${_dir}")
  endforeach()
  set_target_properties(${_target} PROPERTIES INTERFACE_INCLUDE_DIRECTORIES "${_fixed}")
endforeach()

ament_export_dependencies(rosidl_default_runtime)
ament_package()
