# safed::system -- system descriptions (safed-system/1): what safed knows about a robot without
# a simulator. Depends on common and the gate's strict JSON reader only.
add_library(safed_system
  description.cc
)
add_library(safed::system ALIAS safed_system)
target_include_directories(safed_system PUBLIC ${PROJECT_SOURCE_DIR}/src)
target_link_libraries(safed_system
  PUBLIC safed::common
  PRIVATE safed::gate)
