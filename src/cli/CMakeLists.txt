# The audit path's commands (cli/audit.h), shared by the `safed` tool and the Python module.
add_library(safed_cli_audit STATIC
  cert_commands.cc
  certify_commands.cc
  plan_commands.cc
)
add_library(safed::cli_audit ALIAS safed_cli_audit)
target_compile_definitions(safed_cli_audit PRIVATE SAFED_VERSION="${PROJECT_VERSION}")
target_link_libraries(safed_cli_audit PUBLIC safed::certify safed::certificate_issue safed::certificates safed::planner
                      safed::reports safed::datasets CLI11::CLI11)

# The `safed` command-line tool: thin, parse, call, print.
add_executable(safed
  main.cc
  data_commands.cc
  model_commands.cc
  evt_commands.cc
  train_commands.cc
  experiment_commands.cc
)
target_compile_definitions(safed PRIVATE SAFED_VERSION="${PROJECT_VERSION}")
target_link_libraries(safed PRIVATE safed::cli_audit)
target_link_libraries(safed PRIVATE safed::datasets safed::models CLI11::CLI11)
target_link_libraries(safed PRIVATE safed::verify_evt)
target_link_libraries(safed PRIVATE safed::certificates)
target_link_libraries(safed PRIVATE safed::certify safed::reports)
target_link_libraries(safed PRIVATE safed::planner)
target_link_libraries(safed PRIVATE safed::execute_cli)  # safed execute (src/execute)
target_link_libraries(safed PRIVATE safed::experiment)   # safed experiment (src/experiment)
if(SAFED_WITH_TORCH)
  target_link_libraries(safed PRIVATE safed::learn)
  target_compile_definitions(safed PRIVATE SAFED_HAVE_LEARN=1)
endif()
