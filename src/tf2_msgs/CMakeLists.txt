cmake_minimum_required(VERSION 3.8)
project(tf2_msgs)

# tf2_msgs/msg/TFMessage only, with the definition of ROS 2 Jazzy's tf2_msgs (same type hash):
# the wheels have no tf2_msgs, and /tf is published live by the graph's robot state publisher.
find_package(ament_cmake REQUIRED)
find_package(rosidl_default_generators REQUIRED)
find_package(geometry_msgs REQUIRED)

# The wheels' exported Python targets name the include directory of the interpreter they
# were built with (/opt/python/... on the build farm): point them at this one's.
find_package(Python3 REQUIRED COMPONENTS Interpreter Development)
foreach(dep geometry_msgs std_msgs builtin_interfaces)
  set(target ${dep}::${dep}__rosidl_generator_py)
  if(TARGET ${target})
    get_target_property(dirs ${target} INTERFACE_INCLUDE_DIRECTORIES)
    if(dirs)
      list(FILTER dirs EXCLUDE REGEX "^/opt/python/")
    else()
      set(dirs "")
    endif()
    list(APPEND dirs ${Python3_INCLUDE_DIRS})
    set_target_properties(${target} PROPERTIES INTERFACE_INCLUDE_DIRECTORIES "${dirs}")
  endif()
endforeach()

rosidl_generate_interfaces(${PROJECT_NAME}
  "msg/TFMessage.msg"
  DEPENDENCIES geometry_msgs
)

ament_export_dependencies(rosidl_default_runtime)
ament_package()
