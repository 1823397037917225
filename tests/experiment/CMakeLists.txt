# Experiments: the library end to end on a bundle that certifies, `safed experiment`
# through the CLI (bad input, the shipped crazyflie refused, toy1d's Figure 1), and the report
# in headless Chromium.
safed_add_test(test_experiment test_experiment.cc)
target_link_libraries(test_experiment PRIVATE safed::experiment)
target_include_directories(test_experiment PRIVATE ${PROJECT_SOURCE_DIR})

safed_add_test(test_experiment_cli test_experiment_cli.cc)
target_link_libraries(test_experiment_cli PRIVATE safed::common nlohmann_json::nlohmann_json)
target_include_directories(test_experiment_cli PRIVATE ${PROJECT_SOURCE_DIR})
target_compile_definitions(test_experiment_cli PRIVATE SAFED_BIN="$<TARGET_FILE:safed>"
                           SAFED_SOURCE_DIR="${PROJECT_SOURCE_DIR}")
add_dependencies(test_experiment_cli safed)

# Needs Debian's chromium (scripts/setup); fails, saying so, without it.
find_package(ZLIB REQUIRED)
add_executable(test_experiment_render test_experiment_render.cc)
target_link_libraries(test_experiment_render PRIVATE safed::experiment ZLIB::ZLIB GTest::gtest_main)
target_include_directories(test_experiment_render PRIVATE ${PROJECT_SOURCE_DIR})
gtest_discover_tests(test_experiment_render DISCOVERY_TIMEOUT 60 PROPERTIES TIMEOUT 300 LABELS chromium)
