# safed::experiment — the paper's experiments: fresh validation data, certification,
# planning with SAFED RRT and its baselines, execution on the true systems, results and the
# HTML report. No libtorch.
add_library(safed_experiment experiment.cc toy1d_figure.cc)
add_library(safed::experiment ALIAS safed_experiment)
target_compile_definitions(safed_experiment PRIVATE SAFED_VERSION="${PROJECT_VERSION}")
target_link_libraries(safed_experiment
  PUBLIC safed::execute safed::planner safed::certify safed::certificate_issue safed::reports
         safed::datasets)
