# safed::models — the learned-model runtime: safetensors, Eigen networks with exact
# Jacobians, dynamics / disturbance-bound / metric components, model bundles.
# Depends on common, system and physics (the known models); never on the simulators, Ceres or
# libtorch.
add_library(safed_models
  safetensors.cc
  mlp.cc
  network_kernel.cc
  components.cc
  planar_metric.cc
  gain.cc
  flat_outputs.cc
  thrust_vector.cc
  interval.cc
  bundle.cc
)
add_library(safed::models ALIAS safed_models)
set_target_properties(safed_models PROPERTIES EXPORT_NAME models)
target_link_libraries(safed_models PUBLIC safed::common safed::system safed::physics)
