include(GoogleTest)

function(safed_add_test name)
  add_executable(${name} ${ARGN})
  target_link_libraries(${name} PRIVATE GTest::gtest_main)
  gtest_discover_tests(${name} DISCOVERY_TIMEOUT 60)
endfunction()

# A test that `target`'s shared libraries include no Ceres, glog, gflags or libtorch: the
# library names only (ldd's first column; load addresses are random hex and may contain
# "c10"), and ldd itself must succeed.
function(safed_add_links_nothing_heavy_test name target)
  add_test(NAME ${name}
    COMMAND sh -c "ldd \"$1\" > /dev/null && ! ldd \"$1\" | awk '{print $1}' | grep -Eiq 'ceres|glog|gflags|torch|c10'" sh
            $<TARGET_FILE:${target}>)
endfunction()

safed_add_test(test_common test_csv.cc test_common.cc)
target_link_libraries(test_common PRIVATE safed::common)
target_include_directories(test_common PRIVATE ${PROJECT_SOURCE_DIR})

safed_add_test(test_datasets test_systems.cc test_generate.cc test_from_log.cc)
target_link_libraries(test_datasets PRIVATE safed::datasets)

safed_add_test(test_cli test_cli.cc)
target_link_libraries(test_cli PRIVATE safed::common)
target_include_directories(test_cli PRIVATE ${PROJECT_SOURCE_DIR})
target_compile_definitions(test_cli PRIVATE SAFED_BIN="$<TARGET_FILE:safed>")
add_dependencies(test_cli safed)

safed_add_test(test_models
  models/test_safetensors.cc models/test_mlp.cc models/test_components.cc models/test_bundle.cc
  models/test_model_cli.cc models/test_planar_metric.cc models/test_interval.cc
  models/test_flat_outputs.cc
  models/test_thrust_vector.cc models/test_network_kernel.cc)
target_compile_definitions(test_models PRIVATE SAFED_BIN="$<TARGET_FILE:safed>")
add_dependencies(test_models safed)
target_link_libraries(test_models PRIVATE safed::models safed::datasets)  # the stand-ins as references
target_include_directories(test_models PRIVATE ${PROJECT_SOURCE_DIR})
target_compile_definitions(test_models PRIVATE SAFED_SOURCE_DIR="${PROJECT_SOURCE_DIR}")

if(SAFED_WITH_TORCH)
  # The only test that includes libtorch: one translation unit.
  safed_add_test(test_torch_interop models/test_torch_interop.cc)
  target_link_libraries(test_torch_interop PRIVATE safed::models ${TORCH_LIBRARIES})
  target_include_directories(test_torch_interop PRIVATE ${PROJECT_SOURCE_DIR})
  target_compile_definitions(test_torch_interop PRIVATE SAFED_SOURCE_DIR="${PROJECT_SOURCE_DIR}")
endif()

# Certificates: canonical JSON, DSSE/Ed25519 vectors, the validity gate and its
# security tests, and the certificate CLI.
safed_add_test(test_certificates
  certificates/test_canonical_json.cc certificates/test_dsse.cc certificates/test_gate.cc
  certificates/test_ledger.cc)
target_link_libraries(test_certificates PRIVATE safed::certificates PkgConfig::SODIUM)
target_include_directories(test_certificates PRIVATE ${PROJECT_SOURCE_DIR})

# The gate alone, as planners link it; its shared-library dependencies may not include Ceres,
# glog or libtorch.
safed_add_test(test_gate_only certificates/test_gate_only.cc)
target_link_libraries(test_gate_only PRIVATE safed::gate)
safed_add_links_nothing_heavy_test(gate_links_nothing_heavy test_gate_only)

safed_add_test(test_cert_cli certificates/test_cert_cli.cc)
target_link_libraries(test_cert_cli PRIVATE safed::certificates)
target_include_directories(test_cert_cli PRIVATE ${PROJECT_SOURCE_DIR})
target_compile_definitions(test_cert_cli PRIVATE SAFED_BIN="$<TARGET_FILE:safed>")
add_dependencies(test_cert_cli safed)

# The safetensors fuzz target (clang + libFuzzer + ASan/UBSan), 10^5 inputs; skipped (exit
# 77) where clang's libFuzzer is not installed.
add_test(NAME fuzz.safetensors
  COMMAND ${PROJECT_SOURCE_DIR}/scripts/fuzz 100000 ${CMAKE_BINARY_DIR}/fuzz)
set_tests_properties(fuzz.safetensors PROPERTIES SKIP_RETURN_CODE 77 TIMEOUT 600)

# EVT engine (verify/evt). The live scipy comparisons skip when /usr/bin/python3 lacks scipy.
safed_add_test(test_evt evt/test_evt.cc)
target_link_libraries(test_evt PRIVATE safed::verify_evt)
target_compile_definitions(test_evt PRIVATE
  SAFED_EVT_TEST_DATA="${CMAKE_CURRENT_SOURCE_DIR}/evt/data"
  SAFED_EVT_SCIPY_SCRIPT="${CMAKE_CURRENT_SOURCE_DIR}/evt/scipy_reference.py")

safed_add_test(test_evt_cli evt/test_evt_cli.cc)
target_link_libraries(test_evt_cli PRIVATE safed::common)
target_include_directories(test_evt_cli PRIVATE ${PROJECT_SOURCE_DIR})
target_compile_definitions(test_evt_cli PRIVATE SAFED_BIN="$<TARGET_FILE:safed>")
add_dependencies(test_evt_cli safed)

safed_add_test(test_controller controller/test_controller.cc controller/test_tube_shape.cc
  controller/test_flat_tube.cc)
target_link_libraries(test_controller PRIVATE safed::controller)
target_include_directories(test_controller PRIVATE ${PROJECT_SOURCE_DIR})

safed_add_test(test_domain domain/test_domain.cc)
target_link_libraries(test_domain PRIVATE safed::domain)

safed_add_test(test_verify verify/test_ccm_samples.cc verify/test_shipped_flat.cc)
target_link_libraries(test_verify PRIVATE safed::verify)
target_include_directories(test_verify PRIVATE ${PROJECT_SOURCE_DIR})
target_compile_definitions(test_verify PRIVATE SAFED_SOURCE_DIR="${PROJECT_SOURCE_DIR}")

safed_add_test(test_certify verify/test_certify.cc)
target_link_libraries(test_certify PRIVATE safed::certify)
target_include_directories(test_certify PRIVATE ${PROJECT_SOURCE_DIR})
safed_add_test(test_operating_characteristic verify/test_operating_characteristic.cc)
target_link_libraries(test_operating_characteristic PRIVATE safed::certify)
target_include_directories(test_operating_characteristic PRIVATE ${PROJECT_SOURCE_DIR})

safed_add_test(test_shipped_certify verify/test_shipped_certify.cc)
target_link_libraries(test_shipped_certify PRIVATE safed::certify safed::datasets)
target_include_directories(test_shipped_certify PRIVATE ${PROJECT_SOURCE_DIR})
target_compile_definitions(test_shipped_certify PRIVATE SAFED_SOURCE_DIR="${PROJECT_SOURCE_DIR}")

safed_add_test(test_system_description test_system_description.cc)
target_link_libraries(test_system_description PRIVATE safed::datasets safed::gate)
target_include_directories(test_system_description PRIVATE ${PROJECT_SOURCE_DIR})
target_compile_definitions(test_system_description PRIVATE SAFED_BIN="$<TARGET_FILE:safed>"
                           SAFED_SOURCE_DIR="${PROJECT_SOURCE_DIR}")
add_dependencies(test_system_description safed)

safed_add_test(test_certify_cli verify/test_certify_cli.cc)
target_link_libraries(test_certify_cli PRIVATE safed::models safed::datasets)
target_include_directories(test_certify_cli PRIVATE ${PROJECT_SOURCE_DIR})
target_compile_definitions(test_certify_cli PRIVATE SAFED_BIN="$<TARGET_FILE:safed>")
add_dependencies(test_certify_cli safed)

safed_add_test(test_reports reports/test_report.cc)
target_link_libraries(test_reports PRIVATE safed::reports)

# Learning pipeline: built only with libtorch (safed::learn links it; the tests
# include no libtorch header).
if(SAFED_WITH_TORCH)
  safed_add_test(test_learn learn/test_learn.cc)
  target_link_libraries(test_learn PRIVATE safed::learn safed::datasets)
  target_include_directories(test_learn PRIVATE ${PROJECT_SOURCE_DIR})
  # The bounded-gain CCM (SDPA inside safed::learn; the test includes no SDPA header).
  safed_add_test(test_gain_sdp learn/test_gain_sdp.cc)
  target_link_libraries(test_gain_sdp PRIVATE safed::learn)
  target_include_directories(test_gain_sdp PRIVATE ${PROJECT_SOURCE_DIR})
  safed_add_test(test_train_cli learn/test_train_cli.cc)
  target_link_libraries(test_train_cli PRIVATE safed::datasets)
  target_include_directories(test_train_cli PRIVATE ${PROJECT_SOURCE_DIR} ${PROJECT_SOURCE_DIR}/tests)
  target_compile_definitions(test_train_cli PRIVATE SAFED_BIN="$<TARGET_FILE:safed>")
  add_dependencies(test_train_cli safed)
endif()
add_subdirectory(planner)
add_subdirectory(controller)  # test_execute, test_execute_cli
add_subdirectory(reports)     # test_report_render (headless Chromium)
add_subdirectory(experiment)  # test_experiment, test_experiment_cli, test_experiment_render

# The Python package (python/safed): its unittest suites under Debian's python3 (numpy, torch;
# scripts/setup installs them). Without /usr/bin/python3 they are not registered.
find_program(SAFED_SYSTEM_PYTHON3 NAMES python3 PATHS /usr/bin NO_DEFAULT_PATH)
if(SAFED_SYSTEM_PYTHON3)
  add_test(NAME python.export
           COMMAND ${SAFED_SYSTEM_PYTHON3} -m unittest discover -s ${PROJECT_SOURCE_DIR}/python/tests
                   -p test_export.py)
  add_test(NAME python.audit_own_robot
           COMMAND ${SAFED_SYSTEM_PYTHON3} -m unittest discover -s ${PROJECT_SOURCE_DIR}/python/tests
                   -p test_audit_own_robot.py)
  add_test(NAME python.core
           COMMAND ${SAFED_SYSTEM_PYTHON3} -m unittest discover -s ${PROJECT_SOURCE_DIR}/python/tests
                   -p test_core.py)
  set_tests_properties(python.export python.audit_own_robot python.core PROPERTIES
    ENVIRONMENT "PYTHONPATH=${PROJECT_SOURCE_DIR}/python:${PROJECT_BINARY_DIR}/python;SAFED_BIN=$<TARGET_FILE:safed>;SAFED_REQUIRE_ALL=1")
else()
  message(WARNING "no /usr/bin/python3: the Python package's tests are not registered")
endif()

# The installed CMake package: the example consumer (examples/consumer) configured, built and
# run against `cmake --install` of this build tree, its link line checked.
add_test(NAME package.consumer
         COMMAND ${PROJECT_SOURCE_DIR}/tests/package/consumer_test.sh ${PROJECT_SOURCE_DIR}
                 ${PROJECT_BINARY_DIR} $<TARGET_FILE:safed> ${CMAKE_CURRENT_BINARY_DIR}/package_consumer)
set_tests_properties(package.consumer PROPERTIES TIMEOUT 600 RUN_SERIAL TRUE)
