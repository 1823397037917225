# Benchmarks (Google Benchmark). Not run by ctest; see README "Benchmarks".
add_executable(bench_csv bench_csv.cc)
target_link_libraries(bench_csv PRIVATE safed::datasets benchmark::benchmark)

add_executable(bench_models bench_models.cc)
target_link_libraries(bench_models PRIVATE safed::models benchmark::benchmark)
if(SAFED_WITH_TORCH)
  target_compile_definitions(bench_models PRIVATE SAFED_WITH_TORCH)
  target_link_libraries(bench_models PRIVATE ${TORCH_LIBRARIES})
endif()

