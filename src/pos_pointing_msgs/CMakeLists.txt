cmake_minimum_required(VERSION 3.8)
project(pos_pointing_msgs)

find_package(ament_cmake REQUIRED)
find_package(rosidl_default_generators REQUIRED)
find_package(std_msgs REQUIRED)
find_package(builtin_interfaces REQUIRED)

rosidl_generate_interfaces(${PROJECT_NAME}
  "msg/ReferenceChunk.msg"
  "msg/TiltMeasurement.msg"
  "msg/DriveCommand.msg"
  "msg/PlantTruth.msg"
  "msg/ControllerDiagnostics.msg"
  "msg/ExperimentStatus.msg"
  "msg/Event.msg"
  "msg/PlantSamples.msg"
  "msg/ControllerSamples.msg"
  DEPENDENCIES std_msgs builtin_interfaces
)

# No ament_lint_auto: the lint programs it runs are not part of the PyPI wheels,
# and these files hold no code.
ament_export_dependencies(rosidl_default_runtime)
ament_package()
