# V12: checkpoint and restart. INPUT, bounded by 'Time/max steps' = TOTAL (the step stays the
# one of the whole end time), runs on FIRST ranks (the reference); then a copy bounded by STEPS,
# with checkpoints on, runs on FIRST ranks and stops at step STEPS with a checkpoint; then
# `shard run --restart` continues a copy of it with the reference's deck on each rank count of
# SECOND (a list) to step TOTAL.
# The continued run's tables (history.csv and SIDE, appended to the first part's) must be
# bit-identical to the reference on FIRST ranks, and within 1e-10 of each column's scale on
# another rank count (V11's tolerance: another partition sums in another order; history.csv and
# SIDE_OTHER_RANKS). The checkpoint folder keeps at most two checkpoints.
file(REMOVE_RECURSE ${WORKDIR})
file(MAKE_DIRECTORY ${WORKDIR}/reference ${WORKDIR}/parts)

function(shard_run ranks dir)
  if(ranks EQUAL 1)
    set(launch ${SHARD})
  else()
    set(launch ${MPIEXEC} ${MPIEXEC_FLAGS} -np ${ranks} ${SHARD})
  endif()
  execute_process(COMMAND ${launch} run ${ARGN} WORKING_DIRECTORY ${dir} RESULT_VARIABLE rc TIMEOUT 900
                  OUTPUT_VARIABLE out ERROR_VARIABLE out)
  if(NOT rc EQUAL 0)
    message(FATAL_ERROR "shard run ${ARGN} on ${ranks} rank(s) failed (${rc}):\n${out}")
  endif()
  set(last_output "${out}" PARENT_SCOPE)
endfunction()

# The decks: the input with a step bound, and for the first part checkpoints on.
function(bounded_deck out steps checkpoints)
  file(READ ${INPUT} deck)
  set(sections Time)
  set(keys "max steps = ${steps}")
  if(checkpoints)
    list(APPEND sections Output)
    list(APPEND keys "checkpoint interval = 1e3")
  endif()
  foreach(section key IN ZIP_LISTS sections keys)
    if(deck MATCHES "\nsubsection ${section}[ \t]*\n")
      string(REGEX REPLACE "\nsubsection ${section}[ \t]*\n" "\nsubsection ${section}\n  set ${key}\n" deck "${deck}")
    else()
      string(APPEND deck "\nsubsection ${section}\n  set ${key}\nend\n")
    endif()
  endforeach()
  file(WRITE ${out} "${deck}")
endfunction()
bounded_deck(${WORKDIR}/reference/whole.prm ${TOTAL} OFF)
bounded_deck(${WORKDIR}/parts/first.prm ${STEPS} ON)

shard_run(${FIRST} ${WORKDIR}/reference ${WORKDIR}/reference/whole.prm)
shard_run(${FIRST} ${WORKDIR}/parts ${WORKDIR}/parts/first.prm)
set(parts ${WORKDIR}/parts/output/first)
if(NOT EXISTS ${parts}/checkpoints/step-${STEPS_PADDED})
  message(FATAL_ERROR "the first part wrote no checkpoint step-${STEPS_PADDED}")
endif()
set(reference ${WORKDIR}/reference/output/whole)
foreach(second IN LISTS SECOND)
  # A copy of the first part for each restart, continued in place.
  set(continued ${WORKDIR}/continued_${second})
  file(REMOVE_RECURSE ${continued})
  file(COPY ${parts}/ DESTINATION ${continued})
  shard_run(${second} ${WORKDIR}/parts ${WORKDIR}/reference/whole.prm --restart ${continued})
  if(NOT last_output MATCHES "restart     from")
    message(FATAL_ERROR "the restarted run did not report its checkpoint:\n${last_output}")
  endif()
  set(tables history.csv ${SIDE})
  if(NOT FIRST EQUAL second)
    set(tables history.csv ${SIDE_OTHER_RANKS})
  endif()
  foreach(table ${tables})
    if(FIRST EQUAL second)
      execute_process(COMMAND ${CMAKE_COMMAND} -E compare_files ${reference}/${table} ${continued}/${table}
                      RESULT_VARIABLE rc)
      if(NOT rc EQUAL 0)
        execute_process(COMMAND ${COMPARE} ${reference}/${table} ${continued}/${table} 0 OUTPUT_VARIABLE out
                        ERROR_VARIABLE out)
        message(FATAL_ERROR "${table}: the restarted run is not bit-identical to the uninterrupted one: ${out}")
      endif()
      message("${table}: bit-identical (${FIRST} rank(s), restart at step ${STEPS})")
    else()
      execute_process(COMMAND ${COMPARE} ${reference}/${table} ${continued}/${table} 1e-10
                      RESULT_VARIABLE rc OUTPUT_VARIABLE out ERROR_VARIABLE out)
      message("${table} (${FIRST} -> ${second} ranks at step ${STEPS}): ${out}")
      if(NOT rc EQUAL 0)
        message(FATAL_ERROR "${table} differs after the restart on another rank count")
      endif()
    endif()
  endforeach()
  file(GLOB kept LIST_DIRECTORIES true ${continued}/checkpoints/step-*)
  list(LENGTH kept n_kept)
  if(n_kept GREATER 2 OR n_kept EQUAL 0)
    message(FATAL_ERROR "${n_kept} checkpoints kept, expected 1 or 2: ${kept}")
  endif()
endforeach()
