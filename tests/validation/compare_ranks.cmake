# V11: run INPUT with 1 and with 2 MPI ranks and compare the tables to 1e-10 relative.
# FE runs (default): history.csv and probes.csv, and the 2-rank run wrote a .pvtu record.
# -DMODEL=pd (Problem/model = pd): history.csv; bodies.csv is compared for information only (a
# body's summed internal force is round-off around zero, so its relative difference means
# nothing); the 2-rank run wrote one particle piece per rank and a .vtm that lists both.
# -DMODEL=coupled (Problem/model = coupled): history.csv and probes.csv; the 2-rank run wrote a
# .pvtu record of the mesh and a particle piece per rank, listed with it in the .vtm, and its last
# snapshot holds as many particles as the 1-rank one (each particle written once, by its owner).
# -DPOSITIVE=key (any model): a positive value of key in the 2-rank run.json.
# -DTHIRD=ON: the input runs on 3 ranks as well and its history.csv is compared with the 1-rank one.
# -DREBALANCE=ON (with Peridynamics/rebalance imbalance): the run log of every multi-rank run
# reports at least one rebalance, each from an imbalance above the threshold to one below it.
file(REMOVE_RECURSE ${WORKDIR})
file(MAKE_DIRECTORY ${WORKDIR}/one ${WORKDIR}/two)
set(flags ${MPIEXEC_FLAGS})
execute_process(COMMAND ${SHARD} run ${INPUT} WORKING_DIRECTORY ${WORKDIR}/one RESULT_VARIABLE r1 TIMEOUT 900
                OUTPUT_VARIABLE o1 ERROR_VARIABLE o1)
if(NOT r1 EQUAL 0)
  message(FATAL_ERROR "1-rank run failed (${r1}):\n${o1}")
endif()
execute_process(COMMAND ${MPIEXEC} ${flags} -np 2 ${SHARD} run ${INPUT} WORKING_DIRECTORY ${WORKDIR}/two
                RESULT_VARIABLE r2 TIMEOUT 900 OUTPUT_VARIABLE o2 ERROR_VARIABLE o2)
if(NOT r2 EQUAL 0)
  message(FATAL_ERROR "2-rank run failed (${r2}):\n${o2}")
endif()
set(runs 2)
if(THIRD)
  file(MAKE_DIRECTORY ${WORKDIR}/three)
  execute_process(COMMAND ${MPIEXEC} ${flags} -np 3 ${SHARD} run ${INPUT} WORKING_DIRECTORY ${WORKDIR}/three
                  RESULT_VARIABLE r3 TIMEOUT 900 OUTPUT_VARIABLE o3 ERROR_VARIABLE o3)
  if(NOT r3 EQUAL 0)
    message(FATAL_ERROR "3-rank run failed (${r3}):\n${o3}")
  endif()
  list(APPEND runs 3)
endif()
get_filename_component(name ${INPUT} NAME_WE)
set(one ${WORKDIR}/one/output/${name})
set(two ${WORKDIR}/two/output/${name})
set(three ${WORKDIR}/three/output/${name})

# The rebalances the runs logged: "rebalance   step N: imbalance (...) before -> after, threshold T".
# -DWORK_PARTITION=ON (the coupled model, Coupling/partition by work): the 2-rank run's log
# reports the largest over the mean rank work by cells and with the cell weights; the weights
# must lower it, to at most 1.25 (one cell of particles is the granularity).
if(WORK_PARTITION)
  string(REGEX MATCH "partition   by work: largest / mean rank work ([0-9.e+-]+) by cells, ([0-9.e+-]+) with cell weights"
         line "${o2}")
  if(NOT line)
    message(FATAL_ERROR "the 2-rank run logged no partition by work:\n${o2}")
  endif()
  set(by_cells ${CMAKE_MATCH_1})
  set(weighted ${CMAKE_MATCH_2})
  message(STATUS "partition by work (2 ranks): largest / mean rank work ${by_cells} by cells, ${weighted} with weights")
  if(NOT weighted LESS by_cells OR weighted GREATER 1.25)
    message(FATAL_ERROR "the cell weights did not balance the work: ${by_cells} by cells, ${weighted} with them")
  endif()
endif()
if(REBALANCE)
  foreach(ranks IN LISTS runs)
    set(log "${o${ranks}}")
    string(REGEX MATCHALL "rebalance   step [0-9]+: imbalance \\(largest / mean rank cost\\) [0-9.e+-]+ -> [0-9.e+-]+, threshold [0-9.e+-]+"
           lines "${log}")
    list(LENGTH lines n)
    if(n EQUAL 0)
      message(FATAL_ERROR "the ${ranks}-rank run logged no rebalance:\n${log}")
    endif()
    foreach(line IN LISTS lines)
      string(REGEX MATCH "step ([0-9]+): .* ([0-9.e+-]+) -> ([0-9.e+-]+), threshold ([0-9.e+-]+)" m "${line}")
      set(step ${CMAKE_MATCH_1})
      set(before ${CMAKE_MATCH_2})
      set(after ${CMAKE_MATCH_3})
      set(threshold ${CMAKE_MATCH_4})
      message("${ranks} ranks, step ${step}: imbalance ${before} -> ${after} (threshold ${threshold})")
      if(NOT before GREATER threshold OR NOT after LESS threshold)
        message(FATAL_ERROR "the rebalance at step ${step} on ${ranks} ranks did not go from above the threshold "
                            "to below it: ${line}")
      endif()
    endforeach()
  endforeach()
endif()

# The tables must agree to 1e-10 of each column's scale.
function(compare_tables)
  foreach(table ${ARGN})
    execute_process(COMMAND ${COMPARE} ${one}/${table} ${two}/${table} 1e-10
                    RESULT_VARIABLE rc OUTPUT_VARIABLE out ERROR_VARIABLE out)
    message("${table}: ${out}")
    if(NOT rc EQUAL 0)
      message(FATAL_ERROR "${table} differs between 1 and 2 ranks")
    endif()
  endforeach()
endfunction()

# The 2-rank run wrote these files, and its first .vtm lists the ones given after LISTED.
function(check_pieces)
  cmake_parse_arguments(P "" "" "FILES;LISTED" ${ARGN})
  foreach(piece ${P_FILES})
    if(NOT EXISTS ${two}/${piece})
      message(FATAL_ERROR "the 2-rank run wrote no ${piece}")
    endif()
  endforeach()
  if(P_LISTED)
    file(READ ${two}/solution_0000.vtm vtm)
    foreach(piece ${P_LISTED})
      string(REPLACE "." "\\." pattern ${piece})
      if(NOT vtm MATCHES "${pattern}")
        message(FATAL_ERROR "solution_0000.vtm does not list ${piece}:\n${vtm}")
      endif()
    endforeach()
  endif()
endfunction()

if(MODEL STREQUAL "coupled")
  compare_tables(history.csv probes.csv)
  check_pieces(FILES particles_0000_r0000.vtp particles_0000_r0001.vtp solution_00000.pvtu solution_0000.vtm
               LISTED solution_00000.pvtu particles_0000_r0000.vtp particles_0000_r0001.vtp)
  file(GLOB last ${one}/solution_*.vtm)
  list(SORT last)
  list(GET last -1 last)
  get_filename_component(last ${last} NAME)
  foreach(run one two)
    execute_process(COMMAND ${SHARD} particles ${${run}}/${last} OUTPUT_FILE ${WORKDIR}/${run}_particles.csv
                    RESULT_VARIABLE rc)
    if(NOT rc EQUAL 0)
      message(FATAL_ERROR "shard particles ${${run}}/${last} failed")
    endif()
    file(STRINGS ${WORKDIR}/${run}_particles.csv lines)
    list(LENGTH lines rows_${run})
  endforeach()
  message("${last}: ${rows_one} rows (1 rank), ${rows_two} rows (2 ranks)")
  if(NOT rows_one EQUAL rows_two)
    message(FATAL_ERROR "the 2-rank snapshot holds ${rows_two} particle rows, the 1-rank one ${rows_one}")
  endif()
elseif(MODEL STREQUAL "pd")
  compare_tables(history.csv)
  if(THIRD)
    execute_process(COMMAND ${COMPARE} ${one}/history.csv ${three}/history.csv 1e-10
                    RESULT_VARIABLE rc OUTPUT_VARIABLE out ERROR_VARIABLE out)
    message("history.csv, 1 vs 3 ranks: ${out}")
    if(NOT rc EQUAL 0)
      message(FATAL_ERROR "history.csv differs between 1 and 3 ranks")
    endif()
  endif()
  execute_process(COMMAND ${COMPARE} ${one}/bodies.csv ${two}/bodies.csv 1e-10 OUTPUT_VARIABLE out ERROR_VARIABLE out)
  message("bodies.csv (information): ${out}")
  check_pieces(FILES particles_0000_r0000.vtp particles_0000_r0001.vtp solution_0000.vtm
               LISTED particles_0000_r0000.vtp particles_0000_r0001.vtp)
else()
  compare_tables(history.csv probes.csv)
  check_pieces(FILES solution_00000.pvtu)
endif()
# -DPOSITIVE=key: the 2-rank run.json has "key": N with N > 0 (migration: migrated_particles; the
# coupled model's growth: rebalances).
if(POSITIVE)
  file(READ ${two}/run.json json)
  if(NOT json MATCHES "\"${POSITIVE}\": ([0-9]+)" OR CMAKE_MATCH_1 EQUAL 0)
    message(FATAL_ERROR "the 2-rank run.json has no positive ${POSITIVE}:\n${json}")
  endif()
  message("${POSITIVE} on 2 ranks: ${CMAKE_MATCH_1}")
endif()
