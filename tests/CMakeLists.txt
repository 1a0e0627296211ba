# Test tiers (docs/validation.md): unit (oracles and invariants of one subsystem), regression
# (the shard command end to end: exit codes, messages, output files), validation (V-cases of
# docs/validation.md with their targets), mpi (2 ranks against 1). Label 'long' marks runs that
# only `scripts/test --all` includes.
find_package(GTest REQUIRED)

set(SHARD_MPIEXEC ${MPIEXEC_EXECUTABLE})
if(NOT SHARD_MPIEXEC)
  find_program(SHARD_MPIEXEC mpirun REQUIRED)
endif()
# CI runs as root; Open MPI refuses that without these flags.
set(SHARD_MPIEXEC_FLAGS --allow-run-as-root --oversubscribe)

add_library(shard_test_main OBJECT support/mpi_gtest_main.cc)
target_link_libraries(shard_test_main GTest::gtest shard_lib)
deal_ii_setup_target(shard_test_main)

# shard_add_gtest(name LABELS l1 l2 SOURCES a.cc b.cc [ALSO_ON_TWO_RANKS])
# ALSO_ON_TWO_RANKS registers the same executable a second time as <name>.mpi2 under mpirun -np 2
# with the labels plus 'mpi'.
function(shard_add_gtest name)
  cmake_parse_arguments(T "ALSO_ON_TWO_RANKS" "" "LABELS;SOURCES" ${ARGN})
  add_executable(${name} ${T_SOURCES} $<TARGET_OBJECTS:shard_test_main>)
  target_include_directories(${name} PRIVATE ${PROJECT_SOURCE_DIR}/tests/support)
  target_link_libraries(${name} shard_lib GTest::gtest)
  deal_ii_setup_target(${name})
  target_compile_definitions(${name} PRIVATE SHARD_SOURCE_DIR="${CMAKE_SOURCE_DIR}")
  add_test(NAME ${name} COMMAND ${name})
  set_tests_properties(${name} PROPERTIES LABELS "${T_LABELS}" WORKING_DIRECTORY ${CMAKE_CURRENT_BINARY_DIR})
  if(T_ALSO_ON_TWO_RANKS)
    add_test(NAME ${name}.mpi2
      COMMAND ${SHARD_MPIEXEC} ${SHARD_MPIEXEC_FLAGS} -np 2 $<TARGET_FILE:${name}>)
    set_tests_properties(${name}.mpi2 PROPERTIES LABELS "${T_LABELS};mpi" PROCESSORS 2
      WORKING_DIRECTORY ${CMAKE_CURRENT_BINARY_DIR})
  endif()
endfunction()

add_subdirectory(unit)
add_subdirectory(validation)
add_subdirectory(regression)
add_subdirectory(fuzz)
