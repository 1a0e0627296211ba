# Benchmarks: executables only, never CTest tests (docs/performance.md says how to run them).
add_executable(bench_fe_operator fe_operator.cc)
target_link_libraries(bench_fe_operator shard_lib)
deal_ii_setup_target(bench_fe_operator)
target_compile_options(bench_fe_operator PRIVATE -Wall -Wextra -Wpedantic)
