# safed::models — the learned-model runtime: safetensors, Eigen networks with exact
# Jacobians, dynamics / disturbance-bound / metric components, model bundles.
# Depends on common and datasets (quad10d's known nominal model); never on Ceres or libtorch.
add_library(safed_models
  safetensors.cc
  mlp.cc
  components.cc
  planar_metric.cc
  gain.cc
  flat_outputs.cc
  thrust_vector.cc
  interval.cc
  bundle.cc
)
add_library(safed::models ALIAS safed_models)
target_link_libraries(safed_models PUBLIC safed::common safed::system safed::datasets)
