# Benchmarks (Google Benchmark). Not run by ctest; see README "Benchmarks".
add_executable(bench_csv bench_csv.cc)
target_link_libraries(bench_csv PRIVATE safed::datasets benchmark::benchmark)
