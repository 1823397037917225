# The `safed` command-line tool: thin, parse, call, print.
add_executable(safed
  main.cc
  data_commands.cc
  model_commands.cc
  evt_commands.cc
  cert_commands.cc
  certify_commands.cc
  train_commands.cc
  plan_commands.cc
  experiment_commands.cc
)
target_compile_definitions(safed PRIVATE SAFED_VERSION="${PROJECT_VERSION}")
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
