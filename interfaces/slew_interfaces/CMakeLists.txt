cmake_minimum_required(VERSION 3.8)
project(slew_interfaces)

find_package(ament_cmake REQUIRED)
find_package(builtin_interfaces REQUIRED)
find_package(rosidl_default_generators REQUIRED)

rosidl_generate_interfaces(${PROJECT_NAME}
  "msg/Play.msg"
  "msg/PlaybackStatus.msg"
  "msg/Solution.msg"
  "srv/SolveCommand.srv"
  DEPENDENCIES builtin_interfaces
)

ament_export_dependencies(rosidl_default_runtime)
ament_package()
