# safed::datasets — the simulated true systems, rollouts, dataset generation and reading.
add_library(safed_datasets
  systems.cc
  rollout.cc
  generate.cc
  dataset.cc
  from_log.cc
)
add_library(safed::datasets ALIAS safed_datasets)
target_include_directories(safed_datasets PUBLIC ${PROJECT_SOURCE_DIR})
target_link_libraries(safed_datasets PUBLIC safed::common safed::system safed::physics)
