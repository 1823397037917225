# safed::system -- system descriptions (safed-system/1): what safed knows about a robot without
# a simulator. Depends on common and the gate's strict JSON reader only.
add_library(safed_system
  description.cc
)
add_library(safed::system ALIAS safed_system)
set_target_properties(safed_system PROPERTIES EXPORT_NAME system)
target_include_directories(safed_system PUBLIC $<BUILD_INTERFACE:${PROJECT_SOURCE_DIR}/src>)
target_link_libraries(safed_system
  PUBLIC safed::common
  PRIVATE safed::gate)
