# V11 for Problem/model = pd: run INPUT with 1 and with 2 MPI ranks and compare history.csv to
# 1e-10 relative (compare_ranks.cmake is the FE form: it also needs probes.csv and a .pvtu).
# bodies.csv is compared for information only: a body's summed internal force is round-off
# around zero, so its relative difference is not meaningful. The 2-rank run must have written one
# particle piece per rank and a .vtm that lists both.
file(REMOVE_RECURSE ${WORKDIR})
file(MAKE_DIRECTORY ${WORKDIR}/one ${WORKDIR}/two)
set(flags ${MPIEXEC_FLAGS})
execute_process(COMMAND ${SHARD} run ${INPUT} WORKING_DIRECTORY ${WORKDIR}/one RESULT_VARIABLE r1
                OUTPUT_VARIABLE o1 ERROR_VARIABLE o1)
if(NOT r1 EQUAL 0)
  message(FATAL_ERROR "1-rank run failed (${r1}):\n${o1}")
endif()
execute_process(COMMAND ${MPIEXEC} ${flags} -np 2 ${SHARD} run ${INPUT} WORKING_DIRECTORY ${WORKDIR}/two
                RESULT_VARIABLE r2 OUTPUT_VARIABLE o2 ERROR_VARIABLE o2)
if(NOT r2 EQUAL 0)
  message(FATAL_ERROR "2-rank run failed (${r2}):\n${o2}")
endif()
get_filename_component(name ${INPUT} NAME_WE)
set(one ${WORKDIR}/one/output/${name})
set(two ${WORKDIR}/two/output/${name})
execute_process(COMMAND ${COMPARE} ${one}/history.csv ${two}/history.csv 1e-10
                RESULT_VARIABLE rc OUTPUT_VARIABLE out ERROR_VARIABLE out)
message("history.csv: ${out}")
if(NOT rc EQUAL 0)
  message(FATAL_ERROR "history.csv differs between 1 and 2 ranks")
endif()
execute_process(COMMAND ${COMPARE} ${one}/bodies.csv ${two}/bodies.csv 1e-10 OUTPUT_VARIABLE out ERROR_VARIABLE out)
message("bodies.csv (information): ${out}")
foreach(piece particles_0000_r0000.vtp particles_0000_r0001.vtp solution_0000.vtm)
  if(NOT EXISTS ${two}/${piece})
    message(FATAL_ERROR "the 2-rank run wrote no ${piece}")
  endif()
endforeach()
file(READ ${two}/solution_0000.vtm vtm)
if(NOT vtm MATCHES "particles_0000_r0000\\.vtp" OR NOT vtm MATCHES "particles_0000_r0001\\.vtp")
  message(FATAL_ERROR "solution_0000.vtm does not list both rank pieces:\n${vtm}")
endif()
