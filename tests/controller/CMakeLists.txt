# Closed-loop execution: the library on a certified synthetic model, and
# `safed execute` end to end. (test_controller itself is declared in tests/CMakeLists.txt.)
safed_add_test(test_execute test_execute.cc test_tube_monitor.cc)
target_link_libraries(test_execute PRIVATE safed::execute safed::certificates)
target_include_directories(test_execute PRIVATE ${PROJECT_SOURCE_DIR})
target_compile_definitions(test_execute PRIVATE SAFED_SOURCE_DIR="${PROJECT_SOURCE_DIR}")

# Execution is lightweight: no Ceres, glog or libtorch among its shared libraries.
safed_add_links_nothing_heavy_test(execute_links_nothing_heavy test_execute)

safed_add_test(test_execute_cli test_execute_cli.cc)
target_link_libraries(test_execute_cli PRIVATE safed::execute safed::certificates)
target_include_directories(test_execute_cli PRIVATE ${PROJECT_SOURCE_DIR})
target_compile_definitions(test_execute_cli PRIVATE SAFED_BIN="$<TARGET_FILE:safed>"
                           SAFED_SOURCE_DIR="${PROJECT_SOURCE_DIR}")
add_dependencies(test_execute_cli safed)
