# safed::execute — closed-loop execution of plans on the true simulated systems with the CCM
# controller, behind the certificate gate. Lightweight: the controller, the
# planner's plan/scenario/propagation code, the gate, the true systems; never Ceres or libtorch.
add_library(safed_execute
  execute.cc
  certified.cc
)
add_library(safed::execute ALIAS safed_execute)
target_link_libraries(safed_execute PUBLIC safed::controller safed::planner safed::datasets safed::gate)

# `safed execute` (src/cli/execute_commands.cc), linked into the safed executable by
# src/cli/CMakeLists.txt.
add_library(safed_execute_cli STATIC ${PROJECT_SOURCE_DIR}/src/cli/execute_commands.cc)
add_library(safed::execute_cli ALIAS safed_execute_cli)
target_link_libraries(safed_execute_cli PUBLIC safed::execute CLI11::CLI11)
