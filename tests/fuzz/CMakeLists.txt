# The fuzz and stress suite (issue 12), label 'fuzz': tests/fuzz/README.md.
# One ctest test per group of fuzz_shard.py; each runs a seeded set of cases against the shard
# executable (every case with a wall-clock timeout, in its own folder under
# build/tests/fuzz/<group>; failing cases are kept in build/tests/fuzz/<group>/failures).
# Configure-time knobs: SHARD_FUZZ_SEED (the generator seed), SHARD_FUZZ_SCALE (multiplies the
# number of cases of every group; more cases also need a longer ctest TIMEOUT).
find_package(Python3 COMPONENTS Interpreter)
if(NOT Python3_Interpreter_FOUND)
  message(WARNING "python3 not found: the fuzz tests (label 'fuzz') are not registered")
  return()
endif()

set(SHARD_FUZZ_SEED 12 CACHE STRING "Seed of the fuzz suite's case generator")
set(SHARD_FUZZ_SCALE 1 CACHE STRING "Multiplier of the number of cases of each fuzz group")

# group  cases  per-case timeout [s]. A shard process costs about 1.5 s of start-up (the shared
# libraries, MPI), so the counts are small: about 180 cases run in under 3 minutes on 2 cores
# (3 cases at once; PROCESSORS 2 keeps ctest -j from running two groups together). --time-budget
# stops starting new cases after 40 s on a slow machine (the run then says so).
set(shard_fuzz_groups
  "decks 60 20"
  "meshes 60 20"
  "particles 36 20"
  "material 24 20")

foreach(entry IN LISTS shard_fuzz_groups)
  separate_arguments(entry)
  list(GET entry 0 group)
  list(GET entry 1 cases)
  list(GET entry 2 timeout)
  math(EXPR cases "${cases} * ${SHARD_FUZZ_SCALE}")
  math(EXPR budget "40 * ${SHARD_FUZZ_SCALE}")
  add_test(NAME fuzz.${group}
           COMMAND ${Python3_EXECUTABLE} ${CMAKE_CURRENT_SOURCE_DIR}/fuzz_shard.py
                   --shard $<TARGET_FILE:shard> --source-dir ${CMAKE_SOURCE_DIR}
                   --work ${CMAKE_CURRENT_BINARY_DIR}/${group} --group ${group}
                   --seed ${SHARD_FUZZ_SEED} --cases ${cases} --timeout ${timeout} --jobs 3
                   --time-budget ${budget} --max-failures 20)
  set_tests_properties(fuzz.${group} PROPERTIES LABELS fuzz PROCESSORS 2 TIMEOUT 300)
endforeach()
