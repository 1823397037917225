# Benchmarks (Google Benchmark). Not run by ctest; see docs/benchmarks.md.
add_executable(bench_csv bench_csv.cc)
target_link_libraries(bench_csv PRIVATE safed::datasets benchmark::benchmark)

add_executable(bench_models bench_models.cc)
target_link_libraries(bench_models PRIVATE safed::models benchmark::benchmark)
if(SAFED_WITH_TORCH)
  target_compile_definitions(bench_models PRIVATE SAFED_WITH_TORCH)
  target_link_libraries(bench_models PRIVATE ${TORCH_LIBRARIES})
endif()

# EVT engine: fit timing with scipy side by side, and the calibration study (docs/evt.md).
add_executable(bench_evt bench_evt.cc)
target_link_libraries(bench_evt PRIVATE safed::verify_evt benchmark::benchmark)
target_compile_definitions(bench_evt PRIVATE
  SAFED_EVT_SCIPY_BENCH="${PROJECT_SOURCE_DIR}/bench/bench_evt_scipy.py")
add_executable(bench_evt_calibration bench_evt_calibration.cc)
target_link_libraries(bench_evt_calibration PRIVATE safed::verify_evt)

add_executable(bench_controller bench_controller.cc)
target_link_libraries(bench_controller PRIVATE safed::controller)

# Planner: SAFED RRT, its baselines and OMPL's control::RRT side by side (docs/benchmarks.md).
# OMPL (Debian libompl-dev) is used here only; without it the benchmark is not built.
# Only libompl itself is linked: omplConfig.cmake also lists the Boost development libraries
# it was built with, which the benchmark does not use (and Debian may not have installed).
find_package(ompl QUIET)
if(OMPL_FOUND)
  list(GET OMPL_LIBRARIES 0 SAFED_OMPL_LIBRARY)
  add_executable(bench_planner bench_planner.cc)
  target_include_directories(bench_planner PRIVATE ${PROJECT_SOURCE_DIR} ${OMPL_INCLUDE_DIRS})
  target_link_libraries(bench_planner PRIVATE safed::planner safed::certificates safed::datasets ${SAFED_OMPL_LIBRARY})
endif()

# Whether any constant metric (LQR designs) gives quad10d a tube that fits D (docs/experiments.md).
add_executable(quad10d_tube_feasibility quad10d_tube_feasibility.cc)
target_link_libraries(quad10d_tube_feasibility PRIVATE safed::controller safed::datasets safed::models)

# The bounded-gain design's trade-off on a trained bundle (docs/tracking.md, "Synthesis").
if(SAFED_WITH_TORCH)
  add_executable(gain_design_tradeoff gain_design_tradeoff.cc)
  target_link_libraries(gain_design_tradeoff PRIVATE safed::learn)
endif()

# The disturbance term over the tube's set against the rest of a planner grid step.
add_executable(bench_tube_step bench_tube_step.cc)
target_link_libraries(bench_tube_step PRIVATE safed::planner)
target_include_directories(bench_tube_step PRIVATE ${PROJECT_SOURCE_DIR})

# The operating characteristic of safed certify on the known-truth suite (docs/operating_characteristic.md).
add_executable(certify_oc certify_oc.cc)
target_include_directories(certify_oc PRIVATE ${PROJECT_SOURCE_DIR})
target_link_libraries(certify_oc PRIVATE safed::certify)

# The largest C1 a search finds over a bundle's D_x (docs/operating_characteristic.md).
add_executable(c1_sup_search c1_sup_search.cc)
target_include_directories(c1_sup_search PRIVATE ${PROJECT_SOURCE_DIR})
target_link_libraries(c1_sup_search PRIVATE safed::certify)
