# safed::planner — SAFED RRT (paper Algorithm 1), its naive and unsafe baselines, scenarios,
# the plan file and the independent plan checker. Lightweight: Eigen, nanoflann, models,
# domain, the controller's tube code and the certificate gate; never Ceres or libtorch.
add_library(safed_planner
  plan.cc
  scenario.cc
  nearest.cc
  propagate.cc
  edge_validator.cc
  edge_tube.cc
  samplers.cc
  candidates.cc
  tube_precheck.cc
  rrt.cc
  admission.cc
  check.cc
)
add_library(safed::planner ALIAS safed_planner)
set_target_properties(safed_planner PROPERTIES EXPORT_NAME planner)
target_link_libraries(safed_planner
  PUBLIC safed::models safed::domain safed::controller safed::gate
  PRIVATE nanoflann::nanoflann)
