# Planner: plan files, scenarios, KD-tree, SAFED RRT and baselines, the gate in front
# of it, the independent checker (library), and `safed plan` / `safed plan check` (CLI).
safed_add_test(test_planner test_planner.cc test_scenarios.cc test_tube_geometry.cc)
# The tests build their problems from the simulated systems (the planner itself links none).
target_link_libraries(test_planner PRIVATE safed::planner safed::certificates safed::datasets)
target_include_directories(test_planner PRIVATE ${PROJECT_SOURCE_DIR})
target_compile_definitions(test_planner PRIVATE SAFED_SOURCE_DIR="${PROJECT_SOURCE_DIR}")

# The planner is lightweight: no Ceres, glog or libtorch among its shared libraries.
safed_add_links_nothing_heavy_test(planner_links_nothing_heavy test_planner)

safed_add_test(test_plan_cli test_plan_cli.cc)
target_link_libraries(test_plan_cli PRIVATE safed::planner safed::certificates safed::datasets)
target_include_directories(test_plan_cli PRIVATE ${PROJECT_SOURCE_DIR})
target_compile_definitions(test_plan_cli PRIVATE SAFED_BIN="$<TARGET_FILE:safed>"
                           SAFED_SOURCE_DIR="${PROJECT_SOURCE_DIR}")
add_dependencies(test_plan_cli safed)
