# Benchmarks: executables only, never CTest tests (docs/performance.md says how to run them).
add_executable(bench_fe_operator fe_operator.cc)
target_link_libraries(bench_fe_operator shard_lib)
deal_ii_setup_target(bench_fe_operator)
target_compile_options(bench_fe_operator PRIVATE -Wall -Wextra -Wpedantic)

# Constitutive point updates per second (issue 3): the material library only, no deal.II, no MPI.
add_executable(bench_material_point material_point.cc)
target_link_libraries(bench_material_point shard_materials)
target_compile_options(bench_material_point PRIVATE -Wall -Wextra -Wpedantic)

# Peridynamic core throughput (correspondence + JH-2 + damage, family-bond evaluations per
# second per core): the PD library only, no deal.II, no MPI.
add_executable(bench_pd_throughput pd_throughput.cc)
target_link_libraries(bench_pd_throughput shard_pd)
target_compile_options(bench_pd_throughput PRIVATE -Wall -Wextra -Wpedantic)

# The cost model of the partition's balance (PeridynamicSystem::cost): time per particle, per
# intact and per broken bond of a step, from three cubes (docs/performance.md, "Rebalancing").
add_executable(bench_pd_cost pd_cost.cc)
target_link_libraries(bench_pd_cost shard_pd)
target_compile_options(bench_pd_cost PRIVATE -Wall -Wextra -Wpedantic)
