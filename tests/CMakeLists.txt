include(GoogleTest)

function(safed_add_test name)
  add_executable(${name} ${ARGN})
  target_link_libraries(${name} PRIVATE GTest::gtest_main)
  gtest_discover_tests(${name} DISCOVERY_TIMEOUT 60)
endfunction()

safed_add_test(test_common test_csv.cc test_common.cc)
target_link_libraries(test_common PRIVATE safed::common)

safed_add_test(test_datasets test_systems.cc test_generate.cc)
target_link_libraries(test_datasets PRIVATE safed::datasets)

safed_add_test(test_cli test_cli.cc)
target_link_libraries(test_cli PRIVATE safed::common)
target_compile_definitions(test_cli PRIVATE SAFED_BIN="$<TARGET_FILE:safed>")
add_dependencies(test_cli safed)

safed_add_test(test_models
  models/test_safetensors.cc models/test_mlp.cc models/test_components.cc models/test_bundle.cc)
target_link_libraries(test_models PRIVATE safed::models)
target_include_directories(test_models PRIVATE ${PROJECT_SOURCE_DIR})
